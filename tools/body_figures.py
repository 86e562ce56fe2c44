"""Figures of the general model's cases and presets for the README (issue 12).

    python tools/body_figures.py      # docs/cases_4w.png, docs/body_presets.png

Flies ``smartboomerang_4w`` (as the file, and with momentum-theory inflow) and the presets
``vee``, ``quad`` and ``triblade`` (float64, Dopri5 rtol 1e-7, 100 saves per second) and draws them with
:func:`jaxboom.plotting.plot_body_flights`.
"""

from __future__ import annotations

import jax
import numpy as np


def main():
    jax.config.update("jax_enable_x64", True)
    import jaxboom as jb
    from jaxboom.plotting import plot_body_flights

    def flight(case):
        ts = np.linspace(0.0, case.t_max, int(case.t_max * 100) + 1)
        return jb.fly(case.model, case.throw, case.t_max, ts=ts, rtol=1e-7, atol=1e-7)

    four = {
        "smartboomerang_4w (source inflow sign)": flight(jb.load_case("smartboomerang_4w")),
        "same, momentum-theory inflow": flight(jb.load_case("smartboomerang_4w", inflow="momentum")),
    }
    plot_body_flights(four, title="the source's four-wing case", path="docs/cases_4w.png")
    presets = {name: flight(jb.preset(name)) for name in ("vee", "quad", "triblade")}
    plot_body_flights(presets, title="body presets (uniform blades, momentum inflow)", path="docs/body_presets.png")
    for k, f in {**four, **presets}.items():
        s = jb.summarize(f)
        print(
            f"{k}: far {s['far_m']:.1f} m, top {s['top_m']:.1f} m, catch {s['catch_m']:.2f} m at {s['t_catch_s']:.2f} s"
        )


if __name__ == "__main__":
    main()
