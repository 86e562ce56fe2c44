"""Quadrature convergence of the blade-element loads (issue 12; flights: benchmarks/blade_element.py).

    python tools/quadrature.py            # writes docs/quadrature.json, prints markdown tables

Loads: 256 random body states (velocity 5-30 m/s in any direction, spin 5-20 rev/s, tumble
rates up to 5 rad/s) of the four-wing case with momentum-theory inflow and tip loss on every
force (the tip-loss factor vanishes like sqrt(1 - r/l) at the tip, the hardest integrand),
each rule against 64-point Gauss: the largest error of the force and of the moment over the
states, relative to the largest load.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

RULES = [("gauss", n) for n in (4, 6, 8, 10, 12, 16, 24)] + [("trapezoid", n) for n in (10, 20, 50, 100)]


def main():
    jax.config.update("jax_enable_x64", True)
    import jaxboom as jb

    rng = np.random.default_rng(3)
    n = 256
    d = rng.normal(size=(n, 3))
    vb = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(5, 30, (n, 1))
    w = np.column_stack([rng.normal(0, 3, n), rng.normal(0, 3, n), 2 * math.pi * rng.uniform(5, 20, n)])
    vb, w = jnp.asarray(vb), jnp.asarray(w)

    def loads(rule, nel, **kw):
        case = jb.load_case(
            "smartboomerang_4w", inflow="momentum", tip_loss="all", quadrature=rule, n_elements=nel, **kw
        )
        F, M, _ = eqx.filter_jit(lambda m, a, b: m.loads(a, b))(case.model, vb, w)
        return np.stack(F, -1), np.stack(M, -1)

    F0, M0 = loads("gauss", 64)
    sF, sM = np.abs(F0).max(), np.abs(M0).max()
    rows = []
    for rule, nel in RULES:
        F, M = loads(rule, nel)
        rows.append(
            dict(
                rule=rule,
                n=nel,
                force_err=float(np.abs(F - F0).max() / sF),
                moment_err=float(np.abs(M - M0).max() / sM),
            )
        )

    out = dict(loads=rows, reference="gauss 64")
    Path("docs/quadrature.json").write_text(json.dumps(out, indent=1))
    print("| rule | points per blade | force error | moment error |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r['rule']} | {r['n']} | {r['force_err']:.1e} | {r['moment_err']:.1e} |")


if __name__ == "__main__":
    main()
