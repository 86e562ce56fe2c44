"""Compare the printed, averaged, strip and blade models on the paper's flight.

Writes ``docs/validation.png`` and ``docs/validation.json`` and prints the tables used in
``docs/validation.md``. Reference: the blade model (no averaging, no expansion) at rtol 1e-10.

    python tools/validation_study.py [--t1 10000]    (about 1-2 minutes on 2 cores)
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402
from jaxboom.models import Blade, BoundedLaw, Strip  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def timed(fn):
    t = time.perf_counter()
    out = jax.block_until_ready(fn())
    first = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(fn())
    return out, first, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--t1", type=float, default=10_000.0)
    args = ap.parse_args()
    P, s0 = jb.Params.paper(), jb.State.paper()
    ts = jnp.linspace(0.0, args.t1, 2001)
    runs = {}
    for name, model, rtol in (
        ("blade (reference)", "blade", 1e-10),
        ("strip", "strip", 1e-8),
        ("blade", "blade", 1e-8),
        ("averaged", "averaged", 1e-8),
        ("printed", "printed", 1e-8),
    ):
        fn = jax.jit(
            lambda m=model, r=rtol: jb.simulate(P, s0, args.t1, ts=ts, model=m, rtol=r, atol=r * 1e-2, max_steps=10**6)
        )
        tr, first, steady = timed(fn)
        runs[name] = dict(
            traj=tr, first_s=first, steady_s=steady, steps=int(tr.n_steps), status=jb.Status(int(tr.status)).name
        )
        print(
            f"{name:18s} {runs[name]['status']:10s} steps {runs[name]['steps']:7d}"
            f"  first {first:6.2f} s  steady {steady:7.3f} s",
            flush=True,
        )
    ref = runs["blade (reference)"]["traj"]
    table = []
    t_np = np.asarray(ts)
    fig, ax = plt.subplots(1, 2, figsize=(13, 4.6), layout="constrained")
    for name in ("printed", "averaged", "strip", "blade"):
        tr = runs[name]["traj"]
        d = np.linalg.norm(np.asarray(tr.position) - np.asarray(ref.position), axis=-1)
        ok = np.isfinite(d)
        ax[0].semilogy(t_np[ok][1:], np.maximum(d[ok][1:], 1e-12), label=name)
        at = {f"d_at_{int(t)}": float(d[np.argmin(np.abs(t_np - t))]) for t in (1000, 2400, 5000, args.t1)}
        table.append(
            dict(
                model=name,
                max_d=float(np.nanmax(d)),
                **at,
                steps=runs[name]["steps"],
                first_s=runs[name]["first_s"],
                steady_s=runs[name]["steady_s"],
                status=runs[name]["status"],
            )
        )
    ax[0].set_xlabel("tau")
    ax[0].set_ylabel("|position - blade reference| (units of l)")
    ax[0].set_title("distance from the unaveraged reference, paper's flight")
    ax[0].grid(alpha=0.3, which="both")
    ax[0].legend()
    # averaging error against spin and number of wings (tau <= 500)
    t5 = jnp.linspace(0.0, 500.0, 51)
    spin_rows = []
    for n in (3, 4, 5):
        for W3 in (1.5, 3.0, 6.0):
            s = s0.replace(Omega3=W3)
            kw = dict(ts=t5, rtol=1e-11, atol=1e-13, max_steps=10**6)
            a = jb.simulate(P, s, 500.0, model=Strip(n_wings=n), **kw)
            b = jb.simulate(P, s, 500.0, model=Blade(n_wings=n), **kw)
            gap = float(jnp.max(jnp.linalg.norm(a.position - b.position, axis=-1)))
            spin_rows.append(dict(n_wings=n, Omega3_0=W3, max_gap=gap))
            print(f"N={n} Omega3(0)={W3}: max |strip - blade| over tau<=500 = {gap:.3g}", flush=True)
    for n in (3, 4, 5):
        rows = [r for r in spin_rows if r["n_wings"] == n]
        ax[1].loglog([r["Omega3_0"] for r in rows], [r["max_gap"] for r in rows], "o-", label=f"{n} wings")
    ax[1].set_xlabel("launch spin Omega3(0)")
    ax[1].set_ylabel("max |strip - blade| over tau <= 500 (l)")
    ax[1].set_title("averaging error")
    ax[1].grid(alpha=0.3, which="both")
    ax[1].legend()
    fig.savefig(ROOT / "docs" / "validation.png", dpi=110)
    # reverse flow, bounded law
    sr = s0.replace(Omega3=1.0)
    tr300 = jnp.linspace(0.0, 300.0, 61)
    kw = dict(ts=tr300, max_steps=10**6)
    a = jb.simulate(P, sr, 300.0, model=Strip(law=BoundedLaw(), n_gamma=512), **kw)
    b = jb.simulate(P, sr, 300.0, model=Blade(law=BoundedLaw()), **kw)
    c = jb.simulate(P, sr, 300.0, model="averaged", **kw)
    rev = dict(
        strip_vs_blade=float(jnp.max(jnp.linalg.norm(a.position - b.position, axis=-1))),
        averaged_vs_blade=float(jnp.max(jnp.linalg.norm(c.position - b.position, axis=-1))),
        min_margin=float(jnp.min(a.state.Omega3 * 0.8 - a.state.u)),
    )
    print("reverse flow (Omega3(0)=1, bounded law, tau<=300):", rev)
    out = dict(table=table, averaging=spin_rows, reverse_flow=rev, t1=args.t1)
    (ROOT / "docs" / "validation.json").write_text(json.dumps(out, indent=1))
    print(
        "\n| model | max dist from ref (l) | at tau=1000 | at 2400 | at 5000 | at end | steps"
        " | first call (s) | steady (s) | status |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for r in table:
        print(
            f"| {r['model']} | {r['max_d']:.3g} | {r['d_at_1000']:.3g} | {r['d_at_2400']:.3g} | {r['d_at_5000']:.3g} | "
            f"{r[f'd_at_{int(args.t1)}']:.3g} | {r['steps']} | {r['first_s']:.2f} | {r['steady_s']:.3f}"
            f" | {r['status']} |"
        )


if __name__ == "__main__":
    main()
