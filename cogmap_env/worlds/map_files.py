"""Image map files as plain data: ROS map_server (PGM/PNG + YAML) and Stage-style bitmaps
read into solid masks, and masks written back as map_server maps. `World.from_map_server`,
`World.from_bitmap` and `World.to_map_server` build on these (`cogmap_env.worlds.map_server`
holds their function forms).

An image map is turned into a solid mask [iy, ix] (row 0 at the bottom, y up), thin walls
are thickened (`thicken`), and `World.from_mask` merges the solid pixels greedily into a
small set of axis-aligned rectangles (`merge_rectangles`), never one body per pixel. The
world's bounds are the image extent; default start poses are found in the largest free
region (`cogmap_env.worlds.starts.find_starts`).

map_server semantics (trinary and scale): p = (255 - v) / 255 (or v / 255 with negate),
occupied if p > occupied_thresh, free if p < free_thresh, otherwise unknown; raw mode reads
v as the occupancy in percent (0..100, anything else unknown). Unknown is solid. Colour
images are averaged to grey first; transparent pixels are unknown (map_server does the same
in trinary mode).

Origin yaw: multiples of 90 degrees rotate the map exactly; any other yaw is ignored with a
warning (the world stays in the image frame), as many ROS nodes do.
"""

from __future__ import annotations

import io
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError
from scipy import ndimage

from cogmap_env import safe_io
from cogmap_env.worlds.limits import MAX_WORLD_SIDE, WorldError

#: Solid structures thinner than this (m) are thickened, so that no wall can vanish between
#: the 0.1 m ground-truth raster's cell centres and nothing tunnels through it.
THIN_WALL = 0.1
#: Values that `to_map_server` writes (map_saver's convention).
FREE_VALUE, OCCUPIED_VALUE = 254, 0
#: Free pockets smaller than this (m^2) are filled: a robot (radius ~0.27 m) cannot fit.
POCKET_AREA = 0.25
#: Merged rectangles grow right and up by this (m) so that touching ones overlap: no raster
#: cell centre falls into the crack between two of them. A centre exactly on a face then
#: counts as solid on right and top faces and free on left and bottom ones (unbiased).
OVERLAP = 1e-6
#: Most pixels of an image map (4096 x 4096); checked from the header, before decoding.
MAX_IMAGE_PIXELS = 4096 * 4096
#: Finest image map resolution (m per pixel): finer pixels make thickening cost explode.
MIN_MAP_RESOLUTION = 0.005
#: Largest `thin` (m) a map loader thickens to.
MAX_THIN = 1.0


# ---------------------------------------------------------------------- mask -> rectangles
@numba.njit(cache=True)
def _merge_kernel(solid: np.ndarray) -> np.ndarray:
    h, w = solid.shape
    used = np.zeros((h, w), dtype=np.bool_)
    out = np.empty((64, 4), dtype=np.int64)
    n = 0
    for iy in range(h):
        ix = 0
        while ix < w:
            if not solid[iy, ix] or used[iy, ix]:
                ix += 1
                continue
            x1 = ix
            while x1 < w and solid[iy, x1] and not used[iy, x1]:
                x1 += 1
            y1 = iy + 1
            while y1 < h:
                ok = True
                for k in range(ix, x1):
                    if not solid[y1, k] or used[y1, k]:
                        ok = False
                        break
                if not ok:
                    break
                y1 += 1
            used[iy:y1, ix:x1] = True
            if n == out.shape[0]:
                grown = np.empty((2 * n, 4), dtype=np.int64)
                grown[:n] = out
                out = grown
            out[n, 0], out[n, 1], out[n, 2], out[n, 3] = ix, iy, x1, y1
            n += 1
            ix = x1
    return out[:n]


def merge_rectangles(solid: np.ndarray) -> np.ndarray:
    """Greedy cover of a boolean mask [iy, ix] by disjoint maximal rectangles.

    Scans rows bottom-up; each uncovered solid pixel starts a rectangle that takes the
    longest run to the right, then grows upward while the whole run stays solid. Returns
    (K, 4) int pixel rectangles ix0, iy0, ix1, iy1 (end-exclusive) whose union is the mask.
    """
    return _merge_kernel(np.ascontiguousarray(solid, dtype=np.bool_))


