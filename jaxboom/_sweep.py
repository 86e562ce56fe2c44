"""Declarative Monte-Carlo sweeps: sample, fly in compiled chunks, write a resumable table.

A spec (a dict, or a TOML file for the CLI)::

    n = 1000                 # random draws (per grid point when there are grid fields)
    seed = 0
    model = "averaged"       # any model name of jaxboom.simulate
    t1 = 1000.0              # horizon (dimensionless tau)
    engine = "fused"         # "fused" (jaxboom.simulate_fast, the default) or "diffrax" (the reference)
    method = "kencarp4"      # fused engine: "kencarp4" or "dopri5"
    rtol = 1e-6              # default 1e-6 with x64, 1e-5 without (the table of jaxboom.Integrator)
    atol = 1e-9              # default 1e-9 with x64, 1e-6 without
    max_steps = 200000
    n_save = 201             # engine = "diffrax" only: saved samples per flight, for the metrics
    catch_radius = 5.0       # "came back" if the closest return is within this (units of l)
    chunk_size = 8192        # at most this many rows per compiled chunk (the rows are split evenly)
    x64 = true               # float64 for the flights (a context: the caller's JAX config is untouched)

    [params]                 # any jaxboom.Params field; unspecified fields: Params.paper()
    cx0 = {dist = "normal", mean = 0.01, std = 0.0005}
    cy1 = {dist = "normal", mean = 5.0, rel_std = 0.05}
    mu  = {dist = "loguniform", low = 0.05, high = 0.2}
    k   = 4e-5               # a plain number is "fixed"

    [state]                  # u, phi, omega1, omega2, Omega3, X1, Y1, Z1, theta, sigma, psi;
                             # unspecified fields: State.paper() (theta, sigma, psi: its Euler angles)
    Omega3 = {dist = "grid", values = [1.3, 1.5, 1.7]}
    theta  = {dist = "uniform", low = 0.3, high = 0.7}

**Real throws.** With ``preset = "tri_long"`` (any :func:`jaxboom.preset` name) the spec
samples throws of that boomerang in SI units instead of ``[params]`` and ``[state]``::

    preset = "tri_long"
    n = 10000
    t1 = 10.0                # seconds
    catch_radius = 2.0       # metres (default 2 m with a preset)

    [throw]                  # speed (m/s), spin (rev/s), layover, elevation, direction (deg),
                             # release_height (m); unspecified: the preset's throw
    speed   = {dist = "uniform", low = 21.5, high = 25.5}
    spin    = {dist = "uniform", low = 11.7, high = 13.7}
    layover = {dist = "uniform", low = 10.0, high = 25.0}

The boomerang flies its preset model (``Preset.model()``) with the length and speed scales
of the preset (l = tip radius, V0 = the preset's throw speed), and the table is in metres and
seconds (columns ending ``_m``, ``_s``, ``_mps``, ``_rps``).

Distributions: ``fixed`` (value), ``normal`` (mean and std or rel_std), ``uniform`` (low,
high), ``loguniform`` (low > 0, high), ``grid`` (values: the sweep covers the Cartesian
product of all grid fields, with ``n`` random draws at each grid point). Each field draws from
its own stream ``numpy.random.default_rng([seed, crc32(name)])`` keyed by its name (e.g.
``"params.cy1"``), so the samples are reproducible and adding a field changes no other draw.

Per throw: the final state, ``landed``/``t_land``/``land_Y1``/``land_Z1`` (ground impact;
NaN when ``landed`` is false), ``max_height``, ``max_range`` (largest horizontal distance
from the launch point), ``t_turn``, ``far_distance``, ``closest_distance``/``t_closest``
(closest approach to the launch point after the turn-around), ``returned``
(closest_distance <= catch_radius), ``status``, ``t_end`` and ``n_steps``. With the fused
engine these are accumulated during the flight (:class:`jaxboom.FlightMetrics`), so no
trajectory is stored; with ``engine = "diffrax"`` they come from ``n_save`` saved samples
(:func:`jaxboom.flight_summary`).

Every sampled row is validated before the first chunk flies, so a draw outside a field's
range fails at once, with nothing written.

Output folder: ``chunks/chunk_000000.parquet`` ... written one by one as chunks finish (a
killed sweep keeps them; rerunning the same spec skips them), then ``sweep.parquet`` and
``sweep.csv`` holding every sampled input next to its metrics, with the spec and the package
versions in the Parquet metadata and in ``spec.json``.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import os
import pathlib
import time
import types
import zlib

import numpy as np

from ._options import DEFAULT_MAX_STEPS, check_devices

__all__ = ["sweep", "load_spec", "sample_inputs", "validate_spec", "check_samples"]

STATE_FIELDS = ("u", "phi", "omega1", "omega2", "Omega3", "X1", "Y1", "Z1", "theta", "sigma", "psi")
THROW_FIELDS = ("speed", "spin", "layover", "elevation", "direction", "release_height")
_TOP = {
    "n",
    "seed",
    "model",
    "t1",
    "rtol",
    "atol",
    "n_save",
    "catch_radius",
    "chunk_size",
    "x64",
    "params",
    "state",
    "engine",
    "method",
    "max_steps",
    "lanes",
    "preset",
    "throw",
}
_DEFAULTS = dict(
    n=1,
    seed=0,
    model="averaged",
    rtol=None,  # None: the dtype's default (1e-6 / 1e-9 with x64, 1e-5 / 1e-6 without; jaxboom.Integrator)
    atol=None,
    n_save=201,
    chunk_size=8192,
    x64=True,
    engine="fused",
    method="kencarp4",
    max_steps=DEFAULT_MAX_STEPS,
    lanes=384,
    preset=None,
)
_DISTS = {
    "fixed": {"value"},
    "normal": {"mean", "std", "rel_std"},
    "uniform": {"low", "high"},
    "loguniform": {"low", "high"},
    "grid": {"values"},
}


def load_spec(path) -> dict:
    """Read a TOML sweep spec.

    Only the TOML is parsed here; :func:`sweep` validates the spec (and every sampled row)
    before the first chunk flies.

    Args:
        path: the spec file (TOML), e.g. ``examples/sweep_spin_layover.toml``.

    Returns:
        dict: the spec as a dictionary, which :func:`sweep` also accepts.

    Raises:
        FileNotFoundError: no such file.
        ValueError: the file is not valid TOML (or not UTF-8 text); the message names the file.
        TypeError: ``path`` is not a path.

    Example:
        >>> spec = jb.load_spec("examples/sweep_spin_layover.toml")   # from the repository root
        >>> spec["model"], sorted(spec["state"])
        ('averaged', ['Omega3', 'theta'])
    """
    import tomllib

    from ._checks import check_path

    check_path("load_spec", "path", path)
    with open(path, "rb") as fh:
        try:
            return tomllib.load(fh)
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}: not a valid TOML sweep spec ({exc})") from None


def _norm_dist(where: str, d) -> dict:
    if isinstance(d, bool) or not isinstance(d, (int, float, dict)):
        raise ValueError(f"sweep: {where} must be a number or a table with 'dist', got {d!r}")
    if not isinstance(d, dict):
        d = {"dist": "fixed", "value": d}
    kind = d.get("dist")
    if kind not in _DISTS:
        raise ValueError(f"sweep: {where}.dist must be one of {sorted(_DISTS)}, got {kind!r}")
    extra = set(d) - _DISTS[kind] - {"dist"}
    if extra:
        raise ValueError(f"sweep: {where} ({kind}) has unknown keys {sorted(extra)}; allowed {sorted(_DISTS[kind])}")

    def num(key):
        if key not in d:
            raise ValueError(f"sweep: {where} ({kind}) needs '{key}'")
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"sweep: {where}.{key} must be a finite number, got {v!r}")
        return float(v)

    if kind == "fixed":
        return {"dist": "fixed", "value": num("value")}
    if kind == "normal":
        mean = num("mean")
        if ("std" in d) == ("rel_std" in d):
            raise ValueError(f"sweep: {where} (normal) needs exactly one of 'std', 'rel_std'")
        std = num("std") if "std" in d else num("rel_std") * abs(mean)
        if std < 0:
            raise ValueError(f"sweep: {where} (normal) needs a non-negative std, got {std}")
        return {"dist": "normal", "mean": mean, "std": std}
    if kind in ("uniform", "loguniform"):
        lo, hi = num("low"), num("high")
        if not lo < hi:
            raise ValueError(f"sweep: {where} ({kind}) needs low < high, got low={lo}, high={hi}")
        if kind == "loguniform" and lo <= 0:
            raise ValueError(f"sweep: {where} (loguniform) needs low > 0, got {lo}")
        return {"dist": kind, "low": lo, "high": hi}
    vals = d.get("values")
    if not isinstance(vals, list) or not vals:
        raise ValueError(f"sweep: {where} (grid) needs a non-empty list 'values'")
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"sweep: {where} (grid) values must be finite numbers, got {v!r}")
    return {"dist": "grid", "values": [float(v) for v in vals]}


def validate_spec(spec: dict) -> dict:
    """A normalised copy of ``spec``, or ``ValueError`` naming the problem (before any compile)."""
    from ._params import Params

    if not isinstance(spec, dict):
        raise ValueError(f"sweep: the spec must be a table/dict, got {type(spec).__name__}")
    unknown = set(spec) - _TOP
    if unknown:
        raise ValueError(f"sweep: unknown spec keys {sorted(unknown)}; allowed {sorted(_TOP)}")
    out = dict(_DEFAULTS) | {k: v for k, v in spec.items() if k not in ("params", "state", "throw")}
    if "t1" not in spec:
        raise ValueError("sweep: the spec needs a horizon 't1'")
    preset_name = out["preset"]
    if preset_name is not None:
        from ._presets import PRESETS

        if not isinstance(preset_name, str) or preset_name not in PRESETS:
            raise ValueError(f"sweep: preset must be one of {sorted(PRESETS)}, got {preset_name!r}")
        if spec.get("params") or spec.get("state") or "model" in spec:
            raise ValueError("sweep: a spec with a preset samples [throw] only (no [params], [state] or model)")
        out.setdefault("catch_radius", 2.0)
    elif spec.get("throw"):
        raise ValueError('sweep: [throw] needs a preset (preset = "tri_long", ...)')
    out.setdefault("catch_radius", 5.0)
    from ._batch import ENGINES
    from ._engine import METHODS

    if out["engine"] not in ENGINES:
        raise ValueError(f"sweep: engine must be one of {ENGINES}, got {out['engine']!r}")
    if not isinstance(out["x64"], bool):
        raise ValueError(f"sweep: x64 must be true or false, got {out['x64']!r}")
    if out["method"] not in METHODS:
        raise ValueError(f"sweep: method must be one of {METHODS}, got {out['method']!r}")
    for key in ("n", "seed", "n_save", "chunk_size", "max_steps", "lanes"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"sweep: {key} must be an integer, got {v!r}")
    if out["n"] < 1:
        raise ValueError(f"sweep: n must be a positive count, got {out['n']}")
    if out["chunk_size"] < 1 or out["n_save"] < 3 or out["seed"] < 0 or out["max_steps"] < 1 or out["lanes"] < 1:
        raise ValueError("sweep: chunk_size, max_steps and lanes must be >= 1, n_save >= 3 and seed >= 0")
    from ._options import default_tolerances

    rtol0, atol0 = default_tolerances("float64" if out["x64"] else "float32")
    out["rtol"] = rtol0 if out["rtol"] is None else out["rtol"]
    out["atol"] = atol0 if out["atol"] is None else out["atol"]
    for key in ("t1", "rtol", "atol", "catch_radius"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > 0:
            raise ValueError(f"sweep: {key} must be a positive number, got {v!r}")
        out[key] = float(v)
    from .models import MODELS

    if not isinstance(out["model"], str) or out["model"] not in MODELS:
        raise ValueError(f"sweep: model must be one of {sorted(MODELS)}, got {out['model']!r}")
    params = spec.get("params", {}) or {}
    state = spec.get("state", {}) or {}
    if not isinstance(params, dict) or not isinstance(state, dict):
        raise ValueError("sweep: [params] and [state] must be tables")
    bad = [f"params.{k}" for k in params if k not in Params.fields()] + [
        f"state.{k}" for k in state if k not in STATE_FIELDS
    ]
    if bad:
        raise ValueError(
            f"sweep: unknown field(s) {bad}; params fields are {list(Params.fields())},"
            f" state fields {list(STATE_FIELDS)}"
        )
    throw = spec.get("throw", {}) or {}
    if not isinstance(throw, dict):
        raise ValueError("sweep: [throw] must be a table")
    bad = [f"throw.{k}" for k in throw if k not in THROW_FIELDS]
    if bad:
        raise ValueError(f"sweep: unknown field(s) {bad}; throw fields are {list(THROW_FIELDS)}")
    out["params"] = {k: _norm_dist(f"params.{k}", v) for k, v in sorted(params.items())}
    out["state"] = {k: _norm_dist(f"state.{k}", v) for k, v in sorted(state.items())}
    out["throw"] = {k: _norm_dist(f"throw.{k}", v) for k, v in sorted(throw.items())}
    out["x64"] = bool(out["x64"])
    return out


def _layout(spec) -> tuple[int, int]:
    """``(chunks, rows per chunk)``: the fewest chunks of at most ``chunk_size`` rows, split evenly.

    An even split keeps the last chunk full: each chunk is padded to the same compiled shape,
    and padding rows fly like real ones (100,000 throws in chunks of 8192 padded the last 1,696
    rows to 8,192; in 13 chunks of 7,693 the padding is 9 rows)."""
    n_total = _total(spec)
    n_chunks = max(1, math.ceil(n_total / spec["chunk_size"]))
    return n_chunks, math.ceil(n_total / n_chunks)


def _total(spec) -> int:
    groups = (spec["params"].values(), spec["state"].values(), spec["throw"].values())
    grids = [d["values"] for d in itertools.chain(*groups) if d["dist"] == "grid"]
    return spec["n"] * math.prod(len(g) for g in grids)


def sample_inputs(spec: dict) -> dict[str, np.ndarray]:
    """The sampled columns, ``{"params.cx0": array, "state.Omega3": array, ...}`` (validated spec)."""
    n_total = _total(spec)
    fields = [(g, k, d) for g in ("params", "state", "throw") for k, d in spec[g].items()]
    grid_fields = [(g, k, d) for g, k, d in fields if d["dist"] == "grid"]
    cols = {}
    if grid_fields:
        mesh = list(itertools.product(*[d["values"] for _, _, d in grid_fields]))
        reps = np.repeat(np.asarray(mesh, dtype=float), spec["n"], axis=0)  # n draws per grid point
        for j, (g, k, _) in enumerate(grid_fields):
            cols[f"{g}.{k}"] = reps[:, j]
    for g, k, d in fields:
        if d["dist"] == "grid":
            continue
        # a stream per field, keyed by its name: adding or removing a field leaves the others' draws alone
        rng = np.random.default_rng([spec["seed"], zlib.crc32(f"{g}.{k}".encode())])
        if d["dist"] == "fixed":
            v = np.full(n_total, d["value"])
        elif d["dist"] == "normal":
            v = d["mean"] + d["std"] * rng.standard_normal(n_total)
        elif d["dist"] == "uniform":
            v = rng.uniform(d["low"], d["high"], n_total)
        else:
            v = np.exp(rng.uniform(math.log(d["low"]), math.log(d["high"]), n_total))
        cols[f"{g}.{k}"] = v
    return cols


@functools.lru_cache(maxsize=4)
def _paper_rows(dtype: str) -> tuple[dict, dict, dict]:
    """The paper's parameters, state fields and Euler angles as floats, in the dtype ``dtype``
    (float64 or float32: the build's), computed once per process in one compiled call (as eager
    operations, the quaternion round trip compiled each of its operations: 1.4 s measured)."""
    import jax

    from ._params import Params
    from ._state import State

    p = Params.paper()
    s, euler = jax.jit(lambda: (State.paper(), State.paper().euler))()
    state = {f: float(np.asarray(getattr(s, f))) for f in STATE_FIELDS if f not in ("theta", "sigma", "psi")}
    angles = dict(zip(("theta", "sigma", "psi"), (float(v) for v in np.asarray(euler)), strict=True))
    return {f: float(getattr(p, f)) for f in Params.fields()}, state, angles


def _build(cols: dict, start: int, stop: int, size: int, preset: str | None = None):
    """Params and State of rows [start, stop), padded to ``size`` by repeating the last row."""
    import jax
    import jax.numpy as jnp

    from ._attitude import quat_from_euler
    from ._params import Params
    from ._state import State

    idx = np.minimum(np.arange(start, start + size), stop - 1)
    if preset is not None:
        from ._presets import preset as get_preset

        pr = get_preset(preset)
        throw = pr.throw()
        tv = {f: np.full(size, float(throw.get(f, 0.0))) for f in THROW_FIELDS}
        for name, col in cols.items():
            tv[name.split(".", 1)[1]] = np.asarray(col)[idx]
        state = State.from_throw(radius=pr.boomerang.radius, V0=pr.speed, **tv)
        params = pr.params()
        return Params(**{f: jnp.full(size, float(getattr(params, f))) for f in Params.fields()}), state
    base_p, base_s, euler = _paper_rows(jnp.zeros(()).dtype.name)
    pv = {f: np.full(size, base_p[f]) for f in Params.fields()}
    sv = {f: np.full(size, base_s[f]) for f in STATE_FIELDS if f not in euler}
    sv |= {f: np.full(size, v) for f, v in euler.items()}
    for name, col in cols.items():
        group, field = name.split(".", 1)
        (pv if group == "params" else sv)[field] = np.asarray(col)[idx]
    # one compiled call, not a compilation per eager operation for each new shape (1.5 s)
    q = jax.jit(quat_from_euler)(sv.pop("theta"), sv.pop("sigma"), sv.pop("psi"))
    return Params(**pv), State(**{f: jnp.asarray(v) for f, v in sv.items()}, q=q)


def check_samples(spec: dict, inputs: dict, block: int | None = None) -> None:
    """Build and validate every sampled row (ValueError naming the field and the first bad row).

    ``block``: build the rows in blocks of this many (the last one padded), as the chunks are
    flown; :func:`sweep` passes the chunks' padded size, so that the eager array operations of
    the build are compiled once for both (building all 100,000 rows of a sweep at once compiled
    them for a shape of their own: 2.1 s of a 26 s run, measured). Default: all rows at once.
    """
    from ._compat import enable_x64

    n = _total(spec)
    for name, col in inputs.items():
        if not np.all(np.isfinite(col)):
            raise ValueError(f"sweep: {name} has non-finite samples")
    block = n if block is None else int(block)
    with enable_x64(spec["x64"]):  # the dtype that the chunks are built in
        for start in range(0, n, block):
            try:
                _P, S = _build(inputs, start, min(start + block, n), block, spec["preset"])
                S.validate()
            except ValueError as err:
                raise ValueError(f"sweep: a sampled throw is out of range ({err}); narrow the distribution") from None
            if spec["preset"] is None and np.any(np.asarray(S.X1) <= 0):
                raise ValueError("sweep: every sampled state.X1 (launch height) must be > 0")


def _padded_size(spec: dict, n_devices: int) -> int:
    """Rows of every compiled chunk: the rows per chunk, padded to a multiple of the devices."""
    return int(math.ceil(_layout(spec)[1] / n_devices) * n_devices)


def _columns(spec: dict, tr, n: int) -> dict:
    """The table's metric columns from a trajectory with metrics (final, status, t_end, n_steps, metrics)."""
    from ._simulate import Status

    m = tr.metrics
    f = tr.final
    a = lambda x: np.asarray(x)[:n]
    landed = a(tr.status) == Status.GROUND
    nan = np.nan
    closest = a(m.closest_distance)
    if spec["preset"] is not None:
        from ._presets import preset as get_preset

        pr = get_preset(spec["preset"])
        l, V0 = pr.boomerang.radius, pr.speed
        T = l / V0
        launch_y, launch_z = 0.0, 0.0
        land_y, land_z = a(f.Y1) * l, a(f.Z1) * l
        return {
            "speed_final_mps": a(f.u) * V0,
            "spin_final_rps": a(f.Omega3) * V0 / (2 * math.pi * l),
            "landed": landed,
            "t_land_s": np.where(landed, a(tr.t_end) * T, nan),
            "land_forward_m": np.where(landed, land_y - launch_y, nan),
            "land_left_m": np.where(landed, land_z - launch_z, nan),
            "land_distance_m": np.where(landed, np.hypot(land_y, land_z), nan),
            "max_height_m": a(m.max_height) * l,
            "max_range_m": a(m.max_range) * l,
            "t_turn_s": a(m.t_turn) * T,
            "far_distance_m": a(m.far_distance) * l,
            "closest_distance_m": closest * l,
            "t_closest_s": a(m.t_closest) * T,
            "closest_height_m": a(m.closest_point)[:, 0] * l,
            "returned": closest * l <= spec["catch_radius"],
            "status": a(tr.status),
            "t_end_s": a(tr.t_end) * T,
            "n_steps": a(tr.n_steps),
        }
    return {
        "u_final": a(f.u),
        "phi_final": a(f.phi),
        "omega1_final": a(f.omega1),
        "omega2_final": a(f.omega2),
        "Omega3_final": a(f.Omega3),
        "X1_final": a(f.X1),
        "Y1_final": a(f.Y1),
        "Z1_final": a(f.Z1),
        "landed": landed,
        "t_land": np.where(landed, a(tr.t_end), nan),
        "land_Y1": np.where(landed, a(f.Y1), nan),
        "land_Z1": np.where(landed, a(f.Z1), nan),
        "max_height": a(m.max_height),
        "max_range": a(m.max_range),
        "t_turn": a(m.t_turn),
        "far_distance": a(m.far_distance),
        "closest_distance": closest,
        "t_closest": a(m.t_closest),
        "returned": closest <= spec["catch_radius"],
        "status": a(tr.status),
        "t_end": a(tr.t_end),
        "n_steps": a(tr.n_steps),
    }


