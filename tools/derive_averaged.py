"""Derive the gamma-averaged strip-theory loads of the four-wing boomerang with sympy.

This is the project's own derivation of Kuleshov (2010), section 1.3, independent of the
printed final equations. It

1. builds the exact element loads of wing 1 in the body frame (strip theory: drag along
   -V_ef, lift perpendicular to V_ef in the element plane, c_x = c_x0 + c_x1 alpha^2,
   c_y = c_y1 alpha with the *exact* alpha = beta - atan(v3 / v2) and |V_ef|);
2. scales the small quantities beta, phi, omega1, omega2 by delta and Taylor-expands every
   load to O(delta^2);
3. averages over the blade angle gamma (exactly, through z = exp(i gamma)) and integrates
   over the span x1 in [1 - eps, 1];
4. multiplies by the number of wings (4: the wing k sits at gamma + k pi / 2 and has the same
   gamma-average as wing 1);
5. assembles the dimensionless equations of motion to O(delta^2) and compares them, monomial
   by monomial, with the paper's printed final equations.

Outputs (paths relative to the repository root):

- ``tests/data/derived_loads.json``: the six loads as lists of (coefficient, monomial) terms,
  read by ``tests/test_derivation.py`` to check ``jaxboom.models.averaged.loads``;
- ``docs/derivation_report.md``: the term-by-term comparison with the print.

Run:  ``python tools/derive_averaged.py`` (about half a minute).
"""

from __future__ import annotations

import json
import pathlib
import sys

import sympy as sp

ROOT = pathlib.Path(__file__).resolve().parents[1]

# --- symbols -------------------------------------------------------------------------------
u, W3 = sp.symbols("u Omega3", positive=True)
phi, w1, w2, beta = sp.symbols("phi omega1 omega2 beta", real=True)
eps, e, mu, chi, J, k = sp.symbols("eps e mu chi J k", positive=True)
cx0, cx1, cy1 = sp.symbols("cx0 cx1 cy1", real=True)
p1, p2, p3, l2, l3, d2, d3 = sp.symbols("p1 p2 p3 lambda2 lambda3 delta2 delta3", real=True)
x, g, dl = sp.symbols("x1 gamma delta_", real=True)
z = sp.Symbol("z")
w = sp.Symbol("w", positive=True)  # v2 at delta = 0: u cos(gamma) + Omega3 x1 > 0 (no reverse flow)

SMALL = (beta, phi, w1, w2)
STATE = (beta, phi, w1, w2, u, W3, k, p1, p2, p3, l2, l3, d2, d3)
N_WINGS = 4
LOAD_NAMES = ("f_xi", "f_eta", "f_zeta", "m_xi", "m_eta", "m_zeta")


def taylor2(expr: sp.Expr) -> sp.Expr:
    """Taylor polynomial of ``expr`` in the book-keeping parameter delta, to delta^2, at delta=1."""
    d1 = sp.diff(expr, dl)
    out = expr.subs(dl, 0) + d1.subs(dl, 0) * dl + sp.diff(d1, dl).subs(dl, 0) * dl**2 / 2
    return sp.expand(sp.simplify(out)).subs(dl, 1)


def gamma_average(expr: sp.Expr) -> sp.Expr:
    """Exact (1/2pi) integral over gamma of a polynomial in cos(gamma), sin(gamma)."""
    ez = sp.expand(expr.subs({sp.cos(g): (z + 1 / z) / 2, sp.sin(g): (z - 1 / z) / (2 * sp.I)}), z)
    return sp.expand(sp.Poly(sp.expand(ez * z**40), z).coeff_monomial(z**40))


def span_integral(expr: sp.Expr) -> sp.Expr:
    return sp.expand(sp.integrate(sp.expand(expr), (x, 1 - eps, 1)))


def truncate(expr: sp.Expr, order: int = 2) -> sp.Expr:
    """Drop every term of total degree > order in the small quantities."""
    expr = sp.expand(expr)
    s = sp.Symbol("s_")
    scaled = sp.expand(expr.subs({v: s * v for v in SMALL}, simultaneous=True))
    poly = sp.Poly(scaled, s)
    return sp.expand(sum(c * s**m for (m,), c in poly.terms() if m <= order).subs(s, 1))


