"""The metric pipeline's mapper (DESIGN.md section 4): per-robot grids, known-pose merged map,
coverage and explored area, updated by the env every step for every policy alike.

Known-pose merging places each robot's grid in the world by its true start pose and fuses
the grids by log-odds addition. Because log-odds updates add, the mapper gets the same map
(up to cell discretisation and clamping of the sum) by applying each robot's readings
directly to one world-frame grid aligned with the truth raster at the pose
true_start o odometry_estimate, and it keeps the label counts of that grid inside the same
compiled call (`cogmap_env.metric.beam_model.step_beams`), so a step costs one call. The per-robot
grids (odometry frame, drift included) are built lazily from a history of (estimate,
ranges) when `robot_maps()` asks for them.

Coverage (the headline metric) is what the merged map gets right, net of what it gets wrong:

    coverage = max(0, |seen reachable-free cells labelled free|
                      - |SOLID or unreachable cells labelled free|) / |reachable-free cells|

where a cell is *seen* once it lay within line of sight of some robot's sonar (its cone up
to the nearest surface, from the true pose; `explored`). A free label behind a wall earns
nothing, and a free label on a wall, an obstacle or unreachable space costs one correct
cell, so a map that labels everything free, or clears space through walls, scores below
the correct map of the same explored area. It follows the map as it is: when an echo puts
a wrongly cleared wall back, coverage rises; when an arc takes floor away, it falls.
"""

from __future__ import annotations

import math

import numpy as np

from cogmap_env.metric import scores
from cogmap_env.metric.beam_model import (
    N_COUNTS,
    OTHER_FREE,
    SEEN_FREE,
    SOLID_FREE,
    SOLID_OCCUPIED,
    BeamModel,
    mark_seen,
    net_count,
    seen_bitsets,
    step_beams,
)
from cogmap_env.metric.occupancy import (
    FREE_LOGODDS,
    OCCUPIED_LOGODDS,
    OccupancyGrid,
    SensorModel,
    replay_readings,
)
from cogmap_env.robot import N_SONARS, SONAR_POSES
from cogmap_env.worlds.world import FREE, SOLID, GroundTruth

#: Tracking label of SOLID cells that hold free space too (`beam_model` knows it by number).
MIXED = 3

#: Initial half-size (m) of a robot's odometry-frame grid; it grows as needed.
ROBOT_GRID_HALF_SIZE = 8.0
#: Half-angle (rad) of the line-of-sight cone of a single-ray sonar (its beam's cells).
SINGLE_RAY_SIGHT = math.radians(2.0)


