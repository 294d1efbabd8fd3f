"""Generated worlds: deterministic, rectilinear, connected, starts with clearance."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from cogmap_env.robot import BODY_RADIUS
from cogmap_env.worlds.catalog import load_world
from cogmap_env.worlds.generators import generate
from cogmap_env.worlds.starts import N_STARTS
from cogmap_env.worlds.world import FREE, SOLID, START_CLEARANCE, UNREACHABLE, World, WorldError


def assert_connected_with_starts(world: World) -> None:
    """Every free cell reachable, one drivable region, every start clear of solids."""
    truth = world.raster(0.1)
    assert not np.any(truth.labels == UNREACHABLE)
    assert np.any(truth.labels == FREE)
    dist = ndimage.distance_transform_edt(truth.labels != SOLID) * 0.1 - 0.05
    _, regions = ndimage.label(dist >= BODY_RADIUS)
    assert regions == 1, f"{world.name}: robot-drivable space splits into {regions} regions"
    assert world.starts.shape == (N_STARTS, 3)
    for pose in world.starts:
        world.check_pose(pose, clearance=START_CLEARANCE + BODY_RADIUS)
    r = world.rectangles
    assert np.all(r[:, 2] - r[:, 0] >= 0.05) and np.all(r[:, 3] - r[:, 1] >= 0.05)
    assert world.polygons == ()  # rectilinear


@pytest.mark.parametrize("family", ["rooms", "obstacles", "maze"])
def test_seed_determinism_and_names(family):
    a = generate(family, seed=3)
    b = World.generate(family, seed=3)
    c = load_world(f"generated:{family}", seed=3)
    fresh = generate(family, seed=3, size=(14.0, 11.0))
    again = generate(family, seed=3, size=(14.0, 11.0))
    for other in (b, c):
        np.testing.assert_array_equal(a.rectangles, other.rectangles)
        np.testing.assert_array_equal(a.starts, other.starts)
    np.testing.assert_array_equal(fresh.rectangles, again.rectangles)
    assert fresh.size == (14.0, 11.0)
    d = generate(family, seed=4)
    assert not np.array_equal(a.rectangles, d.rectangles)
    assert_connected_with_starts(a)


def test_families_have_their_features():
    rooms = generate("rooms", seed=1, size=(24.0, 16.0))
    assert len(rooms.rectangles) >= 10
    maze = generate("maze", seed=1, size=(12.0, 12.0), corridor=1.0)
    free = maze.raster(0.1).labels == FREE
    # corridors of at least 1.0 m: eroding by 0.45 m keeps the maze connected
    _, parts = ndimage.label(ndimage.binary_erosion(free, iterations=4))
    assert parts == 1
    empty = generate("obstacles", seed=1, density=0.0)
    assert len(empty.rectangles) == 0
    dense = generate("obstacles", seed=1, density=0.3)
    covered = np.sum((dense.rectangles[:, 2:] - dense.rectangles[:, :2]).prod(axis=1))
    assert covered > 0.1 * 120


@pytest.mark.parametrize(
    "family, params",
    [
        ("rooms", {"size": (3.0, 10.0)}),
        ("rooms", {"door": 0.8}),
        ("rooms", {"density": 1.5}),
        ("obstacles", {"gap": 0.5}),
        ("obstacles", {"density": 0.9}),
        ("maze", {"corridor": 0.9}),
        ("maze", {"size": (3.0, 3.0)}),
        ("maze", {"size": "big"}),
        ("maze", {"walls": 3}),
        ("castle", {}),
    ],
)
def test_bad_parameters_raise(family, params):
    with pytest.raises(WorldError):
        generate(family, seed=0, **params)


_SETTINGS = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_SETTINGS
@given(
    seed=st.integers(0, 10_000),
    w=st.floats(5.0, 30.0),
    h=st.floats(5.0, 25.0),
    density=st.floats(0.0, 1.0),
    door=st.floats(0.9, 1.5),
)
def test_rooms_always_connected(seed, w, h, density, door):
    assert_connected_with_starts(generate("rooms", seed, size=(w, h), density=density, door=door))


@_SETTINGS
@given(
    seed=st.integers(0, 10_000),
    w=st.floats(3.0, 20.0),
    h=st.floats(3.0, 20.0),
    density=st.floats(0.0, 0.5),
    gap=st.floats(0.9, 1.5),
)
def test_obstacles_always_connected(seed, w, h, density, gap):
    world = generate("obstacles", seed, size=(w, h), density=density, gap=gap)
    assert_connected_with_starts(world)


@_SETTINGS
@given(
    seed=st.integers(0, 10_000),
    corridor=st.floats(1.0, 2.0),
    extra=st.tuples(st.floats(0.0, 12.0), st.floats(0.0, 12.0)),
    density=st.floats(0.0, 1.0),
)
def test_mazes_always_connected(seed, corridor, extra, density):
    side = max(3.0, 2 * (corridor + 0.3) + 0.1)
    size = (side + extra[0], side + extra[1])
    world = generate("maze", seed, size=size, corridor=corridor, density=density)
    assert_connected_with_starts(world)
