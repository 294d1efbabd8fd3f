"""The world schema's labels, limits and error, below everything that builds Worlds.

`cogmap_env.worlds.world` re-exports every name here (import them from there); they live
apart so that the generators' layouts, the map file reader and the start-pose search, which
`World`'s constructors use, need not import the World module.
"""

from __future__ import annotations

from cogmap_env.robot import BODY_RADIUS

#: Ground-truth raster labels.
FREE = 0
SOLID = 1
UNREACHABLE = 2

#: Minimum thickness of any solid part (m): nothing tunnels through it at full speed.
MIN_THICKNESS = 0.05
#: Thickness of the enclosing walls, outside `bounds` (m).
WALL_THICKNESS = 0.2
#: Default clearance of sampled start poses from anything solid (m).
START_CLEARANCE = 0.3
#: Least distance (m) between a start pose (the robot's rotation centre) and anything solid:
#: the robot's footprint radius plus 2 cm. Checked for world-file starts and reset options.
POSE_CLEARANCE = BODY_RADIUS + 0.02
#: Least distance (m) between two robots' start poses: two footprint radii plus 2 cm.
POSE_SEPARATION = 2 * BODY_RADIUS + 0.02

# Size limits, checked before anything is allocated (README: "Trusted files and size limits").
#: Longest side of a world's bounds (m): a 200 x 200 m world has 4 million 0.1 m map cells.
MAX_WORLD_SIDE = 200.0
#: Largest |coordinate| of anything in a world (m).
MAX_COORDINATE = 10_000.0
#: Most rectangles, polygons, vertices per polygon and start poses in one world.
MAX_RECTANGLES = 100_000
MAX_POLYGONS = 1_000
MAX_POLYGON_VERTICES = 1_000
MAX_STARTS = 64
#: Most cells of any ground-truth raster (`World.raster`).
MAX_RASTER_CELLS = 25_000_000
#: Longest world name (characters).
MAX_NAME_LENGTH = 200


class WorldError(ValueError):
    """A world description, file or pose is invalid; the message names what and where."""
