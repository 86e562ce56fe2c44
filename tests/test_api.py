"""One consistent API (issue 14): the same defaults and names everywhere, options bundled, old names kept.

Almost every check here stops in validation, before anything compiles: the file runs in seconds.
"""

import inspect
import pathlib
import warnings

import jax
import numpy as np
import pytest

import jaxboom as jb
from jaxboom._compat import enable_x64

jax.config.update("jax_enable_x64", True)

P, S = jb.Params.paper(), jb.State.paper()
DOC = pathlib.Path(__file__).parents[1] / "docs" / "api_conventions.md"

# every entry point that flies, with the arguments that reach its validation and no further
FLYERS = {
    "simulate": lambda **k: jb.simulate(P, S, 10.0, **k),
    "simulate_fast": lambda **k: jb.simulate_fast(P, S, 10.0, **k),
    "simulate_batch": lambda **k: jb.simulate_batch(P, S, 10.0, **k),
}


def _case():
    return jb.load_case("vee")


def test_every_entry_point_has_the_same_integration_defaults():
    """rtol/atol/max_steps default to None (resolved by dtype) and integrator= exists everywhere."""
    for name in ("simulate", "simulate_fast", "fly", "fit", "fit_batch", "aim", "design", "catch_cloud", "fit_track"):
        sig = inspect.signature(getattr(jb, name))
        assert "integrator" in sig.parameters, name
        for k in ("rtol", "atol"):
            assert sig.parameters[k].default is None, (name, k)
        if "max_steps" in sig.parameters:
            assert sig.parameters["max_steps"].default is None, name
        if "devices" in sig.parameters:
            assert sig.parameters["devices"].default is None, name
    assert inspect.signature(jb.sweep).parameters["devices"].default is None
    assert inspect.signature(jb.simulate_batch).parameters["devices"].default is None


def test_defaults_resolve_by_dtype_and_units():
    assert jb.default_tolerances("float64") == (1e-6, 1e-9)
    assert jb.default_tolerances("float64", "si") == (1e-6, 1e-6)
    assert jb.default_tolerances("float32") == (1e-5, 1e-6)
    assert jb.default_tolerances("float32", "si") == (1e-5, 1e-4)
    assert jb.default_tolerances() == (1e-6, 1e-9)  # x64 is on in the tests
    with enable_x64(False):
        assert jb.default_tolerances() == (1e-5, 1e-6)


def test_the_documented_table_is_the_code():
    """docs/api_conventions.md states the defaults that the code resolves (it cannot go stale)."""
    text = DOC.read_text()
    for dtype in ("float64", "float32"):
        for units in ("dimensionless", "si"):
            r, a = jb.default_tolerances(dtype, units)
            assert f"| {dtype} | {units} | {r:g} | {a:g} |" in text, (dtype, units)
    assert f"{jb.Integrator().max_steps:,}" in text


@pytest.mark.parametrize("name", sorted(FLYERS))
def test_integrator_and_loose_keywords_are_not_both_given(name):
    with pytest.raises(ValueError, match="integrator=Integrator.*not both.*rtol"):
        FLYERS[name](integrator=jb.Integrator(rtol=1e-7), rtol=1e-7)
    with pytest.raises(TypeError, match="integrator must be a jaxboom.Integrator"):
        FLYERS[name](integrator={"rtol": 1e-7})


def test_fly_aim_fit_take_an_integrator_too():
    c = _case()
    with pytest.raises(ValueError, match="fly: give the integration settings"):
        jb.fly(c.model, c.throw, 1.0, integrator=jb.Integrator(), atol=1e-6)
    with pytest.raises(ValueError, match="aim: give the integration settings"):
        jb.aim(c.model, c.throw, integrator=jb.Integrator(), rtol=1e-6)
    with pytest.raises(ValueError, match="fit: give the integration settings"):
        jb.fit(P, S, [1.0, 2.0], np.zeros((2, 3)), integrator=jb.Integrator(), max_steps=10)


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(rtol=0.0), r"rtol must lie in \(0, 1\]"),
        (dict(rtol=np.nan), "rtol must be finite"),
        (dict(atol=-1.0), r"atol must lie in \(0, inf\)"),
        (dict(max_steps=0), "max_steps must be a positive integer"),
        (dict(max_steps=2.5), "max_steps must be a positive integer"),
        (dict(dt0=-1.0), "dt0 must lie in"),
    ],
)
def test_bad_integration_settings_name_the_argument(bad, match):
    for name, f in FLYERS.items():
        with pytest.raises(ValueError, match=f"{name}.*{match}" if name != "simulate_batch" else match):
            f(**bad)
        with pytest.raises(ValueError, match=match):
            f(integrator=jb.Integrator(**bad))


