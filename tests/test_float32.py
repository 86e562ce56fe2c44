"""float32, JAX's default dtype (issue 14): every entry point runs in it, with defaults that make sense.

Each test flies inside ``enable_x64(False)`` (the suite itself runs in float64) and compares with
the same call in float64. The measured accuracy is in docs/float32.md
(``tools/float32_accuracy.py``); the bounds here are a few times the measured errors, far below
what a wrong dtype path (a float32 tolerance of 1e-8, a float64 constant leaking in) gives.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
from jaxboom._compat import enable_x64

jax.config.update("jax_enable_x64", True)

P, S = jb.Params.paper(), jb.State.paper()


def _both(fn):
    with enable_x64(True):
        r64 = fn()
    with enable_x64(False):
        r32 = fn()
    return r64, r32


def _rel(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b, axis=-1)


def test_fused_paper_flight_in_float32():
    r64, r32 = _both(lambda: jb.simulate_fast(P, S, 1000.0))
    assert r32.final.position.dtype == jnp.float32 and r64.final.position.dtype == jnp.float64
    assert int(r32.status) == int(jb.Status.COMPLETED), r32.messages()
    assert _rel(r32.final.position, r64.final.position) < 2e-5


def test_fused_float32_sums_are_compensated():
    """Regression: the fused loop rounded each lane's state and time to float32 on every step,
    and over ~580 steps that cost more than the tolerance. At the sweep's settings (KenCarp4
    3e-5 / 3e-8, tau 1000), 256 flights with every parameter +-5%, float32 against float64 at
    the same settings: max 1.8e-6 and median 6.6e-7 relative before, 3.6e-7 and 8.4e-8 with the
    compensated sums (measured)."""
    rng = np.random.default_rng(0)
    p = jb.Params(**{f: float(getattr(P, f)) * (1 + 0.05 * rng.standard_normal(256)) for f in jb.Params.fields()})
    r64, r32 = _both(lambda: jb.simulate_fast(p, S, 1000.0, rtol=3e-5, atol=3e-8))
    assert r32.final.position.dtype == jnp.float32
    np.testing.assert_array_equal(np.asarray(r32.status), np.asarray(r64.status))
    e = _rel(r32.final.position, r64.final.position)
    assert np.max(e) < 1e-6 and np.median(e) < 3e-7, (np.max(e), np.median(e))


def test_diffrax_paper_flight_in_float32():
    r64, r32 = _both(lambda: jb.simulate(P, S, 1000.0))
    assert r32.final.position.dtype == jnp.float32
    assert int(r32.status) == int(jb.Status.COMPLETED), r32.messages()
    assert _rel(r32.final.position, r64.final.position) < 2e-5


def test_batch_in_float32():
    p = P.replace(cy1=jnp.linspace(4.5, 5.5, 16), mu=jnp.linspace(0.09, 0.11, 16))
    r64, r32 = _both(lambda: jb.simulate_batch(p, S, 500.0))
    assert r32.final.position.dtype == np.float32
    assert np.all(np.asarray(r32.status) == int(jb.Status.COMPLETED))
    assert np.max(_rel(r32.final.position, r64.final.position)) < 2e-5


def test_fit_in_float32():
    ts = np.linspace(0.0, 1000.0, 50)[1:]
    with enable_x64(False):
        obs = jb.synthetic_observations(P, S, ts, noise=0.05, seed=3)
        r = jb.fit(P.replace(cy1=4.7), S, ts, obs, fields=("cy1",))
    assert bool(r.converged), r.message
    assert abs(float(r.params.cy1) - 5.0) < 3 * float(r.stderr["cy1"])
    assert np.isfinite(float(r.stderr["cy1"])) and float(r.stderr["cy1"]) > 0


def test_sweep_in_float32(tmp_path):
    spec = {"n": 8, "t1": 300.0, "seed": 1, "state": {"Omega3": {"dist": "uniform", "low": 1.4, "high": 1.6}}}
    t64 = jb.sweep(spec, tmp_path / "s64", progress=False)
    t32 = jb.sweep(spec | {"x64": False}, tmp_path / "s32", progress=False)
    assert np.array_equal(t64["status"], t32["status"])
    for k in ("X1_final", "Y1_final", "Z1_final", "max_height", "far_distance"):
        np.testing.assert_allclose(t32[k], t64[k], rtol=1e-4, atol=1e-3)


@pytest.mark.slow
def test_body_preset_in_float32():
    case = jb.load_case("vee")
    ts = np.linspace(0.0, case.t_max, int(case.t_max * 100) + 1)
    f64, f32 = _both(lambda: jb.fly(case.model, case.throw, case.t_max, ts=ts))
    assert f32.position.dtype == jnp.float32
    s64, s32 = jb.summarize(f64), jb.summarize(f32)
    assert s32["status"] == s64["status"] == "GROUND"
    assert abs(s32["catch_m"] - s64["catch_m"]) < 0.02
    assert abs(s32["t_catch_s"] - s64["t_catch_s"]) < 0.01
    assert abs(s32["far_m"] - s64["far_m"]) < 0.02


def test_inflow_stopping_rule_is_floored_at_the_dtype_resolution():
    """The blade-element inflow solve continues until its step is below 1e-10 (1 + |v|): out of
    reach in float32, where it is floored at 8 machine epsilons."""
    from jaxboom.models.bem import _stop_tol

    assert _stop_tol(jnp.float64) == 1e-10
    assert _stop_tol(jnp.float32) == pytest.approx(8 * np.finfo(np.float32).eps)


def test_fit_stopping_rule_is_floored_at_the_dtype_resolution():
    """Regression: in float32 LM could never meet ftol=1e-12 (nor its 1e-12 step test) and ran
    to max_iter unconverged on jax 0.7.2; both are floored at ten machine epsilons now."""
    from jaxboom._fit import _floor, _step_tol

    z32, z64 = jnp.zeros(2, jnp.float32), np.zeros(2)
    assert _floor(1e-12, z32) == pytest.approx(10 * np.finfo(np.float32).eps)
    assert _floor(1e-12, z64) == 1e-12 and _floor(1e-3, z32) == 1e-3
    assert _step_tol(z32) == pytest.approx(10 * np.finfo(np.float32).eps) and _step_tol(z64) == 1e-12
