"""The tasks tell the truth: each step's reward, recomputed here from public state with the formulas written out
once more, equals the env's; the success bonus is paid exactly when the env reports a success; holding the cube
over the goal pays less than placing it; ``reset(options=...)`` pins what it names and refuses anything else."""

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the envs)
from magbot_rl.experts import expert_for
from magbot_rl.tasks.transport import TRANSPORT_GOAL_Y_M


def _collision_and_workspace(config, info) -> float:
    """-w_collision per kind that collided in the step, -w_workspace tanh(projection / 1 cm)."""
    kinds_hit = sum(1 for count in info["collisions"].values() if count > 0)
    return -config.w_collision * kinds_hit - config.w_workspace * np.tanh(info["projection"] / 0.01)


def _closeness(a, b, scale_m) -> float:
    return -np.tanh(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float)) / scale_m)


class _Independent:
    """The reward and the success of one step, from the simulation's public state after the step."""

    def __init__(self, env) -> None:
        self.env = env.unwrapped
        self.previous = self._progress_coordinate()

    def _progress_coordinate(self) -> float:
        env = self.env
        if env.spec.id == "MagBot/Transport-v0":
            return -np.linalg.norm(env.task.goal - env.sim.cube_pose()[0])  # minus the cube's distance to the goal
        if env.spec.id == "MagBot/SingleTrack-v0":
            return float(env.sim.magbots[0].mover_poses()[:2, 0].mean())  # platform x: midpoint of movers 1 and 2
        return 0.0

    def step(self, info) -> tuple[float, bool]:
        env, sim, c = self.env, self.env.sim, self.env.task.config
        gripper = sim.magbots[0].gripper_pose()[:3]
        held = sim.scene.cubes and any(sim.magbots[0].pad_contacts())
        reward = _collision_and_workspace(c, info)
        now = self._progress_coordinate()
        progress = np.clip((now - self.previous) / 0.02, -1.0, 1.0)
        self.previous = now
        if env.spec.id == "MagBot/Reach-v0":
            distance = np.linalg.norm(gripper - env.task.target_pose[:3])
            success = distance <= c.tolerance_m
            reward += c.w_distance * -np.tanh(distance / 0.1) + c.w_success * success - c.w_time
        elif env.spec.id == "MagBot/PickPlace-v0":
            cube, quat = sim.cube_pose()
            w, x, y, z = quat / np.linalg.norm(quat)
            up = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
            goal = env.task.goal[:3]
            success = np.linalg.norm(cube - goal) <= c.tolerance_m and not held
            if c.flip:
                success = success and up[2] <= -np.cos(c.angle_tolerance_rad)  # white side up: z axis down
            reward += c.w_distance * _closeness(cube, goal, 0.1) + c.w_success * success
            reward += c.w_reach * _closeness(gripper, cube, 0.05)
            if c.flip:
                reward += c.w_orientation * (1 - up[2]) / 2
        elif env.spec.id == "MagBot/Transport-v0":
            success = np.linalg.norm(sim.cube_pose()[0] - env.task.goal) <= c.tolerance_m
            reward += c.w_progress * progress + c.w_success * success - c.w_time
        else:
            success = self.previous >= env.task.goal[0]
            reward += c.w_progress * progress + c.w_success * success - c.w_time
        return float(reward), bool(success)


def _rollout(env, act, seed: int, steps: int):
    """Steps of one episode: (reward, info, independent reward, independent success)."""
    obs, _ = env.reset(seed=seed)
    if hasattr(act, "reset"):
        act.reset()
    independent = _Independent(env)
    records = []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(act(obs))
        records.append((reward, info, *independent.step(info)))
        if terminated or truncated:
            break
    return records


TASK_IDS = ["MagBot/Reach-v0", "MagBot/PickPlace-v0", "MagBot/Transport-v0", "MagBot/SingleTrack-v0"]


