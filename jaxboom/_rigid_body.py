"""Rigid-body core: aerodynamic loads -> time derivative of the state.

Dimensionless form of Kuleshov's eqs. (2)-(6) (tau = V0 t / l, loads scaled as in
``docs/model.md``), exact in phi and in the attitude. With f = (f_xi, f_eta, f_zeta) the
aerodynamic force over m V0^2 / l and m = (m_xi, m_eta, m_zeta) the aerodynamic moment over
m V0^2 (so that chi * m is the moment over A V0^2 / l^2):

    du/dtau      = f_eta cos phi + f_zeta sin phi - k (p2 cos phi + p3 sin phi)
    dphi/dtau    = -omega1 + (f_zeta cos phi - f_eta sin phi) / u + k (p2 sin phi - p3 cos phi) / u
    omega3       = (omega2 sin phi - f_xi / u + k p1 / u) / cos phi
    domega1/dtau = -J omega2 Omega3 + omega2 omega3 + chi m_xi
    domega2/dtau =  J omega1 Omega3 - omega1 omega3 + chi m_eta
    dOmega3/dtau = chi m_zeta / J
    d(X1, Y1, Z1)/dtau = u R(q) (0, cos phi, sin phi)
    dq/dtau      = 1/2 q (x) (0, omega1, omega2, omega3)
    dgamma/dtau  = Omega3 - omega3            (only when the state carries the blade angle)

omega3 is the rotation rate of the semi-body frame about zeta that keeps the velocity in the
O eta zeta plane: it is fixed by the xi-component of the momentum equation, not integrated.
(p1, p2, p3) is the first (vertical) row of R(q).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._attitude import quat_rate, rotation_matrix
from ._params import Params
from ._state import State

__all__ = ["Loads", "omega3", "rigid_body_rhs", "velocity_in_fixed_frame"]


class Loads(NamedTuple):
    """Dimensionless aerodynamic loads in the semi-body frame (xi, eta, zeta), all wings summed.

    Forces are in units of m V0^2 / l, moments in units of m V0^2 (multiply by chi to get
    the moment in units of A V0^2 / l^2).
    """

    f_xi: Float[ArrayLike, "*batch"]
    f_eta: Float[ArrayLike, "*batch"]
    f_zeta: Float[ArrayLike, "*batch"]
    m_xi: Float[ArrayLike, "*batch"]
    m_eta: Float[ArrayLike, "*batch"]
    m_zeta: Float[ArrayLike, "*batch"]


def omega3(params: Params, u, phi, omega2, f_xi, p1) -> Array:
    """Rotation rate of the semi-body frame about zeta (the xi-equation of eq. (4))."""
    return (omega2 * jnp.sin(phi) + (params.k * p1 - f_xi) / u) / jnp.cos(phi)


def velocity_in_fixed_frame(R: Float[Array, "3 3"], u, cphi, sphi) -> Float[Array, 3]:
    """u R (0, cos phi, sin phi): d(X1, Y1, Z1)/dtau."""
    return u * (R[:, 1] * cphi + R[:, 2] * sphi)


def rigid_body_rhs(params: Params, state: State, loads: Loads) -> State:
    """Time derivative of ``state`` under ``loads`` and gravity (exact rigid-body equations)."""
    u, phi, w1, w2, W3 = state.u, state.phi, state.omega1, state.omega2, state.Omega3
    c, s = jnp.cos(phi), jnp.sin(phi)
    R = rotation_matrix(state.q)
    p1, p2, p3 = R[0, 0], R[0, 1], R[0, 2]
    k = params.k
    du = loads.f_eta * c + loads.f_zeta * s - k * (p2 * c + p3 * s)
    dphi = -w1 + (loads.f_zeta * c - loads.f_eta * s) / u + k * (p2 * s - p3 * c) / u
    w3 = (w2 * s + (k * p1 - loads.f_xi) / u) / c
    dw1 = -params.J * w2 * W3 + w2 * w3 + params.chi * loads.m_xi
    dw2 = params.J * w1 * W3 - w1 * w3 + params.chi * loads.m_eta
    dW3 = params.chi * loads.m_zeta / params.J
    dX = velocity_in_fixed_frame(R, u, c, s)
    dq = quat_rate(state.q, w1, w2, w3)
    dgamma = None if state.gamma is None else W3 - w3
    return State(u=du, phi=dphi, omega1=dw1, omega2=dw2, Omega3=dW3, X1=dX[0], Y1=dX[1], Z1=dX[2], q=dq, gamma=dgamma)
