"""Training with Stable-Baselines3 from a :class:`~magbot_rl.config.TrainConfig` (the logic behind ``train.py``).

A run lives in ``<root>/<config name>/<date-time>-seed<N>/``::

    config.yaml  command.txt          the resolved config and every command line that ran in the folder
    tb/                               TensorBoard events (SB3's scalars and the task's own, under task/)
    checkpoints/<N>_steps/            model.zip, vecnormalize.npz, positions.json (monitor files' sizes) and, in the
                                      newest, replay_buffer.pkl; each folder whole or absent (see persistence)
    best/  final/                     the best evaluation so far (mean return) and the end of training, as units
    monitor/  eval/evaluations.npz    per-episode training logs and the periodic evaluations
    .lock                             held while a training writes here (its pid inside)

Ctrl-C stops at the next consistent step and saves a checkpoint; a second Ctrl-C stops at once, keeping the last
complete one. :func:`train` with ``resume`` continues from the newest whole checkpoint of a run (step count,
optimiser, replay buffer and normalisation statistics): nothing trained on before it is lost.
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import functools
import io
import itertools
import json
import os
import re
import shlex
import shutil
import signal
import sys
import threading
import time
import zipfile
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from magbot_rl import persistence
from magbot_rl.config import (
    DEFAULT_CONFIG,
    OFF_POLICY,
    ConfigError,
    TrainConfig,
    algorithm_class,
    apply_override,
    check_device,
    config_from_dict,
    load_config,
)
from magbot_rl.demos import DemoError
from magbot_rl.multiagent import agent_vec_env, is_parallel_env, make_parallel_env

CHECKPOINT_PATTERN = re.compile(r"(\d+)_steps")  # a checkpoint folder's name
ENVS_MODULE = "envs"  # the package that registers the MagBot ids; gymnasium imports it by name on make


def make_env(env_id: str, kwargs: dict):
    """One environment (a module-level function, so subprocess vector envs can pickle it). In a subprocess
    worker, Ctrl-C is left to the main process, which stops the training at a consistent step."""
    import multiprocessing

    import gymnasium as gym

    if multiprocessing.parent_process() is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    return gym.make(f"{ENVS_MODULE}:{env_id}", **kwargs)


def make_agents_env(env_id: str, kwargs: dict):
    """One PettingZoo env (see :func:`make_env` on subprocess workers and Ctrl-C)."""
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return make_parallel_env(env_id, kwargs)


def build_vec_env(config: TrainConfig, seed: int, monitor_dir: Path | None, n_envs: int | None = None,
                  append: bool = False):  # fmt: skip
    """The vectorised (and monitored) environments of a config, not yet normalised; ``append`` continues the
    monitor files of a resumed run. A PettingZoo env gives one slot per agent and copy
    (:func:`~magbot_rl.multiagent.agent_vec_env`), monitored in one file, ``agents.monitor.csv``; ``vec_env:
    native`` the native vector env (:class:`~magbot_rl.native_vec.NativeVecEnv`), in ``native.monitor.csv``."""
    n_envs = config.env.n_envs if n_envs is None else n_envs
    if is_parallel_env(config.env.id):
        factory = functools.partial(make_agents_env, config.env.id, dict(config.env.kwargs))
        venv = agent_vec_env(factory, n_envs, n_envs if config.env.vec_env == "subproc" and n_envs > 1 else 0)
        venv.seed(seed)
        return _monitored(venv, config.env.id, monitor_dir, "agents", append)
    if config.env.vec_env == "native":
        from magbot_rl.native_vec import NativeVecEnv

        venv = NativeVecEnv(config.env.id, n_envs, dict(config.env.kwargs))
        venv.seed(seed)
        return _monitored(venv, config.env.id, monitor_dir, "native", append)
    vec_env_cls = SubprocVecEnv if config.env.vec_env == "subproc" and n_envs > 1 else DummyVecEnv
    return make_vec_env(
        functools.partial(make_env, config.env.id, dict(config.env.kwargs)),
        n_envs=n_envs,
        seed=seed,
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
        monitor_kwargs={"info_keywords": ("is_success",), "override_existing": not append},
        vec_env_cls=vec_env_cls,
    )


def _monitored(venv, env_id: str, monitor_dir: Path | None, name: str, append: bool):
    """``venv`` under one VecMonitor writing ``<monitor_dir>/<name>.monitor.csv`` (continued where ``append``)."""
    from stable_baselines3.common.monitor import ResultsWriter
    from stable_baselines3.common.vec_env import VecMonitor

    monitored = VecMonitor(venv, None, info_keywords=("is_success",))
    if monitor_dir is not None:  # VecMonitor's own writer would empty the file of a resumed run
        monitored.results_writer = ResultsWriter(
            str(monitor_dir / name), header={"t_start": monitored.t_start, "env_id": env_id},
            extra_keys=("is_success",), override_existing=not append,
        )  # fmt: skip
    return monitored


def policy_kwargs(config: TrainConfig) -> dict:
    """The config's policy_kwargs with ``activation_fn`` named in YAML turned into its torch class."""
    import torch

    kwargs = dict(config.algorithm.policy_kwargs)
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "elu": torch.nn.ELU,
                                   "leaky_relu": torch.nn.LeakyReLU, "gelu": torch.nn.GELU,
                                   "silu": torch.nn.SiLU}[kwargs["activation_fn"]]  # fmt: skip
    return kwargs


