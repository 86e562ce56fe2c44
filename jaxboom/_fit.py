"""Fitting Params fields (by default cx0, cx1, cy1) to observed positions through the simulation.

Model: y_ij = X(t_ij; theta) + noise, with X the centre of mass (X1, Y1, Z1) of
:func:`jaxboom.simulate` and theta the fitted fields. The objective is the mean squared
weighted residual 1/2 mean(r^2), r = (X(t; theta) - y) / sigma (sigma = 1 when not given).

- **Parameterisation.** Positive fields (chi, J, k, mu, cx0, cx1, cy1 with a positive start)
  are fitted as z = log(theta), eps as logit(eps), others (beta, e) as
  z = (theta - theta0) / max(|theta0|, 1e-3). This keeps the constraints and gives the optimiser
  numbers of order one.
- **Derivatives.** Forward mode throughout: the Jacobian dr/dz comes from ``jax.jacfwd``
  through diffrax (``ForwardMode``). For a handful of parameters that is cheaper than
  reverse mode through the checkpointed adjoint (``BENCHMARKS.md``). The objective carries a
  ``custom_vjp`` whose backward pass is J^T r, so optax's ``jax.grad`` calls use it too.
- **Optimisers.** ``"lbfgs"`` (``optax.lbfgs`` with zoom line search, the default),
  ``"adam"`` (``optax.adam``) and ``"lm"`` (Levenberg-Marquardt on the forward Jacobian, the
  reference for ill-conditioned problems). Each loop is one ``jax.lax.while_loop``.
- **Uncertainty.** Gauss-Newton at the optimum: Cov = s^2 (J^T J)^-1, with J = dr/dtheta in
  the physical fields and s^2 = 1 when ``sigma`` is given, else RSS / (N - p) of the
  unweighted residuals.
"""

from __future__ import annotations

import csv
import dataclasses
import pathlib
from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._fused import simulate_fast
from ._params import Params
from ._simulate import Status, simulate
from ._state import State

__all__ = ["FitResult", "fit", "fit_batch", "synthetic_observations", "load_observations"]

_POSITIVE = ("chi", "J", "k", "mu", "cx0", "cx1", "cy1")
_OPTIMIZERS = ("lbfgs", "adam", "lm")


@dataclasses.dataclass(frozen=True)
class FitResult:
    """Outcome of :func:`fit` (arrays gain a leading axis in :func:`fit_batch`).

    - ``params``: the fitted :class:`Params` (unfitted fields as given);
    - ``fields``: names of the fitted fields, in the order of the matrices below;
    - ``stderr``: dict field -> standard error; ``covariance``, ``correlation``: (p, p);
    - ``loss``: final objective 1/2 mean(r^2); ``loss_history``: per iteration;
    - ``sigma_noise``: the noise level used (given, or estimated from the residuals);
    - ``n_steps``, ``converged``, ``condition``: iterations, tolerance met, condition number of
      the correlation matrix; ``message``: plain language, with a warning when ill-conditioned.
    """

    params: Params
    fields: tuple[str, ...]
    stderr: dict
    covariance: np.ndarray
    correlation: np.ndarray
    loss: np.ndarray
    loss_history: np.ndarray | list
    n_steps: np.ndarray
    converged: np.ndarray
    sigma_noise: np.ndarray
    condition: np.ndarray
    message: str | list

    def table(self) -> str:
        """Estimates with standard errors as a small text table (single fits)."""
        lines = [f"{'field':>8} {'estimate':>14} {'stderr':>12}"]
        for f in self.fields:
            lines.append(f"{f:>8} {float(getattr(self.params, f)):14.6g} {float(self.stderr[f]):12.3g}")
        return "\n".join(lines)


# --- parameterisation ---------------------------------------------------------------------


def _kinds(params0: Params, fields: Sequence[str]) -> tuple[str, ...]:
    kinds = []
    for f in fields:
        v = float(np.asarray(getattr(params0, f)))
        if f in _POSITIVE and v > 0:
            kinds.append("log")
        elif f == "eps":
            kinds.append("logit")
        else:
            kinds.append("affine")
    return tuple(kinds)


def _to_z(theta, kinds, theta0):
    theta0 = jnp.asarray(theta0)
    out = []
    for i, k in enumerate(kinds):
        t = theta[i]
        if k == "log":
            out.append(jnp.log(t))
        elif k == "logit":
            out.append(jnp.log(t) - jnp.log1p(-t))
        else:
            out.append((t - theta0[i]) / jnp.maximum(jnp.abs(theta0[i]), 1e-3))
    return jnp.stack(out)


