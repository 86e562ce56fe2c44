"""The front door of the fused engine: :func:`simulate_fast`.

The engine itself (tableaus, loop, saves, events, metrics) is :mod:`jaxboom._engine`. This
module validates the inputs, calls the compiled solve and builds a :class:`~jaxboom.Trajectory`.

**Methods.**

- ``"kencarp4"`` (default): Kennedy & Carpenter's ARK4(3)6L[2]SA additive Runge-Kutta (diffrax's
  ``KenCarp4`` tableau) as an IMEX split, with the gyroscopic part J Omega3 of (omega1, omega2)
  frozen per step and taken implicitly (a closed-form 2x2 solve). The nutation mode (omega1,
  omega2 oscillating at about J Omega3, eigenvalues near -0.2 +- 3i on the paper's flight) then
  no longer bounds the step, which is set by accuracy alone.
- ``"dopri5"``: diffrax's Dormand-Prince 5(4), explicit; on this problem its step is bounded
  by stability (h |lambda| inside the stability region) whatever the tolerance.

**Derivatives.** Forward mode (``jax.jvp``, ``jax.jacfwd``) differentiates the discrete
solution with the accepted step sizes held fixed: the derivative of the numerical flight,
accurate to the tolerance, at the final state, the saved states and the metrics. By default
(``derivatives="ind"``) it is computed by internal numerical differentiation: the flight and
one perturbed copy per tangent fly as one group of lanes on the flight's own steps
(:mod:`jaxboom._engine._flight`); ``derivatives="ad"`` carries the tangents through the loop
with ``jax.jvp``. Reverse mode is not available through the while loop; use
:func:`jaxboom.simulate` for it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import check_scalar, is_concrete, real_array
from ._engine import DERIVATIVES, METHODS, Config, solve
from ._engine._layout import state_of
from ._metrics import FlightMetrics
from ._options import Integrator, check_devices, resolve_integrator
from ._params import Params
from ._simulate import Trajectory, check_span
from ._state import State
from .models import needs_gamma, resolve

__all__ = ["simulate_fast", "METHODS", "SAVE_MODES"]

SAVE_MODES = ("clip", "dense")


def _leading(x, core: int) -> tuple:
    s = np.shape(x)
    return s[: len(s) - core]


def batch_size(who: str, params: Params, state0: State, extra: dict | None = None) -> tuple[int, bool]:
    """(B, batched): the common leading batch size of the fields (1, False when none is batched).

    Each field is unbatched (a scalar; ``q`` of shape (4,)) or has one leading axis of length
    B. ``extra`` maps more names to (value, core dims). Anything else raises ``ValueError``.
    """
    shapes = {f"params.{f}": _leading(getattr(params, f), 0) for f in Params.fields()}
    shapes |= {f"state0.{f}": _leading(getattr(state0, f), 0) for f in State.fields() if f != "q"}
    shapes["state0.q"] = _leading(state0.q, 1)
    if state0.gamma is not None:
        shapes["state0.gamma"] = _leading(state0.gamma, 0)
    for name, (v, core) in (extra or {}).items():
        shapes[name] = _leading(v, core)
    bad = {k: v for k, v in shapes.items() if len(v) > 1}
    if bad:
        raise ValueError(f"{who}: fields may have at most one leading batch axis, got {bad}")
    sizes = {v[0] for v in shapes.values() if v}
    if len(sizes) > 1:
        batched = {k: v for k, v in shapes.items() if v}
        raise ValueError(f"{who}: batched fields disagree on the batch size: {batched}")
    return (sizes.pop(), True) if sizes else (1, False)


def check_ts(who: str, ts, t0, t1, n: int, allow_per_flight: bool = True):
    """Non-empty, finite, non-decreasing save times in [t0, t1]: (n_save,) or (n, n_save)."""
    if not is_concrete(ts):
        return
    a = real_array(who, "ts", ts)
    ok_shape = a.ndim == 1 or (allow_per_flight and a.ndim == 2 and a.shape[0] == n)
    if not ok_shape or a.size == 0:
        want = "(n_save,)" + (f" or ({n}, n_save)" if allow_per_flight else "")
        raise ValueError(f"{who}: ts must be a non-empty array of shape {want}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{who}: ts must be finite")
    if np.any(np.diff(a, axis=-1) < 0):
        raise ValueError(f"{who}: ts must be non-decreasing")
    if is_concrete(t0) and is_concrete(t1) and (a.min() < float(t0) or a.max() > float(t1)):
        raise ValueError(f"{who}: ts must lie in [t0, t1] = [{float(t0)}, {float(t1)}], got [{a.min()}, {a.max()}]")


def check_wind(who: str, wind, n: int):
    if wind is None or not is_concrete(wind):
        return
    try:
        w = real_array(who, "wind", wind)
    except (TypeError, ValueError):
        w = np.zeros(0)
    if w.shape not in ((3,), (n, 3)):
        raise ValueError(f"{who}: wind must be 3 numbers (W_X, W_Y, W_Z) or shape ({n}, 3), got {wind!r}")
    if not np.all(np.isfinite(w)):
        raise ValueError(f"{who}: wind must be finite, got {wind!r}")


def check_flag(where: str, name: str, value) -> None:
    """A switch must be a bool (numpy's included): a string or a number is a mistake, not a choice."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{where}: {name} must be True or False, got {value!r}")


def check_derivatives(where: str, derivatives) -> None:
    if not (isinstance(derivatives, str) and derivatives in DERIVATIVES):
        raise ValueError(f"{where}: derivatives must be one of {DERIVATIVES}, got {derivatives!r}")


def _check(params, state0, t1, t0, method, rtol, atol, lanes, devices, max_steps, model, save, u_min):
    if not isinstance(params, Params):
        raise TypeError(f"params must be a jaxboom.Params, got {type(params).__name__}")
    if not isinstance(state0, State):
        raise TypeError(f"state0 must be a jaxboom.State, got {type(state0).__name__}")
    if method not in METHODS:
        raise ValueError(f"simulate_fast: method must be one of {METHODS}, got {method!r}")
    if save not in SAVE_MODES:
        raise ValueError(f"simulate_fast: save must be one of {SAVE_MODES}, got {save!r}")
    resolved = resolve(model)
    if state0.gamma is not None and not needs_gamma(resolved):
        raise ValueError("simulate_fast: this model has no blade angle; state0.gamma must be None")
    check_span("simulate_fast", t0, t1, rtol, atol)
    check_scalar("simulate_fast", "u_min", u_min, lo=0.0, lo_open=False)
    for name, v in (("lanes", lanes), ("max_steps", max_steps)):
        if isinstance(v, bool) or not (isinstance(v, (int, np.integer)) and v >= 1):
            raise ValueError(f"simulate_fast: {name} must be a positive integer, got {v!r}")
    check_devices("simulate_fast", devices)
    state0.validate()
    return resolved


def tol_factor_array(who: str, tol_factor, n: int):
    """``tol_factor`` (None, a scalar or (n,)) checked and as an array: always an array, so that
    calls with and without a factor, or with another one, share one compilation."""
    if tol_factor is not None:
        if np.ndim(tol_factor) not in (0, 1) or (np.ndim(tol_factor) == 1 and np.shape(tol_factor)[0] != n):
            shape = np.shape(tol_factor)
            raise ValueError(f"{who}: tol_factor must be a scalar or have shape ({n},), got {shape}")
        if is_concrete(tol_factor) and not np.all(np.isfinite(tol_factor) & (np.asarray(tol_factor) > 0)):
            raise ValueError(f"{who}: tol_factor must be finite and > 0")
    return jnp.asarray(1.0 if tol_factor is None else tol_factor, jnp.result_type(float))


def simulate_fast(
    params: Params,
    state0: State,
    t1: float,
    *,
    ts=None,
    model="averaged",
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    t0: float = 0.0,
    dt0=None,
    lanes: int = 384,
    devices: int | None = None,
    max_steps: int | None = None,
    stop_at_ground: bool = True,
    u_min: float = 1e-2,
    wind=None,
    save: str = "clip",
    metrics: bool = False,
    integrator: Integrator | None = None,
    derivatives: str = "ind",
    tol_factor=None,
    control_tangents: bool = False,
) -> Trajectory:
    """Fly one boomerang or a batch with the fused engine (see :mod:`jaxboom._engine`).

    ``params`` and ``state0`` fields are scalars or share one leading batch axis of length B
    (unbatched fields broadcast). Returns a :class:`Trajectory` like :func:`jaxboom.simulate`:
    ``ts``, ``state`` (at ``ts``; ``inf`` after the flight ended), ``final``, ``t_end``,
    ``status``, ``n_steps`` (accepted steps) and, with ``metrics=True``, ``metrics``
    (:class:`~jaxboom.FlightMetrics`). Leaves have the leading axis B when the input is
    batched. Pure JAX: works under ``jax.jit`` and forward-mode ``jax.jvp``/``jax.jacfwd``
    (not reverse mode); an eager call reuses the compilation of an earlier one with the same
    shapes and settings.

    Accuracy and cost measured on the paper's flight with 5% perturbed parameters to tau = 1000
    (``BENCHMARKS.md``), max relative final-position error against a Dopri8 1e-12 reference:

    | method   | rtol / atol | steps     | max rel. error             |
    |----------|-------------|-----------|----------------------------|
    | kencarp4 | 3e-5 / 3e-8 | 505-624   | 1e-7 (fastest within 1e-6) |
    | kencarp4 | 1e-6 / 1e-9 | 1430-1570 | 8e-9                       |
    | dopri5   | 1e-6 / 1e-9 | 1080-1270 | 4e-11 (stability-bound)    |

    KenCarp4 treats the gyroscopic part of the nutation (the J Omega3 terms of domega1/dtau
    and domega2/dtau) implicitly, so its step is set by accuracy, not by the stability limit
    that holds explicit methods to h of about 1.

    Args:
        params: the boomerangs' :class:`Params` (fields scalars or (B,)).
        state0: their initial :class:`State` (fields scalars or (B,), ``q`` (4,) or (B, 4)).
        t1: final time tau (> t0).
        t0: initial time (default 0).
        ts: save times, (n_save,) for every flight or (B, n_save) per flight, non-decreasing
            in [t0, t1]; None keeps the final state only.
        model: any model of :func:`jaxboom.simulate`: ``"averaged"``, ``"printed"``,
            ``"strip"``, ``"blade"``, a :class:`jaxboom.models.LoadsModel` (``Averaged(n)``,
            ``Strip(law=...)``, ``Blade(...)``) or a callable ``rhs(t, state, params)``.
        method: ``"kencarp4"`` (IMEX, the default; loosen the tolerances to profit, see
            above) or ``"dopri5"`` (explicit).
        rtol: relative tolerance of the RMS error norm over the model components (default
            1e-6 in float64, 1e-5 in float32: :class:`jaxboom.Integrator`).
        atol: absolute tolerance (default 1e-9 in float64, 1e-6 in float32).
        dt0: first step (default: Hairer's estimate per flight).
        lanes: flights advanced together per loop iteration (per device); pending flights
            refill lanes as flights end. 256-512 keeps the working set in cache (384: the
            fastest for the averaged model on this 2-core machine, BENCHMARKS.md).
        devices: spread the batch over this many local JAX devices (CPU cores exposed with
            ``XLA_FLAGS=--xla_force_host_platform_device_count=N``), one independent loop
            each (default ``None``: all local devices).
        max_steps: step limit per flight (default 200,000; then ``Status.MAX_STEPS``).
        stop_at_ground: stop at X1 = 0 (``Status.GROUND``), as in :func:`jaxboom.simulate`.
        u_min: stop with ``Status.STALLED`` when u drops below this.
        wind: steady uniform wind (W_X, W_Y, W_Z) in units of V0, shape (3,) or (B, 3), as in
            :func:`jaxboom.simulate`.
        save: ``"clip"`` (steps end on the save times: saved states are as accurate as the
            final one) or ``"dense"`` (cubic Hermite interpolation inside the steps; fewer
            steps when saves are dense, less accurate: ``BENCHMARKS.md``).
        metrics: accumulate :class:`~jaxboom.FlightMetrics` on the fly.
        integrator: the method, tolerances, first step and step limit as one
            :class:`jaxboom.Integrator` (instead of the loose keywords; not both).
        derivatives: how ``jax.jvp``/``jax.jacfwd`` differentiate the flight, always the
            derivative of the numerical flight with its steps held fixed: ``"ind"`` (default:
            internal numerical differentiation, the flight and one perturbed copy per tangent
            fly as one group of lanes on the flight's own steps; about one flight per tangent
            in a batch, next to nothing for one flight; within about 1e-6 of each column),
            ``"ind-central"`` (two copies per tangent, central differences, about 1e-8) or
            ``"ad"`` (``jax.jvp`` through the loop: exact, about 3 flights per tangent).
            Tangents of a model's own arrays always take ``"ad"`` (``docs/engine.md``).
        tol_factor: multiplies ``rtol`` and ``atol``: a positive scalar or (B,) per flight
            (default ``None``: 1). Unlike ``rtol``, an array and not a compilation setting:
            calls that differ only in it reuse one compilation, and it may be a traced value
            (``jb.fit`` runs its first iterations at 30 times its tolerances this way).
        control_tangents: ``True``: the step-size controller also watches the tangents of
            ``"ind"``/``"ind-central"`` (each perturbed lane's difference from the flight,
            divided by its perturbation, in the same error norm: as if the variational
            equations were flown with the flight), so that the derivatives' error follows the
            tolerance too. More steps where the tangents vary fastest; no effect on a flight
            flown without ``jax.jvp``/``jax.jacfwd``, or with ``"ad"`` (which the model's own
            arrays' tangents always take) (``docs/engine.md``).

    Returns:
        Trajectory: JAX arrays, with the leading axis B for a batched input; ``metrics`` is
        ``None`` unless ``metrics=True``.

    Raises:
        TypeError: ``params``/``state0`` of the wrong type.
        ValueError: an unknown method, model, save or derivatives mode; non-finite or out-of-range
            values; inconsistent batch sizes; bad ``ts`` or ``wind``; X1 <= 0 at launch with
            ``stop_at_ground``.

    Example:
        >>> import jaxboom as jb
        >>> tr = jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 1000.0, ts=jnp.linspace(0.0, 1000.0, 501))
        >>> tr.messages(), tr.position.shape
        ('reached t1', (501, 3))
        >>> p = jb.Params.paper().replace(cy1=jnp.linspace(4.0, 6.0, 64))   # a batch of 64
        >>> batch = jb.simulate_fast(p, jb.State.paper(), 1000.0, metrics=True)
        >>> batch.final.position.shape, batch.metrics.closest_distance.shape
        ((64, 3), (64,))
        >>> print(np.round(batch.metrics.max_height[:3], 2))   # accumulated in flight, units of l
        [262.06 263.21 264.35]
    """
    opts = resolve_integrator(
        "simulate_fast",
        integrator,
        loose=dict(method=method, rtol=rtol, atol=atol, dt0=dt0, max_steps=max_steps),
        default_method="kencarp4",
    )
    method, rtol, atol, dt0, max_steps = opts.method, opts.rtol, opts.atol, opts.dt0, opts.max_steps
    devices = check_devices("simulate_fast", devices)
    check_derivatives("simulate_fast", derivatives)
    check_flag("simulate_fast", "control_tangents", control_tangents)
    resolved = _check(params, state0, t1, t0, method, rtol, atol, lanes, devices, max_steps, model, save, u_min)
    extra = {}
    if wind is not None:
        extra["wind"] = (wind, 1)
    n, batched = batch_size("simulate_fast", params, state0, extra)
    check_wind("simulate_fast", wind, n)
    if ts is not None:
        check_ts("simulate_fast", ts, t0, t1, n)
        if np.ndim(ts) == 2:
            batched = True
    if stop_at_ground and is_concrete(state0.X1) and np.any(np.asarray(state0.X1) <= 0):
        raise ValueError("State.X1 must be > 0 when stop_at_ground=True (launch height)")
    if dt0 is not None:
        check_scalar("simulate_fast", "dt0", dt0, lo=0.0)
    has_gamma = needs_gamma(resolved)
    n_save = 0 if ts is None else int(np.shape(ts)[-1])
    cfg = Config(
        method=method,
        rtol=float(rtol),
        atol=float(atol),
        lanes=int(lanes),
        max_steps=int(max_steps),
        stop_at_ground=bool(stop_at_ground),
        u_min=float(u_min),
        has_gamma=has_gamma,
        save=save,
        n_save=n_save,
        metrics=bool(metrics),
        devices=int(devices),
        derivatives=derivatives,
        control_tangents=bool(control_tangents),
    )
    wind_a = jnp.zeros(3) if wind is None else jnp.asarray(wind)
    # times and the first step as arrays, not Python floats: a new t1 reuses the compilation
    ft = jnp.result_type(float)
    t0_a, t1_a = jnp.asarray(t0, ft), jnp.asarray(t1, ft)
    dt0_a = None if dt0 is None else jnp.asarray(dt0, ft)
    ts_a = None if ts is None else jnp.asarray(ts)
    tol_factor = tol_factor_array("simulate_fast", tol_factor, n)
    res = solve(resolved, params, state0, t0_a, t1_a, ts_a, wind_a, dt0_a, n, cfg, tol_factor)
    return _trajectory(res, ts, n, batched, has_gamma, cfg)


def metrics_of(m, closest_point) -> FlightMetrics:
    """The engine's running metrics as :class:`FlightMetrics` (``closest_point`` in the caller's axes)."""
    return FlightMetrics(
        t_turn=m.t_turn,
        far_distance=m.far,
        t_closest=m.t_closest,
        closest_distance=m.closest,
        closest_point=closest_point,
        max_height=m.top,
        t_max_height=m.t_top,
        max_range=m.max_range,
    )


def _trajectory(res, ts, n, batched, has_gamma, cfg) -> Trajectory:
    final = state_of(res["Y"], has_gamma)
    tf, status, steps = res["t"], res["status"], res["steps"]
    if cfg.n_save:
        saved = state_of(res["save"], has_gamma)  # leaves (n, n_save)
        save_ts = jnp.broadcast_to(jnp.asarray(ts, tf.dtype), (n, cfg.n_save))
    else:
        saved = jax.tree_util.tree_map(lambda a: a[:, None], final)
        saved = State(
            **{f: getattr(saved, f) for f in State.fields() if f != "q"},
            q=final.q[:, None, :],
            gamma=None if final.gamma is None else final.gamma[:, None],
        )
        save_ts = tf[:, None]
    metrics = None
    if cfg.metrics:
        m = res["metrics"]
        metrics = metrics_of(m, jnp.stack([m.cx, m.cy, m.cz], axis=-1))
    traj = Trajectory(ts=save_ts, state=saved, final=final, t_end=tf, status=status, n_steps=steps, metrics=metrics)
    if not batched:
        traj = jax.tree_util.tree_map(lambda a: a[0], traj)
    return traj
