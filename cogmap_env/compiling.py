"""Numba compilation: a one-line notice while kernels compile.

The env's kernels are ``numba.njit(cache=True)``: the first run on a machine (or after a
kernel's file changes) compiles them, about 20-40 s for ``reset()`` and a few seconds more
for the first step and each agent's first ``act``; later runs load them from ``__pycache__``
in well under a second. `install_notice` (called on ``import cogmap_env``) prints one line to
stderr when the first of this package's kernels actually compiles, so a cold start is never
silent; nothing is printed when the cache is warm. `cogmap_env.harness.warm_up.warm_up`
(``cogmap compile``) compiles everything once, e.g. right after installing.

Where kernels that call each other live: numba (0.68) keys a cached kernel on the content
hash of its own file only, so a kernel that calls another file's kernel keeps the callee's
old code until its own file changes (touching a file changes nothing). The rule: a kernel
calls kernels of its own file or of its own stage folder (``sim/``, ``metric/``,
``mapping/``, ``agents/``...; the package root's files are one folder), imported by name,
never a kernel of another folder; and `drop_stale_kernels` (called on ``import cogmap_env``)
keeps a digest of each folder's sources in its ``__pycache__`` and deletes the folder's
cached kernels when any of its files changed, so after an edit (or an in-place upgrade)
every kernel that may hold old code recompiles. Today's cross-file calls: ``sim/`` (sonar ->
raycast, batch -> sonar and odometry), ``metric/`` (beam_model -> occupancy and
scan_matching, batch -> beam_model), ``mapping/`` (local_grid -> sensor_models).
`tests/test_kernel_layout.py` checks the rule from the source. Kernels cached elsewhere
(``NUMBA_CACHE_DIR``, or numba's per-user directory when the package is not writable) are
not dropped: clear that directory after editing a kernel.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

#: The package's root folder; its files and each subfolder are one stage folder each.
PACKAGE = Path(__file__).resolve().parent
#: Name of the digest file kept in each folder's ``__pycache__``.
DIGEST_FILE = "cogmap_kernel_sources.sha256"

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


def _folders(root: Path) -> list[tuple[Path, list[Path]]]:
    """(folder, its .py files) of the package root and of each subpackage beneath it."""
    out = [(root, sorted(root.glob("*.py")))]
    for init in sorted(root.rglob("__init__.py")):
        if init.parent != root:
            out.append((init.parent, sorted(init.parent.glob("*.py"))))
    return out


def drop_stale_kernels(root: Path = PACKAGE) -> list[Path]:
    """Delete each stage folder's cached numba kernels (``__pycache__/*.nbi``, ``*.nbc``)
    when its sources changed since the digest kept beside them; returns the folders whose
    kernels were dropped. A folder whose ``__pycache__`` cannot be written is left alone."""
    dropped = []
    for folder, files in _folders(root):
        digest = hashlib.sha256()
        for path in files:
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
        cache = folder / "__pycache__"
        stamp = cache / DIGEST_FILE
        current = digest.hexdigest()
        try:
            if stamp.read_text() == current:
                continue
        except OSError:
            pass
        cached = [*cache.glob("*.nbi"), *cache.glob("*.nbc")] if cache.is_dir() else []
        try:
            for path in cached:
                path.unlink(missing_ok=True)
            cache.mkdir(exist_ok=True)
            stamp.write_text(current)
        except OSError:
            continue
        if cached:
            dropped.append(folder)
    return dropped