def _from_z(z, kinds, theta0):
    theta0 = jnp.asarray(theta0)
    out = []
    for i, k in enumerate(kinds):
        if k == "log":
            out.append(jnp.exp(z[i]))
        elif k == "logit":
            out.append(jax.nn.sigmoid(z[i]))
        else:
            out.append(theta0[i] + jnp.maximum(jnp.abs(theta0[i]), 1e-3) * z[i])
    return jnp.stack(out)


# --- the problem --------------------------------------------------------------------------


class _Problem(eqx.Module):
    """Residuals of a set of flights sharing the fitted fields.

    The configuration is static; everything numeric travels in ``data`` =
    (base params, state0, ts, observations, weights, theta0, t1), so fits that differ only in
    their numbers reuse one compilation.
    """

    fields: tuple[str, ...] = eqx.field(static=True)
    kinds: tuple[str, ...] = eqx.field(static=True)
    model: object  # a pytree: a model holding arrays (a TabulatedPolar law) is traced, not hashed
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    engine: str = eqx.field(static=True, default="fused")
    method: str = eqx.field(static=True, default="kencarp4")

    def params_of(self, theta, base: Params) -> Params:
        return base.replace(**{f: theta[i] for i, f in enumerate(self.fields)})

    def predict(self, theta, base, state0, ts, t1):
        """Positions at ts for every flight: (F, n, 3)."""
        p = self.params_of(theta, base)
        if self.engine == "fused":
            return simulate_fast(
                p,
                state0,
                t1,
                ts=ts,
                model=self.model,
                method=self.method,
                rtol=self.rtol,
                atol=self.atol,
                max_steps=self.max_steps,
                lanes=8,
            ).position

        def one(s, t):
            return simulate(
                p,
                s,
                t1,
                ts=t,
                model=self.model,
                rtol=self.rtol,
                atol=self.atol,
                max_steps=self.max_steps,
                adjoint=diffrax.ForwardMode(),
            ).position

        return jax.vmap(one)(state0, ts)

    def residuals_theta(self, theta, data):
        base, state0, ts, obs, weight, _, t1 = data
        return ((self.predict(theta, base, state0, ts, t1) - obs) * weight).reshape(-1)

    def residuals(self, z, data):
        return self.residuals_theta(_from_z(z, self.kinds, data[5]), data)

    def res_jac(self, z, data):
        jac, r = jax.jacfwd(lambda zz: (self.residuals(zz, data),) * 2, has_aux=True)(z)
        return r, jac


def _objective(problem: _Problem):
    """1/2 mean(r^2) with a forward-mode backward pass (J^T r / N)."""

    @jax.custom_vjp
    def f(z, data):
        r = problem.residuals(z, data)
        return 0.5 * jnp.mean(r * r)

    def f_fwd(z, data):
        r, jac = problem.res_jac(z, data)
        return 0.5 * jnp.mean(r * r), (r, jac, data)

    def f_bwd(res, g):
        r, jac, data = res
        return g * (jac.T @ r) / r.shape[0], jax.tree_util.tree_map(jnp.zeros_like, data)

    f.defvjp(f_fwd, f_bwd)
    return f


def _finite(x):
    return jnp.all(jnp.isfinite(x))


def _run_lbfgs(problem, z0, data, max_iter, gtol, ftol):
    f = _objective(problem)
    fun = lambda z: f(z, data)
    opt = optax.lbfgs()
    vg = optax.value_and_grad_from_state(fun)

    def cond(c):
        z, state, k, hist, done = c
        return (k < max_iter) & ~done

    def body(c):
        z, state, k, hist, done = c
        value, grad = vg(z, state=state)
        updates, state = opt.update(grad, state, z, value=value, grad=grad, value_fn=fun)
        z_new = optax.apply_updates(z, updates)
        new_value = optax.tree_utils.tree_get(state, "value")
        hist = hist.at[k].set(new_value)
        small_grad = jnp.max(jnp.abs(grad)) < gtol
        small_change = jnp.abs(value - new_value) <= ftol * jnp.maximum(jnp.abs(value), 1e-300)
        return z_new, state, k + 1, hist, small_grad | small_change | ~_finite(z_new)

    hist = jnp.full((max_iter,), jnp.nan, dtype=z0.dtype)
    z, _, k, hist, done = jax.lax.while_loop(cond, body, (z0, opt.init(z0), 0, hist, jnp.array(False)))
    return z, k, hist, done & _finite(z), None, None


def _run_adam(problem, z0, data, max_iter, gtol, ftol, learning_rate=0.05):
    f = _objective(problem)
    opt = optax.adam(learning_rate)

    def cond(c):
        return (c[2] < max_iter) & ~c[4]

    def body(c):
        z, state, k, hist, done = c
        value, grad = jax.value_and_grad(f)(z, data)
        updates, state = opt.update(grad, state, z)
        hist = hist.at[k].set(value)
        return optax.apply_updates(z, updates), state, k + 1, hist, jnp.max(jnp.abs(grad)) < gtol

    hist = jnp.full((max_iter,), jnp.nan, dtype=z0.dtype)
    z, _, k, hist, done = jax.lax.while_loop(cond, body, (z0, opt.init(z0), 0, hist, jnp.array(False)))
    return z, k, hist, done & _finite(z), None, None


