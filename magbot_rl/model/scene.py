"""Scene builder: tile layout, movers, Gripper MagBots, cubes and pedestals composed with ``mujoco.MjSpec``.

The parts come from the MJCF files in ``magbot_rl/assets``; this module only places and connects them. Names in
the compiled model: ``tile{i}_{j}/`` (drawn; the tiles collide as ``tiles/block{n}``, one box per block of tiles),
``mover{k}/`` (MagBot b owns movers 3b..3b+2, free movers follow), ``magbot{b}/``, ``cube{c}/``, ``pedestal{p}/``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from magbot_rl.model.constants import CUBE_HALF_M, GEOMETRY, MOVER, MagBotGeometry
from magbot_rl.model.kinematics import (
    MOVER_FIELDS,
    POSE_FIELDS,
    check_workspace,
    describe_limits,
    inverse_kinematics,
    mover_distances,
    platform_height,
    require_finite,
    require_parameters,
)
from magbot_rl.model.layout import TileLayout, squares_overlap
from magbot_rl.model.realism import PARAMETER_SETS, PLANAR_RESET_TIME_S, Realism

ASSETS = Path(__file__).parent.parent / "assets"
PHYSICS_TIMESTEP_S = 0.001  # the XPlanar control cycle
OFFSCREEN_SIZE_PX = (1280, 960)  # width, height of the offscreen buffer: the largest image an env renders
MOVER_JOINTS = ("x", "y", "z", "alpha", "beta", "gamma")
# Highest centre an object may have (m), far above anything the MagBot reaches (its gripper z stays below 0.42 m).
OBJECT_MAX_HEIGHT_M = 1.0
# How far an object's centre may lie beyond the tiles' rectangle (m): as far as a gripper holds it out over the
# edge (the gripper point lies within n of the platform, which stands over the tiles). Transport's goal is 33 mm
# beyond its layout's edge.
OBJECT_REACH_M = GEOMETRY.n
CUBE_HALF_SIZE_M = (CUBE_HALF_M, CUBE_HALF_M, CUBE_HALF_M)  # half extents of a cube along x, y, z


def layout_bounds(layout: TileLayout, half_size_m: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest centre ``(3,)``, ``(3,)`` (x, y, z in m) of an object with half extents ``half_size_m`` that
    is on ``layout``: in x and y within :data:`OBJECT_REACH_M` plus its half size of the tile grid's rectangle, in
    z at most its own height below the tile surface (z = 0; one knocked off the tiles falls below that at once)
    and at most :data:`OBJECT_MAX_HEIGHT_M` above it."""
    half_x, half_y, half_z = half_size_m
    size_x, size_y = layout.size_m
    reach_x, reach_y = OBJECT_REACH_M + half_x, OBJECT_REACH_M + half_y
    return np.array([-reach_x, -reach_y, -2.0 * half_z]), np.array(
        [size_x + reach_x, size_y + reach_y, OBJECT_MAX_HEIGHT_M]
    )


def objects_on_layout(
    layout: TileLayout, position_m: np.ndarray, half_size_m: tuple[float, float, float] = CUBE_HALF_SIZE_M
) -> np.ndarray:
    """Whether objects at centres ``position_m`` ``(..., 3)`` (m) are on the layout (:func:`layout_bounds`): ``(...)``
    bool, False for NaN. An object knocked off the tiles falls below them and leaves these bounds."""
    low, high = layout_bounds(layout, half_size_m)
    position = np.asarray(position_m, dtype=float)
    return ((position >= low) & (position <= high)).all(axis=-1)