@functools.lru_cache(maxsize=8)
def _chunk_fn(spec_json: str, n_devices: int):
    """The diffrax reference chunk (one compilation per process and spec): metrics from saved samples."""
    import jax
    import jax.numpy as jnp

    from ._metrics import FlightMetrics, flight_summary
    from ._simulate import simulate

    spec = json.loads(spec_json)
    t1 = _t1(spec)
    ts = jnp.linspace(0.0, t1, spec["n_save"])
    model = _model(spec)

    def one(p, s):
        tr = simulate(p, s, t1, ts=ts, model=model, rtol=spec["rtol"], atol=spec["atol"], max_steps=spec["max_steps"])
        summ = flight_summary(tr)
        f = tr.final
        pos = jnp.where(tr.reached[:, None], tr.position, jnp.stack([s.X1, s.Y1, s.Z1]))
        horiz = jnp.hypot(pos[:, 1] - s.Y1, pos[:, 2] - s.Z1)
        metrics = FlightMetrics(
            t_turn=summ.t_turn,
            far_distance=summ.far_distance,
            t_closest=summ.t_closest,
            closest_distance=summ.closest_distance,
            closest_point=summ.closest_point,
            max_height=summ.max_height,
            t_max_height=summ.t_max_height,
            max_range=jnp.maximum(jnp.max(horiz), jnp.hypot(f.Y1 - s.Y1, f.Z1 - s.Z1)),
        )
        return dict(final=f, status=tr.status, t_end=tr.t_end, n_steps=tr.n_steps, metrics=metrics)

    from ._batch import jit_over_devices

    return jit_over_devices(jax.vmap(one), n_devices)