def _run_lm(problem, z0, data, max_iter, gtol, ftol):
    """Levenberg-Marquardt with Marquardt scaling; steps that raise the loss are rejected.

    One residual-and-Jacobian evaluation per iteration, at one call site (so one copy of the
    differentiated flight is compiled): each iteration evaluates the trial point, accepts or
    rejects it, and proposes the next. It stops when the Gauss-Newton model predicts a relative
    decrease of the objective below ``ftol``, the gradient is below ``gtol``, or the step is
    negligible. Returns the Jacobian dr/dz at the solution for the covariance.
    """
    r_shape = jax.eval_shape(lambda z: problem.residuals(z, data), z0).shape
    n = r_shape[0]
    dt = z0.dtype
    p = z0.shape[0]

    def cond(c):
        return (c["k"] < max_iter) & ~c["done"]

    def body(c):
        r_try, jac_try = problem.res_jac(c["z_try"], data)
        f_old = jnp.where(c["first"], jnp.inf, 0.5 * jnp.mean(c["r"] ** 2))
        f_new = 0.5 * jnp.mean(r_try * r_try)
        better = _finite(r_try) & _finite(jac_try) & (f_new < f_old)
        pick = lambda a, b: jnp.where(better, a, b)
        z, r, jac = pick(c["z_try"], c["z"]), pick(r_try, c["r"]), pick(jac_try, c["jac"])
        lam = jnp.where(c["first"], c["lam"], jnp.where(better, c["lam"] / 3.0, c["lam"] * 4.0))
        f_now = jnp.where(better, f_new, f_old)
        jtj = jac.T @ jac
        g = jac.T @ r
        d = jnp.diag(jtj)
        step = -jnp.linalg.solve(jtj + lam * jnp.diag(jnp.maximum(d, 1e-12 * jnp.max(d))), g)
        pred = (-(g @ step) - 0.5 * step @ (jtj @ step)) / n  # predicted decrease of 1/2 mean r^2
        small_pred = better & (pred <= ftol * f_now)
        small_grad = jnp.max(jnp.abs(g)) / n < gtol
        small_step = jnp.max(jnp.abs(step)) < 1e-12 * (1 + jnp.max(jnp.abs(z)))
        failed_start = c["first"] & ~better
        done = small_pred | small_grad | small_step | (lam > 1e12) | failed_start | ~_finite(step)
        return dict(
            z=z,
            r=r,
            jac=jac,
            lam=lam,
            k=c["k"] + 1,
            hist=c["hist"].at[c["k"]].set(f_now),
            done=done,
            ok=~failed_start & (lam <= 1e12) & _finite(z),
            z_try=z + jnp.where(_finite(step), step, 0.0),
            first=jnp.array(False),
        )

    init = dict(
        z=z0,
        r=jnp.zeros(n, dt),
        jac=jnp.zeros((n, p), dt),
        lam=jnp.asarray(1e-3, dt),
        k=0,
        hist=jnp.full((max_iter,), jnp.nan, dtype=dt),
        done=jnp.array(False),
        ok=jnp.array(True),
        z_try=z0,
        first=jnp.array(True),
    )
    c = jax.lax.while_loop(cond, body, init)
    return c["z"], c["k"], c["hist"], c["done"] & c["ok"], c["r"], c["jac"]


def _res_jac_lanes(problem, Z, data):
    """Residuals (B, N) and Jacobians dr/dz (B, N, p) of B datasets: every flight of every dataset
    in one fused-engine call (B x F lanes), three forward-mode tangents for all datasets at once
    (the datasets are independent, so tangent k moves z_k of every dataset)."""
    base, state0, ts, obs, weight, theta0, t1 = data
    B, p = Z.shape
    F = ts.shape[0]

    def predict(Zb):
        theta = jax.vmap(lambda z: _from_z(z, problem.kinds, theta0))(Zb)  # (B, p)
        params = dataclasses.replace(base, **{f: jnp.repeat(theta[:, i], F) for i, f in enumerate(problem.fields)})
        s = jax.tree_util.tree_map(lambda x: jnp.tile(x, (B,) + (1,) * (jnp.ndim(x) - 1)), state0)
        pos = simulate_fast(
            params,
            s,
            t1,
            ts=jnp.tile(ts, (B, 1)),
            model=problem.model,
            method=problem.method,
            rtol=problem.rtol,
            atol=problem.atol,
            max_steps=problem.max_steps,
        ).position
        return pos.reshape((B, F) + pos.shape[1:])

    basis = jnp.eye(p, dtype=Z.dtype)[:, None, :] * jnp.ones((1, B, 1), Z.dtype)  # (p, B, p)
    pred, tang = jax.vmap(lambda v: jax.jvp(predict, (Z,), (v,)), out_axes=(None, 0))(basis)
    r = ((pred - obs) * weight).reshape(B, -1)
    jac = jnp.moveaxis(tang * weight, 0, -1).reshape(B, -1, p)
    return r, jac


