"""Shared test configuration: float64 everywhere, XLA's faster-compiling CPU emitters, JAX's
persistent compilation cache, shared reference flights, docstring examples."""

import os
from pathlib import Path

# XLA's legacy CPU emitters for the tests, set before JAX starts its backend: the suite is bound
# by compilation (hundreds of distinct small solves), and these compile about 40% faster
# (measured: test_engine and test_fast from cold, 2 workers, 224 -> 132 s) while running large
# batches slower (BENCHMARKS.md, "The sweep's method and tolerance"), which the tests do not.
# The numbers are IEEE either way; the code generation differs. JAXBOOM_TEST_XLA_DEFAULTS=1
# keeps XLA's defaults (``make test-slow``, ``test-all`` and ``test-lowest`` set it, so CI also
# runs the suite on the default emitters); tests that start a subprocess with its own XLA_FLAGS get the defaults too.
# A test whose comparison needs XLA's own rounding at a given vector width (an ``"ind"`` group
# against ``"ad"`` in the same lanes, where one borderline step that flips moves a derivative
# by percents) is marked ``xla_defaults`` and skipped here; ``make test-slow`` runs on the defaults.
_LEGACY = "--xla_cpu_use_fusion_emitters=false"
if not os.environ.get("JAXBOOM_TEST_XLA_DEFAULTS") and "xla_cpu_use_fusion_emitters" not in os.environ.get(
    "XLA_FLAGS", ""
):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _LEGACY).strip()

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)

# JAX's persistent compilation cache, shared by the xdist workers and by later runs (``make
# test`` then ``make test-slow``, as CI runs them): a rerun loads the programs from disk
# instead of compiling them again (measured on XLA's default emitters: ``make test`` 19:19 from
# an empty cache, 10:34 with it filled; on the emitters above, 12:43 from empty; within one run
# from empty the gain is small, few programs repeat across modules). A cached executable is
# the one XLA would compile, so no result changes; ``jax.log_compiles`` still reports every
# jit cache miss, which the no-recompilation tests watch. A run from empty fills about 40 MB
# (``make clean`` removes it).
# JAXBOOM_TEST_JAX_CACHE="" turns it off, another value moves it. Test configuration only: the
# library itself configures nothing at import.
_CACHE = os.environ.get("JAXBOOM_TEST_JAX_CACHE", str(Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax"))
if _CACHE:
    jax.config.update("jax_compilation_cache_dir", _CACHE)

import jaxboom as jb  # noqa: E402


@pytest.fixture(scope="session")
def paper_params():
    return jb.Params.paper()


@pytest.fixture(scope="session")
def paper_state():
    return jb.State.paper()


def _run_docstring_examples(objs):
    """Run the docstring examples of ``objs`` ((object, dotted name) pairs); every one must have some."""
    import doctest

    import numpy as np

    tests = [t for o, n in objs for t in doctest.DocTestFinder().find(o, n) if t.examples]
    assert len(tests) == len(objs), [n for _, n in objs]
    for t in tests:
        t.globs = {"jb": jb, "np": np}
        out = []
        runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        runner.run(t, out=out.append)
        assert runner.summarize(verbose=False).failed == 0, "".join(out)


@pytest.fixture(scope="session")
def run_docstring_examples():
    """The examples of public objects whose compilation a test module already paid for
    (``tests/test_docs.py`` leaves them to that module: ``RUN_ELSEWHERE``)."""
    return _run_docstring_examples


@pytest.fixture(scope="module", autouse=True)
def _free_compilations_after_each_module():
    """Drop JAX's compiled executables when a test module ends.

    Each module compiles its own solves once and shares them between its tests; no module uses
    another's. Without this a pytest-xdist worker keeps every module's executables (the
    forward-mode flights of aim, design and the fits are large) for the whole run.
    """
    yield
    import gc

    jax.clear_caches()
    gc.collect()


def pytest_collection_modifyitems(config, items):
    if _LEGACY in os.environ.get("XLA_FLAGS", "").split():
        skip = pytest.mark.skip(reason="needs XLA's default CPU emitters: JAXBOOM_TEST_XLA_DEFAULTS=1 (make test-slow)")
        for item in items:
            if "xla_defaults" in item.keywords:
                item.add_marker(skip)
