"""Integration options that travel together, and the one table of defaults every entry point uses.

An :class:`Integrator` bundles the settings of a flight's time integration (method, tolerances,
first step, step limit), the way diffrax bundles a solver and a step-size controller. Every
entry point that flies accepts ``integrator=Integrator(...)``; the loose keywords ``rtol=``,
``atol=``, ``method=``, ``dt0=`` and ``max_steps=`` stay as shorthands (giving both is an
error). Unset tolerances resolve by the dtype the flight runs in:

| setting     | float64                                  | float32                         |
|-------------|------------------------------------------|---------------------------------|
| `rtol`      | 1e-6                                     | 1e-5                            |
| `atol`      | 1e-9 dimensionless; 1e-6 SI (m, m/s, rad/s) | 1e-6 dimensionless; 1e-4 SI |
| `max_steps` | 200,000                                  | 200,000                         |

A relative tolerance below ten machine epsilons of the dtype (2.2e-15 in float64, 1.2e-6 in
float32) cannot be met by any step-size controller: it warns (:class:`ToleranceWarning`).
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import check_scalar

__all__ = [
    "Integrator",
    "ToleranceWarning",
    "DEFAULT_MAX_STEPS",
    "default_tolerances",
    "resolve_integrator",
    "check_devices",
    "float_dtype",
]

DEFAULT_MAX_STEPS = 200_000

# (rtol, atol) by dtype and by the units of the state
_DEFAULTS = {
    ("float64", "dimensionless"): (1e-6, 1e-9),
    ("float64", "si"): (1e-6, 1e-6),
    ("float32", "dimensionless"): (1e-5, 1e-6),
    ("float32", "si"): (1e-5, 1e-4),
}


class ToleranceWarning(UserWarning):
    """A tolerance that the dtype cannot resolve (e.g. rtol 1e-8 in float32).

    Every entry point that flies warns with it when ``rtol`` is below ten machine epsilons of
    the dtype (2.2e-15 in float64, 1.2e-6 in float32), which no step-size controller can meet.

    Example:
        >>> import warnings
        >>> with warnings.catch_warnings():
        ...     warnings.simplefilter("error", jb.ToleranceWarning)   # make it an error
        ...     jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 1.0, rtol=1e-16)
        Traceback (most recent call last):
        ...
        jaxboom._options.ToleranceWarning: simulate_fast: rtol=1e-16 is below what float64 resolves ...
    """


class Integrator(NamedTuple):
    """How a flight is integrated: method, tolerances, first step and step limit.

    Every field may be left ``None`` for the entry point's default (see the table in
    ``docs/api_conventions.md``); an entry point that receives both ``integrator=`` and a
    loose keyword such as ``rtol=`` raises ``ValueError``.

    Attributes:
        method: the fused engine's method (``"kencarp4"``, ``"dopri5"``, ...; see
            :func:`jaxboom.simulate_fast`), or for :func:`jaxboom.simulate` a diffrax solver
            name (``"tsit5"``, ``"dopri5"``, ``"dopri8"``, ``"kvaerno5"``). ``None``: the
            entry point's default.
        rtol: relative tolerance of the step-size controller (``None``: 1e-6 in float64,
            1e-5 in float32).
        atol: absolute tolerance, in the units of the state (``None``: 1e-9 dimensionless
            or 1e-6 in SI units in float64; 1e-6 / 1e-4 in float32).
        dt0: first step (``None``: chosen by the integrator).
        max_steps: step limit (default 200,000); a flight that reaches it ends with
            ``Status.MAX_STEPS``.

    Example:
        >>> import jaxboom as jb
        >>> jb.Integrator(rtol=1e-8, atol=1e-10).rtol
        1e-08
        >>> opts = jb.Integrator(method="kencarp4", rtol=1e-6, atol=1e-9)   # the float64 defaults, bundled
        >>> traj = jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 1000.0, ts=jnp.linspace(0.0, 1000.0, 501),
        ...                         integrator=opts)
        >>> traj.messages()
        'reached t1'
    """

    method: str | None = None
    rtol: float | None = None
    atol: float | None = None
    dt0: float | None = None
    max_steps: int = DEFAULT_MAX_STEPS


def float_dtype() -> np.dtype:
    """The float dtype new JAX arrays get now (float64 when x64 is enabled, else float32)."""
    return np.dtype(jnp.result_type(float))


def default_tolerances(dtype=None, units: str = "dimensionless") -> tuple[float, float]:
    """``(rtol, atol)`` defaults for ``dtype`` (default: the current JAX float dtype).

    Args:
        dtype: ``float64`` or ``float32`` (anything ``numpy.dtype`` accepts); ``None`` for
            the dtype JAX gives new arrays now.
        units: ``"dimensionless"`` (the averaged and strip models, lengths in units of l) or
            ``"si"`` (the blade-element model: m, m/s, rad/s).

    Returns:
        tuple: ``(rtol, atol)``, the defaults an entry point uses when both are left ``None``.

    Raises:
        KeyError: ``units`` is neither ``"dimensionless"`` nor ``"si"``.

    Example:
        >>> jb.default_tolerances()   # float64 here (tests/conftest.py enables x64)
        (1e-06, 1e-09)
        >>> jb.default_tolerances("float32"), jb.default_tolerances("float64", units="si")
        ((1e-05, 1e-06), (1e-06, 1e-06))
    """
    dt = float_dtype() if dtype is None else np.dtype(dtype)
    key = ("float32" if dt.itemsize <= 4 else "float64", units)
    return _DEFAULTS[key]


def resolve_integrator(
    who: str,
    integrator: Integrator | None,
    *,
    loose: dict,
    dtype=None,
    units: str = "dimensionless",
    default_method: str | None = None,
) -> Integrator:
    """Merge ``integrator=`` and the loose keywords into one checked :class:`Integrator`.

    ``loose`` maps keyword names (``rtol``, ``atol``, ``method``, ``dt0``, ``max_steps``) to the
    values the caller passed (``None`` for not passed). Raises ``ValueError``/``TypeError``
    naming ``who`` and the argument; warns (:class:`ToleranceWarning`) when ``rtol`` is below
    the dtype's resolution.
    """
    given = {k: v for k, v in loose.items() if v is not None}
    if integrator is not None:
        if not isinstance(integrator, Integrator):
            raise TypeError(f"{who}: integrator must be a jaxboom.Integrator, got {type(integrator).__name__}")
        if given:
            raise ValueError(
                f"{who}: give the integration settings either as integrator=Integrator(...) or as keywords, "
                f"not both (got integrator= and {', '.join(sorted(given))}=)"
            )
        opts = integrator
    else:
        opts = Integrator(**{k: v for k, v in given.items() if k in Integrator._fields})
    dt = float_dtype() if dtype is None else np.dtype(dtype)
    rtol0, atol0 = default_tolerances(dt, units)
    rtol = rtol0 if opts.rtol is None else opts.rtol
    atol = atol0 if opts.atol is None else opts.atol
    check_scalar(who, "rtol", rtol, lo=0.0, hi=1.0)
    check_scalar(who, "atol", atol, lo=0.0)
    ms = opts.max_steps
    if isinstance(ms, bool) or not (isinstance(ms, (int, np.integer)) and ms >= 1):
        raise ValueError(f"{who}: max_steps must be a positive integer, got {ms!r}")
    if opts.dt0 is not None:
        check_scalar(who, "dt0", opts.dt0, lo=0.0)
    method = default_method if opts.method is None else opts.method
    if method is not None and not isinstance(method, str):
        raise TypeError(f"{who}: method must be a string, got {type(method).__name__}")
    eps = float(np.finfo(dt).eps)
    if isinstance(rtol, (int, float, np.floating)) and float(rtol) < 10 * eps:
        warnings.warn(
            f"{who}: rtol={float(rtol):g} is below what {dt.name} resolves (10 eps = {10 * eps:.2g}); "
            f"the step-size controller cannot meet it. Use rtol >= {10 * eps:.2g}"
            + (" or enable float64 (jax.config.update('jax_enable_x64', True))" if dt.itemsize <= 4 else ""),
            ToleranceWarning,
            stacklevel=3,
        )
    return Integrator(method=method, rtol=rtol, atol=atol, dt0=opts.dt0, max_steps=int(ms))


def check_devices(who: str, devices) -> int:
    """``devices`` as a count of local JAX devices: ``None`` means all; else an integer in [1, n]."""
    n = len(jax.devices())
    if devices is None:
        return n
    if isinstance(devices, bool) or not (isinstance(devices, (int, np.integer)) and 1 <= devices <= n):
        raise ValueError(
            f"{who}: devices must be None (all {n} local devices) or an integer in [1, {n}], got {devices!r}"
        )
    return int(devices)
