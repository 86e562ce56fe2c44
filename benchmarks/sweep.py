"""Sweep benchmarks (not tests): throughput and peak memory, and 1 vs 2 CPU devices.

    python -m benchmarks.sweep [--sizes 20000 100000] [--shard-sizes 16384] [--engine fused]
                               [--rtol 3e-5 --atol 3e-8] [--out benchmarks/results]

Workload (sweep issue): the paper's flight to tau = 1000, all 10 parameters perturbed by
independent 5% relative Gaussians, averaged model, float64. The fused engine (the default)
accumulates the metrics during the flight; ``--engine diffrax`` runs the reference path with
201 saved samples per flight. Each configuration runs in a fresh subprocess, so the peak
resident memory (ru_maxrss) is that run's own, compile included, and so is the wall time.
``--preset-n N`` adds the real-throw sweep of ``examples/sweep_tri_long.toml`` with N throws.
``--float32`` also runs each size with ``x64 = false`` (same tolerances) and compares its table
with the float64 one: final positions, closest returns, statuses and step counts.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

CHILD = """
import json, resource, sys, time
import jax
jax.config.update("jax_enable_x64", True)
import jaxboom as jb
n, chunk, out, devices = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
engine, rtol, atol, preset = sys.argv[5], float(sys.argv[6]), float(sys.argv[7]), sys.argv[8]
x64, save = bool(int(sys.argv[9])), sys.argv[10]
fields = ["chi", "J", "k", "e", "mu", "beta", "eps", "cx0", "cx1", "cy1"]
base = jb.Params.paper()
if preset == "none":
    spec = {"n": n, "seed": 0, "t1": 1000.0, "rtol": rtol, "atol": atol, "n_save": 201, "chunk_size": chunk,
            "engine": engine, "x64": x64,
            "params": {f: {"dist": "normal", "mean": float(getattr(base, f)), "rel_std": 0.05} for f in fields}}
else:
    spec = jb.load_spec(preset) | {"n": n, "chunk_size": chunk, "engine": engine, "x64": x64}
t = time.perf_counter()
table = jb.sweep(spec, out, devices=devices, progress=False)
wall = time.perf_counter() - t
status = [int((table["status"] == c).sum()) for c in range(5)]
row = {"n": n, "chunk": chunk, "devices": devices, "n_devices_visible": len(jax.devices()), "wall_s": wall,
       "throws_per_s": n / wall, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
       "status": status, "engine": engine, "rtol": spec["rtol"] if "rtol" in spec else None, "preset": preset,
       "x64": x64}
if save:
    import numpy as np
    np.savez(save, **{k: np.asarray(v) for k, v in table.items()})
if "returned" in table:
    row["returned"] = int(table["returned"].sum())
