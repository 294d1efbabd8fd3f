"""Cognitive map merging (the paper's section 3): corner-graph hypothesis growing, ICP, checks.

Public API: :func:`merge` two maps, :func:`merge_all` N robots into one frame, :func:`fuse` maps
through transforms, :func:`as_merge_input` to adapt map objects; transforms are (x, y, theta)
taking the second map's frame into the first's (m, rad).
"""

from cogmap_env.merging.inputs import MergeInput, MergeResult, as_merge_input, points_from_labels
from cogmap_env.merging.merge import (
    FusedMap,
    MergeOptions,
    MultiMergeResult,
    fuse,
    merge,
    merge_all,
)

__all__ = [
    "FusedMap",
    "MergeInput",
    "MergeOptions",
    "MergeResult",
    "MultiMergeResult",
    "as_merge_input",
    "fuse",
    "merge",
    "merge_all",
    "points_from_labels",
]
