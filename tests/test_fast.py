"""simulate_fast (fused solvers) against the reference simulate: every fast path, every status."""

import json
import os
import subprocess
import sys
import textwrap

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxboom as jb
from jaxboom import Status, simulate_fast
from jaxboom import _engine as E
from jaxboom._engine import _layout as L
from jaxboom._engine import _loop, _tableaus

S = jb.State.paper()
P = jb.Params.paper()
T1 = 600.0
N = 6


def _perturbed(n, seed=0):
    rng = np.random.default_rng(seed)
    return jb.Params(**{f: float(getattr(P, f)) * (1 + 0.05 * rng.standard_normal(n)) for f in jb.Params.fields()})


PB = _perturbed(N)


def _rows(state):
    """The 12 model components as an (n, 12) array."""
    q = np.asarray(state.q)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    cols = [np.asarray(getattr(state, f)) for f in jb.State.fields() if f != "q"]
    return np.concatenate([np.stack(cols, axis=-1), q], axis=-1)


@pytest.fixture(scope="module")
def reference():
    fly = jax.jit(
        jax.vmap(lambda p: jb.simulate(p, S, T1, rtol=1e-12, atol=1e-13, solver=diffrax.Dopri8(), stop_at_ground=False))
    )
    return fly(PB)


@pytest.fixture(scope="module")
def fast_dopri5():
    return jax.jit(lambda p: simulate_fast(p, S, T1, method="dopri5", stop_at_ground=False, lanes=4))(PB)


@pytest.fixture(scope="module")
def fast_kencarp4():
    return jax.jit(lambda p: simulate_fast(p, S, T1, rtol=3e-5, atol=3e-8, stop_at_ground=False, lanes=4))(PB)


def _pos_err(traj, ref):
    a, b = np.asarray(traj.final.position), np.asarray(ref.final.position)
    return np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b, axis=-1)


def test_dopri5_matches_reference(fast_dopri5, reference):
    assert np.all(np.asarray(fast_dopri5.status) == Status.COMPLETED)
    np.testing.assert_allclose(np.asarray(fast_dopri5.t_end), T1, rtol=0, atol=0)
    assert _pos_err(fast_dopri5, reference).max() < 1e-9
    np.testing.assert_allclose(_rows(fast_dopri5.final), _rows(reference.final), rtol=1e-7, atol=1e-7)


def test_kencarp4_matches_reference(fast_kencarp4, reference):
    """The benchmark tolerance (3e-5, 3e-8) keeps final positions within 1e-6 relative."""
    assert np.all(np.asarray(fast_kencarp4.status) == Status.COMPLETED)
    err = _pos_err(fast_kencarp4, reference)
    assert err.max() < 1e-6
    assert err.max() > 1e-12  # a genuinely different (looser) discretisation, not a copy
    np.testing.assert_allclose(_rows(fast_kencarp4.final), _rows(reference.final), rtol=1e-5, atol=1e-6)


def test_kencarp4_takes_fewer_steps_than_dopri5(fast_dopri5, fast_kencarp4, reference):
    """The IMEX split removes the stability bound of the nutation mode (see the module doc)."""
    assert np.all(np.asarray(fast_kencarp4.n_steps) < 0.7 * np.asarray(fast_dopri5.n_steps))
    # dopri5 takes about as many steps as diffrax's Dopri5 with the same controller family
    ref_steps = np.asarray(
        jax.jit(jax.vmap(lambda p: jb.simulate(p, S, T1, rtol=1e-6, atol=1e-9, solver=diffrax.Dopri5()).n_steps))(PB)
    )
    np.testing.assert_allclose(np.asarray(fast_dopri5.n_steps), ref_steps, rtol=0.1)


def test_lane_refill_is_exact():
    """Lanes compute independently: 1, 2 or all N lanes give the same flights (to rounding: XLA
    vectorises a width-1 loop differently) and the same step counts."""
    outs = [simulate_fast(PB, S, 100.0, method="dopri5", lanes=lanes, stop_at_ground=False) for lanes in (1, 2, N)]
    for o in outs[1:]:
        np.testing.assert_allclose(np.asarray(o.final.Y1), np.asarray(outs[0].final.Y1), rtol=1e-12)
        np.testing.assert_array_equal(np.asarray(o.n_steps), np.asarray(outs[0].n_steps))


