"""The paper's trained sensor network (`cogmap_env.mapping.sensor_network`) as the inverse
sensor model of the env's metric maps: ``parallel_env(sensor_model=network_sensor_model())``.
"""

from __future__ import annotations

import numpy as np

from cogmap_env.mapping.sensor_models import sensor_inputs
from cogmap_env.mapping.sensor_network import SensorNetwork, _inside, load_default
from cogmap_env.metric.occupancy import FunctionModel
from cogmap_env.robot import FOOTPRINT, SONAR_POSES


def centre_features_to_inputs(feats: np.ndarray) -> np.ndarray:
    """Network inputs (K, 4) from the features (K, 4) of one `FunctionModel` call.

    FunctionModel gives (s1, s2, bearing, distance) of each cell from the robot centre, s1 and
    s2 being the readings of the two sonars whose headings are closest to the bearing. The
    network wants ``sensor_models.sensor_inputs``: the two sonars nearest the cell as seen from
    the sonars' own positions, theta and d from the nearest one. FunctionModel evaluates one
    scan per call, so the 16 readings are recovered from the batch (same sonar rule as
    FunctionModel) and the exact inputs recomputed. If some sonar never appears (too few
    cells), each cell falls back to the sonar FunctionModel chose for s1.
    """
    feats = np.asarray(feats, dtype=np.float64)
    s1, s2, bearing, dist = feats.T
    headings = np.asarray(SONAR_POSES, np.float64)[:, 2]
    diff = np.abs((bearing[:, None] - headings[None, :] + np.pi) % (2 * np.pi) - np.pi)
    order = np.argsort(diff, axis=1)[:, :2]
    xy = dist[:, None] * np.column_stack([np.cos(bearing), np.sin(bearing)])
    ranges = np.full(len(headings), np.nan)
    ranges[order[:, 1]] = s2
    ranges[order[:, 0]] = s1
    if not np.isnan(ranges).any():
        return sensor_inputs(ranges, xy)
    sx, sy, sh = SONAR_POSES[order[:, 0]].T
    vx, vy = xy[:, 0] - sx, xy[:, 1] - sy
    c, s = np.cos(sh), np.sin(sh)
    theta = np.arctan2(-vx * s + vy * c, vx * c + vy * s)
    return np.column_stack([s1, s2, theta, np.hypot(vx, vy)])


class _CentrePredictor:
    """``predict`` for FunctionModel: the network on converted features; cells under the
    robot body (which the network never saw) get 0.5, no information."""

    def __init__(self, net: SensorNetwork) -> None:
        self.net = net

    def __call__(self, feats: np.ndarray) -> np.ndarray:
        feats = np.asarray(feats, dtype=np.float64)
        p = self.net.predict(centre_features_to_inputs(feats))
        xy = feats[:, 3:4] * np.column_stack([np.cos(feats[:, 2]), np.sin(feats[:, 2])])
        p[_inside(xy, FOOTPRINT)] = 0.5
        return p


def network_sensor_model(
    net: SensorNetwork | None = None, radius: float = 0.7, weight: float = 1.0, clamp: float = 5.0
) -> FunctionModel:
    """A `FunctionModel` from ``net`` (default: :func:`load_default`) for the
    env's metric maps: ``cogmap_env.parallel_env(sensor_model=network_sensor_model())``.

    ``radius`` (m): the cells updated around the robot; the network was trained on the
    local grid (cells within 0.7 m along each axis), so the default stays inside it.
    """
    net = load_default() if net is None else net
    return FunctionModel(_CentrePredictor(net), radius=radius, weight=weight, clamp=clamp)
