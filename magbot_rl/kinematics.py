"""Inverse and forward kinematics of the Gripper MagBot (SPEC §4) and its workspace check; pure, vectorised NumPy.

A gripper pose is ``(x, y, z, alpha, beta, gamma, finger_opening)`` in metres and radians; mover commands are
``(x, y, gamma)`` per mover, movers 1..3 in that order. Yaw angles are multi-turn: they are never wrapped.
"""

from __future__ import annotations

import enum
import functools

import numpy as np

from magbot_rl.constants import GEOMETRY, MOVER, MagBotGeometry
from magbot_rl.layout import TileLayout, squares_overlap

POSE_FIELDS = ("x", "y", "z", "alpha", "beta", "gamma", "finger_opening")
MOVER_FIELDS = ("x", "y", "gamma")
_TOLERANCE = 1e-12
# The published heights are rounded to 10 um (z = 0.36173 m at z_p_min); accept that and clip into range.
HEIGHT_TOLERANCE_M = 1e-5


def require_finite(array: np.ndarray, name: str, fields: tuple[str, ...]) -> np.ndarray:
    """Return ``array`` as float, or raise ``ValueError`` naming its NaN/inf entries (last axis = ``fields``)."""
    array = np.asarray(array, dtype=float)
    if array.ndim == 0 or array.shape[-1] != len(fields):
        raise ValueError(f"{name} must have shape (..., {len(fields)}) with fields {fields}, got {array.shape}")
    if np.isfinite(array).all():
        return array
    bad = np.argwhere(~np.isfinite(array))
    if len(bad):
        entries = [f"{name}[{', '.join(map(str, index[:-1]))}].{fields[index[-1]]}" for index in bad[:8]]
        more = f" and {len(bad) - 8} more" if len(bad) > 8 else ""
        raise ValueError(f"non-finite values (NaN or inf) in {', '.join(entries)}{more}; all entries must be finite")
    return array


def platform_height(pose: np.ndarray, z_m: float = MOVER.z_m, geometry: MagBotGeometry = GEOMETRY) -> np.ndarray:
    """Platform height z_p above the mover bottoms (m) for gripper poses: ``(..., 7) -> (...)``."""
    pose = np.asarray(pose, dtype=float)
    return pose[..., 2] - geometry.n * np.cos(pose[..., 3]) - z_m


def _distances(z_p: np.ndarray, sign: np.ndarray | float, g: MagBotGeometry) -> tuple[np.ndarray, np.ndarray]:
    """d12 / 2 and d3 (m) for platform heights ``(...)`` not above z_p_max (SPEC §4, correction 1)."""
    rise = z_p[..., None] - (g.z_b12 + g.z_t12, g.z_b3 + g.z_t3)
    lean = np.sqrt(np.maximum((g.k12**2, g.k3**2) - rise * rise, 0.0))
    return lean[..., 0] + (g.x_b12 + g.x_t12), (g.y_b3 + g.y_t3) + sign * lean[..., 1]


def mover_distances(
    z_p: np.ndarray, single_track: np.ndarray | bool = False, geometry: MagBotGeometry = GEOMETRY
) -> tuple[np.ndarray, np.ndarray]:
    """Centre distance d12 of movers 1-2 and offset d3 of mover 3 from the platform (m) for heights z_p (m).

    ``(...)`` -> ``(...)``, ``(...)``; heights outside [z_p_min, z_p_max] give NaN.
    """
    g = geometry
    z_p = np.asarray(z_p, dtype=float)
    valid = (z_p >= g.z_p_min - HEIGHT_TOLERANCE_M) & (z_p <= g.z_p_max + HEIGHT_TOLERANCE_M)
    half12, d3 = _distances(np.clip(z_p, g.z_p_min, g.z_p_max), np.where(single_track, -1.0, 1.0), g)
    return np.where(valid, 2.0 * half12, np.nan), np.where(valid, d3, np.nan)


def _movers_from_platform(
    pose: np.ndarray,
    z_p: np.ndarray,
    single_track: np.ndarray | bool,
    z_m: float,
    geometry: MagBotGeometry,
    reach: np.ndarray | None = None,
) -> np.ndarray:
    """IK for platform heights already inside their range: ``(..., 7)``, ``(...)`` -> ``(..., 3, 3)``.

    ``reach`` is the horizontal offset of the gripper point from the platform, n |sin(alpha)| by default.
    """
    g = geometry
    sign = -1.0 if single_track is True else 1.0 if single_track is False else np.where(single_track, -1.0, 1.0)
    half12, d3 = _distances(z_p, sign, g)
    if reach is None:
        reach = g.n * np.abs(np.sin(pose[..., 3]))
    gamma = pose[..., 5]
    cos, sin = np.cos(gamma)[..., None], np.sin(gamma)[..., None]
    # Mover k sits at platform + along_k (cos, sin) + out_k (sin, -cos); the gripper is `reach` further out.
    along = half12[..., None] * (-1.0, 1.0, 0.0)
    out = reach[..., None] + d3[..., None] * (0.0, 0.0, 1.0)
    x = pose[..., 0, None] + out * sin + along * cos
    y = pose[..., 1, None] - out * cos + along * sin
    movers = np.empty(x.shape + (3,))
    movers[..., 0], movers[..., 1], movers[..., 2] = x, y, pose[..., 3:7] @ g.yaw_matrix
    return movers


