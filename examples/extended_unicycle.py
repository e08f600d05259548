"""Fig. 3 of the paper: the extended unicycle (eq. 28) on the same scene.

Two explicit laws, side by side in one figure each:

* ``backstepping`` (default, certified, NOTES E5) with the heading-free safe
  level d_rot (NOTES E6): ``scenarios.paper("extended_unicycle")``;
* ``paper``: the law printed in Sec. IV-C with the heading-dependent level of
  eq. (30), which reproduces Fig. 3 but is not certified:
  ``scenarios.paper("extended_unicycle_paper")``.

    python examples/extended_unicycle.py            # 300 s and 400 s horizons
    python examples/extended_unicycle.py --quick    # 40 s horizons (CI)
"""

from __future__ import annotations

import argparse
import os
import warnings

import mininav as mn
from mininav.plotting import plot_trajectory

SCENES = {"backstepping": "extended_unicycle", "paper": "extended_unicycle_paper"}


def run(law: str, quick: bool, out: str) -> mn.Trajectory:
    scene = mn.scenarios.paper(SCENES[law])
    ctrl = scene.controller(solver=None)  # the explicit law (eq. 17)
    t_final = 40.0 if quick else scene.t_final
    with warnings.catch_warnings():
        # Under the paper's law x0 starts outside the safe tube (W = 0.891 > d = 0.259, NOTES):
        # the governor holds tau at 0 until the state enters it, as the paper describes.
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        traj = mn.simulate(ctrl, scene.x0, t_final)
    s = traj.summary()
    print(
        f"{law:>12}: final error {traj.final_error:.3f} m, min clearance {s['min_clearance']:.3f} m, "
        f"tau reached T at {s['tau_reached_T']:.1f} s, in the tube from t = {s['first_in_tube']:.2f} s, "
        f"wall {traj.wall_time:.1f} s"
    )
    title = (
        f"Extended unicycle, {law} law ({'certified' if ctrl.certificate.certified else 'not certified'}), "
        f"t_final = {t_final:g} s: min clearance {s['min_clearance']:.3f} m, "
        f"final error {traj.final_error:.3f} m"
    )
    plot_trajectory(traj, ctrl, path=out, title=title)
    print(f"{'':>12}  figure written to {out}")
    return traj


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        default=os.environ.get("MININAV_QUICK") == "1",
        help="short horizons (also MININAV_QUICK=1)",
    )
    parser.add_argument("--law", choices=["backstepping", "paper", "both"], default="both")
    parser.add_argument(
        "--out",
        default="extended_unicycle.png",
        help="PNG to write; the paper law's figure gets the suffix _paper",
    )
    args = parser.parse_args(argv)
    laws = ["backstepping", "paper"] if args.law == "both" else [args.law]
    ok = True
    for law in laws:
        out = args.out if law == "backstepping" else args.out.replace(".png", "_paper.png")
        ok &= run(law, args.quick, out).min_clearance > 0
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
