"""The front door of the full rigid-body models: :func:`fly` -> :class:`Flight` (SI units).

A body model (:class:`jaxboom.models.BladeElement`) flies through the same fused engine as
the semi-body models (:mod:`jaxboom._engine`, layout ``"body"``): lanes of flights, saves at
``ts``, ground contact with the landing point, statuses and on-the-fly metrics, forward-mode
derivatives. The loop's step is explicit (Dopri5): the loads of a non-averaged rotor vary at N
times the spin, and no split makes them cheaper to integrate.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from ._body import BodyState, Throw, check_throw_geometry, initial_state
from ._checks import check_field, is_concrete
from ._engine import Config, solve_body
from ._engine._tableaus import TABLEAUS, Explicit
from ._fused import metrics_of
from ._simulate import Status

__all__ = ["Flight", "fly", "BODY_METHODS", "summarize", "write_csv"]

BODY_METHODS = tuple(k for k, v in TABLEAUS.items() if isinstance(v, Explicit))


class Flight(eqx.Module):
    """A flight of a body model, SI units (leaves have a leading batch axis for a batch).

    - ``t`` (s): save times (n,); ``state``: :class:`BodyState` at ``t`` (``inf`` after the end);
    - ``final``: the state at ``t_end`` (s); ``status``: :class:`jaxboom.Status` code;
    - ``n_steps``: accepted steps; ``metrics``: :class:`jaxboom.FlightMetrics` in metres and
      seconds (``closest_point`` as (x, y, z)) with ``metrics=True``, else None.
    """

    t: Float[Array, "*batch n"]
    state: BodyState
    final: BodyState
    t_end: Float[Array, "*batch"]
    status: Int[Array, "*batch"]
    n_steps: Int[Array, "*batch"]
    metrics: object = None

    @property
    def position(self):
        return self.state.position

    @property
    def speed(self):
        return jnp.linalg.norm(self.state.velocity, axis=-1)

    @property
    def reached(self):
        return self.t <= self.t_end[..., None]

    def messages(self):
        """Plain-language status, one string (a list for a batch); "reached t1" is t_max here."""
        codes = np.asarray(self.status)
        if codes.ndim == 0:
            return Status(int(codes)).message
        return [Status(int(c)).message for c in codes.ravel()]


def _batch_n(throw_or_state, wind) -> tuple[int, bool]:
    if isinstance(throw_or_state, Throw):
        shapes = {f: np.shape(getattr(throw_or_state, f)) for f in Throw._fields}
    else:
        shapes = {f: np.shape(getattr(throw_or_state, f))[:-1] for f in BodyState._fields}
    if wind is not None:
        shapes["wind"] = np.shape(wind)[:-1]
    bad = {k: v for k, v in shapes.items() if len(v) > 1}
    if bad:
        raise ValueError(f"fly: fields may have at most one leading batch axis, got {bad}")
    sizes = {v[0] for v in shapes.values() if v}
    if len(sizes) > 1:
        raise ValueError(f"fly: batched fields disagree on the batch size: { {k: v for k, v in shapes.items() if v} }")
    return (sizes.pop(), True) if sizes else (1, False)


def fly(
    model,
    throw,
    t_max: float,
    *,
    ts=None,
    wind=None,
    method: str = "dopri5",
    rtol: float = 1e-6,
    atol: float = 1e-6,
    dt0=None,
    lanes: int = 256,
    devices: int = 1,
    max_steps: int = 200_000,
    stop_at_ground: bool = True,
    save: str = "clip",
    metrics: bool = False,
) -> Flight:
    """Fly a body model (:class:`jaxboom.models.BladeElement`) from a release, to ``t_max`` seconds.

    Args:
        model: the boomerang and its aerodynamics (a body model with ``rates``).
        throw: a :class:`jaxboom.Throw` (fields scalars or (B,) arrays; the model's
            boomerang's ``hand`` sets the spin sense) or a :class:`BodyState`.
        t_max: end time (s); ``ts``: save times (s), (n,) or (B, n), in [0, t_max].
        wind: steady wind (m/s, world axes), (3,) or (B, 3).
        method: an explicit tableau (``"dopri5"``); rtol/atol: tolerances of the RMS norm over
            the 13 state components (m, m/s, quaternion, rad/s).
        lanes, devices, max_steps, stop_at_ground, save, metrics: as in
            :func:`jaxboom.simulate_fast`. The flight stops at z = 0 with ``stop_at_ground``.

    Returns:
        A :class:`Flight`. Pure JAX: forward-mode derivatives (``jax.jvp``/``jax.jacfwd``)
        reach the saved states, the final state, the landing point and the metrics.
    """
    from ._fused import SAVE_MODES, check_ts, check_wind

    if not hasattr(model, "rates"):
        raise TypeError(f"fly: model must be a body model (e.g. models.BladeElement), got {type(model).__name__}")
    if method not in BODY_METHODS:
        raise ValueError(f"fly: method must be one of {BODY_METHODS} (explicit), got {method!r}")
    if save not in SAVE_MODES:
        raise ValueError(f"fly: save must be one of {SAVE_MODES}, got {save!r}")
    check_field("fly", "t_max", t_max, lo=0.0)
    check_field("fly", "rtol", rtol, lo=0.0, hi=1.0)
    check_field("fly", "atol", atol, lo=0.0)
    for name, v in (("lanes", lanes), ("max_steps", max_steps), ("devices", devices)):
        if isinstance(v, bool) or not (isinstance(v, (int, np.integer)) and v >= 1):
            raise ValueError(f"fly: {name} must be a positive integer, got {v!r}")
    if isinstance(throw, Throw):
        throw.validate()
        check_throw_geometry(throw)
        state0 = initial_state(throw, model.boomerang.hand)
    elif isinstance(throw, BodyState):
        state0 = throw
    else:
        raise TypeError(f"fly: throw must be a jaxboom.Throw or a BodyState, got {type(throw).__name__}")
    n, batched = _batch_n(throw, wind)
    check_wind("fly", wind, n)
    if ts is not None:
        check_ts("fly", ts, 0.0, t_max, n)
        if np.ndim(ts) == 2:
            batched = True
    z0 = state0.position[..., 2]
    if stop_at_ground and is_concrete(z0) and np.any(np.asarray(z0) <= 0):
        raise ValueError("fly: the release height must be > 0 when stop_at_ground=True")
    n_save = 0 if ts is None else int(np.shape(ts)[-1])
    cfg = Config(
        method=method,
        rtol=float(rtol),
        atol=float(atol),
        lanes=int(lanes),
        max_steps=int(max_steps),
        stop_at_ground=bool(stop_at_ground),
        u_min=0.0,
        has_gamma=False,
        save=save,
        n_save=n_save,
        metrics=bool(metrics),
        devices=int(devices),
        layout="body",
    )
    wind_a = jnp.zeros(3) if wind is None else jnp.asarray(wind, float)
    res = solve_body(model, state0, 0.0, t_max, None if ts is None else jnp.asarray(ts), wind_a, dt0, n, cfg)
    return _flight(res, ts, n, batched, cfg)


def _flight(res, ts, n, batched, cfg) -> Flight:
    from ._engine._body_layout import state_of

    final = state_of(res["Y"])  # leaves (n, k)
    tf = res["t"]
    if cfg.n_save:
        saved = state_of(res["save"])  # rows (13, n, n_save) -> leaves (n, n_save, k)
        t = jnp.broadcast_to(jnp.asarray(ts, tf.dtype), (n, cfg.n_save))
    else:
        saved = jax.tree_util.tree_map(lambda a: a[:, None, :], final)
        t = tf[:, None]
    metrics = None
    if cfg.metrics:
        m = res["metrics"]
        metrics = metrics_of(m, jnp.stack([m.cy, m.cz, m.cx], axis=-1))  # rows were (z, x, y)
    out = Flight(t=t, state=saved, final=final, t_end=tf, status=res["status"], n_steps=res["steps"], metrics=metrics)
    if not batched:
        out = jax.tree_util.tree_map(lambda a: a[0], out)
    return out


def summarize(flight: Flight, catch_height: float = 1.5) -> dict:
    """Numbers of one flight saved densely at ``t`` (numpy; SI): what a thrower asks.

    - ``t_end_s``, ``status``; ``far_m`` (largest horizontal distance from the thrower) and
      ``t_far_s``; ``top_m`` (highest z); ``land_m`` (horizontal distance of the end point);
    - ``closest_m``, ``t_closest_s``: the closest approach (3-D, to the release point) after
      the far point, from the samples;
    - the catch: the last downward crossing of ``catch_height`` after the far point
      (linear between samples): ``catch_m`` (its horizontal distance from the thrower),
      ``t_catch_s``, ``catch_speed_mps``; NaN when the flight never comes down through it;
    - ``release_speed_mps``, ``spin_start_rps``, ``spin_end_rps``.
    """
    ok = np.asarray(flight.reached) & np.all(np.isfinite(np.asarray(flight.position)), axis=-1)
    t = np.asarray(flight.t)[ok]
    p = np.asarray(flight.position)[ok]
    v = np.linalg.norm(np.asarray(flight.state.velocity)[ok], axis=-1)
    spin = np.asarray(flight.state.omega)[ok][:, 2] / (2 * np.pi)
    horiz = np.hypot(p[:, 0], p[:, 1])
    i_far = int(np.argmax(horiz))
    rel = p - p[0]
    d = np.linalg.norm(rel, axis=-1)
    i_close = i_far + int(np.argmin(d[i_far:]))
    out = dict(
        t_end_s=float(np.asarray(flight.t_end)),
        status=Status(int(np.asarray(flight.status))).name,
        far_m=float(horiz[i_far]),
        t_far_s=float(t[i_far]),
        top_m=float(p[:, 2].max()),
        land_m=float(np.hypot(*np.asarray(flight.final.position)[:2])),
        closest_m=float(d[i_close]),
        t_closest_s=float(t[i_close]),
        release_speed_mps=float(v[0]),
        spin_start_rps=float(abs(spin[0])),
        spin_end_rps=float(abs(spin[-1])),
        catch_m=float("nan"),
        t_catch_s=float("nan"),
        catch_speed_mps=float("nan"),
    )
    z = p[:, 2] - catch_height
    down = np.nonzero((z[:-1] >= 0) & (z[1:] < 0))[0]
    down = down[down >= i_far]
    if down.size:
        i = int(down[-1])
        s = z[i] / (z[i] - z[i + 1])
        pc = p[i] + s * (p[i + 1] - p[i])
        out.update(
            catch_m=float(np.hypot(pc[0], pc[1])),
            t_catch_s=float(t[i] + s * (t[i + 1] - t[i])),
            catch_speed_mps=float(v[i] + s * (v[i + 1] - v[i])),
        )
    return out


def write_csv(flight: Flight, path) -> None:
    """``t_s, x_m, y_m, z_m, speed_mps`` (+ ``vx_mps, vy_mps, vz_mps, spin_rps``) of the saved samples."""
    ok = np.asarray(flight.reached) & np.all(np.isfinite(np.asarray(flight.position)), axis=-1)
    t = np.asarray(flight.t)[ok]
    p = np.asarray(flight.position)[ok]
    vel = np.asarray(flight.state.velocity)[ok]
    spin = np.asarray(flight.state.omega)[ok][:, 2] / (2 * np.pi)
    table = np.column_stack([t, p, np.linalg.norm(vel, axis=-1), vel, spin])
    header = "t_s,x_m,y_m,z_m,speed_mps,vx_mps,vy_mps,vz_mps,spin_rps"
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.9g")
