"""Integration of a model with diffrax: :func:`simulate`, :class:`Trajectory`, :class:`Status`."""

from __future__ import annotations

import dataclasses
import enum
import sys
from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ._checks import check_scalar, is_concrete, real_array
from ._controller import GuardedPIDController, _all_finite
from ._options import Integrator, default_tolerances, resolve_integrator
from ._params import Params
from ._state import State
from .models import get_rhs, needs_gamma

__all__ = ["Status", "Trajectory", "simulate"]


class Status(enum.IntEnum):
    """How a flight ended. Stored per trajectory as an integer in :attr:`Trajectory.status`.

    The integrators never raise for a flight that ends early (they cannot, under ``jit`` or
    ``vmap``): they record one of these codes per flight instead, and
    :meth:`Trajectory.messages` spells it out.

    Attributes:
        COMPLETED: 0, reached t1.
        GROUND: 1, the centre of mass reached X1 = 0 (found by an event with root finding).
        STALLED: 2, u fell below ``u_min``: the model (which divides by u) is no longer valid.
        MAX_STEPS: 3, the solver used ``max_steps`` steps before t1.
        FAILED: 4, non-finite state or another solver failure.

    Example:
        >>> jb.Status(1).name, jb.Status.GROUND.message
        ('GROUND', 'hit the ground (X1 = 0)')
        >>> int(jb.Status.MAX_STEPS)
        3
    """

    COMPLETED = 0  #: reached t1
    GROUND = 1  #: the centre of mass reached X1 = 0 (found by a diffrax event with root finding)
    STALLED = 2  #: u fell below ``u_min``: the model (which divides by u) is no longer valid
    MAX_STEPS = 3  #: the solver used ``max_steps`` steps before t1
    FAILED = 4  #: non-finite state or another solver failure

    @property
    def message(self) -> str:
        """The status in plain language, e.g. ``'reached t1'``."""
        return _MESSAGES[self]


_MESSAGES = {
    Status.COMPLETED: "reached t1",
    Status.GROUND: "hit the ground (X1 = 0)",
    Status.STALLED: "stalled: u fell below u_min, where the model is not valid",
    Status.MAX_STEPS: "failed: step limit (max_steps) reached before t1",
    Status.FAILED: "failed: non-finite state or solver error",
}


class Trajectory(eqx.Module):
    """Result of :func:`simulate` (leaves gain leading batch axes under ``jax.vmap``).

    - ``ts``: save times, shape (n,); with ``ts=None`` in :func:`simulate`, n = 1 and the
      single entry is ``t_end``.
    - ``state``: :class:`State` at ``ts`` (leaves of shape (n,), ``q`` of shape (n, 4)). Save
      times after the flight ended (``ts > t_end``) hold ``inf`` (diffrax's convention); see
      :attr:`reached`.
    - ``final``: :class:`State` at ``t_end``.
    - ``t_end``: time at which the flight ended (t1, the ground-contact time, or the last time
      reached).
    - ``status``: :class:`Status` code (int32).
    - ``n_steps``: accepted solver steps.
    - ``metrics``: :class:`~jaxboom.FlightMetrics` accumulated during the flight
      (``simulate_fast(..., metrics=True)`` and the jobs built on it), else None.

    :func:`~jaxboom.simulate_fast` and :func:`~jaxboom.simulate_batch` return the same class,
    with the batch axes of their inputs leading.

    Attributes:
        ts: save times, shape ``(*batch, n)`` (tau, units of l / V0).
        state: the :class:`State` at ``ts``; ``inf`` after the end of the flight.
        final: the :class:`State` at ``t_end``.
        t_end: the time the flight ended, shape ``batch``.
        status: :class:`Status` codes (int32), shape ``batch``.
        n_steps: accepted solver steps, shape ``batch``.
        metrics: ``FlightMetrics`` accumulated in flight, or ``None``.

    Example:
        >>> traj = jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 1000.0, ts=jnp.linspace(0.0, 1000.0, 501))
        >>> traj.position.shape, traj.euler.shape   # (n, 3): X1 (height), Y1, Z1; theta, sigma, psi
        ((501, 3), (501, 3))
        >>> print(traj.position[-1].round(3))   # at tau = 1000, units of l
        [291.116 433.608 468.205]
        >>> traj.messages(), bool(traj.reached.all())
        ('reached t1', True)
    """

    ts: Float[Array, "*batch n"]
    state: State
    final: State
    t_end: Float[Array, "*batch"]
    status: Int[Array, "*batch"]
    n_steps: Int[Array, "*batch"]
    metrics: object = None

    @property
    def position(self) -> Float[Array, "*batch n 3"]:
        """(X1, Y1, Z1) at ``ts``, in units of l (X1 is height)."""
        return self.state.position

    @property
    def euler(self) -> Float[Array, "*batch n 3"]:
        """(theta, sigma, psi) at ``ts``, radians."""
        return self.state.euler

    @property
    def reached(self) -> Bool[Array, "*batch n"]:
        """True where the save time was reached before the flight ended."""
        return self.ts <= self.t_end[..., None]

    def messages(self) -> list[str] | str:
        """Plain-language status, one string (or a nested list for batched trajectories).

        Returns:
            str | list: :attr:`Status.message` of each flight, e.g. ``'reached t1'`` or
            ``'hit the ground (X1 = 0)'``; nested lists with the batch shape.
        """
        codes = np.asarray(self.status)
        if codes.ndim == 0:
            return Status(int(codes)).message
        return np.vectorize(lambda c: Status(int(c)).message, otypes=[object])(codes).tolist()


