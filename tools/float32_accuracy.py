"""Accuracy reached in float32 against float64, for the paper flight, a batch and a body preset.

    python tools/float32_accuracy.py [--out docs/float32.json]

Each flight runs twice with the same entry point and the same (default) settings: once in
float64, once in float32 (JAX's default dtype, no x64). The float32 tolerances are the defaults
of ``jaxboom.default_tolerances("float32")``. Reported: the relative error of the final
position (|p32 - p64| / |p64|), its maximum over the batch, and for the blade-element preset
the catch point.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/float32.json")
    args = ap.parse_args()
    import jax.numpy as jnp

    import jaxboom as jb
    from jaxboom._compat import enable_x64

    P, S = jb.Params.paper(), jb.State.paper()
    rows = {}

    def both(name, fn, summary):
        out = {}
        for x64 in (True, False):
            with enable_x64(x64):
                t = time.perf_counter()
                res = fn()
                out[x64] = summary(res)
                out[f"wall_{x64}"] = time.perf_counter() - t
        rows[name] = out
        return out

    def pos(tr):
        return np.asarray(tr.final.position, dtype=np.float64)

    for t1 in (1000.0, 10_000.0):
        o = both(f"simulate_fast paper tau {t1:g}", lambda t1=t1: jb.simulate_fast(P, S, t1), pos)
        o["rel_err"] = float(np.linalg.norm(o[False] - o[True]) / np.linalg.norm(o[True]))
    o = both("simulate (diffrax) paper tau 1000", lambda: jb.simulate(P, S, 1000.0), pos)
    o["rel_err"] = float(np.linalg.norm(o[False] - o[True]) / np.linalg.norm(o[True]))
    rng = np.random.default_rng(0)
    fields = {f: float(getattr(P, f)) * (1 + 0.05 * rng.uniform(-1, 1, 256)) for f in ("cx0", "cx1", "cy1", "mu")}
    o = both(
        "simulate_batch 256 (+-5%) tau 1000",
        lambda: jb.simulate_batch(P.replace(**{k: jnp.asarray(v) for k, v in fields.items()}), S, 1000.0),
        pos,
    )
    err = np.linalg.norm(o[False] - o[True], axis=-1) / np.linalg.norm(o[True], axis=-1)
    o["rel_err"] = float(err.max())
    o["rel_err_median"] = float(np.median(err))
    case = jb.load_case("vee")
    ts = np.linspace(0.0, case.t_max, int(case.t_max * 100) + 1)

    def catch(f):
        s = jb.summarize(f)
        return np.array([s["catch_m"], s["t_catch_s"], s["far_m"]])

    o = both(
        "fly vee preset (catch m, catch s, far m)", lambda: jb.fly(case.model, case.throw, case.t_max, ts=ts), catch
    )
    o["abs_err"] = np.abs(o[False] - o[True]).tolist()
    for o in rows.values():
        o["float64"] = np.asarray(o.pop(True)).tolist()
        o["float32"] = np.asarray(o.pop(False)).tolist()
    print(f"{'flight':44s} {'error (float32 vs float64)':>28s} {'wall f64 / f32 (s)':>20s}")
    for name, o in rows.items():
        e = o.get("rel_err", o.get("abs_err"))
        e = f"{e:.2e} rel" if isinstance(e, float) else "abs " + ", ".join(f"{v:.3g}" for v in e)
        print(f"{name:44s} {e:>28s} {o['wall_True']:9.1f} / {o['wall_False']:.1f}")
    Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
