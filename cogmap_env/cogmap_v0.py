"""Versioned entry points of the environment, PettingZoo style (`cogmap_env.cogmap_v0`)."""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from cogmap_env.env import CogMapEnv


def parallel_env(**kwargs: Any) -> CogMapEnv:
    """The parallel environment (see `CogMapEnv` for the arguments)."""
    return CogMapEnv(**kwargs)


def raw_env(**kwargs: Any) -> AECEnv:
    """The AEC environment without PettingZoo's order-enforcing wrapper."""
    return parallel_to_aec_wrapper(CogMapEnv(**kwargs))


def env(**kwargs: Any) -> AECEnv:
    """The AEC environment (agents act in turn), converted from the parallel one."""
    return parallel_to_aec(CogMapEnv(**kwargs))
