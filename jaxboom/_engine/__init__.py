"""The fused integration engine: tableaus (data), one loop, saves, events, on-the-fly metrics.

Layout of the package:

- :mod:`._tableaus`: the Runge-Kutta coefficients, read from diffrax (``Dopri5``, ``KenCarp4``);
- :mod:`._layout`: the structure-of-arrays rows and a model's derivative on them, through the
  one rigid-body core :func:`jaxboom.rigid_body_rates`;
- :mod:`._loop`: the lane-refill while loop (steps, controller, saves, events, metrics);
- :mod:`._flight`: the flights on rows (one device or sharded) and their forward-mode
  derivative by internal numerical differentiation (perturbed lanes sharing the steps).

:func:`solve` is the compiled entry point used by :func:`jaxboom.simulate_fast`, and through
it by ``simulate_batch``, ``sweep``, ``fit``, ``fit_batch`` and the CLI. It is an
``equinox.filter_jit`` function of (model, params, state0, numbers) with the settings in a
static :class:`Config`, so an eager call with the same shapes and settings reuses its
compilation; inside an outer trace it is inlined (:func:`_jit_when_eager`).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp

from ._flight import DERIVATIVES, fly_rows
from ._layout import PARAM_FIELDS, derivative, param_rows, state_rows
from ._loop import Config, initial_step
from ._tableaus import TABLEAUS

__all__ = ["Config", "solve", "solve_body", "METHODS", "DERIVATIVES"]

METHODS = tuple(TABLEAUS)
_J = PARAM_FIELDS.index("J")


def _batch(a, n):
    return jnp.broadcast_to(a[:, None] if a.ndim == 1 else a, (a.shape[0], n))


def _no_grad(tree):
    """``tree`` with every array leaf behind ``jax.lax.stop_gradient``."""
    arrs, static = eqx.partition(tree, eqx.is_array)
    return eqx.combine(jax.lax.stop_gradient(arrs), static)


def _settings(make_f, model, P, Y0, t0, t1, dt0, tol_factor, n, dtype, cfg):
    """(2, n): each flight's first step (Hairer's estimate, or ``dt0``) and tolerance factor.

    Neither is differentiated, so the estimate's two evaluations of the derivative
    (``make_f(model)``) see no tangents: under ``jax.jvp``/``jax.jacfwd`` they trace as plain
    evaluations, not as their JVPs."""
    k = jnp.broadcast_to(jnp.asarray(1.0 if tol_factor is None else tol_factor, dtype), (n,))
    k = jax.lax.stop_gradient(k)
    if dt0 is None:
        P, Y0, t0, t1 = _no_grad((P, Y0, t0, t1))
        h0 = initial_step(make_f(_no_grad(model)), P, Y0, t0, t1 - t0, cfg, k)
    else:
        h0 = jnp.full(n, dt0, dtype)
    return jax.lax.stop_gradient(jnp.stack([h0, k]))


def _traced(*trees) -> bool:
    """Whether any leaf of ``trees`` is a tracer (the call is inside ``jit``, ``jvp``, ``vmap``...)."""
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(trees))


def _jit_when_eager(fn):
    """``fn`` behind ``equinox.filter_jit`` for an eager call (which then reuses its compilation),
    and ``fn`` itself inside an outer trace. Under ``jax.jvp``/``jax.jacfwd`` a jit boundary costs
    a whole extra trace: JAX first traces the inner function plainly, then differentiates that
    jaxpr, which traces the flight's ``custom_jvp`` rule again (measured on the ``quad``'s aim:
    three traces of the loop instead of two). Inlined, the rule is traced once."""

    @functools.wraps(fn)
    def call(*args, **kwargs):
        return (fn if _traced(args, kwargs) else call.jitted)(*args, **kwargs)

    call.jitted = eqx.filter_jit(fn)
    return call


@_jit_when_eager
def solve(model, params, state0, t0, t1, ts, wind, dt0, n: int, cfg: Config, tol_factor=None) -> dict:
    """Fly ``n`` flights (fields of params/state0 scalar or with a leading axis n).

    ``ts``: None, (n_save,) shared or (n, n_save) per flight. ``wind``: (3,) or (n, 3).
    ``dt0``: None (Hairer's estimate per flight) or a scalar. ``tol_factor``: None (1), a
    scalar or (n,): multiplies ``cfg.rtol`` and ``cfg.atol`` (traced: no recompilation).
    Returns the dict of :func:`._loop.solve_block` with the flight axis of length n.
    """
    dtype = jnp.result_type(jnp.asarray(state0.u).dtype, float)
    P = _batch(param_rows(params, wind, dtype), n)
    Y0 = _batch(state_rows(state0, cfg.has_gamma, dtype), n)
    t0 = jnp.asarray(t0, dtype)
    t1 = jnp.asarray(t1, dtype)
    settings = _settings(lambda m: derivative(m, cfg.has_gamma), model, P, Y0, t0, t1, dt0, tol_factor, n, dtype, cfg)
    if cfg.n_save:
        tsa = jnp.asarray(ts, dtype)
        tsa = jnp.broadcast_to(tsa, (n, cfg.n_save))
    else:
        tsa = jnp.zeros((n, 1), dtype)
    return fly_rows(model, cfg, P, Y0, settings, tsa, t0, t1)


@_jit_when_eager
def solve_body(model, state0, t0, t1, ts, wind, dt0, n: int, cfg: Config, tol_factor=None) -> dict:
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
    settings = _settings(BL.derivative, model, P, Y0, t0, t1, dt0, tol_factor, n, dtype, cfg)
    if cfg.n_save:
        tsa = jnp.broadcast_to(jnp.asarray(ts, dtype), (n, cfg.n_save))
    else:
        tsa = jnp.zeros((n, 1), dtype)
    return fly_rows(model, cfg, P, Y0, settings, tsa, t0, t1)
