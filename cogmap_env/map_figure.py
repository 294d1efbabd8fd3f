"""A merged-map figure a person reads (Pillow only: no matplotlib).

`merged_map_figure` draws the final merged map north up at an integer number of pixels per
cell, with the true walls under it, each robot's path, start and final pose, a legend, a
scale bar in metres and a title with coverage, obstacle recall, false-free share and accuracy. It is
what `cogmap demo` writes as ``merged_map.png`` and `cogmap eval` as ``merged_map_*.png``;
the raw one-pixel-per-cell map stays beside it as ``*_raw.png`` (`recording.map_image`).

Cell colours: free white, occupied black, unknown grey; where the map says unknown and the
truth is solid the grey is bluish (the walls show through), where it says free and the
truth is solid (false free) the cell is pale red, and where it says occupied more than a
cell from any solid cell (false occupied, as `metric.scores.accuracy` counts it) brown.
The true wall outlines
(`World.segments`) are drawn as thin blue lines over the cells.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from cogmap_env.metric.scores import near_solid
from cogmap_env.robot import FOOTPRINT
from cogmap_env.worlds.world import SOLID

#: Cell colours (RGB) of the figure.
FIG_FREE = (255, 255, 255)
FIG_OCCUPIED = (0, 0, 0)
FIG_UNKNOWN = (190, 190, 190)
FIG_UNKNOWN_WALL = (150, 168, 200)  # unknown cell whose truth is solid
FIG_FALSE_FREE = (255, 170, 170)  # free label on a truly solid cell
FIG_FALSE_OCCUPIED = (150, 100, 50)  # occupied label more than a cell from any solid cell
FIG_WALL_LINE = (0, 185, 255)  # true wall outlines
FIG_BACKGROUND = (235, 235, 235)
FIG_OUTSIDE = (95, 95, 95)  # beyond the world's bounds
FIG_TEXT = (20, 20, 20)
#: Robot colours (RGB), cycled (the renderer's).
PATH_COLOURS = [
    (220, 50, 47),
    (38, 139, 210),
    (133, 153, 0),
    (211, 54, 130),
    (181, 137, 0),
    (42, 161, 152),
    (108, 113, 196),
    (203, 75, 22),
]
#: Widest map (pixels) that an automatic scale aims at.
AUTO_WIDTH = 720
_PAD = 14
_SCALE_BAR_STEPS = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0)


@functools.lru_cache(maxsize=8)
def font(size: int = 12) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    """Pillow's built-in font at `size` px (its fixed bitmap font where FreeType is missing)."""
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, ImportError, OSError, AttributeError):
        return ImageFont.load_default()


def text_size(draw: ImageDraw.ImageDraw, text: str, fnt: Any) -> tuple[int, int]:
    """(width, height) in pixels of `text` drawn with `fnt`."""
    x0, y0, x1, y1 = draw.textbbox((0, 0), text, font=fnt)
    return int(math.ceil(x1 - min(x0, 0))), int(math.ceil(y1 - min(y0, 0)))


