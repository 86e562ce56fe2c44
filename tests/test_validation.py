"""Every ``ValueError`` raised by input validation: Params, State and simulate's checks.

The expected field names and ranges are written out here (not read from the package), so a
change to a range or a message makes these tests fail. All checks run before any compile.
"""

from __future__ import annotations

import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxboom
from jaxboom import Params, State

# Allowed range of every Params field, as the message prints it.
PARAM_RANGES = {
    "chi": "(0, inf)",
    "J": "(0, inf)",
    "k": "[0, inf)",
    "e": "(-inf, inf)",
    "mu": "[0, inf)",
    "beta": "(-inf, inf)",
    "eps": "(0, 1]",
    "cx0": "(-inf, inf)",
    "cx1": "(-inf, inf)",
    "cy1": "(-inf, inf)",
}
PAPER = dict(chi=1.7, J=2.0, k=0.00004, e=0.1, mu=0.1, beta=0.034, eps=0.2, cx0=0.01, cx1=4.0, cy1=5.0)
STATE_SCALARS = ("u", "phi", "omega1", "omega2", "Omega3", "X1", "Y1", "Z1")


def out_of_range(owner: str, name: str, rng: str) -> str:
    return "^" + re.escape(f"{owner}.{name} must lie in {rng}, got ")


def exact(msg: str) -> str:
    return "^" + re.escape(msg) + "$"


def not_finite(owner: str, name: str, rng: str) -> str:
    return "^" + re.escape(f"{owner}.{name} must be finite (allowed range {rng}), got ")


def got(excinfo) -> float:
    """The offending value printed after 'got ' (unwrapping ``array(...)``/``np.float64(...)``)."""
    text = str(excinfo.value).split(", got ", 1)[1]
    text = re.sub(r"^(np\.\w+|array)\(", "", text)
    return float(re.match(r"[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?", text).group())


# --------------------------------------------------------------------------- Params


def test_fields_and_paper_values():
    assert Params.fields() == tuple(PARAM_RANGES)
    p = Params.paper()
    for name, value in PAPER.items():
        assert getattr(p, name) == value, name
    assert p.batch_shape == ()


@pytest.mark.parametrize("eps", [0, 0.0, 1.5, -0.1, 1.001])
def test_eps_out_of_range(eps):
    with pytest.raises(ValueError, match=out_of_range("Params", "eps", "(0, 1]")) as excinfo:
        Params.paper().replace(eps=eps)
    assert got(excinfo) == eps


def test_out_of_range_message_shows_scalar_value_exactly():
    with pytest.raises(ValueError, match=re.escape("Params.eps must lie in (0, 1], got 1.000000000001") + "$"):
        Params.paper().replace(eps=1.0 + 1e-12)


@pytest.mark.parametrize("eps", [1.0, 1e-12, 0.5])
def test_eps_allowed(eps):
    assert Params.paper().replace(eps=eps).eps == eps


@pytest.mark.parametrize(
    ("name", "value", "rng"), [("mu", -0.1, "[0, inf)"), ("k", -1, "[0, inf)"), ("k", -1e-300, "[0, inf)")]
)
def test_negative_not_allowed(name, value, rng):
    with pytest.raises(ValueError, match=out_of_range("Params", name, rng)) as excinfo:
        Params.paper().replace(**{name: value})
    assert got(excinfo) == value


@pytest.mark.parametrize("name", ["mu", "k"])
def test_zero_allowed_for_mu_and_k(name):
    p = Params.paper().replace(**{name: 0.0})
    assert getattr(p, name) == 0.0
    # the other fields are untouched
    for other, value in PAPER.items():
        if other != name:
            assert getattr(p, other) == value


@pytest.mark.parametrize(("name", "value"), [("chi", 0), ("chi", -1), ("chi", 0.0), ("J", 0), ("J", -2.0)])
def test_chi_and_J_must_be_positive(name, value):
    with pytest.raises(ValueError, match=out_of_range("Params", name, "(0, inf)")) as excinfo:
        Params.paper().replace(**{name: value})
    assert got(excinfo) == value


@pytest.mark.parametrize("name", ["e", "beta", "cx0", "cx1", "cy1"])
def test_unbounded_fields_accept_negative_values(name):
    assert getattr(Params.paper().replace(**{name: -3.5}), name) == -3.5


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("name", list(PARAM_RANGES))
def test_non_finite_params(name, value):
    assert name in Params.fields()
    with pytest.raises(ValueError, match=not_finite("Params", name, PARAM_RANGES[name])):
        Params.paper().replace(**{name: value})


