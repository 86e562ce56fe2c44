"""Per-flight metrics computed from a saved :class:`Trajectory` (jit- and vmap-friendly)."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from ._checks import is_concrete, real_array
from ._simulate import Trajectory

__all__ = ["FlightSummary", "FlightMetrics", "flight_summary"]


class FlightSummary(NamedTuple):
    """Summary of one flight (dimensionless: lengths in l, times in l / V0).

    - ``t_turn``, ``far_distance``: time and distance of the first local maximum of the
      distance from the launch point (the far end of the first loop); the last reached sample
      when the distance never decreases (then the "closest return" is that same point);
    - ``t_closest``, ``closest_distance``, ``closest_point``: the smallest distance from the
      launch point after ``t_turn`` (refined between samples by a parabola through the three
      samples around the minimum of the squared distance);
    - ``max_height``, ``t_max_height``: top of the flight (X1 is height);
    - ``u_final``, ``Omega3_final``, ``t_end``, ``status``: from the trajectory.

    Attributes:
        t_turn: time of the far end of the first loop (tau).
        far_distance: distance from the launch point there (l).
        t_closest: time of the closest return after ``t_turn`` (tau).
        closest_distance: the closest return (l).
        closest_point: (X1, Y1, Z1) at the closest return (l), shape ``(*batch, 3)``.
        max_height: the top of the flight, X1 (l).
        t_max_height: its time (tau).
        u_final: u at the end of the flight.
        Omega3_final: Omega3 at the end of the flight.
        t_end: the time the flight ended (tau).
        status: the :class:`~jaxboom.Status` code.

    Example:
        >>> traj = jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 1000.0, ts=jnp.linspace(0.0, 1000.0, 501))
        >>> s = jb.flight_summary(traj)
        >>> print(np.round(s.closest_point, 3))   # (X1, Y1, Z1): the last sample of a flight still going out
        [291.116 433.608 468.205]
    """

    t_turn: Float[Array, "*batch"]
    far_distance: Float[Array, "*batch"]
    t_closest: Float[Array, "*batch"]
    closest_distance: Float[Array, "*batch"]
    closest_point: Float[Array, "*batch 3"]
    max_height: Float[Array, "*batch"]
    t_max_height: Float[Array, "*batch"]
    u_final: Float[Array, "*batch"]
    Omega3_final: Float[Array, "*batch"]
    t_end: Float[Array, "*batch"]
    status: Int[Array, "*batch"]


def flight_summary(traj: Trajectory, launch: ArrayLike | None = None) -> FlightSummary:
    """Metrics of a trajectory saved at ``ts`` (needs at least 3 save times).

    ``launch`` is the launch point (X1, Y1, Z1); default: the first saved position. Save times
    after the end of the flight are ignored. Accuracy of the closest approach is limited by
    the save spacing (the parabolic refinement is exact for a locally quadratic distance).
    Batched trajectories (from ``jax.vmap``) are handled by broadcasting over leading axes.

    For many flights without stored trajectories, ``simulate_fast(..., metrics=True)``
    accumulates the same quantities during the flight instead.

    Args:
        traj: a :class:`~jaxboom.Trajectory` with at least 3 save times.
        launch: the launch point (X1, Y1, Z1) in units of l; ``None``: the first saved position.

    Returns:
        FlightSummary: lengths in l, times in l / V0, with the batch shape of ``traj``.

    Raises:
        ValueError: fewer than 3 save times.

    Example:
        >>> traj = jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 1000.0, ts=jnp.linspace(0.0, 1000.0, 501))
        >>> s = jb.flight_summary(traj)
        >>> round(float(s.max_height), 3), round(float(s.far_distance), 3)   # the turn comes at tau = 2372
        (291.116, 693.352)
        >>> jb.Status(int(s.status)).name
        'COMPLETED'
    """
    if not isinstance(traj, Trajectory):
        raise TypeError(f"flight_summary: traj must be a jaxboom.Trajectory, got {type(traj).__name__}")
    pos = traj.position
    if pos.shape[-2] < 3:
        raise ValueError(f"flight_summary needs at least 3 save times, got {pos.shape[-2]}")
    if launch is not None and is_concrete(launch):
        a = real_array("flight_summary", "launch", launch)
        try:
            np.broadcast_to(a, pos.shape[:-2] + (3,))
        except ValueError:
            raise ValueError(f"flight_summary: launch must be (X1, Y1, Z1), got shape {a.shape}") from None
        if a.shape[-1:] != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"flight_summary: launch must be 3 finite numbers (X1, Y1, Z1), got {launch!r}")
    ts = traj.ts
    ok = traj.reached & jnp.all(jnp.isfinite(pos), axis=-1)
    x0 = pos[..., 0, :] if launch is None else jnp.broadcast_to(jnp.asarray(launch, pos.dtype), pos[..., 0, :].shape)
    pos_ok = jnp.where(ok[..., None], pos, x0[..., None, :])
    d2 = jnp.sum((pos_ok - x0[..., None, :]) ** 2, axis=-1)
    n = d2.shape[-1]
    idx = jnp.arange(n)
    # First local maximum of the distance (first sample followed by a decrease).
    dec = (jnp.diff(d2, axis=-1) < 0) & ok[..., 1:]
    last = jnp.max(jnp.where(ok, idx, 0), axis=-1)  # last sample reached before the flight ended
    i_turn = jnp.where(jnp.any(dec, axis=-1), jnp.argmax(dec, axis=-1), last)
    after = (idx >= i_turn[..., None]) & ok
    i_min = jnp.argmin(jnp.where(after, d2, jnp.inf), axis=-1)
    # Parabolic refinement on the three samples around i_min (skipped at the ends).
    j = jnp.clip(i_min, 1, n - 2)
    take = lambda a, k: jnp.take_along_axis(a, k[..., None], axis=-1)[..., 0]
    ya, yb, yc = take(d2, j - 1), take(d2, j), take(d2, j + 1)
    ta, tb, tc = take(ts, j - 1), take(ts, j), take(ts, j + 1)
    h = 0.5 * (tc - ta)
    curv = ya - 2 * yb + yc
    interior = (i_min == j) & take(ok, j + 1) & take(ok, j - 1) & (curv > 0)
    s = jnp.where(interior, 0.5 * (ya - yc) / jnp.where(curv > 0, curv, 1.0), 0.0)
    s = jnp.clip(s, -1.0, 1.0)
    # Vertex of the parabola through (-h, ya), (0, yb), (h, yc) (uniform save spacing assumed).
    d2_min = jnp.where(interior, yb - (ya - yc) ** 2 / (8 * jnp.where(curv > 0, curv, 1.0)), take(d2, i_min))
    t_min = jnp.where(interior, tb + s * h, take(ts, i_min))
    # Closest point: quadratic (Lagrange) interpolation of the positions at the refined time.
    la, lb, lc = 0.5 * s * (s - 1), 1 - s * s, 0.5 * s * (s + 1)
    pa, pb, pc = (jnp.take_along_axis(pos_ok, k[..., None, None], axis=-2)[..., 0, :] for k in (j - 1, j, j + 1))
    p_interp = la[..., None] * pa + lb[..., None] * pb + lc[..., None] * pc
    p_min = jnp.where(
        interior[..., None], p_interp, jnp.take_along_axis(pos_ok, i_min[..., None, None], axis=-2)[..., 0, :]
    )
    height = jnp.where(ok, pos[..., 0], -jnp.inf)
    i_top = jnp.argmax(height, axis=-1)
    return FlightSummary(
        t_turn=take(ts, i_turn),
        far_distance=jnp.sqrt(take(d2, i_turn)),
        t_closest=t_min,
        closest_distance=jnp.sqrt(jnp.maximum(d2_min, 0.0)),
        closest_point=p_min,
        max_height=take(height, i_top),
        t_max_height=take(ts, i_top),
        u_final=traj.final.u,
        Omega3_final=traj.final.Omega3,
        t_end=traj.t_end,
        status=traj.status,
    )


class FlightMetrics(NamedTuple):
    """Metrics accumulated during the flight by the fused engine (``simulate_fast(metrics=True)``).

    Dimensionless like :class:`FlightSummary` (lengths in l, times in l / V0), from every
    accepted step rather than from saved samples, so a sweep stores no trajectory:

    - ``t_turn``, ``far_distance``: the start of the first step over which the distance from the
      launch point decreases, and the distance there (the far end of the first loop). A
      flight whose distance never decreases has ``t_turn = t_end`` and its end point;
    - ``t_closest``, ``closest_distance``, ``closest_point``: the closest approach to the launch
      point after the turn, exact on each step's chord;
    - ``max_height``, ``t_max_height``: the top of the flight (X1 is height) at step ends;
    - ``max_range``: the largest horizontal distance (Y1, Z1) from the launch point at step ends.
    """

    t_turn: Float[Array, "*batch"]
    far_distance: Float[Array, "*batch"]
    t_closest: Float[Array, "*batch"]
    closest_distance: Float[Array, "*batch"]
    closest_point: Float[Array, "*batch 3"]
    max_height: Float[Array, "*batch"]
    t_max_height: Float[Array, "*batch"]
    max_range: Float[Array, "*batch"]
