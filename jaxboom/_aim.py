"""Aim: the release that brings a boomerang back to the catch point (issue 13).

Hubbard & Moore (Sports Engineering, 2014) solved for the release conditions that return Hess's
boomerang exactly to the thrower; :func:`aim` does the same for any body model
(:class:`jaxboom.models.BladeElement`) by gradients through the whole flight.

The residual is the horizontal catch point (m, world axes) minus the target: the position where
the flight comes *down* through ``catch_height`` after its farthest point, linear between dense
saves (``save_dt``), so the crossing's time and position are differentiable in the release.
The free release variables move inside their bounds through a smooth map
``x = lo + (hi - lo) (1 - cos(pi s)) / 2`` of an unbounded s (periodic, so the solver can never
leave the box), and optimistix's Levenberg-Marquardt solves in s with forward-mode Jacobians.

The tolerance table is the Jacobian of the catch point at the solution in natural units: metres
of catch-point movement per 1 m/s of speed, 1 rev/s of spin and 1 degree of each angle.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._body import Throw
from ._checks import check_count, check_scalar, real_array
from ._options import Integrator, resolve_integrator

__all__ = ["aim", "AimResult", "AIM_VARIABLES", "catch_point"]

#: release variables :func:`aim` may move, their units and default bounds
AIM_VARIABLES = {
    "speed": ("m/s", (10.0, 35.0)),
    "spin": ("rev/s", (4.0, 25.0)),
    "layover": ("deg", (0.0, 85.0)),
    "elevation": ("deg", (-10.0, 30.0)),
    "direction": ("deg", (-180.0, 180.0)),
    "disc_angle": ("deg", (-30.0, 30.0)),
}


class AimResult(NamedTuple):
    """What :func:`aim` found.

    - ``throw``: the aimed :class:`jaxboom.Throw` (the closest found when not converged);
    - ``residual_m``: catch point minus target (x, y), m; ``error_m``: its length;
      ``returned``: whether the flight comes down through catch height at all;
    - ``converged``: the error is below ``tol`` (and the flight returned);
    - ``iterations``; ``message``: plain words;
    - ``tolerance``: {variable: (dx, dy, |d|)}, metres of catch-point movement per unit
      (m/s, rev/s or degree) at the solution; ``jacobian`` (2, k) the same numbers;
    - ``first_guess``: the throw aim started from.

    Attributes:
        throw: the aimed :class:`jaxboom.Throw`.
        residual_m: catch point minus target (x, y), m.
        error_m: |residual_m|, m.
        returned: whether the flight comes down through catch height after its far point.
        converged: ``error_m < tol`` and returned.
        iterations: Levenberg-Marquardt steps taken.
        message: plain words.
        tolerance: {variable: (dx, dy, |d|)}, m per m/s, rev/s or degree.
        jacobian: (2, k), d(catch point)/d(free variables) in those units.
        first_guess: the throw aim started from.

    Example:
        >>> case = jb.load_case("quad", n_elements=4, inflow_iterations=2)   # coarse quadrature, for speed
        >>> guess = case.throw.replace(speed=float(case.throw.speed) * 1.03)  # 3% too fast
        >>> res = jb.aim(case.model, guess, free=("speed", "layover"), t_max=case.t_max, max_iter=10)
        >>> res.returned, res.converged, res.first_guess == guess
        (True, True, True)
        >>> res.jacobian.shape   # d(catch x, catch y) / d(speed, layover)
        (2, 2)
    """

    throw: Throw
    residual_m: np.ndarray
    error_m: float
    returned: bool
    converged: bool
    iterations: int
    message: str
    tolerance: dict
    jacobian: np.ndarray
    first_guess: Throw


def catch_point(t, position, reached, catch_height: float = 1.5):
    """(xy (2,), t_catch, found) of the last downward crossing of catch height after the far point.

    ``t`` (n,), ``position`` (n, 3), ``reached`` (n,) bool: dense saves of one flight. Linear
    between the two saves around the crossing, so the result is differentiable in the saved
    states. When the flight never comes down through catch height, the point returned is the
    closest approach after the far point (``found`` False), still a smooth function of the flight.
    """
    p = jnp.where(reached[:, None], position, position[0])
    idx = jnp.arange(p.shape[0])
    horiz = jnp.where(reached, jnp.hypot(p[:, 0], p[:, 1]), -1.0)
    i_far = jnp.argmax(horiz)
    z = p[:, 2] - catch_height
    down = (z[:-1] >= 0) & (z[1:] < 0) & (idx[:-1] >= i_far) & reached[1:]
    i = jnp.max(jnp.where(down, idx[:-1], -1))
    found = i >= 0
    i = jnp.maximum(i, 0)
    dz = z[i] - z[i + 1]
    s = z[i] / jnp.where(found, dz, 1.0)
    pc = p[i] + s * (p[i + 1] - p[i])
    tc = t[i] + s * (t[i + 1] - t[i])
    d = jnp.where(reached & (idx >= i_far), jnp.linalg.norm(p - p[0], axis=-1), jnp.inf)
    j = jnp.argmin(d)
    xy = jnp.where(found, pc[:2], p[j, :2])
    return xy, jnp.where(found, tc, t[j]), found


def box_x(lo, hi, s):
    """The bounded map x = lo + (hi - lo)(1 - cos(pi s)) / 2 of an unbounded s (shared with design)."""
    return lo + (hi - lo) * 0.5 * (1 - jnp.cos(math.pi * s))


def box_s(x0, lo, hi) -> np.ndarray:
    """An s that :func:`box_x` maps to ``x0`` (kept 1e-6 of the box inside its ends)."""
    frac = np.clip((np.asarray(x0) - np.asarray(lo)) / np.asarray(hi - lo), 1e-6, 1 - 1e-6)
    return np.arccos(1 - 2 * frac) / math.pi


def resolve_bounds(who: str, names: tuple, bounds, start: dict, defaults: dict) -> dict:
    """{name: (lo, hi)} for the free ``names``: ``bounds`` where given, else ``defaults``.

    Each pair must be finite with lo < hi and contain the start value ``start[name]``; a bound
    for a name that is not free is refused. Shared by :func:`aim` and :func:`jaxboom.design`.
    """
    if bounds is not None and not isinstance(bounds, dict):
        raise TypeError(f"{who}: bounds must be a dict {{variable: (lo, hi)}}, got {type(bounds).__name__}")
    bounds = dict(bounds or {})
    for k in bounds:
        if k not in names:
            raise ValueError(f"{who}: bounds given for {k!r}, which is not free ({names})")
    out = {}
    for k in names:
        pair = bounds.get(k, defaults[k])
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"{who}: bounds for {k} must be a pair (lo, hi) of numbers, got {pair!r}") from None
        x0 = float(start[k])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"{who}: bounds for {k} must be finite with lo < hi, got ({lo}, {hi})")
        if not lo <= x0 <= hi:
            what = "first guess" if who == "aim" else "starting"
            raise ValueError(f"{who}: the {what} {k} = {x0} lies outside its bounds ({lo}, {hi})")
        out[k] = (lo, hi)
    return out


def check_free_names(who: str, free, allowed, what: str = "release variable") -> tuple:
    """``free`` as a tuple of distinct names from ``allowed`` (at least one); shared with design."""
    allowed = list(allowed)
    if isinstance(free, str) or not isinstance(free, (tuple, list)):
        raise TypeError(f"{who}: free must be a tuple of names from {allowed}, got {free!r}")
    free = tuple(free)
    if not free:
        raise ValueError(f"{who}: free must name at least one {what}")
    for k in free:
        if not isinstance(k, str) or k not in allowed:
            raise ValueError(f"{who}: free names {k!r}, not a {what}; choose from {allowed}")
    if len(set(free)) != len(free):
        raise ValueError(f"{who}: free names a {what} twice: {free}")
    return free


def _check_free(free, bounds, throw):
    free = check_free_names("aim", free, AIM_VARIABLES)
    start = {k: getattr(throw, k) for k in free}
    return free, resolve_bounds("aim", free, bounds, start, {k: AIM_VARIABLES[k][1] for k in free})


def aim(
    model,
    throw: Throw,
    *,
    free=("speed", "spin", "layover"),
    bounds: dict | None = None,
    catch=(0.0, 0.0),
    catch_height: float = 1.5,
    t_max: float = 8.0,
    tol: float = 0.05,
    max_iter: int = 40,
    rtol: float | None = None,
    save_dt: float = 0.01,
    wind=None,
    atol: float | None = None,
    integrator: Integrator | None = None,
) -> AimResult:
    """The release that brings ``model``'s boomerang back to ``catch`` at catch height.

    Args:
        model: a body model (:class:`jaxboom.models.BladeElement`; a :class:`jaxboom.Case`'s
            ``model``).
        throw: the first guess (:class:`jaxboom.Throw`, scalar fields).
        free: the release variables that may move (names of :data:`AIM_VARIABLES`); the others
            stay as in ``throw``.
        bounds: {variable: (lo, hi)} in m/s, rev/s or degrees (defaults in :data:`AIM_VARIABLES`).
        catch: the catch point (x, y), m, world axes (the thrower is at the origin).
        catch_height: the height of the catch, m.
        t_max: s, the longest flight.
        tol: catch error (m) that counts as converged.
        max_iter: Levenberg-Marquardt steps.
        rtol: the flights' relative tolerance (default as in :func:`jaxboom.fly`: 1e-6 in
            float64).
        atol: the flights' absolute tolerance (default 1e-6 in float64).
        integrator: the flights' method, tolerances and step limit as one
            :class:`jaxboom.Integrator` (instead of ``rtol``/``atol``; not both).
        save_dt: s between the dense saves the crossing is interpolated from.
        wind: steady wind (m/s, world axes), (3,).

    The residual is the horizontal catch point minus ``catch``: where the flight comes down
    through ``catch_height`` after its farthest point (linear between the saves, so it is
    differentiable in the release). The free variables move inside their bounds through
    x = lo + (hi - lo) (1 - cos(pi s)) / 2 of an unbounded s, and optimistix's
    Levenberg-Marquardt solves in s with forward-mode Jacobians through the flight.

    Returns:
        An :class:`AimResult`. It never raises for a throw that does not come back: ``returned``
        and ``message`` say so, and ``throw`` is the closest found.

    Raises:
        TypeError: ``model`` not a body model, ``throw`` not a :class:`jaxboom.Throw`, or
            ``free``/``bounds`` of the wrong type.
        ValueError: an unknown, repeated or missing free variable; bounds that are not
            finite pairs with lo < hi, or that exclude the first guess; a batched throw; a
            non-positive ``t_max``, ``save_dt`` or ``tol``, or ``max_iter < 1``; a bad
            ``catch`` or ``wind``; or a throw out of range.

    Example:
        >>> case = jb.load_case("quad", n_elements=4, inflow_iterations=2)   # coarse quadrature, for speed
        >>> guess = case.throw.replace(speed=float(case.throw.speed) * 1.03)  # 3% too fast
        >>> res = jb.aim(case.model, guess, free=("speed", "layover"), t_max=case.t_max, max_iter=10)
        >>> res.converged, res.error_m < 0.05
        (True, True)
        >>> sorted(res.tolerance)   # (dx, dy, |d|): metres of catch movement per m/s and per degree
        ['layover', 'speed']

        (This example runs in ``tests/test_aim.py``, after the test's own aim of the same
        boomerang, whose compilation it reuses.)
    """
    if not hasattr(model, "rates"):
        raise TypeError(f"aim: model must be a body model (e.g. a Case's model), got {type(model).__name__}")
    from ._body import check_throw_geometry

    opts = resolve_integrator("aim", integrator, loose=dict(rtol=rtol, atol=atol), units="si", default_method="dopri5")
    if not isinstance(throw, Throw):
        raise TypeError(f"aim: throw must be a jaxboom.Throw (the first guess), got {type(throw).__name__}")
    throw = throw.validate()
    batched = [k for k in Throw._fields if np.ndim(getattr(throw, k)) != 0]
    if batched:
        raise ValueError(f"aim: throw must be one release (scalar fields), got batched fields {batched}")
    check_throw_geometry(throw)
    free, box = _check_free(free, bounds, throw)
    for name, v in (("t_max", t_max), ("save_dt", save_dt), ("tol", tol)):
        check_scalar("aim", name, v, lo=0.0)
    check_scalar("aim", "catch_height", catch_height)
    max_iter = check_count("aim", "max_iter", max_iter)
    if float(t_max) / float(save_dt) > 1e6:
        raise ValueError(f"aim: save_dt must be >= t_max / 1e6 = {float(t_max) / 1e6:g} s (at most 1e6 saves)")
    c = real_array("aim", "catch", catch)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"aim: catch must be the catch point (x, y) in m, 2 finite numbers, got {catch!r}")
    if wind is not None:
        w = real_array("aim", "wind", wind)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ValueError(f"aim: wind must be 3 finite numbers (m/s, world axes), got {wind!r}")
    target = jnp.asarray(catch, float).reshape(2)
    ts = jnp.linspace(0.0, t_max, int(round(t_max / save_dt)) + 1)
    lo = jnp.asarray([box[k][0] for k in free])
    hi = jnp.asarray([box[k][1] for k in free])

    x0 = np.array([float(getattr(throw, k)) for k in free])
    s0 = jnp.asarray(box_s(x0, lo, hi))
    prob = _Problem(
        model=model,
        throw=Throw(*(jnp.asarray(v, float) for v in throw)),
        lo=lo,
        hi=hi,
        target=target,
        ts=ts,
        wind=None if wind is None else jnp.asarray(wind, float),
        free=free,
        t_max=float(t_max),
        integrator=opts,
        catch_height=float(catch_height),
    )
    s_end, n_steps = _solve(prob, s0, int(max_iter), float(0.2 * tol))
    x = prob.to_x(s_end)
    (xy, (tc, found)), jac = _catch_and_jac(prob, x)
    r = np.asarray(xy - target)
    err = float(np.linalg.norm(r))
    found = bool(found)
    conv = found and err < tol
    names = dict(zip(free, np.asarray(x), strict=True))
    aimed = throw.replace(**{k: float(v) for k, v in names.items()}).validate()
    J = np.asarray(jac)
    table = {k: (float(J[0, i]), float(J[1, i]), float(np.hypot(J[0, i], J[1, i]))) for i, k in enumerate(free)}
    at_bound = [k for k in free if min(names[k] - box[k][0], box[k][1] - names[k]) < 1e-3 * (box[k][1] - box[k][0])]
    if conv:
        msg = f"comes back to {err:.3f} m of the catch point at {float(tc):.2f} s"
    elif not found:
        msg = (
            "no throw found within the bounds comes down through catch height after its far point;"
            " the closest is returned"
        )
    else:
        msg = f"closest catch found is {err:.2f} m from the catch point (tolerance {tol} m)"
        if at_bound:
            msg += f"; {', '.join(at_bound)} at a bound: widen it"
    return AimResult(aimed, r, err, found, conv, int(n_steps), msg, table, J, throw)


class _Problem(eqx.Module):
    """One aiming problem as a pytree, so that repeated solves of one shape reuse their compilation."""

    model: object
    throw: Throw
    lo: jax.Array
    hi: jax.Array
    target: jax.Array
    ts: jax.Array
    wind: jax.Array | None
    free: tuple = eqx.field(static=True)
    t_max: float = eqx.field(static=True)
    integrator: Integrator = eqx.field(static=True)
    catch_height: float = eqx.field(static=True)

    def to_x(self, s):
        return box_x(self.lo, self.hi, s)

    def catch(self, x):
        from ._fly import fly

        th = self.throw.replace(**{k: x[i] for i, k in enumerate(self.free)})
        f = fly(self.model, th, self.t_max, ts=self.ts, wind=self.wind, integrator=self.integrator, devices=1)
        xy, tc, found = catch_point(f.t, f.position, f.reached, self.catch_height)
        return xy, (tc, found)


def _residual(s, prob: _Problem):
    xy, aux = prob.catch(prob.to_x(s))
    return xy - prob.target, aux


@eqx.filter_jit
def _solve(prob: _Problem, s0, max_iter: int, atol: float):
    import optimistix as optx

    solver = optx.LevenbergMarquardt(rtol=1e-8, atol=atol)
    sol = optx.least_squares(_residual, solver, s0, args=prob, has_aux=True, max_steps=max_iter, throw=False)
    return sol.value, sol.stats["num_steps"]


@eqx.filter_jit
def _catch_and_jac(prob: _Problem, x):
    """The catch point and its forward-mode Jacobian in x (one pass, len(x) tangents)."""
    jac, out = jax.jacfwd(lambda x_: (lambda o: (o[0], o))(prob.catch(x_)), has_aux=True)(x)
    return out, jac
