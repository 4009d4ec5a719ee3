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
    demos: null  # or {path: demos/<name>-v0, prefill: true, bc_epochs: 0, dagger_rounds: 0, ...} (DemosSection)

Frequencies are in environment steps (summed over the vectorised envs). Ranges are declared once, in the tables
below (algorithm arguments, policy and HER options, counts) and in the task configs' fields (env.kwargs, see
:func:`magbot_rl.tasks.base.check_option`, the check every env constructor makes); :func:`check_env_options` checks the
env's own options for the config and the env alike.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from magbot_rl.model.scene import OFFSCREEN_SIZE_PX
from magbot_rl.tasks.base import OptionError, Rule, check_option, is_finite, is_number

ALGORITHMS = ("PPO", "SAC", "TD3", "TQC")
OFF_POLICY = ("SAC", "TD3", "TQC")
VEC_ENVS = ("dummy", "subproc", "native")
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


# The env's own options (besides the task's), with the types allowed for them (YAML's, and the env's defaults).
ENV_OPTIONS: dict[str, tuple[type, ...]] = {
    "action_mode": (str,),
    "action_curve": (str,),
    "axes": (list, tuple, type(None)),
    "render_mode": (str, type(None)),
    "width": (int,),
    "height": (int,),
    "motion_limits": (dict, type(None)),
    "yaw_torque_nm": (float, int, type(None)),
    "realism": (str, dict, type(None)),
}
RENDER_MODES = ("human", "rgb_array")  # the env's metadata["render_modes"]

POSITIVE = Rule(low=0.0, low_open=True)
NON_NEGATIVE = Rule(low=0.0)
AT_LEAST_ONE = Rule(low=1)
UNIT = Rule(low=0.0, high=1.0)  # [0, 1]
UNIT_OPEN_LOW = Rule(low=0.0, low_open=True, high=1.0)  # (0, 1]
ENV_OPTION_RULES: dict[str, Rule] = {
    "width": Rule(low=1, high=OFFSCREEN_SIZE_PX[0]),
    "height": Rule(low=1, high=OFFSCREEN_SIZE_PX[1]),
    "yaw_torque_nm": POSITIVE,
}
# Ranges of the algorithms' constructor arguments that a config may set (numbers; None where SB3's default is None
# passes untouched). SB3 takes learning-rate schedules too, which YAML cannot write.
ALGORITHM_RULES: dict[str, Rule] = {
    "learning_rate": POSITIVE,
    "gamma": UNIT_OPEN_LOW,
    "tau": UNIT_OPEN_LOW,
    "gae_lambda": UNIT,
    "clip_range": POSITIVE,
    "clip_range_vf": POSITIVE,
    "ent_coef": Rule(low=0.0, also=("auto",)),  # SAC, TQC: also "auto_<initial value>" (_argument_problem)
    "target_entropy": Rule(also=("auto",)),
    "vf_coef": NON_NEGATIVE,
    "max_grad_norm": POSITIVE,
    "target_kl": POSITIVE,
    "batch_size": AT_LEAST_ONE,
    "buffer_size": AT_LEAST_ONE,
    "n_steps": AT_LEAST_ONE,
    "n_epochs": AT_LEAST_ONE,
    "learning_starts": Rule(low=0),
    "train_freq": AT_LEAST_ONE,  # or [n, "step" | "episode"]
    "gradient_steps": Rule(low=1, also=(-1,)),  # -1: as many as env steps were collected
    "target_update_interval": AT_LEAST_ONE,
    "policy_delay": AT_LEAST_ONE,
    "target_policy_noise": NON_NEGATIVE,
    "target_noise_clip": NON_NEGATIVE,
    "top_quantiles_to_drop_per_net": NON_NEGATIVE,
    "sde_sample_freq": Rule(low=-1),  # -1: only at the start of each rollout
    "stats_window_size": AT_LEAST_ONE,
}
TRAIN_FREQ_UNITS = ("step", "episode")
POLICY_RULES: dict[str, Rule] = {"log_std_init": Rule(), "n_critics": AT_LEAST_ONE, "n_quantiles": AT_LEAST_ONE}
NET_ARCH_KEYS = {"PPO": ("pi", "vf"), "SAC": ("pi", "qf"), "TD3": ("pi", "qf"), "TQC": ("pi", "qf")}
HER_RULES: dict[str, Rule] = {"n_sampled_goal": Rule(low=0)}
# Ranges of the TrainConfig values by dotted key (their types come from the dataclasses).
VALUE_RULES: dict[str, Rule] = {
    "env.n_envs": AT_LEAST_ONE,
    "total_timesteps": Rule(low=0),  # 0: a policy cloned from demonstrations, no RL (_check_values)
    "eval.every_steps": Rule(low=0),
    "eval.episodes": AT_LEAST_ONE,
    "checkpoint_every_steps": Rule(low=0),
    "seed": Rule(low=0, high=2**32 - 1),  # what NumPy's and torch's seeding take
    "torch_threads": AT_LEAST_ONE,
    "algorithm.action_noise_std": NON_NEGATIVE,
    "demos.episodes": AT_LEAST_ONE,
    "demos.bc_epochs": Rule(low=0),
    "demos.bc_batch_size": AT_LEAST_ONE,
    "demos.bc_learning_rate": POSITIVE,
    "demos.dagger_rounds": Rule(low=0),
    "demos.dagger_episodes": AT_LEAST_ONE,
    "demos.dagger_epochs": AT_LEAST_ONE,
}
DEVICES = ("cpu", "cuda", "cuda:N", "mps", "auto")
DEVICE_PATTERN = re.compile(r"cpu|cuda(:\d+)?|mps|auto")


