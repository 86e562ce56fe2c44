"""simulate() under jit, vmap and grad; Status codes and messages; save-time conventions; flight_summary.

Compilation dominates the cost (seconds per distinct solve), so the solves are few, short
(tau <= 200) and shared: every unbatched flight below goes through one of a handful of
module-level jitted functions (``_fly``, ``_fly_final``, ...) whose compiled code is reused
across tests, and the flights themselves are module-scoped fixtures.

Expected values are written out here (status codes, messages, shapes, geometry of the
synthetic trajectories), not read back from the package.
"""

from __future__ import annotations

import functools
import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
from jaxboom import Params, State, Status, Trajectory
from jaxboom._metrics import flight_summary

T1 = 200.0
TS = np.linspace(0.0, T1, 41)  # save every 5 time units
K_GROUND = 0.05  # strong gravity: the paper's boomerang, launched at X1 = 20, lands at tau ~ 35
TIGHT = dict(rtol=1e-11, atol=1e-13)
N_LANES = 8

# One compiled solve per distinct static configuration; t1 and ts are traced, so flights with
# other t1 / ts values of the same shape reuse the compiled code.
_fly = jax.jit(jb.simulate, static_argnames=("model", "max_steps", "stop_at_ground"))
_fly_final = jax.jit(functools.partial(jb.simulate, **TIGHT))  # ts=None
_fly_final_fwd = jax.jit(functools.partial(jb.simulate, adjoint=diffrax.ForwardMode(), **TIGHT))

P = Params.paper()
S = State.paper()


def _axes(tree, batched: set[str], names: tuple[str, ...]):
    """vmap in_axes for a Params/State: 0 for the fields in ``batched``, None elsewhere."""
    treedef = jax.tree_util.tree_structure(tree)
    present = [n for n in names if getattr(tree, n) is not None]  # State.gamma=None has no leaf
    return jax.tree_util.tree_unflatten(treedef, [0 if n in batched else None for n in present])


P_AXES = _axes(P, {"cy1", "k"}, Params.fields())
S_AXES = _axes(S, {"Omega3"}, State.fields())
_vfly_params = jax.jit(jax.vmap(lambda p, s: jb.simulate(p, s, T1, ts=TS), in_axes=(P_AXES, None)))
_vfly_state = jax.jit(jax.vmap(lambda p, s: jb.simulate(p, s, T1, ts=TS), in_axes=(None, S_AXES)))


def lane(tree, i):
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def assert_tree_close(actual, expected, *, rtol, atol):
    """Same structure, shapes and values (inf entries must match exactly)."""
    assert jax.tree_util.tree_structure(actual) == jax.tree_util.tree_structure(expected)
    flat, _ = jax.tree_util.tree_flatten_with_path(actual)
    for (path, a), e in zip(flat, jax.tree_util.tree_leaves(expected), strict=True):
        a, e = np.asarray(a), np.asarray(e)
        name = jax.tree_util.keystr(path)
        assert a.shape == e.shape, name
        np.testing.assert_allclose(a, e, rtol=rtol, atol=atol, err_msg=name)


# --------------------------------------------------------------------------- flights


@pytest.fixture(scope="module")
def completed():
    return _fly(P, S, T1, ts=TS)


@pytest.fixture(scope="module")
def ground():
    return _fly(P.replace(k=K_GROUND), S, T1, ts=TS)


@pytest.fixture(scope="module")
def cy1_values():
    return np.linspace(4.0, 6.0, N_LANES)


@pytest.fixture(scope="module")
def batched_cy1(cy1_values):
    return _vfly_params(P.replace(cy1=jnp.asarray(cy1_values), k=jnp.full(N_LANES, P.k)), S)


# --------------------------------------------------------------------------- jit


def test_jit_matches_eager(completed):
    eager = jb.simulate(P, S, T1, ts=TS)
    assert int(eager.status) == Status.COMPLETED
    assert eager.ts.shape == (41,) and eager.state.q.shape == (41, 4)
    assert_tree_close(completed, eager, rtol=1e-12, atol=1e-12)
    # the flight went somewhere (so agreement is not between two trivial results)
    assert float(eager.final.Y1) > 50.0


