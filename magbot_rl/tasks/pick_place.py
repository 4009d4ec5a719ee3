"""MagBot/PickPlace-v0: take the cube from one pedestal to another of a different height and x offset."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from magbot_rl import rewards
from magbot_rl.model.constants import CUBE_HALF_M, GEOMETRY
from magbot_rl.model.scene import CubeConfig, MagBotConfig, PedestalConfig, SceneConfig
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks.base import (
    POSE_OPTION_DOC,
    ResetOption,
    Task,
    TaskConfig,
    option,
    rotation_6d,
    term_floor,
    up_vector,
)

PEDESTAL_X_RANGE_M = (0.33, 0.63)  # where the episodes draw the pedestals (start and goal, either side)
MIN_PEDESTAL_GAP_M = 0.10  # closest pinned pedestals: the gripper fits between them


@dataclass(frozen=True)
class PickPlaceConfig(TaskConfig):
    """MagBot/PickPlace-v0: move the cube from one pedestal to another of a different height and x offset."""

    flip: bool = False  # the paper's simulation task: the cube must end with its white side up
    sparse: bool = False  # reward -1 until success, 0 then (plus the collision and workspace terms)
    # Pedestal tops (m) where the horizontal gripper reaches the cube: its point is at the platform height (z_p_min to
    # z_p_max plus the flight altitude: 0.1687 to 0.2214 m) and 9 mm above the top (CUBE_HALF_M + GRIP_ABOVE_CENTRE_M);
    # the start's is drawn up to 20 mm higher still.
    start_height_m: float = option(0.160, low=0.160, high=0.192)  # top of the start pedestal
    goal_height_m: float = option(0.185, low=0.160, high=0.212)  # top of the goal pedestal
    # Range of the goal pedestal's x offset (either side), low <= high: at least MIN_PEDESTAL_GAP_M (the gripper
    # fits between the pedestals), at most 0.22 m, which keeps the goal of a cube drawn 0.35-0.41 m (or 0.55-0.61 m)
    # inside PEDESTAL_X_RANGE_M.
    goal_offset_x_m: tuple[float, float] = option((0.15, 0.22), low=MIN_PEDESTAL_GAP_M, high=0.22, ordered=True)
    tolerance_m: float = option(0.015, low=0.0, low_open=True)  # success radius of the cube centre
    # Success tolerance of the cube's up axis (flip); at most pi, where its cosine stops falling.
    angle_tolerance_rad: float = option(0.35, low=0.0, low_open=True, high=math.pi)
    w_distance: float = 1.0  # weight of rewards.distance (cube to goal, scale 0.1 m)
    w_reach: float = 0.5  # weight of rewards.distance (gripper to cube, scale 0.05 m), dense only
    w_orientation: float = 0.5  # weight of rewards.alignment (cube up axis), flip only
    w_success: float = 2.0  # weight of the success indicator
    w_collision: float = 1.0  # weight of rewards.collision, per kind
    w_workspace: float = 0.2  # weight of rewards.workspace
    terminate_on_collision: bool = False  # the pads brush pedestals when placing; penalised, not fatal


# ---------------------------------------------------------------------- pick and place
PEDESTAL_Y_M = 0.60  # both pedestals stand on this line; the MagBot grips sideways, facing +y
GRIP_ABOVE_CENTRE_M = 0.001  # the gripper point sits this far above the cube centre, so the pads clear the pedestal
HORIZONTAL = -np.pi / 2  # alpha of a gripper pointing along +y
START_REDRAWS = 50  # tries at a gripper start that keeps the movers on the tiles


class PickPlaceTask(Task):
    name = "MagBot/PickPlace-v0"
    config_type = PickPlaceConfig
    goal_conditioned = True
    max_episode_steps = 250
    reset_options = {
        "start_pose": ResetOption("start " + POSE_OPTION_DOC, (7,)),
        "cube_x_m": ResetOption("x of the cube and its start pedestal (m)", (), *PEDESTAL_X_RANGE_M),
        "goal_x_m": ResetOption(f"x of the goal pedestal (m), at least {MIN_PEDESTAL_GAP_M} m from the cube's", (),
                                *PEDESTAL_X_RANGE_M),
    }  # fmt: skip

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

    def start(self, sim: Simulation, rng: np.random.Generator, options: dict[str, np.ndarray]) -> None:
        c = self.config
        side = rng.choice([-1.0, 1.0])
        start_x = rng.uniform(0.35, 0.41) if side > 0 else rng.uniform(0.55, 0.61)
        offset_x = side * rng.uniform(*c.goal_offset_x_m)
        draw_gripper = lambda: np.array(  # noqa: E731  (an offset from the cube in x)
            [rng.uniform(-0.005, 0.005), PEDESTAL_Y_M - rng.uniform(0.05, 0.08),
             c.start_height_m + CUBE_HALF_M + GRIP_ABOVE_CENTRE_M + rng.uniform(0.0, 0.02), HORIZONTAL, 0.0, 0.0,
             GEOMETRY.finger_opening_max_m]
        )  # fmt: skip
        gripper = draw_gripper()
        goal_x = start_x + offset_x
        if "cube_x_m" in options:  # a drawn goal next to a pinned cube: towards the middle, kept in the drawn range
            start_x = float(options["cube_x_m"])
            toward_middle = 1.0 if start_x <= np.mean(PEDESTAL_X_RANGE_M) else -1.0
            goal_x = float(np.clip(start_x + toward_middle * abs(offset_x), *PEDESTAL_X_RANGE_M))
        goal_x = float(options.get("goal_x_m", goal_x))
        gripper[0] += start_x  # drawn as an offset from the cube
        # Near the ends of the cube's range a low start can put a mover off the tiles (2 seeds in 6000): draw the
        # gripper again there. Draws that were safe are unchanged.
        for _ in range(START_REDRAWS):
            if "start_pose" in options or not self.workspace_flags(sim, gripper):
                break
            gripper = draw_gripper()
            gripper[0] += start_x
        gripper = options.get("start_pose", gripper)
        if {"cube_x_m", "goal_x_m"} & set(options) and abs(goal_x - start_x) < MIN_PEDESTAL_GAP_M:
            raise ValueError(f"goal_x_m {goal_x} must be at least {MIN_PEDESTAL_GAP_M} m from cube_x_m {start_x}")
        self.workspace_error(sim, gripper, "start_pose")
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
        return np.concatenate(
            [position, rotation_6d(quat), position - sim.magbots[0].gripper_pose()[:3], sim.magbots[0].pad_contacts()]
        )

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.concatenate([[-0.5, -0.5, -0.1], -np.ones(6), -np.ones(3), [0, 0]]),
                np.concatenate([[1.5, 1.5, 0.6], np.ones(6), np.ones(3), [1, 1]]))  # fmt: skip

    def goal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low, high = np.array([-0.5, -0.5, -0.1]), np.array([1.5, 1.5, 0.6])
        if self.config.flip:
            low, high = np.concatenate([low, -np.ones(3)]), np.concatenate([high, np.ones(3)])
        return low, high

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray, success: np.ndarray) -> dict[str, np.ndarray]:
        c = self.config
        placed = success.astype(float)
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

    def min_step_reward(self) -> float:
        c = self.config
        if c.sparse:
            return super().min_step_reward() - 1.0
        floors = [term_floor(c.w_distance, -1, 0), term_floor(c.w_reach, -1, 0), term_floor(c.w_success, 0, 1)]
        if c.flip:
            floors.append(term_floor(c.w_orientation, 0, 1))
        return super().min_step_reward() + sum(floors)

    def step_terms(self, sim: Simulation, collisions: Collisions, projection: float) -> dict[str, float]:
        terms = super().step_terms(sim, collisions, projection)
        if not self.config.sparse:
            gripper, cube = sim.magbots[0].gripper_pose()[:3], sim.cube_pose()[0]
            terms["reach"] = float(self.config.w_reach * rewards.distance(gripper, cube, 0.05))
        return terms
