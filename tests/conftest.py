"""Shared test helpers."""

from __future__ import annotations

import os

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def random_actions(env, rng: np.random.Generator, full_speed: bool = False) -> dict:
    """One random action per live agent; with full_speed every command is +/-1."""
    if full_speed:
        return {a: rng.choice([-1.0, 1.0], size=2).astype(np.float32) for a in env.agents}
    return {a: rng.uniform(-1, 1, size=2).astype(np.float32) for a in env.agents}


def footprint_world(pose: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Footprint vertices (8, 2) of a robot at world pose (x, y, theta)."""
    from cogmap_env import robot

    c, s = np.cos(pose[2]), np.sin(pose[2])
    fp = robot.FOOTPRINT * scale
    return np.column_stack(
        [pose[0] + c * fp[:, 0] - s * fp[:, 1], pose[1] + s * fp[:, 0] + c * fp[:, 1]]
    )
