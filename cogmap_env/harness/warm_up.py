"""`cogmap compile`: compile (or load from the cache) every numba kernel ahead of a run."""

from __future__ import annotations

import time
from collections.abc import Callable


def warm_up(say: Callable[[str], None] | None = None) -> dict[str, float]:
    """Compile (or load) every kernel the env and the scripted agents use; seconds per part.

    Runs a few steps of each part: the env with the Pioneer sonar on a built-in and a
    generated world, then the paper, frontier, wall and random agents.
    """
    import cogmap_env
    from cogmap_env.agents import make_policy, run_episode

    say = say or (lambda text: None)
    seconds: dict[str, float] = {}
    parts: list[tuple[str, str, int | None, str | None]] = [
        ("env", "paper_two_robots", None, None),
        ("env, generated world", "generated:rooms", 0, None),
        ("paper agent", "paper_two_robots", None, "paper"),
        ("frontier agent", "paper_two_robots", None, "frontier"),
        ("wall follower", "paper_two_robots", None, "wall"),
        ("random walk", "paper_two_robots", None, "random"),
    ]
    for label, world, seed, policy in parts:
        start = time.perf_counter()
        steps = 25 if policy is None else 150  # agents map (and fit lines) after a while
        env = cogmap_env.parallel_env(world=world, world_seed=seed, n_robots=2, max_cycles=steps)
        run_episode(env, make_policy(policy or "random"), seed=0)
        env.close()
        seconds[label] = time.perf_counter() - start
        say(f"{label}: {seconds[label]:.1f} s")
    return seconds
