"""Sweep benchmarks (not tests): throughput and peak memory, and 1 vs 2 CPU devices.

    python -m benchmarks.sweep [--sizes 10000 100000] [--shard-sizes 4096 16384] [--out benchmarks/results]

Workload (sweep issue): the paper's flight to tau = 1000, all 10 parameters perturbed by
independent 5% relative Gaussians, averaged model, rtol 1e-6, atol 1e-9, float64, 201
saved samples per flight for the metrics. Each configuration runs in a fresh subprocess, so
the peak resident memory (ru_maxrss) is that run's own, compile included.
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
fields = ["chi", "J", "k", "e", "mu", "beta", "eps", "cx0", "cx1", "cy1"]
base = jb.Params.paper()
spec = {"n": n, "seed": 0, "t1": 1000.0, "rtol": 1e-6, "atol": 1e-9, "n_save": 201, "chunk_size": chunk,
        "params": {f: {"dist": "normal", "mean": float(getattr(base, f)), "rel_std": 0.05} for f in fields}}
t = time.perf_counter()
table = jb.sweep(spec, out, devices=devices, progress=False)
wall = time.perf_counter() - t
status = [int((table["status"] == c).sum()) for c in range(5)]
print(json.dumps({"n": n, "chunk": chunk, "devices": devices, "n_devices_visible": len(jax.devices()), "wall_s": wall,
                  "throws_per_s": n / wall, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "status": status}))
"""


def run(n, chunk, devices, visible):
    env = dict(os.environ)
    if visible > 1:
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={visible}"
    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(n), str(chunk), d, str(devices)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
    row = json.loads(out.stdout.strip().splitlines()[-1])
    print(json.dumps(row), flush=True)
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--shard-sizes", type=int, nargs="+", default=[4096, 16384])
    ap.add_argument("--chunk", type=int, default=4096)
    ap.add_argument("--out", default="benchmarks/results")
    args = ap.parse_args()
    rows = {"throughput": [run(n, args.chunk, 1, 1) for n in args.sizes], "sharding": []}
    for n in args.shard_sizes:
        one = run(n, min(args.chunk, n), 1, 2)
        two = run(n, min(args.chunk, n), 2, 2)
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
    print("\n| throws | wall (s) | throws/s | peak RSS (MB) |\n|---:|---:|---:|---:|")
    for r in rows["throughput"]:
        print(f"| {r['n']} | {r['wall_s']:.1f} | {r['throws_per_s']:.0f} | {r['peak_rss_mb']:.0f} |")
    print("\n| throws | 1 device (s) | 2 devices (s) | speed-up |\n|---:|---:|---:|---:|")
    for r in rows["sharding"]:
        print(f"| {r['n']} | {r['one_device_s']:.1f} | {r['two_devices_s']:.1f} | {r['speedup']:.2f}x |")


if __name__ == "__main__":
    main()
