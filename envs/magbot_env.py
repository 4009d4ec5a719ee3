"""The Gymnasium environment over the MagBot simulation: one class, parameterised by a task and an action mode.

Action modes: ``"gripper"`` (normalised deltas of chosen gripper-pose axes, routed through the IK, with a
mode-switch component where the task needs it) and ``"movers"`` (normalised deltas of x, y, gamma of the three
movers, projected onto what the linkage can follow). Out-of-range actions are clipped; NaN or inf raise.
"""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np

from magbot_rl.model.constants import GEOMETRY
from magbot_rl.model.kinematics import (
    POSE_FIELDS,
    forward_kinematics,
    mover_distances,
    movers_from_platform_coordinates,
    to_platform_coordinates,
)
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks import TRACKING_MARGIN_M, Task

GRIPPER_STEP = dict(zip(POSE_FIELDS, (0.02, 0.02, 0.02, 0.1, 0.1, 0.1, 0.002)))  # full action per 40 ms step
MOVER_STEP = np.array([0.02, 0.02, 1.0])  # full action per step for a mover's x, y (m) and gamma (rad)
ACTION_MODES = ("gripper", "movers")
_D12_RANGE_M = tuple(mover_distances(np.array([GEOMETRY.z_p_max, GEOMETRY.z_p_min]))[0])  # the linkage's reach