def _ground(t, y, args, **kwargs):
    return y.X1


class _WithWind(eqx.Module):
    """Right-hand side plus a steady wind drift of the centre of mass."""

    rhs: Callable
    wind: Array

    def __call__(self, t, y, args):
        d = self.rhs(t, y, args)
        return dataclasses.replace(d, X1=d.X1 + self.wind[0], Y1=d.Y1 + self.wind[1], Z1=d.Z1 + self.wind[2])


class _Stalled(eqx.Module):
    """Boolean event: u below ``u_min`` or a non-finite state (u_min is data, so jit caches hit)."""

    u_min: Array

    def __call__(self, t, y, args, **kwargs):
        return (y.u < self.u_min) | ~_all_finite(y)


def check_span(who: str, t0, t1, rtol, atol) -> None:
    """Finite times with t1 > t0 and non-negative tolerances (ValueError naming ``who``)."""
    check_scalar(who, "rtol", rtol, lo=0.0)
    check_scalar(who, "atol", atol, lo=0.0)
    check_scalar(who, "t0", t0)
    check_scalar(who, "t1", t1)
    if is_concrete(t0) and is_concrete(t1) and not float(t1) > float(t0):
        raise ValueError(f"{who}: t1 must be greater than t0 (t0={float(t0)}, t1={float(t1)})")


def _check_inputs(params, state0, t0, t1, ts, rtol, atol):
    if not isinstance(params, Params):
        raise TypeError(f"params must be a jaxboom.Params, got {type(params).__name__}")
    if not isinstance(state0, State):
        raise TypeError(f"state0 must be a jaxboom.State, got {type(state0).__name__}")
    shapes = {f"params.{n}": jnp.shape(getattr(params, n)) for n in Params.fields()}
    shapes |= {f"state0.{n}": jnp.shape(getattr(state0, n)) for n in State.fields() if n != "q"}
    if state0.gamma is not None:
        shapes["state0.gamma"] = jnp.shape(state0.gamma)
    shapes["state0.q"] = jnp.shape(state0.q)[:-1]
    batched = {n: s for n, s in shapes.items() if s != ()}
    if batched:
        raise ValueError(
            f"simulate flies one boomerang but these fields are batched: {batched}; use jax.vmap(simulate) for batches"
        )
    state0.validate()
    check_span("simulate", t0, t1, rtol, atol)
    if ts is not None and is_concrete(ts):
        a = real_array("simulate", "ts", ts)
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"simulate: ts must be a non-empty 1-D array, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("simulate: ts must be finite")
        if np.any(np.diff(a) < 0):
            raise ValueError("simulate: ts must be non-decreasing")
        if is_concrete(t0) and is_concrete(t1) and (a[0] < float(t0) or a[-1] > float(t1)):
            raise ValueError(f"simulate: ts must lie in [t0, t1] = [{float(t0)}, {float(t1)}], got [{a[0]}, {a[-1]}]")


