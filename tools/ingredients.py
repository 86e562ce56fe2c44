"""Which ingredient brings the four-wing case home? Each switched off in turn (issue 12).

Flies ``smartboomerang_4w`` as its case file sets it up (the source's inflow sign and tip-loss
placement), then with one ingredient changed, and writes ``docs/ingredients.json`` and a
markdown table on stdout. Run: ``python tools/ingredients.py`` (about 3 minutes on 2 cores).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

SOURCE_T = 2.85  # s, the source's run (Boomerang_Sim.m)


def main():
    import jaxboom as jb
    from jaxboom._compat import enable_x64
    from jaxboom.models import BladeElement

    case = jb.load_case("smartboomerang_4w")
    base = case.model
    b = base.boomerang

    def with_boom(**changes):
        nb = eqx.tree_at(lambda m: tuple(getattr(m, k) for k in changes), b, tuple(changes.values()))
        return eqx.tree_at(lambda m: m.boomerang, base, nb)

    def opts(**kw):
        o = dict(
            rho=base.rho,
            g=base.g,
            kx=base.kx,
            inflow=base.inflow,
            tip_loss=base.tip_loss,
            pitching_moment=base.pitching_moment,
            n_elements=base.n_elements,
            quadrature=base.quadrature,
        )
        o.update(kw)
        return BladeElement(b, **o)

    I = np.asarray(b.inertia)
    runs = {
        "as the case file (source inflow sign, in-plane tip loss)": (base, case.throw),
        "momentum-theory inflow": (opts(inflow="momentum"), case.throw),
        "no induced velocity": (opts(inflow="none"), case.throw),
        "no fore-aft inflow variation (kx = 0)": (opts(kx=0.0), case.throw),
        "no tip loss": (opts(tip_loss="none"), case.throw),
        "tip loss on the whole load": (opts(tip_loss="all"), case.throw),
        "no coning": (with_boom(coning=jnp.zeros(4)), case.throw),
        "no pitching moment": (opts(pitching_moment=False), case.throw),
        "no aerodynamic-centre offset": (with_boom(offset=jnp.zeros((4, 3)), ac_offset=jnp.zeros(4)), case.throw),
        "ac line c/4 ahead of the mass line along each chord (not the source's vectors)": (
            with_boom(offset=jnp.zeros((4, 3)), ac_offset=jnp.full(4, 0.0125)),
            case.throw,
        ),
        "inertia ratio C/A = 2.5 (A lowered)": (
            with_boom(inertia=jnp.asarray(np.diag([I[2, 2] / 2.5] * 2 + [I[2, 2]]))),
            case.throw,
        ),
        "disc angle 0 (velocity in the disc plane)": (base, case.throw.replace(disc_angle=0.0)),
    }
    ts = np.linspace(0.0, case.t_max, int(case.t_max * 100) + 1)
    rows = {}
    with enable_x64(True):
        for name, (model, throw) in runs.items():
            t0 = time.time()
            f = jb.fly(model, throw, case.t_max, ts=ts, rtol=1e-7, atol=1e-7)
            s = jb.summarize(f)
            # where it is at the end of the source's own run (Boomerang_Sim.m: 2.85 s)
            P = np.asarray(f.state.position)
            k = int(round(SOURCE_T * 100))
            s["at_source_end_m"] = float(np.hypot(*P[k, :2])) if s["t_end_s"] >= SOURCE_T else float("nan")
            z = P[30 : k + 1, 2]  # from 0.3 s (after the release's first dip) to 2.85 s
            s["low_before_source_end_m"] = float(np.min(z[np.isfinite(z)]))
            rows[name] = s
            print(
                f"{name}: {s['t_end_s']:.2f} s ({s['status']}), far {s['far_m']:.1f} m, "
                f"closest {s['closest_m']:.1f} m, "
                f"at {SOURCE_T} s {s['at_source_end_m']:.1f} m, ends {s['land_m']:.1f} m ({time.time() - t0:.0f} s)",
                flush=True,
            )
    out = Path(__file__).resolve().parents[1] / "docs" / "ingredients.json"
    out.write_text(json.dumps(rows, indent=2) + "\n")
    print(
        "\n| change from the case file | flight (s) | how it ends | farthest (m) | top (m) |"
        " lowest after 0.3 s (m) | closest return (m) | from the thrower at 2.85 s (m) | ends at (m) |"
    )
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|")
    for name, s in rows.items():
        at = "(landed)" if math.isnan(s["at_source_end_m"]) else f"{s['at_source_end_m']:.1f}"
        print(
            f"| {name} | {s['t_end_s']:.2f} | {s['status']} | {s['far_m']:.1f} | {s['top_m']:.1f} |"
            f" {s['low_before_source_end_m']:.1f} | {s['closest_m']:.1f} | {at} | {s['land_m']:.1f} |"
        )


if __name__ == "__main__":
    main()
