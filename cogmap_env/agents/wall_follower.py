"""Wall follower: keep a wall on one side at a fixed distance (right-hand rule by default)."""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from cogmap_env.agents.base import ControllerTeam, agent_index
from cogmap_env.agents.reactive import (
    SIDE_PAIRS,
    SafetyFilter,
    WallFollowing,
    avoid,
    front_distance,
    heading_error,
    keep_off_flanks,
    side_wall,
)
from cogmap_env.observation import POSE, SONAR
from cogmap_env.robot import SONAR_POSES


class WallFollowerController:
    """One robot following the wall on `side` ("right" or "left") at `distance` metres.

    Drives straight until it meets a wall, then follows it with `reactive.WallFollowing`;
    when the wall is lost it drives straight until it meets another.

    A boundary followed all the way round (the robot comes back within `loop_close` m, plus
    `loop_drift` m per m driven since for odometry drift, of a point of its follow path at
    least `loop_length` m back, the loop enclosing 1 m^2 or more) is closed: a right-hand
    follower around a free-standing box, or two followers on one box, would circle it for
    the rest of the episode. After `leave_after` laps (more laps map the boundary again; the
    box-mapping tests circle a box about three times), or once it has closed it and followed
    it `leave_distance` m in all (the walls of an open hall, 64 m round: a second lap adds
    nothing, its sonars see the open floor only out to 5 m; leaving rooms, corridors and
    clutter sooner gained 0.05-0.07 coverage there, and cost a maze with false closures
    0.03), the robot leaves it: it turns away from the boundary by 45-135 deg (drawn) and
    drives straight for at least `leave_length` m (or 200 steps), re-aiming at the most open
    direction when blocked, before it takes up the next wall it meets. A boundary it has
    left is remembered (its follow path, `done_cell` m cells, odometry frame): following it
    again for `retrace_length` m, the robot leaves it again at once.

    A lap closed with room inside (the inner side pair read more than the offset +
    `widen` + 1 m on `widen_open` of its steps: an open hall, whose far walls return no
    echo) is followed again `widen` m farther out, up to `max_offset` m (the side pair sees
    a wall out to the offset + 0.6 m): each lap maps the band its side sonars clear toward
    the boundary (free rays reach about 1.5 m), where a second lap at the wall maps nothing
    new. The lap closed at the largest offset is left at once. At the base distance the
    robot widens at once after `open_length` m in a row with room inside: along the walls
    of a hall a lap at 0.55 m mapped 0.4 m^2 per m driven, one at 2.05 m 1.4. A widened
    follow that moves less than `widen_progress` m, or turns in place at walls ahead on
    more than `widen_turning` of its steps, in `widen_window` steps goes back to the base
    distance for the rest of the boundary.

    A robot that has moved less than `stuck_distance` m and turned less than `stuck_turn`
    rad over the last `stuck_steps` steps is stuck (the `SafetyFilter` holds it still
    beside a door jamb or a wall it drives along at an angle, and the follower repeats the
    same command for good): for `recover_steps` steps it drives the filter's moving command
    that keeps the most clearance (`SafetyFilter.freest`, chosen once), then follows on,
    or, stuck within 1 m of a place it was stuck before on this boundary or while leaving
    one, leaves toward the most open sonar direction as above.
    """

    def __init__(
        self,
        side: str = "right",
        distance: float = 0.55,
        rng: np.random.Generator | None = None,
        loop_close: float = 0.4,
        loop_length: float = 3.0,
        leave_length: float = 2.0,
        leave_after: int = 4,
        leave_distance: float = 40.0,
        done_cell: float = 0.5,
        retrace_length: float = 3.0,
        loop_drift: float = 0.02,
        stuck_steps: int = 30,
        stuck_distance: float = 0.05,
        stuck_turn: float = 0.2,
        recover_steps: int = 15,
        widen: float = 1.5,
        widen_open: float = 0.6,
        max_offset: float = 3.6,
        open_length: float = 5.0,
        widen_window: int = 150,
        widen_progress: float = 0.6,
        widen_turning: float = 0.3,
        open_aim: bool = True,
    ) -> None:
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        self.side = side
        self.distance = distance
        self.follower = WallFollowing(side, distance)
        self.safety = SafetyFilter()
        self.found = False
        self.rng = rng or np.random.default_rng(0)
        self.loop_close, self.loop_length, self.leave_length = loop_close, loop_length, leave_length
        self._path: list[np.ndarray] = []
        self._arc: list[float] = []
        self._leave: tuple[np.ndarray, float] | None = None  # (from where, heading)
        self._leave_steps = 0
        self.leave_after = leave_after
        self.leave_distance = leave_distance
        self._laps = 0
        self._followed = 0.0  # m driven along the current boundary
        self._last: np.ndarray | None = None
        self.done_cell, self.retrace_length = done_cell, retrace_length
        self.loop_drift = loop_drift
        self._done: set[tuple[int, int]] = set()  # cells of the boundaries left
        self._trace: list[np.ndarray] = []  # follow path of the current boundary
        self._retrace = 0.0  # m followed in a row on a boundary left before
        self.stuck_steps, self.stuck_distance = stuck_steps, stuck_distance
        self.stuck_turn, self.recover_steps = stuck_turn, recover_steps
        self._poses: deque[np.ndarray] = deque(maxlen=max(stuck_steps, 1))
        self._recover = 0  # steps left of backing off
        self.stuck_again = 1.0
        self.open_aim = open_aim
        self._stuck_at: list[np.ndarray] = []  # where it was stuck on this boundary
        self._escape = np.zeros(2)  # the back-off command (fractions)
        self.recoveries = 0  # times found stuck (diagnostics)
        self.widen, self.widen_open, self.max_offset = widen, widen_open, max_offset
        self._offset = distance  # m from the boundary followed now
        self.open_length = open_length
        self._open_run = 0.0  # m followed in a row with room inside
        self._recent: deque[np.ndarray] = deque(maxlen=widen_window)  # widened positions
        self.widen_progress, self.widen_turning = widen_progress, widen_turning
        self._turning: deque[bool] = deque(maxlen=widen_window)  # concave steps, widened
        self._no_widen = False  # widening failed on this boundary
        self._lap_steps = self._lap_open = 0  # steps of this lap, of them with room inside

    def act(self, obs: np.ndarray) -> np.ndarray:
        sonar, pose = obs[SONAR], np.asarray(obs[POSE], dtype=np.float64)
        wanted = self._unstick(sonar, pose)
        if wanted is None:
            wanted = self._leaving(sonar, pose)
        if wanted is None and not self.found:
            wanted = self._seek(sonar)
        if wanted is None:
            wanted = self._follow(sonar, pose)
        return self.safety.filter(sonar, pose, wanted)

    def _leaving(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray | None:
        """The command while driving away from a boundary left, else None."""
        if self._leave is None:
            return None
        start, heading = self._leave
        self._leave_steps += 1
        if math.dist(start, pose[:2]) < self.leave_length and self._leave_steps < 200:
            if front_distance(sonar) < 0.45:  # blocked: aim at the most open way
                self._leave = (start, self._reaim(sonar, pose))
            return self._drive(sonar, pose, heading)
        self._leave = None
        self.found = False
        return None

    def _reaim(self, sonar: np.ndarray, pose: np.ndarray) -> float:
        """A leave's new heading (rad) when blocked: the most open front direction (with
        `open_aim` False the single longest front reading, which is often a specular miss)."""
        if self.open_aim:
            return open_heading(sonar, pose, front_only=True)
        return float(pose[2] + SONAR_POSES[int(np.argmax(sonar[:8])), 2])

    def _seek(self, sonar: np.ndarray) -> np.ndarray | None:
        """Drive straight until a wall is near, else None (a new boundary: forget the last)."""
        near = side_wall(sonar, self.side, max_range=self.distance + 0.3) is not None
        self.found = near or front_distance(sonar) < self.distance + 0.3
        if not self.found:
            return np.array([0.8, 0.0])
        self._path, self._arc, self._laps, self._followed = [], [], 0, 0.0
        self._last, self._trace, self._retrace = None, [], 0.0
        self._lap_steps = self._lap_open = 0
        self._no_widen, self._stuck_at = False, []
        if self._offset != self.distance:
            self._set_offset(self.distance)
        return None

    def _follow(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """One step along the boundary, closing laps, widening and leaving it by the rules."""
        action, event = self.follower.step(sonar, pose)
        self.found = event != "lost"
        step = 0.0
        if self._last is not None:
            step = math.dist(self._last, pose[:2])
            self._followed += step
            self._retrace = self._retrace + step if self._on_done(pose) else 0.0
        self._last = pose[:2].copy()
        self._trace.append(self._last)
        self._track_room(sonar, step)
        self._check_widened(pose, event)
        widened_out = False
        if self._closed(pose):
            self._laps += 1
            self._path, self._arc = [], []
            if self._widen_ok():
                self._set_offset(self._offset + self.widen)
                self._laps, self._followed = 0, 0.0
            widened_out = self._offset > self.distance and self._laps > 0
            self._lap_steps = self._lap_open = 0
        if (
            widened_out
            or self._laps >= self.leave_after
            or (self._laps and self._followed >= self.leave_distance)
            or self._retrace >= self.retrace_length
        ):
            self._done.update(self._cell(p) for p in self._trace)
            away = 1.0 if self.side == "right" else -1.0  # a turn away from the boundary
            heading = float(pose[2]) + away * self.rng.uniform(math.pi / 4, 3 * math.pi / 4)
            self._start_leave(pose, heading)
            action = self._drive(sonar, pose, heading)
        return action

    def _track_room(self, sonar: np.ndarray, step: float) -> None:
        """Count the steps (and the metres in a row, `step` m this one) with room inside
        for one more widening; at the base distance widen after `open_length` m of them."""
        inner = SIDE_PAIRS["left" if self.side == "right" else "right"]
        room = min(sonar[inner[0]], sonar[inner[1]]) >= self._offset + self.widen + 1.0
        self._lap_steps += 1
        self._lap_open += room
        self._open_run = self._open_run + step if room else 0.0
        base = self._offset == self.distance
        widen = self.widen > 0.0 and not self._no_widen
        if base and widen and self._open_run >= self.open_length:
            self._set_offset(self._offset + self.widen)  # open floor beside the wall
            self._path, self._arc, self._laps, self._followed = [], [], 0, 0.0

    def _unstick(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray | None:
        """The back-off command while recovering from being stuck, else None; at the end
        of a recovery the robot follows on, or leaves toward the most open direction if it
        was leaving or stuck within `stuck_again` m of here before on this boundary."""
        if self._recover > 0:
            self._recover -= 1
            if self._recover == 0:
                again = any(math.dist(p, pose[:2]) < self.stuck_again for p in self._stuck_at)
                self._stuck_at.append(pose[:2].copy())
                if again or self._leave is not None:
                    self._start_leave(pose, open_heading(sonar, pose))
                else:
                    self._set_offset(self._offset)  # a fresh follower: from tracking
            return self._escape
        self._poses.append(pose.copy())
        if self.stuck_steps <= 0 or len(self._poses) < self.stuck_steps:
            return None
        first = self._poses[0]
        moved = math.dist(first[:2], pose[:2])
        turned = abs(heading_error(float(pose[2]), float(first[2])))
        if moved >= self.stuck_distance or turned >= self.stuck_turn:
            return None
        self.recoveries += 1
        self._poses.clear()
        self._recover = self.recover_steps
        self._escape = self.safety.freest()  # held for the whole recovery
        return self._escape

    def _widen_ok(self) -> bool:
        """Whether the lap just closed leaves room inside for one `widen` m farther out:
        the inner side pair read at least that offset + 1 m on `widen_open` of its steps."""
        room = self._lap_open >= self.widen_open * max(self._lap_steps, 1)
        fits = self._offset + self.widen <= self.max_offset
        return self.widen > 0.0 and room and fits and not self._no_widen

    def _check_widened(self, pose: np.ndarray, event: str) -> None:
        """Back to the base distance, for the rest of this boundary, when in the last
        `widen_window` steps a widened follow has moved less than `widen_progress` m or
        turned in place at walls ahead on more than `widen_turning` of them (things nearer
        than the offset keep it turning: a box 2 m from a room's wall)."""
        if self._offset == self.distance:
            return
        self._recent.append(pose[:2].copy())
        self._turning.append(event == "concave")
        if len(self._recent) == self._recent.maxlen and (
            math.dist(self._recent[0], self._recent[-1]) < self.widen_progress
            or sum(self._turning) > self.widen_turning * len(self._turning)
        ):
            self._set_offset(self.distance)
            self._no_widen = True

    def _set_offset(self, offset: float) -> None:
        """Follow at `offset` m from now on (the base distance: the plain follower; farther:
        approaching and backing off at most 20 deg to the wall, which its side sonars would
        otherwise miss specularly)."""
        self._offset, self._open_run = offset, 0.0
        self._recent.clear()
        self._turning.clear()
        approach = None if offset <= self.distance else math.radians(20.0)
        self.follower = WallFollowing(self.side, offset, max_approach=approach)

    def _start_leave(self, pose: np.ndarray, heading: float) -> None:
        """Drive away on `heading` (rad) before taking up the next wall."""
        self._laps, self._followed, self._retrace, self._trace = 0, 0.0, 0.0, []
        self._leave = (pose[:2].copy(), heading)
        self._leave_steps = 0
        self._path, self._arc = [], []
        self._set_offset(self.distance)
        self._lap_steps = self._lap_open = 0
        self._stuck_at = []

    def _cell(self, point: np.ndarray) -> tuple[int, int]:
        return (
            int(math.floor(point[0] / self.done_cell)),
            int(math.floor(point[1] / self.done_cell)),
        )

    def _on_done(self, pose: np.ndarray) -> bool:
        """Whether `pose` lies on (within one cell of) a boundary the robot has left."""
        if not self._done:
            return False
        cx, cy = self._cell(pose)
        return any((cx + i, cy + j) in self._done for i in (-1, 0, 1) for j in (-1, 0, 1))

    def _closed(self, pose: np.ndarray) -> bool:
        """Record the follow path; whether it has just come round to an earlier point."""
        here = pose[:2].copy()
        if self._path and math.dist(self._path[-1], here) < 0.05:
            return False
        length = self._arc[-1] + math.dist(self._path[-1], here) if self._path else 0.0
        self._path.append(here)
        self._arc.append(length)
        back = [i for i, a in enumerate(self._arc) if a < length - self.loop_length]
        if not back:
            return False
        p = np.asarray(self._path[: back[-1] + 1])
        # odometry drifts along the lap: the tolerance grows by `loop_drift` m per m driven
        reach = self.loop_close + self.loop_drift * (length - np.asarray(self._arc[: len(p)]))
        near = np.flatnonzero(np.hypot(p[:, 0] - here[0], p[:, 1] - here[1]) < reach)
        if not len(near):
            return False
        cycle = np.asarray(self._path[int(near[0]) :])
        x, y = cycle[:, 0], cycle[:, 1]
        area = 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))
        return area >= 1.0

    @staticmethod
    def _drive(sonar: np.ndarray, pose: np.ndarray, heading: float) -> np.ndarray:
        escape = avoid(sonar, stop=0.45)
        if escape is not None:
            return escape
        err = heading_error(heading, float(pose[2]))
        turn = float(np.clip(2.0 * err + keep_off_flanks(sonar), -1.0, 1.0))
        room = float(np.clip((front_distance(sonar) - 0.3) / 0.8, 0.0, 1.0))
        return np.array([0.7 * max(0.0, math.cos(err)) ** 2 * room, turn])


def open_heading(sonar: np.ndarray, pose: np.ndarray, front_only: bool = False) -> float:
    """Heading (rad, odometry frame) of the most open sonar direction, each transducer
    scored by the shortest reading of it and its two ring neighbours: a lone no-echo
    reading is often a specular miss of a wall met at a grazing angle."""
    ring = np.asarray(sonar, dtype=np.float64)
    score = np.minimum(ring, np.minimum(np.roll(ring, 1), np.roll(ring, -1)))
    if front_only:
        score = score[:8]
    return float(pose[2] + SONAR_POSES[int(np.argmax(score)), 2])


class WallFollower(ControllerTeam):
    """Team of independent wall followers; ``side="alternate"``: robots of even index keep the
    wall on their right, odd ones on their left, so two robots that meet the same wall follow
    it in opposite directions."""

    def __init__(self, side: str = "right", distance: float = 0.55, **options: float | int) -> None:
        """`options`: further `WallFollowerController` arguments (`stuck_steps`, `widen`,
        `open_aim`)."""
        if side not in ("left", "right", "alternate"):
            raise ValueError(f"side must be 'left', 'right' or 'alternate', got {side!r}")

        def make(agent: str, rng: np.random.Generator) -> WallFollowerController:
            side_of = side
            if side == "alternate":
                side_of = ("right", "left")[agent_index(agent) % 2]
            return WallFollowerController(side_of, distance, rng, **options)

        super().__init__(make)
