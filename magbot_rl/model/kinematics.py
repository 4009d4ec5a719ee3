"""Inverse and forward kinematics of the Gripper MagBot (SPEC §4) and its workspace check, on batches of poses.

The IK, its inverse and the workspace check run as compiled (numba) kernels over the batch: they run at every
control step, where NumPy's per-call overhead on one pose would cost more than the arithmetic. The one compiled
IK, :func:`ik_linkage_point` (in the planner's linkage coordinates), also serves the set-point planner.

A gripper pose is ``(x, y, z, alpha, beta, gamma, finger_opening)`` in metres and radians; mover commands are
``(x, y, gamma)`` per mover, movers 1..3 in that order. Yaw angles are multi-turn: they are never wrapped.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math

import numba
import numpy as np

from magbot_rl.model.constants import GEOMETRY, MOVER, MagBotGeometry
from magbot_rl.model.layout import TileLayout, footprint_clear, square_pair_overlaps

POSE_FIELDS = ("x", "y", "z", "alpha", "beta", "gamma", "finger_opening")
MOVER_FIELDS = ("x", "y", "gamma")
_TOLERANCE = 1e-12
# The published heights are rounded to 10 um (z = 0.36173 m at z_p_min); accept that and clip into range.
HEIGHT_TOLERANCE_M = 1e-5
# sample_reachable_poses gives up when its first this many drawn poses all fail the workspace check (a third of a
# second). A layout that can hold a MagBot accepts far more: 7 % on the lab's 4 x 3 tiles, 1 in 40,000 on the
# tightest measured (one row of three tiles, single-track), refused by chance there with probability exp(-25).
MAX_REJECTED_DRAWS = 1_000_000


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


def _finite_scalar(value: object) -> float:
    """``value`` as a float, NaN where it is no real scalar (a string, a sequence, None)."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


@functools.lru_cache(maxsize=8)
def _geometry_errors(geometry: MagBotGeometry) -> tuple[str, ...]:
    """What is wrong with a geometry (empty when it is usable); cached: computed once per geometry."""
    g = geometry
    values = {f.name: getattr(g, f.name) for f in dataclasses.fields(g)}
    errors = [f"{name} = {value!r} is not a finite number" for name, value in values.items()
              if not math.isfinite(_finite_scalar(value))]  # fmt: skip
    if errors:
        return tuple(errors)
    lengths = ("n", "k12", "k3", "finger_opening_max_m", "pad_thickness_m", "pad_half_width_m", "pad_half_length_m")
    errors = [f"{name} = {values[name]} must be > 0" for name in lengths if values[name] <= 0]
    if g.k3 <= g.y_b3 + g.y_t3:
        errors.append(f"k3 = {g.k3} must exceed y_b3 + y_t3 = {g.y_b3 + g.y_t3} (else no lowest platform height)")
    if g.alpha_min_rad > g.alpha_max_rad or g.tile_clearance_m < 0:
        errors.append("alpha_min_rad must be <= alpha_max_rad and tile_clearance_m >= 0")
    return tuple(errors)


def require_parameters(
    z_m: float = MOVER.z_m,
    geometry: MagBotGeometry = GEOMETRY,
    single_track: np.ndarray | bool = False,
    mover_size_m: float = MOVER.mover_size_m,
    gamma_ref: np.ndarray | float = 0.0,
) -> None:
    """Raise ``ValueError`` naming the first parameter of a kinematics call that is not allowed: ``z_m`` a finite
    altitude >= 0 (m), ``geometry`` finite and consistent numbers, ``single_track`` a bool or a bool array
    (``np.bool_``), ``mover_size_m`` a finite edge > 0 (m), ``gamma_ref`` finite (rad, scalar or array).

    Cheap: scalar checks, the geometry's once per geometry; the compiled kernels themselves check nothing."""
    z = _finite_scalar(z_m)
    if not (math.isfinite(z) and z >= 0.0):
        raise ValueError(f"z_m must be a finite mover altitude >= 0 m, got {z_m!r}")
    size = _finite_scalar(mover_size_m)
    if not (math.isfinite(size) and size > 0.0):
        raise ValueError(f"mover_size_m must be a finite mover edge > 0 m, got {mover_size_m!r}")
    if not isinstance(single_track, (bool, np.bool_)) and np.asarray(single_track).dtype != np.bool_:
        raise ValueError(f"single_track must be a bool or an array of bools (np.bool_), got {single_track!r}")
    if not (isinstance(gamma_ref, float) and math.isfinite(gamma_ref)):
        reference = np.asarray(gamma_ref)
        if reference.dtype.kind not in "biuf" or not np.isfinite(reference).all():
            raise ValueError(f"gamma_ref must be finite real heading(s) in rad, got {gamma_ref!r}")
    if geometry is not GEOMETRY:
        if not isinstance(geometry, MagBotGeometry):
            raise ValueError(f"geometry must be a MagBotGeometry, got {type(geometry).__name__}")
        errors = _geometry_errors(geometry)
        if errors:
            raise ValueError(f"geometry is not usable: {'; '.join(errors)}")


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