# Weights other than the defaults, so that a weight the env ignored would show.
WEIGHTS = {
    "MagBot/Reach-v0": {"w_time": 0.25, "w_distance": 0.7, "w_success": 1.5},
    "MagBot/PickPlace-v0": {"w_reach": 0.7, "w_distance": 1.3, "w_success": 2.5},
    "MagBot/Transport-v0": {"w_time": 0.05, "w_progress": 0.8},
    "MagBot/SingleTrack-v0": {"w_time": 0.05, "w_success": 4.0},
}


@pytest.mark.parametrize("policy", ["expert", "random"])
@pytest.mark.parametrize("env_id", TASK_IDS)
def test_reward_and_success_recomputed_from_public_state_equal_the_envs(env_id, policy):
    env = gym.make(env_id, **WEIGHTS[env_id])
    if policy == "expert":
        act = expert_for(env)
    else:
        env.action_space.seed(5)
        act = lambda obs: env.action_space.sample()  # noqa: E731
    records = _rollout(env, act, seed=2, steps=1000 if policy == "expert" else 60)
    for reward, info, expected_reward, expected_success in records:
        # PickPlace's goals reach its reward as float32 observations: a relative 1e-6 of a metre.
        assert reward == pytest.approx(expected_reward, abs=1e-5)
        assert info["is_success"] == expected_success
        assert (info["reward_success"] > 0) == info["is_success"]
    if policy == "expert":
        assert records[-1][1]["is_success"], "the expert finishes the episode with a success"
    env.close()


def test_holding_the_cube_over_the_goal_pays_less_than_placing_it():
    env = gym.make("MagBot/PickPlace-v0")
    expert = expert_for(env)

    def hover(obs):  # the expert, stopped where it would lower the cube: over the goal, 12 mm above it, gripped
        return np.zeros(env.action_space.shape) if expert.waypoint()[1] == "lower" else expert(obs)

    hover.reset = expert.reset
    placed = _rollout(env, expert, seed=3, steps=1000)
    hovered = _rollout(env, hover, seed=3, steps=1000)
    assert placed[-1][1]["is_success"]
    assert len(hovered) == env.spec.max_episode_steps and not any(r[1]["is_success"] for r in hovered)
    cube_to_goal = np.linalg.norm(env.unwrapped.sim.cube_pose()[0] - env.unwrapped.task.goal)
    assert cube_to_goal <= env.unwrapped.task.config.tolerance_m  # within the success radius, but held
    assert sum(r[0] for r in hovered) < sum(r[0] for r in placed)
    env.close()


# ---------------------------------------------------------------------- reset options
def test_reset_options_pin_the_start_the_object_and_the_goal():
    env = gym.make("MagBot/PickPlace-v0")
    start = np.array([0.52, 0.54, 0.178, -np.pi / 2, 0.0, 0.0, 0.017])
    obs, _ = env.reset(seed=4, options={"cube_x_m": 0.55, "goal_x_m": 0.36, "start_pose": start})
    sim = env.unwrapped.sim
    np.testing.assert_allclose(sim.cube_pose()[0][:2], [0.55, 0.60], atol=1e-9)
    np.testing.assert_allclose(obs["desired_goal"][:2], [0.36, 0.60], atol=1e-6)
    np.testing.assert_allclose(sim.model.body("pedestal1/pedestal").pos[:2], [0.36, 0.60], atol=1e-12)
    np.testing.assert_allclose(sim.magbots[0].gripper_target(), start, atol=1e-12)
    np.testing.assert_allclose(sim.magbots[0].gripper_pose()[:3], start[:3], atol=1e-3)
    # Pinning one value leaves the others as the seed draws them.
    free, _ = env.reset(seed=4)
    goal_x = 0.63 if free["achieved_goal"][0] < 0.48 else 0.33  # the far end from the drawn cube
    pinned, _ = env.reset(seed=4, options={"goal_x_m": goal_x})
    np.testing.assert_array_equal(free["achieved_goal"], pinned["achieved_goal"])
    assert not np.allclose(free["desired_goal"], pinned["desired_goal"])
    env.close()


