"""The fused engine against diffrax, model by model: saved times, wind, events, metrics,
per-flight save times, derivatives at the saved times, and compilation reuse."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
from jaxboom import Status, simulate_fast
from jaxboom._compat import enable_x64
from jaxboom._engine import _layout as L
from jaxboom.models import Averaged, Blade, BoundedLaw, LoadsModel, Printed, Strip, TabulatedPolar

P, S = jb.Params.paper(), jb.State.paper()
WIND = (0.0, 0.004, -0.003)
TIGHT = dict(rtol=1e-10, atol=1e-12)


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.max(np.linalg.norm(a - b, axis=-1) / np.maximum(np.linalg.norm(b, axis=-1), 1.0))


_TAB = TabulatedPolar.from_law(BoundedLaw(), P, n=91)
MODELS = {
    "averaged3": (Averaged(n_wings=3), 400.0),
    "printed": (Printed(), 400.0),
    "strip_bounded": (Strip(law=BoundedLaw(), n_gamma=16), 300.0),
    "strip_tabulated": (Strip(law=_TAB, n_gamma=16), 300.0),
    "blade": (Blade(n_wings=3), 40.0),
}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_engine_matches_diffrax_with_saves_and_wind(name):
    """Saved and final positions of every model within 1e-6 relative of a tight diffrax flight."""
    model, t1 = MODELS[name]
    ts = jnp.linspace(0.0, t1, 9)
    fast = simulate_fast(P, S, t1, ts=ts, model=model, wind=WIND, method="dopri5", rtol=1e-8, atol=1e-10)
    ref = jb.simulate(P, S, t1, ts=ts, model=model, wind=jnp.asarray(WIND), **TIGHT)
    assert int(fast.status) == int(ref.status) == Status.COMPLETED
    assert _rel(fast.position, ref.position) < 1e-6
    assert _rel(fast.final.position, ref.final.position) < 1e-6
    np.testing.assert_allclose(np.asarray(fast.ts), np.asarray(ts))
    if name == "blade":
        np.testing.assert_allclose(float(fast.final.gamma), float(ref.final.gamma), rtol=1e-6)


def test_derivative_on_rows_is_the_models_rhs():
    """One right-hand side: the engine's rows equal each model's own __call__ at random states."""
    rng = np.random.default_rng(3)
    n = 7
    q = rng.standard_normal((n, 4))
    st = jb.State(
        u=rng.uniform(0.5, 1.2, n),
        phi=rng.uniform(-0.3, 0.3, n),
        omega1=rng.normal(0, 0.05, n),
        omega2=rng.normal(0, 0.05, n),
        Omega3=rng.uniform(0.8, 2.0, n),
        X1=rng.uniform(1, 50, n),
        Y1=rng.normal(0, 10, n),
        Z1=rng.normal(0, 10, n),
        q=q / np.linalg.norm(q, axis=-1, keepdims=True),
        gamma=rng.uniform(0, 6, n),
    )
    Pr = L.param_rows(P, jnp.asarray(WIND), jnp.float64)[:, None] * jnp.ones((1, n))
    for model, _ in MODELS.values():
        g = bool(getattr(model, "needs_gamma", False))
        s = st if g else jb.State(**{f: getattr(st, f) for f in jb.State.fields()})
        rows = np.asarray(L.derivative(model, g)(Pr, L.state_rows(s, g, jnp.float64), jnp.zeros(n)))
        ref = jax.vmap(lambda x, m=model: m(0.0, x, P))(s)
        for row, f in ((L.U, "u"), (L.PHI, "phi"), (L.W1, "omega1"), (L.W2, "omega2"), (L.W3, "Omega3")):
            np.testing.assert_allclose(rows[row], np.asarray(getattr(ref, f)), rtol=1e-11, atol=1e-14)
        for i, (row, f) in enumerate(((L.X, "X1"), (L.Y, "Y1"), (L.Z, "Z1"))):
            np.testing.assert_allclose(rows[row], np.asarray(getattr(ref, f)) + WIND[i], rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(rows[L.QW : L.QZ + 1].T, np.asarray(ref.q), rtol=1e-11, atol=1e-14)
        if g:
            np.testing.assert_allclose(rows[L.G], np.asarray(ref.gamma), rtol=1e-11, atol=1e-14)


@pytest.fixture(scope="module")
def reference_1000():
    ts = jnp.linspace(0.0, 1000.0, 101)
    return ts, jb.simulate(P, S, 1000.0, ts=ts, rtol=1e-12, atol=1e-13, solver=diffrax.Dopri8())


def test_rolled_stages_are_the_unrolled_step_and_first_same_as_last():
    """The body layout's step (stages in a fori_loop, f compiled once) is Dopri5's unrolled step
    to rounding, and skipping stage 0 with a carried f(Ya) (first same as last) changes nothing;
    one stale lane makes every lane evaluate stage 0 again."""
    from jaxboom._engine import _loop as LP
    from jaxboom._engine._tableaus import DOPRI5

    f = lambda Y, t: jnp.stack([jnp.sin(Y[1]) + t, -Y[0] * Y[1], jnp.cos(Y[0] * t)])
    Y = jnp.array([[0.3, 0.5, -1.0], [1.0, -0.2, 0.7], [0.1, 0.0, 2.0]])
    t, h = jnp.array([0.1, 0.2, 3.0]), jnp.array([0.05, 0.1, 0.01])
    ref = LP._step_explicit(DOPRI5, f, Y, t, h)
    cold = LP._step_explicit_rolled(DOPRI5, f, Y, t, h, jnp.zeros_like(Y), jnp.zeros(3, bool))
    warm = LP._step_explicit_rolled(DOPRI5, f, Y, t, h, f(Y, t), jnp.ones(3, bool))
    stale = LP._step_explicit_rolled(DOPRI5, f, Y, t, h, f(Y, t).at[:, 1].set(jnp.nan), jnp.array([True, False, True]))
    for a, b, c, d in zip(ref, cold, warm, stale, strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-17)
        np.testing.assert_array_equal(c, b)
        np.testing.assert_array_equal(d, b)
    # the last stage is f(y1): what the next step's stage 0 would compute
    np.testing.assert_allclose(warm[3], f(warm[0], t + h), rtol=1e-15)


@pytest.mark.parametrize("method", ["kencarp4", "dopri5"])
def test_saved_states_clip_and_dense(method, reference_1000):
    """clip: saves are step ends, as accurate as the final state. dense: cubic Hermite inside steps.

    Measured (tau 1000, 101 saves, rtol 1e-6, atol 1e-9), max relative position error and steps:
    kencarp4 clip 5.2e-9 (1543 steps), dense 5.3e-9 (1492); dopri5 clip 4.4e-11 (1185), dense
    4.8e-11 (1137). The bounds below leave a 20x margin.
    """
    ts, ref = reference_1000
    clip = simulate_fast(P, S, 1000.0, ts=ts, method=method, save="clip")
    dense = simulate_fast(P, S, 1000.0, ts=ts, method=method, save="dense")
    e_clip, e_dense = _rel(clip.position, ref.position), _rel(dense.position, ref.position)
    assert e_clip < 1e-7 and e_dense < 1e-6, (e_clip, e_dense)
    assert e_dense > 1e-12  # a real interpolant, not the step ends
    assert int(dense.n_steps) < int(clip.n_steps)  # dense saves do not shorten steps
    np.testing.assert_allclose(np.asarray(clip.state.q[0]), np.asarray(S.q), atol=1e-15)  # ts[0] = t0


def test_ground_event_with_saves_and_per_flight_times():
    """A landing flight: saves after the landing hold inf, like diffrax; per-flight save times."""
    heavy = P.replace(k=jnp.array([0.05, 4e-5]))
    ts = jnp.stack([jnp.linspace(0.0, 60.0, 13), jnp.linspace(0.0, 200.0, 13)])
    fast = simulate_fast(heavy, S, 200.0, ts=ts, method="dopri5", rtol=1e-9, atol=1e-11)
    assert np.asarray(fast.status).tolist() == [Status.GROUND, Status.COMPLETED]
    ref0 = jb.simulate(P.replace(k=0.05), S, 200.0, ts=ts[0], **TIGHT)
    np.testing.assert_allclose(float(fast.t_end[0]), float(ref0.t_end), rtol=1e-8)
    reached = np.asarray(fast.reached[0])
    np.testing.assert_array_equal(reached, np.asarray(ref0.reached))
    assert not reached.all() and np.all(np.isinf(np.asarray(fast.position[0])[~reached]))
    assert _rel(np.asarray(fast.position[0])[reached], np.asarray(ref0.position)[reached]) < 1e-7
    ref1 = jb.simulate(P, S, 200.0, ts=ts[1], **TIGHT)
    assert _rel(fast.position[1], ref1.position) < 1e-7


def test_metrics_match_flight_summary():
    """On-the-fly metrics against flight_summary of a densely saved flight."""
    t1 = 9000.0
    ts = jnp.linspace(0.0, t1, 9001)
    tr = simulate_fast(P, S, t1, ts=ts, metrics=True, method="dopri5", rtol=1e-8, atol=1e-10)
    m, s = tr.metrics, jb.flight_summary(tr)
    np.testing.assert_allclose(float(m.closest_distance), float(s.closest_distance), rtol=1e-3)
    np.testing.assert_allclose(float(m.t_closest), float(s.t_closest), atol=2.0)
    np.testing.assert_allclose(np.asarray(m.closest_point), np.asarray(s.closest_point), atol=0.05)
    np.testing.assert_allclose(float(m.t_turn), float(s.t_turn), atol=2.0)
    np.testing.assert_allclose(float(m.far_distance), float(s.far_distance), rtol=1e-5)
    np.testing.assert_allclose(float(m.max_height), float(s.max_height), rtol=1e-5)
    pos = np.asarray(tr.position)
    horiz = np.hypot(pos[:, 1] - float(S.Y1), pos[:, 2] - float(S.Z1)).max()
    np.testing.assert_allclose(float(m.max_range), horiz, rtol=1e-5)
    # the paper's flight comes back to 43.8 l at tau ~ 7784 (README)
    assert 43.0 < float(m.closest_distance) < 44.5 and 7700 < float(m.t_closest) < 7900


def test_metrics_of_a_flight_that_never_turns():
    tr = simulate_fast(P, S, 50.0, metrics=True)
    d = float(np.linalg.norm(np.asarray(tr.final.position) - np.asarray(S.position)))
    assert float(tr.metrics.t_turn) == float(tr.metrics.t_closest) == 50.0
    np.testing.assert_allclose([float(tr.metrics.far_distance), float(tr.metrics.closest_distance)], [d, d])


def test_forward_derivative_at_saved_times():
    """jacfwd of saved positions (steps frozen) against central differences."""
    ts = jnp.linspace(0.0, 300.0, 7)

    def pos(c):
        p = P.replace(cx0=c[0], cx1=c[1], cy1=c[2])
        return simulate_fast(p, S, 300.0, ts=ts, method="dopri5", rtol=1e-10, atol=1e-12).position

    c0 = jnp.array([0.01, 4.0, 5.0])
    jac = np.asarray(jax.jit(jax.jacfwd(pos))(c0))
    for i, h in enumerate((1e-6, 1e-4, 1e-4)):
        e = jnp.zeros(3).at[i].set(h)
        fd = (np.asarray(pos(c0 + e)) - np.asarray(pos(c0 - e))) / (2 * h)
        scale = np.abs(fd).max()
        assert np.abs(jac[..., i] - fd).max() < 1e-5 * scale, i


class _Calls:
    """A counter, hashed by identity (a static field of the model)."""

    def __init__(self):
        self.n = 0

    def __len__(self):
        return self.n


class _Counting(LoadsModel):
    """Averaged loads that count how often they are traced (a Python side effect at trace time)."""

    calls: _Calls = eqx.field(static=True)

    def loads(self, params, u, phi, omega1, omega2, Omega3):
        self.calls.n += 1
        return jb.models.averaged.loads(params, u, phi, omega1, omega2, Omega3)


def test_eager_calls_reuse_the_compilation():
    calls = _Calls()
    model = _Counting(calls)
    p = P.replace(cy1=jnp.linspace(4.8, 5.2, 5))
    a = simulate_fast(p, S, 100.0, model=model)
    traced = len(calls)
    assert traced > 0
    b = simulate_fast(p.replace(cy1=jnp.linspace(4.7, 5.3, 5)), S, 100.0, model=model)
    assert len(calls) == traced  # new numbers, same shapes and settings: no new trace
    assert not np.allclose(np.asarray(a.final.Y1), np.asarray(b.final.Y1))
    simulate_fast(p, S, 100.0, model=model, rtol=1e-7)
    assert len(calls) > traced  # other settings: a new compilation


def test_tolerance_factor_is_the_looser_tolerance_without_a_new_compilation():
    """tol_factor k flies as rtol k, atol k (same steps, same states), per flight in a batch,
    and a new k reuses the compilation; bad factors are refused."""
    calls = _Calls()
    model = _Counting(calls)
    k = 30.0
    loose = simulate_fast(P, S, 300.0, model=model, rtol=1e-6 * k, atol=1e-9 * k)
    scaled = simulate_fast(P, S, 300.0, model=model, tol_factor=k)
    traced = len(calls)
    assert int(scaled.n_steps) == int(loose.n_steps)
    np.testing.assert_allclose(np.asarray(scaled.final.position), np.asarray(loose.final.position), rtol=1e-12)
    tight = simulate_fast(P, S, 300.0, model=model, tol_factor=1.0)
    assert len(calls) == traced  # another factor: the same compilation
    assert int(tight.n_steps) > 2 * int(scaled.n_steps)
    both = simulate_fast(P.replace(cy1=jnp.array([5.0, 5.0])), S, 300.0, model=model, tol_factor=jnp.array([1.0, k]))
    assert np.asarray(both.n_steps).tolist() == [int(tight.n_steps), int(scaled.n_steps)]
    for bad in (0.0, -1.0, jnp.inf, jnp.ones(3)):
        with pytest.raises(ValueError, match="tol_factor"):
            simulate_fast(P, S, 300.0, model=model, tol_factor=bad)


def test_float32_follows_the_input_dtype():
    with enable_x64(False):
        p = jb.Params(**{f: jnp.float32(getattr(P, f)) for f in jb.Params.fields()})
        s = jb.State(**{f: jnp.asarray(getattr(S, f), jnp.float32) for f in jb.State.fields()})
        tr = simulate_fast(p, s, 300.0, rtol=1e-5, atol=1e-6)
        assert tr.final.X1.dtype == jnp.float32
    ref = simulate_fast(P, S, 300.0, rtol=1e-10, atol=1e-12, method="dopri5")
    assert _rel(tr.final.position, ref.final.position) < 1e-4
