"""The general blade-element model: geometry, polars, inflow, rigid body and physics checks."""

import dataclasses
import math
import tomllib

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
from jaxboom._body import BodyState, Throw, initial_state, rotation
from jaxboom.models import BladeElement

jax.config.update("jax_enable_x64", True)

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def cross():
    """A uniform four-blade cross (geometry-computed inertia), coning and pitch."""
    return jb.Boomerang.from_blades(n_blades=4, length=0.25, chord=0.05, mass=0.12, coning=3.0, pitch=2.0)


def _random_states(n, scale_v=25.0, scale_w=70.0):
    vb = RNG.normal(size=(n, 3)) * scale_v / math.sqrt(3)
    w = RNG.normal(size=(n, 3)) * np.array([3.0, 3.0, scale_w])
    return jnp.asarray(vb), jnp.asarray(w)


# -- geometry and data ------------------------------------------------------------------------


def test_uniform_cross_mass_properties_are_the_thin_plate_formulas():
    m, l, c = 0.12, 0.25, 0.05
    b = jb.Boomerang.from_blades(n_blades=4, length=l, chord=c, mass=m)
    cg, I = b.mass_properties()
    np.testing.assert_allclose(cg, 0.0, atol=1e-15)
    Izz = m * l * l / 3 + m * c * c / 12  # rods along the span + the strips' chordwise extent
    np.testing.assert_allclose(np.diag(I), [Izz / 2, Izz / 2, Izz], rtol=1e-12)
    np.testing.assert_allclose(I - np.diag(np.diag(I)), 0.0, atol=1e-15)


def test_tip_weights_and_a_v_move_the_centre_of_mass():
    v = jb.Boomerang.from_blades(n_blades=2, length=0.3, chord=0.05, mass=0.1, azimuth=[120.0, 240.0])
    # the CG of a V is on its bisector: the blades were shifted so that the origin is the CG
    cg, I = v.mass_properties()
    np.testing.assert_allclose(cg, 0.0, atol=1e-14)
    np.testing.assert_allclose(v.root[0], [0.075, 0.0, 0.0], atol=1e-12)  # 0.15 cos(60 deg)
    assert abs(float(I[0, 0]) - float(I[1, 1])) > 0.05 * float(I[1, 1])  # not axisymmetric
    w = jb.Boomerang.from_blades(n_blades=3, length=0.25, chord=0.05, mass=0.09, tip_mass=0.01)
    u = jb.Boomerang.from_blades(n_blades=3, length=0.25, chord=0.05, mass=0.09)
    assert float(w.inertia[2, 2]) > float(u.inertia[2, 2]) * 1.3


def test_bad_geometry_and_polars_are_refused():
    with pytest.raises(ValueError, match="length"):
        jb.Boomerang.from_blades(n_blades=3, length=-0.2, chord=0.05, mass=0.1)
    with pytest.raises(ValueError, match="tip weights"):
        jb.Boomerang.from_blades(n_blades=3, length=0.2, chord=0.05, mass=0.03, tip_mass=0.01)
    with pytest.raises(ValueError, match="positive definite"):
        jb.Boomerang.from_blades(n_blades=3, length=0.2, chord=0.05, mass=0.1, inertia=np.diag([1e-3, -1e-3, 3e-3]))
    with pytest.warns(UserWarning, match="no real body"):
        jb.Boomerang.from_blades(n_blades=3, length=0.2, chord=0.05, mass=0.1, inertia=np.diag([1e-3, 1e-3, 3e-3]))
    a = jnp.linspace(-1.0, 1.0, 5)
    with pytest.raises(ValueError, match="full circle"):
        jb.Polar(a, a, a, a, a, a)
    with pytest.raises(ValueError, match="inflow"):
        BladeElement(jb.Boomerang.from_blades(n_blades=3, length=0.2, chord=0.05, mass=0.1), inflow="upwash")


