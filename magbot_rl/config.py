"""Training configs: the YAML schema of ``train.py``, validated before anything is built.

A config is a mapping with the sections below; every key is optional except where noted, and every value is
checked: an unknown key, a wrong type or an unknown env id raises :class:`ConfigError` naming the key (as a
dotted path, e.g. ``algorithm.kwargs.learning_rate``) and what is allowed there.

.. code-block:: yaml

    env: {id: MagBot/Reach-v0, kwargs: {action_mode: gripper}, n_envs: 1, vec_env: dummy,
          normalize_observation: false, normalize_reward: false}
    algorithm: {name: SAC, kwargs: {learning_rate: 0.0003}, policy_kwargs: {net_arch: [256, 256]},
                her: null, action_noise_std: null}
    total_timesteps: 30000
    eval: {every_steps: 5000, episodes: 20}
    checkpoint_every_steps: 10000
    seed: 0
    device: cpu
    torch_threads: 1

Frequencies are in environment steps (summed over the vectorised envs).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ALGORITHMS = ("PPO", "SAC", "TD3", "TQC")
OFF_POLICY = ("SAC", "TD3", "TQC")
VEC_ENVS = ("dummy", "subproc")
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu", "gelu", "silu")
# policy_kwargs that SB3's MLP policies take, with the YAML types allowed for them.
POLICY_KWARGS: dict[str, tuple[type, ...]] = {
    "net_arch": (list, dict),
    "activation_fn": (str,),
    "log_std_init": (float, int),
    "ortho_init": (bool,),
    "n_critics": (int,),
    "n_quantiles": (int,),
    "share_features_extractor": (bool,),
    "squash_output": (bool,),
    "use_expln": (bool,),
    "full_std": (bool,),
}
HER_KWARGS: dict[str, tuple[type, ...]] = {
    "n_sampled_goal": (int,),
    "goal_selection_strategy": (str,),
    "copy_info_dict": (bool,),
}
GOAL_STRATEGIES = ("future", "final", "episode")
# Constructor arguments train.py sets itself; a config may not pass them in algorithm.kwargs.
MANAGED_KWARGS = ("policy", "env", "policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs", "seed",
                  "device", "tensorboard_log", "verbose", "action_noise", "_init_setup_model")  # fmt: skip


# The env's own options (besides the task's), with the YAML types allowed for them.
ENV_OPTIONS: dict[str, tuple[type, ...]] = {
    "action_mode": (str,),
    "axes": (list,),
    "render_mode": (str, type(None)),
    "width": (int,),
    "height": (int,),
    "motion_limits": (dict, type(None)),
    "yaw_torque_nm": (float, int, type(None)),
}


class ConfigError(ValueError):
    """A config key with an unknown name, a wrong type or a value outside what is allowed."""


@dataclass(frozen=True)
class EnvSection:
    id: str = "MagBot/Reach-v0"  # a registered MagBot environment
    kwargs: dict = field(default_factory=dict)  # environment and task options (see the README's tables)
    n_envs: int = 1  # vectorised copies
    vec_env: str = "dummy"  # "dummy" (one process) or "subproc" (one process per env)
    normalize_observation: bool = False  # VecNormalize observations (statistics saved with the model)
    normalize_reward: bool = False  # VecNormalize rewards


@dataclass(frozen=True)
class AlgorithmSection:
    name: str = "SAC"  # PPO, SAC, TD3 or TQC (sb3-contrib)
    policy: str | None = None  # default: MultiInputPolicy for Dict observations, else MlpPolicy
    kwargs: dict = field(default_factory=dict)  # the algorithm's constructor arguments
    policy_kwargs: dict = field(default_factory=dict)  # see POLICY_KWARGS; activation_fn by name
    her: dict | None = None  # HerReplayBuffer options ({} for its defaults); off-policy, goal-conditioned envs
    action_noise_std: float | None = None  # Gaussian exploration noise (share of the action range); TD3


@dataclass(frozen=True)
class EvalSection:
    every_steps: int = 10_000  # evaluate every this many env steps (0: never)
    episodes: int = 20  # episodes per evaluation
    deterministic: bool = True  # act with the policy's mean action


@dataclass(frozen=True)
class TrainConfig:
    name: str = "default"  # names the run folder runs/<name>/; default: the config file's stem
    env: EnvSection = field(default_factory=EnvSection)
    algorithm: AlgorithmSection = field(default_factory=AlgorithmSection)
    total_timesteps: int = 30_000  # env steps to train for (in all, across resumes)
    eval: EvalSection = field(default_factory=EvalSection)
    checkpoint_every_steps: int = 10_000  # save model, replay buffer and normalisation (0: only at the end)
    seed: int = 0
    device: str = "cpu"  # torch device: "cpu", "cuda", "auto"
    torch_threads: int = 1  # CPU threads for torch; small MLPs gain nothing from more, parallel runs lose

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _check_type(path: str, value: Any, allowed: tuple[type, ...]) -> None:
    ok = isinstance(value, allowed) and not (isinstance(value, bool) and bool not in allowed)
    if not ok:
        names = " or ".join(t.__name__ for t in allowed)
        raise ConfigError(f"config key '{path}': expected {names}, got {type(value).__name__} {value!r}")


def _hint_types(hint: Any) -> tuple[type, ...]:
    """YAML types accepted for a dataclass field's annotation."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return tuple(t for arg in typing.get_args(hint) for t in _hint_types(arg))
    if hint is type(None):
        return (type(None),)
    if hint is float:
        return (float, int)
    return (origin or hint,)


