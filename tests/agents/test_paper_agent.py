"""The paper agent (issue 6) with the default sensors (sonar and odometry "pioneer")."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents.heading_filter import HeadingFilter
from cogmap_env.agents.paper import Loop, PaperAgent, PaperConfig, PaperRobot
from cogmap_env.merging import merge, true_relative_transform
from cogmap_env.merging.geometry import apply, transform_error
from cogmap_env.worlds.world import World


def _run(world: str, n: int, seed: int, steps: int = 3000):
    env = cogmap_env.parallel_env(world=world, n_robots=n, max_cycles=steps)
    agent = PaperAgent()
    obs, infos = env.reset(seed=seed)
    agent.reset(seed)
    actions = []
    while env.agents:
        act = agent.act(obs, infos)
        actions.append(np.stack([act[a] for a in sorted(act)]))
        env.seen_poses = env.robot_poses()  # the true poses of the observations just used
        obs, _, _, _, infos = env.step(act)
    return env, agent, np.array(actions)


def _true_corners(env) -> np.ndarray:
    return np.array(
        [
            c
            for x0, y0, x1, y1 in env.world.rectangles
            for c in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        ]
    )


def test_deterministic_for_a_seed() -> None:
    _, _, a = _run("paper_two_robots", 2, seed=5, steps=400)
    _, _, b = _run("paper_two_robots", 2, seed=5, steps=400)
    assert np.array_equal(a, b)


def test_full_episode_single_no_wall_collisions_and_heading_held() -> None:
    env, agent, _ = _run("paper_single", 1, seed=0)
    assert env.physics.wall_collisions.tolist() == [0]
    assert env.distance[0] > 30.0  # it never froze
    assert env.mapper.coverage > 0.4  # net coverage of the BeamModel map (README Metrics)
    # the heading filter keeps the estimate close to the truth (world = start o estimate)
    robot = agent._controllers["robot_0"]
    true = env.seen_poses[0]
    err = math.remainder(env.start_poses[0][2] + robot.pose[2] - true[2], math.tau)
    assert abs(err) < math.radians(6.0)


@pytest.fixture(scope="module")
def two_robots():
    return _run("paper_two_robots", 2, seed=0)


@pytest.mark.slow
def test_two_robots_full_episode_no_wall_collisions(two_robots) -> None:
    env, _, _ = two_robots
    assert env.physics.wall_collisions.tolist() == [0, 0]
    assert env.distance.min() > 30.0


@pytest.mark.slow
def test_two_robots_maps_merge_near_the_true_relative_pose(two_robots) -> None:
    """The two maps agree well enough that the merger's best transform (grid-correlation
    fallback, ICP-refined) is the true relative start pose: 0.14-0.27 m and 0.3-1.6 deg off
    on 7 of seeds 0-7 (on seed 3 it is the world's point-symmetric twin, 180 deg off, and
    accepted: a rectangular room with boxes is ambiguous). The merge is refused as ambiguous
    on 2 seeds and accepted on 6, 5 of them right; the test checks the geometry, not the
    acceptance."""
    env, agent, _ = two_robots
    maps = list(agent.maps().values())
    result = merge(maps[0], maps[1], correlation="fallback")
    assert result.transform is not None
    err = transform_error(
        result.transform, true_relative_transform(env.start_poses[0], env.start_poses[1])
    )
    assert err[0] < 0.4 and err[1] < math.radians(3.0)


@pytest.mark.slow
def test_two_robots_each_close_a_loop_around_an_obstacle(two_robots) -> None:
    """The boxes stand 1.5 m from the room's walls: following a box's face keeps the robot
    within 0.4 m of the room loop's path, which must not end the follow as a retrace (before
    the fix neither robot closed an obstacle on seed 0)."""
    _, agent, _ = two_robots
    for robot in agent._controllers.values():
        assert any(loop.around_obstacle for loop in robot.loops)


def test_retrace_is_the_same_boundary_not_a_nearby_path() -> None:
    cfg = PaperConfig()
    robot = PaperRobot(cfg, np.random.default_rng(0))
    # a closed clockwise loop 0.55 m inside the walls of a 6 x 4 m room (left follow)
    ring = [(0.55, 0.55), (0.55, 3.45), (5.45, 3.45), (5.45, 0.55), (0.55, 0.55)]
    path = np.vstack([np.linspace(a, b, 60, endpoint=False) for a, b in zip(ring[:-1], ring[1:])])
    robot.loops.append(Loop(path, closed=True, side="left", distance=0.55))
    assert robot.loops[0].closed and not robot.loops[0].around_obstacle
    # back on the room's west wall, going the same way: a retrace
    assert robot._on_closed_loop(np.array([0.6, 2.0, math.pi / 2]))
    # 0.35 m from the loop's path, but following a box face 1.5 m above the south wall
    assert not robot._on_closed_loop(np.array([3.0, 0.9, 0.0]))


def _lay_follow_path(robot: PaperRobot, points: np.ndarray) -> int | None:
    """Drive `robot`'s follow bookkeeping along `points` (K, 2); the loop start found."""
    robot._start_follow(np.array([*points[0], 0.0]))
    for p in points[1:]:
        robot.follow_length += math.dist(robot.follow_path[-1], p)
        robot.follow_path.append(np.asarray(p))
        robot.follow_arc.append(robot.follow_length)
        robot.follow_marks.append(0)
    return robot._cycle_start(points[-1])