def derive_loads() -> dict[str, sp.Expr]:
    """The six gamma-averaged loads (4 wings), polynomials of degree <= 2 in beta, phi, omega1, omega2."""
    # Element velocity components in the wing's e2, e3 directions (dimensionless, V0 units).
    v2 = w + u * (sp.cos(dl * phi) - 1) * sp.cos(g)
    v3 = u * sp.sin(dl * phi) + dl * ((w1 * x + w2 * e) * sp.sin(g) + (w1 * e - w2 * x) * sp.cos(g))
    alpha = dl * beta - sp.atan(v3 / v2)
    vabs = sp.sqrt(v2**2 + v3**2)
    cx = cx0 + cx1 * alpha**2
    cy = cy1 * alpha
    # Element force per unit (mu dx1): drag -0.5 cx |v| v, lift 0.5 cy |v| (-v3 e2 + v2 e3).
    f2 = -vabs * (cx * v2 + cy * v3) / 2
    f3 = vabs * (cy * v2 - cx * v3) / 2
    w_sub = {w: u * sp.cos(g) + W3 * x}
    f2 = sp.expand(taylor2(f2).subs(w_sub))
    f3 = sp.expand(taylor2(f3).subs(w_sub))
    # Body-frame components: r = x1 e1 + e e2, moment r x f = (e f3, -x1 f3, x1 f2).
    # Semi-body frame: e1 = cos g e_xi + sin g e_eta, e2 = -sin g e_xi + cos g e_eta.
    cg, sg = sp.cos(g), sp.sin(g)
    m1, m2, m3 = e * f3, -x * f3, x * f2
    per_wing = {
        "f_xi": -f2 * sg,
        "f_eta": f2 * cg,
        "f_zeta": f3,
        "m_xi": m1 * cg - m2 * sg,
        "m_eta": m1 * sg + m2 * cg,
        "m_zeta": m3,
    }
    out = {}
    for name, expr in per_wing.items():
        avg = gamma_average(sp.expand(expr))
        out[name] = truncate(N_WINGS * mu * span_integral(avg))
    return out


def split_terms(expr: sp.Expr) -> dict[sp.Expr, sp.Expr]:
    """Map monomial in the state symbols -> coefficient (a function of the parameters only)."""
    expr = sp.expand(expr)
    terms: dict[sp.Expr, sp.Expr] = {}
    for term in sp.Add.make_args(expr):
        coeff, mono = term.as_independent(*STATE, as_Add=False)
        terms[mono] = terms.get(mono, 0) + coeff
    return {m: sp.factor(c) for m, c in terms.items() if sp.simplify(c) != 0}


def derived_equations(L: dict[str, sp.Expr]) -> dict[str, sp.Expr]:
    """Exact rigid-body equations with the derived loads, expanded to O(delta^2)."""
    c = 1 - phi**2 / 2
    s = phi
    # omega3 from the xi-equation: omega3 cos(phi) = omega2 sin(phi) - f_xi/u + k p1/u.
    # In omega2*omega3 and omega1*omega3 only its O(1) part k p1/u survives at O(delta^2).
    om3 = k * p1 / u
    eq = {
        "du": L["f_eta"] * c + L["f_zeta"] * s - k * (p2 * c + p3 * s),
        "dphi": -w1 + (L["f_zeta"] * c - L["f_eta"] * s) / u + k * (p2 * s - p3 * c) / u,
        "domega1": -J * w2 * W3 + w2 * om3 + chi * L["m_xi"],
        "domega2": J * w1 * W3 - w1 * om3 + chi * L["m_eta"],
        "dOmega3": chi * L["m_zeta"] / J,
    }
    return {name: truncate(sp.expand(ex)) for name, ex in eq.items()}


