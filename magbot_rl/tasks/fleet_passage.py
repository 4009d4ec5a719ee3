"""Fleet passage: MagBots going opposite ways between two areas joined by a corridor one or two tiles wide.

The floor is SingleTrack's (areas of 3 and 4 columns, a 4-column corridor) with three tile rows either side of the
corridor. Even MagBots start in area A (below the corridor's rows) and go to area B, odd ones the other way (above
them); all start in single-track mode with the platform low, one tile row each. Each MagBot's goal is its bay, one
tile row of the far area off the corridor's rows, so that a MagBot that has arrived leaves the corridor free; the
first of a direction to start parks in the far row, the second nearer. On one tile the MagBots must take turns; on
two they pass side by side only if at least one is in single-track mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from magbot_rl.model.constants import GEOMETRY, MOVER
from magbot_rl.model.layout import TileLayout
from magbot_rl.model.scene import MagBotConfig, SceneConfig
from magbot_rl.sim.simulation import TRACKING_MARGIN_M, Simulation
from magbot_rl.tasks.base import MOVER_SPEED_RANGE_M_S, ResetOption, TaskConfig, option
from magbot_rl.tasks.fleet import N_MAGBOTS_RANGE, FleetEvaluation, FleetTask, platform_xy
from magbot_rl.tasks.single_track import AREA_A_COLUMNS, AREA_B_FIRST_COLUMN, TILE_M, TRACK_COLUMNS

SIDE_ROWS = 3  # tile rows of each area either side of the corridor's rows
AREA_A_X_M = AREA_A_COLUMNS * TILE_M / 2  # centre x of area A (3 columns)
AREA_B_X_M = (AREA_B_FIRST_COLUMN + TRACK_COLUMNS) * TILE_M / 2  # centre x of area B (4 columns)
LOW_GRIPPER_Z_M = GEOMETRY.z_p_min + 0.002 + MOVER.z_m + GEOMETRY.n  # gripper up, mover 3 right below the platform
# A mover is in its bay when its footprint, with the tracking margin, lies in the bay's tile row and area.
BAY_HALF_M = MOVER.mover_size_m / 2 + TRACKING_MARGIN_M
START_JITTER_M = 0.01  # the starts are drawn this far either way in x and y about their spots
SHUTTLE_SPEED_M_S = (0.2, 0.4)  # range of the shuttles' speeds (assumption: slow traffic)


@dataclass(frozen=True)
class PassageConfig(TaskConfig):
    """Fleet passage: every MagBot goes through the corridor to its bay in the far area."""

    n_magbots: int = option(2, within=N_MAGBOTS_RANGE)  # even ones go A -> B, odd ones B -> A
    corridor_tiles: int = option(1, choices=(1, 2))  # corridor width: 1 tile (take turns) or 2 (pass side by side)
    n_shuttles: int = option(0, low=0, high=4)  # free movers patrolling the outer tile rows of the areas
    shuttle_speed_m_s: tuple[float, float] = option(SHUTTLE_SPEED_M_S, within=MOVER_SPEED_RANGE_M_S, ordered=True)
    w_progress: float = 1.0  # weight of rewards.progress along its route (scale 0.02 m)
    w_success: float = 5.0  # weight of the success indicator (paid at the step it arrives)
    w_collision: float = 1.0  # weight of rewards.collision, per kind charged to the MagBot
    w_workspace: float = 0.2  # weight of rewards.workspace
    w_time: float = 0.01  # weight of rewards.time_step
    terminate_on_collision: bool = True  # a MagBot charged with a collision finishes (and stays as an obstacle)


def passage_layout(corridor_tiles: int) -> TileLayout:
    """SingleTrack's areas and corridor with :data:`SIDE_ROWS` rows either side of the corridor's rows."""
    tiles = np.ones((TRACK_COLUMNS, 2 * SIDE_ROWS + corridor_tiles), dtype=bool)
    tiles[AREA_A_COLUMNS:AREA_B_FIRST_COLUMN] = False
    tiles[AREA_A_COLUMNS:AREA_B_FIRST_COLUMN, SIDE_ROWS : SIDE_ROWS + corridor_tiles] = True
    return TileLayout(tuple(tuple(bool(v) for v in row) for row in tiles))


def row_y(row: int) -> float:
    """Centre y (m) of a tile row."""
    return (row + 0.5) * TILE_M


class PassageTask(FleetTask):
    name = "passage"
    config_type = PassageConfig
    axes = ("x", "y", "z")
    needs_mode_switch = True
    own_size = 7
    reset_options = {
        "start_offsets_m": ResetOption("(x, y) offset (m) of each MagBot's start from its spot, rows for "
                                       "MagBots 0-3 (those beyond n_magbots unused)",
                                       (4, 2), -START_JITTER_M, START_JITTER_M),
    }  # fmt: skip

    @property
    def max_episode_steps(self) -> int:  # one at a time through a one-tile corridor, with room to spare
        return 300 * self.n_magbots

    # ------------------------------------------------------------------ the route of each MagBot
    def direction(self, b: int) -> int:
        """+1: from area A to area B; -1: the other way."""
        return 1 if b % 2 == 0 else -1

    def lane_row(self, b: int) -> int:
        """The tile row it drives along through the corridor (one-tile: the corridor; two: its own side)."""
        return SIDE_ROWS + (0 if self.direction(b) > 0 else self.config.corridor_tiles - 1)

    def start_row(self, b: int) -> int:
        """First of a direction next to the corridor's rows, the second one row further out."""
        j = b // 2
        return SIDE_ROWS - 1 - j if self.direction(b) > 0 else SIDE_ROWS + self.config.corridor_tiles + j

    def bay_row(self, b: int) -> int:
        """First of a direction to the far row of its side, the second next to the corridor's rows."""
        j = b // 2
        return SIDE_ROWS - 2 + j if self.direction(b) > 0 else SIDE_ROWS + self.config.corridor_tiles + 1 - j

    def area_x(self, b: int, far: bool) -> tuple[float, float]:
        """x range (m) of the start area (``far`` False) or the far one."""
        in_a = (self.direction(b) > 0) != far
        return (0.0, AREA_A_COLUMNS * TILE_M) if in_a else (AREA_B_FIRST_COLUMN * TILE_M, TRACK_COLUMNS * TILE_M)

    def spot_x(self, b: int, far: bool) -> float:
        return AREA_A_X_M if (self.direction(b) > 0) != far else AREA_B_X_M

    def route(self, b: int) -> np.ndarray:
        """Platform (x, y) waypoints ``(4, 2)``: start spot, onto its lane, along it into the far area, its bay."""
        start_x, far_x = self.spot_x(b, False), self.spot_x(b, True)
        lane_y = row_y(self.lane_row(b))
        return np.array([[start_x, row_y(self.start_row(b))], [start_x, lane_y], [far_x, lane_y],
                         [far_x, row_y(self.bay_row(b))]])  # fmt: skip

    def shuttle_lanes(self) -> tuple[tuple[float, float, float], ...]:
        """The outer tile rows of the areas, none of them anyone's start or bay: A's and B's bottom row, B's and
        A's top row."""
        top = row_y(2 * SIDE_ROWS + self.config.corridor_tiles - 1)
        a = (BAY_HALF_M, AREA_A_COLUMNS * TILE_M - BAY_HALF_M)
        b = (AREA_B_FIRST_COLUMN * TILE_M + BAY_HALF_M, TRACK_COLUMNS * TILE_M - BAY_HALF_M)
        return (*a, row_y(0)), (*b, top), (*b, row_y(0)), (*a, top)

    # ------------------------------------------------------------------ scene and start
    def _start_pose(self, b: int, offset_m: np.ndarray) -> np.ndarray:
        x, y = self.route(b)[0] + offset_m
        return np.array([x, y, LOW_GRIPPER_Z_M, 0.0, 0.0, 0.0, 0.0])

    def scene(self) -> SceneConfig:
        lanes = self.shuttle_lanes()[: self.n_shuttles]
        return SceneConfig(
            layout=passage_layout(self.config.corridor_tiles),
            magbots=tuple(MagBotConfig(tuple(self._start_pose(b, np.zeros(2))), True) for b in range(self.n_magbots)),
            free_movers=tuple((low, y, 0.0) for low, _, y in lanes),
        )

    def start(self, sim: Simulation, rng: np.random.Generator, options: dict[str, np.ndarray]) -> None:
        drawn = rng.uniform(-START_JITTER_M, START_JITTER_M, size=(4, 2))
        offsets = options.get("start_offsets_m", drawn)
        poses = np.stack([self._start_pose(b, offsets[b]) for b in range(self.n_magbots)])
        shuttles = self.start_shuttles(rng, self.config.shuttle_speed_m_s)
        sim.reset(magbot_poses=poses, free_movers=shuttles if self.n_shuttles else None)
        self.routes = [self.route(b) for b in range(self.n_magbots)]
        self.route_lengths_m = [float(np.linalg.norm(np.diff(r, axis=0), axis=1).sum()) for r in self.routes]
        self.reset_progress(sim)

    # ------------------------------------------------------------------ outcome and observation
    def in_bay(self, sim: Simulation, b: int) -> bool:
        """Whether every mover of MagBot ``b`` lies in its bay (footprints with the tracking margin)."""
        movers = sim.magbots[b].mover_poses()
        low, high = self.area_x(b, far=True)
        bay_y = row_y(self.bay_row(b))
        inside_x = (movers[:, 0] >= low + BAY_HALF_M) & (movers[:, 0] <= high - BAY_HALF_M)
        inside_y = np.abs(movers[:, 1] - bay_y) <= TILE_M / 2 - BAY_HALF_M
        return bool((inside_x & inside_y).all())

    def evaluate(self, sim: Simulation) -> FleetEvaluation:
        success = np.array([self.in_bay(sim, b) for b in range(self.n_magbots)])
        progress = np.array([route_progress(self.routes[b], platform_xy(sim, b)) for b in range(self.n_magbots)])
        return FleetEvaluation(success, progress, np.zeros(self.n_magbots, dtype=bool))

    def own_observation(self, sim: Simulation, b: int) -> np.ndarray:
        """Bay centre minus platform (2), platform (x, y) (2), lane y minus platform y, direction (+-1), share of
        the route done."""
        platform = platform_xy(sim, b)
        route = self.routes[b]
        share = route_progress(route, platform) / self.route_lengths_m[b]
        return np.concatenate([route[-1] - platform, platform, [route[1, 1] - platform[1], self.direction(b), share]])

    def own_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([-3.5, -3.5, -0.5, -0.5, -3.5, -1.0, 0.0]), np.array([3.5, 3.5, 3.5, 3.5, 3.5, 1.0, 1.0])


def route_progress(route: np.ndarray, point: np.ndarray) -> float:
    """Arc length (m) along the polyline ``route`` ``(W, 2)`` of the point on it nearest ``point`` ``(2,)``."""
    a, b = route[:-1], route[1:]
    edge = b - a
    length = np.linalg.norm(edge, axis=1)
    t = np.clip(((point - a) * edge).sum(1) / np.maximum(length**2, 1e-12), 0.0, 1.0)
    distance = np.linalg.norm(a + t[:, None] * edge - point, axis=1)
    nearest = int(np.argmin(distance))
    return float(length[:nearest].sum() + t[nearest] * length[nearest])