def test_a_curl_of_the_path_does_not_close_a_loop() -> None:
    robot = PaperRobot(PaperConfig(), np.random.default_rng(0))
    straight = np.column_stack([np.arange(0.0, 2.0, 0.05), np.zeros(40)])
    a = np.linspace(-math.pi / 2, 1.5 * math.pi, 64)
    curl = np.column_stack([2.0 + 0.5 * np.cos(a), 0.5 + 0.5 * np.sin(a)])  # 3.1 m, 0.8 m^2
    assert _lay_follow_path(robot, np.vstack([straight, curl])) is None
    side = np.arange(0.0, 2.0, 0.05)
    square = np.vstack(
        [
            np.column_stack([side, np.zeros_like(side)]),
            np.column_stack([np.full_like(side, 2.0), side]),
            np.column_stack([2.0 - side, np.full_like(side, 2.0)]),
            np.column_stack([np.zeros_like(side), 2.0 - side]),
            [[0.0, 0.0]],
        ]
    )
    assert _lay_follow_path(robot, square) == 0


@pytest.mark.slow
def test_two_robots_corner_maps_overlap(two_robots) -> None:
    """At least 3 corners of robot 0's map lie within 30 cm of robot 1's, in the world
    frame (true start poses): the room's concave corners and the boxes both closed. Seeds
    0-7 give 4, 4, 1, 2, 5, 5, 3, 5 (6 of 8 pass); each map is 0.1-0.3 m off in the world
    (position drift, a 0.6 deg median axis error) and in 3,000 steps the two robots close
    the same box on 4 of the 8."""
    env, agent, _ = two_robots
    corners = []
    for i, cmap in enumerate(agent.maps().values()):
        pts = np.array([c.pos for c in cmap.corner_map().corners]).reshape(-1, 2)
        corners.append(apply(env.start_poses[i], pts))
    d = np.hypot(*(corners[0][:, None, :] - corners[1][None, :, :]).transpose(2, 0, 1))
    assert int((d.min(axis=1) < 0.3).sum()) >= 3


def test_closes_a_loop_around_an_obstacle_with_its_corners() -> None:
    env, agent, _ = _run("paper_single", 1, seed=0)
    robot = agent._controllers["robot_0"]
    truth = _true_corners(env)
    good = 0
    for loop in robot.loops:
        if not loop.around_obstacle or loop.corners is None or len(loop.corners) < 4:
            continue
        w = apply(env.start_poses[0], loop.corners)
        d = np.hypot(w[:, None, 0] - truth[None, :, 0], w[:, None, 1] - truth[None, :, 1])
        good += int((d.min(axis=1) < 0.2).sum() >= 4)
    assert good >= 1