def test_polar_is_the_table_interpolated():
    p = jb.naca0012()
    data = np.loadtxt(jb._polar.DATA / "polars" / "naca0012_re50k_cl.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(p(jnp.radians(data[:, 0]))[0], data[:, 1], atol=1e-12)
    mid = 0.5 * (data[3:5, 0].sum())
    want = 0.5 * (data[3, 1] + data[4, 1])
    assert float(p(jnp.radians(mid))[0]) == pytest.approx(want, rel=1e-9)


@eqx.filter_jit
def _polar_derivatives(polar, a):
    """(values, first, second derivatives) of (cl, cd, cm) at the angles a (any shape): (..., 3)."""
    f = lambda s: jnp.stack(polar(s))
    g = lambda s: (f(s), jax.jacfwd(f)(s), jax.jacfwd(jax.jacfwd(f))(s))
    return jax.vmap(g)(a.reshape(-1)) if a.ndim == 1 else jax.vmap(jax.vmap(g))(a)


def test_loop_free_polar_lookup_is_jnp_interp():
    """The polar's table lookup (comparisons with every node, no search loop) gives jnp.interp's
    values (to rounding) and slopes: at random angles, at every table point, and beyond the ends."""
    from jaxboom._polar import _interval, _linear_interp

    p = jb.naca0012()
    rng = np.random.default_rng(11)  # its own stream: the module's RNG feeds the tests below
    for x, y in ((p.alpha_cl, p.cl), (p.alpha_cd, p.cd), (p.alpha_cm, p.cm)):
        a = jnp.concatenate([jnp.asarray(rng.uniform(-math.pi, math.pi, 200)), x, jnp.array([-4.0, 4.0])])
        np.testing.assert_allclose(_linear_interp(a, x, y), jnp.interp(a, x, y), rtol=1e-13, atol=1e-15)
        i = jnp.clip(jnp.searchsorted(x, a, side="right") - 1, 0, x.shape[0] - 2)
        np.testing.assert_array_equal(_interval(x, a), i)
        inside = a[:200]  # away from the nodes, where the slope is one-sided
        d_ours = jax.vmap(jax.grad(lambda s, x=x, y=y: _linear_interp(s, x, y)))(inside)
        d_jnp = jax.vmap(jax.grad(lambda s, x=x, y=y: jnp.interp(s, x, y)))(inside)
        np.testing.assert_allclose(d_ours, d_jnp, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(_interval(p.alpha_cd, jnp.zeros((2, 3))).shape, (2, 3))


def test_smooth_polar_is_c2_periodic_and_through_the_table():
    lin, smo = jb.naca0012(), jb.naca0012(interpolation="smooth")
    assert jb.naca0012().scaled(cl=1.1).interpolation == "linear"
    assert smo.scaled(cl=1.1).interpolation == "smooth" and lin.with_interpolation("smooth").interpolation == "smooth"
    e = 1e-8
    names = ("cl", "cd", "cm")
    nodes = [np.asarray(getattr(smo, "alpha_" + n)) for n in names]
    ends = np.array([-np.pi + 1e-12, np.pi - 1e-12])
    a = np.concatenate([*nodes, ends])
    at = jnp.asarray(np.stack([a, a - e, a + e]))  # one shape: one compilation per polar
    (v, d1, d2), (_, g1, _) = _polar_derivatives(smo, at), _polar_derivatives(lin, at)
    start = np.cumsum([0] + [len(x) for x in nodes])
    for k, name in enumerate(names):
        sl = slice(start[k], start[k + 1])
        inner = slice(start[k] + 1, start[k + 1] - 1)
        np.testing.assert_allclose(v[0, sl, k], np.asarray(getattr(smo, name)), atol=1e-14)  # through every point
        scale = float(jnp.max(jnp.abs(d2[0, inner, k]))) + 1.0
        # first and second derivatives continuous at every table point (jumps of order e times
        # the third derivative) ...
        assert float(jnp.max(jnp.abs(d1[1, inner, k] - d1[2, inner, k]))) < 1e-5 * scale
        assert float(jnp.max(jnp.abs(d2[1, inner, k] - d2[2, inner, k]))) < 1e-2 * scale
        # ... and across +-180 deg, one angle
        assert float(d1[0, -2, k]) == pytest.approx(float(d1[0, -1, k]), rel=1e-6, abs=1e-9)
        assert float(d2[0, -2, k]) == pytest.approx(float(d2[0, -1, k]), rel=1e-5, abs=1e-6)
        # linear interpolation's slope jumps at the table points: what the smooth one removes
        assert float(jnp.max(jnp.abs(g1[1, inner, k] - g1[2, inner, k]))) > 0.1
    # a smooth function tabulated finely is reproduced between the points to O(h^3) or better
    a = np.linspace(-np.pi, np.pi, 73)
    tab = jb.Polar(a, np.sin(2 * a), a, 1.1 - np.cos(a), a, 0.1 * np.sin(a) ** 2, interpolation="smooth")
    q = jnp.linspace(-np.pi, np.pi, 1001)
    cl, cd, cm = tab(q)
    h = a[1] - a[0]
    assert float(jnp.max(jnp.abs(cl - jnp.sin(2 * q)))) < 8 * h**3
    assert float(jnp.max(jnp.abs(cd - (1.1 - jnp.cos(q))))) < h**3


# -- aerodynamics -----------------------------------------------------------------------------


def test_induced_velocity_solves_the_momentum_equation(cross):
    m = BladeElement(cross, inflow="momentum", kx=0.0)
    vb, w = _random_states(64)
    vb = vb.at[:, 2].mul(0.2)  # near edgewise flight, where boomerangs fly
    vbt, wt = tuple(vb.T), tuple(w.T)
    v = m.inflow_velocity(vbt, wt)
    F, _ = m._element_loads(cross.elements(m.n_elements, m.quadrature), vbt, wt, v)
    D = jnp.sqrt(vb[:, 0] ** 2 + vb[:, 1] ** 2 + (-vb[:, 2] - v) ** 2)
    resid = 2 * m.rho * cross.disc_area * v * D - F[2]
    assert float(jnp.max(jnp.abs(resid) / (jnp.abs(F[2]) + 1e-3))) < 1e-5
    assert np.all(np.asarray(v * F[2]) >= 0)  # momentum theory: v has the sign of the thrust


def test_induced_velocity_solves_the_momentum_equation_in_a_descent():
    """Regression: plain Newton/secant steps on G overshot where the momentum term is not
    monotone, in a descent through the disc (a boomerang hovering down). On this state of a
    `vee` neighbour's hover-in (coarse quadrature; air 1.91 m/s up through the disc, 0.07 m/s
    in plane) 5 steps left v = 7.06 m/s, a thrust residual of 28 N, and the implicit-function
    tangent there (dG/dv ~ 0 at a point that is no root) was 1e12 in the loads' Jacobian. The
    root is unique: v = 2.1257 m/s. Also 512 random slow states, descending or climbing.
    (The `vee` of that day, rebuilt from its geometry: the preset has changed since.)"""
    from jaxboom._cases import model_builder

    old_vee = dict(  # jaxboom/data/cases/vee.toml of 2026-12-20 to 2026-12-22
        mass=0.1272, blade_length=0.3408, chord=0.0502, chord_tip=0.0488, folding_angle=118.30,
        sweep=0.0, coning=-2.699, pitch=0.665, twist=-1.726, ac_offset=0.0,
        cl_scale=1.23, cd_scale=1.03, cm_scale=1.0,
    )  # fmt: skip
    model = model_builder(jb.load_case("vee", n_elements=4, inflow_iterations=2))[1](old_vee)
    b = model.boomerang
    vb = (0.07089622585760562, -0.0037357939450970434, -1.9145161532949362)
    w = (-7.36361298, -0.29295264, 67.89706193)
    el = b.elements(model.n_elements, model.quadrature)
    rs = 2 * model.rho * b.disc_area

    @eqx.filter_jit  # one compilation per model and shape, not one per eager operation
    def resid(m, vb_, w_):
        v = m.inflow_velocity(vb_, w_)
        T = m._element_loads(el, vb_, w_, v)[0][2]
        D = jnp.sqrt(vb_[0] ** 2 + vb_[1] ** 2 + (-vb_[2] - v) ** 2)
        return v, jnp.abs(rs * v * D - T) / (jnp.abs(T) + 1e-3)

    vbj, wj = tuple(jnp.asarray(a) for a in vb), tuple(jnp.asarray(a) for a in w)
    for it in (2, 5):
        v, r = resid(dataclasses.replace(model, inflow_iterations=it), vbj, wj)
        assert float(v) == pytest.approx(2.125729842, rel=1e-7), it
        assert float(r) < 1e-10, it
    # the tangent of the inflow in the state: finite, and central differences agree
    d = jnp.array([0.3, -0.2, 1.0])
    v_of = jax.jit(lambda s: model.inflow_velocity(tuple(jnp.asarray(vb) + s * d), w))
    _, tan = jax.jvp(v_of, (0.0,), (1.0,))
    fd = (v_of(1e-6) - v_of(-1e-6)) / 2e-6
    assert float(tan) == pytest.approx(float(fd), rel=1e-5)
    # random slow states (hover-in), descending and climbing through the disc
    rng = np.random.default_rng(20261220)
    n = 512
    vbs = np.stack([rng.normal(0, 2.0, n), rng.normal(0, 2.0, n), rng.uniform(-6.0, 4.0, n)], -1)
    ws = np.stack([rng.normal(0, 5.0, n), rng.normal(0, 5.0, n), rng.uniform(30.0, 100.0, n)], -1)
    _, r = resid(model, tuple(jnp.asarray(vbs.T)), tuple(jnp.asarray(ws.T)))
    assert float(jnp.max(r)) < 1e-10


def test_induced_velocity_derivative_is_the_implicit_functions():
    """Regression: the tangent of the inflow came from differentiating the iterations, and so
    depended on their number with the primal already converged (a secant slope's derivative is a
    difference quotient of nearly equal loads; through a whole flight the catch point's JVP
    moved by 0.6% between 5 and 12 iterations). Now it is the implicit function theorem's: the
    same for 5 and 12 iterations, and equal to central differences of a converged solve.

    On the C2 polar, with its own random states: with the table's linear interpolation a state
    whose element sits within the difference step of a table node has a kink inside it (seen
    once in 64 states, depending on which tests drew from the module's stream before)."""
    cross = jb.Boomerang.from_blades(
        n_blades=4, length=0.25, chord=0.05, mass=0.12, coning=3.0, pitch=2.0,
        polar=jb.naca0012(interpolation="smooth"),
    )  # fmt: skip
    rng = np.random.default_rng(161)
    vb = jnp.asarray(rng.normal(size=(64, 3)) * 25.0 / math.sqrt(3))
    w = jnp.asarray(rng.normal(size=(64, 3)) * np.array([3.0, 3.0, 70.0]))
    vb = vb.at[:, 2].mul(0.2)

    @eqx.filter_jit  # compiled once per model (eagerly, each operation compiles on its own)
    def v_of(m, s):  # inflow along a direction in (vb, omega, rho)
        return BladeElement(cross, rho=m.rho + 0.05 * s, inflow_iterations=m.inflow_iterations).inflow_velocity(
            tuple((vb + s * jnp.array([1.0, -0.5, 0.3])).T), tuple((w + s * jnp.array([0.2, 0.1, 2.0])).T)
        )

    five, twelve = BladeElement(cross), BladeElement(cross, inflow_iterations=12)
    _, t5 = jax.jvp(lambda s: v_of(five, s), (0.0,), (1.0,))
    _, t12 = jax.jvp(lambda s: v_of(twelve, s), (0.0,), (1.0,))
    h = 1e-5
    fd = (v_of(twelve, h) - v_of(twelve, -h)) / (2 * h)
    np.testing.assert_allclose(np.asarray(t5), np.asarray(t12), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.asarray(t12), np.asarray(fd), rtol=1e-6, atol=1e-9)
    # and reverse mode (the custom root's tangent is linear, so it transposes)
    g = jax.grad(lambda s: jnp.sum(v_of(twelve, s)))(0.0)
    assert float(g) == pytest.approx(float(jnp.sum(t12)), rel=1e-9)


@pytest.mark.parametrize("inflow", ["none", "momentum"])
@pytest.mark.parametrize("tip_loss", ["none", "all"])
def test_aerodynamics_never_add_energy(cross, inflow, tip_loss):
    """Power of the loads <= 0 in still air, reverse flow included (no section moment, kx = 0)."""
    m = BladeElement(cross, inflow=inflow, tip_loss=tip_loss, pitching_moment=False, kx=0.0)
    vb, w = _random_states(512)
    P = m.power(tuple(vb.T), tuple(w.T))
    scale = 0.5 * m.rho * cross.disc_area * (jnp.linalg.norm(vb, axis=1) + 0.25 * jnp.abs(w[:, 2])) ** 3
    assert float(jnp.max(P / scale)) <= 1e-12
    assert float(jnp.min(P / scale)) < -1e-4  # and it does dissipate


def test_source_inflow_sign_adds_energy(cross):
    """The source's convention (velocity added along the thrust) feeds power in: documented."""
    m = BladeElement(cross, inflow="source", pitching_moment=False, kx=0.0)
    none = BladeElement(cross, inflow="none", pitching_moment=False, kx=0.0)
    vb, w = _random_states(512)
    vb = vb.at[:, 2].mul(0.2)
    P_src = np.asarray(m.power(tuple(vb.T), tuple(w.T)))
    P_none = none.power(tuple(vb.T), tuple(w.T))
    F, _, v = m.loads(tuple(vb.T), tuple(w.T))
    # NaN only where the source's equation has roots on both sides of 0 (its inflow is then
    # undefined): check each such state's residual changes sign more than once
    bad = ~np.isfinite(P_src)
    assert bad.mean() < 0.05 and np.all(np.isfinite(P_src[~bad]))
    if bad.any():
        grid = jnp.linspace(-8.0, 8.0, 801)[:, None]
        vbb, wb = vb[bad], w[bad]
        el = cross.elements(m.n_elements, m.quadrature)
        T = m._element_loads(el, tuple(jnp.broadcast_to(a, (801, a.size)) for a in vbb.T), tuple(wb.T), grid)[0][2]
        D = jnp.sqrt(vbb[:, 0] ** 2 + vbb[:, 1] ** 2 + (-vbb[:, 2] - grid) ** 2)
        G = np.asarray(2 * m.rho * cross.disc_area * grid * D - T)
        changes = np.sum(np.diff(np.sign(G), axis=0) != 0, axis=0)
        assert np.all(changes >= 3), changes
    v, F = np.asarray(v)[~bad], np.asarray(F[2])[~bad]
    # the induced velocity's own power is v_i . dF summed: +v T with the source's sign (>= 0),
    # -v T with momentum theory (<= 0): the source's inflow feeds energy in
    assert float(np.mean(v * F > 0)) > 0.95
    assert float(np.max(P_src[~bad])) > 0.0  # and in some states the aerodynamics then do net positive work
    assert float(jnp.max(P_none)) <= 0.0


def test_both_inflow_conventions_raise_the_lift_at_the_front_of_the_disc(cross):
    """The fore-aft variation (kx) of both conventions: most upward inflow at the front.

    Regression: the source's cos(lambda + psi_k) was read with lambda = +az(v_b), a pattern
    mirrored about the velocity (its extra lift sat 120 degrees from the front here) that
    landed the four-wing case 7 m short; the source's lambda is -az(v_b) (its rotation from
    body axes to the velocity-aligned frame). The two conventions then differ by the sign of
    the mean only, and the variation's moment tips the disc's front up in both.
    """
    az = math.radians(60.0)  # velocity off the body x axis, so that the two readings differ
    u = np.array([math.cos(az), math.sin(az), 0.0])
    vb = tuple(jnp.asarray(x) for x in 25.0 * np.array([math.cos(az), math.sin(az), -0.04]))
    w = (jnp.asarray(0.0), jnp.asarray(0.0), jnp.asarray(60.0))
    tip_up = np.cross(u, [0.0, 0.0, 1.0])  # a moment about this axis lifts the front of the disc
    dM = {}
    for inflow in ("momentum", "source"):
        M0, M1 = (
            np.array(BladeElement(cross, inflow=inflow, kx=kx, pitching_moment=False).loads(vb, w)[1])
            for kx in (0.0, 1.5)
        )
        dM[inflow] = (M1 - M0) @ tip_up
    assert dM["momentum"] > 0.05 and dM["source"] > 0.05  # N m (measured 0.088 and 0.106)
    assert 0.5 < dM["source"] / dM["momentum"] < 2.0  # same variation; the source's mean v is larger


# -- rigid body -------------------------------------------------------------------------------


def _vacuum(inertia):
    b = jb.Boomerang.from_blades(n_blades=3, length=0.25, chord=0.05, mass=0.1, inertia=inertia)
    return BladeElement(b, rho=0.0, g=9.81, inflow="none", n_elements=2)


def _world_L(model, st):
    R = np.array(rotation(*np.moveaxis(np.asarray(st.q), -1, 0)))  # (3, 3, n)
    Iw = np.einsum("ij,nj->ni", np.asarray(model.boomerang.inertia), np.asarray(st.omega))
    return np.einsum("ijn,nj->ni", R, Iw)


def test_vacuum_keeps_angular_momentum_and_energy_of_an_asymmetric_top():
    I = np.array([[2.0e-3, 2e-4, 0.0], [2e-4, 1.2e-3, 1e-4], [0.0, 1e-4, 3.1e-3]])
    m = _vacuum(I)
    st0 = BodyState(
        jnp.array([0.0, 0.0, 10.0]),
        jnp.array([5.0, 0.0, 3.0]),
        jnp.array([1.0, 0.1, -0.2, 0.05]) / 1.0252,
        jnp.array([3.0, -2.0, 60.0]),
    )
    ts = np.linspace(0.0, 1.0, 21)
    f = jb.fly(m, st0, 1.0, ts=ts, rtol=1e-10, atol=1e-10, stop_at_ground=False)
    L = _world_L(m, f.state)
    np.testing.assert_allclose(L, np.broadcast_to(L[0], L.shape), rtol=0, atol=1e-8 * np.linalg.norm(L[0]))
    E = 0.5 * np.einsum("ni,ij,nj->n", np.asarray(f.state.omega), I, np.asarray(f.state.omega))
    np.testing.assert_allclose(E, E[0], rtol=1e-8)
    # the centre of mass falls freely
    t = np.asarray(f.t)
    want = np.stack([5.0 * t, 0 * t, 10.0 + 3.0 * t - 0.5 * 9.81 * t * t], -1)
    np.testing.assert_allclose(np.asarray(f.position), want, atol=1e-8)


def test_spin_about_the_intermediate_axis_is_unstable():
    I = np.diag([1.0e-3, 2.0e-3, 3.0e-3])
    m = _vacuum(I)
    q0 = jnp.array([1.0, 0.0, 0.0, 0.0])
    w_mid = jnp.array([1e-3, 20.0, 1e-3])
    w_max = jnp.array([1e-3, 1e-3, 20.0])
    st = BodyState(
        jnp.zeros((2, 3)) + jnp.array([0, 0, 1.0]), jnp.zeros((2, 3)), jnp.stack([q0, q0]), jnp.stack([w_mid, w_max])
    )
    ts = np.linspace(0.0, 3.0, 301)
    f = jb.fly(
        BladeElement(m.boomerang, rho=0.0, g=0.0, inflow="none", n_elements=2),
        st,
        3.0,
        ts=ts,
        rtol=1e-9,
        atol=1e-9,
        stop_at_ground=False,
    )
    om = np.asarray(f.state.omega)
    assert om[0, :, 1].min() < -15.0  # the intermediate-axis spin flips (Dzhanibekov)
    assert om[1, :, 2].min() > 19.99  # the major-axis spin stays


@pytest.mark.slow
def test_engine_matches_diffrax_reference():
    case = jb.load_case("smartboomerang_4w", n_elements=8, quadrature="gauss")
    st0 = initial_state(case.throw, 1)
    ts = np.linspace(0.0, 0.5, 6)
    # rtol 1e-11: on the linear-interpolated (kinked) polar with the source's inflow the engine's
    # Dopri5 at 1e-10 was off by 5.0e-6 rad/s at 0.5 s, and by 1.4e-5 after a rounding-level
    # change of the inflow solve (4,551 -> 4,607 steps: the step sequence's noise); at 1e-11,
    # 1.3e-6 rad/s and 2.6e-8 m (9,563 steps)
    f = jb.fly(case.model, case.throw, 0.5, ts=ts, rtol=1e-11, atol=1e-11)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, a: case.model(t, y)),
        diffrax.Dopri8(),
        0.0,
        0.5,
        1e-4,
        st0,
        saveat=diffrax.SaveAt(ts=jnp.asarray(ts)),
        stepsize_controller=diffrax.PIDController(rtol=1e-11, atol=1e-11),
        max_steps=100_000,
    )
    np.testing.assert_allclose(np.asarray(f.position), np.asarray(sol.ys.position), rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(f.state.omega), np.asarray(sol.ys.omega), rtol=0, atol=1e-5)  # of 63 rad/s


