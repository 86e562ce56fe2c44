"""Writing trajectories to CSV."""

from __future__ import annotations

import csv
import pathlib

import numpy as np

from ._simulate import Trajectory

__all__ = ["write_csv", "CSV_COLUMNS"]

CSV_COLUMNS = (
    "tau",
    "X1",
    "Y1",
    "Z1",
    "u",
    "phi",
    "omega1",
    "omega2",
    "Omega3",
    "theta",
    "sigma",
    "psi",
    "q_w",
    "q_x",
    "q_y",
    "q_z",
)


def write_csv(traj: Trajectory, path) -> pathlib.Path:
    """Write the saved samples of one (unbatched) trajectory reached before its end, one row each.

    Columns: ``CSV_COLUMNS`` (dimensionless; angles in radians).
    """
    path = pathlib.Path(path)
    if np.ndim(traj.ts) != 1:
        raise ValueError("write_csv takes one trajectory; index a batched Trajectory first")
    ok = np.asarray(traj.reached)
    st = traj.state
    cols = [np.asarray(traj.ts)] + [
        np.asarray(getattr(st, n)) for n in ("X1", "Y1", "Z1", "u", "phi", "omega1", "omega2", "Omega3")
    ]
    cols += list(np.asarray(traj.euler).T) + list(np.asarray(st.q).T)
    data = np.stack(cols, axis=-1)[ok]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        w.writerows([[f"{v:.12g}" for v in row] for row in data])
    return path
