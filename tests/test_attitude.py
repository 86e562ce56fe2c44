"""Property tests of the attitude helpers against explicit numpy/scipy references (float64)."""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import math  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402
from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from jaxboom import State  # noqa: E402
from jaxboom._attitude import (  # noqa: E402
    euler_from_quat,
    first_row,
    normalise,
    quat_from_euler,
    quat_multiply,
    quat_rate,
    rotation_matrix,
)

SETTINGS = settings(max_examples=50, deadline=None)

angle = st.floats(min_value=-2 * math.pi, max_value=2 * math.pi, allow_nan=False, allow_infinity=False)
# domain where (theta, sigma, psi) are recovered exactly by euler_from_quat
theta_psi = st.floats(min_value=-math.pi + 1e-9, max_value=math.pi - 1e-9)
sigma_regular = st.floats(min_value=-math.pi / 2 + 1e-3, max_value=math.pi / 2 - 1e-3)
rate = st.floats(min_value=-5.0, max_value=5.0)
component = st.floats(min_value=-10.0, max_value=10.0)
quaternion = st.tuples(component, component, component, component).map(np.array)


# ------------------------------------------------------------------ numpy references


def Ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def paper_body_rates(theta, sigma, psi, dtheta, dsigma, dpsi):
    """Kuleshov's kinematic equations solved for the semi-body angular velocity."""
    return np.array(
        [
            dtheta * math.sin(psi) * math.cos(sigma) + dsigma * math.cos(psi),
            dtheta * math.cos(psi) * math.cos(sigma) - dsigma * math.sin(psi),
            dpsi - dtheta * math.sin(sigma),
        ]
    )


# -------------------------------------------------------- jitted once at module level

_R_from_euler = jax.jit(lambda t, s, p: rotation_matrix(quat_from_euler(t, s, p)))
_q_from_euler = jax.jit(quat_from_euler)
_rotation_matrix = jax.jit(rotation_matrix)
_first_row = jax.jit(lambda q: jnp.stack(first_row(q)))
_round_trip = jax.jit(lambda t, s, p: euler_from_quat(quat_from_euler(t, s, p)))

N_RK4 = 1000


@jax.jit
def _rk4_constant_omega(q0, w, T):
    """Fixed-step RK4 for dq/dtau = quat_rate(q, w) with w constant, over [0, T]."""
    h = T / N_RK4

    def f(q):
        return quat_rate(q, w[0], w[1], w[2])

    def step(_, q):
        k1 = f(q)
        k2 = f(q + 0.5 * h * k1)
        k3 = f(q + 0.5 * h * k2)
        k4 = f(q + h * k3)
        return q + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    return jax.lax.fori_loop(0, N_RK4, step, q0)


@jax.jit
def _omega_from_euler_rates(angles, rates):
    """omega = 2 vec(conj(q) (x) dq/dt), dq/dt = jvp of quat_from_euler along the Euler rates."""
    q, dq = jax.jvp(lambda a: quat_from_euler(a[0], a[1], a[2]), (angles,), (rates,))
    conj = q * jnp.array([1.0, -1.0, -1.0, -1.0])
    return 2.0 * quat_multiply(conj, dq)


# --------------------------------------------------------------------------- tests


def test_float64_enabled():
    assert _q_from_euler(0.1, 0.2, 0.3).dtype == jnp.float64


@SETTINGS
@given(theta=angle, sigma=angle, psi=angle)
def test_rotation_matrix_is_Ry_Rx_Rz(theta, sigma, psi):
    expected = Ry(theta) @ Rx(sigma) @ Rz(psi)
    np.testing.assert_allclose(np.asarray(_R_from_euler(theta, sigma, psi)), expected, rtol=0, atol=1e-12)


def test_rotation_matrix_single_axes():
    """Each angle alone gives its elementary rotation (catches a swapped factor order or sign)."""
    a = 0.7
    np.testing.assert_allclose(np.asarray(_R_from_euler(a, 0.0, 0.0)), Ry(a), atol=1e-15)
    np.testing.assert_allclose(np.asarray(_R_from_euler(0.0, a, 0.0)), Rx(a), atol=1e-15)
    np.testing.assert_allclose(np.asarray(_R_from_euler(0.0, 0.0, a)), Rz(a), atol=1e-15)
    # the order matters: Ry Rx != Rx Ry
    R = np.asarray(_R_from_euler(a, a, 0.0))
    np.testing.assert_allclose(R, Ry(a) @ Rx(a), atol=1e-15)
    assert np.max(np.abs(R - Rx(a) @ Ry(a))) > 0.1


