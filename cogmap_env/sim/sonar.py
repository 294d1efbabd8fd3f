"""The Pioneer 16-sonar ring: cone raycast and error model (DESIGN.md section 2).

Each transducer's cone is sampled by `rays` rays spread evenly over its width; a ray whose
incidence on the surface it hits exceeds `specular_angle` from the normal returns no echo;
the reading is the nearest echo of the cone, plus Gaussian range noise, then clamped to
[min_range, max_range] (blanking below); "no echo" reads exactly max_range, so a reading
of max_range always means no echo. Other robots block rays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from cogmap_env import robot
from cogmap_env.sim.presets import int_field, real_field, resolve_preset
from cogmap_env.sim.raycast import (
    SegmentGrid,
    cast_ray,
    cast_ray_robots,
    cone_candidates,
    cone_spread,
    footprint_reach,
    robot_corners,
    robot_incidence,
    segment_incidence,
)


@dataclass(frozen=True)
class SonarModel:
    """Sonar error model; angles in radians, lengths in metres.

    Attributes:
        rays: rays per cone (1 = a single ray on the beam axis).
        cone: full cone width.
        specular_angle: incidence above this returns no echo; None disables specular loss.
        noise_base, noise_per_metre: range noise sigma = base + per_metre * range.
        dropout: probability that a reading is lost (reads max_range).
        min_range, max_range: blanking distance and maximum range.
    """

    rays: int = 5
    cone: float = robot.SONAR_CONE
    specular_angle: float | None = math.radians(22.5)
    noise_base: float = 0.01
    noise_per_metre: float = 0.01
    dropout: float = 0.0
    min_range: float = robot.SONAR_MIN_RANGE
    max_range: float = robot.SONAR_MAX_RANGE

    def __post_init__(self) -> None:
        """Check every field's type and range (ValueError naming the field); store floats.

        Limits: at most 64 rays a cone (a reading's cost grows with them), range noise
        coefficients up to 10 (m, m/m), max_range up to 100 m (the env further needs
        max_range <= robot.SONAR_MAX_RANGE, its observation bound).
        """
        k = "sonar"
        MAX_RAYS, MAX_RANGE_NOISE, MAX_SONAR_RANGE = 64, 10.0, 100.0
        values = {
            "rays": int_field(k, "rays", self.rays, 1, MAX_RAYS),
            "cone": real_field(k, "cone", self.cone, 0.0, math.pi, high_open=True),
            "specular_angle": None
            if self.specular_angle is None
            else real_field(k, "specular_angle", self.specular_angle, 0.0, math.pi / 2, True),
            "noise_base": real_field(k, "noise_base", self.noise_base, 0.0, MAX_RANGE_NOISE),
            "noise_per_metre": real_field(
                k, "noise_per_metre", self.noise_per_metre, 0.0, MAX_RANGE_NOISE
            ),
            "dropout": real_field(k, "dropout", self.dropout, 0.0, 1.0, high_open=True),
            "min_range": real_field(k, "min_range", self.min_range, 0.0, math.inf, True),
            "max_range": real_field(k, "max_range", self.max_range, 0.0, MAX_SONAR_RANGE, True),
        }
        if not values["min_range"] < values["max_range"]:
            raise ValueError(
                f"sonar fields 'min_range' and 'max_range' need min_range < max_range, got "
                f"{self.min_range} and {self.max_range}"
            )
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @property
    def ray_offsets(self) -> np.ndarray:
        """Angles (rad) of the cone's rays relative to the beam axis."""
        if self.rays == 1:
            return np.zeros(1)
        return np.linspace(-self.cone / 2, self.cone / 2, self.rays)


SONAR_PRESETS: dict[str, SonarModel] = {
    "ideal": SonarModel(rays=1, specular_angle=None, noise_base=0.0, noise_per_metre=0.0),
    "pioneer": SonarModel(),
    "harsh": SonarModel(
        rays=5,
        specular_angle=math.radians(15.0),
        noise_base=0.02,
        noise_per_metre=0.03,
        dropout=0.05,
    ),
}


def sonar_model(spec: str | SonarModel | dict) -> SonarModel:
    """A SonarModel from a preset name, a dict of overrides of "pioneer", or a model."""
    return resolve_preset(spec, SONAR_PRESETS, "sonar")


@numba.njit(cache=True)
def axis_directions(sonar_poses):
    """Each transducer's axis direction in the robot frame, (S, 2) cos and sin of its angle
    (`cone_candidates`), and its twin (S,) int64: the first earlier transducer with the same
    axis angle (whose rays then have the same directions), or -1."""
    s_count = sonar_poses.shape[0]
    axes = np.empty((s_count, 2))
    twins = np.full(s_count, -1, dtype=np.int64)
    for k in range(s_count):
        axes[k, 0] = math.cos(sonar_poses[k, 2])
        axes[k, 1] = math.sin(sonar_poses[k, 2])
        a = sonar_poses[k, 2]
        for q in range(k):
            b = sonar_poses[q, 2]
            if b == a and math.copysign(1.0, b) == math.copysign(1.0, a):  # bit for bit
                twins[k] = q
                break
    return axes, twins


@numba.njit(cache=True)
def _scan(
    poses,
    sonar_poses,
    offsets,
    cos_specular,
    max_range,
    footprint,
    segs,
    gx0,
    gy0,
    cell,
    nx,
    ny,
    cell_start,
    cell_items,
    lengths,
    axes,
    twins,
    sight,
):
    """Nearest echo distance (N, S) per transducer; inf when no ray echoes. `sight` (N, S)
    gets the nearest surface any of the cone's rays meets, echo or not (inf: none within
    max_range): how far the transducer has a line of sight, for the metrics.

    `lengths` (W,) the segments' lengths (`segment_lengths`); `axes`, `twins` the
    transducers' axis directions and twins (`axis_directions`): a twin's rays reuse the
    directions (cosine and sine) computed for the first transducer of its angle. A hit's
    incidence is computed only where it decides the echo (a hit nearer than the cone's
    nearest echo so far)."""
    n = poses.shape[0]
    s_count = sonar_poses.shape[0]
    n_rays = offsets.shape[0]
    out = np.full((n, s_count), np.inf)
    corners = robot_corners(poses, footprint)
    reach = footprint_reach(footprint)
    spread_cos, spread_sin = cone_spread(offsets)
    candidates = np.empty(n, dtype=np.int64)
    directions = np.empty((s_count, n_rays, 2))
    count = 0
    for r in range(n):
        c = math.cos(poses[r, 2])
        s = math.sin(poses[r, 2])
        for k in range(s_count):
            ox = poses[r, 0] + c * sonar_poses[k, 0] - s * sonar_poses[k, 1]
            oy = poses[r, 1] + s * sonar_poses[k, 0] + c * sonar_poses[k, 1]
            fx = (ox - gx0) / cell
            fy = (oy - gy0) / cell
            twin = twins[k]
            if twin < 0:
                twin = k
                axis = poses[r, 2] + sonar_poses[k, 2]
                for i in range(n_rays):
                    a = axis + offsets[i]
                    dx = math.cos(a)
                    dy = math.sin(a)  # one sincos call with the line above
                    directions[k, i, 0] = dx
                    directions[k, i, 1] = dy
            best = np.inf
            nearest = np.inf
            if n > 1:
                # the axis in the world frame, for `cone_candidates` (which allows for the
                # rounding of the rotated axis)
                ux = c * axes[k, 0] - s * axes[k, 1]
                uy = s * axes[k, 0] + c * axes[k, 1]
                count = cone_candidates(
                    ox, oy, ux, uy, poses, r, spread_cos, spread_sin, reach, candidates
                )
            for i in range(n_rays):
                dx = directions[twin, i, 0]
                dy = directions[twin, i, 1]
                t, j = cast_ray(
                    ox, oy, fx, fy, dx, dy, max_range, segs, cell, nx, ny, cell_start, cell_items
                )
                hit, edge = -1, 0
                if count > 0:
                    t2, r2, k2 = cast_ray_robots(
                        ox, oy, dx, dy, poses, corners, candidates, count, t, reach
                    )
                    if t2 < t:
                        t, hit, edge = t2, r2, k2
                if t < best:  # finite: a robot's or segment j's hit
                    if hit >= 0:
                        ci = robot_incidence(dx, dy, corners, hit, edge)
                    else:
                        ci = segment_incidence(dx, dy, segs, lengths, j)
                    if ci >= cos_specular:
                        best = t
                nearest = min(nearest, t)
            out[r, k] = best
            sight[r, k] = nearest
    return out


@numba.njit(cache=True)
def _read(poses, statics, params, nx, ny, noise, drop, sight):
    """Sonar readings (N, S) with the error model: `_scan`, then noise (`noise` (N, S)
    standard normal draws, or empty), dropout (`drop` (N, S) uniform draws, or empty),
    "no echo" at exactly max range, and clamping; `statics`/`params` as `SonarRing` packs
    them."""
    sonar_poses, offsets, footprint, segs, cell_start, cell_items, lengths, axes, twins = statics
    cos_specular, max_range, gx0, gy0, cell = params[0], params[1], params[2], params[3], params[4]
    base, per, dropout, min_range = params[5], params[6], params[7], params[8]
    out = _scan(
        poses,
        sonar_poses,
        offsets,
        cos_specular,
        max_range,
        footprint,
        segs,
        gx0,
        gy0,
        cell,
        nx,
        ny,
        cell_start,
        cell_items,
        lengths,
        axes,
        twins,
        sight,
    )
    noisy = noise.shape[0] > 0
    dropping = drop.shape[0] > 0
    for r in range(out.shape[0]):
        for k in range(out.shape[1]):
            v = out[r, k]
            no_echo = v >= max_range
            if noisy and not no_echo:
                v += (base + per * v) * noise[r, k]
            if dropping and drop[r, k] < dropout:
                no_echo = True
            if no_echo:
                v = max_range  # "no echo" reads exactly max_range, without noise
            v = min(v, max_range)
            out[r, k] = max(v, min_range)
    return out


_NO_DRAWS = np.zeros((0, 0))


class SonarRing:
    """The 16-sonar ring of every robot in one world, read in one compiled call."""

    def __init__(self, segments: np.ndarray, model: SonarModel) -> None:
        self.model = model
        self.grid = SegmentGrid.build(segments)
        self._offsets = model.ray_offsets
        self._cos_specular = (
            -1.0 if model.specular_angle is None else math.cos(model.specular_angle)
        )
        g = self.grid
        self._axes, self._twins = axis_directions(robot.SONAR_POSES)
        self._statics = (
            robot.SONAR_POSES,
            self._offsets,
            robot.FOOTPRINT,
            g.segments,
            g.cell_start,
            g.cell_items,
            g.lengths,
            self._axes,
            self._twins,
        )
        self._params = np.array(
            [
                self._cos_specular,
                model.max_range,
                g.origin[0],
                g.origin[1],
                g.cell,
                model.noise_base,
                model.noise_per_metre,
                model.dropout,
                model.min_range,
            ]
        )
        self._noisy = bool(model.noise_base or model.noise_per_metre)

    def echoes(self, poses: np.ndarray) -> np.ndarray:
        """Noise-free nearest echo distances (N, 16) from the transducers (m); inf: none."""
        g = self.grid
        return _scan(
            np.ascontiguousarray(poses, dtype=np.float64),
            robot.SONAR_POSES,
            self._offsets,
            self._cos_specular,
            self.model.max_range,
            robot.FOOTPRINT,
            g.segments,
            g.origin[0],
            g.origin[1],
            g.cell,
            g.shape[0],
            g.shape[1],
            g.cell_start,
            g.cell_items,
            g.lengths,
            self._axes,
            self._twins,
            np.empty((len(poses), robot.N_SONARS)),
        )

    def read(self, poses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Sonar readings (N, 16) in metres, ARIA order, with the model's errors.

        Also sets `sight` (N, 16): the noise-free distance (m) to the nearest surface each
        cone's rays meet, echo or not (inf: none within max range); ground truth for the
        metrics (what a transducer had in line of sight), never an observation."""
        poses = np.ascontiguousarray(poses, dtype=np.float64)
        shape = (poses.shape[0], robot.N_SONARS)
        noise = rng.standard_normal(shape) if self._noisy else _NO_DRAWS
        drop = rng.random(shape) if self.model.dropout else _NO_DRAWS
        nx, ny = self.grid.shape
        self.sight = np.empty(shape)
        return _read(poses, self._statics, self._params, nx, ny, noise, drop, self.sight)
