"""The closed form used at run time equals the sympy derivation, and the derivation is right.

1. ``jaxboom.models.averaged.loads`` against the coefficients emitted by
   ``tools/derive_averaged.py`` (``tests/data/derived_loads.json``), at random points.
2. ``jaxboom.models.printed.rhs`` against the script's transcription of the print.
3. An independent numerical check of the derivation: exact strip-theory quadrature (exact
   alpha and |V_ef|, Gauss-Legendre in x1, equispaced in gamma) minus the closed form shrinks
   like delta^3 (odd loads) and delta^4 (even loads) when the small quantities shrink like delta.
4. (slow) rerunning the derivation reproduces the committed JSON.
"""

import json
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import sympy as sp

import jaxboom as jb
from jaxboom.models import averaged, printed

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import derive_averaged as D  # noqa: E402

DATA = json.loads((ROOT / "tests" / "data" / "derived_loads.json").read_text())
NAMES = ("f_xi", "f_eta", "f_zeta", "m_xi", "m_eta", "m_zeta")


def _random_points(rng, n):
    """Random parameters and states (not small: the polynomial identity must hold everywhere)."""
    return dict(
        u=rng.uniform(0.2, 2.0, n),
        Omega3=rng.uniform(0.5, 3.0, n),
        phi=rng.uniform(-0.5, 0.5, n),
        omega1=rng.uniform(-0.5, 0.5, n),
        omega2=rng.uniform(-0.5, 0.5, n),
        beta=rng.uniform(-0.2, 0.2, n),
        eps=rng.uniform(0.05, 1.0, n),
        e=rng.uniform(-0.3, 0.3, n),
        mu=rng.uniform(0.01, 1.0, n),
        cx0=rng.uniform(0.0, 0.1, n),
        cx1=rng.uniform(0.0, 8.0, n),
        cy1=rng.uniform(0.0, 8.0, n),
    )


def _params(pt):
    return jb.Params(
        chi=1.7,
        J=2.0,
        k=0.0,
        e=pt["e"],
        mu=pt["mu"],
        beta=pt["beta"],
        eps=pt["eps"],
        cx0=pt["cx0"],
        cx1=pt["cx1"],
        cy1=pt["cy1"],
    )


def test_json_has_all_loads():
    assert set(DATA["loads"]) == set(NAMES)
    assert DATA["n_wings"] == 4
    # the spin-drag torque is part of the derivation
    assert any(m == "Omega3**2" for _, m in DATA["loads"]["m_zeta"])


def test_closed_form_equals_derivation():
    rng = np.random.default_rng(0)
    pt = _random_points(rng, 500)
    syms = {name: sp.Symbol(name) for name in DATA["symbols"]}
    got = averaged.loads(_params(pt), pt["u"], pt["phi"], pt["omega1"], pt["omega2"], pt["Omega3"])
    for name in NAMES:
        expr = sum(sp.sympify(c, locals=syms) * sp.sympify(m, locals=syms) for c, m in DATA["loads"][name])
        f = sp.lambdify([syms[s] for s in DATA["symbols"]], expr, "numpy")
        want = f(*(pt[s] for s in DATA["symbols"])) * np.ones(500)
        np.testing.assert_allclose(np.asarray(getattr(got, name)), want, rtol=1e-12, atol=1e-14, err_msg=name)


def test_printed_rhs_equals_transcription():
    """The runtime printed model and the report's transcription of the print are the same equations."""
    rng = np.random.default_rng(1)
    n = 200
    pt = _random_points(rng, n)
    k = rng.uniform(0.0, 0.01, n)
    chi, J = rng.uniform(0.5, 3.0, n), rng.uniform(1.0, 2.5, n)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    P = jb.Params(
        chi=chi,
        J=J,
        k=k,
        e=pt["e"],
        mu=pt["mu"],
        beta=pt["beta"],
        eps=pt["eps"],
        cx0=pt["cx0"],
        cx1=pt["cx1"],
        cy1=pt["cy1"],
    )
    S = jb.State(
        u=pt["u"],
        phi=pt["phi"],
        omega1=pt["omega1"],
        omega2=pt["omega2"],
        Omega3=pt["Omega3"],
        X1=np.ones(n),
        Y1=np.zeros(n),
        Z1=np.zeros(n),
        q=q,
    )
    d = jax.vmap(printed.rhs, in_axes=(None, 0, 0))(0.0, S, P)
    R = np.asarray(jb.rotation_matrix(jnp.asarray(q)))
    eqs = D.printed_equations()
    sy = [
        D.u,
        D.W3,
        D.phi,
        D.w1,
        D.w2,
        D.beta,
        D.eps,
        D.e,
        D.mu,
        D.chi,
        D.J,
        D.k,
        D.cx0,
        D.cx1,
        D.cy1,
        D.p1,
        D.p2,
        D.p3,
    ]
    vals = [
        pt["u"],
        pt["Omega3"],
        pt["phi"],
        pt["omega1"],
        pt["omega2"],
        pt["beta"],
        pt["eps"],
        pt["e"],
        pt["mu"],
        chi,
        J,
        k,
        pt["cx0"],
        pt["cx1"],
        pt["cy1"],
        R[:, 0, 0],
        R[:, 0, 1],
        R[:, 0, 2],
    ]
    for name, field in (
        ("du", "u"),
        ("dphi", "phi"),
        ("domega1", "omega1"),
        ("domega2", "omega2"),
        ("dOmega3", "Omega3"),
    ):
        want = sp.lambdify(sy, eqs[name], "numpy")(*vals)
        np.testing.assert_allclose(np.asarray(getattr(d, field)), want, rtol=1e-11, atol=1e-14, err_msg=name)


