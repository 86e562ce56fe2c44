"""Dimensionless parameters of Kuleshov's boomerang model."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike, Float

from ._checks import check_field, format_range

__all__ = ["Params"]

# field -> (lo, hi, lo_open, hi_open, meaning)
_RANGES = {
    "chi": (0.0, None, True, True, "m l^2 / A, mass times tip radius squared over transverse inertia"),
    "J": (0.0, None, True, True, "C / A, axial over transverse moment of inertia"),
    "k": (0.0, None, False, True, "g l / V0^2, gravity (0 = weightless)"),
    "e": (None, None, True, True, "y / l, offset of the wing's pressure-centre line from the radius"),
    "mu": (0.0, None, False, True, "rho S l / m, aerodynamic over inertial mass (0 = vacuum)"),
    "beta": (None, None, True, True, "wing setting (pitch) angle, rad"),
    "eps": (0.0, 1.0, True, False, "wing span fraction: elements at x1 in [1 - eps, 1]"),
    "cx0": (None, None, True, True, "drag coefficient at zero angle of attack"),
    "cx1": (None, None, True, True, "induced-drag coefficient: cx = cx0 + cx1 alpha^2"),
    "cy1": (None, None, True, True, "lift slope: cy = cy1 alpha"),
}


class Params(eqx.Module):
    """Dimensionless model parameters (Kuleshov 2010, sec. 1.3).

    Units: l is the tip radius, V0 the launch speed, m the mass, A and C the transverse and
    axial moments of inertia, S = chord * l the area of one wing, rho the air density.

    Fields (all dimensionless; angles in radians):

    - ``chi = m l^2 / A`` (> 0)
    - ``J = C / A`` (> 0; 2 for a flat cross)
    - ``k = g l / V0^2`` (>= 0)
    - ``e = y / l``: the line of pressure centres of wing 1 is r = x e1 + y e2
    - ``mu = rho S l / m`` (>= 0)
    - ``beta``: angle between the wing chord plane and the equatorial plane
    - ``eps`` in (0, 1]: the wing occupies x1 = x / l in [1 - eps, 1]
    - ``cx0, cx1, cy1``: cx(alpha) = cx0 + cx1 alpha^2, cy(alpha) = cy1 alpha

    Every field may be a scalar or an array with a leading batch axis (use ``jax.vmap`` over
    :func:`jaxboom.simulate` to fly a batch). Concrete values are validated on construction and by
    :meth:`replace`; traced values (inside jit/vmap/grad) are not.

    Attributes:
        chi: m l^2 / A, mass times tip radius squared over the transverse inertia (> 0).
        J: C / A, axial over transverse moment of inertia (> 0; 2 for a flat cross).
        k: g l / V0^2, gravity (>= 0; 0 is weightless).
        e: y / l, offset of the wing's pressure-centre line from the radius.
        mu: rho S l / m, aerodynamic over inertial mass (>= 0; 0 is a vacuum).
        beta: wing setting (pitch) angle, rad.
        eps: wing span fraction in (0, 1]: elements at x1 in [1 - eps, 1].
        cx0: drag coefficient at zero angle of attack.
        cx1: induced-drag coefficient, cx = cx0 + cx1 alpha^2.
        cy1: lift slope, cy = cy1 alpha.

    Raises:
        ValueError: a concrete field outside its range (or not finite); the message names the
            field and the allowed range, e.g. ``Params.eps must lie in (0, 1], got 1.5``.

    Example:
        >>> p = jb.Params.paper()
        >>> p.cy1, p.batch_shape
        (5.0, ())
        >>> p.replace(cy1=jnp.linspace(4.0, 6.0, 3)).batch_shape   # a batch of three
        (3,)
        >>> p.replace(eps=1.5)
        Traceback (most recent call last):
        ...
        ValueError: Params.eps must lie in (0, 1], got 1.5
    """

    chi: Float[ArrayLike, "*batch"]
    J: Float[ArrayLike, "*batch"]
    k: Float[ArrayLike, "*batch"]
    e: Float[ArrayLike, "*batch"]
    mu: Float[ArrayLike, "*batch"]
    beta: Float[ArrayLike, "*batch"]
    eps: Float[ArrayLike, "*batch"]
    cx0: Float[ArrayLike, "*batch"]
    cx1: Float[ArrayLike, "*batch"]
    cy1: Float[ArrayLike, "*batch"]

    def __check_init__(self):
        for name, (lo, hi, lo_open, hi_open, _) in _RANGES.items():
            check_field("Params", name, getattr(self, name), lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open)

    @classmethod
    def paper(cls) -> Params:
        """The values of Kuleshov (2010), sec. 2, as printed.

        chi=1.7, J=2, k=0.00004, e=0.1, mu=0.1, beta=0.034, eps=0.2, cx0=0.01, cx1=4, cy1=5.
        Note k = 4e-5 is nearly weightless (a real boomerang has g l / V0^2 ~ 5e-3).

        Returns:
            Params: the paper's parameter set (scalars).

        Example:
            >>> jb.Params.paper().k
            4e-05
        """
        return cls(chi=1.7, J=2.0, k=0.00004, e=0.1, mu=0.1, beta=0.034, eps=0.2, cx0=0.01, cx1=4.0, cy1=5.0)

    @classmethod
    def from_physical(cls, phys, V0: float) -> Params:
        """From a :class:`~jaxboom.PhysicalParams` (SI) thrown at speed ``V0`` (m/s).

        chi = m l^2 / A, J = C / A, k = g l / V0^2, e = offset / l, mu = rho chord l^2 / m, and
        beta, eps, cx0, cx1, cy1 as they are.

        Args:
            phys: the boomerang in SI units (:class:`~jaxboom.PhysicalParams`).
            V0: launch speed, m/s (the velocity scale; it enters only k).

        Returns:
            Params: the dimensionless parameters (validated).

        Raises:
            ValueError: ``V0`` not positive, or a resulting field out of range.

        Example:
            >>> pr = jb.preset("cross")
            >>> p = jb.Params.from_physical(pr.boomerang, V0=25.0)
            >>> round(float(p.k), 6)   # g l / V0^2 = 9.81 * 0.24 / 625
            0.003767
        """
        from ._physical import params_from_physical

        return params_from_physical(phys, V0)

    def to_physical(self, *, V0: float, l: float, chord: float, rho: float = 1.225):
        """The SI boomerang (:class:`~jaxboom.PhysicalParams`) for scales V0 (m/s), l (m), chord (m).

        The inverse of :meth:`from_physical`: m = rho chord l^2 / mu, A = m l^2 / chi,
        C = J A, offset = e l, g = k V0^2 / l.

        Args:
            V0: launch speed, m/s.
            l: tip radius, m.
            chord: wing chord, m.
            rho: air density, kg/m^3.

        Returns:
            PhysicalParams: the boomerang in SI units.

        Raises:
            ValueError: a scale that is not positive, or ``mu = 0`` (a vacuum has no mass scale).

        Example:
            >>> phys = jb.Params.paper().to_physical(V0=25.0, l=0.24, chord=0.05)
            >>> round(phys.mass, 5), round(phys.g, 4)   # the paper's k is nearly weightless
            (0.03528, 0.1042)
        """
        from ._physical import params_to_physical

        return params_to_physical(self, V0=V0, l=l, chord=chord, rho=rho)

    def replace(self, **changes) -> Params:
        """A validated copy with ``changes`` applied.

        Args:
            **changes: new values of fields, by name (scalars or arrays with a batch axis).

        Returns:
            Params: the copy.

        Raises:
            ValueError: an unknown field name, or a concrete value out of its range.

        Example:
            >>> jb.Params.paper().replace(cx0=0.02).cx0
            0.02
        """
        unknown = set(changes) - set(_RANGES)
        if unknown:
            raise ValueError(f"Params has no field(s) {sorted(unknown)}; fields are {list(_RANGES)}")
        return dataclasses.replace(self, **changes)

    @staticmethod
    def fields() -> tuple[str, ...]:
        """Field names, in order.

        Example:
            >>> jb.Params.fields()[:3]
            ('chi', 'J', 'k')
        """
        return tuple(_RANGES)

    @staticmethod
    def describe(name: str) -> str:
        """Meaning and allowed range of a field.

        Args:
            name: a field name (see :meth:`fields`).

        Returns:
            str: ``"name: meaning (allowed range)"``.

        Raises:
            ValueError: ``name`` is not a field.

        Example:
            >>> jb.Params.describe("eps")
            'eps: wing span fraction: elements at x1 in [1 - eps, 1] (allowed (0, 1])'
        """
        if not isinstance(name, str) or name not in _RANGES:
            raise ValueError(f"Params.describe: {name!r} is not a field; fields are {list(_RANGES)}")
        lo, hi, lo_open, hi_open, meaning = _RANGES[name]
        rng = format_range(lo, hi, lo_open, hi_open)
        return f"{name}: {meaning} (allowed {rng})"

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Broadcast shape of the fields (() for a single parameter set)."""
        return jnp.broadcast_shapes(*(jnp.shape(getattr(self, n)) for n in _RANGES))