@pytest.mark.parametrize("name", list(PARAM_RANGES))
def test_non_finite_in_constructor(name):
    """Construction validates too, not only replace()."""
    kwargs = dict(PAPER, **{name: np.nan})
    with pytest.raises(ValueError, match=not_finite("Params", name, PARAM_RANGES[name])):
        Params(**kwargs)


def test_constructor_checks_range():
    with pytest.raises(ValueError, match=out_of_range("Params", "chi", "(0, inf)")):
        Params(**dict(PAPER, chi=-1.0))


@pytest.mark.parametrize("value", ["a", 1 + 2j, None], ids=["str", "complex", "None"])
def test_params_must_be_real_numbers(value):
    with pytest.raises(ValueError, match="^" + re.escape("Params.cx0 must be a real number, got ")):
        Params.paper().replace(cx0=value)


def test_unknown_params_field():
    fields = "['chi', 'J', 'k', 'e', 'mu', 'beta', 'eps', 'cx0', 'cx1', 'cy1']"
    with pytest.raises(ValueError, match=exact(f"Params has no field(s) ['foo']; fields are {fields}")):
        Params.paper().replace(foo=1)
    with pytest.raises(ValueError, match=re.escape("Params has no field(s) ['bar', 'foo']")):
        Params.paper().replace(foo=1, bar=2, eps=0.5)


def test_batched_params_allowed():
    p = Params.paper().replace(cx0=np.array([0.01, 0.02]))
    np.testing.assert_array_equal(np.asarray(p.cx0), [0.01, 0.02])
    assert p.batch_shape == (2,)
    p2 = Params.paper().replace(eps=jnp.array([0.2, 1.0]), mu=np.zeros(2))
    assert p2.batch_shape == (2,)


@pytest.mark.parametrize("make", [np.array, jnp.array], ids=["numpy", "jax"])
def test_batched_params_one_bad_entry(make):
    with pytest.raises(ValueError, match=out_of_range("Params", "eps", "(0, 1]")) as excinfo:
        Params.paper().replace(eps=make([0.2, 2.0]))
    assert got(excinfo) == 2.0
    assert str(excinfo.value).endswith("(1 of 2 entries out of range)")


def test_batched_params_counts_bad_entries():
    with pytest.raises(ValueError, match=re.escape("(2 of 3 entries out of range)") + "$"):
        Params.paper().replace(chi=np.array([1.0, 0.0, -1.0]))


def test_batched_params_non_finite_entry():
    with pytest.raises(ValueError, match=not_finite("Params", "k", "[0, inf)")):
        Params.paper().replace(k=np.array([0.0, np.nan, 1.0]))


# ------------------------------------------------------------------ tracers skip checks


def test_jit_skips_validation():
    assert float(jax.jit(lambda c: Params.paper().replace(cx0=c).cx0)(0.5)) == 0.5
    # out-of-range traced values are not (and cannot be) checked
    assert float(jax.jit(lambda c: Params.paper().replace(eps=c).eps)(5.0)) == 5.0
    assert float(jax.jit(lambda u: State.paper().replace(u=u).u)(-1.0)) == -1.0


def test_grad_through_replace():
    g = jax.grad(lambda c: 3.0 * Params.paper().replace(cx1=c).cx1)(0.5)
    assert float(g) == 3.0


def test_vmap_over_params_with_array_field():
    pb = Params.paper().replace(cx0=jnp.array([0.01, 0.02, 0.03]))
    in_axes = jax.tree_util.tree_map(lambda x: 0 if jnp.ndim(x) else None, pb)

    def drag(p: Params, alpha):
        return p.cx0 + p.cx1 * alpha**2

    out = jax.vmap(drag, in_axes=(in_axes, None))(pb, 0.1)
    np.testing.assert_allclose(np.asarray(out), [0.01 + 0.04, 0.02 + 0.04, 0.03 + 0.04], rtol=1e-6)


def test_vmap_constructing_params_inside():
    out = jax.vmap(lambda c: Params.paper().replace(cx0=c).cx0 * 2.0)(jnp.array([0.01, 0.02]))
    np.testing.assert_allclose(np.asarray(out), [0.02, 0.04], rtol=1e-6)


# --------------------------------------------------------------------------- State


