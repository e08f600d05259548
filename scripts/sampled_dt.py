"""Largest sampling period dt at which each paper scene stays safe under zero-order hold.

Usage::

    python scripts/sampled_dt.py            # all four runs, full horizons
    python scripts/sampled_dt.py --quick    # DI only
    python scripts/sampled_dt.py --only EU  # the extended unicycle only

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
import warnings

import mininav as mn

GRID = [0.005, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0]


def runs(quick: bool):
    di = mn.scenarios.paper("double_integrator")
    eu = mn.scenarios.paper("extended_unicycle")
    out = [
        ("DI explicit LQR", di, dict(solver=None)),
        ("DI PD filtered (osqp)", di, dict(solver="osqp", nominal=di.nominal())),
    ]
    if not quick:
        out += [
            ("EU explicit backstepping", eu, dict(solver=None)),
            ("EU go-to-goal filtered (osqp)", eu, dict(solver="osqp", nominal=eu.nominal())),
        ]
    return out


TOL = {"double_integrator": 0.01, "extended_unicycle": 0.05}


def trial(scene, opts, dt):
    ctrl = scene.controller(**opts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        tr = mn.simulate(ctrl, scene.x0, scene.t_final, dt=dt)
    safe = bool(tr.success and tr.min_clearance > 0.0 and tr.final_error < TOL[scene.name])
    print(
        f"    dt={dt:<8.4g} safe={safe!s:5} min_clearance={tr.min_clearance:+.4f} "
        f"tube_violation={tr.tube_violation():+.2e} final_error={tr.final_error:.3g} "
        f"tau_reached_T={tr.time_tau_reached():.4g} fallbacks={tr.fallback_count}",
        flush=True,
    )
    return safe


def largest_safe(scene, opts):
    last_safe, first_unsafe = None, None
    for dt in GRID:
        if trial(scene, opts, dt):
            last_safe = dt
        else:
            first_unsafe = dt
            break
    if first_unsafe is None or last_safe is None:
        return last_safe, first_unsafe
    lo, hi = last_safe, first_unsafe
    while hi / lo > 1.02:
        mid = (lo * hi) ** 0.5
        if trial(scene, opts, mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="double integrator only")
    ap.add_argument("--only", default="", help="run only the runs whose label contains this text")
    args = ap.parse_args()
    results = []
    for label, scene, opts in runs(args.quick):
        if args.only not in label:
            continue
        print(f"{label}:", flush=True)
        lo, hi = largest_safe(scene, opts)
        results.append((label, lo, hi))
    print("\nlargest safe dt (bisection bracket):")
    for label, lo, hi in results:
        print(f"  {label:32s} safe at dt = {lo}, unsafe at dt = {hi}")


if __name__ == "__main__":
    main()
