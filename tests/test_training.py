"""train.py and eval.py through their real command lines, with tiny budgets; config validation."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from magbot_rl.config import ConfigError, load_config
from magbot_rl.evaluation import Episode, summarize, wilson_interval
from magbot_rl.tasks import COLLISION_KINDS

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--set", "eval.every_steps=128", "--set", "eval.episodes=1", "--set", "checkpoint_every_steps=128"]


def run(script: str, *args, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    command = [sys.executable, str(ROOT / script), *map(str, args)]
    return subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


def transitions_in(buffer: Path) -> int:
    """Transitions in a replay buffer pickle that this test's own training wrote."""
    import pickle

    with open(buffer, "rb") as file:
        replay = pickle.load(file)
    return int(replay.size() * replay.n_envs)


def run_folder(output: str) -> Path:
    line = next(line for line in output.splitlines() if line.startswith("run folder: "))
    return Path(line.removeprefix("run folder: "))


def saved_algorithm(run_dir: Path) -> str:
    return yaml.safe_load((run_dir / "config.yaml").read_text())["algorithm"]["name"]


def checkpoint_steps(run_dir: Path) -> list[int]:
    return sorted(int(p.name.split("_")[0]) for p in (run_dir / "checkpoints").glob("*_steps") if p.is_dir())


@pytest.mark.parametrize(
    "config, extra",
    [
        # on-policy, normalised observations, two envs: 256 steps = 2 rollouts of 64 steps x 2 envs
        ("configs/reach_ppo.yaml", ["--set", "algorithm.kwargs.n_steps=64", "--set", "algorithm.kwargs.batch_size=64",
                                    "--set", "env.n_envs=2"]),
        # the same through the native vector env (its SB3 adapter, one VecMonitor file continued on resume)
        ("configs/reach_ppo.yaml", ["--set", "algorithm.kwargs.n_steps=64", "--set", "algorithm.kwargs.batch_size=64",
                                    "--set", "env.n_envs=2", "--set", "env.vec_env=native"]),
        # off-policy with HER on the goal-conditioned pick-and-place
        ("configs/pickplace_her.yaml", ["--set", "algorithm.kwargs.learning_starts=250",
                                        "--set", "algorithm.kwargs.batch_size=32"]),
    ],
)  # fmt: skip
def test_train_checkpoint_resume_eval(tmp_path, config, extra):
    first = run("train.py", config, "--set", "total_timesteps=256", *TINY, *extra, "--run-dir", str(tmp_path),
                "--no-progress")  # fmt: skip
    assert first.returncode == 0, first.stderr[-3000:]
    run_dir = run_folder(first.stdout)
    assert run_dir.parent.name == Path(config).stem and run_dir.name.endswith("-seed0")
    for name in ("config.yaml", "command.txt", "final/model.zip", "best/model.zip", "eval/evaluations.npz"):
        assert (run_dir / name).is_file(), name
    # A finished run is evaluated at once, as eval.py does (eval.episodes = 1 episode here), with curves and video.
    final = json.loads((run_dir / "evaluation.json").read_text())
    assert final["episodes"] == 1 and final["deterministic"]
    assert (run_dir / "curves.png").stat().st_size > 10_000 and (run_dir / "evaluation.mp4").stat().st_size > 1_000
    assert f"metrics: {run_dir / 'evaluation.json'}" in first.stdout
    events = list((run_dir / "tb").rglob("events.out.tfevents.*"))
    assert events
    if saved_algorithm(run_dir) == "PPO":  # it logs after every rollout: the first episodes' task scalars are in
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        accumulator = EventAccumulator(str(events[0].parent))
        accumulator.Reload()
        tags = set(accumulator.Tags()["scalars"])
        assert {"task/success_rate", "task/reward_distance", "task/collisions_mover_mover"} <= tags
    monitors = sorted(p.name for p in (run_dir / "monitor").glob("*.monitor.csv"))
    assert monitors == (["native.monitor.csv"] if "env.vec_env=native" in extra else ["0.monitor.csv", "1.monitor.csv"]
                        if "env.n_envs=2" in extra else ["0.monitor.csv"])  # fmt: skip
    assert checkpoint_steps(run_dir) == [128, 256]
    saved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert saved["total_timesteps"] == 256 and saved["env"]["id"] == load_config(ROOT / config).env.id
    if saved["env"]["normalize_observation"]:  # statistics in a plain npz, no pickle
        assert (run_dir / "final/vecnormalize.npz").is_file() and (run_dir / "best/vecnormalize.npz").is_file()
        assert (run_dir / "checkpoints/256_steps/vecnormalize.npz").is_file()
        assert not list(run_dir.rglob("*.pkl"))
    if saved["algorithm"]["her"] is not None:  # only the newest checkpoint keeps its (large) replay buffer
        assert (run_dir / "checkpoints/256_steps/replay_buffer.pkl").is_file()
        assert not (run_dir / "checkpoints/128_steps/replay_buffer.pkl").exists()

    episodes = {name: (run_dir / "monitor" / name).read_text().splitlines()[2:] for name in monitors}
    # --no-eval: the finished run's evaluation (and video) was checked above; the periodic evaluations still run
    resumed = run("train.py", "--resume", str(run_dir), "--set", "total_timesteps=512", "--no-progress", "--no-eval")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    for name, before in episodes.items():  # the monitor files were continued, not emptied
        after = (run_dir / "monitor" / name).read_text().splitlines()[2:]
        assert after[: len(before)] == before and len(after) > len(before), name
    assert run_folder(resumed.stdout) == run_dir
    assert checkpoint_steps(run_dir) == [128, 256, 384, 512]  # the step count continued from 256
    assert "trained 512 steps" in resumed.stdout
    assert len((run_dir / "command.txt").read_text().splitlines()) == 2
    evaluations = np.load(run_dir / "eval/evaluations.npz")
    assert list(evaluations["timesteps"]) == [128, 256, 384, 512]  # the history was kept

    report, video, plot = tmp_path / "eval.json", tmp_path / "episodes.mp4", tmp_path / "curves.png"
    evaluated = run("eval.py", str(run_dir), "--episodes", "2", "--json", str(report),
                    "--video", str(video), "--video-episodes", "1", "--plot", str(plot))  # fmt: skip
    assert evaluated.returncode == 0, evaluated.stderr[-3000:]
    metrics = json.loads(report.read_text())
    assert metrics["episodes"] == 2 and 0.0 <= metrics["success_rate"] <= 1.0 and metrics["deterministic"]
    assert set(metrics["collisions_per_episode"]) == set(COLLISION_KINDS)
    assert 0.0 < metrics["tracking_error_mean_mm"] < 50.0
    assert "success rate" in evaluated.stdout
    assert video.stat().st_size > 10_000 and plot.stat().st_size > 10_000