def test_jitted_closure_matches_static_argnames_jit(completed):
    closure = jax.jit(lambda p, s: jb.simulate(p, s, T1, ts=TS))
    assert_tree_close(closure(P, S), completed, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- vmap


def test_vmap_over_params_shapes(batched_cy1):
    b = batched_cy1
    n = len(TS)
    assert b.ts.shape == (N_LANES, n)
    for name in State.fields():
        want = (N_LANES, n, 4) if name == "q" else (N_LANES, n)
        assert getattr(b.state, name).shape == want, name
        assert getattr(b.final, name).shape == want[:1] + want[2:], name
    assert b.t_end.shape == b.status.shape == b.n_steps.shape == (N_LANES,)
    np.testing.assert_array_equal(np.asarray(b.status), Status.COMPLETED)
    assert b.messages() == ["reached t1"] * N_LANES


def test_vmap_over_params_lanes_equal_unbatched(batched_cy1, cy1_values):
    finals = []
    for i, cy1 in enumerate(cy1_values):
        ref = _fly(P.replace(cy1=float(cy1)), S, T1, ts=TS)
        assert_tree_close(lane(batched_cy1, i), ref, rtol=1e-10, atol=1e-10)
        finals.append(np.asarray(ref.final.position))
    # the lift slope matters: the lanes are different flights
    assert np.min(np.abs(np.diff(np.array(finals)[:, 2]))) > 1e-3


def test_vmap_over_state_lanes_equal_unbatched():
    omegas = np.linspace(1.4, 1.8, N_LANES)
    b = _vfly_state(P, S.replace(Omega3=jnp.asarray(omegas)))
    assert b.state.Omega3.shape == (N_LANES, len(TS))
    assert b.final.q.shape == (N_LANES, 4)
    np.testing.assert_allclose(np.asarray(b.state.Omega3[:, 0]), omegas, rtol=0, atol=0)
    for i, om in enumerate(omegas):
        ref = _fly(P, S.replace(Omega3=float(om)), T1, ts=TS)
        assert_tree_close(lane(b, i), ref, rtol=1e-10, atol=1e-10)
    assert np.min(np.abs(np.diff(np.asarray(b.final.Omega3)))) > 1e-4


def test_vmap_one_failing_lane_does_not_spoil_others():
    cy1 = np.linspace(4.5, 5.5, N_LANES)
    k = np.full(N_LANES, P.k)
    bad = 3
    k[bad] = K_GROUND
    b = _vfly_params(P.replace(cy1=jnp.asarray(cy1), k=jnp.asarray(k)), S)
    want = np.full(N_LANES, int(Status.COMPLETED))
    want[bad] = Status.GROUND
    np.testing.assert_array_equal(np.asarray(b.status), want)
    assert b.messages()[bad] == "hit the ground (X1 = 0)"
    assert float(b.t_end[bad]) < 50.0
    np.testing.assert_array_equal(np.delete(np.asarray(b.t_end), bad), T1)
    for i in range(N_LANES):
        ref = _fly(P.replace(cy1=float(cy1[i]), k=float(k[i])), S, T1, ts=TS)
        assert_tree_close(lane(b, i), ref, rtol=1e-10, atol=1e-10)
    # completed lanes are fully finite; the failed lane is inf after its end
    ok = np.delete(np.asarray(b.state.X1), bad, axis=0)
    assert np.all(np.isfinite(ok))
    assert np.isinf(np.asarray(b.state.X1[bad, -1]))


# --------------------------------------------------------------------------- grad


def _params(theta, k):
    return P.replace(cx0=theta[0], cx1=theta[1], cy1=theta[2], k=k)


def _outputs(traj):
    return jnp.stack([traj.final.X1, traj.final.Y1, traj.final.Z1, traj.t_end])


def _loss(theta, k, t1, w_lin, w_sq, state):
    """w_lin . o + w_sq . o**2 with o = (final X1, Y1, Z1, t_end)."""
    o = _outputs(_fly_final(_params(theta, k), state, t1))
    return jnp.dot(w_lin, o) + jnp.dot(w_sq, o**2)


def _loss_fwd_mode(theta, k, t1, w_lin, w_sq, state):
    o = _outputs(_fly_final_fwd(_params(theta, k), state, t1))
    return jnp.dot(w_lin, o) + jnp.dot(w_sq, o**2)


_loss_jit = jax.jit(_loss)
_grad_jit = jax.jit(jax.grad(_loss))
_jacfwd_jit = jax.jit(jax.jacfwd(_loss_fwd_mode))

THETA = np.array([P.cx0, P.cx1, P.cy1])
ZERO4 = np.zeros(4)
SQ_POS = np.array([1.0, 1.0, 1.0, 0.0])  # sum of squared final positions
FINAL_Y1 = np.array([0.0, 1.0, 0.0, 0.0])
T_END = np.array([0.0, 0.0, 0.0, 1.0])


def central_fd(theta, k, t1, w_lin, w_sq, rel=1e-6):
    g = []
    for i in range(len(theta)):
        h = rel * abs(theta[i])
        e = np.zeros_like(theta)
        e[i] = h
        lp = float(_loss_jit(theta + e, k, t1, w_lin, w_sq, S))
        lm = float(_loss_jit(theta - e, k, t1, w_lin, w_sq, S))
        g.append((lp - lm) / (2 * h))
    return np.array(g)


@pytest.fixture(scope="module")
def grad_completed():
    return np.asarray(_grad_jit(THETA, P.k, 50.0, ZERO4, SQ_POS, S))


def test_grad_completed_flight_matches_fd(grad_completed):
    traj = _fly_final(_params(THETA, P.k), S, 50.0)
    assert int(traj.status) == Status.COMPLETED
    g = grad_completed
    assert g.shape == (3,) and np.all(np.isfinite(g))
    fd = central_fd(THETA, P.k, 50.0, ZERO4, SQ_POS)
    np.testing.assert_allclose(g, fd, rtol=1e-5)
    assert np.all(np.abs(g) > 1e-3)  # every coefficient matters


def test_jacfwd_forward_mode_matches_grad(grad_completed):
    jf = np.asarray(_jacfwd_jit(THETA, P.k, 50.0, ZERO4, SQ_POS, S))
    assert jf.shape == (3,)
    np.testing.assert_allclose(jf, grad_completed, rtol=1e-8)


@pytest.mark.parametrize("weights", [FINAL_Y1, T_END], ids=["final_Y1", "t_end"])
def test_grad_through_ground_event_matches_fd(weights):
    traj = _fly_final(_params(THETA, K_GROUND), S, T1)
    assert int(traj.status) == Status.GROUND
    assert float(traj.t_end) < T1
    g = np.asarray(_grad_jit(THETA, K_GROUND, T1, weights, ZERO4, S))
    assert np.all(np.isfinite(g))
    fd = central_fd(THETA, K_GROUND, T1, weights, ZERO4)
    np.testing.assert_allclose(g, fd, rtol=1e-5)
    assert np.all(np.abs(g) > 1e-3)


# --------------------------------------------------------------------------- statuses


def test_status_codes_and_messages():
    want = {
        0: ("COMPLETED", "reached t1"),
        1: ("GROUND", "hit the ground (X1 = 0)"),
        2: ("STALLED", "stalled: u fell below u_min, where the model is not valid"),
        3: ("MAX_STEPS", "failed: step limit (max_steps) reached before t1"),
        4: ("FAILED", "failed: non-finite state or solver error"),
    }
    assert [int(s) for s in Status] == list(want)
    for code, (name, msg) in want.items():
        assert Status(code).name == name
        assert Status(code).message == msg


def test_completed(completed):
    assert int(completed.status) == Status.COMPLETED
    assert completed.messages() == "reached t1"
    assert float(completed.t_end) == T1
    assert bool(np.all(completed.reached))
    np.testing.assert_allclose(np.asarray(completed.ts), TS, rtol=0, atol=1e-12)
    assert 0 < int(completed.n_steps) < 200_000


def test_final_equals_last_saved_state(completed):
    assert float(completed.ts[-1]) == T1
    assert_tree_close(completed.final, lane(completed.state, -1), rtol=1e-10, atol=1e-10)


def test_ts_none_saves_only_the_end():
    traj = _fly_final(P, S, 50.0)
    assert traj.ts.shape == (1,)
    assert float(traj.ts[0]) == float(traj.t_end) == 50.0
    for name in State.fields():
        assert getattr(traj.state, name).shape == ((1, 4) if name == "q" else (1,)), name
    assert_tree_close(lane(traj.state, 0), traj.final, rtol=0, atol=0)


def test_ground(ground):
    g = ground
    assert int(g.status) == Status.GROUND
    assert g.messages() == "hit the ground (X1 = 0)"
    t_end = float(g.t_end)
    assert 20.0 < t_end < 50.0
    assert abs(float(g.final.X1)) < 1e-9
    reached = np.asarray(g.reached)
    np.testing.assert_array_equal(reached, TS <= t_end)
    assert 0 < reached.sum() < len(TS)
    # samples before the end are the requested ones and finite; after it everything is inf
    np.testing.assert_allclose(np.asarray(g.ts)[reached], TS[reached], rtol=0, atol=1e-12)
    assert np.all(np.isinf(np.asarray(g.ts)[~reached]))
    for name in State.fields():
        x = np.asarray(getattr(g.state, name))
        assert np.all(np.isfinite(x[reached])), name
        assert np.all(np.isinf(x[~reached])), name
    assert np.all(np.asarray(g.state.X1)[reached] > 0)


@pytest.fixture(scope="module")
def no_stop():
    """The ground flight continued through X1 = 0, saved densely (dt = 0.05)."""
    return _fly(P.replace(k=K_GROUND), S, 50.0, ts=np.linspace(0.0, 50.0, 1001), stop_at_ground=False)


def test_stop_at_ground_false_goes_below_ground(no_stop):
    assert int(no_stop.status) == Status.COMPLETED
    assert float(no_stop.t_end) == 50.0
    x = np.asarray(no_stop.state.X1)
    assert np.all(np.isfinite(x))
    assert x.min() < -1.0


def test_ground_time_agrees_with_dense_crossing(ground, no_stop):
    ts, x = np.asarray(no_stop.ts), np.asarray(no_stop.state.X1)
    i = int(np.argmax(x < 0))
    assert i > 0 and x[i - 1] > 0
    t_lin = ts[i - 1] + (ts[i] - ts[i - 1]) * x[i - 1] / (x[i - 1] - x[i])
    t_end = float(ground.t_end)
    assert abs(t_lin - t_end) < 1e-4
    # Evaluate the continued flight at both estimates (same steps as the stopped flight up to
    # the event): the event time is the crossing to root-finder precision, the linear
    # interpolation of dense samples is not.
    ts2 = np.sort(np.concatenate([np.linspace(0.0, 50.0, 999), [t_end, t_lin]]))
    again = _fly(P.replace(k=K_GROUND), S, 50.0, ts=ts2, stop_at_ground=False)
    x2 = np.asarray(again.state.X1)
    x_at_event = x2[np.searchsorted(ts2, t_end)]
    x_at_lin = x2[np.searchsorted(ts2, t_lin)]
    assert abs(x_at_event) < 1e-9
    assert abs(x_at_lin) > 1e3 * max(abs(x_at_event), 1e-15)
    assert abs(float(ground.final.X1)) < 1e-9


def test_stalled():
    traj = _fly(P.replace(cx0=3.0), S, 400.0, ts=TS)
    assert int(traj.status) == Status.STALLED
    assert traj.messages() == "stalled: u fell below u_min, where the model is not valid"
    assert float(traj.t_end) < 400.0
    assert 0.0 < float(traj.final.u) < 1e-2  # default u_min


def test_max_steps():
    traj = _fly(P, S, T1, ts=TS, max_steps=10)
    assert int(traj.status) == Status.MAX_STEPS
    assert traj.messages() == "failed: step limit (max_steps) reached before t1"
    assert 1 <= int(traj.n_steps) <= 10  # accepted steps; the limit counts rejected ones too
    assert 0.0 < float(traj.t_end) < 5.0
    np.testing.assert_array_equal(np.asarray(traj.reached), TS <= float(traj.t_end))


def _nan_beyond_y1_3(t, y, p):
    d = jb.models.averaged.rhs(t, y, p)
    return jax.tree_util.tree_map(lambda a: jnp.where(y.Y1 > 3.0, jnp.nan, a), d)


def test_failed_on_nan_derivatives():
    traj = _fly(P, S, T1, ts=TS, model=_nan_beyond_y1_3)
    assert int(traj.status) == Status.FAILED  # not MAX_STEPS: the guarded controller gives up
    assert traj.messages() == "failed: non-finite state or solver error"
    assert int(traj.n_steps) < 1000
    assert float(traj.t_end) < 4.0
    assert 2.9 < float(traj.final.Y1) <= 3.0
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(traj.final))
    np.testing.assert_array_equal(np.asarray(traj.reached), TS <= float(traj.t_end))


