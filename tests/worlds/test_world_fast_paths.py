"""The fast world builders equal the plain computations they replaced, bit for bit: the
obstacles generator's array placement (the one-try-at-a-time loop) and the rasters' cached
solid cells (a mesh of cell centres through `World.solid_at`, `np.isin` for reachability).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from cogmap_env.worlds import layouts, starts
from cogmap_env.worlds.catalog import load_world
from cogmap_env.worlds.generators import generate
from cogmap_env.worlds.world import FREE, SOLID, UNREACHABLE, World


def reference_obstacles(
    seed: int,
    size: tuple[float, float] = (12.0, 10.0),
    density: float = 0.15,
    gap: float = 1.0,
    max_side: float = 2.0,
) -> list[list[float]]:
    """The obstacles' rectangles (m) placed one try at a time (the original generator)."""
    snap = layouts._snap
    w, h = layouts._check_size(size, 3.0)
    rng = np.random.default_rng([seed, 0])
    rects: list[list[float]] = []
    covered, target = 0.0, density * w * h
    for _ in range(layouts.OBSTACLE_TRIES):
        if covered >= target:
            break
        rw, rh = (snap(v) for v in rng.uniform(0.3, max_side, size=2))
        if w - 2 * gap <= rw or h - 2 * gap <= rh:
            continue
        x0, y0 = snap(rng.uniform(gap, w - gap - rw)), snap(rng.uniform(gap, h - gap - rh))
        if min(x0, y0) < gap - 1e-6 or x0 + rw > w - gap + 1e-6 or y0 + rh > h - gap + 1e-6:
            continue
        if any(
            x0 - gap < r[2] and r[0] < x0 + rw + gap and y0 - gap < r[3] and r[1] < y0 + rh + gap
            for r in rects
        ):
            continue
        rects.append([x0, y0, snap(x0 + rw), snap(y0 + rh)])
        covered += rw * rh
    return rects


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"density": 0.5},
        {"density": 0.0},
        {"size": (3.0, 3.0)},  # no try fits: every try draws 2 numbers
        {"size": (4.0, 4.0), "density": 0.5},  # some tries fit, some do not
        {"size": (5.0, 30.0), "density": 0.3, "gap": 0.9, "max_side": 3.7},
        {"size": (40.0, 40.0), "density": 0.4, "max_side": 5.0},
    ],
)
def test_obstacles_equal_the_one_try_at_a_time_loop(params: dict) -> None:
    for seed in range(25):
        fast = layouts.obstacles(seed, **params).rectangles
        assert fast == reference_obstacles(seed, **params)
        assert all(type(v) is float for r in fast for v in r)


def test_snap_array_is_snap() -> None:
    v = np.random.default_rng(0).uniform(-50.0, 50.0, 20_000)
    v[:6] = [0.05, 0.15, 0.25, -0.05, -0.04, 0.0]  # halves (to even) and signed zeros
    expected = [layouts._snap(float(x)) for x in v]
    got = layouts._snap_array(v)
    assert got.tolist() == expected
    assert not np.signbit(got[got == 0.0]).any()


def reference_raster(world: World, res: float) -> np.ndarray:
    """Ground-truth labels of `world` at `res` m as first written (mesh + isin)."""
    xmin, ymin, xmax, ymax = world.bounds
    nx, ny = math.ceil((xmax - xmin) / res - 1e-9), math.ceil((ymax - ymin) / res - 1e-9)
    cx = xmin + (np.arange(nx) + 0.5) * res
    cy = ymin + (np.arange(ny) + 0.5) * res
    gx, gy = np.meshgrid(cx, cy)
    solid = World(world.name, world.bounds, polygons=world.polygons).solid_at(gx, gy)
    r = world.rectangles
    ix0, ix1 = np.searchsorted(cx, r[:, 0], "right"), np.searchsorted(cx, r[:, 2], "left")
    iy0, iy1 = np.searchsorted(cy, r[:, 1], "right"), np.searchsorted(cy, r[:, 3], "left")
    for a, b, c, d in zip(ix0, ix1, iy0, iy1, strict=True):
        solid[c:d, a:b] = True
    labels = np.where(solid, SOLID, UNREACHABLE).astype(np.uint8)
    components, count = ndimage.label(~solid)
    if count:
        if len(world.starts):
            keep = set()
            for x, y, _ in world.starts:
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
    return labels


