"""What the fleet tasks share (``magbot_fleet_v0``): N MagBots on one floor, one success and one set of reward terms
per MagBot, the other MagBots in each one's observation, and optional scripted shuttle movers.

A fleet task uses :class:`~magbot_rl.tasks.base.Task`'s config and reset-option checks; its hooks are per MagBot
(``evaluate`` for all, ``agent_terms`` and ``observation`` for MagBot ``b``). The env decides who is still acting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from magbot_rl import rewards
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks.base import COLLISION_KINDS, Task

N_MAGBOTS_RANGE = (2, 4)  # MagBots a fleet task allows
PROGRESS_SCALE_M = 0.02  # rewards.progress scale: a full action step of the gripper
WORKSPACE_SCALE_M = 0.01  # rewards.workspace scale, as the Gym tasks use
OTHER_SIZE = 10  # per other MagBot: gripper offset (3), gripper velocity (3), platform offset (2), mode, finished
SHUTTLE_SIZE = 4  # per shuttle: offset from the platform (2), velocity (2)
FLOOR_REACH_M = 3.5  # offsets and positions on the fleet floors stay within this (m); the largest floor is 3.12 m
SPEED_BOUND_M_S = 3.0  # velocities observed are clipped to this (m/s)


@dataclass(frozen=True)
class FleetEvaluation:
    """One step's outcome for every MagBot: ``success`` ``(N,)`` bool, ``progress_m`` ``(N,)`` (the coordinate whose
    increase the progress term pays, m) and ``object_lost`` ``(N,)`` bool (its cube left the layout)."""

    success: np.ndarray
    progress_m: np.ndarray
    object_lost: np.ndarray


def bounce(low: float, high: float, travelled_m: float) -> float:
    """Position (m) on ``[low, high]`` after travelling ``travelled_m`` from ``low``, turning at each end."""
    span = high - low
    travelled = travelled_m % (2 * span)
    return low + (travelled if travelled <= span else 2 * span - travelled)


def platform_xy(sim: Simulation, b: int) -> np.ndarray:
    """(x, y) (m) of MagBot ``b``'s platform: the midpoint of its movers 1 and 2 ``(2,)``."""
    movers = sim.magbots[b].mover_poses()
    return (movers[0, :2] + movers[1, :2]) / 2


