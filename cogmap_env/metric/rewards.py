"""Rewards from the metric pipeline: coverage gain minus collision and time costs."""

from __future__ import annotations

from dataclasses import dataclass, fields

from cogmap_env.sim.presets import bool_field, real_field

#: Largest |weight| of a reward term.
MAX_WEIGHT = 1e6
#: Rewards are rounded to this many decimals: coverage gains are differences of areas, and
#: a step that gains nothing would otherwise show float noise such as 1.7e-18 for 0.
REWARD_DECIMALS = 12


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights.

    Attributes:
        coverage: reward per m^2 of newly, correctly known free space in the merged map.
        collision: penalty per new collision (contact begun with a wall or robot).
        time: cost per step.
        shared: True gives every robot the team reward; False gives each robot its own share
            (its own coverage gain and collisions, plus the time cost).
    """

    coverage: float = 1.0
    collision: float = 0.5
    time: float = 0.01
    shared: bool = True

    def __post_init__(self) -> None:
        """Check the fields (ValueError naming the bad one): finite weights within
        +/-MAX_WEIGHT, `shared` a bool."""
        for name in ("coverage", "collision", "time"):
            value = real_field("reward", name, getattr(self, name), -MAX_WEIGHT, MAX_WEIGHT)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "shared", bool_field("reward", "shared", self.shared))

    def rewards(self, gains: list[float], new_collisions: list[int]) -> list[float]:
        """Per-robot rewards (N floats) from coverage gains (m^2) and new collision counts
        (sequences of N numbers; Python lists are fastest)."""
        if self.shared:
            team = self.coverage * sum(gains) - self.collision * sum(new_collisions) - self.time
            return [round(team, REWARD_DECIMALS) + 0.0] * len(gains)
        c, k, t = self.coverage, self.collision, self.time
        return [
            round(c * g - k * n - t, REWARD_DECIMALS) + 0.0
            for g, n in zip(gains, new_collisions, strict=True)
        ]


def reward_config(spec: RewardConfig | dict | None) -> RewardConfig:
    """A RewardConfig from None (defaults), a dict of field overrides, or a config."""
    if spec is None:
        return RewardConfig()
    if isinstance(spec, RewardConfig):
        return spec
    if not isinstance(spec, dict):
        raise ValueError(f"reward must be a dict or RewardConfig, got {type(spec).__name__}")
    known = {f.name for f in fields(RewardConfig)}
    unknown = {str(k) for k in spec} - known
    if unknown:
        raise ValueError(f"unknown reward field(s) {sorted(unknown)}; known: {sorted(known)}")
    return RewardConfig(**{str(k): v for k, v in spec.items()})
