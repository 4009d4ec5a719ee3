"""Ray RLlib as the training engine (``engine: rllib`` in a config): PPO and SAC on the MagBot Gymnasium envs and
PettingZoo envs (one module shared by the agents, through RLlib's ParallelPettingZooEnv), on one machine or a Ray
cluster, with checkpoints in the suite's run folders and evaluation through ``eval.py``. See docs/rllib.md.

RLlib's workers never import ``envs`` (where the Gymnasium ids are registered), so :func:`register_envs` gives Ray's
registry a creator under each MagBot id (:func:`make_env`, which imports ``envs`` itself wherever it runs). Dict
observations (PickPlace) are flattened by Gymnasium's ``FlattenObservation`` in that creator, and ``eval.py``
flattens them the same way. Ray and RLlib are imported only where needed: without the ``rllib`` extra a config
still validates, except the names of ``algorithm.training`` and RLlib's own ``validate()``, which need RLlib.

A run folder (see :mod:`magbot_rl.training`) holds ``config.yaml``, ``command.txt``, ``progress.csv`` (a line per
training iteration) and ``checkpoints/<N>_steps/``: RLlib's own checkpoint in ``rllib/`` and a ``manifest.json``
(size and SHA-256 of every file), written under a temporary name and renamed into place when whole. Evaluation reads
only the policy's weights from it (``.../rl_module/<policy>/module_state.pkl``, a pickle of NumPy arrays in RLlib's
format) with an unpickler that admits NumPy arrays and nothing else, and rebuilds the RLModule from the run's
``config.yaml``; resuming a run (``train.py --resume``) restores the whole RLlib checkpoint, which unpickles it:
resume only runs you made yourself.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import hashlib
import inspect
import io
import json
import os
import pickle
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from magbot_rl import persistence
from magbot_rl.config import (
    DEVICE_PATTERN,
    ConfigError,
    _check_env_kwargs,
    _check_rule,
    _check_type,
    _choice,
    _section,
)
from magbot_rl.tasks.base import Rule

ENGINE = "rllib"
ALGORITHMS = ("PPO", "SAC")
CHECKPOINT_DIR = "rllib"  # RLlib's checkpoint inside a unit
PROGRESS_FILE = "progress.csv"
POLICY = "default_policy"  # RLlib's module id of a single-agent run
SHARED_POLICY = "shared"  # the one module of a PettingZoo run (parameter sharing)
# RLlib's single-agent episode replay buffers and the counterparts that hold a PettingZoo env's multi-agent episodes
MULTI_AGENT_BUFFERS = {"EpisodeReplayBuffer": "MultiAgentEpisodeReplayBuffer",
                       "PrioritizedEpisodeReplayBuffer": "MultiAgentPrioritizedEpisodeReplayBuffer"}  # fmt: skip
INSTALL_HINT = 'the RLlib engine needs the rllib extra: pip install -e ".[rllib]"'
# RLlib's default model fields that a config may set, with their YAML types (DefaultModelConfig).
MODEL_KEYS: dict[str, tuple[type, ...]] = {
    "fcnet_hiddens": (list,),
    "fcnet_activation": (str,),
    "fcnet_use_layernorm": (bool,),
    "head_fcnet_hiddens": (list,),
    "head_fcnet_activation": (str,),
    "vf_share_layers": (bool,),
    "free_log_std": (bool,),
    "log_std_clip_param": (float, int),
}
ACTIVATIONS = ("relu", "tanh", "elu", "silu", "swish", "linear")
POSITIVE, NON_NEGATIVE, AT_LEAST_ONE = Rule(low=0.0, low_open=True), Rule(low=0.0), Rule(low=1)
UNIT, UNIT_OPEN_LOW = Rule(low=0.0, high=1.0), Rule(low=0.0, low_open=True, high=1.0)
# Ranges of the numbers of RLlib's AlgorithmConfig.training() that the configs use most.
TRAINING_RULES: dict[str, Rule] = {
    "lr": POSITIVE,
    "actor_lr": POSITIVE,
    "critic_lr": POSITIVE,
    "alpha_lr": POSITIVE,
    "gamma": UNIT_OPEN_LOW,
    "lambda_": UNIT,
    "tau": UNIT_OPEN_LOW,
    "clip_param": POSITIVE,
    "vf_clip_param": POSITIVE,
    "entropy_coeff": NON_NEGATIVE,
    "vf_loss_coeff": NON_NEGATIVE,
    "kl_coeff": NON_NEGATIVE,
    "kl_target": POSITIVE,
    "grad_clip": POSITIVE,
    "initial_alpha": POSITIVE,
    "train_batch_size_per_learner": AT_LEAST_ONE,
    "minibatch_size": AT_LEAST_ONE,
    "num_epochs": AT_LEAST_ONE,
    "n_step": AT_LEAST_ONE,
    "training_intensity": POSITIVE,
    "target_network_update_freq": Rule(low=0),
    "num_steps_sampled_before_learning_starts": Rule(low=0),
}
# training() arguments that take code or classes, which YAML cannot (and should not) name.
MANAGED_TRAINING = ("learner_class", "learner_connector", "model", "optimizer", "q_model_config",
                    "policy_model_config", "learner_config_dict")  # fmt: skip
VALUE_RULES: dict[str, Rule] = {
    "total_timesteps": AT_LEAST_ONE,
    "checkpoint_every_steps": Rule(low=0),
    "seed": Rule(low=0, high=2**31 - 1),  # RLlib adds the runner index to it
    "eval.episodes": AT_LEAST_ONE,
    "torch_threads": AT_LEAST_ONE,
    "runners.num_env_runners": Rule(low=0),
    "runners.num_envs_per_env_runner": AT_LEAST_ONE,
    "runners.num_cpus_per_env_runner": AT_LEAST_ONE,
    "runners.num_learners": Rule(low=0),
    "ray.num_cpus": AT_LEAST_ONE,
}


@dataclass(frozen=True)
class RLlibEnvSection:
    id: str = "MagBot/Reach-v0"  # a MagBot Gymnasium id, or a PettingZoo env (magbot_movers_v0, magbot_fleet_v0)
    kwargs: dict = field(default_factory=dict)  # environment and task options (see the README's tables)


@dataclass(frozen=True)
class RLlibAlgorithmSection:
    name: str = "PPO"  # PPO or SAC
    training: dict = field(default_factory=dict)  # keyword arguments of RLlib's <name>Config.training()
    model: dict = field(default_factory=dict)  # RLlib's DefaultModelConfig fields (see MODEL_KEYS)


@dataclass(frozen=True)
class RunnersSection:
    num_env_runners: int = 0  # remote EnvRunner actors that sample (0: the driver samples itself)
    num_envs_per_env_runner: int = 1  # vectorised envs in each runner
    num_cpus_per_env_runner: int = 1  # CPUs Ray reserves for each runner
    rollout_fragment_length: int | str = "auto"  # env steps per runner and sample call ("auto": from the batch)
    num_learners: int = 0  # remote Learner actors (0: learn in the driver)


@dataclass(frozen=True)
class RaySection:
    address: str | None = None  # a Ray cluster ("auto", "HOST:6379"); None: RAY_ADDRESS, else a local Ray
    num_cpus: int | None = None  # CPUs of a local Ray (None: all of this machine's)
    ship_code: bool = False  # send magbot_rl and envs to the cluster's workers (runtime_env py_modules)


@dataclass(frozen=True)
class RLlibEvalSection:
    episodes: int = 20  # episodes of the evaluation after training (eval.py's, deterministic)


@dataclass(frozen=True)
class RLlibConfig:
    name: str = "default"  # names the run folder runs/<name>/; default: the config file's stem
    engine: str = ENGINE  # what train.py dispatches on
    env: RLlibEnvSection = field(default_factory=RLlibEnvSection)
    algorithm: RLlibAlgorithmSection = field(default_factory=RLlibAlgorithmSection)
    runners: RunnersSection = field(default_factory=RunnersSection)
    total_timesteps: int = 100_000  # env steps to sample (in all, across resumes; PettingZoo too: env steps)
    checkpoint_every_steps: int = 20_000  # checkpoint after the first iteration past each multiple (0: at the end)
    eval: RLlibEvalSection = field(default_factory=RLlibEvalSection)
    seed: int = 0  # RLlib's seed (each env runner adds its index)
    device: str = "cpu"  # the learners' torch device: "cpu" or "cuda" (one GPU per learner)
    # CPU threads for torch in the driver (its learner and env runner; Ray gives remote actors one per CPU they
    # hold): more than one on a busy machine made SAC's updates 5x slower here
    torch_threads: int = 1
    ray: RaySection = field(default_factory=RaySection)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# ---------------------------------------------------------------------- config
def rllib_config_from_dict(data: dict, name: str | None = None) -> RLlibConfig:
    """Validate a parsed YAML mapping with ``engine: rllib`` into an :class:`RLlibConfig` (``name`` the default
    run name); ConfigError naming the key and what is allowed there."""
    from magbot_rl.multiagent import PARALLEL_ENVS, is_parallel_env
    from magbot_rl.tasks import TASKS

    if name is not None and "name" not in data:
        data = {**data, "name": name}
    config = _section(RLlibConfig, data, "")
    _choice("engine", config.engine, (ENGINE,))
    ids = sorted(task.name for task in TASKS) + list(PARALLEL_ENVS)
    _choice("env.id", config.env.id, tuple(ids))
    if "render_mode" in config.env.kwargs:
        raise ConfigError("config key 'env.kwargs.render_mode': training renders nothing; eval.py renders videos")
    if is_parallel_env(config.env.id):
        from magbot_rl.multiagent import make_parallel_env

        try:
            make_parallel_env(config.env.id, dict(config.env.kwargs)).close()
        except (TypeError, ValueError) as error:
            raise ConfigError(f"config key 'env.kwargs' of {config.env.id}: {error}") from None
    else:
        _check_env_kwargs(config.env.kwargs, next(task for task in TASKS if task.name == config.env.id))
    _choice("algorithm.name", config.algorithm.name, ALGORITHMS)
    for path, rule in VALUE_RULES.items():
        section, _, key = path.rpartition(".")
        value = getattr(getattr(config, section) if section else config, key)
        if value is not None:
            _check_rule(path, value, rule)
    length = config.runners.rollout_fragment_length
    if length != "auto" and not (isinstance(length, int) and length >= 1):
        raise ConfigError(f"config key 'runners.rollout_fragment_length': must be 'auto' or at least 1, got {length!r}")
    if not DEVICE_PATTERN.fullmatch(config.device) or config.device.startswith(("mps", "auto")):
        raise ConfigError(f"config key 'device': {config.device!r} is not allowed; allowed: ['cpu', 'cuda']")
    if not config.name or config.name in (".", "..") or any(char in config.name for char in "/\\\0"):
        raise ConfigError(f"config key 'name': {config.name!r} must be a folder name (it names runs/<name>/), no path")
    _check_model(config.algorithm.model)
    if _check_training(config.algorithm):
        _check_with_rllib(config)
    return config


@contextlib.contextmanager
def _rllib_warnings_held():
    """RLlib's warnings off: that it runs on its new API stack (once per config) and that its own RLModule
    constructor is deprecated (on every module built from a spec), neither about the user's config."""
    import logging

    loggers = [logging.getLogger(name) for name in ("ray.rllib", "ray._common.deprecation")]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)


