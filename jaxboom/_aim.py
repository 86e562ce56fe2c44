"""Aim: the release that brings a boomerang back to the catch point (issue 13).

Hubbard & Moore (Sports Engineering, 2014) solved for the release conditions that return Hess's
boomerang exactly to the thrower; :func:`aim` does the same for any body model
(:class:`jaxboom.models.BladeElement`) by gradients through the whole flight.

The catch point (m, world axes) is where the flight comes *down* through ``catch_height`` after
its farthest point, on the cubic Hermite interpolant of the dense saves (``save_dt``; positions
and velocities), so the crossing's time and position are differentiable in the release
(:func:`catch_point`). Which crossing that is can jump as the
release changes, so the solver does not work on it: it works on the flight's nearest approach to
the catch point on the way back (:func:`closest_approach`, a 3-vector whose length is a
continuous function of the release, zero exactly when the flight passes through the catch
point), and stops when the crossing lies within ``0.2 tol`` of the catch point.
The free release variables move inside their bounds through a smooth map
``x = lo + (hi - lo) (1 - cos(pi s)) / 2`` of an unbounded s (periodic, so the solver can never
leave the box). The solver is Levenberg-Marquardt, host-side, one jitted flight with its
forward-mode Jacobian per trial point: a single compilation, shared with the tolerance table.
(optimistix's Levenberg-Marquardt, used before, compiled the flight a second time inside its
loop; that compilation took 174-188 s and once aborted a CI worker. ``docs/aim_and_design.md``
gives the measurements.)

The tolerance table is the Jacobian of the catch point at the solution in natural units: metres
of catch-point movement per 1 m/s of speed, 1 rev/s of spin and 1 degree of each angle.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._body import Throw
from ._checks import check_count, check_scalar, real_array
from ._compile import compile_together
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
    - ``iterations``: flights the solve flew; ``message``: plain words;
    - ``tolerance``: {variable: (dx, dy, |d|)}, metres of catch-point movement per unit
      (m/s, rev/s or degree) at the solution, for the free variables (or all six with
      ``table="all"``); ``jacobian`` (2, k) the same numbers, columns in the table's order;
    - ``first_guess``: the throw aim started from; ``scanned``: throws flown around it first.

    Attributes:
        throw: the aimed :class:`jaxboom.Throw`.
        residual_m: catch point minus target (x, y), m.
        error_m: |residual_m|, m.
        returned: whether the flight comes down through catch height after its far point.
        converged: ``error_m < tol`` and returned.
        iterations: flights the Levenberg-Marquardt solve flew (trial points, rejected ones included).
        message: plain words.
        tolerance: {variable: (dx, dy, |d|)}, m per m/s, rev/s or degree.
        jacobian: (2, k), d(catch point)/d(the table's variables) in those units.
        first_guess: the throw aim started from.
        scanned: throws flown around the first guess before the solve (0: none; see ``scan``
            of :func:`aim`).

    Example:
        >>> case = jb.load_case("quad", n_elements=4, inflow_iterations=4)   # coarse quadrature, for speed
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
    scanned: int = 0


def catch_point(t, position, reached, catch_height: float = 1.5, velocity=None):
    """(xy (2,), t_catch, found) of the last downward crossing of catch height after the far point.

    ``t`` (n,), ``position`` (n, 3), ``reached`` (n,) bool: dense saves of one flight. Between the
    two saves around the crossing the path is the cubic Hermite interpolant of the positions and
    ``velocity`` (n, 3) (m/s; three Newton steps from the chord's crossing), or the chord when
    ``velocity`` is None. Either way the result is differentiable in the saved states; the
    chord's slope jumps by O(save interval) where the crossing passes a save, the Hermite
    interpolant's by O(interval^3), so the save interval no longer limits its derivative. When the
    flight never comes down through catch height, the point returned is the closest approach
    after the far point (``found`` False), still a smooth function of the flight.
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
    h = t[i + 1] - t[i]
    if velocity is None:
        pc = p[i] + s * (p[i + 1] - p[i])
    else:
        v = jnp.where(reached[:, None], velocity, 0.0)
        p0, p1, v0, v1 = p[i], p[i + 1], v[i] * h, v[i + 1] * h
        for _ in range(3):  # Newton on the Hermite cubic z(s) = catch height, from the chord's s
            s2 = s * s
            zs = (2 * s2 * s - 3 * s2 + 1) * z[i] + (s2 * s - 2 * s2 + s) * v0[2]
            zs = zs + (-2 * s2 * s + 3 * s2) * z[i + 1] + (s2 * s - s2) * v1[2]
            dzs = (6 * s2 - 6 * s) * (z[i] - z[i + 1]) + (3 * s2 - 4 * s + 1) * v0[2] + (3 * s2 - 2 * s) * v1[2]
            ok = found & (dzs < 0)  # descending there; else keep the iterate (no step, no tangent)
            s = jnp.where(ok, jnp.clip(s - zs / jnp.where(ok, dzs, -1.0), 0.0, 1.0), s)
        s2 = s * s
        pc = (
            (2 * s2 * s - 3 * s2 + 1) * p0
            + (s2 * s - 2 * s2 + s) * v0
            + (-2 * s2 * s + 3 * s2) * p1
            + (s2 * s - s2) * v1
        )
    tc = t[i] + s * h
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
    scan: int = 32,
    rtol: float | None = None,
    save_dt: float = 0.01,
    wind=None,
    atol: float | None = None,
    integrator: Integrator | None = None,
    table: str = "free",
    table_rtol: float | None = None,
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
        max_iter: the most flights the Levenberg-Marquardt solve may fly (each trial point is one
            flight with its forward-mode Jacobian; a rejected trial counts), and at least one
            at the flights' own tolerance at the end.
        scan: when the first guess misses the catch point by more than 1 m (or never comes down
            through catch height), fly this many throws around it first, in one batched call,
            and start the solve from the one that passes nearest, then (if that solve has not
            converged after 8 flights) from the next nearest, up to 4 starts (0: never). They spread
            +-30% in speed and spin, +-10 degrees in layover, direction and disc angle and +-5
            degrees in elevation, inside the bounds (:data:`SCAN_SPREAD`), placed by the Halton
            sequence (:func:`halton`).
        rtol: the flights' relative tolerance (default as in :func:`jaxboom.fly`: 1e-6 in
            float64).
        atol: the flights' absolute tolerance (default 1e-6 in float64).
        integrator: the flights' method, tolerances and step limit as one
            :class:`jaxboom.Integrator` (instead of ``rtol``/``atol``; not both).
        save_dt: s between the dense saves the crossing is interpolated from.
        wind: steady wind (m/s, world axes), (3,).
        table: the tolerance table's variables: ``"free"`` (the free ones: their Jacobian comes
            with the solve) or ``"all"`` (every variable of :data:`AIM_VARIABLES`, free ones
            first: one more flight with six tangents at the solution, compiled once per shape).
        table_rtol: ``None`` (default): the table is the solve's last Jacobian, at the flights'
            tolerance, whose step-size controller watches the flight, not its tangents
            (measured on the ``quad`` preset: within 1-5% of central differences). A number
            (1e-8 suggested): one more flight at the aimed throw with ``rtol = atol =
            table_rtol`` gives it, its tangents by central differences on the flight's steps
            and in the controller's error norm (``control_tangents``, :func:`jaxboom.fly`), with
            10 times the step limit. Measured on the ``quad`` against central differences of
            independent flights at 1e-11: at 1e-8 every column within 5.2e-4 of its length
            (every entry within 1.4e-3 of itself); at 1e-9, twice the steps, every entry within
            4e-4 of itself (``docs/aim_and_design.md``).

    The catch point is where the flight comes down through ``catch_height`` after its farthest
    point (:func:`catch_point`). The solve works on the flight's nearest approach to the catch
    point on the way back (:func:`closest_approach`), which, unlike the crossing, never jumps as
    the release changes, and stops when the crossing lies within ``0.2 tol`` of the catch point.
    When the first guess misses by more than 1 m, ``scan`` throws around it are flown first and
    the solve starts from the nearest. The free variables move inside their bounds through
    x = lo + (hi - lo) (1 - cos(pi s)) / 2 of an unbounded s; Levenberg-Marquardt (Marquardt
    scaling, host-side) solves in s with forward-mode Jacobians through the flight. Where
    ``rtol`` is tighter than :data:`COARSE_RTOL` (1e-4), the solve flies at that tolerance
    until it converges and then goes on at ``rtol`` from there (usually one or two flights),
    and the scan's flights, which only rank throws, run at :data:`SCAN_RTOL` (1e-3): the
    tolerance is a traced factor, so this costs no compilation. Answer, residual and table are
    those of the flights at ``rtol``. The answer's catch is never farther from the catch point than the
    first guess's: the nearest approach can fall to zero on a pass through the catch point that
    is not the way down (from the ``triblade`` preset's own throw, 0.85 m off, the solve ended on
    one whose catch was 8.2 m off), and then the first guess is the answer.

    Returns:
        An :class:`AimResult`. It never raises for a throw that does not come back: ``returned``
        and ``message`` say so, and ``throw`` is the closest found.

    Raises:
        TypeError: ``model`` not a body model, ``throw`` not a :class:`jaxboom.Throw`, or
            ``free``/``bounds`` of the wrong type.
        ValueError: an unknown, repeated or missing free variable; bounds that are not
            finite pairs with lo < hi, or that exclude the first guess; a batched throw; a
            non-positive ``t_max``, ``save_dt`` or ``tol``, ``max_iter < 1`` or ``scan < 0``; a
            bad ``catch`` or ``wind``; a ``table`` other than ``"free"`` or ``"all"``; a throw out of
            range; or a first guess whose flight is not finite.

    Example:
        >>> case = jb.load_case("quad", n_elements=4, inflow_iterations=4)   # coarse quadrature, for speed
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
    scan = check_count("aim", "scan", scan, lo=0, hi=100_000)
    if table not in ("free", "all"):
        raise ValueError(f"aim: table must be 'free' or 'all', got {table!r}")
    if table_rtol is not None:
        check_scalar("aim", "table_rtol", table_rtol, lo=0.0)
    if float(t_max) / float(save_dt) > 1e6:
        raise ValueError(f"aim: save_dt must be >= t_max / 1e6 = {float(t_max) / 1e6:g} s (at most 1e6 saves)")
    c = real_array("aim", "catch", catch)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"aim: catch must be the catch point (x, y) in m, 2 finite numbers, got {catch!r}")
    if wind is not None:
        w = real_array("aim", "wind", wind)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ValueError(f"aim: wind must be 3 finite numbers (m/s, world axes), got {wind!r}")
    target = jnp.asarray(catch, jnp.result_type(float)).reshape(2)
    ts = jnp.linspace(0.0, t_max, int(round(t_max / save_dt)) + 1)
    lo = jnp.asarray([box[k][0] for k in free])
    hi = jnp.asarray([box[k][1] for k in free])

    x0 = np.array([float(getattr(throw, k)) for k in free])
    s0 = box_s(x0, np.asarray(lo), np.asarray(hi))
    prob = _Problem(
        model=model,
        throw=Throw(*(jnp.asarray(v, jnp.result_type(float)) for v in throw)),
        lo=lo,
        hi=hi,
        target=target,
        ts=ts,
        wind=None if wind is None else jnp.asarray(wind, jnp.result_type(float)),
        tol_factor=jnp.asarray(1.0, jnp.result_type(float)),
        free=free,
        t_max=float(t_max),
        integrator=opts,
        catch_height=float(catch_height),
    )
    # coarse, then fine: the solve's flights at rtol COARSE_RTOL (same compilation: the factor
    # is traced) until they converge, then on at the flights' own tolerance from there; the
    # scan only ranks its throws, at SCAN_RTOL
    coarse, scanning = prob.loosened(COARSE_RTOL), prob.loosened(SCAN_RTOL)
    s0 = jnp.asarray(s0)
    X = _scan_points(free, np.asarray(coarse.to_x(s0)), box, int(scan)) if scan else None
    cols = free + (tuple(k for k in AIM_VARIABLES if k not in free) if table == "all" else ())
    tabled = None  # the table's own flight, when it is not the solve's (more tangents, or its rtol)
    if table_rtol is not None:  # its own flight: tight, the tangents controlled (docstring)
        tight = opts._replace(rtol=float(table_rtol), atol=float(table_rtol), max_steps=10 * int(opts.max_steps))
        tabled = dataclasses.replace(prob, integrator=tight, derivatives="ind-central", control_tangents=True)
    elif cols != free:
        tabled = prob
    # the solve's flight (with tangents), the scan and the table's flight are distinct
    # programs: compile them side by side before the first is flown (cache hits when warm),
    # so that a first call waits for the slowest one, not for their sum. The scan, the
    # smallest, is traced first; on a first call it is flown as soon as it is compiled, while
    # the flight with its tangents still compiles (its misses are kept for when the first
    # guess turns out to need them: the same program of the same inputs)
    scan_args = (scanning, jnp.asarray(X)) if scan else None
    missed = compile_together(
        *(((_scan_miss, scan_args),) if scan else ()),
        (_catch_and_jac, (coarse, s0)),
        *(((_catch_and_jac, _table_args(tabled, throw, cols)),) if tabled is not None else ()),
        meanwhile=(0, lambda compiled: np.asarray(compiled(*scan_args))) if scan else None,
    )
    first = _evaluate(coarse, s0)
    if not first.finite:
        raise ValueError("aim: the first guess gives a non-finite flight; check the model and the throw")
    starts, n_scanned = [first], 0
    if scan and not (first.found and np.linalg.norm(first.xy - np.asarray(target)) < 1.0):
        starts, n_scanned = _scan_starts(scanning, first, X, box, missed), int(scan)
    ev, n_evals = _multistart(coarse, starts, int(max_iter), float(tol))
    # the solve lowers the nearest approach, which can end on a pass through the catch point
    # that is not the way down: never answer with a catch farther off than the first guess's
    ev = _nearer_catch(ev, first, target)
    if float(coarse.tol_factor) != 1.0:  # finish on the fine flights (at least one)
        fine = _evaluate(prob, ev.s)
        n_evals += 1
        if fine.finite:  # (a fine flight that is not finite where the coarse one was: keep that)
            ev, n_fine = _levenberg_marquardt(prob, fine, max(int(max_iter) - n_evals, 0), float(tol))
            ev = _nearer_catch(ev, fine, target)
            n_evals += n_fine
    x = np.asarray(ev.x)
    r = ev.xy - np.asarray(target)
    err = float(np.linalg.norm(r))
    found = ev.found
    conv = found and err < tol
    names = dict(zip(free, x, strict=True))
    aimed = throw.replace(**{k: float(v) for k, v in names.items()}).validate()
    J = ev.jac_xy
    if tabled is not None:  # one more flight with len(cols) tangents
        J = _table(tabled, aimed, cols)
    per_unit = {k: (float(J[0, i]), float(J[1, i]), float(np.hypot(J[0, i], J[1, i]))) for i, k in enumerate(cols)}
    at_bound = [k for k in free if min(names[k] - box[k][0], box[k][1] - names[k]) < 1e-3 * (box[k][1] - box[k][0])]
    if conv:
        msg = f"comes back to {err:.3f} m of the catch point at {ev.t_catch:.2f} s"
    elif not found:
        msg = (
            "no throw found within the bounds comes down through catch height after its far point;"
            f" the closest is returned (it passes {ev.miss_m:.2f} m from the catch point)"
        )
    else:
        msg = f"closest catch found is {err:.2f} m from the catch point (tolerance {tol} m)"
        if at_bound:
            msg += f"; {', '.join(at_bound)} at a bound: widen it"
    return AimResult(aimed, r, err, found, conv, int(n_evals), msg, per_unit, J, throw, n_scanned)


