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

    Attributes:
        u: V / V0, speed of the centre of mass (> 0).
        phi: angle between the velocity and O eta, in the O eta zeta plane, rad.
        omega1: omega_xi l / V0, transverse angular velocity of the semi-body frame.
        omega2: omega_eta l / V0, transverse angular velocity of the semi-body frame.
        Omega3: Omega l / V0, spin about the symmetry axis zeta.
        X1: height of the centre of mass, in units of l (X up).
        Y1: horizontal position, in units of l (forward, in the throwing plane).
        Z1: horizontal position, in units of l (to the left).
        q: unit quaternion (w, x, y, z) of the semi-body frame, shape ``(..., 4)``.
        gamma: blade angle, rad, or ``None`` (not integrated; only the ``blade`` model needs it).

    Raises:
        ValueError: from :meth:`validate` and the constructors: a concrete value that is not
            finite, ``u <= 0``, or a ``q`` without a trailing axis of 4 or of zero norm.

    Example:
        >>> s = jb.State.paper()
        >>> print(s.position)
        [20.  0.  0.]
        >>> print(s.euler.round(4))   # theta = pi/6: the disc tilted 30 degrees
        [ 0.5236 -0.      0.    ]
        >>> s.replace(X1=10.0).X1
        10.0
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

        Args:
            u: V / V0 (> 0).
            phi: angle of the velocity out of O eta, rad.
            omega1: transverse angular velocity omega_xi l / V0.
            omega2: transverse angular velocity omega_eta l / V0.
            Omega3: spin Omega l / V0.
            X1: height, units of l.
            Y1: horizontal position, units of l.
            Z1: horizontal position, units of l.
            theta: Euler angle about Y, rad.
            sigma: Euler angle about the rotated X, rad.
            psi: Euler angle about zeta, rad.
            gamma: blade angle, rad, or ``None``.

        Returns:
            State: with ``q = quat_from_euler(theta, sigma, psi)``.

        Raises:
            ValueError: ``u <= 0`` or a value that is not finite (the message names it).

        Example:
            >>> s = jb.State.from_euler(Omega3=1.5, X1=20.0, theta=jnp.pi / 6)
            >>> print(s.euler.round(4))
            [ 0.5236 -0.      0.    ]
            >>> jb.State.from_euler(u=-1.0)
            Traceback (most recent call last):
            ...
            ValueError: State.u must lie in (0, inf), got -1.0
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
        """Kuleshov (2010), sec. 2: u=1, omega=0, Omega3=1.5, X1=20, Y1=Z1=0, phi=psi=sigma=0, theta=pi/6.

        Returns:
            State: the paper's initial state (scalars, no ``gamma``).

        Example:
            >>> jb.State.paper().Omega3
            1.5
        """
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
        The speed fixes the scale V0 (so u = 1 by default), Omega3 = 2 pi spin l / V0 and
        X1 = release_height / l. Frame: X up, Y forward (direction 0), Z to the left.

        Keyword Args:
            speed: release speed, m/s (required).
            spin: spin, rev/s (required).
            radius: the tip radius l, m (required).
            layover: angle of the disc from vertical, deg in [-90, 90] (default 20; 0 is a
                vertical disc, 90 flat like a frisbee).
            elevation: angle of the release velocity above the horizontal, deg in (-90, 90)
                (default 0).
            direction: azimuth of the throw about the vertical, deg (default 0: along +Y;
                positive turns towards +Z, the thrower's left).
            release_height: m (default 1.8).
            V0: the speed scale, m/s (default: ``speed``).
            left_handed: zeta to the right (default False). *Not* a mirror image: the model's
                wings lift along +zeta only, so a right-handed boomerang thrown that way crashes.

        Returns:
            State: dimensionless and validated; batched if any argument is an array (they
            broadcast), as a sweep of throws needs.

        Raises:
            ValueError: a non-positive speed, spin, radius or V0, a negative release height,
                an angle out of its range, or a value that is not finite.
            TypeError: a keyword that is not one of the above.

        Example:
            >>> s = jb.State.from_throw(speed=25.0, spin=14.0, radius=0.24, layover=17.0, release_height=1.8)
            >>> round(float(s.Omega3), 4), round(float(s.X1), 4)   # 2 pi 14 * 0.24 / 25, 1.8 / 0.24
            (0.8445, 7.5)
            >>> jb.State.from_throw(speed=25.0, spin=jnp.array([12.0, 14.0]), radius=0.24).q.shape
            (2, 4)
        """
        from ._physical import state_from_throw

        return state_from_throw(**throw)

    def validate(self) -> State:
        """Raise ``ValueError`` for concrete non-finite values, u <= 0 or a q of the wrong shape.

        Traced values (inside jit, vmap, grad) pass unchecked.

        Returns:
            State: ``self``, so it chains.

        Raises:
            ValueError: a concrete value that is not finite, ``u <= 0``, or a ``q`` without a
                trailing axis of length 4 or of zero norm.

        Example:
            >>> jb.State.paper().validate().u
            1.0
        """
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
        """A validated copy with ``changes`` applied (Euler angles are not fields: use from_euler).

        Args:
            **changes: new values of fields (``u``, ..., ``Z1``, ``q``), by name.

        Returns:
            State: the validated copy.

        Raises:
            ValueError: an unknown name (e.g. ``theta``) or an invalid value.

        Example:
            >>> jb.State.paper().replace(Omega3=2.0).Omega3
            2.0
        """
        unknown = set(changes) - set(_SCALARS) - {"q"}
        if unknown:
            raise ValueError(f"State has no field(s) {sorted(unknown)}; fields are {list(_SCALARS) + ['q']}")
        return dataclasses.replace(self, **changes).validate()

    @staticmethod
    def fields() -> tuple[str, ...]:
        """The always-present fields (``gamma`` is optional and not listed).

        Example:
            >>> jb.State.fields()
            ('u', 'phi', 'omega1', 'omega2', 'Omega3', 'X1', 'Y1', 'Z1', 'q')
        """
        return _SCALARS + ("q",)

    @property
    def position(self) -> Float[Array, "*batch 3"]:
        """(X1, Y1, Z1) stacked on a trailing axis: numpy when the fields are numpy (a job's
        result on the host), else a JAX array."""
        xs = (self.X1, self.Y1, self.Z1)
        xnp = np if all(isinstance(a, (np.ndarray, np.generic)) for a in xs) else jnp
        return xnp.stack(xnp.broadcast_arrays(*xs), axis=-1)

    @property
    def euler(self) -> Float[Array, "*batch 3"]:
        """(theta, sigma, psi) in radians, from the quaternion."""
        return euler_from_quat(normalise(jnp.asarray(self.q)))
