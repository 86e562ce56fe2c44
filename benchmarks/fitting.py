"""Fitting benchmarks (not tests): fit wall time, batched fits, gradient cost, identifiability.

    python -m benchmarks.fitting [--out benchmarks/results]

Workload (issue "gradient-based fitting"): the paper's flight observed at 200 times over
tau in [0, 3000] with position noise 0.1 l, cx0, cx1, cy1 started 30% off, float64. The fits
run on the fused engine (the default) and on ``engine="diffrax"``; "new data" is a second fit
with fresh noise, which reuses the compilation.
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
    ap.add_argument("--fits-only", action="store_true", help="only the single-fit table (lm against optx-lm)")
    ap.add_argument(
        "--targets", action="store_true", help="only issue 11's targets: fused LM fits (two tolerances) and fit_batch"
    )
    args = ap.parse_args()
    P, S = jb.Params.paper(), jb.State.paper()
    ts = np.linspace(0.0, 3000.0, 201)[1:]
    start = P.replace(cx0=0.013, cx1=2.8, cy1=6.5)
    res = {}
    configs = [
        ("fused", "lm", dict()),
        ("fused", "optx-lm", dict()),  # optimistix's Levenberg-Marquardt on the same residuals
        ("fused", "lm", dict(rtol=3e-5, atol=3e-8)),
        ("fused", "lbfgs", dict()),
        ("diffrax", "lm", dict(rtol=1e-8, atol=1e-10)),
    ]
    if args.targets:
        configs = [c for c in configs if c[0] == "fused" and c[1] == "lm"]
    truth = np.array([0.01, 4.0, 5.0])
    for engine, opt, tol in configs:
        obs = jb.synthetic_observations(P, S, ts, noise=0.1, seed=1)
        kw = dict(optimizer=opt, engine=engine, **tol)
        r, first = _t(lambda k=kw, ob=obs: jb.fit(start, S, ts, ob, **k))
        obs2 = jb.synthetic_observations(P, S, ts, noise=0.1, seed=2)
        r2, again = _t(lambda k=kw, ob=obs2: jb.fit(start, S, ts, ob, **k))
        est = np.array([float(getattr(r2.params, f)) for f in ("cx0", "cx1", "cy1")])
        sd = np.array([float(r2.stderr[f]) for f in ("cx0", "cx1", "cy1")])
        name = f"{engine} {opt}" + (f" rtol {tol['rtol']:g}" if tol else "")
        res[f"fit {name}"] = dict(
            first_s=first, again_s=again, n_steps=int(r2.n_steps), message=r2.message, z=((est - truth) / sd).tolist()
        )
        print(
            f"fit [{name}]: first call {first:.1f} s (compile included), new data {again:.2f} s,"
            f" {int(r2.n_steps)} iterations, (estimate - truth) / stderr = {np.round((est - truth) / sd, 2)}",
            flush=True,
        )
    if args.fits_only:
        _write(args, res)
        return
    clean = jb.synthetic_observations(P, S, ts)
    sets = clean[None] + 0.1 * np.random.default_rng(0).standard_normal((args.batch,) + clean.shape)
    for engine in ("fused",):
        rb, tb = _t(lambda e=engine: jb.fit_batch(start, S, ts, sets, sigma=0.1, optimizer="lm", max_iter=40, engine=e))
        sets2 = clean[None] + 0.1 * np.random.default_rng(1).standard_normal((args.batch,) + clean.shape)
        rb2, tb2 = _t(
            lambda e=engine, d=sets2: jb.fit_batch(start, S, ts, d, sigma=0.1, optimizer="lm", max_iter=40, engine=e)
        )
        res[f"fit_batch {engine}"] = dict(batch=args.batch, wall_s=tb, again_s=tb2, converged=int(np.sum(rb.converged)))
        print(
            f"fit_batch [{engine}]: {args.batch} datasets in {tb:.1f} s (compile included), {tb2:.1f} s on new data,"
            f" {int(np.sum(rb.converged))} converged",
            flush=True,
        )
    if args.targets:
        _write(args, res)
        return
    # gradient cost relative to one forward flight
    obs = jnp.asarray(clean)

    def pos(c, adjoint=None):
        p = P.replace(cx0=c[0], cx1=c[1], cy1=c[2])
        return jb.simulate(p, S, 3000.0, ts=ts, adjoint=adjoint).position

    def pos_fast(c):
        p = P.replace(cx0=c[0], cx1=c[1], cy1=c[2])
        return jb.simulate_fast(p, S, 3000.0, ts=ts).position

    c0 = jnp.array([0.01, 4.0, 5.0])
    fwd = jax.jit(pos)
    rev = jax.jit(jax.grad(lambda c: 0.5 * jnp.sum((pos(c) - obs) ** 2)))
    jac = jax.jit(jax.jacfwd(lambda c: pos(c, diffrax.ForwardMode())))
    timing = {}
    for name, fn in (
        ("forward flight", fwd),
        ("reverse-mode gradient", rev),
        ("forward-mode Jacobian (3 columns)", jac),
        ("fused: forward flight", jax.jit(pos_fast)),
        ("fused: forward-mode Jacobian (3 columns)", jax.jit(jax.jacfwd(pos_fast))),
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
    _write(args, res)


def _write(args, res):
    res["meta"] = dict(
        machine=platform.processor() or platform.machine(),
        cpus=os.cpu_count(),
        jax=jax.__version__,
        diffrax=diffrax.__version__,
    )
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "fitting_fits.json" if args.fits_only else "fitting_targets.json" if args.targets else "fitting.json"
    (out / name).write_text(json.dumps(res, indent=1))
    print(f"wrote {out / name}")


if __name__ == "__main__":
    main()