class MagBotEnv(gym.Env):
    """One Gripper MagBot performing a :class:`~magbot_rl.tasks.Task`; one step is one 40 ms control period."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}
    MOVER_STEP = MOVER_STEP  # what a full mover action moves; with axis_step it lets experts scale their actions

    def __init__(
        self,
        task: type[Task],
        action_mode: str = "gripper",
        axes: tuple[str, ...] | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        **task_options,
    ) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"unknown action_mode {action_mode!r}; allowed: {list(ACTION_MODES)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"unknown render_mode {render_mode!r}; allowed: {self.metadata['render_modes']}")
        try:
            self.task = task(**task_options)
        except TypeError as error:
            env_options = ["action_mode", "axes", "render_mode", "width", "height"]
            raise TypeError(f"{error}; environment options: {env_options}") from None
        self.action_mode = action_mode
        self.axes = tuple(axes) if axes is not None else self.task.default_axes
        unknown = [a for a in self.axes if a not in POSE_FIELDS]
        if unknown or not self.axes:
            raise ValueError(f"unknown axes {unknown}; choose a non-empty subset of {list(POSE_FIELDS)}")
        self.render_mode, self._size = render_mode, (height, width)
        self.sim = Simulation(self.task.scene(), workspace_margin_m=TRACKING_MARGIN_M)
        self.axis_index = np.array([POSE_FIELDS.index(a) for a in self.axes])  # the gripper axes acted on
        self.axis_step = np.array([GRIPPER_STEP[a] for a in self.axes])  # what a full action moves them
        n_action = len(self.axes) + self.task.needs_mode_switch if action_mode == "gripper" else 9
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n_action,), np.float32)
        low, high = self._observation_bounds()
        observation = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self._low, self._high = observation.low.astype(float), observation.high.astype(float)  # clip bounds
        if self.task.goal_conditioned:
            g_low, g_high = self.task.goal_bounds()
            goal = gym.spaces.Box(g_low.astype(np.float32), g_high.astype(np.float32), dtype=np.float32)
            self._goal_low, self._goal_high = goal.low.astype(float), goal.high.astype(float)
            self.observation_space = gym.spaces.Dict(
                {"observation": observation, "achieved_goal": goal, "desired_goal": goal}
            )
        else:
            self.observation_space = observation
        self._renderer: mujoco.Renderer | None = None
        self._viewer = None
        self._steps = 0

    @property
    def control_period_s(self) -> float:
        """Simulated seconds per step."""
        return self.sim.control_period_s

    # ------------------------------------------------------------------ spaces and observations
    def _observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        size_x, size_y = self.sim.scene.layout.size_m
        robot_low = np.concatenate(
            [[-0.5, -0.5, -0.1], -np.ones(6), [0.0], -10 * np.ones(6), -np.ones(12), [0.0]]
        )  # fmt: skip
        robot_high = np.concatenate(
            [[size_x + 0.5, size_y + 0.5, 0.6], np.ones(6), [0.02], 10 * np.ones(6), np.ones(12), [1.0]]
        )  # fmt: skip
        task_low, task_high = self.task.observation_bounds()
        return np.concatenate([robot_low, task_low]), np.concatenate([robot_high, task_high])

    def _robot_observation(self) -> np.ndarray:
        """Gripper position, 6D rotation, opening, velocities; movers relative to the platform; mode."""
        sim = self.sim
        pose = sim.gripper_pose()
        heading = float(pose[5])
        cos, sin = math.cos(heading), math.sin(heading)
        movers = sim.mover_poses()[:3, [0, 1, 5]].tolist()
        centre_x, centre_y = (movers[0][0] + movers[1][0]) / 2, (movers[0][1] + movers[1][1]) / 2
        relative = []  # per mover: offset from the 1-2 midpoint in the platform frame, cos and sin of its yaw
        for x, y, yaw in movers:
            dx, dy = x - centre_x, y - centre_y
            relative += [dx * cos + dy * sin, dy * cos - dx * sin, math.cos(yaw - heading), math.sin(yaw - heading)]
        relative.append(float(sim.single_track()))
        return np.concatenate(
            [pose[:3], sim.gripper_rotation()[:, :2].T.ravel(), pose[6:7], sim.gripper_velocity(), relative]
        )

    def _observe(self):
        flat = np.concatenate([self._robot_observation(), self.task.observation(self.sim)])
        flat = np.minimum(np.maximum(flat, self._low), self._high).astype(np.float32)
        if not self.task.goal_conditioned:
            return flat
        clip = lambda g: np.minimum(np.maximum(g, self._goal_low), self._goal_high).astype(np.float32)  # noqa: E731
        return {"observation": flat, "achieved_goal": clip(self.task.achieved_goal(self.sim)),
                "desired_goal": clip(self.task.goal)}  # fmt: skip

    # ------------------------------------------------------------------ reset and step
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.task.start(self.sim, self.np_random)
        self._steps = 0
        return self._observe(), {"is_success": False}

    def _apply(self, action: np.ndarray) -> float:
        """Command the action; returns how far it had to be projected onto the reachable set."""
        sim = self.sim
        if self.action_mode == "gripper":
            candidate = sim.gripper_target()
            candidate[self.axis_index] += action[: len(self.axes)] * self.axis_step
            single_track = bool(action[-1] > 0) if self.task.needs_mode_switch else None
            refused = 0.0
            try:
                target = sim.command_gripper(candidate, single_track, project=True)
            except ValueError:  # raising the platform to switch modes would leave the tiles here: stay
                target, refused = sim.command_gripper(candidate, project=True), 1.0
            return float(np.linalg.norm(candidate - target)) + refused
        proposed = sim.mover_setpoints()[:3] + action.reshape(3, 3) * MOVER_STEP
        # The feasible mover targets are reached along the linkage's own path (the generator interpolates the
        # pose they stand for), so the movers never pull the mechanism apart on the way.
        pose, mode = _feasible_pose(proposed, sim)
        target = sim.command_gripper(pose, mode, project=True)
        z_m = sim.scene.z_m
        feasible = movers_from_platform_coordinates(to_platform_coordinates(target, z_m), z_m, sim.single_track())
        planar, yaw = np.linalg.norm((proposed - feasible)[:, :2]), np.linalg.norm(proposed[:, 2] - feasible[:, 2])
        return float(planar + 0.01 * yaw)

    def step(self, action):
        action = np.asarray(action, dtype=float)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        if not np.isfinite(action).all():
            raise ValueError(f"action contains NaN or inf at {np.flatnonzero(~np.isfinite(action)).tolist()}")
        action = np.clip(action, -1.0, 1.0)
        projection = self._apply(action)
        self.task.before_step(self.sim, self._steps)
        collisions = self.sim.step()
        self._steps += 1
        info = {f"reward_{k}": v for k, v in self.task.step_terms(self.sim, collisions, projection).items()}
        info["released"] = self.task.released(self.sim)
        info["projection"] = projection
        info["collisions"] = collisions.counts()
        info["single_track"] = self.sim.single_track()
        observation = self._observe()
        achieved, desired = self._goals(observation)
        goal_terms = self.task.goal_terms(achieved[None], desired[None])
        info.update({f"reward_{k}": float(v[0]) for k, v in goal_terms.items()})
        success = bool(self.task.success(achieved[None], desired[None], np.array([info["released"]]))[0])
        info["is_success"] = success
        reward = float(sum(v for k, v in info.items() if k.startswith("reward_")))
        terminated = success or (bool(collisions) and self.task.config.terminate_on_collision)
        return observation, reward, terminated, False, info

    def _goals(self, observation) -> tuple[np.ndarray, np.ndarray]:
        """Achieved and desired goal that the reward and the success are computed from."""
        return self.task.achieved_goal(self.sim), self.task.goal

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.sim.model, *self._size)
            self._renderer.update_scene(self.sim.data, camera="overview")
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                from mujoco import viewer  # needs a display; imported only when asked for

                self._viewer = viewer.launch_passive(self.sim.model, self.sim.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


class MagBotGoalEnv(MagBotEnv):
    """Goal-conditioned variant: Dict observations and a vectorised ``compute_reward`` for HER."""

    def _goals(self, observation) -> tuple[np.ndarray, np.ndarray]:
        # The goals as the agent sees them (float32), so that compute_reward on them gives the step reward.
        return observation["achieved_goal"].astype(float), observation["desired_goal"].astype(float)

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Rewards for (relabelled) goals, ``(B, k)`` x2 and B infos -> ``(B,)``; equals the step rewards."""
        achieved, desired = np.asarray(achieved_goal, float), np.asarray(desired_goal, float)
        batched = achieved.ndim > 1
        achieved, desired = np.atleast_2d(achieved), np.atleast_2d(desired)
        infos = list(info) if batched else [info]
        goal_terms = self.task.goal_terms(achieved, desired)
        goal_keys = {f"reward_{k}" for k in goal_terms}
        other = np.array(
            [sum(v for k, v in i.items() if k.startswith("reward_") and k not in goal_keys) for i in infos]
        )
        total = sum(goal_terms.values()) + other
        return total if batched else float(total[0])


