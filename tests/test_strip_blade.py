"""The higher-fidelity models: exact strip quadrature and the unaveraged blade model.

- quadrature convergence of ``Strip`` (the defaults are converged for the paper's flight);
- closed form minus strip shrinks like delta^3 (odd loads) and delta^4 (even loads); the
  printed dOmega3 does not shrink at all;
- N wings: exact N/4 scaling of the averaged loads; blade loads average to strip loads and
  fluctuate only in harmonics that are multiples of N;
- strip and blade flights agree over the first loop within a stated bound, and the bound
  falls steeply with the spin (averaging error);
- with the bounded law and reverse flow, strip and blade stay finite and agree;
- coefficient laws: limits, tabulated polars, gradients with respect to their coefficients.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
from jaxboom.models import (
    Averaged,
    Blade,
    BoundedLaw,
    PaperLaw,
    Strip,
    TabulatedPolar,
    averaged,
    printed,
)

NAMES = ("f_xi", "f_eta", "f_zeta", "m_xi", "m_eta", "m_zeta")
ODD = ("f_zeta", "m_xi", "m_eta")
PAPER = jb.Params.paper()

# States met along the paper's averaged flight (launch, mid-flight, late, slow and nearly reverse flow).
FLIGHT_POINTS = [
    (1.0, 0.0, 0.0, 0.0, 1.5),
    (0.61, 0.054, 0.004, -0.003, 1.0),
    (0.25, 0.059, -0.002, 0.001, 0.45),
    (0.134, 0.058, 0.001, 0.002, 0.26),
]


def _arr(L):
    return np.array([float(x) for x in L])


@pytest.mark.parametrize("point", FLIGHT_POINTS)
def test_quadrature_convergence(point):
    ref = _arr(Strip(n_span=16, n_gamma=256).loads(PAPER, *point))
    default = _arr(Strip().loads(PAPER, *point))
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(default - ref)) < 1e-10 * scale
    # the study is not trivial: coarse rules are visibly off (except at launch, phi = omega = 0,
    # where v3 = 0 and the integrand is a polynomial in cos(gamma) that few points integrate exactly)
    if not any(point[1:4]):
        return
    coarse_g = _arr(Strip(n_span=16, n_gamma=6).loads(PAPER, *point))
    coarse_x = _arr(Strip(n_span=1, n_gamma=256).loads(PAPER, *point))
    assert np.max(np.abs(coarse_g - ref)) > 1e-7 * scale
    assert np.max(np.abs(coarse_x - ref)) > 1e-4 * scale


@pytest.mark.parametrize("seed", [0, 1])
def test_closed_form_minus_strip_orders(seed):
    rng = np.random.default_rng(seed)
    base = np.array([rng.uniform(0.5, 1.0), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)])
    S = Strip(n_span=16, n_gamma=64)
    errs = []
    deltas = (0.08, 0.04, 0.02)
    for d in deltas:
        beta, phi, w1, w2 = d * base
        P = PAPER.replace(beta=beta)
        errs.append(np.abs(_arr(averaged.loads(P, 1.0, phi, w1, w2, 1.5)) - _arr(S.loads(P, 1.0, phi, w1, w2, 1.5))))
    errs = np.array(errs)
    rates = np.log2(errs[:-1] / errs[1:])
    for j, name in enumerate(NAMES):
        want = 3 if name in ODD else 4
        assert np.all(np.abs(rates[:, j] - want) < 0.35), (name, rates[:, j])


def test_printed_dOmega3_error_does_not_shrink():
    S = Strip(n_span=16, n_gamma=64)
    gaps = []
    for d in (0.08, 0.04, 0.02):
        P = PAPER.replace(beta=0.034 * d / 0.08)
        st = jb.State.from_euler(u=1.0, phi=0.5 * d, omega1=0.1 * d, omega2=-0.1 * d, Omega3=1.5, X1=1.0)
        exact = PAPER.chi * float(S.loads(P, 1.0, st.phi, st.omega1, st.omega2, 1.5).m_zeta) / PAPER.J
        gaps.append(abs(float(printed.rhs(0.0, st, P).Omega3) - exact))
        assert abs(float(averaged.rhs(0.0, st, P).Omega3) - exact) < 1e-3 * abs(exact)
    # O(1) gap: the missing spin drag (mu chi / 2J) cx0 E4 Omega3^2 = 5.65e-4 at Omega3 = 1.5;
    # what is left above it is O(delta^2) (cx1 beta^2 spin drag, the garbled u beta omega1 term)
    const = 0.1 * 1.7 / 4 * 0.01 * 0.5904 * 2.25
    excess = np.array(gaps) - const
    assert np.all(excess > 0)
    assert np.all((3.5 < excess[:-1] / excess[1:]) & (excess[:-1] / excess[1:] < 4.5)), excess
    assert gaps[-1] == pytest.approx(const, rel=0.03)


@pytest.mark.parametrize("n", [3, 5, 6])
def test_n_wings_scaling(n):
    pt = (0.8, 0.03, 0.004, -0.002, 1.4)
    np.testing.assert_allclose(_arr(Averaged(n_wings=n).loads(PAPER, *pt)), n / 4 * _arr(averaged.loads(PAPER, *pt)))
    np.testing.assert_allclose(
        _arr(Strip(n_wings=n).loads(PAPER, *pt)), n / 4 * _arr(Strip().loads(PAPER, *pt)), rtol=1e-13
    )


@pytest.mark.parametrize("n", [3, 4, 5])
def test_blade_loads_average_to_strip_and_keep_only_multiples_of_n(n):
    pt = (0.9, 0.04, 0.005, -0.003, 1.4)
    m = 120  # divisible by 3, 4, 5
    g = 2 * math.pi * np.arange(m) / m
    B = Blade(n_wings=n)
    inst = np.array(jax.vmap(lambda gg: jnp.stack(list(B.loads(PAPER, *pt, gg))))(jnp.asarray(g)))  # (m, 6)
    strip = _arr(Strip(n_wings=n, n_gamma=m).loads(PAPER, *pt))
    np.testing.assert_allclose(inst.mean(axis=0), strip, rtol=1e-12, atol=1e-16)
    spec = np.abs(np.fft.rfft(inst, axis=0)) / m
    harmonics = np.arange(spec.shape[0])
    not_multiple = (harmonics % n) != 0
    assert np.max(spec[not_multiple]) < 1e-14 * np.max(spec)
    assert np.max(spec[n]) > 1e-8 * np.max(spec)  # the N-th harmonic is really there


# --- flights ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def first_loop():
    """Strip and blade from the paper's initial state over the first loop (tau <= 2400)."""
    s0 = jb.State.paper()
    ts = jnp.linspace(0.0, 2400.0, 241)
    kw = dict(ts=ts, rtol=1e-10, atol=1e-12, max_steps=10**6)
    return (
        jb.simulate(PAPER, s0, 2400.0, model="strip", **kw),
        jb.simulate(PAPER, s0, 2400.0, model="blade", **kw),
        jb.simulate(PAPER, s0, 2400.0, model="averaged", **kw),
    )


