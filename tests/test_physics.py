"""Physics checks of the models and the rigid-body core.

- initial derivatives at the paper's launch point against values worked out by hand;
- vacuum limits (mu = 0) and their exact invariants;
- the quaternion flight against an independent Euler-angle implementation of the paper's
  equations (eqs. (1), (4), (6) and the printed kinematics) wherever the latter is regular;
- symmetry of the flight under rotation about the vertical, also through sigma = pi/2;
- convergence of the paper flight to a tight-tolerance reference.
"""

import math

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
from jaxboom.models import averaged, printed

# --- initial derivatives by hand -----------------------------------------------------------
# Paper point: u=1, phi=0, omega1=omega2=0, Omega3=1.5, theta=pi/6, sigma=psi=0.
# Parameters: chi=1.7, J=2, k=4e-5, e=0.1, mu=0.1, beta=0.034, eps=0.2, cx0=0.01, cx1=4, cy1=5.
# Span integrals: E1 = 0.2, E2 = 0.2*1.8 = 0.36, E3 = 0.2*(0.04-0.6+3) = 0.488,
# E4 = 0.36*(0.04-0.4+2) = 0.5904.  Drag at alpha=beta: cx0 + cx1 beta^2 = 0.01 + 4*0.001156 = 0.014624.
# Vertical row of R: p = (cos(pi/6), 0, sin(pi/6)).
DRAG = 0.014624
HAND_AVERAGED = {
    # du = f_eta = -mu E2 u Omega3 drag
    "u": -0.1 * 0.36 * 1.5 * DRAG,  # -7.89696e-4
    # dphi = f_zeta / u - k p3 / u,  f_zeta = mu cy1 beta (E1 u^2 + 2/3 E3 Omega3^2)
    "phi": 0.1 * 5 * 0.034 * (0.2 + 2 / 3 * 0.488 * 2.25) - 4e-5 * 0.5,  # 0.015824
    # domega1 = chi m_xi,  m_xi = mu cy1 e E2 u Omega3 beta
    "omega1": 1.7 * 0.1 * 5 * 0.1 * 0.36 * 1.5 * 0.034,  # 1.5606e-3
    # domega2 = chi m_eta,  m_eta = -(2/3) mu cy1 E3 u Omega3 beta
    "omega2": -1.7 * 2 / 3 * 0.1 * 5 * 0.488 * 1.5 * 0.034,  # -0.01410323
    # dOmega3 = chi m_zeta / J,  m_zeta = -mu drag (E4/2 Omega3^2 + E2/2 u^2)  (spin drag + translation)
    "Omega3": -1.7 / 2 * 0.1 * DRAG * (0.5904 / 2 * 2.25 + 0.36 / 2),  # -1.04938e-3
    "X1": 0.0,  # u R (0, 1, 0): the launch velocity is horizontal, along Y
    "Y1": 1.0,
    "Z1": 0.0,
}
# The print's dOmega3 lacks the spin drag: -(mu chi / 2J) E2 drag u^2 only.
HAND_PRINTED_OMEGA3 = -0.1 * 1.7 / 4 * 0.36 * DRAG  # -2.23747e-4


@pytest.mark.parametrize("field", list(HAND_AVERAGED))
def test_initial_derivatives_averaged(paper_params, paper_state, field):
    d = averaged.rhs(0.0, paper_state, paper_params)
    np.testing.assert_allclose(float(getattr(d, field)), HAND_AVERAGED[field], rtol=1e-12, atol=1e-15)