def _check_with_rllib(config: RLlibConfig) -> None:
    """RLlib's own consistency checks of the algorithm config (``minibatch_size`` above the train batch, ...)."""
    try:
        with _rllib_warnings_held():
            algorithm_config(config).validate()
    except (ValueError, TypeError) as error:
        message = str(error).strip().splitlines()[0]
        raise ConfigError(f"config key 'algorithm.training': RLlib refuses it: {message}") from None


def _check_model(model: dict) -> None:
    for key, value in model.items():
        where = f"algorithm.model.{key}"
        if key not in MODEL_KEYS:
            raise ConfigError(f"unknown config key '{where}'; allowed: {sorted(MODEL_KEYS)}")
        _check_type(where, value, MODEL_KEYS[key])
        if key.endswith("_hiddens") and not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                                                for n in value):  # fmt: skip
            raise ConfigError(f"config key '{where}': must be a list of layer sizes, ints at least 1, got {value!r}")
        if key.endswith("_activation"):
            _choice(where, value, ACTIVATIONS)


def training_arguments(name: str) -> list[str] | None:
    """The names ``algorithm.training`` may use for RLlib's ``<name>Config.training()`` (its own and its base
    classes' keyword arguments, less deprecated and code-valued ones); None where RLlib is not installed."""
    try:
        config_class = algorithm_config_class(name)
    except ImportError:
        return None
    names = set()
    for cls in config_class.__mro__:
        if "training" in vars(cls):
            for parameter in inspect.signature(vars(cls)["training"]).parameters.values():
                deprecated = parameter.default == -1  # RLlib's DEPRECATED_VALUE
                keyword = parameter.kind is parameter.KEYWORD_ONLY
                if keyword and not deprecated and parameter.name not in MANAGED_TRAINING:
                    names.add(parameter.name)
    return sorted(names)


