"""The ORCA baseline for multi-robot scenes: RVO2's Optimal Reciprocal Collision Avoidance.

ORCA (van den Berg, Guy, Lin and Manocha, "Reciprocal n-body collision avoidance", Robotics
Research, ISRR 2009, Springer STAR 70, 2011, pp. 3-19) is the field's standard comparison for
multi-robot crossing scenes, not mininav's method.  Each agent ``i`` is a holonomic single
integrator ``p_i' = v_i`` (a disc of radius ``r_i``), and at every step of length ``dt`` it picks

    v_i = argmin |v - v_i^pref|   subject to   |v| <= v_max,i   and   v in ORCA_i^tau,

where ``ORCA_i^tau`` is the intersection of one half-plane per neighbour ``j`` (the paper's
definition of ``ORCA^tau_{A|B}``: ``(v - (v_i + u/2)) . n >= 0``, ``u`` the smallest change of the
relative velocity that leaves the velocity obstacle truncated at the time horizon ``tau``, ``n``
its outward normal).  Each agent takes half of the avoidance (``u/2``).  When the linear program
is infeasible (a dense crowd) RVO2 picks the velocity of least largest penetration into the
half-planes instead (the paper's densely packed case, RVO2's ``linearProgram3``): then a contact
can happen.  Then ``p_i <- p_i + v_i dt``.

The solver is RVO2 (the authors' C++ library, version 2.0) through the PyPI bindings ``pyrvo``
(``pip install "mininav[orca]"``), which compute in single precision: positions are float32,
so a gap is known to about ``1e-7`` times the distance from the origin.

:func:`orca_swap` runs the antipodal swap and similar scenes: each agent drives to its own goal
with the preferred velocity of the RVO2 examples (toward the goal at full speed, capped so as not
to overshoot within one step, plus a small random perturbation that breaks perfect symmetry) and
the run is judged at the samples (arrival, deadlock, gaps).

ORCA is collision-free only while every agent's linear program is feasible.  In the swap of 32
agents of radius 0.2 m on a circle of 10 m (1 m/s, dt 0.1 s, no perturbation) the programs become
infeasible near the centre at t = 7.3 s, and discs overlap from t = 8.7 s (measured against RVO2's
ORCA lines):
:attr:`OrcaResult.contacts` counts such pairs, it does not assume there are none.
"""

from __future__ import annotations

import importlib
import math
import numbers
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.distance import pdist

from .._validation import as_matrix, per_entry, positive
from ..errors import ExtraNotInstalledError, InvalidArgumentError
from ..sim.batch_results import arrival_times

__all__ = ["OrcaResult", "orca_swap", "STALL_DISTANCE"]

#: A robot that stays within this distance [m] of where it was ``stall_time`` before the end, without
#: having arrived, is deadlocked (:attr:`OrcaResult.deadlocked`).
STALL_DISTANCE = 0.01


@dataclass(frozen=True)
class OrcaResult:
    """One run of :func:`orca_swap`, judged at its samples.

    Attributes
    ----------
    t : ndarray (K,)
        Sample times [s]: ``0, dt, 2 dt, ...`` up to ``t_final`` (the last whole step).
    positions : ndarray (K, N, 2)
        The agents' centres at the samples [m].
    arrived : ndarray (N,) of bool
        Within ``goal_tol`` of the goal at the last sample.
    time_to_goal : ndarray (N,)
        The arrival time [s]: the first sample from which the agent stays within ``goal_tol`` of
        its goal until the end; NaN for an agent that did not arrive.
    makespan : float
        The largest ``time_to_goal`` [s] when every agent arrived, else NaN.
    deadlocked : ndarray (N,) of bool
        Not arrived, and every sample of the last ``stall_time`` seconds lies within
        :data:`STALL_DISTANCE` of the agent's position at the start of that window.
    min_gap : float
        ``min |p_i - p_j| - (r_i + r_j)`` over the samples and the pairs [m] (``inf`` for one agent);
        negative when two discs overlap at a sample.
    contacts : int
        The number of pairs ``(i, j)`` whose gap was negative at some sample.
    robot_min_gap : ndarray (N,)
        Each agent's least gap to any other agent over the samples [m] (``inf`` for one agent).
    wall_time : float
        Wall-clock time [s] of building the RVO2 simulator and stepping it (not of the judging).
    """

    t: np.ndarray
    positions: np.ndarray
    arrived: np.ndarray
    time_to_goal: np.ndarray
    makespan: float
    deadlocked: np.ndarray
    min_gap: float
    contacts: int
    robot_min_gap: np.ndarray
    wall_time: float