def to_platform_coordinates(
    pose: np.ndarray, z_m: float = MOVER.z_m, geometry: MagBotGeometry = GEOMETRY
) -> np.ndarray:
    """Gripper poses with z replaced by the platform height z_p: ``(..., 7) -> (..., 7)``.

    The set-point generator interpolates in these coordinates: z_p's range is an interval, so a straight line
    between two valid poses keeps the platform height valid (z itself would not, through cos(alpha)).
    """
    coords = np.array(pose, dtype=float)
    coords[..., 2] = platform_height(pose, z_m, geometry)
    return coords


def from_platform_coordinates(
    coords: np.ndarray, z_m: float = MOVER.z_m, geometry: MagBotGeometry = GEOMETRY
) -> np.ndarray:
    """Inverse of :func:`to_platform_coordinates`: ``(..., 7) -> (..., 7)``."""
    pose = np.array(coords, dtype=float)
    pose[..., 2] = coords[..., 2] + geometry.n * np.cos(coords[..., 3]) + z_m
    return pose


def movers_from_platform_coordinates(
    coords: np.ndarray,
    z_m: float = MOVER.z_m,
    single_track: np.ndarray | bool = False,
    geometry: MagBotGeometry = GEOMETRY,
) -> np.ndarray:
    """IK from platform coordinates without input checks: ``(..., 7) -> (..., 3, 3)``.

    Equal to :func:`inverse_kinematics` on the workspace and extended smoothly past its edges where it can be,
    so that finite differences at an edge see the true slope: the reach is -n sin(alpha) (= n |sin(alpha)| for
    alpha in [-pi, 0]) and z_p is clipped only at the top, where linkage k3 cannot reach further.
    """
    z_p = np.minimum(coords[..., 2], geometry.z_p_max)
    reach = -geometry.n * np.sin(coords[..., 3])
    return _movers_from_platform(coords, z_p, single_track, z_m, geometry, reach)


def inverse_kinematics(
    pose: np.ndarray,
    z_m: float = MOVER.z_m,
    single_track: np.ndarray | bool = False,
    geometry: MagBotGeometry = GEOMETRY,
) -> np.ndarray:
    """Mover commands for gripper poses (SPEC §4): ``(..., 7) -> (..., 3, 3)`` rows (x_m, y_m, gamma_rad).

    ``single_track`` is a bool or a bool array broadcast with the batch shape. Raises ``ValueError`` for
    non-finite input and for poses whose platform height lies outside [z_p_min, z_p_max].
    """
    pose = require_finite(pose, "pose", POSE_FIELDS)
    z_p = platform_height(pose, z_m, geometry)
    out_of_range = (z_p < geometry.z_p_min - HEIGHT_TOLERANCE_M) | (z_p > geometry.z_p_max + HEIGHT_TOLERANCE_M)
    if out_of_range.any():
        bad = np.argwhere(np.atleast_1d(out_of_range))[:5]
        heights = np.atleast_1d(z_p)[tuple(bad.T)]
        raise ValueError(
            f"unreachable pose at batch index {[tuple(map(int, b)) for b in bad]}: platform height "
            f"z_p = z - n*cos(alpha) - z_m = {np.round(heights, 5).tolist()} m, allowed "
            f"[{geometry.z_p_min:.5f}, {geometry.z_p_max:.5f}] m"
        )
    return _movers_from_platform(pose, z_p, single_track, z_m, geometry)


