"""Wrap an MPC: python-control's ``create_mpc_iosystem`` proposes, mininav's shield disposes.

The MPC (a 6-step horizon at 10 Hz, input limits, a quadratic cost to the
goal) knows nothing of the circles and drives straight through one.  The
shield from ``create_safety_iosystem(ctrl)`` is a block of the same
``control.interconnect`` as the MPC and the plant: the MPC's output ``nu``
and the plant's state ``x`` go in, the safe ``u`` comes out, and the loop has
no algebraic loop (the plant block outputs its state, with no feedthrough
from ``u``).  The run is collision-free, between samples too.

Why the discrete-time shield: python-control's MPC is a discrete-time
system (``create_mpc_iosystem`` refuses a continuous plant), and
``interconnect`` refuses to join systems of different time bases ("Systems
have incompatible timebases").  So the controller is designed for the
MPC's period (``dt=0.1``: safe between samples under the zero-order hold),
and the shield it gives is discrete with that period, as are the plant
(``control.c2d``, the exact hold) and the MPC.

Why python-control's MPC and not CasADi or do-mpc: it is already the
``control`` extra's one dependency (nothing more to install).  It solves
with SciPy's ``minimize`` (finite-difference gradients): about 0.05 s per
solve at 6 steps, 0.9 s at 10, hence the short horizon.  ``interconnect``
evaluates every block's output a few times per step (its fixed point over
the static signals, started from zero inputs); ``memoized`` keeps the MPC
from solving the same problem again at the same arguments.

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
from mininav.control import create_safety_iosystem

H = 0.1
XS = [f"x[{i}]" for i in range(4)]
US = ["u[0]", "u[1]"]
NUS = ["nu[0]", "nu[1]"]


def memoized(sys, name):
    """``sys`` with its update and output functions cached on their arguments (same answers)."""
    cache: dict = {}

    def call(kind, fn):
        def f(t, x, u, params=None):
            key = (kind, float(t), np.asarray(x, float).tobytes(), np.asarray(u, float).tobytes())
            if key not in cache:
                if len(cache) > 16:
                    cache.clear()
                cache[key] = np.asarray(fn(t, x, u), dtype=float)
            return cache[key]

        return f

    return ct.nlsys(
        call("update", sys.dynamics),
        call("output", sys.output),
        inputs=sys.input_labels,
        outputs=sys.output_labels,
        states=sys.state_labels,
        dt=sys.dt,
        name=name,
    )


def held_outputs(x, u):
    """The position at 10 points of each held interval (exact for the double integrator)."""
    s = np.linspace(H / 10, H, 10)
    return x[:2] + np.outer(s, x[2:]) + 0.5 * np.outer(s * s, u)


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
    # The exact zero-order hold; it outputs its state (D = 0: no feedthrough, so no algebraic loop).
    plant = ct.c2d(ct.ss(A, B, np.eye(4), 0, inputs=US, outputs=XS, states=XS, name="plant"), H)
    cost = opt.quadratic_cost(plant, np.diag([4.0, 4.0, 1.0, 1.0]), np.eye(2), x0=np.r_[goal, 0.0, 0.0])
    limits = [opt.input_range_constraint(plant, [-3.0, -3.0], [3.0, 3.0])]
    horizon = np.arange(6) * H

    # The controller designed for the MPC's period, with its input limits, and its discrete shield.
    ctrl = mn.PathFollowingController(
        scene.system, scene.path, scene.obstacles, bounds=([-3.0] * 2, [3.0] * 2), dt=H
    )
    shield, _ = create_safety_iosystem(ctrl)
    T = np.arange(steps + 1) * H
    runs = {}
    for label, outputs in (("MPC alone", US), ("MPC + mininav", NUS)):
        mpc = memoized(
            opt.create_mpc_iosystem(plant, horizon, cost, limits, inputs=XS, outputs=outputs), "mpc"
        )
        blocks = [plant, mpc] if label == "MPC alone" else [plant, mpc, shield]
        loop = ct.interconnect(blocks, inplist=[], outlist=XS + US, name=label)
        x0 = np.r_[scene.x0, np.zeros(mpc.nstates), np.zeros(len(blocks) - 2)]
        resp = ct.input_output_response(loop, T, X0=x0)
        X, U = resp.outputs[:4].T, resp.outputs[4:].T
        runs[label] = np.vstack([X[:1, :2]] + [held_outputs(X[k], U[k]) for k in range(steps)])
    clearance = {k: float(np.min(scene.obstacles.distance(z))) for k, z in runs.items()}
    for k, c in clearance.items():
        print(f"{k:>14}: min clearance {c:+.3f} m (between samples too)")

    import matplotlib.pyplot as plt

    from mininav.plotting import plot_scene

    fig, ax = plt.subplots(figsize=(8, 4))
    plot_scene(ax, scene.path, scene.obstacles)
    for label, z in runs.items():
        ax.plot(z[:, 0], z[:, 1], label=label)
    ax.legend(loc="lower right")
    ax.set_title("python-control MPC at 10 Hz, shielded by mininav inside interconnect")
    fig.savefig(args.out, dpi=120, bbox_inches="tight")
    print(f"figure written to {args.out}")
    return 0 if (clearance["MPC alone"] < 0 < clearance["MPC + mininav"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