class ConfigError(ValueError):
    """A config key with an unknown name, a wrong type or a value outside what is allowed."""


@dataclass(frozen=True)
class EnvSection:
    id: str = "MagBot/Reach-v0"  # a registered MagBot environment
    kwargs: dict = field(default_factory=dict)  # environment and task options (see the README's tables)
    n_envs: int = 1  # vectorised copies
    vec_env: str = "dummy"  # "dummy" (one process), "subproc" (one process per env) or "native" (envs/vector.py)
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
class DemosSection:
    path: str  # a dataset written by python -m magbot_rl.demos record, on the run's env id and options
    episodes: int | None = None  # use its first this many episodes (null: all)
    prefill: bool = True  # put its transitions into the replay buffer first (off-policy algorithms)
    bc_epochs: int = 0  # behaviour-cloning passes over it before the RL starts (0: none)
    bc_batch_size: int = 256
    bc_learning_rate: float = 0.001
    dagger_rounds: int = 0  # after cloning: rounds of DAgger (the policy acts, the expert labels, clone again)
    dagger_episodes: int = 20  # the policy's episodes per DAgger round
    dagger_epochs: int = 20  # cloning passes over all the data after each round


@dataclass(frozen=True)
class TrainConfig:
    name: str = "default"  # names the run folder runs/<name>/; default: the config file's stem
    env: EnvSection = field(default_factory=EnvSection)
    algorithm: AlgorithmSection = field(default_factory=AlgorithmSection)
    total_timesteps: int = 30_000  # env steps to train for (in all, across resumes); 0 with demos: cloning only
    eval: EvalSection = field(default_factory=EvalSection)
    checkpoint_every_steps: int = 10_000  # save model, replay buffer and normalisation (0: only at the end)
    seed: int = 0  # 0 to 2**32 - 1
    device: str = "cpu"  # torch device: "cpu", "cuda", "cuda:N", "mps" or "auto" (CUDA if available, else CPU)
    torch_threads: int = 1  # CPU threads for torch; small MLPs gain nothing from more, parallel runs lose
    # PettingZoo envs: which agents share a policy, {policy name: [agents]}; null: one policy for all the agents
    # (parameter sharing). Steps and frequencies then count agent steps (one per agent and env step).
    policies: dict | None = None
    # Expert demonstrations (magbot_rl/demos.py), used once when a run starts (a resumed run has them in its replay
    # buffer and weights already); null: none.
    demos: DemosSection | None = None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _type_problem(value: Any, allowed: tuple[type, ...]) -> str | None:
    """What is wrong with the type of ``value`` (None if nothing): a bool is no int, a string no bool."""
    if isinstance(value, allowed) and not (isinstance(value, bool) and bool not in allowed):
        return None
    names = " or ".join(t.__name__ for t in allowed)
    return f"expected {names}{' (true or false)' if bool in allowed else ''}, got {type(value).__name__} {value!r}"