def test_reach_and_traffic_options_take_effect():
    env = gym.make("MagBot/Reach-v0")
    start = np.array([0.55, 0.35, 0.37, -0.2, 0.1, 0.1, 0.005])
    obs, _ = env.reset(seed=0, options={"target_position_m": [0.40, 0.40, 0.36], "start_pose": start})
    np.testing.assert_allclose(env.unwrapped.task.goal, [0.40, 0.40, 0.36])
    np.testing.assert_allclose(env.unwrapped.sim.magbots[0].gripper_target(), start)
    with pytest.raises(ValueError, match="sets parts that this Reach does not match"):  # alpha differs from the start
        env.reset(seed=0, options={"target_pose": [0.40, 0.40, 0.36, -0.3, 0.1, 0.1, 0.005], "start_pose": start})
    env.close()
    env = gym.make("MagBot/Reach-v0", orientation=True, fingers=True)
    target = np.array([0.40, 0.40, 0.36, -0.3, 0.2, 0.1, 0.012])
    env.reset(seed=0, options={"target_pose": target})
    np.testing.assert_allclose(env.unwrapped.task.target_pose, target)
    env.close()
    env = gym.make("MagBot/Transport-v0")
    options = {"traffic_phase_m": [0.0, 1.0], "traffic_speed_m_s": [0.2, 0.4], "goal_x_m": 1.0, "start_x_m": 0.9}
    obs, _ = env.reset(seed=0, options=options)
    sim = env.unwrapped.sim
    np.testing.assert_allclose([m.pose()[0] for m in sim.free_movers], [0.12, 1.12], atol=1e-9)  # 0, 1 m along
    np.testing.assert_allclose(sim.magbots[0].gripper_target()[0], 0.9)
    np.testing.assert_allclose(obs[-18:-15], [1.0, TRANSPORT_GOAL_Y_M, 0.2], atol=1e-6)  # the goal, observed
    for _ in range(25):  # 1 s holding still: the traffic moves up in x at its pinned speeds
        env.step(np.zeros(env.action_space.shape))
    np.testing.assert_allclose([m.velocity()[0] for m in sim.free_movers], [0.2, 0.4], atol=0.01)
    behind = np.array([0.32, 1.52]) - [m.pose()[0] for m in sim.free_movers]  # 1 s x speed along, minus the lag
    assert ((behind > 0) & (behind < 0.05 * np.array([0.2, 0.4]))).all(), behind  # under 50 ms behind its schedule
    env.close()
    env = gym.make("MagBot/SingleTrack-v0")
    env.reset(seed=0, options={"oncoming_start_s": 1.0, "oncoming_speed_m_s": 0.5})
    oncoming = env.unwrapped.sim.free_movers[0]
    where, travelled = oncoming.pose()[:2], [0.0]
    for _ in range(50):  # 2 s: it waits 1 s, then goes 0.5 m along its route (which turns a corner) in the next
        env.step(np.zeros(env.action_space.shape))
        travelled.append(travelled[-1] + np.linalg.norm(oncoming.pose()[:2] - where))
        where = oncoming.pose()[:2]
    # Its planner follows the schedule a period or so behind (and rounds the corner): 0.5 m less at most 80 ms.
    assert travelled[24] < 1e-3 and 0.5 - 0.08 * 0.5 < travelled[-1] <= 0.5
    env.close()