def _run_lm_lanes(problem, z0, data, max_iter, gtol, ftol):
    """:func:`_run_lm` for B datasets at once, every dataset's flights in the same lanes.

    The same iteration, vectorised over the datasets; a dataset that has stopped keeps its
    point (its flights still fly, masked). Returns per-dataset arrays with a leading B.
    """
    B = data[3].shape[0]
    p = z0.shape[0]
    dt = z0.dtype
    Z0 = jnp.broadcast_to(z0, (B, p))
    n = jax.eval_shape(lambda z: _res_jac_lanes(problem, z, data)[0], Z0).shape[1]
    fin = lambda a, axes: jnp.all(jnp.isfinite(a), axis=axes)

    def cond(c):
        return (c["k"] < max_iter) & ~jnp.all(c["done"])

    def body(c):
        r_try, jac_try = _res_jac_lanes(problem, c["z_try"], data)
        f_old = jnp.where(c["first"], jnp.inf, 0.5 * jnp.mean(c["r"] ** 2, axis=1))
        f_new = 0.5 * jnp.mean(r_try * r_try, axis=1)
        live = ~c["done"]
        better = live & fin(r_try, 1) & fin(jac_try, (1, 2)) & (f_new < f_old)
        z = jnp.where(better[:, None], c["z_try"], c["z"])
        r = jnp.where(better[:, None], r_try, c["r"])
        jac = jnp.where(better[:, None, None], jac_try, c["jac"])
        lam = jnp.where(c["first"] | ~live, c["lam"], jnp.where(better, c["lam"] / 3.0, c["lam"] * 4.0))
        f_now = jnp.where(better, f_new, f_old)
        jtj = jnp.einsum("bni,bnj->bij", jac, jac)
        g = jnp.einsum("bni,bn->bi", jac, r)
        d = jnp.diagonal(jtj, axis1=1, axis2=2)
        damp = lam[:, None] * jnp.maximum(d, 1e-12 * jnp.max(d, axis=1, keepdims=True))
        A = jtj + jax.vmap(jnp.diag)(damp)
        step = -jnp.linalg.solve(A, g[..., None])[..., 0]
        pred = (-jnp.sum(g * step, 1) - 0.5 * jnp.einsum("bi,bij,bj->b", step, jtj, step)) / n
        small_pred = better & (pred <= ftol * f_now)
        small_grad = jnp.max(jnp.abs(g), axis=1) / n < gtol
        small_step = jnp.max(jnp.abs(step), axis=1) < 1e-12 * (1 + jnp.max(jnp.abs(z), axis=1))
        failed_start = c["first"] & ~better
        stop = small_pred | small_grad | small_step | (lam > 1e12) | failed_start | ~fin(step, 1)
        done = c["done"] | (live & stop)
        ok = jnp.where(live, ~failed_start & (lam <= 1e12) & fin(z, 1), c["ok"])
        hist = c["hist"].at[:, c["k"]].set(jnp.where(live, f_now, jnp.nan))
        step = jnp.where(fin(step, 1)[:, None] & ~done[:, None], step, 0.0)
        return dict(
            z=z,
            r=r,
            jac=jac,
            lam=lam,
            k=c["k"] + 1,
            kb=c["kb"] + live,
            hist=hist,
            done=done,
            ok=ok,
            z_try=z + step,
            first=jnp.array(False),
        )

    init = dict(
        z=Z0,
        r=jnp.zeros((B, n), dt),
        jac=jnp.zeros((B, n, p), dt),
        lam=jnp.full((B,), 1e-3, dt),
        k=0,
        kb=jnp.zeros((B,), jnp.int32),
        hist=jnp.full((B, max_iter), jnp.nan, dtype=dt),
        done=jnp.zeros((B,), bool),
        ok=jnp.ones((B,), bool),
        z_try=Z0,
        first=jnp.array(True),
    )
    c = jax.lax.while_loop(cond, body, init)
    return c["z"], c["kb"], c["hist"], c["done"] & c["ok"], c["r"], c["jac"]


_RUNNERS = {"lbfgs": _run_lbfgs, "adam": _run_adam, "lm": _run_lm}