# --------------------------------------------------------------------------- flight_summary


def synthetic(ts, X1, Y1, Z1, *, t_end=None, status=Status.COMPLETED, u_final=0.7, Omega3_final=1.2):
    """A hand-made Trajectory (leading batch axes allowed); samples after t_end are inf."""
    ts = jnp.asarray(ts)
    X1, Y1, Z1 = (jnp.broadcast_to(jnp.asarray(a, float), ts.shape) for a in (X1, Y1, Z1))
    t_end = ts[..., -1] if t_end is None else jnp.asarray(t_end, float)
    late = ts > t_end[..., None] if jnp.ndim(t_end) else ts > t_end
    inf = lambda a: jnp.where(late, jnp.inf, a)
    ones = jnp.ones_like(ts)
    q = jnp.stack([ones, 0 * ones, 0 * ones, 0 * ones], axis=-1)
    state = State(
        u=inf(ones),
        phi=inf(0 * ones),
        omega1=inf(0 * ones),
        omega2=inf(0 * ones),
        Omega3=inf(1.5 * ones),
        X1=inf(X1),
        Y1=inf(Y1),
        Z1=inf(Z1),
        q=jnp.where(late[..., None], jnp.inf, q),
    )
    bshape = ts.shape[:-1]
    f = lambda v: jnp.full(bshape, v, float)
    final = State(
        u=f(u_final),
        phi=f(0.0),
        omega1=f(0.0),
        omega2=f(0.0),
        Omega3=f(Omega3_final),
        X1=f(0.0),
        Y1=f(0.0),
        Z1=f(0.0),
        q=jnp.broadcast_to(jnp.array([1.0, 0, 0, 0]), bshape + (4,)),
    )
    return Trajectory(
        ts=inf(ts),
        state=state,
        final=final,
        t_end=jnp.broadcast_to(t_end, bshape),
        status=jnp.full(bshape, int(status), jnp.int32),
        n_steps=jnp.full(bshape, 123, jnp.int32),
    )