class MetricMapper:
    """Per-robot occupancy grids, the known-pose merged map and the coverage metrics.

    Args:
        n_robots: number of robots N.
        truth: ground-truth raster; the merged map is aligned with it cell for cell.
        sensor_model: inverse sensor model (default `BeamModel.for_sonar(sonar)`); any
            `occupancy.SensorModel` works (slower: per-robot Python calls).
        resolution: cell size (m); must equal the truth raster's.
        sonar: the robots' `cogmap_env.sim.sonar.SonarModel` (default the Pioneer preset): the
            default inverse model and the line-of-sight cones are matched to it.
        mixed: bool [iy, ix] of the truth's shape: SOLID cells that also hold free space
            (`World.mixed_cells`); a free label there is neither right nor wrong (a ray
            along a wall crosses them), an occupied label is right.
    """

    def __init__(
        self,
        n_robots: int,
        truth: GroundTruth,
        sensor_model: SensorModel | None = None,
        resolution: float = 0.1,
        sonar: object | None = None,
        mixed: np.ndarray | None = None,
    ) -> None:
        if abs(resolution - truth.resolution) > 1e-9:
            raise ValueError(
                f"mapper resolution {resolution} differs from the truth raster's "
                f"{truth.resolution}; rasterise the world at the mapper's resolution"
            )
        if sonar is None:
            from cogmap_env.sim.sonar import SONAR_PRESETS

            sonar = SONAR_PRESETS["pioneer"]
        self.n_robots = n_robots
        self.truth = truth
        self.resolution = float(resolution)
        self.model: SensorModel = (
            sensor_model if sensor_model is not None else BeamModel.for_sonar(sonar)
        )
        self._sight_half = SINGLE_RAY_SIGHT if sonar.rays == 1 else float(sonar.cone) / 2.0
        self._max_range = float(sonar.max_range)
        self._truth = np.array(truth.labels, dtype=np.uint8)  # a copy: MIXED is written in
        if mixed is not None:
            self._truth[mixed & (self._truth == SOLID)] = MIXED
        self._n_free = int(np.count_nonzero(self._truth == FREE))
        self._near_solid = scores.near_solid(truth)
        self.mixed = self._truth == MIXED
        if isinstance(self.model, BeamModel):
            self._stamp = self.model.new_stamp(self.resolution)
        self.reset(np.zeros((n_robots, 3)))

    # ------------------------------------------------------------------ episode
    def reset(self, true_start_poses: np.ndarray) -> None:
        """Start an episode: empty maps; `true_start_poses` (N, 3) in the world frame."""
        starts = np.ascontiguousarray(true_start_poses, dtype=np.float64).reshape(-1, 3)
        if len(starts) != self.n_robots:
            raise ValueError(f"expected {self.n_robots} start poses, got {len(starts)}")
        self.starts = starts
        self._merged = OccupancyGrid.like(self.truth)
        self._explored = np.zeros(self._truth.shape, dtype=np.uint32)
        #: `_explored`'s bits packed per robot (`beam_model.seen_bitsets`), for `step_beams`.
        self._seen_bits = seen_bitsets(self._truth.shape, self.n_robots)
        #: Label counts of the merged map (`beam_model` SEEN_FREE ... SOLID_OCCUPIED).
        self._counts = np.zeros(N_COUNTS, dtype=np.int64)
        self._stamp_ids = np.zeros(1, dtype=np.int64)
        self._last_used = np.full((self.n_robots, 6), np.nan)
        matching = isinstance(self.model, BeamModel) and self.model.matches_scans
        #: Per merged-map cell the sum of echo endpoints (x, y; m) and their count, for
        #: the scan matcher (`scan_matching`); empty without matching.
        self._echo_points = np.zeros(
            (*self._truth.shape, 3) if matching else (0, 0, 3), dtype=np.float64
        )
        self._explored_free = 0
        self.steps = 0
        self.estimated_world_poses = starts.copy()
        self._gains = np.zeros(self.n_robots, dtype=np.int64)
        self._grids = [
            OccupancyGrid.centred(
                (0.0, 0.0), ROBOT_GRID_HALF_SIZE, self.resolution, frame=f"odom:{i}"
            )
            for i in range(self.n_robots)
        ]
        self._hist_pose = np.zeros((self.n_robots, 1024, 3))
        self._hist_ranges = np.zeros((self.n_robots, 1024, N_SONARS))
        self._replayed = 0

    def update(
        self,
        odom_poses: np.ndarray,
        ranges: np.ndarray,
        true_poses: np.ndarray,
        sight: np.ndarray | None = None,
    ) -> np.ndarray:
        """Integrate one step of readings; returns each robot's change (N,) in the net
        correctly known free area (m^2) of the merged map (the coverage numerator; a cell
        losing its free label, or a wall gaining one, counts against the robot whose
        update changed it).

        Args:
            odom_poses: (N, 3) each robot's odometry estimate in its own start frame.
            ranges: (N, 16) sonar readings (m), ARIA order.
            true_poses: (N, 3) true world poses (for what the sonars had in sight).
            sight: (N, 16) distance (m) to the nearest surface in each cone from the true
                pose (`SonarRing.sight`); None takes the readings themselves (exact only
                for a sonar without specular loss or noise).
        """
        t = self.steps
        if t == self._hist_pose.shape[1]:
            self._hist_pose = np.concatenate([self._hist_pose, np.zeros_like(self._hist_pose)], 1)
            self._hist_ranges = np.concatenate(
                [self._hist_ranges, np.zeros_like(self._hist_ranges)], 1
            )
        odom = np.ascontiguousarray(odom_poses, dtype=np.float64)
        rng = np.ascontiguousarray(ranges, dtype=np.float64)
        true = np.ascontiguousarray(true_poses, dtype=np.float64)
        sight = rng if sight is None else np.ascontiguousarray(sight, dtype=np.float64)
        m = self.model
        g = self._merged
        if isinstance(m, BeamModel):
            self._explored_free += step_beams(
                g.logodds,
                g.origin[0],
                g.origin[1],
                g.resolution,
                self.starts,
                odom,
                true,
                rng,
                sight,
                m.sonar_poses,
                m.params,
                self._sight_half,
                self._stamp,
                self._stamp_ids,
                self._truth,
                self._explored,
                self._seen_bits,
                self._counts,
                self.estimated_world_poses,
                self._gains,
                self._hist_pose,
                self._hist_ranges,
                t,
                self._last_used,
                self._echo_points,
            )
        else:
            self._generic_step(odom, rng, true, sight, t)
        self.steps = t + 1
        return self._gains * (self.resolution**2)

    def _generic_step(
        self, odom: np.ndarray, rng: np.ndarray, true: np.ndarray, sight: np.ndarray, t: int
    ) -> None:
        """`update` for sensor models other than BeamModel: per-robot Python calls, label
        counts from the cells around the robot before and after its update."""
        g = self._merged
        for i in range(self.n_robots):
            s = self.starts[i]
            c, sn = math.cos(s[2]), math.sin(s[2])
            o = odom[i]
            est = self.estimated_world_poses[i]
            est[:] = (
                s[0] + c * o[0] - sn * o[1],
                s[1] + sn * o[0] + c * o[1],
                math.remainder(s[2] + o[2], math.tau),
            )
            self._hist_pose[i, t] = o
            self._hist_ranges[i, t] = rng[i]
            net0 = self._net()
            self._explored_free += mark_seen(
                self._explored,
                self._truth,
                g.logodds,
                g.origin[0],
                g.origin[1],
                g.resolution,
                true[i],
                sight[i],
                SONAR_POSES,
                self._sight_half,
                self._max_range,
                np.uint32(1 << min(i, 31)),
                self._counts,
            )
            window = self._window(est, self.model.reach(rng[i]))
            before = self._window_counts(window)
            self.model.update(g.logodds, g.origin, g.resolution, est, rng[i])
            self._counts += self._window_counts(window) - before
            self._gains[i] = self._net() - net0

    def _window(self, pose: np.ndarray, reach: float) -> tuple[slice, slice]:
        """The merged-grid cells within `reach` (m) of `pose` (a box)."""
        ox, oy = self._merged.origin
        res = self.resolution
        ny, nx = self._truth.shape
        x0 = max(int((pose[0] - reach - ox) / res) - 1, 0)
        y0 = max(int((pose[1] - reach - oy) / res) - 1, 0)
        x1 = min(int((pose[0] + reach - ox) / res) + 2, nx)
        y1 = min(int((pose[1] + reach - oy) / res) + 2, ny)
        return slice(max(y0, 0), max(y1, 0)), slice(max(x0, 0), max(x1, 0))

    def _window_counts(self, window: tuple[slice, slice]) -> np.ndarray:
        """Label counts (N_COUNTS,) of the merged map's cells in `window`."""
        L = self._merged.logodds[window]
        t = self._truth[window]
        free, occ = L < FREE_LOGODDS, L > OCCUPIED_LOGODDS
        out = np.zeros(N_COUNTS, dtype=np.int64)
        out[SEEN_FREE] = np.count_nonzero(free & (t == FREE) & (self._explored[window] != 0))
        out[SOLID_FREE] = np.count_nonzero(free & (t == SOLID))
        out[OTHER_FREE] = np.count_nonzero(free & (t != FREE) & (t != SOLID) & (t != MIXED))
        out[SOLID_OCCUPIED] = np.count_nonzero(occ & ((t == SOLID) | (t == MIXED)))
        return out

    def _net(self) -> int:
        return int(net_count(self._counts))

    # ------------------------------------------------------------------ maps
    def robot_maps(self) -> list[OccupancyGrid]:
        """Each robot's grid in its own odometry frame (drift included), up to date."""
        t0, t1 = self._replayed, self.steps
        if t1 > t0:
            for i, grid in enumerate(self._grids):
                replay_readings(
                    grid, self._hist_pose[i, t0:t1], self._hist_ranges[i, t0:t1], self.model
                )
            self._replayed = t1
        return self._grids

    def merged_map(self) -> OccupancyGrid:
        """The known-pose merged map in the world frame, aligned with the truth raster.
        Live object: do not modify."""
        return self._merged

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """Each robot's odometry poses (N, T, 3) and sonar ranges (N, T, 16) so far (views)."""
        return self._hist_pose[:, : self.steps], self._hist_ranges[:, : self.steps]

    # ------------------------------------------------------------------ metrics
    @property
    def coverage(self) -> float:
        """Net correctly known share of the reachable free cells (0..1): seen free cells
        labelled free less non-free cells labelled free (module docstring)."""
        return max(self._net(), 0) / self._n_free if self._n_free else 0.0

    @property
    def coverage_area(self) -> float:
        """Net correctly known free area of the merged map (m^2), as `coverage`."""
        return max(self._net(), 0) * self.resolution**2

    @property
    def false_free(self) -> float:
        """SOLID cells labelled free / SOLID cells labelled at all (0..1)."""
        c = self._counts
        labelled = int(c[SOLID_FREE] + c[SOLID_OCCUPIED])
        return int(c[SOLID_FREE]) / labelled if labelled else 0.0

    @property
    def wrong_free_area(self) -> float:
        """Area (m^2) of SOLID or unreachable cells the merged map labels free."""
        c = self._counts
        return int(c[SOLID_FREE] + c[OTHER_FREE]) * self.resolution**2

    @property
    def explored(self) -> float:
        """Share of reachable free cells that lay within line of sight of some robot's
        sonar, from true poses (0..1)."""
        return self._explored_free / self._n_free if self._n_free else 0.0

    @property
    def explored_bits(self) -> np.ndarray:
        """uint32 [iy, ix] aligned with the truth: bit i set where robot i's sonars had line
        of sight (robots past 31 share bit 31)."""
        return self._explored

    def obstacle_recall(self) -> float:
        """`scores.obstacle_recall` of the merged map over the faces of seen free cells."""
        return scores.obstacle_recall(self._merged.labels(), self.truth, seen=self._explored)

    def accuracy(self) -> float:
        """`scores.accuracy` of the merged map against the truth."""
        return scores.accuracy(self._merged.labels(), self.truth, near=self._near_solid)

    def acceptance_index(self) -> float:
        """`scores.acceptance_index` of the merged map against the truth."""
        return scores.acceptance_index(self._merged.labels(), self.truth)

    def overlap(self) -> float:
        """`scores.overlap_ratio` of the robots' sensed regions."""
        return scores.overlap_ratio(self._explored)