def forward_kinematics(
    movers: np.ndarray,
    z_m: float = MOVER.z_m,
    gamma_ref: np.ndarray | float = 0.0,
    geometry: MagBotGeometry = GEOMETRY,
) -> tuple[np.ndarray, np.ndarray]:
    """Gripper pose and mode from mover commands, the exact inverse of :func:`inverse_kinematics`.

    ``(..., 3, 3) -> (..., 7), (...)`` bool single-track flags. Mover positions fix the platform heading only
    modulo 2 pi, so gamma is the branch nearest ``gamma_ref`` (pass the previous gamma to follow a multi-turn
    rotation); the mover yaws themselves are used as given, never wrapped. Raises ``ValueError`` for non-finite
    input and for mover 1-2 distances the linkage cannot take.
    """
    g = geometry
    movers = np.asarray(movers, dtype=float)
    if movers.ndim < 2 or movers.shape[-2:] != (3, 3):
        raise ValueError(f"movers must have shape (..., 3, 3) (movers 1..3 x (x, y, gamma)), got {movers.shape}")
    require_finite(movers, "movers", MOVER_FIELDS)
    p1, p2, p3 = movers[..., 0, :2], movers[..., 1, :2], movers[..., 2, :2]
    delta = p2 - p1
    heading = np.arctan2(delta[..., 1], delta[..., 0])
    gamma = heading + 2 * np.pi * np.round((np.asarray(gamma_ref, dtype=float) - heading) / (2 * np.pi))
    half_span = np.hypot(delta[..., 0], delta[..., 1]) / 2 - g.x_b12 - g.x_t12
    rise_squared = g.k12**2 - half_span**2
    rise = np.sqrt(np.maximum(rise_squared, 0.0))
    z_p = g.z_b12 + g.z_t12 + rise
    invalid = (rise_squared < 0) | (half_span < 0)
    invalid |= (z_p < g.z_p_min - HEIGHT_TOLERANCE_M) | (z_p > g.z_p_max + HEIGHT_TOLERANCE_M)
    if invalid.any():
        d12_min, d12_max = mover_distances(np.array([g.z_p_max, g.z_p_min]), False, g)[0]
        bad = np.argwhere(np.atleast_1d(invalid))[:5]
        raise ValueError(
            f"movers at batch index {[tuple(map(int, b)) for b in bad]} have a mover 1-2 distance the linkage "
            f"cannot take; allowed [{d12_min:.5f}, {d12_max:.5f}] m"
        )
    centre = (p1 + p2) / 2
    cos, sin = np.cos(gamma), np.sin(gamma)
    d3 = (p3[..., 0] - centre[..., 0]) * sin - (p3[..., 1] - centre[..., 1]) * cos
    single_track = d3 < g.y_b3 + g.y_t3
    yaw1, yaw2, yaw3 = movers[..., 0, 2] - gamma, movers[..., 1, 2] - gamma, movers[..., 2, 2] - gamma
    alpha = (yaw2 / g.s2 - yaw1 / g.s1) / 2
    beta = -(yaw1 / g.s1 + yaw2 / g.s2) / 2
    finger_opening = (yaw3 - alpha) / g.s3_rad_per_m
    reach = g.n * np.abs(np.sin(alpha))
    pose = np.stack(
        [
            centre[..., 0] - reach * sin,
            centre[..., 1] + reach * cos,
            z_p + z_m + g.n * np.cos(alpha),
            alpha,
            beta,
            gamma,
            finger_opening,
        ],
        axis=-1,
    )
    return pose, single_track


class Limit(enum.IntFlag):
    """Workspace limits a gripper pose can break; :func:`check_workspace` returns a combination per pose."""

    NONE = 0
    PLATFORM_HEIGHT = 1  # z_p outside [z_p_min, z_p_max]
    ALPHA = 2  # alpha outside [-pi, 0]
    FINGER_OPENING = 4  # f outside [0, 0.017] m
    GRIPPER_TOO_LOW = 8  # finger tips closer to the tiles than the clearance allows
    MOVER_OVERLAP = 16  # two movers of the MagBot overlap
    OFF_TILES = 32  # a mover footprint leaves the tile layout


def lowest_safe_gripper_height(
    z_p: np.ndarray, z_m: float = MOVER.z_m, geometry: MagBotGeometry = GEOMETRY
) -> np.ndarray:
    """Lowest gripper height z (m) for platform height z_p (m) at which the finger tips clear the tiles.

    The tips sit ``finger_tip_length_m`` past the gripper point along the approach axis, whose z component
    cos(alpha) = (z - z_p - z_m) / n is fixed by z and z_p; solving tip height = clearance for z gives this.
    """
    g = geometry
    ratio = g.finger_tip_length_m / g.n
    return (g.tile_clearance_m + ratio * (np.asarray(z_p, dtype=float) + z_m)) / (1.0 + ratio)


