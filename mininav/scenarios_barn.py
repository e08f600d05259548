"""BARN: a differential-drive robot through the Benchmark for Autonomous Robot Navigation's worlds.

BARN (Perille, Truong, Xiao and Stone, "Benchmarking Metric Ground Navigation", SSRR 2020) is 300
Gazebo worlds of static cylinders for a Clearpath Jackal.  :func:`mininav.scenarios.barn` reads one
world file and returns its task as a :class:`~mininav.scenarios.BarnScenario` (its fields come from
:func:`barn_task` here): start ``(-2.25, 3)`` heading ``pi/2``, goal
``(-2.25, 13)``, 100 s; a run succeeds when the robot comes within 1 m of the goal without its
disc touching a cylinder, and scores BARN's ``success * OT / clip(AT, 2 OT, 8 OT)``.

This is a *kinematic proxy*: the robot is a unicycle (or the extended unicycle) integrated
exactly, with no Gazebo physics (wheel slip, inertia, the motor controllers) and no laser (the
controller knows the cylinders).  Its numbers compare with BARN's Gazebo figures as a bound on
what the planning and control can do, not as the same experiment.
"""

from __future__ import annotations

import math
import os
import re
import time
from pathlib import Path as _FsPath
from typing import NamedTuple

import numpy as np

from ._validation import positive
from .errors import InfeasibleError, InvalidArgumentError
from .geometry import Circles, Obstacles, Path, plan_path, read_sdf_world
from .model.certificates import ExtendedUnicycleCertificate
from .model.systems import ControlAffineSystem, ExtendedUnicycle, Unicycle

__all__ = [
    "BarnScore",
    "barn_task",
    "barn_controller",
    "barn_score",
    "barn_metric",
    "barn_optimal_time",
    "barn_path",
    "BARN_START",
    "BARN_GOAL",
    "BARN_FOOTPRINT_RADIUS",
]

#: BARN's start (x, y, heading) and goal (x, y) in the world frame (its runner's INIT_POSITION, GOAL).
BARN_START = (-2.25, 3.0, math.pi / 2)
BARN_GOAL = (-2.25, 13.0)
#: The radius of the disc that covers the Jackal's 0.42 m x 0.33 m footprint [m].
BARN_FOOTPRINT_RADIUS = math.hypot(0.21, 0.165)
#: Within this distance of the goal a run has arrived [m]; the task's horizon [s]; the top speed [m/s].
_ARRIVAL, _HORIZON, _MAX_SPEED = 1.0, 100.0, 2.0
#: The clip of BARN's metric, in multiples of the optimal time.
_CLIP = (2.0, 8.0)
#: The obstacle grid's cells [m] and offsets: x = 0.15 col - 0.075 - 4.5, y = 0.15 row + 0.075 + 5.
_CELL, _X0, _Y0 = 0.15, -0.075 - 4.5, 0.075 + 5.0
#: The path's clearances tried in turn (from the robot's disc) until one is feasible [m].
_CLEARANCES = (0.25, 0.15, 0.1, 0.05, 0.025)
#: The recommended controller's knobs: governor gain, the nominal's lookahead [m], the hold [s].
#: c = 1e4, not the issue's hand-set 100: in BARN's narrow gaps d is tiny, and tau' = c (d - V)
#: (eq. 19) holds the reference below c d, so 2 m/s needs c >= 2 / d: world 255 took 67.3 s at
#: c = 100, 51.1 s at 300, 6.4 s at 1000; world 203 (d ~ 2e-3 in its passage) 16.0 s at 1000 and
#: 4.9 s at 1e4 (the whole sweep: mean metric 0.4893 -> 0.4903, no world 0.3 s slower).  Any c > 0 keeps
#: the tube, and the sampled design's governor checks each step at the next sample.
_GAIN, _LOOKAHEAD, _DT = 1e4, 0.6, 0.05


def _barn_extended_pair() -> ExtendedUnicycleCertificate:
    """The extended unicycle's pair: the velocity error weighted by ``mu = 0.1`` in ``W``, so that a
    thin tube lets the speed stray ``sqrt(10)`` times further from the kinematic law's; gain 10 and
    ``k = 3`` (the best of 19 pairs tried on worlds 1, 31, ..., 271; see the BARN tutorial)."""
    return ExtendedUnicycleCertificate(mu=0.1, gain=10.0, k=3.0)


#: The input bounds of each system: the unicycle (v [m/s], w [rad/s]), the extended one (a, q).
_BOUNDS = {"unicycle": ([-2.0, -4.0], [2.0, 4.0]), "extended_unicycle": ([-4.0, -8.0], [4.0, 8.0])}