@pytest.mark.parametrize("devices", [0, -1, 99, 1.0, True, "all"])
def test_devices_is_none_or_a_count_of_local_devices_everywhere(devices, tmp_path):
    """Regression: simulate_fast(devices=0) was accepted silently."""
    c = _case()
    calls = {
        "simulate_fast": lambda: jb.simulate_fast(P, S, 10.0, devices=devices),
        "simulate_batch": lambda: jb.simulate_batch(P, S, 10.0, devices=devices),
        "fly": lambda: jb.fly(c.model, c.throw, 1.0, devices=devices),
        "sweep": lambda: jb.sweep({"n": 2, "t1": 10.0}, tmp_path / "sw", devices=devices, progress=False),
    }
    for name, call in calls.items():
        with pytest.raises(ValueError, match=rf"{name}: devices must be None \(all \d+ local devices\)"):
            call()
    assert not (tmp_path / "sw").exists()  # nothing written


def test_a_tolerance_below_float32_resolution_warns():
    with enable_x64(False):
        with pytest.warns(jb.ToleranceWarning, match=r"rtol=1e-08 is below what float32 resolves"):
            with pytest.raises(ValueError, match="lanes must be a positive integer"):
                jb.simulate_fast(P, S, 10.0, rtol=1e-8, lanes=0)  # stops after the warning, before compiling
    with warnings.catch_warnings():
        warnings.simplefilter("error", jb.ToleranceWarning)
        with pytest.raises(ValueError, match="lanes must be a positive integer"):
            jb.simulate_fast(P, S, 10.0, rtol=1e-8, lanes=0)  # float64 resolves it: no warning


def test_fit_keyword_is_deprecated_but_still_works():
    """fit(fit=...) shadowed the function; the argument is fields= now, fit= warns."""
    with pytest.warns(DeprecationWarning, match=r"fit\(fit=...\) is deprecated.*fields="):
        with pytest.raises(ValueError, match="fields must be distinct names"):
            jb.fit(P, S, [1.0, 2.0], np.zeros((2, 3)), fit=("cx0", "cx0"))
    with pytest.raises(ValueError, match="fields= only"):
        jb.fit(P, S, [1.0, 2.0], np.zeros((2, 3)), fields=("cy1",), fit=("cx0",))
    with pytest.warns(DeprecationWarning, match=r"fit_batch\(fit=...\)"):
        with pytest.raises(ValueError, match="fields must be distinct names"):
            jb.fit_batch(P, S, [1.0, 2.0], np.zeros((2, 2, 3)), fit=("nope",))


def test_sweep_tolerances_follow_the_dtype_of_the_spec():
    from jaxboom._sweep import validate_spec

    v64 = validate_spec({"n": 1, "t1": 10.0})
    assert (v64["rtol"], v64["atol"]) == jb.default_tolerances("float64")
    v32 = validate_spec({"n": 1, "t1": 10.0, "x64": False})
    assert (v32["rtol"], v32["atol"]) == jb.default_tolerances("float32")
    assert validate_spec({"n": 1, "t1": 10.0, "rtol": 1e-7})["rtol"] == 1e-7


