"""Simulation: Pymunk physics of the robots (`physics`), the sonar ring (`sonar`, over the
numba ray caster `raycast`), odometry (`odometry`) and the presets both sensors share
(`presets`)."""