def _landing_throws():
    """Throws from 0.6 m, aimed down, that land within 0.2 s; batched, so that lanes finish at
    different iterations (the C2 polar)."""
    case = jb.load_case("smartboomerang_4w", n_elements=4, quadrature="gauss", interpolation="smooth")
    throws = [case.throw.replace(height=0.6, elevation=e) for e in (-25.0, -10.0)]
    keys = ("speed", "spin", "layover", "disc_angle", "elevation", "direction", "height")
    return case, throws, Throw(**{k: jnp.asarray([getattr(t, k) for t in throws]) for k in keys})


def test_the_landing_step_puts_the_point_on_the_ground():
    """The landing: the engine's secant steps onto the ground stop within atol (1e-6 m at the
    default tolerances), then one Newton step along f at the last point, f carried from the
    loop's last accepted step (first same as last), must land it to rounding: with f taken at
    another point it would be off by about h |df/dt| / |f| of that. (Against diffrax's event:
    ``test_landing_point_matches_a_diffrax_event``, in the slow tail.)"""
    case, _, batch = _landing_throws()
    f = jb.fly(case.model, batch, 2.0)
    assert [int(s) for s in f.status] == [int(jb.Status.GROUND)] * 2
    assert float(jnp.max(jnp.abs(f.final.position[:, 2]))) < 1e-10