def _pyrvo() -> Any:
    # importlib, not an import statement: pyrvo ships no type information (no py.typed, no stubs).
    try:
        return importlib.import_module("pyrvo")
    except ImportError as exc:
        raise ExtraNotInstalledError(
            f'the ORCA baseline needs pyrvo (the RVO2 bindings): pip install "mininav[orca]" ({exc})'
        ) from exc


def _check_apart(name: str, points: np.ndarray, radius: np.ndarray) -> None:
    """No two discs (``points``, ``radius``) overlap; the message names the first pair that does."""
    n = len(points)
    if n < 2:
        return
    i, j = np.triu_indices(n, 1)
    gap = pdist(points) - (radius[i] + radius[j])
    bad = np.flatnonzero(gap < 0.0)
    if bad.size:
        k = bad[0]
        raise InvalidArgumentError(
            f"{name} must keep the discs apart: agents {i[k]} and {j[k]} overlap by {-gap[k]:.6g} m "
            f"({bad.size} overlapping pair(s))"
        )


def _check_count(name: str, value: Any) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < 1:
        raise InvalidArgumentError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _pref_velocities(pos: np.ndarray, goals: np.ndarray, speed: np.ndarray, dt: float) -> np.ndarray:
    """Toward the goal at ``speed``, capped at ``(goal - p) / dt`` so as not to overshoot in one step."""
    delta = goals - pos
    dist = np.hypot(delta[:, 0], delta[:, 1])
    # scale = min(speed / dist, 1 / dt); an agent at its goal (dist 0) gets a zero velocity
    scale = np.full(len(pos), 1.0 / dt)
    far = dist * (1.0 / dt) > speed
    scale[far] = speed[far] / dist[far]
    return delta * scale[:, None]


def _gaps(positions: np.ndarray, radius: np.ndarray) -> tuple[float, int, np.ndarray]:
    """The least gap over the samples and pairs, the number of pairs that ever overlapped, and each
    agent's least gap to any other."""
    n = positions.shape[1]
    if n < 2:
        return math.inf, 0, np.full(n, np.inf)
    i, j = np.triu_indices(n, 1)
    rsum = radius[i] + radius[j]
    pair_least = np.full(rsum.shape, np.inf)
    for p in positions:
        pair_least = np.minimum(pair_least, pdist(p) - rsum)
    robot_least = np.full(n, np.inf)
    np.minimum.at(robot_least, i, pair_least)
    np.minimum.at(robot_least, j, pair_least)
    return float(pair_least.min()), int(np.count_nonzero(pair_least < 0.0)), robot_least


