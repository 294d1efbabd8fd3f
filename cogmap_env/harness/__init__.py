"""Tooling over the package: the `cogmap` command (`cli`, `arguments`), evaluation suites
(`evaluation`), PPO training (`training`, `training_callbacks`, `sb3_vec_env`), the sensor
network's training data (`sensor_data`) and `cogmap compile` (`warm_up`)."""
