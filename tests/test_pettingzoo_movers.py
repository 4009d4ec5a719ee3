"""magbot_movers_v0 (one MagBot, each mover an agent): PettingZoo's own API tests for every task, bad input, the
team reward against the Gymnasium env in movers mode, per-agent collision and strain terms, and the team expert."""

import types
from functools import partial

import numpy as np
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    state_test,
)
from pettingzoo.utils import conversions

from envs import magbot_movers_v0
from envs.magbot_env import MagBotEnv
from magbot_rl.experts import MoverTeamExpert
from magbot_rl.tasks import PickPlaceTask, ReachTask

TASKS = {"reach": ReachTask.name, "pick_place": PickPlaceTask.name}
SMALL = {"width": 64, "height": 48}  # frames for render tests


@pytest.mark.parametrize("task", TASKS)
def test_parallel_api(task, without_options_probe):
    parallel_api_test(without_options_probe(magbot_movers_v0.parallel_env(task=task)), num_cycles=20)


@pytest.mark.parametrize("task", TASKS)
def test_parallel_seed(task):
    parallel_seed_test(partial(magbot_movers_v0.parallel_env, task=task), num_cycles=10)


@pytest.mark.parametrize("task", TASKS)
def test_aec_api(task, without_options_probe):
    parallel = without_options_probe(magbot_movers_v0.parallel_env(task=task))
    api_test(conversions.parallel_to_aec(parallel), num_cycles=10)


@pytest.mark.parametrize("task", TASKS)
def test_max_cycles(task):
    module = types.SimpleNamespace(
        parallel_env=partial(magbot_movers_v0.parallel_env, task=task), env=partial(magbot_movers_v0.env, task=task)
    )
    max_cycles_test(module)


@pytest.mark.parametrize("task", TASKS)
def test_render_rgb_array(task):
    def make(render_mode):
        aec = magbot_movers_v0.env(task=task, render_mode=render_mode, **SMALL)
        aec.metadata = {**aec.metadata, "render_modes": ["rgb_array"]}  # "human" needs a display
        return aec

    render_test(make)
    frame = magbot_movers_v0.parallel_env(task=task, render_mode="rgb_array", **SMALL)
    frame.reset(seed=0)
    assert frame.render().shape == (48, 64, 3)


@pytest.mark.parametrize("task", TASKS)
def test_state(task):
    state_test(magbot_movers_v0.env(task=task), magbot_movers_v0.parallel_env(task=task), num_cycles=5)


def test_spaces_observations_and_state():
    env = magbot_movers_v0.parallel_env(task="pick_place")
    assert env.metadata["name"] == "magbot_movers_v0" and env.possible_agents == ["mover0", "mover1", "mover2"]
    assert env.observation_space("mover1") is env.observation_space("mover1")
    observations, infos = env.reset(seed=4)
    other, _ = env.reset(seed=5)
    assert not np.allclose(observations["mover0"], other["mover0"])  # resets randomise
    for _ in range(3):
        observations, *_ = env.step({agent: env.action_space(agent).sample() for agent in env.agents})
    for k, agent in enumerate(env.possible_agents):
        assert env.observation_space(agent).contains(observations[agent])
        np.testing.assert_array_equal(observations[agent][:3], np.eye(3)[k])  # which mover the agent drives
    assert env.state_space.contains(env.state())


@pytest.mark.parametrize(
    ("actions", "match"),
    [
        ({"mover0": np.zeros(3), "mover1": np.zeros(3)}, r"no action for \['mover2'\]"),
        ({"mover0": np.zeros(3), "mover1": np.zeros(3), "mover2": [0.0, np.nan, 0.0]}, "'mover2'.*NaN"),
        ({"mover0": np.zeros(9), "mover1": np.zeros(3), "mover2": np.zeros(3)}, r"'mover0'.*shape \(3,\)"),
        ({"mover0": np.zeros(3), "mover1": np.zeros(3), "mover2": np.zeros(3), "mover9": np.zeros(3)}, "'mover9'"),
        (np.zeros(9), "must be a dict"),
    ],
    ids=["missing", "nan", "shape", "unknown", "not_a_dict"],
)
def test_bad_actions_give_one_clear_error(actions, match):
    env = magbot_movers_v0.parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(actions)


def test_an_action_for_a_finished_agent_is_refused():
    env = magbot_movers_v0.parallel_env(max_cycles=1)
    env.reset(seed=0)
    _, _, _, truncations, infos = env.step({agent: np.zeros(3) for agent in env.agents})
    assert all(truncations.values()) and infos["mover0"]["truncation_reason"] == "max_cycles" and env.agents == []
    with pytest.raises(ValueError, match="finished.*reset"):
        env.step({"mover0": np.zeros(3)})


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match=r"unknown task 'push'; allowed: \['reach', 'pick_place'\]"):
        magbot_movers_v0.parallel_env(task="push")
    with pytest.raises(ValueError, match="max_cycles"):
        magbot_movers_v0.parallel_env(max_cycles=0)
    with pytest.raises(TypeError, match="no option.*environment options"):
        magbot_movers_v0.parallel_env(tolerence_m=0.01)
    with pytest.raises(ValueError, match="unknown agent 'mover3'"):
        magbot_movers_v0.parallel_env().action_space("mover3")


