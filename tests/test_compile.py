"""jaxboom._compile.compile_together: programs compiled side by side, reused by their calls."""

import logging

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxboom._compile import compile_together


def _pair():
    traces = []

    @jax.jit
    def f(x):
        traces.append("f")
        return jnp.sin(x) * 2.0

    @jax.jit
    def g(x):
        traces.append("g")
        return jnp.cos(x) + x

    return f, g, traces


def test_the_calls_after_compile_together_neither_trace_nor_compile(caplog):
    f, g, traces = _pair()
    x = jnp.arange(3.0)
    compile_together((f, (x,)), (g, (x,)))
    assert traces == ["f", "g"]  # traced once each, in the calling thread, in order
    with jax.log_compiles(True), caplog.at_level(logging.DEBUG):
        np.testing.assert_allclose(f(x), 2.0 * np.sin(np.arange(3.0)), rtol=1e-6)
        np.testing.assert_allclose(g(x), np.cos(np.arange(3.0)) + np.arange(3.0), rtol=1e-6)
        compile_together((f, (x,)), (g, (x,)))  # warm: cache hits
    assert traces == ["f", "g"]
    assert not [r.getMessage() for r in caplog.records if "ompil" in r.getMessage()]
    # a new shape is a new program: compiled, and then reused
    with jax.log_compiles(True), caplog.at_level(logging.DEBUG):
        compile_together((f, (jnp.arange(4.0),)))
    assert any("ompil" in r.getMessage() for r in caplog.records)
    assert traces == ["f", "g", "f"]


def test_compile_together_raises_in_the_caller():
    f, g, _ = _pair()
    with pytest.raises(TypeError):
        compile_together((f, (jnp.arange(3.0),)), (g, ("not an array",)))


class _Program:
    """A stand-in for a jitted function: ``lower(...).compile()`` sleeps ``delay`` s and returns
    a callable that gives ``value`` (``compile_together`` uses nothing else)."""

    def __init__(self, delay, value):
        self.delay, self.value, self.lowered = delay, value, []

    def lower(self, *args):
        self.lowered.append(args)
        return self

    def compile(self):
        import time

        time.sleep(self.delay)
        return lambda *a: (self.value, a)


def test_meanwhile_runs_the_task_while_another_program_compiles():
    """A cold start: program 0 compiled (it took over ``min_compile_s``) while program 1 still
    compiles: the task flies program 0 and its result comes back. Warm (every program in the
    caches at once), or program 0 found in a cache (a persistent cache on disk: quick) while
    program 1 still loads: the task is not run."""
    fast, slow = _Program(0.3, "scan"), _Program(1.5, "flight")
    got = compile_together((fast, (1,)), (slow, (2,)), meanwhile=(0, lambda c: c("X")), min_compile_s=0.1)
    assert got == ("scan", ("X",))
    assert fast.lowered == [(1,)] and slow.lowered == [(2,)]
    ran = []
    warm = compile_together((_Program(0.0, "a"), ()), (_Program(0.0, "b"), ()), meanwhile=(0, ran.append))
    assert warm is None and ran == []
    cached = compile_together((_Program(0.0, "a"), ()), (_Program(0.5, "b"), ()), meanwhile=(0, ran.append))
    assert cached is None and ran == []
    done = compile_together(
        (_Program(0.3, "a"), ()), (_Program(0.0, "b"), ()), meanwhile=(0, ran.append), min_compile_s=0.1
    )
    assert done is None and ran == []  # compiled, but nothing left to wait for
    # the task's own errors reach the caller
    with pytest.raises(ZeroDivisionError):
        compile_together((fast, (1,)), (slow, (2,)), meanwhile=(0, lambda c: 1 / 0), min_compile_s=0.1)
