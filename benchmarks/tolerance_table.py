"""Issue 13's tolerance-table target: aim's Jacobian against central finite differences.

    python -m benchmarks.tolerance_table [--rtols 1e-6 1e-9] [--out benchmarks/results/tolerance_table.json]

``jaxboom.aim`` brings the ``quad`` preset (coarse quadrature: 4 Gauss points per blade, the
default 5 inflow iterations) back from a guess 3% fast, with speed, spin and layover free, at
each flight tolerance ``rtol`` (``atol`` = ``rtol``). At the aimed throw, each column of the
tolerance table (metres of catch-point movement per m/s, rev/s, degree) is compared with
central differences of independent flights at two steps h and h/2; their spread says how well
the difference quotient itself is determined. Reported: the largest difference over the table's
entries relative to its column's length (``rel_col``) and relative to each entry (``rel_entry``).
Target: 1e-3. Prints a table and writes JSON. Tests never run this.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402
from jaxboom._aim import catch_point  # noqa: E402

STEPS = {"speed": 0.05, "spin": 0.05, "layover": 0.1}  # m/s, rev/s, degrees


def measure(rtol: float, free=("speed", "spin", "layover")) -> dict:
    case = jb.load_case("quad", n_elements=4)
    guess = case.throw.replace(speed=float(case.throw.speed) * 1.03)
    t0 = time.perf_counter()
    res = jb.aim(case.model, guess, free=free, t_max=case.t_max, rtol=rtol, atol=rtol, max_iter=12)
    wall = time.perf_counter() - t0
    ts = np.linspace(0, case.t_max, int(round(case.t_max / 0.01)) + 1)

    def catch(**ch):
        f = jb.fly(case.model, res.throw.replace(**ch), case.t_max, ts=ts, rtol=rtol, atol=rtol)
        return np.asarray(catch_point(f.t, f.position, f.reached, 1.5, f.state.velocity)[0])

    cols = {}
    for i, k in enumerate(free):
        x = float(getattr(res.throw, k))
        fds = []
        for h in (STEPS[k], STEPS[k] / 2):
            fds.append((catch(**{k: x + h}) - catch(**{k: x - h})) / (2 * h))
        j = np.asarray(res.jacobian[:, i])
        fd = fds[1]
        cols[k] = dict(
            jacobian=j.tolist(),
            fd_h=fds[0].tolist(),
            fd_h2=fds[1].tolist(),
            rel_col=float(np.abs(j - fd).max() / np.linalg.norm(fd)),
            rel_entry=float((np.abs(j - fd) / np.abs(fd)).max()),
            fd_spread=float(np.abs(fds[0] - fds[1]).max() / np.linalg.norm(fd)),
        )
    return dict(rtol=rtol, error_m=res.error_m, converged=res.converged, aim_s=wall, columns=cols)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtols", type=float, nargs="+", default=[1e-6, 1e-9])
    ap.add_argument("--out", default="benchmarks/results/tolerance_table.json")
    a = ap.parse_args()
    rows = [measure(r) for r in a.rtols]
    head = ("rtol", "variable", "table (m per unit)", "central diff", "rel_col", "rel_entry", "fd spread")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (7, 9, 22, 22, 8, 9, 9), strict=True)))
    for r in rows:
        for k, c in r["columns"].items():
            j, fd = c["jacobian"], c["fd_h2"]
            print(
                f"{r['rtol']:7.0e} {k:>9} {j[0]:10.5f} {j[1]:10.5f}  {fd[0]:10.5f} {fd[1]:10.5f}"
                f" {c['rel_col']:8.1e} {c['rel_entry']:9.1e} {c['fd_spread']:9.1e}"
            )
    out = pathlib.Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(jax=jax.__version__, rows=rows), indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
