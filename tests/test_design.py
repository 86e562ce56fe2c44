"""jaxboom.design (issue 13, part 2): gradients of the flight metrics, the optimiser, the cases' fields.

One design problem (the coarse ``quad``, fast catch, pitch + speed + layover free) is compiled
once for the module; the Jacobian check, the custom objective and the step of the optimiser
all reuse it. The cloud (accuracy) problem is a second compilation, in the slow tail.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxboom as jb
from jaxboom._cases import MODEL_FIELDS, model_builder

FREE = ("pitch", "speed", "layover")


@pytest.fixture(scope="module")
def case():
    return jb.load_case("quad", n_elements=4, inflow_iterations=4)


@pytest.fixture(scope="module")
def fast(case):
    # min_height 0.5: the start (lowest point before the catch 0.96 m at the full quadrature) is feasible
    return jb.design(case, objective="fast_catch", free=FREE, steps=4, min_height=0.5, learning_rate=0.02)


def test_builder_rebuilds_the_case_exactly(case):
    values, build = model_builder(case)
    assert set(values) == set(MODEL_FIELDS)
    a, b = jax.tree_util.tree_leaves(case.model), jax.tree_util.tree_leaves(build({}))
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    with pytest.raises(ValueError, match="unknown model field"):
        build({"wingspan": 1.0})


def test_tip_weight_gradient_of_the_inertia_is_the_point_mass_formula(case):
    """d I_zz / d m_tip = N (R^2 - I_zz / m): tip weights at radius R replace blade mass.

    The uniform blades' I_zz per unit mass is I_zz / m (no tip weights at the start), so moving
    dm from the blades to the N tips, at R from the spin axis, changes I_zz by N dm (R^2 - I_zz / m),
    independently of the planform code. The coned, swept span line (``jaxboom._boomerang``'s
    frames: the line cos s e + sin s c, the coning b turning e about the chord) rises by
    L cos s sin b at the tip, so R = L sqrt(1 - cos^2 s sin^2 b) (L cos b without sweep).
    """
    values, build = model_builder(case)
    izz = lambda m_tip: build({"tip_mass": m_tip}).boomerang.inertia[2, 2]
    g = float(jax.grad(izz)(0.0))
    b = case.model.boomerang
    n, m = b.n_blades, float(b.mass)
    R = float(b.length[0] * jnp.sqrt(1.0 - (jnp.cos(b.sweep[0]) * jnp.sin(b.coning[0])) ** 2))
    expect = n * (R**2 - float(b.inertia[2, 2]) / m)
    assert g == pytest.approx(expect, rel=1e-9)
    assert g > 0.0  # weights at the tips raise the spin inertia


def test_polar_scales_and_pitch_reach_the_loads(case):
    _, build = model_builder(case)
    vb, w = jnp.array([24.0, 0.0, 0.0]), jnp.array([0.0, 0.0, 80.0])
    fz = lambda changes: build(changes).loads(vb, w)[0][2]
    base = float(fz({}))
    assert float(fz({"cl_scale": 1.1 * 1.23})) != pytest.approx(base, rel=1e-3)
    d_pitch = jax.grad(lambda p: fz({"pitch": p}))(0.0)
    assert float(d_pitch) > 0.0  # more pitch, more thrust


def test_fast_catch_design_improves_the_catch_time_and_keeps_returning(case, fast):
    assert fast.feasible, fast.message
    assert fast.metrics_start.returned.all() and fast.metrics.returned.all()
    assert fast.objective < fast.objective_start - 0.02, fast.history
    assert float(fast.metrics.t_catch_s[0]) == pytest.approx(fast.objective)
    assert float(fast.metrics.catch_error_m[0]) <= 2.0
    assert float(fast.metrics.range_m[0]) >= 0.999 * float(fast.metrics_start.range_m[0]) - 1e-9
    assert set(fast.values) == set(FREE)
    assert fast.start["pitch"] == pytest.approx(float(jnp.degrees(case.model.boomerang.pitch[0])))  # deg, the case's
    # the designed case flies as reported
    f = jb.fly(fast.case.model, fast.case.throw, fast.case.t_max, ts=np.linspace(0, fast.case.t_max, 1301), devices=1)
    s = jb.summarize(f)
    assert s["t_catch_s"] == pytest.approx(float(fast.metrics.t_catch_s[0]), abs=0.02)
    assert float(fast.case.throw.speed) == pytest.approx(fast.values["speed"])
    assert float(jnp.degrees(fast.case.model.boomerang.pitch[0])) == pytest.approx(fast.values["pitch"])


@pytest.mark.slow  # 7 Jacobians of body flights at rtol 1e-8: 100-170 s
def test_metric_jacobian_matches_central_differences(case):
    """Forward-mode d(catch time, catch point, range)/ds against central differences in s.

    Checked at rtol 1e-8, where the discrete flight map is smooth enough for both to be the
    derivative. At the design's default rtol 1e-6 the forward-mode derivative is that of the
    adaptive discrete map, which differs from the flight's by up to 7% of a column (catch y per
    unit of pitch: 27.97 against 26.17 at 1e-8, measured on jax 0.8.1), and difference quotients
    there carry the step sequence's noise (3% at h = 1e-3, 6% at 3e-4). At 1e-8 the two agree to
    0.7% of each column's size, and the difference quotients at h = 1e-3 and 3e-4 to 0.5%
    (measured); the bound is 2%. A wrong term or a lost chain-rule factor is off by far more.
    """
    from jaxboom import _design

    held = {}
    real = _design._metrics_and_jac

    def spy(prob, s):
        held.setdefault("prob", prob)
        held.setdefault("s", s)
        return real(prob, s)

    _design._metrics_and_jac = spy
    try:
        jb.design(case, objective="fast_catch", free=FREE, steps=1, min_height=0.5, rtol=1e-8, atol=1e-11)
    finally:
        _design._metrics_and_jac = real
    prob, s0 = held["prob"], held["s"]
    assert (prob.integrator.rtol, prob.integrator.atol) == (1e-8, 1e-11)
    _, _, jac = real(prob, s0)
    h = 1e-3
    fds = []
    for k in range(3):
        e = jnp.zeros(3).at[k].set(h)
        fds.append(np.asarray(real(prob, s0 + e)[0] - real(prob, s0 - e)[0])[0] / (2 * h))
    t_scale = max(abs(fd[0]) for fd in fds)
    for k, fd in enumerate(fds):
        jk = np.asarray(jac[0, :, k])
        pos = max(abs(fd[1]), abs(fd[2]), abs(fd[4]))  # catch x, catch y, range: m per unit s
        for i in (1, 2, 4):
            assert abs(jk[i] - fd[i]) <= 0.02 * pos, (k, i, jk[i], fd[i])
        # catch time, s per unit s (dt_c = -dz / v_z: the shallow descent amplifies errors)
        assert abs(jk[0] - fd[0]) <= 0.02 * t_scale, (k, jk[0], fd[0])


def test_a_custom_objective_is_the_builtin_when_it_says_the_same(fast, case):
    res = jb.design(
        case,
        objective=lambda m: jnp.mean(m.t_catch_s),
        free=FREE,
        steps=4,
        min_height=0.5,
        min_range=0.999 * float(fast.metrics_start.range_m[0]),
    )
    np.testing.assert_allclose(np.asarray(res.history), np.asarray(fast.history), rtol=1e-9, atol=1e-12)
    assert res.values == pytest.approx(fast.values)


def _linear_objective(m0, jac, target, min_range, min_height, penalty):
    """The accuracy objective of metrics m0 + jac . s (what _accuracy_system linearises)."""
    s2 = jb._design.ACCURACY_SCALE**2

    def obj(s):
        m = m0 + jac @ s
        d2 = jnp.sum((m[:, 1:3] - target) ** 2, -1)
        o = jnp.mean(s2 * -jnp.expm1(-d2 / s2))
        for bound, col in ((min_range, 4), (min_height, 6)):
            if bound is not None:
                o = o + penalty * jnp.mean(jax.nn.relu(bound - m[:, col]) ** 2)
        return o

    return obj


@given(seed=st.integers(0, 2**31 - 1), with_penalties=st.booleans())
@settings(max_examples=25, deadline=None)
def test_gauss_newton_system_is_the_gradient_and_a_majoriser(seed, with_penalties):
    """(A, g) of the accuracy objective: 2 g is its gradient in s, A the Gauss-Newton matrix with
    the weights frozen (half the Hessian of that weighted sum of squares), and, without
    penalties, O + 2 g.d + d.A.d bounds the objective of the linearised catch points from above
    (the saturating loss is concave in d^2): the property Levenberg-Marquardt's descent rests on."""
    rng = np.random.default_rng(seed)
    n, k = 7, 3
    m0 = rng.normal(0, 1, (n, 8)) * np.array([1, 3, 3, 1, 4, 1, 0.5, 1]) + np.array([6, 0, 0, 0, 16, 5, 1, 8])
    jac = rng.normal(0, 2, (n, 8, k))
    target = np.array([0.3, -0.2])
    args = (15.5, 1.2, 100.0) if with_penalties else (None, None, 100.0)
    a, g = jb._design._accuracy_system(jnp.asarray(m0), jnp.asarray(jac), jnp.asarray(target), *args)
    obj = _linear_objective(jnp.asarray(m0), jnp.asarray(jac), jnp.asarray(target), *args)
    z = jnp.zeros(k)
    np.testing.assert_allclose(2 * np.asarray(g), np.asarray(jax.grad(obj)(z)), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.asarray(a), np.asarray(a).T, rtol=1e-12, atol=1e-14)
    assert np.linalg.eigvalsh(np.asarray(a)).min() >= -1e-12
    # A with the weights frozen: half the Hessian of (1/n) sum w |e + J s|^2 (+ active penalties)
    e0 = m0[:, 1:3] - target
    w = np.exp(-np.sum(e0**2, -1) / jb._design.ACCURACY_SCALE**2)

    def frozen(s):
        m = jnp.asarray(m0) + jnp.asarray(jac) @ s
        o = jnp.mean(w * jnp.sum((m[:, 1:3] - target) ** 2, -1))
        for bound, col in ((args[0], 4), (args[1], 6)):
            if bound is not None:
                act = jnp.asarray(bound - m0[:, col] > 0, float)
                o = o + args[2] * jnp.mean(act * (bound - m[:, col]) ** 2)
        return o

    np.testing.assert_allclose(np.asarray(a), 0.5 * np.asarray(jax.hessian(frozen)(z)), rtol=1e-10, atol=1e-12)
    if not with_penalties:
        o0 = float(obj(z))
        for d in rng.normal(0, 1, (20, k)) * 10.0 ** rng.uniform(-3, 1, (20, 1)):
            model = o0 + 2 * float(g @ d) + float(d @ a @ d)
            assert float(obj(jnp.asarray(d))) <= model + 1e-10 * (1 + abs(model))


