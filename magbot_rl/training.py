"""Training with Stable-Baselines3 from a :class:`~magbot_rl.config.TrainConfig` (the logic behind ``train.py``).

A run lives in ``<root>/<config name>/<date-time>-seed<N>/``::

    config.yaml  command.txt            the resolved config and every command line that ran in the folder
    tb/                                 TensorBoard events (SB3's scalars and the task's own, under task/)
    checkpoints/model_<N>_steps.zip     with vecnormalize_<N>_steps.pkl; the newest also replay_buffer_<N>_steps.pkl
    best_model.zip  best_vecnormalize.pkl  the best evaluation so far (mean return)
    final_model.zip  vecnormalize.pkl   at the end of training
    monitor/  eval/evaluations.npz      per-episode training logs and the periodic evaluations

Ctrl-C saves a checkpoint and returns; :func:`train` with ``resume`` continues from the newest checkpoint of a
run (step count, optimiser, replay buffer and normalisation statistics).
"""

from __future__ import annotations

import datetime
import functools
import re
import shlex
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from magbot_rl.config import (
    DEFAULT_CONFIG,
    OFF_POLICY,
    ConfigError,
    TrainConfig,
    algorithm_class,
    apply_override,
    config_from_dict,
    load_config,
)

CHECKPOINT_PATTERN = re.compile(r"model_(\d+)_steps\.zip$")
ENVS_MODULE = "envs"  # the package that registers the MagBot ids; gymnasium imports it by name on make


def make_env(env_id: str, kwargs: dict):
    """One environment (a module-level function, so subprocess vector envs can pickle it)."""
    import gymnasium as gym

    return gym.make(f"{ENVS_MODULE}:{env_id}", **kwargs)


def build_vec_env(config: TrainConfig, seed: int, monitor_dir: Path | None, n_envs: int | None = None,
                  append: bool = False):  # fmt: skip
    """The vectorised (and monitored) environments of a config, not yet normalised; ``append`` continues the
    monitor files of a resumed run."""
    n_envs = config.env.n_envs if n_envs is None else n_envs
    vec_env_cls = SubprocVecEnv if config.env.vec_env == "subproc" and n_envs > 1 else DummyVecEnv
    return make_vec_env(
        functools.partial(make_env, config.env.id, dict(config.env.kwargs)),
        n_envs=n_envs,
        seed=seed,
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
        monitor_kwargs={"info_keywords": ("is_success",), "override_existing": not append},
        vec_env_cls=vec_env_cls,
    )


def _policy_kwargs(config: TrainConfig) -> dict:
    import torch

    kwargs = dict(config.algorithm.policy_kwargs)
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "elu": torch.nn.ELU,
                                   "leaky_relu": torch.nn.LeakyReLU, "gelu": torch.nn.GELU,
                                   "silu": torch.nn.SiLU}[kwargs["activation_fn"]]  # fmt: skip
    return kwargs


def build_model(config: TrainConfig, venv, run_dir: Path):
    """A new SB3 model for the config on ``venv``."""
    from gymnasium import spaces

    a = config.algorithm
    kwargs = dict(a.kwargs)
    if a.her is not None:
        from stable_baselines3 import HerReplayBuffer

        kwargs["replay_buffer_class"] = HerReplayBuffer
        # Infos carry the goal-independent reward terms (collisions, projection) that compute_reward adds back.
        kwargs["replay_buffer_kwargs"] = {"copy_info_dict": True, **a.her}
    if a.action_noise_std:
        from stable_baselines3.common.noise import NormalActionNoise

        n = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), a.action_noise_std * np.ones(n))
    policy = a.policy or ("MultiInputPolicy" if isinstance(venv.observation_space, spaces.Dict) else "MlpPolicy")
    return algorithm_class(a.name)(
        policy, venv, policy_kwargs=_policy_kwargs(config), seed=config.seed, device=config.device,
        tensorboard_log=str(run_dir / "tb"), verbose=0, **kwargs,
    )  # fmt: skip


