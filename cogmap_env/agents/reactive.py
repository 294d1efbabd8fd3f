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


def keep_off_flanks(sonar: np.ndarray, clearance: float = 0.35) -> float:
    """A turn-rate correction (fraction) steering away from a wall closer than `clearance`
    (m, reading of the side pairs 0/15 and 7/8), 0 when both flanks are clear."""
    left = min(float(sonar[0]), float(sonar[15]))
    right = min(float(sonar[7]), float(sonar[8]))
    push = max(0.0, clearance - right) - max(0.0, clearance - left)
    return float(np.clip(3.0 * push, -0.8, 0.8))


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


class WallFollowing:
    """Follow the wall on `side` at `distance` (m, from the centreline), corner by corner.

    Along a wall a law on the side pair's distance and angle keeps the robot parallel. A
    wall ahead (concave corner) makes it turn away in place. When the wall ends (convex
    corner), as in the paper, it drives on until its body has passed the corner
    (`pass_length` m), rotates 90 degrees toward the side, and advances until the side
    sonars see the next boundary; if none appears within `search_length` m the wall is lost.
    `step` returns (action, event) with event in "follow", "concave", "convex", "lost".
    """

    def __init__(
        self,
        side: str = "right",
        distance: float = 0.55,
        speed: float = 0.7,
        pass_length: float = 0.45,
        search_length: float = 1.2,
    ) -> None:
        if side not in SIDE_PAIRS:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        self.side, self.distance, self.speed = side, distance, speed
        self.pass_length, self.search_length = pass_length, search_length
        self.toward = -1.0 if side == "right" else 1.0  # sign of a turn toward the wall
        self.phase = "track"
        self._mark = np.zeros(3)

    def step(self, sonar: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, str]:
        """One 100 ms step from the sonar ranges and the odometry pose (x, y, theta)."""
        if front_distance(sonar) < self.distance + 0.05:
            self.phase = "track"
            return np.array([0.0, -self.toward]), "concave"
        wall = side_wall(sonar, self.side, max_range=self.distance + 0.6)
        travelled = math.hypot(pose[0] - self._mark[0], pose[1] - self._mark[1])
        if self.phase == "track":
            if wall is not None:
                return self._track(sonar, wall), "follow"
            self.phase, self._mark = "pass", np.array(pose, dtype=float)
            travelled = 0.0
        if self.phase == "pass":
            if travelled < self.pass_length:
                return np.array([0.4, 0.0]), "convex"
            self.phase, self._mark = "turn", np.array(pose, dtype=float)
        if self.phase == "turn":
            turned = abs(heading_error(float(pose[2]), float(self._mark[2])))
            if turned < math.pi / 2 - 0.05:
                return np.array([0.0, self.toward * 0.8]), "convex"
            self.phase, self._mark = "advance", np.array(pose, dtype=float)
            travelled = 0.0
        if wall is not None and wall[0] < self.distance + 0.4:
            self.phase = "track"
            return self._track(sonar, wall), "follow"
        if travelled > self.search_length:
            self.phase = "track"
            return np.zeros(2), "lost"
        return np.array([0.4, 0.0]), "convex"

    def _track(self, sonar: np.ndarray, wall: tuple[float, float]) -> np.ndarray:
        d, angle = wall
        toward = self.toward
        # angle > 0: the wall diverges ahead, so turn toward it; err > 0: too far
        err = float(np.clip(d - self.distance, -0.4, 0.4))
        turn = toward * (2.0 * err + 1.5 * angle)
        diagonal = float(sonar[DIAGONAL[self.side]])
        if diagonal < 0.7 * (self.distance - DIAGONAL_OFFSET) / DIAGONAL_SIN:  # wall ahead-side
            turn -= toward * 0.6
        v = self.speed * (1.0 - min(abs(turn), 1.0) * 0.6)
        return np.array([v, float(np.clip(turn, -1.0, 1.0))])


