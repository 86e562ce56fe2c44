"""Corrected closed-form gamma-averaged loads (the project's derivation; ``model="averaged"``).

Strip theory on N = 4 identical wings, each occupying x1 in [1 - eps, 1] on the line
r = x1 e1 + e e2, with cx = cx0 + cx1 alpha^2 and cy = cy1 alpha, expanded to second order
in the small quantities beta, phi, omega1, omega2 and averaged over the blade angle gamma.
Derived by ``tools/derive_averaged.py``; ``tests/test_derivation.py`` checks this closed
form against that derivation. Valid without reverse flow, Omega3 (1 - eps) > u.

With the span integrals

    E1 = eps,  E2 = eps (2 - eps),  E3 = eps (eps^2 - 3 eps + 3),
    E4 = eps (2 - eps)(eps^2 - 2 eps + 2),  E4e = eps (2 - eps)(eps^2 - 2 eps + 2 + 2 e^2)

(E2 = 2 int x1, E3 = 3 int x1^2, E4 = 4 int x1^3 over [1 - eps, 1]) and the combinations
a = 2 cx1 - cy1, b = cx0 + 2 cx1 - 2 cy1, c = cx0 + cy1, the loads are

    f_xi   = mu [ -a Omega3 beta (E3/3 omega1 + e E2/2 omega2) + b u phi (E2/2 omega1 + e E1 omega2) ]
    f_eta  = mu [ -E2 u Omega3 (cx0 (1 - phi^2/2) + cx1 beta^2) + a E1 u^2 beta phi
                  + a Omega3 beta (e E2/2 omega1 - E3/3 omega2) + b u phi (E2/2 omega2 - e E1 omega1) ]
    f_zeta = mu [ cy1 beta (E1 u^2 + 2 E3/3 Omega3^2) - c E2 u Omega3 phi + c u (E2/2 omega2 - e E1 omega1) ]
    m_xi   = mu [ -c E4e/4 Omega3 omega1 - c e E1 u^2 phi + cy1 e E2 u Omega3 beta ]
    m_eta  = mu [ -c E4e/4 Omega3 omega2 + c E2/2 u^2 phi - 2 cy1 E3/3 u Omega3 beta ]
    m_zeta = mu [ -(cx0 + cx1 beta^2)(E4/2 Omega3^2 + E2/2 u^2) - b E4e/8 (omega1^2 + omega2^2)
                  - (cx1 - cy1) E2 u^2 phi^2 + a u beta (e E2/2 omega1 - E3/3 omega2)
                  + 2 a E3/3 u Omega3 beta phi ]

The first m_zeta term, -(mu/2) cx0 E4 Omega3^2, is the spin drag of the wings that the
printed dOmega3/dtau lacks. Pure polynomial: no trigonometry, no division.
"""

from __future__ import annotations

import equinox as eqx
from jaxtyping import ArrayLike

from .._params import Params
from .._rigid_body import Loads
from .._state import State
from ._base import LoadsModel

__all__ = ["Averaged", "loads", "rhs", "span_integrals"]


def span_integrals(eps, e):
    """(E1, E2, E3, E4, E4e) of the module docstring."""
    E1 = eps
    E2 = eps * (2 - eps)
    E3 = eps * (eps * eps - 3 * eps + 3)
    q = eps * eps - 2 * eps + 2
    return E1, E2, E3, E2 * q, E2 * (q + 2 * e * e)


