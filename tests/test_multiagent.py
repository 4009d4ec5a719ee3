"""PettingZoo envs in SB3: the finished-agents wrapper against hand-worked episodes, the SuperSuit vector env
(seeding, slots), and train.py / eval.py on a PettingZoo env end to end (resume, per-agent metrics, config errors)."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo import ParallelEnv

from magbot_rl.config import ConfigError, load_config
from magbot_rl.evaluation import main as evaluate
from magbot_rl.multiagent import FinishedAgentsWait, agent_vec_env, make_parallel_env
from magbot_rl.training import checkpoints, main

ROOT = Path(__file__).resolve().parents[1]


class Countdown(ParallelEnv):
    """Agent ``a<i>`` terminates (successfully) after ``ends[i]`` steps; its observation is the step count."""

    metadata = {"name": "countdown_v0"}

    def __init__(self, ends=(3, 5)) -> None:
        self.ends = ends
        self.possible_agents = [f"a{i}" for i in range(len(ends))]
        self.render_mode = None
        self._observation = gym.spaces.Box(0.0, 10.0, (1,), np.float32)
        self._action = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def observation_space(self, agent):
        return self._observation

    def action_space(self, agent):
        return self._action

    def reset(self, seed=None, options=None):
        self.agents, self.t = list(self.possible_agents), 0
        return {a: np.zeros(1, np.float32) for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions):
        assert sorted(actions) == sorted(self.agents), "an action for an agent that is not live"
        self.t += 1
        done = {a: self.t >= self.ends[self.possible_agents.index(a)] for a in self.agents}
        observations = {a: np.full(1, self.t, np.float32) for a in self.agents}
        infos = {a: {"is_success": done[a], "step": self.t} for a in self.agents}
        rewards = dict.fromkeys(self.agents, 1.0)
        self.agents = [a for a in self.agents if not done[a]]
        return observations, rewards, done, dict.fromkeys(done, False), infos


def test_a_finished_agent_waits_until_the_last_one_is_done():
    env = FinishedAgentsWait(Countdown((3, 5)))
    env.reset(seed=0)
    steps = [env.step({a: np.zeros(1) for a in env.agents}) for _ in range(5)]
    # a0 finished at step 3: afterwards its observation stays 3, its reward is 0, its info the one of step 3.
    for t, (observations, rewards, terminations, truncations, infos) in enumerate(steps, start=1):
        assert observations["a0"][0] == min(t, 3) and observations["a1"][0] == t
        assert rewards == {"a0": 1.0 if t <= 3 else 0.0, "a1": 1.0}
        assert infos["a0"]["step"] == min(t, 3)
        # The episode ends once, at step 5, for both (SuperSuit's black_death_v3 never ends it here).
        assert terminations == {"a0": t == 5, "a1": t == 5} and not any(truncations.values())
    assert steps[-1][4]["a0"]["is_success"] and steps[-1][4]["a1"]["is_success"] and env.agents == []


def test_agent_vec_env_has_a_slot_per_agent_and_copy_and_ends_episodes_together():
    venv = agent_vec_env(lambda: Countdown((2, 4)), n_envs=3)
    assert venv.num_envs == 6
    venv.reset()
    dones = []
    for _ in range(8):
        _, rewards, done, infos = venv.step(np.zeros((6, 1)))
        dones.append(done.copy())
    # Episodes of 4 steps, the same in every copy and slot: done at steps 4 and 8 only.
    assert [bool(d.all()) for d in dones] == [False, False, False, True, False, False, False, True]
    assert not any(d.any() for i, d in enumerate(dones) if i not in (3, 7))
    assert all(info["is_success"] for info in infos) and all("terminal_observation" in info for info in infos)
    venv.close()


def test_agent_vec_env_is_seeded_reproducibly():
    def first_observations(seed):
        venv = agent_vec_env(lambda: make_parallel_env("magbot_movers_v0", {"task": "reach"}), n_envs=2)
        venv.seed(seed)
        observations = venv.reset()
        venv.close()
        return observations

    a, b, c = first_observations(7), first_observations(7), first_observations(8)
    assert a.shape[0] == 6
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[:3], a[3:])  # copy 1 is seeded 8, not 7 again


TINY = ["configs/movers_reach_ppo.yaml", "--set", "total_timesteps=1536", "--set", "eval.every_steps=768",
        "--set", "eval.episodes=2", "--set", "checkpoint_every_steps=768", "--set", "env.n_envs=2", "--set",
        "algorithm.kwargs.n_steps=128", "--set", "algorithm.kwargs.batch_size=384", "--no-progress"]  # fmt: skip


def test_train_resume_and_evaluate_a_pettingzoo_run(tmp_path, capsys):
    assert main([*TINY, "--no-eval", "--run-dir", str(tmp_path)]) == 0
    (run_dir,) = [p.parent for p in tmp_path.rglob("config.yaml")]
    assert [s for s, _ in checkpoints(run_dir)] == [768, 1536]
    # One monitor row per agent and episode: 3 agents, full 100-step Reach episodes never finish in 1536 agent
    # steps of 2 copies (256 env steps each), at most 2 episodes per copy end.
    rows = (run_dir / "monitor/agents.monitor.csv").read_text().splitlines()[2:]
    assert len(rows) % 3 == 0
    assert main(["--resume", str(run_dir), "--set", "total_timesteps=2304", "--no-progress", "--no-eval"]) == 0
    assert "resuming from" in capsys.readouterr().out
    assert [s for s, _ in checkpoints(run_dir)] == [768, 1536, 2304]
    out = tmp_path / "evaluation.json"
    assert evaluate([str(run_dir), "--episodes", "2", "--json", str(out)]) == 0
    metrics = json.loads(out.read_text())
    assert metrics["agents"] == ["mover0", "mover1", "mover2"] and metrics["episodes"] == 2
    assert set(metrics["collisions_per_episode_by_agent"]["mover1"]) >= {"mover_mover", "magbot_movers"}
    assert 0.0 <= metrics["team_success_rate"] <= 1.0


def test_the_scripted_movers_team_evaluates_per_agent(tmp_path):
    out = tmp_path / "expert.json"
    arguments = ["--policy", "scripted", "--env", "magbot_movers_v0", "--env-kwargs", "{task: reach}"]
    assert evaluate([*arguments, "--episodes", "3", "--json", str(out)]) == 0
    metrics = json.loads(out.read_text())
    assert metrics["team_success_rate"] == 1.0 and metrics["success_rate_by_agent"]["mover2"] == 1.0
    # Throughput from the episodes' own lengths: 3 tasks (the three movers share one) over 3 episodes' time.
    assert metrics["tasks_per_hour"] == pytest.approx(3600 * 3 / metrics["simulated_time_s"])


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("policies={a: [mover0, mover1, mover2], b: []}", "expected a non-empty list of agent names"),
        ("policies={a: [mover0, mover1], b: [mover2]}", "separate policies for groups of agents are not built yet"),
        ("policies={a: [mover0, mover1, mover7]}", "unknown agents ['mover7']"),
        ("policies={a: [mover0, mover1, mover1]}", "given twice: ['mover1']"),
        ("policies={a: [mover0, mover1]}", "missing: ['mover2']"),
        ("env.kwargs.task=juggle", "env.kwargs' of magbot_movers_v0"),
        ("algorithm.her={}", "no goal-conditioned observations for HER"),
    ],
)
def test_bad_multiagent_configs_fail_in_one_line(override, message):
    with pytest.raises(ConfigError) as error:
        load_config(ROOT / "configs/movers_reach_ppo.yaml", [override])
    assert message in str(error.value) and "\n" not in str(error.value)


def test_policies_belong_to_pettingzoo_envs_only():
    with pytest.raises(ConfigError, match="'policies' is for the PettingZoo envs"):
        load_config(ROOT / "configs/reach_ppo.yaml", ["policies={a: [x]}"])