def test_unknown_reset_option_is_refused():
    env = magbot_movers_v0.parallel_env()
    with pytest.raises(ValueError, match="no reset option"):
        env.reset(seed=0, options={"options": 1})


@pytest.mark.parametrize("task", TASKS)
def test_team_reward_and_state_are_the_gymnasium_envs(task):
    """The same seed and the same actions, concatenated, in the Gymnasium env (another route through the same
    step): every team term, success and end agree, and each agent's reward is the Gym reward plus its own terms.
    Against MagBotEnv itself: the registered PickPlace is the goal variant, whose goals are rounded to float32."""
    env, gym_env = magbot_movers_v0.parallel_env(task=task), MagBotEnv(TASKS[task], action_mode="movers")
    rng = np.random.default_rng(1)
    env.reset(seed=7)
    gym_obs, _ = gym_env.reset(seed=7)
    for step in range(40):
        flat = gym_obs["observation"] if isinstance(gym_obs, dict) else gym_obs
        goal = gym_obs["desired_goal"] if isinstance(gym_obs, dict) else []
        np.testing.assert_array_equal(env.state(), np.concatenate([flat, goal]).astype(np.float32))
        action = rng.uniform(-1, 1, 9) if step % 2 else np.zeros(9)
        split = {agent: action[3 * k : 3 * k + 3] for k, agent in enumerate(env.possible_agents)}
        _, rewards, terminations, truncations, infos = env.step(split)
        gym_obs, gym_reward, gym_terminated, gym_truncated, gym_info = gym_env.step(action)
        team_terms = {k: v for k, v in gym_info.items() if k.startswith("reward_")}
        for agent, info in infos.items():
            assert {k: v for k, v in info.items() if k.startswith("reward_") and "_own_" not in k} == team_terms
            own = sum(v for k, v in info.items() if k.startswith("reward_own_"))
            assert rewards[agent] == pytest.approx(gym_reward + own, abs=1e-12)
            assert info["is_success"] == gym_info["is_success"] and terminations[agent] == gym_terminated
            assert info["termination_reason"] == gym_info["termination_reason"]
        if gym_terminated or gym_truncated:
            break


def test_a_collision_is_charged_to_the_mover_that_had_it():
    """A pedestal put where mover 3 stands (hand-built: the safety projection never drives a mover into one)."""
    env = magbot_movers_v0.parallel_env(task="pick_place")
    env.reset(seed=0)
    env.sim.move_pedestal(env.magbot.mover_poses()[2, :2], pedestal=1)
    _, rewards, *_, infos = env.step({agent: np.zeros(3) for agent in env.agents})
    assert infos["mover2"]["collisions"]["mover_objects"] == 1
    assert infos["mover2"]["reward_own_collision_mover_objects"] == -env.task.config.w_collision
    for agent in ("mover0", "mover1"):
        assert infos[agent]["collisions"]["mover_objects"] == 0
        assert infos[agent]["reward_own_collision_mover_objects"] == 0.0
        assert rewards[agent] - rewards["mover2"] == pytest.approx(env.task.config.w_collision)
    assert infos["mover0"]["reward_collision_mover_objects"] == -env.task.config.w_collision  # the team's, for all


def test_agents_cannot_tear_the_linkage_apart():
    """Movers 1 and 2 pulled apart and mover 3 pushed sideways, every step: the joint projection keeps the
    measured linkage closed (strain from the physics alone, under 5 mm) while each proposal's strain is large."""
    env = magbot_movers_v0.parallel_env(w_strain=0.5)
    env.reset(seed=3)
    apart = {"mover0": np.array([-1.0, 1.0, 1.0]), "mover1": np.array([1.0, -1.0, -1.0]),
             "mover2": np.array([1.0, 1.0, 1.0])}  # fmt: skip
    proposed_m = []
    for _ in range(25):
        _, _, terminations, truncations, infos = env.step(apart)
        assert env.magbot.strain_m() < 5e-3
        proposed_m.append([infos[agent]["strain_m"] for agent in env.possible_agents])
        assert infos["mover0"]["reward_own_strain"] == pytest.approx(-0.5 * np.tanh(infos["mover0"]["strain_m"] / 0.01))
        if any(terminations.values()) or any(truncations.values()):
            break
    assert np.median(proposed_m, axis=0).min() > 0.01  # each agent asked for over 1 cm the linkage cannot follow


@pytest.mark.parametrize(("task", "seeds"), [("reach", (0, 1, 2)), ("pick_place", (0, 1))])
def test_team_expert_succeeds(task, seeds):
    env = magbot_movers_v0.parallel_env(task=task)
    expert = MoverTeamExpert(env)
    for seed in seeds:
        observations, _ = env.reset(seed=seed)
        expert.reset()
        while env.agents:
            observations, _, _, _, infos = env.step(expert(observations))
        assert all(info["is_success"] for info in infos.values()), (seed, infos["mover0"]["termination_reason"])
        assert sum(infos["mover0"]["team_collisions"].values()) == 0
