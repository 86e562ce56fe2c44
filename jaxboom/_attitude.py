"""Attitude of the semi-body frame O xi eta zeta: unit quaternions and the paper's Euler angles.

Convention (Kuleshov 2010, sec. 1.1): fixed coordinates (X, Y, Z) = R (xi, eta, zeta) with

    R = Ry(theta) Rx(sigma) Rz(psi),

so the rows of R are (p1, p2, p3), (lambda1, lambda2, lambda3), (delta1, delta2, delta3) and
X is vertical (up). The quaternion q = (w, x, y, z) represents the same rotation,
R = R(q), and evolves with the semi-body angular velocity (omega1, omega2, omega3) as

    dq/dtau = 1/2 q (x) (0, omega1, omega2, omega3).

The Euler form is singular at sigma = +-pi/2 (cos sigma = 0); the quaternion form is not.
All functions broadcast over leading axes and contain no Python control flow on values.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

__all__ = [
    "quat_multiply",
    "quat_from_euler",
    "euler_from_quat",
    "rotation_matrix",
    "first_row",
    "quat_rate",
    "normalise",
]


def quat_multiply(a: Float[Array, "... 4"], b: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    """Hamilton product a (x) b of quaternions stored (w, x, y, z)."""
    aw, ax, ay, az = jnp.moveaxis(a, -1, 0)
    bw, bx, by, bz = jnp.moveaxis(b, -1, 0)
    return jnp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def normalise(q: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    """q / |q|."""
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def quat_from_euler(theta: ArrayLike, sigma: ArrayLike, psi: ArrayLike) -> Float[Array, "... 4"]:
    """Unit quaternion of R = Ry(theta) Rx(sigma) Rz(psi) (angles in radians).

    R maps semi-body components (xi, eta, zeta) to fixed components (X, Y, Z), X up
    (Kuleshov 2010, sec. 1.1). The quaternion is q = q_y(theta) (x) q_x(sigma) (x) q_z(psi),
    stored (w, x, y, z).

    Args:
        theta: rotation about the fixed Y axis, rad.
        sigma: rotation about the once-rotated X axis, rad (the paper's Euler form is
            singular at sigma = +-pi/2; the quaternion is not).
        psi: rotation about zeta, the disc's normal, rad.

    Returns:
        Array of shape ``(..., 4)``: the unit quaternion (w, x, y, z), broadcast over the
        leading axes of the three angles.

    Example:
        >>> q = jb.quat_from_euler(jnp.pi / 6, 0.0, 0.0)   # the paper's launch tilt
        >>> print(q.round(4))
        [0.9659 0.     0.2588 0.    ]
        >>> jb.quat_from_euler(jnp.array([0.1, 0.2]), 0.3, -0.4).shape
        (2, 4)
    """
    theta, sigma, psi = jnp.broadcast_arrays(*(jnp.asarray(a) for a in (theta, sigma, psi)))
    zero = jnp.zeros_like(theta)
    qy = jnp.stack([jnp.cos(theta / 2), zero, jnp.sin(theta / 2), zero], axis=-1)
    qx = jnp.stack([jnp.cos(sigma / 2), jnp.sin(sigma / 2), zero, zero], axis=-1)
    qz = jnp.stack([jnp.cos(psi / 2), zero, zero, jnp.sin(psi / 2)], axis=-1)
    return quat_multiply(quat_multiply(qy, qx), qz)


def rotation_matrix(q: Float[Array, "... 4"]) -> Float[Array, "... 3 3"]:
    """R(q): the rotation matrix taking semi-body components to fixed components.

    Its rows are (p1, p2, p3), (lambda1, lambda2, lambda3), (delta1, delta2, delta3) in the
    paper's notation; the first row is the vertical X (up). Trig-free; q is normalised inside,
    so it need not be a unit quaternion.

    Args:
        q: quaternion(s) (w, x, y, z), shape ``(..., 4)``.

    Returns:
        Array of shape ``(..., 3, 3)``: R with (X, Y, Z) = R (xi, eta, zeta).

    Example:
        >>> R = jb.rotation_matrix(jb.quat_from_euler(jnp.pi / 6, 0.0, 0.0))
        >>> print(R.round(4))
        [[ 0.866  0.     0.5  ]
         [ 0.     1.     0.   ]
         [-0.5    0.     0.866]]
    """
    w, x, y, z = jnp.moveaxis(q, -1, 0)
    s = 2.0 / (w * w + x * x + y * y + z * z)
    rows = [
        [1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
        [s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)],
        [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def first_row(q: Float[Array, "... 4"]) -> tuple[Array, Array, Array]:
    """(p1, p2, p3): the vertical (X) row of R(q), i.e. e_X in semi-body components."""
    w, x, y, z = jnp.moveaxis(q, -1, 0)
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return 1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)


def euler_from_quat(q: Float[Array, "... 4"]) -> Float[Array, "... 3"]:
    """The paper's Euler angles (theta, sigma, psi) with R(q) = Ry(theta) Rx(sigma) Rz(psi).

    sigma = asin(-lambda3) in [-pi/2, pi/2]; theta = atan2(p3, delta3); psi = atan2(lambda1,
    lambda2). At sigma = +-pi/2 theta and psi are not separately defined (gimbal lock): the
    values returned there are a valid but arbitrary split.

    Args:
        q: quaternion(s) (w, x, y, z), shape ``(..., 4)``; need not be unit.

    Returns:
        Array of shape ``(..., 3)``: (theta, sigma, psi) in radians, the inverse of
        :func:`quat_from_euler` for sigma in (-pi/2, pi/2).

    Example:
        >>> q = jb.quat_from_euler(0.1, 0.3, -0.4)
        >>> print(jb.euler_from_quat(q).round(6))
        [ 0.1  0.3 -0.4]
    """
    R = rotation_matrix(q)
    sigma = jnp.arcsin(jnp.clip(-R[..., 1, 2], -1.0, 1.0))
    theta = jnp.arctan2(R[..., 0, 2], R[..., 2, 2])
    psi = jnp.arctan2(R[..., 1, 0], R[..., 1, 1])
    return jnp.stack([theta, sigma, psi], axis=-1)


def quat_rate(q: Float[Array, "... 4"], omega1, omega2, omega3) -> Float[Array, "... 4"]:
    """dq/dtau = 1/2 q (x) (0, omega) for the semi-body angular velocity (omega1, omega2, omega3)."""
    w, x, y, z = jnp.moveaxis(jnp.asarray(q), -1, 0)
    return 0.5 * jnp.stack(
        [
            -x * omega1 - y * omega2 - z * omega3,
            w * omega1 + y * omega3 - z * omega2,
            w * omega2 - x * omega3 + z * omega1,
            w * omega3 + x * omega2 - y * omega1,
        ],
        axis=-1,
    )