def require_on_layout(
    layout: TileLayout, position_m: np.ndarray, name: str, half_size_m: tuple[float, float, float] = CUBE_HALF_SIZE_M
) -> np.ndarray:
    """``position_m`` as a ``(3,)`` float array, or ``ValueError`` saying what is wrong and what is allowed: a
    finite centre (x, y, z) in m within :func:`layout_bounds`."""
    position = np.asarray(position_m, dtype=float)
    if position.shape != (3,):
        raise ValueError(f"{name} must be one (x, y, z) position in m, shape (3,), got shape {position.shape}")
    require_finite(position, name, ("x", "y", "z"))
    if not objects_on_layout(layout, position, half_size_m):
        low, high = layout_bounds(layout, half_size_m)
        allowed = ", ".join(f"{axis} in [{a:.4g}, {b:.4g}]" for axis, a, b in zip("xyz", low, high))
        raise ValueError(
            f"{name} {position.tolist()} is off the {layout.size_m[0]:.3g} x {layout.size_m[1]:.3g} m tile layout; "
            f"allowed: {allowed} m (within a gripper's reach of the tiles, its centre no more than its height below "
            f"them, at most {OBJECT_MAX_HEIGHT_M} m above)"
        )
    return position


def _require_positive(value: float, name: str, unit: str) -> None:
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value!r}")


def require_quaternion(quat: np.ndarray, name: str = "quat") -> np.ndarray:
    """``quat`` as a unit ``(4,)`` (w, x, y, z) array, or ``ValueError`` unless it is finite and non-zero."""
    values = np.asarray(quat, dtype=float)
    if values.shape != (4,) or not np.isfinite(values).all() or not np.linalg.norm(values) > 0:
        raise ValueError(f"{name} must be a finite non-zero (w, x, y, z) quaternion, got {np.asarray(quat).tolist()}")
    return values / np.linalg.norm(values)


@dataclass(frozen=True)
class MagBotConfig:
    """Start of one Gripper MagBot: gripper pose (x, y, z, alpha, beta, gamma, f) in m/rad and its mode."""

    pose: tuple[float, ...] = (0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.010)
    single_track: bool = False

    def __post_init__(self) -> None:
        require_parameters(single_track=self.single_track)  # a bool; the pose is checked with the layout


@dataclass(frozen=True)
class CubeConfig:
    """A 16 mm product cube: centre position (m), orientation quaternion (w, x, y, z), red half up by default.

    ``mass_kg`` defaults to the paper's 4 g product; raise it to test payloads (the MagBot carries up to 0.2 kg).
    """

    position_m: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    mass_kg: float = 0.004

    def __post_init__(self) -> None:  # finite values here; whether the position is on the layout, in SceneConfig
        position = np.asarray(self.position_m, dtype=float)
        if position.shape != (3,):
            raise ValueError(f"CubeConfig.position_m must be (x, y, z) in m, got {self.position_m!r}")
        require_finite(position, "CubeConfig.position_m", ("x", "y", "z"))
        require_quaternion(self.quat, "CubeConfig.quat")
        _require_positive(self.mass_kg, "CubeConfig.mass_kg", "kg")


@dataclass(frozen=True)
class PedestalConfig:
    """A static block standing on the floor: footprint centre and size (m) and top height (m)."""

    centre_xy_m: tuple[float, float]
    size_xy_m: tuple[float, float] = (0.06, 0.06)
    height_m: float = 0.1

    def __post_init__(self) -> None:  # finite values here; whether the footprint is on the layout, in SceneConfig
        require_finite(np.reshape(self.centre_xy_m, -1), "PedestalConfig.centre_xy_m", ("x", "y"))
        size = np.asarray(self.size_xy_m, dtype=float)
        if size.shape != (2,) or not (np.isfinite(size).all() and (size > 0).all()):
            raise ValueError(f"PedestalConfig.size_xy_m must be two finite sizes > 0 m, got {self.size_xy_m!r}")
        _require_positive(self.height_m, "PedestalConfig.height_m", "m")

    @property
    def half_size_m(self) -> tuple[float, float, float]:
        """Half extents (x, y, z) of the block (m)."""
        return self.size_xy_m[0] / 2, self.size_xy_m[1] / 2, self.height_m / 2


