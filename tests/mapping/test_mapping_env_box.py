"""CognitiveMap in the real env: a wall follower circles a 2 x 2 m box; the map, fed only the
sonar ranges and the odometry estimate, recovers the box's corners."""

from __future__ import annotations

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents.wall_follower import WallFollower
from cogmap_env.mapping.cognitive_map import CognitiveMap
from cogmap_env.worlds.world import World

WORLD = {"bounds": [0, 0, 8, 8], "rectangles": [[3, 3, 5, 5]]}
BOX_CORNERS = np.array([[3.0, 3.0], [5.0, 3.0], [5.0, 5.0], [3.0, 5.0]])
#: Facing the box's lower face: the odometry frame is rotated by 90 deg from the world's.
START = np.array([3.5, 2.0, np.pi / 2])


def _circle_box(sonar: str, steps: int = 1400, sensor_model: str = "network") -> np.ndarray:
    """Corner-graph positions (K, 2) in the world after ``steps`` (about two loops), the local
    grid reading the sonar with ``sensor_model``."""
    env = cogmap_env.parallel_env(
        world=World.from_dict(WORLD), n_robots=1, sonar=sonar, odometry="none", max_cycles=steps
    )
    obs, infos = env.reset(seed=0, options={"start_poses": [START]})
    policy = WallFollower(side="left")
    policy.reset(0)
    cmap = CognitiveMap(sensor_model=sensor_model)
    for _ in range(steps):
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
        o = obs["robot_0"]
        cmap.update(o[:16], o[16:19])
    env.close()
    g = cmap.corner_graph()
    assert {d["kind"] for _, d in g.nodes(data=True)} <= {"convex"}
    odom = np.array([g.nodes[n]["pos"] for n in g.nodes]).reshape(-1, 2)
    c, s = np.cos(START[2]), np.sin(START[2])
    return odom @ np.array([[c, s], [-s, c]]) + START[:2]  # odometry frame -> world


def _errors(found: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.linalg.norm(found[:, None, :] - BOX_CORNERS[None, :, :], axis=2)
    return d.min(axis=0), d.min(axis=1)  # per true corner, per found corner


def test_ideal_sonar_corners_within_10cm():
    # the cone model: the network learnt the Pioneer sonar, whose cells at a face are the
    # ones whose centre is solid (5 cm deep); under the ideal sonar its box is 1.9 m wide
    found = _circle_box("ideal", sensor_model="cone")
    assert len(found) == 4
    per_truth, per_found = _errors(found)
    assert per_truth.max() < 0.10 and per_found.max() < 0.10, per_truth


@pytest.mark.parametrize("sonar", ["pioneer"])
def test_noisy_sonar_corners_within_20cm(sonar):
    found = _circle_box(sonar)
    assert len(found) == 4
    per_truth, per_found = _errors(found)
    assert per_truth.max() < 0.20 and per_found.max() < 0.20, per_truth
