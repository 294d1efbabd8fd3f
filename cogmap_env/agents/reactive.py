"""Sonar reflexes shared by the agents (ARIA sonar order: 0 left ... 7 right, 8-15 rear).

The Pioneer ring has two side pairs facing straight out: 0/15 on the left and 7/8 on the
right, 0.226 m apart along the body; their difference gives the wall's angle to the robot.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from cogmap_env import robot

FRONT = [2, 3, 4, 5]
LEFT = [0, 1]
RIGHT = [6, 7]
#: Side pairs (front, rear transducer) and their lateral offset from the centreline (m).
SIDE_PAIRS = {"right": (7, 8), "left": (0, 15)}
SIDE_OFFSET = 0.136
#: A wall follower with a cruise speed uses it along a wall tracked for over CRUISE_AFTER m
#: with more than CRUISE_CLEAR m free ahead (not along a box's short faces).
CRUISE_CLEAR = 2.0
CRUISE_AFTER = 1.5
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
    corner), as in the paper, it drives on until its centre is about `distance` past the
    corner (`pass_length` m after the rear side sonar lost the wall, default
    `distance` - 0.25), rotates 90 degrees toward the side, and advances until both side
    sonars see the next boundary; if none appears within `search_length` m the wall is lost.
    With `narrow_gaps`, a wall ahead right where the side wall ends, or while passing the
    corner, is a narrow gap: the pass ends early and the turn in place ignores it, so the
    robot keeps to the obstacle rather than the far wall.
    With `acquire` it starts facing an obstacle: it approaches it and turns away in place
    until the side pair sees it (`search_length` m of approach without one: lost).
    With `max_approach` (rad) the robot holds at most that angle to the wall while closing
    in or backing off; `turn_at` (m) is the front reading that makes it turn in place
    (default `distance` + 0.05, acquiring `distance` + 0.35); with `remember_wall` the
    convex manoeuvre starts from the tracked wall's averaged direction rather than the
    current heading. With `cruise_speed` (fraction of the top speed, as `speed`) it drives
    that fast along a wall it has tracked for `CRUISE_AFTER` m with `CRUISE_CLEAR` m free
    ahead (a room's long walls; a box's short faces, whose corners a fast robot overshoots,
    keep `speed`). `step` returns (action, event) with event in "follow", "concave",
    "convex", "lost".
    """

    def __init__(
        self,
        side: str = "right",
        distance: float = 0.55,
        speed: float = 0.7,
        pass_length: float | None = None,
        search_length: float = 1.2,
        acquire: bool = False,
        narrow_gaps: bool = False,
        max_approach: float | None = None,
        turn_at: float | None = None,
        remember_wall: bool = False,
        cruise_speed: float | None = None,
    ) -> None:
        if side not in SIDE_PAIRS:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        self.side, self.distance, self.speed = side, distance, speed
        self.pass_length = max(0.1, distance - 0.25) if pass_length is None else pass_length
        self.search_length = search_length
        self.max_approach = max_approach
        #: Front readings (m) at which a wall ahead makes it turn in place, tracking and
        #: acquiring.
        self.turn_at = distance + 0.05 if turn_at is None else turn_at
        self.acquire_turn_at = distance + 0.35 if turn_at is None else turn_at
        self.remember_wall = remember_wall
        self.cruise_speed = cruise_speed
        self.toward = -1.0 if side == "right" else 1.0  # sign of a turn toward the wall
        self.phase = "acquire" if acquire else "track"
        self.narrow_gaps = narrow_gaps
        self._last = "follow"  # the previous step's event kind: "follow" or "concave"
        self._approach_from: np.ndarray | None = None  # where the acquire approach began
        self._mark = np.zeros(3)
        self._target = 0.0
        self._wall_dir: float | None = None
        self._tracked_from: np.ndarray | None = None  # where tracking this wall began
        #: The walls' dominant orientation (rad) in the pose frame, when known: the convex
        #: manoeuvre then drives and turns along these axes, never diagonally at a corner.
        self.axis: float | None = None

    def _snap(self, heading: float) -> float:
        if self.axis is None:
            return heading
        return self.axis + round((heading - self.axis) / (math.pi / 2)) * (math.pi / 2)

    def _straight(self, pose: np.ndarray, heading: float, speed: float = 0.4) -> np.ndarray:
        if self.axis is None:
            return np.array([speed, 0.0])
        err = heading_error(heading, float(pose[2]))
        return np.array([speed * max(0.0, math.cos(err)), float(np.clip(2.0 * err, -0.5, 0.5))])

    def step(self, sonar: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, str]:
        """One 100 ms step from the sonar ranges and the odometry pose (x, y, theta)."""
        front_range = front_distance(sonar)
        if self.phase == "acquire":
            return self._acquire(sonar, pose, front_range)
        blocked = front_range < self.turn_at
        wall = side_wall(sonar, self.side, max_range=self.distance + 0.6)
        # blocked right where the tracked side wall ends is a narrow gap past a convex
        # corner, not a concave one (during a concave turn the side pair loses the wall)
        ended = float(sonar[SIDE_PAIRS[self.side][0]]) > self.distance + 0.6
        gap = self.narrow_gaps and self.phase == "track" and ended and self._last != "concave"
        turning_past = self.narrow_gaps and self.phase in ("pass", "turn")
        if blocked and not (gap or turning_past):
            self.phase, self._last = "track", "concave"
            self._wall_dir = self._tracked_from = None
            return np.array([0.0, -self.toward]), "concave"
        self._last = "follow"
        travelled = math.hypot(pose[0] - self._mark[0], pose[1] - self._mark[1])
        if self.phase == "track":
            if wall is not None:
                if self.remember_wall:
                    self._remember_wall(pose, wall)
                if self._tracked_from is None:
                    self._tracked_from = np.array(pose[:2], dtype=float)
                cruise = (
                    self.cruise_speed is not None
                    and front_range > CRUISE_CLEAR
                    and math.dist(self._tracked_from, pose[:2]) > CRUISE_AFTER
                )
                return self._track(sonar, wall, cruise), "follow"
            self._tracked_from = None
            self.phase, self._mark = "pass", np.array(pose, dtype=float)
            self._target = self._snap(self._wall_heading(pose))
            travelled = 0.0
        if self.phase == "pass":
            # a wall ahead while passing a convex corner is a narrow gap: turn early
            if travelled < self.pass_length and not (blocked and self.narrow_gaps):
                return self._straight(pose, self._target), "convex"
            self.phase, self._mark = "turn", np.array(pose, dtype=float)
            self._target = self._snap(self._target + self.toward * math.pi / 2)
        if self.phase == "turn":
            left = heading_error(self._target, float(pose[2]))
            if abs(left) > 0.05:
                return np.array([0.0, float(np.clip(2.0 * left, -0.8, 0.8))]), "convex"
            self.phase, self._mark = "advance", np.array(pose, dtype=float)
            travelled = 0.0
        front, rear = SIDE_PAIRS[self.side]
        if max(float(sonar[front]), float(sonar[rear])) < self.distance + 0.3:
            self.phase = "track"
            return self._track(sonar, wall), "follow"
        if travelled > self.search_length:
            self.phase = "track"
            return np.zeros(2), "lost"
        return self._straight(pose, self._target), "convex"

    def _remember_wall(self, pose: np.ndarray, wall: tuple[float, float]) -> None:
        """Average the tracked wall's direction (rad, pose frame) over the last steps."""
        direction = float(pose[2]) + self.toward * wall[1]
        if self._wall_dir is None:
            self._wall_dir = direction
        else:
            self._wall_dir += 0.2 * heading_error(direction, self._wall_dir)

    def _wall_heading(self, pose: np.ndarray) -> float:
        """The direction (rad) of the wall just tracked, else the current heading."""
        return float(pose[2]) if self._wall_dir is None else self._wall_dir

    def _acquire(self, sonar: np.ndarray, pose: np.ndarray, front: float) -> tuple[np.ndarray, str]:
        """Bring the obstacle ahead onto the follow side: approach it, then turn away from
        it in place until the side pair sees it."""
        if side_wall(sonar, self.side, max_range=self.distance + 0.2) is not None:
            self.phase = "track"
            return self.step(sonar, pose)
        if front < self.acquire_turn_at or self._approach_from is None:
            self._approach_from = np.array(pose, dtype=float)
        if front < self.acquire_turn_at:
            self._last = "concave"
            return np.array([0.0, -self.toward]), "concave"
        start = self._approach_from
        if math.hypot(pose[0] - start[0], pose[1] - start[1]) > self.search_length:
            self.phase = "track"
            return np.zeros(2), "lost"
        return np.array([0.3, 0.0]), "follow"

    def _track(
        self, sonar: np.ndarray, wall: tuple[float, float], cruise: bool = False
    ) -> np.ndarray:
        d, angle = wall
        toward = self.toward
        # angle > 0: the wall diverges ahead, so turn toward it; err > 0: too far
        if self.max_approach is None:
            err = float(np.clip(d - self.distance, -0.4, 0.4))
            turn = toward * (2.0 * err + 1.5 * angle)
        else:
            # the distance error sets the angle to hold to the wall, at most
            # `max_approach`: at steeper angles the side transducers see it specularly
            hold = float(np.clip(1.33 * (d - self.distance), -self.max_approach, self.max_approach))
            turn = toward * 1.5 * (angle + hold)
        diagonal = float(sonar[DIAGONAL[self.side]])
        if diagonal < 0.7 * (self.distance - DIAGONAL_OFFSET) / DIAGONAL_SIN:  # wall ahead-side
            turn -= toward * 0.6
        v = (self.cruise_speed if cruise else self.speed) * (1.0 - min(abs(turn), 1.0) * 0.6)
        return np.array([v, float(np.clip(turn, -1.0, 1.0))])


