"""Fit a tracked flight: positions in metres from video, a real boomerang, an unmeasured release.

:func:`fit_track` (also ``jaxboom.fit(case, throw, t_s, xyz_m, ...)``) estimates the release of a
body model (a preset, a case file or a :class:`jaxboom.Case`) together with chosen geometric or
aerodynamic fields (:data:`jaxboom._cases.MODEL_FIELDS`: ``cl_scale``, ``cd_scale``, ``pitch``,
...) from positions ``xyz_m`` (n, 3) tracked at times ``t_s`` (n,).

The model of an observation: p(t_i) = p_sim(t_i - t_offset) + (x_offset, y_offset, 0), where
p_sim is the flight released at the origin at height ``height`` (m) with the :class:`Throw`'s
speed, spin and angles, ``t_offset`` (s) is the release time on the tracker's clock and
(``x_offset``, ``y_offset``) (m) the release point. p_sim between the flight's dense saves
(``save_dt``) is the cubic Hermite interpolant of the saved positions and velocities (error
O(save_dt^4): under a micrometre at 0.01 s), so it is differentiable in ``t_offset`` too.
After a landing the flight stays at its landing point.

The residuals (p - observed) / sigma are minimised by Levenberg-Marquardt with Marquardt scaling
(the one of :func:`jaxboom.fit`), with forward-mode Jacobians through the flight (one tangent per
field). The standard errors are Gauss-Newton: cov = s^2 (J^T J)^-1, s^2 = RSS / (3n - p) unless
``sigma`` is given. A field is reported as **not identifiable** when its relative standard
error is above 50%, its correlation with another field exceeds 0.999 in magnitude, or J^T J is
numerically singular along it.
"""

from __future__ import annotations

import csv
import math
import pathlib
from collections.abc import Sequence
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._body import Throw
from ._cases import MODEL_FIELDS, Case, Rebuild, model_builder
from ._checks import check_count, check_path, check_scalar, real_array
from ._options import Integrator, resolve_integrator

__all__ = ["fit_track", "TrackFit", "load_track", "synthetic_track", "RELEASE_FIELDS", "TRACK_FIELDS"]

#: release fields of a tracked fit, with their units and the scale of one LM unit
RELEASE_FIELDS = {
    "speed": ("m/s", 1.0),
    "spin": ("rev/s", 1.0),
    "layover": ("deg", 1.0),
    "elevation": ("deg", 1.0),
    "direction": ("deg", 1.0),
    "disc_angle": ("deg", 1.0),
    "height": ("m", 0.1),
    "x_offset": ("m", 0.1),
    "y_offset": ("m", 0.1),
    "t_offset": ("s", 0.01),
}

#: the fields of the default fit: the release and two aerodynamic scale factors
TRACK_FIELDS = tuple(RELEASE_FIELDS) + ("cl_scale", "cd_scale")

_THROW_KEYS = ("speed", "spin", "layover", "elevation", "direction", "disc_angle", "height")


def _scale(name: str) -> float:
    if name in RELEASE_FIELDS:
        return RELEASE_FIELDS[name][1]
    unit = MODEL_FIELDS[name]
    return {"deg": 1.0, "m": 0.01, "kg": 0.001, "": 0.01}[unit]


class TrackFit(NamedTuple):
    """What :func:`fit_track` found (SI units and degrees).

    Example:
        >>> jb.TrackFit._fields[:4]   # fit_track's example shows one filled in
        ('case', 'throw', 'fields', 'values')

    Attributes:
        case: the fitted boomerang and release as a :class:`jaxboom.Case`.
        throw: the fitted :class:`jaxboom.Throw`.
        fields: the fitted fields, in the order of the matrices.
        values: {field: estimate}.
        stderr: {field: Gauss-Newton standard error}.
        covariance: (p, p).
        correlation: (p, p).
        identifiable: {field: False where the data cannot determine it (see the module)}.
        offset: (x_offset m, y_offset m, t_offset s) of the fitted release.
        rms_m: RMS distance of the fitted track from the observations, m.
        sigma_m: the noise level used (given, or from the residuals), m.
        n_steps: Levenberg-Marquardt iterations.
        converged: the stopping rule was met.
        condition: condition number of the correlation matrix.
        residuals_m: (n, 3) fitted minus observed, m.
        message: plain words, with the fields that are not identifiable.
        loss_history: 1/2 mean(r^2) at every iteration (r in units of sigma, or m).
    """

    case: Case
    throw: Throw
    fields: tuple
    values: dict
    stderr: dict
    covariance: np.ndarray
    correlation: np.ndarray
    identifiable: dict
    offset: tuple
    rms_m: float
    sigma_m: float
    n_steps: int
    converged: bool
    condition: float
    residuals_m: np.ndarray
    message: str
    loss_history: np.ndarray

    def table(self) -> str:
        """Estimates, standard errors and identifiability, one row per field."""
        lines = [f"{'field':>12} {'estimate':>12} {'stderr':>10}  identifiable"]
        for f in self.fields:
            lines.append(
                f"{f:>12} {self.values[f]:12.6g} {self.stderr[f]:10.3g}  {'yes' if self.identifiable[f] else 'NO'}"
            )
        return "\n".join(lines)


