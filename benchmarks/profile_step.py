"""Profile of one fused step: forward, JVP and VJP, and the right-hand side alone (not a test).

The cost of one step of ``simulate_fast``'s loop body (:func:`jaxboom._engine._loop._stepper`,
the same function the loop calls) on ``--lanes`` lanes of the paper's flight with 5% perturbed
parameters, repeated ``--reps`` times inside a ``fori_loop`` so that dispatch does not count:

- rhs: one evaluation of the averaged model's derivative on the rows (loads + rigid body);
- forward: one step of ``--method``;
- jvp: the step and one tangent (what each column of a forward-mode Jacobian pays);
- vjp: the step's pullback (what a discrete adjoint would pay per step).

    python -m benchmarks.profile_step [--lanes 384] [--h 2.0] [--method kencarp4] [--json PATH]
"""

import argparse
import json
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402
from jaxboom._engine import _layout as layout  # noqa: E402
from jaxboom._engine import _loop as loop  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lanes", type=int, default=384)
    ap.add_argument("--h", type=float, default=2.0, help="step size (tau); kencarp4 at 3e-5 takes ~1.7 on average")
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--method", default="kencarp4", choices=sorted(loop.TABLEAUS))
    ap.add_argument("--json", default=None, help="also write the rows here")
    args = ap.parse_args()
    L = args.lanes
    base = jb.Params.paper()
    rng = np.random.default_rng(0)
    P = jb.Params(**{f: float(getattr(base, f)) * (1 + 0.05 * rng.standard_normal(L)) for f in jb.Params.fields()})
    Pr = layout.param_rows(P, (0.0, 0.0, 0.0), jnp.float64)
    Y = layout.state_rows(jb.State.paper(), False, jnp.float64)[:, None] * jnp.ones((1, L))
    h = jnp.full(L, args.h)
    t = jnp.zeros(L)
    f = layout.derivative(jb.models.Averaged(), False)
    J = Pr[layout.PARAM_FIELDS.index("J")]
    stepper, _ = loop._stepper(args.method)

    def step(Y, Pr):
        return stepper(lambda Yx, tx: f(Pr, Yx, tx), Y, t, h, J, None, None)[0]

    def repeat(fn):
        return jax.jit(lambda Y: jax.lax.fori_loop(0, args.reps, lambda i, c: fn(c), Y))

    def pullback(ct):
        _, vjp = jax.vjp(step, Y + 1e-9 * ct, Pr)
        dY, dP = vjp(ct)
        return 0.5 * dY + 1e-3 * dP.sum()

    cases = {
        "rhs (loads + rigid body)": repeat(lambda Y: Y + 1e-9 * f(Pr, Y, t)),
        "forward step": repeat(lambda Y: 0.999 * step(Y, Pr) + 0.001 * Y),
        "jvp (step + 1 tangent)": repeat(lambda T: 0.5 * jax.jvp(lambda y: step(y, Pr), (Y + 1e-9 * T,), (T,))[1]),
        "vjp (pullback)": repeat(pullback),
    }
    rows = []
    for name, fn in cases.items():
        jax.block_until_ready(fn(Y))
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            jax.block_until_ready(fn(Y))
            best = min(best, time.perf_counter() - t0)
        rows.append({"case": name, "us": best / args.reps * 1e6})
    fwd = rows[1]["us"]
    print(f"| {args.method}, {L} lanes | us | ns / lane | / forward step |\n|---|---:|---:|---:|")
    for r in rows:
        print(f"| {r['case']} | {r['us']:.1f} | {r['us'] * 1e3 / L:.0f} | {r['us'] / fwd:.2f}x |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"lanes": L, "method": args.method, "h": args.h, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