@pytest.mark.parametrize("u", [0, 0.0, -1, -1e-9])
def test_state_from_euler_u_must_be_positive(u):
    with pytest.raises(ValueError, match=out_of_range("State", "u", "(0, inf)")) as excinfo:
        State.from_euler(u=u)
    assert got(excinfo) == u


def test_state_from_euler_valid():
    s = State.from_euler(u=0.5, X1=3.0, theta=0.3)
    assert s.u == 0.5 and s.X1 == 3.0
    assert np.asarray(s.q).shape == (4,)


def test_state_replace_u_negative():
    with pytest.raises(ValueError, match=out_of_range("State", "u", "(0, inf)")):
        State.paper().replace(u=-1)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("name", STATE_SCALARS)
def test_state_non_finite_fields(name, value):
    rng = "(0, inf)" if name == "u" else "(-inf, inf)"
    with pytest.raises(ValueError, match=not_finite("State", name, rng)):
        State.from_euler(**{name: value})
    with pytest.raises(ValueError, match=not_finite("State", name, rng)):
        State.paper().replace(**{name: value})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("name", ["theta", "sigma", "psi"])
def test_state_non_finite_euler_angles(name, value):
    with pytest.raises(ValueError, match=not_finite("State", name, "(-inf, inf)")):
        State.from_euler(**{name: value})


def test_state_sigma_at_gimbal_lock_allowed():
    s = State.from_euler(sigma=math.pi / 2)
    assert np.all(np.isfinite(np.asarray(s.q)))


def test_state_q_checks():
    with pytest.raises(ValueError, match=exact("State.q must be a non-zero quaternion (it is normalised on use)")):
        State.paper().replace(q=jnp.zeros(4))
    with pytest.raises(ValueError, match=exact("State.q must have a trailing axis of length 4, got shape (3,)")):
        State.paper().replace(q=jnp.zeros(3))
    with pytest.raises(ValueError, match=not_finite("State", "q", "(-inf, inf)")):
        State.paper().replace(q=jnp.array([1.0, 0.0, jnp.nan, 0.0]))
    # a non-unit quaternion is allowed (normalised on use)
    assert State.paper().replace(q=jnp.array([2.0, 0.0, 0.0, 0.0])).q.shape == (4,)


def test_unknown_state_field():
    fields = "['u', 'phi', 'omega1', 'omega2', 'Omega3', 'X1', 'Y1', 'Z1', 'q']"
    with pytest.raises(ValueError, match=exact(f"State has no field(s) ['theta']; fields are {fields}")):
        State.paper().replace(theta=0.1)
    with pytest.raises(TypeError):  # from_euler is keyword-only with fixed names
        State.from_euler(foo=1.0)


# -------------------------------------------------------------------------- simulate


@pytest.fixture
def params():
    return Params.paper()


@pytest.fixture
def state0():
    return State.paper()


@pytest.mark.parametrize(("t0", "t1"), [(0.0, 0.0), (0.0, -1.0), (2.0, 1.0)])
def test_simulate_t1_not_after_t0(params, state0, t0, t1):
    msg = f"simulate: t1 must be greater than t0 (t0={t0}, t1={t1})"
    with pytest.raises(ValueError, match=exact(msg)):
        jaxboom.simulate(params, state0, t1, t0=t0)


def test_simulate_t_non_finite(params, state0):
    with pytest.raises(ValueError, match=not_finite("simulate", "t1", "(-inf, inf)")):
        jaxboom.simulate(params, state0, math.inf)
    with pytest.raises(ValueError, match=not_finite("simulate", "t0", "(-inf, inf)")):
        jaxboom.simulate(params, state0, 1.0, t0=math.nan)


def test_simulate_ts_not_sorted(params, state0):
    with pytest.raises(ValueError, match=exact("simulate: ts must be non-decreasing")):
        jaxboom.simulate(params, state0, 1.0, ts=[0.5, 0.2])


@pytest.mark.parametrize(
    ("t0", "ts", "shown"),
    [(0.0, [0.5, 2.0], "[0.5, 2.0]"), (0.0, [-0.5, 0.2], "[-0.5, 0.2]"), (0.5, [0.2, 0.8], "[0.2, 0.8]")],
)
def test_simulate_ts_outside_interval(params, state0, t0, ts, shown):
    msg = f"simulate: ts must lie in [t0, t1] = [{t0}, 1.0], got {shown}"
    with pytest.raises(ValueError, match=exact(msg)):
        jaxboom.simulate(params, state0, 1.0, t0=t0, ts=ts)