def _core(problem, optimizer, max_iter, gtol, ftol, sigma_given, z0, data):
    """Pure, vmappable: optimise, then Gauss-Newton uncertainty in the physical fields."""
    z, k, hist, converged, r, jac_z = _RUNNERS[optimizer](problem, z0, data, max_iter, gtol, ftol)
    if jac_z is None:
        r, jac_z = problem.res_jac(z, data)
    return _uncertainty(problem, z, k, hist, converged, r, jac_z, data[5], sigma_given)


def _uncertainty(problem, z, k, hist, converged, r, jac_z, theta0, sigma_given):
    """Gauss-Newton covariance at z from the residuals r and the Jacobian dr/dz there."""
    theta = _from_z(z, problem.kinds, theta0)
    dtheta_dz = jnp.diag(jax.jacfwd(_from_z)(z, problem.kinds, theta0))
    jac = jac_z / dtheta_dz  # dr/dtheta (diagonal chain rule)
    n, p = jac.shape
    rss = jnp.sum(r * r)
    s2 = jnp.where(sigma_given, 1.0, rss / max(n - p, 1))
    jtj = jac.T @ jac
    cov = s2 * jnp.linalg.pinv(jtj, hermitian=True)
    sd = jnp.sqrt(jnp.clip(jnp.diag(cov), 0.0))
    corr = cov / jnp.outer(sd, sd)
    ev = jnp.linalg.eigvalsh(corr)
    cond = ev[-1] / jnp.maximum(ev[0], 1e-300)
    return dict(
        theta=theta,
        k=k,
        hist=hist,
        converged=converged,
        loss=0.5 * rss / n,
        cov=cov,
        sd=sd,
        corr=corr,
        cond=cond,
        sigma=jnp.sqrt(s2),
    )


_core_jit = eqx.filter_jit(_core)


def _core_batch(problem, optimizer, max_iter, gtol, ftol, sigma_given, z0, data):
    if optimizer == "lm" and problem.engine == "fused":  # every dataset's flights in one set of lanes
        z, k, hist, converged, r, jac_z = _run_lm_lanes(problem, z0, data, max_iter, gtol, ftol)
        one = lambda *a: _uncertainty(problem, *a, data[5], sigma_given)
        return jax.vmap(one)(z, k, hist, converged, r, jac_z)
    axes = (None, None, None, 0, None, None, None)
    return jax.vmap(lambda d: _core(problem, optimizer, max_iter, gtol, ftol, sigma_given, z0, d), in_axes=(axes,))(
        data
    )


_core_batch_jit = eqx.filter_jit(_core_batch)


def _numeric(params: Params) -> Params:
    """Params with every field a float64/float32 array (so numbers never enter jit keys)."""
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.result_type(float)), params)


# --- input handling -----------------------------------------------------------------------


def _prepare(params0, state0, ts, positions, fit_fields, sigma, model):
    if not isinstance(params0, Params):
        raise TypeError(f"params0 must be a jaxboom.Params, got {type(params0).__name__}")
    if not isinstance(state0, State):
        raise TypeError(f"state0 must be a jaxboom.State, got {type(state0).__name__}")
    fit_fields = tuple(fit_fields)
    unknown = [f for f in fit_fields if f not in Params.fields()]
    if unknown or not fit_fields or len(set(fit_fields)) != len(fit_fields):
        raise ValueError(f"fit: fields must be distinct names from {list(Params.fields())}, got {list(fit_fields)}")
    for f in Params.fields():
        if np.ndim(getattr(params0, f)) != 0:
            raise ValueError(f"fit: params0.{f} must be a scalar (the fitted coefficients are shared by all flights)")
    ts = np.asarray(ts, dtype=float)
    pos = np.asarray(positions, dtype=float)
    multi = ts.ndim == 2
    if ts.ndim not in (1, 2):
        raise ValueError(f"fit: ts must have shape (n,) or (flights, n), got {ts.shape}")
    if pos.shape != ts.shape + (3,):
        raise ValueError(f"fit: positions must have shape {ts.shape + (3,)} to match ts {ts.shape}, got {pos.shape}")
    if not np.all(np.isfinite(pos)):
        bad = np.argwhere(~np.isfinite(pos))[0]
        raise ValueError(
            f"fit: observed positions must be finite; first bad entry at index {tuple(int(i) for i in bad)}"
        )
    if not np.all(np.isfinite(ts)) or np.any(ts < 0) or np.any(np.diff(ts, axis=-1) < 0):
        raise ValueError("fit: ts must be finite, >= 0 and non-decreasing along each flight")
    n_flights = ts.shape[0] if multi else 1
    lead = {jnp.shape(getattr(state0, n))[:1] for n in State.fields() if n != "q"} | {jnp.shape(state0.q)[:-1]}
    if multi:
        if lead != {(n_flights,)}:
            raise ValueError(f"fit: for {n_flights} flights every State field needs a leading axis of {n_flights}")
        s0 = state0
    else:
        if lead != {()}:
            raise ValueError("fit: a batched state0 needs ts and positions with a leading flights axis")
        s0 = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], state0)
        ts, pos = ts[None], pos[None]
    if sigma is None:
        weight = np.ones_like(pos)
    else:
        sig = (
            np.broadcast_to(np.asarray(sigma, dtype=float), pos.shape)
            if np.ndim(sigma)
            else np.full(pos.shape, float(sigma))
        )
        if not np.all(np.isfinite(sig)) or np.any(sig <= 0):
            raise ValueError("fit: sigma must be positive and finite")
        weight = 1.0 / sig
    t1 = float(ts.max())
    if t1 <= 0:
        raise ValueError("fit: the observations must extend beyond t = 0")
    return fit_fields, s0, ts, pos, weight, t1, n_flights


