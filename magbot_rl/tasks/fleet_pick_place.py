"""Fleet pick and place: each MagBot takes its own cube from its own station to its own goal, on crossing routes.

MagBots work in crossing pairs, each pair on its own 6 x 5 tile block (a third MagBot works alone on the second
block). In a pair the even MagBot grips from below (facing +y) and carries its cube in +x, the odd one grips from
above (facing -y) and carries in -x; their pedestal lines lie :data:`LINE_OFFSET_M` either side of PickPlace's line,
closer than the pads and cubes are wide, so that two carries that meet collide: the crossing zone is taken in turns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from magbot_rl import rewards
from magbot_rl.model.constants import CUBE_HALF_M, GEOMETRY
from magbot_rl.model.layout import TileLayout
from magbot_rl.model.scene import CubeConfig, MagBotConfig, PedestalConfig, SceneConfig
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks.base import ResetOption, TaskConfig, option, rotation_6d
from magbot_rl.tasks.fleet import N_MAGBOTS_RANGE, FleetEvaluation, FleetTask
from magbot_rl.tasks.pick_place import GRIP_ABOVE_CENTRE_M, HORIZONTAL, PEDESTAL_Y_M
from magbot_rl.tasks.single_track import TILE_M

PAIR_COLUMNS, ROWS = 6, 5  # tile block of one crossing pair
LINE_OFFSET_M = 0.006  # each pair's pedestal lines lie this far below and above PEDESTAL_Y_M (assumption)
# Station and goal x (m) in a pair's block, for the MagBot gripping from below and the one from above: the routes
# overlap in 0.62-0.90 m; each goal lies outside the other's route, so a MagBot finished at its goal is in no one's way.
STATION_X_M, GOAL_X_M = (0.62, 0.90), (1.02, 0.50)
JITTER_M = 0.015  # stations and goals are drawn this far either way in x about their spots
PEDESTAL_SIZE_M = (0.012, 0.012)  # as PickPlace's


@dataclass(frozen=True)
class FleetPickPlaceConfig(TaskConfig):
    """Fleet pick and place: every MagBot moves its cube from its station to its goal pedestal."""

    n_magbots: int = option(2, within=N_MAGBOTS_RANGE)
    # Pedestal tops (m): a carried cube passes over the other's pedestals and the cube waiting on its station.
    start_height_m: float = option(0.160, low=0.160, high=0.170)
    goal_height_m: float = option(0.165, low=0.160, high=0.175)
    tolerance_m: float = option(0.015, low=0.0, low_open=True)  # success radius of the cube centre
    w_progress: float = 1.0  # weight of rewards.progress of minus (gripper-to-cube + cube-to-goal distance), 0.02 m
    w_success: float = 5.0  # weight of the success indicator (paid at the step it places)
    w_collision: float = 1.0  # weight of rewards.collision, per kind charged to the MagBot
    w_workspace: float = 0.2  # weight of rewards.workspace
    w_time: float = 0.01  # weight of rewards.time_step
    terminate_on_collision: bool = False  # as PickPlace: pads brush pedestals when placing; penalised, not fatal


class FleetPickPlaceTask(FleetTask):
    name = "pick_place"
    config_type = FleetPickPlaceConfig
    axes = ("x", "y", "z", "finger_opening")
    needs_mode_switch = True
    own_size = 20
    reset_options = {
        "station_x_m": ResetOption("x offset (m) of each MagBot's station (and cube) from its spot, for "
                                   "MagBots 0-3 (those beyond n_magbots unused)", (4,),
                                   -JITTER_M, JITTER_M),
        "goal_x_m": ResetOption("x offset (m) of each MagBot's goal from its spot, for MagBots 0-3", (4,),
                                -JITTER_M, JITTER_M),
    }  # fmt: skip

    @property
    def max_episode_steps(self) -> int:  # the two of a pair one after the other, with room to spare
        return 600

    @property
    def n_pairs(self) -> int:
        return (self.n_magbots + 1) // 2

    # ------------------------------------------------------------------ geometry of each MagBot
    def facing(self, b: int) -> float:
        """+1: grips from below, facing +y; -1: from above, facing -y."""
        return 1.0 if b % 2 == 0 else -1.0

    def line_y(self, b: int) -> float:
        """y (m) of its pedestals' line."""
        return PEDESTAL_Y_M - self.facing(b) * LINE_OFFSET_M

    def heading(self, b: int) -> float:
        return 0.0 if self.facing(b) > 0 else np.pi

    def grip_pose(self, b: int, x: float, y: float, z: float, opening_m: float) -> np.ndarray:
        """Gripper pose ``(7,)`` of MagBot ``b`` horizontal towards its line, its point ``GRIP_ABOVE_CENTRE_M``
        above a cube centre at ``z``."""
        return np.array([x, y, z + GRIP_ABOVE_CENTRE_M, HORIZONTAL, 0.0, self.heading(b), opening_m])

    def _spots(self, b: int, station_offset: float, goal_offset: float) -> tuple[float, float]:
        origin = (b // 2) * PAIR_COLUMNS * TILE_M
        return origin + STATION_X_M[b % 2] + station_offset, origin + GOAL_X_M[b % 2] + goal_offset

    # ------------------------------------------------------------------ scene and start
    def scene(self) -> SceneConfig:
        c = self.config
        magbots, cubes, pedestals = [], [], []
        for b in range(self.n_magbots):
            station, goal = self._spots(b, 0.0, 0.0)
            y = self.line_y(b)
            pose = self.grip_pose(b, station, y - self.facing(b) * 0.06, c.start_height_m + CUBE_HALF_M, 0.017)
            magbots.append(MagBotConfig(tuple(pose)))
            cubes.append(CubeConfig((station, y, c.start_height_m + CUBE_HALF_M)))
            pedestals += [PedestalConfig((station, y), PEDESTAL_SIZE_M, c.start_height_m),
                          PedestalConfig((goal, y), PEDESTAL_SIZE_M, c.goal_height_m)]  # fmt: skip
        return SceneConfig(
            layout=TileLayout.grid(PAIR_COLUMNS * self.n_pairs, ROWS),
            magbots=tuple(magbots),
            cubes=tuple(cubes),
            pedestals=tuple(pedestals),
        )

    def start(self, sim: Simulation, rng: np.random.Generator, options: dict[str, np.ndarray]) -> None:
        c = self.config
        stations = options.get("station_x_m", rng.uniform(-JITTER_M, JITTER_M, 4))
        goals = options.get("goal_x_m", rng.uniform(-JITTER_M, JITTER_M, 4))
        behind = rng.uniform(0.05, 0.08, 4)  # the gripper starts this far behind its cube
        above = rng.uniform(0.0, 0.02, 4)  # and this far above it
        self.stations_x, self.goals = [], []
        poses = []
        for b in range(self.n_magbots):
            station, goal = self._spots(b, stations[b], goals[b])
            y, start_z = self.line_y(b), c.start_height_m + CUBE_HALF_M
            pose = self.grip_pose(b, station, y - self.facing(b) * behind[b], start_z + above[b], 0.017)
            pose[6] = GEOMETRY.finger_opening_max_m
            self.workspace_error(sim, pose, f"start pose of MagBot {b}")
            poses.append(pose)
            self.stations_x.append(station)
            self.goals.append(np.array([goal, y, c.goal_height_m + CUBE_HALF_M]))
        sim.reset(magbot_poses=np.stack(poses))
        for b in range(self.n_magbots):
            y = self.line_y(b)
            sim.move_pedestal((self.stations_x[b], y), 2 * b)
            sim.move_pedestal(tuple(self.goals[b][:2]), 2 * b + 1)
            sim.place_cube((self.stations_x[b], y, c.start_height_m + CUBE_HALF_M), cube=b)
        self.start_height = c.start_height_m + CUBE_HALF_M
        self.reset_progress(sim)

    # ------------------------------------------------------------------ outcome and observation
    def evaluate(self, sim: Simulation) -> FleetEvaluation:
        n = self.n_magbots
        cubes = np.stack([sim.cube_pose(b)[0] for b in range(n)])
        goals = np.stack(self.goals)
        grippers = np.stack([sim.magbots[b].gripper_pose()[:3] for b in range(n)])
        released = np.array([not any(sim.magbots[b].pad_contacts(b)) for b in range(n)])
        success = (rewards.reached(cubes, goals, self.config.tolerance_m) > 0) & released
        potential = -(np.linalg.norm(grippers - cubes, axis=1) + np.linalg.norm(cubes - goals, axis=1))
        lost = np.isin(np.arange(n), sim.cubes_off_layout())
        return FleetEvaluation(success, potential, lost)

    def own_observation(self, sim: Simulation, b: int) -> np.ndarray:
        """Cube position (3), its 6D rotation, cube minus gripper (3), pad contacts (2), goal (3), goal minus cube."""
        position, quat = sim.cube_pose(b)
        gripper = sim.magbots[b].gripper_pose()[:3]
        return np.concatenate([position, rotation_6d(quat), position - gripper, sim.magbots[b].pad_contacts(b),
                               self.goals[b], self.goals[b] - position])  # fmt: skip

    def own_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low = np.concatenate(
            [[-0.5, -0.5, -0.1], -np.ones(6), -np.ones(3), [0, 0], [-0.5, -0.5, -0.1], -np.full(3, 3.5)]
        )
        high = np.concatenate([[3.5, 1.7, 1.0], np.ones(6), np.ones(3), [1, 1], [3.5, 1.7, 1.0], np.full(3, 3.5)])
        return low, high
