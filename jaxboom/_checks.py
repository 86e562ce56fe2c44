"""Validation of concrete (non-traced) inputs with messages that name the field and the range."""

from __future__ import annotations

import jax
import numpy as np

__all__ = [
    "is_concrete",
    "check_field",
    "format_range",
    "check_scalar",
    "check_count",
    "check_path",
    "real_array",
]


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
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError):  # ragged nested sequences
        raise ValueError(f"{owner}.{name} must be a real number or an array of them, got {value!r}") from None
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


def check_scalar(owner: str, name: str, value, **bounds):
    """:func:`check_field` for an argument that must be one number (not an array)."""
    if not is_concrete(value):
        return
    check_field(owner, name, value, **bounds)
    if np.ndim(value) != 0:
        raise ValueError(f"{owner}.{name} must be a single number, got shape {np.shape(value)}")


def check_count(owner: str, name: str, value, lo: int = 1, hi: int | None = None) -> int:
    """``value`` as an ``int`` in [lo, hi] (``None``: no upper bound); bools and floats are refused."""
    ok = not isinstance(value, bool) and isinstance(value, (int, np.integer))
    if not ok or value < lo or (hi is not None and value > hi):
        rng = f"[{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise ValueError(f"{owner}: {name} must be an integer {rng}, got {value!r}")
    return int(value)


def check_path(owner: str, name: str, value):
    """A ``TypeError`` naming ``name`` unless ``value`` is a str or os.PathLike."""
    import os

    if not isinstance(value, (str, os.PathLike)):
        raise TypeError(f"{owner}: {name} must be a path (str or os.PathLike), got {type(value).__name__}")


def real_array(owner: str, name: str, value) -> np.ndarray:
    """``value`` as a numpy array of real numbers, or a ``TypeError``/``ValueError`` naming ``name``.

    Strings, objects, booleans and complex numbers are refused (``TypeError``), ragged nested
    sequences too (``ValueError``).
    """
    try:
        a = np.asarray(value)
    except (ValueError, TypeError):
        raise ValueError(f"{owner}: {name} must be an array of real numbers, got a ragged sequence") from None
    if not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
        raise TypeError(f"{owner}: {name} must be an array of real numbers, got dtype {a.dtype}")
    return a
