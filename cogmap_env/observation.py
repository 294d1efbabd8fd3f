"""The layout of a robot's vector observation, ``Box(float32, (21,))``, for the env and agents.

Index names for ``obs[SONAR]`` etc. (README, "The environment"): the 16 sonar ranges (m, ARIA
order), the odometry pose estimate in the robot's own start frame (x, y m, theta rad) and the
odometry velocity (forward speed m/s, turn rate rad/s).
"""

from __future__ import annotations

from cogmap_env.robot import N_SONARS

#: Sonar ranges (m), ARIA order (0 left, 3/4 ahead, 7 right, 8-15 rear).
SONAR = slice(0, N_SONARS)
#: Odometry pose estimate (x, y m, theta rad) in the robot's start frame.
POSE = slice(N_SONARS, N_SONARS + 3)
#: Odometry heading estimate (rad), the pose's third entry.
HEADING = N_SONARS + 2
#: Odometry velocity: forward speed (m/s), turn rate (rad/s).
VELOCITY = slice(N_SONARS + 3, N_SONARS + 5)
SPEED = N_SONARS + 3
TURN_RATE = N_SONARS + 4
#: Length of the vector.
SIZE = N_SONARS + 5
