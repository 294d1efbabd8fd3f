"""Seeded layouts of rectilinear worlds: plain data (bounds and rectangles) that
`World.generate` turns into Worlds (`cogmap_env.worlds.generators.generate` is its function
form).

Families (all lengths in metres, coordinates on a 0.1 m lattice, walls 0.2 m thick):

- ``rooms``: recursive division into rooms, the first split (and any split of a region
  longer than three rooms) being a corridor; every wall has a door >= 0.9 m wide and no
  later wall ever ends inside a door, so every room is reachable.
- ``obstacles``: a closed arena with scattered rectangular obstacles kept `gap` >= 0.9 m
  from each other and from the walls, so the free space stays connected.
- ``maze``: a spanning-tree maze over cells with corridors >= 1.0 m wide; a start hall of
  k x k cells is opened so that robots fit with clearance even in narrow mazes.

`World.generate(family, seed, **params)` builds one (cached per process); each world carries
four default starts (World.starts; n robots use the first n) chosen by
`cogmap_env.worlds.starts.find_starts`.
`load_world("generated:rooms", seed=3)` goes through the same function; seed None means 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cogmap_env.worlds.limits import WorldError

#: Lattice of every generated coordinate (m).
GRID = 0.1
WALL = 0.2
MIN_DOOR = 0.9
MIN_CORRIDOR = 1.0


def _snap(v: float) -> float:
    return round(round(v / GRID) * GRID, 6)


def _check_size(size: Any, minimum: float) -> tuple[float, float]:
    try:
        w, h = (float(v) for v in size)
    except (TypeError, ValueError):
        raise WorldError(f"size must be (width, height) in metres, got {size!r}") from None
    if not (math.isfinite(w) and math.isfinite(h)) or min(w, h) < minimum:
        raise WorldError(f"size must be at least {minimum} m each way, got {size!r}")
    return _snap(w), _snap(h)


def _check_unit(value: float, name: str) -> float:
    if not 0.0 <= float(value) <= 1.0:
        raise WorldError(f"{name} must lie in [0, 1], got {value}")
    return float(value)


@dataclass(frozen=True)
class Layout:
    """A generated world as plain data: `name`, `bounds` (xmin, ymin, xmax, ymax) and solid
    `rectangles` [x0, y0, x1, y1] (m); `seed` draws its starts; with `droppable`, the last
    rectangles are dropped one by one until the starts fit (a crowded obstacle arena)."""

    name: str
    bounds: tuple[float, float, float, float]
    rectangles: list[list[float]]
    seed: int
    droppable: bool = False


# ---------------------------------------------------------------------- rooms
def rooms(
    seed: int,
    size: tuple[float, float] = (20.0, 15.0),
    density: float = 0.5,
    door: float = 1.0,
    corridor: float = 1.6,
) -> Layout:
    """Rooms and corridors: rooms are split until no side exceeds 9 - 6 * density m.

    `door` (>= 0.9 m) is every door's width, `corridor` (>= 1.0 m) every corridor's.
    """
    w, h = _check_size(size, 5.0)
    density = _check_unit(density, "density")
    if door < MIN_DOOR:
        raise WorldError(f"door must be at least {MIN_DOOR} m, got {door}")
    if corridor < MIN_CORRIDOR:
        raise WorldError(f"corridor must be at least {MIN_CORRIDOR} m, got {corridor}")
    door, corridor = _snap(door), _snap(corridor)
    rng = np.random.default_rng([seed, 0])
    max_room, min_room, t = 9.0 - 6.0 * density, 2.0, WALL
    walls: list[list[float]] = []
    doors: list[tuple[float, float, float, float]] = []

    def blocks_door(rect: list[float]) -> bool:
        x0, y0, x1, y1 = rect[0] - 0.01, rect[1] - 0.01, rect[2] + 0.01, rect[3] + 0.01
        return any(x0 < d[2] and d[0] < x1 and y0 < d[3] and d[1] < y1 for d in doors)

    def add_wall(lo: float, hi: float, along: float, vertical: bool, n_doors: int) -> None:
        """Wall [along, along + t] across [lo, hi], with n_doors doors at random places."""
        slots = sorted(_snap(v) for v in rng.uniform(lo + 0.2, hi - door - 0.2, size=n_doors))
        kept: list[float] = []
        for s in slots:
            if not kept or s >= kept[-1] + door + 0.5:
                kept.append(s)
        edges = [lo] + [v for s in kept for v in (s, s + door)] + [hi]
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a > 1e-6:
                walls.append([along, a, along + t, b] if vertical else [a, along, b, along + t])
        for s in kept:
            gap = [along, s, along + t, s + door] if vertical else [s, along, s + door, along + t]
            doors.append(tuple(gap))

    def split(x0: float, y0: float, x1: float, y1: float, depth: int) -> None:
        vertical = (x1 - x0) > (y1 - y0) or ((x1 - x0) == (y1 - y0) and rng.random() < 0.5)
        lo, hi = (x0, x1) if vertical else (y0, y1)
        across = (y0, y1) if vertical else (x0, x1)
        length = hi - lo
        if length <= max_room:
            return
        wide = depth == 0 or length > 3 * max_room
        fits = length >= 2 * min_room + corridor + 2 * t
        gap = corridor + 2 * t if wide and fits else t
        if hi - min_room - gap < lo + min_room:
            return
        for _ in range(30):
            s = _snap(rng.uniform(lo + min_room, hi - min_room - gap))
            if s < lo + min_room - 1e-6 or s + gap > hi - min_room + 1e-6:
                continue
            ends = [s, across[0], s + gap, across[1]]
            if not blocks_door(ends if vertical else [ends[1], ends[0], ends[3], ends[2]]):
                break
        else:
            return
        n_doors = max(1, int((across[1] - across[0]) // 5.0)) if gap > t else 1
        add_wall(across[0], across[1], s, vertical, n_doors)
        if gap > t:
            add_wall(across[0], across[1], s + gap - t, vertical, n_doors)
        if vertical:
            split(x0, y0, s, y1, depth + 1)
            split(s + gap, y0, x1, y1, depth + 1)
        else:
            split(x0, y0, x1, s, depth + 1)
            split(x0, s + gap, x1, y1, depth + 1)

    split(0.0, 0.0, w, h, 0)
    return Layout(f"generated:rooms:{seed}", (0.0, 0.0, w, h), walls, seed)


# ---------------------------------------------------------------------- obstacles
def obstacles(
    seed: int,
    size: tuple[float, float] = (12.0, 10.0),
    density: float = 0.15,
    gap: float = 1.0,
    max_side: float = 2.0,
) -> Layout:
    """A closed arena with rectangular obstacles covering about `density` of its area.

    Obstacle sides are 0.3..`max_side` m; every obstacle keeps `gap` (>= 0.9 m) from the
    others and from the walls. Density in [0, 0.5]; dense arenas may fall short of it, and
    in a small crowded arena the last-placed obstacles are dropped until the start poses fit.
    """
    w, h = _check_size(size, 3.0)
    if not 0.0 <= density <= 0.5:
        raise WorldError(f"density must lie in [0, 0.5], got {density}")
    if gap < MIN_DOOR:
        raise WorldError(f"gap must be at least {MIN_DOOR} m, got {gap}")
    if max_side < 0.3:
        raise WorldError(f"max_side must be at least 0.3 m, got {max_side}")
    rng = np.random.default_rng([seed, 0])
    x0, y0, rw, rh, placeable = _obstacle_candidates(rng, w, h, gap, max_side)
    rects: list[list[float]] = []
    covered, target = 0.0, density * w * h
    # Greedy in draw order: a candidate is kept when it clears every kept one. The next kept
    # is the first candidate left; the later ones it blocks are struck off in one go.
    left = placeable.copy()
    start = 0
    while covered < target and left[start:].any():
        i = start + int(np.argmax(left[start:]))
        ax, ay, aw, ah = float(x0[i]), float(y0[i]), float(rw[i]), float(rh[i])
        rect = [ax, ay, _snap(ax + aw), _snap(ay + ah)]
        rects.append(rect)
        covered += aw * ah
        start = i + 1
        left[start:] &= ~(
            (x0[start:] - gap < rect[2])
            & (rect[0] < x0[start:] + rw[start:] + gap)
            & (y0[start:] - gap < rect[3])
            & (rect[1] < y0[start:] + rh[start:] + gap)
        )
    # a small crowded arena may leave no room for the starts: World thins it out
    return Layout(f"generated:obstacles:{seed}", (0.0, 0.0, w, h), rects, seed, droppable=True)


#: Candidate obstacles drawn per arena (the generator's tries).
OBSTACLE_TRIES = 4000


def _snap_array(v: np.ndarray) -> np.ndarray:
    """`_snap` of every value of `v` (m), bit for bit: each distinct lattice index is
    snapped by `_snap`'s own arithmetic."""
    k = np.round(v / GRID) + 0.0  # half to even, as Python's round; no -0.0
    lattice, inverse = np.unique(k, return_inverse=True)
    table = np.array([round(float(c) * GRID, 6) for c in lattice])
    return table[inverse.reshape(v.shape)]


