"""Design for Accuracy: a boomerang whose catch point moves least when the throw is off (issue 13).

A thrower's release varies from throw to throw (``jb.THROW_ERRORS``: 1 m/s of speed, 0.5 rev/s
of spin, 2 degrees of layover, direction and disc angle, 1 degree of elevation; one standard
deviation each; this example takes half of each by default, ``--errors 0.5``, with which 99% of
the `quad`'s perturbed throws come back). ``jaxboom.design(objective="accuracy")`` minimises the
mean squared distance of the catch point from the thrower (saturating at 5 m, as the event's
rings do) over a cloud of 256 such throws, flown as one vmapped, differentiated batch at every
step, by moving the blade pitch and coning and the nominal layover (the speed mostly shifts the
mean catch point, which the start already has at the thrower), with Levenberg-Marquardt steps
(``method="gauss-newton"``; ``--method adam`` for the first-order steps).
The design is then measured on 4096 fresh throws that the optimiser never saw (another seed).
Prints before and after, and draws both nominal flights and the two catch-point clouds.

    python examples/design_robust.py [--train 256] [--test 4096] [--steps 8] [--errors 0.5]
                                     [--method gauss-newton] [--learning-rate 0.004]
                                     [--free pitch,coning,layover]
                                     [--out docs/design_robust.png]

``--errors`` scales every standard deviation of ``jb.THROW_ERRORS``.

Coarse quadrature (4 Gauss points per blade, 4 inflow iterations) and flights at rtol 1e-4,
so that it runs in tens of minutes on two cores.
"""

import argparse
import json
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxboom as jb  # noqa: E402

FREE = ("pitch", "coning", "layover")


def stats(m):
    d = np.asarray(m.catch_error_m)
    ok = np.asarray(m.returned)
    xy = np.stack([m.catch_x_m, m.catch_y_m], -1)
    spread = float(np.sqrt(np.trace(np.cov(xy[ok].T)))) if ok.sum() > 2 else float("nan")
    return dict(
        rms_m=float(np.sqrt(np.mean(d**2))),
        median_m=float(np.median(d)),
        within_2m=float(np.mean(d < 2.0)),
        returned=float(np.mean(ok)),
        spread_m=spread,
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--train", type=int, default=256)
    ap.add_argument("--test", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--errors", type=float, default=0.5, help="factor on every release error")
    ap.add_argument("--learning-rate", type=float, default=0.004, help="Adam's (--method adam)")
    ap.add_argument("--method", choices=("adam", "gauss-newton"), default="gauss-newton")
    ap.add_argument("--free", default=",".join(FREE), help="comma-separated fields to design")
    ap.add_argument("--out", default="docs/design_robust.png")
    args = ap.parse_args()
    free = tuple(args.free.split(","))
    errors = {k: v * args.errors for k, v in jb.THROW_ERRORS.items()}
    case = jb.load_case("quad", n_elements=4, inflow_iterations=4)
    integ = jb.Integrator(rtol=1e-4, atol=1e-4)
    t0 = time.perf_counter()
    res = jb.design(
        case,
        objective="accuracy",
        free=free,
        n_throws=args.train,
        steps=args.steps,
        learning_rate=args.learning_rate,
        method=args.method,
        throw_errors=errors,
        integrator=integ,
        progress=True,
    )
    wall = time.perf_counter() - t0
    print(f"\n{res.message} ({wall:.1f} s, compilation included)")
    print(f"{'field':>8} {'start':>10} {'designed':>10}")
    for k in free:
        print(f"{k:>8} {res.start[k]:10.3f} {res.values[k]:10.3f}")
    t_max = res.case.t_max
    train = {"start": stats(res.metrics_start), "designed": stats(res.metrics)}
    t1 = time.perf_counter()
    clouds = {
        label: jb.catch_cloud(c, n=args.test, seed=12345, t_max=t_max, integrator=integ, throw_errors=errors)
        for label, c in (("start", case), ("designed", res.case))
    }
    wall_test = time.perf_counter() - t1
    test = {k: stats(v) for k, v in clouds.items()}
    for name, tab in (("training cloud", train), ("fresh cloud", test)):
        n = args.train if name.startswith("training") else args.test
        for label, s in tab.items():
            print(
                f"{name} ({n} throws), {label:>8}: RMS catch distance {s['rms_m']:.2f} m,"
                f" median {s['median_m']:.2f} m, "
                f"within 2 m {s['within_2m']:.0%}, returned {s['returned']:.0%}, spread {s['spread_m']:.2f} m"
            )
    print(f"(the fresh clouds took {wall_test:.1f} s)")
    out = dict(
        values=res.values,
        start=res.start,
        train=train,
        test=test,
        wall_s=wall,
        wall_test_s=wall_test,
        history=res.history,
        n_train=args.train,
        n_test=args.test,
        errors=errors,
        learning_rate=args.learning_rate,
        method=args.method,
    )
    if args.out:
        from jaxboom.plotting import have_matplotlib, new_figure

        with open(args.out.rsplit(".", 1)[0] + ".json", "w") as fh:
            json.dump(out, fh, indent=1, default=float)
        if not have_matplotlib():
            return
        ts = np.linspace(0.0, t_max, int(t_max * 100) + 1)
        flights = {
            label: jb.fly(c.model, c.throw, t_max, ts=ts) for label, c in (("start", case), ("designed", res.case))
        }
        fig = new_figure(figsize=(13, 5.5), layout="constrained")
        ax = fig.subplots(1, 2)
        for label, col in (("start", "tab:blue"), ("designed", "tab:red")):
            f = flights[label]
            ok = np.asarray(f.reached)
            p = np.asarray(f.position)[ok]
            ax[0].plot(p[:, 1], p[:, 0], color=col, label=f"{label} (nominal throw)")
            m = clouds[label]
            ax[1].scatter(
                m.catch_y_m, m.catch_x_m, s=3, alpha=0.35, color=col, label=f"{label}: RMS {test[label]['rms_m']:.2f} m"
            )
        for a in ax:
            a.plot([0], [0], "k*", ms=12)
            th = np.linspace(0, 2 * np.pi, 100)
            a.plot(2 * np.cos(th), 2 * np.sin(th), ":", color="grey", lw=1)
            a.invert_xaxis()
            a.set_aspect("equal", adjustable="datalim")
            a.set_xlabel("y, left (m)")
            a.set_ylabel("x, forward (m)")
            a.grid(alpha=0.3)
            a.legend(fontsize=8)
        ax[0].set_title("nominal flights, top view")
        ax[1].set_title(f"catch points of {args.test} fresh perturbed throws")
        ax[1].set_xlim(8, -8)
        ax[1].set_ylim(-8, 8)
        fig.suptitle("Accuracy design (jaxboom.design, objective='accuracy')")
        fig.savefig(args.out, dpi=110)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
