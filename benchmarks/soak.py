"""Soak test: hostile actions on every environment and action mode, counting what must never happen.

Policies, in turn for equal shares of the steps: uniform random, always +1, always -1, +1/-1 alternating every
step, and finger hammering (the finger axis, or mover 3's yaw, slammed between -1 and +1 every step while the
rest holds). Gripper actions act on all seven pose axes (and the mode where the task has one), a superset of each
task's default axes. Counted: exceptions, non-finite observations or rewards, MuJoCo warnings, movers whose
planned 1 ms set-points left the tiles (an accepted command at fault), movers off the tiles although their
set-points stayed on (pushed there: after a collision, or tracking error), and collisions by kind.

    MUJOCO_GL=egl python benchmarks/soak.py --steps 25000
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from collections import Counter

import gymnasium as gym
import numpy as np

import envs
from magbot_rl.model.kinematics import POSE_FIELDS

POLICIES = ("random", "plus", "minus", "alternating", "fingers")


def _action(policy: str, step: int, space: gym.spaces.Box, finger: int, rng: np.random.Generator) -> np.ndarray:
    sign = 1.0 if step % 2 == 0 else -1.0
    if policy == "random":
        return rng.uniform(-1.0, 1.0, space.shape).astype(np.float32)
    if policy == "plus":
        return np.ones(space.shape, np.float32)
    if policy == "minus":
        return -np.ones(space.shape, np.float32)
    if policy == "alternating":
        return np.full(space.shape, sign, np.float32)
    action = np.zeros(space.shape, np.float32)
    action[finger] = sign
    return action


def soak(env_id: str, mode: str, steps: int, seed: int = 0) -> dict:
    """Run ``steps`` steps split over :data:`POLICIES`; returns the counts."""
    options = {"axes": POSE_FIELDS} if mode == "gripper" else {}
    env = gym.make(env_id, action_mode=mode, **options)
    sim = env.unwrapped.sim
    finger = POSE_FIELDS.index("finger_opening") if mode == "gripper" else 8  # mover 3's gamma
    rng = np.random.default_rng(seed)
    counts: Counter = Counter()
    collisions: Counter = Counter()
    start = time.perf_counter()
    per_policy = steps // len(POLICIES)
    episode = 0
    for policy in POLICIES:
        touched: set[int] = set()
        env.reset(seed=seed + episode)
        episode += 1
        for step in range(per_policy):
            try:
                observation, reward, terminated, truncated, info = env.step(
                    _action(policy, step, env.action_space, finger, rng)
                )
            except Exception as error:  # counting every kind of failure is the point of a soak
                counts[f"exception {type(error).__name__}: {error}"[:160]] += 1
                env.reset(seed=seed + episode)
                episode += 1
                continue
            counts["steps"] += 1
            flat = (
                np.concatenate([np.ravel(v) for v in observation.values()])
                if isinstance(observation, dict)
                else observation
            )
            counts["non_finite"] += int(not (np.isfinite(flat).all() and np.isfinite(reward)))
            counts["command_refused"] += int(info["command_refused"])
            collisions.update({k: v for k, v in info["collisions"].items() if v})
            touched |= _touched_movers(sim)
            planned_on = sim.scene.layout.footprints_on_tiles(sim.last_mover_setpoints()[1:]).all(axis=0)
            for k in sim.last_collisions.mover_off_tiles:
                if not planned_on[k]:
                    counts["off_tiles_planned"] += 1  # an accepted command took the set-point off the tiles
                elif k in touched:
                    counts["off_tiles_pushed_by_contact"] += 1  # it (or its MagBot) hit something this episode
                else:
                    counts["off_tiles_tracking"] += 1
            if terminated or truncated:
                touched = set()
                _count_episode(counts, sim)
                env.reset(seed=seed + episode)
                episode += 1
        _count_episode(counts, sim)
    counts["episodes"] = episode
    wall = time.perf_counter() - start
    env.close()
    return {"env": env_id, "mode": mode, "wall_s": wall, "counts": dict(counts), "collisions": dict(collisions)}


def _count_episode(counts: Counter, sim) -> None:
    """Add what an episode's simulation kept since its reset: MuJoCo warnings and braking periods."""
    counts["warnings"] += sum(sim.warnings().values())
    counts["braking_periods"] += sum(m.braking_periods for m in sim.magbots)


def _touched_movers(sim) -> set[int]:
    """Movers that touched anything in the last step, or whose MagBot's parts did (a jammed gripper stalls them)."""
    seen = sim.last_collisions
    movers = {k for pair in seen.mover_mover for k in pair} | {k for k, _ in seen.mover_objects}
    movers |= {k for _, k in seen.magbot_movers}
    magbots = (
        set(seen.magbot_tiles) | {b for b, _ in seen.magbot_objects} | {b for pair in seen.magbot_magbot for b in pair}
    )
    magbots |= {b for b, _ in seen.magbot_movers}
    return movers | {k for b in magbots for k in sim.magbots[b].mover_indices}


def _run(job: tuple[str, str, int]) -> dict:
    return soak(*job)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=25_000, help="steps per env id and action mode")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    jobs = [(env_id, mode, args.steps) for env_id in envs.ENV_IDS for mode in ("gripper", "movers")]
    with multiprocessing.Pool(args.processes) as pool:
        results = pool.map(_run, jobs)
    keys = ["steps", "episodes", "non_finite", "warnings", "off_tiles_planned", "off_tiles_pushed_by_contact",
            "off_tiles_tracking", "command_refused", "braking_periods"]  # fmt: skip
    exceptions = 0
    print(f"{'env':24s} {'mode':8s} " + " ".join(f"{k:>12.12s}" for k in keys) + "  steps/s  collisions")
    for r in results:
        c = r["counts"]
        exceptions += sum(v for k, v in c.items() if k.startswith("exception"))
        rate = c.get("steps", 0) / r["wall_s"]
        print(
            f"{r['env']:24s} {r['mode']:8s} " + " ".join(f"{c.get(k, 0):12d}" for k in keys)
            + f"  {rate:7.0f}  {r['collisions']}"
        )  # fmt: skip
        for k, v in c.items():
            if k.startswith("exception"):
                print(f"    {v} x {k}")
    print(f"exceptions in all: {exceptions}")
    if args.json:
        with open(args.json, "w") as file:
            json.dump(results, file, indent=2)


if __name__ == "__main__":
    main()
