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
stuck detection (back off and turn), bounded timeouts everywhere, so it never spins forever.
Obstacles already followed are recognised by their loops and not followed again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from cogmap_env.agents.base import ControllerTeam
from cogmap_env.agents.reactive import (
    SafetyFilter,
    WallFollowing,
    avoid,
    front_distance,
    heading_error,
    keep_off_flanks,
)
from cogmap_env.mapping.cognitive_map import CognitiveMap
from cogmap_env.mapping.topological_graph import shortest_path, waypoints

EXPLORE, FOLLOW, PLAN, GOTO, ESCAPE = "explore", "follow", "plan", "goto", "escape"


@dataclass
class PaperConfig:
    """Tuning of the paper agent (m, steps of 100 ms)."""

    follow_side: str = "left"
    follow_distance: float = 0.55
    approach_distance: float = 0.75
    loop_close_distance: float = 0.4
    loop_min_length: float = 3.0
    follow_timeout: int = 1500
    goto_timeout: int = 600
    explore_timeout: int = 400
    stuck_steps: int = 40
    stuck_distance: float = 0.05
    visit_cell: float = 0.5
    known_obstacle_margin: float = 0.5


@dataclass
class Loop:
    """An obstacle boundary the robot followed: its odometry path and whether it closed."""

    path: np.ndarray
    closed: bool