@numba.njit(cache=True)
def _clearance(pts, planes, x, y, th):
    """Smallest signed distance (m, negative inside: minus the depth) from points (K, 2)
    to the body at pose (x, y, th), the intersection of half-planes (a, b, c):
    a*x + b*y <= c (robot frame); outside, a lower bound of the Euclidean distance."""
    c, s = math.cos(th), math.sin(th)
    best = math.inf
    for i in range(pts.shape[0]):
        dx, dy = pts[i, 0] - x, pts[i, 1] - y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        d = -math.inf
        for j in range(planes.shape[0]):
            d = max(d, planes[j, 0] * lx + planes[j, 1] * ly - planes[j, 2])
        best = min(best, d)
    return best


@numba.njit(cache=True)
def _ramp(current, target, up, down):
    step = up if abs(target) > abs(current) and target * current >= 0.0 else down
    return current + min(max(target - current, -step), step)


@numba.njit(cache=True)
def _rollouts(pts, planes, commands, v0, w0, steps, dt, up, down, turn):
    """Smallest clearance (m) along each command's (C, 2: m/s, rad/s) rollout of `steps`
    periods `dt` from the current velocities (v0, w0) under the drive's acceleration limits."""
    out = np.empty(commands.shape[0])
    for k in range(commands.shape[0]):
        v, w, x, y, th = v0, w0, 0.0, 0.0, 0.0
        low = math.inf
        for _ in range(steps):
            v = _ramp(v, commands[k, 0], up, down)
            w = _ramp(w, commands[k, 1], turn, turn)
            a = th + 0.5 * dt * w
            x += v * dt * math.cos(a)
            y += v * dt * math.sin(a)
            th += w * dt
            low = min(low, _clearance(pts, planes, x, y, th))
        out[k] = low
    return out


