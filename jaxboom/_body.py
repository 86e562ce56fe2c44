"""The full rigid body in body axes (SI units): state, release and the equations of motion.

Frames. World: x forward (the throw's direction 0), y to the thrower's left, z up; the thrower
stands at the origin and the ground is z = 0. Body: origin at the centre of mass, z along the
spin axis on the lift side, x and y in the disc plane (blade geometry:
:class:`jaxboom.Boomerang`). The attitude is the unit quaternion q = (w, x, y, z) that takes
body components to world components, R(q) v_body = v_world.

Equations (m the mass, I the 3x3 inertia tensor about the centre of mass in body axes, F and
M the aerodynamic force and moment in body axes, omega the body angular velocity):

    d position / dt = velocity
    d velocity / dt = R(q) F / m - g e_z
    d q / dt        = 1/2 q (x) (0, omega)
    d omega / dt    = I^-1 (M - omega x I omega)

Nothing here assumes symmetry: I is any symmetric positive-definite tensor (Euler's equations
in full). :func:`body_rates` is written on components (tuples of arrays), so the same code runs
on scalars and on the fused engine's (lanes,) rows. R(q) uses 2 / |q|^2, so it is a rotation
for any non-zero q and the quaternion's norm drift does not reach the physics.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._checks import check_field

__all__ = ["BodyState", "Throw", "body_rates", "rotation", "initial_state"]


class BodyState(NamedTuple):
    """State of the full rigid body, SI units (leaves may carry leading batch axes).

    - ``position`` (m), world frame (z up);
    - ``velocity`` (m/s), world frame;
    - ``q``: unit quaternion (w, x, y, z), body -> world;
    - ``omega`` (rad/s): angular velocity in body axes.

    :func:`jaxboom.fly` makes one from a :class:`Throw` (or takes one instead of a throw) and
    returns them in :class:`jaxboom.Flight`.

    Attributes:
        position: m, world frame (x forward, y left, z up), shape ``(..., 3)``.
        velocity: m/s, world frame, shape ``(..., 3)``.
        q: unit quaternion (w, x, y, z), body -> world, shape ``(..., 4)``.
        omega: rad/s, angular velocity in body axes, shape ``(..., 3)``.

    Example:
        >>> s = jb.BodyState(position=jnp.array([0.0, 0.0, 1.5]), velocity=jnp.array([24.0, 0.0, 0.0]),
        ...                  q=jnp.array([1.0, 0.0, 0.0, 0.0]), omega=jnp.array([0.0, 0.0, 2 * jnp.pi * 11.0]))
        >>> float(s.speed), round(float(s.spin), 6)   # m/s, rev/s
        (24.0, 11.0)
    """

    position: Float[Array, "*batch 3"]
    velocity: Float[Array, "*batch 3"]
    q: Float[Array, "*batch 4"]
    omega: Float[Array, "*batch 3"]

    @property
    def speed(self) -> Float[Array, "*batch"]:
        """|velocity|, m/s."""
        return jnp.linalg.norm(self.velocity, axis=-1)

    @property
    def spin(self) -> Float[Array, "*batch"]:
        """omega_z / (2 pi): the spin in rev/s."""
        return self.omega[..., 2] / (2 * math.pi)


def rotation(qw, qx, qy, qz):
    """R(q) as a nested 3x3 tuple of arrays (rows), exact for any non-zero q."""
    s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    xx, yy, zz = s * qx * qx, s * qy * qy, s * qz * qz
    xy, xz, yz = s * qx * qy, s * qx * qz, s * qy * qz
    wx, wy, wz = s * qw * qx, s * qw * qy, s * qw * qz
    return (
        (1 - yy - zz, xy - wz, xz + wy),
        (xy + wz, 1 - xx - zz, yz - wx),
        (xz - wy, yz + wx, 1 - xx - yy),
    )


def _mat_vec(R, v):
    return tuple(R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] for i in range(3))


def _mat_t_vec(R, v):
    return tuple(R[0][i] * v[0] + R[1][i] * v[1] + R[2][i] * v[2] for i in range(3))


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def air_velocity_body(q, velocity, wind):
    """The body's velocity relative to the air, in body axes: R(q)^T (velocity - wind)."""
    R = rotation(*q)
    return _mat_t_vec(R, tuple(velocity[i] - wind[i] for i in range(3)))


def body_rates(mass, inertia, g, q, velocity, omega, force, moment):
    """(d velocity, d q, d omega) on components; ``inertia`` a (3, 3) array, the rest tuples.

    ``force``/``moment``: aerodynamic loads in body axes (N, N m). Returns three tuples: the
    world acceleration (m/s^2), dq/dt (4) and d omega/dt (rad/s^2, body axes).
    """
    R = rotation(*q)
    a = _mat_vec(R, force)
    acc = (a[0] / mass, a[1] / mass, a[2] / mass - g)
    qw, qx, qy, qz = q
    p, r, s = omega
    dq = (
        0.5 * (-qx * p - qy * r - qz * s),
        0.5 * (qw * p + qy * s - qz * r),
        0.5 * (qw * r + qz * p - qx * s),
        0.5 * (qw * s + qx * r - qy * p),
    )
    I = inertia
    Iw = tuple(I[i, 0] * p + I[i, 1] * r + I[i, 2] * s for i in range(3))
    gyro = _cross(omega, Iw)
    rhs = tuple(moment[i] - gyro[i] for i in range(3))
    Iinv = jnp.linalg.inv(I)
    dw = tuple(Iinv[i, 0] * rhs[0] + Iinv[i, 1] * rhs[1] + Iinv[i, 2] * rhs[2] for i in range(3))
    return acc, dq, dw


