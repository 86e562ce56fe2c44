"""Design: the boomerang that does what you want, by gradients through its flights (issue 13).

:func:`design` moves geometry, mass and polar fields of a case (:data:`jaxboom._cases.MODEL_FIELDS`:
pitch, twist, coning, chord, blade length, tip weights, folding angle, ...) and, if asked, the
release (:data:`jaxboom._aim.AIM_VARIABLES`), inside bounds, to minimise a competition
objective while the boomerang keeps coming back:

- ``"fast_catch"``: the catch time t_c, s (the Fast Catch event: five throws and catches, each
  past the 20 m line); the range may not fall below the start's (or ``min_range``);
- ``"time_aloft"``: -t_c, s (Maximum Time Aloft, with the catch kept at the thrower);
- ``"accuracy"``: the mean over a cloud of perturbed throws of s^2 (1 - exp(-d^2 / s^2)), m^2,
  d = |p_c - catch| and s = :data:`ACCURACY_SCALE` (5 m): d^2 for the misses that matter,
  saturating for a throw that is lost, as the Accuracy event's rings do (a lost throw's
  "catch point" is its closest approach, and its gradient says little). The cloud is one
  vmapped, differentiated batch of flights, so the design is robust and not tuned to one throw;
- or a callable ``objective(metrics) -> scalar`` of :class:`DesignMetrics` (batched: one row
  per throw), so users can write their own.

The catch point p_c and time t_c are those of :func:`jaxboom._aim.catch_point`: where the flight
comes down through catch height after its farthest point, on the cubic Hermite interpolant of
the dense saves (positions and velocities). The
constraints enter as quadratic penalties, ``penalty`` (objective units per m^2) times the mean
of ``relu(|p_c - catch| - return_radius)^2``, ``relu(min_range - range)^2`` and
``relu(min_height - lowest height before the catch)^2``.

The method: every free variable x in [lo, hi] is x = lo + (hi - lo)(1 - cos(pi s)) / 2 of an
unbounded s (as in :func:`jaxboom.aim`); one compiled call gives the flight metrics and their
forward-mode Jacobian in s (one tangent per free variable through the fused engine), the
objective's gradient is the chain rule through it, normalised to unit length (so that the
steps where a penalty acts, with gradients a hundred times larger, do not dominate Adam's
moments for tens of steps after it is met), and optax's Adam steps in s. The result is
the best *feasible* iterate (penalties zero and the flights returned), or, when no iterate is
feasible, the one with the lowest penalised objective, with a message saying so. A step after
which the flights no longer return is rejected: the iterate goes halfway back towards the last
good one, Adam's moments are reset there, and the learning rate is halved from then on.

For ``"accuracy"``, ``method="gauss-newton"`` uses the same Jacobian for Levenberg-Marquardt
steps instead: the saturating loss is majorised by a weighted sum of squares of the catch
points' offsets (iteratively reweighted least squares, :func:`_accuracy_system`), each trial
solves the damped normal equations, and a trial is kept only if it lowers the objective
without losing returns (else the step is retried from the last kept point with more damping;
the damping follows Nielsen's rule on the ratio of the actual to the predicted decrease).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._aim import AIM_VARIABLES, box_s, box_x, catch_point, check_free_names, resolve_bounds
from ._body import Throw
from ._cases import MODEL_FIELDS, Case, Rebuild, load_case, model_builder
from ._checks import check_count, check_scalar, real_array
from ._options import Integrator, resolve_integrator

__all__ = ["design", "DesignResult", "DesignMetrics", "catch_cloud", "OBJECTIVES", "THROW_ERRORS"]

OBJECTIVES = ("fast_catch", "time_aloft", "accuracy")

#: one standard deviation of a thrower's release errors (m/s, rev/s, degrees), for ``accuracy``
#: and :func:`catch_cloud`; independent Gaussians
THROW_ERRORS = {"speed": 1.0, "spin": 0.5, "layover": 2.0, "elevation": 1.0, "direction": 2.0, "disc_angle": 2.0}

#: m: the accuracy objective's per-throw loss s^2 (1 - exp(-d^2 / s^2)) is d^2 for misses well
#: under s and saturates at s^2 beyond it
ACCURACY_SCALE = 5.0

_METRIC_NAMES = ("t_catch_s", "catch_x_m", "catch_y_m", "catch_error_m", "range_m", "top_m", "low_m", "catch_speed_mps")


class DesignMetrics(NamedTuple):
    """What a flight did, per throw (leading axis: the throws of a cloud), metres and seconds.

    Example:
        >>> jb.DesignMetrics._fields[:4]
        ('t_catch_s', 'catch_x_m', 'catch_y_m', 'catch_error_m')

    Attributes:
        t_catch_s: when it comes down through catch height after its far point, s (when it never
            does: the time of its closest approach after the far point).
        catch_x_m: the catch point's x, m.
        catch_y_m: the catch point's y, m.
        catch_error_m: the catch point's distance from the target catch point, m.
        range_m: the farthest horizontal distance from the thrower, m.
        top_m: the greatest height, m.
        low_m: the lowest height before the catch, m (a dip that skims the ground).
        catch_speed_mps: the speed at the catch, m/s.
        returned: whether it came down through catch height after its far point (not
            differentiated).
    """

    t_catch_s: jax.Array
    catch_x_m: jax.Array
    catch_y_m: jax.Array
    catch_error_m: jax.Array
    range_m: jax.Array
    top_m: jax.Array
    low_m: jax.Array
    catch_speed_mps: jax.Array
    returned: jax.Array


def _flight_metrics(t, position, velocity, reached, target, catch_height):
    """The float metrics (8,) and ``returned`` of one flight's dense saves."""
    xy, tc, found = catch_point(t, position, reached, catch_height, velocity)
    p = jnp.where(reached[:, None], position, position[0])
    horiz = jnp.hypot(p[:, 0], p[:, 1])
    rng = jnp.max(horiz)
    top = jnp.max(p[:, 2])
    low = jnp.min(jnp.where(t <= tc, p[:, 2], jnp.inf))
    speed = jnp.linalg.norm(jnp.where(reached[:, None], velocity, velocity[0]), axis=-1)
    vc = jnp.interp(tc, t, speed)
    err = jnp.sqrt(jnp.sum((xy - target) ** 2) + 1e-30)
    return jnp.stack([tc, xy[0], xy[1], err, rng, top, low, vc]), found