def test_initial_derivatives_printed(paper_params, paper_state):
    d = printed.rhs(0.0, paper_state, paper_params)
    for field in ("u", "phi", "omega1", "omega2", "X1", "Y1", "Z1"):
        # at phi = omega = 0 the printed and the derived equations coincide
        np.testing.assert_allclose(float(getattr(d, field)), HAND_AVERAGED[field], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(float(d.Omega3), HAND_PRINTED_OMEGA3, rtol=1e-12)
    # spin drag / translational drag = E4 Omega3^2 / (E2 u^2) = 3.69
    assert HAND_AVERAGED["Omega3"] / HAND_PRINTED_OMEGA3 == pytest.approx(1 + 0.5904 * 2.25 / 0.36, rel=1e-12)


def test_initial_attitude_rate(paper_params, paper_state):
    """omega3 = k p1 / u at launch (f_xi = 0 there), so dq = 1/2 q (x) (0, 0, 0, k cos(pi/6))."""
    d = averaged.rhs(0.0, paper_state, paper_params)
    w3 = 4e-5 * math.cos(math.pi / 6)
    qw, qy = math.cos(math.pi / 12), math.sin(math.pi / 12)  # q = (cos th/2, 0, sin th/2, 0)
    want = 0.5 * np.array([0.0, qy * w3, 0.0, qw * w3])
    np.testing.assert_allclose(np.asarray(d.q), want, atol=1e-18)


# --- vacuum limits -------------------------------------------------------------------------


def _vacuum_state():
    return jb.State.from_euler(
        u=0.8, phi=0.2, omega1=0.3, omega2=-0.2, Omega3=1.5, X1=10.0, Y1=1.0, Z1=-2.0, theta=0.4, sigma=-0.7, psi=1.1
    )


def _inertial(traj, J):
    R = jb.rotation_matrix(traj.state.q)
    st = traj.state
    v_body = jnp.stack([jnp.zeros_like(st.u), st.u * jnp.cos(st.phi), st.u * jnp.sin(st.phi)], -1)
    G_body = jnp.stack([st.omega1, st.omega2, J * st.Omega3], -1)
    return np.asarray(jnp.einsum("nij,nj->ni", R, v_body)), np.asarray(jnp.einsum("nij,nj->ni", R, G_body))


@pytest.mark.parametrize("k", [0.0, 0.01])
def test_vacuum_invariants(k, model="averaged"):
    """mu = 0: the centre of mass moves on a line (k = 0) or a parabola (k > 0), the angular
    momentum A(omega1 e_xi + omega2 e_eta) + C Omega e_zeta is constant in the fixed frame, and
    Omega3 and omega1^2 + omega2^2 are constant (torque-free symmetric top)."""
    P = jb.Params.paper().replace(mu=0.0, k=k)
    s0 = _vacuum_state()
    ts = jnp.linspace(0.0, 20.0, 41)
    tr = jb.simulate(P, s0, 20.0, ts=ts, model=model, rtol=1e-11, atol=1e-12, stop_at_ground=False)
    assert int(tr.status) == jb.Status.COMPLETED
    v, G = _inertial(tr, 2.0)
    t = np.asarray(ts)[:, None]
    v0 = v[0]
    ex = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(v, v0 - k * t * ex, atol=1e-9)
    np.testing.assert_allclose(
        np.asarray(tr.position), np.asarray(s0.position) + v0 * t - 0.5 * k * t**2 * ex, atol=1e-8
    )
    np.testing.assert_allclose(G, np.broadcast_to(G[0], G.shape), atol=1e-9)
    np.testing.assert_allclose(np.asarray(tr.state.Omega3), 1.5, atol=1e-12)
    w2 = np.asarray(tr.state.omega1) ** 2 + np.asarray(tr.state.omega2) ** 2
    np.testing.assert_allclose(w2, 0.3**2 + 0.2**2, rtol=1e-9)
    # the nutation is visible: omega1, omega2 rotate at about (J - 1) Omega3, so the check is not trivial
    assert np.ptp(np.asarray(tr.state.omega1)) > 0.3


def test_vacuum_printed_model():
    """The printed equations keep the exact vacuum invariants u, Omega3 and omega1^2 + omega2^2
    (k = 0); their position kinematics are second order in phi, so the straight line is only
    followed to O(phi^3) per unit time."""
    P = jb.Params.paper().replace(mu=0.0, k=0.0)
    s0 = _vacuum_state()
    ts = jnp.linspace(0.0, 20.0, 41)
    tr = jb.simulate(P, s0, 20.0, ts=ts, model="printed", rtol=1e-11, atol=1e-12, stop_at_ground=False)
    np.testing.assert_allclose(np.asarray(tr.state.u), 0.8, atol=1e-12)
    np.testing.assert_allclose(np.asarray(tr.state.Omega3), 1.5, atol=1e-12)
    w2 = np.asarray(tr.state.omega1) ** 2 + np.asarray(tr.state.omega2) ** 2
    np.testing.assert_allclose(w2, 0.13, rtol=1e-9)
    v, _ = _inertial(tr, 2.0)
    phi_max = np.max(np.abs(np.asarray(tr.state.phi)))
    line = np.asarray(s0.position) + v[0] * np.asarray(ts)[:, None]
    dev = np.max(np.linalg.norm(np.asarray(tr.position) - line, axis=-1))
    assert 1e-4 < dev < 0.8 * phi_max**3 * 20.0, (dev, phi_max)


def test_vacuum_loads_vanish():
    P = jb.Params.paper().replace(mu=0.0)
    L = averaged.loads(P, 0.9, 0.1, 0.2, -0.3, 1.4)
    assert all(float(x) == 0.0 for x in L)


# --- quaternion vs the paper's Euler-angle equations ---------------------------------------


def _euler_rhs(t, y, P):
    """Independent implementation of the paper's equations with Euler angles in the state.

    y = (u, phi, omega1, omega2, Omega3, X1, Y1, Z1, theta, sigma, psi). Rows of
    R = Ry(theta) Rx(sigma) Rz(psi) written out by hand; kinematics as printed in the paper.
    """
    u, phi, w1, w2, W3, X, Y, Z, th, sg, ps = y
    ct, st, cs, ss, cp, sp = jnp.cos(th), jnp.sin(th), jnp.cos(sg), jnp.sin(sg), jnp.cos(ps), jnp.sin(ps)
    p = jnp.array([ct * cp + st * ss * sp, -ct * sp + st * ss * cp, st * cs])
    lam = jnp.array([cs * sp, cs * cp, -ss])
    dlt = jnp.array([-st * cp + ct * ss * sp, st * sp + ct * ss * cp, ct * cs])
    L = averaged.loads(P, u, phi, w1, w2, W3)
    c, s, k = jnp.cos(phi), jnp.sin(phi), P.k
    du = L.f_eta * c + L.f_zeta * s - k * (p[1] * c + p[2] * s)
    dphi = -w1 + (L.f_zeta * c - L.f_eta * s) / u + k * (p[1] * s - p[2] * c) / u
    w3 = (w2 * s - L.f_xi / u + k * p[0] / u) / c
    dw1 = -P.J * w2 * W3 + w2 * w3 + P.chi * L.m_xi
    dw2 = P.J * w1 * W3 - w1 * w3 + P.chi * L.m_eta
    dW3 = P.chi * L.m_zeta / P.J
    dX, dY, dZ = (u * (r[1] * c + r[2] * s) for r in (p, lam, dlt))
    dth = (sp * w1 + cp * w2) / cs
    dsg = w1 * cp - w2 * sp
    dps = ss * (sp * w1 + cp * w2) / cs + w3
    return jnp.stack([du, dphi, dw1, dw2, dW3, dX, dY, dZ, dth, dsg, dps])


@pytest.fixture(scope="module")
def euler_vs_quaternion(paper_params, paper_state):
    t1 = 2000.0
    ts = jnp.linspace(0.0, t1, 801)
    y0 = jnp.array([1.0, 0.0, 0.0, 0.0, 1.5, 20.0, 0.0, 0.0, math.pi / 6, 0.0, 0.0])
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_euler_rhs),
        diffrax.Dopri8(),
        0.0,
        t1,
        None,
        y0,
        args=paper_params,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-13),
        max_steps=200_000,
    )
    tr = jb.simulate(paper_params, paper_state, t1, ts=ts, rtol=1e-12, atol=1e-13, solver=diffrax.Dopri8())
    return np.asarray(sol.ys), tr