class SafetyFilter:
    """A last-resort collision filter over recent sonar echoes (a small dynamic window).

    Echo points of the last `memory` steps are kept in the odometry frame (sonar misses a
    wall seen at a grazing angle, but it saw it earlier from elsewhere). An action is
    simulated for `horizon` seconds; if the body, inflated by `margin` metres, would touch
    a remembered point, the closest safe action of a small candidate set is used instead
    (stopping, at worst).
    """

    def __init__(self, memory: int = 20, horizon: float = 0.6, margin: float = 0.04) -> None:
        self.memory, self.horizon, self.margin = memory, horizon, margin
        self._points: list[np.ndarray] = []
        sp = robot.SONAR_POSES
        arc = np.array([0.0])  # the beam axis: the most likely place of the echo
        self._dirs = (sp[:, 2:3] + arc[None, :]).ravel()
        self._origins = np.repeat(sp[:, :2], len(arc), axis=0)
        self._index = np.repeat(np.arange(16), len(arc))
        body = robot.FOOTPRINT
        self._box = (body[:, 0].min(), body[:, 0].max(), body[:, 1].min(), body[:, 1].max())
        speeds = np.array([0.0, 0.3, 0.6, 1.0, -0.3])
        turns = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
        self._candidates = np.array([(v, w) for v in speeds for w in turns])

    def reset(self) -> None:
        self._points = []

    def _observe(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        r = sonar[self._index]
        keep = r < 1.5
        c, s = math.cos(pose[2]), math.sin(pose[2])
        ox, oy = self._origins[keep, 0], self._origins[keep, 1]
        a = self._dirs[keep]
        px = ox + r[keep] * np.cos(a)
        py = oy + r[keep] * np.sin(a)
        world = np.column_stack([pose[0] + c * px - s * py, pose[1] + s * px + c * py])
        self._points.append(world)
        if len(self._points) > self.memory:
            self._points.pop(0)
        pts = np.vstack(self._points)
        # back into the current robot frame, keeping what is near
        dx, dy = pts[:, 0] - pose[0], pts[:, 1] - pose[1]
        local = np.column_stack([c * dx + s * dy, -s * dx + c * dy])
        return local[np.hypot(local[:, 0], local[:, 1]) < 0.9]

    def _inside(self, pts: np.ndarray, m: float) -> np.ndarray:
        x0, x1, y0, y1 = self._box
        return (
            (pts[:, 0] > x0 - m)
            & (pts[:, 0] < x1 + m)
            & (pts[:, 1] > y0 - m)
            & (pts[:, 1] < y1 + m)
        )

    def _time_to_contact(
        self, pts: np.ndarray, v: float, w: float, m: float | None = None
    ) -> float:
        """Seconds until the body inflated by `m` touches a point along the arc (inf: clear)."""
        if len(pts) == 0:
            return math.inf
        x0, x1, y0, y1 = self._box
        m = self.margin if m is None else m
        vm, wm = v * robot.MAX_SPEED, w * robot.MAX_TURN_RATE
        for t in np.linspace(self.horizon / 4, self.horizon, 4):
            th = wm * t
            if abs(wm) > 1e-6:
                px, py = vm / wm * math.sin(th), vm / wm * (1 - math.cos(th))
            else:
                px, py = vm * t, 0.0
            c, s = math.cos(th), math.sin(th)
            dx, dy = pts[:, 0] - px, pts[:, 1] - py
            lx, ly = c * dx + s * dy, -s * dx + c * dy
            if ((lx > x0 - m) & (lx < x1 + m) & (ly > y0 - m) & (ly < y1 + m)).any():
                return float(t)
        return math.inf

    def filter(self, sonar: np.ndarray, pose: np.ndarray, action: np.ndarray) -> np.ndarray:
        """`action`, or the nearest candidate action that keeps the body clear longest."""
        pts = self._observe(np.asarray(sonar, dtype=np.float64), np.asarray(pose, float))
        # echoes already inside the body are noise or lost history; already within the
        # margin: check with the bare body only, so the robot can still move away
        pts = pts[~self._inside(pts, 0.0)]
        m = 0.0 if self._inside(pts, self.margin).any() else self.margin
        v, w = float(action[0]), float(action[1])
        if self._time_to_contact(pts, v, w, m) == math.inf:
            return np.array([v, w])
        cand = self._candidates
        order = np.argsort((cand[:, 0] - v) ** 2 + 0.5 * (cand[:, 1] - w) ** 2)
        best, best_t = np.zeros(2), -1.0
        for k in order:
            t = self._time_to_contact(pts, *cand[k], m)
            if t == math.inf:
                return cand[k].copy()
            if t > best_t:
                best, best_t = cand[k].copy(), t
        return best if best_t > self.horizon / 4 else np.zeros(2)