class Throw(NamedTuple):
    """A release in SI units and degrees (every field may be an array; they broadcast).

    - ``speed`` (m/s) and ``spin`` (rev/s, > 0; the boomerang's handedness sets its sense);
    - ``layover`` (deg): the disc plane's angle from vertical, the top leaning away from the
      lift side (a right-handed boomerang's lift side faces the thrower's left and up);
    - ``elevation`` (deg): the velocity's angle above the horizontal;
    - ``direction`` (deg): azimuth of the horizontal velocity from +x, positive to the left;
    - ``disc_angle`` (deg): the angle between the velocity and the disc plane, positive when
      the velocity points to the lift side (the air then meets the disc from its lift side).
      The disc is turned about the vertical to set it, so the layover is kept;
    - ``height`` (m): release height;
    - ``blade_angle`` (deg): the body x axis (the first blade) measured about the spin axis
      from the aft direction of the velocity in the disc plane.

    Attributes:
        speed: release speed, m/s (> 0; default 25).
        spin: rev/s (>= 0; default 10).
        layover: deg in (-90, 90) from vertical (default 15).
        elevation: deg in (-90, 90) above the horizontal (default 0).
        direction: deg, azimuth from +x, positive to the left (default 0).
        disc_angle: deg in (-90, 90) between the velocity and the disc plane (default 0).
        height: release height, m (>= 0; default 1.5).
        blade_angle: deg, the first blade's angle about the spin axis (default 0).

    Example:
        >>> throw = jb.Throw(speed=24.0, spin=11.0, layover=20.0)
        >>> throw.replace(spin=12.0).spin
        12.0
        >>> jb.Throw(speed=-1.0).validate()
        Traceback (most recent call last):
        ...
        ValueError: Throw.speed must lie in (0, inf), got -1.0
    """

    speed: ArrayLike = 25.0
    spin: ArrayLike = 10.0
    layover: ArrayLike = 15.0
    elevation: ArrayLike = 0.0
    direction: ArrayLike = 0.0
    disc_angle: ArrayLike = 0.0
    height: ArrayLike = 1.5
    blade_angle: ArrayLike = 0.0

    def replace(self, **changes) -> Throw:
        """A copy with ``changes`` applied (not validated: see :meth:`validate`).

        Args:
            **changes: new values of fields, by name.

        Returns:
            Throw: the copy.

        Raises:
            ValueError: an unknown field name.
        """
        unknown = set(changes) - set(self._fields)
        if unknown:
            raise ValueError(f"Throw has no field(s) {sorted(unknown)}; fields are {list(self._fields)}")
        return self._replace(**changes)

    def validate(self) -> Throw:
        """Check concrete fields against the ranges of the class docstring (traced ones pass).

        Returns:
            Throw: ``self``, so it chains.

        Raises:
            ValueError: a field out of its range or not finite (the message names it).
        """
        check_field("Throw", "speed", self.speed, lo=0.0)
        check_field("Throw", "spin", self.spin, lo=0.0, lo_open=False)
        check_field("Throw", "layover", self.layover, lo=-90.0, hi=90.0, lo_open=True, hi_open=True)
        check_field("Throw", "elevation", self.elevation, lo=-90.0, hi=90.0, lo_open=True, hi_open=True)
        check_field("Throw", "disc_angle", self.disc_angle, lo=-90.0, hi=90.0, lo_open=True, hi_open=True)
        check_field("Throw", "height", self.height, lo=0.0, lo_open=False)
        for name in ("direction", "blade_angle"):
            check_field("Throw", name, getattr(self, name))
        return self


