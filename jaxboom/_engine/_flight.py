"""A batch of flights on rows, and its forward-mode derivative by internal numerical differentiation.

:func:`fly_rows` flies the columns of (P (NP, n), Y0 (NS, n)) through the loop of :mod:`._loop`
(one device or sharded). It carries a ``custom_jvp``: ``jax.jvp``/``jax.jacfwd`` through any
flight of the engine get the derivative of the numerical flight with its steps held fixed,

    ``"ind"``:          dY/dx . v  ~=  (Y(x + delta v) - Y(x)) / delta,
    ``"ind-central"``:  dY/dx . v  ~=  (Y(x + delta v) - Y(x - delta v)) / (2 delta),

where the flight and its perturbed copies (one or two per tangent direction v_i) fly as one
**group** of adjacent lanes that takes the lead's step sequence: its step sizes, its accepted
and rejected steps, its secant steps onto the ground (``Config.group``). With the steps shared
the numerical flight is a smooth function of x, so the difference quotient is its derivative
to O(delta) (O(delta^2) central) plus rounding, O(eps / delta): *internal numerical
differentiation* (Bock 1981; Albersmeyer & Bock 2008). delta moves every input row by at most
10 sqrt(eps) (forward; 1.5e-7 in float64) or 3 eps^(1/3) (central; 1.8e-5) of its magnitude
(of 0.1 for a smaller row). Against ``jax.jvp`` through the loop (``"ad"``, the same derivative
computed exactly) on the paper's flight, tau 3000, 200 saves, d/d(cx0, cx1, cy1): at most 1.2e-6
(forward) and 1.5e-8 (central) of each column's largest entry.

Why: a tangent carried by ``jax.jvp`` through the loop costs about 3 flights (the JVP of every
product and stage combination), and its graph compiles in about 3x the time of the flight's.
A perturbed lane costs one flight in a large batch, and next to nothing in a one-flight fit,
where the extra lanes fill vector registers that one lane leaves empty. ``BENCHMARKS.md`` has
the measurements.

How the tangents travel:

- tangents of P (parameters, wind) and Y0 (the initial state): the perturbed lanes;
- tangents of the save times ``ts``: dY(ts)/dts = f(Y(ts)), added analytically;
- under ``jax.vmap`` of the tangents (``jax.jacfwd``, ``vmap`` of ``jvp``) a
  ``custom_vmap`` rule puts all k directions into one group, so the primal flies once;
- anything else carrying a tangent (the model's own arrays, e.g. a design's geometry, or the
  times t0 and t1), and ``Config.derivatives == "ad"``: ``jax.jvp`` through the loop itself.

Outputs without a derivative (status, step counts, the ``turned`` flag) get zero tangents;
non-finite outputs (saves after the end of a flight, ``inf``) get zero tangents, not NaN.

Limitation: the primal is the group's lead, so it is computed together with the tangents.
``jax.jvp`` and ``jax.jacfwd`` are fine; ``jax.linearize`` (which must evaluate the primal
without the tangents; optimistix's solvers use it) fails with "Linearization failed to produce
known values for all output primals". Use ``derivatives="ad"`` there, or give the function a
``custom_jvp`` whose rule multiplies a ``jax.jacfwd`` Jacobian by the tangent, as
``jaxboom.fit(optimizer="optx-lm")`` does.
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_batching import custom_vmap
from jax.custom_derivatives import SymbolicZero
from jax.sharding import Mesh, PartitionSpec

from ._loop import Config, _Metrics, solve_block

__all__ = ["fly_rows", "DERIVATIVES"]

DERIVATIVES = ("ind", "ind-central", "ad")
# the perturbation of every input row, relative to max(|x|, _FLOOR), in units of sqrt(eps)
# (forward) or eps^(1/3) (central): chosen by the error against "ad" on the paper's flight
# (tau 3000, 200 saves, d/d(cx0, cx1, cy1)): 1.2e-6 (forward) and 1.5e-8 (central) of each column
_REL_FORWARD, _REL_CENTRAL = 10.0, 3.0
# rows smaller than this are perturbed as if they were this large: a row that is zero up to
# rounding (a velocity component of 1e-17) must not shrink the step of every other row
_FLOOR = 0.1


def _derivative(model, cfg: Config):
    """(f(P, Y, t), J_of(P) or None) of a model on the rows of ``cfg.layout``."""
    if cfg.layout == "body":
        from ._body_layout import derivative as body_derivative

        return body_derivative(model), None
    from ._layout import PARAM_FIELDS, derivative

    j = PARAM_FIELDS.index("J")
    return derivative(model, cfg.has_gamma), (lambda Pr: Pr[j])


def _plain(static, cfg: Config, arrs, P, Y0, settings, tsa, t0, t1) -> dict:
    """The flights without the custom derivative: one refill loop per device."""
    f, J_of = _derivative(eqx.combine(arrs, static), cfg)

    def block(P_, Y_, d_, ts_):
        return solve_block(f, J_of, P_, Y_, d_, ts_, t0, t1, cfg)

    if cfg.devices <= 1:
        return block(P, Y0, settings, tsa)
    return _sharded(block, P, Y0, settings, tsa, cfg)


def _sharded(block, P, Y0, settings, tsa, cfg: Config):
    """Each of ``cfg.devices`` local devices runs its own refill loop over a contiguous block
    of whole groups (``cfg.group`` columns each)."""
    devices, g = cfg.devices, cfg.group
    n = Y0.shape[1]
    per = int(math.ceil(n // g / devices)) * g
    pad = per * devices - n  # a multiple of g: the padding is whole groups (copies of the last column)
    if pad:
        P = jnp.concatenate([P, jnp.repeat(P[:, -1:], pad, axis=1)], axis=1)
        Y0 = jnp.concatenate([Y0, jnp.repeat(Y0[:, -1:], pad, axis=1)], axis=1)
        settings = jnp.concatenate([settings, jnp.repeat(settings[:, -1:], pad, axis=1)], axis=1)
        tsa = jnp.concatenate([tsa, jnp.repeat(tsa[-1:], pad, axis=0)], axis=0)
    mesh = Mesh(np.asarray(jax.devices()[:devices]), ("d",))
    col, vec = PartitionSpec(None, "d"), PartitionSpec("d")
    out_specs = dict(Y=col, t=vec, status=vec, steps=vec)
    if cfg.n_save:
        out_specs["save"] = col
    if cfg.metrics:
        out_specs["metrics"] = _Metrics(*([vec] * len(_Metrics._fields)))
    fn = jax.shard_map(block, mesh=mesh, in_specs=(col, col, col, vec), out_specs=out_specs, check_vma=False)
    res = fn(P, Y0, settings, tsa)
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


# --- the flight with its custom derivative -----------------------------------------------------


def fly_rows(model, cfg: Config, P, Y0, settings, tsa, t0, t1) -> dict:
    """Fly the columns of (P, Y0) (see :func:`._loop.solve_block` for the arguments and outputs).

    Differentiable in forward mode (``jax.jvp``, ``jax.jacfwd``) by internal numerical
    differentiation, or by ``jax.jvp`` through the loop with ``cfg.derivatives == "ad"``
    (module docstring).
    """
    if cfg.derivatives not in DERIVATIVES:
        raise ValueError(f"derivatives must be one of {DERIVATIVES}, got {cfg.derivatives!r}")
    arrs, static = eqx.partition(model, eqx.is_array)
    return _flight(static, cfg, arrs, P, Y0, settings, tsa, t0, t1)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _flight(static, cfg, arrs, P, Y0, settings, tsa, t0, t1):
    return _plain(static, cfg, arrs, P, Y0, settings, tsa, t0, t1)


def _is_zero(t) -> bool:
    return all(isinstance(x, SymbolicZero) for x in jax.tree_util.tree_leaves(t, is_leaf=_sz))


def _sz(x) -> bool:
    return isinstance(x, SymbolicZero)


def _instantiate(t, primal):
    def inst(z, p):
        if not _sz(z):
            return z
        if z.aval.dtype == jax.dtypes.float0:
            return np.zeros(np.shape(p), jax.dtypes.float0)
        return jnp.zeros(jnp.shape(p), z.aval.dtype)

    return jax.tree_util.tree_map(inst, t, primal, is_leaf=_sz)


def _float0_like(x):
    return np.zeros(np.shape(x), dtype=jax.dtypes.float0)


def _flight_jvp(static, cfg, primals, tangents):
    arrs, P, Y0, settings, tsa, t0, t1 = primals
    d_arrs, dP, dY0, _, dts, d_t0, d_t1 = tangents
    # the settings (each flight's first step and tolerance factor) are not differentiable
    # inputs: their tangent is dropped
    if cfg.derivatives == "ad" or not (_is_zero(d_arrs) and _is_zero(d_t0) and _is_zero(d_t1)):
        tang = _instantiate(tangents, primals)
        tang = (tang[0], tang[1], tang[2], jnp.zeros_like(settings), tang[4], tang[5], tang[6])
        return jax.jvp(functools.partial(_plain, static, cfg), primals, tang)  # float0 for int outputs
    dP = jnp.zeros_like(P) if _sz(dP) else dP
    dY0 = jnp.zeros_like(Y0) if _sz(dY0) else dY0
    res, dfl = _ind(static, cfg)(arrs, P, Y0, settings, tsa, t0, t1, dP, dY0)
    dres = dict(
        Y=dfl["Y"],
        t=dfl["t"],
        status=_float0_like(res["status"]),
        steps=_float0_like(res["steps"]),
    )
    if cfg.n_save:
        dsave = dfl["save"]
        if not _sz(dts):  # dY(ts)/dts = f(Y(ts)): the save moves along the flight
            f, _ = _derivative(eqx.combine(arrs, static), cfg)
            save = res["save"]
            ok = jnp.all(jnp.isfinite(save), axis=0)
            safe = jnp.where(ok[None], save, Y0[:, :, None])
            F = jax.vmap(lambda Ys, tt: f(P, Ys, tt), in_axes=(2, 1), out_axes=2)(safe, tsa)
            dsave = dsave + jnp.where(ok[None], F * dts[None], 0.0)
        dres["save"] = dsave
    if cfg.metrics:
        m = res["metrics"]
        dres["metrics"] = _Metrics(
            *(_float0_like(v) if v.dtype == bool else dfl["metrics"][i] for i, v in enumerate(m))
        )
    return res, dres


_flight.defjvp(_flight_jvp, symbolic_zeros=True)


# --- internal numerical differentiation -------------------------------------------------------


def _group(static, cfg: Config, arrs, P, Y0, settings, tsa, t0, t1, dPk, dY0k):
    """The flights and their k directional derivatives (dPk (k, NP, n), dY0k (k, NS, n)).

    Column j of the batch flies as the group (x_j, x_j + delta_1j v_1j, ..., x_j + delta_kj v_kj)
    of adjacent lanes sharing the lead's steps. Returns (res, dres), dres's arrays with a
    leading axis k.
    """
    k, n = dPk.shape[0], P.shape[1]
    central = cfg.derivatives == "ind-central"
    g = 2 * k + 1 if central else k + 1
    x = jnp.concatenate([P, Y0], axis=0)  # (R, n)
    v = jnp.concatenate([dPk, dY0k], axis=1)  # (k, R, n)
    eps = jnp.finfo(x.dtype).eps
    rel = _REL_CENTRAL * eps ** (1 / 3) if central else _REL_FORWARD * jnp.sqrt(eps)
    ax = jnp.abs(x)
    scale = jnp.max(jnp.abs(v) / jnp.maximum(ax, _FLOOR)[None], axis=1)  # (k, n)
    delta = jax.lax.stop_gradient(jnp.where(scale > 0, rel / jnp.where(scale > 0, scale, 1.0), 1.0))
    steps = [delta[:, None, :] * v] + ([-delta[:, None, :] * v] if central else [])
    xg = jnp.concatenate([x[None]] + [x[None] + s_ for s_ in steps], axis=0)  # (g, R, n)
    xg = jnp.moveaxis(xg, 0, -1).reshape(x.shape[0], n * g)  # flight-major: column j*g + i
    npr = P.shape[0]
    Pg, Y0g = xg[:npr], xg[npr:]
    settings_g = jnp.repeat(settings, g, axis=1)
    if cfg.control_tangents:  # row 2: each lane's delta (0 on the lead), for the controller
        dl = jnp.concatenate([jnp.zeros((1, n), delta.dtype)] + [delta] * (2 if central else 1), axis=0)  # (g, n)
        settings_g = jnp.concatenate([settings_g, dl.T.reshape(1, n * g)], axis=0)
    tsg = jnp.repeat(tsa, g, axis=0)
    cfg_g = cfg._replace(group=g)  # fly_rows is always called with group 1
    res_g = _plain(static, cfg_g, arrs, Pg, Y0g, settings_g, tsg, t0, t1)

    def split(a, axis):
        """(..., n * g, ...) -> lead (..., n, ...) and difference quotients (k, ..., n, ...)."""
        shp = a.shape
        a = a.reshape(shp[:axis] + (n, g) + shp[axis + 1 :])
        lead = jnp.take(a, 0, axis=axis + 1)
        pert = jnp.moveaxis(jnp.take(a, jnp.arange(1, g), axis=axis + 1), axis + 1, 0)  # (g-1, ..., n, ...)
        if not jnp.issubdtype(a.dtype, jnp.inexact):
            return lead, None
        d_shape = (k,) + (1,) * axis + (n,) + (1,) * (len(shp) - axis - 1)
        if central:
            plus, minus = pert[:k], pert[k:]
            dq = (plus - minus) / (2 * delta.reshape(d_shape))
            ok = jnp.isfinite(plus) & jnp.isfinite(minus)
        else:
            dq = (pert - lead[None]) / delta.reshape(d_shape)
            ok = jnp.isfinite(lead)[None] & jnp.isfinite(pert)
        return lead, jnp.where(ok, dq, 0.0)

    res, dres = {}, {}
    for key, a in res_g.items():
        if key == "metrics":
            parts = [split(v_, 0) for v_ in a]
            res[key] = _Metrics(*(p[0] for p in parts))
            dres[key] = tuple(jnp.zeros((k,) + p[0].shape, P.dtype) if p[1] is None else p[1] for p in parts)
        else:
            lead, d = split(a, 1 if key in ("Y", "save") else 0)
            res[key] = lead
            if d is not None:
                dres[key] = d
    return res, dres


def _ind(static, cfg: Config):
    """``(arrs, P, Y0, settings, tsa, t0, t1, dP, dY0) -> (res, dres)``: one direction, or all of
    a ``vmap``'s directions in one group (the primal flies once)."""

    @custom_vmap
    def one(arrs, P, Y0, settings, tsa, t0, t1, dP, dY0):
        res, dres = _group(static, cfg, arrs, P, Y0, settings, tsa, t0, t1, dP[None], dY0[None])
        return res, jax.tree_util.tree_map(lambda a: a[0], dres)

    @one.def_vmap
    def rule(axis_size, in_batched, arrs, P, Y0, settings, tsa, t0, t1, dP, dY0):
        primal_batched = any(jax.tree_util.tree_leaves(in_batched[:7]))
        if not primal_batched:  # the vmap is over tangent directions: one group of axis_size + 1
            dPk = dP if in_batched[7] else jnp.broadcast_to(dP, (axis_size,) + dP.shape)
            dY0k = dY0 if in_batched[8] else jnp.broadcast_to(dY0, (axis_size,) + dY0.shape)
            res, dres = _group(static, cfg, arrs, P, Y0, settings, tsa, t0, t1, dPk, dY0k)
            out_b = (jax.tree_util.tree_map(lambda _: False, res), jax.tree_util.tree_map(lambda _: True, dres))
            return (res, dres), out_b
        # a vmap over the flights' own inputs: batch the one-direction flight (a batched loop)
        axes = jax.tree_util.tree_map(lambda b: 0 if b else None, in_batched)
        out = jax.vmap(one.fun, in_axes=tuple(axes))(arrs, P, Y0, settings, tsa, t0, t1, dP, dY0)
        return out, jax.tree_util.tree_map(lambda _: True, out)

    return one