@functools.lru_cache(maxsize=4)
def ik_constants(geometry: MagBotGeometry = GEOMETRY) -> np.ndarray:
    """``(10,)`` geometry numbers the compiled IK uses."""
    g = geometry
    constants = np.array(
        [g.z_b12 + g.z_t12, g.z_b3 + g.z_t3, g.k3, g.k12**2, g.x_b12 + g.x_t12, g.y_b3 + g.y_t3, g.n, g.s1, g.s2,
         g.s3_rad_per_m]
    )  # fmt: skip
    return constants  # shared: never write to it


@numba.njit(cache=True, nogil=True)
def ik_linkage_point(q: np.ndarray, constants: np.ndarray, out: np.ndarray) -> None:
    """Mover set-points ``out`` (3, 3) of linkage coordinates ``q`` (7,): (x, y, theta, alpha, beta, gamma, f).

    theta is the angle of linkage k3 from the vertical (rad), positive towards mover 3 in default mode: the
    platform height is z_p = z_b3 + z_t3 + k3 cos(theta) and mover 3's offset d3 = y_b3 + y_t3 + k3 sin(theta),
    so the SPEC §4 IK with sign = sign(theta). Unlike z_p this coordinate is smooth through the top height,
    where the two modes meet: a mode switch is a straight move of theta through 0. The reach -n sin(alpha) is
    n |sin(alpha)| on [-pi, 0] and extends smoothly past alpha = 0.
    """
    c12, c3, k3, k12_sq, offset12, offset3, n, s1, s2, s3 = constants[:10]
    x, y, theta, alpha, beta, gamma, f = q[0], q[1], q[2], q[3], q[4], q[5], q[6]
    z_p = c3 + k3 * math.cos(theta)
    half12 = math.sqrt(max(k12_sq - (z_p - c12) ** 2, 0.0)) + offset12
    d3 = offset3 + k3 * math.sin(theta)
    reach = -n * math.sin(alpha)
    cos, sin = math.cos(gamma), math.sin(gamma)
    # Mover k sits at the platform + along_k (cos, sin) + out_k (sin, -cos); the gripper is `reach` further out.
    x_p, y_p = x + reach * sin, y - reach * cos
    out[0, 0], out[0, 1], out[0, 2] = x_p - half12 * cos, y_p - half12 * sin, gamma - s1 * (alpha + beta)
    out[1, 0], out[1, 1], out[1, 2] = x_p + half12 * cos, y_p + half12 * sin, gamma + s2 * (alpha - beta)
    out[2, 0], out[2, 1], out[2, 2] = x_p + d3 * sin, y_p - d3 * cos, s3 * f + alpha + gamma


@numba.njit(cache=True, nogil=True)
def linkage_angle(z_p: float, sign: float, constants: np.ndarray) -> float:
    """theta (rad) of platform height ``z_p`` (m) in the mode of ``sign`` (-1 single-track); clipped at the top."""
    c3, k3 = constants[1], constants[2]
    return sign * math.acos(min(max((z_p - c3) / k3, -1.0), 1.0))


@numba.njit(cache=True, nogil=True)
def _ik_kernel(coords, constants, out):
    for i in range(coords.shape[0]):
        ik_linkage_point(coords[i], constants, out[i])


def _batch(values: np.ndarray, single_track: np.ndarray | bool) -> tuple[np.ndarray, np.ndarray]:
    """Flattened ``(N, 7)`` poses and ``(N,)`` mode signs (-1 single-track) for the compiled kernels."""
    flat = np.ascontiguousarray(values, dtype=float).reshape(-1, 7)
    if isinstance(single_track, (bool, np.bool_)):
        return flat, np.full(len(flat), -1.0 if single_track else 1.0)
    signs = np.broadcast_to(np.where(single_track, -1.0, 1.0), values.shape[:-1]).reshape(-1)
    return flat, np.ascontiguousarray(signs, dtype=float)