class BarnScore(NamedTuple):
    """BARN's verdict on one run (:meth:`mininav.scenarios.BarnScenario.score`).

    Attributes
    ----------
    success : bool
        Arrived within the horizon and never collided.
    collided : bool
        At some row the robot's disc came closer to a cylinder than half the distance to the
        neighbouring rows (the motion between rows), by the exact distance to the cylinders.
    time : float
        The first row's time within 1 m of the goal [s], counted from t = 0; ``inf`` if none.
    metric : float
        ``success * OT / clip(time, 2 OT, 8 OT)`` (at most 0.5); NaN when the optimal time is unknown.
    optimal_time : float or None
        ``OT`` [s].
    clearance : float
        The least margin over the rows: exact distance to the cylinders, less the robot's radius,
        less half the distance to the neighbouring rows [m] (negative: collided).
    """

    success: bool
    collided: bool
    time: float
    metric: float
    optimal_time: float | None
    clearance: float

    @property
    def timed_out(self) -> bool:
        """Neither arrived nor collided (BARN's third outcome)."""
        return not self.success and not self.collided


def barn_metric(success: bool, time: float, optimal_time: float | None) -> float:
    """BARN's score of one run: ``success * OT / clip(time, 2 OT, 8 OT)``; NaN without ``OT``."""
    if optimal_time is None:
        return math.nan
    if not success:
        return 0.0
    lo, hi = _CLIP[0] * optimal_time, _CLIP[1] * optimal_time
    return optimal_time / min(max(time, lo), hi)


def barn_optimal_time(path_file) -> float:
    """BARN's optimal time from a ``path_N.npy``: the length of start -> cells -> goal over 2 m/s [s].

    The cells are ``(column, row)`` of the 0.15 m grid, mapped as BARN's runner maps them
    (``x = 0.15 col - 4.575``, ``y = 0.15 row + 5.075``).
    """
    cells = np.load(os.fspath(path_file), allow_pickle=False)
    if cells.ndim != 2 or cells.shape[1] != 2 or len(cells) == 0:
        raise InvalidArgumentError(
            f"{os.fspath(path_file)}: expected (k, 2) grid cells, got shape {cells.shape}"
        )
    xy = np.column_stack([cells[:, 0] * _CELL + _X0, cells[:, 1] * _CELL + _Y0])
    pts = np.vstack([BARN_START[:2], xy, BARN_GOAL])
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))) / _MAX_SPEED


def _path_file(world: _FsPath) -> _FsPath | None:
    m = re.fullmatch(r"world_(\d+)\.world", world.name)
    if m is None:
        return None
    f = world.parent / "path_files" / f"path_{m.group(1)}.npy"
    return f if f.is_file() else None


def barn_path(obstacles: Obstacles, robot_radius: float) -> Path:
    """The path the BARN controller follows: :func:`~mininav.plan_path` on the inflated cylinders.

    The clearance (from the robot's disc) is the first of 0.25, 0.15, 0.1, 0.05, 0.025 m that a
    path keeps.
    """
    grown = obstacles.inflate(robot_radius)
    last: InfeasibleError | None = None
    for clearance in _CLEARANCES:
        try:
            return plan_path(grown, BARN_START[:2], BARN_GOAL, clearance)
        except InfeasibleError as exc:
            last = exc
    raise InfeasibleError(
        f"no path keeps {_CLEARANCES[-1]:g} m from the cylinders inflated by robot_radius = "
        f"{robot_radius:g}: {last}"
    )


