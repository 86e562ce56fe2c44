"""Exact strip-theory element loads of one wing, shared by the strip and blade models.

For wing 1 at blade angle g (between O xi and the wing's line e1), an element at
r = x1 e1 + e e2 moves through the air with (dimensionless, in units of V0)

    v2 = u cos(phi) cos(g) + Omega3 x1
    v3 = u sin(phi) + (omega1 x1 + omega2 e) sin(g) + (omega1 e - omega2 x1) cos(g)

(its component along e1 is dropped: strip theory). With alpha = beta - atan2(v3, v2),
|v| = hypot(v2, v3) and (cx, cy) = law(alpha) (``law.from_velocity``, trig-free for laws of
sin alpha and cos alpha), the element force per unit x1, in units of
m V0^2 / l, is mu/2 |v| (-cx v2 - cy v3) e2 + mu/2 |v| (cy v2 - cx v3) e3 and the moment is
r x f. No small-angle expansion, no restriction on the sign of v2 (reverse flow is allowed if
the law is meaningful there).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .._rigid_body import Loads


def element_loads(law, params, u, phi, omega1, omega2, Omega3, x1, g):
    """Semi-body loads per unit x1 of wing 1's element at (x1, g); broadcasts over x1 and g."""
    p = params
    cg, sg = jnp.cos(g), jnp.sin(g)
    v2 = u * jnp.cos(phi) * cg + Omega3 * x1
    v3 = u * jnp.sin(phi) + (omega1 * x1 + omega2 * p.e) * sg + (omega1 * p.e - omega2 * x1) * cg
    vabs = jnp.sqrt(v2 * v2 + v3 * v3)
    cx, cy = law.from_velocity(v2, v3, vabs, p)
    half_mu_v = 0.5 * p.mu * vabs
    f2 = half_mu_v * (-cx * v2 - cy * v3)
    f3 = half_mu_v * (cy * v2 - cx * v3)
    m1, m2 = p.e * f3, -x1 * f3
    return Loads(
        f_xi=-f2 * sg,
        f_eta=f2 * cg,
        f_zeta=f3,
        m_xi=m1 * cg - m2 * sg,
        m_eta=m1 * sg + m2 * cg,
        m_zeta=x1 * f2,
    )


def gauss_legendre_span(eps, n: int):
    """Nodes and weights of n-point Gauss-Legendre on x1 in [1 - eps, 1]."""
    xg, wg = np.polynomial.legendre.leggauss(n)
    half = 0.5 * eps
    return 1 - half + half * jnp.asarray(xg), half * jnp.asarray(wg)
