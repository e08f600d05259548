"""From a ROS map file to a safe arrival: a generated office floor plan, written as YAML + PGM.

The floor plan (walls, doors, desks, unexplored closets, an unknown band around
it) is written as map_server writes maps, read back with
``OccupancyGrid.from_ros`` (unknown cells count as occupied), planned through
with ``plan_path`` and driven by the double integrator's explicit law, in the sampled loop (a 10 ms
zero-order hold; 0.1 s for the extended unicycle), which promises ``V <= d`` at every sampling instant
and the clearance between them (a continuous-time run on a grid can step over the level's kinks).

    python examples/office_map.py                  # the double integrator
    python examples/office_map.py --unicycle       # the extended unicycle
    python examples/office_map.py --quick          # a smaller office (CI)
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile

import numpy as np

import mininav as mn
from mininav.geometry import worlds
from mininav.plotting import plot_trajectory


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", default=os.environ.get("MININAV_QUICK") == "1")
    parser.add_argument("--unicycle", action="store_true", help="drive the extended unicycle instead")
    parser.add_argument("--out", default="office_map.png", help="PNG to write")
    args = parser.parse_args(argv)

    size = dict(width=10.0, height=8.0, resolution=0.1) if args.quick else {}
    with tempfile.TemporaryDirectory() as tmp:
        yaml_path = worlds.write_office(tmp, **size)
        print(open(yaml_path).read().strip())
        grid = mn.OccupancyGrid.from_ros(yaml_path)  # unknown="occupied" by default
    w = worlds.office(**size)
    print(f"{grid!r}, {grid.unknown_cells} unknown cells")

    path = mn.plan_path(grid, w.start, w.goal, clearance=0.25)
    print(
        f"planned {len(path.points)} vertices, L = {path.length:.2f} m, "
        f"clearance {grid.path_clearance(path).clearance:.3f}"
    )
    if args.unicycle:
        d0 = path.points[1] - path.points[0]
        system, x0 = mn.ExtendedUnicycle(), np.r_[path.start, math.atan2(d0[1], d0[0]), 0.0, 0.0]
        t_final = (60.0 if args.quick else 300.0) + 20.0 * path.length
        dt = 0.1
    else:
        system, x0 = mn.DoubleIntegrator(), np.r_[path.start, 0.0, 0.0]
        t_final = 30.0 + 5.0 * path.length
        dt = 0.01
    ctrl = mn.PathFollowingController(system, path, grid, solver=None)
    traj = mn.simulate(ctrl, x0, t_final, dt=dt)
    print(
        f"final error {traj.final_error:.2g} m, min clearance {traj.min_clearance:.3f} m, "
        f"time to goal {traj.time_to_goal(0.05 if args.unicycle else 0.01):.1f} s, "
        f"promises {'kept' if traj.success else 'BROKEN: ' + str([b.promise for b in traj.broken])}"
    )
    plot_trajectory(traj, ctrl, path=args.out, n_level_sets=4)
    print(f"figure written to {args.out}")
    return 0 if traj.success and traj.min_clearance > 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