# --- independent numerical check: exact strip quadrature ---------------------------------------


def _strip_loads(p, u, phi, w1, w2, W3, n_x=24, n_g=64):
    """Exact gamma-averaged strip-theory loads of 4 wings (numpy, no expansion at all)."""
    xg, wg = np.polynomial.legendre.leggauss(n_x)
    x = 1 - p["eps"] / 2 + p["eps"] / 2 * xg
    wx = wg * p["eps"] / 2
    g = 2 * np.pi * np.arange(n_g) / n_g
    X, G = np.meshgrid(x, g, indexing="ij")
    e = p["e"]
    v2 = u * np.cos(phi) * np.cos(G) + W3 * X
    v3 = u * np.sin(phi) + (w1 * X + w2 * e) * np.sin(G) + (w1 * e - w2 * X) * np.cos(G)
    alpha = p["beta"] - np.arctan2(v3, v2)
    V = np.hypot(v2, v3)
    cx = p["cx0"] + p["cx1"] * alpha**2
    cy = p["cy1"] * alpha
    f2 = 0.5 * V * (-cx * v2 - cy * v3)
    f3 = 0.5 * V * (-cx * v3 + cy * v2)
    cg, sg = np.cos(G), np.sin(G)
    per = {
        "f_xi": -f2 * sg,
        "f_eta": f2 * cg,
        "f_zeta": f3,
        "m_xi": e * f3 * cg + X * f3 * sg,
        "m_eta": e * f3 * sg - X * f3 * cg,
        "m_zeta": X * f2,
    }
    return {k: 4 * p["mu"] * np.sum(wx[:, None] * v) / n_g for k, v in per.items()}


ODD = ("f_zeta", "m_xi", "m_eta")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_closed_form_error_scales_like_delta_cubed_and_fourth(seed):
    rng = np.random.default_rng(seed)
    base = dict(
        beta=rng.uniform(0.5, 1.0) * rng.choice([-1, 1]),
        phi=rng.uniform(-1, 1),
        w1=rng.uniform(-1, 1),
        w2=rng.uniform(-1, 1),
    )
    p = dict(mu=0.1, e=0.1, eps=0.2, cx0=0.01, cx1=4.0, cy1=5.0)
    u, W3 = 1.0, 1.5
    errs = {k: [] for k in NAMES}
    deltas = [0.08, 0.04, 0.02]
    for d in deltas:
        pp = dict(p, beta=d * base["beta"])
        exact = _strip_loads(pp, u, d * base["phi"], d * base["w1"], d * base["w2"], W3)
        P = jb.Params(chi=1.7, J=2.0, k=0.0, **pp)
        got = averaged.loads(P, u, d * base["phi"], d * base["w1"], d * base["w2"], W3)
        for k in NAMES:
            errs[k].append(abs(float(getattr(got, k)) - exact[k]))
    for k in NAMES:
        order = 3 if k in ODD else 4
        rates = np.log2(np.array(errs[k][:-1]) / np.array(errs[k][1:]))
        # observed order within 0.35 of the predicted one on both halvings
        assert np.all(np.abs(rates - order) < 0.35), (k, errs[k], rates)


def test_printed_spin_equation_fails_at_order_zero():
    """The printed dOmega3 misses an O(1) torque: its error does not vanish as delta -> 0."""
    p = dict(mu=0.1, e=0.1, eps=0.2, cx0=0.01, cx1=4.0, cy1=5.0, beta=1e-4)
    exact = _strip_loads(p, 1.0, 0.0, 0.0, 0.0, 1.5)
    P = jb.Params(chi=1.7, J=2.0, k=0.0, **p)
    S = jb.State.from_euler(u=1.0, Omega3=1.5, X1=1.0)
    d_printed = float(printed.rhs(0.0, S, P).Omega3)
    d_exact = 1.7 * exact["m_zeta"] / 2.0
    d_avg = float(averaged.rhs(0.0, S, P).Omega3)
    assert abs(d_avg - d_exact) < 1e-6 * abs(d_exact)
    # the print is off by a factor of about 1 + 3.69 (spin drag / translational drag)
    assert d_exact / d_printed == pytest.approx(1 + 0.5904 * 1.5**2 / 0.36, rel=1e-3)


@pytest.mark.slow
def test_derivation_reproduces_committed_json():
    assert D.main(["--check"]) == 0