_NO_POINTS = np.zeros((0, 2))


@numba.njit(cache=True)
def _observe_points(ring, first, sonar, origins, cos_k, sin_k, pose, extra):
    """Write the scan's echo points (odometry frame; NaN beyond 1.5 m) into rows first ..
    first + 15 of `ring` (K, 2) and return every ring and `extra` point within 1 m (box) of
    the robot, in its frame."""
    x, y = pose[0], pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    for k in range(sonar.shape[0]):
        px = origins[k, 0] + sonar[k] * cos_k[k]
        py = origins[k, 1] + sonar[k] * sin_k[k]
        far = sonar[k] >= 1.5
        ring[first + k, 0] = math.nan if far else x + c * px - s * py
        ring[first + k, 1] = math.nan if far else y + s * px + c * py
    out = np.empty((ring.shape[0] + extra.shape[0], 2))
    n = 0
    for points in (ring, extra):
        for i in range(points.shape[0]):
            dx, dy = points[i, 0] - x, points[i, 1] - y
            if abs(dx) < 1.0 and abs(dy) < 1.0:
                out[n, 0] = c * dx + s * dy
                out[n, 1] = -s * dx + c * dy
                n += 1
    return out[:n]


def _body_planes() -> np.ndarray:
    """The footprint octagon as half-planes (8, 3): unit normal (a, b) and offset c."""
    fp = robot.FOOTPRINT
    rows = []
    for i in range(len(fp)):
        p, q = fp[i], fp[(i + 1) % len(fp)]
        n = np.array([q[1] - p[1], p[0] - q[0]])
        n /= np.hypot(*n)
        if n @ (p - fp.mean(axis=0)) < 0:
            n = -n
        rows.append((n[0], n[1], n @ p))
    return np.array(rows)


