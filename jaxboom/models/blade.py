"""The unaveraged spinning boomerang (``model="blade"``): the blade angle is in the state.

No averaging over gamma: the loads are the instantaneous sum over the N wings at their
current angles gamma + 2 pi k / N, k = 0..N-1, each integrated over its span by
``n_span``-point Gauss-Legendre (exact alpha and |V_ef|, any coefficient law), and

    dgamma/dtau = Omega3 - omega3

joins the rigid-body equations (``State.gamma``; :func:`jaxboom.simulate` starts it at 0
when the state has none). The loads oscillate at N times the spin, so the solver takes many
more steps than with the averaged models: this is the reference the averaging is measured
against. For N >= 3 the transverse inertia stays axisymmetric (A, A, C), as the rigid-body
core assumes; the instantaneous sum keeps only the gamma-harmonics that are multiples of N.
"""

from __future__ import annotations

import math
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

from .._params import Params
from .._rigid_body import Loads
from .._state import State
from ._base import LoadsModel
from ._strip_theory import element_loads, gauss_legendre_span
from .laws import CoefficientLaw, PaperLaw
from .strip import _check_orders

__all__ = ["Blade", "loads", "rhs"]


class Blade(LoadsModel):
    """Unaveraged model; an instance is a right-hand side ``(t, state, params)`` needing ``state.gamma``.

    The instantaneous strip-theory loads of the N wings at the blade angle gamma (integrated
    as dgamma/dtau = Omega3 - omega3), with no averaging over gamma; the loads then vary at N
    times the spin. ``model="blade"`` is ``Blade()``; ``simulate`` starts gamma at 0.

    Attributes:
        law: the coefficient law.
        n_wings: N (>= 3; static).
        n_span: quadrature points along the span (static).
        needs_gamma: True.

    Raises:
        ValueError: an order out of range; on call, a state without ``gamma``.

    Example:
        >>> p, s = jb.Params.paper(), jb.State.paper()
        >>> L = jb.models.Blade().loads(p, s.u, s.phi, s.omega1, s.omega2, s.Omega3, 0.0)
        >>> round(float(L.f_zeta), 6)
        0.015844
    """

    law: CoefficientLaw = PaperLaw()
    n_wings: int = eqx.field(static=True, default=4)
    n_span: int = eqx.field(static=True, default=8)
    needs_gamma: ClassVar[bool] = True

    def __check_init__(self):
        _check_orders(self.n_wings, self.n_span)

    def loads(self, params: Params, u, phi, omega1, omega2, Omega3, gamma) -> Loads:
        """Instantaneous loads of the N wings at blade angle ``gamma`` (of wing 1)."""
        ex = lambda a: jnp.asarray(a)[..., None, None]
        p = jax.tree_util.tree_map(ex, params)
        x, w = gauss_legendre_span(p.eps, self.n_span)
        x, w = jnp.swapaxes(x, -1, -2), jnp.swapaxes(w, -1, -2)  # (..., n_span, 1)
        g = ex(gamma) + 2 * math.pi * jnp.arange(self.n_wings) / self.n_wings  # (..., 1, N)
        el = element_loads(self.law, p, ex(u), ex(phi), ex(omega1), ex(omega2), ex(Omega3), x, g)
        return Loads(*(jnp.sum(w * f, axis=(-2, -1)) for f in el))


_DEFAULT = Blade()


def loads(params: Params, u, phi, omega1, omega2, Omega3, gamma) -> Loads:
    """Blade loads with the default law and orders (see :class:`Blade`)."""
    return _DEFAULT.loads(params, u, phi, omega1, omega2, Omega3, gamma)


def rhs(t, state: State, params: Params) -> State:
    """Right-hand side of the default blade model."""
    return _DEFAULT(t, state, params)
