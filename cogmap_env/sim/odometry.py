"""Wheel odometry: each robot's dead-reckoned pose estimate in its own start frame.

Error model: the odometry motion model of Probabilistic Robotics (Thrun, Burgard, Fox,
table 5.6) applied to every 100 ms motion increment (rot1, trans, rot2), plus a constant
per-robot scale bias drawn at reset (Stage: +/-1.5 % on translation, +/-2.5 % on rotation).
The rotation noise comes from what the wheels turn: a sideways slide (contact with a
wall) or an increment under 5 mm adds no bearing noise (as in AMCL).
The estimate starts at (0, 0, 0); the true start pose is unknown to the robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from cogmap_env.sim.presets import real_field, resolve_preset

#: Largest odometry noise coefficient (the "harsh" preset uses 0.01).
MAX_ALPHA = 1.0


@dataclass(frozen=True)
class OdometryModel:
    """Odometry noise parameters.

    Attributes:
        alpha1: rotation noise from rotation (rad^2/rad^2).
        alpha2: rotation noise from translation (rad^2/m^2).
        alpha3: translation noise from translation (m^2/m^2).
        alpha4: translation noise from rotation (m^2/rad^2).
        scale_translation: bound of the uniform per-robot translation scale bias (fraction).
        scale_rotation: bound of the uniform per-robot rotation scale bias (fraction).
    """

    alpha1: float = 0.0
    alpha2: float = 0.0
    alpha3: float = 0.0
    alpha4: float = 0.0
    scale_translation: float = 0.0
    scale_rotation: float = 0.0

    def __post_init__(self) -> None:
        """Check the fields (ValueError naming the bad one) and store them as floats.

        Noise coefficients alpha1-4 are finite in [0, MAX_ALPHA]; scale bounds in [0, 1).
        """
        for name in ("alpha1", "alpha2", "alpha3", "alpha4"):
            value = real_field("odometry", name, getattr(self, name), 0.0, MAX_ALPHA)
            object.__setattr__(self, name, value)
        for name in ("scale_translation", "scale_rotation"):
            value = real_field("odometry", name, getattr(self, name), 0.0, 1.0, high_open=True)
            object.__setattr__(self, name, value)


#: "pioneer": the Pioneer manual's "dead reckoning holds for several meters and one or two
#: revolutions", i.e. a calibrated robot: scale bias within +/-1 % (3.6 deg per revolution at
#: worst). "harsh": Stage's own bounds (+/-1.5 % translation, +/-2.5 % rotation) with 5x the
#: random noise, an uncalibrated robot.
ODOMETRY_PRESETS: dict[str, OdometryModel] = {
    "none": OdometryModel(),
    "pioneer": OdometryModel(0.002, 0.0005, 0.002, 0.0005, 0.01, 0.01),
    "harsh": OdometryModel(0.01, 0.0025, 0.01, 0.0025, 0.015, 0.025),
}


def odometry_model(spec: str | OdometryModel | dict) -> OdometryModel:
    """A OdometryModel from a preset name, a dict of overrides of "pioneer", or a model."""
    return resolve_preset(spec, ODOMETRY_PRESETS, "odometry")


@numba.njit(cache=True, inline="always")
def _wrap(angle):
    """Angle wrapped to [-pi, pi]."""
    return angle - math.tau * math.floor((angle + math.pi) / math.tau)


#: Increments shorter than this (m) are too short to take a bearing from.
MIN_BEARING_TRANSLATION = 0.005


@numba.njit(cache=True)
def _integrate(estimate, previous, current, scale, alphas, noise, dt, velocity):
    """Advance estimates (N, 3) by the noisy increments between true poses; fill velocity;
    `previous` becomes `current`. Empty `noise`: no noise."""
    noisy = noise.shape[0] > 0
    for r in range(estimate.shape[0]):
        dx = current[r, 0] - previous[r, 0]
        dy = current[r, 1] - previous[r, 1]
        trans = math.sqrt(dx * dx + dy * dy)
        dtheta = _wrap(current[r, 2] - previous[r, 2])
        if trans < 1e-9:
            rot1 = 0.0
        else:
            rot1 = _wrap(math.atan2(dy, dx) - previous[r, 2])
            if abs(rot1) > math.pi / 2:  # driving backwards
                rot1 = _wrap(rot1 - math.pi)
                trans = -trans
        rot2 = _wrap(dtheta - rot1)
        # noise as the wheels see the motion: a sideways slide (a wall contact) or an
        # increment too short to take a bearing from turns the wheels only by the rotation;
        # its bearing of up to +/-90 deg must not add rotation noise (AMCL does the same)
        lateral = abs(-dx * math.sin(previous[r, 2]) + dy * math.cos(previous[r, 2]))
        if abs(trans) < MIN_BEARING_TRANSLATION or lateral > 0.5 * abs(trans):
            n_rot1 = n_rot2 = 0.5 * dtheta
        else:
            n_rot1, n_rot2 = rot1, rot2
        a1, a2, a3, a4 = alphas[0], alphas[1], alphas[2], alphas[3]
        sd_rot1 = math.sqrt(a1 * n_rot1 * n_rot1 + a2 * trans * trans)
        sd_trans = math.sqrt(a3 * trans * trans + a4 * (n_rot1 * n_rot1 + n_rot2 * n_rot2))
        sd_rot2 = math.sqrt(a1 * n_rot2 * n_rot2 + a2 * trans * trans)
        n0, n1, n2 = (noise[r, 0], noise[r, 1], noise[r, 2]) if noisy else (0.0, 0.0, 0.0)
        h_rot1 = (rot1 + sd_rot1 * n0) * scale[r, 1]
        h_trans = (trans + sd_trans * n1) * scale[r, 0]
        h_rot2 = (rot2 + sd_rot2 * n2) * scale[r, 1]
        heading = estimate[r, 2] + h_rot1
        estimate[r, 0] += h_trans * math.cos(heading)
        estimate[r, 1] += h_trans * math.sin(heading)
        estimate[r, 2] = _wrap(heading + h_rot2)
        velocity[r, 0] = h_trans / dt
        velocity[r, 1] = (h_rot1 + h_rot2) / dt
        previous[r, 0] = current[r, 0]
        previous[r, 1] = current[r, 1]
        previous[r, 2] = current[r, 2]


_NO_NOISE = np.zeros((0, 3))


class Odometry:
    """Odometry of N robots: pose estimates (N, 3) and velocity estimates (N, 2)."""

    def __init__(self, n_robots: int, model: OdometryModel) -> None:
        self.model = model
        self.estimate = np.zeros((n_robots, 3))
        self.velocity = np.zeros((n_robots, 2))
        self._alphas = np.array([model.alpha1, model.alpha2, model.alpha3, model.alpha4])
        self._scale = np.ones((n_robots, 2))
        self._previous = np.zeros((n_robots, 3))
        self._noisy = bool(self._alphas.any())

    def reset(self, true_poses: np.ndarray, rng: np.random.Generator) -> None:
        """Zero the estimates and draw each robot's scale bias."""
        n = len(true_poses)
        m = self.model
        self.estimate[:] = 0.0
        self.velocity[:] = 0.0
        self._previous = np.array(true_poses, dtype=np.float64)
        bounds = np.array([m.scale_translation, m.scale_rotation])
        self._scale = 1.0 + rng.uniform(-1.0, 1.0, size=(n, 2)) * bounds

    def update(self, true_poses: np.ndarray, rng: np.random.Generator, dt: float) -> None:
        """Integrate the motion from the previous true poses to `true_poses` (N, 3)."""
        current = np.ascontiguousarray(true_poses, dtype=np.float64)
        if current.shape != self._previous.shape:
            raise ValueError(f"expected poses of shape {self._previous.shape}, got {current.shape}")
        noise = rng.standard_normal(current.shape) if self._noisy else _NO_NOISE
        _integrate(
            self.estimate,
            self._previous,
            current,
            self._scale,
            self._alphas,
            noise,
            dt,
            self.velocity,
        )
