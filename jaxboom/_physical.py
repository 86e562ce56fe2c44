"""Physical units: SI boomerangs and throws <-> the dimensionless model.

Scales: length l (tip radius, m), speed V0 (throw speed, m/s), time l / V0 (s). With m the
mass (kg), A and C the transverse and axial moments of inertia (kg m^2), rho the air density
(kg/m^3), chord c (m) and g (m/s^2):

    chi = m l^2 / A,  J = C / A,  k = g l / V0^2,  mu = rho S l / m  with S = c l,
    e = y / l (y: offset of the line of pressure centres),  eps = span fraction.

Throws: the speed fixes V0 (u = 1), the spin n (rev/s) gives Omega3 = 2 pi n l / V0, the
release height gives X1 = h / l.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ._checks import check_field

__all__ = ["PhysicalParams", "params_from_physical", "params_to_physical", "state_from_throw", "trajectory_si"]


@dataclasses.dataclass(frozen=True)
class PhysicalParams:
    """A boomerang in SI units (see the module docstring for the symbols).

    :meth:`jaxboom.Params.from_physical` makes the dimensionless :class:`~jaxboom.Params` of it
    at a throw speed V0: chi = m l^2 / A, J = C / A, k = g l / V0^2, e = offset / l,
    mu = rho chord l^2 / m.

    Attributes:
        mass: m, kg (> 0).
        radius: l, the tip radius, m (> 0).
        span_fraction: eps in (0, 1]: the wing occupies r in [(1 - eps) l, l].
        chord: wing chord c, m (> 0).
        offset: y, m: offset of the line of pressure centres from the radius.
        A: transverse moment of inertia, kg m^2 (> 0).
        C: axial moment of inertia, kg m^2 (> 0; 2 A for a flat body of 3 or more arms).
        beta: wing pitch (setting) angle, rad.
        cx0: drag coefficient at zero angle of attack.
        cx1: induced-drag coefficient (cx = cx0 + cx1 alpha^2).
        cy1: lift slope, 1/rad (cy = cy1 alpha).
        rho: air density, kg/m^3 (default 1.225, sea level at 15 C).
        g: gravity, m/s^2 (default 9.81; 0 is weightless).

    Raises:
        ValueError: a field out of its range or not finite (the message names it).

    Example:
        >>> phys = jb.preset("cross").boomerang   # 110 g, l = 0.24 m
        >>> phys.mass, phys.radius
        (0.11, 0.24)
        >>> p = jb.Params.from_physical(phys, V0=25.0)
        >>> round(float(p.J), 6)
        2.0
    """

    mass: float  # kg
    radius: float  # l, tip radius, m
    span_fraction: float  # eps: the wing occupies r in [(1 - eps) l, l]
    chord: float  # m
    offset: float  # y, m: offset of the line of pressure centres from the radius
    A: float  # transverse moment of inertia, kg m^2
    C: float  # axial moment of inertia, kg m^2
    beta: float  # wing pitch (setting) angle, rad
    cx0: float
    cx1: float
    cy1: float
    rho: float = 1.225  # kg / m^3 (sea level, 15 C)
    g: float = 9.81  # m / s^2

    def __post_init__(self):
        for name in ("mass", "radius", "chord", "A", "C", "rho"):
            check_field("PhysicalParams", name, getattr(self, name), lo=0.0)
        check_field("PhysicalParams", "g", self.g, lo=0.0, lo_open=False)
        check_field("PhysicalParams", "span_fraction", self.span_fraction, lo=0.0, hi=1.0)
        for name in ("offset", "beta", "cx0", "cx1", "cy1"):
            check_field("PhysicalParams", name, getattr(self, name))


def params_from_physical(phys: PhysicalParams, V0: float):
    """Dimensionless :class:`~jaxboom.Params` of ``phys`` thrown at speed ``V0`` (m/s)."""
    from ._params import Params

    if not isinstance(phys, PhysicalParams):
        raise TypeError(f"from_physical: phys must be a jaxboom.PhysicalParams, got {type(phys).__name__}")
    check_field("from_physical", "V0", V0, lo=0.0)
    l = phys.radius
    return Params(
        chi=phys.mass * l * l / phys.A,
        J=phys.C / phys.A,
        k=phys.g * l / (V0 * V0),
        e=phys.offset / l,
        mu=phys.rho * phys.chord * l * l / phys.mass,
        beta=phys.beta,
        eps=phys.span_fraction,
        cx0=phys.cx0,
        cx1=phys.cx1,
        cy1=phys.cy1,
    )


def params_to_physical(params, *, V0: float, l: float, chord: float, rho: float = 1.225) -> PhysicalParams:
    """Invert :func:`params_from_physical` given the scales V0, l and the chord and air density.

    The dimensionless parameters fix only ratios: the mass follows from mu (m = rho c l^2 / mu),
    then A = m l^2 / chi, C = J A, g = k V0^2 / l, y = e l.
    """
    for name, v in (("V0", V0), ("l", l), ("chord", chord), ("rho", rho)):
        check_field("to_physical", name, v, lo=0.0)
    p = {f: float(np.asarray(getattr(params, f))) for f in params.fields()}
    if p["mu"] <= 0:
        raise ValueError("to_physical: mu must be > 0 to recover the mass (mu = 0 is a vacuum)")
    mass = rho * chord * l * l / p["mu"]
    A = mass * l * l / p["chi"]
    return PhysicalParams(
        mass=mass,
        radius=l,
        span_fraction=p["eps"],
        chord=chord,
        offset=p["e"] * l,
        A=A,
        C=p["J"] * A,
        beta=p["beta"],
        cx0=p["cx0"],
        cx1=p["cx1"],
        cy1=p["cy1"],
        rho=rho,
        g=p["k"] * V0 * V0 / l,
    )


def state_from_throw(
    *,
    speed: float,
    spin: float,
    radius: float,
    layover: float = 20.0,
    elevation: float = 0.0,
    direction: float = 0.0,
    release_height: float = 1.8,
    V0: float | None = None,
    left_handed: bool = False,
):
    """Dimensionless :class:`~jaxboom.State` of a throw (angles in degrees, SI otherwise).

    - ``speed`` (m/s) and ``spin`` (rev/s) at release; ``radius`` is the tip radius l (m);
    - ``layover``: angle of the disc from vertical (0 = vertical disc, 90 = flat like a
      frisbee). For a right-handed throw the top of the disc leans to the right, so the lift
      (along +zeta) points to the left, towards the centre of the flight circle, and up;
    - ``elevation``: angle of the release velocity above the horizontal;
    - ``direction``: azimuth of the throw, rotating the throwing plane about the vertical X
      axis (0: along +Y; positive turns towards +Z, the thrower's left);
    - ``release_height`` (m): X1 = h / l;
    - ``V0``: the speed scale (default: ``speed``, so u = 1).

    Frame: X up, Y forward (direction 0), Z to the left (X x Y = Z). The disc's symmetry
    axis zeta is horizontal-left tilted up by the layover, rotated by ``direction``; the spin
    is positive about zeta (the top blade advances). ``left_handed`` puts zeta to the right
    with Omega3 > 0 about it: this is *not* a mirror image of a right-handed flight, because
    the model's wings lift along +zeta only (a right-handed boomerang); a right-handed
    boomerang thrown that way crashes. Left-handed boomerangs are not modelled. The paper's launch is layover 30 deg,
    elevation 0, direction 0 (theta = pi/6).

    Every numeric argument may be an array (they broadcast): the result is then a batched
    :class:`~jaxboom.State`, as a sweep of throws needs.
    """
    V0 = speed if V0 is None else V0
    for name, v in (("speed", speed), ("spin", spin), ("radius", radius), ("V0", V0)):
        check_field("from_throw", name, v, lo=0.0)
    check_field("from_throw", "release_height", release_height, lo=0.0)
    check_field("from_throw", "layover", layover, lo=-90.0, hi=90.0, lo_open=False)
    check_field("from_throw", "elevation", elevation, lo=-90.0, hi=90.0, lo_open=True, hi_open=True)
    check_field("from_throw", "direction", direction)
    speed, spin, radius, V0, layover, elevation, direction, release_height = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (speed, spin, radius, V0, layover, elevation, direction, release_height))
    )
    lay, el, az = (np.radians(a)[..., None] for a in (layover, elevation, direction))
    # The semi-body frame from the two vectors that define it: zeta (disc axis) and the velocity.
    up, fwd, left = np.eye(3)
    side = -left if left_handed else left
    zeta = np.cos(lay) * side + np.sin(lay) * up
    v = np.cos(el) * fwd + np.sin(el) * up
    ca, sa = np.cos(az[..., 0]), np.sin(az[..., 0])

    def turn(a):  # rotation by the azimuth about the vertical X axis
        return np.stack([a[..., 0], ca * a[..., 1] - sa * a[..., 2], sa * a[..., 1] + ca * a[..., 2]], axis=-1)

    zeta, v = turn(zeta), turn(v)
    sphi = np.sum(v * zeta, axis=-1)
    eta = v - sphi[..., None] * zeta
    eta /= np.linalg.norm(eta, axis=-1, keepdims=True)
    xi = np.cross(eta, zeta)
    R = np.stack([xi, eta, zeta], axis=-1)  # columns: semi-body axes in fixed components
    q = _quat_from_matrix(R)
    from ._state import State

    return State(
        u=jnp.asarray(speed / V0),
        phi=jnp.asarray(np.arcsin(np.clip(sphi, -1.0, 1.0))),
        omega1=jnp.zeros_like(jnp.asarray(speed)),
        omega2=jnp.zeros_like(jnp.asarray(speed)),
        Omega3=jnp.asarray(2 * math.pi * spin * radius / V0),
        X1=jnp.asarray(release_height / radius),
        Y1=jnp.zeros_like(jnp.asarray(speed)),
        Z1=jnp.zeros_like(jnp.asarray(speed)),
        q=jnp.asarray(q),
    ).validate()


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) (w, x, y, z) of rotation matrices (..., 3, 3) (Shepperd's method).

    Each matrix uses the best-conditioned of the four formulas (the largest of the trace and
    the diagonal entries).
    """
    R = np.asarray(R, dtype=float)
    t = np.trace(R, axis1=-2, axis2=-1)
    d0, d1, d2 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    r = lambda i, j: R[..., i, j]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = 2 * np.sqrt(np.maximum(1 + t, 0))
        qa = np.stack([0.25 * s, (r(2, 1) - r(1, 2)) / s, (r(0, 2) - r(2, 0)) / s, (r(1, 0) - r(0, 1)) / s], -1)
        s = 2 * np.sqrt(np.maximum(1 + d0 - d1 - d2, 0))
        qb = np.stack([(r(2, 1) - r(1, 2)) / s, 0.25 * s, (r(0, 1) + r(1, 0)) / s, (r(0, 2) + r(2, 0)) / s], -1)
        s = 2 * np.sqrt(np.maximum(1 + d1 - d0 - d2, 0))
        qc = np.stack([(r(0, 2) - r(2, 0)) / s, (r(0, 1) + r(1, 0)) / s, 0.25 * s, (r(1, 2) + r(2, 1)) / s], -1)
        s = 2 * np.sqrt(np.maximum(1 + d2 - d0 - d1, 0))
        qd = np.stack([(r(1, 0) - r(0, 1)) / s, (r(0, 2) + r(2, 0)) / s, (r(1, 2) + r(2, 1)) / s, 0.25 * s], -1)
    case_a = (t > 0)[..., None]
    case_b = ((d0 > d1) & (d0 > d2))[..., None]
    case_c = (d1 > d2)[..., None]
    q = np.where(case_a, qa, np.where(case_b, qb, np.where(case_c, qc, qd)))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def trajectory_si(traj, *, l: float, V0: float) -> dict:
    """A trajectory in metres and seconds: t (s), position (m, X up), speed (m/s), spin (rev/s).

    The time scale is l / V0: t = tau l / V0, position = l (X1, Y1, Z1), speed = u V0 and
    spin = Omega3 V0 / (2 pi l).

    Args:
        traj: a :class:`~jaxboom.Trajectory` of the dimensionless model.
        l: the tip radius, m (the length scale).
        V0: the throw speed, m/s (the speed scale).

    Returns:
        dict: numpy arrays ``"t"`` (s, shape ``(n,)``), ``"position"`` (m, ``(n, 3)``, X up),
        ``"speed"`` (m/s), ``"spin"`` (rev/s) and the float ``"t_end"`` (s), with the leading
        batch axes of ``traj``.

    Example:
        >>> traj = jb.simulate_fast(jb.Params.paper(), jb.State.paper(), 1000.0, ts=jnp.linspace(0.0, 1000.0, 501))
        >>> si = jb.trajectory_si(traj, l=0.24, V0=25.0)
        >>> round(float(si["t"][-1]), 3), si["position"].shape   # tau = 1000 is 1000 l / V0 = 9.6 s
        (9.6, (501, 3))
    """
    from ._simulate import Trajectory

    if not isinstance(traj, Trajectory):
        raise TypeError(f"trajectory_si: traj must be a jaxboom.Trajectory, got {type(traj).__name__}")
    check_field("trajectory_si", "l", l, lo=0.0)
    check_field("trajectory_si", "V0", V0, lo=0.0)
    st = traj.state
    return {
        "t": np.asarray(traj.ts) * l / V0,
        "position": np.asarray(traj.position) * l,
        "speed": np.asarray(st.u) * V0,
        "spin": np.asarray(st.Omega3) * V0 / (2 * math.pi * l),
        "t_end": float(np.asarray(traj.t_end)) * l / V0,
    }