def test_eval_scripted_expert_reports_the_papers_measure(tmp_path):
    report = tmp_path / "expert.json"
    result = run("eval.py", "--policy", "scripted", "--env", "MagBot/Reach-v0", "--episodes", "3", "--json", report)
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads(report.read_text())
    assert metrics["success_rate"] == 1.0 and metrics["time_per_success_s"] > 0 and metrics["deterministic"]
    assert metrics["products_per_hour"] == pytest.approx(3600 / metrics["time_per_success_s"])  # no failure


def test_throughput_counts_the_time_of_failed_episodes():
    # One success after 10 s and one failure after 30 s: 1 product per 40 s is 90 per hour; a success takes 10 s.
    episodes = [Episode(True, 0.0, 250, dict.fromkeys(COLLISION_KINDS, 0), 10.0, [0.001]),
                Episode(False, 0.0, 750, dict.fromkeys(COLLISION_KINDS, 0), 30.0, [0.003])]  # fmt: skip
    metrics = summarize(episodes)
    assert metrics["products_per_hour"] == pytest.approx(90.0)
    assert metrics["time_per_success_s"] == pytest.approx(10.0)
    assert metrics["success_rate"] == 0.5 and metrics["tracking_error_mean_mm"] == pytest.approx(2.0)
    assert summarize(episodes[1:])["products_per_hour"] == 0.0


def test_ctrl_c_saves_a_checkpoint_and_exits_cleanly(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl"}
    process = subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), "configs/reach_sac.yaml", "--set", "total_timesteps=100000",
         "--set", "eval.every_steps=0", "--set", "algorithm.kwargs.learning_starts=50", "--run-dir", str(tmp_path),
         "--no-progress"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        # A suite started in the background (nohup, &) ignores SIGINT, and a child would inherit that: restore it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    deadline = time.time() + 300
    monitor = None
    while time.time() < deadline:  # wait until training runs: the first episode (100 steps) was logged
        files = list(tmp_path.rglob("0.monitor.csv"))
        if files and len(files[0].read_text().splitlines()) > 2:
            monitor = files[0]
            break
        time.sleep(0.5)
    assert monitor is not None, "training did not start"
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr[-3000:]
    assert "Traceback" not in stderr and "interrupted at step" in stdout
    run_dir = monitor.parent.parent
    steps = checkpoint_steps(run_dir)
    assert len(steps) == 1 and 100 <= steps[0] < 100000
    assert f"saved {run_dir / 'checkpoints' / f'{steps[0]}_steps'}" in stdout
    buffer = run_dir / f"checkpoints/{steps[0]}_steps/replay_buffer.pkl"
    assert transitions_in(buffer) == steps[0]  # every step counted is in the buffer


