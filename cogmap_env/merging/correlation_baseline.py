"""Baseline map merging: brute-force correlation of occupancy images over rotations and shifts.

What one would do without corner graphs: rasterise both maps' occupied cells, and for every
rotation of B (``coarse_step``) find the best shift by FFT cross-correlation with A (blurred
by ``sigma`` cells); then search again finely around the best rotation at a finer resolution.
Work: O(rotations * n log n) for n image cells. It always answers; it has no notion of
"no merge", so its output must be verified (see :func:`cogmap_env.merging.verification.verify`).
"""

from __future__ import annotations

import numpy as np
from scipy import fft
from scipy.ndimage import gaussian_filter

from cogmap_env.merging.geometry import Transform, point_image, rotation, wrap
from cogmap_env.merging.inputs import as_merge_input


def _search(
    pa: np.ndarray, pb: np.ndarray, angles: np.ndarray, res: float, sigma: float
) -> tuple[float, Transform]:
    """Best (peak, transform B -> A) over ``angles`` at resolution ``res`` (m)."""
    oa = pa.min(axis=0) - 2 * res
    ha, wa = (np.ceil((pa.max(axis=0) - oa) / res).astype(int) + 2)[::-1]
    cb = pb.mean(axis=0)
    radius = np.max(np.hypot(*(pb - cb).T)) + 2 * res
    ob = np.array([-radius, -radius])
    nbc = int(np.ceil(2 * radius / res)) + 1
    shape = (ha + nbc, wa + nbc)
    img_a = np.zeros(shape)
    img_a[:ha, :wa] = gaussian_filter(point_image(pa, oa, res, (ha, wa), np.float64), sigma)
    fa = fft.rfft2(img_a, workers=1)
    best = (-np.inf, (0.0, 0.0, 0.0))
    for phi in angles:
        rot = rotation(phi)
        q = (pb - cb) @ rot.T
        img_b = np.zeros(shape)
        img_b[:nbc, :nbc] = point_image(q, ob, res, (nbc, nbc), np.float64)
        corr = fft.irfft2(fa * np.conj(fft.rfft2(img_b, workers=1)), s=shape, workers=1)
        k = int(np.argmax(corr))
        peak = float(corr.flat[k])
        if peak > best[0]:
            dy, dx = np.unravel_index(k, shape)
            dy = dy - shape[0] if dy >= ha else dy
            dx = dx - shape[1] if dx >= wa else dx
            t = oa - ob + np.array([dx, dy]) * res - rot @ cb
            best = (peak, (float(t[0]), float(t[1]), float(wrap(phi))))
    return best


def correlation_merge(
    map_a: object,
    map_b: object,
    coarse_step: float = np.deg2rad(2.0),
    coarse_res: float = 0.2,
    fine_step: float = np.deg2rad(0.25),
    fine_res: float = 0.1,
    sigma: float = 1.0,
) -> tuple[Transform, float]:
    """Transform B -> A maximising occupied-cell correlation, and its peak value (cells)."""
    a, b = as_merge_input(map_a), as_merge_input(map_b)
    coarse = np.arange(-np.pi, np.pi, coarse_step)
    _, (_, _, phi) = _search(a.occupied, b.occupied, coarse, coarse_res, sigma)
    fine = phi + np.arange(-coarse_step, coarse_step + 1e-9, fine_step)
    peak, transform = _search(a.occupied, b.occupied, fine, fine_res, sigma)
    return transform, peak
