"""Range validation of what users set: task options (every env constructor), env options, training configs, files.

Each refused value must raise one error that names the key, what was given and what is allowed; the allowed text
below is written out by hand, not taken from the rules under test.
"""

import dataclasses
import inspect
import math
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401 (registers the MagBot ids)
from envs.magbot_env import MagBotEnv
from magbot_rl.config import (
    ENV_OPTIONS,
    RENDER_MODES,
    ConfigError,
    apply_override,
    check_env_options,
    load_config,
    packaged_configs,
)
from magbot_rl.model.constants import CUBE_HALF_M
from magbot_rl.model.kinematics import POSE_FIELDS, describe_limits
from magbot_rl.tasks import TASKS, PickPlaceTask, SingleTrackTask, TransportTask
from magbot_rl.tasks.base import OptionError, check_option, option
from magbot_rl.tasks.pick_place import (
    GRIP_ABOVE_CENTRE_M,
    HORIZONTAL,
    MIN_PEDESTAL_GAP_M,
    PEDESTAL_X_RANGE_M,
    PEDESTAL_Y_M,
)

ROOT = Path(__file__).resolve().parents[1]
PICK, TRACK, TRANSPORT, REACH = "MagBot/PickPlace-v0", "MagBot/SingleTrack-v0", "MagBot/Transport-v0", "MagBot/Reach-v0"


# ---------------------------------------------------------------------- task options, through the env constructor
@pytest.mark.parametrize(
    "env_id, kwargs, given, allowed",
    [
        (PICK, {"sparse": "no"}, "'no'", "bool (true or false)"),  # today: a true string, sparse reward on
        (PICK, {"flip": 1}, "int 1", "bool (true or false)"),
        (PICK, {"w_distance": math.nan}, "nan", "finite"),
        (PICK, {"w_success": math.inf}, "inf", "finite"),
        (PICK, {"tolerance_m": 0.0}, "0.0", "greater than 0"),
        (PICK, {"angle_tolerance_rad": 4.0}, "4.0", "in (0, 3.14159]"),
        (PICK, {"goal_offset_x_m": (0.2, 0.15)}, "[0.2, 0.15]", "the first at most the second"),
        (PICK, {"goal_offset_x_m": (0.15, 0.30)}, "[0.15, 0.3]", "in [0.1, 0.22]"),
        (PICK, {"goal_offset_x_m": (0.15,)}, "(0.15,)", "a list of 2 numbers"),
        (PICK, {"goal_offset_x_m": "0.15, 0.2"}, "'0.15, 0.2'", "a list of 2 numbers"),
        (PICK, {"start_height_m": 0.10}, "0.1", "in [0.16, 0.192]"),
        (PICK, {"goal_height_m": 0.25}, "0.25", "in [0.16, 0.212]"),
        (TRACK, {"corridor_tiles": 3}, "3", "one of [1, 2]"),
        (TRACK, {"corridor_tiles": True}, "True", "expected int"),
        (TRACK, {"corridor_tiles": 1.0}, "1.0", "expected int"),
        (TRACK, {"oncoming_speed_m_s": (-0.3, 0.5)}, "[-0.3, 0.5]", "in [0.05, 2]"),
        (TRACK, {"oncoming_start_s": (0.0, 30.0)}, "[0.0, 30.0]", "in [0, 24]"),
        (TRANSPORT, {"traffic_speed_m_s": (0.0, 0.3)}, "[0.0, 0.3]", "in [0.05, 2]"),
        (TRANSPORT, {"traffic_speed_m_s": (0.3, math.nan)}, "nan", "finite"),
        (REACH, {"finger_tolerance_m": -0.001}, "-0.001", "greater than 0"),
        (REACH, {"orientation": "yes"}, "'yes'", "bool (true or false)"),
    ],
)
def test_env_constructors_refuse_bad_task_options(env_id, kwargs, given, allowed):
    (name,) = kwargs
    with pytest.raises(ValueError) as error:
        gym.make(f"envs:{env_id}", **kwargs)
    message = str(error.value)
    assert f"{env_id} option '{name}'" in message and given in message and allowed in message, message


