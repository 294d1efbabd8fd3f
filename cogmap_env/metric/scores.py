"""Map-quality metrics (DESIGN.md section 4): pure functions of label grids and rasters.

Map labels are int8 arrays [iy, ix] aligned cell for cell with the ground-truth raster:
-1 unknown, 0 free, 1 occupied (`cogmap_env.metric.occupancy.labels_of`). Truth labels are the
raster's uint8 FREE (reachable free) / SOLID / UNREACHABLE (`cogmap_env.worlds.world`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from cogmap_env.worlds.world import FREE, SOLID, UNREACHABLE, GroundTruth


def _truth_labels(truth: GroundTruth | np.ndarray) -> np.ndarray:
    return truth.labels if isinstance(truth, GroundTruth) else np.asarray(truth)


def _check_aligned(labels: np.ndarray, truth: np.ndarray) -> None:
    if labels.shape != truth.shape:
        raise ValueError(f"map labels {labels.shape} and truth {truth.shape} are not aligned")


def coverage(labels_in_world: np.ndarray, truth: GroundTruth | np.ndarray) -> float:
    """Share of the truth's reachable FREE cells that the map labels free (0..1)."""
    t = _truth_labels(truth)
    _check_aligned(labels_in_world, t)
    free = t == FREE
    n = int(np.count_nonzero(free))
    return float(np.count_nonzero(free & (labels_in_world == 0))) / n if n else 0.0


def coverage_area(labels_in_world: np.ndarray, truth: GroundTruth) -> float:
    """Correctly-known reachable free area (m^2): coverage times the free area."""
    return coverage(labels_in_world, truth) * truth.free_area


def near_solid(truth: GroundTruth | np.ndarray, cells: int = 1) -> np.ndarray:
    """bool [iy, ix]: cells within `cells` (Chebyshev) of a SOLID truth cell or of the
    raster's edge (the enclosing walls lie just outside it)."""
    t = _truth_labels(truth)
    return ndimage.binary_dilation(
        t == SOLID, structure=np.ones((3, 3), bool), iterations=cells, border_value=1
    )


def accuracy(
    labels_in_world: np.ndarray,
    truth: GroundTruth | np.ndarray,
    tolerance: int = 1,
    near: np.ndarray | None = None,
) -> float:
    """Share of labelled cells whose label matches the truth (0..1; 1.0 when none labelled).

    A free label is correct on a non-SOLID cell; an occupied label is correct within
    `tolerance` cells of a SOLID cell. `near` may pass a precomputed `near_solid(truth)`.
    """
    t = _truth_labels(truth)
    _check_aligned(labels_in_world, t)
    near = near_solid(t, tolerance) if near is None else near
    free, occ = labels_in_world == 0, labels_in_world == 1
    n = int(np.count_nonzero(free) + np.count_nonzero(occ))
    if n == 0:
        return 1.0
    good = np.count_nonzero(free & (t != SOLID)) + np.count_nonzero(occ & near)
    return float(good) / n


def false_occupied_share(
    labels_in_world: np.ndarray, truth: GroundTruth | np.ndarray, tolerance: int = 1
) -> float:
    """Non-SOLID cells labelled occupied farther than `tolerance` cells (Chebyshev) from any
    SOLID cell, over the non-SOLID cells labelled at all (0..1; 0.0 when none is): the
    occupied labels that `accuracy` counts wrong, as a share of the floor the map labels."""
    t = _truth_labels(truth)
    _check_aligned(labels_in_world, t)
    floor = t != SOLID
    labelled = int(np.count_nonzero(floor & (labels_in_world >= 0)))
    if labelled == 0:
        return 0.0
    wrong = floor & (labels_in_world == 1) & ~near_solid(t, tolerance)
    return float(np.count_nonzero(wrong)) / labelled


def truth_map_labels(truth: GroundTruth | np.ndarray) -> np.ndarray:
    """The truth raster as int8 map labels: FREE -> 0, SOLID -> 1, UNREACHABLE -> -1."""
    t = _truth_labels(truth)
    out = np.full(t.shape, -1, dtype=np.int8)
    out[t == FREE] = 0
    out[t == SOLID] = 1
    out[t == UNREACHABLE] = -1
    return out


def acceptance_index(map_labels: np.ndarray, truth_labels: np.ndarray | GroundTruth) -> float:
    """Birk & Carpin's acceptance index agr / (agr + dis) of two aligned label grids.

    Over the cells labelled (free or occupied) in both: agr counts equal labels, dis
    different ones. Truth rasters (uint8 or GroundTruth) are converted by
    `truth_map_labels`. Returns 0.0 when no cell is labelled in both.
    """
    a = np.asarray(map_labels)
    b = _truth_labels(truth_labels)
    if isinstance(truth_labels, GroundTruth) or b.dtype == np.uint8:
        b = truth_map_labels(b)
    if a.dtype == np.uint8:
        a = truth_map_labels(a)
    _check_aligned(a, b)
    both = (a >= 0) & (b >= 0)
    agr = int(np.count_nonzero(both & (a == b)))
    dis = int(np.count_nonzero(both & (a != b)))
    return agr / (agr + dis) if agr + dis else 0.0