@pytest.mark.slow  # the diffrax reference's compilation of the blade-element loads: 40-45 s
def test_landing_point_matches_a_diffrax_event():
    """The landing time and point against diffrax's event with a Newton root finder at tight
    tolerances (Dopri5 at rtol 1e-10 lands 1-3e-9 s from the reference, whatever the rounding
    of the inflow solve moves in its steps), and at the default tolerances (the same compiled
    flight with ``tol_factor``) on the ground to rounding and within 1e-6 s of it."""
    import optimistix as optx

    case, throws, batch = _landing_throws()
    tight = jb.fly(case.model, batch, 2.0, rtol=1e-10, atol=1e-10)
    default = jb.fly(case.model, batch, 2.0, rtol=1e-10, atol=1e-10, tol_factor=1e4)  # the defaults, 1e-6
    for f in (tight, default):
        assert [int(s) for s in f.status] == [int(jb.Status.GROUND)] * 2
    assert float(jnp.max(jnp.abs(default.final.position[:, 2]))) < 1e-10
    ev = diffrax.Event(lambda t, y, args, **kw: y.position[2], root_finder=optx.Newton(rtol=1e-13, atol=1e-13))

    @jax.jit
    @jax.vmap
    def reference(st0):  # both throws in one compilation
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(lambda t, y, a: case.model(t, y)),
            diffrax.Dopri5(),  # (Dopri8's 13 stages each compile the loads: 4x the compilation)
            0.0,
            2.0,
            1e-4,
            st0,
            stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-12),
            event=ev,
            max_steps=100_000,
        )
        return sol.ts[-1], sol.ys.position[-1]

    t_ref, p_ref = reference(jax.tree_util.tree_map(lambda *a: jnp.stack(a), *[initial_state(t, 1) for t in throws]))
    np.testing.assert_allclose(np.asarray(tight.t_end), np.asarray(t_ref), rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(tight.final.position), np.asarray(p_ref), rtol=0, atol=1e-7)
    np.testing.assert_allclose(np.asarray(default.t_end), np.asarray(t_ref), rtol=0, atol=1e-6)


