"""Bring your own system and certificate: a 3-D double integrator among balls.

The system is ``mn.DoubleIntegrator(dim=3)`` (x = [p, v] in R^6, u = acceleration,
z = p in R^3), the certificate your own LQR (eq. 11) with your Q and R, the
obstacles balls in R^3 (``mn.Circles`` works in any dimension) and the path a
3-D polyline.  Two runs: the explicit LQR law (eq. 17), and a naive PD law that
ignores the obstacles, wrapped by the QP filter.  A second, 2-D part builds a
``mn.LinearSystem(A, B, C)`` with drag from its matrices.

    python examples/custom_system.py            # 20 s
    python examples/custom_system.py --quick    # 10 s (CI)
"""

from __future__ import annotations

import argparse
import os

import numpy as np

import mininav as mn


def scene_3d():
    path = mn.Path.polyline([[0, 0, 0], [1, 1, 0.5], [2, 0, 1.0], [3, 1, 1.0]])
    balls = mn.Circles(
        centers=[[1, 0, 0.3], [1.2, 1.6, 0.5], [2, 1, 0.6], [2.2, -0.6, 1.0], [3, 0, 1.0]],
        radii=[0.3, 0.3, 0.35, 0.3, 0.4],
    )
    return path, balls


def plot(runs, path, balls, out):
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(13, 5.4), layout="constrained")
    fig.get_layout_engine().set(wspace=0.12)
    grid = fig.add_gridspec(1, 2, width_ratios=[1.25, 1.0])
    ax = fig.add_subplot(grid[0, 0], projection="3d")
    ax.computed_zorder = False  # draw the lines over the balls
    u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
    for c, r in zip(balls.centers, balls.radii, strict=True):
        ax.plot_surface(
            c[0] + r * np.cos(u) * np.sin(v),
            c[1] + r * np.sin(u) * np.sin(v),
            c[2] + r * np.cos(v),
            color="0.3",
            alpha=0.35,
            linewidth=0,
            zorder=1,
        )
    ax.plot(*path.points.T, color="tab:red", lw=1.8, label="path", zorder=5)
    ax_c = fig.add_subplot(grid[0, 1])
    for (label, traj), color in zip(runs, ["tab:blue", "tab:orange"], strict=True):
        ax.plot(*traj.z.T, color=color, lw=1.8, label=label, zorder=6)
        ax_c.plot(traj.t, traj.clearance, color=color, lw=1.4, label=label)
    ax.set_xlabel("$z_1$ [m]")
    ax.set_ylabel("$z_2$ [m]")
    ax.set_zlabel("$z_3$ [m]")
    ax.set_box_aspect((3.2, 2.6, 1.4))
    ax.view_init(elev=24, azim=-75)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("3-D double integrator among balls", fontsize=10)
    ax_c.axhline(0.0, color="black", lw=1)
    ax_c.set_xlabel("t [s]")
    ax_c.set_ylabel("clearance [m]")
    ax_c.set_title("signed distance to the balls (below 0: collision)", fontsize=10)
    ax_c.grid(alpha=0.3)
    ax_c.legend(fontsize=8)
    fig.savefig(out, dpi=130)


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
    parser.add_argument("--out", default="custom_system.png", help="PNG to write")
    args = parser.parse_args(argv)
    t_final = 10.0 if args.quick else 20.0

    # --- 1. a 3-D double integrator with your own Q and R -----------------------------
    system = mn.DoubleIntegrator(dim=3)
    Q = np.diag([1.0, 1.0, 1.0, 0.5, 0.5, 0.5])  # state weight (positions, then velocities)
    cert = mn.QuadraticCertificate.lqr(system, Q=Q, R=1e-3)
    path, balls = scene_3d()
    goal = path.endpoint

    def pd(t, x):  # naive: straight at the goal
        return -4.0 * (x[:3] - goal) - 4.0 * x[3:]

    x0 = np.zeros(6)
    runs = []
    for label, kwargs in [
        ("explicit LQR law", dict(solver=None)),
        ("naive PD + QP filter", dict(nominal=pd, solver="osqp")),
    ]:
        ctrl = mn.PathFollowingController(system, path, balls, certificate=cert, **kwargs)
        traj = mn.simulate(ctrl, x0, t_final)
        print(
            f"3-D, {label:>21}: min clearance {traj.min_clearance:.3f} m, "
            f"final error {traj.final_error:.1e} m, wall {traj.wall_time:.1f} s"
        )
        runs.append((label, traj))
    plot(runs, path, balls, args.out)
    print(f"figure written to {args.out}")

    # --- 2. any linear system from its matrices: a 2-D point mass with drag ----------
    drag = 0.5
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), -drag * np.eye(2)]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    damped = mn.LinearSystem(A, B, C, name="point mass with drag")
    scene = mn.scenarios.paper("double_integrator")
    ctrl = mn.PathFollowingController(
        damped,
        scene.path,
        scene.obstacles,
        certificate=mn.QuadraticCertificate.lqr(damped, R=1e-3),
        solver=None,
    )
    traj = mn.simulate(ctrl, scene.x0, 2.0 * t_final)
    print(
        f"2-D point mass with drag, explicit law: min clearance {traj.min_clearance:.3f} m, "
        f"final error {traj.final_error:.1e} m"
    )
    ok = all(tr.min_clearance > 0 for _, tr in runs) and traj.min_clearance > 0
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
