"""A point cloud from a simulated laser scan: 2-D scans along the warehouse's aisles as a ``PointCloud``.

The scans are ray-cast on the warehouse's polygons (sphere tracing on their
distance), with 5 mm range noise; each return is inflated by 5 cm.  The robot
knows only the points: it plans through them and drives with the explicit
law, and its clearance is then judged against the true shelves.

    python examples/laser_scan.py            # 1440 beams per scan
    python examples/laser_scan.py --quick    # 720 beams (CI)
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
    parser.add_argument("--out", default="laser_scan.png", help="PNG to write")
    args = parser.parse_args(argv)

    scan = worlds.scan_world(radius=0.05, beams=720 if args.quick else 1440)
    truth = worlds.warehouse().obstacles
    path = mn.plan_path(scan.obstacles, scan.start, scan.goal, clearance=0.25)
    ctrl = mn.PathFollowingController(mn.DoubleIntegrator(), path, scan.obstacles, solver=None)
    traj = mn.simulate(ctrl, np.r_[scan.start, 0.0, 0.0], 30.0 + 5.0 * path.length, dt=0.01)
    print(
        f"{len(scan.obstacles)} points; path L = {path.length:.2f} m; "
        f"time to goal {traj.time_to_goal(0.01):.1f} s; "
        f"min clearance to the points {traj.min_clearance:.3f} m, to the true shelves "
        f"{np.min(truth.distance(traj.z)):.3f} m"
    )
    plot_trajectory(traj, ctrl, path=args.out, n_level_sets=4)
    print(f"figure written to {args.out}")
    return 0 if traj.success and traj.min_clearance > 0 and np.min(truth.distance(traj.z)) > 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
