"""Seeded generated worlds: `generate(family, seed, **params)`, the function form of
`World.generate` (one cache for both). The families ("rooms", "obstacles", "maze") and their
parameters are described in `cogmap_env.worlds.layouts`, which makes their plain layouts;
`load_world("generated:rooms", seed=3)` goes through the same function.
"""

from __future__ import annotations

from typing import Any

from cogmap_env.worlds.layouts import FAMILIES
from cogmap_env.worlds.world import World

__all__ = ["FAMILIES", "generate"]


def generate(family: str, seed: int | None = None, **params: Any) -> World:
    """A generated world of `family` from `seed` (None: 0) and params (`World.generate`).

    Same family, seed and params give the same world (cached per process). Raises
    WorldError for an unknown family or bad parameters.
    """
    return World.generate(family, seed, **params)