@pytest.mark.slow  # 3 compilations of differentiated flights: 40-65 s
def test_grouped_lanes_refill_like_one_wide_block():
    """Regression (2026-12-20): the refill writes finished lanes one by one, and a group of
    internally differentiated lanes (the flight and its 3 perturbed copies) keeps the engine's
    lanes. With 2 groups in 8 lanes the 6 flights' groups refill 4 times; the Jacobian of the
    final positions and the metrics must be those of one block wide enough for all (24 lanes),
    and the Jacobian that of jax.jvp through the loop (``derivatives="ad"``)."""
    c0 = jnp.stack([PB.cx0, PB.cx1, PB.cy1])  # (3, N)

    def run(c, lanes, derivatives="ind"):
        tr = simulate_fast(
            PB.replace(cx0=c[0], cx1=c[1], cy1=c[2]),
            S,
            200.0,
            rtol=1e-7,
            atol=1e-10,
            lanes=lanes,
            metrics=True,
            derivatives=derivatives,
            devices=1,
        )
        return tr.final.position, jnp.stack([tr.metrics.max_height, tr.metrics.max_range, tr.metrics.closest_distance])

    def jac(lanes, derivatives="ind"):
        basis = jnp.broadcast_to(jnp.eye(3)[:, :, None], (3, 3, N))
        return jax.vmap(lambda v: jax.jvp(lambda c: run(c, lanes, derivatives), (c0,), (v,)), out_axes=(None, 0))(basis)

    (pos8, top8), (dpos8, dtop8) = jac(8)
    (pos24, top24), (dpos24, dtop24) = jac(24)
    np.testing.assert_allclose(np.asarray(pos8), np.asarray(pos24), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(top8), np.asarray(top24), rtol=1e-13)
    # difference quotients: lane-width rounding (1e-16) over a 1e-7 perturbation
    np.testing.assert_allclose(np.asarray(dpos8), np.asarray(dpos24), rtol=1e-7, atol=1e-7 * np.abs(dpos24).max())
    (_, _), (dpos_ad, _) = jac(8, "ad")
    scale = np.abs(np.asarray(dpos_ad)).max()
    assert np.abs(np.asarray(dpos8) - np.asarray(dpos_ad)).max() < 1e-4 * scale
    assert np.all(np.isfinite(np.asarray(dtop8)))
    np.testing.assert_allclose(np.asarray(dtop8), np.asarray(dtop24), rtol=1e-7, atol=1e-7 * np.abs(dtop24).max())


def test_unbatched_call_and_broadcasting():
    one = simulate_fast(P, S, 100.0, method="dopri5", stop_at_ground=False)
    assert np.shape(one.final.u) == () and np.shape(one.final.q) == (4,) and np.shape(one.ts) == (1,)
    batch = simulate_fast(P.replace(cy1=jnp.array([5.0, 5.2])), S, 100.0, method="dopri5", stop_at_ground=False)
    assert np.shape(batch.final.u) == (2,) and np.shape(batch.final.q) == (2, 4)
    assert np.shape(batch.state.q) == (2, 1, 4)
    np.testing.assert_allclose(np.asarray(batch.final.Y1)[0], float(one.final.Y1), rtol=1e-13)


def test_n_wings_scaling_matches_simulate():
    model = jb.models.Averaged(n_wings=3)
    fast = simulate_fast(P, S, 200.0, method="dopri5", model=model, rtol=1e-10, atol=1e-12, stop_at_ground=False)
    ref = jb.simulate(P, S, 200.0, model=model, rtol=1e-11, atol=1e-13, stop_at_ground=False)
    np.testing.assert_allclose(np.asarray(fast.final.position), np.asarray(ref.final.position), rtol=1e-8)


