"""Set-point generator between commanded targets and the movers' position controllers.

Every control period it moves each channel's set-point towards its target and returns the set-points of every
physics step of the period. A channel is either a MagBot's gripper pose, in linkage coordinates
``(x, y, theta, alpha, beta, gamma, f)`` and routed through the IK (theta: linkage k3's angle, smooth through
both modes), or one mover's own ``(x, y, gamma)``. The
channel's speed is chosen so that every mover it drives keeps within :class:`MotionLimits`: mover velocities
come from finite-difference Jacobians of the channel's map to the movers, and the bend of that map (rotations
move movers on arcs) caps the speed by the centripetal acceleration it causes.

The planner is compiled with numba: it evaluates the map some 60 times per period per channel, and NumPy's
per-call overhead would cost more than the physics it drives. Its IK is
:func:`magbot_rl.model.kinematics.ik_linkage_point`.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass, field, fields

import numba
import numpy as np

from magbot_rl.model.constants import GEOMETRY, MagBotGeometry
from magbot_rl.model.kinematics import ik_constants, ik_linkage_point

_PROBE = 1e-6  # finite-difference step of the Jacobians, in channel coordinates
_BEND_PROBE = 1e-4  # step of the second difference along the direction of motion
_BRAKING_MARGIN = 0.8  # brake as if only this share of the available acceleration were there
_CENTRIPETAL_SHARE = 0.5  # most of the acceleration limit that may go into following a bend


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

    @classmethod
    def from_mapping(cls, overrides: dict | None) -> MotionLimits:
        """The defaults with ``overrides`` (field name -> value) applied; ValueError naming the fields."""
        if overrides is None:
            return cls()
        names = [f.name for f in fields(cls)]
        if not isinstance(overrides, dict) or set(overrides) - set(names):
            raise ValueError(f"motion_limits must be a mapping with keys from {names}, got {overrides!r}")
        return cls(**{k: float(v) for k, v in overrides.items()})

    @functools.cached_property
    def array(self) -> np.ndarray:
        """``(4,)`` speed, acceleration, yaw rate, yaw acceleration (shared: never write to it)."""
        return np.array([self.speed_m_s, self.accel_m_s2, self.yaw_rate_rad_s, self.yaw_accel_rad_s2])


class ChannelKind(enum.IntEnum):
    """How a channel's coordinates map to mover set-points."""

    MOVER = 0  # (x, y, gamma) of one mover, the identity
    MAGBOT = 1  # linkage coordinates of one MagBot -> its three movers through the IK (and its platform height)


@numba.njit(cache=True, nogil=True)
def _map_point(kind: int, q: np.ndarray, constants: np.ndarray, out: np.ndarray) -> None:
    """Mover set-points ``out`` (M, 3) of one channel at coordinates ``q``.

    A MagBot channel has a fourth row that stands for the platform: (0, z_p, 0). Its height changes fastest
    where linkage k3 leans most (a mode switch from the lowest pose), and the movers must carry it, so its speed
    and acceleration are held to the movers' limits too."""
    if kind == 0:
        out[0, 0], out[0, 1], out[0, 2] = q[0], q[1], q[2]
    else:
        ik_linkage_point(q, constants, out)
        if out.shape[0] > 3:
            out[3, 0], out[3, 1], out[3, 2] = 0.0, constants[1] + constants[2] * math.cos(q[2]), 0.0


@numba.njit(cache=True, nogil=True)
def _local_map(kind, q, v, constants, jacobian, work):
    """Central-difference Jacobian ``jacobian`` (M, 3, D) at ``q`` and the bend along ``v``: the largest planar
    second derivative of a mover (m per unit^2)."""
    n_coords, n_movers = q.shape[0], jacobian.shape[0]
    probe = work[3, 0, :n_coords]
    plus, minus, centre = work[0], work[1], work[2]
    for d in range(n_coords):
        probe[d] = q[d]
    for d in range(n_coords):
        probe[d] = q[d] + _PROBE
        _map_point(kind, probe, constants, plus)
        probe[d] = q[d] - _PROBE
        _map_point(kind, probe, constants, minus)
        probe[d] = q[d]
        for m in range(n_movers):
            for k in range(3):
                jacobian[m, k, d] = (plus[m, k] - minus[m, k]) * (0.5 / _PROBE)
    speed = 0.0
    for d in range(n_coords):
        speed += v[d] * v[d]
    if speed == 0.0:
        return 0.0
    step = _BEND_PROBE / math.sqrt(speed)
    for d in range(n_coords):
        probe[d] = q[d] + v[d] * step
    _map_point(kind, probe, constants, plus)
    for d in range(n_coords):
        probe[d] = q[d] - v[d] * step
    _map_point(kind, probe, constants, minus)
    _map_point(kind, q, constants, centre)
    bend = 0.0
    for m in range(n_movers):
        bx = plus[m, 0] + minus[m, 0] - 2.0 * centre[m, 0]
        by = plus[m, 1] + minus[m, 1] - 2.0 * centre[m, 1]
        bend = max(bend, math.sqrt(bx * bx + by * by) / _BEND_PROBE**2)
    return bend


