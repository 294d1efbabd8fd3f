"""The paper's scripted explorer (Silva, Colombini & Ribeiro 2005, sections 2.3-2.6).

Each robot runs a state machine over its own `CognitiveMap` (built from its sonar and
odometry only):

- EXPLORE: head for the least-visited open direction until an obstacle comes near.
- FOLLOW: keep the obstacle's boundary on the left with the side sonars, turning in place
  at concave corners and arcing around convex ones, until the start of the loop is met
  again (the obstacle is closed), or give up after `follow_timeout` steps.
- PLAN: pick the nearest free partition of the cognitive map that the robot has not yet
  visited, plan through the topological graph (shortest path) and turn it into
  axis-parallel waypoints through the shared boundaries.
- GOTO: drive the waypoints; an unknown obstacle in the way starts a new FOLLOW.

Low-level safety on every state: obstacle avoidance of walls and other robots (sonar),
stuck detection (back off and turn; a held follow is taken up again), bounded timeouts
everywhere, so it never spins forever. Obstacles already followed are recognised by their
loops and not followed again; a follow that comes round to any earlier point of its own
path has closed its loop.

Pose estimate (odometry frame): `cogmap_env.agents.pose_estimate` (odometry re-integrated
along a heading corrected against the map's axes). The side pairs' square-on echoes of a
followed boundary also enter the cognitive map's edge points (`echo_weight`), which places
its faces and corners better than the cone-smeared local grid alone.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numba
import numpy as np

from cogmap_env.agents.base import ControllerTeam
from cogmap_env.agents.map_sharing import MapSharing, Shared
from cogmap_env.agents.paper_state import EscapeState, FollowState, MapMemory
from cogmap_env.agents.pose_estimate import PoseEstimate
from cogmap_env.agents.reactive import (
    FRONT,
    SIDE_PAIRS,
    SafetyFilter,
    WallFollowing,
    avoid,
    front_distance,
    heading_error,
    keep_off_flanks,
)
from cogmap_env.mapping.cognitive_map import SENSOR_MODELS, CognitiveMap
from cogmap_env.mapping.corners import extract_corner_map
from cogmap_env.mapping.topological_graph import shortest_path, waypoints
from cogmap_env.merging.geometry import from_frame, to_frame
from cogmap_env.observation import POSE, SONAR, TURN_RATE
from cogmap_env.robot import SONAR_POSES

EXPLORE, FOLLOW, PLAN, GOTO, ESCAPE = "explore", "follow", "plan", "goto", "escape"
#: Clearance (m) the safety filter keeps: a little more than the default, since the
#: agent drives close along boundaries whose corners sonar may miss.
SAFETY_MARGIN = 0.12
#: The transducers facing backward (within 40 deg of straight back).
REAR = [10, 11, 12, 13]


def echo_point(pose: np.ndarray, k: int, r: float) -> np.ndarray:
    """Where sonar `k` reading `r` (m) placed its echo, on its axis, in the frame of
    `pose` (x, y m, theta rad)."""
    x, y, h = SONAR_POSES[k]
    return from_frame(pose, [(x + r * math.cos(h), y + r * math.sin(h))])[0]


@numba.njit(cache=True)
def _points_near(count, sum_x, sum_y, min_hits, ox, oy, res, x, y, reach, line_points):
    """Obstacle points (K, 2) within `reach` m (box) of (x, y): the edge map's points (cells
    of at least `min_hits` echoes, at their mean echo position; grid origin (ox, oy), cells
    of `res` m), then the `line_points` (M, 2) in the box."""
    ny, nx = count.shape
    ix0 = max(0, int((x - reach - ox) / res))
    iy0 = max(0, int((y - reach - oy) / res))
    ix1 = min(nx, int((x + reach - ox) / res) + 1)
    iy1 = min(ny, int((y + reach - oy) / res) + 1)
    out = np.empty((max(0, iy1 - iy0) * max(0, ix1 - ix0) + line_points.shape[0], 2))
    n = 0
    for iy in range(iy0, iy1):
        for ix in range(ix0, ix1):
            c = count[iy, ix]
            if c >= min_hits:
                out[n, 0] = sum_x[iy, ix] / c
                out[n, 1] = sum_y[iy, ix] / c
                n += 1
    for k in range(line_points.shape[0]):
        if abs(line_points[k, 0] - x) < reach and abs(line_points[k, 1] - y) < reach:
            out[n, 0] = line_points[k, 0]
            out[n, 1] = line_points[k, 1]
            n += 1
    return out[:n]


def _any_within(points: np.ndarray, pose: np.ndarray, radius: float) -> bool:
    """Whether any of `points` (K, 2) lies within `radius` m of `pose`'s position."""
    if not len(points):
        return False
    d2 = (points[:, 0] - pose[0]) ** 2 + (points[:, 1] - pose[1]) ** 2
    return bool(d2.min() < radius * radius)


