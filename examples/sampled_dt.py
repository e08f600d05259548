"""Largest sampling period dt at which each paper scene stays safe under zero-order hold.

Usage::

    python examples/sampled_dt.py            # all four runs, full horizons, the controller designed for dt
    python examples/sampled_dt.py --old      # today's loop: a dt=None controller held as given
    python examples/sampled_dt.py --quick    # DI explicit law only, coarse bisection (CI)
    python examples/sampled_dt.py --only EU  # the extended unicycle only
    python examples/sampled_dt.py --cases    # dt = 0.05, 0.1, 0.2: designed and today's loop, side by side
    python examples/sampled_dt.py --random 20 --only DI   # the same on 20 random scenes (60 s; EU: 300 s)

By default every trial runs ``mn.simulate(ctrl, x0, t_final, dt=dt)``, which
runs the copy of ``ctrl`` designed for ``dt`` (``ctrl.for_period(dt)``: the
DARE pair, the level of the held interval, the discrete governor; safe between
samples).  ``--old`` runs the controller designed for continuous time, held
over ``dt`` as it is (``simulate_sampled(..., redesign=False)``), which is safe
only as ``dt -> 0``.

It writes a PNG (``--out``) of the min clearance against dt for every dt tried.

"Safe" means: the sampled-data run over the scene's full horizon (60 s for the
double integrator, 300 s for the extended unicycle) integrates to the end,
keeps a positive clearance at every output row (rows every <= 0.01 s, inside
the holds too) and still converges (final error below the acceptance's 0.01
for the double integrator, 0.05 for the extended unicycle): past the
stability limit of the sampled loop a run can stay clear of the circles for a
while and diverge afterwards, which is not safe.  The script scans a geometric
grid of dt, then bisects between the last safe and the first unsafe value to a
relative width of 2 %.  It also
prints, for each dt tried, the min clearance, the worst tube violation
``max(V - d)`` after the tube first held, and the final error.
"""

from __future__ import annotations

import argparse
import os
import warnings

import mininav as mn
from mininav.sim import simulate_sampled

GRID = [0.005, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0]
#: The designed controller: scanned from 0.05 s (a small dt costs many holds, and is not the question).
GRID_DESIGNED = [0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0]
OLD = False


def runs(quick: bool):
    di = mn.scenarios.paper("double_integrator")
    eu = mn.scenarios.paper("extended_unicycle")
    out = [("DI explicit LQR", di, dict(solver=None))]
    if not quick:
        out += [("DI PD filtered (osqp)", di, dict(solver="osqp", nominal=di.nominal()))]
        out += [
            ("EU explicit backstepping", eu, dict(solver=None)),
            ("EU go-to-goal filtered (osqp)", eu, dict(solver="osqp", nominal=eu.nominal())),
        ]
    return out


TOL = {"double_integrator": 0.01, "extended_unicycle": 0.05}


TRIED: dict = {}