def test_unknown_task_options_stay_a_type_error():
    with pytest.raises(TypeError, match=r"no option \['colour'\]"):
        PickPlaceTask(colour="red")


@pytest.mark.parametrize(
    ("env_id", "task_option"), [("MagBot/Reach-v0", "orientation"), ("MagBot/PickPlace-v0", "flip")]
)
def test_an_unknown_env_kwarg_keeps_pythons_phrase_and_lists_what_is_allowed(env_id, task_option):
    # Python's own words, which wrappers look for to drop a keyword they tried (TorchRL's GymEnv and frameskip=).
    with pytest.raises(TypeError, match=r"__init__\(\) got an unexpected keyword argument 'frameskip'") as error:
        gym.make(env_id, frameskip=4)
    message = str(error.value)
    assert re.search(rf"task options: \[.*'{task_option}'.*\]; environment options: \[.*'action_mode'", message)


def test_task_options_come_back_as_their_field_types():
    config = PickPlaceTask(goal_offset_x_m=[0.10, 0.22], tolerance_m=1, sparse=np.bool_(True)).config
    assert config.goal_offset_x_m == (0.10, 0.22) and type(config.goal_offset_x_m) is tuple
    assert type(config.tolerance_m) is float and config.sparse is True


def test_edge_values_of_task_options_pass():
    env = gym.make(f"envs:{TRACK}", corridor_tiles=2, oncoming_speed_m_s=(0.05, 2.0), oncoming_start_s=(0.0, 24.0))
    assert env.unwrapped.task.config.corridor_tiles == 2
    env.close()
    TransportTask(traffic_speed_m_s=(0.05, 0.05), w_time=-1.0, w_progress=0)  # weights: any finite sign
    PickPlaceTask(angle_tolerance_rad=math.pi, start_height_m=0.192, goal_height_m=0.160)


@pytest.mark.parametrize("task", TASKS, ids=lambda t: t.name)
def test_every_default_satisfies_its_own_rule(task):
    for f in dataclasses.fields(task.config_type):
        assert check_option(task.config_type, f.name, f.default) == f.default, f.name


def test_a_rule_with_an_unknown_key_fails_where_it_is_declared():
    with pytest.raises(TypeError, match="minimum"):
        option(1.0, minimum=0.0)


# ---------------------------------------------------------------------- the declared ranges against the tasks
def test_speed_and_time_ranges_match_the_reset_options():
    """A drawn value must be one a reset could pin: the config ranges are the reset options' ranges."""
    pairs = [(TransportTask, "traffic_speed_m_s", "traffic_speed_m_s"),
             (SingleTrackTask, "oncoming_speed_m_s", "oncoming_speed_m_s"),
             (SingleTrackTask, "oncoming_start_s", "oncoming_start_s")]  # fmt: skip
    for task, field_name, reset_name in pairs:
        rule = next(f for f in dataclasses.fields(task.config_type) if f.name == field_name).metadata["rule"]
        reset = task.reset_options[reset_name]
        assert (rule.low, rule.high, rule.ordered) == (reset.low, reset.high, True), field_name


def test_pickplace_height_range_is_what_the_gripper_reaches():
    """At the declared limits of the pedestal heights the horizontal gripper reaches the grasp (the goal's) and the
    starts that start() draws behind and above it (the kinematics say so); a few mm beyond it breaks the platform
    height limit. Mid-range in x: near the ends of PEDESTAL_X_RANGE_M a low platform also puts movers off the tiles."""
    env = gym.make(f"envs:{PICK}")
    task, sim = env.unwrapped.task, env.unwrapped.sim
    x = float(np.mean(PEDESTAL_X_RANGE_M))

    def broken(top_m: float, lift_m: float = 0.0, back_m: float = 0.0) -> list[str]:
        z = top_m + CUBE_HALF_M + GRIP_ABOVE_CENTRE_M + lift_m
        return describe_limits(
            task.workspace_flags(sim, np.array([x, PEDESTAL_Y_M - back_m, z, HORIZONTAL, 0, 0, 0.017]))
        )

    for back_m in (0.05, 0.08):  # start: drawn 5-8 cm behind the cube and up to 20 mm above the grasp
        assert broken(0.160, 0.0, back_m) == [] and broken(0.192, 0.02, back_m) == []
        assert broken(0.195, 0.02, back_m) == ["PLATFORM_HEIGHT"]
    assert broken(0.160) == [] and broken(0.212) == []  # goal: the grasp at the cube centre
    assert broken(0.157) == ["PLATFORM_HEIGHT"] and broken(0.215) == ["PLATFORM_HEIGHT"]
    env.close()


