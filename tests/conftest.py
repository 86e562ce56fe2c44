"""Shared test configuration: float64 everywhere, JAX's persistent compilation cache, shared
reference flights, docstring examples."""

import os
from pathlib import Path

import jax
import pytest

jax.config.update("jax_enable_x64", True)

# JAX's persistent compilation cache, shared by the xdist workers and by later runs (``make
# test`` then ``make test-slow``, as CI runs them): a rerun loads the programs from disk
# instead of compiling them again (measured: ``make test`` 19:19 from an empty cache, 10:34
# with it filled; within one run from empty the gain is small, few programs repeat across
# modules). A cached executable is the one XLA would compile, so no result changes;
# ``jax.log_compiles`` still reports every jit cache miss, which the no-recompilation tests
# watch. A run from empty fills about 40 MB (``make clean`` removes it).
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