def her_buffer_class(config: TrainConfig):
    """SB3's HerReplayBuffer where the config asks for HER, else None (SB3 then picks its own buffer)."""
    if config.algorithm.her is None:
        return None
    from stable_baselines3 import HerReplayBuffer

    return HerReplayBuffer


def her_buffer_kwargs(config: TrainConfig) -> dict:
    # Infos carry the goal-independent reward terms (collisions, projection) that compute_reward adds back.
    return {"copy_info_dict": True, **config.algorithm.her}


def action_noise(config: TrainConfig, venv):
    """Gaussian exploration noise of ``action_noise_std`` (share of the action range), or None."""
    if not config.algorithm.action_noise_std:
        return None
    from stable_baselines3.common.noise import NormalActionNoise

    n = venv.action_space.shape[0]
    return NormalActionNoise(np.zeros(n), config.algorithm.action_noise_std * np.ones(n))


def build_model(config: TrainConfig, venv, run_dir: Path):
    """A new SB3 model for the config on ``venv``."""
    from gymnasium import spaces

    a = config.algorithm
    kwargs = dict(a.kwargs)
    if a.her is not None:
        kwargs["replay_buffer_class"] = her_buffer_class(config)
        kwargs["replay_buffer_kwargs"] = her_buffer_kwargs(config)
    if a.action_noise_std:
        kwargs["action_noise"] = action_noise(config, venv)
    policy = a.policy or ("MultiInputPolicy" if isinstance(venv.observation_space, spaces.Dict) else "MlpPolicy")
    return algorithm_class(a.name)(
        policy, venv, policy_kwargs=policy_kwargs(config), seed=config.seed, device=config.device,
        tensorboard_log=str(run_dir / "tb"), verbose=0, **kwargs,
    )  # fmt: skip


def load_demos(config: TrainConfig):
    """The config's demonstrations (:class:`magbot_rl.demos.Demos`); DemoError unless they were recorded on the
    config's env and options and, to be pre-filled, fit the replay buffer."""
    from magbot_rl import demos

    probe = make_env(config.env.id, config.env.kwargs)
    try:
        data = demos.load(config.demos.path, probe, config.demos.episodes)
    finally:
        probe.close()
    capacity = config.algorithm.kwargs.get("buffer_size", SB3_BUFFER_SIZE) * config.env.n_envs
    if config.demos.prefill and len(data) > capacity:
        raise DemoError(f"{len(data)} demonstration transitions exceed the replay buffer ({capacity}); raise "
                        f"algorithm.kwargs.buffer_size or use fewer demos.episodes")  # fmt: skip
    return data


SB3_BUFFER_SIZE = 1_000_000  # the off-policy algorithms' default buffer_size


def use_demos(config: TrainConfig, data, model, venv, run_dir: Path, progress_bar: bool) -> None:
    """A new run's demonstrations: behaviour cloning (``demos.bc_epochs``), then the replay buffer's pre-fill
    (``demos.prefill``); what was used goes to ``<run>/demos.json``."""
    from magbot_rl import demos

    d = config.demos
    record = {"path": d.path, "episodes": data.episodes, "successes": data.successes, "transitions": len(data)}
    print(f"demonstrations: {data.episodes} episodes ({data.successes} successful), {len(data)} transitions from "
          f"{d.path}", flush=True)  # fmt: skip
    if d.bc_epochs:
        started = time.perf_counter()
        demos.take_in_statistics(venv, data.observations)
        losses = demos.behaviour_clone(model, data.observations, data.labels, d.bc_epochs, d.bc_batch_size,
                                       d.bc_learning_rate, venv, progress=progress_bar)  # fmt: skip
        record |= {"bc_losses": losses}
        print(f"behaviour cloning: {d.bc_epochs} epochs, loss {losses[0]:.4f} -> {losses[-1]:.4f}", flush=True)
        if d.dagger_rounds:
            env = make_env(config.env.id, config.env.kwargs)
            try:
                record["dagger"] = demos.dagger(
                    model, env, data.observations, data.labels, d.dagger_rounds, d.dagger_episodes,
                    d.dagger_epochs, d.bc_batch_size, d.bc_learning_rate, demos.DAGGER_SEED + config.seed, venv,
                    progress=progress_bar,
                )  # fmt: skip
            finally:
                env.close()
        record["seconds"] = time.perf_counter() - started
        print(f"cloning{' and DAgger' if d.dagger_rounds else ''} took {record['seconds']:.0f} s", flush=True)
    if d.prefill:
        record["prefilled"] = demos.prefill(model, data)
        print(f"replay buffer pre-filled with {record['prefilled']} transitions", flush=True)
    persistence.write_atomic(run_dir / "demos.json", (json.dumps(record, indent=1) + "\n").encode())