def test_pickplace_offset_range_keeps_the_drawn_goal_on_the_pedestal_range():
    for offset in (0.10, 0.22):
        env = gym.make(f"envs:{PICK}", goal_offset_x_m=(offset, offset))
        for seed in range(8):
            env.reset(seed=seed)
            task = env.unwrapped.task
            goal_x = task.goal[0]
            assert PEDESTAL_X_RANGE_M[0] - 1e-9 <= goal_x <= PEDESTAL_X_RANGE_M[1] + 1e-9, (offset, seed, goal_x)
            assert abs(goal_x - task.start_x) >= MIN_PEDESTAL_GAP_M - 1e-9
        env.close()


# ---------------------------------------------------------------------- env options
DEFAULTS = {"action_mode": "gripper", "axes": None, "render_mode": None, "width": 480, "height": 360,
            "motion_limits": None, "yaw_torque_nm": None, "action_curve": "linear", "realism": None}  # fmt: skip


def test_env_option_table_matches_the_env_constructor():
    parameters = inspect.signature(MagBotEnv.__init__).parameters
    assert {n: p.default for n, p in parameters.items() if n in ENV_OPTIONS} == DEFAULTS
    assert set(ENV_OPTIONS) == set(parameters) - {"self", "task", "task_options"}
    assert list(RENDER_MODES) == MagBotEnv.metadata["render_modes"]


def test_env_defaults_and_edges_pass():
    check_env_options(DEFAULTS)
    edges = {"axes": ("x", "finger_opening"), "width": 1, "height": 960, "yaw_torque_nm": 1e-3}
    check_env_options({**edges, "motion_limits": {"speed_m_s": 0.5}, "render_mode": "rgb_array"})
    check_env_options({"action_mode": "movers", "axes": list(POSE_FIELDS)})


@pytest.mark.parametrize(
    "name, value, option_name, allowed",
    [
        ("width", 0, "width", "in [1, 1280]"),
        ("height", 961, "height", "in [1, 960]"),
        ("width", True, "width", "expected int"),
        ("width", 480.0, "width", "expected int"),
        ("yaw_torque_nm", math.nan, "yaw_torque_nm", "greater than 0"),
        ("yaw_torque_nm", -1.0, "yaw_torque_nm", "greater than 0"),
        ("axes", ("x", "y", "x"), "axes", "axes ['x'] given twice"),
        ("axes", (), "axes", "no axes in []; choose a non-empty subset"),
        ("axes", ["x", "roll"], "axes", "unknown axes ['roll']"),
        ("axes", "xyz", "axes", "expected list or tuple"),
        ("render_mode", "video", "render_mode", "unknown render_mode 'video'; allowed: [None, 'human', 'rgb_array']"),
        ("action_mode", "joints", "action_mode", "unknown action_mode 'joints'; allowed: ['gripper', 'movers']"),
        ("motion_limits", {"speed": 1.0}, "motion_limits", "'speed_m_s'"),
        ("motion_limits", {"speed_m_s": "2"}, "motion_limits.speed_m_s", "expected float or int"),
        ("motion_limits", {"accel_m_s2": True}, "motion_limits.accel_m_s2", "expected float or int"),
        ("motion_limits", {"speed_m_s": -2.0}, "motion_limits", "positive finite"),
    ],
)
def test_env_options_refuse_bad_values(name, value, option_name, allowed):
    with pytest.raises(OptionError) as error:
        check_env_options({name: value})
    assert isinstance(error.value, ValueError) and error.value.option == option_name
    assert allowed in error.value.reason and f"option '{option_name}'" in str(error.value), str(error.value)


