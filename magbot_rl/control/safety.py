"""Path safety: whether every set-point on the way to a command keeps the movers on the tiles and apart.

A command is checked along its whole path, not only where it ends: movers turn a lot for small gripper moves
(mover 3 turns 6.4 rad for 2 mm of finger travel), and a square footprint sweeps its corners out while it turns.
:func:`segment_fraction` scans the straight line in channel coordinates at a spacing where no footprint corner
moves more than ``corner_step_m``; :func:`first_unsafe_step` checks the 1 ms set-points that the planner made,
and :func:`stop_is_clear` the set-points of braking to a halt from the end of a period. A period is taken only
where both are clear, so that braking, the fallback, is always a checked path. Compiled (numba): these run every
control step.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from magbot_rl.control.planner import Channels, MotionLimits, _map_point, _plan_kernel
from magbot_rl.model.kinematics import pads_lowest_z
from magbot_rl.model.layout import clear_of_boxes, footprint_clear, square_pair_overlaps

CORNER_STEP_M = 0.0005  # largest move of a footprint corner between two checked points of a command's path


@numba.njit(cache=True, nogil=True)
def _movers_clear(movers, half, extent, holes, obstacles, own_overlap) -> bool:
    """Footprints ``movers`` (M, 3) on the tiles (``extent[0] < 0``: no tile check), clear of the static
    ``obstacles`` (B, 4) and, with ``own_overlap``, not overlapping each other."""
    tile_half, size_x, size_y = extent[0], extent[1], extent[2]
    for k in range(movers.shape[0]):
        x, y, yaw = movers[k, 0], movers[k, 1], movers[k, 2]
        if tile_half >= 0.0 and not footprint_clear(x, y, yaw, half, size_x, size_y, holes):
            return False
        if not clear_of_boxes(x, y, yaw, half, obstacles):
            return False
    if own_overlap:
        for a in range(movers.shape[0]):
            for b in range(a + 1, movers.shape[0]):
                dx, dy = movers[b, 0] - movers[a, 0], movers[b, 1] - movers[a, 1]
                if dx * dx + dy * dy < 8.0 * half * half and square_pair_overlaps(
                    dx, dy, movers[a, 2], movers[b, 2], half
                ):
                    return False
    return True


@numba.njit(cache=True, nogil=True)
def _pads_lowest(q, constants, z_m, pad) -> float:
    """Height (m) of the pads' lowest point at linkage coordinates ``q``."""
    c3, k3, n = constants[1], constants[2], constants[6]
    z = c3 + k3 * math.cos(q[2]) + n * math.cos(q[3]) + z_m
    return pads_lowest_z(z, q[3], q[4], q[6], pad)


@numba.njit(cache=True, nogil=True)
def _pads_clear(q, constants, z_m, pad, clearance) -> bool:
    """Finger pads at least ``clearance`` above the tiles at linkage coordinates ``q``."""
    return _pads_lowest(q, constants, z_m, pad) >= clearance - 1e-12


@numba.njit(cache=True, nogil=True)
def segment_fraction(kind, start, end, constants, z_m, pad, clearance, half, extent, holes, obstacles, corner_step_m):
    """Largest t in [0, 1] such that every checked point of ``start + s (end - start)``, s <= t, is safe.

    ``kind`` 0: one mover's (x, y, gamma); 1: a MagBot's linkage coordinates (its three movers apart, the pads
    clear of the tiles). ``obstacles`` (B, 4): static rectangles no mover may enter. ``start`` itself is taken
    as given. The points are spaced so that no footprint corner (at ``half * sqrt(2)`` from its centre) moves
    more than twice ``corner_step_m`` between two of them (the spacing starts at ``corner_step_m`` from the ends
    and halves where a step is longer than that). A first pass eight times coarser, with every footprint grown
    by the step that led to it (which covers the way there), settles most commands at an eighth of the cost.
    """
    arguments = (kind, start, end, constants, z_m, pad, clearance, half, extent, holes, obstacles)
    if _scan(*arguments, 8.0 * corner_step_m, True) == 1.0:
        return 1.0
    return _scan(*arguments, corner_step_m, False)


@numba.njit(cache=True, nogil=True)
def _scan(kind, start, end, constants, z_m, pad, clearance, half, extent, holes, obstacles, corner_step_m, grown):
    """The scan of :func:`segment_fraction`; ``grown``: each footprint grown by the step that led to it and the
    pads kept higher by how far they fell on it, so that the whole way between points is covered."""
    n_movers = 1 if kind == 0 else 3
    a, b = np.empty((n_movers, 3)), np.empty((n_movers, 3))
    _map_point(kind, start, constants, a)
    _map_point(kind, end, constants, b)
    radius = half * math.sqrt(2.0)
    # A first estimate of the spacing from the ends, refined by the largest step actually seen on the way.
    largest = 0.0
    for k in range(n_movers):
        move = math.hypot(b[k, 0] - a[k, 0], b[k, 1] - a[k, 1]) + radius * abs(b[k, 2] - a[k, 2])
        largest = max(largest, move)
    n_points = max(1, int(math.ceil(largest / corner_step_m)))
    point, previous, movers = np.empty(start.shape[0]), np.empty((n_movers, 3)), np.empty((n_movers, 3))
    for k in range(n_movers):
        for d in range(3):
            previous[k, d] = a[k, d]
    lowest = _pads_lowest(start, constants, z_m, pad) if kind == 1 else 0.0
    i, t_good = 1, 0.0
    while i <= n_points:
        t = i / n_points
        for d in range(start.shape[0]):
            point[d] = start[d] + t * (end[d] - start[d])
        _map_point(kind, point, constants, movers)
        step = 0.0
        for k in range(n_movers):
            move = math.hypot(movers[k, 0] - previous[k, 0], movers[k, 1] - previous[k, 1])
            step = max(step, move + radius * abs(movers[k, 2] - previous[k, 2]))
        if step > 2.0 * corner_step_m and n_points < 1_000_000:  # the map bends: check twice as densely
            n_points *= 2
            i = 2 * i - 1
            continue
        grow = step if grown else 0.0
        if not _movers_clear(movers, half + grow, extent, holes, obstacles, kind == 1):
            return t_good
        if kind == 1:
            previous_lowest, lowest = lowest, _pads_lowest(point, constants, z_m, pad)
            sink = max(previous_lowest - lowest, 0.0) if grown else 0.0
            if lowest < clearance + sink - 1e-12:
                return t_good
        t_good = t
        for k in range(n_movers):
            for d in range(3):
                previous[k, d] = movers[k, d]
        i += 1
    return 1.0


