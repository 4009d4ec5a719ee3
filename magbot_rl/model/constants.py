"""Physical constants of the Gripper MagBot and the XPlanar hardware (SPEC §1-§3), in SI units."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MagBotGeometry:
    """CAD constants of the Gripper MagBot (SPEC §3). Lengths in metres, gear ratios in rad per rad or rad/m."""

    n: float = 0.193  # alpha axis to gripper point
    z_b12: float = 0.05811  # mover 1/2 linkage pivot height above the mover bottom
    z_t12: float = 0.0484  # mover 1/2 linkage pivot depth below the alpha axis
    x_b12: float = 0.030  # mover 1/2 linkage pivot offset from the mover centre, towards the platform
    x_t12: float = 0.066  # mover 1/2 linkage pivot offset from the platform centre, towards the mover
    k12: float = 0.182  # length of the mover 1/2 linkages
    z_b3: float = 0.06801  # mover 3 linkage pivot height above the mover bottom
    z_t3: float = 0.0385  # mover 3 linkage pivot depth below the alpha axis
    y_b3: float = 0.032  # mover 3 linkage pivot offset from the mover centre, towards the platform
    y_t3: float = 0.064  # mover 3 linkage pivot offset from the platform centre, towards mover 3
    k3: float = 0.11386  # length of the mover 3 linkage
    s1: float = 0.9969  # rad of mover 1 yaw per rad of gripper rotation
    s2: float = 0.9969  # rad of mover 2 yaw per rad of gripper rotation
    # rad of mover 3 yaw per metre of finger opening: the paper's -182.4376 deg/mm in SI (SPEC §3 rounds this to
    # -3184.19; the exact conversion is -3184.137).
    s3_rad_per_m: float = math.radians(-182.4376) * 1000.0
    finger_opening_max_m: float = 0.017  # largest distance between the finger pads
    alpha_min_rad: float = -3.141592653589793  # gripper pointing down
    alpha_max_rad: float = 0.0  # gripper pointing up
    # The finger pads (magbot.xml): boxes from the finger opening outwards, centred on the gripper point.
    pad_thickness_m: float = 0.003  # along the finger axis, outwards from the opening
    pad_half_width_m: float = 0.008  # across the fingers
    pad_half_length_m: float = 0.009  # along the approach axis, either side of the gripper point
    tile_clearance_m: float = 0.002  # smallest allowed gap between the pads and the tile surface

    @functools.cached_property
    def yaw_matrix(self) -> np.ndarray:
        """``(4, 3)``: mover yaws (movers 1..3) = (alpha, beta, gamma, f) @ this (SPEC §4)."""
        return np.array(
            [[-self.s1, self.s2, 1.0], [-self.s1, -self.s2, 0.0], [1.0, 1.0, 1.0], [0.0, 0.0, self.s3_rad_per_m]]
        )

    @property
    def z_p_min(self) -> float:
        """Lowest platform height (m): single-track mover 3 right below the platform (d3 = 0)."""
        offset = self.y_b3 + self.y_t3
        return self.z_b3 + self.z_t3 + (self.k3**2 - offset**2) ** 0.5

    @property
    def theta_max_rad(self) -> float:
        """Largest angle of linkage k3 from the vertical (rad), at the lowest platform height in either mode."""
        return math.asin((self.y_b3 + self.y_t3) / self.k3)

    @property
    def z_p_max(self) -> float:
        """Highest platform height (m): linkage k3 vertical, where the two modes meet."""
        return self.z_b3 + self.z_t3 + self.k3


@dataclass(frozen=True)
class MoverSpec:
    """Beckhoff APM4330 mover and APS4322 tile (SPEC §1)."""

    tile_size_m: float = 0.240  # edge of a square tile
    mover_size_m: float = 0.155  # edge of the square mover footprint
    mover_height_m: float = 0.012  # mover thickness
    mover_mass_kg: float = 1.26
    z_m: float = 0.001  # default flight altitude: gap between tile surface and mover bottom


CUBE_HALF_M = 0.008  # half the edge of the paper's 16 mm product cube (magbot_rl/assets/cube.xml)
GEOMETRY = MagBotGeometry()
MOVER = MoverSpec()