# ---------------------------------------------------------------------- training configs
@pytest.mark.parametrize(
    "overrides, key, given, allowed",
    [
        (["seed=-1"], "seed", "-1", "in [0, 4294967295]"),
        (["seed=4294967296"], "seed", "4294967296", "in [0, 4294967295]"),
        (["device=gpu"], "device", "'gpu'", "'cuda:N'"),
        (["algorithm.kwargs.learning_rate=-1"], "algorithm.kwargs.learning_rate", "-1", "greater than 0"),
        (["algorithm.kwargs.learning_rate=.nan"], "algorithm.kwargs.learning_rate", "nan", "greater than 0"),
        (["algorithm.kwargs.gamma=5"], "algorithm.kwargs.gamma", "5", "in (0, 1]"),
        (["algorithm.kwargs.gamma=0"], "algorithm.kwargs.gamma", "0", "in (0, 1]"),
        (["algorithm.kwargs.tau=1.5"], "algorithm.kwargs.tau", "1.5", "in (0, 1]"),
        (["algorithm.kwargs.ent_coef=-0.1"], "algorithm.kwargs.ent_coef", "-0.1", "'auto'"),
        (["algorithm.kwargs.ent_coef=auto_-1"], "algorithm.kwargs.ent_coef", "'auto_-1'", "positive finite"),
        (["algorithm.kwargs.ent_coef=sometimes"], "algorithm.kwargs.ent_coef", "'sometimes'", "at least 0"),
        (["algorithm.kwargs.batch_size=0"], "algorithm.kwargs.batch_size", "0", "at least 1"),
        (["algorithm.kwargs.buffer_size=0"], "algorithm.kwargs.buffer_size", "0", "at least 1"),
        (["algorithm.kwargs.learning_starts=-5"], "algorithm.kwargs.learning_starts", "-5", "at least 0"),
        (["algorithm.kwargs.train_freq=0"], "algorithm.kwargs.train_freq", "0", "at least 1"),
        (["algorithm.kwargs.train_freq=[2, steps]"], "algorithm.kwargs.train_freq", "'steps'", "'episode'"),
        (["algorithm.kwargs.gradient_steps=0"], "algorithm.kwargs.gradient_steps", "0", "at least 1 or -1"),
        (["algorithm.kwargs.target_update_interval=0"], "algorithm.kwargs.target_update_interval", "0", "at least 1"),
        (["algorithm.name=PPO", "algorithm.kwargs.gae_lambda=1.1"], "algorithm.kwargs.gae_lambda", "1.1", "in [0, 1]"),
        (["algorithm.name=PPO", "algorithm.kwargs.clip_range=0"], "algorithm.kwargs.clip_range", "0", "greater than 0"),
        (["algorithm.name=PPO", "algorithm.kwargs.n_epochs=0"], "algorithm.kwargs.n_epochs", "0", "at least 1"),
        (["algorithm.name=PPO", "algorithm.kwargs.n_steps=1"], "algorithm.kwargs.n_steps", "1", "at least 2"),
        (
            ["algorithm.name=PPO", "algorithm.kwargs.max_grad_norm=-1"],
            "algorithm.kwargs.max_grad_norm",
            "-1",
            "greater than 0",
        ),
        (["algorithm.name=PPO", "algorithm.kwargs.vf_coef=-1"], "algorithm.kwargs.vf_coef", "-1", "at least 0"),
        (["algorithm.name=TD3", "algorithm.kwargs.policy_delay=0"], "algorithm.kwargs.policy_delay", "0", "at least 1"),
        (
            ["algorithm.name=TD3", "algorithm.kwargs.target_noise_clip=-0.5"],
            "algorithm.kwargs.target_noise_clip",
            "-0.5",
            "at least 0",
        ),
        (
            ["algorithm.name=TQC", "algorithm.kwargs.top_quantiles_to_drop_per_net=-1"],
            "algorithm.kwargs.top_quantiles_to_drop_per_net",
            "-1",
            "at least 0",
        ),
        (["algorithm.policy_kwargs.net_arch=[64, 0]"], "algorithm.policy_kwargs.net_arch", "[64, 0]", "at least 1"),
        (["algorithm.policy_kwargs.net_arch=[64, true]"], "algorithm.policy_kwargs.net_arch", "True", "ints"),
        (["algorithm.policy_kwargs.n_critics=0"], "algorithm.policy_kwargs.n_critics", "0", "at least 1"),
        (["algorithm.action_noise_std=.inf"], "algorithm.action_noise_std", "inf", "at least 0"),
        (["algorithm.action_noise_std=-0.1"], "algorithm.action_noise_std", "-0.1", "at least 0"),
        (["env.kwargs.w_success=.nan"], "env.kwargs.w_success", "nan", "finite"),
        (["env.kwargs.tolerance_m=-0.01"], "env.kwargs.tolerance_m", "-0.01", "greater than 0"),
        (["env.kwargs.width=0"], "env.kwargs.width", "0", "in [1, 1280]"),
        (["env.kwargs.axes=[x, x]"], "env.kwargs.axes", "['x', 'x']", "at most once"),
        (
            ["env.kwargs.motion_limits={speed_m_s: fast}"],
            "env.kwargs.motion_limits.speed_m_s",
            "'fast'",
            "expected float or int",
        ),
        (["env.normalize_observation='no'"], "env.normalize_observation", "'no'", "bool (true or false)"),
        (["eval.deterministic='yes'"], "eval.deterministic", "'yes'", "bool (true or false)"),
        (["eval.episodes=0"], "eval.episodes", "0", "at least 1"),
        (["algorithm.policy=CnnPolicy"], "algorithm.policy", "'CnnPolicy'", "allowed: ['MlpPolicy']"),
        (
            ["algorithm.policy_kwargs.net_arch={pi: [64], vf: [64]}"],
            "algorithm.policy_kwargs.net_arch",
            "'vf'",
            "allowed: ['pi', 'qf']",
        ),
        (
            ["algorithm.name=TQC", "algorithm.kwargs.top_quantiles_to_drop_per_net=25"],
            "algorithm.kwargs.top_quantiles_to_drop_per_net",
            "25",
            "less than algorithm.policy_kwargs.n_quantiles (25)",
        ),
        (
            [
                "env.id=MagBot/PickPlace-v0",
                "algorithm.her={n_sampled_goal: -1}",
                "algorithm.kwargs.learning_starts=250",
            ],
            "algorithm.her.n_sampled_goal",
            "-1",
            "at least 0",
        ),
        (["name=../elsewhere"], "name", "'../elsewhere'", "folder name"),
        (
            ["env.id=MagBot/SingleTrack-v0", "env.kwargs.corridor_tiles=3"],
            "env.kwargs.corridor_tiles",
            "3",
            "one of [1, 2]",
        ),
        (["env.id=MagBot/PickPlace-v0", "env.kwargs.sparse='no'"], "env.kwargs.sparse", "'no'", "true or false"),
        (
            ["env.id=MagBot/Transport-v0", "env.kwargs.traffic_speed_m_s=[0.4, 0.2]"],
            "env.kwargs.traffic_speed_m_s",
            "[0.4, 0.2]",
            "the first at most the second",
        ),
    ],
)
def test_config_refuses_bad_values(overrides, key, given, allowed):
    with pytest.raises(ConfigError) as error:
        load_config(None, overrides)
    message = str(error.value)
    assert f"config key '{key}'" in message and given in message and allowed in message, message