@SETTINGS
@given(theta=angle, sigma=angle, psi=angle)
def test_quat_from_euler_is_unit(theta, sigma, psi):
    assert abs(np.linalg.norm(np.asarray(_q_from_euler(theta, sigma, psi))) - 1.0) < 1e-14


@SETTINGS
@given(q=quaternion)
def test_rotation_matrix_orthonormal_for_any_q(q):
    assume(np.linalg.norm(q) > 1e-2)
    R = np.asarray(_rotation_matrix(jnp.asarray(q)))
    np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), rtol=0, atol=1e-12)
    assert abs(np.linalg.det(R) - 1.0) < 1e-12
    # R(q) depends only on the direction of q (and q, -q give the same rotation)
    qn = q / np.linalg.norm(q)
    np.testing.assert_allclose(np.asarray(_rotation_matrix(jnp.asarray(qn))), R, atol=1e-12)
    np.testing.assert_allclose(np.asarray(_rotation_matrix(jnp.asarray(-3.0 * q))), R, atol=1e-12)


def test_rotation_matrix_of_known_quaternion():
    # 90 degrees about the third (zeta / Z) axis, non-unit
    q = jnp.array([1.0, 0.0, 0.0, 1.0]) * 5.0
    np.testing.assert_allclose(np.asarray(_rotation_matrix(q)), Rz(math.pi / 2), atol=1e-15)


def test_rotation_matrix_broadcasts():
    rng = np.random.default_rng(0)
    qs = rng.normal(size=(2, 3, 4))
    Rs = np.asarray(rotation_matrix(jnp.asarray(qs)))
    assert Rs.shape == (2, 3, 3, 3)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(Rs[i, j], np.asarray(_rotation_matrix(jnp.asarray(qs[i, j]))), atol=1e-15)
    angles = rng.uniform(-3, 3, size=(3, 5))
    Q = np.asarray(quat_from_euler(*angles))
    assert Q.shape == (5, 4)
    for j in range(5):
        np.testing.assert_allclose(Q[j], np.asarray(_q_from_euler(*angles[:, j])), atol=1e-15)


@SETTINGS
@given(theta=theta_psi, sigma=sigma_regular, psi=theta_psi)
def test_euler_round_trip(theta, sigma, psi):
    out = np.asarray(_round_trip(theta, sigma, psi))
    np.testing.assert_allclose(out, [theta, sigma, psi], rtol=0, atol=1e-9)


@SETTINGS
@given(theta=theta_psi, sigma=sigma_regular, psi=theta_psi)
def test_euler_from_quat_is_sign_invariant(theta, sigma, psi):
    """q and -q are the same attitude; a non-unit q gives the same angles."""
    q = _q_from_euler(theta, sigma, psi)
    np.testing.assert_allclose(np.asarray(euler_from_quat(-2.5 * q)), [theta, sigma, psi], rtol=0, atol=1e-9)


@SETTINGS
@given(q=quaternion)
def test_first_row_is_row_zero(q):
    assume(np.linalg.norm(q) > 1e-2)
    qj = jnp.asarray(q)
    np.testing.assert_allclose(np.asarray(_first_row(qj)), np.asarray(_rotation_matrix(qj))[0], rtol=0, atol=1e-14)


def test_first_row_broadcasts():
    qs = jnp.asarray(np.random.default_rng(1).normal(size=(6, 4)))
    p1, p2, p3 = first_row(qs)
    np.testing.assert_allclose(np.stack([p1, p2, p3], -1), np.asarray(rotation_matrix(qs))[:, 0, :], atol=1e-14)


