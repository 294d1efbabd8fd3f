"""The env's topological merger: robots' grids merged with no pose knowledge, then scored.

``cogmap_env.parallel_env(merge="topological")`` calls :meth:`TopologicalMerger.evaluate` at the
end of an episode (and every ``merge_every`` steps). The robots' occupancy grids are merged by
:func:`~cogmap_env.merging.merge.merge_all`; the grids of the robots joined to robot 0 are
fused into robot 0's frame by log-odds addition, and that map is placed in the world by robot
0's TRUE start pose (the only ground truth used, as for the known-pose metric, DESIGN.md
section 4). Robots that did not merge contribute nothing, so a failed merge lowers coverage
instead of doubling walls. With the default Pioneer sonar, the plain cone-model grids are too
poor to pass the grid thresholds; grids built with ``robot_map_model.NarrowClearingModel`` merge
(benchmarks/merging.py).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from cogmap_env.merging.geometry import Transform, compose, transform_error, true_relative_transform
from cogmap_env.merging.merge import MultiMergeResult, merge_all
from cogmap_env.metric import scores
from cogmap_env.metric.occupancy import OccupancyGrid


class TopologicalMerger:
    """Merges the robots' maps without pose knowledge and reports the ``merge_*`` metrics.

    ``options`` go to :func:`merge_all` (thresholds, see ``merge.GRID_OPTIONS``). After
    :meth:`evaluate`, ``last_map`` is the merged grid in the world frame (aligned with the truth
    raster) and ``last_result`` the :class:`MultiMergeResult`.
    """

    def __init__(self, **options: Any) -> None:
        self.options = options
        self.last_map: OccupancyGrid | None = None
        self.last_result: MultiMergeResult | None = None

    def evaluate(
        self, robot_maps: list[OccupancyGrid], true_start_poses: np.ndarray, truth: Any
    ) -> dict[str, Any]:
        """Merge ``robot_maps`` (each in its robot's odometry frame) and score the result.

        Returns ``merge_coverage`` (0..1, merged map vs ``truth``), ``merge_accepted`` (share
        of robots in robot 0's frame, robot 0 included), ``merge_accepted_robots``,
        ``merge_unmerged`` (robots matching nobody), ``merge_errors`` ({robot: (m, deg)}: the
        estimated transform into robot 0's frame against the true one, at the robot's map
        centroid), ``merge_transforms`` ({robot: (x, y, theta)}) and ``merge_seconds``.
        """
        t0 = time.perf_counter()
        starts = np.asarray(true_start_poses, dtype=float).reshape(-1, 3)
        n = len(robot_maps)
        into0: dict[int, Transform] = {0: (0.0, 0.0, 0.0)}
        unmerged: list[int] = []
        self.last_result = None
        if n > 1:
            res = merge_all(robot_maps, **self.options)
            self.last_result = res
            group = next(g for g, members in zip(res.group_transforms, res.groups) if 0 in members)
            into0 = dict(group)
            unmerged = list(res.unmerged)
        world = OccupancyGrid.like(truth)
        place0 = tuple(float(v) for v in starts[0])
        for i, t in sorted(into0.items()):
            robot_maps[i].resampled(compose(place0, t), into=world)
        self.last_map = world
        errors = {}
        for i, t in sorted(into0.items()):
            if i == 0:
                continue
            occ = robot_maps[i].occupied_points()
            at = occ.mean(axis=0) if len(occ) else None
            dist, ang = transform_error(t, true_relative_transform(starts[0], starts[i]), at)
            errors[i] = (dist, float(np.rad2deg(ang)))
        return {
            "merge_coverage": scores.coverage(world.labels(), truth),
            "merge_accepted": len(into0) / n if n else 0.0,
            "merge_accepted_robots": sorted(into0),
            "merge_unmerged": unmerged,
            "merge_errors": errors,
            "merge_transforms": {i: tuple(t) for i, t in sorted(into0.items())},
            "merge_seconds": time.perf_counter() - t0,
        }
