"""The boundary follower's cruise speed (agents/reactive.py) in real Pymunk worlds."""

from __future__ import annotations

import numpy as np

import cogmap_env
from cogmap_env.agents import make_policy
from cogmap_env.agents.reactive import CRUISE_AFTER, WallFollowing
from cogmap_env.worlds.stall_worlds import open_hall
from cogmap_env.worlds.world import World


def _follow(rectangles: list, start: tuple[float, float, float], steps: int):
    """Commanded speeds and distances driven (m) of a left follower with a cruise speed."""
    world = World.from_dict(
        {"name": "follow", "bounds": [0.0, 0.0, 12.0, 6.0], "rectangles": rectangles}
    )
    env = cogmap_env.parallel_env(world=world, n_robots=1, max_cycles=steps)
    obs, _ = env.reset(seed=0, options={"start_poses": [start]})
    follower = WallFollowing("left", 0.55, 0.7, cruise_speed=0.9)
    speeds, driven, begin = [], [], np.array(start[:2])
    while env.agents:
        action, _ = follower.step(obs["robot_0"][:16], obs["robot_0"][16:19])
        speeds.append(float(action[0]))
        driven.append(float(np.hypot(*(env.robot_poses()[0][:2] - begin))))
        obs, *_ = env.step({"robot_0": action})
    return np.array(speeds), np.array(driven), env


def test_cruises_along_a_long_wall_after_tracking_it() -> None:
    # the room's north wall 0.55 m to the left, 10 m of it ahead
    speeds, driven, env = _follow([], (1.0, 5.45, 0.0), 150)
    assert speeds[driven < CRUISE_AFTER - 0.1].max() <= 0.7
    assert speeds[driven > CRUISE_AFTER + 0.3].max() > 0.8
    assert env.physics.wall_collisions.tolist() == [0]


def test_does_not_cruise_along_a_short_box_face() -> None:
    # a 1.2 m box face 0.55 m to the left: too short to cruise, then a convex corner
    speeds, driven, env = _follow([[4.0, 3.0, 5.2, 4.0]], (4.1, 2.45, 0.0), 150)
    assert driven.max() > 1.0  # it followed the face
    assert speeds.max() <= 0.7
    assert env.physics.wall_collisions.tolist() == [0]


def test_alternate_sides_split_a_wall_between_two_followers() -> None:
    """`wall?side=alternate`: robot 0 keeps the wall on its right, robot 1 on its left. From one
    corner of the open hall two same-side followers trail each other round the same wall;
    alternating, they take it from both ends and map more of the hall in 1,500 steps."""

    def coverage(spec: str) -> float:
        env = cogmap_env.parallel_env(world=open_hall(), n_robots=2, max_cycles=1500)
        team = make_policy(spec)
        obs, infos = env.reset(seed=0)
        team.reset(0)
        while env.agents:
            obs, _, _, _, infos = env.step(team.act(obs, infos))
        assert [team.controller(a).side for a in ("robot_0", "robot_1")] == (
            ["right", "left"] if spec.endswith("alternate") else ["right", "right"]
        )
        return infos["robot_0"]["cogmap_episode"]["coverage"]

    # 0.127 against 0.061 when followers kept to 0.55 m; following farther out in the open
    # hall (1.5 m more once the inner side is open) the same-side pair maps 0.177, the
    # alternating one 0.257
    assert coverage("wall?side=alternate") > 1.2 * coverage("wall")
