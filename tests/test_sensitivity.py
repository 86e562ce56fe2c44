"""Forward-mode derivatives of the fused engine by internal numerical differentiation (IND).

``derivatives="ind"`` (the default) and ``"ind-central"`` against ``"ad"`` (``jax.jvp`` through
the loop: the same derivative of the numerical flight with its steps held fixed, computed
exactly), on the semi-body layout (parameters and initial state), on the full body (release,
landing point), for save-time tangents, and for the paths that must fall back to ``"ad"``.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
from jaxboom import simulate_fast

P, S = jb.Params.paper(), jb.State.paper()
TS = jnp.linspace(0.0, 300.0, 7)


def _flight(z, derivatives, ts=TS, t1=300.0, **kw):
    """Saved positions as a function of (cx0, cx1, cy1, u0)."""
    p = P.replace(cx0=z[0], cx1=z[1], cy1=z[2])
    s = S.replace(u=z[3])
    return simulate_fast(p, s, t1, ts=ts, derivatives=derivatives, **kw).position


Z0 = jnp.array([0.01, 4.0, 5.0, float(S.u)])


@pytest.fixture(scope="module")
def jac_ad():
    return np.asarray(jax.jit(jax.jacfwd(lambda z: _flight(z, "ad")))(Z0))


def _col_err(a, b):
    """Largest difference per Jacobian column, relative to the column's largest entry."""
    a, b = np.asarray(a), np.asarray(b)
    axes = tuple(range(a.ndim - 1))
    return np.max(np.abs(a - b), axis=axes) / np.max(np.abs(b), axis=axes)


@pytest.mark.parametrize(("derivatives", "tol"), [("ind", 5e-6), ("ind-central", 5e-8)])
def test_ind_matches_the_jvp_through_the_loop(jac_ad, derivatives, tol):
    """Four columns (three parameters, one initial-state component) at seven saved times.

    A wrong quotient (a missing delta, the wrong lane, the wrong sign of the central pair)
    is off by O(1); forward differences reach 2e-6 of a column here, central ~1e-8.
    """
    jac = np.asarray(jax.jit(jax.jacfwd(lambda z: _flight(z, derivatives)))(Z0))
    err = _col_err(jac, jac_ad)
    assert np.all(err < tol), err
    assert np.all(np.max(np.abs(jac_ad), axis=(0, 1)) > 0)  # every column is non-trivial


@pytest.mark.slow  # 3 Jacobians, one at rtol 1e-11: 35-45 s
def test_controlled_tangents_follow_the_tolerance(jac_ad):
    """``control_tangents=True``: the controller watches the perturbed lanes' tangents too, so
    at a loose rtol (1e-3) the derivative is as good as the flight's tolerance allows.

    Against ``"ad"`` at rtol 1e-11 (the jvp through the loop, converged): measured, the plain
    forward quotient at rtol 1e-3 is off by up to 6.7e-4 of a column (its steps were chosen for
    the flight alone), the controlled one by 1.2e-6 (forward differences' own floor ~2e-6).
    """
    tight = np.asarray(jax.jit(jax.jacfwd(lambda z: _flight(z, "ad", rtol=1e-11, atol=1e-14)))(Z0))
    assert np.all(_col_err(jac_ad, tight) < 1e-5)  # the reference has converged
    loose = dict(rtol=1e-3, atol=1e-6)
    plain = np.asarray(jax.jit(jax.jacfwd(lambda z: _flight(z, "ind", **loose)))(Z0))
    ctrl = np.asarray(jax.jit(jax.jacfwd(lambda z: _flight(z, "ind", control_tangents=True, **loose)))(Z0))
    assert np.all(_col_err(ctrl, tight) < 1e-5), _col_err(ctrl, tight)
    assert np.max(_col_err(plain, tight)) > 1e-4, _col_err(plain, tight)  # the control is what helps


def test_control_tangents_must_be_a_bool():
    with pytest.raises(TypeError, match="control_tangents must be True or False"):
        simulate_fast(P, S, 10.0, control_tangents="yes")


def test_the_primal_of_the_jvp_is_the_flight_itself():
    """The group's lead flies exactly the flight: its steps are its own, not its copies'."""
    y, dy = jax.jvp(lambda z: _flight(z, "ind"), (Z0,), (jnp.array([1.0, 0.0, 0.0, 0.0]),))
    # equal to rounding: the vectorised arithmetic of 2 lanes and of 1 may differ in the last bit
    np.testing.assert_allclose(np.asarray(y), np.asarray(_flight(Z0, "ind")), rtol=1e-13)
    assert np.all(np.isfinite(np.asarray(dy)))


def test_zero_tangents_are_exact_zeros():
    """A zero direction flies a copy identical to the lead: exact zeros, not rounding."""
    _, dy = jax.jvp(lambda z: _flight(z, "ind"), (Z0,), (jnp.zeros(4),))
    np.testing.assert_array_equal(np.asarray(dy), 0.0)


def test_a_row_that_is_zero_up_to_rounding_does_not_shrink_the_step():
    """Regression: the perturbation was scaled by each row's own magnitude, so a row that is zero
    up to rounding (here omega1 = 1e-17, as a rotated release velocity gives) made delta ~1e-24
    and the derivative exactly 0 (``jaxboom aim``'s direction column). Rows below 0.1 now count
    as 0.1."""

    def final(t, derivatives):
        s = S.replace(omega1=1e-17 + t, u=S.u + t)
        return simulate_fast(P, s, 100.0, derivatives=derivatives).final.position

    zero = jnp.asarray(0.0)
    _, d_ind = jax.jvp(lambda t: final(t, "ind"), (zero,), (jnp.asarray(1.0),))
    _, d_ad = jax.jvp(lambda t: final(t, "ad"), (zero,), (jnp.asarray(1.0),))
    assert np.max(np.abs(np.asarray(d_ad))) > 1.0
    assert _col_err(np.asarray(d_ind)[:, None], np.asarray(d_ad)[:, None])[0] < 1e-5


