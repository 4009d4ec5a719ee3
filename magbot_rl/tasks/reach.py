"""MagBot/Reach-v0: bring the gripper to a sampled pose (position, optionally orientation and opening)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from magbot_rl import rewards
from magbot_rl.model.constants import GEOMETRY
from magbot_rl.model.kinematics import sample_reachable_poses
from magbot_rl.model.scene import SceneConfig
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks.base import POSE_OPTION_DOC, ResetOption, Task, TaskConfig, option


@dataclass(frozen=True)
class ReachConfig(TaskConfig):
    """MagBot/Reach-v0: bring the gripper to a sampled target."""

    orientation: bool = False  # also match the target's alpha, beta, gamma (as a 6D rotation)
    fingers: bool = False  # also match the target's finger opening
    # Tolerances are positive; the angle's at most pi, where the column bound 2 sin(angle / 2) stops growing.
    tolerance_m: float = option(0.01, low=0.0, low_open=True)  # success radius of the gripper point
    angle_tolerance_rad: float = option(0.1, low=0.0, low_open=True, high=math.pi)  # orientation (when matched)
    finger_tolerance_m: float = option(0.001, low=0.0, low_open=True)  # finger opening (when matched)
    w_distance: float = 1.0  # weight of rewards.distance (gripper to target, scale 0.1 m)
    w_success: float = 1.0  # weight of the success indicator
    w_collision: float = 1.0  # weight of rewards.collision, per kind
    w_workspace: float = 0.2  # weight of rewards.workspace (projected commands)
    w_time: float = 0.0  # weight of rewards.time_step
    terminate_on_collision: bool = True  # end the episode at any collision


class ReachTask(Task):
    name = "MagBot/Reach-v0"
    config_type = ReachConfig
    max_episode_steps = 100
    reset_options = {
        "start_pose": ResetOption("start " + POSE_OPTION_DOC, (7,)),
        "target_pose": ResetOption("target " + POSE_OPTION_DOC + "; with orientation=False or fingers=False the parts "
                                   "not matched must be the start's", (7,)),
        "target_position_m": ResetOption("target gripper position (x, y, z) in m; the rest is the start's", (3,)),
    }  # fmt: skip

    @property
    def goal_size(self) -> int:  # position, then optionally 6D rotation and finger opening
        return 3 + 6 * self.config.orientation + self.config.fingers

    def scene(self) -> SceneConfig:
        return SceneConfig()

    def _sample(self, sim: Simulation, rng: np.random.Generator) -> np.ndarray:
        while True:
            pose = sample_reachable_poses(
                rng, 1, sim.scene.layout, alpha_range_rad=(-0.8, 0.0), gamma_range_rad=(-0.4, 0.4),
                beta_range_rad=(-0.6, 0.6),
            )[0]  # fmt: skip
            if self.workspace_flags(sim, pose) == 0:
                return pose

    def start(self, sim: Simulation, rng: np.random.Generator, options: dict[str, np.ndarray]) -> None:
        if "start_pose" in options:
            self.workspace_error(sim, options["start_pose"], "start_pose")
        start = options["start_pose"] if "start_pose" in options else self._sample(sim, rng)
        if {"target_pose", "target_position_m"} <= set(options):
            raise ValueError("give target_pose or target_position_m, not both")
        target = options["target_pose"] if "target_pose" in options else self._sample(sim, rng)
        c = self.config
        kept = self._kept(target, start)
        if "target_pose" in options and not np.allclose(kept, target, rtol=0.0, atol=1e-9):
            raise ValueError(
                f"target_pose {target.tolist()} sets parts that this Reach does not match (orientation="
                f"{c.orientation}, fingers={c.fingers}): give them the start's values {kept.tolist()}, or pin only "
                "target_position_m"
            )
        if "target_position_m" in options:
            kept[:3] = options["target_position_m"]
        pinned = {"target_pose", "target_position_m"} & set(options)
        while not pinned and not (c.orientation and c.fingers):
            # Draw the position anew with what the agent does not control kept from the start: always reachable.
            kept[2] = rng.uniform(GEOMETRY.z_p_min, GEOMETRY.z_p_max) + GEOMETRY.n * np.cos(kept[3]) + sim.scene.z_m
            kept[:2] = rng.uniform(0.0, 1.0, 2) * sim.scene.layout.size_m
            if self.workspace_flags(sim, kept) == 0:
                break
        if pinned:  # drawn targets are safe by construction
            self.workspace_error(sim, kept, "target (with the parts the task does not match taken from the start)")
        sim.reset(magbot_poses=start[None])
        self.target_pose = kept
        self.goal = self._goal_of(kept)

    def _kept(self, target: np.ndarray, start: np.ndarray) -> np.ndarray:
        """``target`` with the orientation and the opening of ``start`` where the task does not match them."""
        kept = target.copy()
        kept[3:6] = kept[3:6] if self.config.orientation else start[3:6]
        kept[6] = kept[6] if self.config.fingers else start[6]
        return kept

    def _goal_of(self, pose: np.ndarray) -> np.ndarray:
        parts = [pose[:3]]
        if self.config.orientation:
            parts.append(_pose_rotation_6d(pose))
        if self.config.fingers:
            parts.append(pose[6:7])
        return np.concatenate(parts)

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        return self._goal_of(sim.magbots[0].gripper_pose())

    def observation(self, sim: Simulation) -> np.ndarray:
        return np.concatenate([self.goal, self.goal - self.achieved_goal(sim)])

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        rest = self.goal_size - 3  # rotation and opening parts of the goal
        low = np.concatenate([[-0.5, -0.5, -0.1], -np.ones(rest), -2 * np.ones(self.goal_size)])
        high = np.concatenate([[1.5, 1.5, 0.6], np.ones(rest), 2 * np.ones(self.goal_size)])
        return low, high

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray, success: np.ndarray) -> dict[str, np.ndarray]:
        c = self.config
        return {
            "distance": c.w_distance * rewards.distance(achieved[..., :3], desired[..., :3], 0.1),
            "success": c.w_success * success.astype(float),
        }

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        c = self.config
        ok = rewards.reached(achieved[..., :3], desired[..., :3], c.tolerance_m) > 0
        if c.orientation:
            # Columns of rotation matrices: |delta| < 2 sin(angle / 2) per column bounds the angle.
            ok &= rewards.reached(achieved[..., 3:9], desired[..., 3:9], 2 * np.sin(c.angle_tolerance_rad / 2)) > 0
        if c.fingers:
            ok &= np.abs(achieved[..., -1] - desired[..., -1]) <= c.finger_tolerance_m
        return ok

    def step_terms(self, sim: Simulation, collisions: Collisions, projection: float) -> dict[str, float]:
        terms = super().step_terms(sim, collisions, projection)
        terms["time"] = self.config.w_time * rewards.time_step()
        return terms


def _pose_rotation_6d(pose: np.ndarray) -> np.ndarray:
    alpha, beta, gamma = pose[3], pose[4], pose[5]
    ca, sa, cb, sb, cg, sg = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
    rz_g = np.array([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]])
    rx_a = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    rz_b = np.array([[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]])
    rotation = rz_g @ rx_a @ rz_b
    return rotation[:, :2].T.ravel()
