"""Success rate of the scripted experts (IK-based, no learning) on every environment variant.

Run: ``MUJOCO_GL=egl python benchmarks/bench_experts.py [--episodes 50] [--actions gripper]``. Seeds 1000..;
prints success rate, mean episode length in steps and in simulated seconds, and the collisions seen.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the environments)
from magbot_rl.experts import expert_for

VARIANTS = (
    ("MagBot/Reach-v0", {}),
    ("MagBot/PickPlace-v0", {}),
    ("MagBot/PickPlace-v0", {"flip": True}),
    ("MagBot/Transport-v0", {}),
    ("MagBot/SingleTrack-v0", {"corridor_tiles": 1}),
    ("MagBot/SingleTrack-v0", {"corridor_tiles": 2}),
)


def run(env_id: str, options: dict, actions: str, episodes: int) -> tuple[float, float, float, int]:
    env = gym.make(env_id, action_mode=actions, **options)
    expert = expert_for(env)
    successes, lengths, successful_seconds, collisions = 0, [], [], 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=1000 + episode)
        expert.reset()
        steps = 0
        while True:
            obs, _, terminated, truncated, info = env.step(expert(obs))
            steps += 1
            collisions += sum(info["collisions"].values())
            if terminated or truncated:
                break
        successes += info["is_success"]
        lengths.append(steps)
        if info["is_success"]:
            successful_seconds.append(steps * env.unwrapped.sim.control_period_s)
    env.close()
    mean_time = float(np.mean(successful_seconds)) if successful_seconds else float("nan")
    return successes / episodes, float(np.mean(lengths)), mean_time, collisions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--actions", choices=("gripper", "movers"), default="gripper")
    args = parser.parse_args()
    header = ("environment", "options", "success", "steps", "time to success s", "collisions")
    print(f"{header[0]:24s} {header[1]:22s} {header[2]:>8s} {header[3]:>7s} {header[4]:>18s} {header[5]:>10s}")
    for env_id, options in VARIANTS:
        rate, length, seconds, collisions = run(env_id, options, args.actions, args.episodes)
        label = ", ".join(f"{k}={v}" for k, v in options.items()) or "-"
        print(f"{env_id:24s} {label:22s} {rate:8.0%} {length:7.1f} {seconds:18.2f} {collisions:10d}")
    print(f"{args.episodes} episodes each, {args.actions} actions")


if __name__ == "__main__":
    main()