@SETTINGS
@given(theta=angle, sigma=angle, psi=angle, w1=rate, w2=rate, w3=rate, T=st.floats(min_value=0.1, max_value=1.0))
def test_quat_rate_constant_omega_matches_expm(theta, sigma, psi, w1, w2, w3, T):
    """dq = quat_rate(q, w) is the body-frame kinematics: R(t) = R0 expm(t [w]x)."""
    w = np.array([w1, w2, w3])
    q0 = _q_from_euler(theta, sigma, psi)
    qT = _rk4_constant_omega(q0, jnp.asarray(w), T)
    expected = np.asarray(_rotation_matrix(q0)) @ scipy.linalg.expm(T * hat(w))
    np.testing.assert_allclose(np.asarray(_rotation_matrix(qT)), expected, rtol=0, atol=1e-9)
    # the exact flow keeps |q| = 1; RK4 with h |w| < 1e-2 nearly does
    assert abs(float(jnp.linalg.norm(qT)) - 1.0) < 1e-9


def test_quat_rate_is_not_the_space_frame_rate():
    """Guard against q' = 1/2 (0, w) (x) q (space-frame w), which agrees only when R0 commutes."""
    w = np.array([0.3, -1.2, 2.0])
    q0 = _q_from_euler(0.7, -0.4, 1.1)
    qT = _rk4_constant_omega(q0, jnp.asarray(w), 1.0)
    R0 = np.asarray(_rotation_matrix(q0))
    wrong = scipy.linalg.expm(hat(w)) @ R0
    assert np.max(np.abs(np.asarray(_rotation_matrix(qT)) - wrong)) > 0.1


def test_quat_rate_value():
    q = jnp.array([0.5, 0.5, -0.5, 0.5])
    expected = 0.5 * np.asarray(quat_multiply(q, jnp.array([0.0, 1.0, 2.0, 3.0])))
    np.testing.assert_allclose(np.asarray(quat_rate(q, 1.0, 2.0, 3.0)), expected, atol=1e-15)


def test_quat_rate_broadcasts():
    qs = jnp.asarray(np.random.default_rng(2).normal(size=(3, 4)))
    expected = jax.vmap(lambda q: quat_rate(q, 0.1, 0.2, 0.3))(qs)
    np.testing.assert_allclose(np.asarray(quat_rate(qs, 0.1, 0.2, 0.3)), np.asarray(expected), atol=1e-15)


@SETTINGS
@given(theta=angle, sigma=angle, psi=angle, dtheta=rate, dsigma=rate, dpsi=rate)
def test_euler_kinematics_match_quaternion_rates(theta, sigma, psi, dtheta, dsigma, dpsi):
    angles, rates = jnp.array([theta, sigma, psi]), jnp.array([dtheta, dsigma, dpsi])
    w = np.asarray(_omega_from_euler_rates(angles, rates))
    assert abs(w[0]) < 1e-12  # a unit quaternion: conj(q) (x) dq has no scalar part
    expected = paper_body_rates(theta, sigma, psi, dtheta, dsigma, dpsi)
    np.testing.assert_allclose(w[1:], expected, rtol=0, atol=1e-12)
    # and quat_rate with that omega reproduces dq/dt
    q, dq = jax.jvp(lambda a: _q_from_euler(a[0], a[1], a[2]), (angles,), (rates,))
    np.testing.assert_allclose(np.asarray(quat_rate(q, *expected)), np.asarray(dq), rtol=0, atol=1e-12)


@SETTINGS
@given(theta=theta_psi, sigma=sigma_regular, psi=theta_psi)
def test_state_from_euler_euler_round_trip(theta, sigma, psi):
    s = State.from_euler(theta=theta, sigma=sigma, psi=psi, X1=1.0)
    np.testing.assert_allclose(np.asarray(s.euler), [theta, sigma, psi], rtol=0, atol=1e-9)


def test_state_paper_euler():
    np.testing.assert_allclose(np.asarray(State.paper().euler), [math.pi / 6, 0.0, 0.0], atol=1e-15)


def test_state_euler_normalises_q():
    s = State.from_euler(theta=0.3, sigma=-0.2, psi=1.0)
    scaled = s.replace(q=3.0 * jnp.asarray(s.q))
    np.testing.assert_allclose(np.asarray(scaled.euler), [0.3, -0.2, 1.0], atol=1e-12)


def test_normalise():
    q = jnp.array([[3.0, 0.0, 4.0, 0.0], [0.0, 0.0, 0.0, 2.0]])
    np.testing.assert_allclose(np.asarray(normalise(q)), [[0.6, 0.0, 0.8, 0.0], [0.0, 0.0, 0.0, 1.0]], atol=1e-15)
