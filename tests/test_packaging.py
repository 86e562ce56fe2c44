"""Packaging (issue 14): ranges tested at their lower bounds, heavy dependencies in extras."""

import importlib.util
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _load_tool():
    spec = importlib.util.spec_from_file_location("lowest_constraints", ROOT / "tools" / "lowest_constraints.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_core_dependencies_are_ranges_and_light():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = meta["dependencies"]
    assert all(">=" in r and "==" not in r for r in core), core
    names = {r.split(">")[0].split("[")[0].lower() for r in core}
    assert not names & {"matplotlib", "pyarrow", "dask", "numba", "lineax"}, names
    extras = meta["optional-dependencies"]
    assert any(r.startswith("matplotlib") for r in extras["plot"])
    assert any(r.startswith("pyarrow") for r in extras["sweep"])


def test_lowest_constraints_pin_every_lower_bound():
    """constraints-lowest.txt is what tools/lowest_constraints.py makes of pyproject.toml now."""
    tool = _load_tool()
    pins = dict(
        line.split("==", 1)
        for line in (ROOT / "constraints-lowest.txt").read_text().splitlines()
        if line and not line.startswith("#")
    )
    pins = {k.lower(): v for k, v in pins.items()}
    for name, low in tool.lower_bounds().items():
        assert pins.get(name) == low, (name, pins.get(name), low)
    newest = {
        line.split("==")[0].lower()
        for line in (ROOT / "constraints.txt").read_text().splitlines()
        if line and not line.startswith("#")
    }
    assert set(pins) == newest - tool.SKIP  # the same set of packages, the tools pinned alike


def test_the_core_runs_without_matplotlib_and_pyarrow(tmp_path):
    """With the extras absent: import, fly, and the CLI writes everything but the figure."""
    code = (
        "import sys; sys.modules['matplotlib'] = None; sys.modules['pyarrow'] = None\n"
        "import jaxboom as jb\n"
        "from jaxboom.cli import main\n"
        "tr = jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 20.0)\n"
        "assert tr.messages() == 'reached t1'\n"
        "rc = main(['paper', '--t1', '20', '--n-save', '5', '--models', 'averaged', '--quiet',"
        f" '--out', r'{tmp_path}'])\n"
        "assert rc == 0, rc\n"
        "import jax; assert not jax.config.jax_enable_x64, 'cli.main changed the global x64 setting'\n"
        "try:\n"
        f"    jb.sweep({{'n': 2, 't1': 5.0}}, r'{tmp_path / 'sw'}', progress=False)\n"
        "except ImportError as e:\n"
        "    print('sweep:', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "figure skipped: matplotlib is not installed" in out.stdout
    assert "sweep: sweep writes Parquet and CSV tables with pyarrow: pip install 'jaxboom[sweep]'" in out.stdout
    assert (tmp_path / "paper_averaged.csv").exists() and not (tmp_path / "paper_flight.png").exists()
    assert not (tmp_path / "sw").exists()
