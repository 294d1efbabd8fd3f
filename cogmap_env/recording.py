"""Saving frames (GIF, video) and maps (PNG)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
from PIL import Image

from cogmap_env.metric.occupancy import FREE_LOGODDS, OCCUPIED_LOGODDS, OccupancyGrid


def _imageio():
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise ImportError(
            "saving animations needs imageio: pip install cogmap-env[render]"
        ) from exc
    return imageio


def save_gif(frames: Iterable[np.ndarray], path: str | Path, fps: float = 10.0) -> Path:
    """Write uint8 (H, W, 3) frames as an animated GIF at `fps` frames per second.

    Pillow writes it (a core dependency: no extra needed); it loops forever.
    """
    path = Path(path)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    if not images:
        raise ValueError("save_gif needs at least one frame")
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=max(int(round(1000.0 / fps)), 1),
        loop=0,
    )
    return path


def save_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 10.0) -> Path:
    """Write uint8 (H, W, 3) frames as a video (e.g. .mp4; needs the imageio-ffmpeg plugin)."""
    path = Path(path)
    try:
        _imageio().mimsave(path, list(frames), fps=fps)
    except (ImportError, ValueError, RuntimeError) as exc:
        raise RuntimeError(
            f"cannot write video {path}: {exc}; install imageio-ffmpeg or use save_gif"
        ) from exc
    return path


def map_image(grid: OccupancyGrid) -> np.ndarray:
    """uint8 (ny, nx) image of a grid, north up: 0 occupied, 127 unknown, 255 free."""
    lo = grid.logodds[::-1]
    img = np.full(lo.shape, 127, dtype=np.uint8)
    img[lo < FREE_LOGODDS] = 255
    img[lo > OCCUPIED_LOGODDS] = 0
    return img


def save_map_png(grid: OccupancyGrid, path: str | Path) -> Path:
    """Write a grid as a greyscale PNG, one pixel per cell, north up (see `map_image`)."""
    path = Path(path)
    Image.fromarray(map_image(grid)).save(path)
    return path