def _obstacle_candidates(
    rng: np.random.Generator, w: float, h: float, gap: float, max_side: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The `OBSTACLE_TRIES` candidate obstacles x0, y0, width, height (m) and whether each
    fits inside the arena, from the random numbers a one-by-one draw would use.

    Try t draws its sides ``uniform(0.3, max_side, 2)`` and, when they fit in the arena,
    its corner ``uniform(gap, w - gap - rw)``, ``uniform(gap, h - gap - rh)``: 2 or 4
    doubles. Generator.uniform is ``low + (high - low) * random()``, so the same doubles
    drawn at once give the same values.
    """
    u = rng.random(4 * OBSTACLE_TRIES)
    sides = _snap_array(0.3 + (max_side - 0.3) * u)  # the sides of a try starting at each u
    fits = (w - 2 * gap > sides[:-1]) & (h - 2 * gap > sides[1:])
    step = np.where(fits, 4, 2).tolist()
    first = np.zeros(OBSTACLE_TRIES, dtype=np.int64)  # where each try's doubles begin
    pos = 0
    for t in range(OBSTACLE_TRIES):
        first[t] = pos
        pos += step[pos]
    rw, rh, ok = sides[first], sides[first + 1], fits[first]
    # (a try whose sides do not fit draws no corner: its values below are never used)
    x0 = _snap_array(gap + ((w - gap - rw) - gap) * u[first + 2])
    y0 = _snap_array(gap + ((h - gap - rh) - gap) * u[first + 3])
    inside = (
        (np.minimum(x0, y0) >= gap - 1e-6)
        & (x0 + rw <= w - gap + 1e-6)
        & (y0 + rh <= h - gap + 1e-6)
    )
    return x0, y0, rw, rh, ok & inside


# ---------------------------------------------------------------------- maze
def maze(
    seed: int,
    size: tuple[float, float] = (16.0, 12.0),
    density: float = 1.0,
    corridor: float = 1.4,
) -> Layout:
    """A maze of corridors `corridor` (>= 1.0 m) wide on a cell grid.

    `density` is the fraction of the walls off the spanning tree that are kept (1: a
    perfect maze, one path between any two cells; lower: loops and open areas).
    """
    w, h = _check_size(size, 3.0)
    density = _check_unit(density, "density")
    if corridor < MIN_CORRIDOR:
        raise WorldError(f"corridor must be at least {MIN_CORRIDOR} m, got {corridor}")
    rng = np.random.default_rng([seed, 0])
    t = WALL
    cell = corridor + t + GRID
    nx, ny = int(w // cell), int(h // cell)
    if nx < 2 or ny < 2:
        raise WorldError(f"size {size} holds fewer than 2 x 2 maze cells of {cell:.1f} m")
    xs = [_snap(v) for v in np.linspace(0.0, w, nx + 1)]
    ys = [_snap(v) for v in np.linspace(0.0, h, ny + 1)]
    # open[(a, b)]: passage between neighbouring cells a, b = (i, j); spanning tree by DFS.
    passages: set[tuple[tuple[int, int], tuple[int, int]]] = set()
    seen = {(0, 0)}
    stack = [(0, 0)]
    while stack:
        i, j = stack[-1]
        nbrs = [
            (i + di, j + dj)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < nx and 0 <= j + dj < ny and (i + di, j + dj) not in seen
        ]
        if not nbrs:
            stack.pop()
            continue
        nxt = nbrs[int(rng.integers(len(nbrs)))]
        passages.add(tuple(sorted([(i, j), nxt])))
        seen.add(nxt)
        stack.append(nxt)
    hall = min(nx, ny, math.ceil((2.6 + t) / min(xs[1] - xs[0], ys[1] - ys[0])))
    hi0, hj0 = int(rng.integers(nx - hall + 1)), int(rng.integers(ny - hall + 1))

    def in_hall(c: tuple[int, int]) -> bool:
        return hi0 <= c[0] < hi0 + hall and hj0 <= c[1] < hj0 + hall

    def wall_kept(a: tuple[int, int], b: tuple[int, int]) -> bool:
        if (a, b) in passages or (in_hall(a) and in_hall(b)):
            return False
        return bool(rng.random() < density)

    rects: list[list[float]] = []
    for i in range(1, nx):  # vertical walls on x = xs[i], merged along y
        run = None
        for j in range(ny + 1):
            kept = j < ny and wall_kept((i - 1, j), (i, j))
            if kept and run is None:
                run = j
            if not kept and run is not None:
                rects.append([xs[i] - t / 2, ys[run] - t / 2, xs[i] + t / 2, ys[j] + t / 2])
                run = None
    for j in range(1, ny):  # horizontal walls on y = ys[j], merged along x
        run = None
        for i in range(nx + 1):
            kept = i < nx and wall_kept((i, j - 1), (i, j))
            if kept and run is None:
                run = i
            if not kept and run is not None:
                rects.append([xs[run] - t / 2, ys[j] - t / 2, xs[i] + t / 2, ys[j] + t / 2])
                run = None
    clipped = [[max(r[0], 0.0), max(r[1], 0.0), min(r[2], w), min(r[3], h)] for r in rects]
    return Layout(f"generated:maze:{seed}", (0.0, 0.0, w, h), clipped, seed)


FAMILIES: dict[str, Callable[..., Layout]] = {"rooms": rooms, "obstacles": obstacles, "maze": maze}


def params_key(params: dict[str, Any]) -> tuple:
    """A family's keyword parameters as a hashable, order-free key (lists become tuples)."""
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in params.items()))
