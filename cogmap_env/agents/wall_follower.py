"""Wall follower: keep a wall on one side at a fixed distance (right-hand rule by default)."""

from __future__ import annotations

import numpy as np

from cogmap_env.agents.base import ControllerTeam


class WallFollowerController:
    """One robot following the wall on `side` ("right" or "left") at `distance` metres.

    Drives straight until it meets a wall, then keeps the side sonars (7/6 on the right,
    0/1 on the left) at `distance` with a proportional law, turning away from walls ahead.
    """

    def __init__(self, side: str = "right", distance: float = 0.6) -> None:
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        self.sign = -1.0 if side == "right" else 1.0  # turning toward the wall
        self.side = [7, 6] if side == "right" else [0, 1]
        self.distance = distance
        self.found = False

    def act(self, obs: np.ndarray) -> np.ndarray:
        sonar = obs[:16]
        front = float(np.min(sonar[2:6]))
        side = float(min(sonar[self.side[0]], sonar[self.side[1]] * 0.77))  # 50 deg beam
        if front < self.distance + 0.2:
            self.found = True
            return np.array([0.0, -self.sign])  # turn away from the wall ahead
        if not self.found:
            self.found = side < self.distance + 0.5
            return np.array([0.8, 0.0])
        error = float(np.clip(side - self.distance, -0.5, 1.0))
        turn = float(np.clip(self.sign * 2.0 * error, -1.0, 1.0))
        speed = 0.8 if abs(error) < 0.3 else 0.4
        return np.array([speed, turn])


class WallFollower(ControllerTeam):
    """Team of independent wall followers."""

    def __init__(self, side: str = "right", distance: float = 0.6) -> None:
        super().__init__(lambda agent, rng: WallFollowerController(side, distance))