def _hermite(grid_dt, P, V, tau):
    """Cubic Hermite interpolation of positions P (m, 3) with velocities V on a uniform grid."""
    n = P.shape[0]
    j = jnp.clip(jnp.floor(tau / grid_dt).astype(jnp.int32), 0, n - 2)
    s = (tau - j * grid_dt) / grid_dt
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    return (
        h00[:, None] * P[j]
        + (h10 * grid_dt)[:, None] * V[j]
        + h01[:, None] * P[j + 1]
        + (h11 * grid_dt)[:, None] * V[j + 1]
    )


class _TrackProblem(eqx.Module):
    rebuild: Rebuild
    throw: Throw
    theta0: jax.Array
    scale: jax.Array
    t_obs: jax.Array
    xyz: jax.Array
    inv_sigma: jax.Array
    offsets0: jax.Array  # x_offset, y_offset, t_offset when not fitted
    fields: tuple = eqx.field(static=True)
    n_grid: int = eqx.field(static=True)
    grid_dt: float = eqx.field(static=True)
    integrator: Integrator = eqx.field(static=True)

    def unpack(self, theta):
        v = dict(zip(self.fields, (theta[i] for i in range(len(self.fields))), strict=True))
        model = self.rebuild({k: v[k] for k in self.fields if k in MODEL_FIELDS})
        throw = self.throw.replace(**{k: v[k] for k in _THROW_KEYS if k in v})
        off = [v.get(k, self.offsets0[i]) for i, k in enumerate(("x_offset", "y_offset", "t_offset"))]
        return model, throw, off

    def predict(self, theta):
        from ._fly import fly

        model, throw, (xo, yo, to) = self.unpack(theta)
        t_end = (self.n_grid - 1) * self.grid_dt
        grid = jnp.arange(self.n_grid) * self.grid_dt
        f = fly(model, throw, t_end, ts=grid, integrator=self.integrator, devices=1)
        ok = f.reached[:, None]
        P = jnp.where(ok, f.position, f.final.position)
        V = jnp.where(ok, f.state.velocity, 0.0)
        tau = jnp.clip(self.t_obs - to, 0.0, t_end)
        return _hermite(self.grid_dt, P, V, tau) + jnp.stack([xo, yo, jnp.zeros_like(xo)])

    def residuals(self, z, data=None):
        theta = self.theta0 + z * self.scale
        return ((self.predict(theta) - self.xyz) * self.inv_sigma).reshape(-1)

    def res_jac(self, z, data=None):
        jac, r = jax.jacfwd(lambda z_: (lambda r_: (r_, r_))(self.residuals(z_)), has_aux=True)(z)
        return r, jac


@eqx.filter_jit
def _solve(prob: _TrackProblem, z0, max_iter: int, gtol: float, ftol: float):
    from ._fit import _floor, _run_lm

    z, k, hist, converged, r, jac = _run_lm(prob, z0, None, max_iter, gtol, _floor(ftol, z0))
    return z, k, converged, r, jac, hist