def validate_flight(
    params,
    state0,
    t1,
    *,
    ts=None,
    model="averaged",
    rtol=None,
    atol=None,
    t0=0.0,
    stop_at_ground=True,
    u_min=1e-2,
    solver=None,
    **_ignored,
) -> None:
    """The input checks of :func:`simulate`, without flying (raises ``ValueError``/``TypeError``)."""
    check_scalar("simulate", "u_min", u_min, lo=0.0, lo_open=False)
    if solver is not None and not isinstance(solver, diffrax.AbstractSolver):
        raise TypeError(f"simulate: solver must be a diffrax solver (e.g. Tsit5()), got {type(solver).__name__}")
    rtol0, atol0 = default_tolerances()
    _check_inputs(params, state0, t0, t1, ts, rtol0 if rtol is None else rtol, atol0 if atol is None else atol)
    if is_concrete(state0.X1) and stop_at_ground and float(state0.X1) <= 0:
        raise ValueError(f"State.X1 must be > 0 when stop_at_ground=True (launch height), got {float(state0.X1)}")
    get_rhs(model)


def simulate(
    params: Params,
    state0: State,
    t1: float | ArrayLike,
    *,
    ts: ArrayLike | None = None,
    model: str | Callable = "averaged",
    rtol: float | None = None,
    atol: float | None = None,
    t0: float | ArrayLike = 0.0,
    solver: diffrax.AbstractSolver | None = None,
    dt0: float | None = None,
    max_steps: int | None = None,
    stop_at_ground: bool = True,
    u_min: float = 1e-2,
    adjoint: diffrax.AbstractAdjoint | None = None,
    progress: bool | diffrax.AbstractProgressMeter = False,
    wind: ArrayLike | None = None,
    method: str | None = None,
    integrator: Integrator | None = None,
) -> Trajectory:
    """Fly one boomerang from ``state0`` over tau in [t0, t1] (dimensionless time V0 t / l).

    Integrates ``model``'s pure right-hand side with diffrax (default Tsit5 with a PID step
    controller at ``rtol``/``atol``), saving at ``ts`` (or only the final state when
    ``ts is None``). The flight stops early, without raising, when the centre of mass reaches
    the ground (``X1 = 0``, located by a root-finding event; disable with
    ``stop_at_ground=False``) or when ``u < u_min`` or the state becomes non-finite; the
    reason is in :attr:`Trajectory.status`. Step-limit failures are reported the same way.

    Works under ``jax.jit``, ``jax.vmap`` (over params and/or state0) and ``jax.grad``
    (reverse mode through diffrax's checkpointed adjoint; pass
    ``adjoint=diffrax.ForwardMode()`` for ``jax.jvp``/``jax.jacfwd``). For reference results
    enable float64 (``jax.config.update("jax_enable_x64", True)``) before creating arrays.

    The equations are d state / d tau = f(state; params): for a :class:`~jaxboom.models.LoadsModel`
    the model's loads through the rigid-body core (:func:`jaxboom.rigid_body_rhs`), e.g.
    dOmega3/dtau = chi m_zeta / J and d(X1, Y1, Z1)/dtau = u R(q) (0, cos phi, sin phi). Lengths
    are in units of the tip radius l, times in l / V0. For many flights the fused engine
    (:func:`jaxboom.simulate_fast`) is faster; this is the reference it is tested against.

    Args:
        params: a single (unbatched) :class:`Params`.
        state0: the initial :class:`State`.
        t1: final time (> t0).
        ts: non-decreasing save times in [t0, t1], or None.
        t0: initial time (default 0).
        model: ``"averaged"`` (corrected closed form), ``"printed"`` (the paper's
            equations as printed), ``"strip"`` (gamma-averaged strip theory by quadrature),
            ``"blade"`` (unaveraged, blade angle in the state), or a callable
            ``rhs(t, state, params) -> State`` such as ``models.Strip(law=models.BoundedLaw())``.
        rtol: relative tolerance of the step-size controller (default 1e-6 in float64, 1e-5
            in float32: :class:`jaxboom.Integrator`; below ten machine epsilons it warns,
            :class:`jaxboom.ToleranceWarning`).
        atol: absolute tolerance, units of the state (default 1e-9 in float64, 1e-6 in
            float32).
        solver: a diffrax solver (default ``diffrax.Tsit5()``).
        method: a diffrax solver by name (``"tsit5"``, ``"dopri5"``, ``"dopri8"``,
            ``"kvaerno5"``), instead of ``solver``.
        dt0: initial step (default: chosen by diffrax).
        max_steps: step limit (default 200,000); exceeding it sets ``Status.MAX_STEPS``.
        integrator: method, tolerances, first step and step limit as one
            :class:`jaxboom.Integrator` (instead of the loose keywords; not both).
        stop_at_ground: stop at X1 = 0 (``Status.GROUND``).
        u_min: stop with ``Status.STALLED`` when u drops below this.
        adjoint: a diffrax adjoint (default ``diffrax.RecursiveCheckpointAdjoint()``).
        wind: steady, uniform wind (W_X, W_Y, W_Z) in the fixed frame (X up), in units of V0.
            The state's u and phi are then the velocity *relative to the air*: the dynamics
            are unchanged (a uniform steady wind is a Galilean change of frame) and the
            ground track drifts, d(X1, Y1, Z1)/dtau = u R (0, cos phi, sin phi) + wind.
        progress: ``True`` shows progress (a tqdm bar on a terminal, a line per 10% otherwise);
            or pass any diffrax progress meter. Meant for single, un-vmapped flights.

    Returns:
        Trajectory: the states at ``ts`` (``inf`` after the end of the flight), the final
        state at ``t_end``, the :class:`Status` and the number of steps (JAX arrays).

    Raises:
        TypeError: ``params`` or ``state0`` of the wrong type, or ``integrator`` not an
            :class:`jaxboom.Integrator`.
        ValueError: batched ``params``/``state0`` (use ``jax.vmap``, :func:`jaxboom.simulate_batch`
            or :func:`jaxboom.simulate_fast`), ``t1 <= t0``, bad ``ts`` (empty, not 1-D, not
            finite, decreasing, outside [t0, t1]), an unknown model or method, both
            ``solver`` and ``method``, both ``integrator`` and loose keywords, out-of-range
            tolerances, or X1 <= 0 at launch with ``stop_at_ground``. Concrete values only:
            under ``jit`` a failing flight reports its :class:`Status` instead.

    Example:
        >>> traj = jb.simulate(jb.Params.paper(), jb.State.paper(), 10.0, ts=jnp.linspace(0.0, 10.0, 5))
        >>> print(traj.position[-1].round(3))   # (X1, Y1, Z1) at tau = 10, units of l
        [20.235  9.958  0.412]
        >>> traj.messages(), jb.Status(int(traj.status)).name
        ('reached t1', 'COMPLETED')
    """
    opts = resolve_integrator(
        "simulate", integrator, loose=dict(method=method, rtol=rtol, atol=atol, dt0=dt0, max_steps=max_steps)
    )
    rtol, atol, dt0, max_steps = opts.rtol, opts.atol, opts.dt0, opts.max_steps
    if opts.method is not None:
        if solver is not None:
            raise ValueError("simulate: give solver= (a diffrax solver) or a method name, not both")
        if opts.method not in _SOLVERS:
            raise ValueError(f"simulate: method must be one of {tuple(_SOLVERS)}, got {opts.method!r}")
        solver = _SOLVERS[opts.method]()
    validate_flight(
        params,
        state0,
        t1,
        ts=ts,
        model=model,
        rtol=rtol,
        atol=atol,
        t0=t0,
        stop_at_ground=stop_at_ground,
        u_min=u_min,
        solver=solver,
    )
    rhs = get_rhs(model)
    if wind is not None:
        if is_concrete(wind):
            w = real_array("simulate", "wind", wind)
            if w.shape != (3,) or not np.all(np.isfinite(w)):
                raise ValueError(f"simulate: wind must be 3 finite numbers (W_X, W_Y, W_Z), got {wind!r}")
        rhs = _WithWind(rhs, jnp.asarray(wind))
    if needs_gamma(model) and state0.gamma is None:
        state0 = dataclasses.replace(state0, gamma=0.0)
    params = jax.tree_util.tree_map(jnp.asarray, params)
    state0 = jax.tree_util.tree_map(jnp.asarray, state0)
    dtype = jnp.result_type(state0.u, float)
    t0 = jnp.asarray(t0, dtype)
    t1 = jnp.asarray(t1, dtype)
    stalled = _Stalled(jnp.asarray(u_min, dtype))
    conds = (_ground, stalled) if stop_at_ground else (stalled,)
    event = diffrax.Event(
        cond_fn=conds,
        root_finder=optx.Newton(rtol=rtol, atol=atol),
        direction=(False, None) if stop_at_ground else (None,),
    )
    keep_ts = ts is not None
    subs = [diffrax.SubSaveAt(t1=True)]
    if keep_ts:
        subs.append(diffrax.SubSaveAt(ts=jnp.asarray(ts, dtype)))
    saveat = diffrax.SaveAt(subs=subs)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(rhs),
        solver if solver is not None else diffrax.Tsit5(),
        t0=t0,
        t1=t1,
        dt0=dt0,
        y0=state0,
        args=params,
        saveat=saveat,
        stepsize_controller=GuardedPIDController(diffrax.PIDController(rtol=rtol, atol=atol)),
        event=event,
        max_steps=max_steps,
        adjoint=adjoint if adjoint is not None else diffrax.RecursiveCheckpointAdjoint(),
        throw=False,
        progress_meter=_progress_meter(progress),
    )
    final = jax.tree_util.tree_map(lambda x: x[0], sol.ys[0])
    t_end = sol.ts[0][0]
    states, save_ts = (sol.ys[1], sol.ts[1]) if keep_ts else (sol.ys[0], sol.ts[0])
    status = _status(sol, final, stop_at_ground)
    return Trajectory(
        ts=save_ts, state=states, final=final, t_end=t_end, status=status, n_steps=sol.stats["num_accepted_steps"]
    )


