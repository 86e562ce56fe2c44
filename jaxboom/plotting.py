"""Figures of flights (matplotlib, imported lazily so the core never needs a display)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ._simulate import Trajectory

__all__ = ["plot_flights", "plot_body_flights"]

_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange")


def _valid(traj: Trajectory):
    ok = np.asarray(traj.reached) & np.all(np.isfinite(np.asarray(traj.position)), axis=-1)
    return ok


def plot_flights(flights: Mapping[str, Trajectory], *, title: str | None = None, path=None):
    """Compare flights in one figure and optionally save it (PNG by ``path``'s suffix).

    Panels: the 3-D path of the centre of mass with the launch point (X1 up), the ground
    track (Z1 against Y1, the horizontal plane), and time histories of u, Omega3, phi and
    sigma (the Euler angle that is singular at +-90 degrees, dashed lines).
    Returns the matplotlib ``Figure``.
    """
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(15, 8.5), layout="constrained")
    gs = fig.add_gridspec(2, 4)
    ax3 = fig.add_subplot(gs[:, :2], projection="3d")
    axg = fig.add_subplot(gs[0, 2])
    axu = fig.add_subplot(gs[0, 3])
    axw = fig.add_subplot(gs[1, 2])
    axp = fig.add_subplot(gs[1, 3])
    axs = axp.twinx()
    for (name, traj), col in zip(flights.items(), _COLOURS, strict=False):
        ok = _valid(traj)
        ts = np.asarray(traj.ts)[ok]
        X, Y, Z = np.asarray(traj.position)[ok].T
        st = traj.state
        ax3.plot(Y, Z, X, color=col, lw=1.2, label=name)
        ax3.scatter([Y[-1]], [Z[-1]], [X[-1]], color=col, marker="x", s=40)
        axg.plot(Y, Z, color=col, lw=1.2, label=name)
        axu.plot(ts, np.asarray(st.u)[ok], color=col, lw=1.2, label=f"{name}")
        axw.plot(ts, np.asarray(st.Omega3)[ok], color=col, lw=1.2, label=name)
        axp.plot(ts, np.degrees(np.asarray(st.phi)[ok]), color=col, lw=1.2, label=f"phi, {name}")
        axs.plot(ts, np.degrees(np.asarray(traj.euler)[ok, 1]), color=col, lw=0.9, ls="--", label=f"sigma, {name}")
    first = next(iter(flights.values()))
    x0 = np.asarray(first.position)[0]
    ax3.scatter([x0[1]], [x0[2]], [x0[0]], color="k", s=60, marker="o", label="launch")
    ax3.plot([x0[1], x0[1]], [x0[2], x0[2]], [0, x0[0]], color="k", lw=0.8, ls=":")
    axg.scatter([x0[1]], [x0[2]], color="k", s=40, marker="o", label="launch")
    ax3.set_xlabel("Y1 (throw direction)")
    ax3.set_ylabel("Z1")
    ax3.set_zlabel("X1 (height)")
    ax3.set_title("centre of mass (x: end of flight)")
    ax3.legend(loc="upper left")
    axg.set_xlabel("Y1")
    axg.set_ylabel("Z1")
    axg.set_aspect("equal", adjustable="datalim")
    axg.set_title("ground track (horizontal plane)")
    axg.legend(fontsize=8)
    axu.set_xlabel("tau")
    axu.set_title("speed u = V / V0")
    axw.set_xlabel("tau")
    axw.set_title("spin Omega3 = Omega l / V0")
    axp.set_xlabel("tau")
    axp.set_ylabel("phi (deg), solid")
    axs.set_ylabel("sigma (deg), dashed")
    axs.axhline(90, color="grey", lw=0.6, ls=":")
    axs.axhline(-90, color="grey", lw=0.6, ls=":")
    axp.set_title("phi and sigma")
    for ax in (axu, axw, axp):
        ax.grid(alpha=0.3)
    axu.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_body_flights(flights, *, title: str | None = None, path=None, catch_height: float = 1.5):
    """Figures of :class:`jaxboom.Flight` results (SI): top view, side view, speed and spin.

    ``flights``: a mapping label -> Flight (unbatched). The thrower is the star at the origin;
    the dotted circle in the top view has a 2 m radius. Returns the matplotlib ``Figure``.
    """
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg") and path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.8), layout="constrained")
    th = np.linspace(0, 2 * np.pi, 100)
    ax[0].plot(2 * np.cos(th), 2 * np.sin(th), ":", color="grey", lw=1)
    ax[0].plot([0], [0], "k*", ms=12, label="thrower")
    for k, (label, f) in enumerate(flights.items()):
        col = _COLOURS[k % len(_COLOURS)]
        ok = np.asarray(f.reached) & np.all(np.isfinite(np.asarray(f.position)), axis=-1)
        p = np.asarray(f.position)[ok]
        t = np.asarray(f.t)[ok]
        v = np.linalg.norm(np.asarray(f.state.velocity)[ok], axis=-1)
        spin = np.asarray(f.state.omega)[ok][:, 2] / (2 * np.pi)
        ax[0].plot(p[:, 1], p[:, 0], color=col, label=label)
        ax[0].plot([p[-1, 1]], [p[-1, 0]], "x", color=col, ms=9)
        ax[1].plot(t, p[:, 2], color=col, label=label)
        ax[2].plot(t, v, color=col, label=f"{label}: speed (m/s)")
        ax[2].plot(t, np.abs(spin), "--", color=col, label=f"{label}: spin (rev/s)")
    ax[0].set_xlabel("y, left (m)")
    ax[0].set_ylabel("x, forward (m)")
    ax[0].invert_xaxis()
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[0].set_title("top view (x: end)")
    ax[0].legend(fontsize=8)
    ax[1].axhline(catch_height, ls=":", color="grey", lw=1)
    ax[1].set_xlabel("time (s)")
    ax[1].set_ylabel("height z (m)")
    ax[1].set_title("height")
    ax[2].set_xlabel("time (s)")
    ax[2].set_title("speed and spin")
    ax[2].legend(fontsize=8)
    for a_ in ax:
        a_.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