def _check_track(who, t_s, xyz_m):
    t = real_array(who, "t_s", t_s)
    p = real_array(who, "xyz_m", xyz_m)
    if t.ndim != 1 or t.shape[0] < 2:
        raise ValueError(f"{who}: t_s must be a 1-D array of at least 2 times (s), got shape {t.shape}")
    if p.shape != (t.shape[0], 3):
        raise ValueError(f"{who}: xyz_m must have shape ({t.shape[0]}, 3) (metres, one row per time), got {p.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
        raise ValueError(f"{who}: t_s and xyz_m must be finite (drop the frames the tracker lost)")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{who}: t_s must be strictly increasing")
    return t, p


def fit_track(
    case,
    t_s,
    xyz_m,
    *,
    throw: Throw | None = None,
    fields: Sequence[str] = TRACK_FIELDS,
    offset=None,
    sigma: float | None = None,
    max_iter: int = 100,
    gtol: float = 1e-12,
    ftol: float | None = None,
    save_dt: float = 0.01,
    rtol: float | None = None,
    atol: float | None = None,
    integrator: Integrator | None = None,
) -> TrackFit:
    """Fit the release and chosen fields of a boomerang to a tracked flight (see the module docstring).

    Args:
        case: the boomerang: a :class:`jaxboom.Case`, a packaged case's name or a ``.toml``
            path (its model's air and aero options are used).
        t_s: (n,) times of the frames, s, strictly increasing (any clock).
        xyz_m: (n, 3) positions, m, world axes (x forward, y left, z up).
        throw: the first guess of the release (default the case's throw).
        fields: what to estimate: release fields (:data:`RELEASE_FIELDS`) and model fields
            (:data:`jaxboom._cases.MODEL_FIELDS`). Default :data:`TRACK_FIELDS`.
        offset: the first guess (x_offset m, y_offset m, t_offset s); default the first frame's
            horizontal position and time (the tracker starts at the release).
        sigma: the tracking noise, m (default: estimated from the residuals).
        max_iter: Levenberg-Marquardt's iteration limit.
        gtol: stop when the gradient's largest component is below this.
        ftol: stop when the relative decrease of the loss, predicted or last gained, is below
            this. Default 0.01 / (3 n): chi^2 would fall by less than 0.01, so the estimates are
            within about 0.1 standard errors of the optimum (finer is integration noise).
        save_dt: s between the flight's dense saves.
        rtol: the flights' relative tolerance (as in :func:`jaxboom.fly`).
        atol: the flights' absolute tolerance.
        integrator: the flights' settings as one :class:`jaxboom.Integrator`.

    Returns:
        A :class:`TrackFit`.

    Raises:
        TypeError: a bad ``case`` or ``throw``.
        ValueError: bad ``t_s``/``xyz_m`` shapes, order or values; an unknown or repeated field;
            a bad ``offset``, ``sigma``, ``max_iter`` or ``save_dt``.

    Example:
        >>> case = jb.load_case("quad", n_elements=4)   # coarse quadrature, for speed
        >>> t, xyz = jb.synthetic_track(case, fps=30.0, duration=4.0, noise_m=0.05, seed=5, offset=(1.0, -0.5, 0.3))
        >>> res = jb.fit_track(case, t, xyz, throw=case.throw.replace(speed=24.0, layover=13.0))
        >>> res.converged, abs(res.values["speed"] - case.throw.speed) < 3 * res.stderr["speed"]
        (True, True)
        >>> round(res.sigma_m, 2)   # m: the tracking noise, estimated
        0.05

        (This example runs in ``tests/test_track.py``, on the compilation of the test's own fit.)
    """
    from ._design import _resolve_case

    case = _resolve_case("fit_track", case)
    t, p = _check_track("fit_track", t_s, xyz_m)
    throw = case.throw if throw is None else throw
    if not isinstance(throw, Throw):
        raise TypeError(f"fit_track: throw must be a jaxboom.Throw (the first guess), got {type(throw).__name__}")
    throw = throw.validate()
    if isinstance(fields, str) or not isinstance(fields, (tuple, list)):
        raise TypeError(f"fit_track: fields must be a tuple of names, got {fields!r}")
    fields = tuple(fields)
    every = list(RELEASE_FIELDS) + list(MODEL_FIELDS)
    if not fields:
        raise ValueError("fit_track: fields must name at least one field")
    for k in fields:
        if k not in every:
            raise ValueError(f"fit_track: fields names {k!r}; choose from {every}")
    if len(set(fields)) != len(fields):
        raise ValueError(f"fit_track: fields names a field twice: {fields}")
    if offset is None:
        offset = (float(p[0, 0]), float(p[0, 1]), float(t[0]))
    off = real_array("fit_track", "offset", offset)
    if off.shape != (3,) or not np.all(np.isfinite(off)):
        raise ValueError(
            f"fit_track: offset must be (x_offset m, y_offset m, t_offset s), 3 finite numbers, got {offset!r}"
        )
    if sigma is not None:
        check_scalar("fit_track", "sigma", sigma, lo=0.0)
    max_iter = check_count("fit_track", "max_iter", max_iter)
    check_scalar("fit_track", "save_dt", save_dt, lo=0.0)
    check_scalar("fit_track", "gtol", gtol, lo=0.0, lo_open=False)
    if ftol is None:
        ftol = 0.01 / (3 * t.shape[0])
    check_scalar("fit_track", "ftol", ftol, lo=0.0, lo_open=False)
    opts = resolve_integrator(
        "fit_track", integrator, loose=dict(rtol=rtol, atol=atol), units="si", default_method="dopri5"
    )
    values, rebuild = model_builder(case)
    start = {"x_offset": off[0], "y_offset": off[1], "t_offset": off[2]}
    start |= {k: float(getattr(throw, k)) for k in _THROW_KEYS}
    start |= values
    theta0 = np.array([start[k] for k in fields])
    span = float(t[-1] - off[2])
    n_grid = int(math.ceil((span + 0.5) / save_dt)) + 2
    prob = _TrackProblem(
        rebuild=rebuild,
        throw=Throw(*(jnp.asarray(v, jnp.result_type(float)) for v in throw)),
        theta0=jnp.asarray(theta0),
        scale=jnp.asarray([_scale(k) for k in fields]),
        t_obs=jnp.asarray(t),
        xyz=jnp.asarray(p),
        inv_sigma=jnp.asarray(1.0 if sigma is None else 1.0 / float(sigma)),
        offsets0=jnp.asarray(off),
        fields=fields,
        n_grid=n_grid,
        grid_dt=float(save_dt),
        integrator=opts,
    )
    z0 = jnp.zeros(len(fields))
    z, k, converged, r, jac, hist = _solve(prob, z0, max_iter, float(gtol), float(ftol))
    z, r, jac = np.asarray(z), np.asarray(r), np.asarray(jac)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(jac))):
        raise ValueError("fit_track: the first guess gives a non-finite track; check the case, throw and offset")
    theta = theta0 + z * np.asarray(prob.scale)
    J = jac / np.asarray(prob.scale)  # d r / d theta
    n_r, n_p = J.shape
    rss = float(np.sum(r * r))
    s2 = 1.0 if sigma is not None else rss / max(n_r - n_p, 1)
    jtj = J.T @ J
    cov = s2 * np.linalg.pinv(jtj, hermitian=True)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = cov / np.outer(np.maximum(sd, 1e-300), np.maximum(sd, 1e-300))
    ev = np.linalg.eigvalsh(corr)
    cond = float(ev[-1] / max(ev[0], 1e-300))
    w, vec = np.linalg.eigh(jtj)
    weak = np.abs(vec[:, w < 1e-10 * max(w[-1], 1e-300)]).max(axis=1, initial=0.0) > 0.3
    ident = {}
    for i, f in enumerate(fields):
        rel = sd[i] / max(abs(theta[i]), _scale(f))
        partner = max((abs(corr[i, j]) for j in range(n_p) if j != i), default=0.0)
        ident[f] = bool(rel <= 0.5 and partner <= 0.999 and not weak[i])
    sig = float(np.sqrt(s2)) if sigma is None else float(sigma)
    resid = r.reshape(-1, 3) / float(prob.inv_sigma)
    model, throw_fit, (xo, yo, to) = prob.unpack(jnp.asarray(theta))
    throw_fit = Throw(*(float(v) for v in throw_fit))
    fitted = case._replace(name=f"{case.name}_fitted", model=model, throw=throw_fit)
    bad = [f for f in fields if not ident[f]]
    msg = f"{'converged' if bool(converged) else 'NOT converged'} after {int(k)} Levenberg-Marquardt iterations"
    msg += f"; RMS {math.sqrt(np.mean(np.sum(resid**2, axis=1))):.3f} m"
    if bad:
        msg += f"; NOT identifiable from these data: {', '.join(bad)} (fix them, or track a longer flight)"
    return TrackFit(
        case=fitted,
        throw=throw_fit,
        fields=fields,
        values={f: float(v) for f, v in zip(fields, theta, strict=True)},
        stderr={f: float(v) for f, v in zip(fields, sd, strict=True)},
        covariance=cov,
        correlation=corr,
        identifiable=ident,
        offset=(float(xo), float(yo), float(to)),
        rms_m=float(math.sqrt(np.mean(np.sum(resid**2, axis=1)))),
        sigma_m=sig,
        n_steps=int(k),
        converged=bool(converged),
        condition=cond,
        residuals_m=resid,
        message=msg,
        loss_history=np.asarray(hist)[: int(k)],
    )


