"""Fitting a tracked flight in metres (issue 13, part 3): jb.fit_track and jb.fit(case, ...).

The issue's test: a synthetic flight of the general model (the coarse ``quad``), tracked at 30
frames/s for 4 s with 5 cm of noise on every coordinate, released 0.3 s into the tracker's clock
at (1.0, -0.5) m, with cl and cd scaled by 1.04 and 0.95; the fit starts from a guess 5% off in
speed and spin, 2-3 degrees off in every angle and 10 cm off in height, and must recover every
field within 3 standard errors. One compilation serves the module.
"""

from __future__ import annotations

import numpy as np
import pytest

import jaxboom as jb
from jaxboom._cases import model_builder
from jaxboom._track import TRACK_FIELDS, _hermite

OFFSET = (1.0, -0.5, 0.3)


@pytest.fixture(scope="module")
def setup():
    # coarse quadrature, the default (converged) inflow solve: with 4 iterations the Jacobian of
    # direction came out correlated 0.9999 with x_offset on jax 0.8.1 (0.92 on jax 0.10.2)
    case = jb.load_case("quad", n_elements=4)
    values, build = model_builder(case)
    truth_values = {"cl_scale": values["cl_scale"] * 1.04, "cd_scale": values["cd_scale"] * 0.95}
    true_case = case._replace(model=build(truth_values))
    th = case.throw
    t, p = jb.synthetic_track(true_case, th, fps=30.0, duration=4.0, noise_m=0.05, seed=2, offset=OFFSET)
    truth = {k: float(getattr(th, k)) for k in ("speed", "spin", "layover", "elevation", "direction", "disc_angle")}
    truth |= dict(height=float(th.height), x_offset=OFFSET[0], y_offset=OFFSET[1], t_offset=OFFSET[2]) | truth_values
    guess = th.replace(
        speed=float(th.speed) * 1.05,
        spin=float(th.spin) * 0.95,
        layover=float(th.layover) + 3.0,
        elevation=float(th.elevation) - 2.0,
        direction=float(th.direction) + 3.0,
        disc_angle=float(th.disc_angle) + 2.0,
        height=float(th.height) + 0.1,
    )
    res = jb.fit_track(case, t, p, throw=guess)
    return case, t, p, truth, guess, res


def test_recovers_every_field_within_three_standard_errors(setup):
    case, t, p, truth, guess, res = setup
    assert res.converged, res.message
    assert res.fields == TRACK_FIELDS
    assert len(t) == 121  # 4 s at 30 frames/s, from the release
    for k in res.fields:
        z = (res.values[k] - truth[k]) / res.stderr[k]
        assert abs(z) < 3.0, (k, res.values[k], truth[k], res.stderr[k])
        assert res.identifiable[k], k
    # the noise is recovered: RMS of a 3-D residual of 5 cm per coordinate is 5 sqrt(3) cm
    assert res.sigma_m == pytest.approx(0.05, rel=0.15)
    assert res.rms_m == pytest.approx(0.05 * np.sqrt(3), rel=0.15)
    assert res.residuals_m.shape == (121, 3)
    # the start was far off: the fit did move everything
    assert abs(res.values["speed"] - float(guess.speed)) > 5 * res.stderr["speed"]
    assert "NOT identifiable" not in res.message
    assert res.correlation.shape == (12, 12)
    np.testing.assert_allclose(np.diag(res.correlation), 1.0, rtol=1e-9)


def test_the_fitted_case_flies_the_fitted_track(setup):
    case, t, p, truth, guess, res = setup
    tau = t - res.offset[2]
    keep = tau >= 0
    f = jb.fly(res.case.model, res.case.throw, float(tau[keep][-1]), ts=tau[keep], devices=1)
    pred = np.asarray(f.position) + np.array([res.offset[0], res.offset[1], 0.0])
    rms = np.sqrt(np.mean(np.sum((pred - p[keep]) ** 2, axis=1)))
    assert rms == pytest.approx(res.rms_m, rel=0.02)
    assert float(res.case.throw.speed) == pytest.approx(res.values["speed"])
    assert res.table().splitlines()[0].split() == ["field", "estimate", "stderr", "identifiable"]


def test_fit_with_a_case_is_the_tracked_fit(setup):
    case, t, p, truth, guess, res = setup
    res2 = jb.fit(case, guess, t, p)
    assert isinstance(res2, jb.TrackFit)
    for k in res.fields:
        assert res2.values[k] == pytest.approx(res.values[k], rel=1e-9, abs=1e-12)
    with pytest.raises(ValueError, match="optimizer= applies to Params fits"):
        jb.fit(case, guess, t, p, optimizer="lbfgs")


def test_hermite_interpolation_is_exact_for_cubics():
    """The saves' interpolant reproduces any cubic path exactly (positions and velocities given)."""
    import jax.numpy as jnp

    dt = 0.01
    grid = np.arange(0, 101) * dt
    c = np.array([[1.0, -2.0, 0.5], [3.0, 0.2, -1.0], [-4.0, 1.5, 2.0], [0.7, -0.3, 5.0]])
    path = lambda s: c[0] + c[1] * s[:, None] + c[2] * s[:, None] ** 2 + c[3] * s[:, None] ** 3
    vel = lambda s: c[1] + 2 * c[2] * s[:, None] + 3 * c[3] * s[:, None] ** 2
    tau = np.random.default_rng(0).uniform(0, 1.0, 50)
    got = np.asarray(_hermite(dt, jnp.asarray(path(grid)), jnp.asarray(vel(grid)), jnp.asarray(tau)))
    np.testing.assert_allclose(got, path(tau), rtol=0, atol=1e-12)


def test_load_track_reads_what_a_tracker_writes(tmp_path):
    f = tmp_path / "track.csv"
    f.write_text("frame,t_s,x_m,y_m,z_m\n0,0.0,0.0,0.0,1.5\n1,0.0333,0.8,0.01,1.52\n2,0.0667,1.6,0.03,1.55\n")
    t, p = jb.load_track(f)
    assert t.tolist() == [0.0, 0.0333, 0.0667] and p.shape == (3, 3)
    f.write_text("t_s,x_m,y_m,z_m\n0.1,0,0,1\n0.0,0,0,1\n")
    with pytest.raises(ValueError, match="strictly increasing"):
        jb.load_track(f)
    f.write_text("t,x,y,z\n0,0,0,1\n")
    with pytest.raises(ValueError, match="needs columns"):
        jb.load_track(f)


@pytest.mark.slow
def test_a_short_track_says_what_it_cannot_determine(setup):
    """A quarter of a second of tracking cannot separate the polar scales from the release."""
    case, t, p, truth, guess, res = setup
    short = t < 0.3 + 0.25
    res_s = jb.fit_track(case, t[short], p[short], throw=guess)
    assert "NOT identifiable" in res_s.message
    assert not all(res_s.identifiable.values())
    assert not res_s.identifiable["cd_scale"]


def test_docstring_example_of_fit_track(setup, run_docstring_examples):
    """jb.fit_track's example (tests/test_docs.py leaves it here): the fixture's shapes, its compilation."""
    run_docstring_examples([(jb.fit_track, "jaxboom.fit_track")])
