"""Is the fast-catch record cycle within the model's reach? A design from a fast-catch boomerang (issue 13).

    python tools/fast_catch_record.py [--n 768] [--steps 40] [--out docs/fast_catch_record.json]

The record in Fast Catch (five throws and catches) is about 14 s: under 2.8 s per throw and
catch, so under about 2.5 s of flight, and each throw must cross the 20 m circle around the
thrower. ``examples/design_fast_catch.py`` starts from the ``quad``, a slow hovering cross
(6.6 s at best). This study starts instead from the kind of boomerang fast-catch throwers use:
a small, light tri-blade (``START`` below: three 0.22 m blades, 70 g, 5 g tip weights, the section
and polar of the ``triblade`` preset before 2026-12-22), on the coarse quadrature (4 Gauss points per blade, 4 inflow
iterations) with momentum-theory inflow.

1. ``--n`` random throws (speed 20-34 m/s, spin 10-22 rev/s, layover 0-45 deg, elevation
   -2-15 deg, disc angle -10-10 deg), flown in one batch; counted: those that cross 20 m and
   come down through catch height within ``--radius`` m of the thrower; the start of the
   solve: of those that go ``--min-far`` m out, the one that passes nearest the thrower.
2. :func:`jaxboom.aim` from it (speed, spin, layover and elevation free) onto the thrower.
3. :func:`jaxboom.design` with ``objective="fast_catch"``, ``min_range=20`` and the
   geometry and release free (``FREE``), Adam.

Measured (2026-12-21, ``--n 384 --seed 1``, 5 g tip weights): none of the throws crosses
20 m and comes back; the aim finds no catch nearer than 12.3 m and the design no accepted
step (``docs/aim_and_design.md``, "Asked from a fast-catch boomerang").

Prints each stage and writes JSON: the start, the aimed throw, the design, the flight times.
Not a test.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

import jax
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))

#: the starting boomerang, as case-file fields (the section, polar and options of the ``triblade``
#: preset before 2026-12-22, :data:`SECTION`)
START = dict(mass=0.070, blade_length=0.22, chord=0.036, coning=2.0, pitch=2.0, ac_offset=0.010, tip_mass=0.005)
#: the rest of the starting case file: the ``triblade`` preset's file before 2026-12-22 (``git show
#: d4bdba0:jaxboom/data/cases/triblade.toml``), kept here so that the study does not move with the preset
SECTION = """\
n_blades = 3
folding_angle = 120.0
ac_offset_along = "chord"

[polar]
cl = "{polars}/naca0012_re50k_cl.csv"
cd = "{polars}/naca0012_re50k_cd.csv"
cm = "{polars}/naca0012_re50k_cm.csv"
cl_scale = 1.23
cd_scale = 1.03
cm_scale = 1.0

[aero]
induced_velocity = "momentum"
kx = 1.5
tip_loss = "all"
n_elements = 8
quadrature = "gauss"

[air]
rho = 1.22
g = 9.81
wind = [0.0, 0.0, 0.0]

