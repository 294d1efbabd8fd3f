"""Issue 17: baselines that do not stall, each on a world written for its situation.

Real episodes (Pymunk, the env's sonar and odometry, net coverage); thresholds sit well
below the measured figures (in comments) and far above the stalled ones.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import cogmap_env
from cogmap_env.agents import make_policy, run_episode
from cogmap_env.agents.frontier import Frontier
from cogmap_env.agents.reactive import SafetyFilter
from cogmap_env.agents.shield import Shield
from cogmap_env.agents.wall_follower import WallFollowerController
from cogmap_env.observation import POSE, SONAR
from cogmap_env.worlds.stall_worlds import (
    bare_hall,
    box_beside_start,
    cluttered_room,
    door_between_rooms,
    door_jamb,
    narrow_doors,
    open_hall,
    pillar_hall,
    ring_corridor,
    two_rooms,
)


def _episode(world, policy, robots=2, steps=1500, seed=0, **env_kwargs):
    env = cogmap_env.parallel_env(world=world, n_robots=robots, max_cycles=steps, **env_kwargs)
    return env, run_episode(env, policy, seed=seed)


def _per_robot_distance(env) -> list[float]:
    return [float(d) for d in env.unwrapped.distance]


def test_frontier_leaves_a_corner_start_in_an_open_hall():
    # stalled: every frontier rejected at step 0, the robot stopped (0.5 m, coverage 0.006
    # in the pillar hall, no gain from step 0 on); now it plans at once and covers the hall
    # (coverage 0.20 / 0.26 at 1,500 steps with free rays to 1.5 m, longest stall 28 / 161)
    policy = Frontier()
    env = cogmap_env.parallel_env(world=open_hall(), n_robots=2, max_cycles=1500)
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    for _ in range(30):
        obs, *_, infos = env.step(policy.act(obs, infos))
    assert not any(r.finished for r in policy._robots.values())
    for world in (open_hall(), pillar_hall()):
        env, result = _episode(world, Frontier())
        assert min(_per_robot_distance(env)) > 20.0, world.name
        assert result.metrics["coverage"] > 0.15, world.name
        assert result.metrics["stalled"] < 500, world.name


def test_frontier_leaves_a_room_whose_doors_its_map_closed():
    # stalled: echo arcs closed the 0.9 m doors in each robot's own grid, every frontier
    # left (slivers along the walls) was unreachable, the robots wandered in the first room
    # for good (coverage 0.132 / 0.151, seeds 0 / 1); after 10 failed plans in a row they
    # now wander like the random walk and get through (0.323 / 0.323)
    _, result = _episode(narrow_doors(), Frontier(), steps=3000)
    assert result.metrics["coverage"] > 0.22


def test_frontier_follows_walls_through_a_door_its_map_closed():
    # stalled: with no reachable frontier the robots wandered at random in the left room
    # (coverage 0.24-0.29 at 1,500 steps, stalls 740-1,280, seeds 0-2); after 10 failed
    # plans they now follow the walls for 300 steps, which takes them through the door
    # (0.43-0.44, stalls 350-410)
    _, result = _episode(door_between_rooms(), Frontier(), steps=1500)
    assert result.metrics["coverage"] > 0.36
    assert result.metrics["stalled"] < 700


def test_frontier_grid_does_not_clear_through_a_held_wall():
    # a no-echo reading stops at cells the grid holds occupied (specular misses of corridor
    # walls put frontiers behind them, where the robot drove for the rest of the episode)
    policy = Frontier()
    model = policy.model
    L = np.zeros((60, 60))
    L[:, 40] = 3.0  # a wall 1 m ahead of a robot at x = 3 m (origin 0, 0.1 m cells)
    ranges = np.full(16, 5.0)
    model.update(L, (0.0, 0.0), 0.1, np.array([3.0, 3.0, 0.0]), ranges)
    assert L[30, 35] < 0.0  # cleared in front of the wall
    assert np.all(L[:, 41:] == 0.0)  # nothing beyond it


def test_wall_followers_leave_a_box_they_closed():
    # stalled: two followers 0.6 m apart circling one box for good (no gain after ~860, a
    # stall of ~1,140 steps); now 0.19 at 2,000 steps (free rays to 1.5 m), longest stall 297
    env, result = _episode(pillar_hall(), make_policy("wall"), steps=2000)
    assert result.metrics["coverage"] > 0.15
    assert result.metrics["stalled"] < 600
    assert min(_per_robot_distance(env)) > 40.0


def test_lone_wall_follower_keeps_moving_in_clutter():
    # stalled: 6 m driven in 3,000 steps at a box; now it leaves closed boxes
    env, result = _episode(cluttered_room(), make_policy("wall"), robots=1, steps=2000)
    assert _per_robot_distance(env)[0] > 30.0
    assert result.metrics["coverage"] > 0.25


def test_wall_follower_is_not_held_at_a_door_jamb():
    # stalled: the follower met the jamb's end (missed by its sonars), the SafetyFilter held
    # it still and it repeated its command for good (2.4 m driven, coverage 0.077 in 1,000
    # steps, seeds 0-2); now it backs off after 30 steps held, follows on, and leaves toward
    # open space when held there again: 16-21 m, coverage 0.19-0.48
    for seed in (0, 1):
        env, result = _episode(door_jamb(), make_policy("wall"), robots=1, steps=1000, seed=seed)
        assert _per_robot_distance(env)[0] > 10.0
        assert result.metrics["coverage"] > 0.12


def test_closed_loop_around_a_box_is_left():
    ctl = WallFollowerController("right", rng=np.random.default_rng(0))
    ctl.found = True
    # a square path of 1.5 m sides around a box on the right, driven twice
    side = np.linspace(0.0, 1.5, 16)[:-1]
    square = np.vstack(
        [
            np.column_stack([side, np.zeros_like(side)]),
            np.column_stack([np.full_like(side, 1.5), -side]),
            np.column_stack([1.5 - side, np.full_like(side, -1.5)]),
            np.column_stack([np.zeros_like(side), side - 1.5]),
        ]
    )
    closed = [ctl._closed(np.array([x, y, 0.0])) for x, y in np.vstack([square, square[:3]])]
    assert not any(closed[: len(square) - 5])  # not before the lap comes round
    assert any(closed)


def test_safety_filter_lets_a_robot_slide_off_a_wall_it_is_pressed_to():
    # the random walk in the cluttered room stood beside a box (0.1 m clearance) for
    # hundreds of steps: every turn swung a corner closer, so the filter held it still
    f = SafetyFilter()
    sonar = np.full(16, 5.0)
    sonar[[0, 15]] = 0.2  # a wall along the left side
    sonar[[1, 14]] = 0.25
    pose = np.zeros(3)
    for _ in range(5):
        out = f.filter(sonar, pose, np.array([0.0, -1.0]))  # turn right in place
    assert np.any(np.abs(out) > 0.05)
    assert f.clearance > 0.05


def test_random_walk_keeps_driving_in_a_cluttered_room():
    # stalled: 16 m driven, no coverage gain after step 351 (before: robots stood for
    # 500+ steps); measured 55-60 m for the team in 3,000 steps
    env, result = _episode(cluttered_room(), make_policy("random"), steps=2000, seed=0)
    assert sum(_per_robot_distance(env)) > 30.0
    assert result.metrics["coverage"] > 0.2


def test_shield_does_not_pin_a_policy_to_a_wall():
    # a policy that always steers into the wall on its right, behind the shield, in the
    # ring corridor: the shield used to hold it still once inside its margin
    shield = Shield()
    env = cogmap_env.parallel_env(world=ring_corridor(), n_robots=1, max_cycles=600)
    obs, _ = env.reset(seed=0)
    moved_late = 0.0
    for t in range(600):
        actions = shield.filter(obs, {a: np.array([0.6, -0.6]) for a in obs})
        obs, *_ = env.step(actions)
        if t == 300:
            start = env.unwrapped.distance[0]
    moved_late = env.unwrapped.distance[0] - start
    assert moved_late > 3.0


def test_safety_filter_does_not_hold_a_robot_still_for_good():
    # a command that keeps turning toward a box 0.15 m beside the robot (the frontier
    # agent's wander did so for 2,400 steps in generated:rooms#1): standing still was the
    # nearest safe candidate every step; 0.18 m driven in 600 steps before, 5.6 m now
    env = cogmap_env.parallel_env(world=box_beside_start(), n_robots=1, max_cycles=600)
    obs, _ = env.reset(seed=0)
    f = SafetyFilter(hold_steps=30)  # the shield's setting
    for _ in range(600):
        o = obs["robot_0"]
        obs, *_ = env.step({"robot_0": f.filter(o[SONAR], o[POSE], np.array([0.6, -0.55]))})
    assert env.unwrapped.distance[0] > 2.0
    assert env.unwrapped.physics.wall_collisions.sum() == 0


def test_wall_followers_leave_the_walls_of_an_open_hall():
    # stalled: each follower drove round the 64 m of hall walls for the whole episode
    # (coverage 0.079 / 0.112 at 3,000 steps, seeds 0 / 1: no gain on the second lap);
    # now a closed lap is left and so is a wall it left before (0.17 at seed 0)
    env, result = _episode(open_hall(), make_policy("wall"), steps=3000)
    assert result.metrics["coverage"] > 0.13


def test_wall_follower_widens_its_offset_in_a_bare_hall():
    # stalled: along the walls at 0.55 m the follower mapped a 0.4 m band and a second lap
    # nothing (coverage 0.17 at 1,200 steps, one robot, seeds 0-2); now it follows 1.5 m
    # farther out once the inner side is open for 5 m, and again after each closed lap
    # (0.37-0.40)
    env, result = _episode(bare_hall(), make_policy("wall"), robots=1, steps=1200)
    assert result.metrics["coverage"] > 0.3
    assert _per_robot_distance(env)[0] > 25.0


def test_shielded_ppo_is_not_pinned_in_the_ring_corridor():
    # the bundled PPO explorer drives into the corridor walls (about 290 collisions in 3,000
    # steps); behind the shield it stood still (1.4 m driven, coverage 0.025), now the
    # shield turns it away after 30 steps held (41 m, 0.22 at 3,000 steps, seed 0); the
    # explorer of the fast recipe (32 batched worlds) drives faster: 187-198 m, coverage
    # 0.15-0.24 and 0-1 wall collisions behind the shield (seeds 0-2; 1 at seed 0)
    env, result = _episode(ring_corridor(), make_policy("ppo:bundled?shield=1"), steps=3000)
    assert sum(_per_robot_distance(env)) > 15.0
    assert result.metrics["coverage"] > 0.1
    assert result.metrics["wall_collisions"] <= 1


@pytest.mark.slow
def test_paper_agent_heading_and_collisions_in_the_pillar_hall_and_two_rooms():
    # issue: one of 3 robots 39-52 deg off from step 2,500, 7 wall collisions in 2 episodes
    # in each world; measured now: at most 14 deg, 0-1 collisions per episode
    env = cogmap_env.parallel_env(
        world=pillar_hall(), n_robots=3, max_cycles=3000, random_starts=True
    )
    policy = make_policy("paper")
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    starts = np.array(env.unwrapped.start_poses)
    worst = 0.0
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
        truth = env.unwrapped.robot_poses()
        for i, a in enumerate(env.unwrapped.possible_agents):
            err = math.remainder(
                policy._controllers[a].pose[2] - truth[i][2] + starts[i][2], math.tau
            )
            worst = max(worst, abs(math.degrees(err)))
    assert worst < 25.0
    assert infos["robot_0"]["cogmap_episode"]["wall_collisions"] <= 2
    _, result = _episode(two_rooms(), make_policy("paper"), steps=3000)
    assert result.metrics["wall_collisions"] <= 2
    assert result.metrics["coverage"] > 0.3
