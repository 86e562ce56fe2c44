"""simulate_batch and sweep: broadcasting, chunking, failing lanes, devices, reproducibility,
resume after a killed run, the Dask path and bad specs."""

import json
import os
import pathlib
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import jaxboom as jb
from jaxboom._sweep import sample_inputs, validate_spec

P, S = jb.Params.paper(), jb.State.paper()
ROOT = pathlib.Path(__file__).resolve().parents[1]
KW = dict(rtol=1e-7, atol=1e-9)

SPEC = {
    "n": 4,
    "seed": 3,
    "t1": 300.0,
    "chunk_size": 8,
    "n_save": 61,
    "catch_radius": 50.0,
    "params": {"cy1": {"dist": "normal", "mean": 5.0, "rel_std": 0.05}, "k": {"dist": "grid", "values": [4e-5, 0.05]}},
    "state": {"Omega3": {"dist": "uniform", "low": 1.4, "high": 1.6}, "theta": {"dist": "grid", "values": [0.4, 0.6]}},
}


def _equal_tables(a, b):
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


# --- simulate_batch ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def batch_inputs():
    rng = np.random.default_rng(0)
    n = 10
    Pb = P.replace(cy1=5.0 * (1 + 0.05 * rng.standard_normal(n)), k=np.where(np.arange(n) == 4, 0.05, 4e-5))
    Sb = S.replace(Omega3=np.linspace(1.4, 1.6, n))
    return Pb, Sb


def test_simulate_batch_chunks_and_broadcasting(batch_inputs):
    Pb, Sb = batch_inputs
    a = jb.simulate_batch(Pb, Sb, 200.0, chunk_size=3, **KW)
    b = jb.simulate_batch(Pb, Sb, 200.0, chunk_size=64, **KW)
    assert a.final.X1.shape == (10,) and a.final.q.shape == (10, 4)
    np.testing.assert_allclose(a.final.position, b.final.position, rtol=1e-12)
    # one failing lane (k = 0.05 lands) does not spoil the others
    assert a.status.tolist() == [0, 0, 0, 0, 1, 0, 0, 0, 0, 0]
    # lane 7 equals the unbatched flight on the same engine, and diffrax's to the tolerance
    p7 = P.replace(cy1=float(Pb.cy1[7]))
    s7 = S.replace(Omega3=float(Sb.Omega3[7]))
    one = jb.simulate_fast(p7, s7, 200.0, **KW)
    np.testing.assert_allclose(a.final.position[7], np.asarray(one.final.position), rtol=1e-12)
    ref = jb.simulate(p7, s7, 200.0, **KW)
    np.testing.assert_allclose(a.final.position[7], np.asarray(ref.final.position), rtol=1e-7)
    c = jb.simulate_batch(Pb, Sb, 200.0, chunk_size=4, engine="diffrax", **KW)
    np.testing.assert_allclose(a.final.position, c.final.position, rtol=1e-7, atol=1e-9)
    assert c.status.tolist() == a.status.tolist()


def test_simulate_batch_bad_input(batch_inputs):
    Pb, Sb = batch_inputs
    with pytest.raises(ValueError, match="disagree on the batch size"):
        jb.simulate_batch(Pb, S.replace(Omega3=np.ones(3) * 1.5), 100.0)
    with pytest.raises(ValueError, match="chunk_size must be a positive integer"):
        jb.simulate_batch(Pb, Sb, 100.0, chunk_size=0)
    with pytest.raises(ValueError, match="t1 must be greater than t0"):
        jb.simulate_batch(Pb, Sb, -1.0)


def test_simulate_batch_on_two_cpu_devices_matches_one():
    """Sharded over 2 CPU devices (XLA_FLAGS set before JAX starts, in a subprocess)."""
    code = textwrap.dedent(
        """
        import json, jax
        jax.config.update("jax_enable_x64", True)
        import numpy as np, jaxboom as jb
        assert len(jax.devices()) == 2
        P = jb.Params.paper().replace(cy1=np.linspace(4.5, 5.5, 12))
        two = jb.simulate_batch(P, jb.State.paper(), 150.0, chunk_size=5, rtol=1e-7, atol=1e-9)
        one = jb.simulate_batch(P, jb.State.paper(), 150.0, chunk_size=5, devices=1, rtol=1e-7, atol=1e-9)
        print(json.dumps([two.final.Y1.tolist(), one.final.Y1.tolist()]))
        """
    )
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    two, one = json.loads(out.stdout.strip().splitlines()[-1])
    np.testing.assert_allclose(two, one, rtol=1e-12)


