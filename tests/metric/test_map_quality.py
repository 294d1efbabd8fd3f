"""The metric map is the world: no free space seen through walls, obstacle faces marked, and a
headline coverage that a wrong map cannot win."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.metric import scores as metrics
from cogmap_env.metric.beam_model import BeamModel
from cogmap_env.sim.sonar import sonar_model
from cogmap_env.worlds.world import FREE, SOLID, UNREACHABLE, World

#: Two closed 4 x 4 m rooms sharing a 0.2 m wall at x = 4; the robot starts in the left one.
TWO_ROOMS = World.from_dict(
    {
        "name": "two_closed_rooms",
        "bounds": [0, 0, 8.2, 4],
        "rectangles": [[4.0, 0.0, 4.2, 4.0], [1.5, 1.6, 2.1, 2.4]],
        "starts": [[1.0, 1.0, 0.6]],
    }
)


def _room_b(env) -> np.ndarray:  # noqa: ANN001 - the raw env
    """bool [iy, ix]: the cells of the right room (x > 4.2 m)."""
    truth = env.truth
    x = truth.origin[0] + (np.arange(truth.labels.shape[1]) + 0.5) * truth.resolution
    return np.broadcast_to(x > 4.2, truth.labels.shape)


@pytest.mark.parametrize("sonar", ["ideal", "pioneer", "harsh"])
def test_no_free_space_is_seen_through_a_wall(sonar: str) -> None:
    env = cogmap_env.parallel_env(world=TWO_ROOMS, n_robots=1, max_cycles=1500, sonar=sonar)
    raw = env.unwrapped
    policy = make_policy("random")
    observations, infos = env.reset(seed=3)
    policy.reset(3)
    room_b = _room_b(raw)
    assert np.all(raw.truth.labels[room_b] != FREE)  # closed: unreachable from the start
    steps = 0
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
        steps += 1
        if steps % 25 == 0 or not env.agents:
            labels = raw.merged_map().labels()
            assert np.count_nonzero(labels[room_b] == 0) == 0, f"step {steps}"
    episode = infos["robot_0"]["cogmap_episode"]
    assert episode["wrong_free_area"] < 0.5  # m^2: a few wall cells at most
    left = raw.truth.labels == FREE
    assert episode["coverage"] > 0.25 and episode["explored"] > 0.4
    assert np.count_nonzero(raw.merged_map().labels()[left] == 0) > 0.3 * left.sum()


def _box_truth() -> np.ndarray:
    """A 20 x 12 raster: a walled room (SOLID rim), a SOLID pillar, unreachable space
    behind an inner wall."""
    t = np.full((12, 20), FREE, np.uint8)
    t[0, :] = t[-1, :] = t[:, 0] = t[:, -1] = SOLID
    t[4:7, 5:8] = SOLID
    t[:, 13] = SOLID
    t[1:-1, 14:-1] = UNREACHABLE
    return t


def test_a_wrong_map_scores_below_the_correct_map_of_the_same_area() -> None:
    truth = _box_truth()
    correct = np.full(truth.shape, -1, np.int8)
    correct[truth == FREE] = 0
    correct[truth == SOLID] = 1
    correct[truth == UNREACHABLE] = -1
    all_free = np.zeros(truth.shape, np.int8)
    through_walls = correct.copy()
    through_walls[:, 13:] = 0  # the inner wall and the space behind it cleared
    no_obstacles = correct.copy()
    no_obstacles[4:7, 5:8] = 0  # the pillar cleared
    score = {
        name: metrics.net_coverage(m, truth)
        for name, m in [
            ("correct", correct),
            ("all_free", all_free),
            ("through_walls", through_walls),
            ("no_obstacles", no_obstacles),
        ]
    }
    assert score["correct"] == 1.0
    assert score["all_free"] < score["correct"]
    assert score["through_walls"] < score["correct"]
    assert score["no_obstacles"] < score["correct"]
    # the plain free-label share cannot tell them apart: every one labels all free cells
    assert {metrics.coverage(m, truth) for m in (correct, all_free, through_walls)} == {1.0}
    # free labels on cells nobody saw earn nothing
    seen = np.zeros(truth.shape, bool)
    seen[:, :7] = True
    assert metrics.net_coverage(correct, truth, seen) < 0.5
    assert metrics.false_free_share(correct, truth) == 0.0
    assert metrics.false_free_share(all_free, truth) == 1.0
    assert metrics.obstacle_recall(correct, truth) == 1.0
    assert metrics.obstacle_recall(all_free, truth) == 0.0


@pytest.mark.parametrize("sonar", ["ideal", "pioneer"])
def test_tracked_counts_match_the_map(sonar: str) -> None:
    """The per-step coverage and false-free share that the mapper keeps inside its kernel
    equal the pure functions of its final map."""
    env = cogmap_env.parallel_env(
        world="paper_two_robots", n_robots=2, max_cycles=600, sonar=sonar, random_starts=True
    )
    policy = make_policy("random")
    observations, infos = env.reset(seed=1)
    policy.reset(1)
    rewards_sum = 0.0
    while env.agents:
        observations, rewards, _, _, infos = env.step(policy.act(observations, infos))
        rewards_sum += rewards["robot_0"]
    raw = env.unwrapped
    m = raw.mapper
    labels = m.merged_map().labels()
    assert m.coverage == pytest.approx(metrics.net_coverage(labels, raw.truth, m.explored_bits))
    assert m.false_free == pytest.approx(metrics.false_free_share(labels, raw.truth))
    episode = infos["robot_0"]["cogmap_episode"]
    assert episode["coverage"] == m.coverage > 0.1
    assert 0.0 <= episode["obstacle_recall"] <= 1.0
    # the shared reward is the net coverage gain less the time cost and collisions
    expected = m.coverage_area - 0.01 * 600 - 0.5 * episode["collisions"]
    assert rewards_sum == pytest.approx(expected, abs=1e-6)


def test_ideal_sonar_maps_obstacle_faces() -> None:
    """A wall follower around paper_single with the ideal sonar and exact odometry (odometry
    drift alone shifts a face by a cell): the faces it passed are marked, no wall is free."""
    env = cogmap_env.parallel_env(
        world="paper_single", n_robots=1, max_cycles=2000, sonar="ideal", odometry="none"
    )
    policy = make_policy("wall")
    observations, infos = env.reset(seed=0)
    policy.reset(0)
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
    episode = infos["robot_0"]["cogmap_episode"]
    assert episode["obstacle_recall"] >= 0.9
    assert episode["false_free"] <= 0.01


#: A 9 x 9 m maze of 0.2 m walls with many wall ends and 1.6 m corridors: a sonar axis that
#: runs nearly along a wall meets it at grazing incidence (no echo) while the cone's edge
#: passes the wall's end and echoes off a farther wall, so a long reading's axis crossed the
#: wall.
WALL_ENDS = World.from_dict(
    {
        "name": "wall_ends",
        "bounds": [0, 0, 9, 9],
        "rectangles": [
            [1.8, 0.0, 2.0, 3.6],
            [1.8, 5.4, 2.0, 7.2],
            [3.6, 1.8, 3.8, 5.4],
            [3.6, 7.2, 3.8, 9.0],
            [5.4, 0.0, 5.6, 1.8],
            [5.4, 3.6, 5.6, 7.2],
            [7.2, 1.8, 7.4, 5.4],
            [0.0, 3.6, 1.0, 3.8],
            [2.0, 5.4, 3.6, 5.6],
            [5.6, 3.6, 6.4, 3.8],
            [7.4, 7.2, 9.0, 7.4],
            [3.8, 1.8, 5.4, 2.0],
        ],  # fmt: skip
        "starts": [[0.9, 0.9, 1.57], [8.1, 8.1, -1.57]],
    }
)


def _wall_ends_false_free(seed: int, **model: float) -> float:
    """False-free share of the paper agent's map of WALL_ENDS, exact odometry, 2,000 steps."""
    sensor_model = BeamModel.for_sonar(sonar_model("pioneer"), **model)
    env = cogmap_env.parallel_env(
        world=WALL_ENDS,
        n_robots=2,
        max_cycles=2000,
        odometry="none",
        random_starts=True,
        sensor_model=sensor_model,
    )
    policy = make_policy("paper")
    observations, infos = env.reset(seed=seed)
    policy.reset(seed)
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
    return infos["robot_0"]["cogmap_episode"]["false_free"]


