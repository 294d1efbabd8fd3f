"""The paper agent's pose estimate: odometry re-integrated along a corrected heading.

Odometry increments (start frame, m and rad) are re-integrated along a heading that a
small Kalman filter (`HeadingFilter`) corrects whenever a side sonar pair sees a straight
wall: walls are parallel or perpendicular to the cognitive map's axes, which the first
side-pair wall sightings fix before odometry drifts. The side pairs' distances to walls the
map already holds pull the position back toward them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from cogmap_env.agents.heading_filter import HeadingFilter
from cogmap_env.agents.reactive import PAIR_BASELINE, SIDE_OFFSET, SIDE_PAIRS, heading_error
from cogmap_env.mapping.cognitive_map import CognitiveMap
from cogmap_env.mapping.line_fitting import quarter_mean


class PoseTuning(Protocol):
    """The tuning `PoseEstimate` reads (the agent's `PaperConfig` has these fields)."""

    heading_range: float
    axis_samples: int
    axis_heading_sd: float
    position_gain: float
    position_window: float
    position_range: float


def side_pair_walls(sonar: np.ndarray, reach: float) -> Iterator[tuple[float, float, float]]:
    """For each side pair whose two readings lie within (0.15, `reach`) m: the side's sign
    (+1 left, -1 right), the pair's mean reading (m) and the wall's angle to the heading
    (rad, > 0: the wall is farther ahead than behind)."""
    for side, sign in (("left", 1.0), ("right", -1.0)):
        front, rear = SIDE_PAIRS[side]
        a, b = float(sonar[front]), float(sonar[rear])
        if 0.15 < a < reach and 0.15 < b < reach:
            yield sign, 0.5 * (a + b), math.atan2(a - b, PAIR_BASELINE)


@dataclass
class PoseEstimate:
    """One robot's pose estimate (x, y m, theta rad; the frame of its start pose).

    `update` takes each step's sonar ranges (m), odometry pose and measured turn rate
    (rad/s) and returns the corrected pose; the tuning (`PoseTuning`) comes from the agent's
    `PaperConfig` (heading_range, axis_samples, axis_heading_sd, position_gain, position_window,
    position_range).
    """

    config: PoseTuning
    pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    heading_filter: HeadingFilter = field(default_factory=HeadingFilter)
    _odom: np.ndarray | None = None
    _axis_samples: list[float] = field(default_factory=list)

    def update(
        self, sonar: np.ndarray, odom: np.ndarray, omega: float, cmap: CognitiveMap
    ) -> np.ndarray:
        """The pose estimate (start frame): odometry increments re-integrated along a
        heading that a small Kalman filter corrects whenever a side pair sees a straight wall.

        Walls are parallel or perpendicular to the map's dominant orientation (the paper's
        rectification), so a straight wall's direction in the map frame measures the heading
        modulo 90 degrees. The filter's state is the heading and the odometry's rotation
        scale (Stage-like constant bias), so the heading also stays right between walls.
        """
        if self._odom is None:
            self._odom = odom.copy()
            self.pose = odom.copy()
            return self.pose.copy()
        last, self._odom = self._odom, odom.copy()
        c, s = math.cos(last[2]), math.sin(last[2])
        dx, dy = odom[0] - last[0], odom[1] - last[1]
        fx, fy = c * dx + s * dy, -s * dx + c * dy
        cfg = self.config
        kf = self.heading_filter
        th = float(self.pose[2])
        c, s = math.cos(th), math.sin(th)
        self.pose[0] += c * fx - s * fy
        self.pose[1] += s * fx + c * fy
        th = kf.predict(th, heading_error(float(odom[2]), float(last[2])), math.hypot(fx, fy))
        rect = cmap.rectifier
        if abs(omega) < 0.5:
            for sign, _, phi in side_pair_walls(sonar, cfg.heading_range):
                if abs(phi) > math.radians(12.0):
                    continue
                if not rect.frozen:
                    # only while driving straight: a robot held still or turning by
                    # clutter repeats one bad reading
                    if abs(omega) < 0.2 and math.hypot(fx, fy) > 0.01:
                        self._observe_axis(th + sign * phi, kf.heading_sd, cmap)
                elif rect.theta is not None:
                    residual = math.remainder(th + sign * phi - rect.theta, math.pi / 2)
                    th = kf.correct(th, residual)
        self.pose[2] = math.remainder(th, math.tau)
        if rect.frozen and abs(omega) < 0.5:
            self._correct_position(sonar, cmap)
        return self.pose.copy()

    def _observe_axis(self, wall: float, heading_sd: float, cmap: CognitiveMap) -> None:
        """Collect a straight wall's direction (rad, odometry frame) seen by a side pair
        before the map's orientation is frozen, while the heading is still good to
        `axis_heading_sd` (rad); freeze it at their mean modulo 90 deg (samples beyond 2.5
        robust standard deviations dropped) with `axis_samples` in, or with at least a
        third of them once the heading has become worse.

        Odometry has drifted least at the start, so the first walls fix the axes best: the
        map's own lines come later and hold the heading drift of their time. One pair
        reading is about 6 deg off (sonar noise over the 0.23 m baseline); the mean of 60
        is within about 1 deg.
        """
        samples = self._axis_samples
        cfg = self.config
        good = heading_sd < cfg.axis_heading_sd
        if good:
            samples.append(wall)
        if len(samples) < (cfg.axis_samples if good else cfg.axis_samples // 3):
            return
        mean = quarter_mean(samples, np.ones(len(samples)))
        off = np.array([math.remainder(a - mean, math.pi / 2) for a in samples])
        spread = 1.4826 * float(np.median(np.abs(off)))
        keep = np.abs(off) <= 2.5 * spread
        cmap.rectifier.fix(mean + float(off[keep].mean()))
        samples.clear()

    def _correct_position(self, sonar: np.ndarray, cmap: CognitiveMap) -> None:
        """Pull the position estimate toward the known map lines the side pairs see.

        A side pair reading a straight wall measures the perpendicular distance (m) to it.
        When the map already holds a line of the same orientation (rectified frame) within
        `position_window` m of the seen wall, and the robot is alongside that line, the
        seen wall's offset from the line is the position error along the line's normal; a
        fraction `position_gain` of it is removed (a complementary filter: drift grows
        slowly, sonar is noisy).
        """
        cfg = self.config
        cm = cmap.last_corner_map
        if cm is None or not cm.lines:
            return
        rect = cmap.rectifier.theta
        th = float(self.pose[2])
        for sign, mean, phi in side_pair_walls(sonar, cfg.position_range):
            out = th + sign * math.pi / 2  # toward the wall
            axis = rect + round((out - rect) / (math.pi / 2)) * (math.pi / 2)
            # the pair's wall angle must agree with the (corrected) heading
            if abs(heading_error(out + sign * phi, axis)) > math.radians(6.0):
                continue
            d = (mean + SIDE_OFFSET) * math.cos(phi)
            normal = np.array([math.cos(axis), math.sin(axis)])
            wall = self.pose[:2] + d * normal
            best = None
            for ln in cm.lines:
                if ln.length < 0.8 or abs(float(ln.direction @ normal)) > 0.1:
                    continue
                t = float((self.pose[:2] - ln.centre) @ ln.direction)
                if not ln.t0 + 0.15 < t < ln.t1 - 0.15:
                    continue
                r = float((wall - ln.centre) @ normal)  # > 0: seen beyond the line
                if abs(r) < cfg.position_window and (best is None or abs(r) < abs(best)):
                    best = r
            if best is not None:
                self.pose[:2] -= cfg.position_gain * best * normal