@numba.njit(cache=True, nogil=True)
def _largest_rates(jacobian, direction):
    """Largest planar (m) and yaw (rad) mover change for a channel change ``direction``."""
    planar, yaw = 0.0, 0.0
    for m in range(jacobian.shape[0]):
        rx, ry, rg = 0.0, 0.0, 0.0
        for d in range(direction.shape[0]):
            rx += jacobian[m, 0, d] * direction[d]
            ry += jacobian[m, 1, d] * direction[d]
            rg += jacobian[m, 2, d] * direction[d]
        planar, yaw = max(planar, math.sqrt(rx * rx + ry * ry)), max(yaw, abs(rg))
    return planar, yaw


@numba.njit(cache=True, nogil=True)
def _integrate(kind, q, v, v_next, constants, period_s, lower, upper, q_sub, movers):
    """Set-points at the end of every step under constant acceleration, kept within the bounds, and their
    movers (start included)."""
    n_substeps = q_sub.shape[0]
    _map_point(kind, q, constants, movers[0])
    for step in range(n_substeps):
        t = (step + 1) * period_s / n_substeps
        half_t_squared = t * t / (2.0 * period_s)
        for d in range(q.shape[0]):
            value = q[d] + v[d] * t + (v_next[d] - v[d]) * half_t_squared
            q_sub[step, d] = min(max(value, lower[d]), upper[d])
        _map_point(kind, q_sub[step], constants, movers[step + 1])


@numba.njit(cache=True, nogil=True)
def _plan_kernel(kind, q, v, target, constants, limits, period_s, lower, upper, jacobians, bends,
                 q_sub, v_next, movers, target_velocity):  # fmt: skip
    """Compiled body of :func:`plan_period`; updates ``jacobians`` and ``bends`` to the end of the period.

    A target moving at ``target_velocity`` (C, D) is approached as a still one in the frame that moves with it: the
    set-point closes in to arrive at the target's speed rather than to stop there (zero: an ordinary target)."""
    speed_limit, accel_limit, yaw_rate_limit, yaw_accel_limit = limits[0], limits[1], limits[2], limits[3]
    n_coords = q.shape[1]
    work = np.empty((4, max(movers.shape[2], 3), max(n_coords, 3)))
    direction, change = np.empty(n_coords), np.empty(n_coords)
    for c in range(q.shape[0]):
        jacobian = jacobians[c]
        distance, speed_now, closing = 0.0, 0.0, 0.0
        for d in range(n_coords):
            distance += (target[c, d] - q[c, d]) ** 2
            speed_now += v[c, d] ** 2
        distance, speed_now = math.sqrt(distance), math.sqrt(speed_now)
        for d in range(n_coords):
            direction[d] = (target[c, d] - q[c, d]) / distance if distance > 0.0 else 0.0
            closing += (v[c, d] - target_velocity[c, d]) * direction[d]
        if speed_now == 0.0 and distance > 0.0:  # from rest the bend that matters is the one towards the target
            bends[c] = _local_map(kind, q[c], direction, constants, jacobian, work)
        planar, yaw = _largest_rates(jacobian, direction)  # mover motion per unit of channel distance
        # Top speed: the mover speed limits, and the bend of the map, whose centripetal acceleration
        # bend * s^2 may take only a share of the acceleration limit.
        top = 1.0 / max(planar / speed_limit, yaw / yaw_rate_limit, 1e-300)
        top = min(top, math.sqrt(_CENTRIPETAL_SHARE * accel_limit / max(bends[c], 1e-12)))
        # What is left of the acceleration limit for speeding up and braking, at the current speed.
        tangential = max(accel_limit - bends[c] * speed_now**2, (1.0 - _CENTRIPETAL_SHARE) * accel_limit)
        braking = _BRAKING_MARGIN / (max(planar / tangential, yaw / yaw_accel_limit) + 1e-12)
        # Highest end-of-period speed from which the discrete scheme still stops at the target: the distance
        # left after this period, dist - (v + w) T / 2, must cover w^2 / (2 a) + w T / 2.
        room = max(distance - closing * period_s / 2.0, 0.0)
        speed = min(top, math.sqrt((braking * period_s) ** 2 + 2.0 * braking * room) - braking * period_s)
        # The rate change must respect the acceleration limits in mover terms.
        for d in range(n_coords):
            change[d] = direction[d] * speed + target_velocity[c, d] - v[c, d]
        planar_dv, yaw_dv = _largest_rates(jacobian, change)
        excess = max(planar_dv / (tangential * period_s), yaw_dv / (yaw_accel_limit * period_s), 1.0)
        for d in range(n_coords):
            v_next[c, d] = v[c, d] + change[d] / excess
        for attempt in range(3):
            _integrate(kind, q[c], v[c], v_next[c], constants, period_s, lower, upper, q_sub[:, c], movers[:, c])
            bends[c] = _local_map(kind, q_sub[-1, c], v_next[c], constants, jacobian, work)
            # The limits above hold for the map at the start; it bends within a period, so check the end speed
            # and, when speeding up, the end acceleration (rate change plus centripetal part) with the map at the
            # end, and where either is too high, slow the period down.
            planar_end, yaw_end = _largest_rates(jacobian, v_next[c])
            overspeed = max(planar_end / speed_limit, yaw_end / yaw_rate_limit)
            speed_next = 0.0
            for d in range(n_coords):
                change[d] = v_next[c, d] - v[c, d]
                speed_next += v_next[c, d] ** 2
            planar_dv, yaw_dv = _largest_rates(jacobian, change)
            accel_end = planar_dv / period_s + bends[c] * speed_next
            overaccel = max(accel_end / accel_limit, yaw_dv / (yaw_accel_limit * period_s))
            speeding_up = speed_next > speed_now * speed_now
            if (overspeed <= 1.0 and (overaccel <= 1.0 or not speeding_up)) or attempt == 2:
                break
            scale = max(overspeed, 1.0)
            shrink = overaccel * 1.02 if speeding_up and overaccel > 1.0 else 1.0
            for d in range(n_coords):
                v_next[c, d] = (v[c, d] + change[d] / shrink) / scale
        for d in range(n_coords):  # a set-point resting on a bound stops there
            end = q_sub[-1, c, d]
            if (end <= lower[d] and v_next[c, d] < 0.0) or (end >= upper[d] and v_next[c, d] > 0.0):
                v_next[c, d] = 0.0