def test_quaternion_matches_euler_form(euler_vs_quaternion):
    ys, tr = euler_vs_quaternion
    assert int(tr.status) == jb.Status.COMPLETED
    sigma_e = ys[:, 9]
    # the paper's flight comes within a few degrees of the singular sigma = pi/2
    closest = np.degrees(np.pi / 2 - np.max(np.abs(sigma_e)))
    assert 1.0 < closest < 8.0, closest
    regular = np.abs(sigma_e) < np.pi / 2 - np.radians(1.0)
    assert regular.all()
    np.testing.assert_allclose(np.asarray(tr.position), ys[:, 5:8], rtol=0, atol=1e-6 * 1000)
    for i, f in enumerate(("u", "phi", "omega1", "omega2", "Omega3")):
        np.testing.assert_allclose(np.asarray(getattr(tr.state, f)), ys[:, i], atol=1e-8, err_msg=f)
    eu = np.asarray(tr.euler)
    diff = (eu - ys[:, 8:11] + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(diff)) < 1e-6


def test_rotation_about_vertical_is_a_symmetry_through_gimbal_lock(paper_params):
    """Rotating the launch about the vertical X axis rotates the flight. Launch at sigma = pi/2
    exactly (where the Euler-angle equations cannot even start) and fly with the quaternion."""
    s_a = jb.State.from_euler(u=1.0, Omega3=1.5, X1=20.0, theta=0.3, sigma=math.pi / 2, psi=0.2)
    alpha = 0.7
    qx = jnp.array([math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0])
    s_b = s_a.replace(q=jb._attitude.quat_multiply(qx, s_a.q))
    ts = jnp.linspace(0.0, 300.0, 61)
    ta = jb.simulate(paper_params, s_a, 300.0, ts=ts, rtol=1e-11, atol=1e-12)
    tb = jb.simulate(paper_params, s_b, 300.0, ts=ts, rtol=1e-11, atol=1e-12)
    assert int(ta.status) == int(tb.status) == jb.Status.COMPLETED
    Rx = np.array([[1, 0, 0], [0, math.cos(alpha), -math.sin(alpha)], [0, math.sin(alpha), math.cos(alpha)]])
    p0 = np.array([20.0, 0.0, 0.0])
    want = (np.asarray(ta.position) - p0) @ Rx.T + p0
    np.testing.assert_allclose(np.asarray(tb.position), want, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(tb.state.q), axis=-1), 1.0, atol=1e-9)


