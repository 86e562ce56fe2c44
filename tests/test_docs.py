"""The documentation under test: the API reference builds, and the examples in it run.

1. ``mkdocs build --strict`` builds the API reference (``mkdocs.yml``, ``docs/api``) without a
   warning, and every name in ``jaxboom.__all__`` has a ``::: jaxboom.NAME`` entry on a page.
   Skipped, with the reason, when mkdocs or mkdocstrings is not installed (``pip install
   '.[docs]'``; the ``dev`` extra has them).
2. The docstring examples (``>>>`` lines) of the public API run under ``doctest``: every name
   in ``jaxboom.__all__`` (a class with its methods), the public classes and functions of
   ``jaxboom.models`` and its submodules, and ``jaxboom.plotting``. Conventions for writing
   them:

   - they run in float64 (``tests/conftest.py``), on the CPU, with the repository root as the
     working directory, and with ``jax``, ``jnp`` (``jax.numpy``), ``np`` (numpy) and ``jb``
     (jaxboom) already imported; any other import is written out in the example;
   - option flags ``ELLIPSIS`` and ``NORMALIZE_WHITESPACE`` are on; print rounded numbers
     (``round(float(x), 4)``, ``print(a.round(3))``) so that the output is stable;
   - they must be cheap: seconds, tiny batches and short flights. Examples that repeat a call
     of another example (same function, same shapes, same ``t1`` and static options: the fused
     engine compiles per ``t1``) reuse its compilation, and so does the README. Those that
     cannot be cheap (an optimisation through flights, a sweep, the blade-element engine:
     10-60 s of compilation each) are listed in ``SLOW_DOCTESTS`` and run under the ``slow``
     marker (``make test-slow`` and ``make test-all`` run them, ``make test`` does not).
3. The Python code blocks of ``README.md``, in the order of the README and in one namespace (a
   later block may use the names of an earlier one), from the repository root:

   - ```` ```python ````: runs in the default run;
   - ```` ```python slow ````: runs too, but only under the ``slow`` marker (about a minute
     of compilation: derivatives through a flight); the slow test runs every ``python`` and
     ``python slow`` block;
   - ```` ```python no-run ````: shown, never run: it needs data or names that the README does
     not define, or minutes of compilation (the blade-element block: its calls, ``load_case``,
     ``fly``, ``summarize`` and ``Boomerang.from_blades``, run in the docstring examples);
   - ``bash``, ``toml``, ``text``, ``console`` or no language: never run.

   GitHub highlights all three Python kinds as Python (it reads the first word). Paths a block
   writes under ``out/`` go to a temporary folder.
"""

from __future__ import annotations

import doctest
import importlib.util
import inspect
import pathlib
import re
import subprocess
import sys
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
import jaxboom.models
import jaxboom.plotting

ROOT = pathlib.Path(__file__).resolve().parents[1]

# Docstring examples that cost more than a few seconds, run under the slow marker: each compiles
# an optimisation through flights (aim: about a minute; fit, fit_batch), a chunked sweep, or the
# blade-element engine (fly and the examples that repeat its flight). Examples that repeat one
# call share its compilation, so they go together.
SLOW_DOCTESTS = {
    "jaxboom.fit",
    "jaxboom.FitResult",
    "jaxboom.fit_batch",
    "jaxboom.sweep",
    "jaxboom.fly",
    "jaxboom.Flight",
    "jaxboom.summarize",
    "jaxboom.plotting.plot_body_flights",
}

OPTIONFLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

# Docstring examples run by another test module, in the process that already compiled their
# call (aim through a flight costs minutes to compile; tests/test_aim.py aims the same boomerang)
RUN_ELSEWHERE = {
    "jaxboom.aim": "tests/test_aim.py",
    "jaxboom.AimResult": "tests/test_aim.py",
    "jaxboom.design": "tests/test_design.py",
    "jaxboom.fit_track": "tests/test_track.py",
}


# --- 1. the API reference -------------------------------------------------------------------


def _have_mkdocs() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("mkdocs", "mkdocstrings", "mkdocstrings_handlers"))