def check_workspace(
    pose: np.ndarray,
    single_track: np.ndarray | bool = False,
    layout: TileLayout | None = None,
    z_m: float = MOVER.z_m,
    geometry: MagBotGeometry = GEOMETRY,
    mover_size_m: float = MOVER.mover_size_m,
) -> np.ndarray:
    """Which workspace limits each pose breaks: ``(..., 7) -> (...)`` int array of :class:`Limit` flags.

    Without a ``layout`` the tile check is skipped. Mover checks use the platform height clipped into range,
    so a pose that breaks the height limit still reports where its movers would go.
    """
    g = geometry
    pose = require_finite(pose, "pose", POSE_FIELDS)
    z_p = platform_height(pose, z_m, g)
    # The box limits at once: platform height, alpha, finger opening, and the gripper's height above its lowest
    # safe height, each against [low, high]; a broken one adds its flag.
    values = np.empty(z_p.shape + (4,))
    values[..., 0], values[..., 1], values[..., 2] = z_p, pose[..., 3], pose[..., 6]
    values[..., 3] = pose[..., 2] - lowest_safe_gripper_height(z_p, z_m, g)
    low, high, weights = _box_limits(g)
    flags = ((values < low) | (values > high)) @ weights
    movers = _movers_from_platform(pose, np.clip(z_p, g.z_p_min, g.z_p_max), single_track, z_m, g)
    # Centres further apart than two half-diagonals (distance^2 >= 2 size^2) never overlap: skip the exact test.
    apart = movers[..., [0, 0, 1], :2] - movers[..., [1, 2, 2], :2]
    if (apart * apart).sum(-1).min() < 2 * mover_size_m**2:
        overlap = np.zeros(pose.shape[:-1], dtype=bool)
        for a, b in ((0, 1), (0, 2), (1, 2)):
            overlap |= squares_overlap(
                movers[..., a, :2], movers[..., a, 2], movers[..., b, :2], movers[..., b, 2], mover_size_m
            )
        flags |= overlap * int(Limit.MOVER_OVERLAP)
    if layout is not None:
        on_tiles = layout.footprints_on_tiles(movers[..., 0], movers[..., 1], movers[..., 2], mover_size_m)
        flags |= ~on_tiles.all(axis=-1) * int(Limit.OFF_TILES)
    return flags


@functools.lru_cache(maxsize=4)
def _box_limits(g: MagBotGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower and upper bounds of (z_p, alpha, f, z - lowest safe z) with their tolerances, and their flags."""
    low = np.array([g.z_p_min - HEIGHT_TOLERANCE_M, g.alpha_min_rad - _TOLERANCE, -_TOLERANCE, -_TOLERANCE])
    high = np.array(
        [g.z_p_max + HEIGHT_TOLERANCE_M, g.alpha_max_rad + _TOLERANCE, g.finger_opening_max_m + _TOLERANCE, np.inf]
    )
    weights = np.array([Limit.PLATFORM_HEIGHT, Limit.ALPHA, Limit.FINGER_OPENING, Limit.GRIPPER_TOO_LOW], dtype=int)
    return low, high, weights


def describe_limits(flags: int) -> list[str]:
    """Names of the limits set in one pose's flags, e.g. ``['PLATFORM_HEIGHT', 'OFF_TILES']``."""
    return [limit.name for limit in Limit if limit and int(flags) & limit]


def sample_reachable_poses(
    rng: np.random.Generator,
    count: int,
    layout: TileLayout | None = None,
    single_track: bool = False,
    z_m: float = MOVER.z_m,
    alpha_range_rad: tuple[float, float] = (-np.pi, 0.0),
    gamma_range_rad: tuple[float, float] = (-np.pi, np.pi),
    beta_range_rad: tuple[float, float] = (-np.pi, np.pi),
    geometry: MagBotGeometry = GEOMETRY,
) -> np.ndarray:
    """``count`` random gripper poses ``(count, 7)`` that pass :func:`check_workspace` (rejection sampling).

    Without a layout, x and y are drawn from [0, 1] m.
    """
    extent = layout.size_m if layout is not None else (1.0, 1.0)
    accepted: list[np.ndarray] = []
    total = 0
    while total < count:
        batch = max(64, 4 * (count - total))
        z_p = rng.uniform(geometry.z_p_min, geometry.z_p_max, batch)
        alpha = rng.uniform(*alpha_range_rad, batch)
        pose = np.stack(
            [
                rng.uniform(0.0, extent[0], batch),
                rng.uniform(0.0, extent[1], batch),
                z_p + z_m + geometry.n * np.cos(alpha),
                alpha,
                rng.uniform(*beta_range_rad, batch),
                rng.uniform(*gamma_range_rad, batch),
                rng.uniform(0.0, geometry.finger_opening_max_m, batch),
            ],
            axis=-1,
        )
        good = pose[check_workspace(pose, single_track, layout, z_m, geometry) == 0]
        accepted.append(good)
        total += len(good)
    return np.concatenate(accepted)[:count]
