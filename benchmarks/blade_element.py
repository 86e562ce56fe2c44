"""Cost and quadrature convergence of the general blade-element model (issue 12).

Prints two tables and writes ``benchmarks/blade_element.json``:

1. quadrature: the four-wing case (momentum inflow) to t = 1.5 s, end position against 400
   trapezoid intervals, for Gauss 4-24 points and trapezoid 25-100 intervals;
2. cost: a batch of throws (spin 8-12 rev/s) of the case, 12 Gauss points, flown to the
   ground by the fused engine (Dopri5 1e-6), next to the averaged and strip models of the
   paper's flight (batch of the same size, tau 1000, kencarp4 3e-5/3e-8) in the same process.

Run: ``python benchmarks/blade_element.py [--batch 256]``.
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=256)
    args = ap.parse_args()
    import jaxboom as jb

    res = {"quadrature": {}, "cost": {}}
    with jax.enable_x64(True):
        ref_case = jb.load_case("smartboomerang_4w", inflow="momentum", n_elements=400, quadrature="trapezoid")
        ref = np.asarray(jb.fly(ref_case.model, ref_case.throw, 1.5, rtol=1e-9, atol=1e-9).final.position)
        print("| rule | points per blade | end-position error at 1.5 s (m) |\n|---|---:|---:|")
        for rule, n in [
            ("gauss", 4),
            ("gauss", 8),
            ("gauss", 12),
            ("gauss", 24),
            ("trapezoid", 25),
            ("trapezoid", 50),
            ("trapezoid", 100),
        ]:
            c = jb.load_case("smartboomerang_4w", inflow="momentum", n_elements=n, quadrature=rule)
            p = np.asarray(jb.fly(c.model, c.throw, 1.5, rtol=1e-9, atol=1e-9).final.position)
            err = float(np.linalg.norm(p - ref))
            res["quadrature"][f"{rule}{n}"] = err
            print(f"| {rule} | {n if rule == 'gauss' else n + 1} | {err:.2e} |", flush=True)
        B = args.batch
        c = jb.load_case("smartboomerang_4w", inflow="momentum", n_elements=12, quadrature="gauss")
        th = c.throw.replace(spin=np.linspace(8.0, 12.0, B))
        wall, f = _timed(lambda: jb.fly(c.model, th, c.t_max, metrics=True))
        steps = float(np.mean(np.asarray(f.n_steps)))
        res["cost"]["blade_element"] = dict(batch=B, wall_s=wall, flights_per_s=B / wall, mean_steps=steps)
        P = jb.Params.paper()
        S = jb.State.paper()
        import jax.numpy as jnp

        Pb = jax.tree_util.tree_map(lambda a: jnp.full((B,), a), P)
        Pb = Pb.replace(cx0=jnp.linspace(0.9, 1.1, B) * P.cx0) if hasattr(Pb, "replace") else Pb
        for name, model in (("averaged", "averaged"), ("strip", jb.models.Strip(n_wings=4))):
            w, tr = _timed(lambda m=model: jb.simulate_fast(Pb, S, 1000.0, model=m, rtol=3e-5, atol=3e-8).t_end)
            res["cost"][name] = dict(batch=B, wall_s=w, flights_per_s=B / w)
        print("\n| model | batch | wall (s) | flights/s |\n|---|---:|---:|---:|")
        for k, v in res["cost"].items():
            print(f"| {k} | {v['batch']} | {v['wall_s']:.2f} | {v['flights_per_s']:.1f} |")
        print(f"(blade element: {steps:.0f} accepted steps per flight on average)")
    Path(__file__).with_suffix(".json").write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