def _nearer_catch(a: _Evaluation, b: _Evaluation, target) -> _Evaluation:
    """Of two evaluations, the one whose crossing of catch height lies nearer ``target`` (a
    crossing found beats none; ``a`` on a tie or when neither has one)."""

    def err(e):
        return float(np.linalg.norm(e.xy - np.asarray(target))) if e.found and e.finite else np.inf

    return b if err(b) < err(a) else a


def _table(prob: _Problem, aimed: Throw, cols: tuple) -> np.ndarray:
    """J (2, len(cols)): the crossing's Jacobian in the release variables ``cols`` at ``aimed``,
    by one flight with that many tangents (``_catch_and_jac`` on a problem whose free variables
    are ``cols``; its box is centred on the throw, so s = 1/2 maps to it)."""
    return np.asarray(_catch_and_jac(*_table_args(prob, aimed, cols))[4])


def _table_args(prob: _Problem, throw: Throw, cols: tuple) -> tuple:
    """The arguments of :func:`_catch_and_jac` for the table's flight at ``throw``."""
    x = jnp.asarray([float(getattr(throw, k)) for k in cols])
    full = dataclasses.replace(prob, lo=x - 1.0, hi=x + 1.0, free=cols, tol_factor=jnp.ones_like(prob.tol_factor))
    return full, jnp.full(len(cols), 0.5)


