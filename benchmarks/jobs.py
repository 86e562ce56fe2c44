"""The user jobs on the one engine (not a test): simulate_batch, the strip model, eager calls,
gradients, against the numba peer and the diffrax path, in one process, both cores.

    python -m benchmarks.jobs [--n 4096] [--repeats 3] [--out benchmarks/results]

Workloads (issue "one engine"):

- ``simulate_batch``: the paper's parameters, each of the 10 perturbed by an independent 5%
  Gaussian, the paper's state, averaged model, tau in [0, 1000], final state kept. Fused engine
  (KenCarp4 at rtol 3e-5 / atol 3e-8) against ``engine="diffrax"`` (Tsit5 at 1e-6 / 1e-9) and the
  numba Dormand-Prince peer (``benchmarks/peers``) at 1e-6 / 1e-9 and 3e-5 / 3e-8. Final
  positions of the first 64 flights are checked against a Dopri8 1e-12 reference.
- the strip model (``Strip(law=BoundedLaw(), n_span=4, n_gamma=16)``), same batch, to tau =
  ``--strip-t1`` (default 200: a strip flight evaluates 64 quadrature points per right-hand
  side), fused (KenCarp4 at 3e-5 / 3e-8) against diffrax (Tsit5 at 1e-6 / 1e-9) with the same
  loads, and against diffrax with the loads as they were before the trig-free BoundedLaw path
  (alpha through atan2, then sin and cos: today's ``simulate_batch``).
- eager ``simulate_fast`` on 256 flights, called three times with new numbers.
- the 3-coefficient Jacobian of the final position (3 forward-mode tangents, ``vmap`` of
  ``jax.jvp``, steps frozen) against the forward flight, fused engine.

Every timing is the best of ``--repeats`` calls after a first (compiling) call; contenders
alternate inside each repeat, so a noisy machine affects them alike. jaxboom uses 2 CPU
devices (``XLA_FLAGS`` set below before JAX starts), numba 2 threads.
"""

from __future__ import annotations

import os

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import time  # noqa: E402

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import diffrax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402
from benchmarks.throughput import cpu_model, params_array, perturbed, rel_err, y0_array  # noqa: E402

T1 = 1000.0
FAST = dict(method="kencarp4", rtol=3e-5, atol=3e-8)
NOMINAL = dict(rtol=1e-6, atol=1e-9)


class _Atan2Bounded(jb.models.BoundedLaw):
    """BoundedLaw through alpha = beta - atan2(v3, v2) and sin/cos: the strip loads before the
    trig-free path, for the "today's simulate_batch" row."""

    def from_velocity(self, v2, v3, vabs, params):
        return jb.models.CoefficientLaw.from_velocity(self, v2, v3, vabs, params)