def side_sign(side: str) -> float:
    """+1 for the "left" follow side, -1 for "right" (the sign of a turn toward it)."""
    return 1.0 if side == "left" else -1.0


def side_area(path: np.ndarray, side: str) -> float:
    """The area (m^2) the closed `path` (K, 2) encloses, positive when the follow `side`
    ("left" or "right") faces its inside (around an obstacle), negative when it faces out
    (along a room's walls)."""
    x, y = path[:, 0], path[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return side_sign(side) * area


@dataclass
class PaperConfig:
    """Tuning of the paper agent (m, steps of 100 ms)."""

    follow_side: str = "left"
    follow_distance: float = 0.55
    #: Observations one side-pair echo of a followed boundary counts for in the cognitive
    #: map's edge points (0: the map uses the local grid alone, as in the paper).
    echo_weight: float = 2.0
    #: Speed (fraction of the top speed) along a straight boundary.
    follow_speed: float = 0.7
    #: Speed along a long wall: tracked for over 1.5 m with over 2 m free ahead (None:
    #: `follow_speed` everywhere; see `WallFollowing`).
    follow_cruise_speed: float | None = 0.9
    #: Front reading (m) at which the follower turns in place at a wall ahead, and the
    #: largest angle (rad) it holds to a wall while closing in (the side transducers see a
    #: wall at steeper angles specularly and lose it).
    follow_turn_at: float = 0.5
    follow_max_approach: float = math.radians(17.0)
    approach_distance: float = 0.75
    loop_close_distance: float = 0.4
    loop_min_length: float = 3.0
    #: A cycle must enclose this much (m^2) to close a loop: a smaller one is the path
    #: curling on itself (around a 0.2 m thin wall at 0.55 m it encloses over 2 m^2).
    min_loop_area: float = 1.0
    follow_timeout: int = 1500
    goto_timeout: int = 600
    explore_timeout: int = 400
    #: Held in place: under `stuck_distance` m in `stuck_steps` without turning, or in
    #: `spin_steps` whatever it turned.
    stuck_steps: int = 40
    stuck_distance: float = 0.05
    spin_steps: int = 150
    #: Inverse sonar model of each robot's local grid, a name of
    #: `mapping.cognitive_map.SENSOR_MODELS`: "network" (the paper's neural interpretation,
    #: `sensor_network.load_grid_network`), "cone"
    #: (`mapping.sensor_models.nearest_cone_cell_model`) or "solid_network" (the first
    #: network, for comparison). The network maps as well, but its maps merged wrongly once
    #: in 200 benchmark pairs (README), so the cone model stays the default.
    sensor_model: str = "cone"
    #: Steps the map's remembered points may hold the robot still before the safety
    #: filter counts them `map_slack` m farther away, for `map_relaxed_steps`.
    map_block_steps: int = 12
    map_relaxed_steps: int = 30
    map_slack: float = 0.08
    visit_cell: float = 0.5
    known_obstacle_margin: float = 0.35
    #: A closed loop around an obstacle puts the inside of its boundary into the cognitive
    #: map's partitions as obstacle (`CognitiveMap.add_obstacle_outline`), whether or not
    #: the line fit found all its corners.
    outline_obstacles: bool = True
    #: Exploring, a direction whose nearest echo within `obstacle_range` m lies off every
    #: followed boundary scores `obstacle_bonus` more: head for obstacles still to map.
    obstacle_bonus: float = 4.0
    obstacle_range: float = 3.0
    #: Score bonus for keeping the current heading until the map's orientation is frozen:
    #: odometry slips in turns, so walls seen before the first turn fix it best.
    straight_bonus: float = 3.0
    #: The longest side-pair reading (m) used to measure the heading (`HeadingFilter`).
    heading_range: float = 0.9
    #: Side-pair wall directions whose mean fixes the map's orientation, collected while
    #: the heading's standard deviation is below `axis_heading_sd` (rad).
    axis_samples: int = 60
    axis_heading_sd: float = math.radians(2.0)
    #: Translation correction against known map lines: gain per observation, the largest
    #: offset (m) between a side wall and a known parallel line that is still a match, and
    #: the longest side reading (m) used.
    position_gain: float = 0.04
    position_window: float = 0.4
    position_range: float = 1.5
    #: Beyond the paper (`cogmap_env.agents.map_sharing`): "off" (each robot alone, as in
    #: the paper), "merge" (link frames by merging the cognitive maps, tried every
    #: `merge_every` steps) or "start_poses" (the env's ``share_start_poses=True``); linked
    #: robots share where they have been every `share_every` steps and when they come
    #: within `meet_range` m of each other.
    share_maps: str = "off"
    share_every: int = 200
    merge_every: int = 500
    meet_range: float = 5.0
    #: A follow ends after this many steps within `shared_path_radius` m of a teammate's
    #: trail: the teammate has already mapped that boundary.
    shared_follow_steps: int = 30
    shared_path_radius: float = 0.4
    #: A follow ends after this many steps within `shared_path_radius` m of the path of a
    #: boundary the robot already closed (odometry drift can hide it from the approach).
    retrace_steps: int = 40


@dataclass
class Loop:
    """An obstacle boundary the robot followed: its path (corrected odometry frame, m),
    whether it closed, and the convex corners (K, 2) mapped along it when it closed
    (None when it did not close)."""

    path: np.ndarray
    closed: bool
    side: str = "left"
    corners: np.ndarray | None = None
    #: Distance (m) at which the boundary was followed.
    distance: float = 0.55
    #: Why the follow ended: "closed", "lost" (the boundary vanished), "timeout",
    #: or "mapped" (on a teammate's trail or a boundary already closed).
    reason: str = "closed"

    @cached_property
    def boundary(self) -> np.ndarray:
        """Points (K, 2) of the followed boundary: the path shifted by `distance` toward
        the follow side."""
        p = self.path
        if len(p) < 2:
            return p
        d = np.diff(p, axis=0)
        d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
        offset = side_sign(self.side) * self.distance
        return 0.5 * (p[1:] + p[:-1]) + offset * np.column_stack([-d[:, 1], d[:, 0]])

    @property
    def around_obstacle(self) -> bool:
        """Whether the loop went around an obstacle (boundary on the follow side inside
        the loop: counter-clockwise for the left side), not along the room's walls."""
        return self.closed and side_area(self.path, self.side) > 0.0


@dataclass
class PaperRobot:
    """One robot's state machine and cognitive map; the rest of its state is grouped by
    concern (`cogmap_env.agents.paper_state`): `follow`, `escape`, `memory`, and `shared`
    (what teammates mapped)."""

    config: PaperConfig
    rng: np.random.Generator
    cmap: CognitiveMap = field(default_factory=CognitiveMap)
    state: str = EXPLORE
    timer: int = 0
    heading: float | None = None
    loops: list[Loop] = field(default_factory=list)
    route: list[np.ndarray] = field(default_factory=list)
    safety: SafetyFilter = field(default_factory=lambda: SafetyFilter(margin=SAFETY_MARGIN))
    follow: FollowState = field(default_factory=FollowState)
    escape: EscapeState = field(default_factory=EscapeState)
    memory: MapMemory = field(default_factory=MapMemory)
    #: What linked teammates mapped (their trails, visited cells, obstacle boundaries).
    shared: Shared = field(default_factory=Shared)

    #: The pose estimate (odometry re-integrated along the corrected heading).
    estimate: PoseEstimate = field(init=False)

    def __post_init__(self) -> None:
        self.estimate = PoseEstimate(self.config)

    @property
    def pose(self) -> np.ndarray:
        """The pose estimate (x, y m, theta rad; start frame)."""
        return self.estimate.pose

    # the names these had before the state was grouped (tests and scripts read them)
    @property
    def follow_path(self) -> list[np.ndarray]:
        """`follow.path`: the points (m, odometry frame) of the follow under way."""
        return self.follow.path

    @property
    def follow_arc(self) -> list[float]:
        """`follow.arc`: path length (m) at each follow-path point."""
        return self.follow.arc

    @property
    def follow_marks(self) -> list[int]:
        """`follow.marks`: side echoes recorded by each follow-path point."""
        return self.follow.marks

    @property
    def follow_length(self) -> float:
        """`follow.length`: the follow path's length (m)."""
        return self.follow.length

    @follow_length.setter
    def follow_length(self, value: float) -> None:
        self.follow.length = value

    @property
    def map_relaxed(self) -> int:
        """`memory.relaxed`: steps left with the map's points counted farther away."""
        return self.memory.relaxed

    # ------------------------------------------------------------------ step
    def act(self, obs: np.ndarray) -> np.ndarray:
        sonar = np.asarray(obs[SONAR], dtype=np.float64)
        odom = np.asarray(obs[POSE], dtype=np.float64)
        pose = self.estimate.update(sonar, odom, float(obs[TURN_RATE]), self.cmap)
        self.cmap.update(sonar, pose)
        self._visit(pose)
        self.timer += 1
        if self._stuck(pose) and self.state != ESCAPE:
            # held in a follow: back off, turn away from the boundary and take it up again
            self.escape.resume_follow = self.state == FOLLOW and self.follow.resumes < 3
            self._enter(ESCAPE)
            if self.escape.resume_follow:
                self.escape.turn = -side_sign(self.config.follow_side)
            else:
                self.escape.turn = 1.0 if self.rng.random() < 0.5 else -1.0
        handler = {
            EXPLORE: self._explore,
            FOLLOW: self._follow,
            PLAN: self._plan,
            GOTO: self._goto,
            ESCAPE: self._escape,
        }[self.state]
        action = handler(sonar, pose)
        # escaping, trust only what the sonars saw: a drifted map can wall the robot in
        extra = None if self.state == ESCAPE else self._obstacle_points(pose)
        if extra is not None and self.memory.relaxed:
            # held still by the map: its points count `map_slack` m farther away
            d = extra - pose[:2]
            extra = extra + self.config.map_slack * d / np.maximum(np.hypot(*d.T), 1e-6)[:, None]
        out = self.safety.filter(sonar, pose, action, extra)
        self._watch_map_block(action, out, extra is not None)
        return out

    def _watch_map_block(self, wanted: np.ndarray, out: np.ndarray, used_map: bool) -> None:
        """Count the steps the safety filter holds the robot still against a command to
        move or turn while it uses the map's points; after `map_block_steps` of them, the
        map's points count `map_slack` m farther away for `map_relaxed_steps` (the map has
        drifted where the robot stands, but a real corner stays an obstacle)."""
        cfg = self.config
        if self.memory.relaxed:
            self.memory.relaxed -= 1
            return
        held = (
            used_map
            and (wanted[0] > 0.1 or abs(wanted[1]) > 0.1)
            and abs(out[0]) < 0.05
            and abs(out[1]) < 0.05
        )
        self.memory.blocked = self.memory.blocked + 1 if held else 0
        if self.memory.blocked >= cfg.map_block_steps:
            self.memory.blocked = 0
            self.memory.relaxed = cfg.map_relaxed_steps

    def _obstacle_points(self, pose: np.ndarray, reach: float = 1.0) -> np.ndarray:
        """Remembered obstacle points (K, 2) near the robot: the map's edge points and its
        lines (sampled, extended past their ends to cover corners that sonar misses when
        approached diagonally)."""
        cm = self.cmap.last_corner_map
        if cm is not None and cm is not self.memory.lines_of:
            self.memory.lines_of = cm
            pts = [np.zeros((0, 2))]
            for ln in cm.lines:
                t = np.arange(ln.t0 - 0.1, ln.t1 + 0.1 + 1e-9, 0.05)
                pts.append(ln.centre + t[:, None] * ln.direction)
            self.memory.line_points = np.vstack(pts)
        e = self.cmap.edges
        return _points_near(
            e.count,
            e.sum_x,
            e.sum_y,
            float(self.cmap.min_hits),
            float(e.origin[0]),
            float(e.origin[1]),
            float(e.resolution),
            float(pose[0]),
            float(pose[1]),
            reach,
            self.memory.line_points,
        )

    def _enter(self, state: str) -> None:
        self.state = state
        self.timer = 0
        self.escape.history.clear()

    def _visit(self, pose: np.ndarray) -> None:
        key = (int(pose[0] // self.config.visit_cell), int(pose[1] // self.config.visit_cell))
        self.memory.visits[key] = self.memory.visits.get(key, 0) + 1

    def _stuck(self, pose: np.ndarray) -> bool:
        """Whether the robot has been held in place: it moved less than `stuck_distance` m
        in the last `stuck_steps` without turning (45 deg or more in all), or in the last
        `spin_steps` whatever it turned (turning in place cannot last longer)."""
        cfg = self.config
        h = self.escape.history
        h.append((float(pose[0]), float(pose[1]), float(pose[2])))
        if len(h) > cfg.spin_steps:
            h.pop(0)
        if len(h) > cfg.spin_steps - 1 and math.dist(h[0][:2], h[-1][:2]) < cfg.stuck_distance:
            return True
        n = cfg.stuck_steps
        if len(h) <= n:
            return False
        first, last = h[-n - 1], h[-1]
        if math.dist(first[:2], last[:2]) >= cfg.stuck_distance:
            return False
        turned = sum(abs(heading_error(b[2], a[2])) for a, b in zip(h[-n - 1 :], h[-n:]))
        return turned < math.radians(45.0)

    # ------------------------------------------------------------------ states
    def _explore(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        cfg = self.config
        if self.heading is None:
            self.heading = self._open_heading(sonar, pose)
        if front_distance(sonar) < cfg.approach_distance:
            if self._known_obstacle(sonar, pose) or self.timer < 10:
                self.heading = self._open_heading(sonar, pose, avoid_front=True)
            else:
                self._start_follow(pose)
                return self._follow(sonar, pose)
        if self.timer > cfg.explore_timeout:
            self.heading = self._open_heading(sonar, pose)
            self.timer = 0
        return self._drive_heading(sonar, pose, self.heading)

    def _start_follow(self, pose: np.ndarray) -> None:
        self._enter(FOLLOW)
        self.follow.follower = self._new_follower()
        self.follow.steps = 0
        self.follow.resumes = 0
        self.follow.path = [pose[:2].copy()]
        self.follow.path_array = np.zeros((0, 2))
        self.follow.arc = [0.0]
        self.follow.marks = [0]
        self.follow.echoes = []
        self.follow.length = 0.0
        self.follow.shared_steps = 0
        self.follow.retraced = 0

    def _new_follower(self) -> WallFollowing:
        cfg = self.config
        return WallFollowing(
            cfg.follow_side,
            cfg.follow_distance,
            cfg.follow_speed,
            acquire=True,
            narrow_gaps=True,
            max_approach=cfg.follow_max_approach,
            turn_at=cfg.follow_turn_at,
            remember_wall=True,
            cruise_speed=cfg.follow_cruise_speed,
        )

    def _follow(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        cfg = self.config
        self.follow.steps += 1
        last = self.follow.path[-1]
        step = math.dist(last, pose[:2])
        loop_from = None
        if step > 0.05:
            self.follow.path.append(pose[:2].copy())
            self.follow.length += step
            self.follow.arc.append(self.follow.length)
            self.follow.marks.append(len(self.follow.echoes))
            loop_from = self._cycle_start(pose)
        closed = loop_from is not None
        self.follow.follower.axis = self.cmap.rectifier.theta
        action, event = self.follow.follower.step(sonar, pose)
        if event == "follow":
            self._record_side_echoes(sonar, pose)
        self.follow.shared_steps = (
            self.follow.shared_steps + 1 if self._on_shared_trail(pose) else 0
        )
        self.follow.retraced = self.follow.retraced + 1 if self._on_closed_loop(pose) else 0
        mapped = (
            self.follow.shared_steps >= cfg.shared_follow_steps
            or self.follow.retraced >= cfg.retrace_steps
        )
        lost = event == "lost"
        if closed or mapped or lost or self.follow.steps > cfg.follow_timeout:
            path = np.array(self.follow.path[loop_from or 0 :])
            corners = self._loop_corners(path, self.follow.marks[loop_from]) if closed else None
            why = "closed" if closed else "mapped" if mapped else "lost" if lost else "timeout"
            loop = Loop(path, closed, cfg.follow_side, corners, cfg.follow_distance, why)
            self.loops.append(loop)
            if loop.around_obstacle and cfg.outline_obstacles:
                self.cmap.add_obstacle_outline(loop.boundary)
            self.memory.closed = None
            self._enter(PLAN)
            return np.zeros(2)
        return action

    def _cycle_start(self, pose: np.ndarray) -> int | None:
        """The index of the earliest follow-path point, at least `loop_min_length` m of
        path back, within `loop_close_distance` m of the robot: the boundary has come round
        (to the start, or, around a room left through no door, to a later point). The cycle
        must enclose `min_loop_area` m^2 or more."""
        cfg = self.config
        n = bisect.bisect_right(self.follow.arc, self.follow.length - cfg.loop_min_length)
        if n == 0:
            return None
        if len(self.follow.path_array) < n:
            self.follow.path_array = np.asarray(self.follow.path)
        p = self.follow.path_array[:n]
        near = np.flatnonzero(
            (p[:, 0] - pose[0]) ** 2 + (p[:, 1] - pose[1]) ** 2 < cfg.loop_close_distance**2
        )
        if not len(near):
            return None
        first = int(near[0])
        cycle = np.asarray(self.follow.path[first:])
        if abs(side_area(cycle, cfg.follow_side)) < cfg.min_loop_area:
            return None  # the path curled on itself
        return first

    def _on_closed_loop(self, pose: np.ndarray) -> bool:
        """Whether the robot follows a boundary it already closed again: it is within
        `shared_path_radius` m of that loop's path, and the point `follow_distance` m to
        its follow side is as near that loop's boundary (a box beside a wall keeps the
        robot near the room loop's path, but its face is far from the room's walls)."""
        if self.memory.closed is None:
            closed = [lp for lp in self.loops if lp.closed]
            self.memory.closed = (
                np.vstack([np.zeros((0, 2))] + [lp.path for lp in closed]),
                np.vstack([np.zeros((0, 2))] + [lp.boundary for lp in closed]),
            )
        paths, boundaries = self.memory.closed
        radius = self.config.shared_path_radius
        if not _any_within(paths, pose, radius):
            return False
        d = side_sign(self.config.follow_side) * self.config.follow_distance
        side = (pose[0] - d * math.sin(pose[2]), pose[1] + d * math.cos(pose[2]))
        return _any_within(boundaries, side, radius)

    def _on_shared_trail(self, pose: np.ndarray) -> bool:
        """Whether a teammate's trail passes within `shared_path_radius` m of the robot."""
        return _any_within(self.shared.trail, pose, self.config.shared_path_radius)

    def _record_side_echoes(self, sonar: np.ndarray, pose: np.ndarray) -> None:
        """Keep the follow side pair's echoes of the boundary being tracked: seen square
        on, they place its faces far better than the cone-smeared echoes around corners."""
        reach = self.config.follow_distance + 0.3
        for k in SIDE_PAIRS[self.config.follow_side]:
            if sonar[k] < reach:
                echo = echo_point(pose, int(k), float(sonar[k]))
                self.follow.echoes.append(echo)
                if self.config.echo_weight:
                    self.cmap.edges.add(echo, self.config.echo_weight)

    def _loop_corners(self, path: np.ndarray, first_echo: int = 0) -> np.ndarray:
        """The convex corners (K, 2) of the boundary just followed around `path`: lines
        fitted to the side pair's echoes of that boundary alone (from `first_echo` on: one
        revolution of drift, no cone-smeared corner echoes, no other wall to merge with)."""
        echoes = self.follow.echoes[first_echo:]
        if len(echoes) < 4:
            return np.zeros((0, 2))
        cm = self.cmap
        local = extract_corner_map(
            np.array(echoes),
            cm.line_resolution,
            free_points=path,
            rectifier=cm.rectifier,
        )
        return np.array([c.pos for c in local.corners if c.kind == "convex"]).reshape(-1, 2)

    def _plan(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        self.route = self._route_to_unvisited_partition(pose)
        self.heading = None if self.route else self._away_from_obstacle(sonar, pose)
        self._enter(GOTO if self.route else EXPLORE)
        return np.zeros(2)

    def _goto(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        cfg = self.config
        while self.route and math.dist(self.route[0], pose[:2]) < 0.25:
            self.route.pop(0)
        if not self.route or self.timer > cfg.goto_timeout:
            if self.route:
                self.memory.failed_targets.append(self.route[-1])
            self.route = []
            self.heading = self._open_heading(sonar, pose)
            self._enter(EXPLORE)
            return np.zeros(2)
        near = front_distance(sonar) < cfg.approach_distance - 0.2
        if near and not self._known_obstacle(sonar, pose):
            self._start_follow(pose)
            return self._follow(sonar, pose)
        target = self.route[0]
        bearing = math.atan2(target[1] - pose[1], target[0] - pose[0])
        return self._drive_heading(sonar, pose, bearing)

    def _escape(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        if self.timer < 10:
            return np.array([-0.4, 0.0]) if sonar[REAR].min() > 0.3 else np.zeros(2)
        if self.timer == 10:
            # turn toward the side with more room (a wedged robot cannot turn the other way)
            left, right = float(sonar[0:3].min()), float(sonar[5:8].min())
            if abs(left - right) > 0.1:
                self.escape.turn = 1.0 if left > right else -1.0
        if self.timer < 25:
            return np.array([0.0, self.escape.turn])
        if self.escape.resume_follow:
            self.escape.resume_follow = False
            self.follow.resumes += 1
            self._enter(FOLLOW)
            self.follow.follower = self._new_follower()
            return np.zeros(2)
        self.heading = self._open_heading(sonar, pose)
        self.route = []
        self._enter(EXPLORE)
        return np.zeros(2)

    # ------------------------------------------------------------------ helpers
    def _drive_heading(self, sonar: np.ndarray, pose: np.ndarray, heading: float) -> np.ndarray:
        escape = avoid(sonar, stop=0.35)
        if escape is not None:
            return escape
        err = heading_error(heading, float(pose[2]))
        turn = float(np.clip(2.0 * err + keep_off_flanks(sonar), -1.0, 1.0))
        room = min(1.0, max(0.0, (front_distance(sonar) - 0.3) / 0.8))
        speed = max(0.0, math.cos(err)) ** 2 * room
        return np.array([speed, turn])

    def _open_heading(
        self, sonar: np.ndarray, pose: np.ndarray, avoid_front: bool = False
    ) -> float:
        """The best open direction: long free range into unvisited cells.

        Once the map's dominant orientation is known, only its four axes are candidates:
        driving parallel or perpendicular to the walls, a box's corner is never approached
        diagonally (where both of its faces are specular to every transducer).
        """
        cell = self.config.visit_cell
        rect = self.cmap.rectifier
        if rect.theta is not None:
            heads = [rect.theta + k * math.pi / 2 for k in range(4)]
        else:
            heads = [float(pose[2])] + [float(pose[2] + a) for a in SONAR_POSES[:, 2]]
        best, best_score = float(pose[2]), -math.inf
        for h in heads:
            rel = heading_error(h, float(pose[2]))
            if avoid_front and abs(rel) < math.radians(35.0):
                continue
            k = int(
                np.argmin(
                    np.abs(np.remainder(SONAR_POSES[:, 2] - rel + math.pi, math.tau) - math.pi)
                )
            )
            near = [
                j
                for j in range(16)
                if abs(heading_error(float(SONAR_POSES[j, 2]), rel)) < math.radians(25.0)
            ]
            reach = min(min(float(sonar[j]) for j in (near or [k])), 4.0) - 0.5
            if reach <= 0.3:
                continue
            novelty = 0
            for d in np.arange(0.5, reach + 1e-9, cell):
                x, y = pose[0] + d * math.cos(h), pose[1] + d * math.sin(h)
                key = (int(x // cell), int(y // cell))
                novelty += key not in self.memory.visits and key not in self.shared.cells
            score = novelty + 0.2 * reach + self.rng.uniform(0.0, 0.5)
            if self._unmapped_echo(sonar, pose, near or [k]):
                score += self.config.obstacle_bonus
            if not rect.frozen and abs(rel) < math.radians(10.0):
                score += self.config.straight_bonus
            if score > best_score:
                best, best_score = h, score
        return best

    def _unmapped_echo(self, sonar: np.ndarray, pose: np.ndarray, beams: list[int]) -> bool:
        """Whether the nearest echo of `beams` lies within `obstacle_range` m and away
        from every boundary already followed (an obstacle still to map)."""
        k = min(beams, key=lambda j: float(sonar[j]))
        if not 0.5 < float(sonar[k]) < self.config.obstacle_range:
            return False
        return not self._on_followed_boundary(echo_point(pose, k, float(sonar[k])), 0.5)

    def _on_followed_boundary(self, point: np.ndarray, margin: float) -> bool:
        """Whether `point` (odometry frame) lies within `margin` m of a boundary the robot
        (or a teammate, when maps are shared) followed."""
        boundaries = [loop.boundary for loop in self.loops] + self.shared.boundaries
        return any(len(b) and np.min(np.hypot(*(b - point).T)) < margin for b in boundaries)

    def _away_from_obstacle(self, sonar: np.ndarray, pose: np.ndarray) -> float:
        """After a loop: leave perpendicular to the boundary, away from the obstacle."""
        return float(pose[2] - side_sign(self.config.follow_side) * math.pi / 2)

    def _known_obstacle(self, sonar: np.ndarray, pose: np.ndarray) -> bool:
        """Whether the nearest echo ahead lies on a boundary the robot (or a teammate,
        when maps are shared) already followed, within `known_obstacle_margin` m of it, or
        the robot stands on a teammate's trail (the teammate has mapped what is around)."""
        if self._on_shared_trail(pose):
            return True
        if not self.loops and not self.shared.boundaries:
            return False
        k = FRONT[int(np.argmin(sonar[FRONT]))]
        echo = echo_point(pose, k, float(sonar[k]))
        return self._on_followed_boundary(echo, self.config.known_obstacle_margin)

    def _route_to_unvisited_partition(self, pose: np.ndarray) -> list[np.ndarray]:
        """Axis-parallel waypoints (odometry frame) to the nearest unvisited free partition."""
        cmap = self.cmap
        cmap.corner_map()
        parts = cmap.partitions
        if parts is None:
            return []
        graph = cmap.topological_graph()
        rectified = (0.0, 0.0, cmap.theta)  # the cognitive map's axis-aligned frame
        here_r = to_frame(rectified, pose[:2])[0]
        here = parts.locate(*here_r)
        if here is None or here not in graph:
            return []
        trail = np.vstack([cmap.trail, self.shared.trail])
        trail_r = to_frame(rectified, trail)
        failed = list(to_frame(rectified, self.memory.failed_targets))
        best: tuple[float, list[int]] | None = None
        for node, data in graph.nodes(data=True):
            if data["kind"] != "free" or node == here or data["area"] < 1.0:
                continue
            x0, y0, x1, y1 = data["rect"]
            inside = (
                (trail_r[:, 0] > x0)
                & (trail_r[:, 0] < x1)
                & (trail_r[:, 1] > y0)
                & (trail_r[:, 1] < y1)
            )
            if inside.any():
                continue
            centre = np.array(data["centre"])
            if any(np.linalg.norm(centre - f) < 0.5 for f in failed):
                continue
            try:
                path = shortest_path(graph, here, node)
            except nx.NetworkXNoPath:
                continue
            length = sum(graph.edges[a, b]["cost"] for a, b in zip(path[:-1], path[1:]))
            if best is None or length < best[0]:
                best = (length, path)
        if best is None:
            return []
        pts = waypoints(graph, best[1], start=here_r)
        return list(from_frame(rectified, pts)[1:])


class PaperAgent(ControllerTeam):
    """The paper's explorer for 1..N robots, each mapping independently (as in the paper).

    `maps()` returns each robot's `CognitiveMap` for merging, drawing and export.
    """

    def __init__(self, config: PaperConfig | None = None) -> None:
        self.config = cfg = config or PaperConfig()
        if cfg.sensor_model not in SENSOR_MODELS:
            raise ValueError(
                f"sensor_model must be one of {SENSOR_MODELS}, got {cfg.sensor_model!r:.60}"
            )
        self.sharing = MapSharing(
            cfg.share_maps, cfg.share_every, cfg.merge_every, cfg.meet_range, cfg.visit_cell
        )
        super().__init__(
            lambda agent, rng: PaperRobot(
                self.config, rng, CognitiveMap(sensor_model=cfg.sensor_model)
            )
        )

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.sharing.reset()

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict] | None = None
    ) -> dict[str, np.ndarray]:
        actions = super().act(observations, infos)
        self.sharing.update(self._controllers, infos)
        return actions

    def maps(self) -> dict[str, CognitiveMap]:
        return {agent: robot.cmap for agent, robot in self._controllers.items()}

    def states(self) -> dict[str, str]:
        """Each robot's current state (for debugging and rendering)."""
        return {agent: robot.state for agent, robot in self._controllers.items()}
