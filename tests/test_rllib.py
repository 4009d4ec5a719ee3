"""The Ray RLlib engine (magbot_rl/rllib.py, configs/*_rllib.yaml): config checks, a smoke training of PPO on Reach
with a remote env runner, its checkpoints and their evaluation through eval.py's code path. The tests that need Ray
skip where the rllib extra is not installed (pip install -e ".[rllib]")."""

import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest

from magbot_rl.config import ConfigError, load_config

ROOT = Path(__file__).resolve().parent.parent
SKIP_REASON = 'the rllib extra is not installed (pip install -e ".[rllib]")'


@pytest.fixture(scope="module")
def ray_session():
    pytest.importorskip("ray.rllib", reason=SKIP_REASON)
    import ray

    before = os.environ.get("RAY_worker_niceness")
    os.environ["RAY_worker_niceness"] = "0"  # as train.py's own local Ray: env runners that keep up on a busy machine
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield
    ray.shutdown()
    if before is None:
        os.environ.pop("RAY_worker_niceness")
    else:
        os.environ["RAY_worker_niceness"] = before


@pytest.mark.parametrize(
    "override, message",
    [
        ("runners.num_env_runner=2", "unknown config key 'runners.num_env_runner'; allowed keys in 'runners': ["),
        ("engine=torch", "config key 'engine': 'torch' is not allowed; allowed: ['sb3', 'rllib']"),
        ("algorithm.name=TQC", "config key 'algorithm.name': 'TQC' is not allowed; allowed: ['PPO', 'SAC']"),
        ("algorithm.training.gamma=1.5", "config key 'algorithm.training.gamma': must be"),
        ("algorithm.model.fcnet_hiddens=[64, 0]", "must be a list of layer sizes"),
        ("env.kwargs.action_mode=bogus", "config key 'env.kwargs.action_mode'"),
        ("ray.num_cpus=0", "config key 'ray.num_cpus': must be"),
    ],
)
def test_rllib_config_errors_name_the_key(override, message):
    with pytest.raises(ConfigError) as error:
        load_config(ROOT / "configs/reach_ppo_rllib.yaml", [override])
    assert message in str(error.value)


def test_rllib_training_keys_come_from_rllib():
    pytest.importorskip("ray.rllib", reason=SKIP_REASON)
    with pytest.raises(ConfigError, match=r"unknown config key 'algorithm.training.learning_rate'; allowed for PPO: "
                                          r"\[.*'lambda_', 'lr',"):  # fmt: skip
        load_config(ROOT / "configs/reach_ppo_rllib.yaml", ["algorithm.training.learning_rate=0.001"])
    assert load_config("reach_sac_rllib").algorithm.training["actor_lr"] == 0.0003
    with pytest.raises(
        ConfigError, match=r"'algorithm.training': RLlib refuses it: `minibatch_size` \(2048\) must be <="
    ):
        load_config(ROOT / "configs/reach_ppo_rllib.yaml", ["algorithm.training.minibatch_size=2048"])


def test_module_state_reader_refuses_anything_but_arrays(tmp_path):
    from magbot_rl.rllib import read_module_state

    good = tmp_path / "good.pkl"
    good.write_bytes(pickle.dumps({"w": np.arange(3.0, dtype=np.float32)}))
    np.testing.assert_array_equal(read_module_state(good)["w"], [0, 1, 2])
    marker = tmp_path / "ran"
    bad = tmp_path / "bad.pkl"
    bad.write_bytes(b"cos\nsystem\n(S'touch " + str(marker).encode() + b"'\ntR.")  # os.system("touch ...")
    with pytest.raises(ValueError, match="is not a NumPy array: refused"):
        read_module_state(bad)
    assert not marker.exists()


