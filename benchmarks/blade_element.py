"""Cost and quadrature convergence of the general blade-element model (issue 12).

Prints two tables and writes ``benchmarks/results/blade_element.json``:

1. quadrature: the four-wing case (momentum inflow) to t = 1.5 s, end position against 400
   trapezoid intervals, for Gauss 4-24 points and trapezoid 25-100 intervals;
2. cost: a batch of throws (spin 8-12 rev/s) of the case, 8 Gauss points per blade, flown to
   the ground by the fused engine (Dopri5 1e-6), warm (a second call of the same shapes),
   next to the averaged and strip models of the paper's flight (batch of the same size,
   tau 1000, kencarp4 3e-5/3e-8) in the same process.

Run: ``python benchmarks/blade_element.py [--batch 4096] [--n-elements 8] [--skip-quadrature]
[--cold-only]`` (``--cold-only``: the blade-element batch is timed on its first call, compile
included, instead of a second one: half the run for a 4096-flight batch).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import numpy as np


def _timed(fn):
    fn()  # compile
    t0 = time.perf_counter()
    out = fn()
    jax.block_until_ready(out)
    return time.perf_counter() - t0, out


def _quadrature(jb, res):
    ref_case = jb.load_case("smartboomerang_4w", inflow="momentum", n_elements=400, quadrature="trapezoid")
    ref = np.asarray(jb.fly(ref_case.model, ref_case.throw, 1.5, rtol=1e-9, atol=1e-9).final.position)
    print("| rule | points per blade | end-position error at 1.5 s (m) |\n|---|---:|---:|")
    for rule, n in [("gauss", 4), ("gauss", 8), ("gauss", 12), ("gauss", 24), ("trapezoid", 25), ("trapezoid", 50)]:
        c = jb.load_case("smartboomerang_4w", inflow="momentum", n_elements=n, quadrature=rule)
        p = np.asarray(jb.fly(c.model, c.throw, 1.5, rtol=1e-9, atol=1e-9).final.position)
        err = float(np.linalg.norm(p - ref))
        res["quadrature"][f"{rule}{n}"] = err
        print(f"| {rule} | {n if rule == 'gauss' else n + 1} | {err:.2e} |", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--n-elements", type=int, default=8, help="Gauss points per blade (the presets use 8)")
    ap.add_argument("--skip-quadrature", action="store_true", help="only the cost table")
    ap.add_argument(
        "--cold-only",
        action="store_true",
        help="time the first call only (compile included; about 19 s more than a second call)",
    )
    args = ap.parse_args()
    import jaxboom as jb
    from jaxboom._compat import enable_x64

    res = {"quadrature": {}, "cost": {}}
    with enable_x64(True):
        if not args.skip_quadrature:
            _quadrature(jb, res)
        B = args.batch
        c = jb.load_case("smartboomerang_4w", inflow="momentum", n_elements=args.n_elements, quadrature="gauss")
        spins = np.linspace(8.0, 12.0, B)
        # the same shapes compile once: a cold call (compile + run) and a warm one
        t0 = time.perf_counter()
        f = jb.fly(c.model, c.throw.replace(spin=spins), c.t_max, metrics=True)
        jax.block_until_ready(f.final)
        cold = time.perf_counter() - t0
        wall = cold
        if not args.cold_only:
            t0 = time.perf_counter()
            f = jb.fly(c.model, c.throw.replace(spin=spins * 1.001), c.t_max, metrics=True)
            jax.block_until_ready(f.final)
            wall = time.perf_counter() - t0
        steps = float(np.mean(np.asarray(f.n_steps)))
        res["cost"]["blade_element"] = dict(
            batch=B,
            wall_s=wall,
            cold_s=cold,
            flights_per_s=B / wall,
            mean_steps=steps,
            n_elements=args.n_elements,
            timed="first call (compile included)" if args.cold_only else "second call",
        )
        P = jb.Params.paper()
        S = jb.State.paper()
        import jax.numpy as jnp

        Pb = jax.tree_util.tree_map(lambda a: jnp.full((B,), a), P)
        Pb = Pb.replace(cx0=jnp.linspace(0.9, 1.1, B) * P.cx0)
        for name, model in (("averaged", "averaged"), ("strip", jb.models.Strip(n_wings=4))):
            w, tr = _timed(lambda m=model: jb.simulate_fast(Pb, S, 1000.0, model=m, rtol=3e-5, atol=3e-8).t_end)
            res["cost"][name] = dict(batch=B, wall_s=w, flights_per_s=B / w)
        head = "first call for the blade element, warm for the others" if args.cold_only else "warm"
        print(f"\n| model | batch | wall, {head} (s) | flights/s |\n|---|---:|---:|---:|")
        for k, v in res["cost"].items():
            print(f"| {k} | {v['batch']} | {v['wall_s']:.2f} | {v['flights_per_s']:.1f} |")
        print(
            f"(blade element: {args.n_elements} Gauss points per blade, momentum inflow, {steps:.0f} accepted steps"
            f" per flight on average; cold call {cold:.1f} s)"
        )
    out = Path(__file__).parent / "results" / "blade_element.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