def _t1(spec: dict) -> float:
    """The horizon in model time (tau): the spec's t1, or its seconds over l / V0 with a preset."""
    if spec["preset"] is None:
        return spec["t1"]
    from ._presets import preset as get_preset

    return spec["t1"] / get_preset(spec["preset"]).time_scale()


def _model(spec: dict):
    if spec["preset"] is None:
        return spec["model"]
    from ._presets import preset as get_preset

    return get_preset(spec["preset"]).model()


def run_chunk(spec_json: str, inputs: dict, n: int, n_devices: int = 1) -> dict:
    """Fly one chunk of ``n`` sampled throws; returns the metric columns (numpy). Also the Dask task."""
    import jax

    from ._compat import enable_x64

    spec = json.loads(spec_json)
    size = _padded_size(spec, n_devices)
    # float64 or not as the spec says, without touching the caller's global JAX configuration
    with enable_x64(spec["x64"]):
        P, S = _build(inputs, 0, n, size, spec["preset"])
        if spec["engine"] == "fused":
            from ._fused import simulate_fast

            tr = simulate_fast(
                P,
                S,
                _t1(spec),
                model=_model(spec),
                method=spec["method"],
                rtol=spec["rtol"],
                atol=spec["atol"],
                max_steps=spec["max_steps"],
                lanes=spec["lanes"],
                devices=n_devices,
                metrics=True,
            )
            return _columns(spec, jax.device_get(tr), n)
        fn, sharding = _chunk_fn(spec_json, n_devices)
        if sharding is not None:
            P, S = jax.device_put((P, S), sharding)
        out = jax.device_get(fn(P, S))
    return _columns(spec, types.SimpleNamespace(**out), n)


