"""Baseline jit throughput on CPU: one flight and vmapped batches (not a test).

Workload: the paper's parameters, each perturbed by an independent 5% relative Gaussian,
the paper's initial state, ``model="averaged"``, tau in [0, 1000], rtol 1e-6, atol 1e-9,
final state only, float64. Prints a table and writes JSON.

    python -m benchmarks.single_and_vmap [--sizes 1 16 256 1024] [--out benchmarks/results]
"""

import argparse
import json
import os
import pathlib
import platform
import time

import jax

jax.config.update("jax_enable_x64", True)
import diffrax  # noqa: E402
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402


def perturbed_params(n, seed=0):
    base = jb.Params.paper()
    rng = np.random.default_rng(seed)
    fields = {f: float(getattr(base, f)) * (1 + 0.05 * rng.standard_normal(n)) for f in jb.Params.fields()}
    return jb.Params(**fields)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256, 1024])
    ap.add_argument("--t1", type=float, default=1000.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="benchmarks/results")
    args = ap.parse_args()
    s0 = jb.State.paper()

    def one(p):
        return jb.simulate(p, s0, args.t1, rtol=1e-6, atol=1e-9).final.position

    batched = jax.jit(jax.vmap(one))
    rows = []
    for n in args.sizes:
        P = perturbed_params(n)
        t = time.perf_counter()
        jax.block_until_ready(batched(P))
        first = time.perf_counter() - t
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            jax.block_until_ready(batched(P))
            times.append(time.perf_counter() - t)
        steady = min(times)
        rows.append({"batch": n, "first_call_s": first, "steady_s": steady, "traj_per_s": n / steady})
        print(f"batch {n:6d}: first call {first:7.2f} s, steady {steady:8.4f} s, {n / steady:10.1f} traj/s", flush=True)
    meta = {
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "jax": jax.__version__,
        "diffrax": diffrax.__version__,
        "workload": f"paper params +-5% gaussian, averaged, tau in [0, {args.t1:g}], rtol 1e-6, atol 1e-9, float64",
    }
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "single_and_vmap.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    print("\n| batch | first call (s) | steady (s) | trajectories/s |\n|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['batch']} | {r['first_call_s']:.2f} | {r['steady_s']:.4f} | {r['traj_per_s']:.1f} |")
    print(f"\nwrote {out / 'single_and_vmap.json'}")


if __name__ == "__main__":
    main()