def loads(
    params: Params, u: ArrayLike, phi: ArrayLike, omega1: ArrayLike, omega2: ArrayLike, Omega3: ArrayLike
) -> Loads:
    """Gamma-averaged loads of the 4 wings (closed form above), dimensionless as in :class:`Loads`.

    Args:
        params: the :class:`~jaxboom.Params`.
        u: speed V / V0.
        phi: angle of the velocity out of O eta, rad.
        omega1: transverse angular velocity omega_xi l / V0.
        omega2: transverse angular velocity omega_eta l / V0.
        Omega3: spin Omega l / V0.

    Returns:
        Loads: forces in m V0^2 / l, moments in m V0^2, broadcast over the inputs.

    Example:
        >>> p, s = jb.Params.paper(), jb.State.paper()
        >>> L = jb.models.averaged.loads(p, s.u, s.phi, s.omega1, s.omega2, s.Omega3)
        >>> round(float(L.f_zeta), 6)   # mu cy1 beta (E1 u^2 + 2 E3/3 Omega3^2)
        0.015844
    """
    p = params
    E1, E2, E3, E4, E4e = span_integrals(p.eps, p.e)
    a = 2 * p.cx1 - p.cy1
    b = p.cx0 + 2 * p.cx1 - 2 * p.cy1
    c = p.cx0 + p.cy1
    beta, mu, e = p.beta, p.mu, p.e
    drag = p.cx0 + p.cx1 * beta * beta
    W3b = Omega3 * beta
    uphi = u * phi
    # Recurring combinations of the transverse rates.
    s_eta = 0.5 * E2 * omega2 - e * E1 * omega1  # appears in f_eta and f_zeta
    r_b = 0.5 * e * E2 * omega1 - E3 / 3 * omega2  # appears in f_eta and m_zeta
    f_xi = mu * (
        -a * W3b * (E3 / 3 * omega1 + 0.5 * e * E2 * omega2) + b * uphi * (0.5 * E2 * omega1 + e * E1 * omega2)
    )
    f_eta = mu * (
        -E2 * u * Omega3 * (p.cx0 * (1 - 0.5 * phi * phi) + p.cx1 * beta * beta)
        + a * E1 * u * uphi * beta
        + a * W3b * r_b
        + b * uphi * s_eta
    )
    f_zeta = mu * (p.cy1 * beta * (E1 * u * u + 2 * E3 / 3 * Omega3 * Omega3) - c * E2 * Omega3 * uphi + c * u * s_eta)
    m_xi = mu * (-0.25 * c * E4e * Omega3 * omega1 - c * e * E1 * u * uphi + p.cy1 * e * E2 * u * W3b)
    m_eta = mu * (-0.25 * c * E4e * Omega3 * omega2 + 0.5 * c * E2 * u * uphi - 2 * p.cy1 * E3 / 3 * u * W3b)
    m_zeta = mu * (
        -drag * (0.5 * E4 * Omega3 * Omega3 + 0.5 * E2 * u * u)
        - b * E4e / 8 * (omega1 * omega1 + omega2 * omega2)
        - (p.cx1 - p.cy1) * E2 * uphi * uphi
        + a * u * beta * r_b
        + 2 * a * E3 / 3 * u * W3b * phi
    )
    return Loads(f_xi, f_eta, f_zeta, m_xi, m_eta, m_zeta)


class Averaged(LoadsModel):
    """The averaged model for N identical, equally spaced wings (N >= 3).

    The gamma-average of N wings is exactly N times the average of one wing, so the closed
    form scales by N / 4; this is exact within the gamma-averaged strip theory for every N.
    ``model="averaged"`` is ``Averaged()``. Valid without reverse flow, Omega3 (1 - eps) > u.

    Attributes:
        n_wings: N, the number of wings (an int >= 3; static).

    Raises:
        ValueError: ``n_wings`` not an integer >= 3.

    Example:
        >>> p, s = jb.Params.paper(), jb.State.paper()
        >>> L = jb.models.Averaged(n_wings=3).loads(p, s.u, s.phi, s.omega1, s.omega2, s.Omega3)
        >>> round(float(L.f_zeta), 6)   # 3/4 of the four-wing lift
        0.011883
    """

    n_wings: int = eqx.field(static=True, default=4)

    def __check_init__(self):
        if not (isinstance(self.n_wings, int) and self.n_wings >= 3):
            raise ValueError(f"n_wings must be an integer >= 3, got {self.n_wings!r}")

    def loads(self, params: Params, u, phi, omega1, omega2, Omega3) -> Loads:
        """N / 4 times the four-wing closed form :func:`loads` (same arguments and units)."""
        L = loads(params, u, phi, omega1, omega2, Omega3)
        if self.n_wings == 4:
            return L
        return Loads(*(self.n_wings / 4 * f for f in L))


_DEFAULT = Averaged()


def rhs(t, state: State, params: Params) -> State:
    """Pure right-hand side d state / d tau of the averaged model (4 wings): ``Averaged()``."""
    return _DEFAULT(t, state, params)
