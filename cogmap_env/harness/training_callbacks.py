"""Stable-Baselines3 callbacks of `cogmap_env.harness.training` (needs the ``train`` extra).

Every count here is in decisions (SB3 timesteps): one action of one robot, which the env
holds for ``--action-repeat`` steps of 100 ms.
"""

from __future__ import annotations

import numbers

from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from cogmap_env.info_keys import EPISODE_INFO

#: End-of-episode metrics logged to TensorBoard (keys of the env's "cogmap_episode" info).
EPISODE_KEYS = ("coverage", "coverage_area", "accuracy", "collisions", "distance", "stalled")


class StopAt(BaseCallback):
    """Stops training after exactly `total` decisions (SB3's ``learn`` alone finishes the
    rollout it is in, overshooting by up to one rollout)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = int(total)

    def _on_step(self) -> bool:
        return self.num_timesteps < self.total


class ProgressBar(BaseCallback):
    """A tqdm bar over decisions that ends at `total` (SB3's own bar needs `rich`)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = int(total)
        self.bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, unit="decision", unit_scale=True, smoothing=0.05)

    def _on_step(self) -> bool:
        assert self.bar is not None
        self.bar.update(max(min(self.num_timesteps, self.total) - self.bar.n, 0))
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class EpisodeMetrics(BaseCallback):
    """Logs the env's end-of-episode metrics (coverage, accuracy...) to TensorBoard."""

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            episode = info.get(EPISODE_INFO)
            if isinstance(episode, dict):
                for key in EPISODE_KEYS:
                    if isinstance(episode.get(key), numbers.Real):
                        self.logger.record_mean(f"episode/{key}", float(episode[key]))
        return True
