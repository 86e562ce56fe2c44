"""Sweep launch tilt (theta) and spin of the paper's boomerang; draw the closest return as a heat map.

    python examples/sweep_heatmap.py [--out out/sweep_heatmap]

Runs examples/sweep_spin_layover.toml (144 flights to tau = 10^4, resumable) and writes
sweep_heatmap.png next to the sweep table.
"""

import argparse
import pathlib

import jax

jax.config.update("jax_enable_x64", True)
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="out/sweep_heatmap")
    args = ap.parse_args()
    table = jb.sweep(jb.load_spec(HERE / "sweep_spin_layover.toml"), args.out)
    th, w3, d = table["state.theta"], table["state.Omega3"], table["closest_distance"]
    ths, w3s = np.unique(th), np.unique(w3)
    grid = np.full((len(w3s), len(ths)), np.nan)
    for a, b, v in zip(th, w3, d, strict=True):
        grid[np.searchsorted(w3s, b), np.searchsorted(ths, a)] = v
    fig, ax = plt.subplots(figsize=(7.5, 5.5), layout="constrained")
    im = ax.pcolormesh(np.degrees(ths), w3s, grid, shading="nearest", cmap="viridis_r")
    ax.contour(np.degrees(ths), w3s, grid, levels=[50.0], colors="w", linewidths=1.2)
    fig.colorbar(im, ax=ax, label="closest return to the launch point after the turn (units of l)")
    ax.set_xlabel("launch tilt theta (deg)")
    ax.set_ylabel("launch spin Omega3(0)")
    ax.set_title("paper's boomerang, averaged model, tau <= 10^4 (white: 50 l)")
    ax.plot([30], [1.5], "r*", ms=12, label="the paper's launch")
    ax.legend(loc="upper right")
    path = pathlib.Path(args.out) / "sweep_heatmap.png"
    fig.savefig(path, dpi=110)
    i = int(np.nanargmin(grid))
    print(
        f"best: closest return {np.nanmin(grid):.1f} l at theta = {np.degrees(ths[i % len(ths)]):.1f} deg, "
        f"Omega3(0) = {w3s[i // len(ths)]:.2f}; wrote {path}"
    )


if __name__ == "__main__":
    main()
