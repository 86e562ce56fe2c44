"""The search tools' pure helpers (``tools/find_robust.py``, ``tools/find_throws.py``): no flights."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import find_robust  # noqa: E402
import find_throws  # noqa: E402


def test_narrow_puts_in_bounds_and_clips_the_start():
    scales = {**find_robust.THROW, **find_robust.GEOMETRY}
    x = {k: v[1] for k, v in scales.items()}  # every variable at its lower bound
    new, y = find_robust.narrow(scales, x, ["layover=35:60", "tip_mass=0.006:0.02"])
    assert new["layover"] == (scales["layover"][0], 35.0, 60.0)
    assert new["tip_mass"] == (scales["tip_mass"][0], 0.006, 0.02)
    assert y["layover"] == 35.0 and y["tip_mass"] == 0.006  # clipped up from -10 and 0
    assert {k: v for k, v in new.items() if k not in ("layover", "tip_mass")} == {
        k: v for k, v in scales.items() if k not in ("layover", "tip_mass")
    }
    assert scales["layover"] == find_robust.THROW["layover"]  # the module's table is not changed


@pytest.mark.parametrize("bad", ["lay=35:60", "layover=60:35", "layover=35", "layover=a:b", "layover=35:35"])
def test_narrow_rejects_bad_bounds(bad):
    scales = {**find_robust.THROW, **find_robust.GEOMETRY}
    with pytest.raises(SystemExit, match="NAME=LO:HI"):
        find_robust.narrow(scales, {k: v[1] for k, v in scales.items()}, [bad])


def test_neighbours_are_the_27_steps_of_the_centre():
    c = dict(speed=20.0, spin=12.0, layover=30.0, disc_angle=2.0, elevation=5.0)
    nb = find_throws.neighbours(c)
    assert all(len(v) == 27 for v in nb.values())
    assert sorted(set(nb["speed"])) == [18.0, 20.0, 22.0]
    assert sorted(set(nb["spin"])) == [11.0, 12.0, 13.0]
    assert sorted(set(nb["layover"])) == [25.0, 30.0, 35.0]
    assert np.all(nb["disc_angle"] == 2.0) and np.all(nb["elevation"] == 5.0)
    assert {k: nb[k][13] for k in c} == c  # the middle one is the centre


def test_comes_back_needs_every_target():
    s = dict(catch_m=1.0, t_catch_s=6.0, far_m=18.0, catch_speed_mps=7.0, release_speed_mps=15.0)
    assert find_throws.comes_back(s)
    for k, v in dict(catch_m=2.5, t_catch_s=8.5, far_m=14.0, catch_speed_mps=12.5).items():
        assert not find_throws.comes_back(s | {k: v}), k
    assert not find_throws.comes_back(s | dict(catch_m=float("nan")))
    assert not find_throws.comes_back(s | dict(catch_speed_mps=9.0, release_speed_mps=8.0))  # faster at the catch


def test_grid_centre_counts_match_a_direct_count():
    import itertools

    import throw_grid

    rng = np.random.default_rng(0)
    ok = rng.random((9, 9, 9)) < 0.4
    counts = throw_grid.centre_counts(ok, 2)
    assert counts.shape == (5, 5, 5)
    for i, j, k in itertools.product(range(5), repeat=3):
        direct = sum(
            ok[i + 2 + 2 * a, j + 2 + 2 * b, k + 2 + 2 * c] for a, b, c in itertools.product((-1, 0, 1), repeat=3)
        )
        assert counts[i, j, k] == direct
    assert throw_grid.centre_counts(np.ones((7, 7, 7), bool), 3).tolist() == [[[27]]]
    with pytest.raises(ValueError, match="cubic grid"):
        throw_grid.centre_counts(np.ones((4, 4, 4), bool), 2)


def test_grid_throws_step_around_the_centre():
    import throw_grid

    c = dict(speed=20.0, spin=12.0, layover=30.0, disc_angle=2.0, elevation=5.0)
    t = throw_grid.grid_throws(c, dict(speed=1.0, spin=0.5, layover=2.5), 5)
    assert all(len(v) == 125 for v in t.values())
    assert t["speed"].reshape(5, 5, 5)[:, 0, 0].tolist() == [18.0, 19.0, 20.0, 21.0, 22.0]
    assert t["spin"].reshape(5, 5, 5)[0, :, 0].tolist() == [11.0, 11.5, 12.0, 12.5, 13.0]
    assert t["layover"].reshape(5, 5, 5)[0, 0, :].tolist() == [25.0, 27.5, 30.0, 32.5, 35.0]
    assert {k: t[k][62] for k in c} == c  # the middle of the grid is the centre
    with pytest.raises(ValueError, match="odd"):
        throw_grid.grid_throws(c, dict(speed=1.0, spin=0.5, layover=2.5), 6)


def test_per_blade_spreads_keep_the_mean():
    geo = dict(pitch=1.0, twist=-2.0, blade_length=0.3, mass=0.1, pitch_split=2.0, length_split=0.04)
    out = find_robust.per_blade(geo, 2)
    np.testing.assert_allclose(out["pitch"], [0.0, 2.0])  # the two arms differ by the split
    np.testing.assert_allclose(out["blade_length"], [0.28, 0.32])
    assert out["twist"] == -2.0 and out["mass"] == 0.1  # no split: unchanged scalars
    assert not any(k.endswith("_split") for k in out)
    np.testing.assert_allclose(find_robust.per_blade(geo, 3)["pitch"], [0.0, 1.0, 2.0])
    assert find_robust.per_blade(dict(pitch=1.0), 4) == dict(pitch=1.0)


def test_kth_score_is_the_kth_smallest_clipped_score():
    good = dict(catch_m=0.5, t_catch_s=6.0, far_m=18.0, catch_speed_mps=7.0, release_speed_mps=15.0)
    ss = [good | dict(catch_m=1.0 + 0.1 * i) for i in range(27)]  # scores 0.0, 0.1, ..., 2.6
    assert find_robust.kth_score(ss, 1) == 0.0
    assert find_robust.kth_score(ss) == pytest.approx(1.9)  # the 20th: catch 2.9 m
    ss[0] = good | dict(catch_m=float("nan"), closest_m=50.0)  # no catch: clipped at 10
    assert find_robust.kth_score(ss, 27) == 10.0
    with pytest.raises(ValueError, match="1 <= k"):
        find_robust.kth_score(ss, 28)


@pytest.mark.parametrize("bad", ["0.5", "0.5:0.3", "a:b", "0.3:0.3"])
def test_span_rejects_bad_limits(bad):
    with pytest.raises(SystemExit, match="LO:HI"):
        find_robust.span(bad, "ratio")
    assert find_robust.span("0.3:0.65", "ratio") == (0.3, 0.65)


def test_within_checks_the_inertia_ratio_and_the_radius():
    import jaxboom as jb

    # a uniform four-blade cross: C / (m R^2) = 1/3 of the blades' thin rods, R = 0.3 m
    model = jb.models.BladeElement(jb.Boomerang.from_blades(n_blades=4, length=0.3, chord=0.04, mass=0.1))
    ratio, r = find_robust.inertia_ratio(model)
    assert 0.30 < ratio < 0.36 and r == pytest.approx(0.3, rel=0.02)
    assert find_robust.within(model)
    assert not find_robust.within(model, dict(find_robust.LIMITS, ratio=(0.4, 0.6)))
    assert not find_robust.within(model, dict(find_robust.LIMITS, radius=(0.15, 0.25)))


def test_counts_read_either_fitness_order():
    assert find_robust.counts((-1.5, 18, 19), "kth") == (18, 19, 1.5)
    assert find_robust.counts((18, 19, -1.5), "count") == (18, 19, 1.5)
    assert find_robust.describe((18, 19, -1.5), "count") == "18/27 back, 19 within 2 m, 20th score 1.50"
    with pytest.raises(ValueError, match="rank"):
        find_robust.counts((18, 19, -1.5), "mean")