def _as_metrics(m, returned) -> DesignMetrics:
    return DesignMetrics(*(m[..., i] for i in range(len(_METRIC_NAMES))), returned)


class _Problem(eqx.Module):
    """One design problem as a pytree, so that repeated calls of one shape reuse their compilation."""

    rebuild: Rebuild
    throw: Throw
    perturb: Throw | None
    lo: jax.Array
    hi: jax.Array
    target: jax.Array
    ts: jax.Array
    wind: jax.Array | None
    free_model: tuple = eqx.field(static=True)
    free_throw: tuple = eqx.field(static=True)
    t_max: float = eqx.field(static=True)
    integrator: Integrator = eqx.field(static=True)
    catch_height: float = eqx.field(static=True)

    def to_x(self, s):
        return box_x(self.lo, self.hi, s)

    def build(self, x):
        k = len(self.free_model)
        model = self.rebuild({name: x[i] for i, name in enumerate(self.free_model)})
        throw = self.throw.replace(**{name: x[k + i] for i, name in enumerate(self.free_throw)})
        return model, throw

    def metrics(self, x):
        """(n, 8) float metrics and (n,) returned, for the nominal throw or the cloud."""
        from ._fly import fly

        model, throw = self.build(x)
        if self.perturb is None:
            n = 1
            throw = Throw(*(jnp.reshape(v, (1,)) for v in throw))
        else:
            n = self.perturb.speed.shape[0]
            throw = Throw(*(a + d for a, d in zip(throw, self.perturb, strict=True)))
        f = fly(
            model,
            throw,
            self.t_max,
            ts=jnp.broadcast_to(self.ts, (n,) + self.ts.shape),
            wind=self.wind,
            integrator=self.integrator,
            devices=1,
        )
        per = jax.vmap(_flight_metrics, in_axes=(0, 0, 0, 0, None, None))
        return per(f.t, f.position, f.state.velocity, f.reached, self.target, self.catch_height)


@eqx.filter_jit
def _metrics_and_jac(prob: _Problem, s):
    """Metrics (n, 8), returned (n,) and d metrics / d s (n, 8, k) in one forward-mode pass."""

    def f(s_):
        m, found = prob.metrics(prob.to_x(s_))
        return m, (m, found)

    jac, (m, found) = jax.jacfwd(f, has_aux=True)(s)
    return m, found, jac


