"""A polygon warehouse: shelves and turned pallets as ``Polygons``, a naive nominal made safe.

The double integrator's PD law to the goal, ``u = -4 (p - goal) - 4 v``,
ignores the shelves; the QP filter keeps it safe along a path planned with
``plan_path``.  The robot is a disc of radius 0.2 m: the obstacles are
inflated by it (``obstacles.inflate(0.2)``).

    python examples/warehouse.py            # 4 aisles of 5 shelves
    python examples/warehouse.py --quick    # 2 aisles of 3 (CI)
"""

from __future__ import annotations

import argparse
import os

import numpy as np

import mininav as mn
from mininav.geometry import worlds
from mininav.plotting import plot_trajectory


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", default=os.environ.get("MININAV_QUICK") == "1")
    parser.add_argument("--out", default="warehouse.png", help="PNG to write")
    args = parser.parse_args(argv)

    w = worlds.warehouse(aisles=2, shelves=3) if args.quick else worlds.warehouse()
    robot = w.obstacles.inflate(0.2)  # what the robot's centre must avoid
    path = mn.plan_path(robot, w.start, w.goal, clearance=0.2)
    goal = path.endpoint
    ctrl = mn.PathFollowingController(
        mn.DoubleIntegrator(),
        path,
        robot,
        nominal=lambda t, x: -4.0 * (x[:2] - goal) - 4.0 * x[2:],
        solver="osqp",
    )
    traj = mn.simulate(ctrl, np.r_[w.start, 0.0, 0.0], 30.0 + 5.0 * path.length, dt=0.01)
    exact = w.obstacles.distance(traj.z)  # the shelves themselves, exactly
    print(
        f"{len(w.obstacles)} polygons, path L = {path.length:.2f} m; "
        f"time to goal {traj.time_to_goal(0.01):.1f} s, "
        f"robot edge to shelves: min {np.min(exact) - 0.2:.3f} m"
    )
    plot_trajectory(traj, ctrl, path=args.out, n_level_sets=4)
    print(f"figure written to {args.out}")
    return 0 if traj.success and np.min(exact) > 0.2 else 1


if __name__ == "__main__":
    raise SystemExit(main())