@pytest.mark.parametrize(
    "override, message",
    [
        ("env.n_env=2", "unknown config key 'env.n_env'"),
        ("env.n_envs=two", "config key 'env.n_envs': expected int"),
        ("env.id=MagBot/Fly-v0", "config key 'env.id': unknown env id 'MagBot/Fly-v0'"),
        ("algorithm.kwargs.learning_rat=0.1", "unknown config key 'algorithm.kwargs.learning_rat'"),
        ("algorithm.kwargs.gamma=high", "config key 'algorithm.kwargs.gamma': expected float"),
        ("algorithm.name=DQN", "config key 'algorithm.name': 'DQN' is not allowed"),
        ("env.kwargs.tolerance=0.1", "unknown config key 'env.kwargs.tolerance'"),
        ("env.kwargs.action_mode=joints", "config key 'env.kwargs.action_mode'"),
        ("algorithm.policy_kwargs.activation_fn=sigmoid", "algorithm.policy_kwargs.activation_fn"),
        ("algorithm.her={}", "config key 'algorithm.her': MagBot/Reach-v0 is not goal-conditioned"),
        ("total_timesteps=0", "config key 'total_timesteps': 0 trains nothing"),
        ("total_timesteps=-1", "config key 'total_timesteps': must be finite and at least 0"),
        ("env.kwargs.motion_limits={yaw: 1}", "config key 'env.kwargs.motion_limits': 'yaw' is not allowed"),
        ("env.kwargs.yaw_torque_nm=strong", "config key 'env.kwargs.yaw_torque_nm': expected float"),
    ],
)
def test_config_errors_name_the_key(override, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        load_config(ROOT / "configs/reach_sac.yaml", [override])


def test_her_needs_learning_to_start_after_the_first_episode():
    with pytest.raises(ConfigError, match="'algorithm.kwargs.learning_starts': with HER it must be at least"):
        load_config(ROOT / "configs/pickplace_her.yaml", ["algorithm.kwargs.learning_starts=100"])


def test_config_errors_fail_fast_on_the_command_line(tmp_path):
    start = time.perf_counter()
    result = run("train.py", "configs/reach_sac.yaml", "--set", "env.n_env=2", "--run-dir", str(tmp_path))
    assert result.returncode == 2 and "unknown config key 'env.n_env'" in result.stderr
    assert "Traceback" not in result.stderr and not list(tmp_path.iterdir())  # nothing was built
    assert time.perf_counter() - start < 120
    malformed = tmp_path / "bad.yaml"
    malformed.write_text("env: [unclosed\n")
    result = run("train.py", str(malformed))
    assert result.returncode == 2 and "not valid YAML" in result.stderr


def test_every_shipped_config_is_valid():
    configs = sorted((ROOT / "configs").glob("*.yaml"))
    assert len(configs) >= 5
    for path in configs:
        assert load_config(path).name == path.stem


def test_eval_errors(tmp_path):
    missing = run("eval.py", str(tmp_path / "nope.zip"))
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    corrupt = tmp_path / "run" / "final" / "model.zip"
    corrupt.parent.mkdir(parents=True)
    corrupt.write_bytes(b"not a zip")
    (tmp_path / "run" / "config.yaml").write_text(yaml.safe_dump({"env": {"id": "MagBot/Reach-v0"}}))
    result = run("eval.py", str(tmp_path / "run"))  # a unit without its manifest: never whole
    assert result.returncode == 2 and "incomplete or damaged" in result.stderr
    result = run("eval.py", str(corrupt))  # the file itself
    assert result.returncode == 2 and "not a Stable-Baselines3 model" in result.stderr
    assert "Traceback" not in result.stderr


def test_eval_rejects_a_checkpoint_of_another_env(tmp_path):
    from stable_baselines3 import SAC

    from magbot_rl.training import make_env

    model = SAC("MlpPolicy", make_env("MagBot/Reach-v0", {}), learning_starts=0, buffer_size=100)
    model.save(tmp_path / "reach.zip")
    result = run("eval.py", str(tmp_path / "reach.zip"), "--env", "MagBot/SingleTrack-v0", "--episodes", "1")
    assert result.returncode == 2 and "was trained with observation space" in result.stderr


def test_wilson_interval():
    low, high = wilson_interval(95, 100)
    assert low == pytest.approx(0.8883, abs=1e-3) and high == pytest.approx(0.9785, abs=1e-3)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0


def test_an_installed_package_trains_the_same_default_config(tmp_path):
    # A regular (non-editable) install, imported from elsewhere, finds the default config and the packaged ones.
    source = tmp_path / "source"  # a copy, so that the build leaves nothing in the checkout
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".git", "runs", "build", "*.egg-info", "__pycache__"))
    built = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                            "--target", str(tmp_path / "site"), str(source)],
                           capture_output=True, text=True, timeout=300)  # fmt: skip
    assert built.returncode == 0, built.stderr[-3000:]
    probe = ("from magbot_rl.config import DEFAULT_CONFIG, load_config; import magbot_rl; "
             "c = load_config(DEFAULT_CONFIG); t = load_config('transport_sac'); "
             "print(magbot_rl.__file__, c.algorithm.name, c.env.id, t.env.id)")  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site")}
    result = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-3000:]
    location, algorithm, env_id, transport = result.stdout.split()
    assert location.startswith(str(tmp_path / "site"))
    assert (algorithm, env_id, transport) == ("PPO", "MagBot/Reach-v0", "MagBot/Transport-v0")
