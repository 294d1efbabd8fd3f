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


class MapAndVector(BaseFeaturesExtractor):
    """Features of a ``obs_mode="dict"`` observation: the scaled vector and a small CNN's
    summary of the egocentric map crop.

    The crop (``map``, uint8 (1, S, S) at the grid's 0.1 m cells, SB3 divides it by 255)
    holds 0 occupied, 127 unknown and 255 free; it becomes three indicator channels (free,
    occupied, unknown), average-pooled by `pool` (0.4 m cells by default), then two stride-2
    3x3 convolutions and a linear layer give `map_features` values.
    """

    def __init__(
        self, observation_space: gymnasium.spaces.Dict, map_features: int = 128, pool: int = 4
    ) -> None:
        vector_space = observation_space["vector"]
        map_shape = observation_space["map"].shape
        n_vector = int(np.prod(vector_space.shape))
        super().__init__(observation_space, features_dim=n_vector + map_features)
        self.vector = ScaledObservation(vector_space)
        side = map_shape[-1] // pool
        cells = 32 * ((side + 3) // 4) ** 2  # after two stride-2 convolutions (padding 1)
        self.map = torch.nn.Sequential(
            torch.nn.AvgPool2d(pool),
            torch.nn.Conv2d(3, 16, 3, stride=2, padding=1),
            torch.nn.ReLU(),
            torch.nn.Conv2d(16, 32, 3, stride=2, padding=1),
            torch.nn.ReLU(),
            torch.nn.Flatten(),
            torch.nn.Linear(cells, map_features),
            torch.nn.ReLU(),
        )

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        value = observations["map"]  # in [0, 1]: 0 occupied, ~0.5 unknown, 1 free
        free = torch.relu(2 * value - 1)
        occupied = torch.relu(1 - 2 * value)
        channels = torch.cat([free, occupied, 1 - free - occupied], dim=1)
        return torch.cat([self.vector(observations["vector"]), self.map(channels)], dim=1)
