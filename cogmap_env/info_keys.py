"""Keys of the env's infos that other parts of the package read."""

from __future__ import annotations

#: Info key of the end-of-episode metrics (coverage, accuracy, steps_to_90, ...) on the last
#: step of an episode. It is the project's own key, not "episode": Gymnasium's
#: ``RecordEpisodeStatistics`` and SB3's ``Monitor`` / ``VecMonitor`` write their return and
#: length under "episode", and would refuse or overwrite the metrics there.
EPISODE_INFO = "cogmap_episode"