@pytest.mark.parametrize("seed", [0, 1])
def test_long_readings_clear_no_wall_they_passed_at_grazing_incidence(seed: int) -> None:
    """The free rays stop at `free_reach`: without it the same episode clears wall cells."""
    assert _wall_ends_false_free(seed) <= 0.02 < _wall_ends_false_free(seed, free_reach=math.inf)


#: A bare 16 x 16 m hall, the robot at its centre: every wall is 8 m away, beyond the 5 m
#: sonar range, so no reading has an echo until the robot drives 3 m.
OPEN_HALL = World.from_dict(
    {"name": "open_hall_16", "bounds": [0, 0, 16, 16], "starts": [[8, 8, 0]]}
)


def _free_far_from_the_start(sonar: str | dict) -> int:
    """Free-labelled cells 2-4.5 m from the start after 40 steps of turning on the spot."""
    env = cogmap_env.parallel_env(
        world=OPEN_HALL, n_robots=1, max_cycles=40, sonar=sonar, odometry="none"
    )
    env.reset(seed=0)
    raw = env.unwrapped
    while env.agents:
        observations, _, _, _, _ = env.step({"robot_0": np.array([0.0, 0.5], np.float32)})
        assert np.all(observations["robot_0"][:16] == 5.0)  # no echo all along
    truth = raw.truth
    iy, ix = np.indices(truth.labels.shape)
    d = np.hypot((ix + 0.5) * truth.resolution - 8.0, (iy + 0.5) * truth.resolution - 8.0)
    labels = raw.merged_map().labels()
    assert not np.any(labels == 1)
    return int(np.count_nonzero((labels == 0) & (d > 2.0) & (d < 4.5)))


def test_an_exact_sonar_clears_its_rays_when_nothing_echoes() -> None:
    """The ideal sonar (one ray, no specular loss, no dropout) clears its whole ray on a
    reading with no echo; a cone sonar with specular loss clears nothing (a miss), nor does
    a single ray with dropout (an empty reading may be a lost one)."""
    assert _free_far_from_the_start("ideal") > 200
    assert _free_far_from_the_start("pioneer") == 0
    lossy = {"rays": 1, "specular_angle": None, "noise_base": 0.0, "noise_per_metre": 0.0}
    assert _free_far_from_the_start({**lossy, "dropout": 0.1}) == 0
