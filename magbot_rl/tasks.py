"""Task logic shared by the environments: scenes, episode starts, goals, reward terms and success.

A task never builds models itself: it describes its scene with :class:`~magbot_rl.scene.SceneConfig`, and acts
on a :class:`~magbot_rl.simulation.Simulation` through its public methods. Every task has one success function,
used by the reward, the termination and ``info["is_success"]``. Goal terms are functions of (achieved, desired)
goal batches so that goal-conditioned tasks can recompute rewards for relabelled goals (HER); the other terms are
stored per step in ``info``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from magbot_rl import rewards
from magbot_rl.constants import CUBE_HALF_M, GEOMETRY, MOVER
from magbot_rl.kinematics import check_workspace, sample_reachable_poses
from magbot_rl.layout import TileLayout
from magbot_rl.scene import CubeConfig, MagBotConfig, PedestalConfig, SceneConfig
from magbot_rl.simulation import Collisions, Simulation

# Tasks keep movers this far inside the tiles, room for their tracking error.
TRACKING_MARGIN_M = 0.002
SAFE_MOVER_SIZE_M = MOVER.mover_size_m + 2 * TRACKING_MARGIN_M
COLLISION_KINDS = ("mover_mover", "mover_off_tiles", "magbot_tiles", "magbot_objects")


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


@dataclass(frozen=True)
class ReachConfig:
    """MagBot/Reach-v0: bring the gripper to a sampled target."""

    orientation: bool = False  # also match the target's alpha, beta, gamma (as a 6D rotation)
    fingers: bool = False  # also match the target's finger opening
    tolerance_m: float = 0.01  # success radius of the gripper point
    angle_tolerance_rad: float = 0.1  # success tolerance of the orientation (when matched)
    finger_tolerance_m: float = 0.001  # success tolerance of the finger opening (when matched)
    w_distance: float = 1.0  # weight of rewards.distance (gripper to target, scale 0.1 m)
    w_success: float = 1.0  # weight of the success indicator
    w_collision: float = 1.0  # weight of rewards.collision, per kind
    w_workspace: float = 0.2  # weight of rewards.workspace (projected commands)
    w_time: float = 0.0  # weight of rewards.time_step
    terminate_on_collision: bool = True  # end the episode at any collision


@dataclass(frozen=True)
class PickPlaceConfig:
    """MagBot/PickPlace-v0: move the cube from one pedestal to another of a different height and x offset."""

    flip: bool = False  # the paper's simulation task: the cube must end with its white side up
    sparse: bool = False  # reward -1 until success, 0 then (plus the collision and workspace terms)
    start_height_m: float = 0.160  # top of the start pedestal
    goal_height_m: float = 0.185  # top of the goal pedestal
    goal_offset_x_m: tuple[float, float] = (0.15, 0.22)  # range of the goal pedestal's x offset (either side)
    tolerance_m: float = 0.015  # success radius of the cube centre
    angle_tolerance_rad: float = 0.35  # success tolerance of the cube's up axis (flip)
    w_distance: float = 1.0  # weight of rewards.distance (cube to goal, scale 0.1 m)
    w_reach: float = 0.5  # weight of rewards.distance (gripper to cube, scale 0.05 m), dense only
    w_orientation: float = 0.5  # weight of rewards.alignment (cube up axis), flip only
    w_success: float = 2.0  # weight of the success indicator
    w_collision: float = 1.0  # weight of rewards.collision, per kind
    w_workspace: float = 0.2  # weight of rewards.workspace
    terminate_on_collision: bool = False  # the pads brush pedestals when placing; penalised, not fatal


class Task:
    """Base of the tasks. Subclasses set ``name``, ``config_type`` and the hooks below."""

    name = ""
    config_type: type = ReachConfig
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


class ReachTask(Task):
    name = "MagBot/Reach-v0"
    config_type = ReachConfig
    max_episode_steps = 100

    @property
    def goal_size(self) -> int:  # position, then optionally 6D rotation and finger opening
        return 3 + 6 * self.config.orientation + self.config.fingers

    def scene(self) -> SceneConfig:
        return SceneConfig()

    def _sample(self, sim: Simulation, rng: np.random.Generator) -> np.ndarray:
        while True:
            pose = sample_reachable_poses(
                rng, 1, sim.scene.layout, alpha_range_rad=(-0.8, 0.0), gamma_range_rad=(-0.4, 0.4),
                beta_range_rad=(-0.6, 0.6),
            )[0]  # fmt: skip
            if int(check_workspace(pose, False, sim.scene.layout, sim.scene.z_m, mover_size_m=SAFE_MOVER_SIZE_M)) == 0:
                return pose

    def start(self, sim: Simulation, rng: np.random.Generator) -> None:
        start = self._sample(sim, rng)
        sim.reset(magbot_poses=start[None])
        self.target_pose = self._sample(sim, rng)
        c = self.config
        while not (c.orientation and c.fingers):  # keep what the agent does not control: always reachable
            kept = self.target_pose.copy()
            kept[3:6] = kept[3:6] if c.orientation else start[3:6]
            kept[6] = kept[6] if c.fingers else start[6]
            z_p = rng.uniform(GEOMETRY.z_p_min, GEOMETRY.z_p_max)
            kept[2] = z_p + GEOMETRY.n * np.cos(kept[3]) + sim.scene.z_m
            kept[:2] = rng.uniform(0.0, 1.0, 2) * sim.scene.layout.size_m
            if int(check_workspace(kept, False, sim.scene.layout, sim.scene.z_m, mover_size_m=SAFE_MOVER_SIZE_M)) == 0:
                self.target_pose = kept
                break
        self.goal = self._goal_of(self.target_pose)

    def _goal_of(self, pose: np.ndarray) -> np.ndarray:
        parts = [pose[:3]]
        if self.config.orientation:
            parts.append(_pose_rotation_6d(pose))
        if self.config.fingers:
            parts.append(pose[6:7])
        return np.concatenate(parts)

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        return self._goal_of(sim.gripper_pose())

    def observation(self, sim: Simulation) -> np.ndarray:
        return np.concatenate([self.goal, self.goal - self.achieved_goal(sim)])

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        rest = self.goal_size - 3  # rotation and opening parts of the goal
        low = np.concatenate([[-0.5, -0.5, -0.1], -np.ones(rest), -2 * np.ones(self.goal_size)])
        high = np.concatenate([[1.5, 1.5, 0.6], np.ones(rest), 2 * np.ones(self.goal_size)])
        return low, high

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray) -> dict[str, np.ndarray]:
        c = self.config
        return {
            "distance": c.w_distance * rewards.distance(achieved[..., :3], desired[..., :3], 0.1),
            "success": c.w_success * self.success(achieved, desired, np.ones(achieved.shape[:-1])).astype(float),
        }

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        c = self.config
        ok = rewards.reached(achieved[..., :3], desired[..., :3], c.tolerance_m) > 0
        if c.orientation:
            # Columns of rotation matrices: |delta| < 2 sin(angle / 2) per column bounds the angle.
            ok &= rewards.reached(achieved[..., 3:9], desired[..., 3:9], 2 * np.sin(c.angle_tolerance_rad / 2)) > 0
        if c.fingers:
            ok &= np.abs(achieved[..., -1] - desired[..., -1]) <= c.finger_tolerance_m
        return ok


def _pose_rotation_6d(pose: np.ndarray) -> np.ndarray:
    alpha, beta, gamma = pose[3], pose[4], pose[5]
    ca, sa, cb, sb, cg, sg = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
    rz_g = np.array([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]])
    rx_a = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    rz_b = np.array([[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]])
    rotation = rz_g @ rx_a @ rz_b
    return rotation[:, :2].T.ravel()


# ---------------------------------------------------------------------- pick and place
PEDESTAL_Y_M = 0.60  # both pedestals stand on this line; the MagBot grips sideways, facing +y
GRIP_ABOVE_CENTRE_M = 0.001  # the gripper point sits this far above the cube centre, so the pads clear the pedestal
HORIZONTAL = -np.pi / 2  # alpha of a gripper pointing along +y


class PickPlaceTask(Task):
    name = "MagBot/PickPlace-v0"
    config_type = PickPlaceConfig
    goal_conditioned = True
    max_episode_steps = 250

    def __init__(self, **options) -> None:
        super().__init__(**options)
        self.default_axes = (
            ("x", "y", "z", "beta", "finger_opening") if self.config.flip else ("x", "y", "z", "finger_opening")
        )

    @property
    def goal_size(self) -> int:  # cube centre, and its desired up axis when flipping
        return 6 if self.config.flip else 3

    def scene(self) -> SceneConfig:
        c = self.config
        start = (0.38, PEDESTAL_Y_M - 0.06, c.start_height_m + CUBE_HALF_M + GRIP_ABOVE_CENTRE_M, HORIZONTAL, 0.0, 0.0,
                 GEOMETRY.finger_opening_max_m)  # fmt: skip
        return SceneConfig(
            magbots=(MagBotConfig(start),),
            cubes=(CubeConfig((0.38, PEDESTAL_Y_M, c.start_height_m + CUBE_HALF_M)),),
            pedestals=(
                PedestalConfig((0.38, PEDESTAL_Y_M), (0.012, 0.012), c.start_height_m),
                PedestalConfig((0.56, PEDESTAL_Y_M), (0.012, 0.012), c.goal_height_m),
            ),
        )

    def start(self, sim: Simulation, rng: np.random.Generator) -> None:
        c = self.config
        side = rng.choice([-1.0, 1.0])
        start_x = rng.uniform(0.35, 0.41) if side > 0 else rng.uniform(0.55, 0.61)
        goal_x = start_x + side * rng.uniform(*c.goal_offset_x_m)
        gripper = np.array(
            [start_x + rng.uniform(-0.005, 0.005), PEDESTAL_Y_M - rng.uniform(0.05, 0.08),
             c.start_height_m + CUBE_HALF_M + GRIP_ABOVE_CENTRE_M + rng.uniform(0.0, 0.02), HORIZONTAL, 0.0, 0.0,
             GEOMETRY.finger_opening_max_m]
        )  # fmt: skip
        sim.reset(magbot_poses=gripper[None])
        sim.move_pedestal((start_x, PEDESTAL_Y_M), 0)
        sim.move_pedestal((goal_x, PEDESTAL_Y_M), 1)
        sim.place_cube((start_x, PEDESTAL_Y_M, c.start_height_m + CUBE_HALF_M))
        self.start_x, self.start_height = start_x, c.start_height_m + CUBE_HALF_M
        goal = [goal_x, PEDESTAL_Y_M, c.goal_height_m + CUBE_HALF_M]
        self.goal = np.array(goal + ([0.0, 0.0, -1.0] if c.flip else []))

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        position, quat = sim.cube_pose()
        return np.concatenate([position, up_vector(quat)]) if self.config.flip else position

    def observation(self, sim: Simulation) -> np.ndarray:
        position, quat = sim.cube_pose()
        return np.concatenate([position, rotation_6d(quat), position - sim.gripper_pose()[:3], sim.pad_contacts()])

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.concatenate([[-0.5, -0.5, -0.1], -np.ones(6), -np.ones(3), [0, 0]]),
                np.concatenate([[1.5, 1.5, 0.6], np.ones(6), np.ones(3), [1, 1]]))  # fmt: skip

    def goal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low, high = np.array([-0.5, -0.5, -0.1]), np.array([1.5, 1.5, 0.6])
        if self.config.flip:
            low, high = np.concatenate([low, -np.ones(3)]), np.concatenate([high, np.ones(3)])
        return low, high

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray) -> dict[str, np.ndarray]:
        c = self.config
        placed = self.success(achieved, desired, np.ones(achieved.shape[:-1], dtype=bool)).astype(float)
        if c.sparse:
            return {"success": placed - 1.0}
        terms = {"distance": c.w_distance * rewards.distance(achieved[..., :3], desired[..., :3], 0.1),
                 "success": c.w_success * placed}  # fmt: skip
        if c.flip:
            terms["orientation"] = c.w_orientation * rewards.alignment(achieved[..., 3:], desired[..., 3:])
        return terms

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        c = self.config
        ok = rewards.reached(achieved[..., :3], desired[..., :3], c.tolerance_m) > 0
        if c.flip:
            ok &= (achieved[..., 3:] * desired[..., 3:]).sum(-1) >= np.cos(c.angle_tolerance_rad)
        return ok & np.asarray(released, dtype=bool)

    def step_terms(self, sim: Simulation, collisions: Collisions, projection: float) -> dict[str, float]:
        terms = super().step_terms(sim, collisions, projection)
        if not self.config.sparse:
            gripper, cube = sim.gripper_pose()[:3], sim.cube_pose()[0]
            terms["reach"] = float(self.config.w_reach * rewards.distance(gripper, cube, 0.05))
        return terms

    def released(self, sim: Simulation) -> bool:
        return not any(sim.pad_contacts())


# ---------------------------------------------------------------------- transport through traffic
@dataclass(frozen=True)
class TransportConfig:
    """MagBot/Transport-v0: carry the held cube in +y across two lanes of traffic to a goal beyond them."""

    traffic_speed_m_s: tuple[float, float] = (0.2, 0.35)  # range of the traffic movers' speeds
    tolerance_m: float = 0.02  # success radius of the cube centre
    # Weight of rewards.progress: the step's decrease of the cube-to-goal distance, scale 0.02 m. A progress term
    # (not a per-step distance penalty) so that ending the episode early by a collision never pays.
    w_progress: float = 1.0
    w_success: float = 2.0  # weight of the success indicator
    w_collision: float = 1.0  # weight of rewards.collision, per kind
    w_workspace: float = 0.2  # weight of rewards.workspace
    w_time: float = 0.01  # weight of rewards.time_step
    terminate_on_collision: bool = True  # end the episode at any collision


TRANSPORT_LAYOUT = TileLayout.grid(8, 7)  # 1.92 m x 1.68 m
TRAFFIC_LANES_Y_M = (0.60, 1.15)  # the traffic movers patrol these lines along x
TRAFFIC_RANGE_X_M = (0.12, 1.80)
TRANSPORT_START_Y_M, TRANSPORT_GOAL_Y_M = 0.49, 1.713  # gripper (and cube) y at the start and at the goal
CARRY_Z_M = 0.20


def traffic_position(phase_m: float, time_s: float, speed_m_s: float) -> float:
    """x (m) of a traffic mover that bounces along TRAFFIC_RANGE_X_M: a triangle wave of the travelled distance."""
    low, high = TRAFFIC_RANGE_X_M
    span = high - low
    travelled = (phase_m + speed_m_s * time_s) % (2 * span)
    return low + (travelled if travelled <= span else 2 * span - travelled)


class TransportTask(Task):
    name = "MagBot/Transport-v0"
    config_type = TransportConfig
    default_axes = ("x", "y")
    max_episode_steps = 800

    def scene(self) -> SceneConfig:
        start = (0.96, TRANSPORT_START_Y_M, CARRY_Z_M, HORIZONTAL, 0.0, 0.0, 0.010)
        traffic = tuple((TRAFFIC_RANGE_X_M[0] + 0.3 * k, y, 0.0) for k, y in enumerate(TRAFFIC_LANES_Y_M))
        return SceneConfig(
            layout=TRANSPORT_LAYOUT,
            magbots=(MagBotConfig(start),),
            free_movers=traffic,
            cubes=(CubeConfig((0.96, TRANSPORT_START_Y_M, CARRY_Z_M)),),
        )

    def start(self, sim: Simulation, rng: np.random.Generator) -> None:
        x = rng.uniform(0.80, 1.12)
        gripper = np.array([x, TRANSPORT_START_Y_M, CARRY_Z_M, HORIZONTAL, 0.0, 0.0, 0.010])
        span = TRAFFIC_RANGE_X_M[1] - TRAFFIC_RANGE_X_M[0]
        self.traffic = [
            (rng.uniform(0, 2 * span), rng.uniform(*self.config.traffic_speed_m_s)) for _ in TRAFFIC_LANES_Y_M
        ]
        # Start the traffic where its schedule has it, and hold the cube.
        starts = np.array([[traffic_position(p, 0.0, v), y, 0.0] for (p, v), y in zip(self.traffic, TRAFFIC_LANES_Y_M)])
        sim.reset(magbot_poses=gripper[None], free_movers=starts)
        sim.grip_cube()
        self.goal = np.array([rng.uniform(0.80, 1.12), TRANSPORT_GOAL_Y_M, CARRY_Z_M])
        self.start_time = sim.time_s
        self.last_distance_m = self._distance(sim)

    def traffic_schedule(self, time_s: float) -> np.ndarray:
        """Where the traffic movers are planned to be at simulated time ``time_s``: ``(lanes, 2)``."""
        t = time_s - self.start_time
        return np.array([[traffic_position(p, t, v), y] for (p, v), y in zip(self.traffic, TRAFFIC_LANES_Y_M)])

    def before_step(self, sim: Simulation, step: int) -> None:
        ahead = self.traffic_schedule(sim.time_s + sim.control_period_s)
        sim.command_movers(np.column_stack([ahead, np.zeros(len(ahead))]), [3, 4])

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        return sim.cube_pose()[0]

    def observation(self, sim: Simulation) -> np.ndarray:
        position, quat = sim.cube_pose()
        traffic = np.concatenate([sim.mover_poses()[3:, :2], sim.mover_velocities()[3:, :2]], axis=1).ravel()
        return np.concatenate([position, rotation_6d(quat), self.goal, self.goal - position, traffic])

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low = np.concatenate([[-0.5, -0.5, -0.1], -np.ones(6), [-0.5, -0.5, -0.1], -3 * np.ones(3),
                              np.tile([-0.5, -0.5, -3.0, -3.0], 2)])  # fmt: skip
        high = np.concatenate([[2.5, 2.5, 0.6], np.ones(6), [2.5, 2.5, 0.6], 3 * np.ones(3),
                               np.tile([2.5, 2.5, 3.0, 3.0], 2)])  # fmt: skip
        return low, high

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray) -> dict[str, np.ndarray]:
        c = self.config
        success = self.success(achieved, desired, np.ones(achieved.shape[:-1], dtype=bool)).astype(float)
        return {"success": c.w_success * success}

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        return rewards.reached(achieved, desired, self.config.tolerance_m) > 0

    def _distance(self, sim: Simulation) -> float:
        return float(np.linalg.norm(self.goal - sim.cube_pose()[0]))

    def step_terms(self, sim: Simulation, collisions: Collisions, projection: float) -> dict[str, float]:
        c = self.config
        terms = super().step_terms(sim, collisions, projection)
        distance = self._distance(sim)
        terms["progress"] = float(c.w_progress * rewards.progress(-self.last_distance_m, -distance, 0.02))
        terms["time"] = c.w_time * rewards.time_step()
        self.last_distance_m = distance
        return terms


# ---------------------------------------------------------------------- single-track passage
@dataclass(frozen=True)
class SingleTrackConfig:
    """MagBot/SingleTrack-v0: pass from area A to area B through a corridor while a mover comes the other way."""

    corridor_tiles: int = 1  # corridor width: 1 tile (one at a time: someone waits) or 2 (pass side by side)
    oncoming_start_s: tuple[float, float] = (0.0, 8.0)  # when the oncoming mover sets off
    oncoming_speed_m_s: tuple[float, float] = (0.3, 0.5)
    w_progress: float = 1.0  # weight of rewards.progress (platform x along the corridor, scale 0.02 m)
    w_success: float = 5.0  # weight of the success indicator
    w_collision: float = 1.0  # weight of rewards.collision, per kind
    w_workspace: float = 0.2  # weight of rewards.workspace
    w_time: float = 0.01  # weight of rewards.time_step
    terminate_on_collision: bool = True  # end the episode at any collision

    def __post_init__(self) -> None:
        if self.corridor_tiles not in (1, 2):
            raise ValueError(f"corridor_tiles must be 1 or 2, got {self.corridor_tiles}")


AREA_A_COLUMNS, AREA_B_FIRST_COLUMN, CORRIDOR_ROW, TRACK_COLUMNS, TRACK_ROWS = 3, 7, 2, 11, 5
TILE_M = 0.24
CORRIDOR_Y_M = (CORRIDOR_ROW + 0.5) * TILE_M  # the MagBot's line through the corridor (its lower tile row)
ONCOMING_LANE_Y_M = {1: CORRIDOR_Y_M, 2: CORRIDOR_Y_M + TILE_M}  # the oncoming mover's line
AREA_B_X_M = AREA_B_FIRST_COLUMN * TILE_M
PARKING_A = (0.36, 1.08)  # where the oncoming mover ends, out of the MagBot's way
ONCOMING_WAIT = (2.30, 0.96)


def single_track_layout(corridor_tiles: int) -> TileLayout:
    """Two 3- and 4-column areas joined by a corridor of 1 or 2 tile rows, on an 11 x 5 grid."""
    tiles = np.ones((TRACK_COLUMNS, TRACK_ROWS), dtype=bool)
    tiles[AREA_A_COLUMNS:AREA_B_FIRST_COLUMN] = False
    tiles[AREA_A_COLUMNS:AREA_B_FIRST_COLUMN, CORRIDOR_ROW : CORRIDOR_ROW + corridor_tiles] = True
    return TileLayout(tuple(tuple(bool(v) for v in row) for row in tiles))


class SingleTrackTask(Task):
    name = "MagBot/SingleTrack-v0"
    config_type = SingleTrackConfig
    default_axes = ("x", "y", "z")
    needs_mode_switch = True
    max_episode_steps = 600

    def scene(self) -> SceneConfig:
        start = (0.36, 0.32, GEOMETRY.z_p_max - 0.02 + 0.001 + GEOMETRY.n, 0.0, 0.0, 0.0, 0.0)
        return SceneConfig(
            layout=single_track_layout(self.config.corridor_tiles),
            magbots=(MagBotConfig(start),),
            free_movers=(ONCOMING_WAIT + (0.0,),),
        )

    def start(self, sim: Simulation, rng: np.random.Generator) -> None:
        c = self.config
        start = np.array(sim.scene.magbots[0].pose)
        start[0] += rng.uniform(-0.01, 0.01)
        sim.reset(magbot_poses=start[None])
        lane_y = ONCOMING_LANE_Y_M[c.corridor_tiles]
        self.route = np.array([ONCOMING_WAIT, (ONCOMING_WAIT[0], lane_y), (PARKING_A[0], lane_y), PARKING_A])
        self.leg_lengths_m = np.linalg.norm(np.diff(self.route, axis=0), axis=1).tolist()
        self.depart_s = sim.time_s + rng.uniform(*c.oncoming_start_s)
        self.speed = rng.uniform(*c.oncoming_speed_m_s)
        self.goal = np.array([AREA_B_X_M + 0.345 + 0.02])  # platform x with every mover inside area B
        self.last_x = self.platform_x(sim)

    @staticmethod
    def platform_x(sim: Simulation) -> float:
        """x (m) of the platform: the midpoint of movers 1 and 2."""
        (x1, x2) = sim.mover_poses()[:2, 0].tolist()
        return (x1 + x2) / 2

    def oncoming_schedule(self, time_s: float) -> np.ndarray:
        """Planned (x, y) of the oncoming mover at simulated time ``time_s``: along its route at constant speed."""
        travelled = max(time_s - self.depart_s, 0.0) * self.speed
        for a, b, length in zip(self.route[:-1], self.route[1:], self.leg_lengths_m):
            if travelled <= length:
                return a + (b - a) * (travelled / length)
            travelled -= length
        return self.route[-1].copy()

    def before_step(self, sim: Simulation, step: int) -> None:
        ahead = self.oncoming_schedule(sim.time_s + sim.control_period_s)
        sim.command_movers(np.array([[ahead[0], ahead[1], 0.0]]), [3])

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        return np.array([self.platform_x(sim)])

    def observation(self, sim: Simulation) -> np.ndarray:
        oncoming = np.concatenate([sim.mover_poses()[3, :2], sim.mover_velocities()[3, :2]])
        corridor = [AREA_A_COLUMNS * TILE_M, AREA_B_X_M, CORRIDOR_Y_M, self.config.corridor_tiles * TILE_M]
        return np.concatenate([oncoming, corridor, self.goal, self.goal - self.achieved_goal(sim)])

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low = np.array([-0.5, -0.5, -3.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3.0])
        high = np.array([3.0, 2.0, 3.0, 3.0, 3.0, 3.0, 2.0, 1.0, 3.0, 3.0])
        return low, high

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray) -> dict[str, np.ndarray]:
        success = self.success(achieved, desired, np.ones(achieved.shape[:-1], dtype=bool)).astype(float)
        return {"success": self.config.w_success * success}

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        return achieved[..., 0] >= desired[..., 0]

    def step_terms(self, sim: Simulation, collisions: Collisions, projection: float) -> dict[str, float]:
        c = self.config
        terms = super().step_terms(sim, collisions, projection)
        x = self.platform_x(sim)
        terms["progress"] = float(c.w_progress * rewards.progress(self.last_x, x, 0.02))
        terms["time"] = c.w_time * rewards.time_step()
        self.last_x = x
        return terms
