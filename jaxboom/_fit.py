"""Fitting Params fields (by default cx0, cx1, cy1) to observed positions through the simulation.

Model: y_ij = X(t_ij; theta) + noise, with X the centre of mass (X1, Y1, Z1) of
:func:`jaxboom.simulate` and theta the fitted fields. The objective is the mean squared
weighted residual 1/2 mean(r^2), r = (X(t; theta) - y) / sigma (sigma = 1 when not given).

- **Parameterisation.** Positive fields (chi, J, k, mu, cx0, cx1, cy1 with a positive start)
  are fitted as z = log(theta), eps as logit(eps), others (beta, e) as
  z = (theta - theta0) / max(|theta0|, 1e-3). This keeps the constraints and gives the optimiser
  numbers of order one.
- **Derivatives.** Forward mode throughout: the Jacobian dr/dz comes from ``jax.jacfwd``
  through the fused engine (:func:`jaxboom.simulate_fast`, whose forward-mode derivative is
  internal numerical differentiation: the flight and one perturbed copy per field fly as one
  group of lanes on the flight's steps; ``engine="diffrax"``: through diffrax with
  ``ForwardMode``). For a handful of parameters that is cheaper than
  reverse mode through the checkpointed adjoint (``BENCHMARKS.md``). The objective carries a
  ``custom_vjp`` whose backward pass is J^T r, so optax's ``jax.grad`` calls use it too.
- **Optimisers.** ``"lm"`` (Levenberg-Marquardt on the forward Jacobian, the default: the
  fewest flights per fit), ``"lbfgs"`` (``optax.lbfgs`` with zoom line search), ``"adam"``
  (``optax.adam``) and ``"optx-lm"`` (optimistix's Levenberg-Marquardt, for comparison).
  Each loop is one ``jax.lax.while_loop``.
- **Uncertainty.** Gauss-Newton at the optimum: Cov = s^2 (J^T J)^-1, with J = dr/dtheta in
  the physical fields and s^2 = 1 when ``sigma`` is given, else RSS / (N - p) of the
  unweighted residuals.
"""

from __future__ import annotations

import csv
import dataclasses
import pathlib
import warnings
from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._checks import check_count, check_path, check_scalar, real_array
from ._fused import simulate_fast
from ._options import Integrator, float_dtype, resolve_integrator
from ._params import Params
from ._simulate import Status, simulate
from ._state import State

__all__ = ["FitResult", "fit", "fit_batch", "synthetic_observations", "load_observations"]

_POSITIVE = ("chi", "J", "k", "mu", "cx0", "cx1", "cy1")
_OPTIMIZERS = ("lbfgs", "adam", "lm", "optx-lm")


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

    Attributes:
        params: the fitted :class:`Params`.
        fields: the fitted fields' names.
        stderr: field -> Gauss-Newton standard error (numpy).
        covariance: (p, p) covariance of the fitted fields.
        correlation: (p, p) correlation matrix.
        loss: the final objective 1/2 mean(r^2).
        loss_history: the objective per iteration.
        n_steps: iterations taken.
        converged: whether the stopping rule was met.
        sigma_noise: the noise level used (units of l).
        condition: condition number of the correlation matrix.
        message: plain language (a list in :func:`fit_batch`).

    Example:
        >>> P, S = jb.Params.paper(), jb.State.paper()
        >>> ts = np.linspace(0.0, 10.0, 5)   # a short flight, for the example
        >>> obs = jb.synthetic_observations(P, S, ts, noise=0.01, seed=1)
        >>> res = jb.fit(P.replace(cy1=4.5), S, ts, obs, fields=("cy1",))
        >>> print(res.table())
           field       estimate       stderr
             cy1        4.96053       0.0849
        >>> res.correlation.shape
        (1, 1)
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
        """Estimates with standard errors as a small text table (single fits).

        Returns:
            str: one row per fitted field: name, estimate, standard error.
        """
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
    derivatives: str = eqx.field(static=True, default="ind")  # simulate_fast(derivatives=...)

    def params_of(self, theta, base: Params) -> Params:
        return base.replace(**{f: theta[i] for i, f in enumerate(self.fields)})

    def predict(self, theta, base, state0, ts, t1, factor=None):
        """Positions at ts for every flight: (F, n, 3); ``factor`` multiplies the tolerances
        (fused engine only)."""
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
                devices=1,  # inside the fit's jit/vmap: one loop, no sharding
                derivatives=self.derivatives,
                tol_factor=factor,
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

    def residuals_theta(self, theta, data, factor=None):
        base, state0, ts, obs, weight, _, t1 = data
        return ((self.predict(theta, base, state0, ts, t1, factor) - obs) * weight).reshape(-1)

    def residuals(self, z, data, factor=None):
        return self.residuals_theta(_from_z(z, self.kinds, data[5]), data, factor)

    def res_jac(self, z, data, factor=None):
        jac, r = jax.jacfwd(lambda zz: (self.residuals(zz, data, factor),) * 2, has_aux=True)(z)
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
        prev = jnp.where(k > 0, hist[jnp.maximum(k - 1, 0)], jnp.inf)
        hist = hist.at[k].set(value)
        small_grad = jnp.max(jnp.abs(grad)) < gtol
        # the same stopping rule as L-BFGS: the objective changed by less than ftol relative
        small_change = jnp.abs(prev - value) <= ftol * jnp.abs(value)
        return optax.apply_updates(z, updates), state, k + 1, hist, small_grad | small_change

    hist = jnp.full((max_iter,), jnp.nan, dtype=z0.dtype)
    z, _, k, hist, done = jax.lax.while_loop(cond, body, (z0, opt.init(z0), 0, hist, jnp.array(False)))
    return z, k, hist, done & _finite(z), None, None


