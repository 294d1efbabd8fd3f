"""Map sharing between the paper agent's robots (beyond the paper: its robots map alone).

Robots whose map frames are linked (a transform from each robot's odometry frame into one
team frame) tell each other where they have been, so that none re-explores what another
already mapped: every robot receives the others' trails, visited cells and followed obstacle
boundaries, mapped into its own frame (`Shared`). The paper agent counts shared trail points
as visited partitions when it plans and shared cells as visited when it picks a heading; it
does not start (and ends) following a boundary where a teammate's trail runs, and treats
shared obstacle boundaries as known.

Frames are linked either by the topological merge of the robots' cognitive maps
(`mode="merge"`: `cogmap_env.merging.merge_all` with the cognitive maps' calibrated
thresholds, image correlation finding transforms that two small corner graphs cannot and
symmetric twins refused as ambiguous; tried every `merge_every` steps until
every robot is linked, a group is adopted when two successive attempts agree on it) or by
the start poses that the env shares (`mode="start_poses"`: the env option
``share_start_poses=True``, infos ``start_pose``). Linked robots exchange every `every`
steps and when two of them meet: come within `meet_range` (m, the sonar range) of each
other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cogmap_env.merging import merge_all
from cogmap_env.merging.geometry import Transform, apply, compose, invert

MODES = ("off", "merge", "start_poses")


@dataclass
class Shared:
    """What one robot knows from the others, in its own odometry frame (m)."""

    trail: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    cells: set[tuple[int, int]] = field(default_factory=set)
    boundaries: list[np.ndarray] = field(default_factory=list)


class MapSharing:
    """Links the robots' frames and exchanges what they mapped (see the module docstring).

    Args:
        mode: "off", "merge" or "start_poses".
        every: steps between exchanges.
        merge_every: steps between merge attempts (mode "merge"; one costs ~0.1-0.5 s).
        meet_range: linked robots closer than this (m) exchange at once.
        cell: side (m) of the paper agent's visited cells.
    """

    #: `merge_all` options used by mode "merge" (none: the cognitive maps' calibrated
    #: thresholds, `merging.merge.COGNITIVE_MAP_OPTIONS`, image search at every quarter
    #: turn, refusal of merges a symmetric twin explains nearly as well).
    MERGE_OPTIONS: dict[str, Any] = {}
    #: Two attempts agree when their transforms differ by less than this (m, rad).
    AGREE = (0.3, math.radians(5.0))

    def __init__(
        self,
        mode: str = "off",
        every: int = 200,
        merge_every: int = 500,
        meet_range: float = 5.0,
        cell: float = 0.5,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"share_maps must be one of {MODES}, got {mode!r}")
        if every < 1 or merge_every < 1:
            raise ValueError(f"share_every, merge_every must be >= 1: got {every}, {merge_every}")
        self.mode, self.every, self.merge_every = mode, int(every), int(merge_every)
        self.meet_range, self.cell = meet_range, cell
        self.reset()

    def reset(self) -> None:
        """Forget the links and exchanges (a new episode)."""
        self.steps = 0
        #: agent -> transform (x, y, theta) from its odometry frame into the team frame.
        self.transforms: dict[str, Transform] = {}
        #: (step, agents linked) each time the linked set grew; (step, agents) per exchange.
        self.links: list[tuple[int, list[str]]] = []
        self.exchanges: list[tuple[int, list[str]]] = []
        self._met: set[tuple[str, str]] = set()  # linked pairs within meet_range last step
        self._candidate: dict[str, Transform] = {}  # the last merge attempt's group

    def update(self, robots: dict[str, Any], infos: dict[str, dict] | None) -> None:
        """One step: link frames when due, then exchange between linked robots when due
        or when two of them meet. `robots` maps agents to `PaperRobot`s."""
        if self.mode == "off" or len(robots) < 2:
            return
        self.steps += 1
        periodic = self.steps % self.every == 0
        if self.mode == "start_poses":
            self._link_start_poses(robots, infos or {})
        elif self.steps % self.merge_every == 0 and len(self.transforms) < len(robots):
            self._link_by_merging(robots)
        linked = [a for a in robots if a in self.transforms]
        if len(linked) >= 2 and (periodic or self._meeting(robots, linked)):
            self._exchange(robots, linked)

    def _link_start_poses(self, robots: dict[str, Any], infos: dict[str, dict]) -> None:
        for agent in robots:
            if agent in self.transforms:
                continue
            pose = infos.get(agent, {}).get("start_pose")
            if pose is None:
                raise ValueError(
                    "share_maps='start_poses' needs the start poses the env shares: create "
                    "the env with share_start_poses=True"
                )
            self.transforms[agent] = tuple(float(v) for v in pose)
        if len(self.transforms) == len(robots) and not self.links:
            self.links.append((self.steps, sorted(self.transforms)))

    def _link_by_merging(self, robots: dict[str, Any]) -> None:
        """Adopt the largest merged group once two successive attempts agree on it (a
        repetitive world can make one attempt accept a wrong transform)."""
        agents = list(robots)
        result = merge_all([robots[a].cmap for a in agents], **self.MERGE_OPTIONS)
        group = result.groups[0] if result.groups else []
        candidate = {agents[i]: tuple(result.transforms[i]) for i in group}
        previous, self._candidate = self._candidate, candidate
        if len(group) < 2 or len(group) <= len(self.transforms):
            return
        if set(previous) != set(candidate) or not all(
            _close(previous[a], candidate[a], self.AGREE) for a in candidate
        ):
            return
        self.transforms = candidate
        self.links.append((self.steps, sorted(self.transforms)))

    def _meeting(self, robots: dict[str, Any], linked: list[str]) -> bool:
        """Whether two linked robots have just come within `meet_range` of each other."""
        team = {a: apply(self.transforms[a], robots[a].pose[None, :2])[0] for a in linked}
        near = {
            (a, b)
            for i, a in enumerate(linked)
            for b in linked[i + 1 :]
            if math.dist(team[a], team[b]) < self.meet_range
        }
        met, self._met = near - self._met, near
        return bool(met)

    def _exchange(self, robots: dict[str, Any], linked: list[str]) -> None:
        for a in linked:
            to_a = invert(self.transforms[a])
            trails, cells, boundaries = [np.zeros((0, 2))], set(), []
            for b in linked:
                if b == a:
                    continue
                b_to_a = compose(to_a, self.transforms[b])
                trails.append(apply(b_to_a, robots[b].cmap.trail))
                centres = (np.array(list(robots[b].memory.visits), dtype=float) + 0.5) * self.cell
                for x, y in apply(b_to_a, centres) if len(centres) else ():
                    cells.add((int(x // self.cell), int(y // self.cell)))
                for loop in robots[b].loops:
                    if loop.around_obstacle and len(loop.boundary):
                        boundaries.append(apply(b_to_a, loop.boundary))
            robots[a].shared = Shared(np.vstack(trails), cells, boundaries)
        self.exchanges.append((self.steps, list(linked)))


def _close(a: Transform, b: Transform, tolerance: tuple[float, float]) -> bool:
    """Whether transforms a and b differ by less than `tolerance` (m, rad)."""
    turn = abs(math.remainder(a[2] - b[2], math.tau))
    return math.hypot(a[0] - b[0], a[1] - b[1]) < tolerance[0] and turn < tolerance[1]
