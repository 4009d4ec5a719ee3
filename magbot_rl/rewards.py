"""Reward terms shared by the tasks: small pure functions, each bounded, vectorised over a leading batch axis.

Environments weight them (weights live in each task's config), report every weighted term in ``info`` as
``reward_<name>`` and sum them into the reward.
"""

from __future__ import annotations

import numpy as np


def distance(achieved: np.ndarray, desired: np.ndarray, scale_m: float) -> np.ndarray:
    """Closeness in [-1, 0]: -tanh(|achieved - desired| / scale) over the last axis, ``(..., k) -> (...)``."""
    delta = np.asarray(achieved) - np.asarray(desired)
    return -np.tanh(np.sqrt((delta * delta).sum(-1)) / scale_m)


def reached(achieved: np.ndarray, desired: np.ndarray, tolerance: float) -> np.ndarray:
    """1 where ``achieved`` is within ``tolerance`` of ``desired`` (Euclidean, last axis), else 0."""
    delta = np.asarray(achieved) - np.asarray(desired)
    return ((delta * delta).sum(-1) <= tolerance * tolerance).astype(float)


def alignment(up: np.ndarray, desired_up: np.ndarray) -> np.ndarray:
    """Orientation agreement in [0, 1] of two unit vectors: (1 + cos(angle)) / 2, ``(..., 3) -> (...)``."""
    return 0.5 * (1.0 + np.clip((np.asarray(up) * np.asarray(desired_up)).sum(-1), -1.0, 1.0))


def lift(height_m: np.ndarray, target_m: float) -> np.ndarray:
    """Share in [0, 1] of the target lift height reached."""
    return np.clip(np.asarray(height_m) / target_m, 0.0, 1.0)


def collision(count: np.ndarray) -> np.ndarray:
    """-1 where anything of this kind collided in the step, else 0."""
    return -np.minimum(np.asarray(count, dtype=float), 1.0)


def workspace(projection: np.ndarray, scale: float) -> np.ndarray:
    """Penalty in [-1, 0] for how far a command had to be projected onto the reachable set."""
    return -np.tanh(np.asarray(projection, dtype=float) / scale)


def progress(before_m: np.ndarray, after_m: np.ndarray, scale_m: float) -> np.ndarray:
    """Progress along a path in one step, in [-1, 1]: (after - before) / scale, clipped."""
    return np.clip((np.asarray(after_m) - np.asarray(before_m)) / scale_m, -1.0, 1.0)


def time_step() -> float:
    """-1 for every step taken (weight it by the cost of time)."""
    return -1.0
