"""Compile several jitted calls side by side, before they are first called.

A job that needs two distinct programs (``aim``: the flight with its tangents, and the batched
scan) compiles them one after the other when it calls them in turn: on the 2-core development
machine that is 20-30 s of a first call, on one core. XLA's compiler releases Python's GIL, so
:func:`compile_together` traces and lowers each call here, in the calling thread (where the
caller's JAX configuration applies), and hands each lowered program to its own thread to
compile while the next is traced. The compiled executables land in JAX's own caches: the
ordinary calls that follow reuse them (a later ``lower`` and ``compile`` of the same shapes is
a cache hit too, so a warm job pays almost nothing here). On a first call the calling thread
can also run the first-compiled program while the others compile (``meanwhile``).
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

__all__ = ["compile_together"]


def _timed(compile_fn):
    t0 = time.perf_counter()
    out = compile_fn()
    return out, time.perf_counter() - t0


def compile_together(*calls, meanwhile=None, min_compile_s: float = 1.0):
    """Compile ``(jitted_fn, args)`` pairs in parallel threads; returns when all are compiled.

    Args:
        *calls: pairs of a ``jax.jit`` / ``equinox.filter_jit`` function and the tuple of
            arguments it will be called with (only their shapes, dtypes and static parts matter).
            They are traced in this order: put first the one whose compilation should start
            first.
        meanwhile: ``None``, or ``(i, task)``: when call ``i`` has been compiled (not found in
            a cache: its compilation took over ``min_compile_s``) and another is still
            compiling, run ``task(compiled_i)`` in the calling thread while they finish, and
            return its result. The calling thread would only wait there: a job that may need
            program ``i``'s result (``aim``'s scan: needed when the first guess misses)
            computes it in the time the others take, on a core they leave idle. A warm call
            does not run it: in memory a cached program is ready at once, and one loaded from
            JAX's persistent cache on disk loads faster than ``min_compile_s`` (measured for
            ``aim``'s programs, ``docs/aim_and_design.md``).
        min_compile_s: s, how long call ``i``'s compilation must take to count as a first one.

    Returns:
        ``task``'s result, or None (no ``meanwhile``, or the programs were ready).

    Raises:
        Whatever tracing, compiling or ``task`` raises, in the calling thread.
    """
    if len(calls) < 2 and meanwhile is None:
        for fn, args in calls:
            fn.lower(*args).compile()
        return None
    with ThreadPoolExecutor(max_workers=len(calls), thread_name_prefix="jaxboom-compile") as pool:
        jobs = [pool.submit(_timed, fn.lower(*args).compile) for fn, args in calls]
        result = None
        if meanwhile is not None:
            i, task = meanwhile
            compiled, seconds = jobs[i].result()
            if seconds > min_compile_s and not all(job.done() for k, job in enumerate(jobs) if k != i):
                result = task(compiled)
        for job in jobs:
            job.result()
    return result