@pytest.mark.skipif(not _have_mkdocs(), reason="mkdocs/mkdocstrings not installed (pip install '.[docs]')")
def test_api_reference_builds_without_warnings(tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"), "-d", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{log}"
    assert "WARNING" not in log, log
    for page in ("simulate", "params", "sweep", "fit", "body", "models", "plotting"):
        html = (site / "api" / page / "index.html").read_text()
        # tools/griffe_rst_roles.py: no Sphinx role is left verbatim, and "Example:" sections are
        # rendered as code (not as the nested block quotes that '>>>' makes in Markdown)
        assert ":class:" not in html and ":func:" not in html, page
        assert "<blockquote>\n<blockquote>" not in html, page
    html = (site / "api" / "simulate" / "index.html").read_text()
    assert 'id="jaxboom.simulate"' in html
    assert '<span class="gp">&gt;&gt;&gt; </span>' in html  # examples as highlighted code


def test_every_public_name_has_an_api_entry():
    text = "\n".join(p.read_text() for p in sorted((ROOT / "docs" / "api").glob("*.md")))
    entries = set(re.findall(r"^:::\s*(jaxboom[\w.]*)", text, flags=re.M))
    missing = [n for n in jb.__all__ if f"jaxboom.{n}" not in entries]
    assert not missing, f"names of jaxboom.__all__ without a '::: jaxboom.NAME' entry in docs/api: {missing}"
    for name in _models_public():
        assert f"jaxboom.models.{name}" in entries, name
    assert "jaxboom.plotting" in entries


# --- 2. docstring examples ------------------------------------------------------------------


def _models_public() -> list[str]:
    """The public classes of jaxboom.models (its __all__ minus submodules, tables and helpers)."""
    return [n for n in jaxboom.models.__all__ if inspect.isclass(getattr(jaxboom.models, n))]


def _required_objects() -> list[tuple[str, object]]:
    """What must carry an example: jaxboom.__all__, the classes of jaxboom.models, jaxboom.plotting."""
    objs = [(f"jaxboom.{n}", getattr(jb, n)) for n in jb.__all__]
    objs += [(f"jaxboom.models.{n}", getattr(jaxboom.models, n)) for n in _models_public()]
    objs += [(f"jaxboom.plotting.{n}", getattr(jaxboom.plotting, n)) for n in jaxboom.plotting.__all__]
    return [(n, o) for n, o in objs if not isinstance(o, (dict, tuple, list, str, int, float, types.ModuleType))]


def _public_objects() -> list[tuple[str, object]]:
    """Whose examples run: the required objects, plus the public names of the models' submodules."""
    objs = [(f"jaxboom.{n}", getattr(jb, n)) for n in jb.__all__]
    # the submodules last, so that a class's examples are named as jaxboom.models exports it
    objs += [
        (f"jaxboom.models.{n}", getattr(jaxboom.models, n))
        for n in jaxboom.models.__all__
        if not isinstance(getattr(jaxboom.models, n), types.ModuleType)
    ]
    for sub in ("averaged", "printed", "strip", "blade", "bem", "laws"):
        mod = getattr(jaxboom.models, sub)
        objs += [(f"jaxboom.models.{sub}.{n}", getattr(mod, n)) for n in mod.__all__]
    objs += [(f"jaxboom.plotting.{n}", getattr(jaxboom.plotting, n)) for n in jaxboom.plotting.__all__]
    return objs


def _doctests() -> list[doctest.DocTest]:
    finder = doctest.DocTestFinder(exclude_empty=True)
    seen, tests = set(), []
    for name, obj in _public_objects():
        if isinstance(obj, (dict, tuple, list, str, int, float)):  # tables such as PRESETS
            continue
        for t in finder.find(obj, name):
            key = (t.filename, t.lineno, t.docstring)
            if not t.examples or key in seen:
                continue
            seen.add(key)
            tests.append(t)
    return sorted(tests, key=lambda t: t.name)


_DOCTESTS = _doctests()


def _is_slow(test: doctest.DocTest) -> bool:
    return any(test.name == s or test.name.startswith(s + ".") for s in SLOW_DOCTESTS)


def test_every_public_object_has_an_example():
    names = {t.name for t in _DOCTESTS}
    without = [n for n, _ in _required_objects() if n not in names]
    # every public function and class carries an example (classes may carry it on a method)
    without = [n for n in without if not any(m.startswith(n + ".") for m in names)]
    assert not without, f"public objects without a docstring example: {without}"


@pytest.mark.parametrize(
    "test",
    [
        pytest.param(t, id=t.name, marks=[pytest.mark.slow] if _is_slow(t) else [])
        for t in _DOCTESTS
        if t.name not in RUN_ELSEWHERE
    ],
)
def test_docstring_examples(test, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert jax.config.jax_enable_x64, "docstring examples are written for float64 (tests/conftest.py)"
    test.globs = {"jax": jax, "jnp": jnp, "np": np, "jb": jb}
    out = []
    runner = doctest.DocTestRunner(optionflags=OPTIONFLAGS)
    runner.run(test, out=out.append)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, "".join(out)


# --- 3. README code blocks ------------------------------------------------------------------

_FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", flags=re.S | re.M)


def _readme_blocks() -> list[tuple[int, str, str]]:
    """(line, info string, code) of every fenced block of README.md."""
    text = (ROOT / "README.md").read_text()
    return [(text[: m.start()].count("\n") + 1, m.group(1).strip(), m.group(2)) for m in _FENCE.finditer(text)]


def _run_readme(kinds: set[str], tmp_path, monkeypatch) -> None:
    blocks = [(line, code) for line, info, code in _readme_blocks() if info in kinds]
    assert blocks, f"README.md has no blocks fenced {sorted(kinds)}"
    # the repository's example specs and data stay reachable; written files go to tmp_path
    monkeypatch.chdir(ROOT)
    namespace: dict = {"__name__": "__readme__"}
    for line, code in blocks:
        code = code.replace('"out/', f'"{tmp_path}/')
        try:
            exec(compile(code, f"README.md (block at line {line})", "exec"), namespace)
        except Exception as exc:  # pragma: no cover - the message is the point
            pytest.fail(f"README.md block at line {line} raised {type(exc).__name__}: {exc}")


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    _run_readme({"python"}, tmp_path, monkeypatch)


@pytest.mark.slow
def test_readme_slow_python_blocks_run(tmp_path, monkeypatch):
    _run_readme({"python", "python slow"}, tmp_path, monkeypatch)


def test_readme_fences_are_known():
    known = {"python", "python slow", "python no-run", "bash", "toml", "text", "console", ""}
    unknown = [(line, info) for line, info, _ in _readme_blocks() if info not in known]
    assert not unknown, f"README.md fences with an unknown info string (see tests/test_docs.py): {unknown}"