class DesignResult(NamedTuple):
    """What :func:`design` found.

    Example:
        >>> jb.DesignResult._fields[:4]   # design's example shows one filled in
        ('case', 'values', 'start', 'objective')

    Attributes:
        case: the designed boomerang and throw as a :class:`jaxboom.Case` (fly it with
            ``jaxboom.fly(res.case.model, res.case.throw, res.case.t_max)``).
        values: {free variable: designed value} (units of :data:`jaxboom._cases.MODEL_FIELDS`
            and :data:`jaxboom._aim.AIM_VARIABLES`).
        start: {free variable: starting value}.
        objective: the objective at the result (s for the time events, m^2 for accuracy).
        objective_start: the objective at the start.
        metrics: :class:`DesignMetrics` of the result's flights (numpy; one row per throw).
        metrics_start: the same at the start.
        feasible: the result returns: penalties zero, and every flight coming down through catch
            height after its far point (a cloud: 95% of its flights, or as many as at the start
            less 2 points if fewer, but at least half). A step that returns less often than that
            is rejected and halved back.
        iterations: steps taken (Adam steps, or Levenberg-Marquardt trials).
        history: (objective, penalty) at every iterate, start first.
        message: plain words.
    """

    case: Case
    values: dict
    start: dict
    objective: float
    objective_start: float
    metrics: DesignMetrics
    metrics_start: DesignMetrics
    feasible: bool
    iterations: int
    history: list
    message: str


def _default_bounds(name: str, x0: float, values: dict) -> tuple[float, float]:
    unit = MODEL_FIELDS[name]
    if name == "tip_mass":
        return 0.0, max(3.0 * x0, 0.1 * values["mass"] / 2)
    if name == "folding_angle":
        return x0 - 20.0, x0 + 20.0
    if unit == "deg":
        return x0 - 5.0, x0 + 5.0
    if unit == "":
        return 0.7 * x0, 1.3 * x0
    if name == "ac_offset":
        return x0 - 0.01, x0 + 0.01
    return 0.8 * x0, 1.2 * x0


def _check_free(free, bounds, values: dict, throw: Throw):
    free = check_free_names("design", free, list(MODEL_FIELDS) + list(AIM_VARIABLES), "design field")
    model_free = tuple(k for k in free if k in MODEL_FIELDS)
    throw_free = tuple(k for k in free if k in AIM_VARIABLES)
    start = {k: values[k] if k in MODEL_FIELDS else float(getattr(throw, k)) for k in model_free + throw_free}
    defaults = {k: _default_bounds(k, start[k], values) for k in model_free} | {
        k: AIM_VARIABLES[k][1] for k in throw_free
    }
    box = resolve_bounds("design", model_free + throw_free, bounds, start, defaults)
    return model_free, throw_free, box


def _perturbations(n: int, errors: dict, seed: int) -> Throw:
    rng = np.random.default_rng(seed)
    cols = {k: rng.standard_normal(n) * float(errors.get(k, 0.0)) for k in THROW_ERRORS}
    return Throw(**{k: jnp.asarray(v) for k, v in cols.items()}, height=jnp.zeros(n), blade_angle=jnp.zeros(n))


def _check_errors(who: str, errors) -> dict:
    if not isinstance(errors, dict):
        raise TypeError(f"{who}: throw_errors must be a dict {{variable: standard deviation}}, got {errors!r}")
    for k, v in errors.items():
        if k not in THROW_ERRORS:
            raise ValueError(f"{who}: throw_errors names {k!r}; choose from {list(THROW_ERRORS)}")
        check_scalar(who, f"throw_errors[{k!r}]", v, lo=0.0, lo_open=False)
    return dict(errors)


#: Levenberg-Marquardt: the starting damping (times the normal matrix's diagonal), and the
#: damping past which a rejected step ends the search (the linear model no longer predicts)
_LM_DAMPING = 1.0
_LM_MAX_DAMPING = 1e6
METHODS = ("adam", "gauss-newton")


def _accuracy_system(m, jac, target, min_range, min_height, penalty):
    """Gauss-Newton normal equations (A, g) of the accuracy objective in s.

    The objective is (1/n) sum_i l(d_i^2) + (penalty / n) sum_i sum_c relu(c_i)^2, with the
    saturating loss l(q) = S^2 (1 - exp(-q / S^2)), d_i = |p_i - catch| and c_i the constraint
    violations (min_range - range_i, min_height - low_i). Since l is concave in q,
    l(|e_i + J_i delta|^2) <= l(d_i^2) + w_i (|e_i + J_i delta|^2 - d_i^2) with w_i = l'(d_i^2)
    = exp(-d_i^2 / S^2) (iteratively reweighted least squares: a majoriser of the loss), so the
    model of the objective is quadratic in delta: objective + 2 g.delta + delta.A.delta, with
    A = (1/n) sum_i w_i J_i^T J_i (+ the active constraints' rows) and g = (1/n) sum_i w_i J_i^T e_i.
    ``m``: (n, 8) metrics, ``jac``: (n, 8, k) their derivatives in s.
    """
    n = m.shape[0]
    e = m[:, 1:3] - target
    je = jac[:, 1:3, :]
    w = jnp.exp(-jnp.sum(e**2, -1) / ACCURACY_SCALE**2)
    a = jnp.einsum("n,nik,nil->kl", w, je, je) / n
    g = jnp.einsum("n,ni,nik->k", w, e, je) / n
    for bound, col in ((min_range, 4), (min_height, 6)):
        if bound is not None:
            r = jax.nn.relu(bound - m[:, col])
            jr = -jnp.where(r > 0, 1.0, 0.0)[:, None] * jac[:, col, :]
            a = a + penalty * jnp.einsum("nk,nl->kl", jr, jr) / n
            g = g + penalty * jnp.einsum("n,nk->k", r, jr) / n
    return a, g


