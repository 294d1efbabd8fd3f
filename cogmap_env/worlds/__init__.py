"""Worlds and ground truth: the `World` geometry and raster (`world`), seeded generators
(`generators`), ROS map_server and bitmap maps (`map_server`), default start poses
(`starts`), the bundled real maps (`bundled`), the catalogue of names (`catalog`,
`load_world`) and the worlds where baselines stall (`stall_worlds`, issue 17).

`world` is the stage's bottom: the generators and the map reader build Worlds, so `World`'s
convenience constructors (`World.generate`, `from_map_server`, `from_bitmap`,
`to_map_server`) are connected here, where both are known, rather than imported upward.
Python runs this package before any of its modules, so they are always connected.
"""

from cogmap_env.worlds import generators, map_server, world

world.connect_constructors(
    generate=generators.generate,
    read_map_server=map_server.read_map_server,
    read_bitmap=map_server.read_bitmap,
    write_map_server=map_server.write_map_server,
)
