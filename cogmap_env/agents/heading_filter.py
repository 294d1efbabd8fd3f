"""A Kalman filter of a robot's heading and its odometry's rotation scale (rad).

The paper agent measures its heading modulo 90 degrees whenever a side sonar pair sees a
straight wall (walls are parallel or perpendicular to the map's axes); between walls the
estimated rotation scale keeps the odometry's heading honest.
"""

from __future__ import annotations

import math

import numpy as np


class HeadingFilter:
    """Kalman filter of the heading (rad) and the odometry's rotation scale (true/odometry).

    ``predict`` integrates one odometry increment (rotation rad, translation m) with the
    Pioneer preset's noise; ``correct`` applies a heading residual (estimate - measurement,
    rad) of sonar standard deviation ``sigma`` (rad), gated at ``gate`` sigmas and at
    ``window`` (rad).
    """

    def __init__(
        self,
        sigma: float = math.radians(8.0),
        scale_sd: float = 0.025,
        gate: float = 2.5,
        window: float = math.radians(12.0),
    ) -> None:
        self.scale = 1.0
        self.p = [[1e-6, 0.0], [0.0, scale_sd**2]]
        self.r = sigma**2
        self.gate = gate
        self.window = window
        self.relock_count = 20
        self.relock_spread = math.radians(8.0)
        self._rejected: list[float] = []

    @property
    def heading_sd(self) -> float:
        """Standard deviation (rad) of the heading estimate."""
        return math.sqrt(self.p[0][0])

    def predict(self, heading: float, rotation: float, translation: float) -> float:
        (a, b), (_, d) = self.p
        q = 0.002 * rotation * rotation + 0.0005 * translation * translation
        self.p = [
            [a + 2 * rotation * b + rotation * rotation * d + q, b + rotation * d],
            [b + rotation * d, d + 1e-10],
        ]
        return heading + self.scale * rotation

    def correct(self, heading: float, residual: float) -> float:
        (a, b), (_, d) = self.p
        s = a + self.r
        if residual * residual > min(self.gate * self.gate * s, self.window**2):
            return self._relock(heading, residual)
        self._rejected.clear()
        k0, k1 = a / s, b / s
        self.scale = min(max(self.scale - k1 * residual, 0.95), 1.05)
        self.p = [[(1 - k0) * a, (1 - k0) * b], [(1 - k0) * b, d - k1 * b]]
        return heading - k0 * residual

    def _relock(self, heading: float, residual: float) -> float:
        """Gated residuals that keep agreeing mean the heading itself is off (a slip
        larger than the gate): after `relock_count` in a row within `relock_spread` (rad)
        of their median, the heading jumps by that median."""
        rejected = self._rejected
        rejected.append(residual)
        if len(rejected) < self.relock_count:
            return heading
        del rejected[: -self.relock_count]
        median = float(np.median(rejected))
        if sum(abs(r - median) < self.relock_spread for r in rejected) < 0.75 * len(rejected):
            return heading
        rejected.clear()
        self.p[0][0] = max(self.p[0][0], self.r)
        return heading - median