def orca_swap(
    starts,
    goals,
    radius,
    max_speed,
    dt: float,
    t_final: float,
    *,
    goal_tol: float = 0.05,
    time_horizon: float = 2.0,
    neighbor_dist: float | None = None,
    max_neighbors: int | None = None,
    stall_time: float = 5.0,
    perturbation: float = 0.01,
    seed: int | None = 0,
) -> OrcaResult:
    """Drive N disc robots from ``starts`` to ``goals`` with ORCA (RVO2) and judge the run.

    The agents are holonomic single integrators ``p' = v`` with ``|v| <= max_speed``, not
    mininav's systems: RVO2 sets each velocity directly (van den Berg et al. 2011, see the
    module's docstring).  At every step each agent's preferred velocity is toward its goal at
    ``max_speed``, capped at ``(goal - p) / dt`` so that it does not overshoot within the step
    (the practice of the RVO2 examples), plus the random ``perturbation``; an agent at its goal
    prefers to stand still (up to the perturbation), and is still pushed aside by the others'
    avoidance (each agent takes half of it).

    Parameters
    ----------
    starts, goals : array (N, 2)
        Initial centres and goals [m]; neither set may hold two overlapping discs.
    radius : float or array (N,)
        Disc radii [m], > 0.
    max_speed : float or array (N,)
        Speed bounds [m/s], > 0.
    dt : float
        ORCA's time step [s] (the velocity is held over it), > 0.
    t_final : float
        Horizon [s], >= ``dt``; the run takes ``floor(t_final / dt)`` steps.
    goal_tol : float
        Distance to the goal [m] within which an agent has arrived, > 0.
    time_horizon : float
        ORCA's ``tau`` [s]: collisions within ``tau`` are avoided (when the linear program is
        feasible), > 0.
    neighbor_dist : float or None
        Centre distance [m] within which another agent is a neighbour; None for
        ``max(r_i + r_j) + max(v_i + v_j) tau``, beyond which no collision within ``tau`` can occur.
    max_neighbors : int or None
        At most this many (the nearest) neighbours per agent; None for all of them (``N - 1``).
    stall_time : float
        Window [s] at the end of the run of :attr:`OrcaResult.deadlocked`, > 0 (the whole run when
        longer).
    perturbation : float
        Bound [m/s], >= 0, of a random velocity added to every preferred velocity at every step
        (uniform direction, magnitude uniform in ``[0, perturbation]``), as RVO2's Blocks example
        does "to avoid deadlocks due to perfect symmetry"; 0 for none.  A perfectly symmetric scene
        needs it: the swap of 8 agents of radius 0.2 m on a circle of 5 m at 1 m/s (dt 0.1 s) jams
        at the centre for good with 0 or the example's 1e-4, and arrives at 0.01 (19 seeds in 20
        within 30 s).
    seed : int or None
        Seed of the perturbation's generator (``numpy.random.default_rng``); None for fresh entropy.

    Returns
    -------
    OrcaResult

    Raises
    ------
    InvalidArgumentError
        An argument has the wrong shape or value (the message names it).
    ExtraNotInstalledError
        pyrvo is not installed (an ``ImportError``; ``pip install "mininav[orca]"``).
    """
    starts = as_matrix("starts", starts, (None, 2))
    n = starts.shape[0]
    if n == 0:
        raise InvalidArgumentError("starts must hold at least one agent, got shape (0, 2)")
    goals = as_matrix("goals", goals, (n, 2))
    radius = per_entry("radius", radius, n, "agent")
    max_speed = per_entry("max_speed", max_speed, n, "agent")
    dt = positive("dt", dt)
    t_final = positive("t_final", t_final)
    if t_final < dt:
        raise InvalidArgumentError(f"t_final must be >= dt ({dt!r} s), got {t_final!r}")
    goal_tol = positive("goal_tol", goal_tol)
    time_horizon = positive("time_horizon", time_horizon)
    stall_time = positive("stall_time", stall_time)
    if neighbor_dist is None:
        neighbor_dist = 2.0 * float(radius.max()) + 2.0 * float(max_speed.max()) * time_horizon
    else:
        neighbor_dist = positive("neighbor_dist", neighbor_dist)
    max_neighbors = max(n - 1, 1) if max_neighbors is None else _check_count("max_neighbors", max_neighbors)
    perturbation = positive("perturbation", perturbation, allow_zero=True)
    if seed is not None and (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral)):
        raise InvalidArgumentError(f"seed must be an integer or None, got {seed!r}")
    if seed is not None and seed < 0:
        raise InvalidArgumentError(f"seed must be >= 0, got {seed!r}")
    _check_apart("starts", starts, radius)
    _check_apart("goals", goals, radius)
    rvo = _pyrvo()

    steps = int(math.floor(t_final / dt * (1.0 + 1e-12)))
    t = dt * np.arange(steps + 1)
    positions = np.empty((steps + 1, n, 2))
    positions[0] = starts
    start = time.perf_counter()
    sim = rvo.RVOSimulator(
        dt, neighbor_dist, max_neighbors, time_horizon, time_horizon, float(radius[0]), float(max_speed[0])
    )
    for i in range(n):
        sim.add_agent(
            (float(starts[i, 0]), float(starts[i, 1])),
            neighbor_dist,
            max_neighbors,
            time_horizon,
            time_horizon,
            float(radius[i]),
            float(max_speed[i]),
        )
    # RVO2 stores the positions in float32: read them back, so that the samples are what it steps
    positions[0] = [sim.get_agent_position(i).to_tuple() for i in range(n)]
    rng = np.random.default_rng(seed)
    for k in range(steps):
        pref = _pref_velocities(positions[k], goals, max_speed, dt)
        if perturbation > 0.0:
            angle = rng.uniform(0.0, 2.0 * math.pi, n)
            pref += rng.uniform(0.0, perturbation, n)[:, None] * np.c_[np.cos(angle), np.sin(angle)]
        pref = pref.tolist()
        for i in range(n):
            sim.set_agent_pref_velocity(i, pref[i])
        sim.do_step()
        positions[k + 1] = [sim.get_agent_position(i).to_tuple() for i in range(n)]
    wall_time = time.perf_counter() - start

    dist = np.linalg.norm(positions - goals, axis=2)
    time_to_goal = arrival_times(t, dist.T, goal_tol)
    arrived = ~np.isnan(time_to_goal)
    makespan = float(time_to_goal.max()) if arrived.all() else math.nan
    first = max(0, steps - int(round(stall_time / dt)))
    spread = np.linalg.norm(positions[first:] - positions[first], axis=2).max(axis=0)
    deadlocked = ~arrived & (spread < STALL_DISTANCE)
    min_gap, contacts, robot_min_gap = _gaps(positions, radius)
    return OrcaResult(
        t=t,
        positions=positions,
        arrived=arrived,
        time_to_goal=time_to_goal,
        makespan=makespan,
        deadlocked=deadlocked,
        min_gap=min_gap,
        contacts=contacts,
        robot_min_gap=robot_min_gap,
        wall_time=wall_time,
    )
