"""Maps that the project makes itself: an office floor plan, a polygon warehouse, a laser scan.

They exercise every obstacle set on scenes like real ones, with no download:

* :func:`office` - a floor plan as ROS occupancy values (walls, doors, desks,
  unexplored closets and an unknown band outside), and :func:`write_office`,
  which writes it as a map_server YAML + PGM so that the loader reads files;
* :func:`warehouse` - rows of shelves and a few pallets as :class:`Polygons`;
* :func:`laser_scan` - a simulated 2-D laser scan of any obstacle set (sphere
  tracing on its distance), as the points of a :class:`PointCloud`.

Each returns a :class:`World`: the obstacles, a start and a goal.
"""

from __future__ import annotations

import math
import os
from pathlib import Path as _FsPath
from typing import NamedTuple

import numpy as np

from .._validation import positive
from ..errors import InvalidArgumentError
from .grid import OccupancyGrid
from .obstacles import Obstacles
from .points import PointCloud
from .polygons import Polygons

__all__ = ["World", "office", "office_cells", "write_office", "warehouse", "laser_scan", "scan_world"]


class World(NamedTuple):
    """A generated map with a default task.

    Attributes
    ----------
    obstacles : Obstacles
    start, goal : ndarray (2,)
    name : str
    """

    obstacles: Obstacles
    start: np.ndarray
    goal: np.ndarray
    name: str


