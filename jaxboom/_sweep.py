"""Declarative Monte-Carlo sweeps: sample, fly in compiled chunks, write a resumable table.

A spec (a dict, or a TOML file for the CLI)::

    n = 1000                 # random draws (per grid point when there are grid fields)
    seed = 0
    model = "averaged"       # any model name of jaxboom.simulate
    t1 = 1000.0              # horizon (dimensionless tau)
    rtol = 1e-6
    atol = 1e-9
    n_save = 201             # saved samples per flight, for the metrics
    catch_radius = 5.0       # "came back" if the closest return is within this (units of l)
    chunk_size = 1024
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

Distributions: ``fixed`` (value), ``normal`` (mean and std or rel_std), ``uniform`` (low,
high), ``loguniform`` (low > 0, high), ``grid`` (values: the sweep covers the Cartesian
product of all grid fields, with ``n`` random draws at each grid point). Each field draws from
its own stream ``numpy.random.default_rng([seed, i])``, so the samples are reproducible.

Per throw, computed on the device inside the compiled chunk function: the final state,
``landed``/``t_land``/``land_Y1``/``land_Z1`` (ground impact; NaN when ``landed`` is false),
``max_height``, ``max_range`` (largest horizontal distance from the launch point, over the
saved samples and the end point),
``t_turn``, ``closest_distance``/``t_closest`` (closest approach to the launch point after the
turn-around, :func:`jaxboom.flight_summary`), ``returned`` (closest_distance <= catch_radius),
``status`` and ``t_end``.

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

import numpy as np

__all__ = ["sweep", "load_spec", "sample_inputs", "validate_spec"]

STATE_FIELDS = ("u", "phi", "omega1", "omega2", "Omega3", "X1", "Y1", "Z1", "theta", "sigma", "psi")
_TOP = {"n", "seed", "model", "t1", "rtol", "atol", "n_save", "catch_radius", "chunk_size", "x64", "params", "state"}
_DEFAULTS = dict(
    n=1, seed=0, model="averaged", rtol=1e-6, atol=1e-9, n_save=201, catch_radius=5.0, chunk_size=1024, x64=True
)
_DISTS = {
    "fixed": {"value"},
    "normal": {"mean", "std", "rel_std"},
    "uniform": {"low", "high"},
    "loguniform": {"low", "high"},
    "grid": {"values"},
}


def load_spec(path) -> dict:
    """Read a TOML sweep spec."""
    import tomllib

    with open(path, "rb") as fh:
        return tomllib.load(fh)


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
    out = dict(_DEFAULTS) | {k: v for k, v in spec.items() if k not in ("params", "state")}
    if "t1" not in spec:
        raise ValueError("sweep: the spec needs a horizon 't1'")
    for key in ("n", "seed", "n_save", "chunk_size"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"sweep: {key} must be an integer, got {v!r}")
    if out["n"] < 1:
        raise ValueError(f"sweep: n must be a positive count, got {out['n']}")
    if out["chunk_size"] < 1 or out["n_save"] < 3 or out["seed"] < 0:
        raise ValueError("sweep: chunk_size must be >= 1, n_save >= 3 and seed >= 0")
    for key in ("t1", "rtol", "atol", "catch_radius"):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not v > 0:
            raise ValueError(f"sweep: {key} must be a positive number, got {v!r}")
        out[key] = float(v)
    from .models import MODELS

    if out["model"] not in MODELS:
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
    out["params"] = {k: _norm_dist(f"params.{k}", v) for k, v in sorted(params.items())}
    out["state"] = {k: _norm_dist(f"state.{k}", v) for k, v in sorted(state.items())}
    out["x64"] = bool(out["x64"])
    return out


def _total(spec) -> int:
    grids = [
        d["values"] for d in itertools.chain(spec["params"].values(), spec["state"].values()) if d["dist"] == "grid"
    ]
    return spec["n"] * math.prod(len(g) for g in grids)


def sample_inputs(spec: dict) -> dict[str, np.ndarray]:
    """The sampled columns, ``{"params.cx0": array, "state.Omega3": array, ...}`` (validated spec)."""
    n_total = _total(spec)
    fields = [("params", k, d) for k, d in spec["params"].items()] + [("state", k, d) for k, d in spec["state"].items()]
    grid_fields = [(g, k, d) for g, k, d in fields if d["dist"] == "grid"]
    cols = {}
    if grid_fields:
        mesh = list(itertools.product(*[d["values"] for _, _, d in grid_fields]))
        reps = np.repeat(np.asarray(mesh, dtype=float), spec["n"], axis=0)  # n draws per grid point
        for j, (g, k, _) in enumerate(grid_fields):
            cols[f"{g}.{k}"] = reps[:, j]
    for i, (g, k, d) in enumerate(fields):
        if d["dist"] == "grid":
            continue
        rng = np.random.default_rng([spec["seed"], i])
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


def _build(cols: dict, start: int, stop: int, size: int):
    """Params and State of rows [start, stop), padded to ``size`` by repeating the last row."""
    import jax.numpy as jnp

    from ._attitude import quat_from_euler
    from ._params import Params
    from ._state import State

    idx = np.minimum(np.arange(start, start + size), stop - 1)
    base_p, base_s = Params.paper(), State.paper()
    pv = {f: np.full(size, float(getattr(base_p, f))) for f in Params.fields()}
    euler = dict(zip(("theta", "sigma", "psi"), np.asarray(base_s.euler), strict=True))
    sv = {f: np.full(size, float(getattr(base_s, f))) for f in STATE_FIELDS if f not in euler}
    sv |= {f: np.full(size, float(v)) for f, v in euler.items()}
    for name, col in cols.items():
        group, field = name.split(".", 1)
        (pv if group == "params" else sv)[field] = np.asarray(col)[idx]
    q = quat_from_euler(sv.pop("theta"), sv.pop("sigma"), sv.pop("psi"))
    return Params(**pv), State(**{f: jnp.asarray(v) for f, v in sv.items()}, q=q)


@functools.lru_cache(maxsize=8)
def _chunk_fn(spec_json: str, n_devices: int):
    """Compiled chunk function (one per process and spec): (Params, State) -> metric columns."""
    import jax
    import jax.numpy as jnp

    from ._metrics import flight_summary
    from ._simulate import Status, simulate

    spec = json.loads(spec_json)
    ts = jnp.linspace(0.0, spec["t1"], spec["n_save"])

    def one(p, s):
        tr = simulate(
            p, s, spec["t1"], ts=ts, model=spec["model"], rtol=spec["rtol"], atol=spec["atol"], max_steps=10**6
        )
        summ = flight_summary(tr)
        landed = tr.status == Status.GROUND
        pos = jnp.where(tr.reached[:, None], tr.position, jnp.stack([s.X1, s.Y1, s.Z1]))
        horiz = jnp.hypot(pos[:, 1] - s.Y1, pos[:, 2] - s.Z1)
        nan = jnp.nan
        f = tr.final
        return {
            "u_final": f.u,
            "phi_final": f.phi,
            "omega1_final": f.omega1,
            "omega2_final": f.omega2,
            "Omega3_final": f.Omega3,
            "X1_final": f.X1,
            "Y1_final": f.Y1,
            "Z1_final": f.Z1,
            "landed": landed,
            "t_land": jnp.where(landed, tr.t_end, nan),
            "land_Y1": jnp.where(landed, f.Y1, nan),
            "land_Z1": jnp.where(landed, f.Z1, nan),
            "max_height": summ.max_height,
            "max_range": jnp.maximum(jnp.max(horiz), jnp.hypot(f.Y1 - s.Y1, f.Z1 - s.Z1)),
            "t_turn": summ.t_turn,
            "closest_distance": summ.closest_distance,
            "t_closest": summ.t_closest,
            "returned": summ.closest_distance <= spec["catch_radius"],
            "status": tr.status,
            "t_end": tr.t_end,
            "n_steps": tr.n_steps,
        }

    from ._batch import jit_over_devices

    return jit_over_devices(jax.vmap(one), n_devices)


def run_chunk(spec_json: str, inputs: dict, n: int, n_devices: int = 1) -> dict:
    """Fly one chunk of ``n`` sampled throws; returns the metric columns (numpy). Also the Dask task."""
    import jax

    spec = json.loads(spec_json)
    size = int(math.ceil(spec["chunk_size"] / n_devices) * n_devices)
    # float64 or not as the spec says, without touching the caller's global JAX configuration
    with jax.enable_x64(spec["x64"]):
        fn, sharding = _chunk_fn(spec_json, n_devices)
        P, S = _build(inputs, 0, n, size)
        if sharding is not None:
            P, S = jax.device_put((P, S), sharding)
        out = jax.device_get(fn(P, S))
    return {k: np.asarray(v)[:n] for k, v in out.items()}


def _versions() -> dict:
    import diffrax
    import jax

    from . import __version__

    return {"jaxboom": __version__, "jax": jax.__version__, "diffrax": diffrax.__version__}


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
    """
    import jax

    if not isinstance(spec, dict):
        spec = load_spec(spec)
    spec = validate_spec(spec)
    spec_json = json.dumps(spec, sort_keys=True)
    digest = hashlib.sha256(spec_json.encode()).hexdigest()[:16]
    out = pathlib.Path(out_dir)
    chunks_dir = out / "chunks"
    chunks_dir.mkdir(parents=True, exist_ok=True)
    meta = {"spec": spec, "spec_sha256_16": digest, "versions": _versions()}
    spec_file = out / "spec.json"
    if spec_file.exists():
        old = json.loads(spec_file.read_text())
        if old.get("spec_sha256_16") != digest:
            raise ValueError(
                f"sweep: {out} holds a different sweep (spec {old.get('spec_sha256_16')}); use another folder"
            )
    else:
        spec_file.write_text(json.dumps(meta, indent=1))
    inputs = sample_inputs(spec)
    n_total = _total(spec)
    cs = spec["chunk_size"]
    n_chunks = math.ceil(n_total / cs)
    n_dev = len(jax.devices()) if devices is None else int(devices)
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
