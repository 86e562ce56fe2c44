"""Full-circle section polars: tabulated cl, cd, cm over alpha in [-180, 180] degrees.

A :class:`Polar` holds three tables, each on its own angle grid (radians, strictly
increasing, covering [-pi, pi]), and evaluates them by linear interpolation (``jnp.interp``:
differentiable in alpha and in the table values, so a fit or a design can move them). Reverse
flow (|alpha| > 90 deg, the retreating blade of a boomerang) is part of the table.

The NACA 0012 tables shipped in ``jaxboom/data/polars`` are at Re = 50,000, transcribed from
the public repository davidedisantis/SmartBoomerangRepo (``Cl.csv``, ``Cd.csv``, ``Cm.csv``);
see ``jaxboom/data/README.md``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._checks import check_field

__all__ = ["Polar", "naca0012"]

DATA = Path(__file__).parent / "data"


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
    :meth:`scaled`. Calling the polar interpolates linearly (``jnp.interp``), so it is
    differentiable in alpha and in the table values.

    Attributes:
        alpha_cl: angle grid of ``cl``, rad, strictly increasing, covering [-pi, pi].
        cl: lift coefficient at ``alpha_cl``.
        alpha_cd: angle grid of ``cd``, rad.
        cd: drag coefficient at ``alpha_cd``.
        alpha_cm: angle grid of ``cm``, rad.
        cm: pitching-moment coefficient at ``alpha_cm`` (about the aerodynamic centre, nose up +).

    Raises:
        ValueError: a table that is not finite, not strictly increasing in angle, of mismatched
            lengths, or short of the full circle (the message names the table).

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

    def __check_init__(self):
        for name in ("cl", "cd", "cm"):
            a, v = getattr(self, "alpha_" + name), getattr(self, name)
            try:
                a, v = np.asarray(a, float), np.asarray(v, float)
            except Exception:  # traced leaves: nothing to check
                return
            _check_grid(name, a, v)

    @classmethod
    def from_csv(cls, cl, cd, cm, *, cl_scale=1.0, cd_scale=1.0, cm_scale=1.0) -> Polar:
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
        return cls(**tabs)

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
        return Polar(self.alpha_cl, cl * self.cl, self.alpha_cd, cd * self.cd, self.alpha_cm, cm * self.cm)

    def __call__(self, alpha) -> tuple[Array, Array, Array]:
        """(cl, cd, cm) at ``alpha`` (radians, any shape, in [-pi, pi]).

        Args:
            alpha: angle(s) of attack, rad.

        Returns:
            tuple: three arrays of the shape of ``alpha``.
        """
        return (
            jnp.interp(alpha, self.alpha_cl, self.cl),
            jnp.interp(alpha, self.alpha_cd, self.cd),
            jnp.interp(alpha, self.alpha_cm, self.cm),
        )


def naca0012(cl_scale=1.0, cd_scale=1.0, cm_scale=1.0) -> Polar:
    """NACA 0012 at Re = 50,000 over the full circle (SmartBoomerangRepo's tables), scaled.

    The tables ship in ``jaxboom/data/polars`` (sources in ``jaxboom/data/README.md``); it is
    the default polar of :meth:`jaxboom.Boomerang.from_blades`.

    Args:
        cl_scale: factor on the lift coefficients.
        cd_scale: factor on the drag coefficients.
        cm_scale: factor on the moment coefficients.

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
    )