@dataclass(frozen=True)
class DockingStationConfig:
    """A docking station: where the MagBot of ``magbot`` is parked, given as its gripper pose (x, y, z, alpha,
    beta, gamma, f in m/rad) and mode there; the station's three cradles stand where its movers are at that pose."""

    pose: tuple[float, ...] = (0.48, 0.36, 0.39, 0.0, 0.0, 0.0, 0.0)
    single_track: bool = False
    magbot: int = 0

    def __post_init__(self) -> None:
        require_finite(self.pose, "DockingStationConfig.pose", POSE_FIELDS)
        require_parameters(single_track=self.single_track)


def docking_weld(station: int, leg: int) -> str:
    """Name of the weld that holds a docked MagBot's leg ``leg`` (1..3) in its station's cradle."""
    return f"station{station}/hold{leg}"


def bearing_weld(magbot: int, leg: int) -> str:
    """Name of the weld that closes a MagBot's leg ``leg`` (1..3) on the mover that carries it."""
    return f"magbot{magbot}/bearing{leg}"


@dataclass(frozen=True)
class SceneConfig:
    """What a scene holds. Free movers are (x, y, gamma) starts in m/rad."""

    layout: TileLayout = field(default_factory=TileLayout.grid)
    magbots: tuple[MagBotConfig, ...] = (MagBotConfig(),)
    free_movers: tuple[tuple[float, float, float], ...] = ()
    cubes: tuple[CubeConfig, ...] = ()
    pedestals: tuple[PedestalConfig, ...] = ()
    docking_stations: tuple[DockingStationConfig, ...] = ()
    z_m: float = MOVER.z_m  # mover flight altitude (m)
    # Yaw torque limit of every mover (N m). An assumption: the paper names the real mover's yaw torque as the
    # bottleneck of beta and the fingers but gives no figure; 5 N m is what the model's yaw servo is built with.
    mover_yaw_torque_nm: float = 5.0
    # Which of the real system's imperfections the physics models (magbot_rl.model.realism); ideal by default.
    realism: Realism = field(default_factory=Realism)

    def __post_init__(self) -> None:
        if not isinstance(self.realism, Realism):
            raise ValueError(f"realism must be a Realism (see Realism.from_option), got {self.realism!r}")
        if not (np.isfinite(self.mover_yaw_torque_nm) and self.mover_yaw_torque_nm > 0):
            raise ValueError(f"mover_yaw_torque_nm must be a positive finite number, got {self.mover_yaw_torque_nm}")
        require_parameters(self.z_m)
        for index, magbot in enumerate(self.magbots):
            pose = require_finite(magbot.pose, f"magbots[{index}].pose", POSE_FIELDS)
            flags = int(check_workspace(pose, magbot.single_track, self.layout, self.z_m))
            if flags:
                raise ValueError(f"magbots[{index}].pose {magbot.pose} breaks {describe_limits(flags)}")
        require_finite(np.array(self.free_movers, dtype=float).reshape(-1, 3), "free_movers", MOVER_FIELDS)
        require_mover_starts(self.layout, self.initial_movers())
        for index, cube in enumerate(self.cubes):
            require_on_layout(self.layout, cube.position_m, f"cubes[{index}].position_m")
        for index, station in enumerate(self.docking_stations):
            whole = isinstance(station.magbot, (int, np.integer)) and not isinstance(station.magbot, bool)
            if not whole or not 0 <= station.magbot < len(self.magbots):
                raise ValueError(f"docking_stations[{index}].magbot must name one of the {len(self.magbots)} MagBots")
            flags = int(check_workspace(np.array(station.pose), station.single_track, self.layout, self.z_m))
            if flags:
                raise ValueError(f"docking_stations[{index}].pose {station.pose} breaks {describe_limits(flags)}")
        for index, pedestal in enumerate(self.pedestals):
            centre = (*pedestal.centre_xy_m, 0.0)
            require_on_layout(self.layout, centre, f"pedestals[{index}].centre_xy_m (z 0)", pedestal.half_size_m)

    @property
    def n_movers(self) -> int:
        """All movers: three per MagBot, then the free ones."""
        return 3 * len(self.magbots) + len(self.free_movers)

    def initial_movers(self) -> np.ndarray:
        """Start (x, y, gamma) of every mover: ``(n_movers, 3)``."""
        rows = [inverse_kinematics(np.array(m.pose), self.z_m, m.single_track) for m in self.magbots] + [
            np.array(self.free_movers, dtype=float).reshape(-1, 3)
        ]
        return np.concatenate(rows, axis=0)