def polygon_world() -> World:
    """Polygons, rectangles past the bounds, a start in a closed-off pocket."""
    return World.from_dict(
        {
            "bounds": [0.0, 0.0, 7.05, 5.0],
            "rectangles": [[3.0, -1.0, 3.2, 6.0], [5.0, 1.0, 5.6, 1.6]],
            "polygons": [
                [[1.0, 1.0], [2.2, 1.1], [1.6, 2.4]],
                [[4.0, 3.0], [4.8, 3.0], [4.4, 4.2]],
            ],
            "starts": [[0.5, 0.5, 0.0], [6.0, 4.0, 1.0]],
        }
    )


@pytest.mark.parametrize("res", [0.1, 0.025, 0.07])
def test_rasters_equal_the_mesh_computation(res: float) -> None:
    worlds = [polygon_world(), load_world("paper_two_robots")]
    worlds += [generate(f, seed) for f in ("rooms", "obstacles", "maze") for seed in (0, 5)]
    for world in worlds:
        bare = World(world.name, world.bounds, world.rectangles, world.polygons)
        for w in (world, bare, bare.with_starts(world.starts)):
            np.testing.assert_array_equal(w.raster(res).labels, reference_raster(w, res))
            # only a startless world keeps its solid cells (for its copies with starts)
            assert bool(w.__dict__.get("_solids")) == (len(w.starts) == 0)


def test_mixed_cells_and_starts_copies() -> None:
    world = polygon_world()
    coarse = reference_raster(world, 0.1)
    fine = reference_raster(world, 0.025) != SOLID
    ny, nx = coarse.shape
    padded = np.zeros((ny * 4, nx * 4), bool)
    h, w = min(fine.shape[0], ny * 4), min(fine.shape[1], nx * 4)
    padded[:h, :w] = fine[:h, :w]
    expected = (coarse == SOLID) & padded.reshape(ny, 4, nx, 4).any(axis=(1, 3))
    np.testing.assert_array_equal(world.mixed_cells(0.1), expected)
    # a copy with other starts shares the geometry, not the reachability
    moved = world.with_starts(world.starts[:1])
    assert moved.segments is world.segments
    np.testing.assert_array_equal(moved.raster(0.1).labels, reference_raster(moved, 0.1))
    assert (moved.raster(0.1).labels == FREE).sum() < (world.raster(0.1).labels == FREE).sum()


def test_sampled_poses_cache_keeps_the_draws() -> None:
    world = generate("rooms", seed=2)
    fresh = World(world.name, world.bounds, world.rectangles, starts=world.starts)
    for seed in range(3):
        a = world.sample_poses(3, np.random.default_rng(seed), clearance=0.3)
        b = World(world.name, world.bounds, world.rectangles, starts=world.starts).sample_poses(
            3, np.random.default_rng(seed), clearance=0.3
        )
        np.testing.assert_array_equal(a, b)
    c = fresh.sample_poses(2, np.random.default_rng(0), clearance=0.2)
    d = fresh.sample_poses(2, np.random.default_rng(0), clearance=0.2)
    np.testing.assert_array_equal(c, d)


def test_cell_distance_is_scipys_transform() -> None:
    rng = np.random.default_rng(0)
    masks = [np.ones((3, 4), bool), np.zeros((2, 2), bool), np.ones((1, 1), bool)]
    for _ in range(400):
        ny, nx = rng.integers(1, 40, 2)
        masks.append(rng.random((ny, nx)) < rng.choice([0.5, 0.9, 0.99, 0.999]))
    for family in ("rooms", "obstacles", "maze"):
        labels = generate(family, 1).raster(0.1).labels
        masks += [np.pad(labels != SOLID, 1), labels == FREE, (labels == FREE)[::2, 1::3]]
    for mask in masks:
        expected = ndimage.distance_transform_edt(mask)
        np.testing.assert_array_equal(starts.cell_distance(mask), expected)