def test_strip_and_blade_agree_over_first_loop(first_loop):
    """Bound: 1e-4 l in position over tau <= 2400 (measured 3e-5), i.e. 1e-7 of the loop size.

    The averaged loads differ from the instantaneous ones by their 4th and higher gamma
    harmonics only (4 wings), which are small (about (u / (Omega3 x1))^4 relative) and fast
    (frequency 4 Omega3), so their effect on the slow motion is of order their amplitude times
    the precession rate over the spin rate.
    """
    s, b, a = first_loop
    assert int(s.status) == int(b.status) == jb.Status.COMPLETED
    d_sb = np.linalg.norm(np.asarray(s.position - b.position), axis=-1)
    d_sa = np.linalg.norm(np.asarray(s.position - a.position), axis=-1)
    assert d_sb.max() < 1e-4
    # the closed form's truncation error (delta^3) is far larger than the averaging error
    assert d_sa.max() > 1e3 * d_sb.max()
    np.testing.assert_allclose(np.asarray(s.state.Omega3), np.asarray(b.state.Omega3), atol=1e-7)


def test_averaging_error_falls_with_spin():
    """Blade minus strip over tau <= 300 for launch spins 1.5, 3 and 6: the averaging error
    falls by about an order of magnitude per doubling of the spin (measured 15x and 10x)."""
    ts = jnp.linspace(0.0, 300.0, 31)

    @jax.jit
    def gap(W3):
        s0 = jb.State.paper().replace(Omega3=W3)
        kw = dict(ts=ts, rtol=1e-11, atol=1e-13, max_steps=10**6)
        a = jb.simulate(PAPER, s0, 300.0, model="strip", **kw)
        b = jb.simulate(PAPER, s0, 300.0, model="blade", **kw)
        return jnp.max(jnp.linalg.norm(a.position - b.position, axis=-1))

    gaps = [float(gap(w)) for w in (1.5, 3.0, 6.0)]
    assert gaps[0] > 5 * gaps[1] > 25 * gaps[2], gaps