def _check_training(section: RLlibAlgorithmSection) -> bool:
    """Names of ``algorithm.training`` against RLlib's signatures, numbers against TRAINING_RULES; returns whether
    RLlib is installed (without it, only the numbers are checked here, and RLlib checks the rest when training)."""
    allowed = training_arguments(section.name)
    for key, value in section.training.items():
        where = f"algorithm.training.{key}"
        if allowed is not None and key not in allowed:
            managed = " (code, not YAML)" if key in MANAGED_TRAINING else ""
            raise ConfigError(f"unknown config key '{where}'{managed}; allowed for {section.name}: {allowed}")
        if key in TRAINING_RULES:
            _check_type(where, value, (float, int))
            _check_rule(where, value, TRAINING_RULES[key])
    return allowed is not None


# ---------------------------------------------------------------------- RLlib objects
def algorithm_config_class(name: str) -> type:
    """RLlib's config class of ``name`` (ImportError without the rllib extra)."""
    if name == "PPO":
        from ray.rllib.algorithms.ppo import PPOConfig

        return PPOConfig
    from ray.rllib.algorithms.sac import SACConfig

    return SACConfig


def make_env(env_id: str, env_config: dict):
    """One env for RLlib: imports ``envs`` here, so that it works in every Ray worker; Dict observations flattened
    (Gymnasium's FlattenObservation); a PettingZoo env in RLlib's ParallelPettingZooEnv."""
    import gymnasium as gym

    from magbot_rl.multiagent import is_parallel_env, make_parallel_env

    if is_parallel_env(env_id):
        from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

        return ParallelPettingZooEnv(make_parallel_env(env_id, dict(env_config)))
    env = gym.make(f"envs:{env_id}", **dict(env_config))
    if isinstance(env.observation_space, gym.spaces.Dict):
        env = gym.wrappers.FlattenObservation(env)
    return env


def register_envs(env_id: str) -> None:
    """Register :func:`make_env` under ``env_id`` in Ray's registry (kept by the cluster, so every worker finds it)."""
    from ray.tune.registry import register_env

    register_env(env_id, functools.partial(make_env, env_id))


def _success_callback_class():
    from ray.rllib.callbacks.callbacks import RLlibCallback

    class SuccessRate(RLlibCallback):
        """``success_rate`` of the finished episodes (the task's ``is_success`` at their last step; for a
        PettingZoo env, every agent's) among RLlib's env-runner metrics."""

        def on_episode_end(self, *, episode, metrics_logger=None, **kwargs) -> None:
            if hasattr(episode, "agent_episodes"):  # multi-agent: each agent's own last info
                infos = [agent.get_infos(-1) for agent in episode.agent_episodes.values()]
            else:
                infos = [episode.get_infos(-1)]
            success = all(bool(info.get("is_success", False)) for info in infos)
            metrics_logger.log_value("success_rate", float(success), reduce="mean", window=100)

    return SuccessRate


