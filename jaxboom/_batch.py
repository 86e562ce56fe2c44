"""Batched flights: :func:`simulate_batch` (chunked, compiled once, spread over local devices)."""

from __future__ import annotations

import functools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._checks import real_array
from ._options import DEFAULT_MAX_STEPS, check_devices, resolve_integrator
from ._params import Params
from ._simulate import Trajectory, simulate, validate_flight
from ._state import State

__all__ = ["simulate_batch", "batch_size_of", "broadcast_batch"]


def _fields(params: Params, state0: State) -> tuple[dict, dict]:
    p = {f: getattr(params, f) for f in Params.fields()}
    s = {f: getattr(state0, f) for f in State.fields()}
    if state0.gamma is not None:
        s["gamma"] = state0.gamma
    return p, s


def batch_size_of(params: Params, state0: State) -> int:
    """The common leading batch size of the fields (1 when nothing is batched).

    Every field is either unbatched (a scalar; ``q`` of shape (4,)) or has the same leading
    axis of length B; anything else raises ``ValueError`` naming the fields.
    """
    from ._fused import batch_size

    return batch_size("simulate_batch", params, state0)[0]


def broadcast_batch(params: Params, state0: State, start: int, stop: int, size: int) -> tuple[Params, State]:
    """Rows [start, stop) of the (broadcast) batch, padded to ``size`` rows by repeating the last row."""
    idx = np.minimum(np.arange(start, start + size), stop - 1)

    def take(x, core):
        a = np.asarray(x)
        if a.ndim == core:  # unbatched: broadcast
            return np.broadcast_to(a, (size,) + a.shape)
        return a[idx]

    p, s = _fields(params, state0)
    P = Params(**{k: take(v, 0) for k, v in p.items()})
    S = State(**{k: take(v, 1 if k == "q" else 0) for k, v in s.items()})
    return P, S


@functools.lru_cache(maxsize=32)
def _compiled(kwargs_key, n_devices):
    kwargs = dict(kwargs_key)
    ts = kwargs.pop("ts")
    ts = None if ts is None else jnp.asarray(np.frombuffer(ts[0], dtype=ts[1]))
    t1 = kwargs.pop("t1")

    def one(p, s):
        return simulate(p, s, t1, ts=ts, **kwargs)

    return jit_over_devices(jax.vmap(one), n_devices)


def jit_over_devices(fn, n_devices: int):
    """``(jit(fn), sharding)``: with n_devices > 1 the leading (batch) axis of the inputs and
    outputs is sharded over the first n_devices local devices; otherwise sharding is None."""
    if n_devices > 1:
        mesh = Mesh(np.asarray(jax.devices()[:n_devices]), ("batch",))
        sharding = NamedSharding(mesh, PartitionSpec("batch"))
        return jax.jit(fn, in_shardings=sharding, out_shardings=sharding), sharding
    return jax.jit(fn), None


def _key(t1, ts, kwargs):
    ts_key = None if ts is None else (np.asarray(ts, dtype=float).tobytes(), "float64")
    items = [("t1", float(t1)), ("ts", ts_key)] + sorted(kwargs.items())
    return tuple(items)


ENGINES = ("fused", "diffrax")