def _check_type(path: str, value: Any, allowed: tuple[type, ...]) -> None:
    problem = _type_problem(value, allowed)
    if problem:
        raise ConfigError(f"config key '{path}': {problem}")


def _check_rule(path: str, value: Any, rule: Rule) -> None:
    if not rule.allows(value):
        raise ConfigError(f"config key '{path}': must be {rule.describe()}, got {value!r}")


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


def _optional_section(hint: Any) -> type | None:
    """The dataclass of a section's annotation (``Section`` or ``Section | None``), else None."""
    if dataclasses.is_dataclass(hint):
        return hint
    found = [arg for arg in typing.get_args(hint) if dataclasses.is_dataclass(arg)]
    return found[0] if found else None


def _section(cls: type, data: Any, path: str) -> Any:
    """Build dataclass ``cls`` from a mapping, checking keys and types."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"config key '{path or '<top>'}': expected a mapping, got {type(data).__name__} {data!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    values = {}
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]  # fmt: skip
    missing = [name for name in required if name not in data]
    if missing:
        raise ConfigError(f"config key '{path}.{missing[0]}' is missing; it has no default")
    for key, value in data.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in names:
            section = f" in '{path}'" if path else ""
            raise ConfigError(f"unknown config key '{where}'; allowed keys{section}: {names}")
        section_type = _optional_section(hints[key])
        if section_type is not None and not (value is None and section_type is not hints[key]):
            values[key] = _section(section_type, value, where)
        else:
            _check_type(where, value, _hint_types(hints[key]))
            values[key] = value
    return cls(**values)


ENGINES = ("sb3", "rllib")  # the training engines a config may name in "engine" (sb3 if it names none)


def config_from_dict(data: Any, name: str | None = None) -> TrainConfig:
    """Validate a parsed YAML mapping into a :class:`TrainConfig`; ``name`` is the default run name. A mapping with
    ``engine: rllib`` is Ray RLlib's schema instead, validated into :class:`magbot_rl.rllib.RLlibConfig`."""
    if isinstance(data, dict) and "engine" in data:
        _choice("engine", data["engine"], ENGINES)
        if data["engine"] == "rllib":
            from magbot_rl.rllib import rllib_config_from_dict

            return rllib_config_from_dict(data, name)
        data = {key: value for key, value in data.items() if key != "engine"}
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
        if not path.exists() and str(path) in packaged_configs():
            path = CONFIGS / f"{path}.yaml"
        data = _read_config_file(path)
        name = path.stem
    for override in overrides:
        data = apply_override(data, override)
    config = config_from_dict(data, name)
    # Here, not in config_from_dict: eval.py reads GPU runs' configs on CPU machines.
    check_device(config)
    return config


