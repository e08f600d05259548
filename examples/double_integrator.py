"""Fig. 2 of the paper: the double integrator on the zig-zag path among 13 circles.

The explicit LQR law of the paper (eq. 17) steers the output z = p along the
path while the state stays in the safe tube V <= d; the cyan sets are the safe
level sets {q : eta_ze(q) <= d} (eq. 27) at a few instants.

    python examples/double_integrator.py            # 60 s, as in the paper
    python examples/double_integrator.py --quick    # 25 s horizon (CI)
    python examples/double_integrator.py --filtered # the naive PD law, filtered by the QP
"""

from __future__ import annotations

import argparse
import os

import mininav as mn
from mininav.plotting import plot_trajectory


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
        "--filtered",
        action="store_true",
        help="wrap the naive PD law u = -4 (p - goal) - 4 v in the QP filter instead",
    )
    parser.add_argument("--out", default="double_integrator.png", help="PNG to write")
    args = parser.parse_args(argv)

    scene = mn.scenarios.paper("double_integrator")
    if args.filtered:
        ctrl = scene.controller(nominal=scene.nominal(), solver="osqp")
    else:
        ctrl = scene.controller(solver=None)  # the explicit law of eq. (17), no QP
    t_final = 25.0 if args.quick else scene.t_final
    traj = mn.simulate(ctrl, scene.x0, t_final)

    s = traj.summary()
    print(
        f"time to |z - s*| < 0.01: {s['time_to_goal']:.1f} s, min clearance {s['min_clearance']:.3f} m, "
        f"tau reached T at {s['tau_reached_T']:.1f} s, tube violation {traj.tube_violation():.1e}, "
        f"final error {traj.final_error:.1e} m"
    )
    plot_trajectory(traj, ctrl, path=args.out)
    print(f"figure written to {args.out}")
    return 0 if traj.min_clearance > 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
