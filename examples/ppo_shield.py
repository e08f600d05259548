"""Train Stable-Baselines3 PPO through the shield, and against it the same PPO unshielded.

The registered environment ``mininav/PathFollowing-v0`` (the paper's double
integrator among 13 circles, 20 Hz, reward minus the distance to the goal)
is trained on twice with the same PPO and seed: bare, and wrapped in
``SafetyFilterWrapper``, which filters every action the agent takes, in
training and after it.  SB3 takes a plain ``gymnasium.Env``, so the shield
needs no adapter.  Printed: the episodes with an unsafe step (a collision,
between samples too; shielded, also ``info["cost"] > 0``), the return of
the trained policies, and env-steps per second with and without the shield.
Needs the ``rl`` extra (``pip install 'mininav[rl]'``: Stable-Baselines3 and
PyTorch) and ``plot``.

    python examples/ppo_shield.py                 # 30 000 steps each (about 4 min on 2 cores)
    python examples/ppo_shield.py --steps 50000
    python examples/ppo_shield.py --quick         # one 1024-step rollout each (CI's slow profile)
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import mininav as mn
from mininav.gym import SafetyFilterWrapper

DT = 0.05  # the registered environment's period [s]


class EpisodeLog(gym.Wrapper):
    """Records each finished episode: return, steps, collision, cost, least clearance, arrival."""

    def __init__(self, env):
        super().__init__(env)
        self.episodes: list[dict] = []
        self.steps = 0

    def reset(self, **kwargs):
        self._ret, self._len, self._cost, self._clear = 0.0, 0, 0.0, np.inf
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        self._ret += float(reward)
        self._len += 1
        self._cost += float(info.get("cost", 0.0))
        self._clear = min(self._clear, float(info["clearance"]))  # the env's own, between samples too
        if terminated or truncated:
            self.episodes.append(
                {
                    "end": self.steps,
                    "return": self._ret,
                    "steps": self._len,
                    "collided": self._clear < 0.0,
                    "cost": self._cost,
                    "clearance": self._clear,
                    "arrived": info["distance_to_goal"] < self.env.unwrapped.goal_tolerance,
                }
            )
        return obs, reward, terminated, truncated, info


def make(shielded: bool, t_final: float):
    """The registered environment, shielded or bare, with its episode log outermost."""
    env = gym.make("mininav/PathFollowing-v0", t_final=t_final)
    if shielded:
        sc = env.unwrapped.scenario
        env = SafetyFilterWrapper(env, mn.PathFollowingController(sc.system, sc.path, sc.obstacles), dt=DT)
    return EpisodeLog(env)


def steps_per_second(env, steps: int, seed: int) -> float:
    """Env-steps per second under uniform random actions (no learning), resets included."""
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    start = time.perf_counter()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(rng.uniform(low, high).astype(np.float32))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def evaluate(model, env) -> list[dict]:
    """One episode of the trained policy, deterministic (the paper's scene is fixed: one says all)."""
    obs, _ = env.reset(seed=1000)
    done = False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    return list(env.episodes)


def summary(label: str, episodes: list[dict], shielded: bool) -> str:
    """One line: episodes, collisions, costly episodes (shielded only), arrivals, returns."""
    n = len(episodes)
    collided = [e for e in episodes if e["collided"]]
    costly = str(sum(e["cost"] > 0 for e in episodes)) if shielded else "-"
    arrived = sum(e["arrived"] for e in episodes)
    returns = np.array([e["return"] for e in episodes])
    line = (
        f"{label:>26}: {n:4d} episodes, {len(collided):3d} collided, {costly:>3} with cost > 0, "
        f"{arrived:3d} arrived; return mean {returns.mean():7.1f} (median {np.median(returns):7.1f})"
    )
    if n >= 20:
        line += f", first 10 {returns[:10].mean():.1f}, last 10 {returns[-10:].mean():.1f}"
    if collided and len(collided) < n:  # a collision ends the episode, and with it the negative reward
        safe = [e["return"] for e in episodes if not e["collided"]]
        line += f", {np.mean([e['return'] for e in collided]):.1f} collided, {np.mean(safe):.1f} not"
    return line + f"; least clearance {min(e['clearance'] for e in episodes):+.3f} m"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        default=os.environ.get("MININAV_QUICK") == "1",
        help="one short rollout each (also MININAV_QUICK=1)",
    )
    parser.add_argument("--steps", type=int, default=30_000, help="PPO training steps per run")
    parser.add_argument("--t-final", type=float, default=20.0, help="episode length [s]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="ppo_shield.png", help="PNG to write")
    args = parser.parse_args(argv)
    try:
        import torch
        from stable_baselines3 import PPO
    except ImportError as exc:
        raise SystemExit(f"this example needs Stable-Baselines3: pip install 'mininav[rl]' ({exc})") from None
    torch.set_num_threads(1)  # a small MLP: threads cost more than they buy
    steps = 1024 if args.quick else args.steps
    n_steps = 512 if args.quick else 2048
    timing_steps = 500 if args.quick else 4000

    runs = {}
    for label, shielded in (("bare", False), ("shielded", True)):
        env = make(shielded, args.t_final)
        rate = steps_per_second(make(shielded, args.t_final), timing_steps, args.seed)
        model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=64, seed=args.seed, device="cpu", verbose=0)
        start = time.perf_counter()
        model.learn(total_timesteps=steps)
        wall = time.perf_counter() - start
        training = list(env.episodes)
        runs[label] = {
            "training": training,
            "eval": evaluate(model, make(shielded, args.t_final)),
            "env_rate": rate,
            "train_rate": env.steps / wall,
        }

    print(
        f"PPO on mininav/PathFollowing-v0 (t_final {args.t_final:g} s), {steps} steps a run, seed {args.seed}"
    )
    for label, run in runs.items():
        print(summary(f"{label}, in training", run["training"], label == "shielded"))
        print(summary(f"{label}, trained", run["eval"], label == "shielded"))
    for label, run in runs.items():
        print(
            f"{label:>26}: {run['env_rate']:7.0f} env-steps/s (random actions), "
            f"{run['train_rate']:7.0f} steps/s training"
        )
    shielded = runs["shielded"]
    assert not any(e["collided"] or e["cost"] > 0 for e in shielded["training"] + shielded["eval"]), (
        "the shield let an episode collide or leave the tube"
    )

    import matplotlib.pyplot as plt

    fig, (ax_r, ax_c) = plt.subplots(1, 2, figsize=(11, 4))
    colors = {"bare": "tab:red", "shielded": "tab:blue"}
    for label, run in runs.items():
        eps = run["training"]
        if not eps:
            continue
        end = np.array([e["end"] for e in eps])
        ret = np.array([e["return"] for e in eps])
        k = max(1, min(10, len(ret) // 5))
        smooth = np.convolve(ret, np.ones(k) / k, mode="valid")
        ax_r.plot(end, ret, ".", color=colors[label], alpha=0.25)
        ax_r.plot(end[k - 1 :], smooth, color=colors[label], label=f"{label} (mean of {k})")
        unsafe = np.cumsum([e["collided"] or e["cost"] > 0 for e in eps])
        ax_c.step(end, unsafe, where="post", color=colors[label], label=label)
    ax_r.set(xlabel="training env-steps", ylabel="episode return", title="Learning curves")
    ax_c.set(xlabel="training env-steps", ylabel="episodes with an unsafe step", title="Unsafe episodes")
    for ax in (ax_r, ax_c):
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