# one compilation per shape and constraint setting, shared by every design call
_accuracy_system_jit = jax.jit(_accuracy_system, static_argnums=(3, 4, 5))


def _lm_step(system, lam):
    """The damped Gauss-Newton step delta = -(A + lam diag(A))^-1 g (Marquardt's scaling; a
    floor of 1e-9 of the largest diagonal entry for a variable that the flights do not feel),
    and the decrease of the objective that the model O + 2 g.delta + delta.A.delta predicts."""
    a, g = (np.asarray(v, float) for v in system)
    d = np.diag(a)
    d = np.maximum(d, 1e-9 * max(float(d.max()), 1e-300))
    try:
        step = -np.linalg.solve(a + lam * np.diag(d), g)
    except np.linalg.LinAlgError:
        step = -g / (lam * d)
    return jnp.asarray(step), float(-(2 * g @ step + step @ a @ step))


def _check_cloud(who: str, cloud) -> Throw:
    """{release variable: (n,) offsets} as a batched :class:`Throw` of offsets (the fields not
    named are zero: a Throw's own defaults, 25 m/s and so on, would be offsets too)."""
    if not isinstance(cloud, dict):
        raise TypeError(f"{who}: cloud must be a dict {{release variable: offsets}}, got {type(cloud).__name__}")
    unknown = sorted(set(cloud) - set(Throw._fields))
    if unknown:
        raise ValueError(f"{who}: cloud names {unknown}; choose from {list(Throw._fields)}")
    cols = {k: np.asarray(v, float) for k, v in cloud.items()}
    sizes = {c.shape for c in cols.values()}
    if len(sizes) != 1 or len(next(iter(sizes))) != 1 or next(iter(sizes))[0] < 1:
        raise ValueError(f"{who}: cloud's offsets must be 1-d arrays of one length, one entry per throw")
    if not all(np.all(np.isfinite(c)) for c in cols.values()):
        raise ValueError(f"{who}: cloud has non-finite offsets")
    n = next(iter(sizes))[0]
    return Throw(**{k: jnp.asarray(cols.get(k, np.zeros(n))) for k in Throw._fields})


def _resolve_case(who: str, case) -> Case:
    if isinstance(case, Case):
        return case
    if isinstance(case, (str, Path)):
        return load_case(case)
    raise TypeError(f"{who}: case must be a jaxboom.Case, a case name or a .toml path, got {type(case).__name__}")


def _x0_of(values: dict, throw: Throw, order) -> np.ndarray:
    return np.array([values[k] if k in MODEL_FIELDS else float(getattr(throw, k)) for k in order])


def _builtin(kind: str, m: DesignMetrics):
    if kind == "fast_catch":
        return jnp.mean(m.t_catch_s)
    if kind == "time_aloft":
        return -jnp.mean(m.t_catch_s)
    # saturating at ACCURACY_SCALE, as the event's rings do: a throw that is lost (no catch
    # crossing, its closest approach metres away) weighs like a bad miss, not like 100 good ones
    d2 = m.catch_error_m**2
    return jnp.mean(ACCURACY_SCALE**2 * -jnp.expm1(-d2 / ACCURACY_SCALE**2))


