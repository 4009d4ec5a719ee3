"""Speed of the environments: ``env.step`` versus the raw physics it contains.

Each environment runs its scripted expert; right after every ``env.step`` its 40 physics steps are replayed from
the same start state with plain ``mj_step`` and the very controls the step applied, so that both timings share
the machine's load of the moment (this machine's speed drifts by a factor of several within minutes).
Run: ``MUJOCO_GL=egl python benchmarks/bench_envs.py [--repeats 5] [--steps 400]``; medians over the repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np

import envs
from magbot_rl.experts import expert_for

SPEC = mujoco.mjtState.mjSTATE_INTEGRATION  # full physics state plus the solver warm start


def timed_step(sim, step, replay: mujoco.MjData, start: np.ndarray) -> tuple[float, float]:
    """Seconds of ``step()`` and of the same physics replayed raw right after it: from the state it started from
    (kept in ``start``), with the controls it applied, on ``replay``; interleaved so that both see the same load."""
    mujoco.mj_getState(sim.model, sim.data, start, SPEC)
    begin = time.perf_counter()
    step()
    env_s = time.perf_counter() - begin
    mujoco.mj_setState(sim.model, replay, start, SPEC)
    begin = time.perf_counter()
    for ctrl in sim.last_controls():
        replay.ctrl[:] = ctrl
        mujoco.mj_step(sim.model, replay)
    return env_s, time.perf_counter() - begin


def measure(env_id: str, mode: str, n_steps: int, seed: int) -> tuple[float, float]:
    """Seconds per env step, and per the same 40 physics steps replayed raw right after each env step."""
    env = gym.make(env_id, action_mode=mode)
    sim = env.unwrapped.sim
    replay = mujoco.MjData(sim.model)
    expert = expert_for(env)
    env_seconds = raw_seconds = worst = 0.0
    start = np.zeros(mujoco.mj_stateSize(sim.model, SPEC))
    obs, _ = env.reset(seed=seed)
    expert.reset()
    outcome = {}

    def step():
        outcome["obs"], _, outcome["terminated"], outcome["truncated"], _ = env.step(expert(obs))

    for step_index in range(n_steps):
        env_s, raw_s = timed_step(sim, step, replay, start)
        env_seconds, raw_seconds = env_seconds + env_s, raw_seconds + raw_s
        worst = max(worst, np.abs(replay.qpos - sim.data.qpos).max())
        obs, terminated, truncated = outcome["obs"], outcome["terminated"], outcome["truncated"]
        if terminated or truncated:
            obs, _ = env.reset(seed=seed + step_index + 1)
            expert.reset()
    if worst > 1e-6:
        print(f"warning: the replay of {env_id} drifted from the environment's run by {worst:.2e}")
    env.close()
    return env_seconds / n_steps, raw_seconds / n_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=400, help="env steps per run")
    args = parser.parse_args()
    measure(envs.TASKS[0].name, "gripper", 20, seed=0)  # warm up: load the compiled set-point generator
    print(f"{'environment':28s} {'actions':8s} {'env step ms':>12s} {'raw physics ms':>15s} {'ratio':>7s}")
    for task in envs.TASKS:
        for mode in ("gripper", "movers"):
            runs = [measure(task.name, mode, args.steps, seed=100 * r) for r in range(args.repeats)]
            env_ms = statistics.median(r[0] for r in runs) * 1e3
            raw_ms = statistics.median(r[1] for r in runs) * 1e3
            ratio = statistics.median(r[0] / r[1] for r in runs)
            print(f"{task.name:28s} {mode:8s} {env_ms:12.3f} {raw_ms:15.3f} {ratio:7.3f}")
    print("ratio = env step / raw physics of the same 40 steps (median of per-run ratios; target <= 1.3)")


if __name__ == "__main__":
    main()