@pytest.mark.parametrize("heading", [0.0, 0.3])
def test_map_axes_fixed_from_the_first_walls(heading: float) -> None:
    """The side pairs' first wall sightings fix the map's orientation within 2 deg (the
    map's own lines froze it up to 5-9 deg off, with the heading drift of their time)."""
    env = cogmap_env.parallel_env(world="paper_single", n_robots=1, max_cycles=400)
    agent = PaperAgent()
    obs, infos = env.reset(seed=0, options={"start_poses": [(1.0, 0.65, heading)]})
    agent.reset(0)
    while env.agents:
        obs, _, _, _, infos = env.step(agent.act(obs, infos))
    rect = agent._controllers["robot_0"].cmap.rectifier
    assert rect.frozen
    assert abs(math.remainder(rect.theta + heading, math.pi / 2)) < math.radians(2.0)


LONE_BOX = World.from_dict(
    {"bounds": [0, 0, 8, 8], "rectangles": [[3.0, 3.0, 5.0, 4.5]], "starts": [[1.2, 3.95, 0.3]]}
)


@pytest.mark.parametrize("seed", [0, 1])
def test_closes_the_loop_around_a_lone_box_and_maps_its_corners(seed: int) -> None:
    env = cogmap_env.parallel_env(world=LONE_BOX, n_robots=1, max_cycles=1500)
    agent = PaperAgent()
    obs, infos = env.reset(seed=seed)
    agent.reset(seed)
    robot = agent._controllers
    while env.agents:
        obs, _, _, _, infos = env.step(agent.act(obs, infos))
        loops = robot["robot_0"].loops
        if loops and loops[-1].around_obstacle:
            break
    loop = robot["robot_0"].loops[-1]
    assert loop.around_obstacle and loop.reason == "closed"
    assert env.physics.wall_collisions.tolist() == [0]
    truth = _true_corners(env)
    w = apply(env.start_poses[0], loop.corners)
    d = np.hypot(w[:, None, 0] - truth[None, :, 0], w[:, None, 1] - truth[None, :, 1])
    assert len(w) == 4 and sorted(d.argmin(axis=1).tolist()) == [0, 1, 2, 3]
    assert d.min(axis=1).max() < 0.2


def test_heading_filter_relocks_after_a_slip() -> None:
    """Residuals beyond the gate that keep agreeing mean the heading slipped: it jumps back;
    scattered ones (clutter) do not move it."""
    rng = np.random.default_rng(0)
    kf = HeadingFilter()
    heading = 0.0
    for _ in range(19):
        heading = kf.correct(heading, math.radians(25.0 + rng.normal(0.0, 3.0)))
    assert heading == 0.0
    for _ in range(5):
        heading = kf.correct(heading, math.radians(25.0 + rng.normal(0.0, 3.0)))
    assert abs(math.degrees(heading) + 25.0) < 2.0
    kf, heading = HeadingFilter(), 0.0
    for _ in range(100):
        heading = kf.correct(heading, math.radians(rng.choice([-1.0, 1.0]) * rng.uniform(15, 40)))
    assert heading == 0.0


def test_map_points_relaxed_after_holding_the_robot() -> None:
    cfg = PaperConfig()
    robot = PaperRobot(cfg, np.random.default_rng(0))
    held = (np.array([0.5, 0.0]), np.zeros(2), True)
    for _ in range(cfg.map_block_steps - 1):
        robot._watch_map_block(*held)
    assert robot.map_relaxed == 0
    robot._watch_map_block(np.array([0.5, 0.0]), np.array([0.3, 0.0]), True)  # it moved
    for _ in range(cfg.map_block_steps - 1):
        robot._watch_map_block(*held)
    assert robot.map_relaxed == 0
    robot._watch_map_block(*held)
    assert robot.map_relaxed == cfg.map_relaxed_steps
