"""Frontier-based exploration (Yamauchi 1997) with optional Burgard-style team coordination.

Each robot builds its own log-odds `OccupancyGrid` in its odometry frame from its sonar
readings and odometry pose estimate (never true poses). Every `replan_every` steps, or when
its goal is reached, unreachable or abandoned, a robot plans:

1. labels of its grid (thin unknown sonar-gap slivers inside free space count as free);
2. frontier cells = free cells with an unknown 4-neighbour, 8-connected clusters of at least
   `min_cluster` cells; each cluster's goal is its reachable cell nearest its centroid;
3. a Dijkstra distance field from the robot over free cells, lethal within the robot radius
   (`robot.BODY_RADIUS` + `margin`) of occupied cells and penalised up to `soft_radius`;
4. goal = argmax over clusters of utility (frontier length, m, capped) - `cost_weight` x
   path length (m), with a bonus for keeping the current goal.

The path is followed by a pure-pursuit controller with sonar slow-down and repulsion (other
robots are not in the map), every command through the `reactive.SafetyFilter` the other
agents use (a wall the grid holds with holes does not stop a path); a robot that makes no
progress for `stuck_steps` abandons its goal and, for `backoff_steps`, drives the moving
command that keeps the most clearance from the echoes its filter remembers
(`SafetyFilter.freest`: a robot held still by the filter beside a door jamb turned and
reversed into it). While frontiers remain but none is reachable (a corner start in an
open hall, where the grid holds a few cells; goals abandoned as stuck), it wanders for
`wander_steps` toward the sonars' most open direction, forgets the abandoned goals and plans
again; after `failed_plans` such plans in a row (a room whose door the echo arcs closed in
its map), and with no frontier left, it follows walls for `follow_steps` steps (a right-hand
`WallFollowerController`, which turns into every door of the boundary it follows) before it
plans again (`fallback="wander"`: as the random walk, a random heading from the reset seed
held for `long_wander_min` to `long_wander_max` steps).

No-echo readings (mostly the open space of a hall, sometimes a specular miss) clear the
middle of their cone out to `noecho_clear` m and may label it free, stopping at the first
cell the grid holds occupied (`FrontierSonarModel`): without that, a robot in a hall whose
walls lie beyond the sonar range maps almost nothing and has no frontier to drive to, and
with the clearing unoccluded, specular misses clear corridor walls and put frontiers
behind them.

Coordination (``coordinate=True``) needs each robot's odometry frame in a common frame:
``infos[agent]["start_pose"]`` (env option ``share_start_poses=True``, robot_0's start frame)
or `Frontier.set_transforms`. Robots with a known transform then plan on one grid fused
from all their grids, in agent order; a chosen goal t discounts the utility of the clusters
near it for the robots that plan after it by the factor 1 - max(0, 1 - |t - c| / coord_range)
(Burgard et al. 2005). Without transforms each robot explores on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from cogmap_env import robot
from cogmap_env.agents.grid_planning import (
    crop_known,
    distance_field,
    extract_path,
    fill_gaps,
    frontier_clusters,
    traversal_cost,
)
from cogmap_env.agents.reactive import SafetyFilter, avoid, heading_error, keep_off_flanks
from cogmap_env.agents.wall_follower import WallFollowerController
from cogmap_env.metric.beam_model import BeamModel
from cogmap_env.metric.occupancy import OccupancyGrid, SensorModel, update_grid
from cogmap_env.observation import POSE, SONAR

Pose = tuple[float, float, float]

#: Readings at or beyond this (m) count as no echo: the env adds range noise to max-range
#: readings (sigma 6 cm at 5 m), which a model with the true maximum would take for echoes
#: near 5 m and clear through the walls that a specular miss skipped.
NO_ECHO_RANGE = robot.SONAR_MAX_RANGE - 0.25


@numba.njit(cache=True)
def _clear_no_echo(L, ox, oy, res, pose, ranges, sonar_poses, no_echo, reach, l_free, floor):
    """Lower the log-odds of cells along 3 rays (0, +/-7.5 deg) of every no-echo reading
    by `l_free`, down to `floor`, out to `reach` m; a ray stops at a cell held occupied."""
    ny, nx = L.shape
    c, s = math.cos(pose[2]), math.sin(pose[2])
    step = 0.5 * res
    touched = np.zeros((ny, nx), dtype=np.bool_)
    for k in range(ranges.shape[0]):
        if ranges[k] < no_echo:
            continue
        wx = pose[0] + c * sonar_poses[k, 0] - s * sonar_poses[k, 1]
        wy = pose[1] + s * sonar_poses[k, 0] + c * sonar_poses[k, 1]
        for j in range(3):
            a = pose[2] + sonar_poses[k, 2] + (j - 1) * math.radians(7.5)
            ca, sa = math.cos(a), math.sin(a)
            for i in range(1, int(reach / step) + 1):
                ix = int(math.floor((wx + i * step * ca - ox) / res))
                iy = int(math.floor((wy + i * step * sa - oy) / res))
                if ix < 0 or iy < 0 or ix >= nx or iy >= ny or L[iy, ix] > 0.0:
                    break
                touched[iy, ix] = True
    for iy in range(ny):
        for ix in range(nx):
            if touched[iy, ix] and L[iy, ix] > floor:
                L[iy, ix] = max(L[iy, ix] + l_free, floor)


class FrontierSonarModel:
    """The frontier agent's inverse sonar model (a `cogmap_env.metric.occupancy.SensorModel`):
    echoes through `BeamModel` (rays across the cone's middle `clear_cone`, occluded by
    cells held occupied), no-echo readings through an occluded clearing of their own.

    The cone model cleared whole cones, through the walls of a corridor met obliquely, and
    put frontiers behind them that the robot drove at for the rest of the episode.

    A reading at or beyond `NO_ECHO_RANGE` clears cells along three rays of the cone's
    middle out to `clear_range` m by `l_free` per scan, down to `floor` (below the free
    threshold, so open space is labelled free), stopping at the first cell held occupied:
    a wall the grid already holds is not cleared through by a specular miss.
    """

    def __init__(
        self,
        clear_range: float = 2.0,
        floor: float = -1.5,
        l_free: float = -0.45,
        clear_cone: float = math.radians(15.0),
    ) -> None:
        self.beam = BeamModel(clear_cone=clear_cone, max_range=NO_ECHO_RANGE)
        self.clear_range, self.floor, self.l_free = clear_range, floor, l_free
        self.sonar_poses = self.beam.sonar_poses

    def reach(self, ranges: np.ndarray) -> float:
        return max(self.beam.reach(ranges), self.clear_range + 0.3)

    def update(self, L, origin, res, pose, ranges, truth=None) -> int:
        pose = np.asarray(pose, np.float64)
        ranges = np.asarray(ranges, np.float64)
        _clear_no_echo(
            L,
            float(origin[0]),
            float(origin[1]),
            float(res),
            pose,
            ranges,
            self.sonar_poses,
            NO_ECHO_RANGE,
            self.clear_range,
            self.l_free,
            self.floor,
        )
        return self.beam.update(L, origin, res, pose, ranges)


@dataclass
class FrontierConfig:
    """Tuning of the frontier agent (lengths in m, counts in steps of 100 ms or cells)."""

    replan_every: int = 10
    min_cluster: int = 5
    margin: float = 0.05
    soft_radius: float = 0.7
    gain_cap: float = 3.0
    cost_weight: float = 0.5
    keep_bonus: float = 1.0
    coord_range: float = 3.0
    lookahead: float = 0.5
    reach_tolerance: float = 0.35
    turn_in_place: float = 0.9
    max_speed: float = 0.8
    stop_distance: float = 0.25
    stuck_steps: int = 40
    stuck_distance: float = 0.15
    backoff_steps: int = 12
    exclude_radius: float = 0.6
    fuse_clamp: float = 5.0
    teammate_radius: float = 0.55
    escape_radius: float = 0.5
    lethal_penalty: float = 20.0
    #: How far (m) a no-echo reading clears its cone, and the log-odds floor of that
    #: clearing (below the free threshold, so it labels cells free).
    noecho_clear: float = 2.0
    noecho_floor: float = -1.5
    #: Steps of wandering toward open space when frontiers remain but none is reachable.
    wander_steps: int = 10
    #: After this many plans in a row found no reachable frontier (a sonar map whose doors
    #: are closed by echo arcs), wander like the random walk: a random heading held for
    #: `long_wander_min` to `long_wander_max` steps (drawn), then plan again.
    failed_plans: int = 10
    long_wander_min: int = 20
    long_wander_max: int = 80
    #: What a robot does after `failed_plans` failed plans, or with no frontier left:
    #: "follow" walls (a right-hand `WallFollowerController`, kept per robot) for
    #: `follow_steps` steps before it plans again (a follower turns into every door of
    #: the boundary it follows, closed or not in the map); "wander": the long wander above.
    fallback: str = "follow"
    follow_steps: int = 300


@dataclass
class _Robot:
    """One robot's map, estimate and navigation state (positions in its odometry frame)."""

    grid: OccupancyGrid
    pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    goal: np.ndarray | None = None
    path: np.ndarray | None = None
    progress: int = 0
    since_plan: int = 10**9
    recover: int = 0
    wander: int = 0
    wander_heading: float = 0.0
    finished: bool = False
    failed: int = 0
    history: list[np.ndarray] = field(default_factory=list)
    excluded: list[np.ndarray] = field(default_factory=list)
    safety: SafetyFilter = field(default_factory=SafetyFilter)
    follower: WallFollowerController | None = None
    follow: int = 0  # steps left of wall following
    escape: np.ndarray = field(default_factory=lambda: np.zeros(2))  # back-off command