_summary = jax.jit(flight_summary)

PERIOD = 100.0
W = 2 * math.pi / PERIOD


def circle(ts, R=10.0, h=5.0):
    """Circle of radius R in the plane X1 = h through the launch point (h, 0, 0)."""
    return h, R * (1 - jnp.cos(W * ts)), R * jnp.sin(W * ts)


def test_summary_circle():
    ts = jnp.linspace(0.0, PERIOD, 201)
    s = _summary(synthetic(ts, *circle(ts)))
    assert float(s.t_turn) == pytest.approx(PERIOD / 2, abs=1e-12)
    assert float(s.far_distance) == pytest.approx(20.0, abs=1e-10)
    assert float(s.t_closest) == pytest.approx(PERIOD, abs=1e-12)
    assert float(s.closest_distance) < 1e-6
    np.testing.assert_allclose(np.asarray(s.closest_point), [5.0, 0.0, 0.0], atol=1e-6)
    assert float(s.max_height) == 5.0
    assert float(s.u_final) == 0.7 and float(s.Omega3_final) == 1.2
    assert float(s.t_end) == PERIOD and int(s.status) == Status.COMPLETED


def test_summary_parabolic_refinement_between_samples():
    # 1.5 turns sampled every 0.75; the launch point lies 1 below the circle's plane, so the
    # closest return after the turn is distance 1 at tau = 100, between samples 99.75 and 100.5.
    ts = jnp.linspace(0.0, 1.5 * PERIOD, 201)
    traj = synthetic(ts, *circle(ts))
    launch = jnp.array([4.0, 0.0, 0.0])
    s = _summary(traj, launch)
    assert abs(float(s.t_turn) - PERIOD / 2) <= 0.75 / 2
    assert float(s.far_distance) == pytest.approx(math.sqrt(401.0), abs=1e-3)
    d = np.linalg.norm(np.asarray(traj.position) - np.asarray(launch), axis=-1)
    after = np.asarray(ts) >= float(s.t_turn)
    raw = d[after].min()
    raw_t = np.asarray(ts)[after][np.argmin(d[after])]
    assert abs(raw - 1.0) > 1e-3  # the raw sample minimum is visibly off ...
    assert abs(float(s.closest_distance) - 1.0) < 1e-5  # ... the refined one is not
    assert abs(float(s.closest_distance) - 1.0) < 1e-2 * abs(raw - 1.0)
    assert abs(float(s.t_closest) - PERIOD) < 1e-2 < abs(raw_t - PERIOD)
    np.testing.assert_allclose(np.asarray(s.closest_point), [5.0, 0.0, 0.0], atol=1e-3)


