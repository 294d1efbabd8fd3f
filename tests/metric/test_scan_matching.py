"""Scan matching in the metric mapper: a drifting odometry no longer clears space through walls."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.metric import scan_matching
from cogmap_env.metric.beam_model import BeamModel
from cogmap_env.robot import SONAR_MAX_RANGE, SONAR_MIN_RANGE, SONAR_POSES
from cogmap_env.sim.sonar import sonar_model
from cogmap_env.worlds.world import World

#: A 6 x 5 m room with two boxes, for the matcher on its own.
ROOM = World.from_dict(
    {
        "name": "matching_room",
        "bounds": [0, 0, 6, 5],
        "rectangles": [[1.5, 1.2, 2.3, 1.8], [3.8, 3.0, 4.4, 4.1]],
        "starts": [[1.0, 1.0, 0.0]],
    }
)

#: Matcher parameters in `scan_matching` order: many iterations, no cap, a weak prior.
FREE_MATCH = np.array([10, 0.1, 0.1, 1.0, 1.0, 3, 0.15, 20, 0.03], dtype=np.float64)


def _echo_points_of(env, poses: np.ndarray) -> tuple[np.ndarray, tuple[float, float, float]]:  # noqa: ANN001
    """Echo points of ideal scans taken at the true `poses` (K, 3), on the merged map's grid."""
    raw = env.unwrapped
    grid = raw.mapper.merged_map()
    points = np.zeros((*grid.logodds.shape, 3))
    rng = np.random.default_rng(0)
    for pose in poses:
        ranges = raw.sonar.read(pose[None, :], rng)[0]
        scan_matching.add_echo_points(
            points, *grid.origin, grid.resolution, pose, ranges, SONAR_POSES,
            SONAR_MAX_RANGE, SONAR_MIN_RANGE, 20.0,
        )  # fmt: skip
    return points, (*grid.origin, grid.resolution)


def test_matcher_pulls_a_perturbed_pose_back_to_the_true_one() -> None:
    env = cogmap_env.parallel_env(world=ROOM, n_robots=1, sonar="ideal")
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    tour = np.column_stack(
        [rng.uniform(0.6, 5.4, 80), rng.uniform(0.6, 1.0, 80), rng.uniform(-math.pi, math.pi, 80)]
    )
    points, (ox, oy, res) = _echo_points_of(env, tour)
    truth = np.array([3.0, 0.8, 0.4])
    ranges = env.unwrapped.sonar.read(truth[None, :], rng)[0]
    out = np.zeros(3)
    for offset in ([0.04, 0.0, 0.0], [0.0, -0.04, 0.0], [0.0, 0.0, 0.02], [0.03, 0.03, -0.015]):
        guess = truth + np.array(offset)
        used = scan_matching.match_scan(
            points, ox, oy, res, guess, ranges, SONAR_POSES, FREE_MATCH,
            SONAR_MAX_RANGE, SONAR_MIN_RANGE, out,
        )  # fmt: skip
        assert used >= 3
        before = np.hypot(*offset[:2]) + abs(offset[2])
        after = np.hypot(*(out[:2] - truth[:2])) + abs(out[2] - truth[2])
        assert after < 0.3 * before, (offset, out - truth)


def test_matcher_leaves_the_pose_alone_without_mapped_echoes() -> None:
    env = cogmap_env.parallel_env(world=ROOM, n_robots=1, sonar="ideal")
    env.reset(seed=0)
    grid = env.unwrapped.mapper.merged_map()
    points = np.zeros((*grid.logodds.shape, 3))
    pose = np.array([3.0, 2.5, 0.3])
    ranges = env.unwrapped.sonar.read(pose[None, :], np.random.default_rng(0))[0]
    out = np.zeros(3)
    used = scan_matching.match_scan(
        points, *grid.origin, grid.resolution, pose, ranges, SONAR_POSES, FREE_MATCH,
        SONAR_MAX_RANGE, SONAR_MIN_RANGE, out,
    )  # fmt: skip
    assert used == 0 and np.array_equal(out, pose)


def _episode(world: str, world_seed: int | None, match: bool) -> dict:
    model = BeamModel.for_sonar(sonar_model("ideal"), **({} if match else {"match_iterations": 0}))
    env = cogmap_env.parallel_env(
        world=world,
        world_seed=world_seed,
        n_robots=2,
        max_cycles=2500,
        sonar="ideal",
        sensor_model=model,
    )
    policy = make_policy("paper")
    observations, infos = env.reset(seed=0)
    policy.reset(0)
    raw = env.unwrapped
    worst = 0.0
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
        error = raw.mapper.estimated_world_poses[:, :2] - raw.robot_poses()[:, :2]
        worst = max(worst, float(np.hypot(error[:, 0], error[:, 1]).max()))
    return dict(infos["robot_0"]["cogmap_episode"], worst_pose_error=worst)


@pytest.mark.parametrize(
    ("world", "world_seed"), [("paper_two_robots", None), ("generated:maze", 0)]
)
def test_ideal_sonar_map_holds_under_pioneer_odometry_drift(
    world: str, world_seed: int | None
) -> None:
    """Default (drifting) odometry: the matched map keeps every wall, the unmatched does not."""
    matched, drifting = _episode(world, world_seed, True), _episode(world, world_seed, False)
    assert drifting["worst_pose_error"] > 0.2  # the odometry does drift
    assert matched["worst_pose_error"] < 0.5 * drifting["worst_pose_error"]
    assert matched["false_free"] <= 0.01 < drifting["false_free"]
    assert matched["obstacle_recall"] >= 0.95