def algorithm_config(config: RLlibConfig, multi_agent: bool = True):
    """RLlib's AlgorithmConfig of a config (the env id as registered by :func:`register_envs`); ``multi_agent``
    False leaves out a PettingZoo env's policy mapping (to build its one module's spec alone)."""
    from magbot_rl.multiagent import is_parallel_env

    r = config.runners
    algo_config = (
        algorithm_config_class(config.algorithm.name)()
        .environment(config.env.id, env_config=dict(config.env.kwargs))
        .env_runners(
            num_env_runners=r.num_env_runners,
            num_envs_per_env_runner=r.num_envs_per_env_runner,
            num_cpus_per_env_runner=r.num_cpus_per_env_runner,
            rollout_fragment_length=r.rollout_fragment_length,
        )
        .learners(num_learners=r.num_learners, num_gpus_per_learner=1 if config.device.startswith("cuda") else 0)
        .training(**config.algorithm.training)
        .rl_module(model_config=dict(config.algorithm.model))
        .callbacks(_success_callback_class())
        .debugging(seed=config.seed, log_level="WARN")
    )
    if multi_agent and is_parallel_env(config.env.id):
        # One module for every agent (parameter sharing, as the SB3 engine does).
        algo_config = algo_config.multi_agent(policies={SHARED_POLICY}, policy_mapping_fn=_shared_policy_of)
        buffer = getattr(algo_config, "replay_buffer_config", None)  # SAC's: the configs' choice or RLlib's default
        if buffer and buffer.get("type") in MULTI_AGENT_BUFFERS:  # a single-agent buffer fails at the first update
            algo_config = algo_config.training(
                replay_buffer_config={**buffer, "type": MULTI_AGENT_BUFFERS[buffer["type"]]}
            )
    return algo_config


def _shared_policy_of(agent_id, episode, **kwargs) -> str:
    return SHARED_POLICY


def connect(config: RLlibConfig) -> tuple[bool, bool]:
    """Start or join Ray: ``ray.address``, else ``RAY_ADDRESS``, else a local Ray with ``ray.num_cpus``. Returns
    whether this call started Ray (and so should shut it down) and whether that Ray is a local one of this
    process (not a cluster's); a Ray already running in the process is used as it is. RunError for a cluster
    address where nothing answers (Ray itself retries for minutes)."""
    import ray

    from magbot_rl.training import RunError

    if ray.is_initialized():
        return False, False
    address = config.ray.address or os.environ.get("RAY_ADDRESS")
    runtime_env = None
    if config.ray.ship_code:
        import envs
        import magbot_rl

        runtime_env = {"py_modules": [str(Path(magbot_rl.__file__).parent), str(Path(envs.__file__).parent)]}
    if address and address != "local":
        _require_reachable(address)
        try:
            ray.init(address=address, runtime_env=runtime_env, logging_level="WARNING")
        except ConnectionError as error:  # "auto" with no Ray running on this machine, among others
            raise RunError(f"cannot join Ray at {address!r}: {str(error).splitlines()[0]}") from None
        return True, False
    # Ray runs its workers at niceness 15; the env runners are this training's sampling, not background work,
    # and at 15 they starved on a busy machine (RLlib's sample calls timed out).
    os.environ.setdefault("RAY_worker_niceness", "0")
    ray.init(num_cpus=config.ray.num_cpus, include_dashboard=False, runtime_env=runtime_env,
             logging_level="WARNING")  # fmt: skip
    return True, True


def _require_reachable(address: str, timeout_s: float = 10.0) -> None:
    """RunError unless ``HOST:PORT`` (``ray://HOST:PORT``: Ray's client server) accepts a TCP connection within
    ``timeout_s`` (per address the host resolves to); other addresses ("auto", bare IPv6, other schemes) are left
    to Ray."""
    import socket

    from magbot_rl.training import RunError

    client = address.startswith("ray://")
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if "://" in host or not port.isdigit() or not host or (":" in host and not host.startswith("[")):
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as error:
        start = ("is Ray's client server running there? (ray start --head starts one on port 10001)" if client else
                 f"start its head there (ray start --head --port {port})")  # fmt: skip
        raise RunError(f"cannot reach Ray at {address!r} ({error.strerror or error}): {start}, or leave ray.address "
                       f"and RAY_ADDRESS unset for a local Ray") from None  # fmt: skip


def resources_needed(config: RLlibConfig) -> dict[str, float]:
    """What the run's Ray actors reserve: a CPU per env runner times ``num_cpus_per_env_runner``, and a CPU (on
    the CPU) or a GPU (on CUDA) per remote learner. The driver, which samples and learns itself when those counts
    are 0, reserves nothing."""
    r = config.runners
    cuda = config.device.startswith("cuda")
    return {"CPU": r.num_env_runners * r.num_cpus_per_env_runner + (0 if cuda else r.num_learners),
            "GPU": r.num_learners if cuda else 0}  # fmt: skip


