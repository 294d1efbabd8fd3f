"""Wall follower: keep a wall on one side at a fixed distance (right-hand rule by default)."""

from __future__ import annotations

import numpy as np

from cogmap_env.agents.base import ControllerTeam
from cogmap_env.agents.reactive import SafetyFilter, WallFollowing, front_distance, side_wall


class WallFollowerController:
    """One robot following the wall on `side` ("right" or "left") at `distance` metres.

    Drives straight until it meets a wall, then follows it with `reactive.WallFollowing`;
    when the wall is lost it drives straight until it meets another.
    """

    def __init__(self, side: str = "right", distance: float = 0.55) -> None:
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        self.side = side
        self.distance = distance
        self.follower = WallFollowing(side, distance)
        self.safety = SafetyFilter()
        self.found = False

    def act(self, obs: np.ndarray) -> np.ndarray:
        sonar = obs[:16]
        if not self.found:
            near = side_wall(sonar, self.side, max_range=self.distance + 0.3) is not None
            self.found = near or front_distance(sonar) < self.distance + 0.3
            if not self.found:
                return np.array([0.8, 0.0])
        action, event = self.follower.step(sonar, obs[16:19])
        self.found = event != "lost"
        return self.safety.filter(sonar, obs[16:19], action)


class WallFollower(ControllerTeam):
    """Team of independent wall followers."""

    def __init__(self, side: str = "right", distance: float = 0.55) -> None:
        super().__init__(lambda agent, rng: WallFollowerController(side, distance))