def _damping(lam, nu, hold, better, rho):
    """Nielsen's update of the Levenberg-Marquardt damping (H. B. Nielsen, "Damping parameter in
    Marquardt's method", IMM-REP-1999-05): after an accepted step of gain ratio rho (actual over
    predicted decrease) lam *= max(1/3, 1 - (2 rho - 1)^3) and nu = 2; after a rejected one
    lam *= nu and nu doubles, so a run of rejections raises lam as 2, 8, 64, 1024, ... (not a
    fixed factor per rejection). ``hold``: keep both (the first evaluation, a stopped dataset)."""
    rho = jnp.where(jnp.isfinite(rho), rho, 0.0)
    up = lam * jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * jnp.clip(rho, 0.0, 1.0) - 1.0) ** 3)
    lam_new = jnp.where(better, up, lam * nu)
    nu_new = jnp.where(better, 2.0, 2.0 * nu)
    return jnp.where(hold, lam, lam_new), jnp.where(hold, nu, nu_new)


def _run_lm(problem, z0, data, max_iter, gtol, ftol, coarse=None):
    """Levenberg-Marquardt with Marquardt scaling; steps that raise the loss are rejected.

    ``coarse`` (a float > 1, or None): first iterate with the flights' tolerances times
    ``coarse`` (``problem.res_jac(z, data, factor)``, one compilation for both), and when that
    converges (to a relative decrease of ``_COARSE_FTOL``), evaluate again at the problem's own
    tolerances, with the damping reset to Gauss-Newton's, and go on from there: the far
    iterations cost a tenth of a flight at the fit's tolerance each, the answer and its
    Jacobian are the fine flights' (``BENCHMARKS.md``).

    One residual-and-Jacobian evaluation per iteration, at one call site (so one copy of the
    differentiated flight is compiled): each iteration evaluates the trial point, accepts or
    rejects it, and proposes the next. It stops when the Gauss-Newton model predicts a relative
    decrease of the objective below ``ftol``, the gradient is below ``gtol``, or the step is
    negligible. A rejected step raises the damping, which shrinks the predicted decrease, so on
    a plateau where the flights' integration noise rejects every step it stops too. Returns the
    Jacobian dr/dz at the solution for the covariance.
    """
    r_shape = jax.eval_shape(lambda z: problem.residuals(z, data), z0).shape
    n = r_shape[0]
    dt = z0.dtype
    p = z0.shape[0]

    def cond(c):
        return (c["k"] < max_iter) & ~c["done"]

    def body(c):
        if coarse is None:
            r_try, jac_try = problem.res_jac(c["z_try"], data)
        else:
            r_try, jac_try = problem.res_jac(c["z_try"], data, jnp.where(c["coarse"], coarse, 1.0))
        f_old = jnp.where(c["first"], jnp.inf, 0.5 * jnp.mean(c["r"] ** 2))
        f_new = 0.5 * jnp.mean(r_try * r_try)
        better = _finite(r_try) & _finite(jac_try) & (f_new < f_old)
        pick = lambda a, b: jnp.where(better, a, b)
        z, r, jac = pick(c["z_try"], c["z"]), pick(r_try, c["r"]), pick(jac_try, c["jac"])
        lam, nu = _damping(c["lam"], c["nu"], c["first"], better, (f_old - f_new) / c["pred"])
        f_now = jnp.where(better, f_new, f_old)
        jtj = jac.T @ jac
        g = jac.T @ r
        d = jnp.diag(jtj)
        step = -jnp.linalg.solve(jtj + lam * jnp.diag(jnp.maximum(d, 1e-12 * jnp.max(d))), g)
        pred = (-(g @ step) - 0.5 * step @ (jtj @ step)) / n  # predicted decrease of 1/2 mean r^2
        # no decrease worth a step left: the last accepted step gained less than ftol, or the
        # model predicts less (after a rejected step has raised the damping: a plateau of the
        # flights' integration noise)
        ft = jnp.where(c["coarse"], max(ftol, _COARSE_FTOL), ftol)  # the coarse flights' own floor
        small_pred = (pred <= ft * f_now) | (better & ~c["first"] & (f_old - f_new <= ft * f_old))
        small_grad = jnp.max(jnp.abs(g)) / n < gtol
        small_step = jnp.max(jnp.abs(step)) < _step_tol(z) * (1 + jnp.max(jnp.abs(z)))
        failed_start = c["first"] & ~better
        converged = small_pred | small_grad | small_step
        failed = (lam > 1e12) | failed_start | ~_finite(step)
        # converged on the coarse flights: go on from z on the fine ones (evaluated afresh)
        switch = c["coarse"] & converged & ~failed
        done = (converged & ~switch) | failed
        return dict(
            z=z,
            r=r,
            jac=jac,
            # a coarse plateau may have raised the damping: near the answer, Gauss-Newton again
            lam=jnp.where(switch, jnp.minimum(lam, 1e-3), lam),
            nu=jnp.where(switch, 2.0, nu),
            pred=jnp.maximum(pred, jnp.finfo(dt).tiny),
            k=c["k"] + 1,
            hist=c["hist"].at[c["k"]].set(f_now),
            done=done,
            ok=~failed_start & (lam <= 1e12) & _finite(z),
            z_try=jnp.where(switch, z, z + jnp.where(_finite(step), step, 0.0)),
            first=switch,
            coarse=c["coarse"] & ~switch,
        )

    init = dict(
        z=z0,
        r=jnp.zeros(n, dt),
        jac=jnp.zeros((n, p), dt),
        lam=jnp.asarray(1e-3, dt),
        nu=jnp.asarray(2.0, dt),
        pred=jnp.asarray(1.0, dt),
        k=0,
        hist=jnp.full((max_iter,), jnp.nan, dtype=dt),
        done=jnp.array(False),
        ok=jnp.array(True),
        z_try=z0,
        first=jnp.array(True),
        coarse=jnp.array(coarse is not None),
    )
    c = jax.lax.while_loop(cond, body, init)
    return c["z"], c["k"], c["hist"], c["done"] & c["ok"], c["r"], c["jac"]


