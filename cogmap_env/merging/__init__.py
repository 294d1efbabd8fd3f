"""Cognitive map merging (the paper's section 3): corner-graph hypothesis growing, ICP, checks.

Public API: :func:`merge` two maps, :func:`merge_all` N robots into one frame, :func:`fuse` maps
through transforms, :func:`as_merge_input` to adapt map objects (robot grids, cognitive maps),
:func:`save_merge_figure` to draw (the env's merger is
`cogmap_env.metric.topological_merger.TopologicalMerger`); transforms are
(x, y, theta) taking the second map's frame into the first's (m, rad).
"""

from cogmap_env.merging.drawing import draw_fused, draw_match, save_merge_figure
from cogmap_env.merging.geometry import true_relative_transform
from cogmap_env.merging.inputs import (
    MergeInput,
    MergeResult,
    as_merge_input,
    cognitive_map_merge_input,
    grid_merge_input,
    points_from_labels,
)
from cogmap_env.merging.merge import (
    GRID_OPTIONS,
    FusedMap,
    MergeOptions,
    MultiMergeResult,
    fuse,
    merge,
    merge_all,
)

__all__ = [
    "GRID_OPTIONS",
    "FusedMap",
    "MergeInput",
    "MergeOptions",
    "MergeResult",
    "MultiMergeResult",
    "as_merge_input",
    "cognitive_map_merge_input",
    "draw_fused",
    "draw_match",
    "fuse",
    "grid_merge_input",
    "merge",
    "merge_all",
    "points_from_labels",
    "save_merge_figure",
    "true_relative_transform",
]