def test_ppo_on_reach_trains_checkpoints_and_evaluates(ray_session, tmp_path, capsys):
    """A few hundred steps of PPO with one remote env runner (a Ray worker that never imported envs), checkpointed
    twice; eval.py evaluates the newest whole checkpoint deterministically, and the policy it rebuilds acts as
    RLlib's own restored module does."""
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.rl_module.rl_module import RLModule

    from magbot_rl import rllib
    from magbot_rl.evaluation import main as evaluate
    from magbot_rl.training import checkpoints, train

    overrides = ["total_timesteps=256", "checkpoint_every_steps=128", "runners.num_env_runners=1",
                 "runners.num_envs_per_env_runner=1", "algorithm.training.train_batch_size_per_learner=128",
                 "algorithm.training.minibatch_size=64", "algorithm.training.num_epochs=1",
                 "algorithm.model.fcnet_hiddens=[32, 32]"]  # fmt: skip
    config = load_config(ROOT / "configs/reach_ppo_rllib.yaml", overrides)
    run_dir, finished = train(config, tmp_path, progress_bar=False)
    assert finished
    assert [steps for steps, _ in checkpoints(run_dir)] == [128, 256]
    assert "iteration 2: 256/256 steps" in capsys.readouterr().out
    progress = (run_dir / rllib.PROGRESS_FILE).read_text().splitlines()
    assert progress[0].startswith("iteration,env_steps") and len(progress) == 3

    report = tmp_path / "eval.json"
    assert evaluate([str(run_dir), "--episodes", "2", "--json", str(report)]) == 0
    metrics = json.loads(report.read_text())
    assert metrics["episodes"] == 2 and metrics["deterministic"] and metrics["policy"].endswith("256_steps")
    assert metrics["episode_length_mean"] == 100  # Reach's time limit: an untrained policy does not succeed

    import gymnasium as gym

    env = gym.make("envs:MagBot/Reach-v0", action_mode="gripper")
    unit = run_dir / "checkpoints" / "256_steps"
    policy = rllib.load_policy(unit, config, env.observation_space, env.action_space, deterministic=True)
    observations = np.stack([env.reset(seed=seed)[0] for seed in range(4)])
    ours = policy(observations)
    np.testing.assert_array_equal(ours, policy(observations))  # deterministic
    module_dir = unit / rllib.CHECKPOINT_DIR / "learner_group" / "learner" / "rl_module" / rllib.POLICY
    reference = RLModule.from_checkpoint(module_dir)  # RLlib's own loading (which unpickles the module's class)
    with torch.no_grad():
        logits = reference.forward_inference({Columns.OBS: torch.as_tensor(observations)})[Columns.ACTION_DIST_INPUTS]
    mean = reference.get_inference_action_dist_cls().from_logits(logits).to_deterministic().sample().numpy()
    np.testing.assert_allclose(ours, np.clip(mean, -1, 1), atol=1e-6)

    # train.py --resume goes on from the newest checkpoint and its step count.
    from magbot_rl.training import main as train_main

    assert train_main(["--resume", str(run_dir), "--set", "total_timesteps=384", "--no-eval", "--no-progress"]) == 0
    assert [steps for steps, _ in checkpoints(run_dir)] == [128, 256, 384]
    out = capsys.readouterr().out
    assert "resuming from" in out and "iteration 3: 384/384 steps" in out
    assert len((run_dir / rllib.PROGRESS_FILE).read_text().splitlines()) == 4

    # A damaged newest checkpoint is skipped: eval.py takes the one before it.
    state = run_dir / "checkpoints" / "384_steps" / module_dir.relative_to(unit) / "module_state.pkl"
    state.write_bytes(state.read_bytes()[:-8])
    assert evaluate([str(run_dir), "--episodes", "1", "--json", str(report)]) == 0
    assert json.loads(report.read_text())["policy"].endswith("256_steps")
    assert "skipping checkpoint" in capsys.readouterr().err

    # Sampled actions follow --seed: the same episodes twice.
    returns = []
    for _ in range(2):
        assert evaluate([str(run_dir), "--episodes", "2", "--stochastic", "--json", str(report)]) == 0
        returns.append(json.loads(report.read_text())["return_mean"])
    assert returns[0] == returns[1]

    # A mistyped checkpoint is refused, not taken for the newest.
    assert evaluate([str(run_dir / "checkpoints" / "129_steps"), "--episodes", "1"]) != 0
    assert f"checkpoint '{run_dir / 'checkpoints' / '129_steps'}' does not exist" in capsys.readouterr().err

    # Resuming from an older checkpoint sets the newer ones aside and trains its later iterations again.
    older = run_dir / "checkpoints" / "128_steps"
    assert train_main(["--resume", str(older), "--set", "total_timesteps=256", "--no-eval", "--no-progress"]) == 0
    assert [steps for steps, _ in checkpoints(run_dir)] == [128, 256]
    assert sorted(p.name.split("-")[0] for p in (run_dir / "checkpoints" / "superseded").iterdir()) == [
        "256_steps", "384_steps"]  # fmt: skip
    lines = (run_dir / rllib.PROGRESS_FILE).read_text().splitlines()
    assert [line.split(",")[:2] for line in lines[1:]] == [["1", "128"], ["2", "256"]]
    superseded = next((run_dir / "checkpoints" / "superseded").iterdir())  # not the run's: refused, not replaced
    assert evaluate([str(superseded), "--episodes", "1"]) != 0
    assert "is neither the run folder" in capsys.readouterr().err


def test_ppo_on_the_movers_pettingzoo_env(ray_session, tmp_path):
    """One PPO policy shared by the three mover agents through RLlib's ParallelPettingZooEnv, evaluated per agent."""
    from magbot_rl.evaluation import main as evaluate
    from magbot_rl.training import train

    overrides = ["total_timesteps=128", "runners.num_env_runners=0",
                 "algorithm.training.train_batch_size_per_learner=128", "algorithm.training.minibatch_size=64",
                 "algorithm.training.num_epochs=1", "algorithm.model.fcnet_hiddens=[16]"]  # fmt: skip
    run_dir, finished = train(load_config("movers_reach_ppo_rllib", overrides), tmp_path, progress_bar=False)
    assert finished
    report = tmp_path / "eval.json"
    assert evaluate([str(run_dir), "--episodes", "1", "--json", str(report)]) == 0
    metrics = json.loads(report.read_text())
    assert metrics["agents"] == ["mover0", "mover1", "mover2"] and metrics["episodes"] == 1