def test_reverse_flow_with_bounded_law():
    """Omega3 (1 - eps) < u on the whole flight: strip (many gamma points, the integrand has
    kinks) and blade stay finite and agree."""
    s0 = jb.State.paper().replace(Omega3=1.0)
    ts = jnp.linspace(0.0, 300.0, 61)
    kw = dict(ts=ts, max_steps=10**6)
    s = jb.simulate(PAPER, s0, 300.0, model=Strip(law=BoundedLaw(), n_gamma=512), **kw)
    b = jb.simulate(PAPER, s0, 300.0, model=Blade(law=BoundedLaw()), **kw)
    assert int(s.status) == int(b.status) == jb.Status.COMPLETED
    margin = np.asarray(s.state.Omega3) * (1 - 0.2) - np.asarray(s.state.u)
    assert margin.max() < -0.15  # reverse flow throughout
    for tr in (s, b):
        assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(tr.state))
    assert np.max(np.linalg.norm(np.asarray(s.position - b.position), axis=-1)) < 2e-3


# --- laws ---------------------------------------------------------------------------------


def test_bounded_law_reduces_to_paper_law():
    a = jnp.linspace(-0.05, 0.05, 11)
    cxp, cyp = PaperLaw()(a, PAPER)
    cxb, cyb = BoundedLaw()(a, PAPER)
    np.testing.assert_allclose(cxb, cxp, atol=4.0 * 0.05**4)  # cx1 alpha^4 / 3
    np.testing.assert_allclose(cyb, cyp, atol=5.0 * 0.05**3)  # 2/3 cy1 alpha^3
    big = jnp.linspace(-math.pi, math.pi, 101)
    cx, cy = BoundedLaw()(big, PAPER)
    assert float(jnp.max(cx)) <= 0.01 + 4.0 + 1e-12 and float(jnp.max(jnp.abs(cy))) <= 2.5 + 1e-12


def test_tabulated_polar_interpolates_and_is_smooth():
    tab = TabulatedPolar.from_law(BoundedLaw(), PAPER, n=145)
    a = jnp.linspace(-3.5, 3.5, 1001)  # beyond +-pi: periodic wrap
    cx, cy = tab(a, PAPER)
    cxb, cyb = BoundedLaw()(a, PAPER)
    assert float(jnp.max(jnp.abs(cx - cxb))) < 2e-4
    assert float(jnp.max(jnp.abs(cy - cyb))) < 2e-4
    # C^1: the derivative is continuous across the knots
    knots = jnp.asarray(tab.alpha[1:-1])
    xs = jnp.concatenate([knots - 1e-9, knots + 1e-9])
    d = jax.vmap(jax.grad(lambda x: tab(x, PAPER)[1]))(xs).reshape(2, -1)
    assert float(jnp.max(jnp.abs(d[0] - d[1]))) < 1e-5


def test_tabulated_polar_validation():
    with pytest.raises(ValueError, match="strictly increasing"):
        TabulatedPolar([0.0, 0.2, 0.1, 0.3], [0.0] * 4, [0.0] * 4)
    with pytest.raises(ValueError, match="equal length >= 4"):
        TabulatedPolar([0.0, 0.1, 0.2], [0.0] * 3, [0.0] * 3)
    with pytest.raises(ValueError, match="finite"):
        TabulatedPolar([0.0, 0.1, 0.2, 0.3], [0.0, np.nan, 0.0, 0.0], [0.0] * 4)
    with pytest.raises(ValueError, match="from -pi to pi"):
        TabulatedPolar([0.0, 0.1, 0.2, 0.3], [0.0] * 4, [0.0] * 4, periodic=True)
    with pytest.raises(ValueError, match="n_wings must be an integer >= 3"):
        Strip(n_wings=2)
    with pytest.raises(ValueError, match="n_gamma must be an integer >= 4"):
        Strip(n_gamma=2)


