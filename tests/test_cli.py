"""``jaxboom paper`` end to end: files written, CSV layout, printed table, JSON summary, argument errors.

The command runs once (module-scoped fixture, a short flight: tau = 300, 61 samples) and
the tests inspect what it wrote and printed.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os

import numpy as np
import pytest

import jaxboom.cli
from jaxboom._io import CSV_COLUMNS

T1 = 300.0
N_SAVE = 61
MODELS = ("averaged", "printed")
SUMMARY_KEYS = {
    "t_turn",
    "far_distance",
    "t_closest",
    "closest_distance",
    "closest_point",
    "max_height",
    "t_max_height",
    "u_final",
    "Omega3_final",
    "t_end",
    "status",
    "wall_s",
}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = jaxboom.cli.main(["paper", "--out", str(out), "--t1", "300", "--n-save", str(N_SAVE), "--quiet"])
    return rc, out, buf.getvalue()


def read_csv(path):
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def table_row(stdout: str, label: str) -> list[str]:
    """The cells of the printed summary row that starts with ``label`` (one per model)."""
    lines = [ln for ln in stdout.splitlines() if ln.startswith(label)]
    assert len(lines) == 1, (label, lines)
    return lines[0][len(label) :].split()


def test_return_code_and_files(run):
    rc, out, _ = run
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert {"paper_averaged.csv", "paper_printed.csv", "paper_flight.png", "paper_summary.json"} <= names
    png = (out / "paper_flight.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(png) > 10_000  # a real figure, not an empty file


@pytest.mark.parametrize("model", MODELS)
def test_csv(run, model):
    _, out, _ = run
    header, data = read_csv(out / f"paper_{model}.csv")
    assert tuple(header) == CSV_COLUMNS
    assert header[0] == "tau" and len(header) == 16
    assert data.shape == (N_SAVE, len(CSV_COLUMNS))
    tau = data[:, 0]
    assert tau[0] == 0.0 and tau[-1] == T1
    np.testing.assert_allclose(np.diff(tau), T1 / (N_SAVE - 1), rtol=1e-9)
    assert np.all(np.isfinite(data))
    # first row is the paper's launch state: u=1, X1=20, Omega3=1.5, theta=pi/6, q=(cos pi/12, 0, sin pi/12, 0)
    first = dict(zip(header, data[0], strict=True))
    assert (first["u"], first["X1"], first["Y1"], first["Omega3"]) == (1.0, 20.0, 0.0, 1.5)
    assert first["theta"] == pytest.approx(np.pi / 6, abs=1e-11)
    # unit quaternions throughout
    np.testing.assert_allclose(np.linalg.norm(data[:, 12:16], axis=1), 1.0, atol=1e-9)
    assert data[-1, header.index("Y1")] > 100.0  # it flew


def test_csv_models_differ(run):
    _, out, _ = run
    _, a = read_csv(out / "paper_averaged.csv")
    _, p = read_csv(out / "paper_printed.csv")
    np.testing.assert_array_equal(a[0], p[0])
    assert np.max(np.abs(a[-1, 1:4] - p[-1, 1:4])) > 1e-3


def test_printed_summary(run):
    _, _, stdout = run
    for label in (
        "closest return after first turn (l)",
        "first turn: farthest point (l) at tau",
        "top height X1 (l) at tau",
        "final u",
        "final Omega3",
        "end of flight tau",
        "solver status",
    ):
        assert label in stdout, label
    assert table_row(stdout, "solver status") == ["COMPLETED", "COMPLETED"]
    assert table_row(stdout, "end of flight tau") == ["300.0", "300.0"]
    header = [ln for ln in stdout.splitlines() if ln.strip().split() == list(MODELS)]
    assert len(header) == 1
    assert "reached t1" in stdout
    assert "progress" not in stdout.lower()


def test_json_summary(run):
    _, out, stdout = run
    summary = json.loads((out / "paper_summary.json").read_text())
    assert set(summary) == set(MODELS)
    for model in MODELS:
        s = summary[model]
        assert set(s) == SUMMARY_KEYS, model
        assert s["status"] == 0 and s["t_end"] == T1
        assert len(s["closest_point"]) == 3
        assert s["wall_s"] > 0
        assert all(np.isfinite(v) for k, v in s.items() if k != "closest_point")
    # the printed table shows the JSON numbers
    assert table_row(stdout, "final u") == [f"{summary[m]['u_final']:.4f}" for m in MODELS]
    assert table_row(stdout, "final Omega3") == [f"{summary[m]['Omega3_final']:.4f}" for m in MODELS]
    assert table_row(stdout, "closest return after first turn (l)") == [
        f"{summary[m]['closest_distance']:.2f}" for m in MODELS
    ]


@pytest.mark.parametrize("model", MODELS)
def test_json_matches_csv_last_row(run, model):
    _, out, _ = run
    header, data = read_csv(out / f"paper_{model}.csv")
    s = json.loads((out / "paper_summary.json").read_text())[model]
    last = dict(zip(header, data[-1], strict=True))
    assert last["u"] == pytest.approx(s["u_final"], rel=1e-9)
    assert last["Omega3"] == pytest.approx(s["Omega3_final"], rel=1e-9)
    assert data[:, header.index("X1")].max() == pytest.approx(s["max_height"], rel=1e-9)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["paper", "--t1", "-5"], "--t1 must be positive"),
        (["paper", "--t1", "0"], "--t1 must be positive"),
        (["paper", "--n-save", "2"], "--n-save must be at least 3"),
        (["paper", "--models", "bogus"], "invalid choice"),
        ([], "required"),
    ],
)
def test_argument_errors_exit_2(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        jaxboom.cli.main(argv + (["--out", str(tmp_path / "x")] if argv else []))
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # rejected before any work


def test_throw_case_writes_the_trajectory_table(tmp_path):
    """``jaxboom throw --case FILE --out DIR``: the four-wing case flies its loop (issue 12)."""
    out = tmp_path / "case"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = jaxboom.cli.main(["throw", "--case", "smartboomerang_4w", "--out", str(out)])
    assert rc == 0
    with open(out / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:5] == ["t_s", "x_m", "y_m", "z_m", "speed_mps"]
    a = np.array(rows[1:], float)
    np.testing.assert_allclose(a[0, :5], [0.0, 0.0, 0.0, 1.5, 25.0], atol=1e-12)
    assert np.all(np.diff(a[:, 0]) > 0)
    horiz = np.hypot(a[:, 1], a[:, 2])
    assert 10.0 < horiz.max() < 15.0  # a loop of about a dozen metres
    assert a[:, 2].max() > 8.0  # it turns left, towards +y
    # and comes back past the thrower, skimming the ground, by the source's 2.85 s (regression:
    # the source's inflow azimuth read with the wrong sign, and its x_ac vectors along the
    # chords, landed it 7 m short after 2.0 s)
    k = int(np.searchsorted(a[:, 0], 2.85))
    assert horiz[k] < 1.0 and a[k, 3] > 0.3  # (0.1 m from the thrower, 0.8 m up)
    assert a[60:k, 3].min() < 0.5  # the skim (0.11 m at 2.4 s)
    s = json.loads((out / "summary.json").read_text())
    # later the source's positive-feedback inflow has roots on both sides of 0 (at hover
    # speed): the flight ends there, with a note, instead of grinding through collapsing steps
    assert s["inflow"] == "source" and s["status"] == "FAILED" and 3.0 < s["t_end_s"] < 6.0
    assert "roots" in s["note"] and "roots" in buf.getvalue()
    assert (out / "throw.png").stat().st_size > 10_000


def test_throw_without_flags_flies_a_returning_preset(tmp_path):
    """``jaxboom throw`` with no flags: the general model's default preset comes back (issue 12)."""
    out = tmp_path / "default"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = jaxboom.cli.main(["throw", "--out", str(out)])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["case"] == jaxboom.cli.DEFAULT_THROW_CASE and s["inflow"] == "momentum"
    assert s["catch_m"] < 2.0 and 3.0 < s["t_catch_s"] < 8.0
    assert s["catch_speed_mps"] < min(12.0, s["release_speed_mps"])
    assert "down through catch height" in buf.getvalue()
    # where it comes down: on the written path at the catch time, and at the catch distance
    assert np.hypot(s["catch_x_m"], s["catch_y_m"]) == pytest.approx(s["catch_m"], rel=1e-12)
    tr = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    at = [np.interp(s["t_catch_s"], tr["t_s"], tr[k]) for k in ("x_m", "y_m", "z_m")]
    np.testing.assert_allclose(at, [s["catch_x_m"], s["catch_y_m"], 1.5], atol=0.02)
    assert f"x {s['catch_x_m']:.2f} m, y {s['catch_y_m']:.2f} m" in buf.getvalue()
    vx, vy, vz = (np.interp(s["t_catch_s"], tr["t_s"], tr[k]) for k in ("vx_mps", "vy_mps", "vz_mps"))
    assert vz < 0 and s["catch_descent_deg"] == pytest.approx(np.degrees(np.arctan2(-vz, np.hypot(vx, vy))), abs=0.5)


