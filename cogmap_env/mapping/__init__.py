"""The paper's cognitive-map builder (Silva, Colombini & Ribeiro 2005, section 2) as a
library working from observations only: sonar ranges and the odometry pose estimate."""

from cogmap_env.mapping.cognitive_map import CognitiveMap
from cogmap_env.mapping.corners import corner_graph_from_points
from cogmap_env.mapping.local_grid import LocalGrid, bayes_update
from cogmap_env.mapping.sensor_models import cone_model, nearest_cone_cell_model, sensor_inputs
from cogmap_env.mapping.sensor_network import (
    SensorNetwork,
    load_default,
    train,
)

__all__ = [
    "CognitiveMap",
    "LocalGrid",
    "SensorNetwork",
    "bayes_update",
    "cone_model",
    "load_default",
    "corner_graph_from_points",
    "nearest_cone_cell_model",
    "sensor_inputs",
    "train",
]
