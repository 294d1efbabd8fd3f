"""Numba compilation: a one-line notice while kernels compile, and `warm_up` to do it ahead.

The env's kernels are ``numba.njit(cache=True)``: the first run on a machine (or after a
kernel's file changes) compiles them, about 20-40 s for ``reset()`` and a few seconds more
for the first step and each agent's first ``act``; later runs load them from ``__pycache__``
in well under a second. `install_notice` (called on ``import cogmap_env``) prints one line to
stderr when the first of this package's kernels actually compiles, so a cold start is never
silent; nothing is printed when the cache is warm. `warm_up` (``cogmap compile``) compiles
everything once, e.g. right after installing.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

#: The notice printed once per process when a cogmap_env kernel compiles.
NOTICE = (
    "cogmap_env: compiling numba kernels (first run only, ~40 s; cached afterwards; "
    "`cogmap compile` does it ahead)..."
)

_installed = False
_noticed = False


def install_notice() -> None:
    """Print `NOTICE` to stderr the first time one of this package's kernels compiles."""
    global _installed
    if _installed:
        return
    try:
        from numba.core import event
    except ImportError:  # pragma: no cover - numba without the event API
        return

    class _Notice(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            global _noticed
            if _noticed:
                return
            dispatcher = (ev.data or {}).get("dispatcher")
            module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
            if module.startswith("cogmap_env"):
                _noticed = True
                print(NOTICE, file=sys.stderr, flush=True)

        def on_end(self, ev: event.Event) -> None:
            pass

    event.register("numba:compile", _Notice())
    _installed = True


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
