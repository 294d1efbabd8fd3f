"""Random walk: random headings held for random times, with sonar obstacle avoidance."""

from __future__ import annotations

import math

import numpy as np

from cogmap_env.agents.base import ControllerTeam
from cogmap_env.agents.reactive import SafetyFilter, avoid, heading_error, keep_off_flanks
from cogmap_env.observation import HEADING, POSE, SONAR


class RandomWalkController:
    """One robot: pick a random heading, turn to it, drive; avoid what the sonars see.

    A new heading is drawn every 20-80 steps (2-8 s) and whenever an obstacle blocks the way.
    """

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.target = 0.0
        self.hold = 0
        self.safety = SafetyFilter()

    def act(self, obs: np.ndarray) -> np.ndarray:
        sonar, heading = obs[SONAR], float(obs[HEADING])
        self.hold -= 1
        if self.hold <= 0:
            self.target = heading + self.rng.uniform(-math.pi, math.pi)
            self.hold = int(self.rng.integers(20, 80))
        escape = avoid(sonar)
        if escape is not None:
            self.hold = 0
            return self.safety.filter(sonar, obs[POSE], escape)
        err = heading_error(self.target, heading)
        turn = float(np.clip(2.0 * err + keep_off_flanks(sonar), -1.0, 1.0))
        speed = max(0.0, math.cos(err)) * min(1.0, (float(np.min(sonar[2:6])) - 0.3) / 1.0)
        return self.safety.filter(sonar, obs[POSE], np.array([max(speed, 0.0), turn]))


class RandomWalk(ControllerTeam):
    """Team of independent random walkers."""

    def __init__(self) -> None:
        super().__init__(lambda agent, rng: RandomWalkController(rng))
