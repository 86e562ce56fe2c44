"""Fitting, continued: Adam, several flights, calibration of the standard errors, the CLI.

(Split from test_fit.py so the two halves run on different test workers.)"""

import csv

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom as jb

P = jb.Params.paper()
S = jb.State.paper()
TS = np.linspace(0.0, 3000.0, 201)[1:]  # 200 observation times
TRUTH = {"cx0": 0.01, "cx1": 4.0, "cy1": 5.0}
START = P.replace(cx0=0.013, cx1=2.8, cy1=6.5)  # 30% off


@pytest.mark.slow
def test_adam_decreases_the_loss():
    observed = jb.synthetic_observations(P, S, TS[:100], noise=0.1, seed=7)
    r = jb.fit(P.replace(cx0=0.011, cx1=3.6, cy1=5.3), S, TS[:100], observed, optimizer="adam", max_iter=25)
    assert r.loss_history[-1] < 0.2 * r.loss_history[0]
    assert len(r.loss_history) == int(r.n_steps) == 25


def test_adam_honours_its_stopping_rule():
    """Regression: Adam accepted ftol and ignored it (it ran to max_iter whatever ftol said)."""
    observed = jb.synthetic_observations(P, S, TS[:40], noise=0.1, seed=7)
    r = jb.fit(P.replace(cx0=0.011, cx1=3.6, cy1=5.3), S, TS[:40], observed, optimizer="adam", max_iter=25, ftol=0.3)
    h = r.loss_history
    assert int(r.n_steps) < 25 and bool(r.converged), (r.message, h)
    assert abs(h[-2] - h[-1]) <= 0.3 * h[-1]  # it stopped at the first step that met the rule
    assert np.all(np.abs(np.diff(h[:-1])) > 0.3 * h[1:-1])


@pytest.mark.slow
def test_optimistix_lm_reaches_the_same_optimum_as_ours():
    """``optimizer="optx-lm"`` (kept for the comparison in BENCHMARKS.md) on the same residuals
    and Jacobian reaches our LM's optimum, to 1e-2 standard errors."""
    observed = jb.synthetic_observations(P, S, TS[:100], noise=0.1, seed=7)
    a = jb.fit(START, S, TS[:100], observed, optimizer="lm")
    b = jb.fit(START, S, TS[:100], observed, optimizer="optx-lm")
    assert bool(a.converged) and bool(b.converged), (a.message, b.message)
    for f in TRUTH:
        d = abs(float(getattr(a.params, f)) - float(getattr(b.params, f)))
        assert d < 1e-2 * float(a.stderr[f]), (f, d)


@pytest.mark.slow
def test_two_flights_share_the_coefficients():
    s2 = jb.State.paper().replace(Omega3=1.7)
    both = jax.tree_util.tree_map(lambda a, b: jnp.stack([jnp.asarray(a), jnp.asarray(b)]), S, s2)
    ts = np.stack([TS[:40], TS[:40]])
    obs = np.stack([jb.synthetic_observations(P, s, TS[:40], noise=0.05, seed=i) for i, s in enumerate((S, s2))])
    r = jb.fit(START, both, ts, obs, optimizer="lm")
    assert bool(r.converged), r.message
    for f, true in TRUTH.items():
        assert abs(float(getattr(r.params, f)) - true) < 3 * float(r.stderr[f])


@pytest.mark.slow
def test_calibration_of_standard_errors():
    """Over 64 noisy datasets the z-scores (estimate - truth) / stderr have a spread near 1."""
    ts = TS[:100]  # tau <= 1500 keeps the batched fit short
    clean = jb.synthetic_observations(P, S, ts)
    rng = np.random.default_rng(11)
    sets = clean[None] + 0.1 * rng.standard_normal((64,) + clean.shape)
    r = jb.fit_batch(P, S, ts, sets, sigma=0.1, optimizer="lm", max_iter=20)
    assert np.all(r.converged)
    for f, true in TRUTH.items():
        z = (np.asarray(getattr(r.params, f)) - true) / r.stderr[f]
        assert 0.7 < np.std(z) < 1.3, (f, np.std(z))
        assert abs(np.mean(z)) < 3 / np.sqrt(64) + 0.1, (f, np.mean(z))


@pytest.mark.slow
def test_cli_fit(tmp_path, capsys):
    from jaxboom.cli import main

    ts = TS[:40]
    obs = jb.synthetic_observations(P, S, ts, noise=0.1, seed=5)
    path = tmp_path / "obs.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "X1", "Y1", "Z1"])
        w.writerows([[t, *p] for t, p in zip(ts, obs, strict=True)])
    code = main(
        [
            "fit",
            str(path),
            "--fit",
            "cx0,cy1",
            "--start",
            "cx0=0.012,cy1=5.5",
            "--optimizer",
            "lm",
            "--out",
            str(tmp_path),
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "converged after" in out and "stderr" in out and "correlation:" in out
    assert (tmp_path / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cy1 = float(next(line.split()[1] for line in out.splitlines() if line.strip().startswith("cy1 ")))
    assert abs(cy1 - 5.0) < 0.01
    with pytest.raises(SystemExit, match="fields must be distinct names") as exc:  # exit 2, one line (issue 14)
        main(["fit", str(path), "--fit", "cx0,bogus", "--out", str(tmp_path)])
    assert exc.value.code == 2
