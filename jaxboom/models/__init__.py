"""Aerodynamic models. Each provides a pure right-hand side ``rhs(t, state, params) -> State``.

- ``averaged``: the corrected closed form (derived in ``tools/derive_averaged.py``); also
  exposes ``loads(params, u, phi, omega1, omega2, Omega3)``.
- ``printed``: the paper's final equations as printed (for reproduction and comparison).
"""

from __future__ import annotations

from collections.abc import Callable

from . import averaged, printed

__all__ = ["averaged", "printed", "MODELS", "get_rhs"]

MODELS: dict[str, Callable] = {"averaged": averaged.rhs, "printed": printed.rhs}


def get_rhs(model: str | Callable) -> Callable:
    """The right-hand side for a model name (or a user-supplied ``rhs(t, state, params)``)."""
    if callable(model):
        return model
    try:
        return MODELS[model]
    except KeyError:
        raise ValueError(f"unknown model {model!r}; choose one of {sorted(MODELS)} or pass a callable rhs") from None