@pytest.mark.parametrize("method", E.METHODS)
def test_ground_event_matches_simulate(method):
    heavy = P.replace(k=0.05)  # lands at tau ~ 35
    fast = simulate_fast(heavy, S, 200.0, method=method, rtol=1e-8, atol=1e-10)
    ref = jb.simulate(heavy, S, 200.0, rtol=1e-10, atol=1e-12)
    assert int(fast.status) == Status.GROUND == int(ref.status)
    assert abs(float(fast.final.X1)) < 1e-9
    np.testing.assert_allclose(float(fast.t_end), float(ref.t_end), rtol=1e-7)
    np.testing.assert_allclose(np.asarray(fast.final.position), np.asarray(ref.final.position), atol=1e-6)


def test_stalled_and_max_steps():
    stalled = simulate_fast(P.replace(cx0=3.0), S, 400.0, method="kencarp4")
    assert int(stalled.status) == Status.STALLED and float(stalled.final.u) < 1e-2 and float(stalled.t_end) < 400
    ref = jb.simulate(P.replace(cx0=3.0), S, 400.0)
    np.testing.assert_allclose(float(stalled.t_end), float(ref.t_end), rtol=0.05)
    maxed = simulate_fast(P, S, T1, max_steps=10)
    assert int(maxed.status) == Status.MAX_STEPS and int(maxed.n_steps) <= 10 and float(maxed.t_end) < T1


def test_failing_lane_does_not_spoil_the_others():
    """A non-finite lane is retried with quarter steps and then reported FAILED on its own."""
    Prows = L.param_rows(P, jnp.zeros(3), jnp.float64)[:, None] * jnp.ones((1, 3))
    Y0 = L.state_rows(S, False, jnp.float64)[:, None] * jnp.ones((1, 3))
    Y0 = Y0.at[L.U, 1].set(jnp.nan)
    cfg = E.Config("dopri5", 1e-6, 1e-9, 2, 1000, False, 1e-2, False, "clip", 0, False, 1)
    f = L.derivative(jb.models.Averaged(), False)
    settings = jnp.stack([jnp.full(3, 0.1), jnp.ones(3)])  # first steps, tolerance factors
    res = _loop.solve_block(f, lambda p: p[1], Prows, Y0, settings, jnp.zeros((3, 1)), 0.0, 50.0, cfg)
    assert np.asarray(res["status"]).tolist() == [Status.COMPLETED, Status.FAILED, Status.COMPLETED]
    np.testing.assert_array_equal(np.asarray(res["Y"][:, 0]), np.asarray(res["Y"][:, 2]))
    assert int(res["steps"][1]) == 0


def test_forward_mode_derivative_matches_fd_and_simulate():
    """d (final position) / d cy1 through the fused loop (steps frozen) = FD = simulate's jacfwd."""

    def pos(cy1):
        return simulate_fast(P.replace(cy1=cy1), S, 300.0, rtol=1e-8, atol=1e-11, stop_at_ground=False).final.position

    jac = np.asarray(jax.jit(jax.jacfwd(pos))(5.0))
    h = 1e-4
    fd = (np.asarray(pos(5.0 + h)) - np.asarray(pos(5.0 - h))) / (2 * h)
    ref = np.asarray(
        jax.jacfwd(
            lambda c: (
                jb.simulate(
                    P.replace(cy1=c),
                    S,
                    300.0,
                    rtol=1e-10,
                    atol=1e-12,
                    stop_at_ground=False,
                    adjoint=diffrax.ForwardMode(),
                ).final.position
            )
        )(5.0)
    )
    scale = np.abs(ref).max()
    assert np.abs(jac - ref).max() < 1e-5 * scale
    assert np.abs(jac - fd).max() < 1e-5 * scale


def test_ground_derivative_includes_the_landing_time():
    """With the Newton correction the landing point's derivative is the implicit-function one."""

    def land(k):
        return simulate_fast(P.replace(k=k), S, 200.0, rtol=1e-9, atol=1e-11).final.Y1

    d = float(jax.jacfwd(land)(0.05))
    h = 1e-6
    fd = (float(land(0.05 + h)) - float(land(0.05 - h))) / (2 * h)
    assert abs(d - fd) < 1e-4 * abs(fd)


