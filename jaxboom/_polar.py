"""Full-circle section polars: tabulated cl, cd, cm over alpha in [-180, 180] degrees.

A :class:`Polar` holds three tables, each on its own angle grid (radians, strictly
increasing, covering [-pi, pi]), and evaluates them by interpolation, differentiable in alpha
and in the table values (so a fit or a design can move them). Reverse flow (|alpha| > 90 deg,
the retreating blade of a boomerang) is part of the table. Two interpolations:

- ``"linear"`` (default; ``jnp.interp``'s values, as SmartBoomerangRepo): continuous, with a kink at
  every table point, so the loads are only piecewise smooth in the state.
- ``"smooth"``: C2 and periodic, through the same table points: on each interval the quintic
  Hermite polynomial that matches, at both ends, the value and the first and second
  derivatives of the parabola through the point and its two neighbours (the neighbours wrap
  around +-180 deg). It needs a table whose ends are at -180 and +180 deg with equal values,
  which the full-circle tables here have. With it the loads, and so any objective of a flight,
  are twice continuously differentiable, as Newton-type solvers assume.

What the smooth table does not do (measured, ``docs/blade_element.md``): make forward-mode
derivatives of whole flights converge faster with the tolerance. What slows them is the
tables' sharp features (stall, reverse flow), which any interpolant through the points keeps.

The NACA 0012 tables shipped in ``jaxboom/data/polars`` are at Re = 50,000, transcribed from
the public repository davidedisantis/SmartBoomerangRepo (``Cl.csv``, ``Cd.csv``, ``Cm.csv``);
see ``jaxboom/data/README.md``.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._checks import check_field

__all__ = ["Polar", "naca0012", "INTERPOLATIONS"]

DATA = Path(__file__).parent / "data"
INTERPOLATIONS = ("linear", "smooth")


def _read_table(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text CSV file ({exc.reason})") from None
    if not rows:
        raise ValueError(f"{path}: empty file (needs a header 'alpha_deg,<coefficient>' and rows)")
    header, body = rows[0], rows[1:]
    if len(header) < 2 or header[0].strip() != "alpha_deg":
        raise ValueError(f"{path}: the first column must be 'alpha_deg', got header {header}")
    if not body or any(len(r) < 2 for r in body):
        raise ValueError(f"{path}: needs rows of an angle and a value")
    try:
        a = np.array([[float(x) for x in r[:2]] for r in body])
    except ValueError as exc:
        raise ValueError(f"{path}: non-numeric entry ({exc})") from None
    return a[:, 0], a[:, 1]


def _check_periodic(name: str, alpha: np.ndarray, value: np.ndarray) -> None:
    if abs(alpha[0] + math.pi) > 1e-9 or abs(alpha[-1] - math.pi) > 1e-9:
        raise ValueError(
            f"Polar.{name}: interpolation='smooth' needs a table from exactly -180 to +180 deg, got "
            f"[{math.degrees(alpha[0]):.6f}, {math.degrees(alpha[-1]):.6f}]"
        )
    if abs(value[0] - value[-1]) > 1e-12 * (1 + abs(value[0])):
        raise ValueError(
            f"Polar.{name}: interpolation='smooth' needs equal values at -180 and +180 deg (the same angle), "
            f"got {value[0]!r} and {value[-1]!r}"
        )
    if alpha.size < 3:
        raise ValueError(f"Polar.{name}: interpolation='smooth' needs at least 3 table points")


def _interval(x, a):
    """The index i in [0, len(x) - 2] of the table interval [x_i, x_i+1) that holds each ``a``
    (the end intervals take what lies beyond them), by comparing ``a`` with every interior node.

    The same index as ``jnp.searchsorted(x, a, side="right") - 1``, clipped; but no loop: the
    default search is a ``log2(len(x))``-step loop per call, and a blade-element flight calls it
    three times per inflow iteration per stage. For tables of a few dozen to a few hundred points
    the comparisons are cheaper to run and much cheaper to compile.
    """
    a = jnp.asarray(a)
    return jnp.sum(a[..., None] >= x[1:-1], axis=-1, dtype=jnp.int32)


def _linear_interp(a, x, y):
    """``jnp.interp(a, x, y)`` (piecewise linear, constant beyond the ends) on :func:`_interval`."""
    i = _interval(x, a)
    x0, x1, y0 = x[i], x[i + 1], y[i]
    t = jnp.clip((a - x0) / (x1 - x0), 0.0, 1.0)
    return y0 + t * (y[i + 1] - y0)


def _smooth_interp(a, x, y):
    """C2 periodic quintic Hermite interpolation of the table (x, y) at a (see the module docstring).

    Node derivatives: those of the parabola through the node and its neighbours, with
    hl, hr the intervals and dl, dr the slopes to the left and right,
    y' = (hr dl + hl dr) / (hl + hr) and y'' = 2 (dr - dl) / (hl + hr). Node 0 (-pi) and the
    last node (+pi) are one point: their neighbours wrap around.
    """
    h = jnp.diff(x)
    d = jnp.diff(y) / h
    hl, dl = jnp.concatenate([h[-1:], h]), jnp.concatenate([d[-1:], d])
    hr, dr = jnp.concatenate([h, h[:1]]), jnp.concatenate([d, d[:1]])
    m1 = (hr * dl + hl * dr) / (hl + hr)
    m2 = 2.0 * (dr - dl) / (hl + hr)
    i = _interval(x, a)
    hi = h[i]
    t = (a - x[i]) / hi
    t2 = t * t
    t3 = t2 * t
    t4 = t3 * t
    t5 = t4 * t
    b0 = 1 - 10 * t3 + 15 * t4 - 6 * t5  # value at the left end
    b1 = t - 6 * t3 + 8 * t4 - 3 * t5  # first derivative, left
    b2 = 0.5 * (t2 - 3 * t3 + 3 * t4 - t5)  # second derivative, left
    c0 = 10 * t3 - 15 * t4 + 6 * t5  # value, right
    c1 = -4 * t3 + 7 * t4 - 3 * t5  # first derivative, right
    c2 = 0.5 * (t3 - 2 * t4 + t5)  # second derivative, right
    return b0 * y[i] + c0 * y[i + 1] + hi * (b1 * m1[i] + c1 * m1[i + 1]) + hi * hi * (b2 * m2[i] + c2 * m2[i + 1])


def _check_grid(name: str, alpha: np.ndarray, value: np.ndarray) -> None:
    if alpha.ndim != 1 or alpha.shape != value.shape or alpha.size < 2:
        raise ValueError(f"Polar.{name}: need matching 1-D angle and value arrays of length >= 2")
    if not (np.all(np.isfinite(alpha)) and np.all(np.isfinite(value))):
        raise ValueError(f"Polar.{name}: the table must be finite")
    if np.any(np.diff(alpha) <= 0):
        raise ValueError(f"Polar.{name}: the angles must be strictly increasing")
    if alpha[0] > -math.pi + 1e-9 or alpha[-1] < math.pi - 1e-9:
        raise ValueError(
            f"Polar.{name}: the table must cover the full circle [-180, 180] deg, "
            f"got [{math.degrees(alpha[0]):.2f}, {math.degrees(alpha[-1]):.2f}]"
        )


class Polar(eqx.Module):
    """Section coefficients cl(alpha), cd(alpha), cm(alpha) (cm about the aerodynamic centre, nose up +).

    Angles in radians. Build with :meth:`from_csv` or :func:`naca0012`; scale with
    :meth:`scaled`. Calling the polar interpolates (``interpolation``: ``"linear"`` or the C2
    ``"smooth"``, see :mod:`jaxboom._polar`), differentiably in alpha and in the table values.

    Attributes:
        alpha_cl: angle grid of ``cl``, rad, strictly increasing, covering [-pi, pi].
        cl: lift coefficient at ``alpha_cl``.
        alpha_cd: angle grid of ``cd``, rad.
        cd: drag coefficient at ``alpha_cd``.
        alpha_cm: angle grid of ``cm``, rad.
        cm: pitching-moment coefficient at ``alpha_cm`` (about the aerodynamic centre, nose up +).
        interpolation: ``"linear"`` (default) or ``"smooth"`` (static).

    Raises:
        ValueError: a table that is not finite, not strictly increasing in angle, of mismatched
            lengths, or short of the full circle (the message names the table); an unknown
            ``interpolation``; for ``"smooth"``, a table whose ends are not -180 and +180 deg
            with equal values.

    Example:
        >>> polar = jb.naca0012()
        >>> cl, cd, cm = polar(jnp.radians(5.0))
        >>> round(float(cl), 4), round(float(cd), 4)
        (0.8667, 0.0204)
        >>> round(float(jax.grad(lambda a: polar(a)[0])(jnp.radians(5.0))), 3)   # dcl/dalpha, 1/rad
        0.908
    """

    alpha_cl: Float[Array, " k1"]
    cl: Float[Array, " k1"]
    alpha_cd: Float[Array, " k2"]
    cd: Float[Array, " k2"]
    alpha_cm: Float[Array, " k3"]
    cm: Float[Array, " k3"]
    interpolation: str = eqx.field(static=True, default="linear")

    def __check_init__(self):
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"Polar.interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        for name in ("cl", "cd", "cm"):
            a, v = getattr(self, "alpha_" + name), getattr(self, name)
            try:
                a, v = np.asarray(a, float), np.asarray(v, float)
            except Exception:  # traced leaves: nothing to check
                return
            _check_grid(name, a, v)
            if self.interpolation == "smooth":
                _check_periodic(name, a, v)

    @classmethod
    def from_csv(cls, cl, cd, cm, *, cl_scale=1.0, cd_scale=1.0, cm_scale=1.0, interpolation="linear") -> Polar:
        """Tables from CSV files with columns ``alpha_deg`` and the coefficient (any angle grid).

        Angles outside [-180, 180] are not allowed; a table that stops short of either end is
        refused (the model needs the full circle).

        Args:
            cl: path of the lift table (header ``alpha_deg, cl``; ``#`` lines are comments).
            cd: path of the drag table.
            cm: path of the moment table.
            cl_scale: factor on the lift coefficients.
            cd_scale: factor on the drag coefficients.
            cm_scale: factor on the moment coefficients.
            interpolation: ``"linear"`` or ``"smooth"``.

        Returns:
            Polar: the tables, angles converted to radians.

        Raises:
            ValueError: a bad header, a non-numeric entry, or a table that fails the checks
                of :class:`Polar`.
            FileNotFoundError: a missing file.
        """
        tabs = {}
        for name, path, scale in (("cl", cl, cl_scale), ("cd", cd, cd_scale), ("cm", cm, cm_scale)):
            check_field("Polar", name + "_scale", scale)
            a, v = _read_table(Path(path))
            try:
                _check_grid(name, np.radians(a), v)
            except ValueError as exc:
                raise ValueError(f"{path}: {exc}") from None
            tabs["alpha_" + name] = jnp.asarray(np.radians(a))
            tabs[name] = jnp.asarray(scale * v)
        return cls(**tabs, interpolation=interpolation)

    def scaled(self, cl=1.0, cd=1.0, cm=1.0) -> Polar:
        """The same polar with each coefficient table multiplied by a factor.

        Args:
            cl: factor on cl.
            cd: factor on cd.
            cm: factor on cm.

        Returns:
            Polar: the scaled copy (factors may be traced: a fit can move them).

        Example:
            >>> round(float(jb.naca0012().scaled(cl=1.1)(jnp.radians(5.0))[0]), 4)
            0.9534
        """
        return Polar(
            self.alpha_cl, cl * self.cl, self.alpha_cd, cd * self.cd, self.alpha_cm, cm * self.cm, self.interpolation
        )

    def with_interpolation(self, interpolation: str) -> Polar:
        """The same tables with another interpolation (``"linear"`` or ``"smooth"``).

        Example:
            >>> linear = jb.naca0012()
            >>> smooth = linear.with_interpolation("smooth")
            >>> a = linear.alpha_cl[12]   # a table point: both go through it
            >>> bool(jnp.allclose(smooth(a)[0], linear(a)[0]))
            True
            >>> round(float(smooth(jnp.radians(5.0))[0]), 4), round(float(linear(jnp.radians(5.0))[0]), 4)
            (0.884, 0.8667)
        """
        return dataclasses.replace(self, interpolation=interpolation)

    def __call__(self, alpha) -> tuple[Array, Array, Array]:
        """(cl, cd, cm) at ``alpha`` (radians, any shape, in [-pi, pi]).

        Args:
            alpha: angle(s) of attack, rad.

        Returns:
            tuple: three arrays of the shape of ``alpha``.
        """
        interp = _linear_interp if self.interpolation == "linear" else _smooth_interp
        return (
            interp(alpha, self.alpha_cl, self.cl),
            interp(alpha, self.alpha_cd, self.cd),
            interp(alpha, self.alpha_cm, self.cm),
        )


def naca0012(cl_scale=1.0, cd_scale=1.0, cm_scale=1.0, interpolation="linear") -> Polar:
    """NACA 0012 at Re = 50,000 over the full circle (SmartBoomerangRepo's tables), scaled.

    The tables ship in ``jaxboom/data/polars`` (sources in ``jaxboom/data/README.md``); it is
    the default polar of :meth:`jaxboom.Boomerang.from_blades`.

    Args:
        cl_scale: factor on the lift coefficients.
        cd_scale: factor on the drag coefficients.
        cm_scale: factor on the moment coefficients.
        interpolation: ``"linear"`` (default) or ``"smooth"`` (C2, for accurate derivatives).

    Returns:
        Polar: the full-circle tables.

    Example:
        >>> polar = jb.naca0012()
        >>> polar.cl.shape, polar.cd.shape
        ((22,), (94,))
        >>> round(float(jb.naca0012(cd_scale=2.0)(0.0)[1] / polar(0.0)[1]), 6)   # twice the drag
        2.0
    """
    d = DATA / "polars"
    return Polar.from_csv(
        d / "naca0012_re50k_cl.csv",
        d / "naca0012_re50k_cd.csv",
        d / "naca0012_re50k_cm.csv",
        cl_scale=cl_scale,
        cd_scale=cd_scale,
        cm_scale=cm_scale,
        interpolation=interpolation,
    )
