"""cogmap_env: multi-robot exploration with sonar and odometry, and cognitive map merging.

A PettingZoo parallel environment on Pymunk physics (`parallel_env`, `env`, `raw_env`),
Gymnasium ids ``cogmap_env/CogMap-v0`` (one robot) and ``cogmap_env/CogMapTeam-v0`` (team),
both also ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` (the batched
`CogMapVectorEnv`),
and the PettingZoo registry id ``cogmap_env/cogmap-v0``.
"""

from __future__ import annotations

import gymnasium
import pettingzoo

from cogmap_env.cogmap_v0 import env, parallel_env, raw_env
from cogmap_env.compiling import drop_stale_kernels, install_notice
from cogmap_env.env import CogMapEnv
from cogmap_env.info_keys import EPISODE_INFO
from cogmap_env.vector_env import CogMapVectorEnv
from cogmap_env.worlds.catalog import load_world, world_names
from cogmap_env.worlds.world import World, WorldError

__all__ = [
    "EPISODE_INFO",
    "CogMapEnv",
    "CogMapVectorEnv",
    "World",
    "WorldError",
    "env",
    "load_world",
    "parallel_env",
    "raw_env",
    "world_names",
]
__version__ = "0.1.0"


def _register() -> None:
    # The plain ids serve gymnasium.make("cogmap_env:CogMap-v0"), which imports this module.
    for prefix in ("cogmap_env/", ""):
        if f"{prefix}CogMap-v0" not in gymnasium.registry:
            gymnasium.register(
                f"{prefix}CogMap-v0",
                "cogmap_env.gym_env:CogMapGymEnv",
                vector_entry_point="cogmap_env.vector_env:CogMapGymVectorEnv",
            )
            gymnasium.register(
                f"{prefix}CogMapTeam-v0",
                "cogmap_env.gym_env:CogMapTeamGymEnv",
                vector_entry_point="cogmap_env.vector_env:CogMapTeamGymVectorEnv",
            )
    if "cogmap_env/cogmap-v0" not in pettingzoo.parallel_registry:
        pettingzoo.register("parallel", "cogmap_env/cogmap-v0", "cogmap_env.cogmap_v0:parallel_env")
        pettingzoo.register("aec", "cogmap_env/cogmap-v0", "cogmap_env.cogmap_v0:env")


_register()
drop_stale_kernels()  # no kernel is loaded on import: before the first call
install_notice()
