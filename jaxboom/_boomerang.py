"""Geometry as data: a boomerang is its blades, its mass properties and its section polar.

Body axes (see :mod:`jaxboom._body`): origin at the centre of mass, z the spin axis on the
lift side, x and y in the disc plane. Blade k (k = 0..N-1) is a straight line of blade
elements; with unit vectors built from its fields (angles in radians, lengths in metres):

- span line, in the disc plane: ``L0 = (cos az, sin az, 0)``, ``az = azimuth[k]``;
- aft chord direction in the disc plane: ``c0 = hand (sin az, -cos az, 0)`` (the leading edge
  faces the rotation: hand = +1 spins about +z, a right-handed boomerang);
- **sweep** s (positive back): the section axes turn about z while the elements stay on the
  span line, ``c = cos s c0 + sin s L0``, ``e = cos s L0 - sin s c0`` (e the section's
  spanwise axis; the span line is then ``cos s e + sin s c``, leaning aft);
- **coning** (dihedral) b, positive toward the lift side: the section turns about its chord
  line, ``e' = cos b e + sin b z``, ``n = -sin b e + cos b z``; the span line turns with it;
- **pitch** p(r) = pitch + twist r / length (nose up positive): the section turns about e',
  ``c' = cos p c - sin p n``, ``n' = sin p c + cos p n``.

An element at distance r in [0, length] along the blade sits at
``root + offset + r L(r)`` with L the coned span line, has chord
``chord_root + (chord_tip - chord_root) r / length`` and the section frame (c', e', n').
``ac_offset`` moves the aerodynamic-centre line (where the elements sit) *forward* along the
chord, ahead of the blade's reference line (its mass line): c/4 for a quarter-chord
aerodynamic centre on a blade whose mass line is the mid-chord. ``offset`` (N, 3) shifts the
whole element line by a body-frame vector (default zero).

Mass properties are data too (:attr:`mass`, :attr:`inertia` about the centre of mass in body
axes): give them, or compute them from the planform with :meth:`Boomerang.from_blades`
(uniform thin blades of a given surface density plus point tip weights).

Every field is a JAX array: a sweep or a gradient can reach any number. ``hand`` is static.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._checks import check_count, check_field, is_concrete, real_array
from ._polar import Polar, naca0012

__all__ = ["Boomerang", "Elements"]


def _blades(x, n, name):
    a = jnp.asarray(real_array("Boomerang", name, x) if is_concrete(x) else x, dtype=jnp.result_type(float))
    if a.ndim == 0:
        a = jnp.full((n,), a)
    if a.shape != (n,):
        raise ValueError(f"Boomerang.{name}: expected {n} values (one per blade), got shape {a.shape}")
    return a


class Elements(eqx.Module):
    """Blade elements of a :class:`Boomerang` for a quadrature rule: arrays (N blades, n points)."""

    pos: Float[Array, "nb n 3"]  # m, body axes
    chord_dir: Float[Array, "nb n 3"]  # c', aft
    span_dir: Float[Array, "nb n 3"]  # e'
    normal: Float[Array, "nb n 3"]  # n', lift side
    chord: Float[Array, "nb n"]  # m
    weight: Float[Array, "nb n"]  # m: quadrature weight along the span
    x: Float[Array, "nb n"]  # r / length
    blade_dir: Float[Array, "nb 2"]  # (cos az, sin az)


def _rule(n: int, rule: str):
    if rule == "gauss":
        x, w = np.polynomial.legendre.leggauss(n)
        return 0.5 * (x + 1), 0.5 * w
    if rule == "trapezoid":  # n intervals, n + 1 points
        x = np.linspace(0.0, 1.0, n + 1)
        w = np.full(n + 1, 1.0 / n)
        w[0] = w[-1] = 0.5 / n
        return x, w
    raise ValueError(f"quadrature must be 'gauss' or 'trapezoid', got {rule!r}")


def _check_inertia(I):
    if not is_concrete(I):
        return
    I = real_array("Boomerang", "inertia", I).astype(float)
    if I.shape != (3, 3) or not np.all(np.isfinite(I)):
        raise ValueError(f"Boomerang.inertia must be a finite 3x3 tensor, got shape {I.shape}")
    if not np.allclose(I, I.T, rtol=1e-9, atol=1e-12):
        raise ValueError("Boomerang.inertia must be symmetric")
    ev = np.linalg.eigvalsh(I)
    if ev[0] <= 0:
        raise ValueError(f"Boomerang.inertia must be positive definite, eigenvalues {ev}")
    if ev[0] + ev[1] < ev[2] * (1 - 1e-9):
        import warnings

        warnings.warn(
            f"Boomerang.inertia has principal moments {ev} with I1 + I2 < I3, which no real body has "
            "(a flat plate has I1 + I2 = I3); it is flown as given",
            stacklevel=3,
        )


class Boomerang(eqx.Module):
    """A boomerang of N straight blades (see the module docstring for the geometry).

    Per-blade fields have shape (N,) (``root``, ``offset``: (N, 3)); angles in radians,
    lengths in metres, mass in kg, inertia in kg m^2 (body axes, about the centre of mass).

    Build one with :meth:`from_blades` (angles in degrees there, mass properties from the
    planform) or from a case file (:func:`jaxboom.load_case`); fly it with
    ``jaxboom.fly(jaxboom.models.BladeElement(boomerang), throw, t_max)``.

    Attributes:
        root: where each blade starts, m, shape (N, 3), body axes.
        azimuth: direction of each blade's span line in the disc plane, rad.
        length: blade length, m (> 0).
        chord_root: chord at the root, m (> 0).
        chord_tip: chord at the tip, m (> 0).
        sweep: sweep angle, rad, positive back, in [-pi/2, pi/2).
        coning: coning (dihedral) angle, rad, positive toward the lift side, in [-pi/2, pi/2).
        pitch: section pitch at the root, rad, nose up positive.
        twist: pitch change from root to tip, rad.
        ac_offset: forward shift of the aerodynamic-centre line along the chord, m.
        offset: shift of each blade's element line, m, shape (N, 3).
        mass: kg (> 0).
        inertia: the 3x3 inertia tensor about the centre of mass, body axes, kg m^2
            (symmetric, positive definite).
        polar: the section :class:`~jaxboom.Polar`.
        disc_area: area of the rotor disc, m^2 (the momentum-theory inflow uses it).
        hand: +1 right-handed (spins about +z), -1 left-handed; static.

    Raises:
        ValueError: a length, chord, mass or disc area that is not positive, a sweep or coning
            out of range, a non-finite value, ``hand`` not +-1, or an inertia tensor that is not
            symmetric positive definite.

    Example:
        >>> b = jb.Boomerang.from_blades(n_blades=3, length=0.25, chord=0.05, mass=0.09, tip_mass=0.005)
        >>> b.n_blades, float(b.mass)
        (3, 0.09)
        >>> print((np.diag(b.inertia) * 1e3).round(3))   # g m^2: a flat body, I_zz = I_xx + I_yy
        [1.258 1.258 2.516]
    """

    root: Float[Array, "nb 3"]
    azimuth: Float[Array, " nb"]
    length: Float[Array, " nb"]
    chord_root: Float[Array, " nb"]
    chord_tip: Float[Array, " nb"]
    sweep: Float[Array, " nb"]
    coning: Float[Array, " nb"]
    pitch: Float[Array, " nb"]
    twist: Float[Array, " nb"]
    ac_offset: Float[Array, " nb"]
    offset: Float[Array, "nb 3"]
    mass: Float[Array, ""]
    inertia: Float[Array, "3 3"]
    polar: Polar
    disc_area: Float[Array, ""]
    hand: int = eqx.field(static=True, default=1)

    def __check_init__(self):
        if self.hand not in (1, -1):
            raise ValueError(f"Boomerang.hand must be +1 (right-handed) or -1 (left-handed), got {self.hand!r}")
        for name in ("length", "chord_root", "chord_tip"):
            check_field("Boomerang", name, getattr(self, name), lo=0.0)
        check_field("Boomerang", "mass", self.mass, lo=0.0)
        check_field("Boomerang", "disc_area", self.disc_area, lo=0.0)
        for name in ("root", "azimuth", "sweep", "coning", "pitch", "twist", "ac_offset", "offset"):
            check_field("Boomerang", name, getattr(self, name))
        for name in ("sweep", "coning"):
            check_field("Boomerang", name, getattr(self, name), lo=-math.pi / 2, hi=math.pi / 2, hi_open=True)
        _check_inertia(self.inertia)

    @property
    def n_blades(self) -> int:
        """N, the number of blades."""
        return self.azimuth.shape[0]

    @classmethod
    def from_blades(
        cls,
        *,
        n_blades: int,
        length,
        chord,
        mass: float,
        folding_angle=None,
        azimuth=None,
        root=None,
        chord_tip=None,
        sweep=0.0,
        coning=0.0,
        pitch=0.0,
        twist=0.0,
        ac_offset=0.0,
        offset=None,
        tip_mass=0.0,
        inertia=None,
        polar: Polar | None = None,
        disc_area=None,
        hand: int = 1,
        centre: bool = True,
    ) -> Boomerang:
        """A boomerang from its planform; angles in **degrees** here, lengths in metres.

        Blade k points at ``azimuth[k]`` (default: ``k * folding_angle``, and the folding angle
        defaults to 360 / N). ``root`` (N, 3) is where each blade starts (default the centre).
        Mass properties, unless ``inertia`` is given: the blades share ``mass - N tip_mass``
        in proportion to their area, each a thin plate (chord-weighted strip along its span
        line), and each tip carries a point mass ``tip_mass`` (kg). With ``centre=True``
        everything is then shifted so that the body origin is the centre of mass.
        ``disc_area`` defaults to pi R^2, R the largest element radius.

        Args:
            n_blades: N (>= 1).
            length: blade length, m (one value, or one per blade).
            chord: root chord, m (per blade or one value).
            mass: total mass, kg, tip weights included.
            folding_angle: angle between consecutive blades, deg (default 360 / N).
            azimuth: blade directions, deg (default ``k * folding_angle``).
            root: blade roots, m, shape (N, 3) (default the centre).
            chord_tip: tip chord, m (default ``chord``: untapered).
            sweep: deg, positive back.
            coning: deg, positive toward the lift side.
            pitch: deg, nose up positive.
            twist: deg, pitch change from root to tip.
            ac_offset: m, forward shift of the aerodynamic-centre line along the chord.
            offset: m, shape (N, 3), shift of each element line.
            tip_mass: point mass at each blade tip, kg (``N tip_mass < mass``).
            inertia: the 3x3 tensor about the centre of mass, kg m^2; ``None``: from the planform.
            polar: the section polar (default :func:`~jaxboom.naca0012`).
            disc_area: m^2 (default pi R^2).
            hand: +1 right-handed, -1 left-handed.
            centre: shift the body origin to the centre of mass.

        Returns:
            Boomerang: angles stored in radians.

        Raises:
            ValueError: ``n_blades < 1``, a per-blade value of the wrong length, tip weights
                that weigh as much as the whole, or a field out of range (see the class).

        Example:
            >>> b = jb.Boomerang.from_blades(n_blades=3, length=0.25, chord=0.05, mass=0.09, tip_mass=0.005)
            >>> print(np.degrees(b.azimuth))
            [  0. 120. 240.]
            >>> round(float(b.radius()), 3)   # m
            0.25
        """
        n = check_count("Boomerang", "n_blades", n_blades, lo=1)
        rad = math.pi / 180
        if azimuth is None:
            if folding_angle is not None:
                check_field("Boomerang", "folding_angle", folding_angle)
            fold = 360.0 / n if folding_angle is None else folding_angle
            azimuth = np.arange(n) * np.asarray(fold, float)
        f = lambda v, name: _blades(v, n, name)
        b = dict(
            azimuth=f(azimuth, "azimuth") * rad,
            length=f(length, "length"),
            chord_root=f(chord, "chord"),
            chord_tip=f(chord if chord_tip is None else chord_tip, "chord_tip"),
            sweep=f(sweep, "sweep") * rad,
            coning=f(coning, "coning") * rad,
            pitch=f(pitch, "pitch") * rad,
            twist=f(twist, "twist") * rad,
            ac_offset=f(ac_offset, "ac_offset"),
        )
        for name, v in (("root", root), ("offset", offset)):
            if v is None:
                b[name] = jnp.zeros((n, 3))
                continue
            a = jnp.asarray(real_array("Boomerang", name, v) if is_concrete(v) else v, float)
            if a.size != 3 * n:
                raise ValueError(f"Boomerang.{name}: expected {n} points (shape ({n}, 3)), got shape {a.shape}")
            b[name] = a.reshape(n, 3)
        check_field("Boomerang", "mass", mass, lo=0.0)
        if disc_area is not None:
            check_field("Boomerang", "disc_area", disc_area, lo=0.0)
        check_field("Boomerang", "tip_mass", tip_mass, lo=0.0, lo_open=False)
        polar = naca0012() if polar is None else polar
        proto = cls(
            **b,
            mass=jnp.asarray(mass, jnp.result_type(float)),
            inertia=jnp.eye(3),
            polar=polar,
            disc_area=jnp.asarray(1.0),
            hand=hand,
        )
        if inertia is None:
            if is_concrete(tip_mass) and is_concrete(mass) and n * float(tip_mass) >= float(mass):
                raise ValueError(f"Boomerang: the tip weights ({n} x {tip_mass} kg) must weigh less than the mass")
            cg, I = proto.mass_properties(tip_mass)
        else:
            _check_inertia(inertia)
            cg, I = jnp.zeros(3), jnp.asarray(inertia, jnp.result_type(float))
        if centre:
            proto = eqx.tree_at(lambda m: m.root, proto, proto.root - cg)
        if disc_area is None:
            el = proto.elements(16, "gauss")
            tips = proto.root + proto.offset + proto.length[:, None] * el.span_dir[:, -1, :]
            R = jnp.max(jnp.hypot(tips[:, 0], tips[:, 1]))
            disc_area = math.pi * R * R
        return eqx.tree_at(
            lambda m: (m.inertia, m.disc_area), proto, (I, jnp.asarray(disc_area, jnp.result_type(float)))
        )

    def mass_properties(self, tip_mass=0.0, n: int = 64):
        """(centre of mass (3,), inertia about it (3, 3)) of thin blades plus point tip weights.

        The blades' mass ``mass - N tip_mass`` is spread over their area: the mass per unit
        span is proportional to the chord, and each element adds the in-plane chordwise extent
        of its strip (c^2 / 12 about its own centre). The plate is thin (no thickness term).

        Args:
            tip_mass: point mass at each blade tip, kg.
            n: Gauss points per blade.

        Returns:
            tuple: the centre of mass (3,), m, and the inertia tensor about it (3, 3), kg m^2,
            in body axes.
        """
        el = self.elements(n, "gauss")
        # the planform (reference line, without the ac shift) carries the mass
        p = el.pos + self.ac_offset[:, None, None] * el.chord_dir
        dm_shape = el.chord * el.weight
        m_blades = self.mass - self.n_blades * tip_mass
        dm = m_blades * dm_shape / jnp.sum(dm_shape)
        tips = self.root + self.offset + self.length[:, None] * el.span_dir[:, -1, :]
        # the tip point of the coned line (span_dir at the last Gauss point is the line direction)
        tm = jnp.full((self.n_blades,), tip_mass)
        cg = (jnp.einsum("bn,bnk->k", dm, p) + jnp.einsum("b,bk->k", tm, tips)) / self.mass
        eye = jnp.eye(3)

        def second(mw, r):
            r2 = jnp.sum(r * r, axis=-1)
            return jnp.sum(
                mw[..., None, None] * (r2[..., None, None] * eye - r[..., :, None] * r[..., None, :]),
                axis=tuple(range(mw.ndim)),
            )

        r = p - cg
        I = second(dm, r) + second(tm, tips - cg)
        cdir = el.chord_dir
        I = I + jnp.sum(
            (dm * el.chord**2 / 12)[..., None, None] * (eye - cdir[..., :, None] * cdir[..., None, :]), axis=(0, 1)
        )
        return cg, I

    def elements(self, n: int, rule: str = "gauss") -> Elements:
        """The blade elements for ``n`` points per blade (``rule``: "gauss" or "trapezoid", n intervals).

        Args:
            n: points per blade (intervals for ``"trapezoid"``, which has n + 1 points).
            rule: ``"gauss"`` (Gauss-Legendre) or ``"trapezoid"``.

        Returns:
            Elements: positions, section frames, chords and quadrature weights, arrays of
            shape (N, n) or (N, n, 3).

        Raises:
            ValueError: an unknown rule.
        """
        xs, ws = _rule(int(n), rule)
        x = jnp.asarray(xs)[None, :]
        h = self.hand
        ca, sa = jnp.cos(self.azimuth)[:, None], jnp.sin(self.azimuth)[:, None]
        zero = jnp.zeros_like(ca)
        L0 = jnp.stack([ca, sa, zero], -1)  # (nb, 1, 3)
        c0 = h * jnp.stack([sa, -ca, zero], -1)
        ez = jnp.stack([zero, zero, zero + 1.0], -1)
        cs, ss = jnp.cos(self.sweep)[:, None, None], jnp.sin(self.sweep)[:, None, None]
        c = cs * c0 + ss * L0
        e = cs * L0 - ss * c0
        cb, sb = jnp.cos(self.coning)[:, None, None], jnp.sin(self.coning)[:, None, None]
        e1 = cb * e + sb * ez
        nrm = -sb * e + cb * ez
        # the span line, coned with the section (its component along e turns, along c stays)
        Lc = cs * e1 + ss * c
        p = (self.pitch[:, None] + self.twist[:, None] * x)[..., None]
        cp, sp = jnp.cos(p), jnp.sin(p)
        c1 = cp * c - sp * nrm
        n1 = sp * c + cp * nrm
        r = self.length[:, None] * x  # (nb, n)
        pos = self.root[:, None, :] + self.offset[:, None, :] + r[..., None] * Lc - self.ac_offset[:, None, None] * c1
        chord = self.chord_root[:, None] + (self.chord_tip - self.chord_root)[:, None] * x
        nb = self.n_blades
        shape = (nb, x.shape[1], 3)
        return Elements(
            pos=pos,
            chord_dir=jnp.broadcast_to(c1, shape),
            span_dir=jnp.broadcast_to(Lc, shape),
            normal=jnp.broadcast_to(n1, shape),
            chord=chord,
            weight=self.length[:, None] * jnp.asarray(ws)[None, :],
            x=jnp.broadcast_to(x, (nb, x.shape[1])),
            blade_dir=jnp.concatenate([ca, sa], axis=-1),
        )

    def mirror(self) -> Boomerang:
        """The mirror image (body y -> -y): a left-handed boomerang from a right-handed one.

        Returns:
            Boomerang: with ``hand`` negated and the geometry and inertia reflected.
        """
        flip = jnp.asarray([1.0, -1.0, 1.0])
        I = self.inertia * flip[:, None] * flip[None, :]
        return Boomerang(
            root=self.root * flip,
            azimuth=-self.azimuth,
            length=self.length,
            chord_root=self.chord_root,
            chord_tip=self.chord_tip,
            sweep=self.sweep,
            coning=self.coning,
            pitch=self.pitch,
            twist=self.twist,
            ac_offset=self.ac_offset,
            offset=self.offset * flip,
            mass=self.mass,
            inertia=I,
            polar=self.polar,
            disc_area=self.disc_area,
            hand=-self.hand,
        )

    def radius(self) -> Array:
        """The largest distance of a blade tip from the spin axis (m).

        Returns:
            Array: a scalar, m.
        """
        el = self.elements(4, "trapezoid")
        tip = el.pos[:, -1, :]
        return jnp.max(jnp.hypot(tip[:, 0], tip[:, 1]))
