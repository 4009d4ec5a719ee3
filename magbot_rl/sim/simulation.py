"""The simulation object: a compiled scene, the movers' set-point generator, and measurements of the result.

Python runs once per control period (default 40 ms): it plans the set-points of the period's physics steps,
hands them to ``mujoco.rollout`` (C code, 1 ms steps), and reads back the period's contact sensors and mover
states, so collisions between control steps are seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from mujoco import rollout

from magbot_rl.control.planner import ChannelKind, Channels, MotionLimits, plan_period
from magbot_rl.model.constants import CUBE_HALF_M, GEOMETRY, MOVER
from magbot_rl.model.kinematics import (
    MOVER_FIELDS,
    POSE_FIELDS,
    check_workspace,
    describe_limits,
    forward_kinematics,
    from_platform_coordinates,
    inverse_kinematics,
    reachable_fraction,
    require_finite,
    sample_reachable_poses,
    to_platform_coordinates,
)
from magbot_rl.model.scene import (
    MOVER_JOINTS,
    SceneConfig,
    build_model,
    grasp_sensor,
    magbot_contact_sensor,
    magbot_joint_positions,
    mover_contact_sensor,
    mover_pairs,
    object_names,
)

_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
_BISECTIONS = 8  # halvings when projecting a command onto the reachable workspace
_SETTLED_DISTANCE = 1e-9  # set-point distance (channel units) at which a mode switch's raise phase is done
# Pose set-points in platform coordinates (x, y, z_p, alpha, beta, gamma, f) never leave these ranges.
_PLATFORM_LOWER = np.array([-np.inf, -np.inf, GEOMETRY.z_p_min, GEOMETRY.alpha_min_rad, -np.inf, -np.inf, 0.0])
_PLATFORM_UPPER = np.array(
    [np.inf, np.inf, GEOMETRY.z_p_max, GEOMETRY.alpha_max_rad, np.inf, np.inf, GEOMETRY.finger_opening_max_m]
)
_UNBOUNDED = np.full(3, np.inf)


def _magbot_channel(coords: np.ndarray, single_track: bool) -> Channels:
    return Channels(
        ChannelKind.MAGBOT, coords[None].copy(), np.zeros((1, 7)), coords[None].copy(), np.array([single_track]),
        _PLATFORM_LOWER, _PLATFORM_UPPER,
    )  # fmt: skip


def _mover_channels(starts: np.ndarray) -> Channels:
    """One channel per mover ``(n_movers, 3)``, planned together."""
    return Channels(
        ChannelKind.MOVER, starts.copy(), np.zeros_like(starts), starts.copy(), np.zeros(len(starts), dtype=bool),
        -_UNBOUNDED, _UNBOUNDED,
    )  # fmt: skip


@dataclass(frozen=True)
class Collisions:
    """Collisions seen in any physics step of the last advance, by kind (mover and MagBot indices)."""

    mover_mover: tuple[tuple[int, int], ...] = ()
    mover_off_tiles: tuple[int, ...] = ()
    magbot_tiles: tuple[int, ...] = ()
    magbot_objects: tuple[tuple[int, str], ...] = ()

    def counts(self) -> dict[str, int]:
        """Number of colliding pairs (or movers off the tiles) per kind."""
        return {
            "mover_mover": len(self.mover_mover),
            "mover_off_tiles": len(self.mover_off_tiles),
            "magbot_tiles": len(self.magbot_tiles),
            "magbot_objects": len(self.magbot_objects),
        }

    def __bool__(self) -> bool:
        return any(self.counts().values())

    def union(self, other: Collisions) -> Collisions:
        """Collisions seen in either advance."""
        return Collisions(
            *(tuple(sorted(set(mine) | set(theirs))) for mine, theirs in zip(vars(self).values(), vars(other).values()))
        )


_NO_COLLISIONS = Collisions()


@dataclass
class _Index:
    """Addresses in the compiled model."""

    mover_qpos: np.ndarray  # (n_movers, 6)
    mover_dof: np.ndarray  # (n_movers, 6)
    mover_actuator: np.ndarray  # (n_movers, 6)
    mover_planar_state: np.ndarray  # (n_movers, 3) x, y, yaw columns of a recorded full-physics state
    planar_yaw_actuators: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # x, y, gamma ids
    planar_yaw_feedforward_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (n_movers, 3)
    magbot_joints: list[dict[str, tuple[int, int]]] = field(default_factory=list)  # name -> (qpos adr, width)
    gripper_site: list[int] = field(default_factory=list)
    pad_sites: list[tuple[int, int]] = field(default_factory=list)
    platform_body: list[int] = field(default_factory=list)
    cube_qpos: list[int] = field(default_factory=list)
    mover_pairs: list[tuple[int, int]] = field(default_factory=list)  # movers (a, b) of each pair sensor
    mover_pair_adr: list[int] = field(default_factory=list)
    tile_magbots: list[int] = field(default_factory=list)
    tile_adr: list[int] = field(default_factory=list)
    objects: list[tuple[int, str]] = field(default_factory=list)  # (magbot, object name) of each object sensor
    object_adr: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    grasp_adr: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=int))  # pad sensors, (O, 2)
    grasp_weight: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # 1 where the pad sensor exists


def _joint_address(model: mujoco.MjModel, name: str) -> tuple[int, int]:
    joint = model.joint(name)
    width = {0: 7, 1: 4, 2: 1, 3: 1}[int(joint.type[0])]
    return int(joint.qposadr[0]), width


def _build_index(model: mujoco.MjModel, config: SceneConfig) -> _Index:
    n = config.n_movers
    qpos = np.array([[model.joint(f"mover{k}/{a}").qposadr[0] for a in MOVER_JOINTS] for k in range(n)])
    dof = np.array([[model.joint(f"mover{k}/{a}").dofadr[0] for a in MOVER_JOINTS] for k in range(n)])
    act = np.array([[model.actuator(f"mover{k}/{a}").id for a in MOVER_JOINTS] for k in range(n)])
    feedforward = -model.actuator_biasprm[act, 2] / model.actuator_gainprm[act, 0]
    state = 1 + qpos[:, [0, 1, 5]]  # mjSTATE_FULLPHYSICS starts with the time, then qpos
    index = _Index(qpos, dof, act, state, act[:, [0, 1, 5]].ravel(), feedforward[:, [0, 1, 5]])
    joint_names = list(magbot_joint_positions(np.array(config.magbots[0].pose), False).keys()) if config.magbots else []
    for b in range(len(config.magbots)):
        index.magbot_joints.append({name: _joint_address(model, f"magbot{b}/{name}") for name in joint_names})
        index.gripper_site.append(model.site(f"magbot{b}/gripper").id)
        index.pad_sites.append((model.site(f"magbot{b}/pad_left").id, model.site(f"magbot{b}/pad_right").id))
        index.platform_body.append(model.body(f"magbot{b}/platform").id)
    index.cube_qpos = [_joint_address(model, f"cube{c}/cube")[0] for c in range(len(config.cubes))]

    def adr(name: str) -> int:
        return int(model.sensor_adr[model.sensor(name).id])

    index.mover_pairs = mover_pairs(config)
    index.mover_pair_adr = [adr(mover_contact_sensor(a, b)) for a, b in index.mover_pairs]
    index.tile_magbots = list(range(len(config.magbots)))
    index.tile_adr = [adr(magbot_contact_sensor(b, "tiles")) for b in index.tile_magbots]
    index.objects = [(b, name) for b in index.tile_magbots for name in object_names(config)]
    index.object_adr = np.array([adr(magbot_contact_sensor(b, name)) for b, name in index.objects], dtype=int)
    # Pads touching a cube are a grasp: their contacts are taken off the MagBot's count for that cube.
    cubes = [name[len("cube") :] if name.startswith("cube") else None for _, name in index.objects]
    index.grasp_adr = np.array(
        [
            [adr(grasp_sensor(b, side, int(c))) if c else 0 for side in ("left", "right")]
            for (b, _), c in zip(index.objects, cubes)
        ],
        dtype=int,
    ).reshape(-1, 2)
    index.grasp_weight = np.array([[1.0, 1.0] if c else [0.0, 0.0] for c in cubes]).reshape(-1, 2)
    return index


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


class Simulation:
    """Three-mover Gripper MagBots (and free movers) on a tile layout, driven through the set-point generator.

    ``control_period_s`` must be a whole number of 1 ms physics steps. Commands take effect at the next
    :meth:`step`; each step advances whole control periods. ``workspace_margin_m`` keeps commanded movers that
    far from the edges of the tiles (room for tracking error).
    """

    def __init__(
        self,
        scene: SceneConfig | None = None,
        control_period_s: float = 0.04,
        limits: MotionLimits | None = None,
        seed: int | None = None,
        workspace_margin_m: float = 0.0,
    ) -> None:
        self.scene = scene if scene is not None else SceneConfig()
        self.limits = limits if limits is not None else MotionLimits()
        self.workspace_margin_m = float(workspace_margin_m)  # commands keep movers this far inside the tiles
        self.model = build_model(self.scene)
        self.data = mujoco.MjData(self.model)
        steps = control_period_s / self.model.opt.timestep
        if not (np.isfinite(steps) and steps >= 1 and abs(steps - round(steps)) < 1e-9):
            raise ValueError(
                f"control_period_s must be a positive multiple of the {self.model.opt.timestep} s physics step, "
                f"got {control_period_s}"
            )
        self.steps_per_period = int(round(steps))
        self.control_period_s = self.steps_per_period * self.model.opt.timestep
        self._index = _build_index(self.model, self.scene)
        self._rollout = rollout.Rollout(nthread=0)
        n_state = mujoco.mj_stateSize(self.model, _STATE_SPEC)
        self._state = np.zeros(n_state)
        self._states = np.zeros((1, self.steps_per_period, n_state))
        self._sensors = np.zeros((1, self.steps_per_period, self.model.nsensordata))
        self._ctrl = np.zeros((1, self.steps_per_period, self.model.nu))
        self.rng = np.random.default_rng(seed)
        self.reset(seed)

    # ------------------------------------------------------------------ reset and commands
    def reset(
        self,
        seed: int | None = None,
        magbot_poses: np.ndarray | None = None,
        randomize: bool = False,
        free_movers: np.ndarray | None = None,
    ) -> None:
        """Put every body back at its start and stop all motion.

        ``seed`` reseeds :attr:`rng`; ``magbot_poses`` ``(n_magbots, 7)`` overrides the scene's start poses;
        ``randomize`` draws them instead from the reachable workspace with :attr:`rng` (modes as configured);
        ``free_movers`` ``(n_free, 3)`` overrides the free movers' (x, y, gamma) starts.
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        modes = [m.single_track for m in self.scene.magbots]
        if randomize:
            poses = (
                np.stack(
                    [sample_reachable_poses(self.rng, 1, self.scene.layout, mode, self.scene.z_m)[0] for mode in modes]
                )
                if modes
                else np.zeros((0, 7))
            )
        elif magbot_poses is not None:
            poses = require_finite(np.atleast_2d(magbot_poses), "magbot_poses", POSE_FIELDS)
            if len(poses) != len(modes):
                raise ValueError(f"magbot_poses must hold {len(modes)} poses, got {len(poses)}")
        else:
            poses = np.array([m.pose for m in self.scene.magbots], dtype=float).reshape(-1, 7)
        for b, (pose, mode) in enumerate(zip(poses, modes)):
            flags = int(check_workspace(pose, mode, self.scene.layout, self.scene.z_m))
            if flags:
                raise ValueError(f"start pose of MagBot {b} {pose.tolist()} breaks {describe_limits(flags)}")
        mujoco.mj_resetData(self.model, self.data)
        movers = self.scene.initial_movers()
        if free_movers is not None:
            free = require_finite(np.atleast_2d(free_movers), "free_movers", MOVER_FIELDS)
            if free.shape != (len(self.scene.free_movers), 3):
                raise ValueError(f"free_movers must have shape ({len(self.scene.free_movers)}, 3), got {free.shape}")
            movers[3 * len(self.scene.magbots) :] = free
        if len(poses):
            movers[: 3 * len(poses)] = inverse_kinematics(poses, self.scene.z_m, np.array(modes)).reshape(-1, 3)
        qpos = self.data.qpos
        qpos[self._index.mover_qpos[:, 0]] = movers[:, 0]
        qpos[self._index.mover_qpos[:, 1]] = movers[:, 1]
        qpos[self._index.mover_qpos[:, 2]] = self.scene.z_m
        qpos[self._index.mover_qpos[:, 5]] = movers[:, 2]
        for b, (pose, mode) in enumerate(zip(poses, modes)):
            for name, values in magbot_joint_positions(pose, mode, self.scene.z_m).items():
                adr, width = self._index.magbot_joints[b][name]
                qpos[adr : adr + width] = values
        for adr, cube in zip(self._index.cube_qpos, self.scene.cubes):
            qpos[adr : adr + 7] = [*cube.position_m, *cube.quat]
        # Set-point state: one channel per MagBot (gripper pose in platform coordinates, z -> z_p) and one per
        # mover (its own x, y, gamma). A MagBot's mover channels follow its plan unless it takes raw commands.
        coords = to_platform_coordinates(poses, self.scene.z_m)
        self._magbot_channels = [_magbot_channel(c, bool(mode)) for c, mode in zip(coords, modes)]
        self._mover_channels = _mover_channels(movers)
        self._raw = np.zeros(len(poses), dtype=bool)  # MagBots driven by raw mover commands
        self._pending: list[tuple[np.ndarray, bool] | None] = [None] * len(poses)  # mode switches under way
        self._mover_q = movers.copy()
        self._last_plan = np.repeat(movers[None], self.steps_per_period + 1, axis=0)
        self._hold_controls()
        mujoco.mj_forward(self.model, self.data)
        self._measured: dict = {}  # measurements of the current state, cleared whenever it changes
        self.last_collisions = Collisions()

    def _hold_controls(self) -> None:
        act = self._index.mover_actuator
        for ctrl in (self.data.ctrl, *self._ctrl[0]):
            ctrl[act[:, [0, 1, 5]]] = self._mover_q
            ctrl[act[:, 2]] = self.scene.z_m  # flight altitude and level movers never change
            ctrl[act[:, 3]] = ctrl[act[:, 4]] = 0.0

    @property
    def _commanded_mover_size_m(self) -> float:
        """Edge of the square a commanded mover must keep on the tiles: its own plus the margin on each side."""
        return MOVER.mover_size_m + 2 * self.workspace_margin_m

    def _workspace_flags(self, pose: np.ndarray, single_track: bool) -> int:
        size = self._commanded_mover_size_m
        return int(check_workspace(pose, single_track, self.scene.layout, self.scene.z_m, mover_size_m=size))

    def _project(self, previous: np.ndarray, candidate: np.ndarray, single_track: bool) -> tuple[np.ndarray, bool]:
        """The reachable pose closest to ``candidate`` on the segment from the reachable ``previous``: box limits
        (alpha, finger opening, platform height) are clipped, the rest (tiles, finger tips) found by bisection.
        Also says whether the result is reachable (not so where ``previous`` was not)."""
        g, z_m = GEOMETRY, self.scene.z_m
        pose = candidate.copy()
        pose[3] = min(max(pose[3], g.alpha_min_rad), g.alpha_max_rad)
        pose[6] = min(max(pose[6], 0.0), g.finger_opening_max_m)
        z_p = min(max(pose[2] - g.n * np.cos(pose[3]) - z_m, g.z_p_min), g.z_p_max)
        pose[2] = z_p + g.n * np.cos(pose[3]) + z_m
        good, reachable = reachable_fraction(
            previous, pose, single_track, self.scene.layout, z_m, mover_size_m=self._commanded_mover_size_m,
            bisections=_BISECTIONS,
        )  # fmt: skip
        return previous + good * (pose - previous), reachable

    def command_gripper(
        self, pose: np.ndarray, single_track: bool | None = None, magbot: int = 0, project: bool = False
    ) -> np.ndarray:
        """Send MagBot ``magbot``'s gripper towards ``pose`` (7,) through the IK, in mode ``single_track``.

        ``None`` keeps the current mode. Asking for the other mode first raises the platform to its top height
        (where linkage k3 is vertical and the modes meet) with the rest of the pose held, then carries on in
        the new mode. An unreachable pose raises ``ValueError`` naming the limits broken, or with ``project``
        is replaced by the reachable pose nearest to it on the way from the current target. Returns the pose
        commanded.
        """
        pose = require_finite(pose, "pose", POSE_FIELDS).reshape(7)
        if self._raw[magbot]:
            self._resume_pose_control(magbot)
        channel = self._magbot_channels[magbot]
        current = bool(channel.single_track[0])
        mode = current if single_track is None else bool(single_track)
        checked = False
        if project:
            target = self.gripper_target(magbot)
            pose, checked = self._project(target, pose, current)
            if not checked:  # nothing reachable on the way (it started off the workspace): hold
                pose, mode = target, current
        flags = 0 if checked and mode == current else self._workspace_flags(pose, mode)
        if flags:
            raise ValueError(f"gripper pose {pose.tolist()} is unreachable: it breaks {describe_limits(flags)}")
        coords = to_platform_coordinates(pose, self.scene.z_m)
        if mode == current:
            channel.target[0], self._pending[magbot] = coords, None
            return pose
        raised = channel.q[0].copy()
        raised[2] = GEOMETRY.z_p_max
        raised_pose = from_platform_coordinates(raised, self.scene.z_m)
        flags = self._workspace_flags(raised_pose, current)
        if flags:
            raise ValueError(
                f"cannot switch mode here: the raised pose {raised_pose.tolist()} breaks {describe_limits(flags)}"
            )
        channel.target[0], self._pending[magbot] = raised, (coords, mode)
        return pose

    def command_movers(self, targets: np.ndarray, movers: list[int] | None = None) -> None:
        """Send movers to raw (x, y, gamma) targets ``(k, 3)``; ``movers`` lists their indices (default: all).

        A MagBot whose mover is commanded leaves gripper-pose control until :meth:`command_gripper`; its other
        movers hold their set-points. The set-point generator still applies the motion limits.
        """
        targets = require_finite(np.atleast_2d(targets), "targets", MOVER_FIELDS)
        indices = list(range(self.scene.n_movers)) if movers is None else [int(k) for k in movers]
        if len(indices) != len(targets) or not all(0 <= k < self.scene.n_movers for k in indices):
            raise ValueError(f"need one target per mover index in [0, {self.scene.n_movers}), got {indices}")
        for k, target in zip(indices, targets):
            if k < 3 * len(self._raw):
                self._raw[k // 3], self._pending[k // 3] = True, None
            self._mover_channels.target[k] = target

    def _resume_pose_control(self, magbot: int) -> None:
        rows = slice(3 * magbot, 3 * magbot + 3)
        movers, rates = self._mover_channels.q[rows], self._mover_channels.v[rows]
        channel, z_m = self._magbot_channels[magbot], self.scene.z_m
        try:
            pose, single_track = forward_kinematics(movers, z_m, channel.q[0, 5])  # gamma on the same turn
        except ValueError as error:
            raise ValueError(f"MagBot {magbot}'s movers are not where its linkage can be: {error}") from None
        ahead, _ = forward_kinematics(movers + 1e-6 * rates, z_m, pose[5])
        coords = to_platform_coordinates(pose, z_m)
        self._magbot_channels[magbot] = _magbot_channel(coords, bool(single_track))
        self._magbot_channels[magbot].v[0] = (to_platform_coordinates(ahead, z_m) - coords) / 1e-6
        self._raw[magbot], self._pending[magbot] = False, None

    # ------------------------------------------------------------------ stepping
    def _plan(self) -> np.ndarray:
        """Mover set-points for this period, start and every step: ``(steps + 1, n_movers, 3)``."""
        steps, period, dt = self.steps_per_period, self.control_period_s, self.model.opt.timestep
        plan = np.empty((steps + 1, self.scene.n_movers, 3))
        raw_movers = np.ones(self.scene.n_movers, dtype=bool)
        for b, channel in enumerate(self._magbot_channels):
            if self._raw[b]:
                continue
            pending = self._pending[b]
            if pending is not None and np.linalg.norm(channel.target[0] - channel.q[0]) < _SETTLED_DISTANCE:
                # At the top height both modes give the same movers: flip and head for the final pose.
                (channel.target[0], channel.single_track[0]), self._pending[b] = pending, None
                channel.invalidate()
            _, movers = plan_period(channel, self.limits, period, steps)
            plan[:, 3 * b : 3 * b + 3] = movers[:, 0]
            raw_movers[3 * b : 3 * b + 3] = False
        channels = self._mover_channels
        if raw_movers.any():
            plan[:, raw_movers] = plan_period(channels, self.limits, period, steps)[1][:, raw_movers, 0]
        # The other movers follow their MagBot's plan, so that raw commands can take over smoothly.
        follow = ~raw_movers
        channels.q[follow], channels.target[follow] = plan[-1, follow], plan[-1, follow]
        channels.v[follow] = (plan[-1, follow] - plan[-2, follow]) / dt
        self._mover_q = plan[-1].copy()
        self._last_plan = plan
        return plan

    def _fill_controls(self, plan: np.ndarray) -> None:
        velocity = (plan[1:] - plan[:-1]) * (1.0 / self.model.opt.timestep)  # (steps, n_movers, 3)
        self._ctrl[0][:, self._index.planar_yaw_actuators] = (
            plan[1:] + self._index.planar_yaw_feedforward_s * velocity
        ).reshape(self.steps_per_period, -1)

    def step(self, n_periods: int = 1) -> Collisions:
        """Advance ``n_periods`` control periods; returns (and keeps in :attr:`last_collisions`) what collided."""
        if isinstance(n_periods, bool) or not isinstance(n_periods, (int, np.integer)) or n_periods < 0:
            raise ValueError(f"n_periods must be a non-negative integer, got {n_periods!r}")
        seen = _NO_COLLISIONS
        for _ in range(n_periods):
            self._fill_controls(self._plan())
            mujoco.mj_getState(self.model, self.data, self._state, _STATE_SPEC)
            self._rollout.rollout(
                [self.model],
                [self.data],
                self._state[None],
                self._ctrl,
                control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
                skip_checks=True,
                nstep=self.steps_per_period,
                initial_warmstart=self.data.qacc_warmstart[None],
                state=self._states,
                sensordata=self._sensors,
            )
            found = self._collisions()
            seen = seen.union(found) if found else seen
        self.data.ctrl[:] = self._ctrl[0, -1]
        mujoco.mj_kinematics(self.model, self.data)
        self._measured.clear()
        self.last_collisions = seen
        return seen

    def _collisions(self) -> Collisions:
        index = self._index
        on_tiles = self.scene.layout.footprints_on_tiles(self._states[0][:, index.mover_planar_state])
        sensors = self._sensors[0]
        seen = sensors.max(axis=0)
        if on_tiles.all() and not seen.any():
            return _NO_COLLISIONS
        mover_mover = tuple(pair for pair, adr in zip(index.mover_pairs, index.mover_pair_adr) if seen[adr] > 0)
        tiles = tuple(b for b, adr in zip(index.tile_magbots, index.tile_adr) if seen[adr] > 0)
        objects: tuple[tuple[int, str], ...] = ()
        if len(index.object_adr) and seen[index.object_adr].any():
            # A pad touching a cube is a grasp, not a collision: only contacts beyond the pads' count.
            touching = sensors[:, index.object_adr] - (sensors[:, index.grasp_adr] * index.grasp_weight).sum(-1)
            objects = tuple(index.objects[i] for i in np.flatnonzero(touching.max(axis=0) > 0))
        off_tiles = tuple(np.flatnonzero(~on_tiles.all(axis=0)).tolist())
        return Collisions(mover_mover, off_tiles, tiles, objects)

    # ------------------------------------------------------------------ measurements
    @property
    def time_s(self) -> float:
        """Simulated time since reset (s)."""
        return float(self.data.time)

    def mover_poses(self) -> np.ndarray:
        """Measured mover poses ``(n_movers, 6)``: x, y, z (m), alpha, beta, gamma (rad, gamma multi-turn)."""
        return self.data.qpos[self._index.mover_qpos].copy()

    def mover_velocities(self) -> np.ndarray:
        """Mover velocities ``(n_movers, 6)`` in m/s and rad/s, same axes as :meth:`mover_poses`."""
        return self.data.qvel[self._index.mover_dof].copy()

    def mover_wrenches(self) -> np.ndarray:
        """Forces (N) and torques (N m) the low-level control applies to each mover ``(n_movers, 6)``.

        Includes the levitation force that carries each mover's own weight and its share of the MagBot.
        """
        return self.data.qfrc_actuator[self._index.mover_dof].copy()

    def cube_pose(self, cube: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) in m and orientation quaternion (4,) (w, x, y, z) of a cube."""
        adr = self._index.cube_qpos[cube]
        return self.data.qpos[adr : adr + 3].copy(), self.data.qpos[adr + 3 : adr + 7].copy()

    def place_cube(self, position_m: np.ndarray, quat: np.ndarray = (1.0, 0.0, 0.0, 0.0), cube: int = 0) -> None:
        """Put a cube at rest at a position (m) and orientation (w, x, y, z)."""
        position = require_finite(np.asarray(position_m, dtype=float), "position_m", ("x", "y", "z"))
        quat = np.asarray(quat, dtype=float)
        if quat.shape != (4,) or not np.isfinite(quat).all() or np.linalg.norm(quat) == 0:
            raise ValueError(f"quat must be a finite non-zero (w, x, y, z) quaternion, got {quat.tolist()}")
        adr, dof = self._index.cube_qpos[cube], self.model.jnt_dofadr[self.model.joint(f"cube{cube}/cube").id]
        self.data.qpos[adr : adr + 7] = [*position, *(quat / np.linalg.norm(quat))]
        self.data.qvel[dof : dof + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._measured.clear()

    def grip_cube(self, cube: int = 0, magbot: int = 0) -> None:
        """Start with a cube held: put it between the pads of a MagBot at rest, pads pressed onto its faces.

        The cube takes the gripper's orientation; the pads' springs take up the difference between the commanded
        opening and the cube's 16 mm, so the grip holds from the first step.
        """
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, self.gripper_rotation(magbot).ravel())
        squeeze = max(0.5 * (2 * CUBE_HALF_M - self.gripper_target(magbot)[6]), 0.0)
        for side in ("left", "right"):  # the pads ride below the gripper site, which stays where it is
            self.data.qpos[self._index.magbot_joints[magbot][f"pad_{side}"][0]] = squeeze
        self.place_cube(self.data.site_xpos[self._index.gripper_site[magbot]].copy(), quat, cube)

    def move_pedestal(self, centre_xy_m: np.ndarray, pedestal: int = 0) -> None:
        """Move a pedestal's footprint centre (m); its size and height stay as built."""
        centre = require_finite(np.asarray(centre_xy_m, dtype=float), "centre_xy_m", ("x", "y"))
        self.model.body(f"pedestal{pedestal}/pedestal").pos[:2] = centre
        mujoco.mj_forward(self.model, self.data)
        self._measured.clear()

    def pad_contacts(self, magbot: int = 0, cube: int = 0) -> tuple[bool, bool]:
        """Whether the left and right pad touched the cube in the last control period."""
        index = self._index
        for row, (b, name) in enumerate(index.objects):
            if b == magbot and name == f"cube{cube}":
                seen = self._sensors[0][:, index.grasp_adr[row]].max(axis=0)
                return bool(seen[0] > 0), bool(seen[1] > 0)
        raise ValueError(f"the scene has no cube {cube} for MagBot {magbot}")

    def gripper_rotation(self, magbot: int = 0) -> np.ndarray:
        """Measured orientation of the gripper site ``(3, 3)``; its z column is the approach axis."""
        return self.data.site_xmat[self._index.gripper_site[magbot]].reshape(3, 3).copy()

    def gripper_velocity(self, magbot: int = 0) -> np.ndarray:
        """Linear (m/s) then angular (rad/s) velocity of the gripper site in the world frame ``(6,)``."""
        velocity = np.zeros(6)
        site = self._index.gripper_site[magbot]
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, site, velocity, 0)
        return np.concatenate([velocity[3:], velocity[:3]])

    def last_mover_setpoints(self) -> np.ndarray:
        """Mover (x, y, gamma) set-points of the last period, at its start and after every physics step
        ``(steps + 1, n_movers, 3)``."""
        return self._last_plan.copy()

    def last_controls(self) -> np.ndarray:
        """Actuator controls applied in each physics step of the last control period ``(steps, nu)``."""
        return self._ctrl[0].copy()

    def mover_setpoints(self) -> np.ndarray:
        """Current (x, y, gamma) set-points of all movers ``(n_movers, 3)``."""
        return self._mover_q.copy()

    def gripper_target(self, magbot: int = 0) -> np.ndarray:
        """The gripper pose ``(7,)`` last commanded (the final one of a mode switch under way)."""
        pending = self._pending[magbot]
        coords = pending[0] if pending is not None else self._magbot_channels[magbot].target[0]
        return from_platform_coordinates(coords, self.scene.z_m)

    def gripper_setpoint(self, magbot: int = 0) -> np.ndarray:
        """Current set-point pose ``(7,)`` of a MagBot's gripper."""
        return from_platform_coordinates(self._magbot_channels[magbot].q[0], self.scene.z_m)

    def single_track(self, magbot: int = 0) -> bool:
        """The controller's current mode for a MagBot (True = single-track)."""
        return bool(self._magbot_channels[magbot].single_track[0])

    def switching_mode(self, magbot: int = 0) -> bool:
        """Whether a mode switch is still under way."""
        return self._pending[magbot] is not None

    def finger_opening(self, magbot: int = 0) -> float:
        """Measured distance between the finger pads (m)."""
        left, right = self._index.pad_sites[magbot]
        axis = self.data.site_xmat[self._index.gripper_site[magbot]].reshape(3, 3)[:, 0]
        return float((self.data.site_xpos[right] - self.data.site_xpos[left]) @ axis)

    def gripper_pose(self, magbot: int = 0) -> np.ndarray:
        """Gripper pose measured in the model ``(7,)``: the site between the pads, its orientation, the opening.

        gamma is the platform heading; angles are given on the turn nearest the set-point's.
        """
        cached = self._measured.get(("gripper", magbot))
        if cached is None:
            cached = self._measured[("gripper", magbot)] = self._measure_gripper(magbot)
        return cached.copy()

    def _measure_gripper(self, magbot: int) -> np.ndarray:
        site = self._index.gripper_site[magbot]
        platform = self.data.xmat[self._index.platform_body[magbot]]  # row-major: x axis = entries 0, 3, 6
        setpoint = self._magbot_channels[magbot].q[0].tolist()
        gamma = _nearest_turn(math.atan2(platform[3], platform[0]), setpoint[5])
        alpha, beta = _rotation_angles(self.data.site_xmat[site].reshape(3, 3).tolist(), gamma)
        x, y, z = self.data.site_xpos[site].tolist()
        alpha, beta = _nearest_turn(alpha, setpoint[3]), _nearest_turn(beta, setpoint[4])
        return np.array([x, y, z, alpha, beta, gamma, self.finger_opening(magbot)])

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised since reset, by name (empty when the physics is healthy)."""
        return {
            mujoco.mjtWarning(i).name: int(self.data.warning[i].number)
            for i in range(len(self.data.warning))
            if self.data.warning[i].number
        }