[throw]
speed = 17.25
elevation = 15.71
spin = 13.027
layover = 0.958
disc_angle = -1.661
height = 1.5
t_max = 6.0
"""
RANGES = dict(
    speed=(20.0, 34.0), spin=(10.0, 22.0), layover=(0.0, 45.0), elevation=(-2.0, 15.0), disc_angle=(-10.0, 10.0)
)
FREE = ("pitch", "coning", "blade_length", "tip_mass", "speed", "spin", "layover", "elevation")
MIN_RANGE = 20.0


def start_case_file(directory: pathlib.Path) -> pathlib.Path:
    """A case file of the starting boomerang: :data:`START`'s values with :data:`SECTION`."""
    from jaxboom._polar import DATA

    polars = (DATA / "polars").resolve()
    fields = "\n".join(f"{k} = {v}" for k, v in START.items())
    text = (
        "# tools/fast_catch_record.py: a small fast-catch boomerang (the triblade's section before 2026-12-22)\n"
        f'name = "fast_catch_start"\n\n[boomerang]\n{fields}\n' + SECTION.format(polars=polars)
    )
    path = directory / "fast_catch_start.toml"
    path.write_text(text)
    return path


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=768)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--radius", type=float, default=3.0, help="m: the scan's catch radius")
    ap.add_argument("--min-far", type=float, default=13.0, help="m: how far out the solve's start must go")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="docs/fast_catch_record.json")
    a = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    from find_throws import feasible, fly_many

    import jaxboom as jb

    t0 = time.time()
    out = dict(start_boomerang=START, ranges=RANGES)
    with tempfile.TemporaryDirectory() as d:
        path = start_case_file(pathlib.Path(d))
        case = jb.load_case(str(path), n_elements=4, inflow_iterations=4)
        rng = np.random.default_rng(a.seed)
        throws = {k: rng.uniform(lo, hi, 4 * a.n) for k, (lo, hi) in RANGES.items()}
        ok = feasible(throws)
        throws = {k: v[ok][: a.n] for k, v in throws.items()}
        sums = fly_many(case, throws, 1e-5)
        far = np.array([x["far_m"] for x in sums])
        closest = np.array([x["closest_m"] for x in sums])
        n20 = int(np.sum([x["far_m"] >= MIN_RANGE and x["catch_m"] < a.radius for x in sums]))
        out["scan"] = dict(n=len(sums), crossing_20m_and_back=n20, beyond_15m=int(np.sum(far >= 15.0)))
        print(f"stage 1: {len(sums)} throws, {n20} cross 20 m and come back ({time.time() - t0:.0f} s)", flush=True)
        # the start of the solve: of the throws that go at least --min-far out, the nearest return
        pool = np.flatnonzero(far >= a.min_far)
        if pool.size == 0:
            raise SystemExit(f"no throw goes {a.min_far} m out (farthest {far.max():.1f} m)")
        best = int(pool[np.argmin(closest[pool])])
        first = case.throw.replace(**{k: float(v[best]) for k, v in throws.items()})
        out["scan"]["start"] = dict(throw={k: float(v[best]) for k, v in throws.items()}, summary=sums[best])
        print(f"  start: {out['scan']['start']}", flush=True)
        r = jb.aim(case.model, first, free=("speed", "spin", "layover", "elevation"), t_max=case.t_max)
        print(f"stage 2: aim: {r.message} ({time.time() - t0:.0f} s)", flush=True)
        aimed = r.throw if r.returned else first
        ts = np.linspace(0.0, case.t_max, int(case.t_max * 100) + 1)
        s_aim = jb.summarize(jb.fly(case.model, aimed, case.t_max, ts=ts))
        out["aimed"] = dict(throw={k: float(getattr(aimed, k)) for k in RANGES}, summary=s_aim, message=r.message)
        print(f"  aimed: catch {s_aim['catch_m']:.2f} m at {s_aim['t_catch_s']:.2f} s, far {s_aim['far_m']:.1f} m")
        res = jb.design(
            case,
            throw=aimed,
            objective="fast_catch",
            free=FREE,
            bounds=dict(tip_mass=(0.0, 0.010), blade_length=(0.18, 0.26)),
            steps=a.steps,
            learning_rate=0.03,
            min_range=MIN_RANGE,
            min_height=0.5,
            progress=True,
        )
        m0, m1 = res.metrics_start, res.metrics
        row = lambda m: {k: float(getattr(m, k)[0]) for k in m._fields}
        out["design"] = dict(values=res.values, start=res.start, before=row(m0), after=row(m1), message=res.message)
        print(f"stage 3: {res.message} ({time.time() - t0:.0f} s)")
        for k in FREE:
            print(f"  {k:>12} {res.start[k]:10.4f} -> {res.values[k]:10.4f}")
        print(f"  before: {row(m0)}\n  after:  {row(m1)}")
    out["seconds"] = round(time.time() - t0, 1)
    pathlib.Path(a.out).write_text(json.dumps(out, indent=1, default=float) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