@settings(max_examples=8, deadline=None)
@given(st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3))
def test_methods_agree_on_random_coefficients(dev):
    p = P.replace(cx0=0.01 * (1 + dev[0]), cx1=4.0 * (1 + dev[1]), cy1=5.0 * (1 + dev[2]))
    a = _kc_jit(p)
    b = _dp_jit(p)
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6)


_kc_jit = jax.jit(lambda p: simulate_fast(p, S, 300.0, rtol=1e-7, atol=1e-10, stop_at_ground=False).final.position)
_dp_jit = jax.jit(
    lambda p: simulate_fast(p, S, 300.0, method="dopri5", rtol=1e-7, atol=1e-10, stop_at_ground=False).final.position
)


def test_tableaus():
    """The engine's tableaus are diffrax's, and consistent (rows sum to c, b sums to 1, e to 0)."""
    from diffrax._solver import kencarp4 as kc

    K, D = _tableaus.KENCARP4, _tableaus.DOPRI5
    for ours, theirs in ((K.ae, kc._explicit_tableau.a_lower), (K.ai, kc._implicit_tableau.a_lower)):
        for a, b in zip(ours, theirs, strict=True):
            np.testing.assert_allclose(a, np.asarray(b), rtol=1e-15)
    np.testing.assert_allclose(K.b, np.asarray(kc._b_sol), rtol=1e-15)
    c = np.asarray(kc._c)
    np.testing.assert_allclose([sum(r) + K.gamma for r in K.ai], c, rtol=1e-12)
    np.testing.assert_allclose([sum(r) for r in K.ae], c, rtol=1e-12)
    np.testing.assert_allclose(sum(K.b), 1.0, rtol=1e-14)
    assert abs(sum(K.e)) < 1e-15
    np.testing.assert_allclose([sum(r) for r in D.a], [1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0], rtol=1e-14)
    np.testing.assert_allclose(D.b[:5], [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784], rtol=1e-14)
    np.testing.assert_allclose(sum(D.b), 1.0, rtol=1e-14)
    assert abs(sum(D.e)) < 1e-15 and D.fsal and D.a[-1] == D.b


