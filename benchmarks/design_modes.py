"""Issue 13's question: is forward or reverse mode cheaper for design gradients through a flight?

    python -m benchmarks.design_modes [--t1 3.0] [--out benchmarks/results/design_modes.json]

The gradient of one scalar of the flight (x + 0.5 y + 0.2 z of the position at ``t1``) with
respect to k design fields of the ``quad`` preset (coarse quadrature: 4 Gauss points per blade,
4 inflow iterations; fields from :data:`jaxboom._cases.MODEL_FIELDS`, k = 1, 4, 12), at
Dopri5 rtol = atol = 1e-6, in two ways:

- **forward**: ``jax.jacfwd`` through the fused engine (``jaxboom.fly``): k tangents carried
  with one primal; its cost grows with k;
- **reverse**: ``jax.grad`` through ``diffrax.diffeqsolve`` (Dopri5, the same tolerances,
  ``RecursiveCheckpointAdjoint``): one backward pass whatever k; the fused engine's
  ``while_loop`` has no reverse mode.

Each is timed warm (best of 3, after a compiling call that is timed too) beside the primal
flight of its own integrator. The two gradients are compared (they are derivatives of two
different discretisations at the same tolerance). Prints a table and writes JSON. Tests never
run this.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402
from jaxboom._body import initial_state  # noqa: E402
from jaxboom._cases import model_builder  # noqa: E402

FIELDS = (
    "pitch",
    "coning",
    "chord",
    "blade_length",
    "twist",
    "ac_offset",
    "cl_scale",
    "cd_scale",
    "mass",
    "folding_angle",
    "sweep",
    "cm_scale",
)
WEIGHTS = jnp.array([1.0, 0.5, 0.2])


def timed(fn, *args):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return first, best, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t1", type=float, default=3.0)
    ap.add_argument("--out", default="benchmarks/results/design_modes.json")
    a = ap.parse_args()
    case = jb.load_case("quad", n_elements=4, inflow_iterations=4)
    values, build = model_builder(case)
    th, t1 = case.throw, a.t1
    y0 = initial_state(th, 1)

    def fused(vals):
        return WEIGHTS @ jb.fly(build(vals), th, t1, rtol=1e-6, atol=1e-6, devices=1).final.position

    def via_diffrax(vals):
        model = build(vals)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(lambda t, y, _: model(t, y)),
            diffrax.Dopri5(),
            0.0,
            t1,
            1e-3,
            y0,
            stepsize_controller=diffrax.PIDController(rtol=1e-6, atol=1e-6),
            adjoint=diffrax.RecursiveCheckpointAdjoint(),
            max_steps=100_000,
        )
        return WEIGHTS @ sol.ys.position[-1]

    rows = []
    for k in (1, 4, 12):
        vals = {f: jnp.asarray(values[f], float) for f in FIELDS[:k]}
        fwd = jax.jit(jax.jacfwd(fused))
        rev = jax.jit(jax.grad(via_diffrax))
        r = dict(k=k)
        r["fused_primal_first_s"], r["fused_primal_s"], p1 = timed(jax.jit(fused), vals)
        r["diffrax_primal_first_s"], r["diffrax_primal_s"], p2 = timed(jax.jit(via_diffrax), vals)
        r["forward_first_s"], r["forward_s"], gf = timed(fwd, vals)
        r["reverse_first_s"], r["reverse_s"], gr = timed(rev, vals)
        gf = np.array([float(gf[f]) for f in vals])
        gr = np.array([float(gr[f]) for f in vals])
        r["primal_diff"] = float(abs(p1 - p2))
        r["grad_rel_diff"] = float(np.abs(gf - gr).max() / np.abs(gr).max())
        rows.append(r)
        print(r, flush=True)
    head = ("k", "fused primal", "forward", "x primal", "diffrax primal", "reverse", "x primal", "grad diff")
    print("\n" + " ".join(f"{h:>{w}}" for h, w in zip(head, (3, 13, 9, 9, 15, 9, 9, 10), strict=True)))
    for r in rows:
        print(
            f"{r['k']:3d} {r['fused_primal_s']:12.3f}s {r['forward_s']:8.3f}s"
            f" {r['forward_s'] / r['fused_primal_s']:8.1f}x"
            f" {r['diffrax_primal_s']:14.3f}s {r['reverse_s']:8.3f}s {r['reverse_s'] / r['diffrax_primal_s']:8.1f}x"
            f" {r['grad_rel_diff']:10.1e}"
        )
    out = pathlib.Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(jax=jax.__version__, t1=t1, rows=rows), indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