def require_mover_starts(layout: TileLayout, starts: np.ndarray) -> None:
    """``ValueError`` unless every mover start ``(n_movers, 3)`` (x, y, gamma) has its footprint wholly on the
    tiles and no two overlap."""
    on_tiles = layout.footprints_on_tiles(starts)
    if not on_tiles.all():
        raise ValueError(f"movers {np.flatnonzero(~on_tiles).tolist()} start off the tile layout")
    for a in range(len(starts)):
        for b in range(a + 1, len(starts)):
            if squares_overlap(starts[a, :2], starts[a, 2], starts[b, :2], starts[b, 2]):
                raise ValueError(f"movers {a} and {b} overlap at the start")


def magbot_joint_positions(
    pose: np.ndarray, single_track: bool, z_m: float = MOVER.z_m, geometry: MagBotGeometry = GEOMETRY
) -> dict[str, np.ndarray]:
    """Joint positions of one MagBot model (names as in ``magbot.xml``) that close its chain at ``pose``."""
    g = geometry
    pose = np.asarray(pose, dtype=float)
    movers = inverse_kinematics(pose, z_m, single_track, g)
    alpha, beta, gamma, f = pose[3:]
    z_p = platform_height(pose, z_m, g)
    d12, _ = mover_distances(z_p, single_track, g)
    rise12 = z_p - g.z_b12 - g.z_t12
    lean12 = d12 / 2 - g.x_b12 - g.x_t12
    rise3 = z_p - g.z_b3 - g.z_t3
    lean3 = np.sqrt(max(g.k3**2 - rise3**2, 0.0)) * (-1.0 if single_track else 1.0)
    link12 = np.arctan2(lean12, rise12)
    link3 = np.arctan2(-lean3, rise3)
    centre = (movers[0, :2] + movers[1, :2]) / 2
    return {
        "platform": np.array([*centre, z_p + z_m, np.cos(gamma / 2), 0.0, 0.0, np.sin(gamma / 2)]),
        "link1": np.array([link12]),
        "base1": np.array([-link12]),
        "gear1": np.array([movers[0, 2] - gamma]),
        "link2": np.array([-link12]),
        "base2": np.array([link12]),
        "gear2": np.array([movers[1, 2] - gamma]),
        "link3": np.array([link3]),
        "base3": np.array([-link3]),
        "gear3": np.array([movers[2, 2] - gamma]),
        "alpha": np.array([alpha]),
        "beta": np.array([beta]),
        "finger_left": np.array([f / 2]),
        "finger_right": np.array([f / 2]),
        "pad_left": np.array([0.0]),
        "pad_right": np.array([0.0]),
    }


def _look_at_quat(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    forward = (target - eye) / np.linalg.norm(target - eye)
    z_axis = -forward
    x_axis = np.cross([0.0, 0.0, 1.0], z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x_axis, y_axis, z_axis]).flatten())
    return quat


def object_names(config: SceneConfig) -> list[str]:
    """Names of the scene's objects, ``cube0``, ..., ``pedestal0``, ...; each is the prefix of its body."""
    return [f"cube{c}" for c in range(len(config.cubes))] + [f"pedestal{p}" for p in range(len(config.pedestals))]