def test_a_body_flight_traces_the_derivative_twice_and_the_inflow_solve_its_loads_a_fixed_number_of_times():
    """Compile cost (each trace of the derivative is compiled again, and the blade-element loads
    with their inflow solve are most of a flight's program): a body flight traces the model's
    rates twice, for the first-step estimate and in the stage loop; the landing step reuses f
    at the last point, not a third evaluation after the loop (it used to). The inflow solve
    traces the loads five times (its first iteration with a JVP, the loop of the others, the
    loads at the root, the custom root's residual twice), whatever ``inflow_iterations``:
    its iterations used to be unrolled (9 traces at the default 5 iterations)."""
    traced = []

    class Counting(BladeElement):
        def rates(self, q, v, w, wind):
            traced.append("rates")
            return super().rates(q, v, w, wind)

        def _element_loads(self, el, vb, w, v):
            traced.append("loads")
            return super()._element_loads(el, vb, w, v)

    b = jb.Boomerang.from_blades(n_blades=2, length=0.2, chord=0.04, mass=0.08)
    for it in (2, 7):
        traced.clear()
        m = Counting(b, n_elements=3, inflow_iterations=it)
        jax.make_jaxpr(m.loads)(jnp.array([20.0, 1.0, -0.5]), jnp.array([0.5, -0.3, 70.0]))
        assert traced.count("loads") == 5, it
    traced.clear()
    flight = jb.fly(Counting(b, n_elements=3), Throw(speed=20.0, spin=10.0, layover=30.0, height=0.4), 2.0)
    assert int(flight.status) == int(jb.Status.GROUND)
    assert traced.count("rates") == 2


