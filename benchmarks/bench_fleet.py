"""magbot_fleet_v0: the scripted fleet experts over seeded episodes, and the env's speed next to the Gym env's.

(1) Per task: the share of episodes in which every agent succeeds with no collision of any kind (target >= 95 %),
collisions by kind, and tasks done (products placed, passages made) per hour of simulated time. (2) Seconds per env
step of fleets of 2 and 4 MagBots and of ``MagBot/SingleTrack-v0``, each next to the raw physics of the same 40
steps, replayed from the same state with ``mj_step`` and the step's controls right after each env step (as
``bench_envs.py`` does, so that both see the same machine load); target: a fleet of 4 at most 1.3x its physics.
Run: ``MUJOCO_GL=egl python benchmarks/bench_fleet.py [--episodes 100] [--steps 300] [--part experts|speed|all]``.
"""

from __future__ import annotations

import argparse
import functools

import gymnasium as gym
import mujoco
import numpy as np
from bench_envs import SPEC, timed_step

import envs  # noqa: F401  (registers the Gym envs)
from envs import magbot_fleet_v0
from magbot_rl.evaluation import run_agent_episodes, summarize_agents
from magbot_rl.experts import expert_for
from magbot_rl.fleet_experts import fleet_expert_for
from magbot_rl.tasks.base import COLLISION_KINDS

EXPERT_SETUPS = (
    ("passage, 1 tile, 2 MagBots", dict(task="passage", n_magbots=2, corridor_tiles=1)),
    ("passage, 2 tiles, 2 MagBots", dict(task="passage", n_magbots=2, corridor_tiles=2)),
    ("pick_place, 2 MagBots", dict(task="pick_place", n_magbots=2)),
    ("passage, 2 tiles, 4 MagBots", dict(task="passage", n_magbots=4, corridor_tiles=2)),
    ("pick_place, 4 MagBots", dict(task="pick_place", n_magbots=4)),
)


def run_experts(kwargs: dict, episodes: int) -> dict:
    """Expert episodes on seeds 0 .. episodes - 1, through eval.py's episode runner and summary: clean share,
    collisions by kind (summed over the agents), tasks per simulated hour."""
    env = magbot_fleet_v0.parallel_env(**kwargs)
    try:
        metrics = summarize_agents(run_agent_episodes(env, fleet_expert_for(env), episodes, seed=0), shared_task=False)
    finally:
        env.close()
    by_agent = metrics["collisions_per_episode_by_agent"].values()
    collisions = {k: round(episodes * sum(c[k] for c in by_agent)) for k in COLLISION_KINDS}
    return {"clean": metrics["team_success_without_collision_rate"], "collisions": collisions,
            "per_hour": metrics["tasks_per_hour"]}  # fmt: skip


def measure_fleet(n_magbots: int, n_steps: int) -> tuple[float, float]:
    """Seconds per step of the fleet passage (one tile) under its expert, and of its raw physics."""
    env = magbot_fleet_v0.parallel_env(task="passage", n_magbots=n_magbots, corridor_tiles=1)
    sim, expert = env.sim, fleet_expert_for(env)
    replay, start = mujoco.MjData(sim.model), np.zeros(mujoco.mj_stateSize(sim.model, SPEC))
    env_s = raw_s = 0.0
    seed = 0
    env.reset(seed=seed)
    for _ in range(n_steps):
        a, b = timed_step(sim, functools.partial(env.step, expert()), replay, start)
        env_s, raw_s = env_s + a, raw_s + b
        if not env.agents:
            seed += 1
            env.reset(seed=seed)
            expert.reset()
    return env_s / n_steps, raw_s / n_steps


def measure_gym(n_steps: int) -> tuple[float, float]:
    """The same for ``MagBot/SingleTrack-v0`` (one MagBot, gripper actions) under its expert."""
    env = gym.make("MagBot/SingleTrack-v0")
    sim, expert = env.unwrapped.sim, expert_for(env)
    replay, start = mujoco.MjData(sim.model), np.zeros(mujoco.mj_stateSize(sim.model, SPEC))
    env_s = raw_s = 0.0
    observation, _ = env.reset(seed=0)
    state = {"observation": observation, "over": False}

    def step():
        state["observation"], _, terminated, truncated, _ = env.step(expert(state["observation"]))
        state["over"] = terminated or truncated

    for step_index in range(n_steps):
        a, b = timed_step(sim, step, replay, start)
        env_s, raw_s = env_s + a, raw_s + b
        if state["over"]:
            state["observation"], _ = env.reset(seed=step_index + 1)
            expert.reset()
    return env_s / n_steps, raw_s / n_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="expert episodes per task")
    parser.add_argument("--steps", type=int, default=300, help="env steps per speed measurement")
    parser.add_argument("--part", choices=("experts", "speed", "all"), default="all")
    args = parser.parse_args()
    if args.part in ("experts", "all"):
        print(f"{'task':30s} {'clean %':>8s} {'tasks/h':>8s}  collisions by kind (all agents, all episodes)")
        for name, kwargs in EXPERT_SETUPS:
            result = run_experts(kwargs, args.episodes)
            kinds = {k: result["collisions"][k] for k in COLLISION_KINDS if result["collisions"][k]}
            print(f"{name:30s} {100 * result['clean']:8.1f} {result['per_hour']:8.0f}  {kinds or 'none'}")
        print(f"clean = every agent successful and no collision, over {args.episodes} seeded episodes (target >= 95 %)")
    if args.part in ("speed", "all"):
        measure_fleet(2, 20)  # warm up: load the compiled planner
        print(f"{'environment':34s} {'env step ms':>12s} {'raw physics ms':>15s} {'ratio':>7s} {'steps/s':>8s}")
        rows = [("MagBot/SingleTrack-v0 (1 MagBot)", measure_gym(args.steps))]
        rows += [(f"magbot_fleet_v0 passage, {n} MagBots", measure_fleet(n, args.steps)) for n in (2, 4)]
        for name, (env_s, raw_s) in rows:
            print(f"{name:34s} {env_s * 1e3:12.3f} {raw_s * 1e3:15.3f} {env_s / raw_s:7.3f} {1 / env_s:8.1f}")
        print("ratio = env step / raw physics of the same 40 steps (target <= 1.3 for the fleet of 4)")


if __name__ == "__main__":
    main()