def object_body(name: str) -> str:
    """Body of an object named by :func:`object_names` (``cube0`` -> ``cube0/cube``)."""
    return f"{name}/{name.rstrip('0123456789')}"


@functools.cache
def magbot_body_names() -> tuple[str, ...]:
    """Names of the bodies of one MagBot as in ``magbot.xml`` (``platform``, ``link1``, ...)."""
    spec = mujoco.MjSpec.from_file(str(ASSETS / "magbot.xml"))
    return tuple(body.name for body in spec.bodies if body.name != "world")


def mover_contact_sensor(mover: int) -> str:
    """Name of the sensor counting every contact of a mover."""
    return f"contact/mover{mover}"


def magbot_contact_sensor(magbot: int) -> str:
    """Name of the sensor counting every contact of a MagBot's parts (the platform's subtree)."""
    return f"contact/magbot{magbot}"


def grasp_sensor(magbot: int, side: str, cube: int) -> str:
    """Name of the sensor counting contacts of a MagBot's left or right pad with a cube."""
    return f"grasp/magbot{magbot}-pad_{side}-cube{cube}"


def _add_contact_sensor(spec: mujoco.MjSpec, name: str, first: tuple, second: tuple | None = None) -> None:
    """Contact sensor counting the contacts of an (objtype, name) set with another, or with anything (None)."""
    second = second if second is not None else (mujoco.mjtObj.mjOBJ_UNKNOWN, "")
    spec.add_sensor(
        name=name,
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=first[0],
        objname=first[1],
        reftype=second[0],
        refname=second[1],
        intprm=[1, 0, 1],  # data "found" (the number of matching contacts), no reduction, one slot
    )


def tile_position_m(layout: TileLayout, i: int, j: int) -> list[float]:
    """Where tile ``(i, j)`` of ``layout`` is attached: the centre of its top face ``[x, y, 0]`` (m)."""
    half = layout.tile_size_m / 2
    return [i * 2 * half + half, j * 2 * half + half, 0.0]


TILE_BLOCK_PREFIX = "tiles/block"  # the tile blocks' collision boxes: tiles/block0, tiles/block1, ...


def tile_block_name(block: int) -> str:
    """Name of the collision box of the tile layout's block ``block`` (:attr:`TileLayout.rectangles`)."""
    return f"{TILE_BLOCK_PREFIX}{block}"


def _add_tile_blocks(tiles: mujoco.MjsBody, layout: TileLayout, surface: mujoco.MjsGeom) -> None:
    """One collision box per block of tiles (``layout.rectangles``) with the contact properties of one tile's
    ``surface``, which then stays drawn only: what touches the tiles meets the same top face, z = 0, and edges, and
    the broad phase tests a few boxes instead of one per tile (issue 13). Inside a block the 1 mm seams between
    tiles are closed."""
    pitch, gap = layout.tile_size_m, layout.tile_size_m / 2 - surface.size[0]
    for block, (i0, j0, i1, j1) in enumerate(layout.rectangles):
        tiles.add_geom(
            name=tile_block_name(block), type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[(i1 - i0) * pitch / 2 - gap, (j1 - j0) * pitch / 2 - gap, surface.size[2]],
            pos=[(i0 + i1) * pitch / 2, (j0 + j1) * pitch / 2, surface.pos[2]],
            contype=surface.contype, conaffinity=surface.conaffinity, group=3, rgba=[0, 0, 0, 0],
            friction=surface.friction, solref=surface.solref, solimp=surface.solimp, condim=surface.condim,
            margin=surface.margin, gap=surface.gap, priority=surface.priority, solmix=surface.solmix,
        )  # fmt: skip