def simulate_batch(
    params: Params,
    state0: State,
    t1: float,
    *,
    ts=None,
    model="averaged",
    engine: str = "fused",
    chunk_size: int | None = None,
    devices: int | None = None,
    progress: bool = False,
    on_chunk=None,
    **kwargs,
) -> Trajectory:
    """Fly a batch of boomerangs: any field of ``params`` and ``state0`` may carry a leading axis.

    Unbatched fields broadcast. The batch is cut into chunks of ``chunk_size`` (the last one
    padded), all flown by one compilation, reused for every chunk and every later call with
    the same settings. Memory stays bounded by the chunk whatever the batch size, apart from
    the returned trajectories themselves.

    - ``engine="fused"`` (default): :func:`jaxboom.simulate_fast`, the fused lane-refill
      solvers (KenCarp4 IMEX by default). ``kwargs`` go to it (``method``, ``rtol``, ``atol``,
      ``lanes``, ``max_steps``, ``stop_at_ground``, ``u_min``, ``wind``, ``save``, ``metrics``,
      ``t0``, ``dt0``). ``devices`` local devices each run their own loop (default: all).
      Default chunk: 16384 flights.
    - ``engine="diffrax"``: the reference path, a compiled ``jax.vmap(simulate)`` per chunk,
      sharded over ``devices``; ``kwargs`` go to :func:`jaxboom.simulate`. Default chunk: 1024.

    The integration settings (``method``, ``rtol``, ``atol``, ``dt0``, ``max_steps`` or one
    ``integrator=``:class:`jaxboom.Integrator`) default as everywhere (rtol 1e-6, atol 1e-9 in
    float64) on both engines. With several local JAX devices (CPU cores exposed with
    ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` set before JAX starts) the chunk
    size is rounded up to a multiple of ``devices``.

    A failing lane never spoils the others: each has its own :class:`Status`. ``on_chunk``,
    if given, is called as ``on_chunk(start, stop, traj_chunk)`` after each chunk (host
    arrays), e.g. to write results incrementally.

    Args:
        params: :class:`Params`; each field a scalar or an array of shape (B,).
        state0: :class:`State`; each field a scalar or (B,) (``q``: (4,) or (B, 4)).
        t1: final time tau (> t0), the same for every flight.
        ts: save times, (n,) shared or (B, n) per flight (the fused engine), or None for
            the final states only.
        model: any model of :func:`jaxboom.simulate` (a name or a callable).
        engine: ``"fused"`` (:func:`jaxboom.simulate_fast`) or ``"diffrax"`` (``jax.vmap`` of
            :func:`jaxboom.simulate`).
        chunk_size: flights per compiled call (default 16384 fused, 1024 diffrax).
        devices: local JAX devices to use (default ``None``: all).
        progress: show a tqdm progress bar (throws per second).
        on_chunk: ``on_chunk(start, stop, traj_chunk)``, called after each chunk.
        **kwargs: passed to the engine's entry point: the integration settings (``method``,
            ``rtol``, ``atol``, ``dt0``, ``max_steps`` or ``integrator``) and the options
            listed above.

    Returns:
        the batched :class:`Trajectory`, leaves with a leading axis B, as numpy arrays.

    Raises:
        TypeError: ``params``/``state0`` of the wrong type.
        ValueError: an unknown engine, a bad chunk size or device count, inconsistent batch
            sizes, or any input :func:`jaxboom.simulate` or :func:`jaxboom.simulate_fast`
            rejects (every row is checked before the first chunk flies).

    Example:
        >>> import jax.numpy as jnp, jaxboom as jb
        >>> p = jb.Params.paper().replace(cy1=jnp.linspace(4.5, 5.5, 8))
        >>> batch = jb.simulate_batch(p, jb.State.paper(), 200.0, rtol=1e-6, atol=1e-9)
        >>> batch.final.u.shape
        (8,)
        >>> batch.messages()[:2]   # one status per flight
        ['reached t1', 'reached t1']
    """
    if not isinstance(params, Params) or not isinstance(state0, State):
        raise TypeError("simulate_batch takes a jaxboom.Params and a jaxboom.State")
    if engine not in ENGINES:
        raise ValueError(f"simulate_batch: engine must be one of {ENGINES}, got {engine!r}")
    if chunk_size is None:
        chunk_size = 16384 if engine == "fused" else 1024
    if isinstance(chunk_size, bool) or not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ValueError(f"simulate_batch: chunk_size must be a positive integer, got {chunk_size!r}")
    n = batch_size_of(params, state0)
    n_dev = check_devices("simulate_batch", devices)
    chunk = min(chunk_size, n)
    chunk = int(math.ceil(chunk / n_dev) * n_dev)
    opts = resolve_integrator(
        "simulate_batch",
        kwargs.pop("integrator", None),
        loose={k: kwargs.pop(k, None) for k in ("method", "rtol", "atol", "dt0", "max_steps")},
        default_method="kencarp4" if engine == "fused" else None,
    )
    kwargs.update(rtol=opts.rtol, atol=opts.atol, max_steps=opts.max_steps)
    if opts.dt0 is not None:
        kwargs["dt0"] = opts.dt0
    if opts.method is not None:
        kwargs["method"] = opts.method
    wind = kwargs.pop("wind", None)
    if on_chunk is not None and not callable(on_chunk):
        raise TypeError(f"simulate_batch: on_chunk must be callable as on_chunk(start, stop, traj), got {on_chunk!r}")
    if wind is not None:
        w = real_array("simulate_batch", "wind", wind)
        if w.shape not in ((3,), (n, 3)) or not np.all(np.isfinite(w)):
            raise ValueError(f"simulate_batch: wind must be 3 finite numbers or shape ({n}, 3), got shape {w.shape}")
    # every row is validated before anything compiles or flies
    state0.validate()
    if engine == "fused":
        fly = _fused_chunks(params, state0, t1, ts, model, n, chunk, n_dev, wind, kwargs)
    else:
        fly = _diffrax_chunks(params, state0, t1, ts, model, n, chunk, n_dev, wind, kwargs)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, unit="throw", desc="simulate_batch")
    pieces = []
    t0 = time.perf_counter()
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        out = jax.device_get(fly(start, stop))
        out = jax.tree_util.tree_map(lambda x, m=stop - start: np.asarray(x)[:m], out)
        if on_chunk is not None:
            on_chunk(start, stop, out)
        pieces.append(out)
        if bar is not None:
            bar.update(stop - start)
            bar.set_postfix(throws_per_s=f"{stop / (time.perf_counter() - t0):.0f}")
    if bar is not None:
        bar.close()
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=0), *pieces)