# -- throws, mirror, gradients ----------------------------------------------------------------


def test_throw_sets_layover_disc_angle_speed_and_spin():
    th = Throw(speed=25.0, spin=10.0, layover=15.0, disc_angle=4.83, elevation=3.0, direction=30.0, height=1.5)
    st = initial_state(th)
    R = np.array(rotation(*np.asarray(st.q)))
    n = R[:, 2]  # the body z axis (lift side) in the world
    v = np.asarray(st.velocity)
    assert math.degrees(math.asin(n[2])) == pytest.approx(15.0, abs=1e-9)
    assert math.degrees(math.asin(v @ n / np.linalg.norm(v))) == pytest.approx(4.83, abs=1e-9)
    assert np.linalg.norm(v) == pytest.approx(25.0)
    assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(30.0)
    assert math.degrees(math.asin(v[2] / 25.0)) == pytest.approx(3.0)
    assert float(st.omega[2]) == pytest.approx(2 * math.pi * 10.0)
    assert n[1] * math.cos(math.radians(30)) - n[0] * math.sin(math.radians(30)) > 0.9  # the lift side faces left
    with pytest.raises(ValueError, match="disc_angle"):
        jb.fly(
            BladeElement(jb.Boomerang.from_blades(n_blades=3, length=0.2, chord=0.05, mass=0.1)),
            th.replace(disc_angle=80.0, layover=60.0),
            1.0,
        )


@pytest.mark.slow
def test_mirror_image_flies_the_mirror_path():
    case = jb.load_case("smartboomerang_4w", n_elements=6, quadrature="gauss")
    right = case.model
    left = BladeElement(
        right.boomerang.mirror(),
        rho=right.rho,
        g=right.g,
        inflow="momentum",
        tip_loss="all",
        n_elements=6,
        quadrature="gauss",
    )
    right = BladeElement(
        right.boomerang, rho=right.rho, g=right.g, inflow="momentum", tip_loss="all", n_elements=6, quadrature="gauss"
    )
    ts = np.linspace(0.0, 1.5, 7)
    fr = jb.fly(right, case.throw, 1.5, ts=ts, rtol=1e-9, atol=1e-9)
    fl = jb.fly(left, case.throw, 1.5, ts=ts, rtol=1e-9, atol=1e-9)
    assert float(fr.position[-1, 1]) > 3.0  # the right-handed one turns left...
    mirrored = np.asarray(fl.position) * np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(mirrored, np.asarray(fr.position), atol=1e-6)  # ...and its mirror right
    np.testing.assert_allclose(np.asarray(fl.state.omega[:, 2]), -np.asarray(fr.state.omega[:, 2]), rtol=1e-7)


@pytest.mark.slow
def test_gradient_of_the_flight_matches_finite_differences():
    case = jb.load_case("smartboomerang_4w", n_elements=6, quadrature="gauss")

    def end(speed):
        return jb.fly(case.model, case.throw.replace(speed=speed), 0.4, rtol=1e-10, atol=1e-10).final.position

    g = jax.jacfwd(end)(25.0)
    # AD holds the accepted steps fixed; the difference quotient lets them move, and the jumps
    # of the step sequence make it noisy at small h (measured: 5e-4 at h = 1e-3 on jax 0.7.2,
    # 3e-3 at h = 1e-4). At h = 1e-2 the truncation error is still negligible and AD agrees to
    # 2.2e-4 (jax 0.10.2) and 1e-4 (jax 0.7.2); AD differs between the two JAX by 1.4e-4.
    h = 1e-2
    fd = (end(25.0 + h) - end(25.0 - h)) / (2 * h)
    np.testing.assert_allclose(np.asarray(g), np.asarray(fd), rtol=5e-4, atol=1e-7)


def test_case_file_errors_name_the_problem(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[boomerang]\nmass = 0.1\nn_blades = 3\nblade_length = 0.2\nchord = 0.05\nfoo = 1\n[throw]\n")
    with pytest.raises(ValueError, match="foo"):
        jb.load_case(bad)
    with pytest.raises(FileNotFoundError, match="packaged cases"):
        jb.load_case(tmp_path / "nope.toml")


def test_case_file_and_load_case_choose_the_polar_interpolation(tmp_path):
    from jaxboom._cases import model_builder

    src = (jb._polar.DATA / "cases" / "quad.toml").read_text()
    polars = (jb._polar.DATA / "polars").as_posix()
    src = src.replace('"../polars/', f'"{polars}/')
    smooth = tmp_path / "smooth.toml"
    smooth.write_text(src.replace("[polar]", '[polar]\ninterpolation = "smooth"'))
    case = jb.load_case(smooth)
    assert case.model.boomerang.polar.interpolation == "smooth"
    assert jb.load_case(smooth, interpolation="linear").model.boomerang.polar.interpolation == "linear"
    assert jb.load_case("quad").model.boomerang.polar.interpolation == "linear"
    q = jb.load_case("quad", interpolation="smooth")
    assert q.model.boomerang.polar.interpolation == "smooth"
    assert model_builder(q)[1]({}).boomerang.polar.interpolation == "smooth"  # a rebuilt model keeps it
    np.testing.assert_array_equal(q.model.boomerang.polar.cl, case.model.boomerang.polar.cl)
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace("[polar]", '[polar]\ninterpolation = "cubic"'))
    with pytest.raises(ValueError, match="interpolation"):
        jb.load_case(bad)
    only_cl = tmp_path / "only_cl.toml"
    only_cl.write_text(src.replace('cd = "', '# cd = "').replace('cm = "', '# cm = "'))
    with pytest.raises(ValueError, match="all three tables"):
        jb.load_case(only_cl)


