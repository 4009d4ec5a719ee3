"""Tile layouts: which squares of the XPlanar grid carry a tile, and whether mover footprints lie on them."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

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

    def covers(self, points_xy: np.ndarray) -> np.ndarray:
        """Whether each point lies over a tile: ``(..., 2)`` metres -> ``(...)`` bool."""
        points_xy = np.asarray(points_xy, dtype=float)
        index = np.floor(points_xy / self.tile_size_m).astype(int)
        n_x, n_y = self.mask.shape
        inside = (index[..., 0] >= 0) & (index[..., 0] < n_x) & (index[..., 1] >= 0) & (index[..., 1] < n_y)
        covered = np.zeros(points_xy.shape[:-1], dtype=bool)
        covered[inside] = self.mask[index[..., 0][inside], index[..., 1][inside]]
        return covered

    @cached_property
    def hole_centres_m(self) -> np.ndarray:
        """Centres ``(H, 2)`` (m) of the holes inside the grid's bounding rectangle."""
        return (np.argwhere(~self.mask) + 0.5) * self.tile_size_m

    def footprints_on_tiles(
        self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, size_m: float = MOVER.mover_size_m
    ) -> np.ndarray:
        """Whether square footprints at ``x``, ``y`` (m), ``yaw`` (rad), all ``(...)``, lie wholly on tiles.

        Exact: the footprint must lie inside the grid's rectangle and overlap no hole (separating-axis test
        against each hole square). Touching an edge counts as on the tiles.
        """
        half, tile_half = size_m / 2, self.tile_size_m / 2
        abs_cos, abs_sin = np.abs(np.cos(yaw)), np.abs(np.sin(yaw))
        reach = half * (abs_cos + abs_sin)  # half extent of the rotated square along x and y
        size_x, size_y = self.size_m
        slack = 1e-9
        margin = np.minimum(np.minimum(x, size_x - x), np.minimum(y, size_y - y))
        inside = margin >= reach - slack
        if len(self.hole_centres_m) == 0:
            return inside
        dx = x[..., None] - self.hole_centres_m[:, 0]
        dy = y[..., None] - self.hole_centres_m[:, 1]
        cos, sin = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
        # Separated along the hole's axes, or along the mover's own axes (hole extent there: tile_half * sum).
        apart = (np.abs(dx) >= tile_half + reach[..., None] - slack) | (
            np.abs(dy) >= tile_half + reach[..., None] - slack
        )
        hole_reach = half + tile_half * (abs_cos + abs_sin)[..., None]
        apart |= np.abs(dx * cos + dy * sin) >= hole_reach - slack
        apart |= np.abs(dy * cos - dx * sin) >= hole_reach - slack
        return inside & apart.all(axis=-1)

    def footprint_on_tiles(self, xy: np.ndarray, yaw: np.ndarray, size_m: float = MOVER.mover_size_m) -> np.ndarray:
        """:meth:`footprints_on_tiles` for centres ``(..., 2)``."""
        xy = np.asarray(xy, dtype=float)
        return self.footprints_on_tiles(xy[..., 0], xy[..., 1], np.asarray(yaw, dtype=float), size_m)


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