@numba.njit(cache=True, nogil=True)
def first_unsafe_step(kind, q_sub, movers, constants, z_m, pad, clearance, half, extent, holes, obstacles) -> int:
    """Index of the first planned step that is not safe, -1 if all are: channel set-points ``q_sub`` (S, D) and
    their movers ``movers`` (S, M, 3); for a MagBot (``kind`` 1) its movers apart and its pads clear."""
    for s in range(movers.shape[0]):
        if not _movers_clear(movers[s], half, extent, holes, obstacles, kind == 1):
            return s
        if kind == 1 and not _pads_clear(q_sub[s], constants, z_m, pad, clearance):
            return s
    return -1


@numba.njit(cache=True, nogil=True)
def _stop_kernel(kind, q, v, constants, limits, period_s, lower, upper, jacobians, bends, n_samples, grown,
                 max_periods, z_m, pad, clearance, half, extent, holes, obstacles) -> bool:  # fmt: skip
    """Brake to a halt at ``q``, period by period as the planner does, checking ``n_samples`` points a period.
    The planner's path does not depend on how many points it is sampled at. With ``grown``, between two samples
    every footprint is grown by the largest move of a point of it from one sample to the next, and the pads are
    kept higher by the most they fell from one sample to the next, so that a coarse check covers the whole path;
    without, the samples are checked as they are (as the planned period's own 1 ms set-points are)."""
    n_coords, n_movers = q.shape[1], jacobians.shape[1]
    q, v, target = q.copy(), v.copy(), q.copy()
    jacobians, bends = jacobians.copy(), bends.copy()
    q_sub, v_next = np.empty((n_samples, 1, n_coords)), np.empty((1, n_coords))
    movers = np.empty((n_samples + 1, 1, n_movers, 3))
    still = np.zeros((1, n_coords))  # braking heads for a target that stands still
    radius = half * math.sqrt(2.0)
    for _ in range(max_periods):
        _plan_kernel(kind, q, v, target, constants, limits, period_s, lower, upper, jacobians, bends, q_sub, v_next,
                     movers, still)  # fmt: skip
        grow, sink = 0.0, 0.0  # largest move of a footprint point, and fall of the pads, between two samples
        lowest = _pads_lowest(q[0], constants, z_m, pad) if kind == 1 else 0.0
        for s in range(n_samples):
            for k in range(min(n_movers, 3)):
                a, b = movers[s, 0, k], movers[s + 1, 0, k]
                grow = max(grow, math.hypot(b[0] - a[0], b[1] - a[1]) + radius * abs(b[2] - a[2]))
            if kind == 1:
                previous, lowest = lowest, _pads_lowest(q_sub[s, 0], constants, z_m, pad)
                sink = max(sink, previous - lowest)
        if not grown:
            grow, sink = 0.0, 0.0
        checks = (z_m, pad, clearance + sink, half + grow, extent, holes, obstacles)
        if first_unsafe_step(kind, q_sub[:, 0], movers[1:, 0, :3], constants, *checks) >= 0:
            return False
        speed, distance = 0.0, 0.0
        for d in range(n_coords):
            q[0, d], v[0, d] = q_sub[-1, 0, d], v_next[0, d]
            speed += v[0, d] * v[0, d]
            distance += (q[0, d] - target[0, d]) ** 2
        if speed < 1e-10 and distance < 1e-12:  # what is left of the motion is under a micrometre
            return True
    return False


def stop_is_clear(channels: Channels, row: int, limits: MotionLimits, period_s: float, checks: tuple,
                  max_periods: int = 50, samples: tuple[int, int] = (8, 40)) -> bool:  # fmt: skip
    """Whether braking channel ``row`` to a halt at its current set-point (the planner heading back to it from
    where its speed carries it) keeps every 1 ms set-point safe, within ``max_periods`` periods. ``checks``:
    (z_m, pad dimensions, clearance, half mover edge, tile extent, holes, obstacles), as :func:`first_unsafe_step`.
    The path is checked at ``samples[0]`` points a period with grown footprints (see :func:`_stop_kernel`), and
    where that coarse check fails (near an edge, where the growth matters), at ``samples[1]`` points as they are
    (one a physics step: the standard the planned period itself is held to)."""
    if not channels.v[row].any():
        return True
    arguments = (
        int(channels.kind), channels.q[row : row + 1], channels.v[row : row + 1], channels.constants, limits.array,
        period_s, channels.lower, channels.upper, channels.jacobians[row : row + 1], channels.bends[row : row + 1],
    )  # fmt: skip
    coarse, fine = samples
    return _stop_kernel(*arguments, coarse, True, max_periods, *checks) or _stop_kernel(
        *arguments, fine, False, max_periods, *checks
    )