def _res_jac_lanes(problem, Z, data, factor=None):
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
            devices=1,  # inside the fit's jit: one loop, no sharding
            tol_factor=None if factor is None else jnp.repeat(factor, F),  # (B,) per dataset
        ).position
        return pos.reshape((B, F) + pos.shape[1:])

    basis = jnp.eye(p, dtype=Z.dtype)[:, None, :] * jnp.ones((1, B, 1), Z.dtype)  # (p, B, p)
    pred, tang = jax.vmap(lambda v: jax.jvp(predict, (Z,), (v,)), out_axes=(None, 0))(basis)
    r = ((pred - obs) * weight).reshape(B, -1)
    jac = jnp.moveaxis(tang * weight, 0, -1).reshape(B, -1, p)
    return r, jac


def _run_lm_lanes(problem, z0, data, max_iter, gtol, ftol, coarse=None):
    """:func:`_run_lm` for B datasets at once, every dataset's flights in the same lanes.

    The same iteration, vectorised over the datasets; a dataset that has stopped keeps its
    point (its flights still fly, masked). ``coarse`` as in :func:`_run_lm`, per dataset: each
    flies its own tolerance. Returns per-dataset arrays with a leading B.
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
        factor = None if coarse is None else jnp.where(c["coarse"], coarse, 1.0)
        r_try, jac_try = _res_jac_lanes(problem, c["z_try"], data, factor)
        f_old = jnp.where(c["first"], jnp.inf, 0.5 * jnp.mean(c["r"] ** 2, axis=1))
        f_new = 0.5 * jnp.mean(r_try * r_try, axis=1)
        live = ~c["done"]
        better = live & fin(r_try, 1) & fin(jac_try, (1, 2)) & (f_new < f_old)
        z = jnp.where(better[:, None], c["z_try"], c["z"])
        r = jnp.where(better[:, None], r_try, c["r"])
        jac = jnp.where(better[:, None, None], jac_try, c["jac"])
        lam, nu = _damping(c["lam"], c["nu"], c["first"] | ~live, better, (f_old - f_new) / c["pred"])
        f_now = jnp.where(better, f_new, f_old)
        jtj = jnp.einsum("bni,bnj->bij", jac, jac)
        g = jnp.einsum("bni,bn->bi", jac, r)
        d = jnp.diagonal(jtj, axis1=1, axis2=2)
        damp = lam[:, None] * jnp.maximum(d, 1e-12 * jnp.max(d, axis=1, keepdims=True))
        A = jtj + jax.vmap(jnp.diag)(damp)
        step = -jnp.linalg.solve(A, g[..., None])[..., 0]
        pred = (-jnp.sum(g * step, 1) - 0.5 * jnp.einsum("bi,bij,bj->b", step, jtj, step)) / n
        # no decrease worth a step left: the last accepted step gained less than ftol, or the
        # model predicts less (after a rejected step has raised the damping: a plateau of the
        # flights' integration noise)
        ft = jnp.where(c["coarse"], max(ftol, _COARSE_FTOL), ftol)  # as in _run_lm
        small_pred = (pred <= ft * f_now) | (better & ~c["first"] & (f_old - f_new <= ft * f_old))
        small_grad = jnp.max(jnp.abs(g), axis=1) / n < gtol
        small_step = jnp.max(jnp.abs(step), axis=1) < _step_tol(z) * (1 + jnp.max(jnp.abs(z), axis=1))
        failed_start = c["first"] & ~better
        converged = small_pred | small_grad | small_step
        failed = (lam > 1e12) | failed_start | ~fin(step, 1)
        switch = live & c["coarse"] & converged & ~failed  # on to the fine flights, from z
        done = c["done"] | (live & ((converged & ~switch) | failed))
        ok = jnp.where(live, ~failed_start & (lam <= 1e12) & fin(z, 1), c["ok"])
        hist = c["hist"].at[:, c["k"]].set(jnp.where(live, f_now, jnp.nan))
        step = jnp.where(fin(step, 1)[:, None] & ~done[:, None] & ~switch[:, None], step, 0.0)
        return dict(
            z=z,
            r=r,
            jac=jac,
            lam=jnp.where(switch, jnp.minimum(lam, 1e-3), lam),  # as in _run_lm
            nu=jnp.where(switch, 2.0, nu),
            pred=jnp.maximum(pred, jnp.finfo(dt).tiny),
            k=c["k"] + 1,
            kb=c["kb"] + live,
            hist=hist,
            done=done,
            ok=ok,
            z_try=z + step,
            first=switch,
            coarse=c["coarse"] & ~switch,
        )

    init = dict(
        z=Z0,
        r=jnp.zeros((B, n), dt),
        jac=jnp.zeros((B, n, p), dt),
        lam=jnp.full((B,), 1e-3, dt),
        nu=jnp.full((B,), 2.0, dt),
        pred=jnp.ones((B,), dt),
        k=0,
        kb=jnp.zeros((B,), jnp.int32),
        hist=jnp.full((B, max_iter), jnp.nan, dtype=dt),
        done=jnp.zeros((B,), bool),
        ok=jnp.ones((B,), bool),
        z_try=Z0,
        first=jnp.ones((B,), bool),
        coarse=jnp.full((B,), coarse is not None),
    )
    c = jax.lax.while_loop(cond, body, init)
    return c["z"], c["kb"], c["hist"], c["done"] & c["ok"], c["r"], c["jac"]


def _run_optx_lm(problem, z0, data, max_iter, gtol, ftol):
    """optimistix's Levenberg-Marquardt on the same residuals (``optimizer="optx-lm"``).

    Kept beside :func:`_run_lm` for the measurement ``BENCHMARKS.md`` reports (flights per fit,
    wall time, estimates): optimistix's Cauchy termination uses ``rtol = atol = ftol``-derived
    step and value tolerances; the loss history has the final value only.
    """
    import optimistix as optx

    tol = max(float(ftol) ** 0.5, 1e-10)  # ftol bounds a relative decrease of r^2: sqrt for r and z
    solver = optx.LevenbergMarquardt(rtol=tol, atol=tol)

    # optimistix linearises the residuals (jax.linearize). The engine's derivative flies the
    # primal inside its group of perturbed lanes, which linearize cannot split into a known
    # primal and a linear tangent; so the residuals carry their own rule: the Jacobian from the
    # primal (jacfwd), times the tangent.
    @jax.custom_jvp
    def residuals(z, d):
        return problem.residuals(z, d)

    @residuals.defjvp
    def _(primals, tangents):
        z, d = primals
        r, jac = problem.res_jac(z, d)
        return r, jac @ tangents[0]

    sol = optx.least_squares(residuals, solver, z0, args=data, max_steps=max_iter, throw=False)
    z = sol.value
    k = sol.stats["num_steps"]
    r, jac = problem.res_jac(z, data)
    hist = jnp.full((max_iter,), jnp.nan, dtype=z0.dtype).at[jnp.maximum(k - 1, 0)].set(0.5 * jnp.mean(r * r))
    converged = (sol.result == optx.RESULTS.successful) & _finite(z)
    return z, k, hist, converged, r, jac


_RUNNERS = {"lbfgs": _run_lbfgs, "adam": _run_adam, "lm": _run_lm, "optx-lm": _run_optx_lm}


def _floor(ftol: float, z0) -> float:
    """ftol no finer than the dtype resolves (ten machine epsilons: 2.2e-15 float64, 1.2e-6 float32)."""
    return max(float(ftol), 10 * float(jnp.finfo(z0.dtype).eps))


def _step_tol(z) -> float:
    """A negligible LM step, relative to (1 + |z|): 1e-12, or ten epsilons where the dtype is coarser."""
    return max(1e-12, 10 * float(jnp.finfo(z.dtype).eps))


# the relative tolerance of the Levenberg-Marquardt fit's first iterations on the fused engine:
# KenCarp4 at 1e-4 / 1e-7 flies the paper's flight (tau 3000) in 333 steps against 3120 at
# 1e-6 / 1e-9, its final position within 4e-6 of a Dopri5 1e-12 reference (2e-3 l, far below
# any tracking noise), enough to get near the answer; at 3e-4 (1.7e-5) the coarse iterations
# wander on the integration error and the fit took 23-53 iterations instead of 23 (BENCHMARKS.md)
_COARSE_RTOL = 1e-4
# and the relative decrease of the objective below which its coarse iterations stop: finer
# gains are the fine iterations' work (on the coarse flights they chase integration error)
_COARSE_FTOL = 1e-9


def _coarse_factor(problem) -> float | None:
    """How much looser the LM fit's first iterations fly (None: not at all)."""
    if problem.engine != "fused" or problem.rtol >= _COARSE_RTOL:
        return None
    return _COARSE_RTOL / problem.rtol


