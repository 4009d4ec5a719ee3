"""The team expert on magbot_movers_v0 (each mover an agent), and the env's step rate beside the Gymnasium env's.

Run: ``python benchmarks/bench_movers.py [--episodes 100] [--seed 1000]``. Per task: episodes where every agent
succeeded, those also without any collision, collisions per episode; then the same seeds and the same actions,
concatenated, replayed in the Gymnasium env in movers mode: env steps per second of each (only ``step`` timed,
the expert's time left out) and the largest difference of the team reward from the Gymnasium reward (0: the same).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from envs import magbot_movers_v0
from envs.magbot_env import MagBotEnv
from magbot_rl.experts import MoverTeamExpert


def team_episode(env, expert, seed: int) -> dict:
    """One seeded episode of the team expert: outcome, actions ``(steps, 9)``, team rewards, step time (s)."""
    observations, _ = env.reset(seed=seed)
    expert.reset()
    actions, team, collisions, step_s = [], [], 0, 0.0
    while env.agents:
        split = expert(observations)
        start = time.perf_counter()
        observations, _, _, _, infos = env.step(split)
        step_s += time.perf_counter() - start
        info = infos["mover0"]
        actions.append(np.concatenate([split[agent] for agent in env.possible_agents]))
        team.append(sum(v for k, v in info.items() if k.startswith("reward_") and not k.startswith("reward_own_")))
        collisions += sum(info["team_collisions"].values())
    success = all(info["is_success"] for info in infos.values())
    return {"success": success, "collisions": collisions, "actions": actions, "team": team, "step_s": step_s}


def gym_episode(env: MagBotEnv, actions: list[np.ndarray], seed: int) -> tuple[list[float], float]:
    """The same episode in the Gymnasium env in movers mode: rewards and step time (s)."""
    env.reset(seed=seed)
    rewards, step_s = [], 0.0
    for action in actions:
        start = time.perf_counter()
        _, reward, _, _, _ = env.step(action)
        step_s += time.perf_counter() - start
        rewards.append(reward)
    return rewards, step_s


def run_task(task: str, episodes: int, seed: int) -> dict:
    """Totals over ``episodes`` episodes, each replayed in the Gymnasium env right after it (so that load on the
    machine falls on both alike)."""
    env = magbot_movers_v0.parallel_env(task=task)
    expert = MoverTeamExpert(env)
    gym_env = MagBotEnv(magbot_movers_v0.TASKS[task].name, action_mode="movers")
    gym_episode(gym_env, team_episode(env, expert, seed)["actions"], seed)  # untimed: first calls load kernels
    totals = {"success": 0, "clean": 0, "collisions": 0, "steps": 0, "step_s": 0.0, "gym_step_s": 0.0, "diff": 0.0}
    for episode in range(episodes):
        result = team_episode(env, expert, seed + episode)
        gym_rewards, gym_step_s = gym_episode(gym_env, result["actions"], seed + episode)
        totals["success"] += result["success"]
        totals["clean"] += result["success"] and result["collisions"] == 0
        totals["collisions"] += result["collisions"]
        totals["steps"] += len(result["actions"])
        totals["step_s"] += result["step_s"]
        totals["gym_step_s"] += gym_step_s
        totals["diff"] = max(totals["diff"], float(np.abs(np.subtract(result["team"], gym_rewards)).max()))
    env.close()
    gym_env.close()
    return totals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first episode")
    args = parser.parse_args()
    print(f"{'task':11s} {'episodes':>8s} {'success':>8s} {'no coll.':>9s} {'coll./ep':>9s} {'steps/ep':>9s} "
          f"{'movers/s':>9s} {'gym/s':>8s} {'ratio':>6s} {'max |team - gym|':>17s}")  # fmt: skip
    for task in magbot_movers_v0.TASKS:
        team = run_task(task, args.episodes, args.seed)
        n, steps, difference = args.episodes, team["steps"], team["diff"]
        movers_rate, gym_rate = steps / team["step_s"], steps / team["gym_step_s"]
        print(f"{task:11s} {n:8d} {team['success'] / n:8.0%} {team['clean'] / n:9.0%} {team['collisions'] / n:9.2f} "
              f"{steps / n:9.1f} {movers_rate:9.0f} {gym_rate:8.0f} {movers_rate / gym_rate:6.2f} "
              f"{difference:17.2g}")  # fmt: skip
    print(
        f"seeds {args.seed}..{args.seed + args.episodes - 1}; success: every agent successful (the team's success); "
        "no coll.: successful without any collision; movers/s and gym/s: env steps per second, step() alone"
    )


if __name__ == "__main__":
    main()
