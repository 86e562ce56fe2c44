"""Issue 13's targets: a tracked-flight fit and an aim from a poor first guess, timed (cold and warm).

    python -m benchmarks.gradient_jobs [--skip-full] [--aim-only] [--out benchmarks/results/gradient_jobs.json]

1. **Tracked fit.** A synthetic 4 s flight of the ``quad`` preset at 30 frames/s with 5 cm of
   noise (released at (1.0, -0.5) m, 0.3 s into the tracker's clock, cl x 1.04, cd x 0.95),
   fitted from a guess 5% off in speed and spin, 2-3 degrees off in every angle and 10 cm off
   in height: the release (7 fields), its offsets (3) and cl_scale, cd_scale. The first call
   compiles; "warm" is a second call on new noise. Target: under 30 s warm.
2. **Aim.** ``jaxboom.aim`` of the ``quad`` from first guesses 20% off in speed and spin and
   5 degrees off in layover, every combination of signs (8 guesses; speed, spin and layover
   free). Target: a catch error under 0.1 m within 30 s. The first guess is timed cold
   (compilation included) and warm, the others warm.

Both run on the coarse quadrature (4 Gauss points, 4 inflow iterations) and, unless
``--skip-full``, on the preset's own (8 Gauss points, 5 inflow iterations). Prints a table and
writes JSON. Tests never run this.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax

jax.config.update("jax_enable_x64", True)

import jaxboom as jb  # noqa: E402
from jaxboom._cases import model_builder  # noqa: E402

OFFSET = (1.0, -0.5, 0.3)


def tracked(case):
    values, build = model_builder(case)
    tv = {"cl_scale": values["cl_scale"] * 1.04, "cd_scale": values["cd_scale"] * 0.95}
    true_case = case._replace(model=build(tv))
    th = case.throw
    truth = {k: float(getattr(th, k)) for k in ("speed", "spin", "layover", "elevation", "direction", "disc_angle")}
    truth |= dict(height=float(th.height), x_offset=OFFSET[0], y_offset=OFFSET[1], t_offset=OFFSET[2]) | tv
    guess = th.replace(
        speed=float(th.speed) * 1.05,
        spin=float(th.spin) * 0.95,
        layover=float(th.layover) + 3.0,
        elevation=float(th.elevation) - 2.0,
        direction=float(th.direction) + 3.0,
        disc_angle=float(th.disc_angle) + 2.0,
        height=float(th.height) + 0.1,
    )
    rows = []
    for seed in (2, 3):
        t, p = jb.synthetic_track(true_case, th, fps=30.0, duration=4.0, noise_m=0.05, seed=seed, offset=OFFSET)
        t0 = time.perf_counter()
        res = jb.fit_track(case, t, p, throw=guess)
        wall = time.perf_counter() - t0
        z = {k: (res.values[k] - truth[k]) / res.stderr[k] for k in res.fields}
        rows.append(
            dict(
                seed=seed,
                wall_s=wall,
                iterations=res.n_steps,
                converged=res.converged,
                rms_m=res.rms_m,
                max_abs_z=max(abs(v) for v in z.values()),
                z=z,
                identifiable=all(res.identifiable.values()),
            )
        )
        print(
            f"  tracked fit, seed {seed}: {wall:.1f} s, {res.n_steps} iterations, RMS {res.rms_m:.3f} m, "
            f"max |estimate - truth| / stderr {rows[-1]['max_abs_z']:.2f}"
        )
    return rows


#: the issue's poor first guesses: 20% off in speed and spin, 5 degrees in layover, every sign
POOR_GUESSES = [(a, b, c) for a in (0.8, 1.2) for b in (0.8, 1.2) for c in (-5.0, 5.0)]


def aimed(case, guesses=POOR_GUESSES):
    th = case.throw
    rows = []
    for n, (fs, fw, dl) in enumerate(guesses):
        guess = th.replace(speed=float(th.speed) * fs, spin=float(th.spin) * fw, layover=float(th.layover) + dl)
        for rep in ("cold", "warm") if n == 0 else ("warm",):
            t0 = time.perf_counter()
            res = jb.aim(case.model, guess, free=("speed", "spin", "layover"), t_max=case.t_max + 3.0, max_iter=40)
            wall = time.perf_counter() - t0
            rows.append(
                dict(
                    call=rep,
                    guess=dict(speed_factor=fs, spin_factor=fw, layover_offset_deg=dl),
                    wall_s=wall,
                    error_m=res.error_m,
                    converged=res.converged,
                    flights=res.iterations,
                    scanned=res.scanned,
                    message=res.message,
                    throw={k: float(getattr(res.throw, k)) for k in ("speed", "spin", "layover")},
                )
            )
            print(
                f"  aim (speed x{fs}, spin x{fw}, layover {dl:+.0f} deg; {rep}): {wall:.1f} s, catch error "
                f"{res.error_m:.4f} m, {res.scanned} scanned + {res.iterations} flights: {res.message}"
            )
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-full", action="store_true")
    ap.add_argument("--aim-only", action="store_true", help="skip the tracked fits")
    ap.add_argument("--out", default="benchmarks/results/gradient_jobs.json")
    args = ap.parse_args()
    out = {}
    configs = [("coarse (4 Gauss points, 4 inflow iterations)", dict(n_elements=4, inflow_iterations=4))]
    if not args.skip_full:
        configs.append(("preset (8 Gauss points, 5 inflow iterations)", {}))
    for label, kw in configs:
        case = jb.load_case("quad", **kw)
        print(label)
        out[label] = dict(tracked=[] if args.aim_only else tracked(case), aim=aimed(case))
    print("\n| quadrature | job | first call (s) | warm (s) | result |")
    print("|---|---|---:|---:|---|")
    for label, r in out.items():
        tr, am = r["tracked"], r["aim"]
        if tr:
            print(
                f"| {label} | tracked fit, 12 fields | {tr[0]['wall_s']:.1f} | {tr[1]['wall_s']:.1f} | "
                f"max z {max(x['max_abs_z'] for x in tr):.2f}, {tr[1]['iterations']} iterations |"
            )
        warm = [a for a in am if a["call"] == "warm"]
        print(
            f"| {label} | aim from 20%/5 deg off ({len(warm)} guesses) | {am[0]['wall_s']:.1f} | "
            f"{min(a['wall_s'] for a in warm):.1f}-{max(a['wall_s'] for a in warm):.1f} | "
            f"{sum(a['converged'] for a in warm)}/{len(warm)} converged, worst catch error "
            f"{max(a['error_m'] for a in warm):.3f} m |"
        )
    path = pathlib.Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1, default=float))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