def test_case_file_ac_offset_is_the_sources_vectors_unless_along_the_chord(tmp_path):
    """Three or more blades: ``ac_offset`` is the source's x_ac(:, k+1) = Rac(gamma (k+1)) [0, -d, 0].

    Regression: it was placed along each chord instead, which (with the inflow azimuth) landed
    the four-wing case 7 m short; ``ac_offset_along = "chord"`` keeps that reading for our own
    designs (the ``quad``).
    """
    b = jb.load_case("smartboomerang_4w").model.boomerang
    d = 0.0125
    np.testing.assert_allclose(np.asarray(b.offset), [[-d, 0, 0], [0, d, 0], [d, 0, 0], [0, -d, 0]], atol=1e-15)
    np.testing.assert_array_equal(np.asarray(b.ac_offset), 0.0)
    q = jb.load_case("quad").model.boomerang
    quad_file = tomllib.loads((jb._polar.DATA / "cases" / "quad.toml").read_text())
    np.testing.assert_array_equal(np.asarray(q.offset), 0.0)
    np.testing.assert_allclose(np.asarray(q.ac_offset), quad_file["boomerang"]["ac_offset"])
    src = (jb._polar.DATA / "cases" / "smartboomerang_4w.toml").read_text()
    src = src.replace('"../polars/', f'"{(jb._polar.DATA / "polars").as_posix()}/')
    along = tmp_path / "along.toml"
    along.write_text(src.replace("disc_area =", 'ac_offset_along = "chord"\ndisc_area ='))
    c = jb.load_case(along).model.boomerang
    np.testing.assert_array_equal(np.asarray(c.offset), 0.0)
    np.testing.assert_allclose(np.asarray(c.ac_offset), d)
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace("disc_area =", 'ac_offset_along = "span"\ndisc_area ='))
    with pytest.raises(ValueError, match="ac_offset_along"):
        jb.load_case(bad)
    two = (jb._polar.DATA / "cases" / "azuma_2w.toml").read_text()
    two = two.replace('"../polars/', f'"{(jb._polar.DATA / "polars").as_posix()}/')
    v = tmp_path / "v.toml"
    v.write_text(two.replace("disc_area =", 'ac_offset_along = "chord"\ndisc_area ='))
    with pytest.raises(ValueError, match="three or more blades"):
        jb.load_case(v)


@pytest.mark.parametrize("name", ["vee", "quad", "triblade"])
def test_body_presets_come_back(name):
    """The body presets: uniform blades, 130 g, C/(m R^2) in 0.30-0.45, back within 2 m (issue 12)."""
    case = jb.preset(name)
    b = case.model.boomerang
    I = np.asarray(b.inertia)
    R = float(b.radius())
    assert 0.07 <= float(b.mass) <= 0.13 and 0.25 <= float(jnp.max(b.length)) <= 0.35
    assert 0.30 <= I[2, 2] / (float(b.mass) * R * R) <= 0.45
    assert case.model.inflow == "momentum"
    ts = np.linspace(0.0, case.t_max, int(case.t_max * 100) + 1)
    s = jb.summarize(jb.fly(case.model, case.throw, case.t_max, ts=ts))
    assert s["catch_m"] < 2.0  # down through catch height within 2 m of the thrower
    assert 3.0 < s["t_catch_s"] < 8.0
    assert 15.0 < s["far_m"] < 30.0
    assert s["catch_speed_mps"] < min(12.0, s["release_speed_mps"])


@pytest.mark.slow
@pytest.mark.parametrize(("name", "near_min", "back_min"), [("vee", 24, 17), ("quad", 20, 9), ("triblade", 20, 9)])
def test_most_neighbours_of_the_body_presets_come_back(name, near_min, back_min):
    """Issue 12's robustness count (geometry, section scales and throw searched together,
    ``tools/find_robust.py --polar``): of the 27 throws with speed +-2 m/s, spin +-1 rev/s,
    layover +-5 degrees around the preset's own, at least 20 come down through catch height within
    2 m of the thrower (the issue's 20). Measured 2026-12-22: the ``vee`` 25, 17 of them meeting
    every preset target as well (before: 17 and 17, and 8); the ``quad`` 20 (its 20th 1.85 m out),
    9 (before: 9 and 7), 20 at 12 and 16 Gauss points and rtol 1e-8 too (``tools/neighbour_cloud.py``);
    the ``triblade`` 22, 9 (before: 1 and 1), 22 at rtol 1e-8 and 23 at 12 and 16 Gauss points.
    """
    import itertools

    case = jb.preset(name)
    th = case.throw
    d = np.array(list(itertools.product((-1, 0, 1), repeat=3)), float)
    throws = th.replace(
        speed=float(th.speed) + 2.0 * d[:, 0],
        spin=float(th.spin) + 1.0 * d[:, 1],
        layover=float(th.layover) + 5.0 * d[:, 2],
    )
    ts = np.linspace(0.0, case.t_max, int(case.t_max * 50) + 1)
    f = jb.fly(case.model, throws, case.t_max, ts=ts, lanes=27)
    back, near = [], []
    for i in range(27):
        s = jb.summarize(jax.tree_util.tree_map(lambda a, i=i: a[i], f))
        near.append(bool(np.isfinite(s["catch_m"]) and s["catch_m"] < 2.0))
        back.append(
            bool(
                np.isfinite(s["catch_m"])
                and s["catch_m"] < 2.0
                and 3.0 <= s["t_catch_s"] <= 8.0
                and 15.0 <= s["far_m"] <= 30.0
                and s["catch_speed_mps"] < min(12.0, s["release_speed_mps"])
            )
        )
    assert sum(near) >= near_min, sum(near)
    assert sum(back) >= back_min, sum(back)
    assert back[13]  # the throw itself