def _check_resources(config: RLlibConfig, local: bool) -> None:
    """RunError where a local Ray has fewer CPUs or GPUs than the run's actors reserve (Ray would wait for them
    forever, printing nothing); on a cluster, which may grow, a line on stderr instead."""
    import ray

    from magbot_rl.training import RunError

    have = ray.cluster_resources()
    short = {kind: (needed, have.get(kind, 0.0)) for kind, needed in resources_needed(config).items()
             if needed > have.get(kind, 0.0)}  # fmt: skip
    if not short:
        return
    r = config.runners
    what = "; ".join(f"{needed:g} {kind}s reserved, {owned:g} in Ray" for kind, (needed, owned) in short.items())
    fixes = []
    if "CPU" in short:
        runners_cpus = r.num_env_runners * r.num_cpus_per_env_runner
        learners = f" plus runners.num_learners {r.num_learners}" if short["CPU"][0] > runners_cpus else ""
        fixes.append(f"lower runners.num_env_runners {r.num_env_runners} x runners.num_cpus_per_env_runner "
                     f"{r.num_cpus_per_env_runner}{learners}")  # fmt: skip
    if "GPU" in short:
        fixes.append(f"lower runners.num_learners {r.num_learners} (a GPU each with device {config.device!r}) or "
                     f"train on device 'cpu'")  # fmt: skip
    fix = "; ".join(fixes)
    if local:
        raise RunError(f"the run needs more than this machine's Ray has ({what}): {fix}; or raise ray.num_cpus, or "
                       f"join a larger cluster (ray.address)")  # fmt: skip
    print(f"warning: the Ray cluster has too little for the run now ({what}): it waits until Ray can place them "
          f"(Ctrl-C to stop; or {fix})", file=sys.stderr, flush=True)  # fmt: skip


@contextlib.contextmanager
def _ray_session(config: RLlibConfig):
    """Ray joined or started (:func:`connect`) and big enough for the run (:func:`_check_resources`), shut down
    at the end where this started it. Ctrl-C while Ray starts: ``SetupInterruptedError``."""
    from magbot_rl.training import SetupInterruptedError

    started, local = False, False
    try:
        try:
            started, local = connect(config)
            _check_resources(config, local)
        except KeyboardInterrupt:
            raise SetupInterruptedError("interrupted while Ray started: nothing trained") from None
        yield
    finally:
        if started:
            import ray

            ray.shutdown()


# ---------------------------------------------------------------------- checkpoints
def _files(folder: Path) -> dict[str, dict]:
    """Size and SHA-256 of every file under ``folder``, by path relative to it."""
    files = {}
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest = hashlib.sha256()
        with open(path, "rb") as file:
            for block in iter(lambda: file.read(1 << 20), b""):
                digest.update(block)
            os.fsync(file.fileno())
        files[path.relative_to(folder).as_posix()] = {"bytes": path.stat().st_size, "sha256": digest.hexdigest()}
    return files


def save_checkpoint(algo, run_dir: Path, steps: int, iteration: int) -> Path:
    """``checkpoints/<steps>_steps/``: RLlib's checkpoint written into a temporary folder, its manifest last, then
    renamed into place, so that a run stopped while saving keeps its previous checkpoints whole."""
    from magbot_rl.training import RunError

    folder = Path(run_dir) / "checkpoints"
    name = f"{steps}_steps"
    try:
        folder.mkdir(exist_ok=True)
        temporary = persistence.begin_unit(folder, name)
        try:
            algo.save_to_path(str((temporary / CHECKPOINT_DIR).resolve()))
            meta = {"kind": "checkpoint", "engine": ENGINE, "steps": steps, "iteration": iteration}
            persistence.write_atomic(temporary / persistence.MANIFEST,
                                     json.dumps({**meta, "files": _files(temporary)}, indent=1).encode())  # fmt: skip
            if (folder / name).exists():  # the same step saved again (a resumed run that sampled nothing)
                shutil.rmtree(folder / name)
            os.replace(temporary, folder / name)
        finally:
            shutil.rmtree(temporary, ignore_errors=True)
    except OSError as error:
        raise RunError(f"could not write {folder / name} ({error.strerror or error}); the run keeps its last "
                       f"complete checkpoint") from None  # fmt: skip
    return folder / name


def newest_checkpoint(run_dir: Path, named: Path | None = None) -> tuple[int, Path, dict]:
    """``(steps, unit, manifest)`` of ``named`` or of the run's newest whole checkpoint (damaged ones skipped with a
    line on stderr); :class:`persistence.BrokenCheckpointError` if there is none."""
    from magbot_rl.training import CHECKPOINT_PATTERN, checkpoints

    candidates = [(int(CHECKPOINT_PATTERN.fullmatch(named.name).group(1)), named)] if named else checkpoints(run_dir)
    for steps, unit in reversed(candidates):
        try:
            return steps, unit, persistence.read_manifest(unit)
        except persistence.BrokenCheckpointError as error:
            if named:
                raise
            print(f"skipping checkpoint {unit}: {error}", file=sys.stderr)
    raise persistence.BrokenCheckpointError(f"{run_dir} has no whole checkpoint (checkpoints/<N>_steps with its "
                                            f"{persistence.MANIFEST})")  # fmt: skip


# ---------------------------------------------------------------------- training
PROGRESS_FIELDS = ("iteration", "env_steps", "wall_s", "steps_per_s", "episode_return_mean", "episode_len_mean",
                   "success_rate")  # fmt: skip


def _metric(result: dict, key: str) -> float:
    value = result.get("env_runners", {}).get(key)
    return float("nan") if value is None else float(value)


