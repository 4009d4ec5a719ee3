"""MagBot/Transport-v0: carry the held cube across two lanes of traffic movers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from magbot_rl import rewards
from magbot_rl.model.layout import TileLayout
from magbot_rl.model.scene import CubeConfig, MagBotConfig, SceneConfig
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks.base import MOVER_SPEED_RANGE_M_S, ResetOption, Task, TaskConfig, option, rotation_6d, term_floor
from magbot_rl.tasks.pick_place import HORIZONTAL


@dataclass(frozen=True)
class TransportConfig(TaskConfig):
    """MagBot/Transport-v0: carry the held cube in +y across two lanes of traffic to a goal beyond them."""

    # Range of the traffic movers' speeds, low <= high, inside the traffic_speed_m_s reset option's 0.05-2 m/s.
    traffic_speed_m_s: tuple[float, float] = option(
        (0.2, 0.35), low=MOVER_SPEED_RANGE_M_S[0], high=MOVER_SPEED_RANGE_M_S[1], ordered=True
    )
    tolerance_m: float = option(0.02, low=0.0, low_open=True)  # success radius of the cube centre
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
TRANSPORT_X_RANGE_M = (0.80, 1.12)  # range of the start's and the goal's x
TRAFFIC_SPAN_M = TRAFFIC_RANGE_X_M[1] - TRAFFIC_RANGE_X_M[0]
# A crossing sets off only where the lane's traffic will keep CROSSING_BAND_M clear of the gripper's x for
# CROSSING_S (the MagBot's movers take about 1.4 s through a lane); one under way goes on while the lane stays clear
# for CONTINUE_S, else backs to its spot. The margins are for a cloned policy, which is slower and less exact.
CROSSING_S, CONTINUE_S = 2.0, 1.2
CROSSING_BAND_M = 0.345 + 0.0775 + 0.03  # the traffic keeps this far in x from the gripper: footprints plus margin
# How far ahead the lanes are looked at (s): a traffic mover's slowest round trip at the task's default speeds, 2 x
# 1.68 m at 0.2 m/s, is 16.8 s. Slower traffic (the options allow 0.05 m/s) can show the horizon, "not within it",
# for a lane that clears later.
WAIT_HORIZON_S = 17.0


def traffic_position(phase_m, time_s, speed_m_s):
    """x (m) of a traffic mover that bounces along TRAFFIC_RANGE_X_M: a triangle wave of the travelled distance
    (NumPy arrays broadcast)."""
    travelled = np.mod(np.add(phase_m, np.multiply(speed_m_s, time_s)), 2 * TRAFFIC_SPAN_M)
    return TRAFFIC_RANGE_X_M[0] + np.where(travelled <= TRAFFIC_SPAN_M, travelled, 2 * TRAFFIC_SPAN_M - travelled)


def lane_clearance_s(
    phases_m: np.ndarray, speeds_m_s: np.ndarray, elapsed_s: float, x_m: float, period_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per lane ``(lanes,)``, for traffic movers bouncing from ``phases_m`` at ``speeds_m_s``, ``elapsed_s`` after
    the start, sampled each control period: the seconds until a crossing may set off at ``x_m`` (its traffic keeps
    CROSSING_BAND_M clear for CROSSING_S from then), and how long the lane stays clear from now (0: not clear now).
    WAIT_HORIZON_S where that does not happen, or lasts, within the horizon."""
    window, horizon = int(round(CROSSING_S / period_s)), int(round(WAIT_HORIZON_S / period_s))
    times = elapsed_s + period_s * np.arange(horizon + window)
    x = traffic_position(np.asarray(phases_m)[:, None], times[None], np.asarray(speeds_m_s)[:, None])
    close = np.abs(x - x_m) < CROSSING_BAND_M

    def first(flags: np.ndarray) -> np.ndarray:  # seconds to the first True in each row, else the horizon
        return np.where(flags.any(axis=1), flags.argmax(axis=1) * period_s, WAIT_HORIZON_S)

    counts = np.cumsum(np.pad(close.astype(int), ((0, 0), (1, 0))), axis=1)  # close samples before each sample
    blocked = counts[:, window:] - counts[:, :-window]  # close samples in the window starting at each sample
    return first(blocked[:, :horizon] == 0), np.minimum(first(close), WAIT_HORIZON_S)


