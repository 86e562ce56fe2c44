"""Case files: a boomerang, its polars, the air and a throw in one TOML file (SI units, degrees).

The format is that of ``jaxboom/data/cases`` (copied from the project's shared reference data;
sources in ``jaxboom/data/README.md``)::

    name = "..."
    [boomerang]   mass, n_blades, blade_length, chord, folding_angle, sweep, coning, pitch,
                  ac_offset, disc_area, inertia (3x3, kg m^2, optional), tip_radius (ignored)
                  optional: twist, chord_tip, tip_mass, hand (+1 / -1), root_offset, chordwise_offset
    [polar]       cl, cd, cm (CSV paths relative to the case file), cl_scale, cd_scale, cm_scale
    [aero]        induced_velocity ("momentum" | "source" | "none"), kx, tip_loss ("none" | "all" |
                  "in_plane"), optional: pitching_moment, n_elements, quadrature
    [air]         rho, g, wind (3, m/s)
    [throw]       speed, spin, layover, elevation, disc_angle, height, t_max, optional direction,
                  blade_angle (see :class:`jaxboom.Throw`)

**ac_offset, as the two source programs use it.** Both call it x_ac, and they mean two
different things:

- four or more blades (SmartBoomerangRepo, ``Boomerang_Sim.m``): each blade's aerodynamic
  centre line sits ``ac_offset`` ahead of the blade's mass line along the chord (c/4 = 1.25 cm:
  quarter chord ahead of mid-chord). The source builds this shift as a body-frame vector per
  blade whose direction does not turn with the blades (``Rac(gamma i) [0, -d, 0]``); we place
  it along each blade's chord, towards its leading edge (``docs/blade_element.md`` measures
  the difference);
- two blades (Boomerand-Dynamics-and-Control-Repo, ``Boomerang_Flight_Dynamics.m``): the
  distance from the centre of mass to the elbow of the V, along its bisector; the source adds
  m x_ac^2 to I_yy and I_zz for it. The blades start at the elbow and point away from it.

``chordwise_offset`` and ``root_offset`` (m) set either explicitly and override this rule.
The blades are spaced by ``folding_angle``; a two-blade V has its bisector along -x.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._body import Throw
from ._boomerang import Boomerang
from ._polar import DATA, Polar

__all__ = ["Case", "load_case", "CASES"]

CASES = {p.stem: p for p in sorted((DATA / "cases").glob("*.toml"))}

_SECTIONS = {
    "boomerang": {
        "mass",
        "n_blades",
        "blade_length",
        "tip_radius",
        "chord",
        "chord_tip",
        "folding_angle",
        "sweep",
        "coning",
        "pitch",
        "twist",
        "ac_offset",
        "disc_area",
        "inertia",
        "tip_mass",
        "hand",
        "root_offset",
        "chordwise_offset",
    },
    "polar": {"cl", "cd", "cm", "cl_scale", "cd_scale", "cm_scale"},
    "aero": {"induced_velocity", "kx", "tip_loss", "pitching_moment", "n_elements", "quadrature"},
    "air": {"rho", "g", "wind"},
    "throw": {"speed", "spin", "layover", "elevation", "direction", "disc_angle", "height", "t_max", "blade_angle"},
}


class Case(NamedTuple):
    """A loaded case: ``model`` (:class:`jaxboom.models.BladeElement`), ``throw``, ``t_max`` (s), ``wind``."""

    name: str
    model: object
    throw: Throw
    t_max: float
    wind: tuple
    path: Path


def _resolve(path_or_name) -> Path:
    p = Path(path_or_name)
    if p.suffix != ".toml" and str(path_or_name) in CASES:
        return CASES[str(path_or_name)]
    if not p.exists():
        raise FileNotFoundError(f"no case file {str(p)!r} (packaged cases: {sorted(CASES)})")
    return p


def load_case(path_or_name, **aero_changes) -> Case:
    """Read a case file (a path, or the name of a packaged case: ``"smartboomerang_4w"``, ``"azuma_2w"``).

    ``aero_changes`` override the model's options (``inflow="momentum"``, ``n_elements=12``, ...).
    Unknown sections or keys raise ``ValueError`` naming them.
    """
    from .models.bem import BladeElement

    path = _resolve(path_or_name)
    with open(path, "rb") as fh:
        try:
            doc = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path}: not valid TOML ({exc})") from None
    for sec, body in doc.items():
        if sec == "name":
            continue
        if sec not in _SECTIONS:
            raise ValueError(f"{path}: unknown section [{sec}]; sections are {sorted(_SECTIONS)}")
        bad = set(body) - _SECTIONS[sec]
        if bad:
            raise ValueError(f"{path}: unknown key(s) {sorted(bad)} in [{sec}]; allowed: {sorted(_SECTIONS[sec])}")
    for sec in ("boomerang", "throw"):
        if sec not in doc:
            raise ValueError(f"{path}: missing section [{sec}]")
    bm, pol, aero, air, th = (doc.get(k, {}) for k in ("boomerang", "polar", "aero", "air", "throw"))
    for key in ("mass", "n_blades", "blade_length", "chord"):
        if key not in bm:
            raise ValueError(f"{path}: [boomerang] needs {key!r}")
    n = int(bm["n_blades"])
    fold = float(bm.get("folding_angle", 360.0 / n))
    ac = float(bm.get("ac_offset", 0.0))
    chordwise, root_off = 0.0, 0.0
    if n == 2:
        root_off = ac
    else:
        chordwise = ac
    chordwise = float(bm.get("chordwise_offset", chordwise))
    root_off = float(bm.get("root_offset", root_off))
    sweep = float(bm.get("sweep", 0.0))
    if n == 2:  # a V: bisector along -x, the elbow at +root_offset
        azimuth = 180.0 + np.array([-0.5, 0.5]) * fold
        root = np.array([[root_off, 0.0, 0.0]] * 2)
    else:
        azimuth = np.arange(n) * fold
        root = np.zeros((n, 3))
        if root_off:
            root[:, :2] = root_off * np.stack([np.cos(np.radians(azimuth)), np.sin(np.radians(azimuth))], -1)
    if pol:
        base = path.parent
        polar = Polar.from_csv(
            base / pol["cl"],
            base / pol["cd"],
            base / pol["cm"],
            cl_scale=float(pol.get("cl_scale", 1.0)),
            cd_scale=float(pol.get("cd_scale", 1.0)),
            cm_scale=float(pol.get("cm_scale", 1.0)),
        )
    else:
        from ._polar import naca0012

        polar = naca0012()
    boom = Boomerang.from_blades(
        n_blades=n,
        length=float(bm["blade_length"]),
        chord=float(bm["chord"]),
        chord_tip=bm.get("chord_tip"),
        mass=float(bm["mass"]),
        azimuth=azimuth,
        root=root,
        sweep=sweep,
        coning=float(bm.get("coning", 0.0)),
        pitch=float(bm.get("pitch", 0.0)),
        twist=float(bm.get("twist", 0.0)),
        ac_offset=chordwise,
        tip_mass=float(bm.get("tip_mass", 0.0)),
        inertia=bm.get("inertia"),
        polar=polar,
        disc_area=bm.get("disc_area"),
        hand=int(bm.get("hand", 1)),
        centre="inertia" not in bm,
    )
    opts = dict(
        inflow=str(aero.get("induced_velocity", "momentum")),
        kx=float(aero.get("kx", 1.5)),
        tip_loss=str(aero.get("tip_loss", "none")),
        pitching_moment=bool(aero.get("pitching_moment", True)),
        n_elements=int(aero.get("n_elements", 50)),  # the source's 50 trapezoid intervals
        quadrature=str(aero.get("quadrature", "trapezoid")),
    )
    opts |= aero_changes
    model = BladeElement(boom, rho=float(air.get("rho", 1.225)), g=float(air.get("g", 9.81)), **opts)
    throw = Throw(
        speed=float(th.get("speed", 25.0)),
        spin=float(th.get("spin", 10.0)),
        layover=float(th.get("layover", 15.0)),
        elevation=float(th.get("elevation", 0.0)),
        direction=float(th.get("direction", 0.0)),
        disc_angle=float(th.get("disc_angle", 0.0)),
        height=float(th.get("height", 1.5)),
        blade_angle=float(th.get("blade_angle", 0.0)),
    ).validate()
    wind = tuple(float(w) for w in air.get("wind", (0.0, 0.0, 0.0)))
    if len(wind) != 3:
        raise ValueError(f"{path}: [air] wind must have 3 components, got {wind}")
    return Case(str(doc.get("name", path.stem)), model, throw, float(th.get("t_max", 8.0)), wind, path)