def train(config: RLlibConfig, root: str | Path = "runs", resume: str | Path | None = None,
          command: str | None = None, progress_bar: bool = True) -> tuple[Path, bool]:  # fmt: skip
    """Train (or resume) an RLlib run; returns its folder and whether it finished. The first Ctrl-C stops after the
    current iteration with a checkpoint, a second one at once (the run keeps its last complete checkpoint). Raises
    RunError for a run folder that cannot be made, locked, written or resumed."""
    from magbot_rl.training import RunError, new_run_dir, resolve_resume, run_lock

    try:
        import ray.rllib  # noqa: F401
    except ImportError:
        raise RunError(INSTALL_HINT) from None
    if resume is None:
        with _ray_session(config):  # Ray first: one that does not answer, or is too small, leaves no run folder
            run_dir = new_run_dir(Path(root), config)
            with run_lock(run_dir):
                return _train_locked(config, run_dir, None, command)
    run_dir, named = resolve_resume(Path(resume))
    with run_lock(run_dir):
        start = _resume_point(run_dir, named)  # before Ray: a broken checkpoint is told at once
        with _ray_session(config):
            return _train_locked(config, run_dir, start, command)


def _resume_point(run_dir: Path, named: Path | None) -> tuple[int, Path | None, int]:
    """``(steps, unit, iteration)`` to resume from: ``named`` or the newest whole checkpoint (``(0, None, 0)``,
    with a line, for a run that has none). RunError for a named checkpoint that is not whole."""
    from magbot_rl.training import RunError

    for leftover in persistence.remove_temporaries(run_dir / "checkpoints"):
        print(f"removed {leftover} (left by an interrupted save)", file=sys.stderr)
    try:
        steps, unit, manifest = newest_checkpoint(run_dir, named)
    except persistence.BrokenCheckpointError as error:
        if named is not None:
            raise RunError(str(error)) from None
        print("resuming from step 0: the run has no checkpoint yet, so it trains again from the start")
        return 0, None, 0
    return steps, unit, manifest.get("iteration", 0)


def _rewind_progress(progress: Path, iteration: int) -> None:
    """Drop the lines of ``progress.csv`` after training iteration ``iteration`` (the checkpoint resumed from):
    those iterations are trained again."""
    if not progress.is_file():
        return
    with open(progress, newline="") as file:
        rows = list(csv.DictReader(file))
    kept = [row for row in rows if int(row["iteration"]) <= iteration]
    if len(kept) < len(rows):
        text = io.StringIO()
        writer = csv.DictWriter(text, PROGRESS_FIELDS)
        writer.writeheader()
        writer.writerows(kept)
        persistence.write_atomic(progress, text.getvalue().encode())


def _train_locked(config: RLlibConfig, run_dir: Path, start: tuple | None, command: str | None):
    """Build the algorithm (restored from ``start``, :func:`_resume_point`'s, where the run is resumed) and train."""
    from magbot_rl.training import RunError, SetupInterruptedError, StopRequest, _set_aside_newer, record_run

    print(f"run folder: {run_dir} (RLlib {config.algorithm.name})", flush=True)
    steps, unit, iteration = start or (0, None, 0)
    record_run(run_dir, config, command)
    import torch

    torch.set_num_threads(config.torch_threads)
    algo = None
    try:
        try:
            register_envs(config.env.id)
            algo = algorithm_config(config).build_algo()
            if unit is not None:
                algo.restore_from_path(str((unit / CHECKPOINT_DIR).resolve()))
                print(f"resuming from {unit} (step {steps}, iteration {iteration})", flush=True)
        except KeyboardInterrupt:
            found = "the run has no checkpoint yet" if unit is None else f"its newest checkpoint is still {unit}"
            raise SetupInterruptedError(
                f"interrupted while the algorithm was built: nothing trained, nothing to save "
                f"({found}); python train.py --resume {run_dir} starts it again"
            ) from None
        if start is not None:  # once restored: newer checkpoints and their progress lines are not the run's now
            _set_aside_newer(run_dir, steps)
            _rewind_progress(run_dir / PROGRESS_FILE, iteration)
        return _loop(config, algo, run_dir, steps, iteration, StopRequest)
    except OSError as error:
        where = getattr(error, "filename", "") or run_dir
        raise RunError(f"training stopped: {error.strerror or error} ({where})") from None
    finally:
        if algo is not None:
            logdir = Path(algo.logdir)
            algo.stop()
            if logdir.is_dir() and not any(logdir.iterdir()):  # Ray Tune's empty trial folder in ~/ray_results
                logdir.rmdir()