def _read_config_file(path: Path) -> dict:
    """The mapping in a YAML config file; ConfigError if it is missing, unreadable, not UTF-8, not YAML or not a
    mapping."""
    where = f"config file {str(path)!r}"
    if not path.exists():
        raise ConfigError(f"{where} does not exist; packaged configs: {packaged_configs()}")
    if not path.is_file():
        raise ConfigError(f"{where} is not a file (a directory?); give a YAML file or a packaged config's name")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(f"{where} is not UTF-8 text: {error}") from None
    except OSError as error:
        raise ConfigError(f"{where} cannot be read: {error.strerror or error}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(f"{where} is not valid YAML: {error}") from None
    if data is None:  # an empty file: the defaults
        return {}
    if not isinstance(data, dict):
        keys = [f.name for f in dataclasses.fields(TrainConfig)]
        got = f"{type(data).__name__} {data!r}"[:200]
        raise ConfigError(f"{where}: the top level must be a mapping of config keys {keys}, got {got}")
    return data


def check_device(config) -> None:
    """ConfigError if ``config.device`` names a CUDA or MPS device that this machine's torch does not have (SB3 would
    train on the CPU instead, silently); the message offers what the config's engine accepts instead. Imports torch
    only for those."""
    device = config.device
    if not device.startswith(("cuda", "mps")):
        return
    import torch

    instead = "use 'cpu'" if getattr(config, "engine", "sb3") == "rllib" else "use 'cpu' or 'auto'"
    if device == "mps":
        if not torch.backends.mps.is_available():
            raise ConfigError("config key 'device': 'mps' is not available here (torch.backends.mps.is_available() "
                              f"is False); {instead}")  # fmt: skip
        return
    if not torch.cuda.is_available():
        raise ConfigError(f"config key 'device': {device!r} is not available here (torch.cuda.is_available() is False:"
                          f" no GPU, or a CPU-only torch); {instead}")  # fmt: skip
    index = int(device.partition(":")[2] or 0)
    if index >= torch.cuda.device_count():
        raise ConfigError(f"config key 'device': {device!r} is not available here: {torch.cuda.device_count()} CUDA "
                          f"device(s), cuda:0 to cuda:{torch.cuda.device_count() - 1}")  # fmt: skip


def apply_override(data: dict, override: str) -> dict:
    """``data`` with one ``dotted.key=value`` set; the value is parsed as YAML (``3``, ``0.1``, ``[64, 64]``)."""
    if not isinstance(data, dict):
        raise ConfigError(f"override {override!r}: the config is a {type(data).__name__}, not a mapping of config keys")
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
    """Checks beyond types: known env id and options, algorithm arguments, the ranges of VALUE_RULES."""
    from magbot_rl.multiagent import PARALLEL_ENVS, is_parallel_env
    from magbot_rl.tasks import TASKS

    ids = sorted(task.name for task in TASKS) + list(PARALLEL_ENVS)  # Gym ids (the tasks'), then PettingZoo envs
    if c.env.id not in ids:
        raise ConfigError(f"config key 'env.id': unknown env id {c.env.id!r}; allowed: {ids}")
    if is_parallel_env(c.env.id):
        _check_values_common(c)
        if c.env.vec_env == "native":
            raise ConfigError(f"config key 'env.vec_env': 'native' is for the Gymnasium MagBot envs; {c.env.id} "
                              "takes 'dummy' or 'subproc'")  # fmt: skip
        n_agents = _check_parallel_env(c)
        if c.algorithm.policy is not None:
            _choice("algorithm.policy", c.algorithm.policy, ("MlpPolicy",))
        if c.algorithm.her is not None:
            raise ConfigError(f"config key 'algorithm.her': {c.env.id} has no goal-conditioned observations for HER")
        if c.demos is not None:
            raise ConfigError(f"config key 'demos': demonstrations are recorded and used on the Gymnasium MagBot "
                              f"envs; {c.env.id} is a PettingZoo env")  # fmt: skip
        _check_algorithm_kwargs(c.algorithm, c.env.n_envs * n_agents)
        _check_policy_kwargs(c.algorithm)
        return
    if c.policies is not None:
        raise ConfigError(f"config key 'policies': {c.env.id} has one agent; 'policies' is for the PettingZoo envs "
                          f"{list(PARALLEL_ENVS)}")  # fmt: skip
    task = next(task for task in TASKS if task.name == c.env.id)
    _check_env_kwargs(c.env.kwargs, task)
    _check_values_common(c)
    if c.algorithm.policy is not None:  # Dict observations need the multi-input policy, Box ones the MLP
        _choice(
            "algorithm.policy", c.algorithm.policy, ("MultiInputPolicy",) if task.goal_conditioned else ("MlpPolicy",)
        )
    _check_algorithm_kwargs(c.algorithm, c.env.n_envs)
    _check_policy_kwargs(c.algorithm)
    if c.demos is not None:
        _check_demos(c)
    if c.algorithm.her is not None:
        if c.algorithm.name not in OFF_POLICY:
            raise ConfigError(f"config key 'algorithm.her': HER needs an off-policy algorithm {list(OFF_POLICY)}")
        if not task.goal_conditioned:
            goal_ids = [t.name for t in TASKS if t.goal_conditioned]
            raise ConfigError(f"config key 'algorithm.her': {c.env.id} is not goal-conditioned; HER needs {goal_ids}")
        _check_mapping("algorithm.her", c.algorithm.her, HER_KWARGS, HER_RULES)
        if c.algorithm.her.get("copy_info_dict") is False:  # without the infos every relabelled reward would raise
            raise ConfigError(
                f"config key 'algorithm.her.copy_info_dict': must be true (or left out: train.py sets it): "
                f"{c.env.id}'s compute_reward reads the step infos (the release and the goal-independent reward "
                f"terms), which SB3's HerReplayBuffer passes only with copy_info_dict=True"
            )
        starts = c.algorithm.kwargs.get("learning_starts", 100)
        if starts < task.max_episode_steps:  # HER samples only from finished episodes
            raise ConfigError(
                f"config key 'algorithm.kwargs.learning_starts': with HER it must be at least the episode length "
                f"({task.max_episode_steps} steps for {c.env.id}), got {starts}"
            )
        _choice("algorithm.her.goal_selection_strategy", c.algorithm.her.get("goal_selection_strategy", "future"),
                GOAL_STRATEGIES)  # fmt: skip


def _check_demos(c: TrainConfig) -> None:
    """What the demonstrations are used for must exist for the algorithm."""
    if not c.demos.prefill and not c.demos.bc_epochs:
        raise ConfigError("config key 'demos': neither prefill nor bc_epochs > 0: the demonstrations would go unused")
    from magbot_rl.demos import DAGGER_SEED, EVAL_SEED

    last_dagger_seed = DAGGER_SEED + c.seed + c.demos.dagger_rounds * c.demos.dagger_episodes - 1
    if c.demos.dagger_rounds and last_dagger_seed >= EVAL_SEED:
        raise ConfigError(f"config key 'seed': with DAgger, seeds {DAGGER_SEED + c.seed} to {last_dagger_seed} would "
                          f"reach eval.py's ({EVAL_SEED} and up); use a seed below "
                          f"{EVAL_SEED - DAGGER_SEED - c.demos.dagger_rounds * c.demos.dagger_episodes}")  # fmt: skip
    if c.demos.dagger_rounds and not c.demos.bc_epochs:
        raise ConfigError("config key 'demos.dagger_rounds': DAgger continues a behaviour cloning; set bc_epochs > 0")
    if c.demos.prefill and c.algorithm.name not in OFF_POLICY:
        raise ConfigError(f"config key 'demos.prefill': {c.algorithm.name} has no replay buffer to pre-fill "
                          f"(off-policy: {list(OFF_POLICY)}); set prefill: false and clone with bc_epochs")  # fmt: skip
    if c.demos.prefill and c.algorithm.her is not None and c.env.n_envs != 1:
        raise ConfigError(f"config key 'demos.prefill': a HER replay buffer is pre-filled episode by episode in one "
                          f"env; env.n_envs must be 1, got {c.env.n_envs}")  # fmt: skip


def _check_values_common(c: TrainConfig) -> None:
    """The checks of every config, whatever its env: vec_env, algorithm name, VALUE_RULES, device, name."""
    if c.total_timesteps == 0 and not (c.demos is not None and c.demos.bc_epochs):
        raise ConfigError("config key 'total_timesteps': 0 trains nothing; it is allowed only for a policy cloned "
                          "from demonstrations (demos.bc_epochs > 0), else at least 1")  # fmt: skip
    _choice("env.vec_env", c.env.vec_env, VEC_ENVS)
    _choice("algorithm.name", c.algorithm.name, ALGORITHMS)
    for path, rule in VALUE_RULES.items():
        value = functools.reduce(lambda section, key: getattr(section, key, None), path.split("."), c)
        if value is not None:
            _check_rule(path, value, rule)
    if not DEVICE_PATTERN.fullmatch(c.device):
        raise ConfigError(f"config key 'device': {c.device!r} is not allowed; allowed: {list(DEVICES)} (N a GPU index)")
    if not c.name or c.name in (".", "..") or any(char in c.name for char in "/\\\0"):
        raise ConfigError(f"config key 'name': {c.name!r} must be a folder name (it names runs/<name>/), no path")


def _check_parallel_env(c: TrainConfig) -> int:
    """A PettingZoo env's kwargs, by making the env (its own checks, so that a config fails where the env would),
    and ``policies``: every agent in exactly one group of agents with the same spaces. Only one group can be
    trained yet (one shared policy); the agents of today's envs are all of one kind. Returns the number of agents."""
    from magbot_rl.multiagent import make_parallel_env

    if "render_mode" in c.env.kwargs:
        raise ConfigError("config key 'env.kwargs.render_mode': training renders nothing; eval.py renders videos")
    try:
        env = make_parallel_env(c.env.id, dict(c.env.kwargs))
    except (TypeError, ValueError) as error:
        raise ConfigError(f"config key 'env.kwargs' of {c.env.id}: {error}") from None
    try:
        agents = list(env.possible_agents)
        spaces = {a: (env.observation_space(a), env.action_space(a)) for a in agents}
    finally:
        env.close()
    groups = {"shared": agents} if c.policies is None else c.policies
    for name, members in groups.items():
        where = f"policies.{name}"
        if not isinstance(members, list) or not members or not all(isinstance(a, str) for a in members):
            raise ConfigError(f"config key '{where}': expected a non-empty list of agent names, got {members!r}")
        unknown = [a for a in members if a not in agents]
        if unknown:
            raise ConfigError(f"config key '{where}': unknown agents {unknown}; the agents of {c.env.id}: {agents}")
        if any(spaces[a] != spaces[members[0]] for a in members):
            raise ConfigError(f"config key '{where}': agents sharing a policy need the same spaces")
    listed = [a for members in groups.values() for a in members]
    twice = sorted({a for a in listed if listed.count(a) > 1})
    missing = [a for a in agents if a not in listed]
    if twice or missing:
        raise ConfigError(f"config key 'policies': every agent in exactly one group; "
                          f"{f'given twice: {twice}' if twice else f'missing: {missing}'}")  # fmt: skip
    if len(groups) > 1:
        raise ConfigError(
            f"config key 'policies': separate policies for groups of agents are not built yet; the agents of "
            f"{c.env.id} are all of one kind: give one group with all of them {agents}, or leave 'policies' out"
        )
    return len(agents)


def _choice(path: str, value: Any, allowed: tuple) -> None:
    if value not in allowed:
        raise ConfigError(f"config key '{path}': {value!r} is not allowed; allowed: {list(allowed)}")


def _check_env_kwargs(kwargs: dict, task: type) -> None:
    """env.kwargs through the env's own checks: :func:`check_env_options` and the task's
    :func:`~magbot_rl.tasks.base.check_option`, so that a config fails here exactly where the env would."""
    task_fields = [f.name for f in dataclasses.fields(task.config_type)]
    for key in kwargs:
        if key not in ENV_OPTIONS and key not in task_fields:
            raise ConfigError(
                f"unknown config key 'env.kwargs.{key}'; allowed: {sorted(ENV_OPTIONS) + sorted(task_fields)}"
            )
    try:
        for key, value in kwargs.items():
            if key in task_fields:
                check_option(task.config_type, key, value)
        check_env_options({k: v for k, v in kwargs.items() if k in ENV_OPTIONS})
    except OptionError as error:
        raise ConfigError(f"config key 'env.kwargs.{error.option}': {error.reason}") from None


def check_env_options(options: dict) -> None:
    """Check the env's own options (keys of :data:`ENV_OPTIONS`; the task's are checked by the task): their types,
    ``action_mode``, ``action_curve`` and ``render_mode`` by name, ``axes`` a non-empty list of distinct pose
    fields, ``width`` and ``height`` 1 to the model's offscreen buffer (OFFSCREEN_SIZE_PX), ``motion_limits``
    numbers for :meth:`MotionLimits.from_mapping` (and its range check), ``yaw_torque_nm`` positive, ``realism``
    what :meth:`~magbot_rl.model.realism.Realism.from_option` takes. None means
    the env's default. The env constructor and the config both call this. OptionError (a ValueError) naming the
    option, what was given and what is allowed; TypeError for an unknown option."""
    from magbot_rl.control.action_maps import ACTION_CURVES, ACTION_MODES
    from magbot_rl.control.planner import MotionLimits
    from magbot_rl.model.kinematics import POSE_FIELDS
    from magbot_rl.model.realism import Realism

    unknown = sorted(set(options) - set(ENV_OPTIONS))
    if unknown:
        raise TypeError(f"no env option {unknown}; environment options: {list(ENV_OPTIONS)}")
    for key, value in options.items():
        value = value.item() if isinstance(value, np.generic) else value  # NumPy scalars from users' code
        problem = _type_problem(value, ENV_OPTIONS[key])
        if problem:
            raise OptionError(key, problem)
        if key in ENV_OPTION_RULES and value is not None and not ENV_OPTION_RULES[key].allows(value):
            raise OptionError(key, f"must be {ENV_OPTION_RULES[key].describe()}, got {value!r}")
    # Worded as the env's own errors were, so that the env can call this in their place.
    for key, allowed in (("action_mode", ACTION_MODES), ("action_curve", ACTION_CURVES),
                         ("render_mode", (None, *RENDER_MODES))):  # fmt: skip
        if key in options and options[key] not in allowed:
            raise OptionError(key, f"unknown {key} {options[key]!r}; allowed: {list(allowed)}")
    axes = options.get("axes")
    if axes is not None:
        subset = f"choose a non-empty subset of {list(POSE_FIELDS)}, each axis at most once"
        unknown = [axis for axis in axes if axis not in POSE_FIELDS]
        twice = sorted({axis for i, axis in enumerate(axes) if axis in POSE_FIELDS and axis in axes[:i]})
        if unknown or twice or not axes:
            given = f"unknown axes {unknown}" if unknown else f"axes {twice} given twice" if twice else "no axes"
            raise OptionError("axes", f"{given} in {list(axes)}; {subset}")
    limits = options.get("motion_limits") or {}
    names = [f.name for f in dataclasses.fields(MotionLimits)]
    for key, value in limits.items():
        if key not in names:
            raise OptionError("motion_limits", f"{key!r} is not allowed; allowed: {names}")
        if not is_number(value):
            raise OptionError(f"motion_limits.{key}", f"expected float or int, got {type(value).__name__} {value!r}")
    try:
        MotionLimits.from_mapping(limits)  # its own range checks
    except ValueError as error:
        raise OptionError("motion_limits", str(error)) from None
    try:
        Realism.from_option(options.get("realism"))  # its own key and range checks
    except (TypeError, ValueError) as error:
        raise OptionError("realism", str(error)) from None


def algorithm_class(name: str) -> type:
    """The SB3 (or sb3-contrib) class of an algorithm name."""
    if name == "TQC":
        from sb3_contrib import TQC

        return TQC
    import stable_baselines3

    return getattr(stable_baselines3, name)


def _check_algorithm_kwargs(section: AlgorithmSection, n_envs: int) -> None:
    """Names against the constructor's signature; types against its defaults (None defaults take anything); ranges
    from ALGORITHM_RULES; every number finite."""
    parameters = inspect.signature(algorithm_class(section.name).__init__).parameters
    allowed = sorted(p for p in parameters if p not in MANAGED_KWARGS and p != "self")
    for key, value in section.kwargs.items():
        where = f"algorithm.kwargs.{key}"
        if key not in allowed:
            managed = " (set by train.py)" if key in MANAGED_KWARGS else ""
            raise ConfigError(f"unknown config key '{where}'{managed}; allowed for {section.name}: {allowed}")
        default = parameters[key].default
        accepted: tuple[type, ...] | None = None
        if default is None or default is inspect.Parameter.empty:
            pass
        elif isinstance(default, bool):
            accepted = (bool,)
        elif isinstance(default, int):
            accepted = (int, list) if key == "train_freq" else (int,)  # train_freq: n or [n, "step" | "episode"]
        elif isinstance(default, float):
            accepted = (float, int)
        elif isinstance(default, str):  # "auto"-style defaults also take numbers (ent_coef, target_entropy)
            accepted = (str, float, int)
        elif isinstance(default, tuple | list):
            accepted = (list, int)
        if accepted is not None:
            _check_type(where, value, accepted)
        problem = _argument_problem(key, value)
        if problem:
            raise ConfigError(f"config key '{where}': {problem}")
    kwargs = section.kwargs
    if section.name == "PPO" and kwargs.get("normalize_advantage", True):  # SB3 asserts these deep inside
        rollout = kwargs.get("n_steps", parameters["n_steps"].default) * n_envs
        if rollout < 2:
            raise ConfigError(f"config key 'algorithm.kwargs.n_steps': n_steps * env.n_envs must be at least 2 to "
                              f"normalise advantages, got {rollout}")  # fmt: skip
        if kwargs.get("batch_size", parameters["batch_size"].default) < 2:
            raise ConfigError(f"config key 'algorithm.kwargs.batch_size': must be at least 2 to normalise advantages "
                              f"(normalize_advantage), got {kwargs['batch_size']}")  # fmt: skip
    if section.name == "TQC":  # dropping every quantile leaves the critic loss nothing to average
        drop = kwargs.get("top_quantiles_to_drop_per_net", parameters["top_quantiles_to_drop_per_net"].default)
        n_quantiles = section.policy_kwargs.get("n_quantiles", 25)  # TQCPolicy's default
        if drop >= n_quantiles:
            raise ConfigError(f"config key 'algorithm.kwargs.top_quantiles_to_drop_per_net': must be less than "
                              f"algorithm.policy_kwargs.n_quantiles ({n_quantiles}), got {drop}")  # fmt: skip


def _argument_problem(key: str, value: Any) -> str | None:
    """What is wrong with algorithm argument ``key`` = ``value`` beyond its type (None if nothing)."""
    if key == "train_freq" and isinstance(value, list):
        n, unit = (value + [None, None])[:2] if len(value) == 2 else (None, None)
        if isinstance(n, int) and not isinstance(n, bool) and n >= 1 and unit in TRAIN_FREQ_UNITS:
            return None
        return f"must be at least 1 or [n at least 1, one of {list(TRAIN_FREQ_UNITS)}], got {value!r}"
    if key == "ent_coef" and isinstance(value, str) and value.startswith("auto_"):
        try:
            initial = float(value.removeprefix("auto_"))
        except ValueError:
            initial = math.nan
        if math.isfinite(initial) and initial > 0:
            return None
        return f"'auto_<initial value>' needs a positive finite initial value, got {value!r}"
    rule = ALGORITHM_RULES.get(key)
    if rule is not None and value is not None:
        if rule.allows(value):
            return None
        auto = " or 'auto_<initial value>'" if key == "ent_coef" else ""
        return f"must be {rule.describe()}{auto}, got {value!r}"
    numbers = value if isinstance(value, list) else [value]
    if any(is_number(v) and not is_finite(v) for v in numbers):
        return f"must be finite, got {value!r}"
    return None


def _check_mapping(path: str, mapping: dict, types: dict, rules: dict) -> None:
    """A mapping of known keys: each name from ``types`` (with its YAML types), its range from ``rules``."""
    for key, value in mapping.items():
        where = f"{path}.{key}"
        if key not in types:
            raise ConfigError(f"unknown config key '{where}'; allowed: {sorted(types)}")
        _check_type(where, value, types[key])
        if key in rules:
            _check_rule(where, value, rules[key])


def _check_policy_kwargs(section: AlgorithmSection) -> None:
    """Names and types from POLICY_KWARGS, ranges from POLICY_RULES, net_arch layer sizes positive ints."""
    _check_mapping("algorithm.policy_kwargs", section.policy_kwargs, POLICY_KWARGS, POLICY_RULES)
    if "activation_fn" in section.policy_kwargs:
        _choice("algorithm.policy_kwargs.activation_fn", section.policy_kwargs["activation_fn"], ACTIVATIONS)
    arch = section.policy_kwargs.get("net_arch", [])
    keys = NET_ARCH_KEYS[section.name]
    if isinstance(arch, dict):
        for key in arch:
            _choice("algorithm.policy_kwargs.net_arch", key, keys)
        missing = [k for k in keys if k not in arch]
        if section.name in OFF_POLICY and missing:  # SB3 reads both of an off-policy net_arch dict
            raise ConfigError(f"config key 'algorithm.policy_kwargs.net_arch': {section.name} needs both {list(keys)}")
    for key, layers in arch.items() if isinstance(arch, dict) else [("", arch)]:
        where = "algorithm.policy_kwargs.net_arch" + (f".{key}" if key else "")
        if not isinstance(layers, list) or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                                                   for n in layers):  # fmt: skip
            raise ConfigError(f"config key '{where}': must be a list of layer sizes, ints at least 1, got {layers!r}")
