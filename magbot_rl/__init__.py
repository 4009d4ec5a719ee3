"""magbot-rl: simulation, kinematics and control of the Gripper MagBot on Beckhoff XPlanar movers."""

# ruff: noqa: E402 (the imports below load mujoco, which reads MUJOCO_GL once: choose it first)
from magbot_rl.rendering import choose_gl_backend

choose_gl_backend()

from magbot_rl.control.planner import MotionLimits
from magbot_rl.model.constants import GEOMETRY, MOVER, MagBotGeometry, MoverSpec
from magbot_rl.model.kinematics import (
    Limit,
    check_workspace,
    describe_limits,
    forward_kinematics,
    inverse_kinematics,
    lowest_pad_height,
    sample_reachable_poses,
)
from magbot_rl.model.layout import TileLayout
from magbot_rl.model.scene import CubeConfig, MagBotConfig, PedestalConfig, SceneConfig, build_model
from magbot_rl.robot import CommandReport, MagBot, Mover
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import Simulation

__all__ = [
    "GEOMETRY",
    "Collisions",
    "CommandReport",
    "MagBot",
    "Mover",
    "CubeConfig",
    "MagBotConfig",
    "MotionLimits",
    "PedestalConfig",
    "SceneConfig",
    "Simulation",
    "build_model",
    "MOVER",
    "Limit",
    "MagBotGeometry",
    "MoverSpec",
    "TileLayout",
    "check_workspace",
    "describe_limits",
    "forward_kinematics",
    "inverse_kinematics",
    "lowest_pad_height",
    "sample_reachable_poses",
]