@pytest.mark.parametrize(
    "overrides",
    [
        ["algorithm.kwargs.gamma=1.0", "algorithm.kwargs.tau=1", "seed=0"],
        ["algorithm.kwargs.ent_coef=auto_0.1", "seed=4294967295", "device=auto"],
        ["algorithm.kwargs.ent_coef=auto", "algorithm.kwargs.gradient_steps=-1", "algorithm.kwargs.learning_starts=0"],
        ["algorithm.kwargs.train_freq=[1, episode]", "algorithm.kwargs.ent_coef=0", "algorithm.action_noise_std=0"],
        [
            "algorithm.name=PPO",
            "algorithm.kwargs.gae_lambda=0",
            "algorithm.kwargs.gae_lambda=1",
            "algorithm.kwargs.n_steps=2",
            "algorithm.kwargs.batch_size=2",
        ],
        ["algorithm.name=TQC", "algorithm.kwargs.top_quantiles_to_drop_per_net=0"],
        ["algorithm.policy_kwargs.net_arch={pi: [64], qf: [64, 64]}", "algorithm.policy_kwargs.net_arch=[]"],
        ["env.id=MagBot/SingleTrack-v0", "env.kwargs.corridor_tiles=2"],
        ["env.id=MagBot/PickPlace-v0", "env.kwargs.sparse=no"],  # unquoted: YAML 1.1's false
    ],
)
def test_config_accepts_edge_values(overrides):
    load_config(None, overrides)