def test_throw_case_refuses_strip_flags(tmp_path):
    with pytest.raises(SystemExit, match="--mass"):
        jaxboom.cli.main(["throw", "--case", "vee", "--mass", "90", "--out", str(tmp_path)])


@pytest.mark.slow
def test_aim_prints_the_release_and_the_whole_tolerance_table(tmp_path, capsys):
    """``jaxboom aim --case FILE``: the release, the tolerance table of all six variables (the
    default ``--table all``), aim.json and the figure (issue 13). The ``quad`` case on a coarse
    quadrature (4 Gauss points per blade), from a guess 3% fast."""
    import re

    from jaxboom._cases import CASES

    src = CASES["quad"].read_text().replace("n_elements = 8", "n_elements = 4")
    src = re.sub(r'"\.\./polars/', f'"{(CASES["quad"].parent.parent / "polars").as_posix()}/', src)
    case = tmp_path / "quad_coarse.toml"
    case.write_text(src)
    out = tmp_path / "aim"
    guess = float(jaxboom.load_case(case).throw.speed) * 1.03
    rc = jaxboom.cli.main(["aim", "--case", str(case), "--speed", str(guess), "--out", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    s = json.loads((out / "aim.json").read_text())
    assert s["converged"] and s["error_m"] < 0.05
    assert s["first_guess"]["speed"] == pytest.approx(guess)
    assert s["aimed"]["spin"] == pytest.approx(float(jaxboom.load_case(case).throw.spin))  # not free: stays
    assert set(s["tolerance_m_per_unit"]) == {"speed", "spin", "layover", "elevation", "direction", "disc_angle"}
    assert all(0.0 < v < 20.0 for v in s["tolerance_m_per_unit"].values())
    assert "per 1 rev/s  of spin" in printed and "per 1 deg    of disc_angle" in printed
    assert (out / "aim.png").stat().st_size > 10_000


def test_compilation_cache_folder_follows_the_environment(tmp_path):
    where = jaxboom.cli.compilation_cache_dir
    assert where({}) == os.path.join(os.path.expanduser("~"), ".cache", "jaxboom", "jax")
    assert where({"XDG_CACHE_HOME": str(tmp_path)}) == str(tmp_path / "jaxboom" / "jax")
    assert where({"JAXBOOM_COMPILATION_CACHE": "/c", "XDG_CACHE_HOME": "/x"}) == "/c"
    for off in ("off", "OFF", "0", "false", "none"):
        assert where({"JAXBOOM_COMPILATION_CACHE": off}) is None
    # a JAX cache folder of the user's own wins, even over "off"
    assert where({"JAX_COMPILATION_CACHE_DIR": "/j", "JAXBOOM_COMPILATION_CACHE": "off"}) == "/j"


@pytest.mark.slow
def test_the_command_keeps_and_reuses_its_compiled_flights(tmp_path):
    """The ``jaxboom`` command (``console``) writes JAX's persistent cache; a second identical run
    loads every program from it and compiles nothing new (no new entry); ``off`` writes none,
    and ``main`` called from Python leaves the process's JAX configuration alone."""
    import os
    import subprocess
    import sys

    import jax

    cache = tmp_path / "cache"
    argv = [sys.executable, "-m", "jaxboom.cli", "paper", "--out", str(tmp_path / "o"), "--t1", "100", "--quiet"]
    env = dict(os.environ, JAXBOOM_COMPILATION_CACHE=str(cache))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    subprocess.run(argv, env=env, check=True, capture_output=True)
    first = sorted(p.name for p in cache.iterdir())
    assert first, "the command wrote no compiled program to its cache"
    subprocess.run(argv, env=env, check=True, capture_output=True)
    assert sorted(p.name for p in cache.iterdir()) == first
    off = tmp_path / "off"
    subprocess.run(argv, env=dict(env, JAXBOOM_COMPILATION_CACHE="off", XDG_CACHE_HOME=str(off)), check=True)
    assert not (off / "jaxboom").exists()  # (matplotlib may keep its own cache there)
    before = jax.config.jax_compilation_cache_dir
    with contextlib.redirect_stdout(io.StringIO()):
        jaxboom.cli.main(["paper", "--out", str(tmp_path / "p"), "--t1", "100", "--quiet"])
    assert jax.config.jax_compilation_cache_dir == before


def test_the_sweep_command_asks_for_one_cpu_device_per_core():
    flags = jaxboom.cli.sweep_xla_flags
    assert flags(["sweep", "s.toml"], {}, cores=2) == "--xla_force_host_platform_device_count=2"
    assert flags(["sweep", "s.toml"], {"XLA_FLAGS": "--xla_cpu_foo=1"}, cores=3) == (
        "--xla_cpu_foo=1 --xla_force_host_platform_device_count=3"
    )
    # the caller's own device count stays, and other commands are left alone
    assert flags(["sweep", "s"], {"XLA_FLAGS": "--xla_force_host_platform_device_count=1"}, cores=2) is None
    assert flags(["aim", "--preset", "quad"], {}, cores=2) is None and flags([], {}, cores=2) is None
    assert flags(["sweep"], {}).endswith(f"={len(os.sched_getaffinity(0))}")
