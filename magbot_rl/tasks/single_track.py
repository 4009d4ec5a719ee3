"""MagBot/SingleTrack-v0: pass through a one- or two-tile corridor while a mover comes the other way."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from magbot_rl import rewards
from magbot_rl.model.constants import GEOMETRY
from magbot_rl.model.layout import TileLayout
from magbot_rl.model.scene import MagBotConfig, SceneConfig
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks.base import MOVER_SPEED_RANGE_M_S, ResetOption, Task, TaskConfig, option

ONCOMING_START_RANGE_S = (0.0, 24.0)  # when the oncoming mover may set off (s after the start)


@dataclass(frozen=True)
class SingleTrackConfig(TaskConfig):
    """MagBot/SingleTrack-v0: pass from area A to area B through a corridor while a mover comes the other way."""

    # Corridor width: 1 tile (one at a time: someone waits) or 2 (pass side by side).
    corridor_tiles: int = option(1, choices=(1, 2))
    # Ranges (low <= high) the episodes draw from, inside the reset options' (0-24 s, 0.05-2 m/s).
    oncoming_start_s: tuple[float, float] = option(
        (0.0, 8.0), within=ONCOMING_START_RANGE_S, ordered=True
    )  # departure (s)
    oncoming_speed_m_s: tuple[float, float] = option(
        (0.3, 0.5), within=MOVER_SPEED_RANGE_M_S, ordered=True
    )  # its speed
    w_progress: float = 1.0  # weight of rewards.progress (platform x along the corridor, scale 0.02 m)
    w_success: float = 5.0  # weight of the success indicator
    w_collision: float = 1.0  # weight of rewards.collision, per kind
    w_workspace: float = 0.2  # weight of rewards.workspace
    w_time: float = 0.01  # weight of rewards.time_step
    terminate_on_collision: bool = True  # end the episode at any collision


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
    reset_options = {
        "start_x_m": ResetOption("x of the gripper at the start (m), in area A", (), 0.33, 0.39),
        "oncoming_start_s": ResetOption("when the oncoming mover sets off (s after the start)", (),
                                        *ONCOMING_START_RANGE_S),
        "oncoming_speed_m_s": ResetOption("speed of the oncoming mover (m/s)", (), *MOVER_SPEED_RANGE_M_S),
    }  # fmt: skip

    def scene(self) -> SceneConfig:
        start = (0.36, 0.32, GEOMETRY.z_p_max - 0.02 + 0.001 + GEOMETRY.n, 0.0, 0.0, 0.0, 0.0)
        return SceneConfig(
            layout=single_track_layout(self.config.corridor_tiles),
            magbots=(MagBotConfig(start),),
            free_movers=(ONCOMING_WAIT + (0.0,),),
        )

    def start(self, sim: Simulation, rng: np.random.Generator, options: dict[str, np.ndarray]) -> None:
        c = self.config
        start = np.array(sim.scene.magbots[0].pose)
        start[0] = float(options.get("start_x_m", start[0] + rng.uniform(-0.01, 0.01)))
        sim.reset(magbot_poses=start[None])
        lane_y = ONCOMING_LANE_Y_M[c.corridor_tiles]
        self.route = np.array([ONCOMING_WAIT, (ONCOMING_WAIT[0], lane_y), (PARKING_A[0], lane_y), PARKING_A])
        self.leg_lengths_m = np.linalg.norm(np.diff(self.route, axis=0), axis=1).tolist()
        self.depart_s = sim.time_s + float(options.get("oncoming_start_s", rng.uniform(*c.oncoming_start_s)))
        self.speed = float(options.get("oncoming_speed_m_s", rng.uniform(*c.oncoming_speed_m_s)))
        self.goal = np.array([AREA_B_X_M + 0.345 + 0.02])  # platform x with every mover inside area B
        self.last_x = self.platform_x(sim)

    @staticmethod
    def platform_x(sim: Simulation) -> float:
        """x (m) of the platform: the midpoint of movers 1 and 2."""
        (x1, x2) = sim.magbots[0].mover_poses()[:2, 0].tolist()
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
        sim.free_movers[0].command(np.array([ahead[0], ahead[1], 0.0]))

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        return np.array([self.platform_x(sim)])

    def observation(self, sim: Simulation) -> np.ndarray:
        oncoming_mover = sim.free_movers[0]
        oncoming = np.concatenate([oncoming_mover.pose()[:2], oncoming_mover.velocity()[:2]])
        corridor = [AREA_A_COLUMNS * TILE_M, AREA_B_X_M, CORRIDOR_Y_M, self.config.corridor_tiles * TILE_M]
        departs_in_s = max(self.depart_s - sim.time_s, 0.0)  # the traffic's schedule, which its controller knows
        return np.concatenate([oncoming, [departs_in_s], corridor, self.goal, self.goal - self.achieved_goal(sim)])

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low = np.array([-0.5, -0.5, -3.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3.0])
        high = np.array([3.0, 2.0, 3.0, 3.0, ONCOMING_START_RANGE_S[1], 3.0, 3.0, 2.0, 1.0, 3.0, 3.0])
        return low, high

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray, success: np.ndarray) -> dict[str, np.ndarray]:
        return {"success": self.config.w_success * success.astype(float)}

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
