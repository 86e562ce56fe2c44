"""Compile several jitted calls side by side, before they are first called.

A job that needs two distinct programs (``aim``: the flight with its tangents, and the batched
scan) compiles them one after the other when it calls them in turn: on the 2-core development
machine that is 20-30 s of a first call, on one core. XLA's compiler releases Python's GIL, so
:func:`compile_together` traces and lowers each call here, in the calling thread (where the
caller's JAX configuration applies), and hands each lowered program to its own thread to
compile while the next is traced. The compiled executables land in JAX's own caches: the
ordinary calls that follow reuse them (a later ``lower`` and ``compile`` of the same shapes is
a cache hit too, so a warm job pays almost nothing here).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

__all__ = ["compile_together"]


def compile_together(*calls) -> None:
    """Compile ``(jitted_fn, args)`` pairs in parallel threads; returns when all are compiled.

    Args:
        *calls: pairs of a ``jax.jit`` / ``equinox.filter_jit`` function and the tuple of
            arguments it will be called with (only their shapes, dtypes and static parts matter).

    Raises:
        Whatever tracing or compiling raises, in the calling thread.
    """
    if len(calls) < 2:
        for fn, args in calls:
            fn.lower(*args).compile()
        return
    with ThreadPoolExecutor(max_workers=len(calls), thread_name_prefix="jaxboom-compile") as pool:
        jobs = [pool.submit(fn.lower(*args).compile) for fn, args in calls]
        for job in jobs:
            job.result()
