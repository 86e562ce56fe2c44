"""Runge-Kutta tableaus as data, read from diffrax (the reference integrator) at import.

The fused loop (:mod:`jaxboom._engine._loop`) runs any of these; nothing is retyped here, so
the fused solvers and diffrax's ``Dopri5`` and ``KenCarp4`` share their coefficients exactly.

- :data:`DOPRI5`: Dormand-Prince 5(4), explicit, first-same-as-last (diffrax's error weights).
- :data:`KENCARP4`: Kennedy & Carpenter's ARK4(3)6L[2]SA, an additive (IMEX) pair: an explicit
  tableau ``ae`` and an L-stable ESDIRK tableau ``ai`` with diagonal ``gamma``, sharing ``b``.
"""

from __future__ import annotations

from typing import NamedTuple

import diffrax
import numpy as np

__all__ = ["Explicit", "Additive", "DOPRI5", "KENCARP4", "TABLEAUS"]


def _rows(a_lower) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(x) for x in np.asarray(r)) for r in a_lower)


def _vec(v) -> tuple[float, ...]:
    return tuple(float(x) for x in np.asarray(v))


class Explicit(NamedTuple):
    """An explicit RK pair: stage rows ``a`` (lower triangle), solution ``b``, error weights ``e``,
    nodes ``c`` (of stages 2..s), ``order`` of the step-size exponent 1/order. ``fsal``: the
    last row of ``a`` is ``b``, so the last stage is f(y1)."""

    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    e: tuple[float, ...]
    c: tuple[float, ...]
    order: int
    fsal: bool


class Additive(NamedTuple):
    """An additive IMEX pair: explicit rows ``ae``, implicit rows ``ai`` (ESDIRK, diagonal ``gamma``),
    shared ``b``, error weights ``e``, nodes ``c`` (stages 2..s), exponent ``order``."""

    ae: tuple[tuple[float, ...], ...]
    ai: tuple[tuple[float, ...], ...]
    gamma: float
    b: tuple[float, ...]
    e: tuple[float, ...]
    c: tuple[float, ...]
    order: int


def _dopri5() -> Explicit:
    t = diffrax.Dopri5.tableau
    b = _vec(t.b_sol)  # 7 entries, the last 0: stage 7 is f(y1)
    assert np.allclose(_rows(t.a_lower)[-1], b[:-1], rtol=0, atol=1e-16), "Dopri5's last row is b (FSAL)"
    return Explicit(a=_rows(t.a_lower), b=b[:-1], e=_vec(t.b_error), c=_vec(t.c), order=5, fsal=True)


def _kencarp4() -> Additive:
    te, ti = diffrax.KenCarp4.tableau.tableaus
    diag = np.asarray(ti.a_diagonal)
    assert diag[0] == 0 and np.all(diag[1:] == diag[1]), "KenCarp4 is ESDIRK with a constant diagonal"
    return Additive(
        ae=_rows(te.a_lower),
        ai=_rows(ti.a_lower),
        gamma=float(diag[1]),
        b=_vec(te.b_sol),
        e=_vec(te.b_error),
        c=_vec(te.c),
        order=4,
    )


DOPRI5 = _dopri5()
KENCARP4 = _kencarp4()
TABLEAUS = {"dopri5": DOPRI5, "kencarp4": KENCARP4}
