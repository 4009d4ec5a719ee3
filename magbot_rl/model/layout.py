"""Tile layouts: which squares of the XPlanar grid carry a tile, and whether mover footprints lie on them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np

from magbot_rl.model.constants import MOVER


@dataclass(frozen=True)
class TileLayout:
    """Boolean tile grid; ``tiles[i][j]`` covers x in [i, i+1) * tile_size_m and y in [j, j+1) * tile_size_m.

    A ``False`` entry is a hole. The world origin is the corner of tile (0, 0), the tile surface is at z = 0.
    """

    tiles: tuple[tuple[bool, ...], ...]
    tile_size_m: float = MOVER.tile_size_m

    def __post_init__(self) -> None:
        grid = np.asarray(self.tiles, dtype=object)
        if grid.ndim != 2 or grid.size == 0:
            raise ValueError(f"tiles must be a non-empty 2-D grid of booleans, got shape {grid.shape}")
        if not all(isinstance(value, (bool, np.bool_)) for value in grid.flat):
            raise ValueError("tiles must contain only booleans (True = tile, False = hole)")
        if not grid.astype(bool).any():
            raise ValueError("a tile layout needs at least one tile")
        object.__setattr__(self, "tiles", tuple(tuple(bool(v) for v in row) for row in grid))

    @classmethod
    def grid(cls, n_x: int = 4, n_y: int = 3, holes: tuple[tuple[int, int], ...] = ()) -> TileLayout:
        """Rectangular n_x x n_y layout (the lab's is 4 x 3) with optional holes given as (i, j) indices."""
        tiles = np.ones((n_x, n_y), dtype=bool)
        for i, j in holes:
            tiles[i, j] = False
        return cls(tuple(tuple(bool(v) for v in row) for row in tiles))

    @cached_property
    def mask(self) -> np.ndarray:
        """``(n_x, n_y)`` boolean array of the layout."""
        return np.array(self.tiles, dtype=bool)

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent of the grid in x and y (m)."""
        return self.mask.shape[0] * self.tile_size_m, self.mask.shape[1] * self.tile_size_m

    @cached_property
    def extent_m(self) -> np.ndarray:
        """``(3,)`` half tile size and the grid's extent in x and y (m), as the compiled checks take them."""
        return np.array([self.tile_size_m / 2, *self.size_m])

    @cached_property
    def holes_m(self) -> np.ndarray:
        """The holes inside the grid's bounding rectangle as boxes ``(H, 4)``: centre x, y and half sizes (m)."""
        centres = (np.argwhere(~self.mask) + 0.5) * self.tile_size_m
        return np.column_stack([centres, np.full((len(centres), 2), self.tile_size_m / 2)]).reshape(-1, 4)

    @cached_property
    def rectangles(self) -> tuple[tuple[int, int, int, int], ...]:
        """The tiles as few axis-aligned blocks ``(i0, j0, i1, j1)`` (tile indices, the ends exclusive) that cover
        them exactly, none overlapping: each run of tiles along y, joined with the identical runs of the
        neighbouring columns in x. A 4 x 3 grid is one block."""
        runs = []  # per column i: its runs (j0, j1)
        for column in self.mask:
            edges = np.flatnonzero(np.diff(np.concatenate([[0], column.astype(int), [0]])))
            runs.append(set(zip(edges[::2].tolist(), edges[1::2].tolist())))
        blocks, open_blocks = [], {}  # open: run -> first column
        for i, column_runs in enumerate([*runs, set()]):
            for run in sorted(set(open_blocks) - column_runs):
                blocks.append((open_blocks.pop(run), run[0], i, run[1]))
            for run in column_runs - set(open_blocks):
                open_blocks[run] = i
        return tuple(sorted(blocks))

    def footprints_on_tiles(self, poses: np.ndarray, size_m: float = MOVER.mover_size_m) -> np.ndarray:
        """Whether square footprints at ``poses`` ``(..., 3)`` of x, y (m), yaw (rad) lie wholly on tiles ``(...)``.

        Exact: the footprint must lie inside the grid's rectangle and overlap no hole (separating-axis test
        against each hole square). Touching an edge counts as on the tiles. Compiled: the simulation runs this
        for every mover at every physics step of a control period.
        """
        poses = np.asarray(poses, dtype=float)
        if poses.ndim == 0 or poses.shape[-1] != 3:
            raise ValueError(f"poses must have shape (..., 3) of x, y, yaw, got {poses.shape}")
        flat = np.ascontiguousarray(poses).reshape(-1, 3)
        out = np.empty(len(flat), dtype=bool)
        _, size_x, size_y = self.extent_m
        _footprints_kernel(flat, size_m / 2, size_x, size_y, self.holes_m, out)
        return out.reshape(poses.shape[:-1])


@numba.njit(cache=True, nogil=True)
def clear_of_boxes(x, y, yaw, half, boxes) -> bool:
    """Whether a square footprint (centre x, y, yaw, half edge ``half``) overlaps none of the axis-aligned
    rectangles ``boxes`` (B, 4) of centre x, y and half sizes (static obstacles standing on the tiles);
    separating-axis test, touching counts as clear. Compiled, for use inside other kernels."""
    slack = 1e-9
    cos, sin = math.cos(yaw), math.sin(yaw)
    reach = half * (abs(cos) + abs(sin))  # half extent of the rotated square along x and y
    for b in range(boxes.shape[0]):
        dx, dy, hx, hy = x - boxes[b, 0], y - boxes[b, 1], boxes[b, 2], boxes[b, 3]
        box_reach_u = half + hx * abs(cos) + hy * abs(sin)  # along the mover's own axes
        box_reach_v = half + hx * abs(sin) + hy * abs(cos)
        if not (
            abs(dx) >= hx + reach - slack
            or abs(dy) >= hy + reach - slack
            or abs(dx * cos + dy * sin) >= box_reach_u - slack
            or abs(dy * cos - dx * sin) >= box_reach_v - slack
        ):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def footprint_clear(x, y, yaw, half, size_x, size_y, holes) -> bool:
    """Whether one square footprint (centre x, y, yaw, half edge ``half``) lies wholly on the tiles of a grid of
    extent size_x, size_y with holes ``holes`` (H, 4) (centre, half sizes, as :func:`clear_of_boxes` takes them);
    compiled, for use inside other kernels."""
    cos, sin = math.cos(yaw), math.sin(yaw)
    reach = half * (abs(cos) + abs(sin))  # half extent of the rotated square along x and y
    if min(x, size_x - x, y, size_y - y) < reach - 1e-9:
        return False
    return clear_of_boxes(x, y, yaw, half, holes)


@numba.njit(cache=True, nogil=True)
def _footprints_kernel(poses, half, size_x, size_y, holes, out):
    for i in range(poses.shape[0]):
        out[i] = footprint_clear(poses[i, 0], poses[i, 1], poses[i, 2], half, size_x, size_y, holes)


@numba.njit(cache=True, nogil=True)
def square_pair_overlaps(dx, dy, yaw_a, yaw_b, half) -> bool:
    """Separating-axis test of two squares of half edge ``half``, the second offset by (dx, dy); compiled."""
    relative = yaw_b - yaw_a
    # Projection half-width of one square on an axis of the other: half * (|cos| + |sin|) of their relative yaw.
    spread = half * (1.0 + abs(math.cos(relative)) + abs(math.sin(relative)))
    for angle in (yaw_a, yaw_a + math.pi / 2, yaw_b, yaw_b + math.pi / 2):
        if abs(dx * math.cos(angle) + dy * math.sin(angle)) >= spread:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _overlap_kernel(dx, dy, yaw_a, yaw_b, half, out):
    for i in range(dx.shape[0]):
        out[i] = square_pair_overlaps(dx[i], dy[i], yaw_a[i], yaw_b[i], half)


def squares_overlap(
    xy_a: np.ndarray, yaw_a: np.ndarray, xy_b: np.ndarray, yaw_b: np.ndarray, size_m: float = MOVER.mover_size_m
) -> np.ndarray:
    """Separating-axis test for two square footprints of edge ``size_m``: ``(..., 2)``, ``(...)`` x2 -> ``(...)``."""
    offset = np.asarray(xy_b, dtype=float) - np.asarray(xy_a, dtype=float)
    arrays = np.broadcast_arrays(offset[..., 0], offset[..., 1], *(np.asarray(v, dtype=float) for v in (yaw_a, yaw_b)))
    out = np.empty(arrays[0].shape, dtype=bool)
    _overlap_kernel(*(np.ascontiguousarray(a).ravel() for a in arrays), size_m / 2, out.reshape(-1))
    return out