def _check_start(params0, s0, ts, t1, model, rtol, atol, max_steps, engine="fused", method="kencarp4"):
    """Fly the starting point once: every observation must lie within its flight."""
    if engine == "fused":
        tr = simulate_fast(
            params0, s0, t1, model=model, method=method, rtol=rtol, atol=atol, max_steps=max_steps, lanes=8
        )
        statuses, t_ends = np.atleast_1d(np.asarray(tr.status)), np.atleast_1d(np.asarray(tr.t_end))
    else:
        statuses, t_ends = [], []
        for i in range(ts.shape[0]):
            s = jax.tree_util.tree_map(lambda x, i=i: x[i], s0)
            tr = simulate(params0, s, t1, ts=ts[i], model=model, rtol=rtol, atol=atol, max_steps=max_steps)
            statuses.append(int(tr.status))
            t_ends.append(float(tr.t_end))
    for i in range(ts.shape[0]):
        status = Status(int(statuses[i]))
        last = float(np.max(ts[i]))
        if status not in (Status.COMPLETED, Status.GROUND) or float(t_ends[i]) < last:
            raise ValueError(
                f"fit: at the starting point, flight {i} {status.message} at tau={float(t_ends[i]):.6g}, "
                f"before the last observation at t={last:.6g}; observations must lie within the flight"
            )


def _build_problem(params0, fit_fields, model, rtol, atol, max_steps, engine="fused", method="kencarp4"):
    theta0 = jnp.asarray([float(np.asarray(getattr(params0, f))) for f in fit_fields])
    problem = _Problem(fit_fields, _kinds(params0, fit_fields), model, rtol, atol, max_steps, engine, method)
    return problem, theta0


def _message(converged, k, optimizer, corr, cond, fields, theta, sd):
    msg = f"{'converged' if converged else 'NOT converged'} after {k} {optimizer} iterations"
    rel = np.abs(np.asarray(sd)) / np.maximum(np.abs(np.asarray(theta)), 1e-300)
    poor = [f"{f} +- {100 * r:.0f}%" for f, r in zip(fields, rel, strict=True) if not r < 0.1]
    if poor:
        msg += f"; WARNING: poorly determined ({', '.join(poor)} relative standard error): observe a longer flight"
    p = len(fields)
    worst, pair = 0.0, None
    for i in range(p):
        for j in range(i + 1, p):
            if abs(corr[i, j]) > worst:
                worst, pair = abs(corr[i, j]), (fields[i], fields[j])
    if not np.isfinite(cond) or cond > 1e4 or worst > 0.99:
        msg += (
            f"; WARNING: ill-conditioned (condition number of the correlation matrix {cond:.3g}"
            + (f", |corr({pair[0]}, {pair[1]})| = {worst:.4f}" if pair else "")
            + "). On short flights cx0 and cx1 enter mostly through cx0 + cx1 beta^2: observe longer flights"
            " (or several), fit fewer fields, or use optimizer='lm'"
        )
    return msg


