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

__all__ = ["Polar", "naca0012"]

DATA = Path(__file__).parent / "data"


def _read_table(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    header, body = rows[0], rows[1:]
    if len(header) < 2 or header[0].strip() != "alpha_deg":
        raise ValueError(f"{path}: the first column must be 'alpha_deg', got header {header}")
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
    :meth:`scaled`.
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
        """
        tabs = {}
        for name, path, scale in (("cl", cl, cl_scale), ("cd", cd, cd_scale), ("cm", cm, cm_scale)):
            a, v = _read_table(Path(path))
            tabs["alpha_" + name] = jnp.asarray(np.radians(a))
            tabs[name] = jnp.asarray(scale * v)
        return cls(**tabs)

    def scaled(self, cl=1.0, cd=1.0, cm=1.0) -> Polar:
        return Polar(self.alpha_cl, cl * self.cl, self.alpha_cd, cd * self.cd, self.alpha_cm, cm * self.cm)

    def __call__(self, alpha) -> tuple[Array, Array, Array]:
        """(cl, cd, cm) at ``alpha`` (radians, any shape, in [-pi, pi])."""
        return (
            jnp.interp(alpha, self.alpha_cl, self.cl),
            jnp.interp(alpha, self.alpha_cd, self.cd),
            jnp.interp(alpha, self.alpha_cm, self.cm),
        )


def naca0012(cl_scale=1.0, cd_scale=1.0, cm_scale=1.0) -> Polar:
    """NACA 0012 at Re = 50,000 over the full circle (SmartBoomerangRepo's tables), scaled."""
    d = DATA / "polars"
    return Polar.from_csv(
        d / "naca0012_re50k_cl.csv",
        d / "naca0012_re50k_cd.csv",
        d / "naca0012_re50k_cm.csv",
        cl_scale=cl_scale,
        cd_scale=cd_scale,
        cm_scale=cm_scale,
    )