def _core(problem, optimizer, max_iter, gtol, ftol, sigma_given, z0, data):
    """Pure, vmappable: optimise, then Gauss-Newton uncertainty in the physical fields."""
    ftol = _floor(ftol, z0)
    if optimizer == "lm":
        z, k, hist, converged, r, jac_z = _run_lm(problem, z0, data, max_iter, gtol, ftol, _coarse_factor(problem))
    else:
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
    ftol = _floor(ftol, z0)
    if optimizer == "lm" and problem.engine == "fused":  # every dataset's flights in one set of lanes
        coarse = _coarse_factor(problem)
        z, k, hist, converged, r, jac_z = _run_lm_lanes(problem, z0, data, max_iter, gtol, ftol, coarse)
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
    if isinstance(fit_fields, str) or not hasattr(fit_fields, "__iter__"):
        raise TypeError(f"fit: fields must be a sequence of Params field names, e.g. ('cy1',), got {fit_fields!r}")
    fit_fields = tuple(fit_fields)
    unknown = [f for f in fit_fields if f not in Params.fields()]
    if unknown or not fit_fields or len(set(fit_fields)) != len(fit_fields):
        raise ValueError(f"fit: fields must be distinct names from {list(Params.fields())}, got {list(fit_fields)}")
    for f in Params.fields():
        if np.ndim(getattr(params0, f)) != 0:
            raise ValueError(f"fit: params0.{f} must be a scalar (the fitted coefficients are shared by all flights)")
    ts = real_array("fit", "ts", ts).astype(float)
    pos = real_array("fit", "positions", positions).astype(float)
    if ts.size == 0:
        raise ValueError("fit: ts must not be empty")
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
            raise ValueError(f"fit: for {n_flights} flights every state0 field needs a leading axis of {n_flights}")
        s0 = state0
    else:
        if lead != {()}:
            raise ValueError("fit: a batched state0 needs ts and positions with a leading flights axis")
        s0 = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], state0)
        ts, pos = ts[None], pos[None]
    if sigma is None:
        weight = np.ones_like(pos)
    else:
        sig = real_array("fit", "sigma", sigma).astype(float)
        try:
            sig = np.broadcast_to(sig, pos.shape)
        except ValueError:
            raise ValueError(f"fit: sigma of shape {sig.shape} does not broadcast to positions {pos.shape}") from None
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
            params0,
            s0,
            t1,
            model=model,
            method=method,
            rtol=rtol,
            atol=atol,
            max_steps=max_steps,
            lanes=8,
            devices=1,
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