# -- the axisymmetric special case ------------------------------------------------------------


@pytest.mark.parametrize("n_wings", [3, 4])
def test_semi_body_strip_loads_are_its_axisymmetric_special_case(n_wings):
    """Issue 12: the general model, stripped to the paper's ingredients, gives the strip loads.

    The paper's wing (span fraction eps, pressure-centre offset e, setting angle beta, law
    cx0 + cx1 alpha^2, cy1 alpha) as a :class:`jaxboom.Boomerang`: blades from radius
    (1 - eps) l to l at azimuths gamma + 2 pi k / N, elements shifted e l ahead, the law
    tabulated on a 0.02-degree full-circle grid (the offset given in the disc plane, as the
    paper has it: ``ac_offset`` would follow the pitched chord); no inflow, tip loss, pitching moment or
    coning. At random semi-body states (u, phi, omega1, omega2, Omega3, gamma), with the body
    frame taken as the semi-body frame at that instant (velocity V0 u (0, cos phi, sin phi),
    rates (V0 / l)(omega1, omega2, Omega3)), its force and moment in units of m V0^2 / l and
    m V0^2 must equal :class:`jaxboom.models.Blade`'s (the same 8 Gauss points per wing).
    """
    from jaxboom.models import Blade

    l, c, m, V0, rho = 0.3, 0.05, 0.12, 25.0, 1.2
    eps, e, beta = 0.8, 0.04, math.radians(3.0)
    cx0, cx1, cy1 = 0.08, 1.2, 3.6
    p = jb.Params.paper().replace(eps=eps, e=e, beta=beta, cx0=cx0, cx1=cx1, cy1=cy1, mu=rho * c * l * l / m)
    # The strip model's angle is beta - atan2(v3, v2), in (beta - pi, beta + pi]; the polar's is
    # in [-pi, pi]. The paper's law is not 2 pi-periodic, so the table holds it at the strip's
    # angle: law(a + 2 pi) below a = beta - pi, with nodes 1e-9 rad either side of that jump.
    # (Tabulated on [-pi, pi] as is, the two differed by 25% at states where an element of the
    # retreating blade met the air within beta of the reverse-flow direction.)
    cut = beta - math.pi
    a = np.sort(np.concatenate([np.linspace(-math.pi, math.pi, 18001), [cut - 1e-9, cut + 1e-9]]))
    aw = np.where(a > cut, a, a + 2 * math.pi)
    polar = jb.Polar(
        jnp.asarray(a),
        jnp.asarray(cy1 * aw),
        jnp.asarray(a),
        jnp.asarray(cx0 + cx1 * aw * aw),
        jnp.asarray(a),
        jnp.zeros_like(jnp.asarray(a)),
    )
    strip = Blade(n_wings=n_wings, n_span=8)
    for _ in range(6):
        u, phi = RNG.uniform(0.3, 1.2), RNG.uniform(-0.5, 0.5)
        w1, w2, W3, g = RNG.normal(0, 0.05), RNG.normal(0, 0.05), RNG.uniform(0.5, 1.5), RNG.uniform(0, 2 * math.pi)
        az = math.degrees(g) + np.arange(n_wings) * 360.0 / n_wings
        cz, sz = np.cos(np.radians(az)), np.sin(np.radians(az))
        root = (1 - eps) * l * np.stack([cz, sz, 0 * az], -1)
        ahead = e * l * np.stack([-sz, cz, 0 * az], -1)  # in the disc plane (ac_offset follows the pitched chord)
        boom = jb.Boomerang.from_blades(
            n_blades=n_wings,
            length=eps * l,
            chord=c,
            mass=m,
            azimuth=az,
            root=root,
            offset=ahead,
            pitch=math.degrees(beta),
            polar=polar,
            centre=False,
        )
        model = BladeElement(
            boom, rho=rho, inflow="none", tip_loss="none", pitching_moment=False, n_elements=8, quadrature="gauss"
        )
        F, M, _ = model.loads(
            (0.0, V0 * u * math.cos(phi), V0 * u * math.sin(phi)), (V0 / l * w1, V0 / l * w2, V0 / l * W3)
        )
        ref = strip.loads(p, u, phi, w1, w2, W3, g)
        got = np.array([*F, *M]) / np.array([m * V0**2 / l] * 3 + [m * V0**2] * 3)
        want = np.array(ref)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6 * np.abs(want).max())


def test_unreachable_disc_angle_saturates_with_finite_derivatives():
    """Bug fixed for aim: a disc angle no yaw reaches gave NaN derivatives (clip under a sqrt).

    Traced throws (inside a solver) cannot be refused, so the yaw saturates at 90 degrees: the
    state is that of the nearest reachable disc angle, and its derivatives are finite.
    """
    th = Throw(speed=25.0, spin=10.0, layover=66.9, disc_angle=-22.2, elevation=2.4)  # |sin yaw| = 1.06
    with pytest.raises(ValueError, match="disc orientation"):
        jb.fly(BladeElement(jb.Boomerang.from_blades(n_blades=3, length=0.2, chord=0.05, mass=0.1)), th, 0.1)

    def q_of(layover):
        return initial_state(th.replace(layover=layover), 1).q

    assert np.all(np.isfinite(np.asarray(jax.jacfwd(q_of)(66.9))))
    st = initial_state(th, 1)
    n = np.array(rotation(*np.asarray(st.q)))[:, 2]
    v = np.asarray(st.velocity)
    got = math.degrees(math.asin(v @ n / np.linalg.norm(v)))
    el, lay = math.radians(2.4), math.radians(66.9)
    nearest = math.degrees(math.asin(math.sin(el) * math.sin(lay) - math.cos(el) * math.cos(lay)))
    assert got == pytest.approx(nearest, abs=1e-9)  # yaw at -90 degrees: the nearest reachable
    assert math.degrees(math.asin(n[2])) == pytest.approx(66.9, abs=1e-9)  # the layover is kept