# --- convergence ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def reference_1000(paper_params, paper_state):
    return jb.simulate(paper_params, paper_state, 1000.0, rtol=1e-13, atol=1e-14, solver=diffrax.Dopri8())


@pytest.mark.parametrize("model", ["averaged"])
def test_convergence_to_tight_reference(paper_params, paper_state, reference_1000, model):
    ref = np.asarray(reference_1000.final.position)
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9, 1e-11):
        tr = jb.simulate(paper_params, paper_state, 1000.0, rtol=rtol, atol=rtol * 1e-2, model=model)
        errs.append(np.linalg.norm(np.asarray(tr.final.position) - ref) / np.linalg.norm(ref))
    assert errs[-1] < 1e-8, errs
    # error falls with the tolerance (by at least 10x per two decades) down to the reference's
    # own floor (~1e-14: Dopri8 at 1e-13 in float64), where rounding decides
    assert all(a > 10 * b or b < 1e-13 for a, b in zip(errs[:-1], errs[1:], strict=False)), errs


@pytest.mark.slow
def test_paper_flight_long_horizon_converges(paper_params, paper_state):
    """The tau = 10^4 paper flight at the demo's tolerance agrees with a Dopri8 reference."""
    a = jb.simulate(paper_params, paper_state, 10_000.0)
    b = jb.simulate(paper_params, paper_state, 10_000.0, rtol=1e-12, atol=1e-13, solver=diffrax.Dopri8())
    pa, pb = np.asarray(a.final.position), np.asarray(b.final.position)
    assert np.linalg.norm(pa - pb) < 1e-4 * np.linalg.norm(pb)
