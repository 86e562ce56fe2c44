"""One test per bug fixed during development (each failed before its fix)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb


def test_jit_closure_over_concrete_state():
    """State.validate ran jnp ops on a closed-over state under jit -> TracerBoolConversionError."""
    s0 = jb.State.paper()

    @jax.jit
    def fly(cy1):
        return jb.simulate(jb.Params.paper().replace(cy1=cy1), s0, 5.0).final.Y1

    assert np.isfinite(float(fly(5.0)))


def test_ground_event_with_ts_keeps_the_landing_state():
    """With SaveAt(ts=..., t1=True) diffrax put the event state after the reached ts, so
    ``final`` read the inf padding. Separate SubSaveAts fixed it."""
    P = jb.Params.paper().replace(k=0.05)
    tr = jb.simulate(P, jb.State.paper(), 2000.0, ts=jnp.linspace(0.0, 2000.0, 11))
    assert int(tr.status) == jb.Status.GROUND
    assert np.isfinite(float(tr.t_end)) and float(tr.t_end) < 200.0
    assert abs(float(tr.final.X1)) < 1e-9
    assert np.asarray(tr.reached).tolist() == [True] + [False] * 10


def test_quat_rate_broadcasts_over_leading_axes():
    """quat_rate indexed q[0..3] and silently mixed batch rows for q of shape (n, 4)."""
    qs = jnp.asarray(np.random.default_rng(0).normal(size=(3, 4)))
    want = jnp.stack([jb._attitude.quat_rate(q, 0.1, 0.2, 0.3) for q in qs])
    np.testing.assert_allclose(np.asarray(jb._attitude.quat_rate(qs, 0.1, 0.2, 0.3)), np.asarray(want), atol=1e-15)


def test_simulate_batch_with_an_array_holding_model():
    """simulate_batch's compile cache hashed its settings; a model holding arrays (a tabulated
    polar) is unhashable and raised TypeError before the cache was made optional."""
    from jaxboom.models import Strip, TabulatedPolar

    a = np.linspace(-0.6, 0.6, 25)
    model = Strip(law=TabulatedPolar(a, 0.01 + 4 * a**2, 5 * a), n_span=4, n_gamma=12)
    tr = jb.simulate_batch(jb.Params.paper().replace(cy1=np.array([4.9, 5.1])), jb.State.paper(), 10.0, model=model)
    assert tr.status.tolist() == [0, 0]
    one = jb.simulate(jb.Params.paper(), jb.State.paper(), 10.0, model=model)
    np.testing.assert_allclose(tr.final.Y1, float(one.final.Y1), rtol=1e-10)  # the table ignores cy1


def test_sweep_leaves_the_callers_x64_setting_alone(tmp_path):
    """run_chunk used to call jax.config.update('jax_enable_x64', ...) in the caller's process."""
    import subprocess
    import sys

    code = (
        "import jax, jaxboom as jb; "
        f"jb.sweep({{'n': 2, 't1': 20.0, 'chunk_size': 2, 'n_save': 5}}, {str(tmp_path)!r}, progress=False); "
        "import jax.numpy as jnp; print(jnp.zeros(1).dtype, jax.config.jax_enable_x64)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-2:] == ["float32", "False"]
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "sweep.parquet").schema.field("u_final").type == "double"


def test_fit_with_a_model_holding_arrays():
    """fit(model=Strip(law=TabulatedPolar(...))) raised "Non-hashable static arguments": the model
    was a static field of the hashed problem. It is traced now."""
    P, S = jb.Params.paper(), jb.State.paper()
    law = jb.models.TabulatedPolar.from_law(jb.models.BoundedLaw(), P, n=37)
    model = jb.models.Strip(law=law, n_span=2, n_gamma=8)
    ts = np.linspace(0.0, 100.0, 21)[1:]
    obs = np.asarray(jb.simulate_fast(P, S, 100.0, ts=ts, model=model, rtol=1e-10, atol=1e-12).position)
    res = jb.fit(P.replace(beta=0.03), S, ts, obs, fields=("beta",), model=model, sigma=1e-3)
    assert bool(res.converged), res.message
    assert abs(float(res.params.beta) - float(P.beta)) < 1e-5


def test_simulate_batch_checks_every_row_of_a_batched_state():
    """Regression: simulate_batch validated only row 0 of a batched state; a later row launched
    at the ground is refused before anything flies, on both engines."""
    P = jb.Params.paper()
    S = jb.State.paper().replace(X1=jnp.array([1.0, 1.0, 0.0]))
    for engine in ("fused", "diffrax"):
        with pytest.raises(ValueError, match="X1"):
            jb.simulate_batch(P, S, 10.0, engine=engine)