# --- sweep ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sweep_table(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep_a")
    return jb.sweep(SPEC, d, progress=False), d


def test_sweep_table_contents(sweep_table):
    table, d = sweep_table
    n = 4 * 2 * 2  # n draws per grid point x grid(k) x grid(theta)
    assert len(table["index"]) == n
    for col in (
        "params.cy1",
        "params.k",
        "state.Omega3",
        "state.theta",
        "closest_distance",
        "t_closest",
        "returned",
        "landed",
        "t_land",
        "land_Y1",
        "max_height",
        "max_range",
        "status",
        "u_final",
        "Omega3_final",
    ):
        assert col in table, col
    heavy = table["params.k"] == 0.05
    assert np.all(table["status"][heavy] == jb.Status.GROUND) and np.all(table["status"][~heavy] == 0)
    assert np.all(table["landed"] == heavy)
    assert np.all(np.isfinite(table["t_land"][heavy])) and np.all(np.isnan(table["t_land"][~heavy]))
    np.testing.assert_array_equal(table["returned"], table["closest_distance"] <= 50.0)
    assert np.all(table["max_range"] >= np.hypot(table["Y1_final"], table["Z1_final"]) - 1e-9)
    assert np.all((table["state.Omega3"] >= 1.4) & (table["state.Omega3"] < 1.6))
    # files, and the spec and versions in the metadata
    import pyarrow.parquet as pq

    meta = json.loads(pq.read_schema(d / "sweep.parquet").metadata[b"jaxboom"])
    assert meta["spec"]["seed"] == 3 and "jax" in meta["versions"]
    assert (d / "sweep.csv").read_text().splitlines()[0].startswith('"index","params.k"')
    assert len(list((d / "chunks").glob("chunk_*.parquet"))) == 2


def test_sweep_is_reproducible(sweep_table, tmp_path):
    table, d = sweep_table
    again = jb.sweep(SPEC, tmp_path, progress=False)
    _equal_tables(table, again)
    assert (tmp_path / "sweep.csv").read_bytes() == (d / "sweep.csv").read_bytes()


