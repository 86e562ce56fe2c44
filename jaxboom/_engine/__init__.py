"""The fused integration engine: tableaus (data), one loop, saves, events, on-the-fly metrics.

Layout of the package:

- :mod:`._tableaus`: the Runge-Kutta coefficients, read from diffrax (``Dopri5``, ``KenCarp4``);
- :mod:`._layout`: the structure-of-arrays rows and a model's derivative on them, through the
  one rigid-body core :func:`jaxboom.rigid_body_rates`;
- :mod:`._loop`: the lane-refill while loop (steps, controller, saves, events, metrics).

:func:`solve` is the compiled entry point used by :func:`jaxboom.simulate_fast`, and through
it by ``simulate_batch``, ``sweep``, ``fit``, ``fit_batch`` and the CLI. It is an
``equinox.filter_jit`` function of (model, params, state0, numbers) with the settings in a
static :class:`Config`, so an eager call with the same shapes and settings reuses its
compilation.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from ._layout import PARAM_FIELDS, derivative, param_rows, state_rows
from ._loop import Config, initial_step, solve_block
from ._tableaus import TABLEAUS

__all__ = ["Config", "solve", "solve_body", "METHODS"]

METHODS = tuple(TABLEAUS)
_J = PARAM_FIELDS.index("J")


def _batch(a, n):
    return jnp.broadcast_to(a[:, None] if a.ndim == 1 else a, (a.shape[0], n))


@eqx.filter_jit
def solve(model, params, state0, t0, t1, ts, wind, dt0, n: int, cfg: Config) -> dict:
    """Fly ``n`` flights (fields of params/state0 scalar or with a leading axis n).

    ``ts``: None, (n_save,) shared or (n, n_save) per flight. ``wind``: (3,) or (n, 3).
    ``dt0``: None (Hairer's estimate per flight) or a scalar. Returns the dict of
    :func:`._loop.solve_block` with the flight axis of length n.
    """
    dtype = jnp.result_type(jnp.asarray(state0.u).dtype, float)
    P = _batch(param_rows(params, wind, dtype), n)
    Y0 = _batch(state_rows(state0, cfg.has_gamma, dtype), n)
    t0 = jnp.asarray(t0, dtype)
    t1 = jnp.asarray(t1, dtype)
    f = derivative(model, cfg.has_gamma)
    if dt0 is None:
        dt0s = jax.lax.stop_gradient(initial_step(f, P, Y0, t0, t1 - t0, cfg))
    else:
        dt0s = jnp.full(n, dt0, dtype)
    if cfg.n_save:
        tsa = jnp.asarray(ts, dtype)
        tsa = jnp.broadcast_to(tsa, (n, cfg.n_save))
    else:
        tsa = jnp.zeros((n, 1), dtype)
    J_of = lambda Pr: Pr[_J]

    def block(P_, Y_, d_, ts_):
        return solve_block(f, J_of, P_, Y_, d_, ts_, t0, t1, cfg)

    if cfg.devices <= 1:
        return block(P, Y0, dt0s, tsa)
    return _sharded(block, P, Y0, dt0s, tsa, cfg)


@eqx.filter_jit
def solve_body(model, state0, t0, t1, ts, wind, dt0, n: int, cfg: Config) -> dict:
    """Fly ``n`` flights of a full-rigid-body model (:mod:`._body_layout`); as :func:`solve`.

    ``state0``: a :class:`jaxboom._body.BodyState` (leaves (3,)/(4,) or (n, 3)/(n, 4)); ``wind``
    (3,) or (n, 3) in m/s.
    """
    from . import _body_layout as BL

    dtype = jnp.result_type(jnp.asarray(state0.velocity).dtype, float)
    Y0 = _batch(BL.state_rows(state0, dtype), n)
    P = _batch(jnp.moveaxis(jnp.asarray(wind, dtype), -1, 0), n)
    t0 = jnp.asarray(t0, dtype)
    t1 = jnp.asarray(t1, dtype)
    f = BL.derivative(model)
    if dt0 is None:
        dt0s = jax.lax.stop_gradient(initial_step(f, P, Y0, t0, t1 - t0, cfg))
    else:
        dt0s = jnp.full(n, dt0, dtype)
    if cfg.n_save:
        tsa = jnp.broadcast_to(jnp.asarray(ts, dtype), (n, cfg.n_save))
    else:
        tsa = jnp.zeros((n, 1), dtype)

    def block(P_, Y_, d_, ts_):
        return solve_block(f, None, P_, Y_, d_, ts_, t0, t1, cfg)

    if cfg.devices <= 1:
        return block(P, Y0, dt0s, tsa)
    return _sharded(block, P, Y0, dt0s, tsa, cfg)


def _sharded(block, P, Y0, dt0s, tsa, cfg: Config):
    """Each of ``cfg.devices`` local devices runs its own refill loop over a contiguous block."""
    devices = cfg.devices
    n = Y0.shape[1]
    per = int(math.ceil(n / devices))
    pad = per * devices - n
    if pad:
        P = jnp.concatenate([P, jnp.repeat(P[:, -1:], pad, axis=1)], axis=1)
        Y0 = jnp.concatenate([Y0, jnp.repeat(Y0[:, -1:], pad, axis=1)], axis=1)
        dt0s = jnp.concatenate([dt0s, jnp.repeat(dt0s[-1:], pad)])
        tsa = jnp.concatenate([tsa, jnp.repeat(tsa[-1:], pad, axis=0)], axis=0)
    mesh = Mesh(np.asarray(jax.devices()[:devices]), ("d",))
    col, vec = PartitionSpec(None, "d"), PartitionSpec("d")
    out_specs = dict(Y=col, t=vec, status=vec, steps=vec)
    if cfg.n_save:
        out_specs["save"] = col
    if cfg.metrics:
        from ._loop import _Metrics

        out_specs["metrics"] = _Metrics(*([vec] * len(_Metrics._fields)))
    fn = jax.shard_map(block, mesh=mesh, in_specs=(col, col, vec, vec), out_specs=out_specs, check_vma=False)
    res = fn(P, Y0, dt0s, tsa)
    return _trim(res, n)


def _trim(res, n):
    out = {}
    for k, v in res.items():
        if k in ("Y", "save"):
            out[k] = v[:, :n]
        elif k == "metrics":
            out[k] = type(v)(*(a[:n] for a in v))
        else:
            out[k] = v[:n]
    return out
