"""magbot_fleet_v0: PettingZoo's API tests per task, bad input, collisions charged to the right agents, finished
agents left on the floor as obstacles, shuttles, and the scripted experts."""

import functools
import types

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

from envs import magbot_fleet_v0
from magbot_rl import fleet_experts
from magbot_rl.fleet_experts import action_towards, fleet_expert_for
from magbot_rl.tasks.fleet_passage import LOW_GRIPPER_Z_M, row_y

SETUPS = {
    "passage_1_tile": dict(task="passage", n_magbots=2, corridor_tiles=1),
    "passage_2_tiles": dict(task="passage", n_magbots=2, corridor_tiles=2),
    "pick_place": dict(task="pick_place", n_magbots=2),
    "passage_4_shuttles": dict(task="passage", n_magbots=4, corridor_tiles=1, n_shuttles=2),
    "pick_place_3": dict(task="pick_place", n_magbots=3),
}


@pytest.mark.parametrize("setup", SETUPS)
def test_pettingzoo_api(setup, without_options_probe):
    kwargs = SETUPS[setup]
    parallel_api_test(without_options_probe(magbot_fleet_v0.parallel_env(**kwargs)), num_cycles=8)
    parallel_seed_test(functools.partial(magbot_fleet_v0.parallel_env, **kwargs), num_cycles=4)
    api_test(conversions.parallel_to_aec(without_options_probe(magbot_fleet_v0.parallel_env(**kwargs))), num_cycles=4)
    module = types.SimpleNamespace(
        parallel_env=functools.partial(magbot_fleet_v0.parallel_env, **kwargs),
        env=functools.partial(magbot_fleet_v0.env, **kwargs),
    )
    max_cycles_test(module)
    state_test(magbot_fleet_v0.env(**kwargs), magbot_fleet_v0.parallel_env(**kwargs), num_cycles=4)


@pytest.mark.parametrize("setup", ["passage_2_tiles", "pick_place"])
def test_render_rgb_array(setup):
    def make(render_mode=None):
        env = magbot_fleet_v0.env(render_mode="rgb_array", width=64, height=48, **SETUPS[setup])
        env.metadata = {**env.metadata, "render_modes": ["rgb_array"]}  # no display for "human" here
        return env

    render_test(make)


@pytest.fixture(scope="module")
def passage_env():
    return magbot_fleet_v0.parallel_env(task="passage", n_magbots=2)


def test_observations_and_state_in_their_spaces(passage_env):
    observations, infos = passage_env.reset(seed=3)
    for agent, observation in observations.items():
        assert passage_env.observation_space(agent).contains(observation)
    assert passage_env.state_space.contains(passage_env.state())
    assert passage_env.metadata["name"] == "magbot_fleet_v0"


@pytest.mark.parametrize(
    "actions, message",
    [
        (lambda good: {"magbot0": good["magbot0"]}, "no action for \\['magbot1'\\]"),
        (lambda good: {**good, "magbot7": good["magbot0"]}, "unknown agent 'magbot7'"),
        (lambda good: {**good, "magbot0": np.full(4, np.nan)}, "agent 'magbot0': action contains NaN"),
        (lambda good: {**good, "magbot1": np.zeros(3)}, "agent 'magbot1': action must have shape \\(4,\\)"),
        (lambda good: [good["magbot0"], good["magbot1"]], "actions must be a dict"),
    ],
)
def test_bad_actions_give_one_clear_error(passage_env, actions, message):
    passage_env.reset(seed=0)
    good = {a: np.zeros(4, dtype=np.float32) for a in passage_env.agents}
    with pytest.raises(ValueError, match=message):
        passage_env.step(actions(good))


def _drive(env, waypoints: dict, steps: int, on_step=None):
    """Step ``env`` with each live agent heading for its waypoint (x, y) in single-track mode (agents without one
    hold still); ``on_step(rewards, terminations, infos)`` sees every step."""
    for _ in range(steps):
        actions = {}
        for agent in env.agents:
            target = env.sim.magbots[env.agent_index(agent)].gripper_target()
            if agent in waypoints:
                target[:3] = (*waypoints[agent], LOW_GRIPPER_Z_M)
            actions[agent] = action_towards(env, agent, target, single_track=True)
        result = env.step(actions)
        if on_step is not None:
            on_step(*result[1:3], result[4])
        if not env.agents:
            break


