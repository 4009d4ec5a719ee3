"""Task base: what every task provides (scene, episode start, goals, reward terms, success) and shared helpers.

A task never builds models itself: it describes its scene with :class:`~magbot_rl.model.scene.SceneConfig`, and acts
on a :class:`~magbot_rl.sim.simulation.Simulation` through its public methods. Every task has one success function,
used by the reward, the termination and ``info["is_success"]``. Goal terms are functions of (achieved, desired)
goal batches so that goal-conditioned tasks can recompute rewards for relabelled goals (HER); the other terms are
stored per step in ``info``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from magbot_rl import rewards
from magbot_rl.model.constants import MOVER
from magbot_rl.model.scene import SceneConfig
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import TRACKING_MARGIN_M, Simulation

# Tasks keep movers this far inside the tiles, room for their tracking error.

SAFE_MOVER_SIZE_M = MOVER.mover_size_m + 2 * TRACKING_MARGIN_M
COLLISION_KINDS = Collisions.kinds()


def rotation_6d(quat: np.ndarray) -> np.ndarray:
    """First two columns of the rotation matrix of a (w, x, y, z) quaternion ``(6,)``: no sign flips."""
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array(
        [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y),
         2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)]
    )  # fmt: skip


def up_vector(quat: np.ndarray) -> np.ndarray:
    """The body z axis (red half's direction for the cube) in the world frame ``(3,)``."""
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


class Task:
    """Base of the tasks. Subclasses set ``name``, ``config_type`` and the hooks below."""

    name = ""
    config_type: type  # the frozen dataclass of the task's options
    default_axes: tuple[str, ...] = ("x", "y", "z")
    goal_conditioned = False  # Dict observations with achieved and desired goals (HER)
    needs_mode_switch = False  # the gripper action gets a mode component (> 0: single-track)
    max_episode_steps = 100
    goal_size = 3  # length of the goal vector

    def __init__(self, **options) -> None:
        fields = {f.name for f in dataclasses.fields(self.config_type)}
        unknown = sorted(set(options) - fields)
        if unknown:
            raise TypeError(f"{self.name} has no option {unknown}; task options: {sorted(fields)}")
        self.config = self.config_type(**options)
        self.goal = np.zeros(self.goal_size)

    def scene(self) -> SceneConfig:
        raise NotImplementedError

    def start(self, sim: Simulation, rng: np.random.Generator) -> None:
        """Randomise the episode: start pose, objects, goal (into ``self.goal``)."""
        raise NotImplementedError

    def before_step(self, sim: Simulation, step: int) -> None:
        """Command anything the task moves itself (traffic) before the agent's step is simulated."""

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        raise NotImplementedError

    def observation(self, sim: Simulation) -> np.ndarray:
        """Task part of the observation (objects, goal), float64, finite."""
        raise NotImplementedError

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def goal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of achieved and desired goals (goal-conditioned tasks)."""
        raise NotImplementedError

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray) -> dict[str, np.ndarray]:
        """Weighted reward terms that depend on the goals, ``(B, k)`` x2 -> ``{name: (B,)}``."""
        raise NotImplementedError

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        """The task's one success function, ``(B, k)`` x2, ``(B,)`` -> ``(B,)`` bool."""
        raise NotImplementedError

    def step_terms(self, sim: Simulation, collisions: Collisions, projection: float) -> dict[str, float]:
        """Weighted goal-independent terms of one step."""
        counts = collisions.counts()
        penalties = (
            self.config.w_collision * rewards.collision(np.array([counts[k] for k in COLLISION_KINDS]))
        ).tolist()
        terms = {f"collision_{kind}": p for kind, p in zip(COLLISION_KINDS, penalties)}
        terms["workspace"] = float(self.config.w_workspace * rewards.workspace(projection, 0.01))
        return terms

    def released(self, sim: Simulation) -> bool:
        """Whether the gripper holds nothing (no pad touches a cube)."""
        return True