def _feasible_pose(movers: np.ndarray, sim: Simulation) -> tuple[np.ndarray, bool | None]:
    """The gripper pose whose IK is closest to arbitrary mover targets ``(3, 3)``, and a mode to switch to.

    The mover 1-2 distance is clipped into the linkage's range and mover 3 is put where the linkage puts it.
    Mover 3 carried across to the other side (by more than 1 mm) at the platform's top height, where the two
    modes meet, asks for the other mode; elsewhere the mode stays (``None``).
    """
    d12_min, d12_max = _D12_RANGE_M
    (x1, y1, _), (x2, y2, _), (x3, y3, _) = movers.tolist()
    centre_x, centre_y, length = (x1 + x2) / 2, (y1 + y2) / 2, math.hypot(x2 - x1, y2 - y1)
    heading = sim.gripper_setpoint()[5]
    cos, sin = ((x2 - x1) / length, (y2 - y1) / length) if length > 1e-9 else (math.cos(heading), math.sin(heading))
    half = min(max(length, d12_min), d12_max) / 2
    fixed = movers.copy()
    fixed[0, :2], fixed[1, :2] = (
        (centre_x - half * cos, centre_y - half * sin),
        (centre_x + half * cos, centre_y + half * sin),
    )
    fixed[2, :2] = centre_x, centre_y  # mover 3's position is implied by the others; FK reads only its yaw
    pose, _ = forward_kinematics(fixed, sim.scene.z_m, heading)
    at_top = half * 2 <= d12_min + 0.004  # within about 2 mm of the top height
    side = (x3 - centre_x) * sin - (y3 - centre_y) * cos - (GEOMETRY.y_b3 + GEOMETRY.y_t3)
    wanted = None
    if at_top and abs(side) > 1e-3 and (side < 0) != sim.single_track():
        wanted = bool(side < 0)
    return pose, wanted