def best_of(fns: dict, repeats: int) -> dict:
    """{name: (first s, best s)}; the first call of each, then ``repeats`` alternating rounds."""
    out = {}
    for name, fn in fns.items():
        t = time.perf_counter()
        jax.block_until_ready(fn())
        out[name] = [time.perf_counter() - t, math.inf]
    for _ in range(repeats):
        for name, fn in fns.items():
            t = time.perf_counter()
            jax.block_until_ready(fn())
            out[name][1] = min(out[name][1], time.perf_counter() - t)
    return {k: tuple(v) for k, v in out.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--strip-t1", type=float, default=200.0)
    ap.add_argument("--out", default="benchmarks/results")
    ap.add_argument("--gradient-only", action="store_true", help="only the Jacobian table (jobs_gradient.json)")
    args = ap.parse_args()
    n, dev = args.n, min(2, len(jax.devices()))
    if args.gradient_only:
        res = dict(machine=dict(cpu=cpu_model(), cores=os.cpu_count(), devices=dev, jax=jax.__version__), n=n)
        res["gradient"] = _gradient(perturbed(n), jb.State.paper(), dev, args.repeats)
        out = pathlib.Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "jobs_gradient.json").write_text(json.dumps(res, indent=1))
        return
    import numba

    from benchmarks.peers import numba_dopri5

    numba_dopri5.compile()
    numba.set_num_threads(dev)
    S = jb.State.paper()
    y0 = y0_array(S)
    P = perturbed(n)
    Pa = params_array(P)
    res = dict(
        machine=dict(cpu=cpu_model(), cores=os.cpu_count(), devices=dev, jax=jax.__version__),
        n=n,
    )

    # --- accuracy -----------------------------------------------------------------------------
    Pref = perturbed(64, seed=1)
    ref = jax.jit(
        jax.vmap(lambda p: jb.simulate(p, S, T1, rtol=1e-12, atol=1e-12, solver=diffrax.Dopri8()).final.position)
    )(Pref)
    acc = {
        "simulate_batch (fused)": rel_err(jb.simulate_batch(Pref, S, T1, **FAST).final.position, ref),
        "simulate_batch (diffrax)": rel_err(
            jb.simulate_batch(Pref, S, T1, engine="diffrax", **NOMINAL).final.position, ref
        ),
        "numba 1e-6": rel_err(numba_dopri5.solve_batch(params_array(Pref), y0, T1, 1e-6, 1e-9)[0][:, 5:8], ref),
        "numba 3e-5": rel_err(numba_dopri5.solve_batch(params_array(Pref), y0, T1, 3e-5, 3e-8)[0][:, 5:8], ref),
    }
    res["accuracy"] = acc
    print("max relative final-position error vs Dopri8 1e-12 (64 flights):", acc, flush=True)

    # --- simulate_batch, averaged -------------------------------------------------------------------
    t_avg = best_of(
        {
            "simulate_batch (fused)": lambda: jb.simulate_batch(P, S, T1, **FAST).final.X1,
            "numba 1e-6": lambda: numba_dopri5.solve_batch(Pa, y0, T1, 1e-6, 1e-9)[0],
            "numba 3e-5": lambda: numba_dopri5.solve_batch(Pa, y0, T1, 3e-5, 3e-8)[0],
            "simulate_batch (diffrax)": lambda: jb.simulate_batch(P, S, T1, engine="diffrax", **NOMINAL).final.X1,
        },
        args.repeats,
    )
    res["averaged"] = {k: dict(first_s=a, steady_s=b, per_s=n / b) for k, (a, b) in t_avg.items()}
    for k, v in res["averaged"].items():
        print(f"averaged {k:28s} first {v['first_s']:6.2f} s steady {v['steady_s']:7.3f} s {v['per_s']:8.0f}/s")

    # --- strip model --------------------------------------------------------------------------------
    strip = jb.models.Strip(law=jb.models.BoundedLaw(), n_span=4, n_gamma=16)
    old = jb.models.Strip(law=_Atan2Bounded(), n_span=4, n_gamma=16)
    ts1 = args.strip_t1
    t_strip = best_of(
        {
            "strip (fused)": lambda: jb.simulate_batch(P, S, ts1, model=strip, **FAST).final.X1,
            "strip (diffrax)": lambda: jb.simulate_batch(P, S, ts1, model=strip, engine="diffrax", **NOMINAL).final.X1,
            "strip (diffrax, atan2 loads: before)": lambda: (
                jb.simulate_batch(P, S, ts1, model=old, engine="diffrax", **NOMINAL).final.X1
            ),
        },
        1,
    )
    a = jb.simulate_batch(perturbed(64, 1), S, ts1, model=strip, **FAST).final.position
    b = jb.simulate_batch(perturbed(64, 1), S, ts1, model=strip, engine="diffrax", rtol=1e-10, atol=1e-12)
    res["strip"] = {k: dict(first_s=x, steady_s=y, per_s=n / y, t1=ts1) for k, (x, y) in t_strip.items()}
    res["strip_agreement"] = rel_err(a, b.final.position)
    for k, v in res["strip"].items():
        print(f"strip {k:20s} first {v['first_s']:6.2f} s steady {v['steady_s']:7.3f} s {v['per_s']:8.0f}/s")

    # --- eager calls --------------------------------------------------------------------------------
    eager = []
    for i in range(3):
        p = perturbed(256, seed=10 + i)
        t = time.perf_counter()
        jax.block_until_ready(jb.simulate_fast(p, S, T1, **FAST).final.X1)
        eager.append(time.perf_counter() - t)
    res["eager_256_s"] = eager
    print("eager simulate_fast, 256 flights, 3 calls:", [round(e, 3) for e in eager], flush=True)

    res["gradient"] = _gradient(P, S, dev, args.repeats)

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "jobs.json").write_text(json.dumps(res, indent=1))
    print(markdown(res))


