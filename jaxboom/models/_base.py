"""The shape of a "loads + rigid body" model: :class:`LoadsModel`.

A model is its aerodynamic loads and nothing else. ``loads(params, u, phi, omega1, omega2,
Omega3[, gamma])`` returns the summed :class:`~jaxboom.Loads` in the semi-body frame; the one
rigid-body core (:func:`jaxboom.rigid_body_rates`) turns them into the state derivative, in
``simulate`` (diffrax) and in the fused engine alike. Arguments broadcast elementwise, so the
same ``loads`` runs on scalars and on the fused engine's (lanes,) rows.

Subclass it (an equinox Module) to add a model: define ``loads`` and, if it needs the blade
angle, set ``needs_gamma = True`` and take ``gamma`` as a seventh argument.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx

from .._params import Params
from .._rigid_body import Loads, rigid_body_rhs
from .._state import State

__all__ = ["LoadsModel"]


class LoadsModel(eqx.Module):
    """Base class: a right-hand side ``(t, state, params) -> State`` made of ``loads`` + the rigid body.

    Calling an instance evaluates ``loads`` at the state and passes them to
    :func:`jaxboom.rigid_body_rhs`: d state / d tau. Both integrators (``simulate`` and the
    fused engine of ``simulate_fast``) take any instance as ``model=``.

    Attributes:
        needs_gamma: class-level flag: ``loads`` takes the blade angle ``gamma`` as a seventh
            argument, and the state must carry it (:class:`Blade`).

    Example:
        >>> class Vacuum(jb.models.LoadsModel):   # a model is its loads
        ...     def loads(self, params, u, phi, omega1, omega2, Omega3):
        ...         zero = 0.0 * u
        ...         return jb.Loads(zero, zero, zero, zero, zero, zero)
        >>> d = Vacuum()(0.0, jb.State.paper(), jb.Params.paper())
        >>> print(d.position)   # straight on at u = 1
        [0. 1. 0.]
    """

    needs_gamma: ClassVar[bool] = False

    def loads(self, params: Params, u, phi, omega1, omega2, Omega3, *gamma) -> Loads:  # pragma: no cover
        """The summed aerodynamic loads in the semi-body frame (override this).

        Args:
            params: the :class:`~jaxboom.Params`.
            u: speed V / V0.
            phi: angle of the velocity out of O eta, rad.
            omega1: transverse angular velocity (units of V0 / l).
            omega2: transverse angular velocity (units of V0 / l).
            Omega3: spin (units of V0 / l).
            *gamma: the blade angle, rad, when ``needs_gamma``.

        Returns:
            Loads: forces in m V0^2 / l, moments in m V0^2; broadcast over the inputs.
        """
        raise NotImplementedError

    def __call__(self, t, state: State, params: Params) -> State:
        extra = ()
        if self.needs_gamma:
            if state.gamma is None:
                name = type(self).__name__
                raise ValueError(f"{name} needs the blade angle: give State.gamma (simulate starts it at 0)")
            extra = (state.gamma,)
        L = self.loads(params, state.u, state.phi, state.omega1, state.omega2, state.Omega3, *extra)
        return rigid_body_rhs(params, state, L)
