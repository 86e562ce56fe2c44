"""How the launch spin changes where the paper's boomerang comes back (vmap over Omega3(0)).

Flies 48 launches with Omega3(0) in [1.3, 2.0] (the no-reverse-flow condition at launch needs
Omega3 (1 - eps) > u, i.e. Omega3 > 1.25) through one compiled, vmapped `simulate`. It plots
the closest return to the launch point after the first turn against the launch spin.

    python examples/launch_spin_sweep.py [--out out]
"""

import argparse
import pathlib
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402
from jaxboom._metrics import flight_summary  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="out")
    ap.add_argument("--n", type=int, default=48)
    ap.add_argument("--t1", type=float, default=10_000.0)
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params, s0 = jb.Params.paper(), jb.State.paper()
    spins = jnp.linspace(1.3, 2.0, args.n)
    ts = jnp.linspace(0.0, args.t1, 2001)

    t = time.perf_counter()
    # one fused-engine call for the whole batch: the lanes share one compiled loop
    traj = jb.simulate_fast(params, s0.replace(Omega3=spins), args.t1, ts=ts, method="dopri5", rtol=1e-7, atol=1e-9)
    summ = jax.block_until_ready(flight_summary(traj))
    print(f"{args.n} flights to tau={args.t1:g} in {time.perf_counter() - t:.1f} s (compile included)")
    fig, ax = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    ax[0].plot(spins, summ.closest_distance, "o-")
    ax[0].set_xlabel("launch spin Omega3(0) = Omega l / V0")
    ax[0].set_ylabel("closest return after the first turn (l)")
    ax[0].grid(alpha=0.3)
    sc = ax[1].scatter(summ.closest_point[:, 1], summ.closest_point[:, 2], c=spins, cmap="viridis")
    ax[1].scatter([0], [0], color="k", marker="*", s=120, label="launch")
    ax[1].set_xlabel("Y1 at closest return")
    ax[1].set_ylabel("Z1 at closest return")
    ax[1].legend()
    fig.colorbar(sc, ax=ax[1], label="Omega3(0)")
    fig.savefig(out / "launch_spin_sweep.png", dpi=110)
    best = int(np.argmin(summ.closest_distance))
    print(f"closest return {float(summ.closest_distance[best]):.1f} l for Omega3(0) = {float(spins[best]):.3f}")
    print(f"statuses: {np.bincount(np.asarray(summ.status), minlength=5).tolist()} (COMPLETED, GROUND, ...)")
    print(f"wrote {out / 'launch_spin_sweep.png'}")


if __name__ == "__main__":
    main()
