"""Structure-of-arrays layout of the fused engine, and a model's derivative on it.

A batch of flights is a (NS, n) state array and a (NP, n) parameter array: one row per state
component or parameter, one column per flight. The rows are

    u, phi, cos phi, sin phi, omega1, omega2, Omega3, X1, Y1, Z1, qw, qx, qy, qz [, gamma]

and the parameters are the ten :class:`~jaxboom.Params` fields followed by the wind
(W_X, W_Y, W_Z) in units of V0. cos phi and sin phi are carried as rows,

    d cos(phi)/dtau = -sin(phi) dphi/dtau,   d sin(phi)/dtau = cos(phi) dphi/dtau,

so that the rigid-body core (:func:`jaxboom.rigid_body_rates`) needs no trigonometric function;
they are integrated to the same tolerance and left out of the error norm, which is the RMS over
the model components, as in :func:`jaxboom.simulate`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._params import Params
from .._rigid_body import rigid_body_rates
from .._state import State
from ..models import LoadsModel

__all__ = ["U", "PHI", "COS", "SIN", "W1", "W2", "W3", "X", "Y", "Z", "QW", "QX", "QY", "QZ", "G"]

U, PHI, COS, SIN, W1, W2, W3, X, Y, Z, QW, QX, QY, QZ, G = range(15)
PARAM_FIELDS = Params.fields()
NP = len(PARAM_FIELDS) + 3


def n_rows(has_gamma: bool) -> int:
    return 15 if has_gamma else 14


def norm_rows(has_gamma: bool) -> np.ndarray:
    rows = [U, PHI, W1, W2, W3, X, Y, Z, QW, QX, QY, QZ] + ([G] if has_gamma else [])
    return np.asarray(rows)


class Layout(NamedTuple):
    """What the loop needs to know about a row layout (static)."""

    n_rows: int
    norm: tuple  # rows in the error norm
    pos: tuple  # (height, horizontal 1, horizontal 2) rows
    speed: object  # Y -> (lanes,) speed, for the stall test
    imex: bool  # whether the gyroscopic IMEX split (rows W1, W2, W3) applies


def layout(name: str, has_gamma: bool = False) -> Layout:
    """The semi-body layout (``"semi"``, above) or the full body's (``"body"``, :mod:`._body_layout`)."""
    if name == "semi":
        return Layout(n_rows(has_gamma), tuple(norm_rows(has_gamma).tolist()), (X, Y, Z), lambda Y_: Y_[U], True)
    if name == "body":
        from ._body_layout import LAYOUT

        return LAYOUT
    raise ValueError(f"unknown layout {name!r}")


def params_of(P) -> tuple[Params, tuple]:
    """(Params, wind) of a (NP, ...) parameter array."""
    n = len(PARAM_FIELDS)
    return Params(**{f: P[i] for i, f in enumerate(PARAM_FIELDS)}), (P[n], P[n + 1], P[n + 2])


def param_rows(params: Params, wind, dtype) -> jax.Array:
    """(NP,) or (NP, B): the parameter rows, broadcast over the batch."""
    vals = [jnp.asarray(getattr(params, f), dtype) for f in PARAM_FIELDS]
    w = jnp.asarray(wind, dtype)
    vals += [w[..., i] for i in range(3)]
    return jnp.stack(jnp.broadcast_arrays(*vals))


def state_rows(S: State, has_gamma: bool, dtype) -> jax.Array:
    """(NS,) or (NS, B) state rows (q normalised; gamma 0 when the model needs it and S has none)."""
    q = jnp.asarray(S.q, dtype)
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    phi = jnp.asarray(S.phi, dtype)
    rows = [S.u, phi, jnp.cos(phi), jnp.sin(phi), S.omega1, S.omega2, S.Omega3, S.X1, S.Y1, S.Z1]
    rows += [q[..., i] for i in range(4)]
    if has_gamma:
        rows.append(0.0 if S.gamma is None else S.gamma)
    return jnp.stack(jnp.broadcast_arrays(*[jnp.asarray(r, dtype) for r in rows]))


def state_of(R, has_gamma: bool) -> State:
    """A :class:`State` (leaves shaped like a row) of state rows, axis 0."""
    return State(
        u=R[U],
        phi=R[PHI],
        omega1=R[W1],
        omega2=R[W2],
        Omega3=R[W3],
        X1=R[X],
        Y1=R[Y],
        Z1=R[Z],
        q=jnp.stack([R[QW], R[QX], R[QY], R[QZ]], axis=-1),
        gamma=R[G] if has_gamma else None,
    )


def derivative(model, has_gamma: bool):
    """``f(P, Y, t) -> dY``: the model's right-hand side on rows ((NP, L), (NS, L), (L,) -> (NS, L)).

    A :class:`~jaxboom.models.LoadsModel` is its loads plus :func:`jaxboom.rigid_body_rates`,
    the one rigid-body core, evaluated trig-free on the rows. Any other callable
    ``rhs(t, state, params)`` (``models.Printed``, a user's model) is mapped over the lanes
    with ``jax.vmap``, and the wind is added to its position rates.
    """
    if isinstance(model, LoadsModel):

        def f(P, R, t):
            params, wind = params_of(P)
            extra = (R[G],) if has_gamma else ()
            L = model.loads(params, R[U], R[PHI], R[W1], R[W2], R[W3], *extra)
            r = rigid_body_rates(params, R[U], R[COS], R[SIN], R[W1], R[W2], R[W3], R[QW], R[QX], R[QY], R[QZ], L, wind)
            rows = [r.du, r.dphi, -R[SIN] * r.dphi, R[COS] * r.dphi, r.domega1, r.domega2, r.dOmega3]
            rows += [r.dX1, r.dY1, r.dZ1, r.dqw, r.dqx, r.dqy, r.dqz]
            if has_gamma:
                rows.append(R[W3] - r.w3)
            return jnp.stack(rows)

        return f

    def f(P, R, t):
        params, wind = params_of(P)
        st = state_of(R, has_gamma)
        t = jnp.broadcast_to(t, R[U].shape)
        d = jax.vmap(model)(t, st, params)
        rows = [d.u, d.phi, -R[SIN] * d.phi, R[COS] * d.phi, d.omega1, d.omega2, d.Omega3]
        rows += [d.X1 + wind[0], d.Y1 + wind[1], d.Z1 + wind[2]] + [d.q[..., i] for i in range(4)]
        if has_gamma:
            rows.append(d.gamma)
        return jnp.stack(rows)

    return f