@dataclass
class PaperRobot:
    """One robot's state machine and cognitive map."""

    config: PaperConfig
    rng: np.random.Generator
    cmap: CognitiveMap = field(default_factory=CognitiveMap)
    state: str = EXPLORE
    timer: int = 0
    heading: float | None = None
    follow_path: list[np.ndarray] = field(default_factory=list)
    follow_length: float = 0.0
    loops: list[Loop] = field(default_factory=list)
    route: list[np.ndarray] = field(default_factory=list)
    visits: dict[tuple[int, int], int] = field(default_factory=dict)
    history: list[np.ndarray] = field(default_factory=list)
    escape_turn: float = 1.0
    follower: WallFollowing | None = None
    safety: SafetyFilter = field(default_factory=SafetyFilter)
    failed_targets: list[np.ndarray] = field(default_factory=list)

    # ------------------------------------------------------------------ step
    def act(self, obs: np.ndarray) -> np.ndarray:
        sonar, pose = np.asarray(obs[:16], dtype=np.float64), np.asarray(obs[16:19], float)
        self.cmap.update(sonar, pose)
        self._visit(pose)
        self.timer += 1
        if self._stuck(pose) and self.state != ESCAPE:
            self._enter(ESCAPE)
            self.escape_turn = 1.0 if self.rng.random() < 0.5 else -1.0
        handler = {
            EXPLORE: self._explore,
            FOLLOW: self._follow,
            PLAN: self._plan,
            GOTO: self._goto,
            ESCAPE: self._escape,
        }[self.state]
        return self.safety.filter(sonar, pose, handler(sonar, pose))

    def _enter(self, state: str) -> None:
        self.state = state
        self.timer = 0
        self.history.clear()

    def _visit(self, pose: np.ndarray) -> None:
        key = (int(pose[0] // self.config.visit_cell), int(pose[1] // self.config.visit_cell))
        self.visits[key] = self.visits.get(key, 0) + 1

    def _stuck(self, pose: np.ndarray) -> bool:
        self.history.append(pose[:2].copy())
        n = self.config.stuck_steps
        if len(self.history) > n:
            self.history.pop(0)
            return math.dist(self.history[0], self.history[-1]) < self.config.stuck_distance
        return False

    # ------------------------------------------------------------------ states
    def _explore(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        cfg = self.config
        if self.heading is None:
            self.heading = self._open_heading(sonar, pose)
        if front_distance(sonar) < cfg.approach_distance:
            if self._known_obstacle(pose) or self.timer < 10:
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
        self.follower = WallFollowing(self.config.follow_side, self.config.follow_distance)
        self.follow_path = [pose[:2].copy()]
        self.follow_length = 0.0

    def _follow(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        cfg = self.config
        last = self.follow_path[-1]
        step = math.dist(last, pose[:2])
        if step > 0.05:
            self.follow_path.append(pose[:2].copy())
            self.follow_length += step
        start = self.follow_path[0]
        closed = (
            self.follow_length > cfg.loop_min_length
            and math.dist(start, pose[:2]) < cfg.loop_close_distance
        )
        action, event = self.follower.step(sonar, pose)
        if closed or event == "lost" or self.timer > cfg.follow_timeout:
            self.loops.append(Loop(np.array(self.follow_path), closed))
            self._enter(PLAN)
            return np.zeros(2)
        return action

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
                self.failed_targets.append(self.route[-1])
            self.route = []
            self.heading = self._open_heading(sonar, pose)
            self._enter(EXPLORE)
            return np.zeros(2)
        if front_distance(sonar) < cfg.approach_distance - 0.2 and not self._known_obstacle(pose):
            self._start_follow(pose)
            return self._follow(sonar, pose)
        target = self.route[0]
        bearing = math.atan2(target[1] - pose[1], target[0] - pose[0])
        return self._drive_heading(sonar, pose, bearing)

    def _escape(self, sonar: np.ndarray, pose: np.ndarray) -> np.ndarray:
        if self.timer < 10:
            return np.array([-0.4, 0.0]) if sonar[8:16].min() > 0.3 else np.zeros(2)
        if self.timer < 25:
            return np.array([0.0, self.escape_turn])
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
        """The heading of the best open direction: long free range into unvisited cells."""
        from cogmap_env.robot import SONAR_POSES

        best, best_score = float(pose[2]), -math.inf
        cell = self.config.visit_cell
        for k in range(16):
            if avoid_front and k in (2, 3, 4, 5):
                continue
            reach = min(float(sonar[k]), 4.0) - 0.5
            if reach <= 0.3:
                continue
            h = float(pose[2] + SONAR_POSES[k, 2])
            novelty = 0
            for d in np.arange(0.5, reach + 1e-9, cell):
                x, y = pose[0] + d * math.cos(h), pose[1] + d * math.sin(h)
                novelty += self.visits.get((int(x // cell), int(y // cell)), 0) == 0
            score = novelty + 0.2 * reach + self.rng.uniform(0.0, 0.5)
            if score > best_score:
                best, best_score = h, score
        return best

    def _away_from_obstacle(self, sonar: np.ndarray, pose: np.ndarray) -> float:
        """After a loop: leave perpendicular to the boundary, away from the obstacle."""
        side = 1.0 if self.config.follow_side == "left" else -1.0
        return float(pose[2] - side * math.pi / 2)

    def _known_obstacle(self, pose: np.ndarray) -> bool:
        """Whether the robot is next to a boundary it already followed."""
        margin = self.config.known_obstacle_margin
        return any(np.min(np.hypot(*(loop.path - pose[:2]).T)) < margin for loop in self.loops)

    def _route_to_unvisited_partition(self, pose: np.ndarray) -> list[np.ndarray]:
        """Axis-parallel waypoints (odometry frame) to the nearest unvisited free partition."""
        cmap = self.cmap
        cmap.corner_map()
        parts = cmap.partitions
        if parts is None:
            return []
        graph = cmap.topological_graph()
        c, s = math.cos(cmap.theta), math.sin(cmap.theta)
        here_r = (c * pose[0] + s * pose[1], -s * pose[0] + c * pose[1])
        here = parts.locate(*here_r)
        if here is None or here not in graph:
            return []
        trail = cmap.trail
        trail_r = np.column_stack(
            [c * trail[:, 0] + s * trail[:, 1], -s * trail[:, 0] + c * trail[:, 1]]
        )
        failed = [
            np.array([c * p[0] + s * p[1], -s * p[0] + c * p[1]]) for p in self.failed_targets
        ]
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
        back = np.column_stack([c * pts[:, 0] - s * pts[:, 1], s * pts[:, 0] + c * pts[:, 1]])
        return [p for p in back[1:]]


class PaperAgent(ControllerTeam):
    """The paper's explorer for 1..N robots, each mapping independently (as in the paper).

    `maps()` returns each robot's `CognitiveMap` for merging, drawing and export.
    """

    def __init__(self, config: PaperConfig | None = None) -> None:
        self.config = config or PaperConfig()
        super().__init__(lambda agent, rng: PaperRobot(self.config, rng))

    def maps(self) -> dict[str, CognitiveMap]:
        return {agent: robot.cmap for agent, robot in self._controllers.items()}

    def states(self) -> dict[str, str]:
        """Each robot's current state (for debugging and rendering)."""
        return {agent: robot.state for agent, robot in self._controllers.items()}