def test_summary_max_height_ignores_unreached_samples():
    ts = jnp.linspace(0.0, 100.0, 201)
    X1 = 5.0 + 3.0 * jnp.sin(math.pi * ts / 100.0)
    full = _summary(synthetic(ts, X1, ts, 0.0))
    assert float(full.max_height) == pytest.approx(8.0, abs=1e-12)
    assert float(full.t_max_height) == pytest.approx(50.0, abs=1e-12)
    cut = _summary(synthetic(ts, X1, ts, 0.0, t_end=40.0, status=Status.GROUND))
    assert float(cut.max_height) == pytest.approx(5.0 + 3.0 * math.sin(0.4 * math.pi), abs=1e-12)
    assert float(cut.t_max_height) == pytest.approx(40.0, abs=1e-12)
    assert float(cut.t_end) == 40.0 and int(cut.status) == Status.GROUND


# Regression: flight_summary used to fall back to the last *saved* sample (index n - 1) when
# the distance from launch never decreases; for a flight that ended early that sample is
# unreached (inf), which made the launch point itself the "closest return".


def test_summary_no_turn_before_end_synthetic():
    # straight outbound line, flight ends at tau = 40 before any turn
    ts = jnp.linspace(0.0, 100.0, 201)
    cut = _summary(synthetic(ts, 5.0, ts, 0.0, t_end=40.0, status=Status.GROUND))
    assert float(cut.t_turn) == pytest.approx(40.0, abs=1e-12)
    assert float(cut.far_distance) == pytest.approx(40.0, abs=1e-9)
    assert float(cut.t_closest) >= float(cut.t_turn)


