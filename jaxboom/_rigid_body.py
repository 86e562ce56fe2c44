"""Rigid-body core: aerodynamic loads -> time derivative of the state. The one copy.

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
    d(X1, Y1, Z1)/dtau = u R(q) (0, cos phi, sin phi) + wind
    dq/dtau      = 1/2 q (x) (0, omega1, omega2, omega3)
    dgamma/dtau  = Omega3 - omega3            (only when the state carries the blade angle)

omega3 is the rotation rate of the semi-body frame about zeta that keeps the velocity in the
O eta zeta plane: it is fixed by the xi-component of the momentum equation, not integrated.
(p1, p2, p3) is the first (vertical) row of R(q). ``wind`` is a steady uniform wind in units of
V0 (u and phi are then relative to the air; a Galilean change of frame).

:func:`rigid_body_rates` is the equations above, written elementwise and trig-free: it takes
cos(phi) and sin(phi) as inputs and the quaternion as four components, so it runs unchanged on
scalars (``simulate``, through :func:`rigid_body_rhs`) and on the (lanes,) rows of the fused
engine (:mod:`jaxboom._engine`), which carries cos(phi) and sin(phi) as state rows.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._params import Params
from ._state import State

__all__ = ["Loads", "Rates", "omega3", "rigid_body_rates", "rigid_body_rhs"]


class Loads(NamedTuple):
    """Dimensionless aerodynamic loads in the semi-body frame (xi, eta, zeta), all wings summed.

    Forces are in units of m V0^2 / l, moments in units of m V0^2 (multiply by chi to get
    the moment in units of A V0^2 / l^2).

    A model of the dimensionless flight is its loads (:class:`jaxboom.models.LoadsModel`);
    :func:`rigid_body_rhs` turns them into the state derivative.

    Attributes:
        f_xi: force along xi (in the disc plane, normal to the velocity's plane O eta zeta).
        f_eta: force along eta (in the disc plane, along the velocity's projection).
        f_zeta: force along zeta, the disc's normal (the lift of a right-handed boomerang).
        m_xi: moment about xi.
        m_eta: moment about eta.
        m_zeta: moment about zeta (the spin axis: the spin-drag torque).

    Example:
        >>> p, s = jb.Params.paper(), jb.State.paper()
        >>> loads = jb.models.averaged.loads(p, s.u, s.phi, s.omega1, s.omega2, s.Omega3)
        >>> round(float(loads.f_zeta), 6), round(float(loads.m_zeta), 8)   # lift; spin-drag torque
        (0.015844, -0.00123456)
    """

    f_xi: Float[ArrayLike, "*batch"]
    f_eta: Float[ArrayLike, "*batch"]
    f_zeta: Float[ArrayLike, "*batch"]
    m_xi: Float[ArrayLike, "*batch"]
    m_eta: Float[ArrayLike, "*batch"]
    m_zeta: Float[ArrayLike, "*batch"]


class Rates(NamedTuple):
    """Time derivatives from :func:`rigid_body_rates`, plus the frame rate ``w3`` (omega3)."""

    du: Array
    dphi: Array
    domega1: Array
    domega2: Array
    dOmega3: Array
    dX1: Array
    dY1: Array
    dZ1: Array
    dqw: Array
    dqx: Array
    dqy: Array
    dqz: Array
    w3: Array


def omega3(params: Params, u, phi, omega2, f_xi, p1) -> Array:
    """Rotation rate of the semi-body frame about zeta (the xi-equation of eq. (4))."""
    return (omega2 * jnp.sin(phi) + (params.k * p1 - f_xi) / u) / jnp.cos(phi)


def rigid_body_rates(params: Params, u, c, s, w1, w2, W3, qw, qx, qy, qz, loads: Loads, wind=(0.0, 0.0, 0.0)) -> Rates:
    """The rigid-body equations of the module docstring, elementwise, with c = cos phi, s = sin phi.

    The quaternion (qw, qx, qy, qz) need not be unit (R(q) is normalised). Every argument
    broadcasts: scalars for one flight, (lanes,) rows in the fused engine.
    """
    sn = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    # R(q) = [[p1, p2, p3], [l1, l2, l3], [d1, d2, d3]], only the columns 1 and 2 are needed.
    p1 = 1 - sn * (qy * qy + qz * qz)
    p2 = sn * (qx * qy - qw * qz)
    p3 = sn * (qx * qz + qw * qy)
    l2 = 1 - sn * (qx * qx + qz * qz)
    l3 = sn * (qy * qz - qw * qx)
    d2 = sn * (qy * qz + qw * qx)
    d3 = 1 - sn * (qx * qx + qy * qy)
    k = params.k
    iu = 1.0 / u
    du = loads.f_eta * c + loads.f_zeta * s - k * (p2 * c + p3 * s)
    dphi = -w1 + (loads.f_zeta * c - loads.f_eta * s + k * (p2 * s - p3 * c)) * iu
    w3 = (w2 * s + (k * p1 - loads.f_xi) * iu) / c
    dw1 = -params.J * w2 * W3 + w2 * w3 + params.chi * loads.m_xi
    dw2 = params.J * w1 * W3 - w1 * w3 + params.chi * loads.m_eta
    dW3 = params.chi * loads.m_zeta / params.J
    uc, us = u * c, u * s
    dX = p2 * uc + p3 * us + wind[0]
    dY = l2 * uc + l3 * us + wind[1]
    dZ = d2 * uc + d3 * us + wind[2]
    return Rates(
        du,
        dphi,
        dw1,
        dw2,
        dW3,
        dX,
        dY,
        dZ,
        0.5 * (-qx * w1 - qy * w2 - qz * w3),
        0.5 * (qw * w1 + qy * w3 - qz * w2),
        0.5 * (qw * w2 - qx * w3 + qz * w1),
        0.5 * (qw * w3 + qx * w2 - qy * w1),
        w3,
    )


def rigid_body_rhs(params: Params, state: State, loads: Loads, wind=(0.0, 0.0, 0.0)) -> State:
    """Time derivative of ``state`` under ``loads`` and gravity: :func:`rigid_body_rates` on a State.

    The equations of the module docstring (Kuleshov's eqs. (2)-(6), exact in phi and in the
    attitude): for example du/dtau = f_eta cos phi + f_zeta sin phi - k (p2 cos phi + p3 sin phi)
    and dOmega3/dtau = chi m_zeta / J, with (p1, p2, p3) the vertical row of R(q). A new
    aerodynamic model needs only its loads.

    Args:
        params: the :class:`~jaxboom.Params` (uses ``k``, ``J``, ``chi``).
        state: the :class:`~jaxboom.State`; its leaves broadcast with the loads.
        loads: the aerodynamic :class:`Loads` at ``state``.
        wind: steady uniform wind (X, Y, Z) in units of V0, added to the position rates.

    Returns:
        State: d(state)/dtau (``q`` holds dq/dtau; ``gamma`` holds dgamma/dtau = Omega3 -
        omega3 if ``state`` carries the blade angle, else ``None``).

    Example:
        >>> p, s = jb.Params.paper(), jb.State.paper()
        >>> d = jb.rigid_body_rhs(p, s, jb.Loads(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))   # no aerodynamics
        >>> print(d.position)   # the velocity: u = 1 along Y
        [0. 1. 0.]
        >>> float(d.Omega3)
        0.0
    """
    q = jnp.asarray(state.q)
    r = rigid_body_rates(
        params,
        state.u,
        jnp.cos(state.phi),
        jnp.sin(state.phi),
        state.omega1,
        state.omega2,
        state.Omega3,
        q[..., 0],
        q[..., 1],
        q[..., 2],
        q[..., 3],
        loads,
        wind,
    )
    dgamma = None if state.gamma is None else state.Omega3 - r.w3
    return State(
        u=r.du,
        phi=r.dphi,
        omega1=r.domega1,
        omega2=r.domega2,
        Omega3=r.dOmega3,
        X1=r.dX1,
        Y1=r.dY1,
        Z1=r.dZ1,
        q=jnp.stack([r.dqw, r.dqx, r.dqy, r.dqz], axis=-1),
        gamma=dgamma,
    )