def thicken(
    solid: np.ndarray, resolution: float | tuple[float, float], thin: float = THIN_WALL
) -> np.ndarray:
    """Thicken the parts of a solid mask [iy, ix] thinner than `thin` metres.

    A solid pixel is thin when no k x k all-solid square holds it (k pixels >= `thin`).
    Every `thin` x `thin` m lattice cell (anchored at the mask's lower-left corner) whose
    pixels' centres include a thin pixel becomes solid, so a 1-pixel wall grows to at least
    `thin` m, on one side only, and always covers whole cells of a `thin` m raster.
    Thick parts stay as they are. `resolution` is the pixel size (m), or (rx, ry).
    """
    rx, ry = resolution if isinstance(resolution, tuple) else (resolution, resolution)
    kx, ky = math.ceil(thin / rx - 1e-9), math.ceil(thin / ry - 1e-9)
    if kx <= 1 and ky <= 1:
        return solid.copy()
    square = np.ones((max(ky, 1), max(kx, 1)), bool)
    thick = ndimage.binary_opening(solid, structure=square, border_value=1)
    iy, ix = np.nonzero(solid & ~thick)
    cell_x = ((np.arange(solid.shape[1]) + 0.5) * rx / thin).astype(np.int64)
    cell_y = ((np.arange(solid.shape[0]) + 0.5) * ry / thin).astype(np.int64)
    cells = np.zeros((cell_y[-1] + 1, cell_x[-1] + 1), dtype=bool)
    cells[cell_y[iy], cell_x[ix]] = True
    return solid | cells[cell_y[:, None], cell_x[None, :]]


def fill_pockets(solid: np.ndarray, pixel_area: float, area: float = POCKET_AREA) -> np.ndarray:
    """Make solid the free regions (4-connected) smaller than `area` m^2: no robot fits."""
    labels, _ = ndimage.label(~solid)
    sizes = np.bincount(labels.ravel()) * pixel_area
    sizes[0] = np.inf
    return solid | (sizes[labels] < area)


@dataclass(frozen=True)
class SolidMask:
    """An image map as plain data: `solid` bool [iy, ix] (row 0 at the bottom, y up),
    `origin` (x, y) of its lower-left corner and `resolution` (rx, ry) pixel size, in m;
    `name` and `source` (the file) for the World and its error messages."""

    solid: np.ndarray
    origin: tuple[float, float]
    resolution: tuple[float, float]
    name: str
    source: str


