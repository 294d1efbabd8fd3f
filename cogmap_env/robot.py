"""Pioneer 2DX parameters (DESIGN.md section 2): body, drive limits and the sonar ring.

All lengths in metres, angles in radians, times in seconds. Poses are (x, y, theta) of the
rotation centre (midway between the wheels), x forward, y to the left.
"""

from __future__ import annotations

import numpy as np

#: Body length and width of the octagonal footprint (m).
BODY_LENGTH = 0.44
BODY_WIDTH = 0.38
#: The body centre lies this far behind the rotation centre (m).
BODY_CENTRE_OFFSET = -0.04
MASS = 23.0
MAX_SPEED = 0.5
MAX_TURN_RATE = np.deg2rad(100.0)
ACCELERATION = 0.3
DECELERATION = 0.6
TURN_ACCELERATION = 1.74
TRACK_WIDTH = 0.357
WHEEL_DIAMETER = 0.165
#: Control period: one env step (s).
CONTROL_PERIOD = 0.1

#: Stage's pioneer.inc octagon, unit-scaled, in body-centre coordinates.
_STAGE_OCTAGON = np.array(
    [
        [0.23, 0.05],
        [0.15, 0.15],
        [-0.15, 0.15],
        [-0.23, 0.05],
        [-0.23, -0.05],
        [-0.15, -0.15],
        [0.15, -0.15],
        [0.23, -0.05],
    ]
)


def footprint() -> np.ndarray:
    """Octagon footprint (8, 2) in the robot frame (rotation centre at the origin), metres."""
    scaled = _STAGE_OCTAGON * [BODY_LENGTH / 0.46, BODY_WIDTH / 0.30]
    return scaled + [BODY_CENTRE_OFFSET, 0.0]


FOOTPRINT = footprint()
#: Radius of the circle around the rotation centre that holds the footprint (m).
BODY_RADIUS = float(np.max(np.hypot(FOOTPRINT[:, 0], FOOTPRINT[:, 1])))

#: ARIA p2dx.p sonar ring: x, y (mm) from the rotation centre, heading (deg).
_ARIA_SONARS = np.array(
    [
        [69, 136, 90],
        [114, 119, 50],
        [148, 78, 30],
        [166, 27, 10],
        [166, -27, -10],
        [148, -78, -30],
        [114, -119, -50],
        [69, -136, -90],
        [-157, -136, -90],
        [-203, -119, -130],
        [-237, -78, -150],
        [-255, -27, -170],
        [-255, 27, 170],
        [-237, 78, 150],
        [-203, 119, 130],
        [-157, 136, 90],
    ],
    dtype=np.float64,
)
#: (16, 3) sonar poses in the robot frame: x, y (m), heading (rad), in ARIA order.
SONAR_POSES = np.column_stack(
    [_ARIA_SONARS[:, 0] / 1000.0, _ARIA_SONARS[:, 1] / 1000.0, np.deg2rad(_ARIA_SONARS[:, 2])]
)
N_SONARS = 16
SONAR_MIN_RANGE = 0.1
SONAR_MAX_RANGE = 5.0
SONAR_CONE = np.deg2rad(30.0)