def test_head_on_collision_charges_both_and_not_a_bystander():
    env = magbot_fleet_v0.parallel_env(task="passage", n_magbots=3, corridor_tiles=1)
    env.reset(seed=1)
    lane_y = row_y(env.task.lane_row(0))
    for agent in ("magbot0", "magbot1"):  # onto the one-tile lane, then towards each other
        _drive(env, {agent: (env.task.routes[env.agent_index(agent)][0, 0], lane_y)}, 25)
    seen, met = {}, set()

    def record(rewards, terminations, infos):
        for agent, info in infos.items():
            if any(info["collisions"].values()):
                seen[agent] = (info["collisions"], info["reward_collision_mover_mover"], terminations[agent])
                met.add(env.sim.last_collisions.mover_mover)

    _drive(env, {"magbot0": (2.2, lane_y), "magbot1": (0.4, lane_y)}, 120, record)
    # Head-on along one line the leading movers meet first: magbot0's mover 2 (index 1, its +x end) and magbot1's
    # mover 1 (index 3, its -x end), before any of their other parts.
    assert set(seen) == {"magbot0", "magbot1"}, seen
    assert met == {((1, 3),)}
    for collisions, penalty, terminated in seen.values():
        assert collisions["mover_mover"] == 1 and sum(collisions.values()) == 1
        assert penalty == -env.task.config.w_collision and terminated
    assert env.agents == ["magbot2"]


def test_finished_agent_stays_still_as_an_obstacle_and_is_charged_nothing():
    env = magbot_fleet_v0.parallel_env(task="passage", n_magbots=2, corridor_tiles=1)
    env.reset(seed=2)
    expert = fleet_expert_for(env)
    while "magbot0" in env.agents:  # magbot1 waits for the lane meanwhile
        _, _, terminations, _, infos = env.step(expert())
    assert terminations["magbot0"] and infos["magbot0"]["termination_reason"] == "success"
    assert env.agents == ["magbot1"]
    with pytest.raises(ValueError, match="agents \\['magbot0'\\] have finished this episode: leave them out"):
        env.step({"magbot0": np.zeros(4), "magbot1": np.zeros(4)})
    _drive(env, {}, 10)  # it settles on its last target
    parked = env.sim.magbots[0].mover_poses()
    _drive(env, {}, 20)
    np.testing.assert_allclose(env.sim.magbots[0].mover_poses(), parked, atol=2e-4)
    bay = env.task.routes[0][-1]
    charged = []

    def record(rewards, terminations, infos):
        assert set(rewards) == {"magbot1"}  # the finished agent gets no reward
        if any(infos["magbot1"]["collisions"].values()):
            charged.append(rewards["magbot1"])
            seen = env.sim.last_collisions  # between the two MagBots (movers 0-2 and 3-5) and nothing else
            assert seen.magbot_magbot in ((), ((0, 1),)) and sum(seen.counts().values()) >= 1
            assert all(a < 3 <= b for a, b in seen.mover_mover) and all(k < 3 for _, k in seen.magbot_movers)

    _drive(env, {"magbot1": (bay[0], bay[1])}, 80, record)  # straight down across area B into the parked one
    assert charged and charged[0] <= -env.task.config.w_collision
    assert not env.agents


def test_shuttle_collision_is_charged_to_the_magbot():
    env = magbot_fleet_v0.parallel_env(task="passage", n_magbots=2, n_shuttles=1)
    env.reset(seed=4)
    shuttle_lane_y = env.task.shuttle_lanes()[0][2]  # area A's bottom row, below magbot0's start
    charged = {}

    def record(rewards, terminations, infos):
        for agent, info in infos.items():
            mover_kinds = info["collisions"]["magbot_movers"] + info["collisions"]["mover_mover"]
            if mover_kinds:
                charged[agent] = info["termination_reason"]

    _drive(env, {"magbot0": (env.task.routes[0][0, 0], shuttle_lane_y)}, 60, record)
    assert charged == {"magbot0": "collision"}


@pytest.mark.parametrize("setup, seeds", [("passage_1_tile", (0,)), ("passage_2_tiles", (1, 2)), ("pick_place", (3,))])
def test_expert_succeeds_without_collisions(setup, seeds):
    env = magbot_fleet_v0.parallel_env(**SETUPS[setup])
    expert = fleet_expert_for(env)
    for seed in seeds:
        env.reset(seed=seed)
        expert.reset()
        outcome = {}
        while env.agents:
            _, _, _, _, infos = env.step(expert())
            for agent, info in infos.items():
                assert not any(info["collisions"].values()), (agent, info["collisions"])
                outcome[agent] = info["is_success"]
        assert outcome == dict.fromkeys(env.possible_agents, True)


@pytest.mark.parametrize("setup", ["passage_1_tile", "pick_place"])
def test_without_right_of_way_the_experts_collide(setup, monkeypatch):
    """The shared parts are real: with every request granted, the MagBots run into each other."""
    monkeypatch.setattr(fleet_experts._Reservations, "request", lambda self, part, b, live, waiting: True)
    env = magbot_fleet_v0.parallel_env(**SETUPS[setup])
    env.reset(seed=0)
    expert = fleet_expert_for(env)
    kinds = set()
    for _ in range(250):
        _, _, _, _, infos = env.step(expert())
        kinds |= {kind for info in infos.values() for kind, count in info["collisions"].items() if count}
        if kinds or not env.agents:
            break
    assert kinds & {"mover_mover", "magbot_magbot", "magbot_movers"}, kinds