def trial(scene, opts, dt, label=""):
    ctrl = scene.controller(**opts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        warnings.simplefilter("ignore", mn.SimulationCheckWarning)
        if OLD:
            tr = simulate_sampled(ctrl, scene.x0, scene.t_final, dt=dt, redesign=False)
        else:
            tr = mn.simulate(ctrl, scene.x0, scene.t_final, dt=dt)
    safe = bool(tr.success and tr.min_clearance > 0.0 and tr.final_error < TOL[scene.name])
    TRIED.setdefault(label, []).append((dt, tr.min_clearance, safe))
    print(
        f"    dt={dt:<8.4g} safe={safe!s:5} min_clearance={tr.min_clearance:+.4f} "
        f"tube_violation={tr.tube_violation():+.2e} final_error={tr.final_error:.3g} "
        f"tau_reached_T={tr.time_tau_reached():.4g} fallbacks={tr.fallback_count}",
        flush=True,
    )
    return safe


def largest_safe(scene, opts, label, grid, width):
    last_safe, first_unsafe = None, None
    for dt in grid:
        if trial(scene, opts, dt, label):
            last_safe = dt
        else:
            first_unsafe = dt
            break
    if first_unsafe is None or last_safe is None:
        return last_safe, first_unsafe
    lo, hi = last_safe, first_unsafe
    while hi / lo > width:
        mid = (lo * hi) ** 0.5
        if trial(scene, opts, mid, label):
            lo = mid
        else:
            hi = mid
    return lo, hi


def cases(only: str) -> None:
    """One line per run and dt in (0.05, 0.1, 0.2), for the designed controller and for today's loop."""
    for label, scene, opts in runs(False):
        if only not in label:
            continue
        for dt in (0.05, 0.1, 0.2):
            for old in (False, True):
                ctrl = scene.controller(**opts)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    if old:
                        tr = simulate_sampled(ctrl, scene.x0, scene.t_final, dt=dt, redesign=False)
                    else:
                        tr = mn.simulate(ctrl, scene.x0, scene.t_final, dt=dt)
                broken = ",".join(b.promise for b in tr.broken) or "-"
                print(
                    f"| {label} | {dt:g} | {'today' if old else 'designed'} | {tr.min_clearance:+.3f} "
                    f"| {broken} | {tr.final_error:.3g} | {tr.time_tau_reached():.4g} "
                    f"| {tr.fallback_count} |",
                    flush=True,
                )


def random_cases(seeds: int, only: str) -> None:
    """Counts over ``seeds`` random scenes per system, dt and law, for both loops."""
    systems = [("DI", "double_integrator", 60.0), ("EU", "extended_unicycle", 300.0)]
    for short, system, t_final in systems:
        if only and only not in short:
            continue
        scenes = [mn.scenarios.random_scene(seed, system) for seed in range(seeds)]
        for dt in (0.05, 0.1, 0.2):
            for kind in ("explicit", "filtered"):
                row = []
                for old in (False, True):
                    hits = tube = 0
                    errors = []
                    for sc in scenes:
                        opts = (
                            dict(solver=None)
                            if kind == "explicit"
                            else dict(solver="osqp", nominal=sc.nominal())
                        )
                        ctrl = sc.controller(**opts)
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            if old:
                                tr = simulate_sampled(ctrl, sc.x0, t_final, dt=dt, redesign=False)
                            else:
                                tr = mn.simulate(ctrl, sc.x0, t_final, dt=dt)
                        hits += int(tr.min_clearance <= 0.0)
                        tube += int(any(b.promise == "tube" for b in tr.broken))
                        errors.append(tr.final_error)
                    row.append((hits, tube, sorted(errors)))
                (h1, t1, e1), (h0, t0, _) = row
                print(
                    f"| {short} random | {dt:g} | {kind} | {seeds} | {h1} / {h0} | {t1} / {t0} "
                    f"| {e1[len(e1) // 2]:.2g} ({e1[-1]:.2g}) |",
                    flush=True,
                )


def plot(out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), layout="constrained")
    for label, rows in TRIED.items():
        rows = sorted(rows)
        dts = [r[0] for r in rows]
        ax.plot(dts, [r[1] for r in rows], "o-", label=label, ms=4)
        bad = [r for r in rows if not r[2]]
        if bad:
            ax.plot([r[0] for r in bad], [r[1] for r in bad], "x", color="tab:red", ms=9)
    ax.axhline(0.0, color="black", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("sampling period dt [s] (zero-order hold)")
    ax.set_ylabel("min clearance [m]")
    ax.set_title("Clearance against the sampling period (x: unsafe or not converged)", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.savefig(out, dpi=130)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        default=os.environ.get("MININAV_QUICK") == "1",
        help="the DI explicit law only, coarse bisection (also MININAV_QUICK=1)",
    )
    ap.add_argument("--only", default="", help="run only the runs whose label contains this text")
    ap.add_argument(
        "--old", action="store_true", help="today's loop: the dt=None controller held as given (no redesign)"
    )
    ap.add_argument("--out", default="sampled_dt.png", help="PNG to write")
    ap.add_argument("--cases", action="store_true", help="the table of dt = 0.05, 0.1, 0.2 (both loops)")
    ap.add_argument("--random", type=int, default=0, help="the --cases counts on this many random scenes")
    args = ap.parse_args(argv)
    if args.random:
        print(
            "| scenes | dt [s] | law | runs | collisions (designed / today) "
            "| tube violations (designed / today) | final error, designed: median (max) |"
        )
        print("|---|---|---|---|---|---|---|")
        random_cases(args.random, args.only)
        return
    if args.cases:
        print(
            "| run | dt [s] | loop | min clearance | broken promises | final error "
            "| tau reaches T [s] | fallbacks |"
        )
        print("|---|---|---|---|---|---|---|---|")
        cases(args.only)
        return
    global OLD
    OLD = args.old
    grid = [0.01, 0.03, 0.05, 0.07, 0.1] if args.quick else (GRID if OLD else GRID_DESIGNED)
    width = 1.1 if args.quick else 1.02
    results = []
    for label, scene, opts in runs(args.quick):
        if args.only not in label:
            continue
        print(f"{label}:", flush=True)
        lo, hi = largest_safe(scene, opts, label, grid, width)
        results.append((label, lo, hi))
    print("\nlargest safe dt (bisection bracket):")
    for label, lo, hi in results:
        print(f"  {label:32s} safe at dt = {lo}, unsafe at dt = {hi}")
    plot(args.out)
    print(f"figure written to {args.out}")


if __name__ == "__main__":
    main()
