"""Transform hypotheses from occupancy images, for maps whose corner graphs are too poor.

Sonar grids built with a cone model show walls as thick arcs and rounded corners, so their
corner graphs often hold few corners (none, for a wall follower's map of a plain room). Their
free space, though, is well known. For each candidate rotation of B, the agreement of the
two maps at every shift is a sum of image cross-correlations (one FFT each):

    score = free_B * free_A + wall_weight * wall_B * band_A
            - clash_weight * (wall_B * interior_free_A + free_B * wall_A)

(``band_A``: A's walls grown by ``band`` cells; ``interior_free_A``: A's free cells farther than
that from its walls), computed on a ``resolution`` grid. The best shifts (peaks at least
``peak_separation`` m apart) become candidate transforms; verification decides, as for
corner hypotheses. Rotations: the maps' dominant orientations give theta_a - theta_b + k pi/2
(searched +/- ``fine_span`` in ``fine_step``); without them, the full circle in ``coarse_step``.
Work per rotation: two forward FFTs of B's images and one inverse, on (H_a + H_b) x (W_a + W_b)
cells; A's images are transformed once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import fft
from scipy.ndimage import binary_dilation

from cogmap_env.merging.geometry import Transform, point_image, rotation, wrap
from cogmap_env.merging.inputs import MergeInput


@dataclass
class CorrelationOptions:
    """Settings of the image search (m, rad, weights per cell)."""

    resolution: float = 0.2
    band: int = 1
    wall_weight: float = 2.0
    clash_weight: float = 4.0
    fine_span: float = np.deg2rad(2.0)
    fine_step: float = np.deg2rad(2.0)
    coarse_step: float = np.deg2rad(3.0)
    peaks_per_rotation: int = 2
    max_candidates: int = 8
    peak_separation: float = 1.0


def _split(m: MergeInput, origin: np.ndarray, res: float, shape, band: int):
    """Wall, wall band, free and interior-free images of a map (free wins over nothing only)."""
    wall, free = _wall_free(m, origin, res, shape)
    grown = binary_dilation(wall > 0, np.ones((2 * band + 1,) * 2, bool)).astype(np.float32)
    return wall, grown, free, free * (1.0 - grown)


def _wall_free(m: MergeInput, origin: np.ndarray, res: float, shape):
    wall = point_image(m.occupied, origin, res, shape)
    return wall, point_image(m.free, origin, res, shape) * (1.0 - wall)


def _thin(points: np.ndarray, cell: float) -> np.ndarray:
    """One point (the cell centre) per occupied ``cell`` of ``points``."""
    if len(points) == 0:
        return points
    return (np.unique(np.floor(points / cell).astype(np.int64), axis=0) + 0.5) * cell


def _thinned(m: MergeInput, cell: float) -> MergeInput:
    """``m`` with one point per ``cell`` (m), kept on ``m`` for its next merges."""
    cache = m.__dict__.setdefault("_thinned", {})
    if cell not in cache:
        cache[cell] = MergeInput(m.corner_graph, _thin(m.occupied, cell), _thin(m.free, cell), cell)
    return cache[cell]


def _peaks(corr: np.ndarray, sep: int, count: int) -> list[int]:
    """Flat indices of up to ``count`` positive maxima of ``corr``, each the largest value
    within ``sep`` cells (circularly) of the ones before."""
    work = corr.copy()
    h, w = work.shape
    out = []
    for _ in range(count):
        k = int(np.argmax(work))
        if work.flat[k] <= 0:
            break
        out.append(k)
        y, x = divmod(k, w)
        rows = np.arange(y - sep, y + sep + 1) % h
        cols = np.arange(x - sep, x + sep + 1) % w
        work[np.ix_(rows, cols)] = -np.inf
    return out


def rotations_to_try(theta_a: float | None, theta_b: float | None, opt: CorrelationOptions):
    """Candidate rotations B -> A (rad)."""
    if theta_a is None or theta_b is None:
        return list(np.arange(-np.pi, np.pi, opt.coarse_step))
    offsets = np.arange(-opt.fine_span, opt.fine_span + 1e-9, opt.fine_step)
    base = float(theta_a) - float(theta_b)
    return [float(wrap(base + k * np.pi / 2 + d)) for k in range(4) for d in offsets]


def correlation_candidates(
    a: MergeInput,
    b: MergeInput,
    theta_a: float | None = None,
    theta_b: float | None = None,
    options: CorrelationOptions | None = None,
) -> list[tuple[Transform, float]]:
    """Transforms B -> A with their scores (cells), best first; [] without free cells."""
    opt = options or CorrelationOptions()
    if a.free is None or b.free is None or not len(a.free) or not len(b.free):
        return []
    if not len(a.occupied) or not len(b.occupied):
        return []
    res = opt.resolution
    pa = np.vstack([a.occupied, a.free])
    oa = pa.min(axis=0) - 2 * res
    ha, wa = (np.ceil((pa.max(axis=0) - oa) / res).astype(int) + 2)[::-1]
    # B's cells are rasterised once per rotation: keep one point per half image cell.
    b = _thinned(b, res / 2)
    pb = np.vstack([b.occupied, b.free])
    cb = pb.mean(axis=0)
    radius = float(np.max(np.hypot(*(pb - cb).T))) + 2 * res
    nb = int(np.ceil(2 * radius / res)) + 1
    ob = np.array([-radius, -radius])
    # any size >= the images' sum keeps the correlation free of wrap-around: a fast one
    shape = (fft.next_fast_len(int(ha) + nb, real=True), fft.next_fast_len(int(wa) + nb, real=True))
    wall_a, band_a, free_a, inner_a = _split(a, oa, res, shape, opt.band)
    spec_a = [fft.rfft2(x, workers=1) for x in (free_a, band_a, inner_a, wall_a)]
    sep = max(1, int(round(opt.peak_separation / res)))
    found: list[tuple[float, Transform]] = []
    for phi in rotations_to_try(theta_a, theta_b, opt):
        rot = rotation(phi)
        moved = MergeInput(a.corner_graph, (b.occupied - cb) @ rot.T, (b.free - cb) @ rot.T, res)
        wall_b, free_b = _wall_free(moved, ob, res, shape)
        fw, ff = np.conj(fft.rfft2(wall_b, workers=1)), np.conj(fft.rfft2(free_b, workers=1))
        total = spec_a[0] * ff + opt.wall_weight * spec_a[1] * fw
        total -= opt.clash_weight * (spec_a[2] * fw + spec_a[3] * ff)
        corr = fft.irfft2(total, s=shape, workers=1)
        for k in _peaks(corr, sep, opt.peaks_per_rotation):
            dy, dx = np.unravel_index(k, shape)
            dy = dy - shape[0] if dy >= ha else dy
            dx = dx - shape[1] if dx >= wa else dx
            t = oa - ob + np.array([dx, dy]) * res - rot @ cb
            found.append((float(corr.flat[k]), (float(t[0]), float(t[1]), float(wrap(phi)))))
    found.sort(key=lambda x: -x[0])
    out: list[tuple[Transform, float]] = []
    for score, t in found:
        close = any(
            np.hypot(t[0] - u[0], t[1] - u[1]) < opt.peak_separation
            and abs(wrap(t[2] - u[2])) < 2 * opt.fine_step + 1e-9
            for u, _ in out
        )
        if not close:
            out.append((t, score))
        if len(out) >= opt.max_candidates:
            break
    return out