class SafetyFilter:
    """A last-resort collision filter over remembered echoes (a small dynamic window).

    Echo points of the last `memory` steps are kept in the odometry frame (sonar misses a
    wall seen at a grazing angle, but it saw it earlier from elsewhere); callers may add
    more obstacle points (e.g. a map's edge points). Each candidate command is rolled out
    for `horizon` seconds from the current velocities under the Pioneer's acceleration
    limits. A command is safe when the footprint stays `margin` m clear of every point, or,
    when the robot is already closer, does not get closer. The wanted action is kept if
    safe, else the nearest safe candidate is used. When none is safe (a robot beside a wall
    inside the margin: every turn swings a corner of the octagon toward it), standing still
    would be, for good: the robot then takes the moving command nearest the wanted one
    (the wanted one first) that gives up at most `slack` m of clearance and keeps
    `min_clearance` m; failing that, the candidate that keeps the most clearance.

    Standing still is often the safe candidate nearest a command that keeps pressing into a
    wall (a turn toward a box beside the robot), and a caller that repeats it would be held
    for good. With `hold_steps` set (steps of 100 ms; the collision `Shield` of learned
    policies sets 30, the scripted agents leave it None: they recover from being stuck
    themselves, and there it traded stalls for collisions, a wall follower's 2 in
    generated:rooms#0 becoming 37), after `hold_steps` steps in a row held still against a
    command to move, an unsafe command gets, for the next `unstick_steps` steps, the safe
    candidate that moves and keeps the most clearance (within 5 mm; of those, the nearest):
    the robot turns away or backs off.
    """

    def __init__(
        self,
        memory: int = 50,
        horizon: float = 1.0,
        margin: float = 0.1,
        slack: float = 0.03,
        min_clearance: float = 0.03,
        hold_steps: int | None = None,
        unstick_steps: int = 10,
    ) -> None:
        self.memory, self.margin = memory, margin
        self.slack, self.min_clearance = slack, min_clearance
        self.hold_steps = hold_steps
        self.held = 0  # steps in a row held still against a command to move
        self.unstick_steps = unstick_steps
        self.unstick = 0  # steps left of taking moving candidates first (held too long)
        self.steps = max(1, int(round(horizon / robot.CONTROL_PERIOD)))
        self._ring = np.full((memory, 16, 2), np.nan)
        self._next = 0
        sp = robot.SONAR_POSES
        self._cos, self._sin = np.cos(sp[:, 2]), np.sin(sp[:, 2])
        self._origins = sp[:, :2].copy()
        self._planes = _body_planes()
        speeds = np.array([0.0, 0.3, 0.6, 1.0, -0.3])
        turns = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
        self._candidates = np.array([(v, w) for v in speeds for w in turns])
        self._scale = np.array([robot.MAX_SPEED, robot.MAX_TURN_RATE])
        self._command = np.zeros(2)  # the drive's current (v m/s, omega rad/s)
        self.clearance = math.inf
        self._pts = _NO_POINTS  # the nearby points of the last `filter` call (robot frame)

    def freest(self) -> np.ndarray:
        """The moving candidate (fractions) whose rollout keeps the most clearance from the
        points of the last `filter` call (within 5 mm: the least turn, then the slowest);
        a way out for a caller that finds itself held still. Changes no state."""
        cand = self._candidates[(self._candidates[:, 0] != 0.0) | (self._candidates[:, 1] != 0.0)]
        if not len(self._pts):
            return cand[np.lexsort((np.abs(cand[:, 0]), np.abs(cand[:, 1])))[0]].copy()
        dt = robot.CONTROL_PERIOD
        low = _rollouts(
            self._pts,
            self._planes,
            cand * self._scale,
            self._command[0],
            self._command[1],
            self.steps,
            dt,
            robot.ACCELERATION * dt,
            robot.DECELERATION * dt,
            robot.TURN_ACCELERATION * dt,
        )
        best = cand[low >= low.max() - 0.005]
        return best[np.lexsort((np.abs(best[:, 0]), np.abs(best[:, 1])))[0]].copy()

    def reset(self) -> None:
        self._ring[:] = np.nan
        self._command = np.zeros(2)
        self.held, self.unstick = 0, 0

    def _observe(self, sonar: np.ndarray, pose: np.ndarray, extra: np.ndarray | None):
        """Store this scan's echoes (odometry frame) and return the remembered and `extra`
        points within 1 m (box) of the robot, in the robot frame (K, 2)."""
        if extra is None or not len(extra):
            extra = _NO_POINTS
        out = _observe_points(
            self._ring.reshape(-1, 2),
            self._next * self._ring.shape[1],
            sonar,
            self._origins,
            self._cos,
            self._sin,
            pose,
            np.ascontiguousarray(extra, dtype=np.float64),
        )
        self._next = (self._next + 1) % self.memory
        return out

    def filter(
        self,
        sonar: np.ndarray,
        pose: np.ndarray,
        action: np.ndarray,
        extra: np.ndarray | None = None,
    ) -> np.ndarray:
        """`action` (fractions), or the nearest safe candidate; `extra`: more obstacle
        points (K, 2) in the odometry frame."""
        sonar = np.asarray(sonar, dtype=np.float64)
        pts = self._observe(sonar, np.asarray(pose, dtype=np.float64), extra)
        self._pts = pts
        wanted = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        choice = wanted
        if len(pts):
            here = _clearance(pts, self._planes, 0.0, 0.0, 0.0)
            self.clearance = here
            need = min(self.margin, here - 0.002)
            limits = (
                self._command[0],
                self._command[1],
                self.steps,
                robot.CONTROL_PERIOD,
                robot.ACCELERATION * robot.CONTROL_PERIOD,
                robot.DECELERATION * robot.CONTROL_PERIOD,
                robot.TURN_ACCELERATION * robot.CONTROL_PERIOD,
            )
            first = _rollouts(pts, self._planes, (wanted * self._scale)[None], *limits)
            if first[0] < need:
                cand = self._candidates
                low = _rollouts(pts, self._planes, cand * self._scale, *limits)
                safe = np.nonzero(low >= need)[0]
                if not len(safe):
                    floor = max(min(need, here) - self.slack, self.min_clearance)
                    if first[0] >= floor and np.any(wanted != 0.0):
                        safe = None
                    else:
                        moving = (cand[:, 0] != 0.0) | (cand[:, 1] != 0.0)
                        safe = np.nonzero((low >= floor) & moving)[0]
                if safe is not None and len(safe) and self.unstick:
                    moving = safe[(cand[safe, 0] != 0.0) | (cand[safe, 1] != 0.0)]
                    if len(moving):  # the moving one that keeps the most clearance
                        safe = moving[low[moving] >= low[moving].max() - 0.005]
                if safe is None:
                    choice = wanted
                elif len(safe):
                    d = (cand[safe, 0] - wanted[0]) ** 2 + 0.5 * (cand[safe, 1] - wanted[1]) ** 2
                    choice = cand[safe[int(np.argmin(d))]]
                elif low.max() > first[0]:
                    choice = cand[int(np.argmax(low))]
        else:
            self.clearance = math.inf
        self.unstick = max(self.unstick - 1, 0)
        still = choice[0] == 0.0 and choice[1] == 0.0
        self.held = self.held + 1 if still and np.any(np.abs(wanted) > 0.05) else 0
        if self.hold_steps is not None and self.held >= self.hold_steps:
            self.unstick, self.held = self.unstick_steps, 0
        dt = robot.CONTROL_PERIOD
        target = choice * self._scale
        self._command = np.array(
            [
                _ramp(
                    self._command[0], target[0], robot.ACCELERATION * dt, robot.DECELERATION * dt
                ),
                _ramp(
                    self._command[1],
                    target[1],
                    robot.TURN_ACCELERATION * dt,
                    robot.TURN_ACCELERATION * dt,
                ),
            ]
        )
        return np.array(choice, dtype=np.float64)