def barn_task(world, system: str = "unicycle", *, robot_radius: float = 0.27, optimal_time=None) -> dict:
    """The fields of BARN's task on one world file, for :func:`mininav.scenarios.barn`.

    Parameters
    ----------
    world : str or os.PathLike
        A BARN world (any Gazebo world of static cylinders, read by :func:`mininav.read_sdf_world`).
    system : {"unicycle", "extended_unicycle"}
        The kinematic unicycle (``x0 = [-2.25, 3, pi/2]``, ``|v| <= 2 m/s``, ``|w| <= 4 rad/s``) or
        the extended one (``x0 = [-2.25, 3, pi/2, 0, 0]``, ``|a| <= 4 m/s^2``, ``|q| <= 8 rad/s^2``,
        the certificate ``ExtendedUnicycleCertificate(mu=0.1, gain=10, k=3)``).
    robot_radius : float
        The robot's disc [m], at least 0.2671 (it must cover the 0.42 m x 0.33 m footprint).
    optimal_time : float, optional
        BARN's ``OT`` [s]; default: from ``path_files/path_N.npy`` beside the world, when it is
        there (:func:`barn_optimal_time`), else None (the metric is then NaN).

    Returns
    -------
    dict
        The keyword arguments of :class:`~mininav.scenarios.BarnScenario`; the path is planned
        here (:func:`barn_path`), and ``planning_time`` says how long that took [s].
    """
    if system not in _BOUNDS:
        raise InvalidArgumentError(f"system must be 'unicycle' or 'extended_unicycle', got {system!r}")
    radius = positive("robot_radius", robot_radius)
    if radius < BARN_FOOTPRINT_RADIUS:
        raise InvalidArgumentError(
            f"robot_radius must be at least {BARN_FOOTPRINT_RADIUS:.4f} m (the disc that covers the "
            f"Jackal's 0.42 m x 0.33 m footprint), got {radius:g}"
        )
    file = _FsPath(os.fspath(world))
    obstacles = read_sdf_world(file)
    if not isinstance(obstacles, Circles):
        raise InvalidArgumentError(f"world {os.fspath(file)!r}: a BARN world holds cylinders only")
    if optimal_time is None:
        pf = _path_file(file)
        ot = None if pf is None else barn_optimal_time(pf)
    else:
        ot = positive("optimal_time", optimal_time)
    t0 = time.perf_counter()
    path = barn_path(obstacles, radius)
    planning = time.perf_counter() - t0
    sys_: ControlAffineSystem
    if system == "unicycle":
        sys_, x0 = Unicycle(), np.array(BARN_START)
    else:
        sys_, x0 = ExtendedUnicycle(), np.array([*BARN_START, 0.0, 0.0])
    pair = None if system == "unicycle" else _barn_extended_pair()
    return dict(
        name=f"barn-{file.stem}-{system}",
        system=sys_,
        path=path,
        obstacles=obstacles,
        x0=x0,
        t_final=_HORIZON,
        goal=np.array(BARN_GOAL),
        robot_radius=radius,
        optimal_time=ot,
        world=os.fspath(file),
        bounds=_BOUNDS[system],
        planning_time=planning,
        certificate=pair,
    )


def barn_controller(scene, **kwargs):
    """The recommended controller for a BARN scene: the path nominal filtered by the closed form.

    A :class:`~mininav.PathFollowingController` on ``scene.path`` with the cylinders inflated by
    ``scene.robot_radius``, governor gain ``c = 1e4``, the nominal :class:`~mininav.PathNominal`
    (lookahead 0.6 m, saturated to the bounds) filtered by ``solver="closed-form"``, the bounds
    (unicycle: ``|v| <= 2 m/s``, ``|w| <= 4 rad/s``) and a 20 Hz hold, ``dt = 0.05`` s, on the
    scene's certificate (the extended unicycle's weighs its velocity error by ``mu = 0.1``).  Keyword
    arguments override (``nominal=`` and ``certificate=`` too).
    """
    defaults = dict(c=_GAIN, solver="closed-form", bounds=scene.bounds, dt=_DT)
    obstacles = scene.obstacles.inflate(scene.robot_radius)
    return scene.build_controller(obstacles, defaults, lookahead=_LOOKAHEAD, **kwargs)


def barn_score(scene, traj) -> BarnScore:
    """BARN's verdict on a run of ``scene`` (a :class:`~mininav.Trajectory`, or any ``.t`` and ``.z``).

    Every row is checked against the exact cylinders with the robot's disc, less half the
    distance to the neighbouring rows (so the motion between rows is covered when it is no
    longer than twice that).  The time is that of the first row within 1 m of the goal,
    counted from t = 0, and it must be within ``scene.t_final``.
    """
    t = np.asarray(traj.t, dtype=float).reshape(-1)
    if len(t) == 0:
        raise InvalidArgumentError("traj has no rows")
    z = getattr(traj, "z", None)
    z = np.asarray(traj.x if z is None else z, dtype=float).reshape(len(t), -1)[:, :2]
    step = np.linalg.norm(np.diff(z, axis=0), axis=1)
    half = 0.5 * np.maximum(np.r_[step, 0.0], np.r_[0.0, step])
    margin = np.asarray(scene.obstacles.distance(z), float).reshape(-1) - scene.robot_radius - half
    collided = bool(np.any(margin < 0.0))
    near = np.flatnonzero((np.linalg.norm(z - scene.goal, axis=1) <= _ARRIVAL) & (t <= scene.t_final))
    arrival = float(t[near[0]]) if len(near) else math.inf
    success = bool(len(near)) and not collided
    return BarnScore(
        success,
        collided,
        arrival,
        barn_metric(success, arrival, scene.optimal_time),
        scene.optimal_time,
        float(np.min(margin)),
    )
