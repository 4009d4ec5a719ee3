"""Set-point generator between commanded targets and the movers' position controllers.

Every control period it moves each channel's set-point (a gripper pose routed through IK, or a mover's own
x, y, gamma) towards its target and returns the set-points of every physics step in the period. The rate of
the channel's coordinates is scaled so that every mover it drives keeps within :class:`MotionLimits`; mover
rates come from finite-difference Jacobians of the channel's map to the movers, so the limits hold through the IK.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

_PROBE = 1e-6  # finite-difference step of the Jacobians, in channel coordinates
_BRAKING_MARGIN = 0.8  # brake as if only this share of the acceleration limit were available
_TINY = 1e-300


@dataclass(frozen=True)
class MotionLimits:
    """Dynamics limits applied to every mover (SPEC §1; the paper drives the MagBot at 2 m/s and 10 m/s^2)."""

    speed_m_s: float = 2.0  # planar speed of a mover
    accel_m_s2: float = 10.0  # planar acceleration of a mover
    yaw_rate_rad_s: float = 40.0  # mover yaw rate; the full 17 mm finger stroke (54 rad) then takes ~1.5 s
    yaw_accel_rad_s2: float = 400.0  # mover yaw acceleration

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"MotionLimits.{name} must be a positive finite number, got {value}")


MoverMap = Callable[[np.ndarray], np.ndarray]
"""Maps channel coordinates ``(..., C, D)`` to mover set-points ``(..., C, M, 3)`` (x, y, gamma)."""

Jacobians = np.ndarray
"""Central-difference Jacobians of a mover map at the set-points: ``(C, M, 3, D)``."""


@functools.lru_cache(maxsize=8)
def _probe_offsets(n_coords: int) -> np.ndarray:
    """``(2D, D)``: +h e_d for every coordinate, then -h e_d."""
    return np.concatenate([np.eye(n_coords), -np.eye(n_coords)]) * _PROBE


def _jacobians_from_probes(movers: np.ndarray) -> Jacobians:
    """Jacobians from the mover set-points at ``q + h e_d`` then ``q - h e_d``, ``(2D, C, M, 3)``.

    At the platform's top height the map is clipped, so the central difference there is half the one-sided
    one, which still grows like the true derivative near the singular edge (linkage k3 vertical).
    """
    n_coords = len(movers) // 2
    return np.moveaxis((movers[:n_coords] - movers[n_coords:]) * (0.5 / _PROBE), 0, -1)


def mover_jacobians(to_movers: MoverMap, q: np.ndarray) -> Jacobians:
    """Jacobians of ``to_movers`` at the set-points ``q`` ``(C, D)``: ``(C, M, 3, D)``."""
    return _jacobians_from_probes(to_movers(q[None] + _probe_offsets(q.shape[-1])[:, None, :]))


def _mover_rates(jacobians: Jacobians, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest planar (m) and yaw (rad) mover change for a channel change ``direction`` (C, D): (C,), (C,)."""
    rates = np.matmul(jacobians, direction[:, None, :, None])[..., 0]  # (C, M, 3)
    planar = rates[..., 0] * rates[..., 0] + rates[..., 1] * rates[..., 1]
    return np.sqrt(planar.max(-1)), np.abs(rates[..., 2]).max(-1)


@functools.lru_cache(maxsize=8)
def _substep_times(period_s: float, n_substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Times of the ends of the physics steps ``(n, 1, 1)`` (s) and t^2 / (2 T) for the same steps."""
    t = (np.arange(1, n_substeps + 1) * (period_s / n_substeps))[:, None, None]
    return t, t * t / (2.0 * period_s)


def plan_period(
    q: np.ndarray,
    v: np.ndarray,
    target: np.ndarray,
    to_movers: MoverMap,
    limits: MotionLimits,
    period_s: float,
    n_substeps: int,
    jacobians: Jacobians | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Jacobians]:
    """Advance C channels by one control period.

    ``q``, ``v``, ``target``: ``(C, D)`` set-points, their rates (units/s) and goals; ``jacobians`` at ``q``
    from the previous call (computed when omitted). Returns the set-points at the end of each physics step
    ``(n_substeps, C, D)``, the rates at the end of the period ``(C, D)``, the mover set-points at the start
    and after each step ``(n_substeps + 1, C, M, 3)``, and the Jacobians at the new set-point. Within a
    period the coordinates move with constant acceleration, which is what the limits are checked against.
    """
    if jacobians is None:
        jacobians = mover_jacobians(to_movers, q)
    error = target - q
    distance = np.sqrt((error * error).sum(-1))
    planar, yaw = _mover_rates(jacobians, error / np.maximum(distance, _TINY)[:, None])  # per unit distance
    seconds_per_unit = np.maximum(planar / limits.speed_m_s, yaw / limits.yaw_rate_rad_s) + _TINY
    braking = _BRAKING_MARGIN / (np.maximum(planar / limits.accel_m_s2, yaw / limits.yaw_accel_rad_s2) + 1e-12)
    direction = error / np.maximum(distance, _TINY)[:, None]
    # Highest end-of-period speed from which the discrete scheme still stops at the target: the distance left
    # after this period, dist - (v + w) T / 2, must cover w^2 / (2 a) + w T / 2.
    closing = (v * direction).sum(-1)
    room = np.maximum(distance - closing * (period_s / 2), 0.0)
    stop_speed = np.sqrt((braking * period_s) ** 2 + 2.0 * braking * room) - braking * period_s
    speed = np.minimum(1.0 / seconds_per_unit, stop_speed)
    change = direction * speed[:, None] - v
    planar_dv, yaw_dv = _mover_rates(jacobians, change)
    excess = np.maximum(planar_dv / (limits.accel_m_s2 * period_s), yaw_dv / (limits.yaw_accel_rad_s2 * period_s))
    v_next = v + change / np.maximum(excess, 1.0)[:, None]
    t, half_t_squared = _substep_times(period_s, n_substeps)
    q_sub = q + v * t + (v_next - v) * half_t_squared
    probes = q_sub[-1] + _probe_offsets(q.shape[-1])[:, None, :]
    movers = to_movers(np.concatenate([q[None], q_sub, probes], axis=0))
    return q_sub, v_next, movers[: n_substeps + 1], _jacobians_from_probes(movers[n_substeps + 1 :])