def design(
    case,
    *,
    objective: str | Callable = "fast_catch",
    free=("pitch", "coning", "speed", "layover"),
    bounds: dict | None = None,
    throw: Throw | None = None,
    catch=(0.0, 0.0),
    catch_height: float = 1.5,
    return_radius: float = 2.0,
    min_range: float | None = None,
    min_height: float | None = None,
    n_throws: int | None = None,
    throw_errors: dict | None = None,
    seed: int = 0,
    steps: int = 30,
    learning_rate: float = 0.02,
    method: str = "adam",
    cloud: dict | None = None,
    penalty: float = 100.0,
    t_max: float | None = None,
    save_dt: float = 0.01,
    rtol: float | None = None,
    atol: float | None = None,
    integrator: Integrator | None = None,
    progress: bool = False,
) -> DesignResult:
    """Optimise a boomerang's geometry (and, if asked, its release) for an event, by gradients.

    Args:
        case: the starting boomerang and throw: a :class:`jaxboom.Case`, a packaged case's name
            (``"quad"``, ``"vee"``, ...) or a ``.toml`` path. Its model's air, inflow and
            quadrature options are kept; the geometry is rebuilt from its file.
        objective: ``"fast_catch"``, ``"time_aloft"``, ``"accuracy"`` (see the module
            docstring), or a callable of :class:`DesignMetrics` (batched, jnp) returning the
            scalar to minimise.
        free: the fields that move: geometry, mass and polar fields
            (:data:`jaxboom._cases.MODEL_FIELDS`) and release variables
            (:data:`jaxboom._aim.AIM_VARIABLES`).
        bounds: {field: (lo, hi)}. Defaults: angles +-5 degrees of the start (folding angle
            +-20), lengths and mass +-20%, polar scales +-30%, ``tip_mass`` from 0 to 3x the start
            (at least 5% of the mass per blade pair), release variables as in :func:`jaxboom.aim`.
        throw: the starting release (default the case's).
        catch: the catch point (x, y), m.
        catch_height: m.
        return_radius: m; a catch farther than this from ``catch`` is penalised (not for
            ``"accuracy"``, whose objective is that distance).
        min_range: m; a flight that does not go this far out is penalised (default for
            ``"fast_catch"``: the starting flight's range, so that it cannot come back sooner by
            going less far; the event's line is 20 m. Else none).
        min_height: m; a flight that dips below this before the catch is penalised (a dip
            that skims the ground ends in it when the design moves on). Default 1 m for one
            throw; none for a cloud, whose perturbed throws dip as they may (its steps must
            keep returning as often as at the start instead).
        n_throws: the cloud's size (default 256 for ``"accuracy"``, else 1: the nominal throw).
            With more than one, every flight is a perturbed throw (``throw_errors``, ``seed``:
            the same cloud at every step).
        throw_errors: standard deviations of the cloud's release errors (default
            :data:`THROW_ERRORS`).
        seed: the cloud's random seed.
        steps: Adam steps, or Levenberg-Marquardt trials (each one flight of the cloud with its
            tangents, accepted or not).
        learning_rate: Adam's, in the unbounded variable s (a step of 1 in s crosses the whole
            box); not used by ``"gauss-newton"``.
        method: ``"adam"`` (normalised gradient steps, any objective) or ``"gauss-newton"``
            (``"accuracy"`` only: Levenberg-Marquardt on the cloud's catch points, with the
            saturating loss as iteratively reweighted least squares; a trial that does not lower
            the objective, or that loses returns, is rejected and the damping raised).
        cloud: explicit release offsets, ``{release variable: (n,) offsets}`` (m/s, rev/s,
            degrees, m: the fields of :class:`Throw`; those not named are zero), in place of the
            random cloud of ``n_throws``, ``throw_errors`` and ``seed``: e.g. a grid of throw
            errors.
        penalty: weight of the squared constraint violations, objective units per m^2.
        t_max: s, the longest flight (default the case's ``t_max`` + 4 s).
        save_dt: s between the dense saves that the catch is interpolated from.
        rtol: the flights' relative tolerance (as in :func:`jaxboom.fly`).
        atol: the flights' absolute tolerance.
        integrator: the flights' settings as one :class:`jaxboom.Integrator` (not with rtol/atol).
        progress: print one line per step.

    Returns:
        A :class:`DesignResult`: the designed case, its values, before and after.

    Raises:
        TypeError: a bad ``case``, ``objective``, ``free``, ``bounds``, ``throw`` or
            ``throw_errors``.
        ValueError: an unknown or repeated field; bounds that are not finite pairs with lo < hi
            or that exclude the start; an unknown objective; non-positive ``steps``,
            ``n_throws``, ``learning_rate``, ``penalty``, ``return_radius``, ``t_max`` or
            ``save_dt``; a bad ``catch`` or ``cloud``; an unknown ``method``, or
            ``"gauss-newton"`` for an objective other than ``"accuracy"``.

    Example:
        >>> case = jb.load_case("quad", n_elements=4, inflow_iterations=4)   # coarse quadrature, for speed
        >>> res = jb.design(case, objective="fast_catch", free=("pitch", "speed", "layover"), steps=4,
        ...                 min_height=0.5, learning_rate=0.02)
        >>> res.feasible, res.objective < res.objective_start   # it comes back, and sooner
        (True, True)
        >>> sorted(res.values)
        ['layover', 'pitch', 'speed']

        (This example runs in ``tests/test_design.py``, on the compilation of the test's own
        design of the same boomerang.)
    """
    import optax

    case = _resolve_case("design", case)
    if isinstance(objective, str):
        if objective not in OBJECTIVES:
            raise ValueError(f"design: objective must be one of {OBJECTIVES} or a callable, got {objective!r}")
    elif not callable(objective):
        raise TypeError(f"design: objective must be one of {OBJECTIVES} or a callable, got {type(objective).__name__}")
    throw = case.throw if throw is None else throw
    if not isinstance(throw, Throw):
        raise TypeError(f"design: throw must be a jaxboom.Throw, got {type(throw).__name__}")
    throw = throw.validate()
    opts = resolve_integrator(
        "design", integrator, loose=dict(rtol=rtol, atol=atol), units="si", default_method="dopri5"
    )
    values, rebuild = model_builder(case)
    model_free, throw_free, box = _check_free(free, bounds, values, throw)
    steps = check_count("design", "steps", steps)
    for name, v in (
        ("learning_rate", learning_rate),
        ("penalty", penalty),
        ("return_radius", return_radius),
        ("save_dt", save_dt),
    ):
        check_scalar("design", name, v, lo=0.0)
    check_scalar("design", "catch_height", catch_height)
    if min_range is not None:
        check_scalar("design", "min_range", min_range, lo=0.0)
    if min_height is not None:
        check_scalar("design", "min_height", min_height, lo=0.0, lo_open=False)
    t_max = float(case.t_max) + 4.0 if t_max is None else t_max
    check_scalar("design", "t_max", t_max, lo=0.0)
    if method not in METHODS:
        raise ValueError(f"design: method must be one of {METHODS}, got {method!r}")
    if method == "gauss-newton" and objective != "accuracy":
        raise ValueError('design: method="gauss-newton" needs objective="accuracy" (a sum of squares)')
    if cloud is not None:
        cloud = _check_cloud("design", cloud)
        if n_throws is not None and n_throws != cloud.speed.shape[0]:
            raise ValueError(f"design: n_throws={n_throws} but the cloud has {cloud.speed.shape[0]} throws")
        n_throws = cloud.speed.shape[0]
    if n_throws is None:
        n_throws = 256 if objective == "accuracy" else 1
    n_throws = check_count("design", "n_throws", n_throws)
    if min_height is None and n_throws == 1:
        min_height = 1.0
    seed = check_count("design", "seed", seed, lo=0)
    errors = _check_errors("design", THROW_ERRORS if throw_errors is None else throw_errors)
    c = real_array("design", "catch", catch)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"design: catch must be the catch point (x, y) in m, 2 finite numbers, got {catch!r}")

    order = model_free + throw_free
    lo = jnp.asarray([box[k][0] for k in order])
    hi = jnp.asarray([box[k][1] for k in order])
    prob = _Problem(
        rebuild=rebuild,
        throw=Throw(*(jnp.asarray(v, float) for v in throw)),
        perturb=cloud if cloud is not None else (None if n_throws == 1 else _perturbations(n_throws, errors, seed)),
        lo=lo,
        hi=hi,
        target=jnp.asarray(c, float),
        ts=jnp.linspace(0.0, t_max, int(round(t_max / save_dt)) + 1),
        wind=None if not any(case.wind) else jnp.asarray(case.wind, float),
        free_model=model_free,
        free_throw=throw_free,
        t_max=float(t_max),
        integrator=opts,
        catch_height=float(catch_height),
    )
    kind = objective if isinstance(objective, str) else None
    x0 = _x0_of(values, throw, order)
    s = jnp.asarray(box_s(x0, lo, hi))
    first = _metrics_and_jac(prob, s)
    if min_range is None and kind == "fast_catch":
        min_range = 0.999 * float(np.min(np.asarray(first[0])[:, 4]))
    min_r = None if min_range is None else float(min_range)

    def total(m_arr, returned):
        m = _as_metrics(m_arr, returned)
        obj = _builtin(kind, m) if kind else jnp.asarray(objective(m), float).reshape(())
        # the accuracy objective is the catch distance itself: no return-radius penalty there
        pen = 0.0 if kind == "accuracy" else jnp.mean(jax.nn.relu(m.catch_error_m - return_radius) ** 2)
        if min_r is not None:
            pen = pen + jnp.mean(jax.nn.relu(min_r - m.range_m) ** 2)
        if min_height is not None:
            pen = pen + jnp.mean(jax.nn.relu(min_height - m.low_m) ** 2)
        return obj + penalty * pen, (obj, pen)

    value_grad = jax.jit(jax.value_and_grad(total, has_aux=True))

    opt = optax.adam(learning_rate)
    state = opt.init(s)
    good, lam, nu, predicted = None, _LM_DAMPING, 2.0, 0.0

    def lm_system(m_arr, jac):
        # Gauss-Newton normal equations of the objective in s (see _accuracy_system)
        return _accuracy_system_jit(m_arr, jac, prob.target, min_r, min_height, float(penalty))

    need = 1.0 if n_throws == 1 else 0.95
    history, best, start = [], None, None
    s_good, halvings, keep, lr_scale = None, 0, need, 1.0
    for it in range(steps + 1):
        m, found, jac = first if it == 0 else _metrics_and_jac(prob, s)
        (tot, (obj, pen)), dm = value_grad(m, found)
        obj, pen, tot = float(obj), float(pen), float(tot)
        frac_ret = float(np.mean(np.asarray(found)))
        if start is None:
            if not math.isfinite(tot):
                raise ValueError("design: the starting flight gives a non-finite objective; check the case and throw")
            # steps must return as often as the start did (or 95% of a cloud), a cloud within its
            # sampling noise: 2 points, about one standard error of a 10% loss rate over 256 throws
            keep = min(need, frac_ret - (0.02 if n_throws > 1 else 0.0))
        ok = math.isfinite(tot) and frac_ret >= keep
        feas = ok and pen == 0.0 and frac_ret >= min(need, max(keep, 0.5))
        if start is None:
            start = (np.asarray(s), obj, pen, tot, feas, np.asarray(m), np.asarray(found))
        history.append((obj, pen))
        if progress:
            print(
                f"design step {it:3d}: objective {obj:.5g}, penalty {pen:.3g}, returned {frac_ret:.0%}"
                + ("" if ok or s_good is None else ", rejected: halving the step")
            )
        if ok or s_good is None:
            entry = (np.asarray(s), obj, pen, tot, feas, np.asarray(m), np.asarray(found))
            if best is None or (entry[4], -(obj if entry[4] else tot)) > (best[4], -(best[1] if best[4] else best[3])):
                best = entry
        if it == steps:
            break
        if method == "gauss-newton":
            # Nielsen's damping update (Madsen, Nielsen & Tingleff 2004, "Methods for non-linear
            # least squares problems", sec. 3.2), on the gain ratio of actual to predicted decrease
            if good is None or (ok and tot < good[0]):  # kept: trust the model as far as it held
                if good is not None:
                    gain = (good[0] - tot) / max(predicted, 1e-300)
                    lam, nu = lam * max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3), 2.0
                good = (tot, s, m, found, jac)
            else:  # rejected (higher, non-finite or losing returns): a shorter, steeper step
                lam, nu = lam * nu, nu * 2.0
                if lam > _LM_MAX_DAMPING:
                    break
            step, predicted = _lm_step(lm_system(good[2], good[4]), lam)
            s = good[1] + step
            continue
        if not ok and s_good is not None:  # the step lost the return: go halfway back, keep Adam's state
            halvings += 1
            if halvings > 8:
                break
            s = s_good + 0.5 * (s - s_good)
            if halvings == 1:  # forget the momentum that led there, and take shorter steps from now on
                state, lr_scale = opt.init(s_good), lr_scale * 0.5
            continue
        halvings = 0
        s_good = s
        g = jnp.einsum("nm,nmk->k", dm, jac)
        # unit length: Adam's moments then weigh the steps where a penalty acts (gradients ~100x
        # larger) like the others, and their memory does not push on long after it is met
        g = g / jnp.maximum(jnp.linalg.norm(g), 1e-300)
        upd, state = opt.update(g, state, s)
        s = s + lr_scale * upd
    if best is None:
        best = start

    x_best = np.asarray(prob.to_x(jnp.asarray(best[0])))
    named = {k: float(v) for k, v in zip(order, x_best, strict=True)}
    x_start = {k: float(v) for k, v in zip(order, x0, strict=True)}
    model_d, _ = prob.build(jnp.asarray(x_best))
    throw_d = throw.replace(**{k: named[k] for k in throw_free}).validate()
    designed = case._replace(name=f"{case.name}_designed", model=model_d, throw=throw_d, t_max=float(t_max))
    m_best, m_start = (_as_metrics(e[5], e[6]) for e in (best, start))
    unit = "m^2" if kind == "accuracy" else ("s" if kind else "")
    if best[4]:
        msg = f"objective {start[1]:.4g} -> {best[1]:.4g} {unit}".rstrip() + f" in {len(history) - 1} steps, returning"
    else:
        msg = "no iterate met the constraints (return radius, range, returned flights); the least penalised is returned"
    return DesignResult(
        designed, named, x_start, best[1], start[1], m_best, m_start, bool(best[4]), len(history) - 1, history, msg
    )


