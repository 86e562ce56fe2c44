"""The paper's final equations as printed (Kuleshov 2010, sec. 1.3; ``model="printed"``).

Transcribed term by term so the paper's flight can be reproduced and compared with the
corrected model. Readings that cannot be avoided (see ``docs/model.md``):

1. The domega1 and domega2 lines are printed without "= 0" (and the second without the "d"
   of d omega2); they are read as "d omega_i / d tau + ... = 0".
2. The garbled "u beta omega_11" term of dOmega3/dtau is read literally as u beta omega1.
3. The print gives no side force f_xi and hence no omega3, which the attitude kinematics
   need. This model uses the derived omega3 = (omega2 sin phi - f_xi/u + k p1/u) / cos phi
   with the derived f_xi of :mod:`jaxboom.models.averaged`.
4. The attitude is integrated as a quaternion instead of the printed Euler-angle equations
   (the same kinematics, without the sigma = pi/2 singularity).

Everything else, including the missing spin-drag torque in dOmega3/dtau and the
second-order position kinematics X1' = u (p3 phi + p2 (1 - phi^2/2)), ..., is as printed.
"""

from __future__ import annotations

import equinox as eqx

from .._attitude import quat_rate, rotation_matrix
from .._params import Params
from .._rigid_body import omega3
from .._state import State
from . import averaged

__all__ = ["Printed", "rhs"]


def rhs(t, state: State, params: Params) -> State:
    """Pure right-hand side d state / d tau of the printed final equations."""
    del t
    p = params
    u, phi, w1, w2, W3 = state.u, state.phi, state.omega1, state.omega2, state.Omega3
    mu, eps, e, beta, chi, J, k = p.mu, p.eps, p.e, p.beta, p.chi, p.J, p.k
    cx0, cx1, cy1 = p.cx0, p.cx1, p.cy1
    E2 = eps * (2 - eps)
    E3 = eps * (eps * eps - 3 * eps + 3)
    E4e = E2 * (eps * eps - 2 * eps + 2 + 2 * e * e)
    R = rotation_matrix(state.q)
    p1, p2, p3 = R[0, 0], R[0, 1], R[0, 2]
    c2 = 1 - 0.5 * phi * phi  # the print's cos(phi) to second order

    du = (
        2 * mu * eps * cx1 * u * u * beta * phi
        - mu * e * eps * (2 * cx0 - cy1 + 2 * cx1) * u * phi * w1
        - mu * E2 * (cx0 + cx1 * beta * beta + cy1 * phi * phi) * u * W3
        + 0.5 * mu * E2 * (2 * cx0 - cy1 + 2 * cx1) * u * phi * w2
        + 0.5 * mu * e * E2 * (2 * cx1 - cy1) * W3 * beta * w1
        + 2 * mu / 3 * cy1 * E3 * W3 * W3 * beta * phi
        - mu / 3 * E3 * (2 * cx1 - cy1) * W3 * beta * w2
        - k * (p3 * phi + p2 * c2)
    )
    dphi = (
        -w1
        + mu * cy1 * eps * u * beta
        - mu * e * eps * (cx0 + cy1) * w1
        - mu * eps * cy1 * (2 - eps) * W3 * phi
        + 0.5 * mu * E2 * (cx0 + cy1) * w2
        + 2 * mu / 3 * cy1 * E3 * W3 * W3 / u * beta
        + k / u * (p2 * phi - p3 * c2)
    )
    dw1 = -(
        J * w2 * W3
        + mu * chi * e * eps * (cx0 + cy1) * u * u * phi
        - mu * chi * e * E2 * cy1 * u * W3 * beta
        - k * w2 * p1 / u
        + 0.25 * mu * chi * E4e * (cx0 + cy1) * W3 * w1
    )
    dw2 = -(
        -J * w1 * W3
        - 0.5 * mu * chi * E2 * (cx0 + cy1) * u * u * phi
        + 2 * mu * chi / 3 * E3 * cy1 * u * W3 * beta
        + k * w1 * p1 / u
        + 0.25 * mu * chi * E4e * (cx0 + cy1) * W3 * w2
    )
    dW3 = (
        -mu * chi / (8 * J) * E4e * (cx0 - 2 * cy1 + 2 * cx1) * (w1 * w1 + w2 * w2)
        + 2 * mu * chi / (3 * J) * E3 * (2 * cx1 - cy1) * u * beta * w1
        - mu * chi / (3 * J) * E3 * (2 * cx1 - cy1) * u * beta * w2
        - mu * chi / (2 * J) * E2 * (cx0 - 2 * cy1 * phi * phi + cx1 * beta * beta + 2 * cx1 * phi * phi) * u * u
    )
    f_xi = averaged.loads(p, u, phi, w1, w2, W3).f_xi
    w3 = omega3(p, u, phi, w2, f_xi, p1)
    dX = u * (R[:, 2] * phi + R[:, 1] * c2)
    dq = quat_rate(state.q, w1, w2, w3)
    dgamma = None if state.gamma is None else W3 - w3
    return State(u=du, phi=dphi, omega1=dw1, omega2=dw2, Omega3=dW3, X1=dX[0], Y1=dX[1], Z1=dX[2], q=dq, gamma=dgamma)


class Printed(eqx.Module):
    """The printed equations as a model object (``model="printed"``): a right-hand side, not loads.

    The print is a complete set of equations of its own (with the paper's second-order
    kinematics), so it does not go through the rigid-body core; both integrators call
    :func:`rhs` unchanged.

    It lacks the spin-drag torque of the wings in dOmega3/dtau (``docs/model.md``), so it
    loses spin about 5 times slower than the corrected model at the paper's launch.

    Example:
        >>> p, s = jb.Params.paper(), jb.State.paper()
        >>> printed = jb.models.Printed()(0.0, s, p)
        >>> corrected = jb.models.Averaged()(0.0, s, p)
        >>> round(float(printed.Omega3), 7), round(float(corrected.Omega3), 7)   # dOmega3/dtau
        (-0.0002237, -0.0010494)
    """

    def __call__(self, t, state: State, params: Params) -> State:
        return rhs(t, state, params)