def test_design_rejects_a_bad_method_and_cloud(case):
    """Clear errors: an unknown method, Gauss-Newton for a non-least-squares objective, clouds
    of ragged or non-finite offsets, and an n_throws that contradicts the cloud."""
    with pytest.raises(ValueError, match="method must be one of"):
        jb.design(case, objective="accuracy", method="newton")
    with pytest.raises(ValueError, match='needs objective="accuracy"'):
        jb.design(case, objective="fast_catch", method="gauss-newton")
    with pytest.raises(TypeError, match="cloud must be a dict"):
        jb.design(case, objective="accuracy", cloud=jb.Throw(speed=np.zeros(2)))
    with pytest.raises(ValueError, match="cloud names \\['speeed'\\]"):
        jb.design(case, objective="accuracy", cloud={"speeed": np.zeros(2)})
    with pytest.raises(ValueError, match="1-d arrays of one length"):
        jb.design(case, objective="accuracy", cloud={"speed": np.zeros(3), "spin": np.zeros(2)})
    with pytest.raises(ValueError, match="non-finite"):
        jb.design(case, objective="accuracy", cloud={"speed": np.array([0.0, np.nan])})
    with pytest.raises(ValueError, match="n_throws=5 but the cloud has 2"):
        jb.design(case, objective="accuracy", n_throws=5, cloud={"speed": np.zeros(2)})