def new_run_dir(root: Path, config: TrainConfig) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = Path(root) / config.name / f"{stamp}-seed{config.seed}"
    suffix = 1
    while run_dir.exists():  # two runs started in the same second
        run_dir, suffix = run_dir.with_name(f"{stamp}-{suffix}-seed{config.seed}"), suffix + 1
    run_dir.mkdir(parents=True)
    return run_dir


def checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    """``(steps, path)`` of a run's checkpoints, oldest first."""
    found = []
    for path in (Path(run_dir) / "checkpoints").glob("model_*_steps.zip"):
        match = CHECKPOINT_PATTERN.search(path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found)


def save_checkpoint(model, run_dir: Path) -> Path:
    """Model, replay buffer (off-policy) and normalisation statistics at the current step."""
    folder = Path(run_dir) / "checkpoints"
    folder.mkdir(exist_ok=True)
    steps = model.num_timesteps
    path = folder / f"model_{steps}_steps.zip"
    model.save(path)
    if getattr(model, "replay_buffer", None) is not None:  # only the newest is kept: buffers are large
        for older in folder.glob("replay_buffer_*_steps.pkl"):
            older.unlink()
        model.save_replay_buffer(folder / f"replay_buffer_{steps}_steps.pkl")
    if model.get_vec_normalize_env() is not None:
        model.get_vec_normalize_env().save(str(folder / f"vecnormalize_{steps}_steps.pkl"))
    return path


class TaskMetricsCallback(BaseCallback):
    """TensorBoard scalars of the task per finished training episode (under ``task/``): success rate,
    collisions by kind, each reward term's episode sum and the simulated time per completed task."""

    def _on_training_start(self) -> None:
        self.sums = [defaultdict(float) for _ in range(self.training_env.num_envs)]
        self.period_s = self.training_env.get_attr("control_period_s")[0]

    def _on_step(self) -> bool:
        for sums, info, done in zip(self.sums, self.locals["infos"], self.locals["dones"]):
            for key, value in info.items():
                if key.startswith("reward_"):
                    sums[key] += value
            for kind, count in info.get("collisions", {}).items():
                sums[f"collisions_{kind}"] += count
            sums["steps"] += 1
            if done:
                success = bool(info.get("is_success", False))
                self.logger.record_mean("task/success_rate", float(success))
                if success:
                    self.logger.record_mean("task/time_per_task_s", sums["steps"] * self.period_s)
                for key, value in sums.items():
                    if key != "steps":
                        self.logger.record_mean(f"task/{key}", value)
                sums.clear()
        return True


