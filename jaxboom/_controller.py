"""A PID step-size controller that survives and reports non-finite trial steps.

diffrax's ``PIDController`` rejects a NaN trial step but then computes a NaN step size, so
the solve stalls until ``max_steps`` and the failure is misreported as a step limit. This
wrapper rejects any non-finite trial step and retries with a quarter of the step; after
``max_nonfinite`` non-finite trials in one solve (a healthy solve has a handful at most: a
flight that runs into a region where the model is undefined creeps towards it with ever
shorter accepted steps) it ends the solve with
``RESULTS.dt_min_reached`` (reported by :func:`jaxboom.simulate` as ``Status.FAILED``).
"""

from __future__ import annotations

from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import PyTree


def _all_finite(tree) -> jax.Array:
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(tree)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.array(True)


class GuardedPIDController(diffrax.AbstractAdaptiveStepSizeController):
    """``diffrax.PIDController`` plus rejection of non-finite trial steps (see module doc)."""

    inner: diffrax.PIDController
    max_nonfinite: int = eqx.field(static=True, default=16)

    @property
    def rtol(self):
        return self.inner.rtol

    @property
    def atol(self):
        return self.inner.atol

    @property
    def norm(self) -> Callable[[PyTree], jax.Array]:
        return self.inner.norm

    def wrap(self, direction):
        return GuardedPIDController(self.inner.wrap(direction), self.max_nonfinite)

    def init(self, terms, t0, t1, y0, dt0, args, func, error_order):
        t_next, state = self.inner.init(terms, t0, t1, y0, dt0, args, func, error_order)
        return t_next, (state, jnp.array(0, jnp.int32))

    def adapt_step_size(self, t0, t1, y0, y1_candidate, args, y_error, error_order, controller_state):
        inner_state, n_bad = controller_state
        keep, next_t0, next_t1, made_jump, new_state, result = self.inner.adapt_step_size(
            t0, t1, y0, y1_candidate, args, y_error, error_order, inner_state
        )
        bad = ~(_all_finite(y1_candidate) & _all_finite(y_error))
        n_bad = n_bad + bad.astype(jnp.int32)
        keep = keep & ~bad
        next_t0 = jnp.where(bad, t0, next_t0)
        next_t1 = jnp.where(bad, t0 + 0.25 * (t1 - t0), next_t1)
        new_state = jax.tree_util.tree_map(lambda old, new: jnp.where(bad, old, new), inner_state, new_state)
        result = diffrax.RESULTS.where(n_bad > self.max_nonfinite, diffrax.RESULTS.dt_min_reached, result)
        return keep, next_t0, next_t1, made_jump, (new_state, n_bad), result