def test_a_cloud_of_named_offsets_is_zero_elsewhere():
    """A cloud names some release variables; the others are offset by nothing (not by a
    Throw's defaults, 25 m/s of speed and so on)."""
    c = jb._design._check_cloud("design", {"spin": [0.5, -0.5, 0.0]})
    assert np.asarray(c.spin).tolist() == [0.5, -0.5, 0.0]
    for k in jb.Throw._fields:
        if k != "spin":
            assert np.asarray(getattr(c, k)).tolist() == [0.0, 0.0, 0.0], k


@pytest.mark.slow
def test_accuracy_on_a_cloud_matches_catch_cloud(case):
    """The cloud flown inside design is catch_cloud's cloud of the same seed (same flights).

    The two fly the same throws in differently shaped batches (one device, two), so they agree
    to the flights' integration error at rtol 1e-6: millimetres on catch points metres apart.
    """
    res = jb.design(case, objective="accuracy", free=("pitch", "layover"), n_throws=4, steps=1, seed=3, t_max=12.0)
    cloud = jb.catch_cloud(case, n=4, seed=3, chunk=4, t_max=12.0)
    np.testing.assert_allclose(res.metrics_start.catch_error_m, cloud.catch_error_m, rtol=0, atol=5e-3)
    s2 = jb._design.ACCURACY_SCALE**2
    expect = float(np.mean(s2 * (1 - np.exp(-(cloud.catch_error_m**2) / s2))))  # the saturating loss
    assert res.objective_start == pytest.approx(expect, rel=1e-3)
    assert res.metrics.catch_error_m.shape == (4,)
    # the same offsets as an explicit cloud, with Levenberg-Marquardt steps (same compilation):
    # the same start, and the result never worse than it (a trial that does not lower it is rejected)
    offsets = jb._design._perturbations(4, jb.THROW_ERRORS, 3)
    cloud = {k: np.asarray(getattr(offsets, k)) for k in jb.THROW_ERRORS}
    gn = jb.design(
        case, objective="accuracy", free=("pitch", "layover"), cloud=cloud, steps=3, t_max=12.0, method="gauss-newton"
    )
    assert gn.objective_start == pytest.approx(res.objective_start, rel=1e-12)
    # (one throw of four comes back with these full-size errors, at every step: not "feasible")
    assert gn.objective < gn.objective_start, gn.history
    assert gn.objective == pytest.approx(min(h[0] for h in gn.history), rel=1e-12)
    assert gn.iterations == 3 and len(gn.history) == 4


def test_docstring_example_of_design(fast, run_docstring_examples):
    """jb.design's example (tests/test_docs.py leaves it here): the fixture's design, its compilation."""
    run_docstring_examples([(jb.design, "jaxboom.design")])