def _wind_rows(wind, start, stop, size):
    if wind is None or np.ndim(wind) == 1:
        return wind
    idx = np.minimum(np.arange(start, start + size), stop - 1)
    return np.asarray(wind)[idx]


def _fused_chunks(params, state0, t1, ts, model, n, chunk, n_dev, wind, kwargs):
    from ._fused import simulate_fast

    kwargs = dict(kwargs)
    kwargs.setdefault("devices", n_dev)
    # validate every row once, with the real batch (before any chunk flies)
    P_all, S_all = broadcast_batch(params, state0, 0, n, n)
    from ._fused import _check, batch_size, check_ts, check_wind

    _check(
        P_all,
        S_all,
        t1,
        kwargs.get("t0", 0.0),
        kwargs.get("method", "kencarp4"),
        kwargs["rtol"],
        kwargs["atol"],
        kwargs.get("lanes", 512),
        kwargs["devices"],
        kwargs.get("max_steps", DEFAULT_MAX_STEPS),
        model,
        kwargs.get("save", "clip"),
        kwargs.get("u_min", 1e-2),
    )
    batch_size("simulate_batch", P_all, S_all)
    check_wind("simulate_batch", wind, n)
    if ts is not None:
        check_ts("simulate_batch", ts, kwargs.get("t0", 0.0), t1, n, allow_per_flight=False)
    if kwargs.get("stop_at_ground", True) and np.any(np.asarray(S_all.X1) <= 0):
        raise ValueError("State.X1 must be > 0 when stop_at_ground=True (launch height)")

    def fly(start, stop):
        P, S = broadcast_batch(params, state0, start, stop, chunk)
        P = jax.tree_util.tree_map(jnp.asarray, P)
        S = jax.tree_util.tree_map(jnp.asarray, S)
        w = _wind_rows(wind, start, stop, chunk)
        tr = simulate_fast(P, S, t1, ts=ts, model=model, wind=w, **kwargs)
        return tr

    return fly


def _diffrax_chunks(params, state0, t1, ts, model, n, chunk, n_dev, wind, kwargs):
    if wind is not None and np.ndim(wind) != 1:
        raise ValueError("simulate_batch: engine='diffrax' takes one wind (3,) for the whole batch")
    p0, s0 = broadcast_batch(params, state0, 0, n, 1)
    validate_flight(
        jax.tree_util.tree_map(lambda x: x[0], p0),
        jax.tree_util.tree_map(lambda x: x[0], s0),
        t1,
        ts=ts,
        model=model,
        **kwargs,
    )
    # validate_flight saw row 0 only: the launch height is per row (every row, before any chunk)
    x1 = np.broadcast_to(np.asarray(state0.X1), (n,))
    if kwargs.get("stop_at_ground", True) and np.any(x1 <= 0):
        bad = int(np.argmax(x1 <= 0))
        raise ValueError(
            f"State.X1 must be > 0 when stop_at_ground=True (launch height); row {bad} has X1 = {float(x1[bad])}"
        )
    if wind is not None:
        kwargs = dict(kwargs, wind=tuple(float(v) for v in np.asarray(wind)))
    key = _key(t1, ts, dict(model=model, **kwargs))
    try:
        hash(key)
    except TypeError:  # e.g. a model holding arrays (a TabulatedPolar law): compile without the cache
        fn, sharding = _compiled.__wrapped__(key, n_dev)
    else:
        fn, sharding = _compiled(key, n_dev)

    def fly(start, stop):
        P, S = broadcast_batch(params, state0, start, stop, chunk)
        if sharding is not None:
            P, S = jax.device_put((P, S), sharding)
        return fn(P, S)

    return fly