def _refuse_bad_start(params0, s0, t1, model, rtol, atol, max_steps, engine="fused", method="kencarp4"):
    """What :func:`_check_start`'s flight would refuse before flying (simulate_fast's argument
    checks, a launch on the ground), for a start that is checked lazily: bad input fails as
    early as before, and nothing flies."""
    from ._fused import _check

    _check(params0, s0, t1, 0.0, method, rtol, atol, 8, 1, max_steps, model, "clip", 0.0)
    x1 = np.asarray(s0.X1)
    if np.any(x1 <= 0):
        raise ValueError(f"fit: State.X1 must be > 0 (the launch height), got {x1.min():g}: it starts on the ground")


def _build_problem(
    params0, fit_fields, model, rtol, atol, max_steps, engine="fused", method="kencarp4", derivatives="ind"
):
    theta0 = jnp.asarray([float(np.asarray(getattr(params0, f))) for f in fit_fields])
    problem = _Problem(
        fit_fields, _kinds(params0, fit_fields), model, rtol, atol, max_steps, engine, method, derivatives
    )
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
    fields: Sequence[str] | None = None,
    model="averaged",
    sigma=None,
    optimizer: str = "lm",
    max_iter: int = 100,
    gtol: float = 1e-10,
    ftol: float = 1e-12,
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int | None = None,
    engine: str = "fused",
    method: str | None = None,
    integrator: Integrator | None = None,
    fit: Sequence[str] | None = None,
) -> FitResult:
    """Fit Params fields to observed centre-of-mass positions (see the module docstring).

    With a case in place of ``params0`` (a :class:`jaxboom.Case`, a case name or a path) it
    fits a **tracked flight in metres** instead: ``fit(case, throw, t_s, xyz_m, fields=...)`` is
    :func:`jaxboom.fit_track` (``state0`` is the first-guess :class:`jaxboom.Throw`, or None for
    the case's; ``fields`` default :data:`jaxboom._track.TRACK_FIELDS`: the release, its
    position and time offsets, ``cl_scale`` and ``cd_scale``), and returns a
    :class:`jaxboom.TrackFit`.

    Minimises 1/2 mean(r^2), r = (X(t; theta) - y) / sigma over the fitted fields theta, X the
    flown centre of mass (units of l) at the observation times. Positive fields are fitted in
    log, ``eps`` in logit, so the constraints hold. The standard errors are Gauss-Newton's at
    the optimum, Cov = s^2 (J^T J)^-1 (s^2 = 1 with ``sigma`` given, else RSS / (N - p)).

    Args:
        params0: starting point (and the values of the fields that are not fitted).
        state0: initial state of the flight; with a leading axis of F for F flights that
            share the fitted fields (``ts`` and ``positions`` then have a leading axis F too).
        ts: observation times (n,) or (F, n), dimensionless tau >= 0, within the flight.
        positions: observed (X1, Y1, Z1), shape ts.shape + (3,).
        fields: names of the fitted :class:`Params` fields (default cx0, cx1, cy1; ``fit=`` is
            the deprecated old name of this argument: it still works, with a
            ``DeprecationWarning``).
        model: any :func:`jaxboom.simulate` model.
        sigma: position noise (scalar or broadcastable to ``positions``); estimated from the
            residuals when None.
        optimizer: ``"lm"`` (Levenberg-Marquardt on the forward Jacobian, the default: the fewest
            flights per fit), ``"lbfgs"`` (optax L-BFGS + zoom line search), ``"adam"`` (optax)
            or ``"optx-lm"`` (optimistix's Levenberg-Marquardt on the same residuals).
        max_iter: iteration limit.
        gtol: stop when max |grad| < gtol.
        ftol: stop when the relative decrease of the objective is below ftol (floored at ten
            machine epsilons of the dtype: 1.2e-6 in float32, where the default cannot be met).
        rtol: the flights' relative tolerance; the flights' integration defaults as
            everywhere (1e-6, 1e-9, 200,000 steps, KenCarp4 in float64;
            :class:`jaxboom.Integrator`). With ``optimizer="lm"`` on the fused engine the
            first iterations fly at ``rtol=1e-4`` and ``atol`` scaled alike (a tenth of the
            steps; the paper's flight within 4e-6 of a tight reference) and, once they have
            converged, the fit goes on at these tolerances to its answer, so the estimates and
            their Jacobian are those of ``rtol`` (``BENCHMARKS.md``). A looser ``rtol`` than
            1e-4 skips the coarse iterations.
        atol: the flights' absolute tolerance (default 1e-9 in float64).
        max_steps: the flights' step limit (default 200,000).
        method: the engine's method (default ``"kencarp4"``; see :func:`jaxboom.simulate_fast`).
        integrator: ``rtol``, ``atol``, ``max_steps`` and ``method`` as one
            :class:`jaxboom.Integrator` (not both).
        engine: ``"fused"`` (:func:`jaxboom.simulate_fast`, the default) or ``"diffrax"``
            (:func:`jaxboom.simulate` with ``diffrax.ForwardMode``, the reference).
        fit: deprecated name of ``fields`` (a ``DeprecationWarning``).

    Returns:
        a :class:`FitResult`: the fitted :class:`Params`, standard errors, covariance and
        correlation of the fitted fields, the loss and a plain-language message.

    Raises:
        ValueError: unknown fields, engine, method or optimizer, mismatched shapes,
            non-finite observations, observation times outside the flight, or a starting
            point where the flight fails.

    Example:
        >>> import numpy as np, jaxboom as jb
        >>> P, S = jb.Params.paper(), jb.State.paper()
        >>> ts = np.linspace(0.0, 10.0, 5)   # a short flight, for the example
        >>> obs = jb.synthetic_observations(P, S, ts, noise=0.01, seed=1)
        >>> res = jb.fit(P.replace(cy1=4.5), S, ts, obs, fields=("cy1",))
        >>> bool(res.converged), round(float(res.params.cy1), 2), round(float(res.stderr["cy1"]), 2)
        (True, 4.96, 0.08)
    """
    from ._cases import CASES, Case

    named = isinstance(params0, str) and (params0 in CASES or params0.endswith(".toml"))
    if isinstance(params0, (Case, pathlib.Path)) or named:  # a tracked flight in metres (issue 13)
        from ._track import TRACK_FIELDS, fit_track

        for name, v, default in (
            ("optimizer", optimizer, "lm"),
            ("model", model, "averaged"),
            ("engine", engine, "fused"),
            ("method", method, None),
            ("max_steps", max_steps, None),
            ("fit", fit, None),
        ):
            if v != default:
                raise ValueError(
                    f"fit: {name}= applies to Params fits; a tracked-flight fit (a case) takes "
                    "fields, sigma, max_iter, gtol, ftol, rtol, atol and integrator"
                )
        kw = dict(
            throw=state0,
            sigma=sigma,
            max_iter=max_iter,
            rtol=rtol,
            atol=atol,
            integrator=integrator,
        )
        kw |= {} if gtol == 1e-10 else dict(gtol=gtol)  # fit_track's own defaults unless given
        kw |= {} if ftol == 1e-12 else dict(ftol=ftol)
        return fit_track(params0, ts, positions, fields=TRACK_FIELDS if fields is None else fields, **kw)
    if fields is None and fit is None:
        fields = ("cx0", "cx1", "cy1")
    opts = _options("fit", locals())
    return _setup_and_run("fit", params0, state0, ts, positions, None, opts)