def to_linkage_coordinates(
    pose: np.ndarray,
    single_track: np.ndarray | bool = False,
    z_m: float = MOVER.z_m,
    geometry: MagBotGeometry = GEOMETRY,
) -> np.ndarray:
    """Gripper poses with z replaced by the linkage angle theta (see :func:`ik_linkage_point`): ``(..., 7)``.

    The set-point generator interpolates in these coordinates: theta's range [-theta_max, theta_max] is an
    interval that holds both modes (single-track below 0), a straight line between two valid poses keeps the
    platform height valid, and the map to the movers is smooth through the top height where the modes meet.
    Heights are clipped into [z_p_min, z_p_max]. Raises ``ValueError`` for parameters
    :func:`require_parameters` refuses.
    """
    require_parameters(z_m, geometry, single_track)
    pose = np.asarray(pose, dtype=float)
    coords = np.array(pose, dtype=float)
    z_p = np.clip(platform_height(pose, z_m, geometry), geometry.z_p_min, geometry.z_p_max)
    sign = np.where(single_track, -1.0, 1.0)
    coords[..., 2] = sign * np.arccos(np.clip((z_p - geometry.z_b3 - geometry.z_t3) / geometry.k3, -1.0, 1.0))
    return coords


def from_linkage_coordinates(
    coords: np.ndarray, z_m: float = MOVER.z_m, geometry: MagBotGeometry = GEOMETRY
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`to_linkage_coordinates`: ``(..., 7) -> (..., 7)`` poses and ``(...)`` single-track flags
    (theta < 0; at theta = 0 both modes meet and the flag is False)."""
    require_parameters(z_m, geometry)
    coords = np.asarray(coords, dtype=float)
    pose = np.array(coords, dtype=float)
    z_p = geometry.z_b3 + geometry.z_t3 + geometry.k3 * np.cos(coords[..., 2])
    pose[..., 2] = z_p + geometry.n * np.cos(coords[..., 3]) + z_m
    return pose, coords[..., 2] < 0.0


def movers_from_linkage_coordinates(coords: np.ndarray, geometry: MagBotGeometry = GEOMETRY) -> np.ndarray:
    """IK from linkage coordinates without input checks: ``(..., 7) -> (..., 3, 3)`` (see :func:`ik_linkage_point`).

    Equal to :func:`inverse_kinematics` on the workspace and extended smoothly past its edges.
    """
    coords = np.asarray(coords, dtype=float)
    flat = np.ascontiguousarray(coords).reshape(-1, 7)
    out = np.empty((len(flat), 3, 3))
    _ik_kernel(flat, ik_constants(geometry), out)
    return out.reshape(coords.shape[:-1] + (3, 3))


def inverse_kinematics(
    pose: np.ndarray,
    z_m: float = MOVER.z_m,
    single_track: np.ndarray | bool = False,
    geometry: MagBotGeometry = GEOMETRY,
) -> np.ndarray:
    """Mover commands for gripper poses (SPEC §4): ``(..., 7) -> (..., 3, 3)`` rows (x_m, y_m, gamma_rad).

    ``single_track`` is a bool or a bool array broadcast with the batch shape. Raises ``ValueError`` for
    non-finite input, for poses whose platform height lies outside [z_p_min, z_p_max] and for parameters
    :func:`require_parameters` refuses.
    """
    require_parameters(z_m, geometry, single_track)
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
    return movers_from_linkage_coordinates(to_linkage_coordinates(pose, single_track, z_m, geometry), geometry)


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
    input (``gamma_ref`` included), for mover 1-2 distances the linkage cannot take and for parameters
    :func:`require_parameters` refuses.
    """
    require_parameters(z_m, geometry, gamma_ref=gamma_ref)
    g = geometry
    movers = np.asarray(movers, dtype=float)
    if movers.ndim < 2 or movers.shape[-2:] != (3, 3):
        raise ValueError(f"movers must have shape (..., 3, 3) (movers 1..3 x (x, y, gamma)), got {movers.shape}")
    require_finite(movers, "movers", MOVER_FIELDS)
    batch = movers.shape[:-2]
    flat = np.ascontiguousarray(movers).reshape(-1, 3, 3)
    reference = np.ascontiguousarray(np.broadcast_to(np.asarray(gamma_ref, dtype=float), batch)).reshape(-1)
    pose, single_track, valid = np.empty((len(flat), 7)), np.empty(len(flat), bool), np.empty(len(flat), bool)
    _fk_kernel(flat, reference, z_m, ik_constants(g), _workspace_constants(g), pose, single_track, valid)
    if not valid.all():
        d12_min, d12_max = mover_distances(np.array([g.z_p_max, g.z_p_min]), False, g)[0]
        bad = np.argwhere(np.atleast_1d(~valid.reshape(batch)))[:5]
        raise ValueError(
            f"movers at batch index {[tuple(map(int, b)) for b in bad]} have a mover 1-2 distance the linkage "
            f"cannot take; allowed [{d12_min:.5f}, {d12_max:.5f}] m"
        )
    pose, single_track = pose.reshape(batch + (7,)), single_track.reshape(batch)
    return pose, single_track


@numba.njit(cache=True, nogil=True)
def _fk_kernel(movers, gamma_ref, z_m, constants, limits, pose, single_track, valid):
    """Forward kinematics of ``(N, 3, 3)`` mover commands into ``pose`` (N, 7), ``single_track`` and ``valid``
    (N,) (False: a mover 1-2 distance the linkage cannot take)."""
    c12, _, _, k12_sq, offset12, offset3, n, s1, s2, s3 = constants
    zp_min, zp_max, height_tol = limits[0], limits[1], limits[2]
    for i in range(movers.shape[0]):
        m = movers[i]
        dx, dy = m[1, 0] - m[0, 0], m[1, 1] - m[0, 1]
        heading = math.atan2(dy, dx)
        gamma = heading + 2.0 * math.pi * np.round((gamma_ref[i] - heading) / (2.0 * math.pi))
        half_span = math.sqrt(dx * dx + dy * dy) / 2.0 - offset12
        rise_squared = k12_sq - half_span * half_span
        z_p = c12 + math.sqrt(max(rise_squared, 0.0))
        valid[i] = rise_squared >= 0.0 and half_span >= 0.0 and zp_min - height_tol <= z_p <= zp_max + height_tol
        centre_x, centre_y = (m[0, 0] + m[1, 0]) / 2.0, (m[0, 1] + m[1, 1]) / 2.0
        cos, sin = math.cos(gamma), math.sin(gamma)
        single_track[i] = (m[2, 0] - centre_x) * sin - (m[2, 1] - centre_y) * cos < offset3
        yaw1, yaw2, yaw3 = m[0, 2] - gamma, m[1, 2] - gamma, m[2, 2] - gamma
        alpha = (yaw2 / s2 - yaw1 / s1) / 2.0
        reach = n * abs(math.sin(alpha))
        pose[i, 0], pose[i, 1], pose[i, 2] = (
            centre_x - reach * sin,
            centre_y + reach * cos,
            z_p + z_m + n * math.cos(alpha),
        )
        pose[i, 3], pose[i, 4], pose[i, 5], pose[i, 6] = (
            alpha,
            -(yaw1 / s1 + yaw2 / s2) / 2.0,
            gamma,
            (yaw3 - alpha) / s3,
        )


class Limit(enum.IntFlag):
    """Workspace limits a gripper pose can break; :func:`check_workspace` returns a combination per pose."""

    NONE = 0
    PLATFORM_HEIGHT = 1  # z_p outside [z_p_min, z_p_max]
    ALPHA = 2  # alpha outside [-pi, 0]
    FINGER_OPENING = 4  # f outside [0, 0.017] m
    GRIPPER_TOO_LOW = 8  # finger pads closer to the tiles than the clearance allows
    MOVER_OVERLAP = 16  # two movers of the MagBot overlap
    OFF_TILES = 32  # a mover footprint leaves the tile layout


# The flags as plain ints, for the compiled check.
_HEIGHT, _ALPHA, _OPENING, _TOO_LOW, _OVERLAP, _OFF_TILES = (
    int(Limit[name])
    for name in ("PLATFORM_HEIGHT", "ALPHA", "FINGER_OPENING", "GRIPPER_TOO_LOW", "MOVER_OVERLAP", "OFF_TILES")
)


@numba.njit(cache=True, nogil=True)
def pads_lowest_z(z: float, alpha: float, beta: float, f: float, pad: np.ndarray) -> float:
    """Height (m) of the lowest corner of the two finger pads for gripper height ``z``, ``alpha``, ``beta`` and
    opening ``f``; ``pad`` = (thickness, half width, half length). The pads span +-(f/2 .. f/2 + thickness)
    along the finger axis R e_x, +-half width along R e_y and +-half length along the approach axis R e_z, whose
    z components are sin(alpha) sin(beta), sin(alpha) cos(beta) and cos(alpha) (R = Rz Rx(alpha) Rz(beta))."""
    sin_alpha = abs(math.sin(alpha))
    return z - (
        sin_alpha * abs(math.sin(beta)) * (0.5 * f + pad[0])
        + sin_alpha * abs(math.cos(beta)) * pad[1]
        + abs(math.cos(alpha)) * pad[2]
    )


def lowest_pad_height(pose: np.ndarray, geometry: MagBotGeometry = GEOMETRY) -> np.ndarray:
    """Height (m) of the lowest point of the finger pads for gripper poses ``(..., 7) -> (...)``; the workspace
    keeps it at least ``tile_clearance_m`` above the tiles."""
    require_parameters(geometry=geometry)
    pose = np.asarray(pose, dtype=float)
    flat = np.ascontiguousarray(pose).reshape(-1, 7)
    pad = pad_dimensions(geometry)
    out = np.array([pads_lowest_z(p[2], p[3], p[4], p[6], pad) for p in flat])
    return out.reshape(pose.shape[:-1])


@functools.lru_cache(maxsize=4)
def pad_dimensions(geometry: MagBotGeometry = GEOMETRY) -> np.ndarray:
    """``(3,)`` pad thickness, half width, half length (m), as :func:`pads_lowest_z` takes them."""
    return np.array([geometry.pad_thickness_m, geometry.pad_half_width_m, geometry.pad_half_length_m])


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
    so a pose that breaks the height limit still reports where its movers would go. Raises ``ValueError`` for
    non-finite poses and for parameters :func:`require_parameters` refuses.
    """
    require_parameters(z_m, geometry, single_track, mover_size_m)
    pose = require_finite(pose, "pose", POSE_FIELDS)
    flat, signs = _batch(pose, single_track)
    flags = np.empty(len(flat), dtype=np.int64)
    _workspace_kernel(flat, signs, z_m, *_workspace_arguments(layout, geometry, mover_size_m), flags)
    return flags.reshape(pose.shape[:-1])


def _workspace_arguments(layout: TileLayout | None, geometry: MagBotGeometry, mover_size_m: float) -> tuple:
    """Geometry, limits, half mover size, tile extent (negative: no tile check) and holes for the kernels."""
    if layout is None:
        extent, holes = _NO_TILES, np.zeros((0, 4))
    else:
        extent, holes = layout.extent_m, layout.holes_m
    return ik_constants(geometry), _workspace_constants(geometry), mover_size_m / 2, extent, holes


_NO_TILES = np.full(3, -1.0)


@functools.lru_cache(maxsize=4)
def _workspace_constants(g: MagBotGeometry) -> np.ndarray:
    """``(11,)`` z_p range, height tolerance, alpha range, largest opening, tolerance, clearance, pad dimensions."""
    return np.array(
        [g.z_p_min, g.z_p_max, HEIGHT_TOLERANCE_M, g.alpha_min_rad, g.alpha_max_rad, g.finger_opening_max_m,
         _TOLERANCE, g.tile_clearance_m, g.pad_thickness_m, g.pad_half_width_m, g.pad_half_length_m]
    )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _pose_flags(pose, sign, z_m, constants, limits, half, extent, holes, q, movers) -> int:
    """:class:`Limit` flags of one pose ``(7,)``; ``q`` (7,) and ``movers`` (3, 3) are scratch space."""
    zp_min, zp_max, height_tol, alpha_min, alpha_max, f_max, tol, clearance = limits[:8]
    n, (tile_half, size_x, size_y) = constants[6], extent
    z_p = pose[2] - n * math.cos(pose[3]) - z_m
    flags = 0
    if z_p < zp_min - height_tol or z_p > zp_max + height_tol:
        flags |= _HEIGHT
    if pose[3] < alpha_min - tol or pose[3] > alpha_max + tol:
        flags |= _ALPHA
    if pose[6] < -tol or pose[6] > f_max + tol:
        flags |= _OPENING
    if pads_lowest_z(pose[2], pose[3], pose[4], pose[6], limits[8:]) < clearance - tol:
        flags |= _TOO_LOW
    # Mover checks at the platform height clipped into range: where the movers of such a pose would go.
    q[:] = pose
    q[2] = linkage_angle(min(max(z_p, zp_min), zp_max), sign, constants)
    ik_linkage_point(q, constants, movers)
    for a, b in ((0, 1), (0, 2), (1, 2)):
        dx, dy = movers[b, 0] - movers[a, 0], movers[b, 1] - movers[a, 1]
        # Centres further apart than two half-diagonals never overlap: skip the exact test.
        if dx * dx + dy * dy < 8.0 * half * half and square_pair_overlaps(dx, dy, movers[a, 2], movers[b, 2], half):
            flags |= _OVERLAP
    if tile_half >= 0.0:
        for k in range(3):
            if not footprint_clear(movers[k, 0], movers[k, 1], movers[k, 2], half, size_x, size_y, holes):
                flags |= _OFF_TILES
                break
    return flags


@numba.njit(cache=True, nogil=True)
def _workspace_kernel(poses, signs, z_m, constants, limits, half, extent, holes, out):
    q, movers = np.empty(7), np.empty((3, 3))
    for i in range(poses.shape[0]):
        out[i] = _pose_flags(poses[i], signs[i], z_m, constants, limits, half, extent, holes, q, movers)


def describe_limits(flags: int) -> list[str]:
    """Names of the limits set in one pose's flags, e.g. ``['PLATFORM_HEIGHT', 'OFF_TILES']``."""
    return [limit.name for limit in Limit if limit and int(flags) & limit]


def _require_room_for_a_magbot(layout: TileLayout, geometry: MagBotGeometry) -> None:
    """Raise ``ValueError`` where a layout is too small for any MagBot pose (a necessary condition only).

    Movers 1 and 2 are at least d12 at z_p_max apart, and a mover wholly on the tiles has its centre at least half
    its edge inside the layout's rectangle (its footprint holds that circle at any yaw): both centres lie in the
    rectangle shrunk by half an edge on every side, whose diagonal must reach d12."""
    d12_min = float(mover_distances(geometry.z_p_max, False, geometry)[0])
    inner = np.maximum(np.array(layout.size_m) - MOVER.mover_size_m, 0.0)
    if np.hypot(*inner) < d12_min:
        raise ValueError(
            f"the {layout.mask.shape} tile layout of {layout.size_m[0]:.3f} x {layout.size_m[1]:.3f} m cannot hold a "
            f"MagBot: movers 1 and 2 stand at least {d12_min:.3f} m apart with their {MOVER.mover_size_m} m "
            f"footprints on the tiles, so the layout shrunk by one mover edge ({inner[0]:.3f} x {inner[1]:.3f} m) "
            f"needs a diagonal of at least {d12_min:.3f} m"
        )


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

    Without a layout, x and y are drawn from [0, 1] m. Raises ``ValueError`` for a count that is no integer >= 0,
    non-finite angle ranges, parameters :func:`require_parameters` refuses, and where the first
    :data:`MAX_REJECTED_DRAWS` poses drawn all fail the check: a layout (or angle ranges) that cannot hold a MagBot.
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise ValueError(f"count must be an integer >= 0, got {count!r}")
    require_parameters(z_m, geometry, single_track)
    ranges = {"alpha_range_rad": alpha_range_rad, "gamma_range_rad": gamma_range_rad, "beta_range_rad": beta_range_rad}
    for name, bounds in ranges.items():
        if np.shape(bounds) != (2,) or not np.isfinite(np.asarray(bounds, dtype=float)).all():
            raise ValueError(f"{name} must be a finite (low, high) pair in rad, got {bounds!r}")
    if count == 0:
        return np.zeros((0, 7))
    if layout is not None:
        _require_room_for_a_magbot(layout, geometry)
    extent = layout.size_m if layout is not None else (1.0, 1.0)
    accepted: list[np.ndarray] = []
    total = drawn = 0
    while total < count:
        if total == 0 and drawn >= MAX_REJECTED_DRAWS:
            where = "x, y in [0, 1] m" if layout is None else f"the {layout.mask.shape} tile layout"
            raise ValueError(
                f"none of the {drawn} poses drawn passes the workspace check: {where} cannot hold a MagBot with its "
                f"three {MOVER.mover_size_m} m movers wholly on the tiles (single_track {single_track}, alpha "
                f"{alpha_range_rad}, beta {beta_range_rad}, gamma {gamma_range_rad} rad); give a larger layout"
            )
        batch = max(64, 4 * (count - total))
        if total == 0 and drawn >= 4096:  # never on a usable layout (p < 1e-17 at 1 %): larger rounds, quick refusal
            batch = max(batch, 65_536)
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
        drawn += batch
    return np.concatenate(accepted)[:count]