def closest_approach(t, position, reached, point, catch_height: float = 1.5):
    """(q - point (3,), t_q): the point q of the flight nearest ``point`` (x, y) at catch height,
    on the way back (after the far point), linear between the dense saves.

    Unlike the crossing of :func:`catch_point`, whose choice of crossing can jump as the release
    changes, the distance of the nearest approach is a continuous function of the release
    everywhere; it is zero exactly when the flight passes through the catch point. :func:`aim`
    solves on it.
    """
    target = jnp.concatenate([point, jnp.asarray([catch_height], position.dtype)])
    idx = jnp.arange(position.shape[0])
    horiz = jnp.where(reached, jnp.hypot(position[:, 0], position[:, 1]), -1.0)
    i_far = jnp.argmax(horiz)
    a, b = position[:-1], position[1:]
    d = b - a
    dd = jnp.sum(d * d, axis=-1)
    u = jnp.clip(jnp.sum((target - a) * d, axis=-1) / jnp.where(dd > 0, dd, 1.0), 0.0, 1.0)
    q = a + u[:, None] * d
    dist2 = jnp.sum((q - target) ** 2, axis=-1)
    ok = reached[1:] & (idx[:-1] >= i_far)
    i = jnp.argmin(jnp.where(ok, dist2, jnp.inf))
    # a flight that ends at its far point (it lands on the way out) has no segment after it: the
    # nearest approach is the far point itself
    any_ok = jnp.any(ok)
    qi = jnp.where(any_ok, q[i], position[i_far])
    ti = jnp.where(any_ok, t[i] + u[i] * (t[i + 1] - t[i]), t[i_far])
    return qi - target, ti


