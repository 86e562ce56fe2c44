"""Fitting benchmarks (not tests): fit wall time, batched fits, gradient cost, identifiability.

    python -m benchmarks.fitting [--out benchmarks/results]

Workload (issue "gradient-based fitting"): the paper's flight observed at 200 times over
tau in [0, 3000] with position noise 0.1 l, cx0, cx1, cy1 started 30% off, float64.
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
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402


def _t(fn):
    t = time.perf_counter()
    out = jax.block_until_ready(fn())
    return out, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="benchmarks/results")
    ap.add_argument("--batch", type=int, default=64)
    args = ap.parse_args()
    P, S = jb.Params.paper(), jb.State.paper()
    ts = np.linspace(0.0, 3000.0, 201)[1:]
    start = P.replace(cx0=0.013, cx1=2.8, cy1=6.5)
    res = {}
    rows = []
    for opt in ("lbfgs", "lm"):
        obs = jb.synthetic_observations(P, S, ts, noise=0.1, seed=1)
        r, first = _t(lambda o=opt, ob=obs: jb.fit(start, S, ts, ob, optimizer=o))
        obs2 = jb.synthetic_observations(P, S, ts, noise=0.1, seed=2)
        r2, again = _t(lambda o=opt, ob=obs2: jb.fit(start, S, ts, ob, optimizer=o))
        rows.append((opt, first, again, int(r.n_steps), r.message.split(";")[0]))
        res[f"fit_{opt}"] = dict(first_s=first, again_s=again, n_steps=int(r.n_steps), message=r.message)
        print(
            f"fit {opt}: first call {first:.1f} s (compile included), new data {again:.1f} s,"
            f" {int(r.n_steps)} iterations"
        )
    clean = jb.synthetic_observations(P, S, ts)
    sets = clean[None] + 0.1 * np.random.default_rng(0).standard_normal((args.batch,) + clean.shape)
    rb, tb = _t(lambda: jb.fit_batch(start, S, ts, sets, sigma=0.1, optimizer="lm", max_iter=40))
    res["fit_batch"] = dict(batch=args.batch, wall_s=tb, converged=int(np.sum(rb.converged)))
    print(f"fit_batch: {args.batch} datasets in {tb:.1f} s (compile included), {int(np.sum(rb.converged))} converged")
    # gradient cost relative to one forward flight
    obs = jnp.asarray(clean)

    def pos(c, adjoint=None):
        p = P.replace(cx0=c[0], cx1=c[1], cy1=c[2])
        return jb.simulate(p, S, 3000.0, ts=ts, adjoint=adjoint).position

    c0 = jnp.array([0.01, 4.0, 5.0])
    fwd = jax.jit(pos)
    rev = jax.jit(jax.grad(lambda c: 0.5 * jnp.sum((pos(c) - obs) ** 2)))
    jac = jax.jit(jax.jacfwd(lambda c: pos(c, diffrax.ForwardMode())))
    timing = {}
    for name, fn in (
        ("forward flight", fwd),
        ("reverse-mode gradient", rev),
        ("forward-mode Jacobian (3 columns)", jac),
    ):
        jax.block_until_ready(fn(c0))
        best = min(_t(lambda f=fn: f(c0))[1] for _ in range(5))
        timing[name] = best
    base = timing["forward flight"]
    res["gradient_cost"] = {k: dict(s=v, ratio=v / base) for k, v in timing.items()}
    for k, v in timing.items():
        print(f"{k:36s} {v * 1e3:8.1f} ms  {v / base:5.2f}x forward")
    # identifiability against flight length
    ident = []
    for T in (100, 300, 1000, 3000, 6000):
        tT = np.linspace(0, T, 201)[1:]
        o = jb.synthetic_observations(P, S, tT, noise=0.1, seed=3)
        r = jb.fit(P, S, tT, o, optimizer="lm", max_iter=30)
        c = r.correlation
        ident.append(
            dict(
                T=T,
                **{f"rel_stderr_{f}": float(r.stderr[f]) / float(getattr(P, f)) for f in r.fields},
                corr_cx0_cx1=float(c[0, 1]),
                corr_cx0_cy1=float(c[0, 2]),
                corr_cx1_cy1=float(c[1, 2]),
                condition=float(r.condition),
            )
        )
        print(ident[-1])
    res["identifiability"] = ident
    res["meta"] = dict(
        machine=platform.processor() or platform.machine(),
        cpus=os.cpu_count(),
        jax=jax.__version__,
        diffrax=diffrax.__version__,
    )
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fitting.json").write_text(json.dumps(res, indent=1))
    print(f"wrote {out / 'fitting.json'}")


if __name__ == "__main__":
    main()