def _versions() -> dict:
    import diffrax
    import jax

    from . import __version__

    return {"jaxboom": __version__, "jax": jax.__version__, "diffrax": diffrax.__version__}


def _require_pyarrow():
    try:
        import pyarrow  # noqa: F401
    except ImportError as e:
        raise ImportError("sweep writes Parquet and CSV tables with pyarrow: pip install 'jaxboom[sweep]'") from e


def _write_table(path: pathlib.Path, table: dict, meta: dict):
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pa.table({k: np.asarray(v) for k, v in table.items()})
    t = t.replace_schema_metadata({b"jaxboom": json.dumps(meta).encode()})
    tmp = path.with_suffix(path.suffix + ".tmp")
    pq.write_table(t, tmp)
    os.replace(tmp, path)  # atomic: a killed run never leaves a half-written chunk


def sweep(spec, out_dir="sweep_out", *, client=None, devices: int | None = None, progress: bool = True) -> dict:
    """Run (or resume) a sweep; returns the table as ``{column: numpy array}``.

    ``spec``: a dict or a path to a TOML file (see the module docstring). ``out_dir``: where
    chunk files and the final ``sweep.parquet``/``sweep.csv`` go; rerunning with the same spec
    skips finished chunks and gives a bit-identical table; a different spec in the same folder
    is an error. ``client``: a ``dask.distributed.Client``; chunks then run on its workers
    (each compiles once and takes chunks) and this process assembles the table. ``devices``:
    local JAX devices per chunk (default all).

    Args:
        spec: the sweep, a dict or the path of a TOML file (the format is in the module
            docstring: ``n``, ``seed``, ``model``, ``t1``, tolerances, ``[params]``,
            ``[state]``, or ``preset`` and ``[throw]``).
        out_dir: the folder for the chunk files and ``sweep.parquet`` / ``sweep.csv``.
        client: a ``dask.distributed.Client`` to run the chunks on, or ``None`` (this process).
        devices: local JAX devices per chunk (``None``: all).
        progress: show a progress bar.

    Returns:
        dict: column name -> numpy array of length N (the number of throws): the sampled
        inputs (``params.cy1``, ``state.Omega3``, ``throw.speed``, ...), the final state and
        the metrics (``landed``, ``max_height``, ``closest_distance``, ``returned``,
        ``status``, ...), dimensionless, or in SI units with a preset.

    Raises:
        ValueError: a bad spec or a sampled row out of range (before anything is written), or
            a folder that holds a different sweep.
        ImportError: pyarrow (the ``sweep`` extra) is not installed.

    Example:
        >>> import tempfile
        >>> spec = {"n": 8, "t1": 50.0, "state": {"Omega3": {"dist": "uniform", "low": 1.4, "high": 1.6}}}
        >>> table = jb.sweep(spec, tempfile.mkdtemp(), progress=False)
        >>> table["state.Omega3"].shape, sorted(set(table["status"].tolist()))   # 8 throws, all reached t1
        ((8,), [0])
    """

    if not isinstance(spec, dict):
        from ._checks import check_path

        check_path("sweep", "spec (a dict or the path of a TOML file)", spec)
        path = spec
        try:
            spec = validate_spec(load_spec(path))
        except ValueError as exc:  # name the file the bad key is in
            msg = str(exc)
            raise ValueError(msg if msg.startswith(str(path)) else f"{path}: {msg}") from None
    else:
        spec = validate_spec(spec)
    _require_pyarrow()  # the table is Parquet and CSV: fail before any flight, not after the last one
    n_dev = check_devices("sweep", devices)
    spec_json = json.dumps(spec, sort_keys=True)
    digest = hashlib.sha256(spec_json.encode()).hexdigest()[:16]
    inputs = sample_inputs(spec)
    # every row, before anything is written or compiled, in the chunks' padded shape
    check_samples(spec, inputs, block=_padded_size(spec, n_dev if client is None else 1))
    out = pathlib.Path(out_dir)
    chunks_dir = out / "chunks"
    chunks_dir.mkdir(parents=True, exist_ok=True)
    n_total = _total(spec)
    n_chunks, cs = _layout(spec)
    meta = {"spec": spec, "spec_sha256_16": digest, "rows_per_chunk": cs, "versions": _versions()}
    spec_file = out / "spec.json"
    if spec_file.exists():
        old = json.loads(spec_file.read_text())
        if old.get("spec_sha256_16") != digest:
            raise ValueError(
                f"sweep: {out} holds a different sweep (spec {old.get('spec_sha256_16')}); use another folder"
            )
        # earlier folders (no rows_per_chunk) split the rows in chunks of chunk_size, the last one short
        old_rows = old.get("rows_per_chunk", old["spec"]["chunk_size"])
        if old_rows != cs:
            raise ValueError(
                f"sweep: {out} holds this sweep in chunks of {old_rows} rows (an older jaxboom), this one "
                f"splits it in chunks of {cs}: finish it with that version or use another folder"
            )
    else:
        spec_file.write_text(json.dumps(meta, indent=1))
    todo = [i for i in range(n_chunks) if not (chunks_dir / f"chunk_{i:06d}.parquet").exists()]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_total, initial=(n_chunks - len(todo)) * cs if todo else n_total, unit="throw", desc="sweep")
    t0 = time.perf_counter()
    done_now = 0

    def chunk_inputs(i):
        return {k: v[i * cs : min((i + 1) * cs, n_total)] for k, v in inputs.items()}

    def chunk_len(i):
        return min((i + 1) * cs, n_total) - i * cs

    def finish(i, metrics):
        nonlocal done_now
        table = {"index": np.arange(i * cs, i * cs + chunk_len(i))} | chunk_inputs(i) | metrics
        _write_table(chunks_dir / f"chunk_{i:06d}.parquet", table, meta)
        done_now += len(table["index"])
        if bar is not None:
            bar.update(len(table["index"]))
            bar.set_postfix(throws_per_s=f"{done_now / (time.perf_counter() - t0):.0f}")

    if client is None:
        for i in todo:
            finish(i, run_chunk(spec_json, chunk_inputs(i), chunk_len(i), n_dev))
    else:
        from distributed import as_completed

        futures = {
            client.submit(
                run_chunk, spec_json, chunk_inputs(i), chunk_len(i), 1, key=f"jaxboom-{digest}-{i}", pure=False
            ): i
            for i in todo
        }
        for fut in as_completed(futures):
            finish(futures[fut], fut.result())
    if bar is not None:
        bar.close()
    return _assemble(out, n_chunks, meta)


def _assemble(out: pathlib.Path, n_chunks: int, meta: dict) -> dict:
    import pyarrow as pa
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    tables = [pq.read_table(out / "chunks" / f"chunk_{i:06d}.parquet") for i in range(n_chunks)]
    table = pa.concat_tables(tables).replace_schema_metadata({b"jaxboom": json.dumps(meta).encode()})
    pq.write_table(table, out / "sweep.parquet")
    pcsv.write_csv(table, out / "sweep.csv")
    return {name: table.column(name).to_numpy() for name in table.column_names}