_SOLVERS = {"tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5, "dopri8": diffrax.Dopri8, "kvaerno5": diffrax.Kvaerno5}


def _progress_meter(progress) -> diffrax.AbstractProgressMeter:
    if isinstance(progress, diffrax.AbstractProgressMeter):
        return progress
    if not progress:
        return diffrax.NoProgressMeter()
    if sys.stderr.isatty():
        return diffrax.TqdmProgressMeter()
    return diffrax.TextProgressMeter(minimum_increase=0.1)


def _status(sol, final: State, stop_at_ground: bool) -> Int[Array, ""]:
    """Map diffrax's result and event mask to a :class:`Status` code."""
    R = diffrax.RESULTS
    finite = _all_finite(final)
    event = sol.result == R.event_occurred
    if stop_at_ground:
        ground, stall = sol.event_mask
    else:
        ground, stall = jnp.array(False), sol.event_mask[0]
    code = jnp.where(sol.result == R.successful, Status.COMPLETED, Status.FAILED)
    code = jnp.where(sol.result == R.max_steps_reached, Status.MAX_STEPS, code)
    code = jnp.where(event & stall, Status.STALLED, code)
    code = jnp.where(event & ground & ~stall, Status.GROUND, code)
    code = jnp.where(finite, code, Status.FAILED)
    return code.astype(jnp.int32)
