"""Contract tests for every registered environment and both action modes, HER, rendering, bad input, and the
scripted experts' success rates."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs
from magbot_rl.experts import expert_for
from magbot_rl.model.kinematics import POSE_FIELDS

ENV_IDS = list(envs.ENV_IDS)
VARIANTS = [(env_id, mode) for env_id in ENV_IDS for mode in ("gripper", "movers")]


def _make(env_id, mode, **kwargs):
    return gym.make(env_id, action_mode=mode, **kwargs)


@pytest.mark.parametrize(("env_id", "mode"), VARIANTS)
def test_env_checkers_pass(env_id, mode):
    env = _make(env_id, mode)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize(("env_id", "mode"), VARIANTS)
def test_seeded_reset_and_step_are_deterministic_and_resets_randomise(env_id, mode):
    runs = []
    for _ in range(2):
        env = _make(env_id, mode)
        env.action_space.seed(3)
        first, _ = env.reset(seed=11)
        trace = [first]
        for _ in range(5):
            trace.append(env.step(env.action_space.sample())[0])
        runs.append(trace)
        other, _ = env.reset(seed=12)
        env.close()
    for a, b in zip(*runs):
        for key in a.keys() if isinstance(a, dict) else [None]:
            np.testing.assert_array_equal(a[key] if key else a, b[key] if key else b)
    first_obs = runs[0][0]["observation"] if isinstance(first_obs := runs[0][0], dict) else runs[0][0]
    other_obs = other["observation"] if isinstance(other, dict) else other
    assert not np.allclose(first_obs, other_obs)


@pytest.mark.parametrize(("env_id", "mode"), VARIANTS)
def test_random_rollouts_stay_in_the_observation_bounds(env_id, mode):
    env = _make(env_id, mode)
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert isinstance(reward, float)
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()


@pytest.mark.parametrize(("env_id", "mode"), VARIANTS)
def test_hostile_actions_are_accepted_and_keep_every_planned_mover_on_the_tiles(env_id, mode):
    """Bang-bang and finger hammering on all seven gripper axes (or the nine mover coordinates): no exception, finite
    observations, and no 1 ms set-point of any mover off the tiles (the soak benchmark runs this at length)."""
    env = _make(env_id, mode, **({"axes": POSE_FIELDS} if mode == "gripper" else {}))
    sim = env.unwrapped.sim
    env.reset(seed=0)
    shape = env.action_space.shape
    finger = np.zeros(shape, np.float32)
    finger[POSE_FIELDS.index("finger_opening") if mode == "gripper" else 8] = 1.0
    for step in range(160):
        sign = 1.0 if step % 2 else -1.0
        action = [np.ones(shape, np.float32), -np.ones(shape, np.float32), np.full(shape, sign, np.float32),
                  sign * finger][step // 40]  # fmt: skip
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs) and np.isfinite(reward)
        assert sim.scene.layout.footprints_on_tiles(sim.last_mover_setpoints()).all()
        if terminated or truncated:
            env.reset()
    assert sim.warnings() == {}
    env.close()


def test_her_compute_reward_on_a_batch_equals_the_step_rewards_through_the_release():
    env = _make("MagBot/PickPlace-v0", "gripper", flip=True)
    expert = expert_for(env)
    obs, _ = env.reset(seed=1)
    expert.reset()
    achieved, desired, infos, step_rewards = [], [], [], []
    done = False
    while not done:  # a whole expert episode: grasp, carry, hold over the goal, release
        obs, reward, terminated, truncated, info = env.step(expert(obs))
        done = terminated or truncated
        achieved.append(obs["achieved_goal"])
        desired.append(obs["desired_goal"])
        infos.append(info)
        step_rewards.append(reward)
    assert terminated and infos[-1]["is_success"] and infos[-1]["released"]
    assert not all(i["released"] for i in infos)  # it held the cube on the way
    batch = env.unwrapped.compute_reward(np.array(achieved), np.array(desired), np.array(infos))
    assert batch.shape == (len(infos),)
    np.testing.assert_allclose(batch, step_rewards, atol=1e-12)
    # Relabelled with the achieved goal, a step pays the success bonus exactly where the cube was released.
    relabelled = env.unwrapped.compute_reward(np.array(achieved), np.array(achieved), np.array(infos))
    released = np.array([i["released"] for i in infos])
    bonus = env.unwrapped.task.config.w_success
    paid = relabelled - batch >= bonus - 1e-9
    np.testing.assert_array_equal(paid, released & ~np.array([i["is_success"] for i in infos]))
    last = env.unwrapped.compute_reward(achieved[-1], desired[-1], infos[-1])  # one transition, unbatched
    assert isinstance(last, float) and last == pytest.approx(step_rewards[-1], abs=1e-12)
    with pytest.raises(ValueError, match="one step info"):  # reset's info holds no step: no release to read
        env.unwrapped.compute_reward(achieved[-1], desired[-1], {"is_success": False})
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rgb_array_frame_has_the_right_shape_and_is_not_blank(env_id):
    env = gym.make(env_id, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 10
    env.close()


def test_bad_input_gives_clear_errors():
    env = _make("MagBot/Reach-v0", "gripper")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"action must have shape \(3,\)"):
        env.step(np.zeros(4))
    env.step(np.array([5.0, -5.0, 0.0]))  # outside [-1, 1]: clipped, not an error
    with pytest.raises(ValueError, match="unknown action_mode 'joints'"):
        gym.make("MagBot/Reach-v0", action_mode="joints")
    with pytest.raises(TypeError, match=r"no option \['colour'\].*task options.*environment options"):
        gym.make("MagBot/Reach-v0", colour="red")
    with pytest.raises(ValueError, match="unknown axes"):
        gym.make("MagBot/Reach-v0", axes=("x", "roll"))


def _success_rate(env_id, mode, episodes, **kwargs):
    env = _make(env_id, mode, **kwargs)
    expert = expert_for(env)
    successes = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=1000 + episode)
        expert.reset()
        while True:
            obs, _, terminated, truncated, info = env.step(expert(obs))
            if terminated or truncated:
                break
        successes += info["is_success"]
    env.close()
    return successes / episodes


@pytest.mark.parametrize(
    ("env_id", "mode", "kwargs", "required"),
    [
        ("MagBot/Reach-v0", "gripper", {}, 0.95),
        ("MagBot/Reach-v0", "movers", {}, 0.95),
        ("MagBot/PickPlace-v0", "gripper", {}, 0.95),
        ("MagBot/PickPlace-v0", "gripper", {"flip": True}, 0.95),
        ("MagBot/Transport-v0", "gripper", {}, 0.90),
        ("MagBot/SingleTrack-v0", "gripper", {}, 0.90),
        ("MagBot/SingleTrack-v0", "gripper", {"corridor_tiles": 2}, 0.90),
    ],
    ids=["reach-gripper", "reach-movers", "pickplace", "pickplace-flip", "transport", "singletrack-1", "singletrack-2"],
)
def test_scripted_expert_solves_the_task(env_id, mode, kwargs, required):
    assert _success_rate(env_id, mode, 50, **kwargs) >= required


STEP_KEYS = {"warnings", "termination_reason", "truncation_reason", "is_success", "collisions", "released"}


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_step_info_has_the_same_keys_and_a_reason_where_it_ends(env_id):
    env = _make(env_id, "gripper")
    env.reset(seed=0)
    env.action_space.seed(0)
    keys = None
    for _ in range(15):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        keys = keys or set(info)
        assert set(info) == keys and STEP_KEYS <= keys  # SB3's Monitor and HER copy infos: the same keys each step
        assert info["warnings"] == {} and info["truncation_reason"] is None  # healthy physics
        assert (info["termination_reason"] is not None) == terminated
        if terminated or truncated:
            env.reset()
    env.close()


def test_physics_warnings_truncate_the_episode_with_an_observation_inside_its_space():
    env = _make("MagBot/PickPlace-v0", "gripper")
    sim = env.unwrapped.sim
    env.reset(seed=0)
    sim.data.qvel[sim.model.jnt_dofadr[sim.model.joint("cube0/cube").id]] = 1e11  # beyond MuJoCo's 1e10 limit
    obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert truncated and not terminated and info["termination_reason"] is None
    assert info["warnings"].get("mjWARN_BADQVEL", 0) >= 1
    assert "mjWARN_BADQVEL" in info["truncation_reason"]
    assert env.observation_space.contains(obs)
    env.reset(seed=0)  # the warnings belong to the episode
    assert env.step(np.zeros(env.action_space.shape, np.float32))[-1]["warnings"] == {}
    # NaN (here in the task's part of the observation) is replaced by a bound, never passed on.
    bounds = env.unwrapped.task.observation_bounds()
    env.unwrapped.task.observation = lambda sim: np.full(len(bounds[0]), np.nan)
    obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert env.observation_space.contains(obs) and np.isfinite(obs["observation"]).all()
    env.close()


def test_a_cube_knocked_off_the_layout_ends_the_episode():
    env = _make("MagBot/PickPlace-v0", "gripper")
    sim = env.unwrapped.sim
    env.reset(seed=0)
    # Knocked off in a corner far from the MagBot: 0.5 m/s outwards from 3 cm above the tiles, 2 cm from the edge;
    # beyond the edge nothing holds it: it falls, 4.6 cm to one edge below the tiles in 97 ms (about 3 steps).
    sim.place_cube((0.02, 0.02, 0.03))
    sim.data.qvel[sim.model.jnt_dofadr[sim.model.joint("cube0/cube").id]] = -0.5
    for steps in range(1, 11):  # noqa: B007  (read after the loop)
        _, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        if terminated or truncated:
            break
        assert info["reward_object_off_layout"] == 0.0
    assert terminated and not truncated and info["termination_reason"] == "object_off_layout"
    # Ending the episode must not pay: it is charged the worst the 250 - steps left could pay. Worked by hand for
    # the default dense PickPlace: 7 collision kinds x 1 + workspace 0.2 + distance 1 + reach 0.5 = 8.7 per step.
    assert info["reward_object_off_layout"] == pytest.approx(-(250 - steps) * 8.7)
    assert reward <= info["reward_object_off_layout"]
    position = sim.cube_pose()[0]
    assert position[2] < -0.016 and position[0] > -0.2  # below the tiles, not yet far out
    assert sim.time_s <= 5 * env.unwrapped.control_period_s
    env.close()


@pytest.mark.parametrize(
    ("success", "collided", "off_layout", "warnings", "expected"),
    [
        (False, False, False, {}, (False, False, None, None)),
        (True, True, True, {}, (True, False, "success", None)),
        (False, True, True, {}, (True, False, "collision", None)),
        (False, False, True, {}, (True, False, "object_off_layout", None)),
        (True, False, True, {"mjWARN_BADQACC": 2, "non_finite_state": 1},
         (False, True, None, "mujoco_warnings: mjWARN_BADQACC, non_finite_state")),
    ],
)  # fmt: skip
def test_episode_end_reasons(success, collided, off_layout, warnings, expected):
    from envs.magbot_env import episode_end

    assert episode_end(success, collided, off_layout, warnings) == expected


@pytest.mark.parametrize("mode", ["gripper", "movers"])
def test_a_cubic_action_curve_moves_the_cube_of_the_action(mode):
    # By hand: a full gripper action is 20 mm in x (a mover's: 20 mm in x too); half an action is 10 mm linear,
    # 0.5**3 * 20 = 2.5 mm cubic; a full action is the same full step under both curves.
    moved = {}
    for curve in ("linear", "cubic"):
        env = gym.make("MagBot/Reach-v0", action_mode=mode, action_curve=curve)
        env.reset(seed=0)
        magbot = env.unwrapped.magbot
        steps = []
        for share in (0.5, 1.0, -1.0):
            before = magbot.gripper_target()[0] if mode == "gripper" else magbot.mover_targets()[0, 0]
            action = np.zeros(env.action_space.shape)
            action[0] = share
            env.step(action)
            after = magbot.gripper_target()[0] if mode == "gripper" else magbot.mover_targets()[0, 0]
            steps.append(after - before)
        moved[curve] = steps
        env.close()
    np.testing.assert_allclose(moved["linear"], [0.010, 0.020, -0.020], atol=1e-9)
    np.testing.assert_allclose(moved["cubic"], [0.0025, 0.020, -0.020], atol=1e-9)


def test_the_experts_invert_the_cubic_curve():
    env = gym.make("MagBot/PickPlace-v0", action_curve="cubic")
    metrics = []
    expert = expert_for(env)
    observation, _ = env.reset(seed=5)
    for _ in range(env.spec.max_episode_steps):
        observation, _, terminated, truncated, info = env.step(expert(observation))
        metrics.append(info["is_success"])
        if terminated or truncated:
            break
    assert metrics[-1] and len(metrics) < 80  # as under the linear curve: about 59 steps
    with pytest.raises(ValueError, match="unknown action_curve 'square'; allowed: \\['linear', 'cubic'\\]"):
        gym.make("MagBot/Reach-v0", action_curve="square")


@pytest.mark.parametrize("env_id", ["MagBot/PickPlace-v0", "MagBot/Transport-v0", "MagBot/SingleTrack-v0"])
def test_the_experts_keep_no_state_between_calls(env_id):
    # A fresh expert on a copy of the env, made mid-episode, acts as the one that has run since the reset: the
    # action is a function of the state, so the labels it gives a learner's states agree with its demonstrations.
    import copy

    env = gym.make(env_id)
    expert = expert_for(env)
    observation, _ = env.reset(seed=11)
    for step in range(120):
        if step in (10, 30):
            twin = copy.deepcopy(env)
            fresh = expert_for(twin)
            np.testing.assert_array_equal(fresh(None), expert(observation))
        observation, _, terminated, truncated, _ = env.step(expert(observation))
        if terminated or truncated:
            break
    assert step >= 30
