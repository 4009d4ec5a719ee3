"""Task base: what every task provides (scene, episode start, goals, reward terms, success) and shared helpers.

A task never builds models itself: it describes its scene with :class:`~magbot_rl.model.scene.SceneConfig`, and acts
on a :class:`~magbot_rl.sim.simulation.Simulation` through its public methods. Every task has one success function,
used by the reward, the termination and ``info["is_success"]``. Goal terms are functions of (achieved, desired)
goal batches so that goal-conditioned tasks can recompute rewards for relabelled goals (HER); the other terms are
stored per step in ``info``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from magbot_rl import rewards
from magbot_rl.model.constants import MOVER
from magbot_rl.model.kinematics import check_workspace, describe_limits
from magbot_rl.model.scene import SceneConfig
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import TRACKING_MARGIN_M, Simulation

# Tasks keep movers this far inside the tiles, room for their tracking error.

SAFE_MOVER_SIZE_M = MOVER.mover_size_m + 2 * TRACKING_MARGIN_M
COLLISION_KINDS = Collisions.kinds()


@dataclass(frozen=True)
class ResetOption:
    """One key of ``reset(options=...)``: what it pins, its shape and its allowed range (per element)."""

    doc: str
    shape: tuple[int, ...] = ()
    low: float = -np.inf
    high: float = np.inf

    def validate(self, name: str, value) -> np.ndarray:
        """``value`` as a float array of this option's shape; ValueError naming what is allowed otherwise."""
        allowed = f"{self.doc}: shape {self.shape}, each in [{self.low:g}, {self.high:g}]"
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"reset option {name!r} must be numbers ({allowed}), got {value!r}") from None
        if array.shape != self.shape or not np.isfinite(array).all():
            raise ValueError(f"reset option {name!r} must be finite with {allowed}, got {value!r}")
        if (array < self.low).any() or (array > self.high).any():
            raise ValueError(f"reset option {name!r} is out of range ({allowed}), got {value!r}")
        return array


POSE_OPTION_DOC = "gripper pose (x, y, z, alpha, beta, gamma, f) in m/rad, inside the workspace"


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
    reset_options: dict[str, ResetOption] = {}  # what reset(options=...) can pin; the rest is drawn

    def __init__(self, **options) -> None:
        fields = {f.name for f in dataclasses.fields(self.config_type)}
        unknown = sorted(set(options) - fields)
        if unknown:
            raise TypeError(f"{self.name} has no option {unknown}; task options: {sorted(fields)}")
        self.config = self.config_type(**options)
        self.goal = np.zeros(self.goal_size)

    def scene(self) -> SceneConfig:
        raise NotImplementedError

    def check_options(self, options: dict | None) -> dict[str, np.ndarray]:
        """Validated ``reset(options=...)``: each key one of :attr:`reset_options`; ValueError otherwise."""
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict, got {type(options).__name__}")
        unknown = sorted(set(options) - set(self.reset_options))
        if unknown:
            allowed = {k: v.doc for k, v in self.reset_options.items()}
            raise ValueError(f"{self.name} has no reset option {unknown}; allowed: {allowed or 'none'}")
        return {k: self.reset_options[k].validate(k, v) for k, v in options.items()}

    def start(self, sim: Simulation, rng: np.random.Generator, options: dict[str, np.ndarray]) -> None:
        """Start the episode: start pose, objects, goal (into ``self.goal``), drawn from ``rng`` except what
        ``options`` (checked by :meth:`check_options`) pin; a pinned value that the task cannot start from raises
        ValueError before the scene moves."""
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

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray, success: np.ndarray) -> dict[str, np.ndarray]:
        """Weighted reward terms that depend on the goals, ``(B, k)`` x2 and the :meth:`success` of the same
        transitions ``(B,)`` -> ``{name: (B,)}``. The success is passed in, never recomputed here: a reward can only
        pay for a success the env reports."""
        raise NotImplementedError

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        """The task's one success function, ``(B, k)`` x2, ``(B,)`` -> ``(B,)`` bool; ``released``: the gripper
        holds nothing (see :meth:`released`)."""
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
        """Whether the gripper holds nothing (no pad touches a cube); stored per step as ``info["released"]``."""
        return not sim.scene.cubes or not any(sim.magbots[0].pad_contacts())

    @staticmethod
    def workspace_flags(sim: Simulation, pose: np.ndarray) -> int:
        """The limits (default mode) that a gripper ``pose`` breaks with its movers the tracking margin inside the
        tiles; 0 where it is a safe place to start or aim for."""
        return int(check_workspace(pose, False, sim.scene.layout, sim.scene.z_m, mover_size_m=SAFE_MOVER_SIZE_M))

    def workspace_error(self, sim: Simulation, pose: np.ndarray, what: str) -> None:
        """ValueError naming the broken limits if :meth:`workspace_flags` of ``pose`` is not 0."""
        flags = self.workspace_flags(sim, pose)
        if flags:
            raise ValueError(f"{what} {np.round(pose, 6).tolist()} breaks {describe_limits(flags)}")