class _Evaluation(NamedTuple):
    """One flight of :func:`aim`'s solve, in host numbers."""

    s: np.ndarray  # the unbounded variables
    x: np.ndarray  # the release variables, natural units
    r3: np.ndarray  # nearest approach minus the catch point (3,), m
    jac3: np.ndarray  # d r3 / d s (3, k)
    xy: np.ndarray  # the crossing of catch height (or nearest approach), (2,) m
    jac_xy: np.ndarray  # d xy / d x (2, k), natural units
    t_catch: float
    found: bool

    @property
    def miss_m(self) -> float:
        return float(np.linalg.norm(self.r3))

    @property
    def finite(self) -> bool:
        return bool(np.all(np.isfinite(self.r3)) and np.all(np.isfinite(self.jac3)) and np.all(np.isfinite(self.xy)))


def _evaluate(prob, s) -> _Evaluation:
    s = np.asarray(s, float)
    x, r3, jx3, xy, jxy, tc, found = (np.asarray(a) for a in _catch_and_jac(prob, jnp.asarray(s)))
    lo, hi = np.asarray(prob.lo), np.asarray(prob.hi)
    dxds = (hi - lo) * 0.5 * math.pi * np.sin(math.pi * s)
    return _Evaluation(s, x, r3, jx3 * dxds, xy, jxy, float(tc), bool(found))


