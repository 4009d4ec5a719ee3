"""Action maps: normalised actions in [-1, 1] turned into commands of one MagBot (ManiSkill-controller style).

Both maps integrate from the same place, the MagBot's last commanded (accepted) target, and both put that
target, relative to what is measured, into the observation, so that a policy sees what it commanded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np

from magbot_rl.model.kinematics import POSE_FIELDS

if TYPE_CHECKING:
    from magbot_rl.robot import CommandReport, MagBot

ACTION_MODES = ("gripper", "movers")
# How an action component becomes a move: "linear" (a times the full step) or "cubic" (a**3 times it: the same full
# step, and a resolution near zero that fine motions such as a grasp's last millimetres need).
ACTION_CURVES = ("linear", "cubic")
GRIPPER_STEP = dict(zip(POSE_FIELDS, (0.02, 0.02, 0.02, 0.1, 0.1, 0.1, 0.002)))  # full action per 40 ms step
MOVER_STEP = np.array([0.02, 0.02, 1.0])  # full action per step for a mover's x, y (m) and gamma (rad)
_TARGET_OBSERVATION_BOUND = 10.0  # commanded target minus measured, in full action steps, clipped to this


def validated_action(action, space: gym.spaces.Box) -> np.ndarray:
    """The action as float64 clipped into ``space``; ``ValueError`` for a wrong shape, NaN or inf."""
    action = np.asarray(action, dtype=float)
    if action.shape != space.shape:
        raise ValueError(f"action must have shape {space.shape}, got {action.shape}")
    if not np.isfinite(action).all():
        raise ValueError(f"action contains NaN or inf at {np.flatnonzero(~np.isfinite(action)).tolist()}")
    return np.clip(action, space.low, space.high)


def shaped(action: np.ndarray, curve: str) -> np.ndarray:
    """The share of a full step that ``action`` (in [-1, 1]) moves, under ``curve`` (:data:`ACTION_CURVES`)."""
    return action**3 if curve == "cubic" else action


def action_for(steps: np.ndarray, curve: str) -> np.ndarray:
    """The action moving ``steps`` full steps (clipped to one), the inverse of :func:`shaped`."""
    steps = np.clip(steps, -1.0, 1.0)
    return np.cbrt(steps) if curve == "cubic" else steps


@dataclass(frozen=True)
class GripperDeltaMap:
    """Deltas of chosen gripper-pose axes (a full action moves an axis by :data:`GRIPPER_STEP`), routed through
    the IK; with ``mode_switch`` a last component asks for single-track mode (> 0) or default mode."""

    axes: tuple[str, ...] = ("x", "y", "z")
    mode_switch: bool = False
    curve: str = "linear"  # one of ACTION_CURVES
    axis_index: np.ndarray = field(init=False, repr=False)  # (A,) pose indices of the axes
    axis_step: np.ndarray = field(init=False, repr=False)  # (A,) what a full action moves them (m, rad)
    space: gym.spaces.Box = field(init=False, repr=False)

    def __post_init__(self) -> None:
        unknown = [a for a in self.axes if a not in POSE_FIELDS]
        if unknown or not self.axes:
            raise ValueError(f"unknown axes {unknown}; choose a non-empty subset of {list(POSE_FIELDS)}")
        object.__setattr__(self, "axis_index", np.array([POSE_FIELDS.index(a) for a in self.axes]))
        object.__setattr__(self, "axis_step", np.array([GRIPPER_STEP[a] for a in self.axes]))
        n_action = len(self.axes) + int(self.mode_switch)
        object.__setattr__(self, "space", gym.spaces.Box(-1.0, 1.0, (n_action,), np.float32))

    def apply(self, magbot: MagBot, action: np.ndarray, checked: bool = False) -> CommandReport:
        """Command ``action`` ``(A [+ 1],)``; raises only for a malformed or non-finite action. ``checked``: it is
        what :func:`validated_action` returns already (as the native vector env checks a batch at once)."""
        action = action if checked else validated_action(action, self.space)
        candidate = magbot.gripper_target()
        candidate[self.axis_index] += shaped(action[: len(self.axes)], self.curve) * self.axis_step
        single_track = bool(action[-1] > 0) if self.mode_switch else None
        return magbot.command_gripper(candidate, single_track)

    def observation(self, magbot: MagBot) -> np.ndarray:
        """Commanded target minus measured pose on the acted axes, in full action steps ``(A,)``."""
        delta = (magbot.gripper_target() - magbot.gripper_pose())[self.axis_index] / self.axis_step
        return np.clip(delta, -_TARGET_OBSERVATION_BOUND, _TARGET_OBSERVATION_BOUND)

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(A,)`` x2 of :meth:`observation`."""
        bound = np.full(len(self.axes), _TARGET_OBSERVATION_BOUND)
        return -bound, bound


@dataclass(frozen=True)
class MoverDeltaMap:
    """Deltas of the three movers' x, y, gamma (a full action moves them by :data:`MOVER_STEP`), projected
    jointly onto what the linkage can follow (:meth:`magbot_rl.robot.MagBot.command_movers`)."""

    curve: str = "linear"  # one of ACTION_CURVES
    space: gym.spaces.Box = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "space", gym.spaces.Box(-1.0, 1.0, (9,), np.float32))

    def apply(self, magbot: MagBot, action: np.ndarray, checked: bool = False) -> CommandReport:
        """Command ``action`` ``(9,)`` (movers 1..3 x (x, y, gamma)); raises only for a malformed or non-finite
        action (``checked``: as :meth:`GripperDeltaMap.apply`)."""
        action = action if checked else validated_action(action, self.space)
        return magbot.command_movers(magbot.mover_targets() + shaped(action, self.curve).reshape(3, 3) * MOVER_STEP)

    def observation(self, magbot: MagBot) -> np.ndarray:
        """Commanded mover targets minus measured movers, in full action steps ``(9,)``."""
        delta = (magbot.mover_targets() - magbot.mover_poses()[:, [0, 1, 5]]) / MOVER_STEP
        return np.clip(delta.ravel(), -_TARGET_OBSERVATION_BOUND, _TARGET_OBSERVATION_BOUND)

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(9,)`` x2 of :meth:`observation`."""
        bound = np.full(9, _TARGET_OBSERVATION_BOUND)
        return -bound, bound


def make_action_map(action_mode: str, axes: tuple[str, ...], mode_switch: bool,
                    curve: str = "linear") -> GripperDeltaMap | MoverDeltaMap:  # fmt: skip
    """The map of an action mode (:data:`ACTION_MODES`) with an action curve (:data:`ACTION_CURVES`)."""
    if curve not in ACTION_CURVES:
        raise ValueError(f"unknown action_curve {curve!r}; allowed: {list(ACTION_CURVES)}")
    if action_mode == "gripper":
        return GripperDeltaMap(tuple(axes), mode_switch, curve)
    if action_mode == "movers":
        return MoverDeltaMap(curve)
    raise ValueError(f"unknown action_mode {action_mode!r}; allowed: {list(ACTION_MODES)}")
