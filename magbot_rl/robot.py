"""Handles on the robots of a simulation: ``sim.magbots[b]`` (a Gripper MagBot and its three movers) and
``sim.movers[k]`` (any mover; free movers take commands of their own).

A handle owns its controller state (the set-point channel, the mode, raw mover control), its commands, which
are projected so that every 1 ms set-point on the way keeps the movers on the tiles, out of obstacles and apart
(:mod:`magbot_rl.control.safety`), and its measurements, including the proprioceptive observation. Handles know
nothing of rewards or tasks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from magbot_rl.control.planner import ChannelKind, Channels
from magbot_rl.model.constants import GEOMETRY
from magbot_rl.model.kinematics import (
    MOVER_FIELDS,
    POSE_FIELDS,
    forward_kinematics,
    from_linkage_coordinates,
    mover_distances,
    movers_from_linkage_coordinates,
    require_finite,
    to_linkage_coordinates,
)

if TYPE_CHECKING:
    from magbot_rl.sim.simulation import Simulation

# Linkage coordinates (x, y, theta, alpha, beta, gamma, f) never leave these bounds (theta < 0: single-track).
LINKAGE_LOWER = np.array(
    [-np.inf, -np.inf, -GEOMETRY.theta_max_rad, GEOMETRY.alpha_min_rad, -np.inf, -np.inf, 0.0]
)  # fmt: skip
LINKAGE_UPPER = np.array(
    [np.inf, np.inf, GEOMETRY.theta_max_rad, GEOMETRY.alpha_max_rad, np.inf, np.inf, GEOMETRY.finger_opening_max_m]
)  # fmt: skip
_D12_RANGE_M = tuple(mover_distances(np.array([GEOMETRY.z_p_max, GEOMETRY.z_p_min]))[0])  # the linkage's reach
_RATE_PROBE_S = 1e-4  # time step of the finite difference that turns a pose rate into linkage-coordinate rates
_YAW_WEIGHT_M_PER_RAD = 0.01  # how a mover's yaw error counts in the strain, next to its planar error


@dataclass(frozen=True)
class CommandReport:
    """What became of a command.

    ``projection``: how far the request was moved to be safe and reachable (norm of the pose change in m and
    rad; for mover commands the strain below), plus 1 where a requested mode switch was refused. ``refused``:
    nothing of the request could be taken: the target is the current set-point (the robot stops there).
    ``mode_refused``: an explicitly requested mode switch could not get through the top height this time.
    ``reason``: where realism's rotation zones cut the command short, which mover would have turned where.
    ``strain_m``: for mover commands, how far the proposed movers are from the ones commanded (norm over the
    three movers of the planar error in m, plus 0.01 m per rad of yaw error); ``mover_strains_m`` the same per
    mover (its planar error plus 0.01 m per rad of its yaw error).
    """

    projection: float = 0.0
    refused: bool = False
    mode_refused: bool = False
    strain_m: float = 0.0
    mover_strains_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    reason: str = ""  # why the command was cut short or refused beyond the safety projection (rotation zones)


class Mover:
    """One mover of the floor. Free movers take (x, y, gamma) commands; a MagBot's movers are commanded through
    their MagBot (``command_unsafe`` aside, which pulls on the linkage as it likes)."""

    def __init__(self, sim: Simulation, index: int, owner: int | None) -> None:
        self._sim, self.index, self.owner = sim, index, owner
        self.name = f"mover{index}"

    def pose(self) -> np.ndarray:
        """Measured pose ``(6,)``: x, y, z (m), alpha, beta, gamma (rad, gamma multi-turn); with realism's noise."""
        return self._sim.data.qpos[self._sim._index.mover_qpos[self.index]] + self._sim._realism.pose_noise[self.index]

    def velocity(self) -> np.ndarray:
        """Velocity ``(6,)`` in m/s and rad/s, axes as :meth:`pose`."""
        return self._sim.data.qvel[self._sim._index.mover_dof[self.index]].copy()

    def wrench(self) -> np.ndarray:
        """Force (N) and torque (N m) ``(6,)`` its low-level control applies, levitation included; with realism's
        noise and drift."""
        sim = self._sim
        return sim.data.qfrc_actuator[sim._index.mover_dof[self.index]] + sim._realism.wrench_noise[self.index]

    def setpoint(self) -> np.ndarray:
        """Current (x, y, gamma) set-point ``(3,)``."""
        return self._sim._mover_q[self.index].copy()

    def command(self, target: np.ndarray) -> CommandReport:
        """Send a free mover towards ``target`` (x, y, gamma) ``(3,)``, shortened so that its footprint (with the
        simulation's workspace margin) stays on the tiles along the whole way."""
        if self.owner is not None and self._sim.magbots[self.owner].docked is None:
            raise ValueError(
                f"mover {self.index} carries MagBot {self.owner}: command it through sim.magbots[{self.owner}] "
                "(command_movers projects the three movers onto the linkage), or dock the MagBot first"
            )
        target = require_finite(target, "target", MOVER_FIELDS).reshape(3)
        sim, channels = self._sim, self._sim._mover_channels
        start = channels.q[self.index]
        accepted, refused = sim._shortened(0, start, target)
        accepted, reason, stopped = sim._within_rotation_zones(start, accepted, lambda path: path[:, None, :])
        refused = refused or stopped
        channels.target[self.index] = accepted
        sim._unchecked_movers[self.index] = False
        return CommandReport(float(np.linalg.norm(target - accepted)), refused, reason=reason)

    def command_altitude(self, altitude_m: float) -> None:
        """Fly at ``altitude_m`` above the tiles (see :meth:`Simulation.command_flight_altitudes`)."""
        self._sim.command_flight_altitudes([self.index], altitude_m)

    def command_unsafe(self, target: np.ndarray) -> None:
        """Raw (x, y, gamma) target ``(3,)``, motion-limited but checked for nothing: it may leave the tiles, and
        on a MagBot's mover it pulls the linkage apart. The MagBot then leaves pose control until its next
        gripper command (which resumes from where its movers are, if the linkage can be there). For experiments."""
        target = require_finite(target, "target", MOVER_FIELDS).reshape(3)
        if self.owner is not None:
            self._sim.magbots[self.owner]._raw = True
        self._sim._mover_channels.target[self.index] = target
        self._sim._unchecked_movers[self.index] = True