# ---------------------------------------------------------------------- images
def _read_grey(
    path: Path, what: str, resolution: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Grey values (float32, 0..255) [row, col] of an image, row 0 at the top, and its alpha.

    `what` names the image in error messages (e.g. "map.yaml: map image"). The file must be
    a regular file of at most `safe_io.MAX_IMAGE_FILE_BYTES`; an image of more than
    `MAX_IMAGE_PIXELS`, or one whose extent at `resolution` (m per pixel, x and y) is
    outside 1 m .. MAX_WORLD_SIDE, is refused from its header, before decoding.
    """
    data = safe_io.read_limited(path, safe_io.MAX_IMAGE_FILE_BYTES, WorldError, what)
    try:
        with Image.open(io.BytesIO(data)) as img:
            nx, ny = img.size
            if nx * ny > MAX_IMAGE_PIXELS:
                raise WorldError(
                    f"{what} {path} is {nx} x {ny} pixels, over the limit of "
                    f"{MAX_IMAGE_PIXELS} pixels"
                )
            if nx * ny == 0:
                raise WorldError(f"{what} {path} is empty")
            if resolution is not None:
                w, h = nx * resolution[0], ny * resolution[1]
                if max(w, h) > MAX_WORLD_SIDE:
                    raise WorldError(
                        f"{what} {path}: {nx} x {ny} pixels at {resolution[0]:g} m is "
                        f"{w:g} x {h:g} m, over the limit of {MAX_WORLD_SIDE:g} m a side"
                    )
                if min(w, h) < 1.0:
                    raise WorldError(
                        f"{what} {path}: {nx} x {ny} pixels at {resolution[0]:g} m is "
                        f"{w:g} x {h:g} m; a world spans at least 1 m each way"
                    )
            with warnings.catch_warnings():
                warnings.simplefilter("error", Image.DecompressionBombWarning)
                img.load()
            alpha = np.asarray(img.getchannel("A"), dtype=np.float32) if "A" in img.mode else None
            if img.mode in {"L", "LA", "1"}:
                grey = np.asarray(img.convert("L"), dtype=np.float32)
            elif img.mode in {"P", "PA", "RGB", "RGBA"}:
                rgb = np.asarray(img.convert("RGB"))  # uint8: 3 bytes a pixel
                grey = rgb.sum(axis=2, dtype=np.float32) / np.float32(3.0)
            else:
                grey = np.asarray(img.convert("F"), dtype=np.float32)
                if img.mode.startswith("I;16") or img.mode == "I":
                    grey = grey / np.float32(257.0)
    except (
        OSError,
        UnidentifiedImageError,
        SyntaxError,
        ValueError,
        TypeError,
        EOFError,
        Image.DecompressionBombError,
        Image.DecompressionBombWarning,
    ) as exc:
        if isinstance(exc, WorldError):
            raise
        raise WorldError(f"{what} {path}: cannot read: {exc}") from None
    if grey.ndim != 2 or grey.size == 0:
        raise WorldError(f"{what} {path} is empty")
    return grey, alpha


def _number(data: dict, key: str, source: str, default: float | None = None) -> float:
    if key not in data:
        if default is None:
            raise WorldError(f"{source}: missing field '{key}'")
        return default
    try:
        if isinstance(data[key], bool):
            raise TypeError
        value = float(data[key])  # a string too: YAML 1.1 reads 1e-9 as one
    except (TypeError, ValueError, OverflowError):
        raise WorldError(f"{source}: '{key}' must be a number, got {data[key]!r}") from None
    if not math.isfinite(value):
        raise WorldError(f"{source}: '{key}' must be finite, got {value}")
    return value


def _check_thin(thin: Any, source: str) -> None:
    if isinstance(thin, bool) or not isinstance(thin, int | float | np.number):
        raise WorldError(f"{source}: thin must be a number of metres, got {thin!r}")
    if not 0.0 <= thin <= MAX_THIN:
        raise WorldError(f"{source}: thin must be in [0, {MAX_THIN}] m, got {thin}")


def _rotate_quarter_turns(
    solid: np.ndarray, origin: tuple[float, float], res: float, yaw: float, source: str
) -> tuple[np.ndarray, tuple[float, float]]:
    """Rotate a y-up mask by `yaw` about the lower-left corner `origin` (quarter turns only)."""
    turns = yaw / (math.pi / 2)
    k = round(turns) % 4
    if abs(turns - round(turns)) > 1e-6:
        warnings.warn(
            f"{source}: origin yaw {yaw} rad is not a multiple of 90 degrees; ignored",
            stacklevel=4,
        )
        return solid, origin
    ny, nx = solid.shape
    ox, oy = origin
    # Counter-clockwise by k quarter turns in a y-up array is np.rot90 with -k.
    rotated = np.rot90(solid, -k)
    w, h = nx * res, ny * res
    corner = {0: (ox, oy), 1: (ox - h, oy), 2: (ox - w, oy - h), 3: (ox, oy - w)}[k]
    return np.ascontiguousarray(rotated), corner


def map_server_mask(
    yaml_path: str | Path, thin: float = THIN_WALL, name: str | None = None
) -> SolidMask:
    """The solid mask of a ROS map_server YAML and its image (see the module docstring).

    Unknown pixels are solid; structures thinner than `thin` m are thickened (0 disables).
    """
    path = Path(yaml_path)
    source = str(path)
    _check_thin(thin, source)
    raw = safe_io.read_limited(path, safe_io.MAX_MAP_YAML_BYTES, WorldError, "map YAML")
    text = safe_io.decode_text(raw, WorldError, f"map YAML {source}")
    data = safe_io.parse_document(text, False, WorldError, f"map YAML {source}")
    if not isinstance(data, dict):
        raise WorldError(f"{source}: a map YAML must be a mapping, got {type(data).__name__}")
    if not isinstance(data.get("image"), str) or not data["image"]:
        raise WorldError(f"{source}: missing field 'image' (the image file name)")
    res = _number(data, "resolution", source)
    if res < MIN_MAP_RESOLUTION:
        raise WorldError(
            f"{source}: 'resolution' must be positive and at least "
            f"{MIN_MAP_RESOLUTION} m per pixel "
            f"(the limit), got {res}"
        )
    origin = data.get("origin", [0.0, 0.0, 0.0])
    try:
        if not isinstance(origin, list | tuple) or not 2 <= len(origin) <= 3:
            raise TypeError
        ox, oy, yaw = (float(v) for v in (list(origin) + [0.0])[:3])
    except (TypeError, ValueError, OverflowError):
        raise WorldError(f"{source}: 'origin' must be [x, y, yaw], got {origin!r}") from None
    if not all(math.isfinite(v) for v in (ox, oy, yaw)):
        raise WorldError(f"{source}: 'origin' must be finite, got {origin!r}")
    negate_value = data.get("negate", 0)
    if isinstance(negate_value, bool) or negate_value in (0, 1):
        negate = bool(negate_value)
    else:
        raise WorldError(f"{source}: 'negate' must be 0 or 1, got {negate_value!r}")
    occ_t = _number(data, "occupied_thresh", source, 0.65)
    free_t = _number(data, "free_thresh", source, 0.196)
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise WorldError(
            f"{source}: need 0 <= free_thresh <= occupied_thresh <= 1, got {free_t}, {occ_t}"
        )
    mode = data.get("mode", "trinary")
    if not isinstance(mode, str) or mode not in {"trinary", "scale", "raw"}:
        raise WorldError(f"{source}: 'mode' must be trinary, scale or raw, got {mode!r}")

    image = Path(data["image"])
    image = image if image.is_absolute() else path.parent / image
    grey, alpha = _read_grey(image, f"{source}: map image", (res, res))
    if mode == "raw":
        free = grey < free_t * 100.0
        known = grey <= 100.0
    else:
        p = grey / 255.0 if negate else (255.0 - grey) / 255.0
        free = p < free_t
        known = free | (p > occ_t)
        if alpha is not None:
            known &= alpha > 0
            free &= alpha > 0
    solid, corner = _rotate_quarter_turns(np.flipud(~(free & known)), (ox, oy), res, yaw, source)
    if thin > 0:
        solid = thicken(solid, res, thin)
    solid = fill_pockets(solid, res * res)
    return SolidMask(solid, corner, (res, res), name or path.stem, source)


def bitmap_mask(
    image_path: str | Path,
    resolution: float | None = None,
    size: tuple[float, float] | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
    threshold: float = 128.0,
    thin: float = THIN_WALL,
) -> SolidMask:
    """The solid mask of a Stage-style bitmap: pixels darker than `threshold` (0..255).

    Give either `resolution` (m per pixel) or `size` (width, height) in metres of the whole
    image; `origin` is the world position of the image's lower-left corner. Transparent
    pixels are free. Thin walls are thickened as in `read_map_server`.
    """
    path = Path(image_path)
    source = str(path)
    if (resolution is None) == (size is None):
        raise WorldError(f"{source}: give exactly one of resolution or size")
    _check_thin(thin, source)
    threshold = _number({"threshold": threshold}, "threshold", source)
    try:
        ox, oy = (float(v) for v in origin)
    except (TypeError, ValueError, OverflowError):
        raise WorldError(f"{source}: origin must be (x, y) in metres, got {origin!r}") from None
    if not (math.isfinite(ox) and math.isfinite(oy)):
        raise WorldError(f"{source}: origin must be finite, got {origin!r}")
    if size is not None:
        try:
            w, h = (float(v) for v in size)
        except (TypeError, ValueError, OverflowError):
            raise WorldError(f"{source}: size must be (width, height) in metres") from None
        if not (w > 0 and h > 0 and math.isfinite(w) and math.isfinite(h)):
            raise WorldError(f"{source}: size must be positive, got {size}")
        if max(w, h) > MAX_WORLD_SIDE:
            raise WorldError(
                f"{source}: size {w:g} x {h:g} m is over the limit of {MAX_WORLD_SIDE:g} m a side"
            )
        grey, alpha = _read_grey(path, "bitmap")
        ny, nx = grey.shape
        rx, ry = w / nx, h / ny
        if min(rx, ry) < MIN_MAP_RESOLUTION:
            raise WorldError(
                f"{source}: size {w:g} x {h:g} m over {nx} x {ny} pixels gives "
                f"{min(rx, ry):g} m pixels, finer than the limit of {MIN_MAP_RESOLUTION} m"
            )
    else:
        resolution = _number({"resolution": resolution}, "resolution", source)
        if resolution < MIN_MAP_RESOLUTION:
            raise WorldError(
                f"{source}: resolution must be positive and at least "
                f"{MIN_MAP_RESOLUTION} m per pixel "
                f"(the limit), got {resolution}"
            )
        rx = ry = float(resolution)
        grey, alpha = _read_grey(path, "bitmap", (rx, ry))
    origin = (ox, oy)
    dark = grey < threshold
    if alpha is not None:
        dark &= alpha > 0
    solid = np.flipud(dark)
    if thin > 0:
        solid = thicken(solid, (rx, ry), thin)
    solid = fill_pockets(solid, rx * ry)
    return SolidMask(solid, origin, (rx, ry), path.stem, source)


# ---------------------------------------------------------------------- export
def write_map_server_mask(
    solid: np.ndarray, origin: tuple[float, float], resolution: float, yaml_path: str | Path
) -> Path:
    """Write a solid mask [iy, ix] (row 0 at the bottom) of `resolution` m pixels whose
    lower-left corner is at `origin` (m) as a map_server map: `<stem>.pgm` (trinary, no
    unknown) next to the YAML. Returns the YAML path."""
    path = Path(yaml_path)
    image = path.with_suffix(".pgm")
    pixels = np.where(np.flipud(solid), OCCUPIED_VALUE, FREE_VALUE).astype(np.uint8)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(pixels, mode="L").save(image)
        meta = {
            "image": image.name,
            "mode": "trinary",
            "resolution": float(resolution),
            "origin": [float(origin[0]), float(origin[1]), 0.0],
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
        }
        path.write_text(yaml.safe_dump(meta, sort_keys=False))
    except OSError as exc:
        raise WorldError(f"{path}: cannot write map: {exc.strerror}") from None
    return path