def office_cells(width: float = 14.0, height: float = 9.0, resolution: float = 0.05, seed: int = 0):
    """The office floor plan as ROS values (0 free, 100 occupied, -1 unknown), row 0 at the bottom.

    Rooms of about 4 m line horizontal corridors (1.6 m wide) every 4.5 m,
    joined by a corridor at each end; each room has a 1 m door, desks and,
    now and then, an unexplored closet (unknown).  A 0.5 m band of unknown
    surrounds the building, as a mapping run leaves it.

    Returns
    -------
    (cells, start, goal)
        ``cells`` of shape ``(rows, cols)``; ``start`` in the bottom-left
        room, ``goal`` in the top-right one, in metres from the map's origin (0, 0).
    """
    res = positive("resolution", resolution)
    if width < 8 or height < 8:
        raise InvalidArgumentError(f"the office needs width, height >= 8 m, got {width:g} x {height:g}")
    rng = np.random.default_rng(seed)
    band, wall = 0.5, 0.15
    cols, rows = int(round((width + 2 * band) / res)), int(round((height + 2 * band) / res))
    cells = np.full((rows, cols), -1, dtype=np.int16)

    def box(x0, y0, x1, y1, value):
        j0, j1 = int(round((x0 + band) / res)), int(round((x1 + band) / res))
        i0, i1 = int(round((y0 + band) / res)), int(round((y1 + band) / res))
        cells[max(i0, 0) : max(i1, 0), max(j0, 0) : max(j1, 0)] = value

    box(0, 0, width, height, 100)
    box(wall, wall, width - wall, height - wall, 0)
    side = 1.6  # the end corridors
    corridor, period = 1.6, 4.5
    ys = np.arange(period - corridor, height - 2.0, period)  # bottom edge of each corridor
    # room rows: between corridors; walls along their sides, with doors
    bounds = [wall] + [v for y in ys for v in (y, y + corridor)] + [height - wall]
    for k in range(0, len(bounds), 2):
        y0, y1 = bounds[k], bounds[k + 1]
        if k > 0:
            box(side, y0 - wall, width - side, y0, 100)  # wall above a corridor
        if k + 1 < len(bounds) - 1:
            box(side, y1, width - side, y1 + wall, 100)  # wall below a corridor
        box(side - wall, y0, side, y1, 100)
        box(width - side, y0, width - side + wall, y1, 100)
        n_rooms = max(1, int((width - 2 * side) // 4.0))
        xs = np.linspace(side, width - side, n_rooms + 1)
        for r in range(n_rooms):
            xa, xb = xs[r], xs[r + 1]
            if r > 0:
                box(xa - wall / 2, y0, xa + wall / 2, y1, 100)
            doors = []
            if k > 0:
                doors.append(y0 - wall)
            if k + 1 < len(bounds) - 1:
                doors.append(y1)
            for yd in doors:  # a 1 m door in the corridor wall
                xd = xa + 0.6 + rng.uniform(0, max(0.0, xb - xa - 2.2))
                box(xd, yd, xd + 1.0, yd + wall, 0)
            # a desk against the back of the room, and now and then an unexplored closet
            dx = xa + 0.5 + rng.uniform(0, max(0.0, xb - xa - 2.6))
            back = y0 + 0.25 if k == 0 else (y1 - 0.95 if k + 1 == len(bounds) - 1 else y0 + 0.25)
            box(dx, back, dx + 1.4, back + 0.7, 100)
            if rng.uniform() < 0.35:
                cx = xb - 0.9
                cy = y1 - 0.9 if back < (y0 + y1) / 2 else y0 + 0.15
                box(cx, cy, cx + 0.75, cy + 0.75, -1)
    # the left and right corridors open into every room row
    for x0 in (wall, width - side + wall):
        box(x0, wall, x0 + side - 2 * wall, height - wall, 0)
    for k in range(0, len(bounds), 2):
        y0, y1 = bounds[k], bounds[k + 1]
        mid = 0.5 * (y0 + y1)
        box(side - wall, mid - 0.5, side, mid + 0.5, 0)
        box(width - side, mid - 0.5, width - side + wall, mid + 0.5, 0)
    start = np.array([band + side + 1.0, band + wall + 1.2])
    goal = np.array([band + width - side - 1.0, band + height - wall - 1.2])
    for z in (start, goal):  # keep the task's ends clear
        box(z[0] - band - 0.6, z[1] - band - 0.6, z[0] - band + 0.6, z[1] - band + 0.6, 0)
    return cells, start, goal


def write_office(directory, name: str = "office", **kwargs) -> _FsPath:
    """Write :func:`office_cells` as ``NAME.yaml`` + ``NAME.pgm`` in ``directory``; returns the YAML."""
    from .maps import write_ros

    cells, _, _ = office_cells(**kwargs)
    os.makedirs(directory, exist_ok=True)
    res = kwargs.get("resolution", 0.05)
    return write_ros(_FsPath(directory) / f"{name}.yaml", cells, res, (0.0, 0.0))


def office(unknown: str = "occupied", **kwargs) -> World:
    """The office floor plan as an :class:`OccupancyGrid` (unknown cells follow ``unknown``)."""
    cells, start, goal = office_cells(**kwargs)
    occ = (cells == 100) | ((cells == -1) if unknown == "occupied" else False)
    grid = OccupancyGrid(occ, kwargs.get("resolution", 0.05), (0.0, 0.0), outside=unknown)
    grid.unknown = cells == -1  # as from_ros records it: messages say "in unknown cells"
    grid.unknown.setflags(write=False)
    grid.unknown_cells = int(np.count_nonzero(grid.unknown))
    return World(grid, start, goal, "office")


def warehouse(aisles: int = 4, shelves: int = 5, seed: int = 0) -> World:
    """Rows of shelves (rectangles) and a few rotated pallets, as :class:`Polygons`.

    Shelves are 2.4 m x 0.9 m with 0.6 m gaps in a row, and 2.2 m aisles
    between rows; the start is at the bottom-left, the goal at the top-right.
    """
    rng = np.random.default_rng(seed)
    polys = []
    L, W, gap, aisle = 2.4, 0.9, 0.6, 2.2
    for a in range(aisles):
        y = 1.5 + a * (W + aisle)
        for s in range(shelves):
            x = 1.5 + s * (L + gap)
            polys.append([[x, y], [x + L, y], [x + L, y + W], [x, y + W]])
    for _ in range(3 * aisles):  # pallets in the aisles, turned at random
        a = int(rng.integers(0, max(1, aisles - 1)))
        cx = 1.5 + rng.uniform(0.5, shelves * (L + gap) - 1.0)
        cy = 1.5 + a * (W + aisle) + W + aisle / 2 + rng.uniform(-0.2, 0.2)
        th = rng.uniform(0, math.pi)
        co, si = math.cos(th), math.sin(th)
        half = np.array([[-0.4, -0.3], [0.4, -0.3], [0.4, 0.3], [-0.4, 0.3]])
        polys.append((half @ np.array([[co, si], [-si, co]])) + [cx, cy])
    width = 1.5 + shelves * (L + gap) + 0.9
    height = 1.5 + aisles * (W + aisle)
    t = 0.2  # the outer walls
    for x0, y0, x1, y1 in (
        (-t, -t, width + t, 0),
        (-t, height, width + t, height + t),
        (-t, 0, 0, height),
        (width, 0, width + t, height),
    ):
        polys.append([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    start, goal = np.array([0.7, 0.7]), np.array([width - 0.7, height - 0.7])
    return World(Polygons(polys), start, goal, "warehouse")


def laser_scan(
    obstacles: Obstacles,
    pose,
    *,
    beams: int = 720,
    max_range: float = 12.0,
    noise: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """The returns of a planar laser scan of ``obstacles`` from ``pose = (x, y, heading)``.

    Each beam marches along its ray by the set's own distance (sphere
    tracing) until it is within 1 mm of a surface; beams that reach
    ``max_range`` return nothing.  ``noise`` adds Gaussian range noise [m].

    Returns
    -------
    ndarray (k, 2)
        The hit points, in the world frame.
    """
    x, y, th = (float(v) for v in pose)
    ang = th + np.linspace(-math.pi, math.pi, int(beams), endpoint=False)
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    r = np.zeros(len(ang))
    alive = np.ones(len(ang), dtype=bool)
    for _ in range(400):
        pts = np.array([x, y]) + r[alive, None] * dirs[alive]
        d = np.asarray(obstacles.distance(pts), dtype=float)
        step = np.maximum(d, 0.0)
        idx = np.flatnonzero(alive)
        r[idx] += step
        done = d < 1e-3
        alive[idx[done | (r[idx] > max_range)]] = False
        if not np.any(alive):
            break
    hit = r <= max_range
    rr = r[hit] + (np.random.default_rng(seed).normal(0.0, noise, int(hit.sum())) if noise > 0 else 0.0)
    return np.array([x, y]) + rr[:, None] * dirs[hit]


def scan_world(
    radius: float = 0.05, beams: int = 1440, aisles: int = 4, shelves: int = 5, seed: int = 0
) -> World:
    """The warehouse as a laser sees it: scans along every aisle, as a :class:`PointCloud`.

    The robot scans from four places along each aisle and along the
    corridors at the bottom and the top, so that every shelf is seen from
    all sides (with ``beams`` per scan the returns on a surface 8 m away are
    about ``8 * 2 pi / beams`` apart; the planner's clearance must exceed
    half that gap plus ``radius``).
    """
    w = warehouse(aisles=aisles, shelves=shelves, seed=seed)
    box = w.obstacles.extent()
    assert box is not None  # the warehouse is bounded
    lo, hi = box
    width, height = hi[0] - 0.2, hi[1] - 0.2
    ys = [0.75] + [1.5 + a * 3.1 + 0.9 + 1.1 for a in range(aisles)]
    ys[-1] = min(ys[-1], height - 0.5)
    xs = np.linspace(0.8, width - 0.8, 4)
    poses = [(x, y) for y in ys for x in xs]
    poses = [p for p in poses if w.obstacles.distance(np.array(p)) > 0.3]
    scans = [
        laser_scan(w.obstacles, (*p, 0.0), beams=beams, noise=0.005, seed=seed + k)
        for k, p in enumerate(poses)
    ]
    return World(PointCloud(np.vstack(scans), radius), w.start, w.goal, "laser scan of the warehouse")