def _loop(config: RLlibConfig, algo, run_dir: Path, steps: int, iteration: int, stop_request) -> tuple[Path, bool]:
    from magbot_rl.training import checkpoints

    progress = run_dir / PROGRESS_FILE
    new_file = not progress.is_file()
    saved_at = steps
    started = time.perf_counter()
    first_steps = steps
    try:
        with stop_request() as stop, open(progress, "a", newline="") as log:
            writer = csv.DictWriter(log, PROGRESS_FIELDS)
            if new_file:
                writer.writeheader()
            while steps < config.total_timesteps:
                result = algo.train()
                iteration += 1
                sampled = _metric(result, "num_env_steps_sampled")
                steps += int(sampled) if sampled == sampled else 0  # NaN: nothing sampled
                wall_s = time.perf_counter() - started
                row = {"iteration": iteration, "env_steps": steps, "wall_s": round(wall_s, 2),
                       "steps_per_s": round((steps - first_steps) / wall_s, 1),
                       "episode_return_mean": _metric(result, "episode_return_mean"),
                       "episode_len_mean": _metric(result, "episode_len_mean"),
                       "success_rate": _metric(result, "success_rate")}  # fmt: skip
                writer.writerow(row)
                log.flush()
                print(f"iteration {iteration}: {steps}/{config.total_timesteps} steps, return "
                      f"{row['episode_return_mean']:.2f}, length {row['episode_len_mean']:.0f}, success "
                      f"{row['success_rate']:.2f}, {row['steps_per_s']:.0f} steps/s", flush=True)  # fmt: skip
                due = config.checkpoint_every_steps and steps // config.checkpoint_every_steps > (
                    saved_at // config.checkpoint_every_steps
                )
                if stop.requested or due:
                    path = save_checkpoint(algo, run_dir, steps, iteration)
                    saved_at = steps
                    if stop.requested:
                        print(f"interrupted at step {steps}: saved {path}")
                        print(f"resume with: python train.py --resume {run_dir}")
                        return run_dir, False
        if saved_at != steps or not checkpoints(run_dir):
            save_checkpoint(algo, run_dir, steps, iteration)
    except KeyboardInterrupt:  # a second Ctrl-C, possibly inside a save: that save leaves no trace
        found = checkpoints(run_dir)
        print(f"\nstopped at once: the newest complete checkpoint is {found[-1][1] if found else 'none'}"
              + (f"; resume with: python train.py --resume {run_dir}" if found else ""))  # fmt: skip
        return run_dir, False
    elapsed = time.perf_counter() - started
    rate = (steps - first_steps) / elapsed if elapsed else 0.0
    print(f"trained {steps} steps ({steps - first_steps} in {elapsed:.0f} s, {rate:.0f} steps/s): "
          f"{checkpoints(run_dir)[-1][1]}")  # fmt: skip
    return run_dir, True


# ---------------------------------------------------------------------- evaluation
class _ArraysOnly(pickle.Unpickler):
    """Reads RLlib's module state (a dict of NumPy arrays) and refuses any other object, so a tampered file cannot
    run code when read."""

    ALLOWED = {("collections", "OrderedDict"), ("numpy", "dtype"), ("numpy", "ndarray"),
               ("numpy._core.numeric", "_frombuffer"), ("numpy.core.numeric", "_frombuffer"),
               ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "_reconstruct"),
               ("numpy._core.multiarray", "scalar"), ("numpy.core.multiarray", "scalar")}  # fmt: skip

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in self.ALLOWED:
            raise pickle.UnpicklingError(f"{module}.{name} is not a NumPy array: refused")
        return super().find_class(module, name)


def read_module_state(path: Path) -> dict:
    """The weights of an RLModule checkpoint file (``module_state.pkl``), NumPy arrays only."""
    import numpy as np

    try:
        state = _ArraysOnly(io.BytesIO(Path(path).read_bytes())).load()
    except (OSError, pickle.UnpicklingError, EOFError, ValueError, AttributeError) as error:
        raise ValueError(f"{path} is not an RLlib module state of NumPy arrays ({error})") from None
    if not isinstance(state, dict) or not all(isinstance(v, np.ndarray) for v in state.values()):
        raise ValueError(f"{path} is not an RLlib module state of NumPy arrays")
    return state


def run_folder_of(path: Path) -> Path | None:
    """The RLlib run folder (``config.yaml`` with ``engine: rllib``) that ``path`` is or lies in, else None."""
    from magbot_rl.training import read_run_config

    path = Path(os.path.abspath(path))  # not resolved: the run folder is named as the user reaches it
    for candidate in (path, *list(path.parents)[:4]):
        if (candidate / "config.yaml").is_file():
            try:
                if read_run_config(candidate).get("engine") != ENGINE:
                    return None
                relative = Path(os.path.relpath(candidate))
                return relative if not relative.parts or relative.parts[0] != ".." else candidate
            except ConfigError:
                return None
    return None


def load_policy(unit: Path, config: RLlibConfig, observation_space, action_space, deterministic: bool,
                module_id: str = POLICY):  # fmt: skip
    """``policy(observations (n, obs)) -> actions (n, act)`` of checkpoint ``unit``: the RLModule rebuilt from the
    run's config and the env's spaces (Dict observations flattened as in training), its weights read from RLlib's
    checkpoint as NumPy arrays only; actions as RLlib's env runners send them (squashed into the action space).
    ValueError for a checkpoint of other spaces or a damaged one."""
    import gymnasium as gym
    import numpy as np
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.utils.spaces.space_utils import unsquash_action

    flat_space = gym.spaces.flatten_space(observation_space) if isinstance(observation_space, gym.spaces.Dict) else None
    state_file = unit / CHECKPOINT_DIR / "learner_group" / "learner" / "rl_module" / module_id / "module_state.pkl"
    state = read_module_state(state_file)
    with _rllib_warnings_held():
        spec = algorithm_config(config, multi_agent=False).get_rl_module_spec(
            spaces={POLICY: (flat_space or observation_space, action_space)}, inference_only=True
        )
        module = spec.build()
    try:
        module.set_state(state)
    except (RuntimeError, KeyError) as error:
        torch_says = " ".join(line.strip() for line in str(error).splitlines()[:2])[:400]
        raise ValueError(f"checkpoint {unit} does not fit the module that the run's config.yaml and the env's spaces "
                         f"make (other env kwargs, or an edited config.yaml?): {torch_says}") from None  # fmt: skip
    module.eval()
    dist_class = module.get_inference_action_dist_cls()

    def policy(observations) -> np.ndarray:
        if flat_space is not None:
            observations = np.stack([gym.spaces.flatten(observation_space, o) for o in observations])
        with torch.no_grad():
            batch = {Columns.OBS: torch.as_tensor(np.asarray(observations), dtype=torch.float32)}
            out = module.forward_inference(batch)
            dist = dist_class.from_logits(out[Columns.ACTION_DIST_INPUTS])
            actions = (dist.to_deterministic() if deterministic else dist).sample().numpy()
        return np.stack([unsquash_action(a, action_space) for a in actions])

    return policy