def test_sweep_resumes_after_a_killed_run(sweep_table, tmp_path):
    """Kill a sweep after its first chunk; the rerun skips it and gives a bit-identical table."""
    spec = dict(SPEC, chunk_size=2)  # 8 chunks
    full = jb.sweep(spec, tmp_path / "full", progress=False)
    target = tmp_path / "killed"
    code = (
        "import jax; jax.config.update('jax_enable_x64', True); import jaxboom as jb; "
        f"jb.sweep({spec!r}, {str(target)!r}, progress=False)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code])
    chunks = target / "chunks"
    deadline = time.time() + 240
    while time.time() < deadline and not (chunks.exists() and list(chunks.glob("chunk_*.parquet"))):
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    done = sorted(chunks.glob("chunk_*.parquet"))
    assert 1 <= len(done) < 8, len(done)
    assert not (target / "sweep.parquet").exists()
    first_mtime = done[0].stat().st_mtime_ns
    resumed = jb.sweep(spec, target, progress=False)
    assert done[0].stat().st_mtime_ns == first_mtime  # finished chunks were skipped
    _equal_tables(full, resumed)
    assert (target / "sweep.csv").read_bytes() == (tmp_path / "full" / "sweep.csv").read_bytes()


def test_sweep_refuses_a_different_spec_in_the_same_folder(sweep_table):
    _, d = sweep_table
    with pytest.raises(ValueError, match="holds a different sweep"):
        jb.sweep(dict(SPEC, seed=4), d, progress=False)


def test_sweep_splits_the_rows_in_even_chunks(sweep_table, tmp_path):
    """16 throws in chunks of at most 7: three chunks of 6, 6 and 4 rows (not 7, 7 and 2, whose
    last chunk would fly 5 padding rows), and the same table as in chunks of 8."""
    table, _ = sweep_table
    got = jb.sweep(dict(SPEC, chunk_size=7), tmp_path / "even", progress=False)
    import pyarrow.parquet as pq

    rows = [pq.read_metadata(f).num_rows for f in sorted((tmp_path / "even" / "chunks").glob("chunk_*.parquet"))]
    assert rows == [6, 6, 4]
    assert json.loads((tmp_path / "even" / "spec.json").read_text())["rows_per_chunk"] == 6
    for k in table:
        np.testing.assert_allclose(
            np.asarray(got[k], float), np.asarray(table[k], float), rtol=1e-10, atol=1e-12, err_msg=k
        )
    # a folder written with the former layout (chunks of chunk_size rows) is not resumed with this one
    old = tmp_path / "old"
    (old / "chunks").mkdir(parents=True)
    meta = json.loads((tmp_path / "even" / "spec.json").read_text())
    del meta["rows_per_chunk"]
    (old / "spec.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="in chunks of 7 rows .* chunks of 6"):
        jb.sweep(dict(SPEC, chunk_size=7), old, progress=False)


def test_sweep_on_dask_local_cluster(sweep_table, tmp_path):
    distributed = pytest.importorskip("distributed")
    table, _ = sweep_table
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        got = jb.sweep(SPEC, tmp_path, client=client, progress=False)
    for k in table:
        np.testing.assert_allclose(
            np.asarray(got[k], dtype=float), np.asarray(table[k], dtype=float), rtol=1e-12, equal_nan=True, err_msg=k
        )


def test_sampling_is_reproducible_and_per_field():
    spec = validate_spec(SPEC)
    a, b = sample_inputs(spec), sample_inputs(spec)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    c = sample_inputs(validate_spec(dict(SPEC, seed=4)))
    assert not np.array_equal(a["params.cy1"], c["params.cy1"])
    np.testing.assert_array_equal(a["state.theta"], c["state.theta"])  # grids do not depend on the seed
    loguni = sample_inputs(
        validate_spec({"n": 2000, "t1": 1.0, "params": {"mu": {"dist": "loguniform", "low": 0.01, "high": 1.0}}})
    )
    assert abs(np.median(np.log10(loguni["params.mu"])) + 1.0) < 0.05


def test_adding_a_field_changes_no_other_draw():
    """Regression: streams were keyed by field position, so a new field shifted every later draw."""
    base = {"n": 64, "t1": 1.0, "params": {"cy1": {"dist": "normal", "mean": 5.0, "std": 0.1}}}
    base["state"] = {"theta": {"dist": "uniform", "low": 0.3, "high": 0.7}}
    more = {**base, "params": {"cx0": {"dist": "normal", "mean": 0.01, "std": 1e-4}, **base["params"]}}
    a, b = sample_inputs(validate_spec(base)), sample_inputs(validate_spec(more))
    for k in ("params.cy1", "state.theta"):
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(b["params.cx0"], a["params.cy1"])


@pytest.mark.parametrize(
    ("patch", "match"),
    [
        ({"params": {"nope": 1.0}}, r"unknown field\(s\) \['params.nope'\]"),
        ({"state": {"gamma": 1.0}}, r"unknown field\(s\) \['state.gamma'\]"),
        ({"params": {"cx0": {"dist": "normal", "mean": 0.01, "std": -1.0}}}, "non-negative std"),
        ({"params": {"cx0": {"dist": "uniform", "low": 2.0, "high": 1.0}}}, "needs low < high"),
        ({"params": {"mu": {"dist": "loguniform", "low": 0.0, "high": 1.0}}}, "needs low > 0"),
        ({"params": {"cx0": {"dist": "gamma"}}}, "dist must be one of"),
        ({"params": {"cx0": {"dist": "grid", "values": []}}}, "non-empty list"),
        ({"n": -5}, "n must be a positive count"),
        ({"t1": 0.0}, "t1 must be a positive number"),
        ({"t1": -3.0}, "t1 must be a positive number"),
        ({"model": "magic"}, "model must be one of"),
        ({"colour": "red"}, r"unknown spec keys \['colour'\]"),
    ],
)
def test_bad_specs(patch, match, tmp_path):
    spec = {k: v for k, v in SPEC.items() if k not in ("params", "state")} | patch
    with pytest.raises(ValueError, match=match):
        jb.sweep(spec, tmp_path, progress=False)
    assert not (tmp_path / "chunks").exists()  # rejected before anything was written or compiled


def test_cli_sweep(tmp_path, capsys):
    from jaxboom.cli import main

    spec = tmp_path / "spec.toml"
    spec.write_text('n = 3\nt1 = 200.0\nchunk_size = 4\n[state]\nOmega3 = {dist = "grid", values = [1.4, 1.6]}\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "6 throws in" in out and "status: COMPLETED 6" in out
    assert (tmp_path / "o" / "sweep.parquet").exists()


def test_sweep_of_preset_throws_in_si_units(tmp_path):
    """A spec naming a preset samples throws in m/s, rev/s and degrees; the table is in m and s."""
    spec = {
        "preset": "tri",
        "n": 6,
        "t1": 8.0,
        "chunk_size": 8,
        "throw": {
            "speed": {"dist": "uniform", "low": 20.0, "high": 22.0},
            "spin": {"dist": "grid", "values": [11.5, 12.5]},
            "layover": {"dist": "uniform", "low": 12.0, "high": 20.0},
        },
    }
    table = jb.sweep(spec, tmp_path, progress=False)
    assert len(table["index"]) == 12
    for col in ("throw.speed", "throw.spin", "throw.layover", "closest_distance_m", "t_closest_s", "land_distance_m"):
        assert col in table, col
    np.testing.assert_array_equal(table["returned"], table["closest_distance_m"] <= 2.0)
    # the first throw, flown by hand in SI units, gives the same closest return
    pr = jb.preset("tri")
    s0 = jb.State.from_throw(
        speed=float(table["throw.speed"][0]),
        spin=float(table["throw.spin"][0]),
        layover=float(table["throw.layover"][0]),
        elevation=pr.elevation,
        release_height=pr.release_height,
        radius=pr.boomerang.radius,
        V0=pr.speed,
    )
    tr = jb.simulate_fast(pr.params(), s0, 8.0 / pr.time_scale(), model=pr.model(), metrics=True)
    np.testing.assert_allclose(
        float(tr.metrics.closest_distance) * pr.boomerang.radius, table["closest_distance_m"][0], rtol=1e-9
    )
    assert np.all(table["status"] == jb.Status.GROUND)  # every throw lands within 8 s
    assert np.all((table["t_land_s"] > 3) & (table["t_land_s"] < 8))


def test_the_specs_step_limit_reaches_the_solver(tmp_path):
    """Regression: sweeps hard-coded max_steps = 10^6; the spec's ``max_steps`` is the limit."""
    cy1 = {"dist": "uniform", "low": 4.9, "high": 5.1}
    spec = {"n": 4, "t1": 200.0, "chunk_size": 4, "max_steps": 5, "params": {"cy1": cy1}}
    table = jb.sweep(spec, tmp_path / "s", progress=False)
    assert np.all(table["status"] == jb.Status.MAX_STEPS), table["status"]
    assert np.all(table["n_steps"] <= 5)


def test_sweep_rejects_out_of_range_draws_before_writing(tmp_path):
    """A normal draw outside a field's range fails before the first chunk (nothing written)."""
    spec = {"n": 5000, "t1": 10.0, "chunk_size": 100, "params": {"eps": {"dist": "normal", "mean": 0.2, "std": 0.08}}}
    with pytest.raises(ValueError, match="eps"):
        jb.sweep(spec, tmp_path / "s", progress=False)
    assert not (tmp_path / "s").exists()
    with pytest.raises(ValueError, match="needs a preset"):
        jb.sweep({"t1": 1.0, "throw": {"speed": 20.0}}, tmp_path / "s", progress=False)
    with pytest.raises(ValueError, match="preset must be one of"):
        jb.sweep({"t1": 1.0, "preset": "boomer"}, tmp_path / "s", progress=False)