def test_trig_free_rhs_equals_the_model():
    """The fused right-hand side is the averaged model's, row for row, at random states."""
    rng = np.random.default_rng(1)
    n = 50
    q = rng.standard_normal((n, 4))
    state = jb.State(
        u=rng.uniform(0.3, 1.5, n),
        phi=rng.uniform(-0.5, 0.5, n),
        omega1=rng.normal(0, 0.05, n),
        omega2=rng.normal(0, 0.05, n),
        Omega3=rng.uniform(0.5, 3, n),
        X1=rng.uniform(1, 50, n),
        Y1=rng.normal(0, 10, n),
        Z1=rng.normal(0, 10, n),
        q=q / np.linalg.norm(q, axis=-1, keepdims=True),
    )
    Pn = _perturbed(n, seed=2)
    Y = L.state_rows(state, False, jnp.float64)
    fast = np.asarray(L.derivative(jb.models.Averaged(), False)(L.param_rows(Pn, jnp.zeros(3), jnp.float64), Y, 0.0))
    ref = jax.vmap(lambda s, p: jb.models.averaged.rhs(0.0, s, p))(state, Pn)
    for row, name in ((L.U, "u"), (L.PHI, "phi"), (L.W1, "omega1"), (L.W2, "omega2"), (L.W3, "Omega3")):
        np.testing.assert_allclose(fast[row], np.asarray(getattr(ref, name)), rtol=1e-12, atol=1e-15)
    for row, name in ((L.X, "X1"), (L.Y, "Y1"), (L.Z, "Z1")):
        np.testing.assert_allclose(fast[row], np.asarray(getattr(ref, name)), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fast[L.QW : L.QZ + 1].T, np.asarray(ref.q), rtol=1e-12, atol=1e-15)
    phi_dot = np.asarray(ref.phi)
    np.testing.assert_allclose(fast[L.COS], -np.sin(np.asarray(state.phi)) * phi_dot, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fast[L.SIN], np.cos(np.asarray(state.phi)) * phi_dot, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(method="rk4"), "method must be one of"),
        (dict(model="nonsense"), "unknown model"),
        (dict(save="spline"), "save must be one of"),
        (dict(devices=0), r"devices must be None \(all \d+ local devices\) or an integer in \[1, \d+\]"),
        (dict(u_min=-1.0), "u_min"),
        (dict(ts=[0.0, 700.0]), "ts must lie in"),
        (dict(ts=[5.0, 1.0]), "non-decreasing"),
        (dict(ts=[]), "non-empty"),
        (dict(wind=[1.0, 2.0]), "wind must be"),
        (dict(wind=[0.0, float("nan"), 0.0]), "wind must be finite"),
        (dict(lanes=0), "lanes must be a positive integer"),
        (dict(max_steps=0), "max_steps must be a positive integer"),
        (dict(rtol=-1.0), "rtol"),
        (dict(t0=700.0), "t1 must be greater than t0"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate_fast(P, S, T1, **kwargs)


def test_bad_input_state_and_batch():
    with pytest.raises(ValueError, match="gamma must be None"):
        simulate_fast(P, jb.State(**{**_fields(S), "gamma": 0.0}), T1)
    with pytest.raises(ValueError, match="launch height"):
        simulate_fast(P, S.replace(X1=0.0), T1)
    with pytest.raises(ValueError, match="disagree on the batch size"):
        simulate_fast(P.replace(cy1=jnp.ones(3) * 5), S.replace(X1=jnp.ones(2) * 20), T1)
    with pytest.raises(TypeError):
        simulate_fast({"chi": 1.0}, S, T1)


def _fields(s):
    return {f: getattr(s, f) for f in jb.State.fields()}


@pytest.mark.slow
def test_two_devices_equal_one():
    code = textwrap.dedent(
        """
        import json, jax
        jax.config.update("jax_enable_x64", True)
        import numpy as np, jaxboom as jb
        assert len(jax.devices()) == 2
        P = jb.Params.paper().replace(cy1=np.linspace(4.5, 5.5, 11))
        kw = dict(method="kencarp4", lanes=2, stop_at_ground=False)
        two = jb.simulate_fast(P, jb.State.paper(), 150.0, devices=2, **kw)
        one = jb.simulate_fast(P, jb.State.paper(), 150.0, devices=1, **kw)
        print(json.dumps([np.asarray(two.final.Y1).tolist(), np.asarray(one.final.Y1).tolist()]))
        """
    )
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    two, one = json.loads(out.stdout.strip().splitlines()[-1])
    np.testing.assert_allclose(two, one, rtol=1e-12)


def test_a_differentiated_flight_traces_its_loop_twice_not_three_times(monkeypatch):
    """Regression (2026-12-20): under ``jax.jacfwd`` the engine's own jit made JAX trace the
    flight plainly first and then again to differentiate it; inside an outer trace the solve is
    now inlined, and the loop is traced twice (the one-direction flight that ``custom_vmap``
    traces, and the rule's group of directions). An eager call still goes through the jit."""
    import jaxboom._engine as E
    import jaxboom._engine._flight as FL

    traces = []
    real = FL.solve_block
    monkeypatch.setattr(FL, "solve_block", lambda *a, **k: traces.append(1) or real(*a, **k))

    def pos(c):
        return simulate_fast(P.replace(cy1=c[0], cx1=c[1]), S, 50.0, stop_at_ground=False).final.position

    jax.jit(jax.jacfwd(pos)).lower(jnp.array([5.0, 4.0]))
    assert len(traces) == 2
    jitted = []
    monkeypatch.setattr(E.solve, "jitted", lambda *a, **k: jitted.append(1) or E.solve.__wrapped__(*a, **k))
    pos(jnp.array([5.0, 4.0]))
    assert jitted == [1]  # eager: the engine's jit (which reuses its compilation)
