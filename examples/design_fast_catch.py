"""Design for Fast Catch: the `quad` preset reshaped and re-thrown to come back sooner (issue 13).

``jaxboom.design`` moves the blade pitch and coning and the release speed, layover and
elevation, by gradients through the flight, to minimise the time until the boomerang comes down
through catch height at the thrower, while it keeps returning within 2 m, going at least as far
out as the starting throw and staying above 1 m before the catch. Prints the design before
and after, and draws both flights (top view, height, speed and spin).

    python examples/design_fast_catch.py [--steps 40] [--out docs/design_fast_catch.png]

The quadrature is coarse (4 Gauss points per blade, 4 inflow iterations) so that the run takes
minutes; the designed case is flown again at the preset's full quadrature at the end.
"""

import argparse
import json
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402

FREE = ("pitch", "coning", "speed", "layover", "elevation")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--min-range", type=float, default=None, help="m (default: the starting flight's range)")
    ap.add_argument("--out", default="docs/design_fast_catch.png")
    args = ap.parse_args()
    case = jb.load_case("quad", n_elements=4, inflow_iterations=4)
    t0 = time.perf_counter()
    res = jb.design(
        case,
        objective="fast_catch",
        free=FREE,
        steps=args.steps,
        learning_rate=0.03,
        min_range=args.min_range,
        progress=True,
    )
    wall = time.perf_counter() - t0
    print(f"\n{res.message} ({wall:.1f} s, compilation included)")
    print(f"{'field':>12} {'start':>10} {'designed':>10}")
    for k in FREE:
        print(f"{k:>12} {res.start[k]:10.3f} {res.values[k]:10.3f}")
    rows = {}
    for label, m in (("start", res.metrics_start), ("designed", res.metrics)):
        rows[label] = {k: float(getattr(m, k)[0]) for k in m._fields if k != "returned"}
        r = rows[label]
        print(
            f"{label:>9}: catch after {r['t_catch_s']:.2f} s, {r['catch_error_m']:.2f} m from the thrower, "
            f"range {r['range_m']:.1f} m, top {r['top_m']:.1f} m, catch speed {r['catch_speed_mps']:.1f} m/s"
        )
    # the designed boomerang at the preset's full quadrature (8 Gauss points, 5 inflow iterations)
    full = jb.load_case("quad")
    from jaxboom._cases import model_builder

    _, build = model_builder(full)
    geo = {k: v for k, v in res.values.items() if k in ("pitch", "coning")}
    ts = np.linspace(0.0, res.case.t_max, int(res.case.t_max * 100) + 1)
    f_start = jb.fly(full.model, full.throw, res.case.t_max, ts=ts)
    f_design = jb.fly(build(geo), res.case.throw, res.case.t_max, ts=ts)
    s_start, s_design = jb.summarize(f_start), jb.summarize(f_design)
    print(
        f"full quadrature: catch after {s_start['t_catch_s']:.2f} s -> {s_design['t_catch_s']:.2f} s, "
        f"{s_start['catch_m']:.2f} m -> {s_design['catch_m']:.2f} m from the thrower"
    )
    cycle = float(res.metrics.t_catch_s[0])
    print(
        "the fast-catch record cycle is under 2.8 s per throw and catch;"
        f" this design's flight alone takes {cycle:.2f} s"
    )
    out = dict(
        values=res.values,
        start=res.start,
        metrics=rows,
        feasible=res.feasible,
        wall_s=wall,
        history=res.history,
        full_quadrature={"start": s_start, "designed": s_design},
    )
    if args.out:
        from jaxboom.plotting import have_matplotlib, plot_body_flights

        with open(args.out.rsplit(".", 1)[0] + ".json", "w") as fh:
            json.dump(out, fh, indent=1, default=float)
        if have_matplotlib():
            plot_body_flights(
                {
                    f"quad, catch {s_start['t_catch_s']:.2f} s": f_start,
                    f"designed, catch {s_design['t_catch_s']:.2f} s": f_design,
                },
                title="Fast Catch design (jaxboom.design)",
                path=args.out,
            )
            print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
