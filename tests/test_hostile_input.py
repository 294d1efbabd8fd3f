"""Issue 22's defects, one test each: bad input is refused with the project's own error
naming the bad field, before it reaches the physics or the numbers (defect 2, policy files,
is in test_ppo_safe.py)."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from PIL import Image

import cogmap_env
from cogmap_env import World, WorldError
from cogmap_env.robot import BODY_RADIUS
from cogmap_env.worlds.map_server import read_map_server
from cogmap_env.worlds.world import POSE_CLEARANCE


def _env(world, **kw):
    kw.setdefault("sonar", "ideal")
    kw.setdefault("odometry", "none")
    return cogmap_env.parallel_env(world=world, max_cycles=kw.pop("max_cycles", 50), **kw)


# 1 ------------------------------------------------------------------ walls off the grid
@pytest.mark.parametrize("rectangles", [[[4, 3, 6, 5]], []])
def test_walls_off_the_rounding_grid_stay_in_the_sonar(rectangles):
    world = World.from_dict({"bounds": [0, 0, 10.123456, 8], "rectangles": rectangles})
    assert len(world.segments) == 4 + 4 * len(rectangles)
    assert world.segments[:, [0, 2]].max() == 10.123456  # exactly on the bound
    env = _env(world, n_robots=1)
    obs, _ = env.reset(seed=0, options={"start_poses": [[9.123456, 6.5, 0.0]]})
    front = obs["robot_0"][3:5]  # the two forward sonars, 1 m from the right wall
    assert np.all(front < 1.0) and np.all(front > 0.7)
    for _ in range(40):  # drive into the wall: it stops the robot and keeps echoing
        obs, *_ = env.step({"robot_0": [1.0, 0.0]})
    assert env.robot_poses()[0, 0] < 10.123456 - 0.15
    assert np.all(obs["robot_0"][3:5] < 0.5)


# 3 ------------------------------------------------------------------ polygons
def test_clockwise_polygons_are_normalised_and_self_intersecting_refused():
    square = [[2, 2], [2, 4], [4, 4], [4, 2]]  # clockwise
    world = World.from_dict({"bounds": [0, 0, 8, 6], "polygons": [square]})
    poly = world.polygons[0]
    assert (
        0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - poly[:, 1] * np.roll(poly[:, 0], -1))
        > 0
    )
    env = _env(world, n_robots=1)  # Pymunk used to fail: "Winding is backwards"
    env.reset(seed=0, options={"start_poses": [[1.0, 3.0, 0.0]]})
    for _ in range(30):
        env.step({"robot_0": [1.0, 0.0]})
    assert env.robot_poses()[0, 0] < 2.0 - 0.15  # the polygon is solid
    bowtie = [[2, 2], [4, 4], [4, 2], [2, 4]]
    with pytest.raises(WorldError, match=r"polygons\[0\] is self-intersecting"):
        World.from_dict({"bounds": [0, 0, 8, 6], "polygons": [bowtie]})
    with pytest.raises(WorldError, match=r"polygons\[0\] needs at least 3 distinct"):
        World.from_dict({"bounds": [0, 0, 8, 6], "polygons": [[[1, 1]] * 4]})


# 4 ------------------------------------------------------------------ model values
@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"odometry": {"alpha1": -1}}, "alpha1"),
        ({"odometry": {"alpha2": math.nan}}, "alpha2"),
        ({"odometry": {"scale_rotation": math.inf}}, "scale_rotation"),
        ({"odometry": {"alpha3": None}}, "alpha3"),
        ({"sonar": {"noise_base": math.nan}}, "noise_base"),
        ({"sonar": {"specular_angle": math.nan}}, "specular_angle"),
        ({"sonar": {"cone": math.nan}}, "cone"),
        ({"sonar": {"max_range": 8}}, "max_range"),
        ({"sonar": {"min_range": "0.1"}}, "min_range"),
        ({"reward": {"coverage": math.nan}}, "coverage"),
        ({"reward": {"time": math.inf}}, "time"),
        ({"reward": {"shared": "no"}}, "shared"),
        ({"reward": {"collision": None}}, "collision"),
    ],
)
def test_model_and_reward_values_are_checked(kwargs, field):
    with pytest.raises(ValueError, match=field):
        cogmap_env.parallel_env(**kwargs)


def test_good_model_values_still_give_finite_numbers():
    env = cogmap_env.parallel_env(
        sonar={"noise_base": 0.05, "rays": 3}, odometry={"alpha1": 0.5}, reward={"shared": False}
    )
    env.reset(seed=0)
    for _ in range(5):
        obs, rew, *_ = env.step({a: [0.5, 0.5] for a in env.agents})
    assert all(np.all(np.isfinite(o)) for o in obs.values())
    assert all(math.isfinite(r) for r in rew.values())


# 5 ------------------------------------------------------------------ size limits
@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"map_size": 100_000, "obs_mode": "dict"}, "map_size"),
        ({"map_size": -3}, "map_size"),
        ({"map_size": 0}, "map_size"),
        ({"substeps": 3e16}, "substeps"),
        ({"substeps": 10**6}, "substeps"),
        ({"n_robots": 10**6}, "n_robots"),
        ({"sonar": {"rays": 10**6}}, "rays"),
    ],
)
def test_sizes_over_the_limits_are_refused(kwargs, field):
    with pytest.raises(ValueError, match=rf"{field}.*\[") as err:
        cogmap_env.parallel_env(**kwargs)
    assert "limit" in str(err.value) or "integer in" in str(err.value)


def test_huge_worlds_rasters_and_images_are_refused_before_allocating(tmp_path):
    with pytest.raises(WorldError, match="bounds.*limit of 200 m"):
        World.from_dict({"bounds": [0, 0, 10_000, 10_000]})
    world = World.from_dict({"bounds": [0, 0, 10, 10]})
    with pytest.raises(WorldError, match="raster.*limit"):
        world.raster(1e-4)
    image = tmp_path / "map.png"
    Image.new("L", (40, 40), 254).save(image)
    (tmp_path / "tiny.yaml").write_text("image: map.png\nresolution: 1e-9\n")
    with pytest.raises(WorldError, match="resolution.*limit"):
        read_map_server(tmp_path / "tiny.yaml")
    big = tmp_path / "big.png"
    Image.new("1", (13_000, 13_000), 1).save(big)  # 1-bit: a small file, 169 M pixels
    (tmp_path / "big.yaml").write_text("image: big.png\nresolution: 0.01\n")
    with pytest.raises(WorldError, match="pixels, over the limit"):
        read_map_server(tmp_path / "big.yaml")
    with pytest.raises(WorldError, match="pixels, over the limit"):
        World.from_bitmap(big, resolution=0.01)


# 6 ------------------------------------------------------------------ start poses
def test_world_file_starts_get_the_reset_check():
    inside = {"bounds": [0, 0, 8, 6], "rectangles": [[4, 2, 6, 4]], "starts": [[3.9, 3, 0]]}
    with pytest.raises(WorldError, match=r"starts\[0\].*from a wall"):
        World.from_dict(inside)
    twins = {"bounds": [0, 0, 8, 6], "starts": [[2, 2, 0], [2, 2, 0]]}
    with pytest.raises(WorldError, match=r"starts\[1\] and starts\[0\] overlap"):
        World.from_dict(twins)
    ok = World.from_dict({"bounds": [0, 0, 8, 6], "starts": [[POSE_CLEARANCE + 1e-3, 3, 0]]})
    env = _env(ok, n_robots=1)
    env.reset(seed=0)  # the same pose passes reset's own check
    env.reset(seed=0, options={"start_poses": ok.starts})
    with pytest.raises(WorldError, match="overlap"):
        _env("paper_two_robots", n_robots=2).reset(
            options={"start_poses": [[2, 1, 0], [2 + BODY_RADIUS, 1, 0]]}
        )


# 7 ------------------------------------------------------------------ clear errors
@pytest.mark.parametrize(
    "data,field",
    [
        ({"bounds": [[0, 0], [10, 8]]}, "bounds"),
        ({"bounds": [0, 0, 10, 8], "polygons": [[[1, 1], [1, 1], [1, 1]]]}, r"polygons\[0\]"),
        ({"bounds": [0, 0, 10, 8], "rectangles": "lots"}, "rectangles"),
        ({"bounds": [0, 0, 10, 8], "starts": [[1, 1]]}, "starts"),
        ({"bounds": [0, 0, 10, 8], "name": [1]}, "name"),
    ],
)
def test_bad_world_dicts_raise_world_errors(data, field):
    with pytest.raises(WorldError, match=field):
        World.from_dict(data)


def test_bad_files_and_reset_arguments_raise_clear_errors(tmp_path):
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("name: caf\xe9\nbounds: [0, 0, 8, 6]\n".encode("latin-1"))
    with pytest.raises(WorldError, match="not UTF-8"):
        World.from_file(latin)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(WorldError, match="nested deeper"):
        World.from_file(deep)
    deep_yaml = tmp_path / "deep.yaml"
    deep_yaml.write_text("a: " + "[" * 5000 + "]" * 5000)
    with pytest.raises(WorldError, match="nest"):
        cogmap_env.parallel_env(world=str(deep_yaml))
    env = _env("paper_two_robots", n_robots=2)
    for seed in (-1, 1.5, "3", True):
        with pytest.raises(ValueError, match="seed"):
            env.reset(seed=seed)
    with pytest.raises(ValueError, match="reset options must be a dict"):
        env.reset(options=[1, 2])
    with pytest.raises(ValueError, match="sensor_model"):
        cogmap_env.parallel_env(sensor_model="junk")
    with pytest.raises(ValueError, match="rays"):
        cogmap_env.parallel_env(sonar={"rays": 2.5})
    for name, value in (("world_seed", -1), ("map_size", "64"), ("merge_every", "10")):
        with pytest.raises(ValueError, match=f"{name} must be an integer"):
            cogmap_env.parallel_env(**{name: value})
    with pytest.raises(ValueError, match="coverage_goal must be"):
        cogmap_env.parallel_env(coverage_goal="0.5")


# 8 ------------------------------------------------------------------ silently accepted
@pytest.mark.parametrize(
    "action",
    [
        ["0.5", "0.1"],
        np.array(["0.5", "0.1"]),
        np.array([0.5 + 1j, 0.1]),
        np.array(["2020-01-01", "2020-01-02"], dtype="datetime64[D]"),
        [True, False],
        [object(), 1.0],
    ],
)
def test_non_numeric_actions_are_refused(action):
    env = _env("paper_two_robots", n_robots=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="robot_0: action must be 2 numbers"):
        env.step({"robot_0": action, "robot_1": [0.0, 0.0]})


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"merge_every": -1}, "merge_every"),
        ({"substeps": 1.5}, "substeps"),
        ({"world_seed": 1.5}, "world_seed"),
        ({"random_starts": "yes"}, "random_starts"),
    ],
)
def test_wrong_env_arguments_are_refused(kwargs, field):
    with pytest.raises(ValueError, match=field):
        cogmap_env.parallel_env(**kwargs)


@pytest.mark.parametrize("negate", ["0.5", "2", "-1", "maybe"])
def test_map_server_negate_must_be_0_or_1(tmp_path, negate):
    Image.new("L", (40, 40), 254).save(tmp_path / "map.png")
    (tmp_path / "m.yaml").write_text(f"image: map.png\nresolution: 0.05\nnegate: {negate}\n")
    with pytest.raises(WorldError, match="'negate' must be 0 or 1"):
        read_map_server(tmp_path / "m.yaml")


def test_solids_outside_the_bounds_are_refused():
    with pytest.raises(WorldError, match=r"rectangles\[1\].*entirely outside"):
        World.from_dict({"bounds": [0, 0, 8, 6], "rectangles": [[1, 1, 2, 2], [9, 1, 10, 2]]})
    with pytest.raises(WorldError, match=r"polygons\[0\].*entirely outside"):
        World.from_dict({"bounds": [0, 0, 8, 6], "polygons": [[[-3, -3], [-1, -3], [-1, -1]]]})


# 9 ------------------------------------------------------------------ special, large files
def test_special_files_are_refused_without_reading(tmp_path):
    fifo = tmp_path / "world.yaml"
    os.mkfifo(fifo)
    with pytest.raises(WorldError, match="not a regular file"):
        cogmap_env.parallel_env(world=str(fifo))
    with pytest.raises(WorldError, match="not a regular file"):
        World.from_file("/dev/zero")
    with pytest.raises(WorldError, match="not a regular file"):
        read_map_server(fifo)
    sparse = tmp_path / "huge.yaml"
    with open(sparse, "wb") as f:
        f.truncate(200 * 1024 * 1024)  # 200 MiB, sparse: nothing allocated
    with pytest.raises(WorldError, match="over the limit"):
        World.from_file(sparse)


def test_large_worlds_load_and_build(tmp_path):
    rng = np.random.default_rng(0)
    n = 50_000
    xy = rng.uniform(1, 190, (n, 2)).round(2)
    rects = np.column_stack([xy, xy + 0.1])
    text = "bounds: [0, 0, 200, 200]\nstarts: [[0.5, 0.5, 0]]\nrectangles:\n" + "".join(
        f"- [{a}, {b}, {c}, {d}]\n" for a, b, c, d in rects.round(2).tolist()
    )
    path = tmp_path / "big.yaml"
    path.write_text(text)
    env = _env(str(path), n_robots=1)
    env.reset(seed=0)
    env.step({"robot_0": [0.5, 0.0]})
    # speed is a benchmark's business (README: file to first step ~6 s, was > 120 s)
    assert len(env.world.rectangles) == n
