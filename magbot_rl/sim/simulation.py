"""The simulation: a compiled scene stepped one control period at a time, its robots' handles, and the scene's
objects.

Python runs once per control period (default 40 ms): each MagBot handle plans (and checks) its movers' set-points
for the period's physics steps, the free movers are planned together, ``mujoco.rollout`` runs the 1 ms steps in
C, and the period's contact sensors and mover states are read back, so collisions between control steps are
seen (:mod:`magbot_rl.sim.collisions`). MuJoCo's warnings are counted from reset (its automatic reset is disabled
in the model), and whatever moves things checks everything before it changes anything.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
from mujoco import rollout

from magbot_rl.control.planner import ChannelKind, Channels, MotionLimits, plan_period
from magbot_rl.control.safety import CORNER_STEP_M, first_unsafe_step, segment_fraction, stop_is_clear
from magbot_rl.model.constants import CUBE_HALF_M, GEOMETRY, MOVER
from magbot_rl.model.kinematics import (
    MOVER_FIELDS,
    POSE_FIELDS,
    check_workspace,
    describe_limits,
    ik_constants,
    inverse_kinematics,
    pad_dimensions,
    require_finite,
    sample_reachable_poses,
)
from magbot_rl.model.realism import first_zone_violation, yaw_accel_limit_rad_s2
from magbot_rl.model.scene import (
    CUBE_HALF_SIZE_M,
    MOVER_JOINTS,
    SceneConfig,
    bearing_weld,
    build_model,
    docking_weld,
    layout_bounds,
    magbot_joint_positions,
    require_mover_starts,
    require_on_layout,
    require_quaternion,
)
from magbot_rl.robot import MagBot, Mover
from magbot_rl.sim.collisions import NO_COLLISIONS, Collisions, ContactClassifier
from magbot_rl.sim.realism import RealismState

_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
_COPY_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION  # all a copy needs to step on as the original does
TRACKING_MARGIN_M = 0.002  # commanded movers keep this far inside the tiles: room for their tracking error
_UNBOUNDED = np.full(3, np.inf)
# The planned 1 ms set-points must keep this share of the workspace margin (the rest absorbs the small detours
# the planner takes where a target changes direction).
_PLAN_MARGIN_SHARE = 0.5
# Flight altitudes a mover may be commanded to (m) and how fast it changes altitude (m/s): XPlanar movers fly a few
# millimetres above the tiles (the paper uses 1 mm and 3.5 mm); the range's ends and the rate are assumptions.
FLIGHT_ALTITUDE_RANGE_M = (0.0005, 0.004)
ALTITUDE_RATE_M_S = 0.01
ZONE_SAMPLES = 65  # points along a command's straight path at which realism's rotation zones are checked
# What :meth:`Simulation.warnings` counts: MuJoCo's warnings by name, then the control periods that ended in a
# non-finite state (NaN or inf in qpos, qvel or qacc; MuJoCo checks at each step's start, so a state gone bad in
# a period's last step shows here first).
WARNING_NAMES = tuple(mujoco.mjtWarning(i).name for i in range(int(mujoco.mjtWarning.mjNWARNING))) + (
    "non_finite_state",
)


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

    return index


def _copy(array: np.ndarray | None) -> np.ndarray | None:
    return None if array is None else array.copy()


class Simulation:
    """Gripper MagBots (three movers each) and free movers on a tile layout, driven through the set-point planner.

    ``sim.magbots[b]`` and ``sim.movers[k]`` are the handles that take commands and give measurements
    (:mod:`magbot_rl.robot`). ``control_period_s`` must be a whole number of 1 ms physics steps; commands take
    effect at the next :meth:`step`. ``workspace_margin_m`` keeps commanded movers that far inside the tiles
    (room for tracking error) along the whole path of every command.
    """

    def __init__(
        self,
        scene: SceneConfig | None = None,
        control_period_s: float = 0.04,
        limits: MotionLimits | None = None,
        seed: int | None = None,
        workspace_margin_m: float = TRACKING_MARGIN_M,
    ) -> None:
        self.scene = scene if scene is not None else SceneConfig()
        self.limits = limits if limits is not None else MotionLimits()
        margin = float(workspace_margin_m)
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"workspace_margin_m must be a finite number >= 0, got {workspace_margin_m}")
        self.workspace_margin_m = margin
        self._command_half_m = MOVER.mover_size_m / 2 + margin  # commanded footprints keep this half edge clear
        # Static obstacles no mover may enter: the pedestals' footprints (centre x, y, half sizes), kept up to date.
        pedestals = [[*p.centre_xy_m, p.size_xy_m[0] / 2, p.size_xy_m[1] / 2] for p in self.scene.pedestals]
        self._obstacles = np.array(pedestals, dtype=float).reshape(-1, 4)
        self._tile_arguments = (self.scene.layout.extent_m, self.scene.layout.holes_m, self._obstacles)
        # What planned set-points are checked with: z_m, pads, clearance, half mover edge, tiles, holes, obstacles.
        plan_half_m = MOVER.mover_size_m / 2 + _PLAN_MARGIN_SHARE * margin
        pads = pad_dimensions()
        self._plan_checks = (self.scene.z_m, pads, GEOMETRY.tile_clearance_m, plan_half_m, *self._tile_arguments)
        # For a period that starts where those already fail (a start within the margin of an edge): the physical
        # footprints and no clearance, so that the robot can still move away.
        self._relaxed_checks = (self.scene.z_m, pads, 0.0, MOVER.mover_size_m / 2, *self._tile_arguments)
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
        if self.scene.realism.yaw_torque_by_angle:
            self.limits = self._within_yaw_torque(self.limits)
        self._contacts = ContactClassifier(self.model, self.scene)
        n_state = mujoco.mj_stateSize(self.model, _STATE_SPEC)
        self._state = np.zeros(n_state)
        self._states = np.zeros((1, self.steps_per_period, n_state))
        self._sensors = np.zeros((1, self.steps_per_period, self.model.nsensordata))
        self._ctrl = np.zeros((1, self.steps_per_period, self.model.nu))
        n_magbots = len(self.scene.magbots)
        self.magbots: tuple[MagBot, ...] = tuple(MagBot(self, b) for b in range(n_magbots))
        self.movers: tuple[Mover, ...] = tuple(
            Mover(self, k, k // 3 if k < 3 * n_magbots else None) for k in range(self.scene.n_movers)
        )
        self.rng = np.random.default_rng(seed)
        self._realism = RealismState(self.model, self.scene, seed, self.steps_per_period)
        self._eq_obj2id = self.model.eq_obj2id.copy()  # the welds as built: each leg on its own mover
        self._eq_active0 = self.model.eq_active0.copy()
        self._warning_counts = np.zeros(len(WARNING_NAMES), dtype=np.int64)
        self._attach()
        self._cube_xyz = np.add.outer(np.array(self._index.cube_qpos, dtype=int), np.arange(3)).reshape(-1, 3)
        self._cube_bounds = layout_bounds(self.scene.layout, CUBE_HALF_SIZE_M)
        self.reset(seed)

    def _within_yaw_torque(self, limits: MotionLimits) -> MotionLimits:
        """``limits`` with the yaw acceleration capped at what the realism's weakest yaw torque allows the movers."""
        data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, data)
        dofs = self.model.jnt_dofadr[[self.model.joint(f"mover{k}/gamma").id for k in range(self.scene.n_movers)]]
        mass_matrix = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, data, mass_matrix)
        inertia_kg_m2 = float(mass_matrix[dofs, dofs].max())
        actuator_nm = self.scene.mover_yaw_torque_nm
        accel = min(limits.yaw_accel_rad_s2, yaw_accel_limit_rad_s2(self.scene.realism, inertia_kg_m2, actuator_nm))
        return replace(limits, yaw_accel_rad_s2=accel)

    # ------------------------------------------------------------------ pickling and copying
    def __getstate__(self) -> dict:
        """Everything but the rollout worker and the views into ``data``, which :meth:`__setstate__` rebuilds:
        a copy (``pickle``, ``copy.deepcopy``) continues bit-identically."""
        state = self.__dict__.copy()
        for name in ("_rollout", "_warning_numbers", "_state_views"):
            del state[name]
        if self.model.nplugin:
            # MjData's own pickling copies a plugin's private pointer (mujoco.pid's), which both copies would then
            # free: carry the data as its full integration state and rebuild it.
            data_state = np.zeros(mujoco.mj_stateSize(self.model, _COPY_SPEC))
            mujoco.mj_getState(self.model, self.data, data_state, _COPY_SPEC)
            state["data"] = data_state
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if isinstance(self.data, np.ndarray):
            data_state, self.data = self.data, mujoco.MjData(self.model)
            mujoco.mj_setState(self.model, self.data, data_state, _COPY_SPEC)
            mujoco.mj_forward(self.model, self.data)  # the positions and sensors measurements read
            mujoco.mj_setState(self.model, self.data, data_state, _COPY_SPEC)  # and the warm start as it was
        self._attach()

    def _attach(self) -> None:
        """The rollout worker and the views into ``data`` (what a copy cannot carry)."""
        self._rollout = rollout.Rollout(nthread=0)
        self._warning_numbers = self.data.warning.number  # a view of data.warning[:].number
        self._state_views = (self.data.qpos, self.data.qvel, self.data.qacc)  # what must stay finite

    @property
    def free_movers(self) -> tuple[Mover, ...]:
        """The movers that carry no MagBot."""
        return self.movers[3 * len(self.magbots) :]

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        seed: int | None = None,
        magbot_poses: np.ndarray | None = None,
        randomize: bool = False,
        free_movers: np.ndarray | None = None,
    ) -> None:
        """Put every robot and cube back at its start and stop all motion (pedestals stay where they were moved);
        clears :meth:`warnings`.

        ``seed`` reseeds :attr:`rng`; ``magbot_poses`` ``(n_magbots, 7)`` overrides the scene's start poses;
        ``randomize`` draws them instead from the reachable workspace with :attr:`rng` (modes as configured);
        ``free_movers`` ``(n_free, 3)`` overrides the free movers' (x, y, gamma) starts. Everything is checked
        before anything changes: a refused reset (``ValueError``) leaves the state, the set-points, the commands
        and :attr:`rng` as they were.
        """
        rng = np.random.default_rng(seed) if seed is not None else self.rng
        drawn_from = rng.bit_generator.state
        try:
            poses, movers, qpos = self._start_state(rng, magbot_poses, randomize, free_movers)
        except ValueError:
            rng.bit_generator.state = drawn_from  # a refusal draws nothing
            raise
        self.rng = rng
        modes = [m.single_track for m in self.scene.magbots]
        self._realism.reset(self.model, seed)
        self.model.eq_obj2id[:] = self._eq_obj2id  # docking's weld changes undone
        self.model.eq_active0[:] = self._eq_active0
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos
        self._warning_counts[:] = 0
        # One set-point channel per mover (its own x, y, gamma); a MagBot's follow its MagBot's plan unless it
        # takes raw mover commands.
        self._mover_channels = Channels(
            ChannelKind.MOVER,
            movers.copy(),
            np.zeros_like(movers),
            movers.copy(),
            -_UNBOUNDED,
            _UNBOUNDED,
            jacobians=np.tile(np.eye(3), (len(movers), 1, 1, 1)),
            bends=np.zeros(len(movers)),
        )  # a mover's map is the identity: its Jacobian is the unit matrix, its bend 0, wherever it is
        for magbot, pose, mode in zip(self.magbots, poses, modes):
            magbot._restore_movers()
            magbot._reset(pose, bool(mode))
            magbot.braking_periods = 0
        self._altitude_target = np.full(len(movers), self.scene.z_m)  # commanded flight altitude of each mover (m)
        self._altitude = self._altitude_target.copy()  # its set-point
        self._altitude_stale = False  # whether the controls' altitudes must be rewritten (a command or a ramp)
        self._unchecked_movers = np.zeros(len(movers), dtype=bool)  # free movers under raw (unsafe) commands
        self._mover_fallback = movers.copy()  # where each free mover brakes to when its way is not clear
        self._mover_q = movers.copy()
        self._last_plan = np.repeat(movers[None], self.steps_per_period + 1, axis=0)
        self._hold_controls()
        mujoco.mj_forward(self.model, self.data)
        self._sensors[:] = 0.0
        self._measured: dict = {}  # measurements of the current state, cleared whenever it changes
        self.last_collisions = NO_COLLISIONS

    def _start_state(
        self,
        rng: np.random.Generator,
        magbot_poses: np.ndarray | None,
        randomize: bool,
        free_movers: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What :meth:`reset` puts in place, checked, changing nothing but ``rng``'s draws: MagBot poses
        ``(n_magbots, 7)``, mover starts ``(n_movers, 3)`` and the whole ``qpos``."""
        modes = [m.single_track for m in self.scene.magbots]
        n_free = len(self.scene.free_movers)
        if magbot_poses is not None and not randomize:
            poses = require_finite(np.atleast_2d(magbot_poses), "magbot_poses", POSE_FIELDS)
            if poses.shape != (len(modes), 7):
                raise ValueError(f"magbot_poses must have shape ({len(modes)}, 7), got {poses.shape}")
        movers = self.scene.initial_movers()
        if free_movers is not None:
            free = require_finite(np.atleast_2d(free_movers), "free_movers", MOVER_FIELDS)
            if free.shape != (n_free, 3):
                raise ValueError(f"free_movers must have shape ({n_free}, 3), got {free.shape}")
            movers[3 * len(modes) :] = free
        if randomize:
            layout, z_m = self.scene.layout, self.scene.z_m
            poses = (
                np.stack([sample_reachable_poses(rng, 1, layout, mode, z_m)[0] for mode in modes]) if modes else None
            )
        elif magbot_poses is None:
            poses = np.array([m.pose for m in self.scene.magbots], dtype=float)
        poses = poses.reshape(-1, 7) if poses is not None else np.zeros((0, 7))
        for b, (pose, mode) in enumerate(zip(poses, modes)):
            flags = int(check_workspace(pose, mode, self.scene.layout, self.scene.z_m))
            if flags:
                raise ValueError(f"start pose of MagBot {b} {pose.tolist()} breaks {describe_limits(flags)}")
        if len(poses):
            movers[: 3 * len(poses)] = inverse_kinematics(poses, self.scene.z_m, np.array(modes)).reshape(-1, 3)
        require_mover_starts(self.scene.layout, movers)
        qpos = self.model.qpos0.copy()  # what mj_resetData starts from
        qpos[self._index.mover_qpos[:, 0]] = movers[:, 0]
        qpos[self._index.mover_qpos[:, 1]] = movers[:, 1]
        qpos[self._index.mover_qpos[:, 2]] = self.scene.z_m
        qpos[self._index.mover_qpos[:, 5]] = movers[:, 2]
        for b, (pose, mode) in enumerate(zip(poses, modes)):
            for name, values in magbot_joint_positions(pose, mode, self.scene.z_m).items():
                adr, width = self._index.magbot_joints[b][name]
                qpos[adr : adr + width] = values
        for adr, cube in zip(self._index.cube_qpos, self.scene.cubes):
            qpos[adr : adr + 7] = [*cube.position_m, *require_quaternion(cube.quat)]
        return poses, movers, qpos

    def _hold_controls(self) -> None:
        act, controls = self._index.mover_actuator, self._ctrl[0]
        controls[:, act[:, [0, 1, 5]]] = self._mover_q
        controls[:, act[:, 2]] = self._altitude
        controls[:, act[:, 3]] = controls[:, act[:, 4]] = 0.0  # level movers: nothing tilts them on purpose
        held = np.broadcast_to(self._mover_q, (self.steps_per_period, *self._mover_q.shape))
        altitudes = np.broadcast_to(self._altitude, (self.steps_per_period, len(self._altitude)))
        self._realism.fill_integral_controls(self.model, controls, held, altitudes)
        self.data.ctrl[:] = controls[0]

    def _period_checks(self, kind: int, start: np.ndarray, start_movers: np.ndarray, constants: np.ndarray) -> tuple:
        """The checks for a planned period from ``start`` (channel coordinates, movers ``(M, 3)``): the plan's,
        or, where the start already breaks them, the relaxed ones."""
        if first_unsafe_step(kind, start[None], start_movers[None], constants, *self._plan_checks) < 0:
            return self._plan_checks
        return self._relaxed_checks

    def _shortened(self, kind: int, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, bool]:
        """The command ``end`` (channel coordinates) cut back along the straight path from the set-point
        ``start`` to where every point on the way is safe (:func:`segment_fraction`), with the workspace margin;
        where ``start`` itself breaks the margin, without it (so that a robot started near an edge can still
        move). Also whether nothing of it could be taken."""
        extent, holes, obstacles = self._tile_arguments
        arguments = (ik_constants(), self.scene.z_m, pad_dimensions(), GEOMETRY.tile_clearance_m)
        start, end = np.ascontiguousarray(start, dtype=float), np.ascontiguousarray(end, dtype=float)
        half = self._command_half_m
        if segment_fraction(kind, start, start, *arguments, half, extent, holes, obstacles, CORNER_STEP_M) < 1.0:
            half = MOVER.mover_size_m / 2
        fraction = segment_fraction(kind, start, end, *arguments, half, extent, holes, obstacles, CORNER_STEP_M)
        return start + fraction * (end - start), fraction == 0.0 and bool(np.any(end != start))

    def _within_rotation_zones(self, start: np.ndarray, end: np.ndarray, to_movers) -> tuple[np.ndarray, str, bool]:
        """``end`` (channel coordinates) cut back along the straight path from ``start`` to the last of
        :data:`ZONE_SAMPLES` points before a mover would turn outside realism's rotation zones, why ("" when
        nothing was cut; always so without rotation zones), and whether nothing of it was left. ``to_movers`` maps
        path points ``(S, D)`` to movers ``(S, M, 3)``."""
        realism = self.scene.realism
        if not realism.rotation_zones or np.array_equal(start, end):
            return end, "", False
        path = start + np.linspace(0.0, 1.0, ZONE_SAMPLES)[:, None] * (end - start)
        movers = to_movers(path)
        sample, mover = first_zone_violation(realism, self.scene.layout.tile_size_m, movers, movers[0])
        if sample < 0:
            return end, "", False
        x, y, yaw = movers[sample, mover].tolist()
        reason = (
            f"mover {mover} would turn to {np.degrees(yaw):.1f} deg at ({x:.3f}, {y:.3f}) m, outside the rotation "
            f"zones (within {realism.zone_radius_m} m of {list(realism.zone_centres_m)} m on each tile), where its "
            f"yaw must stay within {np.degrees(realism.free_yaw_rad):.0f} deg of a multiple of 90 deg"
        )
        return path[sample - 1].copy(), reason, sample == 1  # path[0] is the start

    # ------------------------------------------------------------------ docking
    def dock(self, station: int = 0) -> None:
        """Drop a MagBot off at docking station ``station``: its legs' welds change hands from its movers to the
        station's cradles, and its movers become free (``sim.movers[k].command`` drives them) until :meth:`undock`.

        ``ValueError``, changing nothing, unless the MagBot is at rest at the station's pose (its set-point) with
        every gear frame within 1 mm across, 2 mm in height and 1 deg of its cradle."""
        config, magbot, cradles = self._station(station)
        if magbot.docked is not None:
            raise ValueError(f"MagBot {magbot.index} is already docked at station {magbot.docked}")
        gears = [self.model.site(f"magbot{magbot.index}/gear{leg}").id for leg in (1, 2, 3)]
        self._require_aligned(gears, cradles, "its leg", f"station {station}'s cradle")
        if np.abs(magbot.mover_velocities()).max() > 1e-3:
            raise ValueError(f"MagBot {magbot.index} must be at rest to dock (mover speed under 1 mm/s)")
        # The cradles see the legs' orientations only modulo a turn; the set-point says which turn (the fingers).
        offset = magbot.gripper_setpoint() - np.array(config.pose)
        if np.abs(offset[:3]).max() > 1e-3 or np.abs(offset[3:6]).max() > np.radians(1.0) or abs(offset[6]) > 1e-4:
            raise ValueError(
                f"MagBot {magbot.index}'s set-point {np.round(magbot.gripper_setpoint(), 4).tolist()} is not station "
                f"{station}'s pose {list(config.pose)}; allowed: 1 mm, 1 deg and 0.1 mm of finger opening"
            )
        self._switch_welds(off=[bearing_weld(magbot.index, leg) for leg in (1, 2, 3)],
                           on=[docking_weld(station, leg) for leg in (1, 2, 3)])  # fmt: skip
        magbot._dock(station)
        channels = self._mover_channels
        rows = np.array(magbot.mover_indices)
        channels.q[rows], channels.v[rows] = self._mover_q[rows], 0.0
        channels.target[rows] = self._mover_q[rows]
        self._mover_fallback[rows] = self._mover_q[rows]

    def undock(self, station: int = 0, movers: tuple[int, int, int] | None = None) -> None:
        """Pick a docked MagBot up again with ``movers`` (mover indices for legs 1..3; default: the ones it had), any
        order of its own three: roles switch as the paper's second pin allows. Each must stand still under its
        leg's cradle (within 1 mm and 1 deg, the yaw modulo a turn); the welds change hands back, each mover's yaw
        count is set to the turn the IK expects for its leg (a relabelling: the same orientation), and the MagBot
        takes gripper commands again from the station's pose. ``ValueError``, changing nothing, otherwise (also for
        ``movers`` that are not three whole mover indices)."""
        config, magbot, cradles = self._station(station)
        if magbot.docked != station:
            raise ValueError(f"MagBot {magbot.index} is not docked at station {station}")
        own = sorted(3 * magbot.index + leg for leg in range(3))
        given = movers if movers is not None else magbot.mover_indices
        whole = isinstance(given, (tuple, list, np.ndarray)) and all(
            isinstance(k, (int, np.integer)) and not isinstance(k, bool) for k in given
        )
        chosen = tuple(int(k) for k in given) if whole else ()
        if sorted(chosen) != own:
            raise ValueError(f"movers must be an order of MagBot {magbot.index}'s movers {own}, got {movers!r}")
        frames = [self.model.site(f"mover{k}/frame").id for k in chosen]
        self._require_aligned(frames, cradles, "mover", f"station {station}'s cradle")
        if np.abs(self.data.qvel[self._index.mover_dof[list(chosen)]]).max() > 1e-3:
            raise ValueError("the movers must stand still under the cradles to pick the MagBot up")
        for leg, frame in enumerate(frames, start=1):
            self.model.eq_obj2id[self.model.equality(bearing_weld(magbot.index, leg)).id] = frame
        self._switch_welds(off=[docking_weld(station, leg) for leg in (1, 2, 3)],
                           on=[bearing_weld(magbot.index, leg) for leg in (1, 2, 3)])  # fmt: skip
        expected = inverse_kinematics(np.array(config.pose), self.scene.z_m, config.single_track)[:, 2]
        channels = self._mover_channels
        for k, yaw in zip(chosen, expected):
            turns = 2 * np.pi * np.round((yaw - self._mover_q[k, 2]) / (2 * np.pi))
            self.data.qpos[self._index.mover_qpos[k, 5]] += turns
            for array in (self._mover_q, channels.q, channels.target, self._mover_fallback):
                array[k, 2] += turns
        magbot._undock(chosen, np.array(config.pose), config.single_track)
        self._hold_controls()
        mujoco.mj_forward(self.model, self.data)
        self._measured.clear()

    def _station(self, station: int) -> tuple:
        """A docking station's config, its MagBot's handle and its cradles' site ids (legs 1..3); ``ValueError`` for a
        station the scene lacks."""
        config = self.scene.docking_stations[self._require_index(station, len(self.scene.docking_stations), "station")]
        cradles = [self.model.site(f"station{station}/cradle{leg}/hold").id for leg in (1, 2, 3)]
        return config, self.magbots[config.magbot], cradles

    def _require_aligned(self, sites: list[int], targets: list[int], what: str, where: str) -> None:
        for i, (site, target) in enumerate(zip(sites, targets), start=1):
            offset = self.data.site_xpos[site] - self.data.site_xpos[target]
            relative = self.data.site_xmat[target].reshape(3, 3).T @ self.data.site_xmat[site].reshape(3, 3)
            angle = np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1.0, 1.0)))
            if np.linalg.norm(offset[:2]) > 1e-3 or abs(offset[2]) > 2e-3 or angle > 1.0:
                raise ValueError(
                    f"{what} {i} is {1000 * np.linalg.norm(offset):.1f} mm and {angle:.1f} deg from {where} {i}; "
                    "allowed: 1 mm across, 2 mm in height and 1 deg"
                )

    def _switch_welds(self, off: list[str], on: list[str]) -> None:
        # In the data and in the model's defaults: mujoco.rollout starts each period from the model's eq_active0.
        for active, names in ((0, off), (1, on)):
            for name in names:
                self.data.eq_active[self.model.equality(name).id] = active
                self.model.eq_active0[self.model.equality(name).id] = active

    # ------------------------------------------------------------------ stepping
    def _plan(self) -> np.ndarray:
        """Mover set-points for this period, start and every step: ``(steps + 1, n_movers, 3)``."""
        steps, dt = self.steps_per_period, self.model.opt.timestep
        plan = np.empty((steps + 1, self.scene.n_movers, 3))
        by_channel = np.ones(self.scene.n_movers, dtype=bool)  # movers planned by their own channels
        for magbot in self.magbots:
            movers = magbot._plan_period()
            if movers is not None:
                plan[:, magbot._rows] = movers
                by_channel[magbot._rows] = False
        channels = self._mover_channels
        if by_channel.any():
            plan[:, by_channel] = self._plan_movers(by_channel)
        # The other movers follow their MagBot's plan, so that raw commands can take over smoothly.
        follow = ~by_channel
        channels.q[follow], channels.target[follow] = plan[-1, follow], plan[-1, follow]
        channels.v[follow] = (plan[-1, follow] - plan[-2, follow]) / dt
        self._mover_q = plan[-1].copy()
        self._last_plan = plan
        return plan

    def _plan_movers(self, rows: np.ndarray) -> np.ndarray:
        """Plan the mover channels of ``rows`` (bool, n_movers) ``(steps + 1, rows, 3)``; free movers are checked
        as MagBots are (:meth:`_plan_checked`), raw commands are not."""
        channels, index = self._mover_channels, np.flatnonzero(rows)
        part = Channels(
            ChannelKind.MOVER, channels.q[index], channels.v[index], channels.target[index], channels.lower,
            channels.upper, channels.constants, channels.jacobians[index], channels.bends[index],
        )  # fmt: skip
        fallback = self._mover_fallback[index]
        free = index >= 3 * len(self.magbots)
        for magbot in self.magbots:  # a docked MagBot's movers are free movers until it is picked up
            free |= np.isin(index, magbot.mover_indices) & (magbot.docked is not None)
        checked = free & ~self._unchecked_movers[index]
        movers, _ = self._plan_checked(part, fallback, checked)
        self._mover_fallback[index] = fallback
        channels.q[index], channels.v[index] = part.q, part.v
        channels.jacobians[index], channels.bends[index] = part.jacobians, part.bends
        return movers[:, :, 0]

    def _plan_checked(self, channels: Channels, fallback: np.ndarray, checked: np.ndarray) -> tuple[np.ndarray, bool]:
        """Plan one period of ``channels``: movers ``(steps + 1, C, M, 3)``, and whether a row braked.

        A ``checked`` row takes the period towards its target only where its 1 ms set-points and braking to a halt
        after it are clean (the planner cuts corners where a target changed direction); then ``fallback`` (C, D)
        becomes the period's end. Otherwise it heads for its ``fallback``: braking along the path checked when
        that was set. ``fallback`` is updated in place."""
        kind, constants = int(channels.kind), channels.constants
        saved = channels.q, channels.v, _copy(channels.jacobians), _copy(channels.bends)  # plan_period replaces q, v
        arguments = self.limits, self.control_period_s, self.steps_per_period
        q_sub, movers = plan_period(channels, *arguments)
        braking = np.zeros(len(checked), dtype=bool)
        for i in np.flatnonzero(checked):
            checks = self._period_checks(kind, saved[0][i], movers[0, i], constants)
            clean = first_unsafe_step(kind, q_sub[:, i], movers[1:, i], constants, *checks) < 0
            braking[i] = not (clean and stop_is_clear(channels, i, self.limits, self.control_period_s, checks))
        fallback[~braking] = channels.q[~braking]
        if braking.any():
            channels.q, channels.v, channels.jacobians, channels.bends = saved
            channels.target[braking] = fallback[braking]
            if channels.target_velocity is not None:
                channels.target_velocity[braking] = 0.0  # braking stops at the fallback
            movers = plan_period(channels, *arguments)[1]
        return movers, bool(braking.any())

    def _fill_controls(self, plan: np.ndarray) -> None:
        velocity = (plan[1:] - plan[:-1]) * (1.0 / self.model.opt.timestep)  # (steps, n_movers, 3)
        controls, reference = self._ctrl[0], plan[1:]
        if self._realism.active:
            reference = reference.copy()
            self._realism.offset(reference)  # where the tiles really put the movers commanded to the plan
        planar = reference + self._index.planar_yaw_feedforward_s * velocity
        controls[:, self._index.planar_yaw_actuators] = planar.reshape(self.steps_per_period, -1)
        if self._altitude_stale or self._realism.active:
            before = self._altitude
            altitudes = self._altitude_steps()
            controls[:, self._index.mover_actuator[:, 2]] = altitudes
            self._realism.fill_integral_controls(self.model, controls, reference, altitudes)
            # A period that moved the altitude left a ramp in the controls: the next one rewrites them, held or not.
            self._altitude_stale = bool((altitudes[-1] != before).any())
        self._realism.delay(controls)

    def _altitude_steps(self) -> np.ndarray:
        """Flight-altitude set-points of every physics step of the period ``(steps, n_movers)``: each mover's ramps
        towards its commanded altitude at :data:`ALTITUDE_RATE_M_S`."""
        dt, steps = self.model.opt.timestep, self.steps_per_period
        offsets = np.clip(
            self._altitude_target - self._altitude, -ALTITUDE_RATE_M_S * dt * steps, ALTITUDE_RATE_M_S * dt * steps
        )
        ramp = self._altitude + np.outer(np.arange(1, steps + 1) / steps, offsets)
        self._altitude = ramp[-1].copy()
        return ramp

    def command_flight_altitudes(self, movers: list[int], altitudes_m: np.ndarray) -> None:
        """Fly ``movers`` (indices) at ``altitudes_m`` (m) above the tiles from the next period on, changing at
        :data:`ALTITUDE_RATE_M_S`. The IK keeps the scene's altitude ``z_m``: a MagBot whose movers fly at different
        heights tilts a little (the paper lifts movers 1 and 2 to 3.5 mm so that mover 3 can turn the fingers).
        ``ValueError``, changing nothing, for an unknown mover or an altitude outside
        :data:`FLIGHT_ALTITUDE_RANGE_M`."""
        indices = [self._require_index(k, self.scene.n_movers, "mover") for k in movers]
        if len(set(indices)) != len(indices):
            raise ValueError(f"movers must name each mover once, got {list(movers)}")
        altitudes = np.asarray(altitudes_m, dtype=float)
        if altitudes.shape not in ((), (len(indices),)):
            raise ValueError(
                f"altitudes_m must be one altitude or one per mover ({len(indices)}), got shape {altitudes.shape}"
            )
        altitudes = np.broadcast_to(altitudes, (len(indices),))
        require_finite(altitudes, "altitudes_m", tuple(f"mover{k}" for k in indices))
        low, high = FLIGHT_ALTITUDE_RANGE_M
        if ((altitudes < low) | (altitudes > high)).any():
            raise ValueError(f"flight altitudes must lie in [{low}, {high}] m, got {altitudes.tolist()}")
        self._altitude_target[indices] = altitudes
        self._altitude_stale = True

    def flight_altitudes(self) -> np.ndarray:
        """Commanded flight altitude of every mover ``(n_movers,)`` (m)."""
        return self._altitude_target.copy()

    def step(self, n_periods: int = 1) -> Collisions:
        """Advance ``n_periods`` control periods; returns (and keeps in :attr:`last_collisions`) what collided.

        Bad physics is counted in :meth:`warnings`, never reset away; a period that ends in a non-finite state
        halts at its last finite one."""
        if isinstance(n_periods, bool) or not isinstance(n_periods, (int, np.integer)) or n_periods < 0:
            raise ValueError(f"n_periods must be a non-negative integer, got {n_periods!r}")
        seen = NO_COLLISIONS
        for _ in range(n_periods):
            self.begin_period()
            self.run_period()
            found = self._end_period()
            seen = seen.union(found) if found else seen
        self._settle(seen)
        return seen

    # One period in three phases, so that a batch of simulations can run their physics side by side
    # (:class:`envs.vector.MagBotVectorEnv`): begin_period (Python: plan and controls), run_period (C, releases the
    # GIL), finish_period (Python: warnings, collisions). step() is exactly these three in a row.
    def begin_period(self) -> None:
        """Plan the next period's set-points and controls and record the state it starts from."""
        plan = self._plan()
        if self._realism.active:
            self._realism.begin_period(self.model, self.data, self._mover_modes())
        self._fill_controls(plan)
        self._collect_warnings()  # from calls between periods (mj_forward): the rollout clears data.warning
        mujoco.mj_getState(self.model, self.data, self._state, _STATE_SPEC)

    def run_period(self, start: int = 0, stop: int | None = None) -> None:
        """Run physics steps ``start`` to ``stop`` (default: the rest) of the period in MuJoCo's C code
        (``mujoco.rollout``, which releases the GIL: other simulations' periods may run in other threads meanwhile).
        Only after :meth:`begin_period`, and in order: the parts of a period, however it is split, give exactly
        what one call gives (each part starts from the state the last one recorded, with its warm start; after a
        warning, where the rollout halts, the rest of the period holds the state it halted at)."""
        stop = self.steps_per_period if stop is None else stop
        if start and self._warning_numbers.any():  # an earlier part halted: what one call fills the rest with
            self._states[0, start:stop] = self._states[0, start - 1]
            self._sensors[0, start:stop] = self._sensors[0, start - 1]
            return
        self._rollout.rollout(
            [self.model],
            [self.data],
            self._states[:, start - 1] if start else self._state[None],
            self._ctrl[:, start:stop],
            control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
            skip_checks=True,
            nstep=stop - start,
            initial_warmstart=self.data.qacc_warmstart[None],
            state=self._states[:, start:stop],
            sensordata=self._sensors[:, start:stop],
        )

    def finish_period(self) -> Collisions:
        """Account for the period :meth:`run_period` ran, as :meth:`step` does; returns what collided."""
        found = self._end_period()
        self._settle(found)
        return found

    def _mover_modes(self) -> np.ndarray:
        """Whether each mover's MagBot is in single-track mode ``(n_movers,)`` (free movers: False)."""
        modes = np.zeros(self.scene.n_movers, dtype=bool)
        for magbot in self.magbots:
            modes[magbot._rows] = magbot.single_track()
        return modes

    def _end_period(self) -> Collisions:
        self._collect_warnings()
        self._realism.end_period(self.data, self.control_period_s)
        qpos, qvel, qacc = self._state_views
        if not (np.isfinite(qpos).all() and np.isfinite(qvel).all() and np.isfinite(qacc).all()):
            self._warning_counts[-1] += 1  # "non_finite_state"
            self._halt_at_last_finite_state()
        return self._collisions()

    def _settle(self, seen: Collisions) -> None:
        """After the last period of a step: controls held, positions up to date, measurements cleared."""
        self.data.ctrl[:] = self._ctrl[0, -1]
        mujoco.mj_kinematics(self.model, self.data)
        self._measured.clear()
        self.last_collisions = seen

    def _halt_at_last_finite_state(self) -> None:
        """Put the period's last finite recorded state (its start included) back, so that measurements stay
        finite: the physics halts there, as the rollout halts at a warning, and stays reported in
        :meth:`warnings`. Where even the start was not finite (a state broken from outside), nothing changes."""
        rows = np.concatenate([self._state[None], self._states[0]])
        finite = np.flatnonzero(np.isfinite(rows).all(axis=1))
        if len(finite):
            mujoco.mj_setState(self.model, self.data, rows[finite[-1]], _STATE_SPEC)
            warmstart = self.data.qacc_warmstart  # not part of the state: a bad one would spoil every later period
            warmstart[~np.isfinite(warmstart)] = 0.0
            mujoco.mj_forward(self.model, self.data)
            self._collect_warnings()

    def _collisions(self) -> Collisions:
        states, sensors = self._states[0], self._sensors[0]
        on_tiles = self.scene.layout.footprints_on_tiles(states[:, self._index.mover_planar_state])
        flagged = self._contacts.flagged_steps(sensors)
        if on_tiles.all() and not len(flagged):
            return NO_COLLISIONS
        found = {kind: set() for kind in Collisions.kinds()}
        for step in flagged.tolist():
            # The sensors of step t saw the contacts of the state the step started from.
            state = self._state if step == 0 else states[step - 1]
            for kind, pairs in self._contacts.classify(state, _STATE_SPEC).items():
                found[kind] |= pairs
        found["mover_off_tiles"] = set(np.flatnonzero(~on_tiles.all(axis=0)).tolist())
        return Collisions(**{kind: tuple(sorted(values)) for kind, values in found.items()})

    # ------------------------------------------------------------------ measurements of the whole floor
    @property
    def time_s(self) -> float:
        """Simulated time since reset (s)."""
        return float(self.data.time)

    def mover_setpoints(self) -> np.ndarray:
        """Current (x, y, gamma) set-points of all movers ``(n_movers, 3)``."""
        return self._mover_q.copy()

    def last_mover_setpoints(self) -> np.ndarray:
        """Mover (x, y, gamma) set-points of the last period, at its start and after every physics step
        ``(steps + 1, n_movers, 3)``."""
        return self._last_plan.copy()

    def last_controls(self) -> np.ndarray:
        """Actuator controls applied in each physics step of the last control period ``(steps, nu)``."""
        return self._ctrl[0].copy()

    def _site_velocity(self, site: int) -> np.ndarray:
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, site, velocity, 0)
        return np.concatenate([velocity[3:], velocity[:3]])

    def _collect_warnings(self) -> None:
        """Add MuJoCo's warning counts to those since reset and clear them in ``data`` (counted once)."""
        numbers = self._warning_numbers
        if numbers.any():
            self._warning_counts[:-1] += numbers
            numbers[:] = 0

    def warnings(self) -> dict[str, int]:
        """Warnings since the last reset, by name (:data:`WARNING_NAMES`; empty when the physics is healthy): how
        often MuJoCo raised each (``mjWARN_BADQACC``, ...), and ``non_finite_state``: control periods that ended
        with NaN or inf in the state. With MuJoCo's automatic reset disabled a bad state stays bad (and keeps
        warning) until :meth:`reset`."""
        self._collect_warnings()
        counts = self._warning_counts
        if not counts.any():
            return {}
        return {name: int(count) for name, count in zip(WARNING_NAMES, counts) if count}

    # ------------------------------------------------------------------ scene objects
    def _require_index(self, value: int, count: int, what: str) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < count:
            raise ValueError(f"{what} must be an index in [0, {count}) of this scene's {count} {what}s, got {value!r}")
        return int(value)

    def cube_pose(self, cube: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) in m and orientation quaternion (4,) (w, x, y, z) of a cube."""
        adr = self._index.cube_qpos[self._require_index(cube, len(self.scene.cubes), "cube")]
        return self.data.qpos[adr : adr + 3].copy(), self.data.qpos[adr + 3 : adr + 7].copy()

    def cubes_off_layout(self) -> list[int]:
        """Indices of the cubes that have left the layout: knocked off the tiles or fallen through them
        (:func:`~magbot_rl.model.scene.objects_on_layout`; NaN positions count as off). Runs every env step."""
        positions = self.data.qpos[self._cube_xyz]  # (n_cubes, 3)
        low, high = self._cube_bounds
        inside = (positions >= low) & (positions <= high)  # objects_on_layout, with the bounds worked out once
        return [] if inside.all() else np.flatnonzero(~inside.all(axis=-1)).tolist()

    def place_cube(self, position_m: np.ndarray, quat: np.ndarray = (1.0, 0.0, 0.0, 0.0), cube: int = 0) -> None:
        """Put a cube at rest at a position (m) and orientation (w, x, y, z).

        ``ValueError``, changing nothing, for a cube the scene lacks, a position off the layout
        (:func:`~magbot_rl.model.scene.layout_bounds`) and a non-finite or zero quaternion."""
        self._set_cube(*self._checked_cube_pose(position_m, quat, cube))
        mujoco.mj_forward(self.model, self.data)
        self._measured.clear()

    def _checked_cube_pose(self, position_m: np.ndarray, quat: np.ndarray, cube: int) -> tuple[int, np.ndarray]:
        cube = self._require_index(cube, len(self.scene.cubes), "cube")
        position = require_on_layout(self.scene.layout, position_m, "position_m")
        return cube, np.concatenate([position, require_quaternion(quat)])

    def _set_cube(self, cube: int, pose: np.ndarray) -> None:
        adr, dof = self._index.cube_qpos[cube], self.model.jnt_dofadr[self.model.joint(f"cube{cube}/cube").id]
        self.data.qpos[adr : adr + 7] = pose
        self.data.qvel[dof : dof + 6] = 0.0

    def grip_cube(self, cube: int = 0, magbot: int = 0) -> None:
        """Start with a cube held: put it between the pads of a MagBot at rest, pads pressed onto its faces.

        The cube takes the gripper's orientation; the pads' springs take up the difference between the commanded
        opening and the cube's 16 mm (up to their travel), so the grip holds from the first step. ``ValueError``,
        changing nothing, for a cube or MagBot the scene lacks and a gripper off the layout.
        """
        magbot = self._require_index(magbot, len(self.magbots), "magbot")
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, self.magbots[magbot].gripper_rotation().ravel())
        # The pads ride below the gripper site, which stays where it is.
        cube, pose = self._checked_cube_pose(self.data.site_xpos[self._index.gripper_site[magbot]], quat, cube)
        squeeze = max(0.5 * (2 * CUBE_HALF_M - self.magbots[magbot].gripper_target()[6]), 0.0)
        for side in ("left", "right"):
            travel = self.model.joint(f"magbot{magbot}/pad_{side}").range[1]  # no further than their stops
            self.data.qpos[self._index.magbot_joints[magbot][f"pad_{side}"][0]] = min(squeeze, travel)
        self._set_cube(cube, pose)
        mujoco.mj_forward(self.model, self.data)
        self._measured.clear()

    def move_pedestal(self, centre_xy_m: np.ndarray, pedestal: int = 0) -> None:
        """Move a pedestal's footprint centre (m); its size and height stay as built.

        ``ValueError``, changing nothing, for a pedestal the scene lacks and a centre that is not finite or puts
        the footprint off the layout (:func:`~magbot_rl.model.scene.layout_bounds`)."""
        pedestal = self._require_index(pedestal, len(self.scene.pedestals), "pedestal")
        centre = require_finite(np.asarray(centre_xy_m, dtype=float), "centre_xy_m", ("x", "y"))
        if centre.shape != (2,):
            raise ValueError(f"centre_xy_m must be one (x, y) centre in m, shape (2,), got shape {centre.shape}")
        half_size = self.scene.pedestals[pedestal].half_size_m
        require_on_layout(self.scene.layout, (*centre, 0.0), "centre_xy_m (at z 0)", half_size)
        self.model.body(f"pedestal{pedestal}/pedestal").pos[:2] = centre
        self._obstacles[pedestal, :2] = centre  # in place: the safety checks hold this array
        mujoco.mj_forward(self.model, self.data)
        self._measured.clear()