def evaluate_run(args, env_kwargs: dict, outputs: dict) -> dict:
    """``eval.py`` on an RLlib run folder or one of its checkpoints: the newest whole checkpoint (or the one named),
    through the suite's episode runners; ``--plot`` draws ``progress.csv``."""
    import argparse

    import gymnasium as gym

    from magbot_rl import evaluation
    from magbot_rl.config import config_from_dict
    from magbot_rl.multiagent import SHARED_TASK_ENVS, is_parallel_env, make_parallel_env
    from magbot_rl.training import CHECKPOINT_PATTERN, read_run_config

    try:
        import ray.rllib  # noqa: F401
    except ImportError:
        raise evaluation.EvalError(f"{args.checkpoint!r} is an RLlib run: {INSTALL_HINT}") from None
    path = Path(args.checkpoint)
    if not path.exists():  # a mistyped checkpoint inside a run folder is not the run's newest
        raise evaluation.EvalError(f"checkpoint {str(path)!r} does not exist")
    run_dir = run_folder_of(path)
    config = rllib_config_from_dict(read_run_config(run_dir))
    named = next((p for p in (path, *path.parents) if CHECKPOINT_PATTERN.fullmatch(p.name) and p.is_dir()), None)
    named = None if named is None or named == run_dir else named
    if named is None and os.path.abspath(path) != os.path.abspath(run_dir):  # e.g. checkpoints/superseded/...
        raise evaluation.EvalError(f"{str(path)!r} is neither the run folder {str(run_dir)!r} nor one of its "
                                   f"checkpoints/<N>_steps: name one of those")  # fmt: skip
    try:
        _, unit, _ = newest_checkpoint(run_dir, named)
    except persistence.BrokenCheckpointError as error:
        advice = "that checkpoint is incomplete or damaged; name another one" if named else "train it first"
        raise evaluation.EvalError(f"{error}: {advice}") from None
    env_id = args.env or config.env.id
    env_kwargs = {**config.env.kwargs, **env_kwargs}
    env_kwargs.pop("render_mode", None)
    config_from_dict({"env": {"id": env_id, "kwargs": env_kwargs}})  # the same checks as train.py's
    report_args = argparse.Namespace(**{**vars(args), "plot": None, "checkpoint": str(unit)})
    deterministic = not args.stochastic
    if is_parallel_env(env_id):
        env = make_parallel_env(env_id, {**env_kwargs, "render_mode": "rgb_array" if args.video else None})
        first = env.possible_agents[0]
        kind = (evaluation.run_agent_episodes,
                functools.partial(evaluation.summarize_agents, shared_task=env_id in SHARED_TASK_ENVS),
                evaluation.format_agents_table)  # fmt: skip
        spaces = (env.observation_space(first), env.action_space(first))
    else:
        env = gym.make(f"envs:{env_id}", render_mode="rgb_array" if args.video else None, **env_kwargs)
        kind = (evaluation.run_episodes, evaluation.summarize, evaluation.format_table)
        spaces = (env.observation_space, env.action_space)
    try:
        try:
            module_id = SHARED_POLICY if is_parallel_env(config.env.id) else POLICY
            policy = load_policy(unit, config, *spaces, deterministic, module_id)
        except ValueError as error:
            raise evaluation.EvalError(str(error)) from None
        if is_parallel_env(env_id):
            act = evaluation.shared_policy(env, policy)
        else:
            act = lambda observation: policy([observation])[0]  # noqa: E731
        metrics = evaluation._run_and_report(report_args, env, act, kind, env_id, env_kwargs, outputs, run_dir)
    finally:
        env.close()
    if args.plot:
        plot_progress(run_dir, Path(args.plot))
        print(f"plot: {args.plot}")
    return metrics


def plot_progress(run_dir: Path, path: Path) -> None:
    """Learning curves of an RLlib run from its ``progress.csv``: mean episode return and success rate of the
    env runners against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas

    progress = run_dir / PROGRESS_FILE
    frame = pandas.read_csv(progress) if progress.is_file() else pandas.DataFrame(columns=PROGRESS_FIELDS)
    fig, (ax_return, ax_success) = plt.subplots(1, 2, figsize=(11, 4))
    ax_return.plot(frame["env_steps"], frame["episode_return_mean"], label="training (RLlib's running mean)")
    ax_success.plot(frame["env_steps"], frame["success_rate"], label="training (last 100 episodes)")
    for ax, label in ((ax_return, "episode return"), (ax_success, "success rate")):
        ax.set_xlabel("environment steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend()
    ax_success.set_ylim(-0.02, 1.02)
    config = yaml.safe_load((run_dir / "config.yaml").read_text())
    fig.suptitle(f"{config.get('name')}: {config['env']['id']} (RLlib {config['algorithm']['name']})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
