"""Throughput of training: env steps per second while SB3 trains, for each algorithm and the settings that change
its cost (train_freq, gradient_steps, batch size, several envs, torch threads), beside the env alone.

Each variant is the suite's own path (``config_from_dict`` -> ``build_vec_env`` -> ``build_model``, as train.py
builds a run) on one task. The off-policy ones first fill ``learning_starts`` (not timed), then ``--steps`` env
steps are timed with learning on. PPO's are timed in whole rollouts of n_steps per env with their updates, and
the steps it took are counted. "env alone" steps the same vector env with random actions. Every step counts,
failed episodes included. The variants run one after the other in each repeat (interleaved, so that all share the
machine's load of the moment); the table gives medians.
Run: ``python benchmarks/bench_training.py [--env MagBot/Reach-v0] [--steps 2000] [--repeats 2] [--only SAC]``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from magbot_rl.config import config_from_dict
from magbot_rl.training import build_model, build_vec_env

LEARNING_STARTS = 500
# label -> (algorithm, algorithm kwargs, n_envs, torch threads)
VARIANTS = {
    "SAC (train_freq 1, gradient_steps 1, batch 256)": ("SAC", {}, 1, 1),
    "SAC batch 64": ("SAC", {"batch_size": 64}, 1, 1),
    "SAC train_freq 4, gradient_steps 1": ("SAC", {"train_freq": 4}, 1, 1),
    "SAC train_freq 4, gradient_steps 4": ("SAC", {"train_freq": 4, "gradient_steps": 4}, 1, 1),
    "SAC 2 torch threads": ("SAC", {}, 1, 2),
    "SAC 4 envs (1 update per 4 env steps)": ("SAC", {}, 4, 1),
    "SAC 4 envs, gradient_steps 4": ("SAC", {"gradient_steps": 4}, 4, 1),
    "TD3 (train_freq 1, gradient_steps 1, batch 256)": ("TD3", {}, 1, 1),
    "TQC (train_freq 1, gradient_steps 1, batch 256)": ("TQC", {}, 1, 1),
    "PPO (n_steps 2048 a env, batch 64, 10 epochs)": ("PPO", {}, 1, 1),
    "PPO 4 envs": ("PPO", {}, 4, 1),
}


def steps_per_second(env_id: str, label: str, steps: int) -> float:
    """Env steps per second of training variant ``label`` over ``steps`` env steps (``label`` "env alone": random
    actions in one env, no learning)."""
    if label == "env alone":
        venv = build_vec_env(config_from_dict({"env": {"id": env_id}}), 0, None)
        venv.reset()
        actions = np.random.default_rng(0).uniform(-1, 1, (steps, 1, *venv.action_space.shape)).astype(np.float32)
        begin = time.perf_counter()
        for action in actions:
            venv.step(action)
        venv.close()
        return steps / (time.perf_counter() - begin)
    name, kwargs, n_envs, threads = VARIANTS[label]
    off_policy = name != "PPO"
    kwargs = {**kwargs, "learning_starts": LEARNING_STARTS} if off_policy else kwargs
    config = config_from_dict({"env": {"id": env_id, "n_envs": n_envs}, "algorithm": {"name": name, "kwargs": kwargs}})
    venv = build_vec_env(config, 0, None)
    torch.set_num_threads(threads)
    with tempfile.TemporaryDirectory() as run_dir:
        model = build_model(config, venv, Path(run_dir))
        model.tensorboard_log = None
        if off_policy:
            model.learn(LEARNING_STARTS)  # the buffer's first transitions, no updates: not timed
        before, begin = model.num_timesteps, time.perf_counter()
        model.learn(steps, reset_num_timesteps=not off_policy)
        elapsed = time.perf_counter() - begin
        done = model.num_timesteps - before  # PPO collects whole rollouts: more than asked where steps < n_steps
    venv.close()
    return done / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="MagBot/Reach-v0")
    parser.add_argument("--steps", type=int, default=2000, help="timed env steps per variant (PPO: whole rollouts)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--only", default="", help="run only the variants whose label starts with this")
    args = parser.parse_args()
    labels = ["env alone"] + [label for label in VARIANTS if label.startswith(args.only)]
    rates: dict[str, list[float]] = {label: [] for label in labels}
    for repeat in range(args.repeats):
        for label in labels:
            rates[label].append(steps_per_second(args.env, label, args.steps))
            print(f"repeat {repeat}: {label}: {rates[label][-1]:.0f} env steps/s", flush=True)
    alone = statistics.median(rates["env alone"])
    print(f"\n{args.env}, {args.steps} timed env steps, median of {args.repeats} (ms per env step, share of the env's)")
    print("| variant | env steps/s | ms per env step | env alone / this |\n|---|---|---|---|")
    for label in labels:
        rate = statistics.median(rates[label])
        print(f"| {label} | {rate:.0f} | {1000 / rate:.2f} | {alone / rate:.1f}x |")


if __name__ == "__main__":
    main()