@pytest.mark.parametrize("buffer", ["EpisodeReplayBuffer", None])
def test_sac_on_the_movers_pettingzoo_env_learns_from_its_multi_agent_episodes(ray_session, tmp_path, buffer):
    """SAC on a PettingZoo env with the single-agent configs' replay buffer, or RLlib's default one: RLlib's
    single-agent episode buffers cannot hold multi-agent episodes (they failed at the first update), so the engine
    takes their multi-agent counterparts. Trains past the start of learning and evaluates per agent."""
    from magbot_rl.evaluation import main as evaluate
    from magbot_rl.rllib import algorithm_config
    from magbot_rl.training import train

    overrides = ["env.id=magbot_movers_v0", "env.kwargs={task: reach}", "total_timesteps=48",
                 "algorithm.training.num_steps_sampled_before_learning_starts=16",
                 "algorithm.training.train_batch_size_per_learner=8", "algorithm.model.fcnet_hiddens=[8]",
                 "checkpoint_every_steps=0"]  # fmt: skip
    import yaml

    data = yaml.safe_load((ROOT / "configs/reach_sac_rllib.yaml").read_text())
    if buffer is None:
        del data["algorithm"]["training"]["replay_buffer_config"]
    (tmp_path / "sac.yaml").write_text(yaml.safe_dump(data))
    config = load_config(tmp_path / "sac.yaml", overrides)
    expected = "MultiAgentEpisodeReplayBuffer" if buffer else "MultiAgentPrioritizedEpisodeReplayBuffer"
    assert algorithm_config(config).replay_buffer_config["type"] == expected
    run_dir, finished = train(config, tmp_path, progress_bar=False)
    assert finished
    report = tmp_path / "eval.json"
    assert evaluate([str(run_dir), "--episodes", "1", "--json", str(report)]) == 0
    assert json.loads(report.read_text())["agents"] == ["mover0", "mover1", "mover2"]


def test_a_run_that_needs_more_than_the_local_ray_has_is_refused_before_it_waits(ray_session):
    """Ray waits silently for CPUs it does not have: 4 env runners on the 2 CPUs of this Ray (the fixture's) are
    refused with one line naming the keys; the reservations counted by hand."""
    from magbot_rl.rllib import _check_resources, resources_needed
    from magbot_rl.training import RunError

    config = load_config("reach_ppo_rllib", ["runners.num_env_runners=4", "runners.num_learners=1"])
    assert resources_needed(config) == {"CPU": 4 * 1 + 1, "GPU": 0}
    with pytest.raises(RunError, match=r"5 CPUs reserved, 2 in Ray\): lower runners.num_env_runners 4 x "):
        _check_resources(config, local=True)
    _check_resources(load_config("reach_ppo_rllib", ["runners.num_env_runners=2"]), local=True)  # fits: no error


def test_an_address_where_no_ray_answers_is_refused_at_once():
    """Ray retries an unreachable cluster for minutes; the engine tries the port first (a port just freed here:
    nothing listens there)."""
    import socket

    from magbot_rl.rllib import _require_reachable
    from magbot_rl.training import RunError

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    hints = {
        f"127.0.0.1:{port}": f"start its head there \\(ray start --head --port {port}\\)",
        f"localhost:{port}": "start its head there",
        f"ray://127.0.0.1:{port}": r"is Ray.s client server running there\? \(ray start --head starts one",
    }
    for address, hint in hints.items():
        with pytest.raises(RunError, match=rf"cannot reach Ray at '{address}' \(.*\): {hint}"):
            _require_reachable(address)
    for address in ("auto", "::1", f"http://127.0.0.1:{port}"):  # left to Ray
        _require_reachable(address)


def test_train_py_refuses_a_ray_that_cannot_run_the_job_before_it_makes_a_run_folder(tmp_path):
    """End to end, in a process of its own (no Ray in it yet): a cluster address where nothing listens, and a local
    Ray of 2 CPUs for 4 env runners, each refused with one line and exit code 2; neither leaves a run folder."""
    pytest.importorskip("ray.rllib", reason=SKIP_REASON)
    import socket
    import subprocess
    import sys

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    cases = [
        (f"ray.address=127.0.0.1:{port}", f"cannot reach Ray at '127.0.0.1:{port}'"),
        ("runners.num_env_runners=4", "the run needs more than this machine's Ray has (4 CPUs reserved, 2 in"),
    ]
    for override, message in cases:
        done = subprocess.run(
            [sys.executable, str(ROOT / "train.py"), "reach_ppo_rllib", "--set", override, "--set", "ray.num_cpus=2",
             "--no-eval", "--run-dir", str(tmp_path / "runs")],
            capture_output=True, text=True, timeout=180, env={**os.environ, "RAY_ADDRESS": ""},
        )  # fmt: skip
        assert done.returncode == 2 and f"error: {message}" in done.stderr, done.stderr[-2000:]
        assert not (tmp_path / "runs").exists()