def _options(who: str, args: dict) -> _FitOptions:
    """The :class:`_FitOptions` of a :func:`fit`/:func:`fit_batch` call (its ``locals()``)."""
    fields = args["fields"]
    if args["fit"] is not None:
        given_fields = fields is not None and not (
            isinstance(fields, (tuple, list)) and tuple(fields) == ("cx0", "cx1", "cy1")
        )
        if given_fields:  # fields= differs from its default: both were given
            raise ValueError(f"{who}: give the fitted fields as fields= only (fit= is its deprecated old name)")
        warnings.warn(
            f"{who}(fit=...) is deprecated: the argument is now called fields= (fit= shadowed the function)",
            DeprecationWarning,
            stacklevel=3,
        )
        fields = args["fit"]
    engine = args["engine"]
    integ = resolve_integrator(
        who,
        args["integrator"],
        loose={k: args[k] for k in ("method", "rtol", "atol", "max_steps")},
        default_method="kencarp4",
    )
    return _FitOptions(
        fields,
        args["model"],
        args["sigma"],
        args["optimizer"],
        args["max_iter"],
        args["gtol"],
        args["ftol"],
        integ.rtol,
        integ.atol,
        integ.max_steps,
        engine,
        integ.method,
    )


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
    check_count(name, "max_iter", o.max_iter)
    check_scalar(name, "gtol", o.gtol, lo=0.0, lo_open=False)
    check_scalar(name, "ftol", o.ftol, lo=0.0, lo_open=False)
    fields, s0, ts_a, pos, weight, t1, _ = _prepare(params0, state0, ts, positions, o.fields, o.sigma, o.model)
    if batch is not None and not np.all(np.isfinite(batch)):
        raise ValueError(f"{name}: observed positions must be finite")
    sim = (o.model, o.rtol, o.atol, o.max_steps, o.engine, o.method)
    # The starting flight must cover every observation (_check_start, a flight of its own, with
    # its own compilation: 3.3 s of a first fit's 11.2 s, measured). Levenberg-Marquardt flies
    # the start first and stops there, not converged, when its residuals are not finite (the
    # saves past a flight's end are inf), so for it the check runs only after a fit that did
    # not converge, to say why; a bad start still raises the same error.
    lazy = o.optimizer == "lm" and o.engine == "fused"
    if lazy:
        _refuse_bad_start(params0, s0, t1, *sim)
    else:
        _check_start(params0, s0, ts_a, t1, *sim)
    problem, theta0 = _build_problem(params0, fields, *sim)
    z0 = _to_z(theta0, problem.kinds, theta0)
    obs = jnp.asarray(pos) if batch is None else jnp.asarray(batch.reshape((batch.shape[0],) + pos.shape))
    data = (_numeric(params0), s0, jnp.asarray(ts_a), obs, jnp.asarray(weight), theta0, jnp.asarray(t1))
    core = _core_jit if batch is None else _core_batch_jit
    out = jax.device_get(core(problem, o.optimizer, o.max_iter, o.gtol, o.ftol, o.sigma is not None, z0, data))
    if lazy and not np.all(out["converged"]):
        _check_start(params0, s0, ts_a, t1, *sim)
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
    fields: Sequence[str] = ("cx0", "cx1", "cy1"),
    model="averaged",
    sigma=None,
    optimizer: str = "lm",
    max_iter: int = 50,
    gtol: float = 1e-10,
    ftol: float = 1e-12,
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int | None = None,
    engine: str = "fused",
    method: str | None = None,
    integrator: Integrator | None = None,
    fit: Sequence[str] | None = None,
) -> FitResult:
    """Independent fits of B datasets in one compiled, vmapped call (bootstrap studies).

    ``positions`` has shape (B,) + ts.shape + (3,); ``ts`` and ``state0`` are shared by the
    datasets (as in :func:`fit`). The result's arrays have a leading axis B; ``message`` is a
    list. Default optimiser: Levenberg-Marquardt (fewest simulations per fit).

    Args:
        params0: the starting point, shared by the datasets.
        state0: the launch, shared.
        ts: observation times, shared, as in :func:`fit`.
        positions: the datasets, shape (B,) + ts.shape + (3,).
        fields: the fitted fields, as in :func:`fit`.
        model: as in :func:`fit`.
        sigma: as in :func:`fit` (shared).
        optimizer: as in :func:`fit`.
        max_iter: iteration limit per fit (default 50).
        gtol: as in :func:`fit`.
        ftol: as in :func:`fit`.
        rtol: as in :func:`fit`.
        atol: as in :func:`fit`.
        max_steps: as in :func:`fit`.
        engine: as in :func:`fit`.
        method: as in :func:`fit`.
        integrator: as in :func:`fit`.
        fit: deprecated name of ``fields``.

    Returns:
        FitResult: with a leading axis B on ``params`` fields, ``stderr`` values, ``loss``,
        ``n_steps``, ``converged``, ...; ``message`` a list of B strings.

    Raises:
        ValueError: ``positions`` without a leading dataset axis, or anything :func:`fit`
            rejects.

    Example:
        >>> P, S = jb.Params.paper(), jb.State.paper()
        >>> ts = np.linspace(0.0, 10.0, 5)
        >>> obs = np.stack([jb.synthetic_observations(P, S, ts, noise=0.01, seed=k) for k in (1, 2)])
        >>> res = jb.fit_batch(P.replace(cy1=4.5), S, ts, obs, fields=("cy1",))
        >>> print(np.round(res.params.cy1, 2))   # one estimate per dataset
        [4.96 4.99]
        >>> np.asarray(res.converged).tolist()
        [True, True]
    """
    pos_b = real_array("fit_batch", "positions", positions).astype(float)
    if pos_b.ndim < 3:
        raise ValueError(f"fit_batch: positions must have a leading dataset axis, got shape {pos_b.shape}")
    opts = _options("fit_batch", locals())
    return _setup_and_run("fit_batch", params0, state0, ts, pos_b[0], pos_b, opts)


