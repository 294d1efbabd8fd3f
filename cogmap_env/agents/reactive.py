"""Shared sonar reflexes of the reactive agents (ARIA sonar order: 0 left ... 7 right)."""

from __future__ import annotations

import math

import numpy as np

FRONT = [2, 3, 4, 5]
LEFT = [0, 1]
RIGHT = [6, 7]


def heading_error(target: float, heading: float) -> float:
    """Signed angle (rad) to turn from `heading` to `target`, in [-pi, pi]."""
    return math.remainder(target - heading, math.tau)


def avoid(sonar: np.ndarray, stop: float = 0.5) -> np.ndarray | None:
    """An escape action when something is closer than `stop` (m) ahead, else None.

    Turns in place toward the side with more room.
    """
    if float(np.min(sonar[FRONT])) >= stop:
        return None
    left_room = float(np.mean(sonar[LEFT]))
    right_room = float(np.mean(sonar[RIGHT]))
    return np.array([0.0, 1.0 if left_room >= right_room else -1.0])
