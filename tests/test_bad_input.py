"""Bad input raises clear errors naming what is wrong."""

from __future__ import annotations

import numpy as np
import pytest

import cogmap_env
from cogmap_env import WorldError


@pytest.fixture
def env():
    e = cogmap_env.parallel_env(max_cycles=10)
    e.reset(seed=0)
    return e


@pytest.mark.parametrize(
    "bad,message",
    [
        ([np.nan, 0.0], "NaN"),
        ([np.inf, 0.0], "infinite"),
        ([0.1, 0.2, 0.3], "shape"),
        ("fast", "2 numbers"),
    ],
)
def test_bad_action_names_robot(env, bad, message):
    with pytest.raises(ValueError, match=message) as err:
        env.step({"robot_0": bad, "robot_1": [0.0, 0.0]})
    assert "robot_0" in str(err.value)


def test_unknown_and_missing_agent(env):
    with pytest.raises(ValueError, match="unknown agent 'robot_9'"):
        env.step({"robot_0": [0, 0], "robot_1": [0, 0], "robot_9": [0, 0]})
    with pytest.raises(ValueError, match="no action for robot_1"):
        env.step({"robot_0": [0, 0]})
    with pytest.raises(ValueError, match="unknown agent"):
        env.observation_space("robot_7")


def test_out_of_range_action_is_clipped(env):
    a = env.step({"robot_0": [5.0, -7.0], "robot_1": [0, 0]})[0]
    env.reset(seed=0)
    b = env.step({"robot_0": [1.0, -1.0], "robot_1": [0, 0]})[0]
    np.testing.assert_array_equal(a["robot_0"], b["robot_0"])


@pytest.mark.parametrize(
    "poses,message",
    [
        ([(2.5, 2.5, 0.0), (1.0, 1.0, 0.0)], r"start_poses\[0\].*inside a wall"),
        ([(1.0, 1.0, 0.0), (30.0, 1.0, 0.0)], r"start_poses\[1\].*outside bounds"),
        ([(1.0, 1.0, 0.0), (1.2, 1.0, 0.0)], "overlap"),
        ([(1.0, 1.0, 0.0)], r"shape \(2, 3\)"),
        ([(1.0, 1.0, np.nan), (3.0, 1.0, 0.0)], "finite"),
        ([(0.1, 1.0, 0.0), (3.0, 1.0, 0.0)], r"start_poses\[0\].*from a wall"),
    ],
)
def test_bad_start_poses(env, poses, message):
    with pytest.raises(WorldError, match=message):
        env.reset(options={"start_poses": poses})


def test_step_after_end_and_unknown_option(env):
    with pytest.warns(UserWarning, match="unknown reset option"):
        env.reset(options={"starts": []})
    env.reset(seed=0)
    for _ in range(10):
        env.step({a: [0, 0] for a in env.agents})
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


@pytest.mark.parametrize(
    "data,message",
    [
        ({"bounds": [0, 0, 10]}, "bounds"),
        ({"name": "x"}, "missing field 'bounds'"),
        ({"bounds": [0, 0, 10, 8], "rectangles": [[1, 1, 1.01, 3]]}, r"rectangles\[0\] is thinner"),
        ({"bounds": [0, 0, 10, 8], "rectangles": [[1, 1, 2]]}, "rectangles"),
        (
            {"bounds": [0, 0, 10, 8], "starts": [[5, 5, 0]], "rectangles": [[4, 4, 6, 6]]},
            r"starts\[0\].*inside",
        ),
        ({"bounds": [0, 0, 10, 8], "walls": []}, "unknown field"),
        ([1, 2, 3], "mapping"),
    ],
)
def test_bad_world_dicts(data, message):
    with pytest.raises(WorldError, match=message):
        cogmap_env.World.from_dict(data)


def test_bad_world_names_and_files(tmp_path):
    with pytest.raises(WorldError, match="unknown world 'nowhere'"):
        cogmap_env.parallel_env(world="nowhere")
    bad = tmp_path / "bad.yaml"
    bad.write_text("bounds: [0, 0, 10, 8\n")
    with pytest.raises(WorldError, match="bad.yaml"):
        cogmap_env.parallel_env(world=str(bad))
    with pytest.raises(WorldError, match="cannot read"):
        cogmap_env.World.from_file(tmp_path / "missing.yaml")


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="n_robots"):
        cogmap_env.parallel_env(n_robots=0)
    with pytest.raises(ValueError, match="sonar preset"):
        cogmap_env.parallel_env(sonar="lidar")
    with pytest.raises(ValueError, match="odometry preset"):
        cogmap_env.parallel_env(odometry="perfect")
    with pytest.raises(ValueError, match=r"unknown sonar field\(s\) \['beams'\]"):
        cogmap_env.parallel_env(sonar={"beams": 3})
    env = cogmap_env.parallel_env(sonar={"rays": 3}, odometry={"scale_rotation": 0.0})
    assert env.sonar_model.rays == 3 and env.odometry_model.scale_rotation == 0.0
    with pytest.raises(ValueError, match="render_mode"):
        cogmap_env.parallel_env(render_mode="ascii")
