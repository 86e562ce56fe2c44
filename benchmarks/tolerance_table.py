"""Issue 13's tolerance-table target: aim's Jacobian against central finite differences.

    python -m benchmarks.tolerance_table [--configs linear:1e-6:1e-8 smooth:1e-6:1e-8 ...]
                                         [--fd-rtol 1e-11] [--out benchmarks/results/tolerance_table.json]

``jaxboom.aim`` brings the ``quad`` preset (coarse quadrature: 4 Gauss points per blade, the
default 5 inflow iterations) back from a guess 3% fast, with speed, spin and layover free. A
config ``INTERP:RTOL:TABLE_RTOL`` sets the polar's interpolation (``linear`` or ``smooth``), the
solve's flight tolerance (``atol`` = ``rtol``) and ``aim``'s ``table_rtol`` (``none``: the
solve's Jacobian; a number: the table's own flight, its tangents in the error norm). At the
aimed throw, each column of the tolerance table (metres of catch-point movement per m/s,
rev/s, degree) is compared with central differences of independent flights at ``--fd-rtol``
(default 1e-11; the table's own tolerance where that is tighter), at two steps h and h/2; their spread says how
well the difference quotient itself is determined. Reported: the largest difference over the
table's entries relative to its column's length (``rel_col``) and relative to each entry
(``rel_entry``), and each entry against the Richardson extrapolation (4 D(h/2) - D(h)) / 3 of
the two quotients (their h^2 truncation removed). Target: 1e-3. Prints a table and writes
JSON. Tests never run this.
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


def measure(interp: str, rtol: float, table_rtol, fd_rtol: float = 1e-11, free=("speed", "spin", "layover")) -> dict:
    case = jb.load_case("quad", n_elements=4, interpolation=interp)
    guess = case.throw.replace(speed=float(case.throw.speed) * 1.03)
    t0 = time.perf_counter()
    res = jb.aim(
        case.model, guess, free=free, t_max=case.t_max, rtol=rtol, atol=rtol, max_iter=12, table_rtol=table_rtol
    )
    wall = time.perf_counter() - t0
    ts = np.linspace(0, case.t_max, int(round(case.t_max / 0.01)) + 1)
    fd_rtol = min(fd_rtol, rtol if table_rtol is None else table_rtol)

    def catch(**ch):
        f = jb.fly(case.model, res.throw.replace(**ch), case.t_max, ts=ts, rtol=fd_rtol, atol=fd_rtol)
        return np.asarray(catch_point(f.t, f.position, f.reached, 1.5, f.state.velocity)[0])

    cols = {}
    for i, k in enumerate(free):
        x = float(getattr(res.throw, k))
        fds = []
        for h in (STEPS[k], STEPS[k] / 2):
            fds.append((catch(**{k: x + h}) - catch(**{k: x - h})) / (2 * h))
        j = np.asarray(res.jacobian[:, i])
        fd = fds[1]
        rich = (4 * fds[1] - fds[0]) / 3
        cols[k] = dict(
            jacobian=j.tolist(),
            fd_h=fds[0].tolist(),
            fd_h2=fds[1].tolist(),
            rel_col=float(np.abs(j - fd).max() / np.linalg.norm(fd)),
            rel_entry=float((np.abs(j - fd) / np.abs(fd)).max()),
            fd_spread=float(np.abs(fds[0] - fds[1]).max() / np.linalg.norm(fd)),
            # Richardson: the h^2 term of the central quotient removed, (4 D(h/2) - D(h)) / 3
            fd_richardson=rich.tolist(),
            rel_entry_richardson=float((np.abs(j - rich) / np.abs(rich)).max()),
        )
    return dict(
        interpolation=interp,
        rtol=rtol,
        table_rtol=table_rtol,
        fd_rtol=fd_rtol,
        error_m=res.error_m,
        converged=res.converged,
        aim_s=wall,
        columns=cols,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--configs",
        nargs="+",
        default=["linear:1e-6:1e-8", "smooth:1e-6:1e-8"],
    )
    ap.add_argument("--fd-rtol", type=float, default=1e-11, help="the difference quotients' flights (default 1e-11)")
    ap.add_argument("--out", default="benchmarks/results/tolerance_table.json")
    a = ap.parse_args()
    rows = []
    for c in a.configs:
        interp, rtol, trt = c.split(":")
        rows.append(measure(interp, float(rtol), None if trt == "none" else float(trt), a.fd_rtol))
    head = ("polar", "rtol", "table", "aim s", "variable", "table (m per unit)", "central diff", "rel_col")
    head += ("rel_entry", "fd spread", "rel_entry (Richardson)")
    widths = (6, 7, 7, 6, 9, 22, 22, 8, 9, 9, 22)
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, widths, strict=True)))
    for r in rows:
        trt = "solve" if r["table_rtol"] is None else f"{r['table_rtol']:.0e}"
        for k, c in r["columns"].items():
            j, fd = c["jacobian"], c["fd_h2"]
            print(
                f"{r['interpolation']:>6} {r['rtol']:7.0e} {trt:>7} {r['aim_s']:6.1f} {k:>9}"
                f" {j[0]:10.5f} {j[1]:10.5f}  {fd[0]:10.5f} {fd[1]:10.5f}"
                f" {c['rel_col']:8.1e} {c['rel_entry']:9.1e} {c['fd_spread']:9.1e}"
                f" {c['rel_entry_richardson']:22.1e}"
            )
    out = pathlib.Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(dict(jax=jax.__version__, rows=rows), indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
