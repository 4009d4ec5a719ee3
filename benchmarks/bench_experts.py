"""Success rate, time per success and throughput of the scripted experts (IK-based, no learning) on every
environment variant, optionally under scaled mover yaw limits.

Run: ``python benchmarks/bench_experts.py [--episodes 50] [--actions gripper] [--yaw-scale 1 0.25]``. Seeds
1000..; each ``--yaw-scale`` factor multiplies the movers' yaw rate, yaw acceleration and yaw torque limits (all
three are assumptions, see the README), so that the figures can be read beside a more conservative mover.
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import envs  # noqa: F401  (registers the environments)
from magbot_rl.control.planner import MotionLimits
from magbot_rl.evaluation import run_episodes, summarize
from magbot_rl.experts import expert_for
from magbot_rl.model.scene import SceneConfig

VARIANTS = (
    ("MagBot/Reach-v0", {}),
    ("MagBot/PickPlace-v0", {}),
    ("MagBot/PickPlace-v0", {"flip": True}),
    ("MagBot/Transport-v0", {}),
    ("MagBot/SingleTrack-v0", {"corridor_tiles": 1}),
    ("MagBot/SingleTrack-v0", {"corridor_tiles": 2}),
)


def yaw_limits(scale: float) -> dict:
    """Env options with the movers' yaw rate, yaw acceleration and yaw torque multiplied by ``scale``."""
    limits = MotionLimits()
    return {
        "motion_limits": {"yaw_rate_rad_s": scale * limits.yaw_rate_rad_s,
                          "yaw_accel_rad_s2": scale * limits.yaw_accel_rad_s2},
        "yaw_torque_nm": scale * SceneConfig().mover_yaw_torque_nm,
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--actions", choices=("gripper", "movers"), default="gripper")
    parser.add_argument("--yaw-scale", type=float, nargs="+", default=[1.0], help="factors of the yaw limits")
    parser.add_argument("--env", help="only this env id")
    args = parser.parse_args()
    print(f"{'environment':24s} {'options':22s} {'yaw x':>6s} {'success':>8s} {'steps':>7s} "
          f"{'s per success':>14s} {'products/h':>11s} {'collisions':>11s}")  # fmt: skip
    for env_id, options in VARIANTS:
        if args.env and env_id != args.env:
            continue
        for scale in args.yaw_scale:
            env = gym.make(env_id, action_mode=args.actions, **options, **yaw_limits(scale))
            m = summarize(run_episodes(env, expert_for(env), args.episodes, seed=1000))
            env.close()
            label = ", ".join(f"{k}={v}" for k, v in options.items()) or "-"
            seconds = float("nan") if m["time_per_success_s"] is None else m["time_per_success_s"]
            collisions = sum(m["collisions_per_episode"].values()) * m["episodes"]
            print(f"{env_id:24s} {label:22s} {scale:6.2f} {m['success_rate']:8.0%} {m['episode_length_mean']:7.1f} "
                  f"{seconds:14.2f} {m['products_per_hour']:11.0f} {collisions:11.0f}")  # fmt: skip
    print(
        f"{args.episodes} episodes each, {args.actions} actions; s per success: mean simulated duration of the "
        "successful episodes; products/h: successes per hour of all simulated time, failures included"
    )


if __name__ == "__main__":
    main()
