"""The Gymnasium environment over the MagBot simulation: one class, parameterised by a task and an action mode.

Action modes (:mod:`magbot_rl.control.action_maps`): ``"gripper"`` (normalised deltas of chosen gripper-pose
axes, routed through the IK, with a mode-switch component where the task needs it) and ``"movers"`` (normalised
deltas of x, y, gamma of the three movers, projected jointly onto what the linkage can follow). Out-of-range
actions are clipped and every command is made safe along its path (reported in ``info``); NaN or inf raise.
The env holds no controller logic: the MagBot handle, the action map and the task do the work.
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np

from magbot_rl.config import ENV_OPTIONS, check_env_options
from magbot_rl.control.action_maps import make_action_map
from magbot_rl.control.planner import MotionLimits
from magbot_rl.model.realism import Realism
from magbot_rl.rendering import SceneView
from magbot_rl.robot import CommandReport
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks import TASKS, Task


def episode_end(
    success: bool, collided: bool, off_layout: bool, warnings: dict[str, int]
) -> tuple[bool, bool, str | None, str | None]:
    """``terminated, truncated, termination_reason, truncation_reason`` of a step.

    ``collided`` counts only where collisions end the episode. Any physics warning truncates it (terminated
    False: the state is not the task's outcome) with a reason naming the warnings, ``"mujoco_warnings: <names>"``;
    otherwise the first of ``"success"``, ``"collision"``, ``"object_off_layout"`` that holds terminates it.
    """
    if warnings:
        return False, True, None, "mujoco_warnings: " + ", ".join(sorted(warnings))
    for reason, ended in (("success", success), ("collision", collided), ("object_off_layout", off_layout)):
        if ended:
            return True, False, reason, None
    return False, False, None, None


def step_outcome(
    task: Task,
    sim: Simulation,
    report: CommandReport,
    collisions: Collisions,
    steps: int,
    episode_steps: int,
    achieved: np.ndarray,
    desired: np.ndarray,
) -> tuple[float, bool, bool, dict]:
    """``reward, terminated, truncated, info`` of a step of MagBot 0 doing ``task``, once ``sim`` has stepped.

    ``report``: what became of the step's command; ``steps``: steps since reset, this one included, of an episode
    of at most ``episode_steps`` (what losing the object is charged for); ``achieved``
    and ``desired``: the goals ``(k,)`` the success and the goal terms are computed from. The one assembly of the
    task's terms, success and episode end: the Gymnasium env and the PettingZoo movers env both call it, so their
    rewards and infos are the same. The reward is the sum of the info's ``reward_<term>`` values.
    """
    info = {f"reward_{k}": v for k, v in task.step_terms(sim, collisions, report.projection).items()}
    info["released"] = task.released(sim)
    info["projection"] = report.projection
    info["command_refused"] = report.refused
    info["mode_refused"] = report.mode_refused
    info["strain_m"] = report.strain_m
    info["collisions"] = collisions.counts()
    info["single_track"] = sim.magbots[0].single_track()
    # The step's one success: the reward, the termination and info all read it.
    success = task.success(achieved[None], desired[None], np.array([info["released"]]))
    goal_terms = task.goal_terms(achieved[None], desired[None], success)
    info.update({f"reward_{k}": float(v[0]) for k, v in goal_terms.items()})
    info["is_success"] = bool(success[0])
    info["warnings"] = sim.warnings()  # since reset: an instability is reported until the episode ends
    collided = bool(collisions) and task.config.terminate_on_collision
    terminated, truncated, info["termination_reason"], info["truncation_reason"] = episode_end(
        info["is_success"], collided, bool(sim.cubes_off_layout()), info["warnings"]
    )
    lost = info["termination_reason"] == "object_off_layout"
    info["reward_object_off_layout"] = task.object_off_layout_charge(episode_steps - steps) if lost else 0.0
    reward = float(sum(v for k, v in info.items() if k.startswith("reward_")))
    return reward, terminated, truncated, info


class MagBotEnv(gym.Env):
    """One Gripper MagBot performing a task (by name, see :data:`magbot_rl.tasks.TASKS`); one step is one 40 ms
    control period. ``motion_limits`` (a mapping of :class:`~magbot_rl.control.planner.MotionLimits` fields) and
    ``yaw_torque_nm`` override the movers' limits, for studies of the hardware's limits. ``action_curve``
    ("linear" or "cubic", :data:`~magbot_rl.control.action_maps.ACTION_CURVES`) maps an action component ``a`` to a
    move of ``a`` or ``a**3`` full steps. ``realism`` ("ideal", "xplanar" or a mapping of
    :class:`~magbot_rl.model.realism.Realism` fields) chooses which of the real system's imperfections the physics
    models."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(
        self,
        task: str,
        action_mode: str = "gripper",
        axes: tuple[str, ...] | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        motion_limits: dict | None = None,
        yaw_torque_nm: float | None = None,
        action_curve: str = "linear",
        realism: str | dict | None = None,
        **task_options,
    ) -> None:
        tasks = {t.name: t for t in TASKS}
        if task not in tasks:
            raise ValueError(f"unknown task {task!r}; allowed: {list(tasks)}")
        check_env_options(
            {"action_mode": action_mode, "action_curve": action_curve, "axes": axes, "render_mode": render_mode,
             "width": width, "height": height, "motion_limits": motion_limits, "yaw_torque_nm": yaw_torque_nm,
             "realism": realism}
        )  # fmt: skip
        try:
            self.task = tasks[task](**task_options)
        except TypeError as error:
            # Python's own phrase first: wrappers probe it to drop a keyword they tried (TorchRL's frameskip).
            fields = {f.name for f in dataclasses.fields(tasks[task].config_type)}
            unknown = sorted(set(task_options) - fields)
            name = type(self).__name__
            standard = f"{name}.__init__() got an unexpected keyword argument {unknown[0]!r}; " if unknown else ""
            raise TypeError(f"{standard}{error}; environment options: {list(ENV_OPTIONS)}") from None
        self.action_mode = action_mode
        self.axes = tuple(axes) if axes is not None else self.task.default_axes
        self.action_map = make_action_map(action_mode, self.axes, self.task.needs_mode_switch, action_curve)
        self.render_mode = render_mode
        self._view = SceneView(render_mode, width, height, self.metadata["render_fps"])
        scene = self.task.scene()
        if yaw_torque_nm is not None:
            scene = dataclasses.replace(scene, mover_yaw_torque_nm=float(yaw_torque_nm))
        if realism is not None:
            scene = dataclasses.replace(scene, realism=Realism.from_option(realism))
        self.sim = Simulation(scene, limits=MotionLimits.from_mapping(motion_limits))
        self.magbot = self.sim.magbots[0]
        self.action_space = self.action_map.space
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
        self._steps = 0

    @property
    def control_period_s(self) -> float:
        """Simulated seconds per step."""
        return self.sim.control_period_s

    # ------------------------------------------------------------------ spaces and observations
    def _observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        robot_low, robot_high = self.magbot.proprioception_bounds()
        map_low, map_high = self.action_map.observation_bounds()
        task_low, task_high = self.task.observation_bounds()
        return np.concatenate([robot_low, map_low, task_low]), np.concatenate([robot_high, map_high, task_high])

    def _observe(self):
        magbot = self.magbot
        parts = [magbot.proprioception(), self.action_map.observation(magbot), self.task.observation(self.sim)]
        # fmax/fmin, not maximum/minimum: they drop NaN, so a NaN entry (bad physics, which also truncates the
        # episode) becomes the lower bound and +-inf the bound on its side; the bounds are finite.
        flat = np.fmin(np.fmax(np.concatenate(parts), self._low), self._high).astype(np.float32)
        if not self.task.goal_conditioned:
            return flat
        clip = lambda g: np.fmin(np.fmax(g, self._goal_low), self._goal_high).astype(np.float32)  # noqa: E731
        return {"observation": flat, "achieved_goal": clip(self.task.achieved_goal(self.sim)),
                "desired_goal": clip(self.task.goal)}  # fmt: skip

    # ------------------------------------------------------------------ reset and step
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``options`` pin what the task would draw (``task.reset_options`` lists the keys)."""
        super().reset(seed=seed)
        self.task.start(self.sim, self.np_random, self.task.check_options(options))
        self._steps = 0
        observation = self._observe()
        if self.render_mode == "human":
            self.render()
        return observation, {"is_success": False}

    def step(self, action):
        report = self._command(action)
        return self._outcome(report, self.sim.step())

    # step() in two halves around the physics, which the native vector env (envs/vector.py) runs batched.
    def _command(self, action, checked: bool = False) -> CommandReport:
        """Apply ``action`` and the task's own moves before the period; ``ValueError`` for NaN, inf or a wrong
        shape only (``checked``: ``action`` is what ``validated_action`` returns already)."""
        report = self.action_map.apply(self.magbot, action, checked)
        self.task.before_step(self.sim, self._steps)
        return report

    def _outcome(self, report: CommandReport, collisions: Collisions):
        """``observation, reward, terminated, truncated, info`` once the period has run."""
        self._steps += 1
        observation = self._observe()
        achieved, desired = self._goals(observation)
        reward, terminated, truncated, info = step_outcome(
            self.task, self.sim, report, collisions, self._steps, self.task.max_episode_steps, achieved, desired
        )
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, truncated, info

    def _goals(self, observation) -> tuple[np.ndarray, np.ndarray]:
        """Achieved and desired goal that the reward and the success are computed from."""
        return self.task.achieved_goal(self.sim), self.task.goal

    # ------------------------------------------------------------------ rendering
    def render(self):
        return self._view.render(self.sim.model, self.sim.data)

    def close(self) -> None:
        self._view.close()


class MagBotGoalEnv(MagBotEnv):
    """Goal-conditioned variant: Dict observations and a vectorised ``compute_reward`` for HER."""

    def _goals(self, observation) -> tuple[np.ndarray, np.ndarray]:
        # The goals as the agent sees them (float32), so that compute_reward on them gives the step reward.
        return observation["achieved_goal"].astype(float), observation["desired_goal"].astype(float)

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """Rewards for (relabelled) goals, ``(B, k)`` x2 and B infos -> ``(B,)``; equals the step rewards.

        The infos must be the step infos: they carry the release and the goal-independent reward terms (reach,
        time, collisions, workspace, losing the object), which no goal holds. SB3's ``HerReplayBuffer`` passes
        them only with ``copy_info_dict=True`` (empty dicts otherwise): without them this raises ValueError."""
        achieved, desired = np.asarray(achieved_goal, float), np.asarray(desired_goal, float)
        batched = achieved.ndim > 1
        achieved, desired = np.atleast_2d(achieved), np.atleast_2d(desired)
        infos = [info] if isinstance(info, dict) else list(info)
        if len(infos) != len(achieved):
            raise ValueError(f"compute_reward needs one step info per goal: got {len(infos)} for {len(achieved)} goals")
        lacking = sum(not (isinstance(i, dict) and "released" in i) for i in infos)
        if lacking:
            raise ValueError(
                f"compute_reward needs one step info per goal, as step() returns it (with 'released' and the "
                f"reward_<term> values): {lacking} of {len(infos)} lack 'released'. SB3's HerReplayBuffer passes "
                f"empty infos unless made with copy_info_dict=True (replay_buffer_kwargs={{'copy_info_dict': True}})"
            )
        released = np.array([i["released"] for i in infos], dtype=bool)
        goal_terms = self.task.goal_terms(achieved, desired, self.task.success(achieved, desired, released))
        goal_keys = {f"reward_{k}" for k in goal_terms}
        other = np.array(
            [sum(v for k, v in i.items() if k.startswith("reward_") and k not in goal_keys) for i in infos]
        )
        total = sum(goal_terms.values()) + other
        return total if batched else float(total[0])