@dataclass
class Channels:
    """Set-point state of C channels of one kind, carried from period to period."""

    kind: ChannelKind
    q: np.ndarray  # (C, D) set-points
    v: np.ndarray  # (C, D) their rates (units/s)
    target: np.ndarray  # (C, D) goals
    lower: np.ndarray  # (D,) bounds of the coordinates, never crossed
    upper: np.ndarray  # (D,)
    constants: np.ndarray = field(default_factory=ik_constants)  # IK geometry numbers
    jacobians: np.ndarray | None = None  # (C, M, 3, D) at q, None until first computed
    bends: np.ndarray | None = None  # (C,)
    target_velocity: np.ndarray | None = None  # (C, D) rates the targets move at (units/s); None: they stand still

    @property
    def n_movers(self) -> int:
        """Rows of the channel's map: movers, and for a MagBot the platform's height as a fourth."""
        return 4 if self.kind == ChannelKind.MAGBOT else 1


def plan_period(
    channels: Channels, limits: MotionLimits, period_s: float, n_substeps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Advance all channels by one control period; updates ``channels.q`` and ``channels.v`` in place.

    Returns the set-points at the end of each physics step ``(n_substeps, C, D)`` and the mover set-points at
    the start and after each step ``(n_substeps + 1, C, M, 3)`` (M = 3 movers per MagBot, 1 per mover). Within a
    period the coordinates move with constant acceleration.
    """
    c, n_coords, m = channels.q.shape[0], channels.q.shape[1], channels.n_movers
    constants = channels.constants
    if channels.jacobians is None:
        channels.jacobians, channels.bends = np.empty((c, m, 3, n_coords)), np.empty(c)
        work = np.empty((4, max(m, 3), max(n_coords, 3)))
        for i in range(c):
            channels.bends[i] = _local_map(
                int(channels.kind), channels.q[i], channels.v[i], constants, channels.jacobians[i], work
            )
    q_sub = np.empty((n_substeps, c, n_coords))
    movers = np.empty((n_substeps + 1, c, m, 3))
    v_next = np.empty_like(channels.v)
    target_velocity = channels.target_velocity if channels.target_velocity is not None else np.zeros_like(channels.q)
    _plan_kernel(
        int(channels.kind), channels.q, channels.v, channels.target, constants, limits.array,
        period_s, channels.lower, channels.upper, channels.jacobians, channels.bends, q_sub, v_next, movers,
        target_velocity,
    )  # fmt: skip
    channels.q, channels.v = q_sub[-1].copy(), v_next
    return q_sub, movers[:, :, :3]


def map_points(kind: ChannelKind, coords: np.ndarray, geometry: MagBotGeometry = GEOMETRY) -> np.ndarray:
    """The compiled channel map on a batch ``(N, D) -> (N, M, 3)`` (for tests and diagnostics)."""
    coords = np.ascontiguousarray(coords, dtype=float)
    out = np.empty((len(coords), 3 if kind == ChannelKind.MAGBOT else 1, 3))  # the movers only
    constants = ik_constants(geometry)
    for i in range(len(coords)):
        _map_point(int(kind), coords[i], constants, out[i])
    return out