@dataclass
class MapFigureParts:
    """What a figure needs; small and picklable (an eval worker returns it).

    labels: int8 [iy, ix] merged-map labels (-1 unknown, 0 free, 1 occupied), aligned with
    `truth` (uint8 FREE / SOLID / UNREACHABLE of `world.GroundTruth`); origin (m) of cell
    [0, 0] and resolution (m/cell); segments (K, 4) true wall segments (m); trails, per robot,
    (T, 2) positions (m); poses (N, 3) final true poses; starts (N, 3) or None.
    """

    labels: np.ndarray
    truth: np.ndarray
    origin: tuple[float, float]
    resolution: float
    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    trails: list[np.ndarray] = field(default_factory=list)
    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    starts: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.labels = np.asarray(self.labels, dtype=np.int8)
        self.truth = np.asarray(self.truth, dtype=np.uint8)
        if self.labels.shape != self.truth.shape or self.labels.ndim != 2:
            raise ValueError(
                f"labels {self.labels.shape} and truth {self.truth.shape} must be the same 2-D "
                "shape (the merged map is aligned with the ground truth)"
            )
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"resolution must be positive, got {self.resolution}")
        self.origin = (float(self.origin[0]), float(self.origin[1]))
        self.resolution = float(self.resolution)
        self.segments = np.asarray(self.segments, dtype=np.float64).reshape(-1, 4)
        self.trails = [np.asarray(t, dtype=np.float64).reshape(-1, 2) for t in self.trails]
        self.poses = np.asarray(self.poses, dtype=np.float64).reshape(-1, 3)
        if self.starts is not None:
            self.starts = np.asarray(self.starts, dtype=np.float64).reshape(-1, 3)

    @classmethod
    def from_env(cls, env: Any) -> MapFigureParts:
        """The parts of a `CogMapEnv` (or a wrapper of one) as it stands now."""
        base = getattr(env, "unwrapped", env)
        truth = base.truth
        starts = getattr(base, "start_poses", None)
        return cls(
            labels=base.merged_map().labels(),
            truth=truth.labels,
            origin=truth.origin,
            resolution=truth.resolution,
            segments=base.world.segments,
            trails=[np.asarray(t, dtype=np.float64) for t in getattr(base, "trails", [])],
            poses=base.robot_poses(),
            starts=None if starts is None else np.asarray(starts, dtype=np.float64),
        )