#: how far :func:`aim`'s scan spreads around the first guess: ("rel", f) moves a value by up to
#: +-f of itself, ("abs", d) by up to +-d (degrees)
SCAN_SPREAD = {
    "speed": ("rel", 0.3),
    "spin": ("rel", 0.3),
    "layover": ("abs", 10.0),
    "elevation": ("abs", 5.0),
    "direction": ("abs", 10.0),
    "disc_angle": ("abs", 10.0),
}


#: starts the solve tries after a scan (the nearest throws first), and its flights per start
N_STARTS, FLIGHTS_PER_START = 4, 8

#: the relative tolerance of the scan's flights (they only rank throws: the catch point of the
#: ``quad`` moves by 3-15 cm from rtol 1e-6 to 1e-3, measured) and of the solve's coarse phase
#: (1-14 mm), where the flights' own ``rtol`` is tighter; the solve finishes at its own
SCAN_RTOL, COARSE_RTOL = 1e-3, 1e-4


def halton(n: int, d: int) -> np.ndarray:
    """The first ``n`` points of the ``d``-dimensional Halton sequence in [0, 1)^d (bases 2, 3,
    5, 7, 11, 13; d <= 6): the radical inverses of 1..n. Low discrepancy: n of them cover the
    cube more evenly than n uniform random points (no clusters, no wide gaps)."""
    bases = (2, 3, 5, 7, 11, 13)
    if not 0 <= d <= len(bases):
        raise ValueError(f"halton: d must be in 0..{len(bases)}, got {d}")
    out = np.zeros((n, d))
    for j, b in enumerate(bases[:d]):
        k = np.arange(1, n + 1)
        f = 1.0
        while np.any(k > 0):
            f /= b
            out[:, j] += f * (k % b)
            k //= b
    return out


