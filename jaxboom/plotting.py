"""Figures of flights (matplotlib, the ``plot`` extra, imported lazily so the core never needs it).

Figures are ``matplotlib.figure.Figure`` objects made without pyplot: drawing one switches no
backend and registers nothing in pyplot's global state.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ._simulate import Trajectory

__all__ = ["plot_flights", "plot_body_flights", "new_figure", "have_matplotlib"]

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

    Args:
        flights: label -> :class:`~jaxboom.Trajectory` (unbatched, saved at ``ts``); samples
            after the end of a flight are left out.
        title: the figure's title.
        path: where to save the figure (the suffix picks the format, e.g. ``.png``); ``None``:
            not saved.

    Returns:
        matplotlib.figure.Figure: the figure (lengths in l, times in l / V0).

    Raises:
        ImportError: matplotlib (the ``plot`` extra) is not installed.

    Example:
        >>> from jaxboom.plotting import plot_flights
        >>> traj = jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 1000.0, ts=jnp.linspace(0.0, 1000.0, 501))
        >>> fig = plot_flights({"averaged": traj}, title="the paper's boomerang to tau = 1000")
        >>> len(fig.axes)   # 3-D path, ground track, u, Omega3, phi and sigma (a twin axis)
        6
    """
    fig = new_figure(figsize=(15, 8.5), layout="constrained")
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

    Args:
        flights: label -> :class:`~jaxboom.Flight` (unbatched), saved at ``t``.
        title: the figure's title.
        path: where to save the figure (the suffix picks the format); ``None``: not saved.
        catch_height: m, drawn as a line in the side view.

    Returns:
        matplotlib.figure.Figure: top view (m), height against time, speed (m/s) and spin
        (rev/s) against time.

    Raises:
        ImportError: matplotlib (the ``plot`` extra) is not installed.

    Example:
        >>> from jaxboom.plotting import plot_body_flights
        >>> b = jb.Boomerang.from_blades(n_blades=3, length=0.25, chord=0.05, mass=0.09, tip_mass=0.005)
        >>> model = jb.models.BladeElement(b, inflow="none", n_elements=4)   # cheap, for the example
        >>> flight = jb.fly(model, jb.Throw(speed=24.0, spin=11.0, layover=20.0), 0.3, ts=np.linspace(0.0, 0.3, 4))
        >>> fig = plot_body_flights({"tri": flight})
        >>> len(fig.axes)
        3
    """
    fig = new_figure(figsize=(15, 4.8), layout="constrained")
    ax = fig.subplots(1, 3)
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


def new_figure(**kwargs):
    """A matplotlib ``Figure`` that no pyplot state holds: no backend switch, no global figure list.

    Args:
        **kwargs: passed to ``matplotlib.figure.Figure`` (``figsize``, ``layout``, ...).

    Returns:
        ``matplotlib.figure.Figure``; save it with ``fig.savefig(path)``.

    Raises:
        ImportError: matplotlib is not installed (it is the ``plot`` extra:
            ``pip install 'jaxboom[plot]'``).

    Example:
        >>> from jaxboom.plotting import new_figure
        >>> fig = new_figure(figsize=(4, 3))
        >>> ax = fig.subplots()
        >>> fig.get_size_inches().tolist()
        [4.0, 3.0]
    """
    try:
        from matplotlib.figure import Figure
    except ImportError as e:  # pragma: no cover - exercised with matplotlib absent
        raise ImportError("jaxboom figures need matplotlib: pip install 'jaxboom[plot]'") from e
    return Figure(**kwargs)


def have_matplotlib() -> bool:
    """Whether figures can be drawn (matplotlib, the ``plot`` extra, is importable).

    Returns:
        bool: True when ``import matplotlib`` would succeed (nothing is imported here).

    Example:
        >>> from jaxboom.plotting import have_matplotlib
        >>> have_matplotlib()   # the dev extra installs matplotlib
        True
    """
    try:
        import matplotlib.figure  # noqa: F401
    except ImportError:
        return False
    return True