def fit(
    params0: Params,
    state0: State,
    ts,
    positions,
    *,
    fit: Sequence[str] = ("cx0", "cx1", "cy1"),
    model="averaged",
    sigma=None,
    optimizer: str = "lm",
    max_iter: int = 100,
    gtol: float = 1e-10,
    ftol: float = 1e-12,
    rtol: float = 3e-5,
    atol: float = 3e-8,
    max_steps: int = 200_000,
    engine: str = "fused",
    method: str = "kencarp4",
) -> FitResult:
    """Fit Params fields to observed centre-of-mass positions (see the module docstring).

    Args:
        params0: starting point (and the values of the fields that are not fitted).
        state0: initial state of the flight; with a leading axis of F for F flights that
            share the fitted fields (``ts`` and ``positions`` then have a leading axis F too).
        ts: observation times (n,) or (F, n), dimensionless tau >= 0, within the flight.
        positions: observed (X1, Y1, Z1), shape ts.shape + (3,).
        fit: names of the fitted fields.
        model: any :func:`jaxboom.simulate` model.
        sigma: position noise (scalar or broadcastable to ``positions``); estimated from the
            residuals when None.
        optimizer: ``"lm"`` (Levenberg-Marquardt on the forward Jacobian, the default: the fewest
            flights per fit), ``"lbfgs"`` (optax L-BFGS + zoom line search) or ``"adam"`` (optax).
        max_iter, gtol, ftol: iteration limit; stop when max |grad| < gtol or the relative
            decrease of the objective is below ftol.
        rtol, atol, max_steps: simulation tolerances. The defaults (3e-5, 3e-8, with KenCarp4) keep
            final positions within 1e-7 relative of a Dopri8 reference on the paper's flights
            (``BENCHMARKS.md``): 5e-5 l on a 500 l flight, far below any tracking noise, and the
            fit of ``benchmarks/fitting.py`` gives the same estimates to 0.01 standard errors as
            at 1e-6 in 42% of the time. Tighten them for noise-free data.
        engine: ``"fused"`` (:func:`jaxboom.simulate_fast`, the default) or ``"diffrax"``
            (:func:`jaxboom.simulate` with ``diffrax.ForwardMode``, the reference).
        method: the fused engine's method, ``"kencarp4"`` (default) or ``"dopri5"``.

    Returns:
        a :class:`FitResult`.

    Raises:
        ValueError: unknown fields, engine, method or optimizer, mismatched shapes,
            non-finite observations, observation times outside the flight, or a starting
            point where the flight fails.

    Example:
        >>> import numpy as np, jaxboom as jb
        >>> P, S = jb.Params.paper(), jb.State.paper()
        >>> ts = np.linspace(0, 1000, 50)
        >>> obs = jb.synthetic_observations(P, S, ts, noise=0.1)
        >>> res = jb.fit(P.replace(cy1=4.5), S, ts, obs, fit=("cy1",))   # doctest: +SKIP
    """
    opts = _FitOptions(fit, model, sigma, optimizer, max_iter, gtol, ftol, rtol, atol, max_steps, engine, method)
    return _setup_and_run("fit", params0, state0, ts, positions, None, opts)


@dataclasses.dataclass(frozen=True)
class _FitOptions:
    """The options that travel together from :func:`fit`/:func:`fit_batch` to the compiled core."""

    fields: Sequence[str]
    model: object
    sigma: object
    optimizer: str
    max_iter: int
    gtol: float
    ftol: float
    rtol: float
    atol: float
    max_steps: int
    engine: str
    method: str


def _setup_and_run(name, params0, state0, ts, positions, batch, o: _FitOptions):
    """Validate, check the starting flight, build the problem and run the compiled core.

    ``batch`` is None for one fit, or the (B,) + positions.shape stack of datasets.
    """
    from ._batch import ENGINES
    from ._engine import METHODS

    if o.optimizer not in _OPTIMIZERS:
        raise ValueError(f"{name}: optimizer must be one of {_OPTIMIZERS}, got {o.optimizer!r}")
    if o.engine not in ENGINES:
        raise ValueError(f"{name}: engine must be one of {ENGINES}, got {o.engine!r}")
    if o.method not in METHODS:
        raise ValueError(f"{name}: method must be one of {METHODS}, got {o.method!r}")
    fields, s0, ts_a, pos, weight, t1, _ = _prepare(params0, state0, ts, positions, o.fields, o.sigma, o.model)
    if batch is not None and not np.all(np.isfinite(batch)):
        raise ValueError(f"{name}: observed positions must be finite")
    sim = (o.model, o.rtol, o.atol, o.max_steps, o.engine, o.method)
    _check_start(params0, s0, ts_a, t1, *sim)
    problem, theta0 = _build_problem(params0, fields, *sim)
    z0 = _to_z(theta0, problem.kinds, theta0)
    obs = jnp.asarray(pos) if batch is None else jnp.asarray(batch.reshape((batch.shape[0],) + pos.shape))
    data = (_numeric(params0), s0, jnp.asarray(ts_a), obs, jnp.asarray(weight), theta0, jnp.asarray(t1))
    core = _core_jit if batch is None else _core_batch_jit
    out = jax.device_get(core(problem, o.optimizer, o.max_iter, o.gtol, o.ftol, o.sigma is not None, z0, data))
    return _result(params0, fields, out, o.optimizer)