def _scan_points(free: tuple, x0, box: dict, n: int) -> np.ndarray:
    """(n, len(free)) throws spread around ``x0`` (natural units): :data:`SCAN_SPREAD`, the
    first ``n`` Halton points (:func:`halton`) mapped onto it, inside the bounds."""
    u = 2.0 * halton(n, len(free)) - 1.0
    X = np.empty_like(u)
    for i, k in enumerate(free):
        kind, w = SCAN_SPREAD[k]
        half = w * abs(x0[i]) if kind == "rel" else w
        lo, hi = box[k]
        X[:, i] = np.clip(x0[i] + half * u[:, i], lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo))
    return X


def _scan_starts(prob, first: _Evaluation, X: np.ndarray, box: dict, miss=None) -> list:
    """Where to start the solve from: the first guess and the throws ``X``
    (:func:`_scan_points`), flown in one batched call (unless ``miss``, their misses, were
    flown already); the :data:`N_STARTS` whose flights pass nearest the catch point, nearest
    first. Only the first of them is flown again here (with its Jacobian); the others lazily,
    as ``(s,)`` tuples, when the solve reaches them."""
    miss = np.asarray(_scan_miss(prob, jnp.asarray(X)) if miss is None else miss)
    miss = np.where(np.isfinite(miss), miss, np.inf)
    lo, hi = np.asarray(prob.lo), np.asarray(prob.hi)
    cands = [(miss[j], (box_s(X[j], lo, hi),)) for j in np.argsort(miss)[:N_STARTS] if np.isfinite(miss[j])]
    cands.append((first.miss_m, first))
    cands.sort(key=lambda c: c[0])
    return [c[1] for c in cands[:N_STARTS]]


def _multistart(prob, starts: list, max_evals: int, tol: float):
    """Levenberg-Marquardt from each start in turn (at most :data:`FLIGHTS_PER_START` flights
    each when there are several) until one converges or ``max_evals`` flights are flown:
    (the best evaluation: converged, else the nearest miss; flights flown)."""
    target = np.asarray(prob.target)
    done = lambda e: e.found and np.linalg.norm(e.xy - target) < tol
    best, n = None, 1  # the first guess's flight
    for st in starts:
        if n >= max_evals:
            break
        if not isinstance(st, _Evaluation):  # a scanned throw, (s,): fly it with its Jacobian now
            st = _evaluate(prob, st[0])
            n += 1
            if not st.finite:
                continue
        cap = max_evals - n if len(starts) == 1 else min(FLIGHTS_PER_START, max_evals - n)
        ev, k = _levenberg_marquardt(prob, st, max(cap, 1), tol)
        n += k
        if best is None or (done(ev), -ev.miss_m) > (done(best), -best.miss_m):
            best = ev
        if done(best):
            break
    return best, max(n, 1)