class MagBot:
    """One Gripper MagBot and its movers ``3 b .. 3 b + 2``: commands, measurements, proprioception."""

    def __init__(self, sim: Simulation, index: int) -> None:
        self._sim, self.index = sim, index
        self.name = f"magbot{index}"
        self.mover_indices = (3 * index, 3 * index + 1, 3 * index + 2)
        self._rows = slice(3 * index, 3 * index + 3)
        self.braking_periods = 0  # periods since the start in which it braked instead of heading for its target
        self.docked: int | None = None  # the docking station it is parked at, if any

    @property
    def movers(self) -> tuple[Mover, Mover, Mover]:
        """Its three movers' handles."""
        return tuple(self._sim.movers[k] for k in self.mover_indices)

    # ------------------------------------------------------------------ controller state
    def _reset(self, pose: np.ndarray, single_track: bool) -> None:
        coords = to_linkage_coordinates(pose, single_track, self._sim.scene.z_m)
        self._channel = Channels(
            ChannelKind.MAGBOT, coords[None].copy(), np.zeros((1, 7)), coords[None].copy(), LINKAGE_LOWER,
            LINKAGE_UPPER,
        )  # fmt: skip
        self._set_target(coords.copy())
        self._fallback = coords[None].copy()  # (1, 7) where it brakes to when the way to the target is not clear
        self._mode = bool(single_track)  # mode of the target
        self._raw = False  # driven by raw mover commands
        self._target_velocity: np.ndarray | None = None  # linkage-coordinate rates of the target, next period only

    def _require_carried(self) -> None:
        if self.docked is not None:
            raise ValueError(
                f"MagBot {self.index} is docked at station {self.docked}: its movers are free "
                f"(sim.movers[k].command) until sim.undock({self.docked}, movers) picks it up"
            )

    def _dock(self, station: int) -> None:
        """Parked: its movers are free (their own channels plan them) until :meth:`_undock`."""
        self.docked, self._raw = station, True

    def _undock(self, movers: tuple[int, int, int], pose: np.ndarray, single_track: bool) -> None:
        """Carried again, by ``movers`` for legs 1..3 (an order of its own), from ``pose``."""
        self.mover_indices = tuple(movers)
        own = tuple(range(3 * self.index, 3 * self.index + 3))
        self._rows = slice(3 * self.index, 3 * self.index + 3) if self.mover_indices == own else np.array(movers)
        self.docked = None
        self._reset(pose, single_track)

    def _restore_movers(self) -> None:
        """Its movers as built (at a simulation reset)."""
        self.mover_indices = (3 * self.index, 3 * self.index + 1, 3 * self.index + 2)
        self._rows = slice(3 * self.index, 3 * self.index + 3)
        self.docked = None

    def _set_target(self, coords: np.ndarray) -> None:
        """Accept a command (linkage coordinates); the pose and movers it stands for are worked out once."""
        self._target = coords  # the accepted command
        self._target_pose = from_linkage_coordinates(coords, self._sim.scene.z_m)[0]
        self._target_movers: np.ndarray | None = None  # its movers, when first asked for

    def _resume_pose_control(self) -> None:
        channels, z_m = self._sim._mover_channels, self._sim.scene.z_m
        movers, rates = channels.q[self._rows], channels.v[self._rows]
        try:
            pose, single_track = forward_kinematics(movers, z_m, self._channel.q[0, 5])  # gamma on the same turn
        except ValueError as error:
            raise ValueError(
                f"MagBot {self.index}'s movers are not where its linkage can be after raw mover commands: {error}; "
                "reset the simulation"
            ) from None
        ahead, _ = forward_kinematics(movers + 1e-6 * rates, z_m, pose[5])
        self._reset(pose, bool(single_track))
        coords = self._channel.q[0]
        self._channel.v[0] = (to_linkage_coordinates(ahead, bool(single_track), z_m) - coords) / 1e-6

    def _plan_period(self) -> np.ndarray | None:
        """Mover set-points of the next period ``(steps + 1, 3, 3)``, checked at every step; None when raw.

        The period towards the target is taken only where it and braking to a halt after it are clean; otherwise
        the MagBot carries on along the braking path checked before (``Simulation._plan_checked``)."""
        if self._raw:
            return None
        self._channel.target[0] = self._target
        if self._target_velocity is not None:
            self._channel.target_velocity = self._target_velocity[None]
            self._target_velocity = None  # a streamed pose's rate holds for one period: the next command renews it
        else:
            self._channel.target_velocity = None  # a target that stands still
        movers, braked = self._sim._plan_checked(self._channel, self._fallback, np.ones(1, dtype=bool))
        self.braking_periods += braked
        return movers[:, 0]

    # ------------------------------------------------------------------ commands
    def command_gripper(
        self, pose: np.ndarray, single_track: bool | None = None, velocity: np.ndarray | None = None
    ) -> CommandReport:
        """Send the gripper towards ``pose`` (7,) through the IK, in mode ``single_track`` (None: keep it).

        ``velocity`` (7,) (m/s, rad/s; the opening in m/s) streams a trajectory: ``pose`` is where it is at the
        start of the coming period and ``velocity`` how fast it moves on. The planner then follows the moving target
        through the period (it closes in on it in the frame that moves with it) instead of stopping at each pose,
        which lags a streamed path by about a period's travel. It holds for one period; where the pose is cut short
        it is dropped.

        The pose is clipped into the box limits (alpha, finger opening, platform height), then shortened along
        the straight path in linkage coordinates from the current set-point until every point on the way keeps
        the movers on the tiles (with the simulation's margin) and apart and the finger tips above the tiles. A
        mode switch is the same straight path: linkage k3 swings through the vertical, where the modes meet.
        Raises ``ValueError`` only for a malformed or non-finite pose, or a mode that is not a bool.
        """
        self._require_carried()
        pose = require_finite(pose, "pose", POSE_FIELDS).reshape(7)
        rate = None if velocity is None else require_finite(velocity, "velocity", POSE_FIELDS).reshape(7)
        if single_track is not None and not isinstance(single_track, bool | np.bool_):
            raise ValueError(f"single_track must be True, False or None (keep the mode), got {single_track!r}")
        if self._raw:
            self._resume_pose_control()
        sim, channel = self._sim, self._channel
        requested = single_track is not None
        mode = bool(single_track) if requested else self._mode
        request = pose.copy()
        request[3] = min(max(request[3], GEOMETRY.alpha_min_rad), GEOMETRY.alpha_max_rad)
        request[6] = min(max(request[6], 0.0), GEOMETRY.finger_opening_max_m)
        target = to_linkage_coordinates(request, mode, sim.scene.z_m)
        accepted, refused = sim._shortened(1, channel.q[0], target)
        accepted, reason, stopped = sim._within_rotation_zones(channel.q[0], accepted, movers_from_linkage_coordinates)
        refused = refused or stopped
        self._set_target(accepted)
        self._target_velocity = None
        if velocity is not None and rate.any() and np.array_equal(accepted, target):
            ahead = to_linkage_coordinates(request + _RATE_PROBE_S * rate, mode, sim.scene.z_m)
            target_rate = (ahead - target) / _RATE_PROBE_S
            # The set-point carries on past the pose at that rate: with rotation zones, only where the zones allow
            # the period's travel beyond it too.
            beyond = target + sim.control_period_s * target_rate
            if not sim._within_rotation_zones(target, beyond, movers_from_linkage_coordinates)[1]:
                self._target_velocity = target_rate
        accepted_mode = bool(accepted[2] < 0.0 or (accepted[2] == 0.0 and mode))
        # A refused request falls back to the mode the target is in; without a request a switch under way goes on
        # being aimed for, even where this command's way stops short of the top height.
        mode_refused = requested and accepted_mode != mode
        self._mode = accepted_mode if requested else mode
        projection = float(np.linalg.norm(pose - self._target_pose)) + float(mode_refused)
        return CommandReport(projection, refused, mode_refused, reason=reason)

    def command_movers(self, targets: np.ndarray) -> CommandReport:
        """Send its three movers towards (x, y, gamma) targets ``(3, 3)``, projected jointly onto the linkage.

        The mover 1-2 distance is clipped into the linkage's range and mover 3 goes where the linkage puts it;
        the pose they stand for is then commanded as :meth:`command_gripper` does, so the movers move along the
        linkage's own path. Mover 3 carried across to the other side (by more than 1 mm) with the platform
        within 2 mm of its top height asks for the other mode. ``strain_m`` says how far the proposal was from
        the movers commanded.
        """
        self._require_carried()
        targets = require_finite(targets, "targets", MOVER_FIELDS)
        if targets.shape != (3, 3):
            raise ValueError(f"targets must have shape (3, 3) (movers 1..3 x (x, y, gamma)), got {targets.shape}")
        if self._raw:  # the heading and mode to project with are where the movers are now
            self._resume_pose_control()
        pose, mode = self._nearest_linkage_pose(targets)
        report = self.command_gripper(pose, mode)
        commanded = self.mover_targets()
        strain = _strain_m(targets, commanded)
        delta = targets - commanded
        per_mover = np.linalg.norm(delta[:, :2], axis=1) + _YAW_WEIGHT_M_PER_RAD * np.abs(delta[:, 2])
        per_mover = tuple(per_mover.tolist())
        return CommandReport(strain, report.refused, report.mode_refused, strain, per_mover, report.reason)

    def command_flight_altitudes(self, altitudes_m: np.ndarray) -> None:
        """Fly its movers 1..3 at ``altitudes_m`` ``(3,)`` (m) above the tiles (see
        :meth:`Simulation.command_flight_altitudes`): the paper lifts movers 1 and 2 to 3.5 mm to turn the fingers."""
        self._sim.command_flight_altitudes(list(self.mover_indices), altitudes_m)

    def command_movers_unsafe(self, targets: np.ndarray) -> None:
        """Raw targets ``(3, 3)`` for its movers, not projected: they may pull the linkage apart (see
        :meth:`Mover.command_unsafe`). For experiments."""
        self._require_carried()
        targets = require_finite(targets, "targets", MOVER_FIELDS).reshape(3, 3)
        for mover, target in zip(self.movers, targets):
            mover.command_unsafe(target)

    def _nearest_linkage_pose(self, movers: np.ndarray) -> tuple[np.ndarray, bool | None]:
        d12_min, d12_max = _D12_RANGE_M
        (x1, y1, _), (x2, y2, _), (x3, y3, _) = movers.tolist()
        centre_x, centre_y, length = (x1 + x2) / 2, (y1 + y2) / 2, math.hypot(x2 - x1, y2 - y1)
        heading = float(self._channel.q[0, 5])
        if length > 1e-9:
            cos, sin = (x2 - x1) / length, (y2 - y1) / length
        else:
            cos, sin = math.cos(heading), math.sin(heading)
        half = min(max(length, d12_min), d12_max) / 2
        fixed = movers.copy()
        fixed[0, :2] = centre_x - half * cos, centre_y - half * sin
        fixed[1, :2] = centre_x + half * cos, centre_y + half * sin
        fixed[2, :2] = centre_x, centre_y  # mover 3's position is implied by the others; FK reads only its yaw
        pose, _ = forward_kinematics(fixed, self._sim.scene.z_m, heading)
        at_top = half * 2 <= d12_min + 0.004  # within about 2 mm of the top height
        side = (x3 - centre_x) * sin - (y3 - centre_y) * cos - (GEOMETRY.y_b3 + GEOMETRY.y_t3)
        wanted = None
        if at_top and abs(side) > 1e-3 and (side < 0) != self._mode:
            wanted = bool(side < 0)
        return pose, wanted

    # ------------------------------------------------------------------ controller readings
    def single_track(self) -> bool:
        """The mode of the current set-point (True = single-track); at the top height, the mode it is heading for."""
        theta = float(self._channel.q[0, 2])
        return theta < 0.0 or (theta == 0.0 and self._mode)

    def switching_mode(self) -> bool:
        """Whether a mode switch is under way (the set-point is still on the other side of the top height)."""
        return not self._raw and self.single_track() != self._mode

    def gripper_target(self) -> np.ndarray:
        """The gripper pose ``(7,)`` last commanded (as accepted)."""
        return self._target_pose.copy()

    def gripper_setpoint(self) -> np.ndarray:
        """Current set-point pose ``(7,)`` of the gripper."""
        return from_linkage_coordinates(self._channel.q[0], self._sim.scene.z_m)[0]

    def mover_targets(self) -> np.ndarray:
        """(x, y, gamma) of its movers at the commanded target ``(3, 3)``."""
        if self._raw:
            return self._sim._mover_channels.target[self._rows].copy()
        if self._target_movers is None:
            self._target_movers = movers_from_linkage_coordinates(self._target)
        return self._target_movers.copy()

    def mover_setpoints(self) -> np.ndarray:
        """Current (x, y, gamma) set-points of its movers ``(3, 3)``."""
        return self._sim._mover_q[self._rows].copy()

    # ------------------------------------------------------------------ measurements
    def mover_poses(self) -> np.ndarray:
        """Measured poses of its movers ``(3, 6)`` (see :meth:`Mover.pose`)."""
        sim = self._sim
        return sim.data.qpos[sim._index.mover_qpos[self._rows]] + sim._realism.pose_noise[self._rows]

    def mover_velocities(self) -> np.ndarray:
        """Velocities of its movers ``(3, 6)``."""
        return self._sim.data.qvel[self._sim._index.mover_dof[self._rows]].copy()

    def mover_wrenches(self) -> np.ndarray:
        """Forces (N) and torques (N m) on its movers ``(3, 6)``: their own weight and their share of the MagBot;
        with realism's noise and drift."""
        sim = self._sim
        return sim.data.qfrc_actuator[sim._index.mover_dof[self._rows]] + sim._realism.wrench_noise[self._rows]

    def strain_m(self) -> float:
        """How far its measured movers are from where the linkage puts them for the measured gripper pose (norm
        over the three movers of the planar distance, plus 0.01 m per rad of yaw, m): near 0 when the chain is
        closed."""
        measured = self.mover_poses()[:, [0, 1, 5]]
        coords = to_linkage_coordinates(self.gripper_pose(), self.single_track(), self._sim.scene.z_m)  # z_p clipped
        return _strain_m(measured, movers_from_linkage_coordinates(coords))

    def gripper_pose(self) -> np.ndarray:
        """Gripper pose measured in the model ``(7,)``: the site between the pads, its orientation, the opening.

        gamma is the platform heading; angles are given on the turn nearest the set-point's.
        """
        cached = self._sim._measured.get(("gripper", self.index))
        if cached is None:
            cached = self._sim._measured[("gripper", self.index)] = self._measure_gripper()
        return cached.copy()

    def _measure_gripper(self) -> np.ndarray:
        data, index = self._sim.data, self._sim._index
        site = index.gripper_site[self.index]
        platform = data.xmat[index.platform_body[self.index]]  # row-major: x axis = entries 0, 3, 6
        setpoint = self._channel.q[0].tolist()
        gamma = _nearest_turn(math.atan2(platform[3], platform[0]), setpoint[5])
        alpha, beta = _rotation_angles(data.site_xmat[site].reshape(3, 3).tolist(), gamma)
        x, y, z = data.site_xpos[site].tolist()
        alpha, beta = _nearest_turn(alpha, setpoint[3]), _nearest_turn(beta, setpoint[4])
        return np.array([x, y, z, alpha, beta, gamma, self.finger_opening()])

    def gripper_rotation(self) -> np.ndarray:
        """Measured orientation of the gripper site ``(3, 3)``; its z column is the approach axis."""
        return self._sim.data.site_xmat[self._sim._index.gripper_site[self.index]].reshape(3, 3).copy()

    def gripper_velocity(self) -> np.ndarray:
        """Linear (m/s) then angular (rad/s) velocity of the gripper site in the world frame ``(6,)``."""
        return self._sim._site_velocity(self._sim._index.gripper_site[self.index])

    def finger_opening(self) -> float:
        """Measured distance between the finger pads (m)."""
        data, index = self._sim.data, self._sim._index
        left, right = index.pad_sites[self.index]
        axis = data.site_xmat[index.gripper_site[self.index]].reshape(3, 3)[:, 0]
        return float((data.site_xpos[right] - data.site_xpos[left]) @ axis)

    def pad_contacts(self, cube: int = 0) -> tuple[bool, bool]:
        """Whether its left and right pad touched the cube in the last control period."""
        return self._sim._contacts.pad_contacts(self._sim._sensors[0], self.index, cube)

    # ------------------------------------------------------------------ proprioception
    def proprioception(self) -> np.ndarray:
        """``(29,)``: gripper position (m), 6D rotation, opening (m), linear and angular velocity; per mover its
        offset from the mover 1-2 midpoint in the platform frame (m) and cos, sin of its yaw relative to the
        heading; the mode (1 = single-track)."""
        pose = self.gripper_pose()
        heading = float(pose[5])
        cos, sin = math.cos(heading), math.sin(heading)
        movers = self.mover_poses()[:, [0, 1, 5]].tolist()
        centre_x, centre_y = (movers[0][0] + movers[1][0]) / 2, (movers[0][1] + movers[1][1]) / 2
        relative = []
        for x, y, yaw in movers:
            dx, dy = x - centre_x, y - centre_y
            relative += [dx * cos + dy * sin, dy * cos - dx * sin, math.cos(yaw - heading), math.sin(yaw - heading)]
        relative.append(float(self.single_track()))
        return np.concatenate(
            [pose[:3], self.gripper_rotation()[:, :2].T.ravel(), pose[6:7], self.gripper_velocity(), relative]
        )

    def proprioception_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(29,)`` x2 of :meth:`proprioception` on this simulation's layout."""
        size_x, size_y = self._sim.scene.layout.size_m
        low = np.concatenate([[-0.5, -0.5, -0.1], -np.ones(6), [0.0], -10 * np.ones(6), -np.ones(12), [0.0]])
        high = np.concatenate(
            [[size_x + 0.5, size_y + 0.5, 0.6], np.ones(6), [0.02], 10 * np.ones(6), np.ones(12), [1.0]]
        )  # fmt: skip
        return low, high


