"""Where a boomerang's returning throws are: a dense grid of throws around a case's own (issue 12).

    python tools/throw_grid.py CASE.toml --out grid.json --figure grid.png
    python tools/throw_grid.py --replot grid.json --figure grid.png

Flies ``--n`` x ``--n`` x ``--n`` throws (default 9 x 9 x 9 = 729) around the case's throw, in
one call of :func:`jaxboom.fly` (the case file's quadrature, Dopri5 at ``--rtol``): speeds
``--spacing`` apart (default 1 m/s, 0.5 rev/s, 2.5 degrees of layover, half the neighbours' steps
of :data:`find_throws.STEPS`), with the disc angle and the elevation kept. Every throw is judged by
the preset targets (:func:`find_throws.comes_back`). Because the spacing is half the neighbours'
step, every throw at least two grid steps from the edge is a centre whose 27 neighbours
(speed +-2 m/s, spin +-1 rev/s, layover +-5 degrees) are grid points: one batch scores the
``(n - 4)**3`` centres (125 for n = 9). Prints how many throws of the grid return, the best
centres and the case's own count; writes the grid (returning flags and catch distances, NaN:
no catch) to ``--out`` as JSON, and with ``--figure`` one panel per layover of the catch
distance over speed and spin, returning throws dotted, the case's 27 neighbours ringed.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from find_throws import STEPS, comes_back, fly_many  # noqa: E402

AXES = ("speed", "spin", "layover")


def grid_throws(centre: dict, spacing: dict, n: int) -> dict:
    """The ``n**3`` throws (dict of arrays, C order over speed, spin, layover) around ``centre``."""
    if n < 5 or n % 2 == 0:
        raise ValueError(f"n = {n}: want an odd number of grid points per axis, at least 5")
    off = np.arange(n) - n // 2
    idx = np.array(list(itertools.product(range(n), repeat=3)))
    t = {k: np.full(len(idx), float(v)) for k, v in centre.items()}
    for a, k in enumerate(AXES):
        t[k] = float(centre[k]) + off[idx[:, a]] * float(spacing[k])
    return t


def centre_counts(ok: np.ndarray, stride: int = 2) -> np.ndarray:
    """Returning neighbours of each centre of a boolean grid ``ok`` (n, n, n).

    The neighbours of grid point (i, j, k) are the 27 points (i + a s, j + b s, k + c s), with
    a, b, c in (-1, 0, 1) and s = ``stride``. Returns an (n - 2 s)**3 integer array: entry
    (i, j, k) is the count of the centre at grid point (i + s, j + s, k + s).
    """
    ok = np.asarray(ok, bool)
    n = ok.shape[0]
    m = n - 2 * stride
    if ok.shape != (n, n, n) or m < 1:
        raise ValueError(f"want a cubic grid wider than {2 * stride} points, got shape {ok.shape}")
    out = np.zeros((m, m, m), int)
    for a, b, c in itertools.product((0, 1, 2), repeat=3):
        out += ok[a * stride : a * stride + m, b * stride : b * stride + m, c * stride : c * stride + m]
    return out


def plot(res: dict, path: str) -> None:
    """One panel per layover: catch distance over speed and spin (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n, c, sp = res["n"], res["centre"], res["spacing"]
    dist = np.array(res["dist"], float)
    ok = np.array(res["ok"], bool)
    off = np.arange(n) - n // 2
    speeds = c["speed"] + off * sp["speed"]
    spins = c["spin"] + off * sp["spin"]
    lays = c["layover"] + off * sp["layover"]
    cols = min(n, 5)
    rows = -(-n // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(3.0 * cols, 2.8 * rows), sharex=True, sharey=True, squeeze=False)
    stride = round(STEPS["layover"] / sp["layover"])
    for k in range(rows * cols):
        ax = axs.flat[k]
        if k >= n:
            ax.axis("off")
            continue
        d = np.where(np.isfinite(dist[:, :, k]), dist[:, :, k], 99.0)
        im = ax.pcolormesh(spins, speeds, np.minimum(d, 6.0), cmap="viridis_r", vmin=0.0, vmax=6.0, shading="nearest")
        ax.contour(spins, speeds, d, levels=[2.0], colors="w", linewidths=1.0)
        ii, jj = np.nonzero(ok[:, :, k])
        ax.plot(spins[jj], speeds[ii], "o", ms=3, color="k")
        if abs(k - n // 2) in (0, stride):  # the layovers of the case's 27 neighbours
            for i, j in itertools.product((-1, 0, 1), repeat=2):
                ax.plot(spins[n // 2 + j * stride], speeds[n // 2 + i * stride], "s", ms=8, mfc="none", mec="r")
        ax.set_title(f"layover {lays[k]:.1f} deg: {int(ok[:, :, k].sum())} return", fontsize=9)
    for ax in axs[:, 0]:
        ax.set_ylabel("speed (m/s)")
    for ax in axs[-1, :]:
        ax.set_xlabel("spin (rev/s)")
    fig.colorbar(im, ax=axs, shrink=0.8, label="catch distance from the thrower (m; 6 = 6 or more, or none)")
    fig.suptitle(
        f"{res['name']}: {res['returning']} of {n**3} throws return (dots; white line: 2 m); "
        f"its own throw's 27 neighbours (red squares): {res['own_count']} return",
        fontsize=10,
    )
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", help="a case file or a body preset name (vee, quad, triblade)")
    ap.add_argument("--n", type=int, default=9, help="grid points per axis (odd)")
    ap.add_argument("--spacing", default="1,0.5,2.5", help="grid spacing of speed (m/s), spin (rev/s), layover (deg)")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--max-steps", type=int, default=20_000)
    ap.add_argument("--out", default="")
    ap.add_argument("--figure", default="")
    ap.add_argument("--replot", default="", help="a JSON of this script: only draw --figure from it")
    a = ap.parse_args(argv)
    if a.replot:
        if not a.figure:
            raise SystemExit("--replot needs --figure")
        plot(json.loads(Path(a.replot).read_text()), a.figure)
        return
    if not a.case or not a.out:
        raise SystemExit("give a case and --out (or --replot JSON --figure PNG)")
    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxboom as jb

    case = jb.load_case(a.case) if a.case.endswith(".toml") else jb.preset(a.case)
    spacing = dict(zip(AXES, (float(v) for v in a.spacing.split(",")), strict=True))
    strides = {k: STEPS[k] / spacing[k] for k in AXES}
    if len({round(s, 9) for s in strides.values()}) != 1 or abs(strides["speed"] - round(strides["speed"])) > 1e-9:
        raise SystemExit(f"--spacing {a.spacing}: each must be the neighbours' step {STEPS} over one integer")
    stride = round(strides["speed"])
    th = case.throw
    centre = {k: float(getattr(th, k)) for k in (*AXES, "disc_angle", "elevation")}
    t = grid_throws(centre, spacing, a.n)
    t0 = time.time()
    ss = fly_many(case, t, a.rtol, max_steps=a.max_steps)
    ok = np.array([comes_back(s) for s in ss]).reshape(a.n, a.n, a.n)
    dist = np.array([s["catch_m"] for s in ss], float).reshape(a.n, a.n, a.n)
    counts = centre_counts(ok, stride)
    m = counts.shape[0]
    off = np.arange(a.n) - a.n // 2
    best = sorted(((int(counts[i, j, k]), (i, j, k)) for i, j, k in np.ndindex(counts.shape)), reverse=True)
    top = [
        dict(returning=cnt) | {ax: centre[ax] + off[q + stride] * spacing[ax] for ax, q in zip(AXES, ijk, strict=True)}
        for cnt, ijk in best[:10]
    ]
    own = int(counts[m // 2, m // 2, m // 2])
    print(f"{a.n**3} throws in {time.time() - t0:.0f} s: {int(ok.sum())} return, {int((dist < 2).sum())} within 2 m")
    print(f"the case's own throw: {own} of its 27 neighbours return; the best centres of the grid:")
    for row in top[:6]:
        print("  " + ", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()))
    name = Path(a.case).stem
    res = dict(
        name=name,
        case=str(a.case),
        centre=centre,
        spacing=spacing,
        n=a.n,
        rtol=a.rtol,
        returning=int(ok.sum()),
        within_2m=int((dist < 2).sum()),
        own_count=own,
        best=top,
        ok=ok.tolist(),
        dist=[[[None if not np.isfinite(v) else round(float(v), 3) for v in r] for r in p] for p in dist],
        seconds=round(time.time() - t0, 1),
    )
    Path(a.out).write_text(json.dumps(res))
    if a.figure:
        plot(res, a.figure)


if __name__ == "__main__":
    main()