def initial_state(throw: Throw, hand: int = 1, xnp=jnp) -> BodyState:
    """The :class:`BodyState` at release (differentiable in every field of ``throw``).

    ``hand`` = +1 for a right-handed boomerang (spin +z, lift side on the thrower's left), -1
    for a left-handed one: the mirror image in the vertical plane of the throw (y -> -y).
    """
    rad = math.pi / 180.0
    th = [xnp.asarray(a, dtype=xnp.result_type(float)) for a in throw]
    th = xnp.broadcast_arrays(*th)
    speed, spin, lay, el, az, delta, height, blade = th
    lay, el, az, delta, blade = (a * rad for a in (lay, el, az, delta, blade))
    # In the throw frame (x forward, y left, z up), before the azimuth:
    ce, se = xnp.cos(el), xnp.sin(el)
    v = [ce, 0 * ce, se]
    cl, sl = xnp.cos(lay), xnp.sin(lay)
    # a disc angle no yaw reaches (check_throw_geometry refuses it for concrete throws) saturates
    # at the nearest one, with finite derivatives, so a traced search (aim) can step through it
    s_yaw = xnp.clip((xnp.sin(delta) - se * sl) / (ce * cl), -1.0, 1.0)
    c2 = 1 - s_yaw * s_yaw
    c_yaw = xnp.sqrt(xnp.where(c2 > 1e-12, c2, 1e-12))
    # lift-side normal: left and up by the layover, yawed about the vertical (right-handed)
    n = [s_yaw * cl, c_yaw * cl, sl]
    if hand < 0:  # mirror y
        n[1] = -n[1]
    vn = sum(a * b for a, b in zip(v, n, strict=True))
    aft = [-(v[i] - vn * n[i]) for i in range(3)]
    na = xnp.sqrt(sum(a * a for a in aft))
    aft = [a / na for a in aft]
    side = [n[1] * aft[2] - n[2] * aft[1], n[2] * aft[0] - n[0] * aft[2], n[0] * aft[1] - n[1] * aft[0]]
    cb, sb = xnp.cos(blade * hand), xnp.sin(blade * hand)
    ex = [cb * aft[i] + sb * side[i] for i in range(3)]
    ey = [n[1] * ex[2] - n[2] * ex[1], n[2] * ex[0] - n[0] * ex[2], n[0] * ex[1] - n[1] * ex[0]]
    ca, sa = xnp.cos(az), xnp.sin(az)
    turn = lambda a: [ca * a[0] - sa * a[1], sa * a[0] + ca * a[1], a[2]]
    ex, ey, ez, v = turn(ex), turn(ey), turn(n), turn(v)
    R = xnp.stack([xnp.stack(ex, -1), xnp.stack(ey, -1), xnp.stack(ez, -1)], -1)  # columns
    q = quat_from_matrix(R, xnp)
    zero = 0 * speed
    return BodyState(
        position=xnp.stack([zero, zero, height], -1),
        velocity=xnp.stack([speed * v[0], speed * v[1], speed * v[2]], -1),
        q=q,
        omega=xnp.stack([zero, zero, hand * 2 * math.pi * spin], -1),
    )


def check_throw_geometry(throw: Throw) -> None:
    """Raise ``ValueError`` when no disc yaw gives the asked disc angle (concrete values)."""
    try:
        vals = [np.asarray(a, dtype=float) for a in throw]
    except Exception:  # traced
        return
    speed, spin, lay, el, az, delta, height, blade = np.broadcast_arrays(*vals)
    r = np.radians
    s_yaw = (np.sin(r(delta)) - np.sin(r(el)) * np.sin(r(lay))) / (np.cos(r(el)) * np.cos(r(lay)))
    if np.any(np.abs(s_yaw) > 1):
        raise ValueError(
            "Throw: no disc orientation has this disc_angle with this layover and elevation "
            "(|sin(disc_angle) - sin(elevation) sin(layover)| must be <= cos(elevation) cos(layover))"
        )


def quat_from_matrix(R, xnp=jnp):
    """Unit quaternion (..., 4) of rotation matrices (..., 3, 3), smooth near the identity branch.

    Shepperd's method: each matrix uses the best-conditioned of the four formulas.
    """
    r = lambda i, j: R[..., i, j]
    t = r(0, 0) + r(1, 1) + r(2, 2)
    d0, d1, d2 = r(0, 0), r(1, 1), r(2, 2)
    cands = []
    for big in range(4):
        if big == 0:
            s = 2 * xnp.sqrt(xnp.maximum(1 + t, 1e-30))
            c = [0.25 * s, (r(2, 1) - r(1, 2)) / s, (r(0, 2) - r(2, 0)) / s, (r(1, 0) - r(0, 1)) / s]
        elif big == 1:
            s = 2 * xnp.sqrt(xnp.maximum(1 + d0 - d1 - d2, 1e-30))
            c = [(r(2, 1) - r(1, 2)) / s, 0.25 * s, (r(0, 1) + r(1, 0)) / s, (r(0, 2) + r(2, 0)) / s]
        elif big == 2:
            s = 2 * xnp.sqrt(xnp.maximum(1 + d1 - d0 - d2, 1e-30))
            c = [(r(0, 2) - r(2, 0)) / s, (r(0, 1) + r(1, 0)) / s, 0.25 * s, (r(1, 2) + r(2, 1)) / s]
        else:
            s = 2 * xnp.sqrt(xnp.maximum(1 + d2 - d0 - d1, 1e-30))
            c = [(r(1, 0) - r(0, 1)) / s, (r(0, 2) + r(2, 0)) / s, (r(1, 2) + r(2, 1)) / s, 0.25 * s]
        cands.append(xnp.stack(c, -1))
    a = (t > 0)[..., None]
    b = ((d0 > d1) & (d0 > d2))[..., None]
    c_ = (d1 > d2)[..., None]
    q = xnp.where(a, cands[0], xnp.where(b, cands[1], xnp.where(c_, cands[2], cands[3])))
    q = xnp.where(q[..., :1] < 0, -q, q)
    return q / xnp.linalg.norm(q, axis=-1, keepdims=True)