def auto_scale(shape: tuple[int, int], width: int = AUTO_WIDTH) -> int:
    """Pixels per cell (1-8) that make a map of `shape` (ny, nx) about `width` px across."""
    return int(np.clip(width // max(shape[0], shape[1], 1), 1, 8))


def metrics_line(metrics: Mapping[str, Any] | None) -> str:
    """ "coverage 0.83   obstacle recall 0.91   false-free 0.02   accuracy 0.55" (the keys
    present)."""
    if not metrics:
        return ""
    parts = []
    for key, name in (
        ("coverage", "coverage"),
        ("obstacle_recall", "obstacle recall"),
        ("false_free", "false-free"),
        ("accuracy", "accuracy"),
    ):
        value = metrics.get(key)
        if isinstance(value, int | float) and not isinstance(value, bool):
            parts.append(f"{name} {value:.2f}" if math.isfinite(value) else f"{name} -")
    return "   ".join(parts)


def cell_colours(labels: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """uint8 (ny, nx, 3) colours of the cells, row 0 = lowest y (flip for north up)."""
    rgb = np.empty((*labels.shape, 3), dtype=np.uint8)
    solid = truth == SOLID
    rgb[:] = FIG_UNKNOWN
    rgb[(labels < 0) & solid] = FIG_UNKNOWN_WALL
    rgb[labels == 0] = FIG_FREE
    rgb[(labels == 0) & solid] = FIG_FALSE_FREE
    occupied = labels == 1
    rgb[occupied] = FIG_OCCUPIED
    rgb[occupied & ~near_solid(truth)] = FIG_FALSE_OCCUPIED
    return rgb


def _scale_bar_metres(map_metres: float) -> float:
    target = map_metres / 4
    fits = [s for s in _SCALE_BAR_STEPS if s <= target]
    return fits[-1] if fits else _SCALE_BAR_STEPS[0]


@dataclass
class FigureLayout:
    """Where `merged_map_figure` puts things: sizes (px), the map's box, legend rows."""

    scale: int
    width: int
    height: int
    map_left: int
    map_top: int
    map_width: int
    map_height: int
    origin: tuple[float, float]
    resolution: float
    lines: list[tuple[str, Any]]
    legend: list[tuple[str, str, tuple[int, int, int]]]
    legend_widths: list[int]
    rows: list[list[int]]
    legend_top: int
    line_height: int

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Figure pixel coordinates (..., 2) (column, row) of world points (..., 2) (m)."""
        xy = np.asarray(xy, dtype=np.float64)
        u = self.map_left + (xy[..., 0] - self.origin[0]) / self.resolution * self.scale
        v = (
            self.map_top
            + self.map_height
            - (xy[..., 1] - self.origin[1]) / self.resolution * (self.scale)
        )
        return np.stack([u, v], axis=-1)


def figure_layout(
    parts: MapFigureParts,
    metrics: Mapping[str, Any] | None = None,
    scale: int | None = None,
    title: str | None = None,
) -> FigureLayout:
    """The layout of `merged_map_figure` for these arguments."""
    ny, nx = parts.labels.shape
    s = auto_scale((ny, nx)) if scale is None else int(scale)
    if s < 1:
        raise ValueError(f"scale must be >= 1 pixel per cell, got {scale}")
    mw, mh = nx * s, ny * s
    big, small = font(14), font(12)
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    line_h = text_size(probe, "Hg", small)[1] + 4
    lines = [(t, big) for t in (title,) if t] + [(t, small) for t in (metrics_line(metrics),) if t]
    legend: list[tuple[str, str, tuple[int, int, int]]] = [
        ("cell", "free", FIG_FREE),
        ("cell", "occupied", FIG_OCCUPIED),
        ("cell", "unknown", FIG_UNKNOWN),
        ("cell", "unknown, truly solid", FIG_UNKNOWN_WALL),
        ("cell", "free on a wall (false free)", FIG_FALSE_FREE),
        ("cell", "occupied on open floor (false occupied)", FIG_FALSE_OCCUPIED),
        ("line", "true walls", FIG_WALL_LINE),
    ]
    for i in range(max(len(parts.trails), len(parts.poses))):
        legend.append(("path", f"robot {i}", PATH_COLOURS[i % len(PATH_COLOURS)]))
    legend_w = [14 + 4 + text_size(probe, text, small)[0] + 14 for _, text, _ in legend]
    width = max(mw + 2 * _PAD, 420, *(text_size(probe, t, f)[0] + 2 * _PAD for t, f in lines))
    rows: list[list[int]] = [[]]
    x = _PAD
    for k, w in enumerate(legend_w):
        if rows[-1] and x + w > width - _PAD:
            rows.append([])
            x = _PAD
        rows[-1].append(k)
        x += w
    map_top = _PAD // 2 + sum(text_size(probe, t, f)[1] + 6 for t, f in lines) + _PAD // 2
    legend_top = map_top + mh + _PAD + 6
    return FigureLayout(
        scale=s,
        width=width,
        height=legend_top + len(rows) * line_h + line_h + _PAD + 6,  # legend + scale bar
        map_left=(width - mw) // 2,
        map_top=map_top,
        map_width=mw,
        map_height=mh,
        origin=parts.origin,
        resolution=parts.resolution,
        lines=lines,
        legend=legend,
        legend_widths=legend_w,
        rows=rows,
        legend_top=legend_top,
        line_height=line_h,
    )


def merged_map_figure(
    parts: MapFigureParts | Any,
    metrics: Mapping[str, Any] | None = None,
    scale: int | None = None,
    title: str | None = None,
) -> np.ndarray:
    """The figure of a merged map, uint8 (H, W, 3) (layout: `figure_layout`).

    Args:
        parts: a `MapFigureParts`, or an env (`MapFigureParts.from_env` is taken).
        metrics: the episode dict (``info["cogmap_episode"]``): its coverage,
            obstacle_recall and false_free go into the title.
        scale: pixels per cell (default `auto_scale`).
        title: first title line (e.g. "paper on paper_two_robots, 2 robots, 3000 steps").
    """
    if not isinstance(parts, MapFigureParts):
        parts = MapFigureParts.from_env(parts)
    lay = figure_layout(parts, metrics, scale, title)
    ny, nx = parts.labels.shape
    s, res = lay.scale, parts.resolution
    width, height = lay.width, lay.height
    map_left, map_top, mw, mh = lay.map_left, lay.map_top, lay.map_width, lay.map_height
    lines, legend, legend_w, rows = lay.lines, lay.legend, lay.legend_widths, lay.rows
    legend_top, line_h, small = lay.legend_top, lay.line_height, font(12)

    img = Image.new("RGB", (width, height), FIG_BACKGROUND)
    draw = ImageDraw.Draw(img)
    # the world's surroundings, then the cells north up
    draw.rectangle(
        [map_left - 6, map_top - 6, map_left + mw + 5, map_top + mh + 5], fill=FIG_OUTSIDE
    )
    cells = Image.fromarray(cell_colours(parts.labels, parts.truth)[::-1].copy())
    img.paste(cells.resize((mw, mh), Image.Resampling.NEAREST), (map_left, map_top))

    def px(xy: np.ndarray) -> list[tuple[float, float]]:
        return [tuple(p) for p in lay.to_pixels(np.asarray(xy).reshape(-1, 2)).tolist()]

    # the true walls, clipped to the map and its surroundings
    wall_w = 1 if s < 4 else 2
    for x0, y0, x1, y1 in parts.segments:
        draw.line(px(np.array([[x0, y0], [x1, y1]])), fill=FIG_WALL_LINE, width=wall_w)
    # paths, starts, final poses
    path_w = 1 if s < 3 else 2
    for i, trail in enumerate(parts.trails):
        colour = PATH_COLOURS[i % len(PATH_COLOURS)]
        if len(trail) > 1:
            draw.line(px(trail), fill=colour, width=path_w, joint="curve")
    if parts.starts is not None:
        for i, start in enumerate(parts.starts):
            (u, v), r = px(start[:2])[0], max(3, s)
            draw.ellipse(
                [u - r, v - r, u + r, v + r], outline=PATH_COLOURS[i % len(PATH_COLOURS)], width=2
            )
    for i, pose in enumerate(parts.poses):
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        body = pose[:2] + FOOTPRINT @ np.array([[c, sn], [-sn, c]])
        draw.polygon(px(body), fill=PATH_COLOURS[i % len(PATH_COLOURS)], outline=(0, 0, 0))
        nose = pose[:2] + 0.35 * np.array([c, sn])
        draw.line(px(np.array([pose[:2], nose])), fill=(0, 0, 0), width=2)

    # title
    y = _PAD // 2
    for text, fnt in lines:
        w, h = text_size(draw, text, fnt)
        draw.text(((width - w) // 2, y), text, fill=FIG_TEXT, font=fnt)
        y += h + 6
    # legend
    y = legend_top
    for row in rows:
        x = _PAD
        for k in row:
            kind, text, colour = legend[k]
            box = [x, y + 1, x + 13, y + line_h - 4]
            if kind == "cell":
                draw.rectangle(box, fill=colour, outline=(90, 90, 90))
            else:
                mid = (box[1] + box[3]) // 2
                draw.line([(x, mid), (x + 13, mid)], fill=colour, width=3 if kind == "path" else 2)
            draw.text((x + 18, y), text, fill=FIG_TEXT, font=small)
            x += legend_w[k]
        y += line_h
    # scale bar
    map_m = nx * res
    bar_m = _scale_bar_metres(map_m)
    bar_px = max(1, round(bar_m / res * s))
    label = f"{bar_m:g} m"
    by = y + line_h // 2
    draw.line([(_PAD, by), (_PAD + bar_px, by)], fill=FIG_TEXT, width=3)
    for xe in (_PAD, _PAD + bar_px):
        draw.line([(xe, by - 4), (xe, by + 4)], fill=FIG_TEXT, width=1)
    draw.text((_PAD + bar_px + 8, by - line_h // 2 + 1), label, fill=FIG_TEXT, font=small)
    info = f"{nx} x {ny} cells of {res:g} m; start o, final pose filled"
    iw = text_size(draw, info, small)[0]
    if _PAD + bar_px + 8 + text_size(draw, label, small)[0] + 20 + iw <= width - _PAD:
        draw.text((width - _PAD - iw, by - line_h // 2 + 1), info, fill=(80, 80, 80), font=small)
    return np.asarray(img)


def save_map_figure(
    parts: MapFigureParts | Any,
    path: str | Path,
    metrics: Mapping[str, Any] | None = None,
    scale: int | None = None,
    title: str | None = None,
) -> Path:
    """Write `merged_map_figure` as a PNG; return its path."""
    path = Path(path)
    Image.fromarray(merged_map_figure(parts, metrics, scale, title)).save(path)
    return path