def _result(params0, fields, out, optimizer):
    theta = np.asarray(out["theta"])
    batched = theta.ndim == 2
    if batched:
        fitted = params0.replace(**{f: jnp.asarray(theta[:, i]) for i, f in enumerate(fields)})
        k = np.asarray(out["k"])
        hist = [np.asarray(h)[: int(kk)] for h, kk in zip(out["hist"], k, strict=True)]
        msgs = [
            _message(bool(c), int(kk), optimizer, np.asarray(co), float(cn), fields, th, sd_)
            for c, kk, co, cn, th, sd_ in zip(
                out["converged"], k, out["corr"], out["cond"], theta, out["sd"], strict=True
            )
        ]
    else:
        fitted = params0.replace(**{f: float(theta[i]) for i, f in enumerate(fields)})
        k = int(out["k"])
        hist = np.asarray(out["hist"])[:k]
        msgs = _message(
            bool(out["converged"]), k, optimizer, np.asarray(out["corr"]), float(out["cond"]), fields, theta, out["sd"]
        )
    sd = np.asarray(out["sd"])
    return FitResult(
        params=fitted,
        fields=fields,
        stderr={f: sd[..., i] for i, f in enumerate(fields)},
        covariance=np.asarray(out["cov"]),
        correlation=np.asarray(out["corr"]),
        loss=np.asarray(out["loss"]),
        loss_history=hist,
        n_steps=np.asarray(out["k"]),
        converged=np.asarray(out["converged"]),
        sigma_noise=np.asarray(out["sigma"]),
        condition=np.asarray(out["cond"]),
        message=msgs,
    )


def fit_batch(
    params0: Params,
    state0: State,
    ts,
    positions,
    *,
    fit: Sequence[str] = ("cx0", "cx1", "cy1"),
    model="averaged",
    sigma=None,
    optimizer: str = "lm",
    max_iter: int = 50,
    gtol: float = 1e-10,
    ftol: float = 1e-12,
    rtol: float = 3e-5,
    atol: float = 3e-8,
    max_steps: int = 200_000,
    engine: str = "fused",
    method: str = "kencarp4",
) -> FitResult:
    """Independent fits of B datasets in one compiled, vmapped call (bootstrap studies).

    ``positions`` has shape (B,) + ts.shape + (3,); ``ts`` and ``state0`` are shared by the
    datasets (as in :func:`fit`). The result's arrays have a leading axis B; ``message`` is a
    list. Default optimiser: Levenberg-Marquardt (fewest simulations per fit).
    """
    pos_b = np.asarray(positions, dtype=float)
    if pos_b.ndim < 3:
        raise ValueError(f"fit_batch: positions must have a leading dataset axis, got shape {pos_b.shape}")
    opts = _FitOptions(fit, model, sigma, optimizer, max_iter, gtol, ftol, rtol, atol, max_steps, engine, method)
    return _setup_and_run("fit_batch", params0, state0, ts, pos_b[0], pos_b, opts)


def synthetic_observations(params: Params, state0: State, ts, *, noise: float = 0.0, seed: int = 0, model="averaged"):
    """Observed positions (n, 3) of a flight, with Gaussian noise of std ``noise`` per coordinate.

    Generated with Dopri8 at rtol 1e-12, atol 1e-13, much tighter than :func:`fit` uses, so
    a fit is not flattered by sharing the solver's error ("inverse crime").
    """
    ts = np.asarray(ts, dtype=float)
    if ts.ndim != 1 or ts.size == 0:
        raise ValueError(f"synthetic_observations: ts must be a non-empty 1-D array, got shape {ts.shape}")
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"synthetic_observations: noise must be finite and >= 0, got {noise}")
    tr = simulate(
        params,
        state0,
        float(ts.max()),
        ts=ts,
        model=model,
        rtol=1e-12,
        atol=1e-13,
        solver=diffrax.Dopri8(),
        max_steps=10**6,
    )
    if not bool(np.all(np.asarray(tr.reached))):
        raise ValueError(
            f"synthetic_observations: the flight ended ({Status(int(tr.status)).message}) at tau="
            f"{float(tr.t_end):.6g}, before the last requested time {float(ts.max()):.6g}"
        )
    pos = np.asarray(tr.position)
    return pos + noise * np.random.default_rng(seed).standard_normal(pos.shape)


def load_observations(path) -> tuple[np.ndarray, np.ndarray]:
    """Read observed positions from CSV with columns ``t, X1, Y1, Z1`` (dimensionless).

    Returns ``(ts, positions)``. Extra columns are ignored; rows must be sorted by t.
    """
    path = pathlib.Path(path)
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        need = ("t", "X1", "Y1", "Z1")
        if reader.fieldnames is None or any(c not in reader.fieldnames for c in need):
            raise ValueError(f"{path}: needs columns {need}, has {reader.fieldnames}")
        rows = [[float(r[c]) for c in need] for r in reader]
    if not rows:
        raise ValueError(f"{path}: no observations")
    data = np.asarray(rows)
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{path}: non-finite values")
    return data[:, 0], data[:, 1:]