@pytest.mark.parametrize(
    ("env_id", "options", "message"),
    [
        ("MagBot/PickPlace-v0", {"cube": 0.5}, "has no reset option ['cube']; allowed"),
        ("MagBot/PickPlace-v0", {"goal_x_m": 0.9}, "out of range"),
        ("MagBot/PickPlace-v0", {"cube_x_m": 0.40, "goal_x_m": 0.45}, "at least 0.1 m"),
        ("MagBot/PickPlace-v0", {"goal_x_m": float("nan")}, "must be finite"),
        ("MagBot/Reach-v0", {"start_pose": [0.4, 0.4, 0.36]}, "shape (7,)"),
        ("MagBot/Reach-v0", {"target_pose": [5.0, 0.4, 0.36, 0, 0, 0, 0]}, "target_pose"),
        ("MagBot/Reach-v0", {"start_pose": "here"}, "must be numbers"),
        ("MagBot/SingleTrack-v0", {"goal": [3.0]}, "allowed"),
    ],
)
def test_bad_reset_options_are_refused_with_what_is_allowed(env_id, options, message):
    env = gym.make(env_id)
    env.reset(seed=1)
    sim = env.unwrapped.sim
    qpos, goal = sim.data.qpos.copy(), env.unwrapped.task.goal.copy()
    with pytest.raises(ValueError) as error:
        env.reset(seed=2, options=options)
    assert message in str(error.value)
    np.testing.assert_array_equal(sim.data.qpos, qpos)  # refused before anything moved
    np.testing.assert_array_equal(env.unwrapped.task.goal, goal)
    env.close()


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_spec_serialises_and_makes_the_same_env(env_id):
    env = gym.make(env_id, action_mode="movers")
    spec = gym.envs.registration.EnvSpec.from_json(env.spec.to_json())
    again = gym.make(spec)
    a, _ = env.reset(seed=7)
    b, _ = again.reset(seed=7)
    for key in a if isinstance(a, dict) else [None]:
        np.testing.assert_array_equal(a[key] if key else a, b[key] if key else b)
    assert again.unwrapped.action_mode == "movers"
    env.close()
    again.close()


def test_pick_place_starts_near_the_ends_of_its_range_stay_on_the_tiles():
    # Seeds 5061 and 5554 once drew a low start at x = 0.613 m that put a mover off the tiles, and reset raised.
    from magbot_rl import check_workspace
    from magbot_rl.tasks.base import SAFE_MOVER_SIZE_M

    env = gym.make("envs:MagBot/PickPlace-v0")
    sim = env.unwrapped.sim
    for seed in (5061, 5554):
        env.reset(seed=seed)
        start = sim.magbots[0].gripper_setpoint()
        assert check_workspace(start, False, sim.scene.layout, sim.scene.z_m, mover_size_m=SAFE_MOVER_SIZE_M) == 0
    env.close()


def test_transport_lane_clearance_matches_a_sample_by_sample_search_of_the_schedule():
    from magbot_rl.tasks.transport import TRAFFIC_RANGE_X_M, WAIT_HORIZON_S, lane_clearance_s

    def bounce(phase, t, speed):  # the triangle wave written out: up the range, then back
        low, high = TRAFFIC_RANGE_X_M
        d = (phase + speed * t) % (2 * (high - low))
        return low + d if d <= high - low else 2 * high - low - d

    def clear(phase, speed, t, x, band=0.4525):
        return abs(bounce(phase, t, speed) - x) >= band

    def expected(phase, speed, elapsed, x, period=0.04, crossing=50):
        samples = int(WAIT_HORIZON_S / period)
        wait = next((k * period for k in range(samples)
                     if all(clear(phase, speed, elapsed + (k + j) * period, x) for j in range(crossing))),
                    WAIT_HORIZON_S)  # fmt: skip
        clear_for = next((k * period for k in range(samples) if not clear(phase, speed, elapsed + k * period, x)),
                         WAIT_HORIZON_S)  # fmt: skip
        return wait, clear_for

    rng = np.random.default_rng(3)
    for _ in range(20):
        phases, speeds = rng.uniform(0, 3.36, 2), rng.uniform(0.2, 0.35, 2)
        elapsed, x = rng.uniform(0, 30), rng.uniform(0.8, 1.12)
        wanted = np.array([expected(p, v, elapsed, x) for p, v in zip(phases, speeds)]).T
        np.testing.assert_allclose(lane_clearance_s(phases, speeds, elapsed, x, 0.04), wanted, atol=1e-9)
    # The observation ends with these four numbers, inside its bounds.
    env = gym.make("MagBot/Transport-v0")
    observation, _ = env.reset(seed=5)
    np.testing.assert_allclose(observation[-4:], np.concatenate(env.unwrapped.task.lane_clearance_s(env.unwrapped.sim)))
    assert ((observation[-4:] >= 0) & (observation[-4:] <= WAIT_HORIZON_S)).all()
