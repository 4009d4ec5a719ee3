"""Tile layouts: which squares of the XPlanar grid carry a tile, and whether mover footprints lie on them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np

from magbot_rl.constants import MOVER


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
    def hole_centres_m(self) -> np.ndarray:
        """Centres ``(H, 2)`` (m) of the holes inside the grid's bounding rectangle."""
        return (np.argwhere(~self.mask) + 0.5) * self.tile_size_m

    def footprints_on_tiles(
        self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, size_m: float = MOVER.mover_size_m
    ) -> np.ndarray:
        """Whether square footprints at ``x``, ``y`` (m), ``yaw`` (rad), all ``(...)``, lie wholly on tiles.

        Exact: the footprint must lie inside the grid's rectangle and overlap no hole (separating-axis test
        against each hole square). Touching an edge counts as on the tiles. Compiled: the simulation runs this
        for every mover at every physics step of a control period.
        """
        x, y, yaw = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, yaw)))
        out = np.empty(x.shape, dtype=bool)
        size_x, size_y = self.size_m
        _footprints_kernel(
            x.ravel(), y.ravel(), yaw.ravel(), size_m / 2, self.tile_size_m / 2, size_x, size_y,
            self.hole_centres_m, out.reshape(-1),
        )  # fmt: skip
        return out

    def footprint_on_tiles(self, xy: np.ndarray, yaw: np.ndarray, size_m: float = MOVER.mover_size_m) -> np.ndarray:
        """:meth:`footprints_on_tiles` for centres ``(..., 2)``."""
        xy = np.asarray(xy, dtype=float)
        return self.footprints_on_tiles(xy[..., 0], xy[..., 1], np.asarray(yaw, dtype=float), size_m)


@numba.njit(cache=True)
def _footprints_kernel(x, y, yaw, half, tile_half, size_x, size_y, holes, out):
    slack = 1e-9
    for i in range(x.shape[0]):
        cos, sin = math.cos(yaw[i]), math.sin(yaw[i])
        spread = abs(cos) + abs(sin)
        reach = half * spread  # half extent of the rotated square along x and y
        ok = min(x[i], size_x - x[i], y[i], size_y - y[i]) >= reach - slack
        hole_reach = half + tile_half * spread  # a hole's half extent along the mover's own axes
        for h in range(holes.shape[0]):
            if not ok:
                break
            dx, dy = x[i] - holes[h, 0], y[i] - holes[h, 1]
            ok = (
                abs(dx) >= tile_half + reach - slack
                or abs(dy) >= tile_half + reach - slack
                or abs(dx * cos + dy * sin) >= hole_reach - slack
                or abs(dy * cos - dx * sin) >= hole_reach - slack
            )
        out[i] = ok


def squares_overlap(
    xy_a: np.ndarray, yaw_a: np.ndarray, xy_b: np.ndarray, yaw_b: np.ndarray, size_m: float = MOVER.mover_size_m
) -> np.ndarray:
    """Separating-axis test for two square footprints of edge ``size_m``: ``(..., 2)``, ``(...)`` x2 -> ``(...)``."""
    offset = np.asarray(xy_b, dtype=float) - np.asarray(xy_a, dtype=float)
    yaw_a, yaw_b = np.asarray(yaw_a, dtype=float), np.asarray(yaw_b, dtype=float)
    half = size_m / 2
    relative = yaw_b - yaw_a
    # Projection half-width of one square on an axis of the other: half * (|cos| + |sin|) of their relative yaw.
    spread = half * (1.0 + np.abs(np.cos(relative)) + np.abs(np.sin(relative)))
    separated = np.zeros(offset.shape[:-1], dtype=bool)
    for yaw in (yaw_a, yaw_b):
        for angle in (yaw, yaw + np.pi / 2):
            distance = np.abs(offset[..., 0] * np.cos(angle) + offset[..., 1] * np.sin(angle))
            separated |= distance >= spread
    return ~separated
