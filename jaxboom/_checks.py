"""Validation of concrete (non-traced) inputs with messages that name the field and the range."""

from __future__ import annotations

import jax
import numpy as np

__all__ = ["is_concrete", "check_field", "format_range"]


def is_concrete(x) -> bool:
    """True when ``x`` holds values we can inspect (not a tracer under jit/vmap/grad)."""
    return not isinstance(x, jax.core.Tracer)


def format_range(lo=None, hi=None, lo_open=True, hi_open=False) -> str:
    """Interval notation, e.g. ``(0, 1]`` or ``[0, inf)``; ``None`` ends are infinite (open)."""
    left = ("(" if lo_open or lo is None else "[") + ("-inf" if lo is None else f"{lo:g}")
    right = ("inf" if hi is None else f"{hi:g}") + (")" if hi_open or hi is None else "]")
    return f"{left}, {right}"


def check_field(owner: str, name: str, value, *, lo=None, hi=None, lo_open=True, hi_open=False):
    """Raise ``ValueError`` when a concrete ``value`` is non-finite or outside (lo, hi].

    ``lo_open``/``hi_open`` select open or closed ends; ``None`` means unbounded. Tracers pass
    unchecked (they have no values at trace time).
    """
    if not is_concrete(value):
        return
    arr = np.asarray(value)
    if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{owner}.{name} must be a real number, got {value!r}")
    rng = format_range(lo, hi, lo_open, hi_open)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}.{name} must be finite (allowed range {rng}), got {value!r}")
    bad = np.zeros(arr.shape, bool)
    if lo is not None:
        bad |= (arr <= lo) if lo_open else (arr < lo)
    if hi is not None:
        bad |= (arr >= hi) if hi_open else (arr > hi)
    if np.any(bad):
        first = (arr[bad].flat[0] if arr.ndim else arr).item()
        raise ValueError(
            f"{owner}.{name} must lie in {rng}, got {first!r}"
            + (f" ({int(bad.sum())} of {arr.size} entries out of range)" if arr.ndim else "")
        )