def synthetic_observations(params: Params, state0: State, ts, *, noise: float = 0.0, seed: int = 0, model="averaged"):
    """Observed positions (n, 3) of a flight, with Gaussian noise of std ``noise`` per coordinate.

    Generated with Dopri8 at rtol 1e-12, atol 1e-13 (float64; 2.4e-6 and 2.4e-7, twenty machine
    epsilons, in float32), much tighter than :func:`fit` uses, so
    a fit is not flattered by sharing the solver's error ("inverse crime"):
    y_i = X(t_i) + noise * N(0, 1), per coordinate.

    Args:
        params: the true :class:`~jaxboom.Params` (one set, not batched).
        state0: the launch :class:`~jaxboom.State`.
        ts: observation times, a non-empty 1-D array (tau); the flight runs to ``max(ts)``.
        noise: standard deviation of the noise, in units of l (>= 0).
        seed: seed of the numpy random generator (the same seed gives the same noise).
        model: the model name or object, as in :func:`~jaxboom.simulate`.

    Returns:
        numpy.ndarray: positions (X1, Y1, Z1) at ``ts``, shape ``(n, 3)``, units of l.

    Raises:
        ValueError: ``ts`` empty or not 1-D, ``noise`` negative or not finite, or a flight
            that ends (e.g. at the ground) before ``max(ts)``.

    Example:
        >>> obs = jb.synthetic_observations(jb.Params.paper(), jb.State.paper(), np.linspace(0.0, 10.0, 5))
        >>> print(obs[-1].round(3))   # noise=0: the exact flight
        [20.235  9.958  0.412]
    """
    ts = real_array("synthetic_observations", "ts", ts).astype(float)
    if ts.ndim != 1 or ts.size == 0:
        raise ValueError(f"synthetic_observations: ts must be a non-empty 1-D array, got shape {ts.shape}")
    if not np.all(np.isfinite(ts)) or np.any(ts < 0) or np.any(np.diff(ts) < 0) or not ts.max() > 0:
        raise ValueError(f"synthetic_observations: ts must be finite, >= 0, non-decreasing and reach past 0, got {ts}")
    check_scalar("synthetic_observations", "noise", noise, lo=0.0, lo_open=False)
    check_count("synthetic_observations", "seed", seed, lo=0)
    # as tight as the dtype allows: 1e-12 in float64, 20 eps (2.4e-6) in float32
    ref_rtol = max(1e-12, 20 * float(np.finfo(float_dtype()).eps))
    tr = simulate(
        params,
        state0,
        float(ts.max()),
        ts=ts,
        model=model,
        rtol=ref_rtol,
        atol=0.1 * ref_rtol,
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

    Args:
        path: the CSV file; a header row names the columns (t in units of l / V0,
            positions in units of l).

    Returns:
        tuple: ``(ts, positions)``, numpy arrays of shapes ``(n,)`` and ``(n, 3)``, ready for
        :func:`fit`.

    Raises:
        ValueError: a missing or repeated column, no rows, a cell that is not a number, a
            non-finite value, rows not sorted by t, or a file that is not text.
        FileNotFoundError: no such file.

    Example:
        >>> import pathlib, tempfile
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "obs.csv"
        >>> _ = path.write_text("t,X1,Y1,Z1\\n0,20,0,0\\n5,20.07,4.99,0.13\\n")
        >>> ts, pos = jb.load_observations(path)
        >>> ts.tolist(), pos.shape
        ([0.0, 5.0], (2, 3))
    """
    check_path("load_observations", "path", path)
    path = pathlib.Path(path)
    need = ("t", "X1", "Y1", "Z1")
    rows, lines = [], []
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            names = reader.fieldnames
            if names is None or any(c not in names for c in need):
                raise ValueError(f"{path}: needs columns {need}, has {names}")
            twice = sorted({c for c in need if names.count(c) > 1})
            if twice:
                raise ValueError(f"{path}: column(s) {twice} appear more than once")
            for r in reader:
                try:
                    rows.append([float(r[c]) for c in need])
                except (TypeError, ValueError):
                    got = [r.get(c) for c in need]
                    where = f"{path}, line {reader.line_num}"
                    raise ValueError(f"{where}: t, X1, Y1, Z1 must be numbers, got {got}") from None
                lines.append(reader.line_num)
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text CSV file ({exc.reason})") from None
    if not rows:
        raise ValueError(f"{path}: no observations")
    data = np.asarray(rows)
    if not np.all(np.isfinite(data)):
        i = int(np.argwhere(~np.isfinite(data))[0, 0])
        raise ValueError(f"{path}, line {lines[i]}: non-finite values {rows[i]}")
    if np.any(np.diff(data[:, 0]) < 0):
        i = int(np.argmax(np.diff(data[:, 0]) < 0)) + 1
        raise ValueError(f"{path}, line {lines[i]}: rows must be sorted by t (t = {data[i, 0]} after {data[i - 1, 0]})")
    return data[:, 0], data[:, 1:]