def test_save_time_tangents_move_the_save_along_the_flight():
    """d position(ts)/d ts is the velocity at the save, checked against dense-output differences
    (in dense mode the steps do not depend on ts, so the quotient is the interpolant's slope)."""

    def pos(shift):
        return simulate_fast(P, S, 300.0, ts=TS[1:-1] + shift, save="dense", rtol=1e-10, atol=1e-12).position

    _, d = jax.jvp(pos, (jnp.asarray(0.0),), (jnp.asarray(1.0),))
    h = 1e-3
    fd = (np.asarray(pos(h)) - np.asarray(pos(-h))) / (2 * h)
    assert np.max(np.abs(np.asarray(d) - fd)) < 1e-6 * np.max(np.abs(fd))


def test_model_array_tangents_take_the_jvp_through_the_loop():
    """A tangent on the model's own arrays (a tabulated polar, a design's geometry) cannot ride
    in perturbed lanes (one model per batch): "ind" must give exactly "ad"'s derivative."""
    base = jb.models.TabulatedPolar.from_law(jb.models.BoundedLaw(), P, n=31)

    def final(scale, derivatives):
        law = jb.models.TabulatedPolar(base.alpha, base.cx * scale, base.cy * scale)
        m = jb.models.Strip(law=law, n_gamma=8, n_span=2)
        return simulate_fast(P, S, 60.0, model=m, derivatives=derivatives).final.position

    one = jnp.asarray(1.0)
    _, d_ind = jax.jvp(lambda s: final(s, "ind"), (one,), (one,))
    _, d_ad = jax.jvp(lambda s: final(s, "ad"), (one,), (one,))
    np.testing.assert_allclose(np.asarray(d_ind), np.asarray(d_ad), rtol=1e-12)
    assert np.max(np.abs(np.asarray(d_ad))) > 0


@pytest.mark.slow  # 2 compilations of a 300-tau Jacobian: 35-50 s
def test_vmap_of_jacfwd_over_flights():
    """A vmap over flights around jacfwd (each flight its own group) equals jacfwd per flight."""
    zs = jnp.stack([Z0, Z0 * jnp.array([1.1, 0.9, 1.05, 1.0])])
    f = lambda z: _flight(z, "ind")
    batched = np.asarray(jax.vmap(jax.jacfwd(f))(zs))
    for i in range(2):
        one = np.asarray(jax.jacfwd(f)(zs[i]))
        assert np.all(_col_err(batched[i], one) < 1e-9)


@pytest.mark.slow  # a body flight's ind and ad Jacobians: 50-75 s
@pytest.mark.xla_defaults  # on the legacy emitters a step flips: ind and ad then differ by 1.4-2.8%
def test_body_release_derivatives_reach_the_landing_point_and_ended_saves_have_none():
    """The full body (fly): d(landing point, landing time, saves)/d(release speed, spin), ind
    against ad; the saves after the landing (inf) get zero tangents, not NaN.

    On the C2 ("smooth") polar: with the NACA table's linear interpolation the frozen-step flight
    has a kink wherever an element's angle of attack crosses a table node, and its difference
    quotients depend on the scale (ind, ind-central and ad differ by 1-8% at rtol 1e-6, by 1%
    at 1e-9). On the C2 polar ind and ad agree to 4e-5 of a column.
    """
    polar = jb.naca0012(interpolation="smooth")
    b = jb.Boomerang.from_blades(n_blades=3, length=0.25, chord=0.05, mass=0.09, tip_mass=0.005, polar=polar)
    model = jb.models.BladeElement(b, inflow="none", n_elements=4)
    ts = jnp.linspace(0.0, 4.0, 9)  # it lands at about 3.07 s

    def land(x, derivatives):
        throw = jb.Throw(speed=x[0], spin=x[1], layover=60.0, elevation=-10.0, height=0.6)
        fl = jb.fly(model, throw, 4.0, ts=ts, derivatives=derivatives)
        return (jnp.concatenate([fl.final.position, fl.t_end[None]]), fl.position), (fl.status, fl.position)

    x0 = jnp.array([20.0, 10.0])
    (j_ind, js_ind), (st, saved) = jax.jacfwd(lambda x: land(x, "ind"), has_aux=True)(x0)
    # ad flown in the IND group's vector width (1 + 2 lanes): XLA may round a lane differently
    # at another width, and at rtol 1e-6 a borderline step then flips (measured: 807 steps
    # alone, 811 in 3 lanes) and moves this derivative by up to 5% (the map's own sensitivity)
    (j_ad, _), _ = jax.vmap(jax.jacfwd(lambda x: land(x, "ad"), has_aux=True))(jnp.stack([x0] * 3))
    j_ad = jax.tree_util.tree_map(lambda a: a[0], j_ad)
    assert int(st) == int(jb.Status.GROUND)
    err = _col_err(j_ind, j_ad)
    assert np.all(err < 2e-4), err
    assert np.max(np.abs(np.asarray(j_ad)[3])) > 0  # the landing time moves with the release
    ended = ~np.isfinite(np.asarray(saved))
    assert ended.any() and (~ended).any()
    js = np.asarray(js_ind)  # (9, 3, 2)
    assert np.all(np.isfinite(js))
    np.testing.assert_array_equal(js[ended], 0.0)


def test_unknown_derivatives_mode_is_refused():
    with pytest.raises(ValueError, match="derivatives must be one of"):
        simulate_fast(P, S, 10.0, derivatives="fd")