def _section(cls: type, data: Any, path: str) -> Any:
    """Build dataclass ``cls`` from a mapping, checking keys and types."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"config key '{path or '<top>'}': expected a mapping, got {type(data).__name__} {data!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    values = {}
    for key, value in data.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in names:
            section = f" in '{path}'" if path else ""
            raise ConfigError(f"unknown config key '{where}'; allowed keys{section}: {names}")
        if dataclasses.is_dataclass(hints[key]):
            values[key] = _section(hints[key], value, where)
        else:
            _check_type(where, value, _hint_types(hints[key]))
            values[key] = value
    return cls(**values)


def config_from_dict(data: Any, name: str | None = None) -> TrainConfig:
    """Validate a parsed YAML mapping into a :class:`TrainConfig`; ``name`` is the default run name."""
    if isinstance(data, dict) and name is not None and "name" not in data:
        data = {**data, "name": name}
    config = _section(TrainConfig, data, "")
    _check_values(config)
    return config


CONFIGS = Path(__file__).parent / "configs"  # the packaged configs; the repository's configs/ links here
DEFAULT_CONFIG = CONFIGS / "reach_ppo.yaml"  # what ``python train.py`` trains


def packaged_configs() -> list[str]:
    """Names of the configs that ship with the package (``reach_ppo``, ...)."""
    return sorted(p.stem for p in CONFIGS.glob("*.yaml"))


def load_config(path: str | Path | None, overrides: list[str] = ()) -> TrainConfig:
    """Read a YAML config (a file, or the name of a packaged config such as ``transport_sac``; None: the
    TrainConfig defaults), apply ``key=value`` overrides, validate."""
    data: dict = {}
    name = "default"
    if path is not None:
        path = Path(path)
        if not path.is_file() and str(path) in packaged_configs():
            path = CONFIGS / f"{path}.yaml"
        if not path.is_file():
            raise ConfigError(f"config file {str(path)!r} does not exist; packaged configs: {packaged_configs()}")
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as error:
            raise ConfigError(f"config file {str(path)!r} is not valid YAML: {error}") from None
        name = path.stem
    for override in overrides:
        data = apply_override(data, override)
    return config_from_dict(data, name)


def apply_override(data: dict, override: str) -> dict:
    """``data`` with one ``dotted.key=value`` set; the value is parsed as YAML (``3``, ``0.1``, ``[64, 64]``)."""
    key, sep, text = override.partition("=")
    if not sep or not key:
        raise ConfigError(f"override {override!r} must look like key=value, e.g. total_timesteps=1000")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"override {override!r}: the value is not valid YAML: {error}") from None
    data = dict(data)
    node = data
    parts = key.split(".")
    for i, part in enumerate(parts[:-1]):
        child = node.get(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"override {override!r}: config key '{'.'.join(parts[: i + 1])}' is not a mapping")
        node[part] = child = dict(child)
        node = child
    node[parts[-1]] = value
    return data


def _check_values(c: TrainConfig) -> None:
    """Checks beyond types: known env id and options, algorithm arguments, positive counts."""
    from magbot_rl.tasks import TASKS

    ids = sorted(task.name for task in TASKS)  # each task's env id (registered by the envs package)
    if c.env.id not in ids:
        raise ConfigError(f"config key 'env.id': unknown env id {c.env.id!r}; allowed: {ids}")
    task = next(task for task in TASKS if task.name == c.env.id)
    _check_env_kwargs(c.env.kwargs, task)
    _choice("env.vec_env", c.env.vec_env, VEC_ENVS)
    _choice("algorithm.name", c.algorithm.name, ALGORITHMS)
    for path, value, low in (("env.n_envs", c.env.n_envs, 1), ("total_timesteps", c.total_timesteps, 1),
                             ("eval.every_steps", c.eval.every_steps, 0), ("eval.episodes", c.eval.episodes, 1),
                             ("checkpoint_every_steps", c.checkpoint_every_steps, 0),
                             ("torch_threads", c.torch_threads, 1)):  # fmt: skip
        if value < low:
            raise ConfigError(f"config key '{path}': must be at least {low}, got {value}")
    _check_algorithm_kwargs(c.algorithm)
    for key, value in c.algorithm.policy_kwargs.items():
        where = f"algorithm.policy_kwargs.{key}"
        if key not in POLICY_KWARGS:
            raise ConfigError(f"unknown config key '{where}'; allowed: {sorted(POLICY_KWARGS)}")
        _check_type(where, value, POLICY_KWARGS[key])
    if "activation_fn" in c.algorithm.policy_kwargs:
        _choice("algorithm.policy_kwargs.activation_fn", c.algorithm.policy_kwargs["activation_fn"], ACTIVATIONS)
    if c.algorithm.her is not None:
        if c.algorithm.name not in OFF_POLICY:
            raise ConfigError(f"config key 'algorithm.her': HER needs an off-policy algorithm {list(OFF_POLICY)}")
        if not task.goal_conditioned:
            goal_ids = [t.name for t in TASKS if t.goal_conditioned]
            raise ConfigError(f"config key 'algorithm.her': {c.env.id} is not goal-conditioned; HER needs {goal_ids}")
        for key, value in c.algorithm.her.items():
            where = f"algorithm.her.{key}"
            if key not in HER_KWARGS:
                raise ConfigError(f"unknown config key '{where}'; allowed: {sorted(HER_KWARGS)}")
            _check_type(where, value, HER_KWARGS[key])
        starts = c.algorithm.kwargs.get("learning_starts", 100)
        if starts < task.max_episode_steps:  # HER samples only from finished episodes
            raise ConfigError(
                f"config key 'algorithm.kwargs.learning_starts': with HER it must be at least the episode length "
                f"({task.max_episode_steps} steps for {c.env.id}), got {starts}"
            )
        _choice("algorithm.her.goal_selection_strategy", c.algorithm.her.get("goal_selection_strategy", "future"),
                GOAL_STRATEGIES)  # fmt: skip
    if c.algorithm.action_noise_std is not None and not c.algorithm.action_noise_std >= 0:
        raise ConfigError(f"config key 'algorithm.action_noise_std': must be >= 0, got {c.algorithm.action_noise_std}")


def _choice(path: str, value: Any, allowed: tuple) -> None:
    if value not in allowed:
        raise ConfigError(f"config key '{path}': {value!r} is not allowed; allowed: {list(allowed)}")


def _check_env_kwargs(kwargs: dict, task: type) -> None:
    from magbot_rl.control.action_maps import ACTION_MODES
    from magbot_rl.control.planner import MotionLimits
    from magbot_rl.model.kinematics import POSE_FIELDS

    task_fields = {f.name: f for f in dataclasses.fields(task.config_type)}
    for key, value in kwargs.items():
        where = f"env.kwargs.{key}"
        if key in ENV_OPTIONS:
            _check_type(where, value, ENV_OPTIONS[key])
        elif key in task_fields:
            default = task_fields[key].default
            if isinstance(default, float):
                _check_type(where, value, (float, int))
            else:
                _check_type(where, value, (list,) if isinstance(default, tuple) else (type(default),))
        else:
            raise ConfigError(f"unknown config key '{where}'; allowed: {sorted(ENV_OPTIONS) + sorted(task_fields)}")
    limits = kwargs.get("motion_limits") or {}
    for key, value in limits.items():
        _choice("env.kwargs.motion_limits", key, [f.name for f in dataclasses.fields(MotionLimits)])
        _check_type(f"env.kwargs.motion_limits.{key}", value, (float, int))
    try:
        MotionLimits.from_mapping(limits)  # its own range checks
    except ValueError as error:
        raise ConfigError(f"config key 'env.kwargs.motion_limits': {error}") from None
    torque = kwargs.get("yaw_torque_nm")
    if torque is not None and not (math.isfinite(torque) and torque > 0):
        raise ConfigError(f"config key 'env.kwargs.yaw_torque_nm': must be a positive finite number, got {torque!r}")
    if "action_mode" in kwargs:
        _choice("env.kwargs.action_mode", kwargs["action_mode"], ACTION_MODES)
    for axis in kwargs.get("axes", ()):
        _choice("env.kwargs.axes", axis, POSE_FIELDS)


def algorithm_class(name: str) -> type:
    """The SB3 (or sb3-contrib) class of an algorithm name."""
    if name == "TQC":
        from sb3_contrib import TQC

        return TQC
    import stable_baselines3

    return getattr(stable_baselines3, name)


def _check_algorithm_kwargs(section: AlgorithmSection) -> None:
    """Names against the constructor's signature; types against its defaults (None defaults take anything)."""
    parameters = inspect.signature(algorithm_class(section.name).__init__).parameters
    allowed = sorted(p for p in parameters if p not in MANAGED_KWARGS and p != "self")
    for key, value in section.kwargs.items():
        where = f"algorithm.kwargs.{key}"
        if key not in allowed:
            managed = " (set by train.py)" if key in MANAGED_KWARGS else ""
            raise ConfigError(f"unknown config key '{where}'{managed}; allowed for {section.name}: {allowed}")
        default = parameters[key].default
        if default is None or default is inspect.Parameter.empty:
            continue
        if isinstance(default, bool):
            accepted: tuple[type, ...] = (bool,)
        elif isinstance(default, int):
            accepted = (int, list) if key == "train_freq" else (int,)  # train_freq: n or [n, "step" | "episode"]
        elif isinstance(default, float):
            accepted = (float, int)
        elif isinstance(default, str):  # "auto"-style defaults also take numbers (ent_coef, target_entropy)
            accepted = (str, float, int)
        elif isinstance(default, tuple | list):
            accepted = (list, int)
        else:
            continue
        _check_type(where, value, accepted)