class CheckpointEveryCallback(BaseCallback):
    """:func:`save_checkpoint` every ``every_steps`` env steps (all envs together; 0: never)."""

    def __init__(self, run_dir: Path, every_steps: int) -> None:
        super().__init__()
        self.run_dir, self.every_steps = run_dir, every_steps

    def _next(self) -> int:
        return (self.num_timesteps // self.every_steps + 1) * self.every_steps if self.every_steps else 0

    def _on_training_start(self) -> None:
        self.next_steps = self._next()

    def _on_step(self) -> bool:
        if self.every_steps and self.num_timesteps >= self.next_steps:
            save_checkpoint(self.model, self.run_dir)
            self.next_steps = self._next()
        return True


class SaveNormalisationCallback(BaseCallback):
    """Keep the normalisation statistics of the best model next to it (called on each new best)."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path

    def _on_step(self) -> bool:
        if self.model.get_vec_normalize_env() is not None:
            self.model.get_vec_normalize_env().save(str(self.path))
        return True


def _callbacks(config: TrainConfig, run_dir: Path, eval_env, previous_evaluations: Path | None) -> CallbackList:
    callbacks = [CheckpointEveryCallback(run_dir, config.checkpoint_every_steps), TaskMetricsCallback()]
    if eval_env is not None:
        evaluation = EvalCallback(
            eval_env, n_eval_episodes=config.eval.episodes,
            eval_freq=max(1, config.eval.every_steps // config.env.n_envs),  # in calls: one call = n_envs steps
            log_path=str(run_dir / "eval"), best_model_save_path=str(run_dir), deterministic=config.eval.deterministic,
            callback_on_new_best=SaveNormalisationCallback(run_dir / "best_vecnormalize.pkl"), verbose=1,
        )  # fmt: skip
        if previous_evaluations is not None and previous_evaluations.is_file():  # resume: keep the history
            old = np.load(previous_evaluations)
            evaluation.evaluations_timesteps = list(old["timesteps"])
            evaluation.evaluations_results = [list(r) for r in old["results"]]
            evaluation.evaluations_length = [list(r) for r in old["ep_lengths"]]
            if "successes" in old:
                evaluation.evaluations_successes = [list(r) for r in old["successes"]]
            evaluation.best_mean_reward = float(np.max(np.mean(old["results"], axis=1)))
        callbacks.append(evaluation)
    return CallbackList(callbacks)


def resolve_resume(path: Path) -> tuple[Path, Path]:
    """The run folder and checkpoint of ``--resume PATH`` (a run folder: its newest checkpoint)."""
    path = Path(path)
    if path.is_dir():
        found = checkpoints(path)
        if not found:
            raise ConfigError(f"--resume {str(path)!r}: the run folder has no checkpoints/model_<N>_steps.zip")
        return path, found[-1][1]
    if path.is_file() and CHECKPOINT_PATTERN.search(path.name) and path.parent.name == "checkpoints":
        return path.parent.parent, path
    raise ConfigError(f"--resume {str(path)!r}: expected a run folder or one of its checkpoints/model_<N>_steps.zip")


def train(config: TrainConfig, root: str | Path = "runs", resume: str | Path | None = None,
          command: str | None = None, progress_bar: bool = True) -> tuple[Path, bool]:  # fmt: skip
    """Train (or resume) a run; returns its folder and whether it finished. Ctrl-C saves a checkpoint and returns
    normally (not finished)."""
    import torch

    torch.set_num_threads(config.torch_threads)
    if resume is not None:
        run_dir, checkpoint = resolve_resume(Path(resume))
        steps = int(CHECKPOINT_PATTERN.search(checkpoint.name).group(1))
    else:
        run_dir, checkpoint, steps = new_run_dir(Path(root), config), None, 0
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config.to_dict(), sort_keys=False))
    with open(run_dir / "command.txt", "a") as log:
        log.write((command or " ".join(shlex.quote(a) for a in sys.argv)) + "\n")
    print(f"run folder: {run_dir}", flush=True)
    seed = config.seed + steps  # a resumed run draws new episodes, reproducibly
    resuming = checkpoint is not None
    venv = build_vec_env(config, seed, run_dir / "monitor", append=resuming)
    eval_env = build_vec_env(config, seed + 10_000, run_dir / "eval", 1, resuming) if config.eval.every_steps else None
    normalise = config.env.normalize_observation or config.env.normalize_reward
    if normalise:
        statistics = None if checkpoint is None else checkpoint.with_name(f"vecnormalize_{steps}_steps.pkl")
        if statistics is not None and statistics.is_file():
            venv = VecNormalize.load(str(statistics), venv)
        else:
            venv = VecNormalize(venv, norm_obs=config.env.normalize_observation,
                                norm_reward=config.env.normalize_reward)  # fmt: skip
        if eval_env is not None:
            eval_env = VecNormalize(eval_env, training=False, norm_obs=config.env.normalize_observation,
                                    norm_reward=False)  # fmt: skip
    if checkpoint is None:
        model = build_model(config, venv, run_dir)
    else:
        model = algorithm_class(config.algorithm.name).load(
            checkpoint, env=venv, device=config.device, tensorboard_log=str(run_dir / "tb")
        )
        buffer = checkpoint.with_name(f"replay_buffer_{steps}_steps.pkl")
        if config.algorithm.name in OFF_POLICY and buffer.is_file():
            model.load_replay_buffer(buffer)
        model.set_random_seed(seed)
    callbacks = _callbacks(config, run_dir, eval_env, run_dir / "eval" / "evaluations.npz" if checkpoint else None)
    remaining = max(config.total_timesteps - model.num_timesteps, 0)
    started = time.perf_counter()
    try:
        model.learn(
            remaining, callback=callbacks, tb_log_name=config.algorithm.name, reset_num_timesteps=checkpoint is None,
            progress_bar=progress_bar,
        )  # fmt: skip
    except KeyboardInterrupt:
        path = save_checkpoint(model, run_dir)
        print(f"\ninterrupted at step {model.num_timesteps}: saved {path}")
        print(f"resume with: python train.py --resume {run_dir}")
        _close(venv, eval_env)
        return run_dir, False
    model.save(run_dir / "final_model.zip")
    if not checkpoints(run_dir) or checkpoints(run_dir)[-1][0] != model.num_timesteps:  # not saved at this step yet
        save_checkpoint(model, run_dir)
    if model.get_vec_normalize_env() is not None:
        model.get_vec_normalize_env().save(str(run_dir / "vecnormalize.pkl"))
    elapsed = time.perf_counter() - started
    print(f"trained {model.num_timesteps} steps ({remaining} in {elapsed:.0f} s): {run_dir / 'final_model.zip'}")
    _close(venv, eval_env)
    return run_dir, True


def final_evaluation(run_dir: Path, episodes: int) -> int:
    """Evaluate a finished run as ``eval.py`` does (its best model, deterministic, on eval.py's seeds, 1000000 and
    up), writing ``evaluation.json``, ``curves.png`` and ``evaluation.mp4`` into the run folder; returns eval's exit
    code. A failure here (no OpenGL for the video, say) is one line: the trained run is saved either way."""
    from magbot_rl.evaluation import main as evaluate

    print(
        f"run folder: {run_dir}\nevaluating it over {episodes} episodes: python eval.py {run_dir} --episodes {episodes}"
    )
    outputs = [
        "--json",
        run_dir / "evaluation.json",
        "--plot",
        run_dir / "curves.png",
        "--video",
        run_dir / "evaluation.mp4",
    ]
    try:
        return evaluate([str(run_dir), "--episodes", str(episodes), *map(str, outputs)])
    except Exception as error:  # noqa: BLE001  (rendering and video backends raise many kinds)
        print(f"error: the evaluation of {run_dir} failed ({type(error).__name__}: {error}); the trained run is "
              f"saved; evaluate it with python eval.py {run_dir}", file=sys.stderr)  # fmt: skip
        return 1


def _close(*vec_envs) -> None:
    for venv in vec_envs:
        if venv is not None:
            try:
                venv.close()
            except (EOFError, BrokenPipeError, ConnectionResetError):  # subprocesses already gone after Ctrl-C
                pass


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="Train a policy on a MagBot environment from a YAML config.")
    parser.add_argument("config", nargs="?",
                        help="YAML config file, or a packaged config's name (default: reach_ppo)")  # fmt: skip
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config key, e.g. --set total_timesteps=1000 --set env.n_envs=2")  # fmt: skip
    parser.add_argument("--seed", type=int, help="shorthand for --set seed=N")
    parser.add_argument("--run-dir", default="runs", help="root folder of the runs (default: runs)")
    parser.add_argument("--resume", help="a run folder (its newest checkpoint) or a checkpoint to continue")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--no-eval",
        action="store_true",
        help="skip the evaluation of the finished run (eval.episodes episodes, with curves and video)",
    )
    args = parser.parse_args(argv)
    overrides = args.set + ([f"seed={args.seed}"] if args.seed is not None else [])
    try:
        if args.resume is not None:
            if args.config is not None:
                raise ConfigError("give either a config or --resume (a resumed run keeps its own config.yaml)")
            run_dir, _ = resolve_resume(Path(args.resume))
            saved = yaml.safe_load((run_dir / "config.yaml").read_text())
            for override in overrides:
                saved = apply_override(saved, override)
            config = config_from_dict(saved)
        else:
            config = load_config(args.config or DEFAULT_CONFIG, overrides)
        run_dir, finished = train(config, args.run_dir, args.resume, progress_bar=not args.no_progress)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if finished and not args.no_eval:
        return final_evaluation(run_dir, config.eval.episodes)
    return 0
