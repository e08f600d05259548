"""Shield a noisy policy in a Gymnasium environment, single and vectorized.

The policy is a PD law to the goal plus Gaussian noise: it ignores the
circles, as an RL agent early in training would.  ``SafetyFilterWrapper``
filters every action at 20 Hz through the controller designed for that
period (safe between samples); ``VectorSafetyFilterWrapper`` does the same
for a ``SyncVectorEnv`` of several copies, each with its own noise.

    python examples/gym_shield.py            # 60 s episodes, 4 vectorized copies
    python examples/gym_shield.py --quick    # 20 s, 2 copies (CI)
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import numpy as np

import mininav as mn
from mininav.gym import SafetyFilterWrapper, VectorSafetyFilterWrapper

DT = 0.05


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        default=os.environ.get("MININAV_QUICK") == "1",
        help="short episodes (also MININAV_QUICK=1)",
    )
    parser.add_argument("--noise", type=float, default=2.0, help="policy noise std [m/s^2]")
    parser.add_argument("--out", default="gym_shield.png", help="PNG to write")
    args = parser.parse_args(argv)
    t_final, copies = (20.0, 2) if args.quick else (60.0, 4)
    steps = int(round(t_final / DT))

    make = lambda: gym.make("mininav/PathFollowing-v0", t_final=t_final)  # noqa: E731
    scene = make().unwrapped.scenario
    goal = scene.path.endpoint
    ctrl = mn.PathFollowingController(scene.system, scene.path, scene.obstacles)
    rng = np.random.default_rng(0)

    def policy(obs):
        return (
            -4.0 * (obs[..., :2] - goal)
            - 4.0 * obs[..., 2:]
            + args.noise * rng.standard_normal(obs[..., :2].shape)
        )

    runs = {}
    for label, env in (("unshielded", make()), ("shielded", SafetyFilterWrapper(make(), ctrl, dt=DT))):
        obs, _ = env.reset(seed=0)
        zs, clearance, interventions = [obs[:2]], np.inf, 0
        for _ in range(steps):
            obs, _, term, trunc, info = env.step(policy(obs))
            zs.append(obs[:2])
            clearance = min(clearance, info["clearance"])
            interventions += bool(info.get("mininav", {}).get("intervened", False))
            if term or trunc:
                break
        runs[label] = np.array(zs)
        print(
            f"{label:>10}: min clearance {clearance:+.3f} m, "
            f"distance to goal {info['distance_to_goal']:.3f} m, "
            f"{interventions} interventions"
        )
        if label == "shielded":
            safe_single = clearance > 0
    venv = VectorSafetyFilterWrapper(gym.vector.SyncVectorEnv([make] * copies), ctrl, dt=DT)
    obs, _ = venv.reset(seed=0)
    worst = np.full(copies, np.inf)
    paths = [[o[:2]] for o in obs]
    for _ in range(steps):
        obs, _, term, trunc, infos = venv.step(policy(obs))
        live = ~infos["mininav"]["reset"]
        worst[live] = np.minimum(worst[live], infos["clearance"][live])
        for i in np.flatnonzero(live):
            paths[i].append(obs[i][:2])
    print(f"vectorized: {copies} copies, min clearance {worst.min():+.3f} m")

    import matplotlib.pyplot as plt

    from mininav.plotting import plot_scene

    fig, ax = plt.subplots(figsize=(8, 4))
    plot_scene(ax, scene.path, scene.obstacles)
    for label, z in runs.items():
        ax.plot(z[:, 0], z[:, 1], label=label)
    for i, p in enumerate(paths):
        p = np.array(p)
        ax.plot(p[:, 0], p[:, 1], lw=0.8, alpha=0.7, label="vectorized copies" if i == 0 else None)
    ax.legend(loc="lower right")
    ax.set_title(f"noisy PD (std {args.noise:g}) shielded at {1 / DT:g} Hz")
    fig.savefig(args.out, dpi=120, bbox_inches="tight")
    print(f"figure written to {args.out}")
    return 0 if (safe_single and worst.min() > 0) else 1


if __name__ == "__main__":
    raise SystemExit(main())
