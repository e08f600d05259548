"""The ORCA baseline (RVO2 through pyrvo): the antipodal swap, one robot, the judging and the checks."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

pytest.importorskip("pyrvo")

from mininav.baselines.orca import STALL_DISTANCE, OrcaResult, orca_swap  # noqa: E402
from mininav.errors import InvalidArgumentError  # noqa: E402

RADIUS, SPEED, DT = 0.2, 1.0, 0.1


def _circle(n: int, r: float) -> tuple[np.ndarray, np.ndarray]:
    """``n`` starts evenly on a circle of radius ``r`` and their antipodes."""
    a = 2.0 * math.pi * np.arange(n) / n
    starts = r * np.c_[np.cos(a), np.sin(a)]
    return starts, -starts


@pytest.fixture(scope="module")
def swap8():
    starts, goals = _circle(8, 5.0)
    return starts, goals, orca_swap(starts, goals, RADIUS, SPEED, DT, 30.0)


def test_swap_of_eight_arrives_without_contact(swap8):
    starts, goals, res = swap8
    assert isinstance(res, OrcaResult)
    n = len(starts)
    assert res.positions.shape == (len(res.t), n, 2)
    np.testing.assert_allclose(res.t, DT * np.arange(len(res.t)))
    assert res.t[-1] == pytest.approx(30.0)
    np.testing.assert_allclose(res.positions[0], starts, atol=1e-5)  # RVO2 holds float32
    assert res.arrived.all() and not res.deadlocked.any()
    # each robot crosses the circle (10 m) at 1 m/s at best: the makespan is at least that, less
    # the goal tolerance and one sample, and ORCA's detours take it below three times as long
    lower = np.linalg.norm(goals - starts, axis=1).max() / SPEED
    assert lower - 0.05 / SPEED - DT <= np.min(res.time_to_goal)
    assert lower - DT <= res.makespan <= 3.0 * lower
    assert res.makespan == pytest.approx(np.max(res.time_to_goal))
    assert res.contacts == 0 and res.min_gap >= 0.0


def test_arrival_times_agree_with_the_positions(swap8):
    _, goals, res = swap8
    dist = np.linalg.norm(res.positions - goals, axis=2)
    for i in range(len(goals)):
        k = int(np.flatnonzero(np.isclose(res.t, res.time_to_goal[i]))[0])
        assert (dist[k:, i] <= 0.05).all()  # within goal_tol from the arrival on
        assert k == 0 or dist[k - 1, i] > 0.05  # and not at the sample before


def test_min_gap_and_contacts_are_the_samples():
    """min_gap and contacts recomputed from the positions; a dense swap overlaps (ORCA's LP is
    infeasible at the centre), so the contact count is exercised, not only its zero."""
    starts, goals = _circle(32, 10.0)
    res = orca_swap(starts, goals, RADIUS, SPEED, DT, 40.0)
    p = res.positions
    i, j = np.triu_indices(p.shape[1], 1)
    gaps = np.linalg.norm(p[:, i] - p[:, j], axis=2) - 2.0 * RADIUS
    assert res.min_gap == pytest.approx(gaps.min(), abs=1e-12)
    assert res.contacts == int((gaps < 0.0).any(axis=0).sum())
    per_robot = np.full(p.shape[1], np.inf)  # each agent's least gap to any other
    np.minimum.at(per_robot, i, gaps.min(axis=0))
    np.minimum.at(per_robot, j, gaps.min(axis=0))
    np.testing.assert_allclose(res.robot_min_gap, per_robot, rtol=0, atol=1e-12)
    assert res.robot_min_gap.min() == pytest.approx(res.min_gap, abs=1e-12)
    assert res.contacts > 0 and res.min_gap < 0.0


def test_one_robot_takes_distance_over_speed():
    start, goal = np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])
    for speed in (1.0, 0.5):
        res = orca_swap(start, goal, RADIUS, speed, DT, 15.0)
        assert res.arrived.all() and not res.deadlocked.any()
        assert abs(res.time_to_goal[0] - 5.0 / speed) <= DT
        assert res.makespan == res.time_to_goal[0]
        assert res.min_gap == math.inf and res.contacts == 0
        # no faster than the speed bound
        step = np.linalg.norm(np.diff(res.positions[:, 0], axis=0), axis=1)
        assert step.max() <= speed * DT * (1.0 + 1e-5)


def test_short_horizon_leaves_robots_short_and_not_deadlocked():
    start, goal = np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]])
    res = orca_swap(start, goal, RADIUS, SPEED, DT, 3.0)
    assert not res.arrived.any() and np.isnan(res.time_to_goal).all() and np.isnan(res.makespan)
    assert not res.deadlocked.any()  # still moving at 1 m/s


def test_symmetric_swap_without_perturbation_deadlocks():
    """Perfect symmetry and no perturbation: the eight robots jam at the centre and stay there."""
    starts, goals = _circle(8, 5.0)
    res = orca_swap(starts, goals, RADIUS, SPEED, DT, 30.0, perturbation=0.0)
    assert not res.arrived.any() and res.deadlocked.all() and np.isnan(res.makespan)
    last = res.positions[-int(round(5.0 / DT)) - 1 :]
    assert (np.linalg.norm(last - last[0], axis=2) < STALL_DISTANCE).all()
    assert np.linalg.norm(res.positions[-1], axis=1).max() < 1.0  # at the centre, not at home


def test_per_agent_radius_and_speed():
    starts = np.array([[-3.0, 0.0], [3.0, 0.1]])
    goals = starts[::-1].copy()
    res = orca_swap(starts, goals, [0.3, 0.1], [1.0, 0.5], DT, 30.0)
    assert res.arrived.all() and res.contacts == 0
    assert res.time_to_goal[1] > res.time_to_goal[0]  # the slower robot arrives later
    speed = np.linalg.norm(np.diff(res.positions, axis=0), axis=2).max(axis=0) / DT
    assert speed[0] <= 1.0 * (1.0 + 1e-5) and speed[1] <= 0.5 * (1.0 + 1e-5)


def test_seed_makes_runs_reproducible():
    starts, goals = _circle(4, 2.0)
    a = orca_swap(starts, goals, RADIUS, SPEED, DT, 2.0, seed=3)
    b = orca_swap(starts, goals, RADIUS, SPEED, DT, 2.0, seed=3)
    np.testing.assert_array_equal(a.positions, b.positions)


GOOD = dict(starts=[[0.0, 0.0], [2.0, 0.0]], goals=[[2.0, 0.0], [0.0, 0.0]], radius=0.2, max_speed=1.0)


@pytest.mark.parametrize(
    ("name", "kwargs"),
    [
        ("starts", dict(starts=[0.0, 0.0])),
        ("starts", dict(starts=np.zeros((0, 2)), goals=np.zeros((0, 2)))),
        ("starts", dict(starts=[[0.0, np.nan], [2.0, 0.0]])),
        ("starts", dict(starts=[[0.0, 0.0], [0.3, 0.0]])),  # the discs overlap
        ("goals", dict(goals=[[1.0, 1.0]])),
        ("goals", dict(goals=[[1.0, 0.0], [1.1, 0.0]])),  # the discs overlap at the goals
        ("radius", dict(radius=0.0)),
        ("radius", dict(radius=[0.2, 0.2, 0.2])),
        ("radius", dict(radius="0.2")),
        ("radius", dict(radius=True)),
        ("max_speed", dict(max_speed=-1.0)),
        ("max_speed", dict(max_speed=[1.0, math.inf])),
        ("dt", dict(dt=0.0)),
        ("t_final", dict(t_final=-1.0)),
        ("t_final", dict(t_final=0.05)),  # shorter than one step
        ("goal_tol", dict(goal_tol=0.0)),
        ("time_horizon", dict(time_horizon=math.nan)),
        ("neighbor_dist", dict(neighbor_dist=-2.0)),
        ("max_neighbors", dict(max_neighbors=0)),
        ("max_neighbors", dict(max_neighbors=2.5)),
        ("max_neighbors", dict(max_neighbors=True)),
        ("stall_time", dict(stall_time=0.0)),
        ("perturbation", dict(perturbation=-0.1)),
        ("seed", dict(seed=1.5)),
        ("seed", dict(seed=-1)),
    ],
)
def test_invalid_arguments_name_themselves(name, kwargs):
    args = {**GOOD, "dt": DT, "t_final": 1.0, **kwargs}
    with pytest.raises(InvalidArgumentError, match=name):
        orca_swap(**args)


def test_missing_pyrvo_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrvo", None)  # import pyrvo now raises ImportError
    with pytest.raises(ImportError, match=r'pip install "mininav\[orca\]"'):
        orca_swap(**GOOD, dt=DT, t_final=1.0)