def _gradient(P, S, dev, repeats) -> dict:
    """The 3-coefficient Jacobian of the batch's final positions, each derivatives mode, against the flight."""

    def pos(c, derivatives="ind", P=P):
        p = P.replace(cx0=c[0], cx1=c[1], cy1=c[2])
        return jb.simulate_fast(p, S, T1, devices=dev, derivatives=derivatives, **FAST).final.position

    c0 = jnp.stack([jnp.asarray(P.cx0), jnp.asarray(P.cx1), jnp.asarray(P.cy1)])  # (3, B)
    # the flights are independent, so one tangent per coefficient covers every flight: 3 tangents
    basis = jnp.eye(3)[:, :, None] * jnp.ones_like(c0)[None]

    def jacobian(derivatives):
        return lambda c: jax.vmap(lambda v: jax.jvp(lambda c_: pos(c_, derivatives), (c,), (v,))[1])(basis)

    modes = {"jacobian (3 columns, ind)": "ind", "jacobian (3 columns, ind-central)": "ind-central"}
    modes["jacobian (3 columns, ad)"] = "ad"
    fwd = jax.jit(pos)
    fns = {"forward": lambda: fwd(c0)}
    jitted = {mode: jax.jit(jacobian(mode)) for mode in modes.values()}
    for name, mode in modes.items():
        fns[name] = lambda f=jitted[mode]: f(c0)
    t_g = best_of(fns, repeats)
    g = {k: dict(first_s=x, steady_s=y, ratio=y / t_g["forward"][1]) for k, (x, y) in t_g.items()}
    jac = {m: np.asarray(f(c0)) for m, f in jitted.items()}  # compiled by the timing above
    for m in ("ind", "ind-central"):
        scale = np.max(np.abs(jac["ad"]), axis=(1, 2))  # per coefficient, over flights and axes
        g[f"error {m} vs ad"] = float(np.max(np.max(np.abs(jac[m] - jac["ad"]), axis=(1, 2)) / scale))
    g["ratio"] = g["jacobian (3 columns, ind)"]["ratio"]
    for k, v in g.items():
        if isinstance(v, dict):
            print(f"gradient {k:36s} first {v['first_s']:6.2f} s steady {v['steady_s']:7.3f} s {v['ratio']:5.2f}x")
    print({k: v for k, v in g.items() if k.startswith("error")}, flush=True)
    return g


def markdown(res) -> str:
    n = res["n"]
    av = res["averaged"]
    nb = av["numba 1e-6"]["per_s"]
    lines = [
        f"| job (batch {n}) | first call (s) | steady (s) | flights/s | vs numba 1e-6 | max rel. error |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for k, v in av.items():
        e = res["accuracy"].get(k)
        lines.append(
            f"| {k} | {v['first_s']:.2f} | {v['steady_s']:.3f} | {v['per_s']:,.0f} | {v['per_s'] / nb:.2f}x |"
            f" {'' if e is None else f'{e:.1e}'} |"
        )
    st = res["strip"]
    t1s = next(iter(st.values()))["t1"]
    lines += [
        "",
        f"| strip model, BoundedLaw, 4 x 16 points, tau {t1s:g} | first call (s) | steady (s) | flights/s |",
        "|---|---:|---:|---:|",
    ]
    for k, v in st.items():
        lines.append(f"| {k} | {v['first_s']:.2f} | {v['steady_s']:.3f} | {v['per_s']:,.0f} |")
    ratio = st["strip (diffrax)"]["steady_s"] / st["strip (fused)"]["steady_s"]
    before = st["strip (diffrax, atan2 loads: before)"]["steady_s"] / st["strip (fused)"]["steady_s"]
    lines.append(
        f"\nfused against diffrax on the strip model: **{ratio:.1f}x** with the same loads, **{before:.1f}x** against"
        f" the diffrax path with the loads before this change; fused final positions within"
        f" {res['strip_agreement']:.1e} relative of diffrax at 1e-10"
    )
    e = res["eager_256_s"]
    lines.append(f"\neager simulate_fast, 256 flights: {e[0]:.2f} s, {e[1]:.3f} s, {e[2]:.3f} s")
    g = res["gradient"]
    lines.append("\n| 3-coefficient Jacobian of the final position | first call (s) | steady (s) | x forward |")
    lines.append("|---|---:|---:|---:|")
    for k, v in g.items():
        if isinstance(v, dict):
            lines.append(f"| {k} | {v['first_s']:.2f} | {v['steady_s']:.3f} | {v['ratio']:.2f} |")
    errs = ", ".join(f"{k}: {v:.1e}" for k, v in g.items() if k.startswith("error"))
    lines.append(f"\nlargest difference per column, relative to the column: {errs}")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
