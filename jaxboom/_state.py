"""State of the boomerang: flight variables, centre-of-mass position and attitude."""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._attitude import euler_from_quat, normalise, quat_from_euler
from ._checks import check_field, is_concrete

__all__ = ["State"]

_SCALARS = ("u", "phi", "omega1", "omega2", "Omega3", "X1", "Y1", "Z1")


class State(eqx.Module):
    """State vector of the model, dimensionless (Kuleshov 2010, secs. 1.1-1.3).

    - ``u = V / V0``: speed of the centre of mass (> 0);
    - ``phi``: angle between the velocity and the O eta axis, in the O eta zeta plane (rad);
    - ``omega1, omega2 = omega_xi l / V0, omega_eta l / V0``: transverse angular velocity of
      the semi-body frame (the print's l / V0^2 is a typo);
    - ``Omega3 = Omega l / V0``: spin of the boomerang about its symmetry axis zeta;
    - ``X1, Y1, Z1``: centre of mass in units of l; X1 is height above the ground (X up),
      O*XY is the throwing plane;
    - ``q``: unit quaternion (w, x, y, z) of the semi-body frame, R(q) = Ry(theta) Rx(sigma)
      Rz(psi). Use :meth:`from_euler` and :attr:`euler` to work in the paper's angles;
    - ``gamma`` (optional): blade angle between O xi and wing 1 (rad), integrated as
      dgamma/dtau = Omega3 - omega3 when present. The gamma-averaged models do not need it
      (``None``: not integrated); the unaveraged ``blade`` model does.

    The time is tau = V0 t / l. Leaves may carry leading batch axes (``q`` then has shape
    (..., 4)). The same class holds time derivatives (``dq`` in ``q``).
    """

    u: Float[ArrayLike, "*batch"]
    phi: Float[ArrayLike, "*batch"]
    omega1: Float[ArrayLike, "*batch"]
    omega2: Float[ArrayLike, "*batch"]
    Omega3: Float[ArrayLike, "*batch"]
    X1: Float[ArrayLike, "*batch"]
    Y1: Float[ArrayLike, "*batch"]
    Z1: Float[ArrayLike, "*batch"]
    q: Float[Array, "*batch 4"]
    gamma: Float[ArrayLike, "*batch"] | None = None

    @classmethod
    def from_euler(
        cls,
        *,
        u=1.0,
        phi=0.0,
        omega1=0.0,
        omega2=0.0,
        Omega3=1.5,
        X1=0.0,
        Y1=0.0,
        Z1=0.0,
        theta=0.0,
        sigma=0.0,
        psi=0.0,
        gamma=None,
    ) -> State:
        """Build a validated state from the paper's Euler angles (rad).

        ``u`` must be positive and every value finite; ``|sigma| < pi/2`` is not required
        (the quaternion has no singularity) but the angles must be finite.
        """
        for name, val in (("theta", theta), ("sigma", sigma), ("psi", psi)):
            check_field("State", name, val)
        state = cls(
            u=u,
            phi=phi,
            omega1=omega1,
            omega2=omega2,
            Omega3=Omega3,
            X1=X1,
            Y1=Y1,
            Z1=Z1,
            q=quat_from_euler(theta, sigma, psi),
            gamma=gamma,
        )
        return state.validate()

    @classmethod
    def paper(cls) -> State:
        """Kuleshov (2010), sec. 2: u=1, omega=0, Omega3=1.5, X1=20, Y1=Z1=0, phi=psi=sigma=0, theta=pi/6."""
        return cls.from_euler(
            u=1.0,
            phi=0.0,
            omega1=0.0,
            omega2=0.0,
            Omega3=1.5,
            X1=20.0,
            Y1=0.0,
            Z1=0.0,
            theta=math.pi / 6,
            sigma=0.0,
            psi=0.0,
        )

    @classmethod
    def from_throw(cls, **throw) -> State:
        """A throw in SI units and degrees: see :func:`jaxboom._physical.state_from_throw`.

        Keywords: ``speed`` (m/s), ``spin`` (rev/s), ``radius`` (m), ``layover``,
        ``elevation``, ``direction`` (deg), ``release_height`` (m), ``V0``, ``left_handed``.
        """
        from ._physical import state_from_throw

        return state_from_throw(**throw)

    def validate(self) -> State:
        """Raise ``ValueError`` for concrete non-finite values, u <= 0 or a q of the wrong shape."""
        check_field("State", "u", self.u, lo=0.0)
        for name in _SCALARS[1:]:
            check_field("State", name, getattr(self, name))
        if self.gamma is not None:
            check_field("State", "gamma", self.gamma)
        if is_concrete(self.q):
            if np.shape(self.q)[-1:] != (4,):
                raise ValueError(f"State.q must have a trailing axis of length 4, got shape {np.shape(self.q)}")
            check_field("State", "q", self.q)
            norm = np.linalg.norm(np.asarray(self.q), axis=-1)
            if np.any(norm < 1e-6):
                raise ValueError("State.q must be a non-zero quaternion (it is normalised on use)")
        return self

    def replace(self, **changes) -> State:
        """A validated copy with ``changes`` applied (Euler angles are not fields: use from_euler)."""
        unknown = set(changes) - set(_SCALARS) - {"q"}
        if unknown:
            raise ValueError(f"State has no field(s) {sorted(unknown)}; fields are {list(_SCALARS) + ['q']}")
        return dataclasses.replace(self, **changes).validate()

    @staticmethod
    def fields() -> tuple[str, ...]:
        """The always-present fields (``gamma`` is optional and not listed)."""
        return _SCALARS + ("q",)

    @property
    def position(self) -> Float[Array, "*batch 3"]:
        """(X1, Y1, Z1) stacked on a trailing axis."""
        return jnp.stack(jnp.broadcast_arrays(self.X1, self.Y1, self.Z1), axis=-1)

    @property
    def euler(self) -> Float[Array, "*batch 3"]:
        """(theta, sigma, psi) in radians, from the quaternion."""
        return euler_from_quat(normalise(jnp.asarray(self.q)))
