"""Evaluation episodes spread over a Ray cluster (``cogmap eval --backend ray``).

Each episode job is one Ray task (one CPU); results come back as they finish, so the harness
writes its CSV rows and moves its progress bar exactly as with local worker processes. An
episode depends only on its policy, scenario and seed, so the rows equal the local backend's.
``address=None`` starts a local Ray instance (``num_cpus`` CPUs); ``"auto"`` joins the
cluster this machine belongs to (``ray start --head`` / ``ray start --address=...``).
Needs the ``ray`` extra (``pip install cogmap-env[ray]``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any


def import_ray() -> Any:
    """The ``ray`` module, or ImportError saying which extra to install."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(
            "--backend ray needs the ray extra: pip install 'cogmap-env[ray]'"
        ) from exc
    return ray


def ray_map(
    run: Callable[[Any], Any],
    jobs: Sequence[Any],
    address: str | None = None,
    num_cpus: int | None = None,
) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, run(jobs[index]))`` as Ray tasks finish, in completion order.

    Starts (and at the end shuts down) a Ray connection unless one is already open: a local
    instance with `num_cpus` CPUs when `address` is None, else the cluster at `address`.
    """
    ray = import_ray()
    owned = not ray.is_initialized()
    if owned:
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            kwargs["address"] = address
        elif num_cpus:
            kwargs["num_cpus"] = num_cpus
        ray.init(**kwargs)
    try:
        task = ray.remote(num_cpus=1)(run)
        pending = {task.remote(job): index for index, job in enumerate(jobs)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if owned:
            ray.shutdown()
