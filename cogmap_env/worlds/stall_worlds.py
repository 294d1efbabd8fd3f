"""Worlds written for issue 17 (baselines that stall): open halls, shared obstacles, clutter.

Each builder returns a `World` with default starts for up to 3 robots (n robots take the
first n). Used by `tests/agents/test_stall_baselines.py` and `benchmarks/stall_baselines.py`.
"""

from __future__ import annotations

import math

from cogmap_env.worlds.world import World


def open_hall() -> World:
    """A bare 20 x 14 m hall, robots starting in a corner facing along the long wall."""
    return World.from_dict(
        {
            "name": "open_hall",
            "bounds": [0, 0, 20, 14],
            "starts": [[0.8, 0.8, 0.0], [0.8, 2.0, 0.0], [2.0, 0.8, math.pi / 2]],
        }
    )


def pillar_hall() -> World:
    """A 20 x 14 m hall with a 4 x 3 grid of 0.5 m pillars, starts in opposite corners."""
    pillars = [
        [x - 0.25, y - 0.25, x + 0.25, y + 0.25]
        for x in (4.0, 8.0, 12.0, 16.0)
        for y in (3.5, 7.0, 10.5)
    ]
    return World.from_dict(
        {
            "name": "pillar_hall",
            "bounds": [0, 0, 20, 14],
            "rectangles": pillars,
            "starts": [[0.8, 0.8, 0.0], [19.2, 13.2, math.pi], [0.8, 13.2, -math.pi / 2]],
        }
    )


def two_rooms() -> World:
    """Two 8 x 7 m rooms joined by a 1 m door in the middle of a 0.2 m wall, a box in each."""
    return World.from_dict(
        {
            "name": "two_rooms",
            "bounds": [0, 0, 16.2, 7],
            "rectangles": [
                [8.0, 0.0, 8.2, 3.0],
                [8.0, 4.0, 8.2, 7.0],
                [3.0, 2.5, 4.5, 4.0],
                [11.5, 3.0, 13.0, 4.5],
            ],
            "starts": [[1.0, 1.0, 0.0], [1.0, 6.0, 0.0], [15.2, 1.0, math.pi]],
        }
    )


def ring_corridor() -> World:
    """A 1.5 m wide corridor around a 9 x 7 m block (outer 12 x 10 m)."""
    return World.from_dict(
        {
            "name": "ring_corridor",
            "bounds": [0, 0, 12, 10],
            "rectangles": [[1.5, 1.5, 10.5, 8.5]],
            "starts": [[0.75, 0.75, 0.0], [11.25, 9.25, math.pi], [0.75, 9.25, -math.pi / 2]],
        }
    )


def cluttered_room() -> World:
    """A 10 x 8 m room with 12 boxes (0.4-1.2 m), gaps of 0.9-1.5 m between them."""
    boxes = [
        [1.5, 1.5, 2.3, 2.1],
        [3.4, 1.0, 3.9, 2.2],
        [5.2, 1.6, 6.4, 2.2],
        [7.6, 1.2, 8.2, 1.8],
        [1.2, 3.4, 1.8, 4.4],
        [2.9, 3.3, 4.1, 3.8],
        [5.3, 3.4, 5.8, 4.6],
        [7.0, 3.1, 8.0, 3.7],
        [2.0, 5.6, 2.8, 6.4],
        [4.0, 5.2, 4.6, 6.6],
        [5.9, 5.9, 7.1, 6.4],
        [8.3, 5.0, 8.8, 6.0],
    ]
    return World.from_dict(
        {
            "name": "cluttered_room",
            "bounds": [0, 0, 10, 8],
            "rectangles": boxes,
            "starts": [[0.6, 0.6, 0.0], [9.4, 7.4, math.pi], [0.6, 7.4, 0.0]],
        }
    )


WORLDS = {
    "open_hall": open_hall,
    "pillar_hall": pillar_hall,
    "two_rooms": two_rooms,
    "ring_corridor": ring_corridor,
    "cluttered_room": cluttered_room,
}


def box_beside_start() -> World:
    """A 6 x 6 m room, a 2.5 x 0.5 m box along the right side of a robot facing +x: its
    right sonars read about 0.15 m, so every turn to the right swings it toward the box."""
    return World.from_dict(
        {
            "name": "box_beside_start",
            "bounds": [0, 0, 6, 6],
            "rectangles": [[0.5, 2.05, 3.0, 2.7]],
            "starts": [[1.0, 3.0, 0.0], [4.5, 5.0, math.pi], [4.5, 1.0, math.pi]],
        }
    )


def narrow_doors() -> World:
    """Three 5 x 6 m rooms in a row joined by 0.9 m doors (0.15 m walls), robots starting in
    the left room: sonar echo arcs close such a door in a robot's own map."""
    return World.from_dict(
        {
            "name": "narrow_doors",
            "bounds": [0, 0, 15.3, 6],
            "rectangles": [
                [5.0, 0.0, 5.15, 2.55],
                [5.0, 3.45, 5.15, 6.0],
                [10.15, 0.0, 10.3, 3.5],
                [10.15, 4.4, 10.3, 6.0],
            ],
            "starts": [[1.0, 1.0, 0.0], [1.0, 5.0, 0.0], [2.5, 3.0, math.pi / 2]],
        }
    )


def door_jamb() -> World:
    """An 8 x 6 m room split by a 0.2 m wall at x = 2.1 m with a 1 m door 0.6 m above the
    bottom wall: a right-hand wall follower starting in the bottom-left corner meets the
    0.6 m jamb's end, which its sonars miss (specular), and the `SafetyFilter` holds it still
    there (2.4 m driven in 1,000 steps before it detected that)."""
    return World.from_dict(
        {
            "name": "door_jamb",
            "bounds": [0, 0, 8, 6],
            "rectangles": [[2.1, 0.0, 2.3, 0.6], [2.1, 1.6, 2.3, 6.0]],
            "starts": [[0.65, 0.65, 0.0], [6.0, 5.0, math.pi], [6.0, 1.0, math.pi]],
        }
    )


def door_between_rooms() -> World:
    """Two 5 x 5 m rooms joined by a 1 m door in the middle of a 0.15 m wall, robots starting
    in the left room: echo arcs close the door in the frontier agent's grid, and the random
    wander it fell back on found the door in 1,000-1,300 steps (coverage 0.24-0.29 at 1,500
    steps, seeds 0-2)."""
    return World.from_dict(
        {
            "name": "door_between_rooms",
            "bounds": [0, 0, 10.15, 5],
            "rectangles": [[5.0, 0.0, 5.15, 2.0], [5.0, 3.0, 5.15, 5.0]],
            "starts": [[1.0, 1.0, 0.0], [1.0, 4.0, 0.0], [2.5, 2.5, math.pi / 2]],
        }
    )


def bare_hall() -> World:
    """A bare 12 x 10 m hall, robots starting in opposite corners: a wall follower at 0.55 m
    maps a band of about 0.4 m along the walls (the far walls return no echo), 0.17 of the
    hall in 1,200 steps."""
    return World.from_dict(
        {
            "name": "bare_hall",
            "bounds": [0, 0, 12, 10],
            "starts": [[0.8, 0.8, 0.0], [11.2, 9.2, math.pi], [0.8, 9.2, -math.pi / 2]],
        }
    )
