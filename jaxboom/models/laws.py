"""Aerodynamic coefficient laws cx(alpha), cy(alpha) for the strip and blade models.

A law is an equinox Module called as ``law(alpha, params) -> (cx, cy)``; alpha in radians.
Laws read their coefficients from :class:`jaxboom.Params` (``cx0, cx1, cy1``) or, for
tabulated polars, from their own arrays, so ``jax.grad`` reaches whichever coefficients the
law uses.

- :class:`PaperLaw` (default): cx = cx0 + cx1 alpha^2, cy = cy1 alpha (Kuleshov 2010). Valid
  for small alpha only; with reverse flow alpha jumps by 2 pi across the retreating blade and
  the law is meaningless there.
- :class:`BoundedLaw`: cx = cx0 + cx1 sin^2 alpha, cy = cy1 sin alpha cos alpha. Equal to the
  paper's law up to O(alpha^4) in cx and O(alpha^3) in cy, bounded and pi-periodic in alpha, so it
  is continuous across the reverse-flow branch cut (a flat plate: no lift at 0 and 90 deg,
  maximum drag at 90 deg).
- :class:`TabulatedPolar`: measured (alpha, cx, cy) tables, interpolated by C^1 cubic Hermite
  splines (Catmull-Rom slopes); periodic over [-pi, pi) or clamped outside the table.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._checks import is_concrete
from .._polar import _interval

__all__ = ["CoefficientLaw", "PaperLaw", "BoundedLaw", "TabulatedPolar"]


class CoefficientLaw(eqx.Module):
    """Base class: ``__call__(alpha, params) -> (cx, cy)``.

    The strip and blade models call :meth:`from_velocity` with an element's in-plane air
    velocity (v2 along the chord line, v3 normal to the disc); its default forms
    alpha = beta - atan2(v3, v2) and calls the law. A law that is a function of sin(alpha) and
    cos(alpha) may override it to avoid the trigonometry (see :class:`BoundedLaw`).

    Subclass it (an equinox Module) for a law of your own; its leaves may be arrays, which
    ``jax.grad`` and :func:`jaxboom.fit` can then reach.

    Example:
        >>> class StallFree(jb.models.CoefficientLaw):   # cx = cx0, cy = cy1 sin(alpha)
        ...     def __call__(self, alpha, params):
        ...         return params.cx0 + 0.0 * alpha, params.cy1 * jnp.sin(alpha)
        >>> model = jb.models.Strip(law=StallFree(), n_wings=3)
        >>> p, s = jb.Params.paper(), jb.State.paper()
        >>> round(float(model.loads(p, s.u, s.phi, s.omega1, s.omega2, s.Omega3).f_zeta), 4)
        0.0119
    """

    def __call__(self, alpha, params):  # pragma: no cover - abstract
        raise NotImplementedError

    def from_velocity(self, v2, v3, vabs, params):
        """(cx, cy) of an element whose air velocity is (v2, v3), |v| = vabs.

        Args:
            v2: the element's air velocity along the chord line.
            v3: the element's air velocity normal to the disc.
            vabs: |v|.
            params: the :class:`~jaxboom.Params` (``beta`` sets the angle of attack).

        Returns:
            tuple: (cx, cy) at alpha = beta - atan2(v3, v2).
        """
        del vabs
        return self(params.beta - jnp.arctan2(v3, v2), params)


class PaperLaw(CoefficientLaw):
    """cx = cx0 + cx1 alpha^2, cy = cy1 alpha.

    The paper's law, the default of :class:`Strip` and :class:`Blade`: valid at small angles
    of attack only.

    Example:
        >>> cx, cy = jb.models.PaperLaw()(0.1, jb.Params.paper())   # alpha = 0.1 rad
        >>> round(float(cx), 6), round(float(cy), 6)
        (0.05, 0.5)
    """

    def __call__(self, alpha, params):
        return params.cx0 + params.cx1 * alpha * alpha, params.cy1 * alpha


class BoundedLaw(CoefficientLaw):
    """cx = cx0 + cx1 sin^2 alpha, cy = cy1 sin alpha cos alpha (valid at all angles).

    It agrees with :class:`PaperLaw` to second order at small alpha and stays bounded in
    reverse flow (|alpha| > 90 deg), where the retreating blade tips of real throws are: the
    presets fly with it.

    Example:
        >>> cx, cy = jb.models.BoundedLaw()(0.1, jb.Params.paper())
        >>> round(float(cx), 6), round(float(cy), 6)
        (0.049867, 0.496673)
    """

    def __call__(self, alpha, params):
        s, c = jnp.sin(alpha), jnp.cos(alpha)
        return params.cx0 + params.cx1 * s * s, params.cy1 * s * c

    def from_velocity(self, v2, v3, vabs, params):
        """Trig-free: with alpha = beta - theta, theta = atan2(v3, v2),

            |v| sin(alpha) = sin(beta) v2 - cos(beta) v3,   |v| cos(alpha) = cos(beta) v2 + sin(beta) v3,

        so cx and cy need 1 / |v|^2 only (no atan2, sin or cos per element). At |v| = 0 the law
        gives cx0 and 0 (the force, proportional to |v|, vanishes there anyway).
        """
        sb, cb = jnp.sin(params.beta), jnp.cos(params.beta)
        vs = sb * v2 - cb * v3
        vc = cb * v2 + sb * v3
        v2sq = vabs * vabs
        inv = 1.0 / jnp.where(v2sq > 0, v2sq, 1.0)
        return params.cx0 + params.cx1 * vs * vs * inv, params.cy1 * vs * vc * inv


def _hermite(x, xs, ys, slopes):
    i = _interval(xs, x)  # the table interval of x, without a search loop
    h = xs[i + 1] - xs[i]
    t = (x - xs[i]) / h
    t2, t3 = t * t, t * t * t
    return (
        (2 * t3 - 3 * t2 + 1) * ys[i]
        + (t3 - 2 * t2 + t) * h * slopes[i]
        + (-2 * t3 + 3 * t2) * ys[i + 1]
        + (t3 - t2) * h * slopes[i + 1]
    )


def _catmull_rom_slopes(xs, ys, periodic):
    if periodic:
        period = 2 * math.pi
        xp = jnp.concatenate([xs[-2:-1] - period, xs, xs[1:2] + period])
        yp = jnp.concatenate([ys[-2:-1], ys, ys[1:2]])
        return (yp[2:] - yp[:-2]) / (xp[2:] - xp[:-2])
    inner = (ys[2:] - ys[:-2]) / (xs[2:] - xs[:-2])
    first = (ys[1] - ys[0]) / (xs[1] - xs[0])
    last = (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])
    return jnp.concatenate([first[None], inner, last[None]])


class TabulatedPolar(CoefficientLaw):
    """Interpolated polar. ``alpha`` strictly increasing (rad), at least 4 points.

    ``periodic=True`` requires alpha[0] = -pi and alpha[-1] = pi with equal end values; angles
    are wrapped into [-pi, pi). Otherwise angles outside the table are clamped to its ends.
    ``cx`` and ``cy`` are array leaves: differentiate with respect to them for fitting.
    Between the points it is a cubic Hermite (Catmull-Rom) interpolant, smooth in alpha.

    Args:
        alpha: angles of attack, rad, strictly increasing, at least 4.
        cx: drag coefficients at ``alpha``.
        cy: lift coefficients at ``alpha``.
        periodic: wrap angles into [-pi, pi) (the table must run from -pi to pi).

    Raises:
        ValueError: tables of different lengths or fewer than 4 points, not finite, angles not
            strictly increasing, or a periodic table without matching ends (traced tables are
            not checked).

    Example:
        >>> a = jnp.linspace(-0.5, 0.5, 5)
        >>> law = jb.models.TabulatedPolar(a, 0.01 + 4 * a**2, 5 * a)
        >>> cx, cy = law(0.25, jb.Params.paper())   # a table point
        >>> round(float(cx), 6), round(float(cy), 6)
        (0.26, 1.25)
    """

    alpha: Float[Array, " n"]
    cx: Float[Array, " n"]
    cy: Float[Array, " n"]
    periodic: bool = eqx.field(static=True, default=False)

    def __init__(self, alpha: ArrayLike, cx: ArrayLike, cy: ArrayLike, periodic: bool = False):
        self.alpha, self.cx, self.cy = jnp.asarray(alpha), jnp.asarray(cx), jnp.asarray(cy)
        self.periodic = periodic
        if not all(is_concrete(v) for v in (alpha, cx, cy)):
            return  # traced tables (inside jit/grad) are not validated
        a, x, y = (np.asarray(v, dtype=float) for v in (alpha, cx, cy))
        if a.ndim != 1 or a.shape != x.shape or a.shape != y.shape or a.size < 4:
            raise ValueError(
                f"TabulatedPolar needs 1-D alpha, cx, cy of equal length >= 4, got {a.shape}, {x.shape}, {y.shape}"
            )
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError("TabulatedPolar tables must be finite")
        if np.any(np.diff(a) <= 0):
            raise ValueError("TabulatedPolar.alpha must be strictly increasing")
        if periodic:
            if abs(a[0] + math.pi) > 1e-12 or abs(a[-1] - math.pi) > 1e-12:
                raise ValueError("periodic TabulatedPolar needs alpha from -pi to pi")
            if abs(x[0] - x[-1]) > 1e-12 or abs(y[0] - y[-1]) > 1e-12:
                raise ValueError("periodic TabulatedPolar needs equal values at -pi and pi")

    @classmethod
    def from_law(cls, law: CoefficientLaw, params, n: int = 73) -> TabulatedPolar:
        """Tabulate another law over [-pi, pi] (periodic), e.g. to start a fit from it.

        Args:
            law: the law to tabulate.
            params: the :class:`~jaxboom.Params` it is evaluated with.
            n: number of table points (the last repeats the first).

        Returns:
            TabulatedPolar: periodic, on ``n`` equally spaced angles.

        Example:
            >>> tab = jb.models.TabulatedPolar.from_law(jb.models.PaperLaw(), jb.Params.paper(), n=9)
            >>> tab.alpha.shape
            (9,)
        """
        a = jnp.linspace(-math.pi, math.pi, n)
        cx, cy = law(a, params)
        cx = cx.at[-1].set(cx[0])
        cy = cy.at[-1].set(cy[0])
        return cls(np.asarray(a), np.asarray(cx), np.asarray(cy), periodic=True)

    def __call__(self, alpha, params):
        del params
        if self.periodic:
            alpha = jnp.mod(alpha + math.pi, 2 * math.pi) - math.pi
        else:
            alpha = jnp.clip(alpha, self.alpha[0], self.alpha[-1])
        out = []
        for ys in (self.cx, self.cy):
            slopes = _catmull_rom_slopes(self.alpha, ys, self.periodic)
            out.append(_hermite(alpha, self.alpha, ys, slopes))
        return out[0], out[1]
