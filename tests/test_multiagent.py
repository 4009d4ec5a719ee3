"""PettingZoo envs in SB3: the finished-agents wrapper against hand-worked episodes, the SuperSuit vector env
(seeding, slots), and train.py / eval.py on a PettingZoo env end to end (resume, per-agent metrics, config errors)."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo import ParallelEnv
from stable_baselines3.common.vec_env import VecNormalize

from magbot_rl.config import ConfigError, load_config
from magbot_rl.evaluation import TeamEpisode, run_agent_episodes, shared_policy, summarize_agents
from magbot_rl.evaluation import main as evaluate
from magbot_rl.multiagent import FinishedAgentsWait, agent_vec_env, make_parallel_env
from magbot_rl.training import checkpoints, main

ROOT = Path(__file__).resolve().parents[1]


class Countdown(ParallelEnv):
    """Agent ``a<i>`` finishes after ``ends[i]`` steps, successfully (terminated) unless it is in ``truncate``;
    its observation is the step count, its reward 1 a step."""

    metadata = {"name": "countdown_v0"}

    def __init__(self, ends=(3, 5), truncate=()) -> None:
        self.ends, self.truncate = ends, truncate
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
        return {a: np.zeros(1, np.float32) for a in self.agents}, {a: {"is_success": False} for a in self.agents}

    def step(self, actions):
        assert sorted(actions) == sorted(self.agents), "an action for an agent that is not live"
        self.t += 1
        done = {a: self.t >= self.ends[self.possible_agents.index(a)] for a in self.agents}
        terminated = {a: done[a] and a not in self.truncate for a in self.agents}
        truncated = {a: done[a] and a in self.truncate for a in self.agents}
        observations = {a: np.full(1, self.t, np.float32) for a in self.agents}
        infos = {a: {"is_success": terminated[a], "step": self.t} for a in self.agents}
        rewards = dict.fromkeys(self.agents, 1.0)
        self.agents = [a for a in self.agents if not done[a]]
        return observations, rewards, terminated, truncated, infos


def test_a_finished_agent_waits_until_the_last_one_is_done():
    env = FinishedAgentsWait(Countdown((3, 5), truncate=("a0",)))
    env.reset(seed=0)
    steps = [env.step({a: np.zeros(1) for a in env.agents}) for _ in range(5)]
    # a0 was truncated at step 3: afterwards its observation stays 3, its reward is 0 and its info says it waits.
    for t, (observations, rewards, terminations, truncations, infos) in enumerate(steps, start=1):
        assert observations["a0"][0] == min(t, 3) and observations["a1"][0] == t
        assert rewards == {"a0": 1.0 if t <= 3 else 0.0, "a1": 1.0}
        assert infos["a0"].get("step") == (t if t <= 3 else None) and infos["a0"].get("waiting", False) == (t > 3)
        # The episode ends once, at step 5, for both (SuperSuit's black_death_v3 never ends it here), each with
        # its own outcome: a0 truncated, a1 terminated.
        assert terminations == {"a0": False, "a1": t == 5} and truncations == {"a0": t == 5, "a1": False}
    assert steps[-1][4]["a0"] == {"waiting": True, "is_success": False} and steps[-1][4]["a1"]["is_success"]
    assert env.agents == []


def test_agent_vec_env_gives_sb3_its_dones_truncations_and_normalisation():
    venv = agent_vec_env(lambda: Countdown((2, 4), truncate=("a1",)), n_envs=3)
    assert venv.num_envs == 6
    venv.reset()
    dones = []
    for _ in range(8):
        _, rewards, done, infos = venv.step(np.zeros((6, 1)))
        dones.append(done.copy())
    # Episodes of 4 steps, the same in every copy and slot: done at steps 4 and 8 only, as bools.
    assert all(d.dtype == bool for d in dones)
    assert [bool(d.all()) for d in dones] == [False, False, False, True, False, False, False, True]
    assert not any(d.any() for i, d in enumerate(dones) if i not in (3, 7))
    # a0 (slots 0, 2, 4) terminated: a real end; a1 (slots 1, 3, 5) was truncated: SB3 bootstraps there.
    assert [info["TimeLimit.truncated"] for info in infos] == [False, True] * 3
    # The successes of the episode's end, not the next episode's reset info (is_success False) over them.
    assert [info["is_success"] for info in infos] == [True, False] * 3
    assert all("terminal_observation" in info for info in infos)
    # Reward normalisation keeps a running return per slot and must restart every slot's at its episode's end
    # (SuperSuit's uint8 dones made SB3 index with them: slot 0 zeroed every step, the others never).
    normalised = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=0.5)
    normalised.reset()
    for _ in range(4):
        normalised.step(np.zeros((6, 1)))
    np.testing.assert_array_equal(normalised.returns, np.zeros(6))
    normalised.step(np.zeros((6, 1)))
    np.testing.assert_allclose(normalised.returns, np.ones(6))  # one reward of 1 since the reset, every slot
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
    # One monitor row per agent and episode. 1536 agent steps are 256 steps of each of 2 copies: Reach's random
    # early policy rarely reaches its target in 100 steps, so 2 episodes of each copy end: 12 rows, 3 an episode.
    monitor = run_dir / "monitor/agents.monitor.csv"
    rows = monitor.read_text().splitlines()[2:]
    assert len(rows) >= 6 and len(rows) % 3 == 0
    at_checkpoint = rows  # the 1536-step checkpoint is the run's end: nothing after it to cut
    assert main(["--resume", str(run_dir), "--set", "total_timesteps=2304", "--no-progress", "--no-eval"]) == 0
    assert "resuming from" in capsys.readouterr().out
    assert [s for s, _ in checkpoints(run_dir)] == [768, 1536, 2304]
    resumed = monitor.read_text().splitlines()[2:]
    assert resumed[: len(at_checkpoint)] == at_checkpoint and len(resumed) > len(at_checkpoint)  # kept, then more
    out = tmp_path / "evaluation.json"
    assert evaluate([str(run_dir), "--episodes", "2", "--json", str(out)]) == 0
    metrics = json.loads(out.read_text())
    assert metrics["agents"] == ["mover0", "mover1", "mover2"] and metrics["episodes"] == 2
    # Both episodes ran their 100 steps or ended at a success: 4 s of simulated time each at most.
    assert 0 < metrics["simulated_time_s"] <= 8.0 + 1e-9


class Scripted(ParallelEnv):
    """Two agents whose infos are written out here: a0 succeeds at step 2 with one collision of its own, a1 at
    step 3; ``team_collisions`` (as the movers env gives) report a MagBot-body collision at step 3 that no agent's
    own kinds name."""

    metadata = {"name": "scripted_v0"}
    possible_agents = ["a0", "a1"]

    class _Sim:
        control_period_s = 0.04

    def __init__(self) -> None:
        self.sim = self._Sim()

    def reset(self, seed=None, options=None):
        self.agents, self.t = list(self.possible_agents), 0
        return {a: np.zeros(1) for a in self.agents}, {}

    def step(self, actions):
        assert sorted(actions) == sorted(self.agents)
        self.t += 1
        own = {"a0": {"mover_mover": int(self.t == 2)}, "a1": {"mover_mover": 0}}
        team = {"magbot_objects": int(self.t == 3)}
        infos = {a: {"is_success": self.t == 2 + int(a == "a1"), "collisions": own[a], "team_collisions": team}
                 for a in self.agents}  # fmt: skip
        done = {a: infos[a]["is_success"] for a in self.agents}
        rewards = {a: 1.0 for a in self.agents}
        observations = {a: np.full(1, self.t) for a in self.agents}
        self.agents = [a for a in self.agents if not done[a]]
        return observations, rewards, done, dict.fromkeys(done, False), infos


def test_agent_episodes_count_each_agent_and_any_collision():
    env = Scripted()
    (record,) = run_agent_episodes(env, lambda observations: {a: np.zeros(1) for a in env.agents}, 1, seed=0)
    assert record.success == {"a0": True, "a1": True} and record.length == 3
    assert record.return_ == {"a0": 2.0, "a1": 3.0}
    assert record.collisions["a0"]["mover_mover"] == 1 and record.collisions["a1"]["mover_mover"] == 0
    assert record.collided  # a0's own collision, and the MagBot-body one only team_collisions name
    metrics = summarize_agents([record, TeamEpisode(record.success, record.return_, record.collisions, 3, 0.12)],
                               shared_task=False)  # fmt: skip
    assert metrics["team_success_rate"] == 1.0 and metrics["team_success_without_collision_rate"] == 0.5
    assert metrics["tasks_per_hour"] == pytest.approx(3600 * 4 / 0.24)  # 4 agents' tasks in 2 x 3 steps of 40 ms


def test_a_shared_policy_acts_only_for_the_agents_still_acting():
    from envs import magbot_fleet_v0
    from magbot_rl.fleet_experts import fleet_expert_for

    env = magbot_fleet_v0.parallel_env(task="passage", n_magbots=2, corridor_tiles=1)
    observations, _ = env.reset(seed=3)
    expert = fleet_expert_for(env)
    while len(env.agents) == 2:  # one at a time through one tile: the first arrives long before the second
        observations, *_ = env.step(expert(observations))
    assert len(observations) == 2 and len(env.agents) == 1
    act = shared_policy(env, lambda batch: np.zeros((len(batch), 4)))
    assert list(act(observations)) == env.agents
    env.step(act(observations))  # accepted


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
