"""Image maps as worlds, in function form: ROS map_server (PGM/PNG + YAML) and Stage-style
bitmaps read into Worlds, and Worlds written as map_server maps. These are
`World.from_map_server`, `World.from_bitmap`, `World.from_mask` and `World.to_map_server`;
reading and writing the files (as solid masks) is `cogmap_env.worlds.map_files`, whose
semantics (thresholds, negate, yaw, thin walls) its docstring describes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cogmap_env.worlds.map_files import (
    FREE_VALUE,
    MAX_IMAGE_PIXELS,
    MAX_THIN,
    MIN_MAP_RESOLUTION,
    OCCUPIED_VALUE,
    OVERLAP,
    POCKET_AREA,
    THIN_WALL,
    SolidMask,
    fill_pockets,
    merge_rectangles,
    thicken,
)
from cogmap_env.worlds.world import SOLID, World

__all__ = [
    "FREE_VALUE",
    "MAX_IMAGE_PIXELS",
    "MAX_THIN",
    "MIN_MAP_RESOLUTION",
    "OCCUPIED_VALUE",
    "OVERLAP",
    "POCKET_AREA",
    "THIN_WALL",
    "fill_pockets",
    "merge_rectangles",
    "read_bitmap",
    "read_map_server",
    "solid_mask",
    "thicken",
    "world_from_mask",
    "write_map_server",
]


def read_map_server(
    yaml_path: str | Path, starts: Any = None, thin: float = THIN_WALL, name: str | None = None
) -> World:
    """A World from a ROS map_server YAML and its image (`World.from_map_server`).

    Unknown pixels are solid; structures thinner than `thin` m are thickened (0 disables).
    `starts` (S, 3) overrides the automatically found start poses.
    """
    return World.from_map_server(yaml_path, starts, thin, name)


def read_bitmap(
    image_path: str | Path,
    resolution: float | None = None,
    size: tuple[float, float] | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
    threshold: float = 128.0,
    starts: Any = None,
    thin: float = THIN_WALL,
) -> World:
    """A World from a Stage-style bitmap: pixels darker than `threshold` (0..255) are solid.

    Give either `resolution` (m per pixel) or `size` (width, height) in metres of the whole
    image; `origin` is the world position of the image's lower-left corner. Transparent
    pixels are free. Thin walls are thickened as in `read_map_server` (`World.from_bitmap`).
    """
    return World.from_bitmap(
        image_path, resolution, size, origin=origin, threshold=threshold, starts=starts, thin=thin
    )


def world_from_mask(
    solid: np.ndarray,
    origin: tuple[float, float],
    resolution: tuple[float, float],
    name: str,
    source: str,
    starts: Any = None,
) -> World:
    """A World from a solid mask [iy, ix] (row 0 at the bottom) with pixel size (rx, ry) m
    and lower-left corner `origin` (m) (`World.from_mask`)."""
    return World.from_mask(SolidMask(solid, origin, resolution, name, source), starts)


def solid_mask(world: World, resolution: float) -> np.ndarray:
    """Solid mask [iy, ix] of `world` sampled at pixel centres, from the lower-left bound.

    Pixels beyond the bounds (when the size is not a multiple of `resolution`) are solid.
    """
    return world.raster(resolution).labels == SOLID


def write_map_server(world: World, yaml_path: str | Path, resolution: float = 0.05) -> Path:
    """Write `world` as a map_server map, `<stem>.pgm` next to the YAML (`World.to_map_server`);
    returns the YAML path."""
    return world.to_map_server(yaml_path, resolution)
