"""Classification of fuzz cases for tests/test_fuzz_inputs.py and tests/fuzz_memory.py.

Each case is accepted (and then checked valid by the caller) or refused with the project's
own error: a ValueError (WorldError, PolicyFileError...) raised from inside `cogmap_env`
whose message names the bad field. Anything else is a raw error, a hang (a case running
past `CASE_SECONDS`) or a memory error, counted and failed.
"""

from __future__ import annotations

import collections
import json
import os
import signal
import traceback
from collections.abc import Callable, Iterable
from typing import Any

#: Seconds a single case may run before it counts as a hang.
CASE_SECONDS = 20.0
#: (category, outcome) -> cases; outcomes: accepted, refused, raw, unnamed, hang, memory.
OUTCOMES: collections.Counter = collections.Counter()


class Hang(Exception):
    """A case ran past CASE_SECONDS."""


def _alarm(signum: int, frame: Any) -> None:
    raise Hang(f"case ran past {CASE_SECONDS} s")


def _raised_in_project(exc: BaseException) -> bool:
    frames = traceback.extract_tb(exc.__traceback__)
    return bool(frames) and f"{os.sep}cogmap_env{os.sep}" in frames[-1].filename


def classify(category: str, fn: Callable[[], Any], fields: Iterable[str]) -> tuple[bool, Any]:
    """Run one case: (True, result) if accepted, (False, error) if refused by the project
    with a message naming one of `fields` (case-insensitive); AssertionError otherwise."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, CASE_SECONDS)
    try:
        result = fn()
    except ValueError as exc:
        signal.setitimer(signal.ITIMER_REAL, 0)
        message = str(exc).lower()
        if not _raised_in_project(exc):
            OUTCOMES[category, "raw"] += 1
            raise AssertionError(
                f"{category}: ValueError from outside cogmap_env: {exc!r}"
            ) from exc
        if not any(f.lower() in message for f in fields):
            OUTCOMES[category, "unnamed"] += 1
            raise AssertionError(
                f"{category}: refused without naming {list(fields)}: {exc}"
            ) from exc
        OUTCOMES[category, "refused"] += 1
        if os.environ.get("COGMAP_FUZZ_VERBOSE"):
            print(f"[{category}] refused: {str(exc)[:150]}")
        return False, exc
    except Hang:
        OUTCOMES[category, "hang"] += 1
        raise
    except MemoryError:
        signal.setitimer(signal.ITIMER_REAL, 0)
        OUTCOMES[category, "memory"] += 1
        raise
    except Exception as exc:
        signal.setitimer(signal.ITIMER_REAL, 0)
        OUTCOMES[category, "raw"] += 1
        raise AssertionError(f"{category}: raw {type(exc).__name__}: {exc}") from exc
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    OUTCOMES[category, "accepted"] += 1
    return True, result


def summary() -> dict[str, dict[str, int]]:
    """{category: {outcome: count}} of the cases run so far."""
    out: dict[str, dict[str, int]] = {}
    for (category, outcome), count in sorted(OUTCOMES.items()):
        out.setdefault(category, {})[outcome] = count
    return out


def write_report(path: str | None) -> None:
    """Append the summary as one JSON line to `path` (the COGMAP_FUZZ_REPORT file)."""
    if path:
        with open(path, "a") as f:
            f.write(json.dumps(summary()) + "\n")
