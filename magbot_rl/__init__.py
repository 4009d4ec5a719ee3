"""magbot-rl: simulation, kinematics and control of the Gripper MagBot on Beckhoff XPlanar movers."""

from magbot_rl.constants import GEOMETRY, MOVER, MagBotGeometry, MoverSpec
from magbot_rl.control import MotionLimits
from magbot_rl.kinematics import (
    Limit,
    check_workspace,
    describe_limits,
    forward_kinematics,
    inverse_kinematics,
    lowest_safe_gripper_height,
    sample_reachable_poses,
)
from magbot_rl.layout import TileLayout
from magbot_rl.scene import CubeConfig, MagBotConfig, PedestalConfig, SceneConfig, build_model
from magbot_rl.simulation import Collisions, Simulation

__all__ = [
    "GEOMETRY",
    "Collisions",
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
    "lowest_safe_gripper_height",
    "sample_reachable_poses",
]
