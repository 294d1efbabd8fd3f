"""The metric pipeline beside the agents: every robot's occupancy grid from its own sonar and
odometry (`occupancy`, inverse sensor models `beam_model` and `network_model`), the mapper
that builds and merges them at known poses (`mapper`), the merging-grid model
(`robot_map_model`), the topological merger (`topological_merger`), the scores against the
truth (`scores`) and the rewards (`rewards`)."""
