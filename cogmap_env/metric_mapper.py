"""The metric pipeline's mapper (DESIGN.md section 4): per-robot grids, known-pose merged map,
coverage and explored area, updated by the env every step for every policy alike.

Known-pose merging places each robot's grid in the world by its true start pose and fuses
the grids by log-odds addition. Because log-odds updates add, the mapper gets the same map
(up to cell discretisation and clamping of the sum) by applying each robot's readings
directly to one world-frame grid aligned with the truth raster at the pose
true_start o odometry_estimate, and it counts correctly-free cells inside that kernel, so a
step costs one compiled call. The per-robot grids (odometry frame, drift included) are
built lazily from a history of (estimate, ranges) when `robot_maps()` asks for them.

Coverage counts a reachable free cell from the first step the merged map labels it free
(the kernels relabel it COVERED in a per-episode copy of the truth), so coverage and the
coverage reward never decrease, while the merged map itself stays the plain additive fusion:
an echo that later puts a wall back where a cone wrongly cleared it shows in the map (and in
`accuracy`) without taking coverage away.
"""

from __future__ import annotations

import math

import numpy as np

from cogmap_env import metrics
from cogmap_env.occupancy import (
    ConeModel,
    OccupancyGrid,
    SensorModel,
    _mark_free_region,
    _step_cones,
    replay_readings,
)
from cogmap_env.robot import N_SONARS
from cogmap_env.world import FREE, GroundTruth

#: Initial half-size (m) of a robot's odometry-frame grid; it grows as needed.
ROBOT_GRID_HALF_SIZE = 8.0


class MetricMapper:
    """Per-robot occupancy grids, the known-pose merged map and the coverage metrics.

    Args:
        n_robots: number of robots N.
        truth: ground-truth raster; the merged map is aligned with it cell for cell.
        sensor_model: inverse sensor model (default `ConeModel()`).
        resolution: cell size (m); must equal the truth raster's.
    """

    def __init__(
        self,
        n_robots: int,
        truth: GroundTruth,
        sensor_model: SensorModel | None = None,
        resolution: float = 0.1,
    ) -> None:
        if abs(resolution - truth.resolution) > 1e-9:
            raise ValueError(
                f"mapper resolution {resolution} differs from the truth raster's "
                f"{truth.resolution}; rasterise the world at the mapper's resolution"
            )
        self.n_robots = n_robots
        self.truth = truth
        self.resolution = float(resolution)
        self.model: SensorModel = sensor_model if sensor_model is not None else ConeModel()
        self._truth = np.ascontiguousarray(truth.labels, dtype=np.uint8)
        self._n_free = int(np.count_nonzero(self._truth == FREE))
        self._near_solid = metrics.near_solid(self._truth)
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
        #: The truth with cells already counted as correctly known relabelled COVERED.
        self._tracking = self._truth.copy()
        self._correct_free = 0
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
        self, odom_poses: np.ndarray, ranges: np.ndarray, true_poses: np.ndarray
    ) -> np.ndarray:
        """Integrate one step of readings; returns each robot's gain (N,) in correctly
        known free area (m^2) of the merged map (net: a cell losing its free label counts
        against the robot whose update changed it).

        Args:
            odom_poses: (N, 3) each robot's odometry estimate in its own start frame.
            ranges: (N, 16) sonar readings (m), ARIA order.
            true_poses: (N, 3) true world poses (for `explored` only).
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
        m = self.model
        g = self._merged
        if isinstance(m, ConeModel):
            explored, gained = _step_cones(
                g.logodds,
                g.origin[0],
                g.origin[1],
                g.resolution,
                self.starts,
                odom,
                true,
                rng,
                m.sonar_poses,
                m.params,
                self._tracking,
                self._explored,
                self.estimated_world_poses,
                self._gains,
                self._hist_pose,
                self._hist_ranges,
                t,
            )
            self._explored_free += explored
        else:
            self._generic_step(odom, rng, true, t)
            gained = int(self._gains.sum())
        self.steps = t + 1
        self._correct_free += gained
        return self._gains * (self.resolution**2)

    def _generic_step(self, odom: np.ndarray, rng: np.ndarray, true: np.ndarray, t: int) -> None:
        """`update` for sensor models other than ConeModel (per-robot Python calls)."""
        g = self._merged
        cone = ConeModel()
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
            self._gains[i] = self.model.update(
                g.logodds, g.origin, g.resolution, est, rng[i], self._tracking
            )
            self._explored_free += _mark_free_region(
                self._explored,
                g.origin[0],
                g.origin[1],
                g.resolution,
                true[i],
                rng[i],
                cone.sonar_poses,
                cone.params,
                self._tracking,
                np.uint32(1 << min(i, 31)),
            )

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
        """Share of reachable free truth cells that the merged map labels free (0..1)."""
        return self._correct_free / self._n_free if self._n_free else 0.0

    @property
    def coverage_area(self) -> float:
        """Correctly-known free area of the merged map (m^2)."""
        return self._correct_free * self.resolution**2

    @property
    def explored(self) -> float:
        """Share of reachable free cells that lay in some robot's sensed free region, from
        true poses (0..1)."""
        return self._explored_free / self._n_free if self._n_free else 0.0

    @property
    def explored_bits(self) -> np.ndarray:
        """uint32 [iy, ix] aligned with the truth: bit i set where robot i sensed free space
        (robots past 31 share bit 31)."""
        return self._explored

    def accuracy(self) -> float:
        """`metrics.accuracy` of the merged map against the truth."""
        return metrics.accuracy(self._merged.labels(), self._truth, near=self._near_solid)

    def acceptance_index(self) -> float:
        """`metrics.acceptance_index` of the merged map against the truth."""
        return metrics.acceptance_index(self._merged.labels(), self._truth)

    def overlap(self) -> float:
        """`metrics.overlap_ratio` of the robots' sensed regions."""
        return metrics.overlap_ratio(self._explored)