def catch_cloud(
    case,
    *,
    throw: Throw | None = None,
    n: int = 4096,
    throw_errors: dict | None = None,
    seed: int = 1,
    catch=(0.0, 0.0),
    catch_height: float = 1.5,
    t_max: float | None = None,
    save_dt: float = 0.01,
    chunk: int = 512,
    rtol: float | None = None,
    atol: float | None = None,
    integrator: Integrator | None = None,
) -> DesignMetrics:
    """Fly ``n`` perturbed throws of a case and return their :class:`DesignMetrics` (numpy).

    The throws are ``throw`` (default the case's) plus independent Gaussian errors
    (``throw_errors``, default :data:`THROW_ERRORS`; ``seed``), flown in chunks of ``chunk``.
    Use it to measure a design on throws the optimiser never saw (a different ``seed``).

    Args:
        case: a :class:`jaxboom.Case` (e.g. ``DesignResult.case``), a case name or a path.
        throw: the nominal release (default the case's).
        n: the number of throws.
        throw_errors: standard deviations (m/s, rev/s, degrees; default :data:`THROW_ERRORS`).
        seed: the random seed.
        catch: the target catch point (x, y), m.
        catch_height: m.
        t_max: s (default the case's).
        save_dt: s between the dense saves.
        chunk: throws per compiled call.
        rtol: the flights' relative tolerance (as in :func:`jaxboom.fly`).
        atol: the flights' absolute tolerance.
        integrator: the flights' settings as one :class:`jaxboom.Integrator`.

    Returns:
        DesignMetrics: numpy arrays with a leading axis of ``n``.

    Example:
        >>> case = jb.load_case("quad", n_elements=2, inflow="none")   # crude and cheap, for the example
        >>> cloud = jb.catch_cloud(case, n=3, chunk=3, t_max=0.5)   # half a second: not back yet
        >>> cloud.catch_error_m.shape, bool(cloud.returned.any())
        ((3,), False)
        >>> bool((cloud.range_m > 5.0).all())   # m: every throw went out
        True
    """
    case = _resolve_case("catch_cloud", case)
    n = check_count("catch_cloud", "n", n)
    chunk = check_count("catch_cloud", "chunk", chunk)
    throw = case.throw if throw is None else throw
    if not isinstance(throw, Throw):
        raise TypeError(f"catch_cloud: throw must be a jaxboom.Throw, got {type(throw).__name__}")
    throw = throw.validate()
    errors = _check_errors("catch_cloud", THROW_ERRORS if throw_errors is None else throw_errors)
    seed = check_count("catch_cloud", "seed", seed, lo=0)
    opts = resolve_integrator(
        "catch_cloud", integrator, loose=dict(rtol=rtol, atol=atol), units="si", default_method="dopri5"
    )
    t_max = float(case.t_max) if t_max is None else t_max
    check_scalar("catch_cloud", "t_max", t_max, lo=0.0)
    check_scalar("catch_cloud", "save_dt", save_dt, lo=0.0)
    c = real_array("catch_cloud", "catch", catch)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError(f"catch_cloud: catch must be (x, y) in m, 2 finite numbers, got {catch!r}")
    from ._fly import fly

    pert = _perturbations(n, errors, seed)
    ts = jnp.linspace(0.0, t_max, int(round(t_max / save_dt)) + 1)
    per = jax.jit(jax.vmap(_flight_metrics, in_axes=(0, 0, 0, 0, None, None)), static_argnums=5)
    out_m, out_f = [], []
    for i in range(0, n, chunk):
        size = min(chunk, n - i)
        pad = chunk - size
        th = Throw(
            *(jnp.pad(float(a) + d[i : i + size], (0, pad), mode="edge") for a, d in zip(throw, pert, strict=True))
        )
        f = fly(
            case.model,
            th,
            t_max,
            ts=jnp.broadcast_to(ts, (chunk,) + ts.shape),
            wind=None if not any(case.wind) else jnp.asarray(case.wind, float),
            integrator=opts,
        )
        m, found = per(f.t, f.position, f.state.velocity, f.reached, jnp.asarray(c, float), float(catch_height))
        out_m.append(np.asarray(m)[:size])
        out_f.append(np.asarray(found)[:size])
    return _as_metrics(np.concatenate(out_m), np.concatenate(out_f))
