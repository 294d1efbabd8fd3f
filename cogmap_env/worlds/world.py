"""World geometry: the ground truth of an environment (walls, obstacles, start poses).

A `World` is a closed rectangular area (`bounds`, metres) with solid axis-aligned rectangles
and solid polygons inside it. The enclosing walls' inner faces lie exactly on `bounds`.
Worlds come from dicts, YAML/JSON files, the built-in catalogue (`cogmap_env.worlds.catalog`),
generated layouts (`World.generate`) and image maps (`World.from_map_server`, `from_bitmap`);
all of them build this one class. The generators' layouts and the map files are plain data
(`layouts`, `map_files`, below this module), so that these constructors import nothing above
it; `generators` and `map_server` hold their function forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from cogmap_env import safe_io
from cogmap_env.robot import BODY_RADIUS
from cogmap_env.worlds import layouts, map_files
from cogmap_env.worlds.limits import (  # re-exported: the schema's names live here too
    FREE,
    MAX_COORDINATE,
    MAX_NAME_LENGTH,
    MAX_POLYGONS,
    MAX_RASTER_CELLS,
    MAX_RECTANGLES,
    MAX_STARTS,
    MAX_WORLD_SIDE,
    MIN_THICKNESS,
    POSE_CLEARANCE,
    POSE_SEPARATION,
    SOLID,
    START_CLEARANCE,
    UNREACHABLE,
    WALL_THICKNESS,
    WorldError,
)
from cogmap_env.worlds.limits import MAX_POLYGON_VERTICES as MAX_POLYGON_VERTICES
from cogmap_env.worlds.shapes import (
    as_array,
    clean_polygon,
    points_in_polygon,
    rectangle_outline,
)
from cogmap_env.worlds.starts import N_STARTS, cell_distance, find_starts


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


def check_bounds(bounds: Any, source: str) -> None:
    """WorldError unless `bounds` (xmin, ymin, xmax, ymax) are finite, within
    +/-MAX_COORDINATE and span 1 m to MAX_WORLD_SIDE each way."""
    xmin, ymin, xmax, ymax = bounds
    if not all(math.isfinite(v) and abs(v) <= MAX_COORDINATE for v in bounds):
        raise WorldError(
            f"{source}: 'bounds' must be finite numbers within +/-{MAX_COORDINATE:g} m, "
            f"got {list(bounds)}"
        )
    if xmax - xmin < 1.0 or ymax - ymin < 1.0:
        raise WorldError(f"{source}: 'bounds' must span at least 1 m each way, got {list(bounds)}")
    if max(xmax - xmin, ymax - ymin) > MAX_WORLD_SIDE:
        raise WorldError(
            f"{source}: 'bounds' span {xmax - xmin:g} x {ymax - ymin:g} m, over the limit of "
            f"{MAX_WORLD_SIDE:g} m a side"
        )


def read_world_data(path: str | Path) -> Any:
    """The parsed content of a world file (YAML, or JSON for a .json suffix): a regular
    file of at most `safe_io.MAX_WORLD_FILE_BYTES`, UTF-8, nested at most
    `safe_io.MAX_NESTING` deep. Raises WorldError naming the file otherwise."""
    path = Path(path)
    data = safe_io.read_limited(path, safe_io.MAX_WORLD_FILE_BYTES, WorldError, "world file")
    text = safe_io.decode_text(data, WorldError, f"world file {path}")
    return safe_io.parse_document(
        text, path.suffix.lower() == ".json", WorldError, f"world file {path}"
    )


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

    def __post_init__(self) -> None:
        check_bounds(self.bounds, self.source)
        for what, count, limit in (
            ("rectangles", len(self.rectangles), MAX_RECTANGLES),
            ("polygons", len(self.polygons), MAX_POLYGONS),
            ("starts", len(self.starts), MAX_STARTS),
        ):
            if count > limit:
                raise WorldError(
                    f"{self.source}: '{what}' has {count} entries, over the limit of {limit}"
                )

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> World:
        """Build and validate a world from a mapping (the YAML world-file schema).

        Rectangles and polygons must overlap the bounds; polygons must be simple (any
        winding: they are stored counter-clockwise); start poses keep `POSE_CLEARANCE`
        from solids and `POSE_SEPARATION` from each other. Sizes beyond the module's
        limits (MAX_WORLD_SIDE, MAX_RECTANGLES...) are refused before allocating.
        """
        if not isinstance(data, dict):
            raise WorldError(f"{source}: a world must be a mapping, got {type(data).__name__}")
        unknown = set(data) - {"name", "bounds", "rectangles", "polygons", "starts"}
        if unknown:
            raise WorldError(f"{source}: unknown field(s) {sorted(map(str, unknown))}")
        if "bounds" not in data:
            raise WorldError(f"{source}: missing field 'bounds' [xmin, ymin, xmax, ymax]")
        bounds = as_array(data["bounds"], (), "bounds", source, limit=4)
        if bounds.shape != (4,):
            raise WorldError(f"{source}: 'bounds' must be [xmin, ymin, xmax, ymax]")
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
        check_bounds((xmin, ymin, xmax, ymax), source)
        rects = as_array(data.get("rectangles"), (4,), "rectangles", source, MAX_RECTANGLES)
        rects = np.column_stack(
            [
                np.minimum(rects[:, 0], rects[:, 2]),
                np.minimum(rects[:, 1], rects[:, 3]),
                np.maximum(rects[:, 0], rects[:, 2]),
                np.maximum(rects[:, 1], rects[:, 3]),
            ]
        )
        thin = np.flatnonzero(
            np.minimum(rects[:, 2] - rects[:, 0], rects[:, 3] - rects[:, 1]) < MIN_THICKNESS - 1e-9
        )
        if len(thin):
            i = int(thin[0])
            raise WorldError(
                f"{source}: rectangles[{i}] is thinner than {MIN_THICKNESS} m: {rects[i].tolist()}"
            )
        outside = np.flatnonzero(
            (rects[:, 2] <= xmin)
            | (rects[:, 0] >= xmax)
            | (rects[:, 3] <= ymin)
            | (rects[:, 1] >= ymax)
        )
        if len(outside):
            i = int(outside[0])
            raise WorldError(
                f"{source}: rectangles[{i}] {rects[i].tolist()} lies entirely outside "
                f"bounds {[xmin, ymin, xmax, ymax]}"
            )
        raw_polys = data.get("polygons")
        if raw_polys is not None and (
            isinstance(raw_polys, str | bytes | dict) or not hasattr(raw_polys, "__len__")
        ):
            raise WorldError(f"{source}: 'polygons' must be a list of vertex lists")
        if raw_polys is not None and len(raw_polys) > MAX_POLYGONS:
            raise WorldError(
                f"{source}: 'polygons' has {len(raw_polys)} entries, over the limit of "
                f"{MAX_POLYGONS}"
            )
        polys = [
            clean_polygon(poly, f"polygons[{i}]", source, (xmin, ymin, xmax, ymax))
            for i, poly in enumerate(raw_polys or [])
        ]
        starts = as_array(data.get("starts"), (3,), "starts", source, MAX_STARTS)
        name = data.get("name", Path(source).stem if source != "<dict>" else "world")
        if not isinstance(name, str | int | float) or isinstance(name, bool):
            raise WorldError(f"{source}: 'name' must be a string, got {type(name).__name__}")
        name = str(name)
        if len(name) > MAX_NAME_LENGTH:
            raise WorldError(f"{source}: 'name' is longer than {MAX_NAME_LENGTH} characters")
        world = cls(
            name=name,
            bounds=(xmin, ymin, xmax, ymax),
            rectangles=rects,
            polygons=tuple(polys),
            starts=starts,
            source=source,
        )
        world.check_starts(starts, "starts")
        return world

    @classmethod
    def from_file(cls, path: str | Path) -> World:
        """Load a world from a YAML or JSON world file (schema of `from_dict`).

        Only regular files up to `safe_io.MAX_WORLD_FILE_BYTES` are read (a FIFO or device
        is refused before reading); YAML is parsed with the safe (C when present) loader.
        """
        return cls.from_dict(read_world_data(path), source=str(path))

    @classmethod
    def generate(cls, family: str, seed: int | None = None, **params: Any) -> World:
        """A generated world: "rooms", "obstacles" or "maze" (`cogmap_env.worlds.layouts`).

        Same family, seed (None: 0) and params give the same World (cached per process).
        Raises WorldError for an unknown family or bad parameters.
        """
        if family not in layouts.FAMILIES:
            raise WorldError(
                f"unknown generator {family!r}; families are {sorted(layouts.FAMILIES)}"
            )
        return _generated(family, 0 if seed is None else int(seed), layouts.params_key(params))

    @classmethod
    def from_layout(cls, layout: layouts.Layout) -> World:
        """A World from a generated layout, with `N_STARTS` default starts drawn from its
        seed; a droppable layout loses its last rectangles until the starts fit."""
        rects = list(layout.rectangles)
        while True:
            try:
                world = cls.from_dict(
                    {"name": layout.name, "bounds": list(layout.bounds), "rectangles": rects}
                )
                starts = find_starts(world, N_STARTS, rng=np.random.default_rng([layout.seed, 1]))
                return world.with_starts(starts)
            except WorldError:
                if not layout.droppable or not rects:
                    raise
                rects.pop()

    @classmethod
    def from_mask(cls, mask: map_files.SolidMask, starts: Any = None) -> World:
        """A World from an image map's solid mask: the solid pixels merged into rectangles
        (`map_files.merge_rectangles`, grown `map_files.OVERLAP` m right and up), the bounds
        the mask's extent from its origin. With `starts` None, four default starts are found
        in the largest free region, with 0.3 m clearance from the robot body (relaxed to
        0.15, then 0.05 m in cramped maps); else `starts` (S, 3) are checked and kept."""
        solid, source = mask.solid, mask.source
        ny, nx = solid.shape
        if solid.all():
            raise WorldError(f"{source}: the map has no free space")
        rx, ry = mask.resolution
        ox, oy = mask.origin
        pix = map_files.merge_rectangles(solid).astype(np.float64)
        rects = np.column_stack(
            [ox + pix[:, 0] * rx, oy + pix[:, 1] * ry, ox + pix[:, 2] * rx, oy + pix[:, 3] * ry]
        ) + [0.0, 0.0, map_files.OVERLAP, map_files.OVERLAP]
        bounds = (float(ox), float(oy), float(ox + nx * rx), float(oy + ny * ry))
        world = cls(name=mask.name, bounds=bounds, rectangles=rects, source=source)
        if starts is None:
            for clearance in (START_CLEARANCE, START_CLEARANCE / 2, 0.05):
                try:
                    return world.with_starts(find_starts(world, N_STARTS, clearance))
                except WorldError:
                    if clearance == 0.05:
                        raise
        return world.with_starts(world.check_starts(starts, "starts"))

    @classmethod
    def from_map_server(
        cls,
        path: str | Path,
        starts: Any = None,
        thin: float = map_files.THIN_WALL,
        name: str | None = None,
    ) -> World:
        """A world from a ROS map_server YAML + image (`cogmap_env.worlds.map_files`).

        Unknown pixels are solid; structures thinner than `thin` m are thickened (0
        disables); `starts` (S, 3) overrides the automatically found start poses.
        """
        return cls.from_mask(map_files.map_server_mask(path, thin, name), starts)

    @classmethod
    def from_bitmap(
        cls,
        path: str | Path,
        resolution: float | None = None,
        size: tuple[float, float] | None = None,
        **options: Any,
    ) -> World:
        """A world from a Stage-style bitmap, dark pixels solid (`map_files.bitmap_mask`:
        `resolution` m per pixel or `size` (w, h) m, `origin`, `threshold`, `thin`), with
        `starts` as in `from_map_server`."""
        starts = options.pop("starts", None)
        return cls.from_mask(map_files.bitmap_mask(path, resolution, size, **options), starts)

    def to_map_server(self, path: str | Path, resolution: float = 0.05) -> Path:
        """Write this world as a map_server YAML + PGM (trinary, no unknown) of `resolution`
        m pixels; returns the YAML path. Reading it back gives the same rectangles' raster
        when the solids are aligned to `resolution` and at least `map_files.THIN_WALL` thick.
        """
        if not resolution > 0:
            raise WorldError(f"{self.name}: export resolution must be positive, got {resolution}")
        solid = self.raster(resolution).labels == SOLID
        return map_files.write_map_server_mask(solid, self.bounds[:2], resolution, path)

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
        copy = World(
            self.name, self.bounds, self.rectangles, self.polygons, np.asarray(starts), self.source
        )
        for key in ("wall_rectangles", "segments"):  # the same solids: these still hold
            if key in self.__dict__:
                copy.__dict__[key] = self.__dict__[key]
        copy.__dict__["_solids"] = dict(self.__dict__.get("_solids", {}))
        return copy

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
        decimals = 4
        rects = np.vstack([self.wall_rectangles, self.rectangles])
        segs = rectangle_outline(rects, decimals)
        # The outline is rounded to `decimals`: compare with the bounds rounded the same way
        # (bounds off that grid rounded outward would drop the enclosing walls), then put
        # the walls' inner faces back exactly on the bounds.
        xmin, ymin, xmax, ymax = (float(v) for v in np.round(self.bounds, decimals))
        eps = 1e-6
        # clip to the bounds (a rectangle reaching past them keeps its inside faces), then
        # keep the segments with length left inside
        inside = (
            (np.maximum(segs[:, 0], segs[:, 2]) >= xmin - eps)
            & (np.minimum(segs[:, 0], segs[:, 2]) <= xmax + eps)
            & (np.maximum(segs[:, 1], segs[:, 3]) >= ymin - eps)
            & (np.minimum(segs[:, 1], segs[:, 3]) <= ymax + eps)
        )
        segs = segs[inside].copy()
        segs[:, [0, 2]] = np.clip(segs[:, [0, 2]], xmin, xmax)
        segs[:, [1, 3]] = np.clip(segs[:, [1, 3]], ymin, ymax)
        segs = segs[np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]) > eps]
        for axis, (rounded, exact) in enumerate(
            zip((xmin, ymin, xmax, ymax), self.bounds, strict=True)
        ):
            cols = segs[:, [axis % 2, axis % 2 + 2]]
            cols[np.abs(cols - rounded) <= eps] = exact
            segs[:, [axis % 2, axis % 2 + 2]] = cols
        parts = [segs]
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
            solid |= points_in_polygon(px, py, poly)
        return solid

    def clearance(self, x: float, y: float) -> float:
        """Distance (m) from (x, y) to the nearest solid boundary; <= 0 inside a solid."""
        s = self.segments
        d = s[:, 2:] - s[:, :2]
        t = np.clip(((x - s[:, 0]) * d[:, 0] + (y - s[:, 1]) * d[:, 1]) / (d**2).sum(1), 0, 1)
        dist = float(np.min(np.hypot(s[:, 0] + t * d[:, 0] - x, s[:, 1] + t * d[:, 1] - y)))
        return -dist if bool(self.solid_at(x, y)) else dist

    def check_starts(self, poses: Any, what: str = "starts") -> np.ndarray:
        """Validate start poses (S, 3) of S robots: each keeps `POSE_CLEARANCE` (m) from
        anything solid (the robot's footprint fits) and `POSE_SEPARATION` (m) from the
        others. The one check for world-file starts and ``reset(options={"start_poses"})``.
        Returns the poses as a float array; raises WorldError naming `what[i]` otherwise."""
        arr = as_array(poses, (3,), what, self.source, MAX_STARTS)
        out = (
            np.stack(
                [self.check_pose(p, POSE_CLEARANCE, f"{what}[{i}]") for i, p in enumerate(arr)]
            )
            if len(arr)
            else np.zeros((0, 3))
        )
        for i in range(len(out)):
            for j in range(i):
                gap = math.hypot(out[i, 0] - out[j, 0], out[i, 1] - out[j, 1])
                if gap < POSE_SEPARATION:
                    raise WorldError(
                        f"{self.name}: {what}[{i}] and {what}[{j}] overlap ({gap:.3f} m apart, "
                        f"needs {POSE_SEPARATION:.3f} m)"
                    )
        return out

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
        try:
            res = float(resolution)
        except (TypeError, ValueError):
            raise WorldError(f"{self.name}: raster resolution must be a number") from None
        if not (math.isfinite(res) and res > 0):
            raise WorldError(f"{self.name}: raster resolution must be positive, got {resolution}")
        w, h = self.size
        cells = math.ceil(w / res) * math.ceil(h / res)
        if cells > MAX_RASTER_CELLS:
            raise WorldError(
                f"{self.name}: a {res:g} m raster of {w:g} x {h:g} m has {cells} cells, over "
                f"the limit of {MAX_RASTER_CELLS}"
            )
        cache = self.__dict__.setdefault("_rasters", {})
        if resolution not in cache:
            cache[resolution] = self._make_raster(resolution)
        return cache[resolution]

    def _solid_cells(self, res: float) -> np.ndarray:
        """bool [iy, ix] of a `res` m raster: the cells whose centre is solid or outside
        the bounds (`solid_at` of the centres, the rectangles painted by index ranges)."""
        xmin, ymin, xmax, ymax = self.bounds
        nx, ny = math.ceil((xmax - xmin) / res - 1e-9), math.ceil((ymax - ymin) / res - 1e-9)
        cx = xmin + (np.arange(nx) + 0.5) * res
        cy = ymin + (np.arange(ny) + 0.5) * res
        # the bounds' test of `solid_at`, split into rows and columns
        solid = ((cy <= ymin) | (cy >= ymax))[:, None] | ((cx <= xmin) | (cx >= xmax))
        if self.polygons:
            gx, gy = np.meshgrid(cx, cy)
            for poly in self.polygons:
                solid |= points_in_polygon(gx, gy, poly)
        # Rectangles painted by index ranges: the cells whose centres lie strictly inside.
        r = self.rectangles
        ix0, ix1 = np.searchsorted(cx, r[:, 0], "right"), np.searchsorted(cx, r[:, 2], "left")
        iy0, iy1 = np.searchsorted(cy, r[:, 1], "right"), np.searchsorted(cy, r[:, 3], "left")
        for a, b, c, d in zip(ix0, ix1, iy0, iy1, strict=True):
            solid[c:d, a:b] = True
        return solid

    def _free_components(self, res: float) -> tuple[np.ndarray, np.ndarray, int]:
        """`_solid_cells(res)`, the 4-connected components of the other cells and their
        count. A world without starts keeps them for its `with_starts` copies (they do not
        depend on the starts: the constructors find starts on a startless world, then copy
        it with them); a world with starts takes its copy's share and keeps none."""
        cache = self.__dict__.setdefault("_solids", {})
        found = cache.pop(res, None)
        if found is None:
            solid = self._solid_cells(res)
            components, count = ndimage.label(~solid)
            found = (solid, components, int(count))
        if not len(self.starts):
            cache[res] = found
        return found

    def _make_raster(self, res: float) -> GroundTruth:
        if res <= 0:
            raise WorldError(f"{self.name}: raster resolution must be positive, got {res}")
        xmin, ymin = self.bounds[:2]
        solid, components, count = self._free_components(res)
        ny, nx = solid.shape
        labels = np.where(solid, SOLID, UNREACHABLE).astype(np.uint8)
        if count:
            reach = np.zeros(count + 1, dtype=bool)  # per component: reachable
            if len(self.starts):
                for x, y, _ in self.starts:
                    ix = min(max(int((x - xmin) / res), 0), nx - 1)
                    iy = min(max(int((y - ymin) / res), 0), ny - 1)
                    reach[components[iy, ix]] = True
                reach[0] = False
            else:
                sizes = np.bincount(components.ravel())
                sizes[0] = 0
                reach[int(np.argmax(sizes))] = True
            labels[reach[components]] = FREE
        return GroundTruth(labels=labels, origin=(xmin, ymin), resolution=res)

    def mixed_cells(self, resolution: float = 0.1, samples: int = 4) -> np.ndarray:
        """bool [iy, ix] aligned with `raster(resolution)`: SOLID cells (solid centre) that
        also hold free space, found on a raster `samples` times finer (cached)."""
        cache = self.__dict__.setdefault("_mixed", {})
        key = (resolution, samples)
        if key not in cache:
            coarse = self.raster(resolution).labels
            ny, nx = coarse.shape
            fine = ~self._solid_cells(resolution / samples)
            padded = np.zeros((ny * samples, nx * samples), bool)
            h, w = min(fine.shape[0], ny * samples), min(fine.shape[1], nx * samples)
            padded[:h, :w] = fine[:h, :w]
            # any fine cell of each coarse one: over its rows, then over its columns (strided
            # slices: NumPy reduces a short last axis slowly)
            rows = padded.reshape(ny, samples, nx * samples).any(axis=1)
            holds_free = rows[:, 0::samples].copy()
            for j in range(1, samples):
                holds_free |= rows[:, j::samples]
            cache[key] = (coarse == SOLID) & holds_free
        return cache[key]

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
        truth = self.raster(0.1)
        cache = self.__dict__.setdefault("_pose_cells", {})
        if clearance not in cache:  # the cells where a pose may lie, per clearance
            free = truth.labels == FREE
            dist = cell_distance(free) * truth.resolution - truth.resolution / 2
            cache[clearance] = np.nonzero(dist >= clearance + BODY_RADIUS)
        iy, ix = cache[clearance]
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


@lru_cache(maxsize=128)
def _generated(family: str, seed: int, params: tuple) -> World:
    """`World.generate`'s cache: the World of `family`, `seed` and `params` (a key)."""
    try:
        return World.from_layout(layouts.FAMILIES[family](seed, **dict(params)))
    except TypeError as exc:
        raise WorldError(f"generator {family!r}: {exc}") from None
