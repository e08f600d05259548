"""Wrap a python-control LQR: the plant from a StateSpace, the shield as a block of ``interconnect``.

A double integrator ``control.ss(A, B, C, 0)`` becomes ``mn.LinearSystem.from_statespace``.
An LQR from ``control.lqr`` regulates it to the goal, straight through the
circles.  ``create_safety_iosystem`` gives the shield (inputs ``[x; nu]``,
output ``u``, state ``tau``); ``control.interconnect`` wires plant, LQR and
shield by signal name, with no algebraic loop, and
``control.input_output_response`` runs it.

    python examples/control_lqr.py           # 40 s
    python examples/control_lqr.py --quick   # 15 s (CI)
"""

from __future__ import annotations

import argparse
import os

import control as ct
import numpy as np

import mininav as mn
from mininav.control import create_safety_iosystem

XS = [f"x[{i}]" for i in range(4)]
US = ["u[0]", "u[1]"]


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
    parser.add_argument("--out", default="control_lqr.png", help="PNG to write")
    args = parser.parse_args(argv)
    t_final = 15.0 if args.quick else 40.0

    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    plant_ss = ct.ss(A, B, C, 0)
    system = mn.LinearSystem.from_statespace(plant_ss)

    scene = mn.scenarios.paper("double_integrator")
    goal = scene.path.endpoint
    x_goal = np.r_[goal, 0.0, 0.0]
    K, _, _ = ct.lqr(plant_ss, np.diag([4.0, 4.0, 1.0, 1.0]), np.eye(2))

    plant = ct.nlsys(
        lambda t, x, u, params=None: A @ x + B @ u, None, inputs=US, states=XS, outputs=XS, name="plant"
    )
    lqr = ct.nlsys(
        None,
        lambda t, x, u, params=None: -K @ (u - x_goal),
        inputs=XS,
        outputs=["nu[0]", "nu[1]"],
        name="lqr",
    )
    ctrl = mn.PathFollowingController(system, scene.path, scene.obstacles)
    shield, _ = create_safety_iosystem(ctrl)

    T = np.linspace(0.0, t_final, int(t_final * 20) + 1)
    x0 = scene.x0
    kw = {"method": "LSODA", "rtol": 1e-8, "atol": 1e-10}
    # The LQR alone: the same law, its output named u so that interconnect wires it to the plant.
    lqr_u = ct.nlsys(
        None, lambda t, x, u, params=None: -K @ (u - x_goal), inputs=XS, outputs=US, name="lqr_u"
    )
    naive = ct.input_output_response(
        ct.interconnect([plant, lqr_u], inplist=[], outlist=XS), T, initial_state=x0, solve_ivp_kwargs=kw
    )
    safe = ct.input_output_response(
        ct.interconnect([plant, lqr, shield], inplist=[], outlist=XS),
        T,
        initial_state=np.r_[x0, 0.0],
        solve_ivp_kwargs=kw,
    )
    clr = {
        k: scene.obstacles.distance(r.states[:2].T) for k, r in (("LQR alone", naive), ("LQR + shield", safe))
    }
    for k, c in clr.items():
        print(f"{k:>13}: min clearance {c.min():+.3f} m")

    import matplotlib.pyplot as plt

    from mininav.plotting import plot_scene

    fig, ax = plt.subplots(figsize=(8, 4))
    plot_scene(ax, scene.path, scene.obstacles)
    for label, r in (("LQR alone", naive), ("LQR + shield", safe)):
        ax.plot(r.states[0], r.states[1], label=label)
    ax.legend(loc="lower right")
    ax.set_title("python-control LQR, shielded by mininav inside control.interconnect")
    fig.savefig(args.out, dpi=120, bbox_inches="tight")
    print(f"figure written to {args.out}")
    return 0 if (clr["LQR alone"].min() < 0 < clr["LQR + shield"].min()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