print(json.dumps(row))
"""


def run(n, chunk, devices, visible, engine="fused", rtol=3e-5, atol=3e-8, preset="none", x64=True, save=""):
    env = dict(os.environ)
    if visible > 1:
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={visible}"
    with tempfile.TemporaryDirectory() as d:
        args = [str(n), str(chunk), d, str(devices), engine, str(rtol), str(atol), preset, str(int(x64)), save]
        out = subprocess.run(
            [sys.executable, "-c", CHILD, *args],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
    row = json.loads(out.stdout.strip().splitlines()[-1])
    print(json.dumps(row), flush=True)
    return row


def compare(f64: str, f32: str) -> dict:
    """The float32 table against the float64 one (the same throws): what float32 costs."""
    import numpy as np

    a, b = np.load(f64), np.load(f32)
    pos = ["X1_final", "Y1_final", "Z1_final"]
    r = np.sqrt(sum(a[k] ** 2 for k in pos))
    rel = np.sqrt(sum((a[k] - b[k]) ** 2 for k in pos)) / r
    cd = np.abs(a["closest_distance"] - b["closest_distance"]) / a["closest_distance"]
    return {
        "final_position_rel_max": float(rel.max()),
        "final_position_rel_median": float(np.median(rel)),
        "closest_distance_rel_max": float(cd.max()),
        "status_differs": int((a["status"] != b["status"]).sum()),
        "returned_differs": int((a["returned"] != b["returned"]).sum()),
        "steps_mean_f64": float(a["n_steps"].mean()),
        "steps_mean_f32": float(b["n_steps"].mean()),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[20_000, 100_000])
    ap.add_argument("--shard-sizes", type=int, nargs="*", default=[16384])
    ap.add_argument("--chunk", type=int, default=8192)
    ap.add_argument("--engine", default="fused", choices=["fused", "diffrax"])
    ap.add_argument("--rtol", type=float, default=3e-5)
    ap.add_argument("--atol", type=float, default=3e-8)
    ap.add_argument("--preset-n", type=int, default=1000, help="throws of the tri_long preset sweep (0: skip)")
    ap.add_argument("--float32", action="store_true", help="also run each size in float32 and compare")
    ap.add_argument("--out", default="benchmarks/results")
    args = ap.parse_args()
    tol = dict(engine=args.engine, rtol=args.rtol, atol=args.atol)
    rows = {"throughput": [], "sharding": []}
    with tempfile.TemporaryDirectory() as tables:
        for n in args.sizes:
            f64 = os.path.join(tables, f"f64_{n}.npz") if args.float32 else ""
            rows["throughput"].append(run(n, args.chunk, 2, 2, **tol, save=f64))
            if args.float32:
                f32 = os.path.join(tables, f"f32_{n}.npz")
                rows["throughput"].append(run(n, args.chunk, 2, 2, **tol, x64=False, save=f32))
                rows["throughput"][-1]["against_float64"] = compare(f64, f32)
    if args.preset_n:
        spec = str(pathlib.Path(__file__).resolve().parents[1] / "examples" / "sweep_tri_long.toml")
        rows["preset"] = run(args.preset_n, 4096, 2, 2, engine=args.engine, preset=spec)
    for n in args.shard_sizes:
        one = run(n, min(args.chunk, n), 1, 2, **tol)
        two = run(n, min(args.chunk, n), 2, 2, **tol)
        rows["sharding"].append(
            {
                "n": n,
                "one_device_s": one["wall_s"],
                "two_devices_s": two["wall_s"],
                "speedup": one["wall_s"] / two["wall_s"],
            }
        )
        print(rows["sharding"][-1], flush=True)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps(rows, indent=1))
    print(f"\nengine {args.engine}, rtol {args.rtol:g}, atol {args.atol:g}, 2 devices, end to end (compile included)")
    print("\n| throws | dtype | wall (s) | throws/s | peak RSS (MB) |\n|---:|---|---:|---:|---:|")
    for r in rows["throughput"]:
        dt = "float64" if r["x64"] else "float32"
        print(f"| {r['n']} | {dt} | {r['wall_s']:.1f} | {r['throws_per_s']:.0f} | {r['peak_rss_mb']:.0f} |")
    for r in rows["throughput"]:
        if "against_float64" in r:
            c = r["against_float64"]
            print(
                f"\nfloat32 against float64, {r['n']} throws: final position max {c['final_position_rel_max']:.1e}"
                f" relative (median {c['final_position_rel_median']:.1e}), closest return max"
                f" {c['closest_distance_rel_max']:.1e}; statuses differing {c['status_differs']}, returned differing"
                f" {c['returned_differs']}; steps {c['steps_mean_f64']:.1f} / {c['steps_mean_f32']:.1f}"
            )
    if "preset" in rows:
        r = rows["preset"]
        print(
            f"\ntri_long preset sweep: {r['n']} throws in {r['wall_s']:.1f} s ({r['throws_per_s']:.0f}/s),"
            f" {r.get('returned', 0)} came back within the catch radius; peak RSS {r['peak_rss_mb']:.0f} MB"
        )
    print("\n| throws | 1 device (s) | 2 devices (s) | speed-up |\n|---:|---:|---:|---:|")
    for r in rows["sharding"]:
        print(f"| {r['n']} | {r['one_device_s']:.1f} | {r['two_devices_s']:.1f} | {r['speedup']:.2f}x |")


if __name__ == "__main__":
    main()
