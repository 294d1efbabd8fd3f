"""Inverse sonar model for the per-robot grids that map merging consumes.

The classic cone, :class:`~cogmap_env.metric.occupancy.ElfesConeModel`, clears the whole 30 deg
cone up to each reading and marks the whole echo arc. With the Pioneer sonar (5 rays per cone,
no echo above 22.5 deg incidence) that paints free space through walls seen at grazing incidence (a
reading is the nearest *echo*, often from a wall behind the grazing one) and draws walls as
thick arcs, so the grids' corners and overlaps are too poor to merge.

:class:`NarrowClearingModel` is two compiled cone updates per reading set:

* clearing: only the central ``clear_cone`` of each beam (the part nearest the beam axis,
  where the reading's echo most likely comes from), only by echoes (no-echo readings, mostly
  specular misses, clear nothing);
* echo: a ``echo_cone`` wide arc at the reading that never raises cells already labelled free
  ("explaining away", ``ElfesConeModel(protect_free=True)``), so arcs crossing known floor thin
  down to the wall.

Measured on paper_two_robots (wall / frontier / random, exact odometry, 6 grids) against the
plain ElfesConeModel: free cells on reachable floor 81 % (70 %), outside the world 14 % (23 %),
occupied cells within one cell of a wall 73 % (58 %), corners per grid 22 (7); same-world
default-sensor pairs merged correctly 4 of 55 (env grids: 0 to 2, one of them wrong), no
false merge (benchmarks/merging.py). Narrower clearing (6 deg) or a narrower echo arc (15-20
deg) trade wall agreement for acceptance; capping the clearing range removes most wrong free
cells but leaves the far echo arcs standing, and merged worse. The paper's network
(``network_sensor_model``) only maps 0.7 m around the robot.

:func:`replay_robot_maps` rebuilds each robot's grid from a history of (odometry pose,
ranges); :func:`mapper_robot_maps` does it from a ``MetricMapper``.
"""

from __future__ import annotations

import numpy as np

from cogmap_env.metric.occupancy import ElfesConeModel, OccupancyGrid, replay_readings
from cogmap_env.robot import SONAR_CONE, SONAR_POSES


class NarrowClearingModel:
    """A sensor model (``occupancy.SensorModel``) for robot grids meant for merging.

    Args:
        clear_cone: full angle (rad) of the beam's central part that echoes clear.
        echo_cone: full angle (rad) of the arc that echoes mark occupied.
        l_free, l_occ: log-odds increments of cleared and echo cells.
        band: half-width (m) of the echo band.
        clamp: log-odds bound.
        protect_free: echoes leave cells already labelled free alone.
        sonar_poses: (S, 3) sonar poses in the robot frame.
    """

    def __init__(
        self,
        clear_cone: float = np.deg2rad(10.0),
        echo_cone: float = SONAR_CONE,
        l_free: float = -0.45,
        l_occ: float = 0.9,
        band: float = 0.075,
        clamp: float = 5.0,
        protect_free: bool = True,
        sonar_poses: np.ndarray = SONAR_POSES,
    ) -> None:
        self.clear = ElfesConeModel(
            l_free=l_free,
            l_occ=0.0,
            band=band,
            clamp=clamp,
            cone=clear_cone,
            clear_range=0.0,
            sonar_poses=sonar_poses,
        )
        self.echo = ElfesConeModel(
            l_free=0.0,
            l_occ=l_occ,
            band=band,
            clamp=clamp,
            protect_free=protect_free,
            cone=echo_cone,
            clear_range=0.0,
            sonar_poses=sonar_poses,
        )

    def reach(self, ranges: np.ndarray) -> float:
        """Farthest distance (m) from the robot centre that ``ranges`` can touch."""
        return self.echo.reach(ranges)

    def update(
        self,
        L: np.ndarray,
        origin: tuple[float, float],
        res: float,
        pose: np.ndarray,
        ranges: np.ndarray,
        truth: np.ndarray | None = None,
    ) -> int:
        """Apply the readings to L (clearing first, then echoes); returns the free-label gain
        tracked against ``truth`` (0 without it)."""
        extra = () if truth is None else (truth,)
        gain = self.clear.update(L, origin, res, pose, ranges, *extra)
        return gain + self.echo.update(L, origin, res, pose, ranges, *extra)


#: The name NarrowClearingModel had before issue 19 (README measurements, benchmarks).
MergingConeModel = NarrowClearingModel


def replay_robot_maps(
    poses: np.ndarray,
    ranges: np.ndarray,
    model: object | None = None,
    resolution: float = 0.1,
    half_size: float = 8.0,
) -> list[OccupancyGrid]:
    """Per-robot grids from histories ``poses`` (N, T, 3) (odometry frame) and ``ranges``
    (N, T, 16) (m); default model :class:`NarrowClearingModel`."""
    model = model if model is not None else NarrowClearingModel()
    grids = []
    for i in range(len(poses)):
        grid = OccupancyGrid.centred((0.0, 0.0), half_size, resolution, frame=f"odom:{i}")
        replay_readings(grid, poses[i], ranges[i], model)
        grids.append(grid)
    return grids


def mapper_robot_maps(mapper: object, model: object | None = None) -> list[OccupancyGrid]:
    """Each robot's grid for merging, rebuilt from a ``MetricMapper``'s history of (odometry
    pose, ranges) with ``model`` (default :class:`NarrowClearingModel`)."""
    poses, ranges = mapper.history()
    return replay_robot_maps(poses, ranges, model, mapper.resolution)
