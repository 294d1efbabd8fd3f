"""The paper robot's state beside its cognitive map, grouped by concern
(`cogmap_env.agents.paper.PaperRobot`): the boundary follow under way, the escape from a
place where it is held, and what it keeps of its map. Positions are in the robot's odometry
frame (m); what teammates share is `cogmap_env.agents.map_sharing.Shared`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cogmap_env.agents.reactive import WallFollowing


@dataclass
class FollowState:
    """The boundary follow under way."""

    follower: WallFollowing | None = None
    path: list[np.ndarray] = field(default_factory=list)
    #: Side-pair echo points (m) of the boundary being followed.
    echoes: list[np.ndarray] = field(default_factory=list)
    #: Path length (m) at each path point, and the echoes recorded by then.
    arc: list[float] = field(default_factory=list)
    marks: list[int] = field(default_factory=list)
    length: float = 0.0
    #: Consecutive steps on a teammate's trail, and on a boundary already closed.
    shared_steps: int = 0
    retraced: int = 0
    #: Steps into the follow, and times it was taken up again after being held.
    steps: int = 0
    resumes: int = 0
    #: The path as an array, refreshed when a longer prefix is needed.
    path_array: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass
class EscapeState:
    """Getting away from where the robot is held."""

    #: Turn command (-1 right .. 1 left) of the escape's turn in place.
    turn: float = 1.0
    #: Whether the escape under way takes the follow up again.
    resume_follow: bool = False
    #: The robot's poses (x, y m, theta rad) since the state began, for the stuck test.
    history: list[tuple[float, float, float]] = field(default_factory=list)


@dataclass
class MapMemory:
    """What the robot keeps beside its cognitive map."""

    #: Steps spent in each visited cell (`PaperConfig.visit_cell` m).
    visits: dict[tuple[int, int], int] = field(default_factory=dict)
    #: Route targets given up on.
    failed_targets: list[np.ndarray] = field(default_factory=list)
    #: The closed loops' paths and boundaries (stacked), rebuilt when a loop ends.
    closed: tuple[np.ndarray, np.ndarray] | None = None
    #: Consecutive steps the map's points held the robot still; steps left relaxed.
    blocked: int = 0
    relaxed: int = 0
    #: The corner map whose lines `line_points` samples (K, 2).
    lines_of: object = None
    line_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
