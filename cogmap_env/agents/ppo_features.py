"""Observation scaling inside the PPO network (needs torch: the `train` extra).

Sonar ranges (0.1-5 m), headings (rad) and speeds live on very different scales, and the
odometry position is unbounded in practice; the network sees each component mapped from
its observation-space bounds to [-1, 1]. Living in the network, the scaling is saved with
the policy .zip, so a loaded policy needs no separate normalisation statistics.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class ScaledObservation(BaseFeaturesExtractor):
    """Flatten a Box observation and scale it from its bounds to [-1, 1]."""

    def __init__(self, observation_space: gymnasium.spaces.Box) -> None:
        n = int(np.prod(observation_space.shape))
        super().__init__(observation_space, features_dim=n)
        low = np.asarray(observation_space.low, dtype=np.float32).reshape(-1)
        high = np.asarray(observation_space.high, dtype=np.float32).reshape(-1)
        self.register_buffer("centre", torch.as_tensor((high + low) / 2))
        self.register_buffer("half_width", torch.as_tensor((high - low) / 2))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        flat = torch.flatten(observations, start_dim=1)
        return (flat - self.centre) / self.half_width
