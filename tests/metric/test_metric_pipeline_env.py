"""The metric pipeline through the real env: coverage from zero, growing with exact odometry,
most of a small box after a scripted sweep, and map accuracy that drops with odometry drift."""

from __future__ import annotations

import math

import numpy as np

import cogmap_env
from cogmap_env.worlds.world import World

#: An empty 4 x 3 m box with one robot in a corner.
BOX = World.from_dict({"name": "box4x3", "bounds": [0, 0, 4, 3], "starts": [[0.5, 0.5, 0.0]]})


def random_drive(steps: int, seed: int, n: int = 2) -> np.ndarray:
    """(steps, n, 2) actions drawn in advance: mostly forward, random turns."""
    draws = np.random.default_rng(seed).uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    draws[..., 0] = 0.3 + 0.7 * np.abs(draws[..., 0])
    return draws


def drive(env, actions: np.ndarray) -> list[float]:
    """Step `env` through `actions`; returns the team coverage after each step."""
    coverage = []
    for a in actions:
        _, _, _, _, infos = env.step({agent: a[i] for i, agent in enumerate(env.agents)})
        coverage.append(infos["robot_0"]["coverage"])
    return coverage


def test_coverage_starts_at_zero_and_grows_with_exact_odometry() -> None:
    env = cogmap_env.parallel_env(world="paper_two_robots", odometry="none", sonar="pioneer")
    _, infos = env.reset(seed=0)
    mapper = env.unwrapped.mapper
    first = infos["robot_0"]["coverage"]  # reset integrates the first scan: no free label yet
    assert first == 0.0 and infos["robot_0"]["explored"] > 0.0
    mapper.reset(env.unwrapped.start_poses)
    assert mapper.coverage == 0.0 and mapper.explored == 0.0
    assert np.count_nonzero(mapper.merged_map().labels() != -1) == 0
    env.reset(seed=0)
    coverage = np.array([first] + drive(env, random_drive(500, seed=0)))
    # coverage follows the map: it dips only where an echo takes a free label back
    assert np.diff(coverage).min() > -0.01
    assert coverage[-1] > coverage[0] + 0.2


def test_scripted_sweep_of_a_small_box_reaches_60_percent() -> None:
    env = cogmap_env.parallel_env(world=BOX, n_robots=1, odometry="none", sonar="pioneer")
    env.reset(seed=0)
    waypoints = [(3.5, 0.5), (3.5, 1.5), (0.5, 1.5), (0.5, 2.5), (3.5, 2.5)]
    coverage, k = 0.0, 0
    for _ in range(1500):
        x, y, th = env.unwrapped.robot_poses()[0]
        wx, wy = waypoints[k]
        if math.hypot(wx - x, wy - y) < 0.15:
            k += 1
            if k == len(waypoints):
                break
            continue
        err = math.remainder(math.atan2(wy - y, wx - x) - th, math.tau)
        action = np.array([0.6 if abs(err) < 0.3 else 0.0, np.clip(2.0 * err, -1, 1)], np.float32)
        _, _, _, _, infos = env.step({"robot_0": action})
        coverage = infos["robot_0"]["coverage"]
    assert k == len(waypoints), "the sweep did not finish"
    # free space is traced along the 16 beam axes only (the cones' edges are what crosses
    # walls), so a sweep that passes every cell within 1 m leaves gaps between the rays
    assert coverage > 0.6


def test_accuracy_drops_when_odometry_drift_is_large() -> None:
    # the ideal sonar isolates the effect of drift: with the Pioneer preset, sonar errors
    # dominate the merged map's accuracy over an episode this short
    actions = random_drive(800, seed=0)
    scores = {}
    for odometry in ("none", "harsh"):
        env = cogmap_env.parallel_env(world="paper_two_robots", odometry=odometry, sonar="ideal")
        env.reset(seed=0)
        drive(env, actions)
        mapper = env.unwrapped.mapper
        scores[odometry] = (mapper.accuracy(), mapper.acceptance_index())
    assert scores["harsh"][0] < scores["none"][0]
    assert scores["harsh"][1] < scores["none"][1]
