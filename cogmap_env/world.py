"""World geometry: the ground truth of an environment (walls, obstacles, start poses).

A `World` is a closed rectangular area (`bounds`, metres) with solid axis-aligned rectangles
and solid polygons inside it. The enclosing walls' inner faces lie exactly on `bounds`.
Worlds come from dicts, YAML/JSON files, the built-in catalogue (`cogmap_env.world_catalog`),
generators and map loaders; all of them build this one class.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import ndimage

#: Ground-truth raster labels.
FREE = 0
SOLID = 1
UNREACHABLE = 2

#: Minimum thickness of any solid part (m): nothing tunnels through it at full speed.
MIN_THICKNESS = 0.05
#: Thickness of the enclosing walls, outside `bounds` (m).
WALL_THICKNESS = 0.2
#: Default clearance of sampled start poses from anything solid (m).
START_CLEARANCE = 0.3


class WorldError(ValueError):
    """A world description, file or pose is invalid; the message names what and where."""


@dataclass(frozen=True)
class GroundTruth:
    """Ground-truth raster of a world.

    `labels` is uint8 [iy, ix]: FREE (reachable free), SOLID, UNREACHABLE (free but not
    reachable from the starts). Cell (ix, iy) covers x in [ox + ix*res, ox + (ix+1)*res).
    """

    labels: np.ndarray
    origin: tuple[float, float]
    resolution: float

    @property
    def free_area(self) -> float:
        """Reachable free area (m^2)."""
        return float(np.count_nonzero(self.labels == FREE)) * self.resolution**2

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(ix, iy) of the cell holding world point (x, y) (m)."""
        return (
            int(math.floor((x - self.origin[0]) / self.resolution)),
            int(math.floor((y - self.origin[1]) / self.resolution)),
        )