def _levenberg_marquardt(prob, start: _Evaluation, max_evals: int, tol: float):
    """Levenberg-Marquardt on the nearest-approach residual, one flight (and its forward-mode
    Jacobian) per trial point, host-side: (best evaluation, flights flown).

    Marquardt scaling; a step that does not reduce the miss distance is rejected and the damping
    raised; no step moves an s by more than 0.25 (a quarter of its bounds). It stops when the
    crossing of catch height lies within ``0.2 tol`` of the catch point, after ``max_evals``
    flights, or when the damping has grown past use (no throw within the bounds does better).
    """
    best, n = start, 0
    lam = 1e-3
    target = np.asarray(prob.target)
    while n < max_evals:
        if best.found and np.linalg.norm(best.xy - target) < 0.2 * tol:
            break
        J, r = best.jac3, best.r3
        A = J.T @ J
        g = J.T @ r
        D = np.diag(np.maximum(np.diag(A), 1e-12 * max(np.max(np.diag(A)), 1e-300)))
        step = -np.linalg.solve(A + lam * D, g)
        big = np.max(np.abs(step))
        if big > 0.25:
            step *= 0.25 / big
        if not np.all(np.isfinite(step)) or big < 1e-12:
            break
        trial = _evaluate(prob, best.s + step)
        n += 1
        if trial.finite and trial.miss_m < best.miss_m:
            best, lam = trial, max(lam / 3.0, 1e-9)
        else:
            lam *= 4.0
            if lam > 1e8:
                break
    return best, n


class _Problem(eqx.Module):
    """One aiming problem as a pytree, so that repeated solves of one shape reuse their compilation."""

    model: object
    throw: Throw
    lo: jax.Array
    hi: jax.Array
    target: jax.Array
    ts: jax.Array
    wind: jax.Array | None
    tol_factor: jax.Array  # multiplies the integrator's rtol and atol (traced: one compilation)
    free: tuple = eqx.field(static=True)
    t_max: float = eqx.field(static=True)
    integrator: Integrator = eqx.field(static=True)
    catch_height: float = eqx.field(static=True)
    derivatives: str = eqx.field(static=True, default="ind")  # as in jaxboom.fly
    control_tangents: bool = eqx.field(static=True, default=False)

    def to_x(self, s):
        return box_x(self.lo, self.hi, s)

    def fly(self, throw: Throw):
        """The problem's flight(s) of ``throw``: dense saves at ``ts``, its integrator and tolerance factor."""
        from ._fly import fly

        return fly(
            self.model,
            throw,
            self.t_max,
            ts=self.ts,
            wind=self.wind,
            integrator=self.integrator,
            devices=1,
            tol_factor=self.tol_factor,
            derivatives=self.derivatives,
            control_tangents=self.control_tangents,
        )

    def loosened(self, rtol: float) -> _Problem:
        """The same problem with its flights at ``rtol`` (atol scaled alike), if that is looser."""
        k = max(1.0, float(rtol) / float(self.integrator.rtol))
        return dataclasses.replace(self, tol_factor=jnp.asarray(k, self.tol_factor.dtype))


@eqx.filter_jit
def _catch_and_jac(prob: _Problem, s):
    """One flight from s: the nearest approach (3,), the crossing (2,) and their forward-mode
    Jacobians in the release variables x (natural units), in one pass of k tangents."""
    x = prob.to_x(s)

    def f(x_):
        th = prob.throw.replace(**{k: x_[i] for i, k in enumerate(prob.free)})
        fl = prob.fly(th)
        xy, tc, found = catch_point(fl.t, fl.position, fl.reached, prob.catch_height, fl.state.velocity)
        r3, _ = closest_approach(fl.t, fl.position, fl.reached, prob.target, prob.catch_height)
        return (r3, xy), (r3, xy, tc, found)

    (j3, jxy), (r3, xy, tc, found) = jax.jacfwd(f, has_aux=True)(x)
    return x, r3, j3, xy, jxy, tc, found


@eqx.filter_jit
def _scan_miss(prob: _Problem, X):
    """(n,) m: how near each of n throws (rows of X, natural units) passes the catch point on the
    way back, all flown in one batched call."""

    th = prob.throw.replace(**{k: X[:, i] for i, k in enumerate(prob.free)})
    th = Throw(*(jnp.broadcast_to(v, X.shape[:1]) for v in th))
    fl = prob.fly(th)
    r3 = jax.vmap(lambda p, r: closest_approach(prob.ts, p, r, prob.target, prob.catch_height)[0])(
        fl.position, fl.reached
    )
    return jnp.linalg.norm(r3, axis=-1)
