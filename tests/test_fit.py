"""Fitting cx0, cx1, cy1 through the simulation: recovery, optimiser agreement, gradients,
calibration of the standard errors, several flights, data input and the bad-input paths."""

import csv

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb
from jaxboom import _fit as F

P = jb.Params.paper()
S = jb.State.paper()
TS = np.linspace(0.0, 3000.0, 201)[1:]  # 200 observation times
TRUTH = {"cx0": 0.01, "cx1": 4.0, "cy1": 5.0}
START = P.replace(cx0=0.013, cx1=2.8, cy1=6.5)  # 30% off


@pytest.fixture(scope="module")
def observed():
    return jb.synthetic_observations(P, S, TS, noise=0.1, seed=7)


@pytest.fixture(scope="module")
def fit_lbfgs(observed):
    return jb.fit(START, S, TS, observed, optimizer="lbfgs")


def test_recovery_lbfgs(fit_lbfgs):
    r = fit_lbfgs
    assert bool(r.converged), r.message
    assert r.message.startswith("converged")
    for f, true in TRUTH.items():
        z = (float(getattr(r.params, f)) - true) / float(r.stderr[f])
        assert abs(z) < 3, (f, z)
        assert float(r.stderr[f]) < 0.01 * true  # and the estimate is informative
    assert 0.09 < float(r.sigma_noise) < 0.11  # estimated noise level
    assert r.loss_history[0] > 100 * r.loss_history[-1]
    assert r.covariance.shape == r.correlation.shape == (3, 3)
    np.testing.assert_allclose(np.diag(r.correlation), 1.0, atol=1e-12)


def test_lm_reaches_the_same_optimum(observed, fit_lbfgs, monkeypatch):
    import jaxboom._fit as F

    checks = []
    monkeypatch.setattr(F, "_check_start", lambda *a: checks.append(a))
    r = jb.fit(START, S, TS, observed, optimizer="lm")
    assert bool(r.converged), r.message
    # a converged LM fit flies no separate check of its start (one compilation fewer; a bad
    # start stops LM unconverged, and then the check says why: the test below)
    assert checks == []
    for f in TRUTH:
        a, b = float(getattr(r.params, f)), float(getattr(fit_lbfgs.params, f))
        assert abs(a - b) < 1e-3 * float(fit_lbfgs.stderr[f]), (f, a, b)
    np.testing.assert_allclose(r.covariance, fit_lbfgs.covariance, rtol=1e-4)


@pytest.mark.parametrize("derivatives", ["ad", "ind"])
def test_objective_gradient_matches_finite_differences(observed, derivatives):
    """The custom (forward-mode) gradient of the objective equals central differences.

    ``"ad"`` (jax.jvp through the loop) component by component to 1e-6; ``"ind"`` (the
    default: forward differences of perturbed lanes on the flight's steps, about 1e-6 of each
    Jacobian column) to 1e-6 of the gradient's norm: near the optimum J^T r cancels, and its
    smallest component (-4.65 beside 503 and 6301) is off by 2e-5 of itself.
    """
    fields, s0, ts, pos, w, t1, _ = F._prepare(
        START, S, TS[:60], observed[:60], ("cx0", "cx1", "cy1"), None, "averaged"
    )
    problem, theta0 = F._build_problem(
        START, fields, "averaged", 1e-11, 1e-13, 200_000, "fused", "dopri5", derivatives=derivatives
    )
    data = (START, s0, jnp.asarray(ts), jnp.asarray(pos), jnp.asarray(w), theta0, jnp.asarray(t1))
    f = jax.jit(F._objective(problem))
    z0 = F._to_z(theta0, problem.kinds, theta0)
    g = np.asarray(jax.jit(jax.grad(f))(z0, data))
    h = 1e-5
    fd = np.asarray([(f(z0.at[i].add(h), data) - f(z0.at[i].add(-h), data)) / (2 * h) for i in range(3)])
    if derivatives == "ad":
        np.testing.assert_allclose(g, fd, rtol=1e-6)
    else:
        np.testing.assert_allclose(g, fd, rtol=0, atol=1e-6 * np.linalg.norm(fd))


def test_parameterisation_round_trip():
    kinds = ("log", "logit", "affine")
    theta0 = (0.01, 0.2, 0.034)
    th = jnp.array([0.02, 0.7, -0.01])
    back = F._from_z(F._to_z(th, kinds, theta0), kinds, theta0)
    np.testing.assert_allclose(np.asarray(back), np.asarray(th), rtol=1e-14)
    assert F._kinds(P.replace(beta=0.03), ("cx0", "eps", "beta", "k")) == ("log", "logit", "affine", "log")
    assert F._kinds(P.replace(k=0.0), ("k",)) == ("affine",)  # log needs a positive start


@pytest.mark.parametrize(
    ("t_max", "warning"),
    [(100.0, "WARNING: poorly determined (cx1 +- "), (1000.0, "WARNING: ill-conditioned")],
)
def test_identifiability_warnings(t_max, warning):
    """tau <= 100: cx1 is barely constrained (stderr ~ 50%); tau <= 1000: |corr(cx0, cx1)| > 0.99."""
    ts = np.linspace(0.0, t_max, 201)[1:]
    obs = jb.synthetic_observations(P, S, ts, noise=0.1, seed=3)
    r = jb.fit(P, S, ts, obs, optimizer="lm", max_iter=20)
    assert warning in r.message, r.message


# --- data in ---------------------------------------------------------------------------


def test_load_observations_round_trip(tmp_path, observed):
    path = tmp_path / "obs.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "X1", "Y1", "Z1", "extra"])
        w.writerows([[t, *p, 0] for t, p in zip(TS, observed, strict=True)])
    ts, pos = jb.load_observations(path)
    np.testing.assert_allclose(ts, TS)
    np.testing.assert_allclose(pos, observed)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,X1,Y1\n0,1,2\n")
    with pytest.raises(ValueError, match="needs columns"):
        jb.load_observations(bad)