def synthetic_track(
    case,
    throw: Throw | None = None,
    *,
    fps: float = 30.0,
    duration: float = 4.0,
    noise_m: float = 0.05,
    seed: int = 0,
    offset=(0.0, 0.0, 0.0),
    rtol: float = 1e-9,
    atol: float = 1e-9,
) -> tuple[np.ndarray, np.ndarray]:
    """(t_s, xyz_m) of a flight of ``case`` as a tracker would record it: ``fps`` frames a second.

    The flight is released at (x_offset, y_offset, height) at t_offset (``offset``), tracked
    from the release for ``duration`` s (or until it lands), with independent Gaussian noise of
    ``noise_m`` metres on every coordinate (``seed``). Flown at ``rtol``/``atol`` (tight, so the
    reference is far more accurate than the noise).

    Args:
        case: a :class:`jaxboom.Case`, a case name or a path.
        throw: the release (default the case's).
        fps: frames per second.
        duration: s of tracking after the release.
        noise_m: standard deviation of the tracking noise per coordinate, m.
        seed: the noise's random seed.
        offset: (x_offset m, y_offset m, t_offset s) of the release.
        rtol: the flight's relative tolerance.
        atol: the flight's absolute tolerance.

    Returns:
        tuple: ``(t_s, xyz_m)``, (n,) and (n, 3).

    Example:
        >>> case = jb.load_case("quad", n_elements=2, inflow="none")   # crude and cheap, for the example
        >>> t, xyz = jb.synthetic_track(case, fps=10.0, duration=0.3, noise_m=0.0, offset=(0.0, 0.0, 1.0))
        >>> t.round(2).tolist(), xyz.shape
        ([1.0, 1.1, 1.2, 1.3], (4, 3))
    """
    from ._design import _resolve_case
    from ._fly import fly

    case = _resolve_case("synthetic_track", case)
    throw = case.throw if throw is None else throw
    for name, v in (("fps", fps), ("duration", duration)):
        check_scalar("synthetic_track", name, v, lo=0.0)
    check_scalar("synthetic_track", "noise_m", noise_m, lo=0.0, lo_open=False)
    off = real_array("synthetic_track", "offset", offset)
    if off.shape != (3,) or not np.all(np.isfinite(off)):
        raise ValueError(f"synthetic_track: offset must be 3 finite numbers, got {offset!r}")
    tau = np.arange(0.0, float(duration) + 1e-12, 1.0 / float(fps))
    f = fly(case.model, throw, float(tau[-1]), ts=tau, rtol=rtol, atol=atol)
    ok = np.asarray(f.reached)
    p = np.asarray(f.position)[ok] + np.array([off[0], off[1], 0.0])
    rng = np.random.default_rng(seed)
    return tau[ok] + off[2], p + noise_m * rng.standard_normal(p.shape)