class FleetTask(Task):
    """Base of the fleet tasks. Subclasses set ``name``, ``config_type``, ``axes`` and the hooks below; their configs
    have ``n_magbots``, ``w_progress``, ``w_success``, ``w_collision``, ``w_workspace``, ``w_time`` and
    ``terminate_on_collision``."""

    axes: tuple[str, ...] = ("x", "y", "z")  # gripper axes of each MagBot's action (plus the mode switch)
    own_size = 0  # length of a MagBot's own part of its task observation

    def __init__(self, **options) -> None:
        super().__init__(**options)
        self.shuttle_speed_m_s = np.zeros(0)
        self.shuttle_phase_m = np.zeros(0)
        self._progress_m = np.zeros(self.n_magbots)

    @property
    def n_magbots(self) -> int:
        return self.config.n_magbots

    @property
    def n_shuttles(self) -> int:
        return getattr(self.config, "n_shuttles", 0)

    # ------------------------------------------------------------------ hooks of a task
    def evaluate(self, sim: Simulation) -> FleetEvaluation:
        raise NotImplementedError

    def own_observation(self, sim: Simulation, b: int) -> np.ndarray:
        """MagBot ``b``'s own part of its task observation ``(own_size,)``: its goal and its progress."""
        raise NotImplementedError

    def own_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def shuttle_lanes(self) -> tuple[tuple[float, float, float], ...]:
        """Lanes (x_low, x_high, y) in m along which the shuttles patrol, one per shuttle."""
        return ()

    # ------------------------------------------------------------------ shuttles
    def start_shuttles(self, rng: np.random.Generator, speed_range_m_s: tuple[float, float]) -> np.ndarray:
        """Draw the shuttles' speeds and phases; their starts ``(n_shuttles, 3)`` (x, y, gamma) for ``sim.reset``."""
        lanes = self.shuttle_lanes()[: self.n_shuttles]
        self.shuttle_speed_m_s = rng.uniform(*speed_range_m_s, size=len(lanes))
        self.shuttle_phase_m = np.array([rng.uniform(0.0, 2 * (high - low)) for low, high, _ in lanes])
        return np.array([self.shuttle_position(k, 0.0) + (0.0,) for k in range(len(lanes))]).reshape(-1, 3)

    def shuttle_position(self, k: int, time_s: float) -> tuple[float, float]:
        """Planned (x, y) (m) of shuttle ``k`` at ``time_s`` after the start."""
        low, high, y = self.shuttle_lanes()[k]
        return bounce(low, high, self.shuttle_phase_m[k] + self.shuttle_speed_m_s[k] * time_s), y

    def before_step(self, sim: Simulation, step: int) -> None:
        for k, mover in enumerate(sim.free_movers[: self.n_shuttles]):
            x, y = self.shuttle_position(k, sim.time_s + sim.control_period_s)
            mover.command(np.array([x, y, 0.0]))

    # ------------------------------------------------------------------ reward terms
    def reset_progress(self, sim: Simulation) -> None:
        """Start the progress terms from the episode's start (call at the end of ``start``)."""
        self._progress_m = self.evaluate(sim).progress_m.copy()

    def agent_terms(
        self, b: int, evaluation: FleetEvaluation, collisions: dict[str, int], projection: float
    ) -> dict[str, float]:
        """Weighted reward terms of MagBot ``b`` for the step: ``collision_<kind>`` (the collisions charged to it,
        :meth:`~magbot_rl.sim.collisions.Collisions.for_magbot`), ``workspace``, ``progress``, ``success``,
        ``time``."""
        c = self.config
        terms = {
            f"collision_{kind}": float(c.w_collision * rewards.collision(collisions[kind])) for kind in COLLISION_KINDS
        }
        terms["workspace"] = float(c.w_workspace * rewards.workspace(projection, WORKSPACE_SCALE_M))
        step = rewards.progress(self._progress_m[b], evaluation.progress_m[b], PROGRESS_SCALE_M)
        terms["progress"] = float(c.w_progress * step)
        terms["success"] = float(c.w_success * evaluation.success[b])
        terms["time"] = float(c.w_time * rewards.time_step())
        return terms

    def accept(self, evaluation: FleetEvaluation) -> None:
        """The step is over: the next progress terms count from here."""
        self._progress_m = evaluation.progress_m.copy()

    def min_step_reward(self) -> float:
        c = self.config
        return -(len(COLLISION_KINDS) * abs(c.w_collision) + abs(c.w_workspace) + abs(c.w_progress) + abs(c.w_time))

    # ------------------------------------------------------------------ observations
    def observation(self, sim: Simulation, b: int, finished: np.ndarray) -> np.ndarray:
        """Task observation of MagBot ``b``: its own part, then per other MagBot (``b + 1``, ``b + 2``, ... round
        the fleet) its gripper and platform relative to ``b``'s, its gripper velocity, its mode and whether it has
        finished (``finished`` ``(N,)`` bool), then per shuttle its offset from ``b``'s platform and velocity."""
        me, my_platform = sim.magbots[b].gripper_pose()[:3], platform_xy(sim, b)
        parts = [self.own_observation(sim, b)]
        for other in (np.arange(1, self.n_magbots) + b) % self.n_magbots:
            magbot = sim.magbots[other]
            flags = [float(magbot.single_track()), float(finished[other])]
            parts += [
                magbot.gripper_pose()[:3] - me,
                magbot.gripper_velocity()[:3],
                platform_xy(sim, other) - my_platform,
            ]
            parts.append(flags)
        for mover in sim.free_movers[: self.n_shuttles]:
            parts += [mover.pose()[:2] - my_platform, mover.velocity()[:2]]
        return np.concatenate(parts)

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        own_low, own_high = self.own_bounds()
        reach, speed = FLOOR_REACH_M, SPEED_BOUND_M_S
        other_low = [-reach] * 3 + [-speed] * 3 + [-reach] * 2 + [0.0, 0.0]
        other_high = [reach] * 3 + [speed] * 3 + [reach] * 2 + [1.0, 1.0]
        n_other = self.n_magbots - 1
        low = np.concatenate([own_low, other_low * n_other, [-reach, -reach, -speed, -speed] * self.n_shuttles])
        high = np.concatenate([own_high, other_high * n_other, [reach, reach, speed, speed] * self.n_shuttles])
        return low, high

    def state(self, sim: Simulation, finished: np.ndarray) -> np.ndarray:
        """Global state for centralised critics: every MagBot's own task part (goal, progress), its platform (x, y),
        its mode and whether it has finished, then the shuttles' (x, y) and velocities."""
        parts = []
        for b in range(self.n_magbots):
            parts += [self.own_observation(sim, b), platform_xy(sim, b),
                      [float(sim.magbots[b].single_track()), float(finished[b])]]  # fmt: skip
        for mover in sim.free_movers[: self.n_shuttles]:
            parts += [mover.pose()[:2], mover.velocity()[:2]]
        return np.concatenate(parts)

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        own_low, own_high = self.own_bounds()
        reach, speed = FLOOR_REACH_M, SPEED_BOUND_M_S
        low = np.concatenate([*[np.concatenate([own_low, [-reach, -reach, 0.0, 0.0]])] * self.n_magbots,
                              [-reach, -reach, -speed, -speed] * self.n_shuttles])  # fmt: skip
        high = np.concatenate([*[np.concatenate([own_high, [reach, reach, 1.0, 1.0]])] * self.n_magbots,
                               [reach, reach, speed, speed] * self.n_shuttles])  # fmt: skip
        return low, high
