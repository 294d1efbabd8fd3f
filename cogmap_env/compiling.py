"""Numba compilation: a one-line notice while kernels compile.

The env's kernels are ``numba.njit(cache=True)``: the first run on a machine (or after a
kernel's file changes) compiles them, about 20-40 s for ``reset()`` and a few seconds more
for the first step and each agent's first ``act``; later runs load them from ``__pycache__``
in well under a second. `install_notice` (called on ``import cogmap_env``) prints one line to
stderr when the first of this package's kernels actually compiles, so a cold start is never
silent; nothing is printed when the cache is warm. `cogmap_env.harness.warm_up.warm_up`
(``cogmap compile``) compiles everything once, e.g. right after installing.

Where kernels that call each other live: numba checks a cached kernel only against its own
file, so a kernel that calls another file's kernel keeps the callee's old code until its own
file changes. The rule: a kernel calls kernels of its own file or of its own stage folder
(``sim/``, ``metric/``, ``mapping/``, ``agents/``...; the package root's files are one
folder), imported by name, never a kernel of another folder; so after editing a kernel,
touch the ``.py`` files of its folder (``touch cogmap_env/sim/*.py``) and every kernel that
may hold the old code recompiles. Today's cross-file calls: ``sim/`` (sonar -> raycast,
batch -> sonar and odometry), ``metric/`` (beam_model -> occupancy, batch -> beam_model),
``mapping/`` (local_grid -> sensor_models). `tests/test_kernel_layout.py` checks the rule
from the source.
"""

from __future__ import annotations

import sys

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
