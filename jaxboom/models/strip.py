"""Gamma-averaged strip theory by quadrature, without small-angle expansion (``model="strip"``).

The same physics as :mod:`jaxboom.models.averaged` before its second-order expansion: exact
angle of attack alpha = beta - atan2(v3, v2), exact |V_ef|, any coefficient law
(:mod:`jaxboom.models.laws`), N identical wings equally spaced. The loads are

    L = N * (1 / 2 pi) int_0^{2 pi} dg int_{1-eps}^{1} dx1  l(x1, g)

with l the element loads of :mod:`jaxboom.models._strip_theory`, evaluated by ``n_span``-point
Gauss-Legendre in x1 and the ``n_gamma``-point equispaced (trapezoidal) rule in g, which is
spectrally accurate for the periodic, analytic integrand (no reverse flow). Averaging the sum
of N wings at g + 2 pi k / N over g gives exactly N times the average of one wing, for any N.

Defaults (n_span=8, n_gamma=32) are converged for the paper's flight to about 1e-10 relative in
the loads (``tests/test_strip_blade.py::test_quadrature_convergence``). With reverse flow
(Omega3 (1 - eps) < u) the integrand has kinks where v2 changes sign: use
:class:`~jaxboom.models.laws.BoundedLaw` and more gamma points (convergence is then algebraic).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp

from .._params import Params
from .._rigid_body import Loads
from .._state import State
from ._base import LoadsModel
from ._strip_theory import element_loads, gauss_legendre_span
from .laws import CoefficientLaw, PaperLaw

__all__ = ["Strip", "loads", "rhs"]


def _check_orders(n_wings, n_span, n_gamma=None):
    if not (isinstance(n_wings, int) and n_wings >= 3):
        raise ValueError(f"n_wings must be an integer >= 3 (identical, equally spaced wings), got {n_wings!r}")
    if not (isinstance(n_span, int) and n_span >= 1):
        raise ValueError(f"n_span must be a positive integer, got {n_span!r}")
    if n_gamma is not None and not (isinstance(n_gamma, int) and n_gamma >= 4):
        raise ValueError(f"n_gamma must be an integer >= 4, got {n_gamma!r}")


class Strip(LoadsModel):
    """Strip-theory model with quadrature; an instance is a right-hand side ``(t, state, params)``.

    The loads of N identical, equally spaced wings by Gauss-Legendre quadrature over the span
    (``n_span`` points on x1 in [1 - eps, 1]) and the midpoint rule over the blade angle
    (``n_gamma`` points), with the exact angle of attack and |V_ef| of each element: no
    small-angle expansion, so it holds where the closed form does not (with
    :class:`BoundedLaw`, in the reverse flow of the retreating blades). ``model="strip"`` is
    ``Strip()``.

    Attributes:
        law: the coefficient law (:class:`PaperLaw`, :class:`BoundedLaw`, :class:`TabulatedPolar`).
        n_wings: N (>= 3; static).
        n_span: quadrature points along the span (>= 1; static).
        n_gamma: points over the blade angle (>= 4; static).

    Raises:
        ValueError: an order out of range.

    Example:
        >>> p, s = jb.Params.paper(), jb.State.paper()
        >>> L = jb.models.Strip().loads(p, s.u, s.phi, s.omega1, s.omega2, s.Omega3)
        >>> round(float(L.f_zeta), 6)   # the closed form's value at this state
        0.015844
        >>> jb.models.Strip(law=jb.models.BoundedLaw(), n_wings=3)   # the presets' model
        Strip(law=BoundedLaw(), n_wings=3)
    """

    law: CoefficientLaw = PaperLaw()
    n_wings: int = eqx.field(static=True, default=4)
    n_span: int = eqx.field(static=True, default=8)
    n_gamma: int = eqx.field(static=True, default=32)

    def __check_init__(self):
        _check_orders(self.n_wings, self.n_span, self.n_gamma)

    def loads(self, params: Params, u, phi, omega1, omega2, Omega3) -> Loads:
        """Gamma-averaged loads of the N wings (broadcasts over leading axes of the inputs)."""
        ex = lambda a: jnp.asarray(a)[..., None, None]
        p = jax.tree_util.tree_map(ex, params)
        x, w = gauss_legendre_span(p.eps, self.n_span)  # (..., 1, n_span)
        x, w = jnp.swapaxes(x, -1, -2), jnp.swapaxes(w, -1, -2)  # (..., n_span, 1)
        g = 2 * math.pi * jnp.arange(self.n_gamma) / self.n_gamma
        el = element_loads(self.law, p, ex(u), ex(phi), ex(omega1), ex(omega2), ex(Omega3), x, g)
        scale = self.n_wings / self.n_gamma
        return Loads(*(scale * jnp.sum(w * f, axis=(-2, -1)) for f in el))


_DEFAULT = Strip()


def loads(params: Params, u, phi, omega1, omega2, Omega3) -> Loads:
    """Strip loads with the default law and orders (see :class:`Strip` for options)."""
    return _DEFAULT.loads(params, u, phi, omega1, omega2, Omega3)


def rhs(t, state: State, params: Params) -> State:
    """Right-hand side of the default strip model."""
    return _DEFAULT(t, state, params)