def test_strip_with_tabulated_paper_polar_matches_strip():
    """A dense tabulation of the paper law inside [-0.6, 0.6] rad flies like the paper law."""
    a = np.linspace(-0.6, 0.6, 241)
    tab = TabulatedPolar(a, 0.01 + 4.0 * a**2, 5.0 * a)
    pt = (0.9, 0.04, 0.005, -0.003, 1.4)
    np.testing.assert_allclose(_arr(Strip(law=tab).loads(PAPER, *pt)), _arr(Strip().loads(PAPER, *pt)), rtol=1e-5)


# --- transformations ---------------------------------------------------------------------


@pytest.mark.parametrize("model", ["strip", pytest.param("blade", marks=pytest.mark.slow)])
def test_jit_vmap_grad(model):
    """grad of a flight with respect to (cx0, cx1, cy1) against central differences; vmap lanes.

    The strip case uses a coarse rule (n_span=4, n_gamma=12): the check is about the
    derivatives of the solve, not the quadrature, and the coarse rule compiles faster."""
    s0 = jb.State.paper()
    rhs = Strip(n_span=4, n_gamma=12) if model == "strip" else "blade"

    @jax.jit
    def final_z(c):
        p = PAPER.replace(cx0=c[0], cx1=c[1], cy1=c[2])
        return jb.simulate(p, s0, 20.0, model=rhs, rtol=1e-11, atol=1e-13).final.Z1

    c0 = jnp.array([0.01, 4.0, 5.0])
    g = jax.jit(jax.grad(final_z))(c0)
    h = 1e-6 * c0
    fd = [(final_z(c0.at[i].add(h[i])) - final_z(c0.at[i].add(-h[i]))) / (2 * h[i]) for i in range(3)]
    np.testing.assert_allclose(np.asarray(g), np.asarray(fd), rtol=2e-5)
    cs = jnp.stack([c0.at[2].set(c) for c in (4.5, 5.0, 5.5)])
    zs = jax.vmap(final_z)(cs)
    np.testing.assert_allclose(np.asarray(zs), [float(final_z(c)) for c in cs], rtol=1e-10)


def test_grad_through_tabulated_table():
    """Fitting a tabulated law: the gradient reaches the table's cy values (FD check)."""
    s0 = jb.State.paper()
    a = np.linspace(-0.6, 0.6, 25)

    @jax.jit
    def final_z(cy_table):
        law = TabulatedPolar(a, 0.01 + 4.0 * a**2, cy_table)
        return jb.simulate(PAPER, s0, 20.0, model=Strip(law=law, n_span=4, n_gamma=12), rtol=1e-11, atol=1e-13).final.Z1

    cy0 = jnp.asarray(5.0 * a)
    g = jax.grad(final_z)(cy0)
    assert np.count_nonzero(np.asarray(g)) >= 2
    i = int(np.argmax(np.abs(np.asarray(g))))
    h = 1e-5
    fd = (final_z(cy0.at[i].add(h)) - final_z(cy0.at[i].add(-h))) / (2 * h)
    assert float(g[i]) == pytest.approx(float(fd), rel=1e-4)


def test_bounded_law_from_velocity_is_the_law_at_alpha():
    """The trig-free BoundedLaw path equals law(beta - atan2(v3, v2)) in every quadrant (reverse flow
    included), and the generic path of any other law is that formula."""
    rng = np.random.default_rng(5)
    v2, v3 = rng.normal(0, 1.5, 400), rng.normal(0, 1.5, 400)
    vabs = np.hypot(v2, v3)
    for beta in (-0.3, 0.034, 0.2):
        p = jb.Params.paper().replace(beta=beta, cx1=2.0, cy1=4.0)
        alpha = beta - np.arctan2(v3, v2)
        want = BoundedLaw()(alpha, p)
        got = BoundedLaw().from_velocity(v2, v3, vabs, p)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-14)
        paper = PaperLaw().from_velocity(v2, v3, vabs, p)
        for a, b in zip(paper, PaperLaw()(alpha, p), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-14)
    cx, cy = BoundedLaw().from_velocity(0.0, 0.0, 0.0, p)
    assert float(cx) == float(p.cx0) and float(cy) == 0.0  # finite at rest
