"""Default start poses of a world: spread over the largest region a robot can drive around in.

Generated worlds (`World.generate`) and image maps (`World.from_mask`) get their default
starts (World.starts; n robots use the first n) from `find_starts`, which World's
constructors call: this module sits below `cogmap_env.worlds.world` and takes any `Geometry`.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numba
import numpy as np
from scipy import ndimage

from cogmap_env.robot import BODY_RADIUS
from cogmap_env.worlds.limits import SOLID, START_CLEARANCE, WorldError


class Geometry(Protocol):
    """What `find_starts` reads of a world (`cogmap_env.worlds.world.World`)."""

    source: str

    def raster(self, resolution: float = 0.1) -> Any:
        """The ground-truth raster (`GroundTruth`: labels, origin, resolution m)."""
        ...

    def clearance(self, x: float, y: float) -> float:
        """Distance (m) from (x, y) to the nearest solid boundary."""
        ...


def wall_distance(free: np.ndarray, res: float) -> np.ndarray:
    """Distance (m) from each cell's centre of a raster [iy, ix] to the nearest cell that is
    not `free` or to the raster's edge (the world's bounds are walls), less half a cell."""
    padded = np.pad(free, 1, constant_values=False)
    return cell_distance(padded)[1:-1, 1:-1] * res - res / 2


def cell_distance(inside: np.ndarray) -> np.ndarray:
    """Euclidean distance (cells) from each cell of a bool raster [iy, ix] to the nearest
    False cell: ``scipy.ndimage.distance_transform_edt(inside)``, bit for bit (both are
    exact: the square root of the same whole number of squared cells), about 3x faster on
    a world's raster. A raster without a False cell goes to SciPy."""
    if inside.size == 0 or inside.all():
        return ndimage.distance_transform_edt(inside)
    return _exact_distance(np.ascontiguousarray(inside, dtype=np.bool_))


@numba.njit(cache=True)
def _exact_distance(inside: np.ndarray) -> np.ndarray:
    """`cell_distance` for a raster holding a False cell: Meijster, Roerdink and Hesselink's
    separable exact transform, in whole numbers until the square root."""
    ny, nx = inside.shape
    far = nx + ny  # farther than any cell: a column without a False cell
    g = np.empty((ny, nx), np.int64)  # distance along the column to its nearest False cell
    for x in range(nx):
        g[0, x] = far if inside[0, x] else 0
    for y in range(1, ny):
        for x in range(nx):
            g[y, x] = 1 + g[y - 1, x] if inside[y, x] else 0
    for y in range(ny - 2, -1, -1):
        for x in range(nx):
            if g[y + 1, x] < g[y, x]:
                g[y, x] = 1 + g[y + 1, x]
    out = np.empty((ny, nx), np.float64)
    s = np.empty(nx, np.int64)  # the lower envelope's parabolas: apexes s, starts t
    t = np.empty(nx, np.int64)
    for y in range(ny):
        gy = g[y]
        q = 0
        s[0] = 0
        t[0] = 0
        for u in range(1, nx):
            while q >= 0 and (t[q] - s[q]) ** 2 + gy[s[q]] ** 2 > (t[q] - u) ** 2 + gy[u] ** 2:
                q -= 1
            if q < 0:
                q = 0
                s[0] = u
            else:
                i = s[q]
                w = 1 + (u * u - i * i + gy[u] ** 2 - gy[i] ** 2) // (2 * (u - i))
                if w < nx:
                    q += 1
                    s[q] = u
                    t[q] = w
        for u in range(nx - 1, -1, -1):
            out[y, u] = np.sqrt(np.float64((u - s[q]) ** 2 + gy[s[q]] ** 2))
            if u == t[q]:
                q -= 1
    return out


#: Number of default starts each generated or loaded world carries.
N_STARTS = 4


def find_starts(
    world: Geometry,
    n: int = N_STARTS,
    clearance: float = START_CLEARANCE,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """n start poses (n, 3) spread over the largest region a robot can drive around in.

    Candidates keep `clearance` (m) between the robot body (radius BODY_RADIUS) and anything
    solid. The first pose is the candidate with the most clearance (or a random one with
    `rng`); each next one is the candidate farthest from those chosen. Headings face the
    longest free ray of 8 directions. Deterministic without `rng`.
    """
    truth = world.raster(0.1)
    res = truth.resolution
    free = truth.labels != SOLID
    dist = wall_distance(free, res)
    drivable, count = ndimage.label(dist >= BODY_RADIUS)
    if count == 0:
        raise WorldError(f"{world.source}: no free space where a robot fits")
    sizes = np.bincount(drivable.ravel())
    sizes[0] = 0
    need = clearance + BODY_RADIUS
    # One cell of margin: the raster's distances may overestimate the exact clearance.
    cand = (drivable == int(np.argmax(sizes))) & (dist >= need + res / 2)
    iy, ix = np.nonzero(cand)
    if len(ix) == 0:
        raise WorldError(f"{world.source}: no place with {clearance} m clearance for a robot")
    xy = np.column_stack([truth.origin[0] + (ix + 0.5) * res, truth.origin[1] + (iy + 0.5) * res])
    ok = np.ones(len(xy), dtype=bool)
    nearest = np.full(len(xy), np.inf)
    first = int(np.argmax(dist[iy, ix])) if rng is None else int(rng.integers(len(xy)))
    poses: list[list[float]] = []
    k = first
    while len(poses) < n:
        if not ok.any():
            raise WorldError(f"{world.source}: cannot place {n} robots with clearance")
        x, y = xy[k]
        ok[k] = False
        if world.clearance(x, y) >= need:
            poses.append([float(x), float(y), _open_heading(free, iy[k], ix[k])])
            nearest = np.minimum(nearest, np.hypot(xy[:, 0] - x, xy[:, 1] - y))
        k = int(np.argmax(np.where(ok, nearest, -1.0)))
    return np.asarray(poses)


def _open_heading(free: np.ndarray, iy: int, ix: int, reach: int = 80) -> float:
    """Heading (rad, multiple of 45 deg) of the longest free ray from cell (ix, iy)."""
    best, heading = -1, 0.0
    for a in range(8):
        dx, dy = round(math.cos(a * math.pi / 4)), round(math.sin(a * math.pi / 4))
        steps = 0
        x, y = ix + dx, iy + dy
        while steps < reach and 0 <= y < free.shape[0] and 0 <= x < free.shape[1] and free[y, x]:
            steps, x, y = steps + 1, x + dx, y + dy
        if steps > best:
            best, heading = steps, math.atan2(dy, dx)
    return heading
