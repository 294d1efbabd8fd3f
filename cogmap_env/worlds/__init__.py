"""Worlds and ground truth: the `World` geometry and raster (`world`), seeded generators
(`generators`), ROS map_server and bitmap maps (`map_server`), default start poses
(`starts`), the bundled real maps (`bundled`) and the catalogue of names (`catalog`,
`load_world`)."""