class RunError(RuntimeError):
    """A run folder that cannot be created, locked, written or resumed; the message says what to do."""


class SetupInterruptedError(Exception):
    """Ctrl-C before the training loop (which handles Ctrl-C itself): nothing trained; the message says what the
    run folder, if any, holds. ``train.py`` prints it and exits with 130."""


def record_run(run_dir: Path, config, command: str | None) -> None:
    """Write the run's ``config.yaml`` (atomically) and add its command line to ``command.txt``; RunError where
    the folder cannot be written. Both engines' runs start so."""
    try:
        persistence.write_atomic(run_dir / "config.yaml", yaml.safe_dump(config.to_dict(), sort_keys=False).encode())
        with open(run_dir / "command.txt", "a") as log:
            log.write((command or " ".join(shlex.quote(a) for a in sys.argv)) + "\n")
    except OSError as error:
        raise RunError(f"cannot write in the run folder {str(run_dir)!r}: {error.strerror or error}") from None


class TrainingInterrupted(Exception):  # noqa: N818  (a stop asked for, not an error)
    """Raised by :class:`CheckpointEveryCallback` at the first consistent point after a Ctrl-C."""


def new_run_dir(root: Path, config: TrainConfig) -> Path:
    """A new, empty ``root/<name>/<date-time>-seed<N>`` (race-free: two runs started at once get two folders)."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise RunError(f"--run-dir {str(root)!r} is a file, not a folder")
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    try:
        (root / config.name).mkdir(parents=True, exist_ok=True)
        for suffix in itertools.count():
            name = f"{stamp}-seed{config.seed}" if suffix == 0 else f"{stamp}-{suffix}-seed{config.seed}"
            try:
                (root / config.name / name).mkdir()
                return root / config.name / name
            except FileExistsError:  # another run took this name first
                continue
    except OSError as error:
        raise RunError(f"cannot create a run folder under {str(root)!r}: {error.strerror or error}") from None
    raise AssertionError("unreachable")


@contextlib.contextmanager
def run_lock(run_dir: Path):
    """Hold ``run_dir/.lock`` (an exclusive ``flock``, released by the OS if the process dies) while training
    writes to the folder; a second holder gets a :class:`RunError` naming the first one's pid."""
    import fcntl

    path = Path(run_dir) / ".lock"
    try:
        handle = open(path, "a+")
    except OSError as error:
        raise RunError(f"cannot write in the run folder {str(run_dir)!r}: {error.strerror or error}") from None
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            raise RunError(
                f"the run folder {str(run_dir)!r} is being trained by another process (pid {holder}); wait for it "
                f"to end or stop it first"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        yield
    finally:
        handle.close()  # releases the lock


def checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    """``(steps, folder)`` of a run's sealed checkpoints (``checkpoints/<N>_steps/``), oldest first; folders
    still being written (``.tmp-*``) are not among them."""
    folder = Path(run_dir) / "checkpoints"
    found = []
    if folder.is_dir():
        for path in folder.iterdir():
            match = CHECKPOINT_PATTERN.fullmatch(path.name)
            if match and path.is_dir():
                found.append((int(match.group(1)), path))
    return sorted(found)


def monitor_positions(run_dir: Path) -> dict[str, int]:
    """Sizes in bytes of the run's monitor files (training and evaluation), by path inside the run folder."""
    run_dir = Path(run_dir)
    return {str(p.relative_to(run_dir)): p.stat().st_size for p in sorted(run_dir.glob("*/*.monitor.csv"))}


def write_model_unit(model, parent: Path, name: str, meta: dict, positions: dict | None = None) -> Path:
    """Write ``parent/name/`` as one unit (see :mod:`magbot_rl.persistence`): the model, its normalisation
    statistics, for checkpoints (``positions`` given) also the replay buffer and the monitor positions. A failed
    write (full disk, Ctrl-C) leaves no trace and the previous unit of that name whole; OSError -> RunError."""
    temporary = persistence.begin_unit(parent, name)
    try:
        model.save(temporary / persistence.MODEL_FILE)
        if model.get_vec_normalize_env() is not None:
            persistence.save_normalisation(model.get_vec_normalize_env(), temporary / persistence.NORMALISATION_FILE)
        if positions is not None:
            if getattr(model, "replay_buffer", None) is not None:
                model.save_replay_buffer(temporary / persistence.REPLAY_BUFFER_FILE)
            (temporary / persistence.POSITIONS_FILE).write_text(json.dumps(positions))
        return persistence.commit_unit(temporary, name, {"steps": int(model.num_timesteps), **meta})
    except OSError as error:
        raise RunError(f"could not write {Path(parent) / name} ({error.strerror or error}); the run keeps its last "
                       f"complete checkpoint") from None  # fmt: skip
    finally:
        shutil.rmtree(temporary, ignore_errors=True)


def save_checkpoint(model, run_dir: Path, positions: dict[str, int]) -> Path:
    """``checkpoints/<N>_steps/`` at the model's step; older checkpoints lose their replay buffers (large) only
    once this one is whole."""
    folder = Path(run_dir) / "checkpoints"
    folder.mkdir(exist_ok=True)
    unit = write_model_unit(model, folder, f"{model.num_timesteps}_steps", {"kind": "checkpoint"}, positions)
    for _, older in checkpoints(run_dir):
        if older != unit and (older / persistence.REPLAY_BUFFER_FILE).exists():
            persistence.drop_file(older, persistence.REPLAY_BUFFER_FILE)
    return unit


class TaskMetricsCallback(BaseCallback):
    """TensorBoard scalars of the task per finished training episode (under ``task/``): success rate,
    collisions by kind, each reward term's episode sum and the simulated time per completed task."""

    def _on_training_start(self) -> None:
        self.sums = [defaultdict(float) for _ in range(self.training_env.num_envs)]
        self.period_s = self.training_env.get_attr("control_period_s")[0]

    def _on_step(self) -> bool:
        for sums, info, done in zip(self.sums, self.locals["infos"], self.locals["dones"]):
            if not info.get("waiting"):  # a PettingZoo agent that has finished waits for the others: nothing to add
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


class StopRequest:
    """SIGINT while training: the first Ctrl-C asks for a stop at the next consistent point (the run is then
    checkpointed), a second one stops at once (the run keeps its last complete checkpoint)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        self.requested = True
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("\nCtrl-C: stopping at the next consistent step and saving a checkpoint (Ctrl-C again: stop at once, "
              "keeping the last complete checkpoint)", file=sys.stderr, flush=True)  # fmt: skip

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


class CheckpointEveryCallback(BaseCallback):
    """Checkpoints every ``every_steps`` env steps (all envs together; 0: never), taken where the model, its
    replay buffer and the monitor files agree: at the start of a rollout, after the previous one is stored and
    trained on. Remembers that point so that an interrupted run can be saved as it was there."""

    def __init__(self, run_dir: Path, every_steps: int, stop: StopRequest, on_policy: bool) -> None:
        super().__init__()
        self.run_dir, self.every_steps, self.stop, self.on_policy = run_dir, every_steps, stop, on_policy

    def _next(self) -> int:
        return (self.num_timesteps // self.every_steps + 1) * self.every_steps if self.every_steps else 0

    def _on_training_start(self) -> None:
        self.next_steps = self._next()
        self._mark()

    def _mark(self) -> None:
        """Remember the consistent point: step, monitor positions and (on-policy, whose rollout in progress is
        dropped on a stop) the normalisation statistics."""
        self.consistent_steps, self.positions = self.num_timesteps, monitor_positions(self.run_dir)
        normalise = self.model.get_vec_normalize_env()
        if self.on_policy and normalise is not None:
            self.statistics = copy.deepcopy((normalise.obs_rms, normalise.ret_rms))

    def rewind(self) -> None:
        """Put the model back to the consistent point before it is saved after a stop."""
        self.model.num_timesteps = self.consistent_steps
        normalise = self.model.get_vec_normalize_env()
        if self.on_policy and normalise is not None:
            normalise.obs_rms, normalise.ret_rms = copy.deepcopy(self.statistics)

    def _on_rollout_start(self) -> None:
        self._mark()
        if self.stop.requested:
            raise TrainingInterrupted
        if self.every_steps and self.num_timesteps >= self.next_steps:
            save_checkpoint(self.model, self.run_dir, self.positions)
            self.next_steps = self._next()

    def _on_step(self) -> bool:
        # On-policy rollouts are long and discarded after training: stop at once, as of the rollout's start.
        if self.stop.requested and self.on_policy:
            raise TrainingInterrupted
        return True


class SaveBestCallback(BaseCallback):
    """Write the best model so far (with its normalisation) as the run's ``best/`` unit (called on each new best)."""

    def __init__(self, run_dir: Path) -> None:
        super().__init__()
        self.run_dir = run_dir

    def _on_step(self) -> bool:
        write_model_unit(
            self.model, self.run_dir, "best", {"kind": "best", "mean_reward": self.parent.best_mean_reward}
        )
        return True


class AtomicEvalCallback(EvalCallback):
    """SB3's EvalCallback, with ``evaluations.npz`` written to a temporary name and renamed into place (a kill while
    SB3 writes it straight onto the file left a run that could neither resume nor plot); ``evaluate_first``: also
    evaluate before the first step."""

    def __init__(self, *args, evaluate_first: bool = False, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.evaluate_first = evaluate_first

    def _on_training_start(self) -> None:
        super()._on_training_start()
        if self.evaluate_first and self.n_calls == 0:
            self._on_step()  # n_calls 0 is a multiple of eval_freq: an evaluation at step 0

    def _on_step(self) -> bool:
        final = self.log_path  # SB3 appends .npz
        self.log_path = os.path.join(os.path.dirname(final), f"{persistence.TEMPORARY_PREFIX}evaluations-{os.getpid()}")
        try:
            result = super()._on_step()
        finally:
            written, self.log_path = Path(self.log_path + ".npz"), final
        if written.exists():
            with open(written, "rb") as file:
                os.fsync(file.fileno())
            os.replace(written, final + ".npz")
        return result

    def restore_history(self, path: Path, steps: int) -> None:
        """Take the evaluations up to ``steps`` from a resumed run's ``evaluations.npz``, and rewrite it so."""
        try:
            with np.load(path, allow_pickle=False) as old:
                history = {k: np.asarray(old[k]) for k in old.files}
            keep = history["timesteps"] <= steps
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            print(f"{path} is unreadable ({type(error).__name__}: {error}): the evaluation history starts again",
                  file=sys.stderr)  # fmt: skip
            return
        self.evaluations_timesteps = list(history["timesteps"][keep])
        self.evaluations_results = [list(r) for r in history["results"][keep]]
        self.evaluations_length = [list(r) for r in history["ep_lengths"][keep]]
        if "successes" in history:
            self.evaluations_successes = [list(r) for r in history["successes"][keep]]
        if self.evaluations_results:
            self.best_mean_reward = float(np.max(np.mean(self.evaluations_results, axis=1)))
        buffer = io.BytesIO()
        np.savez(buffer, **{k: v[keep] for k, v in history.items()})
        persistence.write_atomic(path, buffer.getvalue())


def _callbacks(config: TrainConfig, run_dir: Path, eval_env, stop: StopRequest, steps: int, n_slots: int,
               evaluate_first: bool = False) -> CallbackList:  # fmt: skip
    """``n_slots``: the training vector env's slots (env copies, times agents for a PettingZoo env);
    ``evaluate_first``: evaluate at step 0 too (a policy pre-trained on demonstrations can be the best)."""
    on_policy = config.algorithm.name not in OFF_POLICY
    callbacks = [
        CheckpointEveryCallback(run_dir, config.checkpoint_every_steps, stop, on_policy),
        TaskMetricsCallback(),
    ]
    if eval_env is not None:
        evaluation = AtomicEvalCallback(
            eval_env, n_eval_episodes=config.eval.episodes * eval_env.num_envs,  # a PettingZoo env: a slot per agent
            eval_freq=max(1, config.eval.every_steps // n_slots),  # in calls: one call = n_slots steps
            log_path=str(run_dir / "eval"), deterministic=config.eval.deterministic,
            callback_on_new_best=SaveBestCallback(run_dir), verbose=1, evaluate_first=evaluate_first,
        )  # fmt: skip
        evaluation.n_calls = steps // n_slots  # a resumed run keeps the schedule of evaluations
        previous = run_dir / "eval" / "evaluations.npz"
        if steps and previous.is_file():  # resume: keep the history up to the checkpoint
            evaluation.restore_history(previous, steps)
        callbacks.append(evaluation)
    return CallbackList(callbacks)


RESUMABLE_PARTS = {"replay_buffer": persistence.REPLAY_BUFFER_FILE, "normalisation": persistence.NORMALISATION_FILE}


def read_run_config(run_dir: Path) -> dict:
    """The mapping in a run folder's ``config.yaml``, read as plain data (``safe_load``); ConfigError otherwise."""
    path = Path(run_dir) / "config.yaml"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise ConfigError(f"{path} is not a readable YAML config ({type(error).__name__}: {error})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must hold a mapping of config keys, got {type(data).__name__}")
    return data


def resolve_resume(path: Path) -> tuple[Path, Path | None]:
    """The run folder of ``--resume PATH`` and the checkpoint it names (None: a run folder, take its newest whole
    checkpoint; see :func:`choose_checkpoint`)."""
    path = Path(path)
    if path.is_dir() and (path / "config.yaml").is_file():
        return path, None
    if path.is_dir() and CHECKPOINT_PATTERN.fullmatch(path.name) and path.parent.name == "checkpoints":
        return path.parent.parent, path
    if path.is_file() and path.name == persistence.MODEL_FILE and CHECKPOINT_PATTERN.fullmatch(path.parent.name):
        return path.parent.parent.parent, path.parent
    if path.name.endswith(".zip") and re.search(r"model_\d+_steps\.zip$", path.name):
        raise RunError(f"--resume {str(path)!r}: a checkpoint of the older layout (flat model_<N>_steps.zip files), "
                       f"which this version cannot resume; start a new run")  # fmt: skip
    raise RunError(f"--resume {str(path)!r}: expected a run folder (with config.yaml) or one of its "
                   f"checkpoints/<N>_steps folders")  # fmt: skip


def choose_checkpoint(run_dir: Path, named: Path | None, needed: list[str], go_without: tuple[str, ...] = ()):
    """The checkpoint to resume from: ``named``, or the newest whole one (damaged ones are skipped, each with a
    line on stderr). Refuses (RunError) one that lacks a part in ``needed`` (names of :data:`RESUMABLE_PARTS`)
    unless that part is in ``go_without``. Returns ``(steps, folder, manifest)``."""
    candidates = [(int(CHECKPOINT_PATTERN.fullmatch(named.name).group(1)), named)] if named else checkpoints(run_dir)
    for steps, unit in reversed(candidates):
        try:
            manifest = persistence.read_manifest(unit)
        except persistence.BrokenCheckpointError as error:
            print(f"skipping checkpoint {unit}: {error}", file=sys.stderr)
            continue
        missing = [part for part in needed if RESUMABLE_PARTS[part] not in manifest["files"] and part not in go_without]
        if missing:
            flags = " ".join(f"--resume-without {part}" for part in missing)
            why = "" if named else " (a newer checkpoint is damaged, or this one's was dropped once a newer was whole)"
            raise RunError(f"checkpoint {unit} has no {' and no '.join(missing)}{why}; resuming without it changes the "
                           f"training: pass {flags} to go on anyway")  # fmt: skip
        return steps, unit, manifest
    raise RunError(f"{str(run_dir)!r} has no whole checkpoint to resume from (checkpoints/<N>_steps with its "
                   f"{persistence.MANIFEST})")  # fmt: skip


def _rewind_monitors(run_dir: Path, positions: dict[str, int]) -> None:
    """Cut the monitor files back to where they were at the checkpoint (episodes after it are trained again)."""
    for name, size in positions.items():
        path = Path(run_dir) / name
        if path.is_file() and path.stat().st_size > size:
            with open(path, "r+b") as file:
                file.truncate(size)


def _set_aside_newer(run_dir: Path, steps: int) -> None:
    """Move checkpoints newer than the one resumed from (damaged, or a named older one was chosen), and a ``best/``
    saved after it, into ``checkpoints/superseded/``, so that neither the next resume nor eval.py takes them."""
    newer = [unit for unit_steps, unit in checkpoints(run_dir) if unit_steps > steps]
    best = Path(run_dir) / "best"
    if best.is_dir():
        try:
            best_steps = persistence.read_manifest(best, verify=False).get("steps", 0)
        except persistence.BrokenCheckpointError:
            best_steps = steps + 1  # not whole: of no use either
        if best_steps > steps:
            newer.append(best)  # an evaluation after the checkpoint: the resumed run evaluates again
    for unit in newer:
        target = run_dir / "checkpoints" / "superseded" / f"{unit.name}-{datetime.datetime.now():%Y%m%d-%H%M%S}"
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(unit, target)
        print(f"moved {unit} aside to {target} (newer than the checkpoint resumed from)", file=sys.stderr)


def load_for_training(config: TrainConfig, unit: Path, manifest: dict, venv, run_dir: Path):
    """An SB3 model from a checkpoint unit, rebuilt without unpickling its zip; the replay buffer (a pickle this
    run wrote itself) is read where the unit has one."""
    rebuilt = persistence.rebuilt_entries(
        config.algorithm.name, venv.observation_space, venv.action_space, config.algorithm.policy,
        policy_kwargs(config), config.algorithm.kwargs, her_buffer_class(config),
    )  # fmt: skip
    model = persistence.load_model(unit / persistence.MODEL_FILE, config.algorithm.name, rebuilt, env=venv,
                                   device=config.device, extra={"tensorboard_log": str(run_dir / "tb")})  # fmt: skip
    if config.algorithm.her is not None:
        model.replay_buffer_kwargs = her_buffer_kwargs(config)
    if config.algorithm.action_noise_std:
        model.action_noise = action_noise(config, venv)
    if config.algorithm.name in OFF_POLICY and persistence.REPLAY_BUFFER_FILE in manifest["files"]:
        model.load_replay_buffer(unit / persistence.REPLAY_BUFFER_FILE)
    return model


def replay_transitions(model) -> int | None:
    """Transitions in an off-policy model's replay buffer (all envs), None for on-policy."""
    buffer = getattr(model, "replay_buffer", None)
    return None if buffer is None else int(buffer.size() * buffer.n_envs)


def train(config: TrainConfig, root: str | Path = "runs", resume: str | Path | None = None,
          command: str | None = None, progress_bar: bool = True,
          resume_without: tuple[str, ...] = ()) -> tuple[Path, bool]:  # fmt: skip
    """Train (or resume) a run; returns its folder and whether it finished. Ctrl-C saves a checkpoint and returns
    normally (not finished). Raises RunError for a run folder that cannot be made, locked, written or resumed."""
    if getattr(config, "engine", "sb3") == "rllib":  # engine: rllib, Ray RLlib's training (magbot_rl.rllib)
        from magbot_rl import rllib

        return rllib.train(config, root, resume, command, progress_bar)
    if resume is not None:
        run_dir, named = resolve_resume(Path(resume))
        demonstrations = None  # a resumed run has them in its buffer and weights
    else:
        demonstrations = None if config.demos is None else load_demos(config)  # a bad dataset: no run folder
        run_dir, named = new_run_dir(Path(root), config), None
    with run_lock(run_dir):
        return _train_locked(config, run_dir, resume is not None, named, command, progress_bar, resume_without,
                             demonstrations)  # fmt: skip


def _train_locked(config, run_dir, resuming, named, command, progress_bar, resume_without, demonstrations):
    import torch

    torch.set_num_threads(config.torch_threads)
    steps, unit = 0, None
    print(f"run folder: {run_dir}", flush=True)
    if resuming:
        for leftover in persistence.remove_temporaries(run_dir / "checkpoints") + persistence.remove_temporaries(
            run_dir
        ):
            print(f"removed {leftover} (left by an interrupted save)", file=sys.stderr)
        needed = [p for p, on in (("replay_buffer", config.algorithm.name in OFF_POLICY),
                                  ("normalisation", config.env.normalize_observation or config.env.normalize_reward))
                  if on]  # fmt: skip
        if named is None and not checkpoints(run_dir):  # killed before its first checkpoint: nothing to keep
            print("resuming from step 0: the run has no checkpoint yet, so it trains again from the start", flush=True)
            _rewind_monitors(run_dir, dict.fromkeys(monitor_positions(run_dir), 0))
            (run_dir / "eval" / "evaluations.npz").unlink(missing_ok=True)
            (run_dir / "demos.json").unlink(missing_ok=True)
            resuming = False
            demonstrations = None if config.demos is None else load_demos(config)  # used again from the start
        else:
            steps, unit, manifest = choose_checkpoint(run_dir, named, needed, resume_without)
            positions = unit / persistence.POSITIONS_FILE
            _rewind_monitors(run_dir, json.loads(positions.read_text()) if positions.is_file() else {})
            _set_aside_newer(run_dir, steps)
    record_run(run_dir, config, command)
    seed = (config.seed + steps) % 2**32  # a resumed run draws new episodes, reproducibly
    venv = build_vec_env(config, seed, run_dir / "monitor", append=resuming)
    eval_env = (
        build_vec_env(config, (seed + 10_000) % 2**32, run_dir / "eval", 1, resuming)
        if config.eval.every_steps
        else None
    )
    if config.env.normalize_observation or config.env.normalize_reward:
        statistics = None if unit is None else unit / persistence.NORMALISATION_FILE
        if statistics is not None and statistics.is_file():
            venv = persistence.load_normalisation(statistics, venv, training=True)
        else:
            venv = VecNormalize(venv, norm_obs=config.env.normalize_observation,
                                norm_reward=config.env.normalize_reward)  # fmt: skip
        if eval_env is not None:
            eval_env = VecNormalize(eval_env, training=False, norm_obs=config.env.normalize_observation,
                                    norm_reward=False)  # fmt: skip
    if unit is None:
        model = build_model(config, venv, run_dir)
        if demonstrations is not None:
            try:
                use_demos(config, demonstrations, model, venv, run_dir, progress_bar)
            except KeyboardInterrupt:  # before any checkpoint: a resume starts again from step 0, demos and all
                _close(venv, eval_env)
                raise SetupInterruptedError(
                    f"interrupted while using the demonstrations: nothing saved; python "
                    f"train.py --resume {run_dir} starts the run again"
                ) from None
    else:
        model = load_for_training(config, unit, manifest, venv, run_dir)
        model.set_random_seed(seed)
        buffered = replay_transitions(model)
        print(f"resuming from {unit} (step {steps}" + ("" if buffered is None else
              f", {buffered} transitions in the replay buffer") + ")", flush=True)  # fmt: skip
    remaining = max(config.total_timesteps - model.num_timesteps, 0)
    started = time.perf_counter()
    try:
        with StopRequest() as stop:
            callbacks = _callbacks(config, run_dir, eval_env, stop, steps, venv.num_envs,
                                   evaluate_first=demonstrations is not None)  # fmt: skip
            try:
                model.learn(
                    remaining, callback=callbacks, tb_log_name=config.algorithm.name,
                    reset_num_timesteps=unit is None, progress_bar=progress_bar,
                )  # fmt: skip
            except TrainingInterrupted:
                checkpoint = callbacks.callbacks[0]
                checkpoint.rewind()  # an on-policy rollout in progress is not kept
                found = dict(checkpoints(run_dir))
                path = found.get(model.num_timesteps) or save_checkpoint(model, run_dir, checkpoint.positions)
                print(f"interrupted at step {model.num_timesteps}: saved {path}")
                print(f"resume with: python train.py --resume {run_dir}")
                return run_dir, False
        write_model_unit(model, run_dir, "final", {"kind": "final"})
        if not checkpoints(run_dir) or checkpoints(run_dir)[-1][0] != model.num_timesteps:  # not saved at this step
            save_checkpoint(model, run_dir, monitor_positions(run_dir))
    except OSError as error:  # a full disk or a folder gone under the monitor, TensorBoard or evaluation writers
        found = checkpoints(run_dir)
        raise RunError(f"training stopped: {error.strerror or error} ({getattr(error, 'filename', '') or run_dir}); "
                       f"the newest complete checkpoint is {found[-1][1] if found else 'none'}") from None  # fmt: skip
    except KeyboardInterrupt:  # a second Ctrl-C, possibly inside a save: that save leaves no trace
        found = checkpoints(run_dir)
        print(f"\nstopped at once: the newest complete checkpoint is {found[-1][1] if found else 'none'}"
              + (f"; resume with: python train.py --resume {run_dir}" if found else ""))  # fmt: skip
        return run_dir, False
    finally:
        _close(venv, eval_env)
    elapsed = time.perf_counter() - started
    print(f"trained {model.num_timesteps} steps ({remaining} in {elapsed:.0f} s): {run_dir / 'final'}")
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
    parser.add_argument(
        "--resume",
        help="a run folder (its newest whole checkpoint) or one of its checkpoints/<N>_steps to continue; it reads "
        "the checkpoint's replay buffer, a pickle: resume only runs you made yourself",
    )
    parser.add_argument(
        "--resume-without",
        action="append",
        default=[],
        choices=sorted(RESUMABLE_PARTS),
        help="resume even though the checkpoint lacks this part (an empty replay buffer, fresh normalisation)",
    )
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
            saved = read_run_config(run_dir)
            for override in overrides:
                saved = apply_override(saved, override)
            config = config_from_dict(saved)
            check_device(config)
        else:
            config = load_config(args.config or DEFAULT_CONFIG, overrides)
        run_dir, finished = train(config, args.run_dir, args.resume, progress_bar=not args.no_progress,
                                  resume_without=tuple(args.resume_without))  # fmt: skip
    except (ConfigError, RunError, DemoError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except SetupInterruptedError as interrupted:
        print(f"\n{interrupted}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:  # outside the training loop, which handles Ctrl-C itself (imports, setup, clean-up)
        print("\ninterrupted: a run folder keeps its newest complete checkpoint", file=sys.stderr)
        return 130
    if finished and not args.no_eval:
        return final_evaluation(run_dir, config.eval.episodes)
    return 0