def _as_array(value: Any, shape_tail: tuple[int, ...], what: str, source: str) -> np.ndarray:
    try:
        arr = np.asarray(value if value is not None else [], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise WorldError(f"{source}: '{what}' must be numbers: {exc}") from None
    if arr.size == 0:
        return np.zeros((0, *shape_tail))
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        raise WorldError(
            f"{source}: '{what}' must be a list of {shape_tail[0]}-number lists, "
            f"got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise WorldError(f"{source}: '{what}' holds NaN or infinite values")
    return arr


def _points_in_polygon(px: np.ndarray, py: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of points (px, py) against a polygon (M, 2)."""
    inside = np.zeros(px.shape, dtype=bool)
    x0, y0 = poly[-1]
    for x1, y1 in poly:
        crosses = (y1 > py) != (y0 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xs = (x0 - x1) * (py - y1) / (y0 - y1) + x1
        inside ^= crosses & (px < xs)
        x0, y0 = x1, y1
    return inside


def _line_outline(edges: np.ndarray) -> list[tuple[float, float, float]]:
    """Boundary intervals (a0, a1, c) on one line from edges (K, 3): a0, a1, side.

    side +1: solid on the positive side of the line, -1: on the negative side. A point is on
    the boundary when exactly one side is solid.
    """
    cuts = np.unique(edges[:, :2])
    mids = 0.5 * (cuts[:-1] + cuts[1:])
    cover = (edges[:, 0:1] < mids) & (edges[:, 1:2] > mids)  # (K, M)
    pos = (cover & (edges[:, 2:3] > 0)).any(0)
    neg = (cover & (edges[:, 2:3] < 0)).any(0)
    side = np.where(pos & ~neg, 1, np.where(neg & ~pos, -1, 0))
    out = []
    start = 0
    for m in range(1, len(mids) + 1):
        if m == len(mids) or side[m] != side[start]:
            if side[start] != 0:
                out.append((cuts[start], cuts[m], float(side[start])))
            start = m
    return out


def _rectangle_outline(rects: np.ndarray, decimals: int = 4) -> np.ndarray:
    """Segments (W, 4) of the outline of a union of axis-aligned rectangles (K, 4).

    Edges on the same line are swept together, so shared edges between touching rectangles
    vanish. Overlapping rectangles may leave inner edges, which are harmless for rays.
    """
    r = np.round(rects, decimals)
    segs: list[list[float]] = []
    for axis in (1, 0):  # 1: horizontal lines y = const, 0: vertical lines x = const
        lo, hi = (r[:, 0], r[:, 2]) if axis == 1 else (r[:, 1], r[:, 3])
        c0, c1 = (r[:, 1], r[:, 3]) if axis == 1 else (r[:, 0], r[:, 2])
        lines = np.concatenate([c0, c1])
        edges = np.column_stack(
            [
                np.concatenate([lo, lo]),
                np.concatenate([hi, hi]),
                np.concatenate([np.ones(len(r)), -np.ones(len(r))]),
            ]
        )
        order = np.argsort(lines, kind="stable")
        lines, edges = lines[order], edges[order]
        bounds = np.flatnonzero(np.diff(lines)) + 1
        for idx in np.split(np.arange(len(lines)), bounds):
            c = lines[idx[0]]
            for a0, a1, _ in _line_outline(edges[idx]):
                segs.append([a0, c, a1, c] if axis == 1 else [c, a0, c, a1])
    return np.asarray(segs, dtype=np.float64).reshape(-1, 4)


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@dataclass(frozen=True, eq=False)
class World:
    """Ground truth of an indoor world (metres, radians).

    Attributes:
        name: identifier shown in renders and tables.
        bounds: (xmin, ymin, xmax, ymax), the inner faces of the enclosing walls.
        rectangles: (K, 4) solid axis-aligned rectangles x0, y0, x1, y1 (x0 < x1, y0 < y1).
        polygons: solid simple polygons, each (M, 2) vertices.
        starts: (S, 3) default start poses x, y, theta; empty means sampled.
        source: where the world came from (file path or "<dict>"), for error messages.
    """

    name: str
    bounds: tuple[float, float, float, float]
    rectangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    polygons: tuple[np.ndarray, ...] = ()
    starts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    source: str = "<dict>"

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> World:
        """Build and validate a world from a mapping (the YAML world-file schema)."""
        if not isinstance(data, dict):
            raise WorldError(f"{source}: a world must be a mapping, got {type(data).__name__}")
        unknown = set(data) - {"name", "bounds", "rectangles", "polygons", "starts"}
        if unknown:
            raise WorldError(f"{source}: unknown field(s) {sorted(unknown)}")
        if "bounds" not in data:
            raise WorldError(f"{source}: missing field 'bounds' [xmin, ymin, xmax, ymax]")
        bounds = _as_array(data["bounds"], (), "bounds", source).reshape(-1)
        if bounds.shape != (4,):
            raise WorldError(f"{source}: 'bounds' must be [xmin, ymin, xmax, ymax]")
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
        if xmax - xmin < 1.0 or ymax - ymin < 1.0:
            raise WorldError(f"{source}: 'bounds' must span at least 1 m each way, got {bounds}")
        rects = _as_array(data.get("rectangles"), (4,), "rectangles", source)
        rects = (
            np.column_stack(
                [
                    np.minimum(rects[:, 0], rects[:, 2]),
                    np.minimum(rects[:, 1], rects[:, 3]),
                    np.maximum(rects[:, 0], rects[:, 2]),
                    np.maximum(rects[:, 1], rects[:, 3]),
                ]
            )
            if len(rects)
            else rects
        )
        for i, (x0, y0, x1, y1) in enumerate(rects):
            if min(x1 - x0, y1 - y0) < MIN_THICKNESS - 1e-9:
                raise WorldError(
                    f"{source}: rectangles[{i}] is thinner than {MIN_THICKNESS} m: "
                    f"{[x0, y0, x1, y1]}"
                )
        polys = []
        for i, poly in enumerate(data.get("polygons") or []):
            arr = _as_array(poly, (2,), f"polygons[{i}]", source)
            if len(arr) < 3:
                raise WorldError(f"{source}: polygons[{i}] needs at least 3 vertices")
            area = abs(_polygon_area(arr))
            perimeter = float(np.sum(np.hypot(*(np.roll(arr, -1, 0) - arr).T)))
            if 2.0 * area / perimeter < MIN_THICKNESS / 2 - 1e-9:
                raise WorldError(f"{source}: polygons[{i}] is thinner than {MIN_THICKNESS} m")
            polys.append(arr)
        starts = _as_array(data.get("starts"), (3,), "starts", source)
        world = cls(
            name=str(data.get("name", Path(source).stem if source != "<dict>" else "world")),
            bounds=(xmin, ymin, xmax, ymax),
            rectangles=rects,
            polygons=tuple(polys),
            starts=starts,
            source=source,
        )
        for i, pose in enumerate(starts):
            world.check_pose(pose, clearance=0.0, what=f"starts[{i}]")
        return world

    @classmethod
    def from_file(cls, path: str | Path) -> World:
        """Load a world from a YAML or JSON world file (schema of `from_dict`)."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise WorldError(f"{path}: cannot read world file: {exc.strerror}") from None
        try:
            data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
        except (yaml.YAMLError, json.JSONDecodeError) as exc:
            raise WorldError(f"{path}: not valid YAML/JSON: {exc}") from None
        return cls.from_dict(data, source=str(path))

    @classmethod
    def generate(cls, family: str, seed: int | None = None, **params: Any) -> World:
        """A generated world: "rooms", "obstacles" or "maze" (`cogmap_env.world_generators`)."""
        from cogmap_env.world_generators import generate

        return generate(family, seed, **params)

    @classmethod
    def from_map_server(cls, path: str | Path, starts: Any = None) -> World:
        """A world from a ROS map_server YAML + image (`cogmap_env.map_loader`)."""
        from cogmap_env.map_loader import read_map_server

        return read_map_server(path, starts=starts)

    @classmethod
    def from_bitmap(
        cls,
        path: str | Path,
        resolution: float | None = None,
        size: tuple[float, float] | None = None,
        **options: Any,
    ) -> World:
        """A world from a Stage-style bitmap, dark pixels solid (`cogmap_env.map_loader`)."""
        from cogmap_env.map_loader import read_bitmap

        return read_bitmap(path, resolution=resolution, size=size, **options)

    def to_map_server(self, path: str | Path, resolution: float = 0.05) -> Path:
        """Write this world as a map_server YAML + PGM; returns the YAML path."""
        from cogmap_env.map_loader import write_map_server

        return write_map_server(self, path, resolution)

    def to_dict(self) -> dict[str, Any]:
        """The world as a plain mapping that `from_dict` reads back."""
        return {
            "name": self.name,
            "bounds": list(self.bounds),
            "rectangles": self.rectangles.tolist(),
            "polygons": [p.tolist() for p in self.polygons],
            "starts": self.starts.tolist(),
        }

    def with_starts(self, starts: np.ndarray) -> World:
        """A copy of this world with other default start poses."""
        return World(
            self.name, self.bounds, self.rectangles, self.polygons, np.asarray(starts), self.source
        )

    # ----------------------------------------------------------------- geometry
    @property
    def size(self) -> tuple[float, float]:
        """Width and height of the bounds (m)."""
        return self.bounds[2] - self.bounds[0], self.bounds[3] - self.bounds[1]

    @cached_property
    def wall_rectangles(self) -> np.ndarray:
        """(4, 4) rectangles of the enclosing walls, outside the bounds."""
        xmin, ymin, xmax, ymax = self.bounds
        t = WALL_THICKNESS
        return np.array(
            [
                [xmin - t, ymin - t, xmax + t, ymin],
                [xmin - t, ymax, xmax + t, ymax + t],
                [xmin - t, ymin, xmin, ymax],
                [xmax, ymin, xmax + t, ymax],
            ]
        )

    @cached_property
    def segments(self) -> np.ndarray:
        """(W, 4) solid boundary segments x0, y0, x1, y1 (m) that sonar rays can hit.

        The outline of the union of the rectangles and the enclosing walls (edges shared by
        touching rectangles are dropped: maps made of thousands of merged rectangles keep
        only their real boundary), plus every polygon edge.
        """
        rects = np.vstack([self.wall_rectangles, self.rectangles])
        segs = _rectangle_outline(rects)
        xmin, ymin, xmax, ymax = self.bounds
        eps = 1e-6
        inside = (
            (np.minimum(segs[:, 0], segs[:, 2]) >= xmin - eps)
            & (np.maximum(segs[:, 0], segs[:, 2]) <= xmax + eps)
            & (np.minimum(segs[:, 1], segs[:, 3]) >= ymin - eps)
            & (np.maximum(segs[:, 1], segs[:, 3]) <= ymax + eps)
        )
        parts = [segs[inside]]
        for poly in self.polygons:
            parts.append(np.column_stack([poly, np.roll(poly, -1, axis=0)]))
        return np.ascontiguousarray(np.vstack(parts), dtype=np.float64)

    def solid_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Whether world points (m) lie inside something solid or outside the bounds."""
        px, py = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        xmin, ymin, xmax, ymax = self.bounds
        solid = (px <= xmin) | (px >= xmax) | (py <= ymin) | (py >= ymax)
        r = self.rectangles
        if px.size * len(r) <= 1 << 20:  # one vectorised test over all rectangles
            qx, qy = px[..., None], py[..., None]
            inside = (qx > r[:, 0]) & (qx < r[:, 2]) & (qy > r[:, 1]) & (qy < r[:, 3])
            solid |= inside.any(axis=-1)
        else:
            for x0, y0, x1, y1 in r:
                solid |= (px > x0) & (px < x1) & (py > y0) & (py < y1)
        for poly in self.polygons:
            solid |= _points_in_polygon(px, py, poly)
        return solid

    def clearance(self, x: float, y: float) -> float:
        """Distance (m) from (x, y) to the nearest solid boundary; <= 0 inside a solid."""
        s = self.segments
        d = s[:, 2:] - s[:, :2]
        t = np.clip(((x - s[:, 0]) * d[:, 0] + (y - s[:, 1]) * d[:, 1]) / (d**2).sum(1), 0, 1)
        dist = float(np.min(np.hypot(s[:, 0] + t * d[:, 0] - x, s[:, 1] + t * d[:, 1] - y)))
        return -dist if bool(self.solid_at(x, y)) else dist

    def check_pose(self, pose: Any, clearance: float, what: str = "pose") -> np.ndarray:
        """Validate a pose (x, y, theta): finite, inside the bounds and clear of solids.

        `clearance` is the required distance (m) between the pose and anything solid.
        Returns the pose as a float array; raises WorldError naming `what` otherwise.
        """
        try:
            p = np.asarray(pose, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise WorldError(f"{self.name}: {what} must be (x, y, theta), got {pose!r}") from None
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise WorldError(f"{self.name}: {what} must be 3 finite numbers, got {pose!r}")
        xmin, ymin, xmax, ymax = self.bounds
        if not (xmin < p[0] < xmax and ymin < p[1] < ymax):
            raise WorldError(
                f"{self.name}: {what} {p[:2].tolist()} lies outside bounds {self.bounds}"
            )
        c = self.clearance(p[0], p[1])
        if c < clearance:
            where = "inside a wall or obstacle" if c <= 0 else f"only {c:.3f} m from a wall"
            raise WorldError(
                f"{self.name}: {what} {p[:2].tolist()} is {where} (needs {clearance:.3f} m)"
            )
        return p

    # ----------------------------------------------------------------- rasters
    def raster(self, resolution: float = 0.1) -> GroundTruth:
        """Ground-truth raster (cached per resolution): FREE / SOLID / UNREACHABLE cells.

        A cell is solid when its centre is; free cells not 4-connected to any start pose (or,
        with no starts, outside the largest free region) are UNREACHABLE.
        """
        cache = self.__dict__.setdefault("_rasters", {})
        if resolution not in cache:
            cache[resolution] = self._make_raster(resolution)
        return cache[resolution]

    def _make_raster(self, res: float) -> GroundTruth:
        if res <= 0:
            raise WorldError(f"{self.name}: raster resolution must be positive, got {res}")
        xmin, ymin, xmax, ymax = self.bounds
        nx, ny = math.ceil((xmax - xmin) / res - 1e-9), math.ceil((ymax - ymin) / res - 1e-9)
        cx = xmin + (np.arange(nx) + 0.5) * res
        cy = ymin + (np.arange(ny) + 0.5) * res
        gx, gy = np.meshgrid(cx, cy)
        solid = World(self.name, self.bounds, polygons=self.polygons).solid_at(gx, gy)
        # Rectangles painted by index ranges: the cells whose centres lie strictly inside.
        r = self.rectangles
        ix0, ix1 = np.searchsorted(cx, r[:, 0], "right"), np.searchsorted(cx, r[:, 2], "left")
        iy0, iy1 = np.searchsorted(cy, r[:, 1], "right"), np.searchsorted(cy, r[:, 3], "left")
        for a, b, c, d in zip(ix0, ix1, iy0, iy1, strict=True):
            solid[c:d, a:b] = True
        labels = np.where(solid, SOLID, UNREACHABLE).astype(np.uint8)
        components, count = ndimage.label(~solid)
        if count:
            if len(self.starts):
                keep = set()
                for x, y, _ in self.starts:
                    ix = min(max(int((x - xmin) / res), 0), nx - 1)
                    iy = min(max(int((y - ymin) / res), 0), ny - 1)
                    keep.add(int(components[iy, ix]))
                keep.discard(0)
                reach = np.isin(components, list(keep))
            else:
                sizes = np.bincount(components.ravel())
                sizes[0] = 0
                reach = components == int(np.argmax(sizes))
            labels[reach] = FREE
        return GroundTruth(labels=labels, origin=(xmin, ymin), resolution=res)

    def sample_poses(
        self,
        n: int,
        rng: np.random.Generator,
        clearance: float = START_CLEARANCE,
        separation: float = 1.0,
    ) -> np.ndarray:
        """Sample n poses (n, 3) in reachable free space.

        Each pose keeps `clearance` (m) plus the robot radius from anything solid and
        `separation` (m) from the other sampled poses; headings uniform in [-pi, pi).
        """
        from cogmap_env.robot import BODY_RADIUS

        truth = self.raster(0.1)
        free = truth.labels == FREE
        dist = ndimage.distance_transform_edt(free) * truth.resolution - truth.resolution / 2
        iy, ix = np.nonzero(dist >= clearance + BODY_RADIUS)
        if len(ix) == 0:
            raise WorldError(f"{self.name}: no free place with {clearance} m clearance for a robot")
        poses: list[np.ndarray] = []
        for _ in range(200 * n):
            k = int(rng.integers(len(ix)))
            x = truth.origin[0] + (ix[k] + rng.random()) * truth.resolution
            y = truth.origin[1] + (iy[k] + rng.random()) * truth.resolution
            apart = all(math.hypot(x - p[0], y - p[1]) >= separation for p in poses)
            if apart and self.clearance(x, y) >= clearance + BODY_RADIUS:
                poses.append(np.array([x, y, rng.uniform(-math.pi, math.pi)]))
                if len(poses) == n:
                    return np.stack(poses)
        raise WorldError(f"{self.name}: cannot place {n} robots {separation} m apart")