def printed_equations() -> dict[str, sp.Expr]:
    """The paper's final equations, transcribed as printed (readings listed in docs/model.md).

    Readings: the domega1 and domega2 lines lack '= 0' and the second lacks 'd'; the
    'u beta omega_11' term of dOmega3 is read as u beta omega1.
    """
    E2 = eps * (2 - eps)
    E3 = eps * (eps**2 - 3 * eps + 3)
    E4 = eps * (2 - eps) * (eps**2 - 2 * eps + 2 + 2 * e**2)
    du = (
        2 * mu * eps * cx1 * u**2 * beta * phi
        - mu * e * eps * (2 * cx0 - cy1 + 2 * cx1) * u * phi * w1
        - mu * E2 * (cx0 + cx1 * beta**2 + cy1 * phi**2) * u * W3
        + mu / 2 * E2 * (2 * cx0 - cy1 + 2 * cx1) * u * phi * w2
        + mu / 2 * e * E2 * (2 * cx1 - cy1) * W3 * beta * w1
        + 2 * mu / 3 * cy1 * E3 * W3**2 * beta * phi
        - mu / 3 * E3 * (2 * cx1 - cy1) * W3 * beta * w2
        - k * (p3 * phi + p2 * (1 - phi**2 / 2))
    )
    dphi = (
        -w1
        + mu * cy1 * eps * u * beta
        - mu * e * eps * (cx0 + cy1) * w1
        - mu * eps * cy1 * (2 - eps) * W3 * phi
        + mu / 2 * E2 * (cx0 + cy1) * w2
        + 2 * mu / 3 * cy1 * E3 * W3**2 / u * beta
        + k / u * (p2 * phi - p3 * (1 - phi**2 / 2))
    )
    # "d omega1/d tau + (rest) = 0"  =>  d omega1/d tau = -(rest)
    rest1 = (
        J * w2 * W3
        + mu * chi * e * eps * (cx0 + cy1) * u**2 * phi
        - mu * chi * e * E2 * cy1 * u * W3 * beta
        - k * w2 * p1 / u
        + mu * chi / 4 * E4 * (cx0 + cy1) * W3 * w1
    )
    rest2 = (
        -J * w1 * W3
        - mu * chi / 2 * E2 * (cx0 + cy1) * u**2 * phi
        + 2 * mu * chi / 3 * E3 * cy1 * u * W3 * beta
        + k * w1 * p1 / u
        + mu * chi / 4 * E4 * (cx0 + cy1) * W3 * w2
    )
    dW3 = (
        -mu * chi / (8 * J) * E4 * (cx0 - 2 * cy1 + 2 * cx1) * (w1**2 + w2**2)
        + 2 * mu * chi / (3 * J) * E3 * (2 * cx1 - cy1) * u * beta * w1
        - mu * chi / (3 * J) * E3 * (2 * cx1 - cy1) * u * beta * w2
        - mu * chi / (2 * J) * E2 * (cx0 - 2 * cy1 * phi**2 + cx1 * beta**2 + 2 * cx1 * phi**2) * u**2
    )
    eqs = {"du": du, "dphi": dphi, "domega1": -rest1, "domega2": -rest2, "dOmega3": dW3}
    return {n: sp.expand(ex) for n, ex in eqs.items()}


def _fmt(expr: sp.Expr) -> str:
    return "`" + str(expr).replace("**", "^").replace("*", " ") + "`" if expr != 0 else "-"


def compare(derived: dict[str, sp.Expr], printed: dict[str, sp.Expr]) -> tuple[str, int]:
    """Markdown table of every monomial of every equation, derived vs printed."""
    lines = []
    n_bad = 0
    for name in derived:
        dt, pt = split_terms(derived[name]), split_terms(printed[name])
        monos = sorted(set(dt) | set(pt), key=lambda m: (sp.total_degree(m) if m != 1 else 0, str(m)))
        lines += [f"\n### {name}\n", "| monomial | derived | printed | verdict |", "|---|---|---|---|"]
        for m in monos:
            a, b = dt.get(m, sp.Integer(0)), pt.get(m, sp.Integer(0))
            same = sp.simplify(a - b) == 0
            if same:
                verdict = "match"
            elif b == 0:
                verdict = "**missing in print**"
            elif a == 0:
                verdict = "**not in derivation**"
            else:
                verdict = "**differs**"
            n_bad += not same
            lines.append(f"| `{m}` | {_fmt(a)} | {_fmt(b)} | {verdict} |")
    return "\n".join(lines) + "\n", n_bad


def to_json(loads: dict[str, sp.Expr]) -> dict:
    data = {"symbols": [str(s) for s in (u, W3, phi, w1, w2, beta, eps, e, mu, cx0, cx1, cy1)]}
    data["n_wings"] = N_WINGS
    data["loads"] = {name: [[str(c), str(m)] for m, c in split_terms(ex).items()] for name, ex in loads.items()}
    return data


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    loads = derive_loads()
    print("Derived gamma-averaged loads (4 wings, to O(delta^2)):")
    for name, ex in loads.items():
        print(f"  {name} = {sp.collect(ex, SMALL)}")
    table, n_bad = compare(derived_equations(loads), printed_equations())
    json_path = ROOT / "tests" / "data" / "derived_loads.json"
    md_path = ROOT / "docs" / "derivation_report.md"
    if "--check" in argv:  # verify the committed outputs are current
        ok = json.loads(json_path.read_text()) == json.loads(json.dumps(to_json(loads)))
        print("derived_loads.json up to date" if ok else "derived_loads.json is STALE")
        return 0 if ok else 1
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(to_json(loads), indent=1) + "\n")
    md_path.parent.mkdir(parents=True, exist_ok=True)
    md_path.write_text(
        "# Derived vs printed final equations, term by term\n\n"
        "Generated by `python tools/derive_averaged.py`; do not edit by hand. Each table lists the\n"
        "monomials (in beta, phi, omega1, omega2, u, Omega3, k, p_i) of one equation of motion to\n"
        "O(delta^2): the coefficient from the derivation, the coefficient as printed in Kuleshov (2010),\n"
        "and whether they agree. Interpretation and verdicts: `docs/model.md`.\n\n"
        f"Monomials that disagree: **{n_bad}**.\n" + table
    )
    print(f"{n_bad} monomials differ from the print; wrote {json_path} and {md_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