def test_summary_of_ground_flight(ground):
    s = _summary(ground)
    assert float(s.max_height) == 20.0 and float(s.t_max_height) == 0.0  # it only falls
    assert float(s.t_end) == float(ground.t_end)
    assert int(s.status) == Status.GROUND
    assert float(s.u_final) == float(ground.final.u)
    assert np.all(np.isfinite(np.asarray(s.closest_point)))


def test_summary_of_ground_flight_without_turn(ground):
    reached = np.asarray(ground.reached)
    pos = np.asarray(ground.position)[reached]
    d = np.linalg.norm(pos - pos[0], axis=-1)
    assert np.all(np.diff(d) > 0)  # this flight lands before it turns
    s = _summary(ground)
    assert float(s.t_turn) == pytest.approx(float(np.asarray(ground.ts)[reached][-1]))
    assert float(s.far_distance) == pytest.approx(d[-1])
    assert float(s.t_closest) >= float(s.t_turn)
    assert float(s.closest_distance) > 0.0


def test_summary_under_vmap():
    radii = jnp.array([5.0, 10.0, 15.0, 20.0])
    heights = jnp.array([2.0, 4.0, 6.0, 8.0])
    ts = jnp.linspace(0.0, PERIOD, 201)
    trajs = jax.vmap(lambda R, h: synthetic(ts, *circle(ts, R, h)))(radii, heights)
    assert trajs.ts.shape == (4, 201) and trajs.state.q.shape == (4, 201, 4)
    s = jax.jit(jax.vmap(flight_summary))(trajs)
    np.testing.assert_allclose(np.asarray(s.far_distance), 2 * np.asarray(radii), atol=1e-10)
    np.testing.assert_allclose(np.asarray(s.t_turn), PERIOD / 2, atol=1e-12)
    np.testing.assert_allclose(np.asarray(s.max_height), np.asarray(heights), atol=0)
    assert s.closest_point.shape == (4, 3)
    assert np.all(np.asarray(s.closest_distance) < 1e-6)
    # broadcasting over the batch axis (no vmap) gives the same numbers
    direct = _summary(trajs)
    for name in s._fields:
        np.testing.assert_allclose(
            np.asarray(getattr(s, name)), np.asarray(getattr(direct, name)), atol=1e-12, err_msg=name
        )
    # and each lane equals the unbatched summary
    for i in range(4):
        one = _summary(lane(trajs, i))
        np.testing.assert_allclose(float(one.far_distance), float(s.far_distance[i]), atol=1e-12)