def _strain_m(proposed: np.ndarray, feasible: np.ndarray) -> float:
    delta = np.asarray(proposed) - np.asarray(feasible)
    return float(np.linalg.norm(delta[:, :2]) + _YAW_WEIGHT_M_PER_RAD * np.linalg.norm(delta[:, 2]))


def _rotation_angles(rotation: list[list[float]], heading_rad: float) -> tuple[float, float]:
    """alpha, beta of R = Rz(gamma) Rx(alpha) Rz(beta) given gamma; well defined also at alpha = 0.

    Uses the rows of Rz(-gamma) R that fix them: (Rz(-gamma) R)[1, 2] = -sin(alpha), [2, 2] = cos(alpha),
    [0, 0] = cos(beta), [0, 1] = -sin(beta). Plain floats: this runs every step.
    """
    cos, sin = math.cos(heading_rad), math.sin(heading_rad)
    (r00, r01, r02), (r10, r11, r12), (_, _, r22) = rotation
    local00, local01 = cos * r00 + sin * r10, cos * r01 + sin * r11
    local12 = -sin * r02 + cos * r12
    return math.atan2(-local12, r22), math.atan2(-local01, local00)


def _nearest_turn(angle: float, reference: float) -> float:
    return angle + 2 * math.pi * round((reference - angle) / (2 * math.pi))
