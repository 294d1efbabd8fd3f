"""Sonar reflexes shared by the agents (ARIA sonar order: 0 left ... 7 right, 8-15 rear).

The Pioneer ring has two side pairs facing straight out: 0/15 on the left and 7/8 on the
right, 0.226 m apart along the body; their difference gives the wall's angle to the robot.
"""

from __future__ import annotations

import math

import numpy as np

from cogmap_env import robot

FRONT = [2, 3, 4, 5]
LEFT = [0, 1]
RIGHT = [6, 7]
#: Side pairs (front, rear transducer) and their lateral offset from the centreline (m).
SIDE_PAIRS = {"right": (7, 8), "left": (0, 15)}
SIDE_OFFSET = 0.136
#: The +/-50 deg transducers (1 left, 6 right): lateral offset (m) and sin of their angle.
DIAGONAL = {"right": 6, "left": 1}
DIAGONAL_OFFSET = 0.119
DIAGONAL_SIN = math.sin(math.radians(50.0))
PAIR_BASELINE = float(robot.SONAR_POSES[0, 0] - robot.SONAR_POSES[15, 0])


def heading_error(target: float, heading: float) -> float:
    """Signed angle (rad) to turn from `heading` to `target`, in [-pi, pi]."""
    return math.remainder(target - heading, math.tau)


def front_distance(sonar: np.ndarray) -> float:
    """Distance (m) to the nearest echo ahead (sonars 2-5, +/-30 deg), from the body front."""
    return float(np.min(sonar[FRONT]))


def avoid(sonar: np.ndarray, stop: float = 0.5) -> np.ndarray | None:
    """An escape action when something is closer than `stop` (m) ahead, else None.

    Turns in place toward the side with more room.
    """
    if front_distance(sonar) >= stop:
        return None
    left_room = float(np.mean(sonar[LEFT]))
    right_room = float(np.mean(sonar[RIGHT]))
    return np.array([0.0, 1.0 if left_room >= right_room else -1.0])


def side_wall(sonar: np.ndarray, side: str, max_range: float = 2.0) -> tuple[float, float] | None:
    """(distance from the centreline m, angle rad) of the wall on `side`, or None if unseen.

    The angle is positive when the wall diverges ahead (the front transducer of the side
    pair reads farther than the rear one).
    """
    front, rear = SIDE_PAIRS[side]
    a, b = float(sonar[front]), float(sonar[rear])
    if a > max_range and b > max_range:
        return None
    if a > max_range or b > max_range:
        return min(a, b) + SIDE_OFFSET, 0.0
    return 0.5 * (a + b) + SIDE_OFFSET, math.atan2(a - b, PAIR_BASELINE)


def follow_wall(
    sonar: np.ndarray, side: str = "right", distance: float = 0.55, speed: float = 0.7
) -> tuple[np.ndarray, str]:
    """One step of wall following: (action, event).

    Keeps the wall on `side` at `distance` (m, from the centreline) with a law on the
    distance and the wall angle; events: "concave" (wall ahead: turn away in place),
    "convex" (wall ended: arc around its end), "follow" (tracking), "lost" (no wall).
    """
    toward = -1.0 if side == "right" else 1.0  # sign of a turn toward the wall
    if front_distance(sonar) < distance + 0.05:
        return np.array([0.0, -toward]), "concave"
    wall = side_wall(sonar, side)
    diagonal = float(sonar[DIAGONAL[side]])
    if wall is None:  # the wall ended: arc around its end with radius ~ distance
        v = 0.25
        w = v * robot.MAX_SPEED / (distance * robot.MAX_TURN_RATE)
        return np.array([v, toward * min(w, 1.0)]), "convex"
    d, angle = wall
    # angle > 0: the wall diverges ahead, so turn toward it; err > 0: too far, turn toward it
    err = float(np.clip(d - distance, -0.4, 0.4))
    turn = toward * (2.0 * err + 1.5 * angle)
    if diagonal < 0.7 * (distance - DIAGONAL_OFFSET) / DIAGONAL_SIN:  # wall ahead-side
        turn -= toward * 0.6
    v = speed * (1.0 - min(abs(turn), 1.0) * 0.6)
    return np.array([v, float(np.clip(turn, -1.0, 1.0))]), "follow"