def test_config_and_env_refuse_with_the_same_rule():
    """The config's message is the env's reason under the config's key: one rule, two callers."""
    with pytest.raises(ValueError) as from_env:
        gym.make(f"envs:{TRACK}", corridor_tiles=3)
    with pytest.raises(ConfigError) as from_config:
        load_config(None, [f"env.id={TRACK}", "env.kwargs.corridor_tiles=3"])
    assert str(from_config.value) == f"config key 'env.kwargs.corridor_tiles': {from_env.value.reason}"


def test_a_missing_gpu_is_an_error(monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(torch.backends.mps, "is_available", lambda: False)
    for device in ("cuda", "cuda:0", "mps"):
        with pytest.raises(ConfigError, match=rf"config key 'device': '{device}' is not available.*'cpu' or 'auto'"):
            load_config(None, [f"device={device}"])
    load_config(None, ["device=auto"])
    with pytest.raises(ConfigError, match=r"'cuda' is not available here \(.*\); use 'cpu'$"):  # RLlib has no auto
        load_config("reach_ppo_rllib", ["device=cuda"])
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    load_config(None, ["device=cuda:0"])
    with pytest.raises(ConfigError, match=r"'cuda:1' is not available here: 1 CUDA device\(s\), cuda:0 to cuda:0"):
        load_config(None, ["device=cuda:1"])


@pytest.mark.parametrize("name", packaged_configs())
def test_every_packaged_config_validates(name):
    assert load_config(name).name == name


# ---------------------------------------------------------------------- config files
@pytest.mark.parametrize(
    "content, message",
    [
        (b"- env\n- algorithm\n", "the top level must be a mapping of config keys"),
        (b"42\n", "the top level must be a mapping of config keys"),
        ("seed: 0  # caf\u00e9\n".encode("latin-1"), "is not UTF-8 text"),
        (b"env: {normalize_reward: 'yes'}\n", "config key 'env.normalize_reward': expected bool (true or false)"),
    ],
)
def test_bad_config_files_give_one_config_error(tmp_path, content, message):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_config(path)
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_config(path, ["seed=1"])  # overrides on top of a bad file: the same error, no traceback


def test_unreadable_config_files_give_one_config_error(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="is not a file"):
        load_config(tmp_path)
    path = tmp_path / "locked.yaml"
    path.write_text("seed: 0\n")

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "read_text", refuse)  # chmod 000 cannot stop root, which the CI runs as
    with pytest.raises(ConfigError, match="cannot be read: Permission denied"):
        load_config(path)


def test_an_empty_config_file_means_the_defaults(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    assert load_config(path).seed == 0


def test_overrides_need_a_mapping():
    with pytest.raises(ConfigError, match="not a mapping of config keys"):
        apply_override(["env"], "seed=1")


def test_train_cli_reports_a_bad_file_without_a_traceback(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\u00e9\n".encode("latin-1"))
    result = subprocess.run([sys.executable, str(ROOT / "train.py"), str(path), "--run-dir", str(tmp_path / "runs")],
                            cwd=ROOT, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert result.returncode == 2 and "is not UTF-8 text" in result.stderr, result.stderr[-2000:]
    assert "Traceback" not in result.stderr and not (tmp_path / "runs").exists()


def test_numpy_scalars_from_users_code_are_env_options_too():
    check_env_options({"width": np.int64(480), "height": np.int32(360), "yaw_torque_nm": np.float32(4.0)})
    with pytest.raises(OptionError, match="expected int"):
        check_env_options({"width": np.float64(480.0)})
