"""Expert demonstrations (magbot_rl/demos.py): a recorded Minari dataset holds what the env really produced (checked
against a plain replay of the expert), HER's relabelling of pre-filled transitions gives back the env's rewards,
behaviour cloning fits the labels, and train.py uses a dataset (pre-fill, cloning, DAgger) or refuses one that does
not fit before it makes a run folder."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import HerReplayBuffer

from magbot_rl import demos
from magbot_rl.config import ConfigError, config_from_dict, load_config
from magbot_rl.experts import expert_for
from magbot_rl.training import build_model, build_vec_env, main, make_env

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def reach_demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "reach-test-v0"
    summary = demos.record("MagBot/Reach-v0", path, episodes=4, seed=7, progress=False)
    return path, summary


@pytest.fixture(scope="module")
def pickplace_demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "pickplace-test-v0"
    demos.record("MagBot/PickPlace-v0", path, episodes=1, seed=3, progress=False)
    return path


def _expert_replay(env_id, seeds, noise_std=0.0, noise_seed=None):
    """The expert run by hand, without Minari: observations, executed actions, rewards per step."""
    env = make_env(env_id, {})
    expert, rng = expert_for(env), np.random.default_rng(noise_seed)
    observations, actions, rewards = [], [], []
    for seed in seeds:
        observation, _ = env.reset(seed=seed)
        expert.reset()
        done = False
        while not done:
            action = np.asarray(expert(observation), dtype=np.float32)
            if noise_std:
                action = np.clip(action + rng.normal(0.0, noise_std, action.shape), -1, 1).astype(np.float32)
            observations.append(observation)
            actions.append(action)
            observation, reward, terminated, truncated, _ = env.step(action)
            rewards.append(reward)
            done = terminated or truncated
    return np.array(observations), np.array(actions), np.array(rewards)


def test_a_recorded_dataset_holds_what_the_expert_did(reach_demos):
    path, summary = reach_demos
    data = demos.load(path)
    observations, actions, rewards = _expert_replay("MagBot/Reach-v0", range(7, 11))
    assert summary["episodes"] == data.episodes == 4 and summary["steps"] == len(data) == len(actions)
    assert data.successes == 4 == summary["successes"]  # the Reach expert always arrives
    np.testing.assert_array_equal(data.observations, observations)
    np.testing.assert_array_equal(data.actions, actions)
    np.testing.assert_array_equal(data.labels, actions)  # no noise: the label is the executed action
    np.testing.assert_allclose(data.rewards, rewards)
    # Each episode ends exactly once, where its last transition is, and a transition's next observation is the
    # following transition's observation inside an episode.
    ends = np.flatnonzero(data.terminated | data.truncated)
    assert len(ends) == 4 and ends[-1] == len(data) - 1
    inside = np.setdiff1d(np.arange(len(data) - 1), ends)
    np.testing.assert_array_equal(data.next_observations[inside], data.observations[inside + 1])


def test_noise_changes_the_executed_action_and_never_the_label(tmp_path):
    path = tmp_path / "reach-noisy-v0"
    demos.record("MagBot/Reach-v0", path, episodes=2, seed=0, noise_std=0.2, progress=False)
    data = demos.load(path)
    assert np.abs(data.actions - data.labels).max() > 0.05
    # Replay the executed actions in a fresh env: at every state the expert asks for what the label says.
    env = make_env("MagBot/Reach-v0", {})
    expert, row = expert_for(env), 0
    for seed in (0, 1):
        observation, _ = env.reset(seed=seed)
        expert.reset()
        done = False
        while not done:
            np.testing.assert_array_equal(data.observations[row], observation)
            np.testing.assert_allclose(data.labels[row], expert(observation), atol=1e-6)
            observation, _, terminated, truncated, _ = env.step(data.actions[row])
            done, row = terminated or truncated, row + 1
    assert row == len(data)


def test_prefilled_her_transitions_relabel_to_the_env_rewards(pickplace_demos, monkeypatch):
    config = load_config("pickplace_her")
    venv = build_vec_env(config, seed=0, monitor_dir=None, n_envs=1)
    model = build_model(config, venv, Path("/tmp/unused-tb"))
    data = demos.load(pickplace_demos, venv.envs[0])
    assert demos.prefill(model, data) == len(data) and model.replay_buffer.size() == len(data)
    assert isinstance(model.replay_buffer, HerReplayBuffer)
    # HER's own reward path, with each goal "relabelled" to the one it had, must give the rewards the env returned
    # when the expert was recorded (pick-and-place terms: reach, collisions, ... are in the infos only).
    buffer = model.replay_buffer
    monkeypatch.setattr(buffer, "_sample_goals", lambda b, e: buffer.observations["desired_goal"][b, e])
    n = buffer.size()
    relabelled = buffer._get_virtual_samples(np.arange(n), np.zeros(n, dtype=int)).rewards.numpy().ravel()
    assert np.ptp(data.rewards) > 0.5
    np.testing.assert_allclose(relabelled, data.rewards, atol=1e-5)
    assert buffer.sample(32).rewards.isfinite().all()


def test_behaviour_cloning_fits_the_labels(reach_demos):
    path, _ = reach_demos
    config = load_config("reach_sac")
    venv = build_vec_env(config, seed=0, monitor_dir=None, n_envs=1)
    model = build_model(config, venv, Path("/tmp/unused-tb"))
    data = demos.load(path, venv.envs[0])
    error = lambda: float(np.mean((model.predict(data.observations, deterministic=True)[0] - data.labels) ** 2))  # noqa: E731
    before = error()
    losses = demos.behaviour_clone(model, data.observations, data.labels, 200, 64, 1e-3, progress=False)
    after = error()  # measured through SB3's own predict, not the training loss
    assert len(losses) == 200 and after < 0.1 * before and after < 0.01
    assert after == pytest.approx(losses[-1], rel=0.5, abs=2e-3)


def test_a_short_training_run_uses_demonstrations(reach_demos, tmp_path):
    path, _ = reach_demos
    args = ["reach_sac", "--run-dir", str(tmp_path), "--no-progress", "--no-eval",
            "--set", "total_timesteps=200", "--set", "algorithm.kwargs.learning_starts=100",
            "--set", "eval.every_steps=100", "--set", "eval.episodes=2", "--set", "checkpoint_every_steps=0",
            "--set", f"demos={{path: {path}, bc_epochs: 5, dagger_rounds: 1, dagger_episodes: 2, "
            "dagger_epochs: 2}"]  # fmt: skip
    assert main(args) == 0
    (run,) = (tmp_path / "reach_sac").iterdir()
    used = json.loads((run / "demos.json").read_text())
    data = demos.load(path)
    assert used["transitions"] == used["prefilled"] == len(data) and len(used["bc_losses"]) == 5
    assert used["dagger"][0]["episodes"] == 2 and used["dagger"][0]["steps"] > 0
    with np.load(run / "eval" / "evaluations.npz") as history:
        assert history["timesteps"][0] == 0  # the cloned policy is evaluated before RL starts
    assert (run / "best" / "model.zip").is_file() and (run / "final" / "model.zip").is_file()


def test_a_run_of_no_rl_steps_is_the_cloned_policy(tmp_path):
    path = tmp_path / "reach-forty-v0"
    demos.record("MagBot/Reach-v0", path, episodes=40, seed=100, progress=False)
    tmp_path = tmp_path / "runs"
    args = ["reach_ppo_demos", "--run-dir", str(tmp_path), "--no-progress", "--no-eval", "--set", "total_timesteps=0",
            "--set", "eval.episodes=3", "--set", f"demos={{path: {path}, prefill: false, bc_epochs: 500}}"]  # fmt: skip
    assert main(args) == 0
    (run,) = (tmp_path / "reach_ppo_demos").iterdir()
    with np.load(run / "eval" / "evaluations.npz") as history:
        assert history["timesteps"].tolist() == [0]
        successes = history["successes"]
    assert successes.mean() == 1.0  # 40 demonstrations of heading for the target are enough for Reach
    assert (run / "final" / "model.zip").is_file() and (run / "best" / "model.zip").is_file()
    with pytest.raises(ConfigError, match="0 trains nothing"):
        config_from_dict({"total_timesteps": 0})


def test_a_dataset_of_another_env_is_refused_before_a_run_folder_exists(reach_demos, tmp_path):
    path, _ = reach_demos
    command = [sys.executable, str(ROOT / "train.py"), "reach_sac", "--run-dir", str(tmp_path), "--no-progress",
               "--set", f"demos={{path: {path}}}", "--set", "env.kwargs={yaw_torque_nm: 0.5}"]  # fmt: skip
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and "record demonstrations on the run's env" in result.stderr
    assert result.stderr.count("\n") == 1 and not any(tmp_path.iterdir())
    missing = tmp_path / "nowhere-v0"
    command[command.index(f"demos={{path: {path}}}")] = f"demos={{path: {missing}}}"
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and "no demonstration dataset" in result.stderr and not any(tmp_path.iterdir())


def test_a_run_resumed_before_its_first_checkpoint_uses_its_demonstrations_again(reach_demos, tmp_path):
    path, _ = reach_demos
    args = ["reach_sac", "--run-dir", str(tmp_path), "--no-progress", "--no-eval", "--set", "total_timesteps=0",
            "--set", "eval.episodes=1", "--set", f"demos={{path: {path}, prefill: false, bc_epochs: 3}}"]  # fmt: skip
    assert main(args) == 0
    (run,) = (tmp_path / "reach_sac").iterdir()
    shutil.rmtree(run / "checkpoints")  # as if killed while cloning
    (run / "demos.json").unlink()
    assert main(["--resume", str(run), "--no-progress", "--no-eval"]) == 0
    assert len(json.loads((run / "demos.json").read_text())["bc_losses"]) == 3


def test_demonstrations_too_many_for_the_buffer_are_refused_before_a_run_folder(reach_demos, tmp_path):
    path, _ = reach_demos
    args = ["reach_sac", "--run-dir", str(tmp_path), "--no-progress", "--set", f"demos={{path: {path}}}",
            "--set", "algorithm.kwargs.buffer_size=10"]  # fmt: skip
    assert main(args) == 2 and not any(tmp_path.iterdir())


def test_loading_checks_what_it_is_given(reach_demos, tmp_path):
    path, _ = reach_demos
    with pytest.raises(demos.DemoError, match="holds 4"):
        demos.load(path, episodes=5)
    assert demos.load(path, episodes=2).episodes == 2
    with pytest.raises(demos.DemoError, match="observation_space"):
        demos.load(path, gym.vector.SyncVectorEnv([lambda: make_env("MagBot/Transport-v0", {})]))


def test_recording_refuses_what_would_go_wrong(reach_demos, tmp_path):
    path, _ = reach_demos
    with pytest.raises(demos.DemoError, match="never overwritten"):
        demos.record("MagBot/Reach-v0", path, episodes=1, progress=False)
    with pytest.raises(demos.DemoError, match="<name>-v<version>"):
        demos.record("MagBot/Reach-v0", tmp_path / "no_version", episodes=1, progress=False)
    with pytest.raises(demos.DemoError, match="eval.py evaluates on 1000000"):
        demos.record("MagBot/Reach-v0", tmp_path / "late-v0", episodes=2, seed=999_999, progress=False)
    for noise in (-0.1, float("nan")):
        with pytest.raises(demos.DemoError, match="noise_std"):
            demos.record("MagBot/Reach-v0", tmp_path / "noisy-v0", episodes=1, noise_std=noise, progress=False)
    assert not list(tmp_path.iterdir())


def test_the_command_line_records_and_shows(tmp_path):
    out = tmp_path / "reach-cli-v0"
    base = [sys.executable, "-m", "magbot_rl.demos"]
    record = base + ["record", "--env", "MagBot/Reach-v0", "--episodes", "2", "--out", str(out), "--no-progress"]
    result = subprocess.run(record, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "2 episodes (2 successful)" in result.stdout
    shown = subprocess.run(base + ["show", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert shown.returncode == 0 and "2 episodes" in shown.stdout
    record = base + ["record", "--env", "MagBot/Reach-v0", "--env-kwargs", "[1, 2]", "--out", str(tmp_path / "x-v0")]
    bad = subprocess.run(record, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "YAML mapping" in bad.stderr


@pytest.mark.parametrize(
    "demos_section, message",
    [
        ({"bc_epochs": 3}, "'demos.path' is missing"),
        ({"path": "d", "prefill": False}, "go unused"),
        ({"path": "d", "episodes": 0}, "demos.episodes"),
        ({"path": "d", "dagger_rounds": 2}, "DAgger continues a behaviour cloning"),
        ({"path": "d", "unknown": 1}, "unknown config key 'demos.unknown'"),
    ],
)
def test_malformed_demos_sections_are_refused(demos_section, message):
    with pytest.raises(ConfigError, match=message):
        config_from_dict({"env": {"id": "MagBot/Reach-v0"}, "demos": demos_section})


def test_demos_must_fit_the_algorithm():
    with pytest.raises(ConfigError, match="PPO has no replay buffer"):
        config_from_dict({"algorithm": {"name": "PPO"}, "demos": {"path": "d"}})
    her = {"name": "TQC", "her": {}, "kwargs": {"learning_starts": 250}}
    with pytest.raises(ConfigError, match="env.n_envs must be 1"):
        config_from_dict({"env": {"id": "MagBot/PickPlace-v0", "n_envs": 2}, "algorithm": her, "demos": {"path": "d"}})
    with pytest.raises(ConfigError, match="would reach eval.py's"):
        config_from_dict({"seed": 499_999, "demos": {"path": "d", "bc_epochs": 1, "dagger_rounds": 1}})
    with pytest.raises(ConfigError, match="PettingZoo"):
        config_from_dict({"env": {"id": "magbot_movers_v0"}, "demos": {"path": "d"}})


def test_the_committed_pickplace_clone_evaluates_and_places_the_cube(tmp_path):
    # The README's pickplace_demos row (97 of 100 on these seeds) from the committed files, cubic actions and all.
    report = tmp_path / "pickplace.json"
    command = [sys.executable, str(ROOT / "eval.py"), str(ROOT / "docs/results/pickplace_demos"), "--episodes", "10",
               "--json", str(report)]  # fmt: skip
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    metrics = json.loads(report.read_text())
    assert metrics["env_kwargs"]["action_curve"] == "cubic" and metrics["success_rate"] >= 0.8