@pytest.mark.parametrize(("ts", "shape"), [([], "(0,)"), ([[0.1, 0.2]], "(1, 2)")])
def test_simulate_ts_bad_shape(params, state0, ts, shape):
    msg = f"simulate: ts must be a non-empty 1-D array, got shape {shape}"
    with pytest.raises(ValueError, match=exact(msg)):
        jaxboom.simulate(params, state0, 1.0, ts=ts)


def test_simulate_ts_non_finite(params, state0):
    with pytest.raises(ValueError, match=exact("simulate: ts must be finite")):
        jaxboom.simulate(params, state0, 1.0, ts=[0.1, np.nan])


@pytest.mark.parametrize("name", ["rtol", "atol"])
@pytest.mark.parametrize("value", [0.0, -1e-3])
def test_simulate_tolerances_positive(params, state0, name, value):
    rng = "(0, 1]" if name == "rtol" else "(0, inf)"  # a relative tolerance above 1 is meaningless
    with pytest.raises(ValueError, match=out_of_range("simulate", name, rng)) as excinfo:
        jaxboom.simulate(params, state0, 1.0, **{name: value})
    assert got(excinfo) == value


def test_simulate_unknown_model(params, state0):
    msg = "unknown model 'nope'; choose one of ['averaged', 'blade', 'printed', 'strip'] or pass a callable rhs"
    with pytest.raises(ValueError, match=exact(msg)):
        jaxboom.simulate(params, state0, 1.0, model="nope")


def test_simulate_batched_params(state0):
    pb = Params.paper().replace(cx0=np.array([0.01, 0.02]))
    msg = "simulate flies one boomerang but these fields are batched: {'params.cx0': (2,)}"
    with pytest.raises(ValueError, match="^" + re.escape(msg)) as excinfo:
        jaxboom.simulate(pb, state0, 1.0)
    assert "jax.vmap(simulate)" in str(excinfo.value)


def test_simulate_batched_state(params):
    sb = State.paper().replace(u=np.array([1.0, 0.9]))
    msg = "simulate flies one boomerang but these fields are batched: {'state0.u': (2,)}"
    with pytest.raises(ValueError, match="^" + re.escape(msg)) as excinfo:
        jaxboom.simulate(params, sb, 1.0)
    assert "jax.vmap(simulate)" in str(excinfo.value)


@pytest.mark.parametrize("which", ["params", "state0"])
def test_simulate_batch_of_four_is_reported_as_batched(which):
    p, s = Params.paper(), State.paper()
    if which == "params":
        p = p.replace(cx0=np.full(4, 0.01))
        msg = "these fields are batched: {'params.cx0': (4,)}"
    else:
        s = s.replace(u=np.ones(4), X1=np.full(4, 20.0))
        msg = "these fields are batched: {'state0.u': (4,), 'state0.X1': (4,)}"
    with pytest.raises(ValueError, match=re.escape(msg)):
        jaxboom.simulate(p, s, 1.0)


@pytest.mark.parametrize("X1", [0.0, -1.0])
def test_simulate_launch_below_ground(params, X1):
    msg = f"State.X1 must be > 0 when stop_at_ground=True (launch height), got {X1}"
    with pytest.raises(ValueError, match=exact(msg)):
        jaxboom.simulate(params, State.paper().replace(X1=X1), 1.0)


def test_simulate_default_state_is_on_the_ground(params):
    # State.from_euler defaults to X1 = 0: flying it with stop_at_ground=True is an error
    with pytest.raises(ValueError, match=re.escape("State.X1 must be > 0 when stop_at_ground=True")):
        jaxboom.simulate(params, State.from_euler(), 1.0)


def test_simulate_revalidates_state0(params, state0):
    # a State built by tree manipulation bypasses replace(); simulate validates it again
    bad = jax.tree_util.tree_map(lambda x: x, state0)
    object.__setattr__(bad, "u", -1.0)
    with pytest.raises(ValueError, match=out_of_range("State", "u", "(0, inf)")):
        jaxboom.simulate(params, bad, 1.0)


def test_simulate_wrong_types(params, state0):
    with pytest.raises(TypeError, match="^params must be a jaxboom.Params, got dict$"):
        jaxboom.simulate(dict(PAPER), state0, 1.0)
    with pytest.raises(TypeError, match="^state0 must be a jaxboom.State, got Params$"):
        jaxboom.simulate(params, params, 1.0)
