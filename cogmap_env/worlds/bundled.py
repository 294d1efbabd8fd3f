"""The bundled real maps: the six maps in `cogmap_env/maps/` (ROS map_server format, licences
in maps/LICENSES, see maps/README.md), registered by name in `cogmap_env.worlds.catalog`, e.g.
`load_world("nav2_warehouse")`. Each is parsed once per process (`load_bundled`, cached); its
four default starts (World.starts; n robots take the first n) are found automatically
(`cogmap_env.worlds.starts`): the first where the robot has most room, each next one
farthest from those before, all in the largest region a robot can drive around in.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from cogmap_env.worlds.map_server import read_map_server
from cogmap_env.worlds.world import World, WorldError

MAPS_DIR = Path(__file__).parent.parent / "maps"

#: name -> (YAML path inside maps/, description).
BUNDLED: dict[str, tuple[str, str]] = {
    "nav2_warehouse": (
        "nav2_warehouse/warehouse.yaml",
        "Nav2 warehouse: one 30 x 50 m hall, shelf rows, columns (Apache-2.0)",
    ),
    "nav2_depot": (
        "nav2_depot/depot.yaml",
        "Nav2 depot: 30 x 15 m hall with pallets and posts (Apache-2.0)",
    ),
    "ros_turtlebot3_world": (
        "ros_turtlebot3_world/map.yaml",
        "TurtleBot3 world: small hexagonal arena with 9 pillars (Apache-2.0)",
    ),
    "ros_willow_garage": (
        "ros_willow_garage/willow-full-0.05.yaml",
        "Willow Garage office floor from SLAM, 58 x 47 m, ~50 rooms (BSD)",
    ),
    "aws_small_house": (
        "aws_small_house/map.yaml",
        "AWS small house: furnished open-plan house, ~19 x 11 m (MIT-0)",
    ),
    "aws_bookstore": (
        "aws_bookstore/map.yaml",
        "AWS bookstore: shop floor with shelves and tables, ~16 x 15 m (MIT-0)",
    ),
}


@cache
def load_bundled(name: str) -> World:
    """The bundled map `name` as a World (parsed once per process; do not modify it)."""
    if name not in BUNDLED:
        raise WorldError(f"unknown bundled map {name!r}; maps are {sorted(BUNDLED)}")
    world = read_map_server(MAPS_DIR / BUNDLED[name][0], name=name)
    for arr in (world.rectangles, world.starts):
        arr.flags.writeable = False
    return world