def test_figures_leave_pyplot_alone(tmp_path):
    """plotting used to switch the process's matplotlib backend (a global side effect)."""
    matplotlib = pytest.importorskip("matplotlib")
    from jaxboom.plotting import new_figure

    before = matplotlib.get_backend()
    fig = new_figure(figsize=(2, 2))
    fig.subplots(1, 1).plot([0, 1], [0, 1])
    fig.savefig(tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 0
    assert matplotlib.get_backend() == before
    import matplotlib.pyplot as plt

    assert plt.get_fignums() == []  # not registered with pyplot


def test_a_new_end_time_reuses_the_compilation(caplog):
    """Regression: t1 (and t_max, dt0) reached the compiled solve as Python floats, which
    equinox's filter_jit treats as static: every new value recompiled (3-5 s each)."""
    import logging

    jb.simulate_fast(P, S, 30.0, dt0=0.1)  # compiles (or reuses an earlier compile of this shape)
    with jax.log_compiles(True), caplog.at_level(logging.WARNING):
        caplog.clear()
        jb.simulate_fast(P, S, 40.0, dt0=0.2)
    compiles = [r.getMessage() for r in caplog.records if "ompil" in r.getMessage()]
    assert compiles == [], compiles


def test_module_docstrings_list_what_exists():
    """Regression: the package docstring listed two presets of six, cli's one command of five."""
    import jaxboom.cli
    from jaxboom._presets import BODY_PRESETS

    for name in tuple(jb.PRESETS) + tuple(BODY_PRESETS):
        assert f'"{name}"' in jb.__doc__ or f"``{name}``" in jb.__doc__, name
    for cmd in _cli_commands():
        assert f"jaxboom {cmd}" in jaxboom.cli.__doc__, cmd


def _cli_commands() -> list[str]:
    """The subcommands as the CLI's own parser lists them (``jaxboom --help``)."""
    import contextlib
    import io
    import re

    import jaxboom.cli

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit):
        jaxboom.cli.main(["--help"])
    cmds = re.search(r"\{([a-z_,]+)\}", buf.getvalue()).group(1).split(",")
    assert {"paper", "throw", "fit", "sweep", "aim"} <= set(cmds)
    return cmds


def test_return_types_are_the_documented_ones(tmp_path):
    """Regression: some functions returned numpy arrays and others JAX arrays without saying so.
    ``docs/api_conventions.md`` (Return types): the pure-JAX flights return JAX arrays, the jobs
    numpy arrays."""
    P, S = jb.Params.paper(), jb.State.paper()
    is_jax = lambda tree: all(isinstance(a, jax.Array) for a in jax.tree_util.tree_leaves(tree))
    is_np = lambda tree: all(isinstance(a, (np.ndarray, np.generic)) for a in jax.tree_util.tree_leaves(tree))
    tr = jb.simulate_fast(P, S, 20.0, ts=np.linspace(0.0, 20.0, 5))
    assert is_jax(tr.position) and is_jax(tr.final) and is_jax(jb.flight_summary(tr))
    assert is_jax(jb.simulate(P, S, 20.0).final)
    batch = jb.simulate_batch(P.replace(cy1=np.array([4.9, 5.1])), S, 20.0, ts=np.linspace(0.0, 20.0, 5))
    assert is_np(batch.position) and is_np(batch.final)
    obs = jb.synthetic_observations(P, S, np.linspace(1.0, 20.0, 4))
    assert is_np(obs)
    csv_path = tmp_path / "obs.csv"
    rows = [f"{t},{a},{b},{c}" for t, (a, b, c) in zip(range(1, 5), obs, strict=True)]
    csv_path.write_text("t,X1,Y1,Z1\n" + "\n".join(rows))
    assert all(is_np(x) for x in jb.load_observations(csv_path))


def test_fit_options_travel_as_one_bundle():
    """Regression: ``_fit._setup_and_run`` passed 16 positional options through; they are one
    ``_FitOptions`` now."""
    import inspect

    from jaxboom import _fit

    sig = inspect.signature(_fit._setup_and_run)
    assert len(sig.parameters) <= 8, list(sig.parameters)
    assert "_FitOptions" in str(list(sig.parameters.values())[-1].annotation)


def test_no_module_changes_global_jax_configuration():
    """Regression: ``jaxboom.cli.main()`` turned on ``jax_enable_x64`` for the whole process.
    No call ``jax.config.update(...)`` (or ``config.update``) is left in the package; float64 in
    the CLI and sweeps is the ``enable_x64`` context of ``jaxboom._compat``. The one exception is
    the ``jaxboom`` command's own process (``jaxboom.cli.console``, the console script, not
    ``main``), which turns on the persistent compilation cache and nothing else."""
    import ast
    import pathlib

    root = pathlib.Path(jb.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        tree = ast.parse(path.read_text())
        allowed = set()
        for fn in ast.walk(tree):
            if isinstance(fn, ast.FunctionDef) and fn.name == "console" and path.name == "cli.py":
                allowed |= {id(n) for n in ast.walk(fn)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "update":
                target = ast.unparse(node.func.value)
                if target.endswith("config"):
                    text = ast.unparse(node)
                    if id(node) in allowed and text.startswith("jax.config.update('jax_compilation_cache_dir'"):
                        continue
                    offenders.append(f"{path.relative_to(root)}:{node.lineno}: {text}")
    assert not offenders, offenders
