"""Frames of the environment: the world on the left, the merged map on the right.

`Renderer.frame` returns uint8 (H, W, 3) images drawn with numpy and Pillow (no pygame);
the static world is drawn once. Left panel: floor, walls and obstacles, each robot's sonar
cones out to their readings, trails and footprints with heading. Right panel: the merged map
(unknown grey, free white, occupied black) over the true walls (thin blue outlines), the
trails and each robot's estimated pose. Frames at least `BANDS_MIN_HEIGHT` px high get a
title over each panel and a status band at the bottom, which `stamp_status` fills (e.g.
"step 120 / 3000   coverage 0.42": `run_episode` stamps its recorded frames).
`HumanWindow` shows frames in a pygame window (the optional `render` extra).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from PIL import Image, ImageDraw

from cogmap_env.map_figure import FIG_WALL_LINE, PATH_COLOURS, font, text_size
from cogmap_env.metric.occupancy import FREE_LOGODDS, OCCUPIED_LOGODDS, OccupancyGrid
from cogmap_env.robot import FOOTPRINT, SONAR_CONE, SONAR_MAX_RANGE, SONAR_POSES
from cogmap_env.worlds.world import World

#: Robot colours (RGB), cycled (the map figure's path colours).
ROBOT_COLOURS = PATH_COLOURS
BACKGROUND = (60, 60, 60)
FLOOR = (250, 250, 250)
SOLID_COLOUR = (40, 40, 40)
UNKNOWN_COLOUR = (150, 150, 150)
MAP_FREE = (255, 255, 255)
MAP_OCCUPIED = (0, 0, 0)
_MARGIN = 10
#: Frames at least this high get panel titles and a status band.
BANDS_MIN_HEIGHT = 200
#: Height (px) of the title band over the panels and of the status band under them.
BAND = 18
#: Panel titles (world panel, map panel).
PANEL_TITLES = ("world: true poses, sonar, trails", "merged map: estimated poses, true walls")
TITLE_COLOUR = (235, 235, 235)
_ARC_POINTS = 6


def _pale(colour: tuple[int, int, int], amount: float = 0.75) -> tuple[int, int, int]:
    return tuple(int(c + (255 - c) * amount) for c in colour)  # type: ignore[return-value]


class Renderer:
    """Draws frames of one world at `size` = (width, height) pixels, two panels side by side.

    With mode="human", `frame` also shows each frame in a pygame window (`HumanWindow`).
    """

    def __init__(
        self, world: World, size: tuple[int, int] = (800, 600), mode: str = "rgb_array"
    ) -> None:
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"render mode must be 'rgb_array' or 'human', got {mode!r}")
        self.world = world
        self.mode = mode
        self._window: HumanWindow | None = None
        self.size = (int(size[0]), int(size[1]))
        w, h = self.size
        self.panel = (w // 2, h)
        self.band = BAND if h >= BANDS_MIN_HEIGHT else 0
        xmin, ymin, xmax, ymax = world.bounds
        t = float(world.wall_rectangles[:, 2].max() - xmax)  # enclosing wall thickness
        self._view = (xmin - t, ymin - t, xmax + t, ymax + t)
        vw, vh = self._view[2] - self._view[0], self._view[3] - self._view[1]
        inner_h = self.panel[1] - 2 * self.band
        self.scale = min((self.panel[0] - 2 * _MARGIN) / vw, (inner_h - 2 * _MARGIN) / vh)
        self._offset = (
            (self.panel[0] - vw * self.scale) / 2,
            self.band + (inner_h - vh * self.scale) / 2,
        )
        self._background, self._walls, self._outside = self._draw_static()
        self._titles = self._draw_titles() if self.band else None
        self._wall_lines = Image.new("L", self.panel, 0)  # the true walls' outlines, once
        line_draw = ImageDraw.Draw(self._wall_lines)
        for seg in world.segments:
            line_draw.line(self._polygon(seg.reshape(2, 2)), fill=255, width=1)
        self._lut = np.array([UNKNOWN_COLOUR, MAP_FREE, MAP_OCCUPIED], dtype=np.uint8)
        cone = np.linspace(-SONAR_CONE / 2, SONAR_CONE / 2, _ARC_POINTS)
        self._cone_angles = SONAR_POSES[:, 2:3] + cone[None, :]  # (16, P) robot frame

    # ------------------------------------------------------------------ geometry
    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Panel pixel coordinates (..., 2) of world points (..., 2) in metres."""
        xy = np.asarray(xy, dtype=np.float64)
        px = self._offset[0] + (xy[..., 0] - self._view[0]) * self.scale
        py = self._offset[1] + (self._view[3] - xy[..., 1]) * self.scale
        return np.stack([px, py], axis=-1)

    def _polygon(self, pts: np.ndarray) -> list[tuple[float, float]]:
        return [tuple(p) for p in self.to_pixels(pts).tolist()]

    def _draw_static(self) -> tuple[Image.Image, Image.Image, Image.Image]:
        """Background panel, mask of the solids and mask of what lies outside the walls."""
        img = Image.new("RGB", self.panel, BACKGROUND)
        mask = Image.new("L", self.panel, 0)
        outside = Image.new("L", self.panel, 255)
        draw, mdraw = ImageDraw.Draw(img), ImageDraw.Draw(mask)
        xmin, ymin, xmax, ymax = self.world.bounds
        floor = self._polygon(np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]]))
        draw.polygon(floor, fill=FLOOR)
        x0, y0, x1, y1 = self._view
        ImageDraw.Draw(outside).polygon(
            self._polygon(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])), fill=0
        )
        rects = np.vstack([self.world.rectangles.reshape(-1, 4), self.world.wall_rectangles])
        for x0, y0, x1, y1 in rects:
            mdraw.polygon(
                self._polygon(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])), fill=255
            )
        for poly in self.world.polygons:
            mdraw.polygon(self._polygon(poly), fill=255)
        img.paste(SOLID_COLOUR, mask=mask)
        return img, mask, outside

    def _draw_titles(self) -> Image.Image:
        """The title band over both panels (drawn once)."""
        band = Image.new("RGB", (self.size[0], self.band), BACKGROUND)
        draw, fnt = ImageDraw.Draw(band), font(12)
        for k, title in enumerate(PANEL_TITLES):
            w, h = text_size(draw, title, fnt)
            x = k * self.panel[0] + max(2, (self.panel[0] - w) // 2)
            draw.text((x, (self.band - h) // 2), title, fill=TITLE_COLOUR, font=fnt)
        return band

    # ------------------------------------------------------------------ frames
    def frame(
        self,
        true_poses: np.ndarray,
        ranges: np.ndarray | None = None,
        trails: Sequence[np.ndarray] | None = None,
        merged_map: OccupancyGrid | None = None,
        est_world_poses: np.ndarray | None = None,
    ) -> np.ndarray:
        """One frame, uint8 (H, W, 3).

        Args:
            true_poses: (N, 3) true robot poses (world, m and rad).
            ranges: (N, 16) sonar readings (m); cones are drawn out to them.
            trails: per robot, (K, 2) past positions (m).
            merged_map: merged occupancy grid in the world frame (right panel).
            est_world_poses: (N, 3) each robot's estimated pose in the world frame.
        """
        poses = np.asarray(true_poses, dtype=np.float64).reshape(-1, 3)
        out = Image.new("RGB", self.size, BACKGROUND)
        out.paste(self._world_panel(poses, ranges, trails), (0, 0))
        out.paste(self._map_panel(merged_map, est_world_poses, trails), (self.panel[0], 0))
        if self._titles is not None:
            out.paste(self._titles, (0, 0))
        frame = np.asarray(out)
        if self.mode == "human":
            if self._window is None:
                self._window = HumanWindow(self.size)
            self._window.show(frame)
        return frame

    @property
    def closed(self) -> bool:
        """Whether the human window was closed by its user (its close button)."""
        return self._window is not None and self._window.closed

    def close(self) -> None:
        """Close the human-mode window, if one is open."""
        if self._window is not None:
            self._window.close()
            self._window = None

    def _world_panel(
        self, poses: np.ndarray, ranges: np.ndarray | None, trails: Sequence[np.ndarray] | None
    ) -> Image.Image:
        img = self._background.copy()
        draw = ImageDraw.Draw(img)
        if ranges is not None:
            ranges = np.asarray(ranges, dtype=np.float64).reshape(len(poses), -1)
            for i, pose in enumerate(poses):
                colour = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
                fill, echo = _pale(colour, 0.8), _pale(colour, 0.3)
                for apex, arc, hit in self._cones(pose, ranges[i]):
                    draw.polygon([tuple(apex), *map(tuple, arc)], fill=fill)
                    if hit:
                        draw.line([tuple(p) for p in arc], fill=echo, width=2)
            img.paste(SOLID_COLOUR, mask=self._walls)  # solids stay on top of the cones
            img.paste(BACKGROUND, mask=self._outside)
        if trails is not None:
            for i, trail in enumerate(trails):
                if trail is not None and len(trail) > 1:
                    colour = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
                    draw.line(self._polygon(np.asarray(trail)[:, :2]), fill=colour, width=1)
        for i, pose in enumerate(poses):
            self._draw_robot(draw, pose, ROBOT_COLOURS[i % len(ROBOT_COLOURS)], filled=True)
        return img

    def _cones(self, pose: np.ndarray, ranges: np.ndarray):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        origins = pose[:2] + SONAR_POSES[:, :2] @ np.array([[c, s], [-s, c]])
        angles = self._cone_angles + pose[2]
        r = np.minimum(ranges, SONAR_MAX_RANGE)[:, None]
        arcs = origins[:, None, :] + r[..., None] * np.stack([np.cos(angles), np.sin(angles)], -1)
        apex_px = self.to_pixels(origins)
        arc_px = self.to_pixels(arcs)
        hits = ranges < SONAR_MAX_RANGE - 1e-3
        for k in range(len(origins)):
            yield apex_px[k], arc_px[k], bool(hits[k])

    def _draw_robot(
        self,
        draw: ImageDraw.ImageDraw,
        pose: np.ndarray,
        colour: tuple[int, int, int],
        filled: bool,
    ) -> None:
        c, s = math.cos(pose[2]), math.sin(pose[2])
        body = pose[:2] + FOOTPRINT @ np.array([[c, s], [-s, c]])
        pts = self._polygon(body)
        if filled:
            draw.polygon(pts, fill=colour, outline=(0, 0, 0))
        else:
            draw.polygon(pts, outline=colour, width=2)
        nose = pose[:2] + 0.3 * np.array([c, s])
        draw.line(self._polygon(np.array([pose[:2], nose])), fill=(0, 0, 0), width=2)

    def _map_panel(
        self,
        grid: OccupancyGrid | None,
        est: np.ndarray | None,
        trails: Sequence[np.ndarray] | None = None,
    ) -> Image.Image:
        img = Image.new("RGB", self.panel, BACKGROUND)
        if grid is not None:
            lo = grid.logodds
            idx = np.where(lo < FREE_LOGODDS, 1, np.where(lo > OCCUPIED_LOGODDS, 2, 0))
            rgb = self._lut[idx[::-1]]  # row 0 of the image is the top (max y)
            x0, y0, x1, y1 = grid.extent
            (px0, py0), (px1, py1) = self.to_pixels(np.array([[x0, y1], [x1, y0]]))
            w, h = max(1, round(px1 - px0)), max(1, round(py1 - py0))
            img.paste(
                Image.fromarray(rgb).resize((w, h), Image.Resampling.NEAREST),
                (round(px0), round(py0)),
            )
        img.paste(FIG_WALL_LINE, mask=self._wall_lines)  # true walls: over the cells
        draw = ImageDraw.Draw(img)
        if trails is not None:
            for i, trail in enumerate(trails):
                if trail is not None and len(trail) > 1:
                    colour = _pale(ROBOT_COLOURS[i % len(ROBOT_COLOURS)], 0.35)
                    draw.line(self._polygon(np.asarray(trail)[:, :2]), fill=colour, width=1)
        if est is not None:
            for i, pose in enumerate(np.asarray(est, dtype=np.float64).reshape(-1, 3)):
                self._draw_robot(draw, pose, ROBOT_COLOURS[i % len(ROBOT_COLOURS)], filled=False)
        return img


def stamp_status(frame: np.ndarray, text: str) -> np.ndarray:
    """A copy of a `Renderer` frame with `text` in its bottom status band (frames lower
    than `BANDS_MIN_HEIGHT` have none: returned unchanged)."""
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[0] < BANDS_MIN_HEIGHT:
        return frame
    img = Image.fromarray(frame.astype(np.uint8, copy=True))
    draw = ImageDraw.Draw(img)
    h = img.size[1]
    draw.rectangle([0, h - BAND, img.size[0], h], fill=BACKGROUND)
    fnt = font(12)
    th = text_size(draw, text, fnt)[1]
    draw.text((_MARGIN, h - BAND + (BAND - th) // 2), text, fill=TITLE_COLOUR, font=fnt)
    return np.asarray(img)


def status_text(step: int, max_steps: int | None, info: dict | None) -> str:
    """ "step 120 / 3000   coverage 0.42   false-free 0.01" (what `info` holds)."""
    text = f"step {step}" + (f" / {max_steps}" if max_steps else "")
    for key, name in (("coverage", "coverage"), ("false_free", "false-free")):
        value = (info or {}).get(key)
        if isinstance(value, int | float) and not isinstance(value, bool):
            text += f"   {name} {value:.2f}"
    return text


#: Frames per second of the human window (the env's ``metadata["render_fps"]``).
HUMAN_FPS = 10


class HumanWindow:
    """A pygame window showing frames ("human" render mode); pygame is imported lazily.

    `show` waits so that frames come at most `fps` per second (real time for 100 ms steps)
    and handles the window's events: after its close button, `closed` is True, the window
    is gone and further frames are dropped.
    """

    def __init__(
        self, size: tuple[int, int], title: str = "cogmap_env", fps: float = HUMAN_FPS
    ) -> None:
        try:
            import pygame
        except ImportError as exc:
            raise ImportError(
                "render_mode='human' needs pygame: pip install cogmap-env[render]"
            ) from exc
        self._pygame = pygame
        pygame.display.init()
        pygame.display.set_caption(title)
        self._screen = pygame.display.set_mode(size)
        self._clock = pygame.time.Clock()
        self.fps = float(fps)
        self.closed = False

    def show(self, frame: np.ndarray) -> None:
        """Display one uint8 (H, W, 3) frame, process window events, keep to `fps`."""
        if self.closed:
            return
        pg = self._pygame
        if any(event.type == pg.QUIT for event in pg.event.get()):
            self.close()
            self.closed = True
            return
        pg.surfarray.blit_array(self._screen, np.ascontiguousarray(frame.swapaxes(0, 1)))
        pg.display.flip()
        if self.fps > 0:
            self._clock.tick(self.fps)

    def close(self) -> None:
        """Close the window."""
        self._pygame.display.quit()
