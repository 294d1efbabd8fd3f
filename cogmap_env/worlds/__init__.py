"""Worlds and ground truth: the `World` geometry and raster (`world`) with the schema's
labels and limits (`limits`) and shape checks (`shapes`), seeded generated layouts
(`layouts`; `generators.generate`), ROS map_server and bitmap files (`map_files`;
`map_server.read_map_server`), default start poses (`starts`), the bundled real maps
(`bundled`), the catalogue of names (`catalog`, `load_world`) and the worlds where baselines
stall (`stall_worlds`, issue 17)."""