def compose(frame: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """`pose` (x, y, theta) given in `frame`, expressed where `frame` (x, y, theta) lives."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    x, y = pose[0], pose[1]
    return np.array(
        [
            frame[0] + c * x - s * y,
            frame[1] + s * x + c * y,
            math.remainder(frame[2] + pose[2], math.tau),
        ]
    )


def _to_frame(frame: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (K, 2) of the frame's parent expressed in `frame` (inverse of `compose`)."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    d = np.asarray(points, dtype=np.float64) - frame[:2]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def _from_frame(frame: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (K, 2) given in `frame` expressed in its parent."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    p = np.asarray(points, dtype=np.float64)
    return np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]]) + frame[:2]


_IDENTITY = np.zeros(3)


class Frontier:
    """Team policy: frontier exploration per robot, coordinated when frames are shared.

    Args:
        coordinate: fuse maps and spread goals over robots whose odometry frames are known
            in a common frame (from ``infos[agent]["start_pose"]`` or `set_transforms`).
        config: tuning (`FrontierConfig`).
        model: inverse sonar model for the grids (default: `FrontierSonarModel`, no-echo
            readings from `NO_ECHO_RANGE` on clearing `noecho_clear` m).
        resolution: grid cell size (m).
    """

    def __init__(
        self,
        coordinate: bool = False,
        config: FrontierConfig | None = None,
        model: SensorModel | None = None,
        resolution: float = 0.1,
    ) -> None:
        self.coordinate = coordinate
        self.config = config or FrontierConfig()
        self.model = model or FrontierSonarModel(self.config.noecho_clear, self.config.noecho_floor)
        self.resolution = resolution
        self._lethal = robot.BODY_RADIUS + self.config.margin
        self._escape = int(math.ceil(self.config.escape_radius / resolution))
        n = int(math.ceil(0.8 * robot.BODY_RADIUS / resolution))
        gy, gx = np.mgrid[-n : n + 1, -n : n + 1]
        self._disk = np.hypot(gx, gy) * resolution <= 0.8 * robot.BODY_RADIUS
        self.reset()

    # ------------------------------------------------------------------ policy API
    def reset(self, seed: int | None = None) -> None:
        """Forget maps, goals and frames; `seed` seeds the long wanders' random headings
        (None: seed 0, so the agent stays deterministic)."""
        self._rng = np.random.default_rng(0 if seed is None else seed)
        self._robots: dict[str, _Robot] = {}
        self._transforms: dict[str, np.ndarray] = {}
        self._manual = False
        self._fused: OccupancyGrid | None = None

    def set_transforms(self, transforms: dict[str, Pose]) -> None:
        """Each robot's odometry frame (x, y, theta) in a common frame (e.g. from a map merge).

        Overrides shared start poses from then on; used only with ``coordinate=True``.
        """
        self._transforms.update({a: np.asarray(t, dtype=np.float64) for a, t in transforms.items()})
        self._manual = True

    def act(
        self, observations: dict[str, np.ndarray], infos: dict[str, dict] | None = None
    ) -> dict[str, np.ndarray]:
        """Update each robot's grid with its observation, replan if due, return (v, omega)."""
        if infos and self.coordinate and not self._manual:
            for agent, info in infos.items():
                if "start_pose" in info:
                    self._transforms[agent] = np.asarray(info["start_pose"], dtype=np.float64)
        for agent, obs in observations.items():
            self._sense(agent, obs)
        due = [a for a in observations if self._due(self._robots[a])]
        if due:
            self._replan(due)
        out = {}
        for a, obs in observations.items():
            r = self._robots[a]
            if r.follow > 0 or (r.finished and self.config.fallback == "follow"):
                out[a] = self._follow(r, obs)  # the follower filters with r.safety
                continue
            wanted = self._drive(r, obs)
            out[a] = r.safety.filter(obs[SONAR], r.pose, wanted).astype(np.float32)
        return out

    def _follow(self, r: _Robot, obs: np.ndarray) -> np.ndarray:
        """One step of the robot's wall follower (created on first use; it shares the
        robot's `SafetyFilter`)."""
        if r.follower is None:
            rng = np.random.default_rng(self._rng.integers(2**32))
            # along the walls, not farther out: the follower is there to find the doors
            r.follower = WallFollowerController(rng=rng, widen=0.0)
            r.follower.safety = r.safety
        r.follow = max(r.follow - 1, 0)
        return np.asarray(r.follower.act(obs), dtype=np.float32)

    def maps(self) -> dict[str, OccupancyGrid]:
        """Each robot's own occupancy grid, in its odometry frame."""
        return {agent: r.grid for agent, r in self._robots.items()}

    def fused_map(self) -> OccupancyGrid | None:
        """The team grid of the last coordinated plan (common frame), if any."""
        return self._fused

    def targets(self, common: bool = False) -> dict[str, np.ndarray | None]:
        """Each robot's current goal (x, y): in its odometry frame, or the common frame."""
        out: dict[str, np.ndarray | None] = {}
        for agent, r in self._robots.items():
            goal = r.goal
            if goal is not None and common:
                t = self._transforms.get(agent)
                goal = None if t is None else _from_frame(t, goal[None])[0]
            out[agent] = goal
        return out

    # ------------------------------------------------------------------ sensing
    def _sense(self, agent: str, obs: np.ndarray) -> None:
        r = self._robots.get(agent)
        if r is None:
            grid = OccupancyGrid.centred((0.0, 0.0), 4.0, self.resolution, frame=f"odom:{agent}")
            r = self._robots[agent] = _Robot(grid)
        r.pose = np.asarray(obs[POSE], dtype=np.float64)
        update_grid(r.grid, r.pose, np.asarray(obs[SONAR], dtype=np.float64), self.model)
        self._clear_footprint(r.grid, r.pose)
        r.since_plan += 1
        r.history.append(r.pose[:2].copy())
        if len(r.history) > self.config.stuck_steps:
            r.history.pop(0)

    def _clear_footprint(self, grid: OccupancyGrid, pose: np.ndarray) -> None:
        """The cells under the robot are free (it stands there)."""
        n = self._disk.shape[0] // 2
        cx, cy = (int(v) for v in grid.world_to_cell(pose[:2]))
        ny, nx = grid.shape
        if n <= cx < nx - n and n <= cy < ny - n:
            view = grid.logodds[cy - n : cy + n + 1, cx - n : cx + n + 1]
            view[self._disk] = np.minimum(view[self._disk], -1.0)

    # ------------------------------------------------------------------ planning
    def _due(self, r: _Robot) -> bool:
        if r.recover > 0 or r.wander > 0 or r.follow > 0:
            return False
        if r.since_plan >= self.config.replan_every:
            return True
        if r.goal is None:
            return not r.finished
        return math.dist(r.goal, r.pose[:2]) < self.config.reach_tolerance

    def _replan(self, due: list[str]) -> None:
        for agent in due:
            r = self._robots[agent]
            if r.goal is not None and math.dist(r.goal, r.pose[:2]) < self.config.reach_tolerance:
                r.excluded.append(r.goal.copy())
                r.goal = r.path = None
        shared = [a for a in self._robots if self.coordinate and a in self._transforms]
        alone = [a for a in due if a not in shared]
        for agent in alone:
            r = self._robots[agent]
            self._plan_group(crop_known(r.grid), {agent: _IDENTITY}, [agent])
        if shared and any(a in shared for a in due):
            parts = [(crop_known(self._robots[a].grid), self._transforms[a]) for a in shared]
            self._fused = fused = self._fuse_frame(parts)
            for part, frame in parts:
                part.resampled(frame, fused, self.config.fuse_clamp)
            frames = {a: self._transforms[a] for a in shared}
            self._plan_group(fused, frames, [a for a in due if a in shared])

    def _fuse_frame(self, parts: list[tuple[OccupancyGrid, np.ndarray]]) -> OccupancyGrid:
        """An empty fixed grid in the common frame that holds every placed part."""
        corners = []
        for part, frame in parts:
            x0, y0, x1, y1 = part.extent
            box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
            corners.append(_from_frame(frame, box))
        pts = np.vstack(corners)
        res = self.resolution
        lo = np.floor(pts.min(axis=0) / res) * res
        shape = np.ceil((pts.max(axis=0) - lo) / res).astype(int) + 1
        return OccupancyGrid((int(shape[1]), int(shape[0])), tuple(lo), res, False, "common")

    def _plan_group(
        self, grid: OccupancyGrid, frames: dict[str, np.ndarray], planners: list[str]
    ) -> None:
        """Choose goals for `planners` on `grid`, whose frame holds every robot of `frames`."""
        cfg = self.config
        res = grid.resolution
        labels = fill_gaps(grid.labels())
        cost, lethal = traversal_cost(
            labels, res, self._lethal, cfg.soft_radius, lethal_penalty=cfg.lethal_penalty
        )
        near_mate = {}
        if len(frames) > 1:  # teammates are obstacles that the map does not hold
            everywhere = grid.cell_centres()
            for agent, frame in frames.items():
                at = compose(frame, self._robots[agent].pose)[:2]
                gap = np.hypot(everywhere[..., 0] - at[0], everywhere[..., 1] - at[1])
                near_mate[agent] = gap < cfg.teammate_radius
        cells, cluster = frontier_clusters(labels, cfg.min_cluster)
        centres = grid.cell_centres(cells)
        n_clusters = int(cluster.max()) + 1 if cluster.size else 0
        sizes = np.bincount(cluster, minlength=n_clusters).astype(np.float64)
        centroid = (
            np.column_stack([np.bincount(cluster, centres[:, k], n_clusters) for k in range(2)])
            / np.maximum(sizes, 1.0)[:, None]
        )
        gain = np.minimum(sizes * res, cfg.gain_cap)
        taken = [
            _from_frame(frames[a], self._robots[a].goal[None])[0]
            for a in frames
            if a not in planners and self._robots[a].goal is not None
        ]
        for agent in planners:
            r = self._robots[agent]
            frame = frames[agent]
            here = compose(frame, r.pose)
            blocked, weights = lethal, cost
            mates = [m for a, m in near_mate.items() if a != agent]
            if mates:
                blocked = lethal | np.logical_or.reduce(mates)
                weights = np.where(blocked & np.isfinite(cost), 1.0 + cfg.lethal_penalty, cost)
            start = tuple(grid.world_to_cell(here[:2]))
            dist, parent = distance_field(weights, blocked, start, self._escape)
            d = dist[cells[:, 1], cells[:, 0]] * res
            # cells at the robot itself (unseen ring under the sonars) would be reached at once
            ok = np.isfinite(d) & (
                np.hypot(centres[:, 0] - here[0], centres[:, 1] - here[1]) > cfg.reach_tolerance
            )
            if r.excluded and ok.any():
                bad = _from_frame(frame, np.asarray(r.excluded))
                near = np.hypot(*(centres[:, None, :] - bad[None, :, :]).transpose(2, 0, 1))
                ok &= near.min(axis=1) > cfg.exclude_radius
            r.since_plan = 0
            if not ok.any():
                r.goal = r.path = None
                # frontiers left but none to go to: wander to open space, retry old goals
                r.finished = not len(cells)
                if not r.finished:
                    r.failed += 1
                    r.wander = cfg.wander_steps
                    r.wander_heading = math.nan
                    if r.failed >= cfg.failed_plans and cfg.fallback == "follow":
                        r.wander, r.follow = 0, cfg.follow_steps
                    elif r.failed >= cfg.failed_plans:
                        lo, hi = cfg.long_wander_min, cfg.long_wander_max
                        r.wander = int(self._rng.integers(lo, max(lo, hi) + 1))
                        r.wander_heading = float(r.pose[2] + self._rng.uniform(-math.pi, math.pi))
                    r.excluded.clear()
                continue
            r.failed = 0
            idx = np.flatnonzero(ok)
            d2 = np.sum((centres[idx] - centroid[cluster[idx]]) ** 2, axis=1)
            order = idx[np.lexsort((d2, cluster[idx]))]
            _, first = np.unique(cluster[order], return_index=True)
            pick = order[first]
            utility = gain[cluster[pick]].copy()
            for t in taken:
                spread = np.hypot(*(centres[pick] - t).T)
                utility *= 1.0 - np.maximum(0.0, 1.0 - spread / cfg.coord_range)
            score = utility - cfg.cost_weight * d[pick]
            if r.goal is not None:
                old = _from_frame(frame, r.goal[None])[0]
                score += cfg.keep_bonus * (np.hypot(*(centres[pick] - old).T) < cfg.exclude_radius)
            best = pick[int(np.argmax(score))]
            path = grid.cell_centres(extract_path(parent, tuple(cells[best])))
            goal = _to_frame(frame, centres[best][None])[0]
            if r.goal is None or math.dist(goal, r.goal) > cfg.exclude_radius:
                r.history.clear()
            r.goal, r.path, r.progress, r.finished = goal, _to_frame(frame, path), 0, False
            taken.append(centres[best])

    # ------------------------------------------------------------------ control
    def _drive(self, r: _Robot, obs: np.ndarray) -> np.ndarray:
        cfg = self.config
        sonar = obs[SONAR]
        if r.recover > 0:
            r.recover -= 1
            return r.escape
        if r.wander > 0:
            r.wander -= 1
            return self._wander(r, sonar)
        if r.path is None:
            return np.zeros(2, dtype=np.float32)
        if (
            len(r.history) >= cfg.stuck_steps
            and math.dist(r.history[0], r.history[-1]) < cfg.stuck_distance
        ):
            r.excluded.append(r.goal.copy())
            r.goal = r.path = None
            r.history.clear()
            r.recover = cfg.backoff_steps
            r.escape = r.safety.freest()  # held for the whole back-off
            return r.escape
        x, y, th = r.pose
        path = r.path
        window = path[r.progress : r.progress + 30]
        r.progress += int(np.argmin(np.hypot(window[:, 0] - x, window[:, 1] - y)))
        ahead = path[r.progress :]
        dist = np.hypot(ahead[:, 0] - x, ahead[:, 1] - y)
        far = np.flatnonzero(dist >= cfg.lookahead)
        px, py = ahead[far[0]] if far.size else ahead[-1]
        alpha = heading_error(math.atan2(py - y, px - x), th)
        turn = float(np.clip(1.5 * alpha, -1.0, 1.0))
        if abs(alpha) > cfg.turn_in_place:
            return np.array([0.0, math.copysign(max(abs(turn), 0.5), alpha)], dtype=np.float32)
        speed = cfg.max_speed * (1.0 - abs(alpha) / cfg.turn_in_place * 0.7)
        speed = min(speed, float(dist[-1]) / 0.8 + 0.15)
        front = float(np.min(sonar[2:6]))
        speed = min(speed, cfg.max_speed * float(np.clip((front - cfg.stop_distance) / 0.6, 0, 1)))
        left, right = float(np.min(sonar[0:3])), float(np.min(sonar[5:8]))
        turn += 2.5 * (max(0.0, 0.5 - right) - max(0.0, 0.5 - left))
        if min(left, right) < 0.2:  # brushing something beside: creep while turning away
            speed = min(speed, 0.2)
        if front < cfg.stop_distance and abs(alpha) < 0.3:
            turn = 0.8 if left >= right else -0.8
        return np.array([speed, float(np.clip(turn, -1.0, 1.0))], dtype=np.float32)

    def _wander(self, r: _Robot, sonar: np.ndarray) -> np.ndarray:
        """Head for the most open of the front sonars' directions (chosen once per wander)
        and drive there, turning away from what comes near."""
        if math.isnan(r.wander_heading):
            k = int(np.argmax(sonar[:8] + 0.01 * np.arange(8)))  # ties: the right side
            r.wander_heading = float(r.pose[2] + robot.SONAR_POSES[k, 2])
        escape = avoid(sonar, stop=0.45)
        if escape is not None:
            r.wander_heading = math.nan
            return escape
        err = heading_error(r.wander_heading, float(r.pose[2]))
        turn = float(np.clip(2.0 * err + keep_off_flanks(sonar), -1.0, 1.0))
        room = float(np.clip((float(np.min(sonar[2:6])) - 0.3) / 0.8, 0.0, 1.0))
        speed = self.config.max_speed * max(0.0, math.cos(err)) ** 2 * room
        return np.array([speed, turn], dtype=np.float32)
