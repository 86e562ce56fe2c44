"""The fused loop: one XLA while loop, lanes of flights, one adaptive step per iteration.

Each iteration advances every lane by one trial step of its own size. A lane whose flight
ends writes its final state, status and metrics into the output arrays and takes the next
pending flight (lane refill), so no lane idles while the slowest flight of a block finishes.

Per accepted step [t, t + h], for each lane:

- **saves**: every save time in (t, t + h] (and t0 itself) is written. With ``save="clip"``
  steps are shortened to end on the next save time, so a saved state is a step end and as
  accurate as the final state. With ``save="dense"`` steps are not shortened and the save is
  the cubic Hermite interpolant through (y_n, f_n) and (y_n+1, f_n+1).
- **metrics** (``metrics=True``): the top height and its time; the largest horizontal
  distance from the launch point; the turn, the first step over which the distance from the
  launch point decreases (its start is ``t_turn``, the distance there ``far_distance``); after
  it, the closest approach to the launch point, found exactly on each step's chord (the arc
  deviates from its chord by h^2 kappa / 8, ~1e-3 l here).
- **events**: ground contact (X1 = 0) by secant-shortened steps until the crossing lands
  within ``atol`` of the ground, then one Newton step along f after the loop (which also gives
  the derivative of the landing point); u < u_min gives STALLED; a non-finite trial step is
  retried with a quarter step and, after 16 such, FAILED; the step limit gives MAX_STEPS.

**Compensated summation in float32.** Each lane's state and time are sums of a few hundred to
a few thousand increments; rounding each sum to float32 (half an ulp, 3e-8 relative, per step)
adds up to errors past the tolerance's. In float32 the loop carries the low part of each sum
(Kahan; Hairer, Lubich & Wanner 2006, sec. VIII.5): ``Y1 = Ya + (dY + cY)``, ``cY1 = (dY + cY)
- (Y1 - Ya)``, and likewise for t, whose low part also enters the time left to the next
target. On the sweep's 100,000 flights (KenCarp4 3e-5 / 3e-8, tau 1000) the final positions
in float32 move from float64's by at most 2.9e-6 relative without it, 5.8e-7 with it
(``BENCHMARKS.md``). In float64 the rounding is far below any tolerance and nothing is carried.

Step sizes are under ``stop_gradient``: forward-mode derivatives are those of the numerical
flight with its accepted steps held fixed.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._layout import W1, W2, W3, layout
from ._tableaus import TABLEAUS, Additive, Explicit

__all__ = ["Config", "solve_block", "initial_step"]

_MAX_NONFINITE = 16
COMPLETED, GROUND, STALLED, MAX_STEPS, FAILED = range(5)  # jaxboom.Status codes


class Config(NamedTuple):
    """Static settings of a solve (hashable: part of the compilation key)."""

    method: str
    rtol: float
    atol: float
    lanes: int
    max_steps: int
    stop_at_ground: bool
    u_min: float
    has_gamma: bool
    save: str  # "clip" | "dense"
    n_save: int  # 0: no saves
    metrics: bool
    devices: int
    layout: str = "semi"  # "semi" (the paper's semi-body rows) | "body" (the full rigid body)
    # lanes j*group .. j*group + group - 1 fly with the step sequence of lane j*group (the
    # lead): the perturbed copies of internal numerical differentiation (._flight)
    group: int = 1
    derivatives: str = "ind"  # forward-mode derivatives: "ind" (._flight) | "ad" (jax.jvp through the loop)
    # the step-size controller also watches the group's tangents, (Y_i - Y_lead) / delta_i
    # (settings row 2 holds each lane's delta; 0 on the lead): see solve_block
    control_tangents: bool = False


def _increment(h, coefs, ks):
    """h sum_j coefs[j] ks[j] (zero coefficients skipped), or None when every one is zero."""
    acc = None
    for c, k in zip(coefs, ks, strict=False):
        if c != 0.0:
            acc = c * k if acc is None else acc + c * k
    return None if acc is None else h * acc


def _combine(Ya, h, coefs, ks):
    """Ya + h sum_j coefs[j] ks[j] (zero coefficients skipped; one fused kernel)."""
    d = _increment(h, coefs, ks)
    return Ya if d is None else Ya + d


def _step_explicit(tab: Explicit, f, Ya, t, h):
    ks = [f(Ya, t)]
    for row, c in zip(tab.a, tab.c, strict=True):
        dz = _increment(h, row, ks)
        ks.append(f(Ya if dz is None else Ya + dz, t + c * h))
    if tab.fsal:  # the last stage is evaluated at y1 (its row is b): f(y1) comes free
        dy, f1 = dz, ks[-1]
    else:
        dy, f1 = _increment(h, tab.b, ks), None
    err = _combine(jnp.zeros_like(Ya), h, tab.e, ks)
    return Ya + dy, err, ks[0], f1, dy


def _step_explicit_rolled(tab: Explicit, f, Ya, t, h, F, fresh):
    """:func:`_step_explicit` with the stages in a ``fori_loop``: the same tableau (all
    coefficients summed), but ``f`` is traced and compiled once instead of once per stage. For
    expensive right-hand sides (the blade-element model: every blade element, its polar and its
    inflow solve) this compiles in a third of the time and runs faster (measured on the
    ``quad``, 4 Gauss points, one 7.9 s flight, together with the polar's loop-free lookup and
    the carried f below: compile 25.4 -> 8.9 s, flight 0.98 -> 0.47 s); cheap right-hand sides
    keep the unrolled form, which XLA fuses across stages.

    First same as last: ``F`` is f(Ya) carried from the last accepted step (``fresh``: per
    lane, F is valid). When every lane's is, stage 0 is skipped (one evaluation of f per step
    saved: 1 of 7 for Dopri5); otherwise the loop starts at stage 0 and evaluates it for all.
    """
    s = len(tab.a) + 1
    A = np.zeros((s, s))
    for i, row in enumerate(tab.a):
        A[i + 1, : len(row)] = row
    A = jnp.asarray(A, Ya.dtype)
    c = jnp.asarray((0.0,) + tuple(tab.c), Ya.dtype)
    ks = jnp.zeros((s,) + Ya.shape, Ya.dtype)
    carried = tab.fsal and F is not None
    if carried:
        ks = ks.at[0].set(F)

    def weighted(w, ks):
        """sum_j w_j ks_j, term by term in stage order, as the unrolled step sums (a dot
        product's summation order is XLA's choice). XLA may still round f itself differently at
        another vector width: a flight can take a few other steps in a batch than alone
        (measured: 807 and 811 of a body flight at rtol 1e-6, alone and in 3 lanes)."""
        acc = w[0] * ks[0]
        for j in range(1, s):
            acc = acc + w[j] * ks[j]
        return acc

    def stage(i, ks):
        z = jnp.where(i == 0, Ya, Ya + h * weighted(A[i], ks))
        return ks.at[i].set(f(z, t + c[i] * h))

    first = jnp.where(jnp.all(fresh), 1, 0) if carried else 0
    ks = jax.lax.fori_loop(first, s, stage, ks)
    k0 = ks[0]
    if tab.fsal:  # the last row of a is b: y1 is the last stage's point and f(y1) its slope
        dy, f1 = h * weighted(A[s - 1], ks), ks[s - 1]
    else:
        dy, f1 = h * weighted(jnp.asarray(tab.b + (0.0,) * (s - len(tab.b)), Ya.dtype), ks), None
    err = h * weighted(jnp.asarray(tab.e, Ya.dtype), ks)
    return Ya + dy, err, k0, f1, dy


def _rotate_solve(Ya, a):
    """Rows W1, W2 replaced by (I - a R)^-1 (w1, w2), R = [[0, -1], [1, 0]]: a 2x2 closed form."""
    w1, w2 = Ya[W1], Ya[W2]
    d = 1.0 / (1.0 + a * a)
    return Ya.at[W1].set((w1 - a * w2) * d).at[W2].set((a * w1 + w2) * d)


def _step_additive(tab: Additive, f, Ya, t, h, J):
    """IMEX step: the gyroscopic part of (omega1, omega2), frozen at the step start, is implicit.

    f = f_E + f_I with f_I = (-Om omega2, Om omega1), Om = J Omega3(t_n): each implicit stage
    is a closed-form 2x2 solve (a rotation-scaling). The split is exact for any frozen Om, so
    the method keeps its order; the omega error is Shampine-filtered through (I - h gamma A)^-1.

    f_I is zero outside the rows (omega1, omega2), so a stage is combined as
    Ya + h sum_j ae_ij f_j + h sum_j (ai_ij - ae_ij) f_I,j, the second sum on those two rows
    only (f_E,j = f_j - f_I,j is never formed on all rows): the same stage values to rounding
    (final positions of the paper's flight move by 3e-12), fewer operations per stage.
    """
    Om = J * Ya[W3]
    a = h * tab.gamma * Om
    f0 = f(Ya, t)
    fs = [f0]
    gyro = [(-Om * Ya[W2], Om * Ya[W1])]  # f_I on rows (W1, W2)
    for ae, ai, c in zip(tab.ae, tab.ai, tab.c, strict=True):
        z = _combine(Ya, h, ae, fs)
        d = [x - y for x, y in zip(ai, ae, strict=False)]
        w1 = _combine(z[W1], h, d, [g[0] for g in gyro])
        w2 = _combine(z[W2], h, d, [g[1] for g in gyro])
        z = _rotate_solve(z.at[W1].set(w1).at[W2].set(w2), a)
        fs.append(f(z, t + c * h))
        gyro.append((-Om * z[W2], Om * z[W1]))
    dy = _increment(h, tab.b, fs)
    err = _rotate_solve(_combine(jnp.zeros_like(Ya), h, tab.e, fs), a)
    return Ya + dy, err, f0, None, dy


def _stepper(method, rolled: bool = False):
    """``(step(f, Ya, t, h, J, F, fresh) -> (y1, err, f0, f1, dy), order)``; ``F``/``fresh``: the
    carried f(Ya) of the rolled explicit form (ignored by the others). ``dy`` is the increment,
    ``y1 = Ya + dy``: the loop's compensated summation needs it before it is rounded into y1."""
    tab = TABLEAUS[method]
    if isinstance(tab, Explicit):
        if rolled:
            return (lambda f, Ya, t, h, J, F, fresh: _step_explicit_rolled(tab, f, Ya, t, h, F, fresh)), tab.order
        return (lambda f, Ya, t, h, J, F, fresh: _step_explicit(tab, f, Ya, t, h)), tab.order
    return (lambda f, Ya, t, h, J, F, fresh: _step_additive(tab, f, Ya, t, h, J)), tab.order


def _hermite(y0, y1, f0, f1, h, s):
    """Cubic Hermite interpolant at s in [0, 1] of the step (y0, f0) -> (y1, f1) of length h."""
    s2, s3 = s * s, s * s * s
    return (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * f0 + (3 * s2 - 2 * s3) * y1 + (s3 - s2) * h * f1


def initial_step(f, P, Y0, t0, t_span, cfg: Config, k=1.0):
    """Hairer, Norsett & Wanner (1993), sec. II.4, vectorised over the columns (``k``: the
    tolerance factor, scalar or per column)."""
    rows = np.asarray(layout(cfg.layout, cfg.has_gamma).norm)
    order = TABLEAUS[cfg.method].order
    sc = (cfg.atol + cfg.rtol * jnp.abs(Y0[rows])) * k
    d0 = jnp.sqrt(jnp.mean((Y0[rows] / sc) ** 2, axis=0))

    def first_guess(f0):
        d1 = jnp.sqrt(jnp.mean((f0[rows] / sc) ** 2, axis=0))
        return jnp.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / jnp.where(d1 > 0, d1, 1.0)), d1

    def evaluation(i, c):  # i = 0: f0 = f(Y0); i = 1: f1 = f(Y0 + h0 f0)
        f0, _, h = c
        fy = f(P, Y0 + h * f0, t0 + h)
        f0 = jnp.where(i == 0, fy, f0)
        return f0, fy, jnp.where(i == 0, first_guess(f0)[0], h)

    # one trace of the derivative for both evaluations (a model's loads trace in seconds)
    zero = jnp.zeros_like(Y0)
    f0, f1, h0 = jax.lax.fori_loop(0, 2, evaluation, (zero, zero, jnp.zeros_like(d0 * t_span)))
    d1 = first_guess(f0)[1]
    d2 = jnp.sqrt(jnp.mean(((f1 - f0)[rows] / sc) ** 2, axis=0)) / h0
    dm = jnp.maximum(d1, d2)
    h1 = jnp.where(dm <= 1e-15, jnp.maximum(1e-6, h0 * 1e-3), (0.01 / jnp.where(dm > 0, dm, 1.0)) ** (1.0 / order))
    h = jnp.minimum(jnp.minimum(100 * h0, h1), t_span)
    return jnp.where(jnp.isfinite(h) & (h > 0), h, 1e-6 * t_span)


class _Metrics(NamedTuple):
    top: jax.Array
    t_top: jax.Array
    max_range: jax.Array
    turned: jax.Array
    t_turn: jax.Array
    far: jax.Array
    closest: jax.Array
    t_closest: jax.Array
    cx: jax.Array
    cy: jax.Array
    cz: jax.Array


def _metrics_init(Y0, t0, pos):
    X, Y, Z = pos
    z = jnp.zeros_like(Y0[X])
    inf = jnp.full_like(z, jnp.inf)
    return _Metrics(Y0[X], t0 + z, z, jnp.zeros(z.shape, bool), t0 + z, z, inf, t0 + z, Y0[X], Y0[Y], Y0[Z])


def _metrics_update(m: _Metrics, accept, launch, Ya, Y1, t, h, pos):
    """Fold one accepted step [t, t + h] from Ya to Y1 into the running metrics.

    ``pos`` = (height, horizontal, horizontal) rows; the metrics' points are in that order.
    """
    X = pos[0]
    r0 = [Ya[i] - launch[j] for j, i in enumerate(pos)]
    r1 = [Y1[i] - launch[j] for j, i in enumerate(pos)]
    d0 = sum(a * a for a in r0)
    d1 = sum(a * a for a in r1)
    higher = accept & (Y1[X] > m.top)
    top = jnp.where(higher, Y1[X], m.top)
    t_top = jnp.where(higher, t + h, m.t_top)
    max_range = jnp.where(accept, jnp.maximum(m.max_range, jnp.hypot(r1[1], r1[2])), m.max_range)
    turn_now = accept & ~m.turned & (d1 < d0)
    turned = m.turned | turn_now
    t_turn = jnp.where(turn_now, t, m.t_turn)
    far = jnp.where(turn_now, jnp.sqrt(d0), m.far)
    dv = [b - a for a, b in zip(r0, r1, strict=True)]
    dv2 = sum(a * a for a in dv)
    s = jnp.clip(-sum(a * b for a, b in zip(r0, dv, strict=True)) / jnp.where(dv2 > 0, dv2, 1.0), 0.0, 1.0)
    p = [a + s * b for a, b in zip(r0, dv, strict=True)]
    dseg = jnp.sqrt(sum(a * a for a in p))
    closer = accept & turned & (dseg < m.closest)
    pick = lambda new, old: jnp.where(closer, new, old)
    return _Metrics(
        top,
        t_top,
        max_range,
        turned,
        t_turn,
        far,
        pick(dseg, m.closest),
        pick(t + s * h, m.t_closest),
        pick(p[0] + launch[0], m.cx),
        pick(p[1] + launch[1], m.cy),
        pick(p[2] + launch[2], m.cz),
    )


def _metrics_finish(m: _Metrics, launch, Ya, t, pos):
    """A flight that never turned: its end point stands for the turn and the closest return."""
    X, Y, Z = pos
    d = jnp.sqrt(sum((Ya[i] - launch[j]) ** 2 for j, i in enumerate(pos)))
    keep = m.turned
    pick = lambda old, new: jnp.where(keep, old, new)
    return m._replace(
        t_turn=pick(m.t_turn, t),
        far=pick(m.far, d),
        closest=pick(m.closest, d),
        t_closest=pick(m.t_closest, t),
        cx=pick(m.cx, Ya[X]),
        cy=pick(m.cy, Ya[Y]),
        cz=pick(m.cz, Ya[Z]),
    )


def solve_block(f, J_of, Pall, Y0all, settings, ts_all, t0, t1, cfg: Config):
    """Fly every column of (Pall (NP, N), Y0all (NS, N)) with ``cfg.lanes`` lanes.

    ``settings`` (2, N): each flight's first step and its tolerance factor, which multiplies
    ``cfg.rtol`` and ``cfg.atol`` (an array, not part of the compilation key: one compiled
    loop flies at any tolerance, and the flights of a batch may differ). With
    ``cfg.control_tangents`` (and ``cfg.group > 1``) a third row holds each lane's perturbation
    delta_i (0 on a group's lead), and the controller's error is the largest over the group of
    the lead's norm and, for each perturbed lane, the norm of its tangent's error estimate

        || (err_i - err_lead) / delta_i  /  (atol + rtol |(Y_i - Y_lead) / delta_i|) ||_rms,

    which is what a solver would apply to the variational equations flown with the flight (the
    tangent rows in the error norm, as diffrax does for any augmented system). The scale has a
    floor of 16 eps |Y| (times 1 / delta): below it the lanes' difference is rounding.

    ``f(P, Y, t)`` is the derivative on rows; ``J_of(P)`` the inertia ratio row (for the IMEX
    split). ``ts_all``: (N, n_save) save times per flight (ignored when ``cfg.n_save == 0``).
    Returns a dict of output arrays with the flight axis last (states) or first (the rest).
    """
    lay = layout(cfg.layout, cfg.has_gamma)
    rolled = cfg.layout == "body"
    fsal = rolled and isinstance(TABLEAUS[cfg.method], Explicit) and TABLEAUS[cfg.method].fsal
    step, order = _stepper(cfg.method, rolled=rolled)
    if not lay.imex and not isinstance(TABLEAUS[cfg.method], Explicit):
        raise ValueError(f"method {cfg.method!r} needs the semi-body layout; use an explicit method")
    rows = np.asarray(lay.norm)
    ns = lay.n_rows
    pos = lay.pos
    X = pos[0]
    rtol, atol = cfg.rtol, cfg.atol
    n = Y0all.shape[1]
    g = cfg.group
    if n % g:
        raise ValueError(f"the number of flights ({n}) must be a multiple of the group ({g})")
    lanes = max(g, min(cfg.lanes, n) // g * g)

    def lead(a):
        """Each group's lead value on all its lanes (the identity without groups)."""
        return a if g == 1 else jnp.repeat(a.reshape(-1, g)[:, 0], g)

    def all_of(a):
        return a if g == 1 else jnp.repeat(jnp.all(a.reshape(-1, g), axis=1), g)

    control = cfg.control_tangents and g > 1
    if control and settings.shape[0] < 3:
        raise ValueError("control_tangents needs each lane's delta in settings row 2")

    def lead_cols(a):
        """(rows, lanes): each group's lead column on all its lanes."""
        return jnp.repeat(a.reshape(a.shape[0], -1, g)[:, :, 0], g, axis=1)

    dtype = Y0all.dtype
    # compensated summation of the state and time in float32 (module docstring)
    compensate = jnp.finfo(dtype).eps > 1e-10
    n_save = cfg.n_save
    zf = jnp.zeros(lanes, dtype)
    zi = jnp.zeros(lanes, jnp.int32)
    inf = jnp.asarray(jnp.inf, dtype)
    out = dict(
        Y=jnp.zeros((ns, n + 1), dtype),
        t=jnp.zeros(n + 1, dtype),
        status=jnp.zeros(n + 1, jnp.int32),
        steps=jnp.zeros(n + 1, jnp.int32),
    )
    if n_save:
        out["save"] = jnp.full((ns, n + 1, n_save), inf, dtype)
    # first same as last: f at each flight's last point comes from the loop, for the landing
    # step below (no evaluation of f after the loop: one trace and compilation of f fewer)
    land_f = fsal and cfg.stop_at_ground
    if land_f:
        out["F"] = jnp.zeros((ns, n + 1), dtype)
    if cfg.metrics:
        out["metrics"] = _Metrics(*(jnp.zeros(n + 1, a.dtype) for a in _metrics_init(Y0all[:, :1], t0 + zf[:1], pos)))
    carry = dict(
        t=zf + t0,
        h=settings[0, :lanes],
        k=settings[1, :lanes],
        Y=Y0all[:, :lanes],
        P=Pall[:, :lanes],
        idx=jnp.arange(lanes, dtype=jnp.int32),
        n_try=zi,
        n_acc=zi,
        n_bad=zi,
        next=jnp.asarray(lanes, jnp.int32),
        out=out,
    )
    if n_save:
        carry["j"] = zi
    if control:
        carry["dl"] = settings[2, :lanes]
    if compensate:
        carry["cY"] = jnp.zeros_like(carry["Y"])
        carry["ct"] = zf
    if fsal:  # f at each lane's point, valid where "fresh" (first same as last)
        carry["F"] = jnp.zeros_like(carry["Y"])
        carry["fresh"] = jnp.zeros(lanes, bool)
    if cfg.metrics:
        carry["m"] = _metrics_init(Y0all[:, :lanes], t0 + zf, pos)
        carry["launch"] = Y0all[np.asarray(pos), :lanes]

    def next_save_time(idx, j):
        g = jnp.clip(idx, 0, n - 1)
        jj = jnp.clip(j, 0, n_save - 1)
        return jnp.where((j < n_save) & (idx < n), ts_all[g, jj], inf)

    def cond(c):
        return jnp.any(c["idx"] < n)

    def body(c):
        active = c["idx"] < n
        Ya, t, P = c["Y"], c["t"], c["P"]
        fl = lambda Yx, tx: f(P, Yx, tx)
        clip_saves = bool(n_save) and cfg.save == "clip"
        t_target = jnp.minimum(t1, next_save_time(c["idx"], c["j"])) if clip_saves else t1 + zf
        h_prop = c["h"]
        # the time left: t + ct is the lane's time, ct the low part of its compensated sum
        left = (t_target - t) - c["ct"] if compensate else t_target - t
        hit = h_prop >= left
        h = jnp.where(hit, left, h_prop)
        if fsal:  # idle lanes (no flight left) do not force a fresh evaluation
            F_in, fresh_in = c["F"], c["fresh"] | ~active
        else:
            F_in = fresh_in = None
        Y1, err, f0, f1, dY = step(fl, Ya, t, h, None if J_of is None else J_of(P), F_in, fresh_in)
        if compensate:  # Kahan: the low part of each accepted increment carries to the next
            dY = dY + c["cY"]
            Y1 = Ya + dY
            cY1 = dY - (Y1 - Ya)
        f_ends = (f0, f1)  # before the save block below reuses the name f1
        kt = c["k"]  # this lane's tolerance factor
        sc = atol * kt + rtol * kt * jnp.maximum(jnp.abs(Ya[rows]), jnp.abs(Y1[rows]))
        e = lead(jax.lax.stop_gradient(jnp.sqrt(jnp.mean((err[rows] / sc) ** 2, axis=0))))
        if control:  # the tangents' error too (docstring): the group's largest
            dE, dYa, dY1 = (jax.lax.stop_gradient(a - lead_cols(a))[rows] for a in (err, Ya, Y1))
            big = jnp.maximum(jnp.abs(Ya[rows]), jnp.abs(Y1[rows]))
            fin = jnp.finfo(dtype)
            sct = kt * (atol * c["dl"] + rtol * jnp.maximum(jnp.abs(dYa), jnp.abs(dY1)))
            sct = sct + 16 * fin.eps * big + fin.tiny
            et = jax.lax.stop_gradient(jnp.sqrt(jnp.mean((dE / sct) ** 2, axis=0)))
            e = jnp.repeat(jnp.max(jnp.maximum(e, et).reshape(-1, g), axis=1), g)
        finite = all_of(jnp.isfinite(e) & jnp.all(jnp.isfinite(Y1), axis=0))
        ok = active & finite & (e <= 1.0)
        if cfg.stop_at_ground:
            x0, x1 = lead(jax.lax.stop_gradient(Ya[X])), lead(jax.lax.stop_gradient(Y1[X]))
            crossing = ok & (x1 < 0)
            landed = crossing & (-x1 <= atol * lead(kt))
            secant = crossing & ~landed
        else:
            landed = secant = jnp.zeros(lanes, bool)
        accept = ok & ~secant
        h_s = jax.lax.stop_gradient(h)
        fac = jnp.clip(0.9 * jnp.where(e > 0, e, 1e-10) ** (-1.0 / order), 0.2, 10.0)
        h_new = jnp.where(finite, h_s * fac, 0.25 * h_s)
        if cfg.stop_at_ground:
            h_new = jnp.where(secant, h_s * x0 / (x0 - x1), h_new)
        h_new = jnp.where(accept, h_new, jnp.minimum(h_new, h_s))
        if clip_saves:  # a step shortened to land on a save time does not shrink the next one
            h_new = jnp.where(accept & hit & (t_target < t1), jnp.maximum(h_new, jax.lax.stop_gradient(h_prop)), h_new)
        if compensate:
            dt = h + c["ct"]
            t_sum = t + dt
            t_new = jnp.where(hit, t_target, t_sum)
            ct1 = jnp.where(hit, 0.0, dt - (t_sum - t))
        else:
            t_new = jnp.where(hit, t_target, t + h)
        o = dict(c["out"])
        new = dict(c)
        if n_save:
            j = c["j"]
            need_f1 = cfg.save == "dense"
            if need_f1 and f1 is None:
                any_pending = jnp.any(accept & (next_save_time(c["idx"], j) <= t_new))
                f1 = jax.lax.cond(any_pending, lambda: fl(Y1, t_new), lambda: jnp.zeros_like(Y1))
            elif not need_f1:
                f1 = f0  # unused: clip mode saves at step ends, where the Hermite weight of f1 is 0
            h_safe = jnp.where(h > 0, h, 1.0)

            def pend(jj):
                return accept & (next_save_time(c["idx"], jj) <= t_new)

            def s_cond(sc_):
                return jnp.any(pend(sc_[0]))

            def s_body(sc_):
                jj, buf = sc_
                p = pend(jj)
                ts_j = next_save_time(c["idx"], jj)
                s = jnp.where(h > 0, jnp.clip((ts_j - t) / h_safe, 0.0, 1.0), 1.0)
                yv = _hermite(Ya, Y1, f0, f1, h, s)
                slot = jnp.where(p, c["idx"], n)
                buf = buf.at[:, slot, jnp.clip(jj, 0, n_save - 1)].set(yv)
                return jj + p, buf

            j, o["save"] = jax.lax.while_loop(s_cond, s_body, (j, o["save"]))
        if cfg.metrics:
            new["m"] = _metrics_update(c["m"], accept, c["launch"], Ya, Y1, t, h, pos)
        t = jnp.where(accept, t_new, t)
        Ya = jnp.where(accept, Y1, Ya)
        n_try = c["n_try"] + active
        n_acc = c["n_acc"] + accept
        n_bad = c["n_bad"] + (active & ~finite)
        done = accept & hit & (t_target >= t1)
        stalled = accept & lead(lay.speed(Ya) < cfg.u_min)
        failed = n_bad > _MAX_NONFINITE
        maxed = n_try >= cfg.max_steps
        status = jnp.full(lanes, COMPLETED, jnp.int32)
        status = jnp.where(stalled, STALLED, status)
        status = jnp.where(landed, GROUND, status)
        status = jnp.where(maxed & ~(done | landed | stalled), MAX_STEPS, status)
        status = jnp.where(failed, FAILED, status)
        finished = active & (done | landed | stalled | failed | maxed)
        # the lanes fly on; the finished ones are written out and refilled one by one below
        new.update(t=t, h=h_new, Y=Ya, n_try=n_try, n_acc=n_acc, n_bad=n_bad)
        if compensate:
            new["cY"] = jnp.where(accept, cY1, c["cY"])
            new["ct"] = jnp.where(accept, ct1, c["ct"])
        if n_save:
            new["j"] = j
        if fsal:  # f(y1) of an accepted step is f at the new point
            new["F"] = jnp.where(accept, f_ends[1], f_ends[0])
            new["fresh"] = jnp.ones(lanes, bool)

        def retire(s):
            """Write the first finished lane's flight out and give the lane the next pending one
            (or leave it idle). A few lanes finish per iteration (about lanes / steps per
            flight), so this per-lane loop of in-place column writes costs far less than
            scattering and gathering every lane's columns on every iteration."""
            todo, nl, o = s
            i = jnp.argmax(todo)
            col = c["idx"][i]
            o = dict(o)
            o["Y"] = o["Y"].at[:, col].set(Ya[:, i])
            o["t"] = o["t"].at[col].set(t[i])
            o["status"] = o["status"].at[col].set(status[i])
            o["steps"] = o["steps"].at[col].set(n_acc[i])
            if land_f:  # f(Y1) of the accepted last step: f at the point written above
                o["F"] = o["F"].at[:, col].set(new["F"][:, i])
            if cfg.metrics:
                mi = _Metrics(*(a[i] for a in new["m"]))
                fin = _metrics_finish(mi, c["launch"][:, i], Ya[:, i], t[i], pos)
                o["metrics"] = _Metrics(*(buf.at[col].set(v) for buf, v in zip(o["metrics"], fin, strict=True)))
            # refill: lanes in lane order take the pending flights in order (a group's lanes
            # finish together and take consecutive flights)
            g = jnp.minimum(nl["next"], n - 1)
            take = nl["next"] < n
            y0 = Y0all[:, g]
            nl = dict(nl)
            nl["idx"] = nl["idx"].at[i].set(jnp.where(take, nl["next"], n))
            nl["next"] = nl["next"] + 1
            # an idle lane (no flight left) gets the last flight's start too: finite, never written
            nl["t"] = nl["t"].at[i].set(t0)
            nl["h"] = nl["h"].at[i].set(settings[0, g])
            nl["k"] = nl["k"].at[i].set(settings[1, g])
            if control:
                nl["dl"] = nl["dl"].at[i].set(settings[2, g])
            nl["Y"] = nl["Y"].at[:, i].set(y0)
            if compensate:
                nl["cY"] = nl["cY"].at[:, i].set(0.0)
                nl["ct"] = nl["ct"].at[i].set(0.0)
            nl["P"] = nl["P"].at[:, i].set(Pall[:, g])
            for key in ("n_try", "n_acc", "n_bad") + (("j",) if n_save else ()):
                nl[key] = nl[key].at[i].set(0)
            if fsal:  # a refilled lane has no f at its point yet
                nl["fresh"] = nl["fresh"].at[i].set(False)
            if cfg.metrics:
                m0 = _metrics_init(y0[:, None], jnp.full((1,), t0, dtype), pos)
                nl["m"] = _Metrics(*(a.at[i].set(b[0]) for a, b in zip(nl["m"], m0, strict=True)))
                nl["launch"] = nl["launch"].at[:, i].set(y0[np.asarray(pos)])
            return todo.at[i].set(False), nl, o

        keys = ["idx", "next", "t", "h", "k", "Y", "P", "n_try", "n_acc", "n_bad"]
        keys += (["dl"] if control else []) + (["j"] if n_save else []) + (["fresh"] if fsal else [])
        keys += ["m", "launch"] if cfg.metrics else []
        keys += ["cY", "ct"] if compensate else []
        _, lane, o = jax.lax.while_loop(lambda s: jnp.any(s[0]), retire, (finished, {k: new[k] for k in keys}, o))
        new.update(lane, out=o)
        return new

    c = jax.lax.while_loop(cond, body, carry)
    o = c["out"]
    res = dict(Y=o["Y"][:, :n], t=o["t"][:n], status=o["status"][:n], steps=o["steps"][:n])
    if n_save:
        res["save"] = o["save"][:, :n]
    if cfg.metrics:
        res["metrics"] = _Metrics(*(a[:n] for a in o["metrics"]))
    if cfg.stop_at_ground:
        # One Newton step onto X1 = 0 along f: moves the point by at most ~atol, and its
        # tangent is the implicit-function derivative of the landing point.
        ground = res["status"] == GROUND
        F = o["F"][:, :n] if land_f else f(Pall, res["Y"], res["t"])
        dtau = jnp.where(ground, -res["Y"][X] / jnp.where(ground, F[X], 1.0), 0.0)
        res["Y"] = jnp.where(ground, res["Y"] + dtau * F, res["Y"])  # other lanes untouched
        res["t"] = res["t"] + dtau
    return res