class TransportTask(Task):
    name = "MagBot/Transport-v0"
    config_type = TransportConfig
    default_axes = ("x", "y")
    max_episode_steps = 800
    reset_options = {
        "start_x_m": ResetOption("x of the gripper and the held cube at the start (m)", (), *TRANSPORT_X_RANGE_M),
        "goal_x_m": ResetOption("x of the goal (m)", (), *TRANSPORT_X_RANGE_M),
        "traffic_phase_m": ResetOption("distance each traffic mover has travelled on its bouncing route at the start "
                                       "(m), one per lane", (2,), 0.0, 2 * TRAFFIC_SPAN_M),
        "traffic_speed_m_s": ResetOption("speed of each traffic mover (m/s), one per lane", (2,),
                                         *MOVER_SPEED_RANGE_M_S),
    }  # fmt: skip

    def scene(self) -> SceneConfig:
        start = (0.96, TRANSPORT_START_Y_M, CARRY_Z_M, HORIZONTAL, 0.0, 0.0, 0.010)
        traffic = tuple((TRAFFIC_RANGE_X_M[0] + 0.3 * k, y, 0.0) for k, y in enumerate(TRAFFIC_LANES_Y_M))
        return SceneConfig(
            layout=TRANSPORT_LAYOUT,
            magbots=(MagBotConfig(start),),
            free_movers=traffic,
            cubes=(CubeConfig((0.96, TRANSPORT_START_Y_M, CARRY_Z_M)),),
        )

    def start(self, sim: Simulation, rng: np.random.Generator, options: dict[str, np.ndarray]) -> None:
        x = float(options.get("start_x_m", rng.uniform(*TRANSPORT_X_RANGE_M)))
        gripper = np.array([x, TRANSPORT_START_Y_M, CARRY_Z_M, HORIZONTAL, 0.0, 0.0, 0.010])
        drawn = np.array([(rng.uniform(0, 2 * TRAFFIC_SPAN_M), rng.uniform(*self.config.traffic_speed_m_s))
                          for _ in TRAFFIC_LANES_Y_M])  # fmt: skip
        phases = options.get("traffic_phase_m", drawn[:, 0])
        speeds = options.get("traffic_speed_m_s", drawn[:, 1])
        self._phases_m, self._speeds_m_s = np.asarray(phases, dtype=float), np.asarray(speeds, dtype=float)
        goal_x = float(options.get("goal_x_m", rng.uniform(*TRANSPORT_X_RANGE_M)))
        # Start the traffic where its schedule has it, and hold the cube.
        x = traffic_position(self._phases_m, 0.0, self._speeds_m_s)
        starts = np.column_stack([x, TRAFFIC_LANES_Y_M, np.zeros_like(x)])
        sim.reset(magbot_poses=gripper[None], free_movers=starts)
        sim.grip_cube()
        self.goal = np.array([goal_x, TRANSPORT_GOAL_Y_M, CARRY_Z_M])
        self.start_time = sim.time_s
        self.last_distance_m = self._distance(sim)

    def traffic_schedule(self, time_s: float) -> np.ndarray:
        """Where the traffic movers are planned to be at simulated time ``time_s``: ``(lanes, 2)``."""
        x = traffic_position(self._phases_m, time_s - self.start_time, self._speeds_m_s)
        return np.column_stack([x, TRAFFIC_LANES_Y_M])

    def lane_clearance_s(self, sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
        """``(lanes,)`` twice: seconds until each lane lets the MagBot set off across it at its gripper set-point's
        x, and how long it stays clear from now (:func:`lane_clearance_s`)."""
        x_m = float(sim.magbots[0].gripper_setpoint()[0])
        elapsed_s = sim.time_s - self.start_time
        return lane_clearance_s(self._phases_m, self._speeds_m_s, elapsed_s, x_m, sim.control_period_s)

    def before_step(self, sim: Simulation, step: int) -> None:
        ahead = self.traffic_schedule(sim.time_s + sim.control_period_s)
        for mover, (x, y) in zip(sim.free_movers, ahead.tolist()):
            mover.command(np.array([x, y, 0.0]))

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        return sim.cube_pose()[0]

    def observation(self, sim: Simulation) -> np.ndarray:
        position, quat = sim.cube_pose()
        traffic = np.concatenate([np.concatenate([m.pose()[:2], m.velocity()[:2]]) for m in sim.free_movers])
        clearance = np.concatenate(self.lane_clearance_s(sim))  # the traffic's schedule, as its planner knows it
        return np.concatenate([position, rotation_6d(quat), self.goal, self.goal - position, traffic, clearance])

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low = np.concatenate([[-0.5, -0.5, -0.1], -np.ones(6), [-0.5, -0.5, -0.1], -3 * np.ones(3),
                              np.tile([-0.5, -0.5, -3.0, -3.0], 2), [0.0] * 4])  # fmt: skip
        high = np.concatenate([[2.5, 2.5, 0.6], np.ones(6), [2.5, 2.5, 0.6], 3 * np.ones(3),
                               np.tile([2.5, 2.5, 3.0, 3.0], 2), [WAIT_HORIZON_S] * 4])  # fmt: skip
        return low, high

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray, success: np.ndarray) -> dict[str, np.ndarray]:
        return {"success": self.config.w_success * success.astype(float)}

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        """The cube (still held: the task carries it, ``released`` plays no part) within the tolerance."""
        return rewards.reached(achieved, desired, self.config.tolerance_m) > 0

    def _distance(self, sim: Simulation) -> float:
        return float(np.linalg.norm(self.goal - sim.cube_pose()[0]))

    def min_step_reward(self) -> float:
        c = self.config
        floors = term_floor(c.w_progress, -1, 1) + term_floor(c.w_time, -1, -1) + term_floor(c.w_success, 0, 1)
        return super().min_step_reward() + floors

    def step_terms(self, sim: Simulation, collisions: Collisions, projection: float) -> dict[str, float]:
        c = self.config
        terms = super().step_terms(sim, collisions, projection)
        distance = self._distance(sim)
        terms["progress"] = float(c.w_progress * rewards.progress(-self.last_distance_m, -distance, 0.02))
        terms["time"] = c.w_time * rewards.time_step()
        self.last_distance_m = distance
        return terms