def overlap_ratio(seen_bits: np.ndarray) -> float:
    """Share of the sensed cells that more than one robot sensed (bit i = robot i)."""
    seen = seen_bits != 0
    n = int(np.count_nonzero(seen))
    if n == 0:
        return 0.0
    multi = (seen_bits & (seen_bits - 1)) != 0
    return float(np.count_nonzero(multi)) / n


def steps_to(coverage_series: Sequence[float] | np.ndarray, level: float) -> int | None:
    """Steps until coverage first reaches `level`, or None if it never does.

    `coverage_series[t]` is the coverage after step t + 1, so the answer is t + 1.
    """
    s = np.asarray(coverage_series, dtype=np.float64)
    hit = np.nonzero(s >= level)[0]
    return int(hit[0]) + 1 if len(hit) else None


def episode_summary(
    coverage_series: Sequence[float] | np.ndarray,
    merged_labels: np.ndarray,
    truth: GroundTruth,
    explored: float | None = None,
    levels: Sequence[float] = (0.5, 0.9),
) -> dict[str, float | int | None]:
    """End-of-episode metrics: final coverage, accuracy, acceptance index, steps to levels.

    Keys: "coverage", "coverage_area" (m^2), "accuracy", "acceptance_index", "explored"
    (when given), and "steps_to_50" style keys for each level (None if never reached).
    """
    out: dict[str, float | int | None] = {
        "coverage": coverage(merged_labels, truth),
        "coverage_area": coverage_area(merged_labels, truth),
        "accuracy": accuracy(merged_labels, truth),
        "acceptance_index": acceptance_index(merged_labels, truth),
    }
    if explored is not None:
        out["explored"] = float(explored)
    for level in levels:
        out[f"steps_to_{round(level * 100)}"] = steps_to(coverage_series, level)
    return out


def obstacle_faces(truth: GroundTruth | np.ndarray) -> np.ndarray:
    """bool [iy, ix]: SOLID cells 8-adjacent to a reachable FREE cell (the obstacle faces)."""
    t = _truth_labels(truth)
    free = ndimage.binary_dilation(t == FREE, structure=np.ones((3, 3), bool))
    return (t == SOLID) & free


def obstacle_recall(
    labels_in_world: np.ndarray,
    truth: GroundTruth | np.ndarray,
    seen: np.ndarray | None = None,
    tolerance: int = 1,
) -> float:
    """Obstacle-face recall (0..1): share of obstacle faces (`obstacle_faces`) with an
    occupied label within `tolerance` cells (Chebyshev).

    With `seen` (bool or bit mask [iy, ix], the cells some robot's sonar had in line of
    sight), only faces 8-adjacent to a seen FREE cell count: the faces the robots could
    have sensed. Returns 1.0 when no face counts.
    """
    t = _truth_labels(truth)
    _check_aligned(labels_in_world, t)
    faces = obstacle_faces(t)
    if seen is not None:
        seen_free = (np.asarray(seen) != 0) & (t == FREE)
        faces &= ndimage.binary_dilation(seen_free, structure=np.ones((3, 3), bool))
    n = int(np.count_nonzero(faces))
    if n == 0:
        return 1.0
    occ = ndimage.binary_dilation(
        labels_in_world == 1, structure=np.ones((3, 3), bool), iterations=tolerance
    )
    return float(np.count_nonzero(faces & occ)) / n


def false_free_share(
    labels_in_world: np.ndarray, truth: GroundTruth | np.ndarray, mixed: np.ndarray | None = None
) -> float:
    """SOLID cells labelled free / SOLID cells labelled at all (0..1; 0.0 when none is).

    `mixed` (bool [iy, ix], `World.mixed_cells`) marks SOLID cells that hold free space too:
    their free labels are not counted as wrong (a ray along a wall crosses them).
    """
    t = _truth_labels(truth)
    _check_aligned(labels_in_world, t)
    solid = t == SOLID
    wrong = solid if mixed is None else solid & ~np.asarray(mixed, bool)
    free = int(np.count_nonzero(wrong & (labels_in_world == 0)))
    occ = int(np.count_nonzero(solid & (labels_in_world == 1)))
    return free / (free + occ) if free + occ else 0.0


def net_coverage(
    labels_in_world: np.ndarray,
    truth: GroundTruth | np.ndarray,
    seen: np.ndarray | None = None,
    mixed: np.ndarray | None = None,
) -> float:
    """The headline coverage (0..1): seen reachable-free cells labelled free, less SOLID and
    unreachable cells labelled free, over the reachable-free cells; floored at 0.

    `seen` (bool or bit mask [iy, ix]) marks the cells some robot's sonar had in line of
    sight; a free label elsewhere earns nothing (None: every cell counts as seen); a free
    label on a `mixed` cell (see `false_free_share`) neither earns nor costs. A map
    that labels everything free, or clears space through walls, scores below the correct
    map of the same explored area.
    """
    t = _truth_labels(truth)
    _check_aligned(labels_in_world, t)
    free_label = labels_in_world == 0
    reachable = t == FREE
    n = int(np.count_nonzero(reachable))
    if n == 0:
        return 0.0
    good = reachable & free_label
    if seen is not None:
        good &= np.asarray(seen) != 0
    wrong = free_label & ~reachable
    if mixed is not None:
        wrong &= ~np.asarray(mixed, bool)
    return max(int(np.count_nonzero(good)) - int(np.count_nonzero(wrong)), 0) / n
