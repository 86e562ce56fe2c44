"""Shared test configuration: float64 everywhere, shared reference flights, docstring examples."""

import jax
import pytest

jax.config.update("jax_enable_x64", True)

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
