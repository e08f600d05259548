"""Wrap an MPC: python-control's ``create_mpc_iosystem`` proposes, mininav's filter disposes.

The MPC (a 10-step horizon at 10 Hz, input limits, a quadratic cost to the
goal) knows nothing of the circles and drives straight through one.  Each of
its actions goes through ``ctrl.step(t, x, tau, nu=action)`` of the
controller designed for the same period, and the run is collision-free.

Why python-control's MPC and not CasADi or do-mpc: it is already the
``control`` extra's one dependency (nothing more to install), and a
10-step linear MPC is what it does well.  It is slow (a SciPy ``minimize``
per step, about 0.3 s here), hence the short horizons.

    python examples/mpc_shield.py           # 12 s
    python examples/mpc_shield.py --quick   # 4 s (CI)
"""

from __future__ import annotations

import argparse
import os

import control as ct
import control.optimal as opt
import numpy as np

import mininav as mn

H = 0.1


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
    parser.add_argument("--out", default="mpc_shield.png", help="PNG to write")
    args = parser.parse_args(argv)
    steps = int(round((4.0 if args.quick else 12.0) / H))

    scene = mn.scenarios.paper("double_integrator")
    goal = scene.path.endpoint
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    plant = ct.c2d(ct.ss(A, B, np.eye(4), 0), H)  # the exact zero-order hold
    cost = opt.quadratic_cost(plant, np.diag([4.0, 4.0, 1.0, 1.0]), np.eye(2), x0=np.r_[goal, 0.0, 0.0])
    limits = [opt.input_range_constraint(plant, [-3.0, -3.0], [3.0, 3.0])]
    mpc = opt.create_mpc_iosystem(plant, np.arange(10) * H, cost, limits)

    def action(k, x):
        return np.asarray(mpc.output(k * H, np.zeros(mpc.nstates), x), dtype=float)

    # The controller designed for the MPC's period, with its input limits: safe between samples.
    ctrl = mn.PathFollowingController(
        scene.system, scene.path, scene.obstacles, bounds=([-3.0] * 2, [3.0] * 2), dt=H
    )

    runs = {}
    for label in ("MPC alone", "MPC + mininav"):
        x, tau, zs = scene.x0.copy(), 0.0, [scene.x0[:2]]
        for k in range(steps):
            u = action(k, x)
            if label != "MPC alone":
                u, tau_dot, _ = ctrl.step(k * H, x, tau, nu=u)
                tau += H * tau_dot
            # Between samples too: 10 points of the held interval (exact for the double integrator).
            for s in np.linspace(H / 10, H, 10):
                zs.append(x[:2] + s * x[2:] + 0.5 * s * s * u)
            x = plant.A @ x + plant.B @ u
        runs[label] = np.array(zs)
    clearance = {k: float(np.min(scene.obstacles.distance(z))) for k, z in runs.items()}
    for k, c in clearance.items():
        print(f"{k:>14}: min clearance {c:+.3f} m")

    import matplotlib.pyplot as plt

    from mininav.plotting import plot_scene

    fig, ax = plt.subplots(figsize=(8, 4))
    plot_scene(ax, scene.path, scene.obstacles)
    for label, z in runs.items():
        ax.plot(z[:, 0], z[:, 1], label=label)
    ax.legend(loc="lower right")
    ax.set_title("python-control MPC at 10 Hz, filtered by mininav")
    fig.savefig(args.out, dpi=120, bbox_inches="tight")
    print(f"figure written to {args.out}")
    return 0 if (clearance["MPC alone"] < 0 < clearance["MPC + mininav"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
