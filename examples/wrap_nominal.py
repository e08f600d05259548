"""Wrap your own nominal controller: a naive PD law collides, the QP filter makes it safe.

The nominal law ``u = -4 (p - goal) - 4 v`` drives the double integrator
straight at the goal and ignores the obstacles.  Run alone, it hits a circle.
Wrapped by :class:`mininav.PathFollowingController` (the minimally invasive QP
of Remark 5), it is changed only where it would leave the safe tube, and the
run is collision-free.

    python examples/wrap_nominal.py           # 30 s
    python examples/wrap_nominal.py --quick   # 15 s (CI)
"""

from __future__ import annotations

import argparse
import os
from types import SimpleNamespace

import numpy as np
from scipy.integrate import solve_ivp

import mininav as mn
from mininav.plotting import plot_comparison


def run_unfiltered(system, nominal, obstacles, x0, t_final):
    """Integrate xdot = f(x) + g(x) nu(t, x) with no safety filter at all."""
    sol = solve_ivp(
        lambda t, x: system.f(x) + system.g(x) @ nominal(t, x),
        (0.0, t_final),
        x0,
        t_eval=np.arange(0.0, t_final, 0.01),
        rtol=1e-8,
        atol=1e-10,
    )
    z = system.h_batch(sol.y.T)
    return SimpleNamespace(t=sol.t, z=z, clearance=obstacles.distance(z))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        default=os.environ.get("MININAV_QUICK") == "1",
        help="short horizon (also MININAV_QUICK=1)",
    )
    parser.add_argument(
        "--solver", default="osqp", help="QP backend (default: osqp); see mn.available_solvers()"
    )
    parser.add_argument("--out", default="wrap_nominal.png", help="PNG to write")
    args = parser.parse_args(argv)
    t_final = 15.0 if args.quick else 30.0

    scene = mn.scenarios.paper("double_integrator")
    goal = scene.path.endpoint

    def pd(t, x):  # your controller: anything that maps (t, x) to an input u of length m
        return -4.0 * (x[:2] - goal) - 4.0 * x[2:]

    naive = run_unfiltered(scene.system, pd, scene.obstacles, scene.x0, t_final)
    ctrl = mn.PathFollowingController(
        scene.system, scene.path, scene.obstacles, nominal=pd, solver=args.solver
    )
    safe = mn.simulate(ctrl, scene.x0, t_final)

    modified = np.mean(safe.status == "modified")
    print(
        f"naive PD alone:   min clearance {naive.clearance.min():+.3f} m "
        f"({'collides' if naive.clearance.min() < 0 else 'safe'})"
    )
    print(
        f"PD + QP filter:   min clearance {safe.min_clearance:+.3f} m, final error {safe.final_error:.1e} m, "
        f"QP changed the PD input at {100 * modified:.0f}% of the samples, {safe.fallback_count} fallbacks"
    )
    plot_comparison(
        [(naive, ctrl), (safe, ctrl)],
        path=args.out,
        labels=["naive PD alone", f"the same PD wrapped by the QP filter ({args.solver})"],
    )
    print(f"figure written to {args.out}")
    return 0 if (naive.clearance.min() < 0 < safe.min_clearance) else 1


if __name__ == "__main__":
    raise SystemExit(main())
