"""Compatibility across the supported JAX range (``pyproject.toml``: jax >= 0.8.1).

Only what differs between the lowest and the newest tested JAX lives here.
"""

from __future__ import annotations

import jax

__all__ = ["enable_x64"]


def enable_x64(flag: bool = True):
    """Context manager that sets float64 on or off inside a ``with`` block only.

    ``jax.enable_x64`` on newer JAX, ``jax.experimental.enable_x64`` before it existed. The
    caller's global JAX configuration is restored on exit, so no jaxboom function changes it.
    """
    fn = getattr(jax, "enable_x64", None)
    if fn is None:  # jax < 0.8
        from jax.experimental import enable_x64 as fn
    return fn(bool(flag))