def test_synthetic_observations_are_tighter_than_the_fit():
    clean = jb.synthetic_observations(P, S, TS[:50])
    loose = np.asarray(jb.simulate(P, S, float(TS[49]), ts=TS[:50]).position)
    ref = np.asarray(jb.simulate(P, S, float(TS[49]), ts=TS[:50], rtol=1e-13, atol=1e-14).position)
    assert np.max(np.abs(clean - ref)) < 0.05 * np.max(np.abs(loose - ref))
    with pytest.raises(ValueError, match=r"noise must lie in \[0, inf\)"):
        jb.synthetic_observations(P, S, TS[:5], noise=-1.0)


# --- bad input -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(fields=("cx0", "nope")), r"fields must be distinct names"),
        (dict(fields=("cx0", "cx0")), r"fields must be distinct names"),
        (dict(fields=()), r"fields must be distinct names"),
        (dict(optimizer="newton"), r"optimizer must be one of"),
        (dict(sigma=0.0), r"sigma must be positive"),
    ],
)
def test_bad_arguments(kwargs, match):
    obs = np.zeros((5, 3))
    with pytest.raises(ValueError, match=match):
        jb.fit(P, S, TS[:5], obs, **kwargs)


def test_bad_data():
    with pytest.raises(ValueError, match=r"positions must have shape \(5, 3\)"):
        jb.fit(P, S, TS[:5], np.zeros((4, 3)))
    obs = np.zeros((5, 3))
    obs[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"must be finite; first bad entry at index \(2, 1\)"):
        jb.fit(P, S, TS[:5], obs)
    with pytest.raises(ValueError, match="non-decreasing"):
        jb.fit(P, S, TS[:5][::-1], np.zeros((5, 3)))
    with pytest.raises(ValueError, match="needs ts and positions with a leading flights axis"):
        jb.fit(P, jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), S), TS[:5], np.zeros((5, 3)))


def test_observations_after_the_flight_ends():
    heavy = P.replace(k=0.05)  # lands at tau = 35
    with pytest.raises(ValueError, match=r"flight 0 hit the ground .* before the last observation"):
        jb.fit(heavy, S, np.linspace(1.0, 100.0, 10), np.zeros((10, 3)))
    with pytest.raises(ValueError, match="before the last requested time"):
        jb.synthetic_observations(heavy, S, np.linspace(1.0, 100.0, 10))


def test_levenberg_marquardt_damping_is_nielsens():
    """A run of rejections raises the damping by 2, 4, 8, ... (cumulatively 2, 8, 64, 1024),
    a good step (gain ratio 1) divides it by 3, a fair one (ratio 1/2) keeps it, and a held
    dataset keeps both numbers."""
    lam, nu = jnp.asarray(1.0), jnp.asarray(2.0)
    seen = []
    for _ in range(4):
        lam, nu = F._damping(lam, nu, False, False, -1.0)
        seen.append(float(lam))
    assert seen == [2.0, 8.0, 64.0, 1024.0] and float(nu) == 32.0
    good, nu_good = F._damping(lam, nu, False, True, 1.0)
    assert float(good) == pytest.approx(1024.0 / 3.0) and float(nu_good) == 2.0
    assert float(F._damping(lam, nu, False, True, 0.5)[0]) == pytest.approx(1024.0)
    assert float(F._damping(lam, nu, False, True, 0.0)[0]) == pytest.approx(2048.0)  # accepted, no gain: x2
    held = F._damping(lam, nu, True, False, -1.0)
    assert (float(held[0]), float(held[1])) == (1024.0, 32.0)


class _ToyProblem:
    """Linear least squares whose residuals shift with the tolerance factor (as a flight's do
    at a looser tolerance): the coarse minimum is not the fine one."""

    A = jnp.array([[1.0, 0.2], [0.3, 2.0], [1.5, -0.4], [0.0, 1.0]])
    b = jnp.array([1.0, -2.0, 0.5, 3.0])
    shift = jnp.array([1.0, -1.0, 2.0, 0.5]) * 1e-3

    def residuals(self, z, data=None, factor=1.0):
        return self.A @ z - self.b + (factor - 1.0) * self.shift

    def res_jac(self, z, data=None, factor=1.0):
        return self.residuals(z, data, factor), self.A


def test_lm_iterates_coarse_then_finishes_on_the_fine_residuals():
    """With ``coarse``, the LM converges on the coarse residuals, switches, and ends at the fine
    problem's minimum (not the coarse one, 1e-3 away), with the fine Jacobian and residuals."""
    prob = _ToyProblem()
    z0 = jnp.array([5.0, -5.0])
    fine = jnp.linalg.lstsq(prob.A, prob.b)[0]
    coarse_min = jnp.linalg.lstsq(prob.A, prob.b - 29.0 * prob.shift)[0]
    assert float(jnp.max(jnp.abs(fine - coarse_min))) > 1e-4
    z, k, hist, ok, r, jac = F._run_lm(prob, z0, None, 50, 1e-14, 1e-14, coarse=30.0)
    assert bool(ok)
    np.testing.assert_allclose(np.asarray(z), np.asarray(fine), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(r), np.asarray(prob.residuals(z)), atol=1e-12)
    z1, k1, *_ = F._run_lm(prob, z0, None, 50, 1e-14, 1e-14)  # no coarse phase: the same answer
    np.testing.assert_allclose(np.asarray(z1), np.asarray(fine), atol=1e-9)
    assert int(k) > int(k1)  # the switch costs evaluations: one re-evaluation at least
