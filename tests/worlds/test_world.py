"""World files and the built-in worlds."""

from __future__ import annotations

import numpy as np
import pytest

import cogmap_env
from cogmap_env.worlds.starts import find_starts
from cogmap_env.worlds.world import FREE, SOLID, UNREACHABLE, World


def test_yaml_world_file_and_round_trip(tmp_path):
    path = tmp_path / "box.yaml"
    path.write_text(
        "name: box\nbounds: [0.0, 0.0, 10.0, 8.0]\nrectangles: [[4.0, 3.0, 6.0, 5.0]]\n"
        "polygons: [[[7, 1], [9, 1], [8, 2.5]]]\nstarts: [[1.0, 4.0, 0.0]]\n"
    )
    world = cogmap_env.World.from_file(path)
    assert world.name == "box" and world.bounds == (0.0, 0.0, 10.0, 8.0)
    assert world.solid_at(5.0, 4.0) and not world.solid_at(3.0, 4.0)
    assert world.solid_at(8.0, 1.5) and not world.solid_at(7.1, 2.4)
    again = cogmap_env.World.from_dict(world.to_dict())
    np.testing.assert_array_equal(again.raster().labels, world.raster().labels)
    env = cogmap_env.parallel_env(world=str(path), n_robots=1)
    obs, _ = env.reset(seed=0)
    assert obs["robot_0"][3] == pytest.approx(3.0 - 0.166, abs=0.05)  # box 3 m ahead


def test_raster_labels_and_reachability():
    world = cogmap_env.World.from_dict(
        {
            "bounds": [0, 0, 6, 4],
            # a closed box inside: its inside is free but unreachable
            "rectangles": [[3, 1, 5, 1.2], [3, 2.8, 5, 3], [3, 1, 3.2, 3], [4.8, 1, 5, 3]],
            "starts": [[1, 1, 0]],
        }
    )
    truth = world.raster(0.1)
    assert truth.labels.shape == (40, 60)
    assert truth.labels[20, 40] == UNREACHABLE
    assert truth.labels[10, 10] == FREE
    assert truth.labels[11, 30] == SOLID
    solid_area = 2 * (2 * 0.2) + 2 * (1.6 * 0.2)
    assert abs(truth.free_area - (24 - solid_area - 1.6 * 1.6)) < 0.3


def test_builtin_worlds():
    assert {"paper_single", "paper_two_robots"} <= set(cogmap_env.world_names())
    for name in ("paper_single", "paper_two_robots"):
        world = cogmap_env.load_world(name)
        assert len(world.starts) >= 1
        assert np.count_nonzero(world.raster().labels == UNREACHABLE) == 0
    assert len(cogmap_env.load_world("paper_two_robots").starts) == 2


def test_sampled_starts_are_seeded_and_clear():
    env = cogmap_env.parallel_env(world="paper_two_robots", n_robots=4, random_starts=True)
    env.reset(seed=11)
    a = env.robot_poses()
    env.reset(seed=11)
    np.testing.assert_array_equal(a, env.robot_poses())
    env.reset(seed=12)
    assert not np.allclose(a, env.robot_poses())
    for x, y, _ in a:
        assert env.world.clearance(x, y) > 0.5


def test_segments_are_the_outline_of_touching_rectangles():
    world = cogmap_env.World.from_dict(
        # two touching boxes forming one 2 x 1 block, and a box touching the left wall
        {"bounds": [0, 0, 6, 4], "rectangles": [[2, 1, 3, 2], [3, 1, 4, 2], [0, 3, 1, 3.5]]}
    )
    segs = world.segments
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    # room: 4 faces, minus the 0.5 m of the left wall covered by the third box
    assert np.isclose(lengths.sum(), (2 * 6 + 2 * 4 - 0.5) + 6 + (1 + 1 + 0.5))
    assert len(segs) == 5 + 4 + 3
    # a ray's view is unchanged: nothing is hit between the two touching boxes
    env = cogmap_env.parallel_env(world=world, n_robots=1, sonar="ideal")
    obs, _ = env.reset(options={"start_poses": [(3.0, 0.5, np.pi / 2)]})
    assert obs["robot_0"][3] == pytest.approx(0.5 - 0.166, abs=0.02)


def test_a_rectangle_past_the_bounds_keeps_its_inside_face() -> None:
    """The outline of a rectangle reaching past the bounds is clipped, not dropped: its face
    inside the world stays a wall the sonar sees."""
    world = World.from_dict({"bounds": [0, 0, 12, 8], "rectangles": [[0.0, 0.0, 1.0, 9.0]]})
    segs = world.segments.tolist()
    assert [1.0, 0.0, 1.0, 8.0] in segs
    assert all(0.0 <= v <= 12.0 for s in segs for v in s[::2])
    assert all(0.0 <= v <= 8.0 for s in segs for v in s[1::2])
    from cogmap_env.sim.sonar import SONAR_PRESETS, SonarRing

    ring = SonarRing(world.segments, SONAR_PRESETS["ideal"])
    up = ring.echoes(np.array([[2.0, 4.0, 0.0]]))[0, 0]  # sonar 0 looks left: +y here...
    at_face = ring.echoes(np.array([[2.0, 4.0, np.pi / 2]]))[0, 0]  # ...-x here, at x = 1
    assert up > 3.5 and at_face < 1.0


@pytest.mark.parametrize("family", ["rooms", "obstacles", "maze"])
def test_the_first_start_found_has_the_most_clearance(family: str) -> None:
    """`find_starts` (without an rng) counts the world's bounds as walls: its first pose is
    (within a cell) the place farthest from anything solid, measured exactly from the
    world's segments."""
    world = World.generate(family, seed=7)
    first = find_starts(world)[0]
    truth = world.raster(0.1)
    iy, ix = np.nonzero(truth.labels == FREE)
    pick = np.random.default_rng(0).choice(len(ix), 400, replace=False)
    xs = truth.origin[0] + (ix[pick] + 0.5) * truth.resolution
    ys = truth.origin[1] + (iy[pick] + 0.5) * truth.resolution
    best = max(world.clearance(x, y) for x, y in zip(xs, ys, strict=True))
    assert world.clearance(first[0], first[1]) >= best - 0.1