def load_track(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a tracked flight from CSV with columns ``t_s, x_m, y_m, z_m`` (extra columns ignored).

    Returns ``(t_s, xyz_m)``: (n,) and (n, 3) numpy arrays, ready for :func:`fit_track`.

    Args:
        path: the CSV file (a header row names the columns; times in s, positions in m).

    Returns:
        tuple: ``(t_s, xyz_m)``.

    Raises:
        FileNotFoundError: no such file.
        ValueError: a missing column, no rows, a cell that is not a number, a non-finite value
            or times not strictly increasing.

    Example:
        >>> import pathlib, tempfile
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "track.csv"
        >>> _ = path.write_text("t_s,x_m,y_m,z_m\\n0.0,0.0,0.0,1.5\\n0.033,0.8,0.0,1.52\\n")
        >>> t, xyz = jb.load_track(path)
        >>> t.tolist(), xyz.shape
        ([0.0, 0.033], (2, 3))
    """
    check_path("load_track", "path", path)
    path = pathlib.Path(path)
    need = ("t_s", "x_m", "y_m", "z_m")
    rows = []
    try:
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            names = [n.strip() for n in (reader.fieldnames or [])]
            if any(c not in names for c in need):
                raise ValueError(f"{path}: needs columns {need}, has {reader.fieldnames}")
            reader.fieldnames = names
            for r in reader:
                try:
                    rows.append([float(r[c]) for c in need])
                except (TypeError, ValueError):
                    raise ValueError(f"{path}, line {reader.line_num}: {', '.join(need)} must be numbers") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text CSV file") from None
    if not rows:
        raise ValueError(f"{path}: no rows")
    a = np.asarray(rows)
    try:
        return _check_track("load_track", a[:, 0], a[:, 1:])
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