def build_spec(config: SceneConfig) -> mujoco.MjSpec:
    """Compose the scene as an ``MjSpec`` (not yet compiled)."""
    spec = mujoco.MjSpec()
    spec.modelname = "magbot_scene"
    spec.option.timestep = PHYSICS_TIMESTEP_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    # Bad physics must not silently restart the scene (time included): the simulation counts MuJoCo's warnings
    # and the env ends the episode on them.
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    if len(config.magbots) + len(config.free_movers) <= 1:
        # Constraint islands solve independent groups of bodies apart; a MagBot's welds tie it and its movers into
        # one, so with a single agent finding the islands is 5 % of a step for nothing (issue 13). The solution is
        # the same: only the order of the floating-point work differs.
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_ISLAND
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_SIZE_PX
    size_x, size_y = config.layout.size_m
    centre = np.array([size_x / 2, size_y / 2, 0.0])
    spec.worldbody.add_light(pos=[size_x / 2, size_y / 2, 2.5], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8])
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[size_x, size_y, 0.01],
        pos=[*centre[:2], -0.06],
        contype=0,
        conaffinity=0,
        rgba=[0.12, 0.12, 0.14, 1],
    )
    eye = centre + np.array([0.0, -1.1 * max(size_x, size_y) - 0.3, 0.9 * max(size_x, size_y) + 0.3])
    spec.worldbody.add_camera(name="overview", pos=eye, quat=_look_at_quat(eye, centre))

    tiles = spec.worldbody.add_body(name="tiles")
    tile_spec = mujoco.MjSpec.from_file(str(ASSETS / "tile.xml"))
    surface = tile_spec.geom("surface")
    _add_tile_blocks(tiles, config.layout, surface)
    surface.contype = surface.conaffinity = 0  # every tile drawn only: the blocks collide
    for i, j in zip(*np.nonzero(config.layout.mask)):
        frame = tiles.add_frame(pos=tile_position_m(config.layout, i, j))
        spec.attach(tile_spec.copy(), prefix=f"tile{i}_{j}/", frame=frame)

    mover_spec = mujoco.MjSpec.from_file(str(ASSETS / "mover.xml"))
    for k in range(config.n_movers):
        spec.attach(mover_spec.copy(), prefix=f"mover{k}/", frame=spec.worldbody.add_frame())
        spec.actuator(f"mover{k}/gamma").forcerange = [-config.mover_yaw_torque_nm, config.mover_yaw_torque_nm]

    magbot_spec = mujoco.MjSpec.from_file(str(ASSETS / "magbot.xml"))
    for b in range(len(config.magbots)):
        spec.attach(magbot_spec.copy(), prefix=f"magbot{b}/", frame=spec.worldbody.add_frame())
        for leg in range(3):
            spec.add_equality(
                name=bearing_weld(b, leg + 1),
                type=mujoco.mjtEq.mjEQ_WELD,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                name1=f"magbot{b}/gear{leg + 1}",
                name2=f"mover{3 * b + leg}/frame",
                solref=[0.002, 1.0],
                solimp=[0.99, 0.999, 0.001, 0.5, 2.0],
            )

    _add_realism(spec, config)

    cradle_spec = mujoco.MjSpec.from_file(str(ASSETS / "docking_cradle.xml"))
    for s_index, station in enumerate(config.docking_stations):
        movers = inverse_kinematics(np.array(station.pose), config.z_m, station.single_track)
        for leg, (x, y, yaw) in enumerate(movers.tolist(), start=1):
            frame = spec.worldbody.add_frame(pos=[x, y, config.z_m], quat=[np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
            spec.attach(cradle_spec.copy(), prefix=f"station{s_index}/cradle{leg}/", frame=frame)
            spec.add_equality(
                name=docking_weld(s_index, leg),
                type=mujoco.mjtEq.mjEQ_WELD,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                name1=f"magbot{station.magbot}/gear{leg}",
                name2=f"station{s_index}/cradle{leg}/hold",
                active=False,
                solref=[0.002, 1.0],
                solimp=[0.99, 0.999, 0.001, 0.5, 2.0],
            )

    cube_spec = mujoco.MjSpec.from_file(str(ASSETS / "cube.xml"))
    for c, cube in enumerate(config.cubes):
        frame = spec.worldbody.add_frame(pos=list(cube.position_m), quat=list(cube.quat))
        spec.attach(cube_spec.copy(), prefix=f"cube{c}/", frame=frame)
        spec.geom(f"cube{c}/box").mass = cube.mass_kg

    pedestal_spec = mujoco.MjSpec.from_file(str(ASSETS / "pedestal.xml"))
    for p, pedestal in enumerate(config.pedestals):
        frame = spec.worldbody.add_frame(pos=[*pedestal.centre_xy_m, 0.0])
        spec.attach(pedestal_spec.copy(), prefix=f"pedestal{p}/", frame=frame)
        block = spec.geom(f"pedestal{p}/block")
        block.size = [pedestal.size_xy_m[0] / 2, pedestal.size_xy_m[1] / 2, pedestal.height_m / 2]
        block.pos = [0.0, 0.0, pedestal.height_m / 2]
        spec.site(f"pedestal{p}/top").pos = [0.0, 0.0, pedestal.height_m]

    # A MagBot collides with everything (other MagBots and movers included) but its own parts and movers.
    parts = magbot_body_names()
    for b in range(len(config.magbots)):
        own = [f"magbot{b}/{name}" for name in parts]
        for i, first in enumerate(own):
            for second in own[i + 1 :] + [f"mover{3 * b + leg}/mover" for leg in range(3)]:
                spec.add_exclude(bodyname1=first, bodyname2=second)

    body, subtree = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_XBODY
    for k in range(config.n_movers):
        _add_contact_sensor(spec, mover_contact_sensor(k), (body, f"mover{k}/mover"))
    for b in range(len(config.magbots)):
        _add_contact_sensor(spec, magbot_contact_sensor(b), (subtree, f"magbot{b}/platform"))
        for c in range(len(config.cubes)):
            for side in ("left", "right"):
                pad = (body, f"magbot{b}/pad_{side}")
                _add_contact_sensor(spec, grasp_sensor(b, side, c), pad, (body, f"cube{c}/cube"))
    return spec


def integral_actuator(mover: int, axis: str) -> str:
    """Name of the actuator that adds the integral term to a mover axis (realism ``low_level_pid``)."""
    return f"mover{mover}/integral_{axis}"


def _add_realism(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    """The parts of ``config.realism`` that change the model (the rest act per control period, in the simulation).

    An integral term is a ``mujoco.pid`` actuator plugin with ki = 1 whose gear g scales both the error it integrates
    and the force it applies, so its gain is g**2 and can change at run time (the simulation fills its control with
    g times the set-point). A joint's total actuator force keeps its actuator's force range."""
    realism = config.realism
    if realism.low_level_pid:
        spec.activate_plugin("mujoco.pid")
        tilt_gains_by_set = {s: PARAMETER_SETS[s].gains(realism.kp_unit_nm_per_rad) for s in realism.parameter_sets}
        tilt_kp, tilt_ki, tilt_kd = tilt_gains_by_set[realism.parameter_sets[0]]
        for k in range(config.n_movers):
            for axis in MOVER_JOINTS:
                actuator = spec.actuator(f"mover{k}/{axis}")
                if axis in ("alpha", "beta"):
                    actuator.gainprm[0], actuator.biasprm[1], actuator.biasprm[2] = tilt_kp, -tilt_kp, -tilt_kd
                    gain = tilt_ki
                else:
                    gain = actuator.gainprm[0] / PLANAR_RESET_TIME_S
                limit = float(actuator.forcerange[1])
                joint = spec.joint(f"mover{k}/{axis}")
                joint.actfrclimited, joint.actfrcrange = mujoco.mjtLimited.mjLIMITED_TRUE, [-limit, limit]
                name = integral_actuator(k, axis)
                plugin = spec.add_plugin(name=name, plugin_name="mujoco.pid", active=True)
                # imax bounds the integral, whose force is the gear times it: with the smallest gear the mode may
                # switch to, it reaches the axis limit (the joint's force range caps the sum under a larger one).
                smallest = min(gain, *(tilt_gains_by_set[s][1] for s in realism.parameter_sets)) if axis in (
                    "alpha", "beta") else gain  # fmt: skip
                plugin.config = {"ki": "1", "imax": repr(limit / math.sqrt(smallest))}
                integral = spec.add_actuator(name=name, target=f"mover{k}/{axis}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
                integral.plugin, integral.actdim = plugin, 1
                integral.gear = [math.sqrt(gain), 0, 0, 0, 0, 0]
    if realism.yaw_torque_by_angle:
        for k in range(config.n_movers):
            joint = spec.joint(f"mover{k}/gamma")
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.actfrcrange = [-realism.yaw_torque_nm, realism.yaw_torque_nm]  # the simulation updates it
    for b in range(len(config.magbots)):
        if realism.play:
            for name in ("gear_train1", "gear_train2", "lead_screw"):
                spec.delete(spec.equality(f"magbot{b}/{name}"))
            for name in ("gear_train1", "gear_train2"):  # a spring with a dead band instead of a rigid coupling
                tendon = spec.tendon(f"magbot{b}/{name}")
                tendon.stiffness = [realism.gear_stiffness_nm_per_rad, 0.0, 0.0]  # linear: no higher-order terms
                tendon.damping = [realism.gear_damping_nm_s_per_rad, 0.0, 0.0]
                tendon.springlength = [-realism.gear_play_rad, realism.gear_play_rad]
            play = realism.finger_play_m * abs(GEOMETRY.s3_rad_per_m)  # rad of mover 3's yaw
            tendon = spec.tendon(f"magbot{b}/lead_screw")  # rigid at the ends of its dead band
            tendon.limited, tendon.range = mujoco.mjtLimited.mjLIMITED_TRUE, [-play, play]
            tendon.solref_limit, tendon.solimp_limit = [0.002, 1.0], [0.99, 0.999, 0.001, 0.5, 2.0]
        if realism.leg_compliance:
            for leg in (1, 2, 3):
                spec.equality(bearing_weld(b, leg)).solref = [realism.leg_compliance_s, 1.0]
        if realism.geometry_errors:
            for leg, error in enumerate(realism.link_length_errors_m, start=1):
                spec.body(f"magbot{b}/base{leg}").pos[2] -= error  # the link hangs down to its base
                link = spec.geom(f"magbot{b}/link{leg}")
                link.fromto[5] -= error
        if realism.friction:
            finger = realism.finger_friction_n
            frictions = {"alpha": realism.alpha_friction_nm, "beta": realism.beta_friction_nm,
                         "finger_left": finger, "finger_right": finger}  # fmt: skip
            for name, friction in frictions.items():
                joint = spec.joint(f"magbot{b}/{name}")
                # Near-rigid friction: MuJoCo's soft default lets a loaded joint creep, so that a stuck gear train
                # would relax within a second.
                joint.frictionloss, joint.solref_friction = friction, [0.001, 1.0]
                joint.solimp_friction = [0.999, 0.9999, 0.001, 0.5, 2.0]


def build_model(config: SceneConfig) -> mujoco.MjModel:
    """Compile the scene described by ``config``."""
    return build_spec(config).compile()


def write_scene_xml(path: str | Path = ASSETS / "scene.xml", config: SceneConfig | None = None) -> Path:
    """Write a whole scene (default: the lab's 4 x 3 layout with one MagBot, welds and sensors included) as one
    MJCF file that ``python -m mujoco.viewer --mjcf`` opens; the file is what ``build_spec`` composes."""
    path = Path(path)
    path.write_text(build_spec(config if config is not None else SceneConfig()).to_xml())
    return path


if __name__ == "__main__":
    print(f"wrote {write_scene_xml()}")
