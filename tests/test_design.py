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

import jaxboom as jb
from jaxboom._cases import MODEL_FIELDS, model_builder

FREE = ("pitch", "speed", "layover")


@pytest.fixture(scope="module")
def case():
    return jb.load_case("quad", n_elements=4, inflow_iterations=4)


@pytest.fixture(scope="module")
def fast(case):
    # min_height 0.5: the start (lowest point 0.84 m before the catch) is feasible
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
    dm from the blades to the N tips, at R = L cos(coning) from the spin axis, changes I_zz by
    N dm (R^2 - I_zz / m), independently of the planform code.
    """
    values, build = model_builder(case)
    izz = lambda m_tip: build({"tip_mass": m_tip}).boomerang.inertia[2, 2]
    g = float(jax.grad(izz)(0.0))
    b = case.model.boomerang
    n, m = b.n_blades, float(b.mass)
    R = float(b.length[0] * jnp.cos(b.coning[0]))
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


def test_fast_catch_design_improves_the_catch_time_and_keeps_returning(fast):
    assert fast.feasible, fast.message
    assert fast.metrics_start.returned.all() and fast.metrics.returned.all()
    assert fast.objective < fast.objective_start - 0.02, fast.history
    assert float(fast.metrics.t_catch_s[0]) == pytest.approx(fast.objective)
    assert float(fast.metrics.catch_error_m[0]) <= 2.0
    assert float(fast.metrics.range_m[0]) >= 0.999 * float(fast.metrics_start.range_m[0]) - 1e-9
    assert set(fast.values) == set(FREE) and fast.start["pitch"] == 0.0
    # the designed case flies as reported
    f = jb.fly(fast.case.model, fast.case.throw, fast.case.t_max, ts=np.linspace(0, fast.case.t_max, 1301), devices=1)
    s = jb.summarize(f)
    assert s["t_catch_s"] == pytest.approx(float(fast.metrics.t_catch_s[0]), abs=0.02)
    assert float(fast.case.throw.speed) == pytest.approx(fast.values["speed"])
    assert float(jnp.degrees(fast.case.model.boomerang.pitch[0])) == pytest.approx(fast.values["pitch"])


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


def test_docstring_example_of_design(fast, run_docstring_examples):
    """jb.design's example (tests/test_docs.py leaves it here): the fixture's design, its compilation."""
    run_docstring_examples([(jb.design, "jaxboom.design")])
