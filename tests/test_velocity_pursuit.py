"""Velocity pursuit (mininav.VelocityPursuit) for the double integrator, and the motion goal it meets."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.tools.bench.motion import (
    BOX,
    GOAL_TOL,
    PURSUIT_C,
    RATIO_GOAL,
    MotionScene,
    _run_baseline,
    _run_mininav,
    random_planned,
)

STRAIGHT = mn.Path(np.array([[0.0, 0.0], [10.0, 0.0]]))
DI = mn.DoubleIntegrator()


def test_the_speed_is_the_least_of_the_top_speed_the_braking_profile_and_the_approach():
    nu = mn.VelocityPursuit(DI, STRAIGHT, braking=2.0, lookahead=1.0, speed=3.0, gain=10.0)
    # 8 m left: sqrt(2 * 2 * 8) = 5.66 and 10 * 8 / 2 = 40, so the top speed 3 wins; at rest, u = 10 * 3
    np.testing.assert_allclose(nu(0.0, np.array([2.0, 0.0, 0.0, 0.0])), [30.0, 0.0])
    # 2 m left: sqrt(2 * 2 * 2) = 2.83 < 3; moving at 2.5 m/s along the path
    np.testing.assert_allclose(nu(0.0, np.array([8.0, 0.0, 2.5, 0.0])), [10.0 * (math.sqrt(8.0) - 2.5), 0.0])
    # 0.1 m left (the carrot is s*): 10 * 0.1 / 2 = 0.5 < sqrt(0.4); the velocity across is damped
    np.testing.assert_allclose(nu(0.0, np.array([9.9, 0.0, 0.0, 0.3])), [10.0 * 0.5, -3.0])
    # at s*, at rest: nothing to do; at s* and moving: brake
    np.testing.assert_allclose(nu(0.0, np.array([10.0, 0.0, 0.0, 0.0])), [0.0, 0.0])
    np.testing.assert_allclose(nu(0.0, np.array([10.0, 0.0, 1.0, 0.0])), [-10.0, 0.0])
    # off the path: toward the carrot 1 m ahead of the projection
    u = nu(0.0, np.array([3.0, 1.0, 0.0, 0.0]))
    np.testing.assert_allclose(u / np.linalg.norm(u), np.array([1.0, -1.0]) / math.sqrt(2.0))


def test_from_bounds_clips_to_the_box_and_brakes_at_a_fraction_of_it():
    nu = mn.VelocityPursuit.from_bounds(DI, STRAIGHT, ([-5.0, -4.0], [6.0, 5.0]))
    assert nu.braking == pytest.approx(0.7 * 4.0) and nu.speed == math.inf
    np.testing.assert_allclose(nu.bounds[0], [-5.0, -4.0])
    u = nu(0.0, np.array([0.0, 0.0, 0.0, 0.0]))  # far from the end: saturates along the path
    np.testing.assert_allclose(u, [6.0, 0.0])
    assert mn.VelocityPursuit.from_bounds(DI, STRAIGHT, (-5, 5), fraction=1.0).braking == 5.0


def test_rows_equal_single_states_in_three_dimensions():
    di3 = mn.DoubleIntegrator(3)
    path = mn.Path(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.5], [4.0, -1.0, 1.0]]))
    nu = mn.VelocityPursuit.from_bounds(di3, path, (-5, 5))
    X = np.random.default_rng(4).uniform(-2.0, 5.0, size=(40, 6))
    U = nu(0.0, X)
    assert U.shape == (40, 3) and np.all(np.abs(U) <= 5.0)
    np.testing.assert_allclose(U, np.array([nu(0.0, x) for x in X]), rtol=0, atol=1e-12)


def test_velocity_pursuit_refuses_bad_arguments():
    with pytest.raises(mn.InvalidArgumentError, match="system must be a mininav.DoubleIntegrator"):
        mn.VelocityPursuit(mn.Unicycle(), STRAIGHT, braking=1.0)
    with pytest.raises(mn.InvalidArgumentError, match="braking"):
        mn.VelocityPursuit(DI, STRAIGHT, braking=0.0)
    for bad in (-1.0, math.nan, True, "fast"):
        with pytest.raises(mn.InvalidArgumentError, match="speed"):
            mn.VelocityPursuit(DI, STRAIGHT, braking=1.0, speed=bad)
    with pytest.raises(mn.InvalidArgumentError, match="gain"):
        mn.VelocityPursuit(DI, STRAIGHT, braking=1.0, gain=math.nan)
    with pytest.raises(mn.InvalidArgumentError, match="lookahead"):
        mn.VelocityPursuit(DI, STRAIGHT, braking=1.0, lookahead=-1.0)
    for bad in (1.5, 0.0, True, math.nan):
        with pytest.raises(mn.InvalidArgumentError, match="fraction"):
            mn.VelocityPursuit.from_bounds(DI, STRAIGHT, (-5, 5), fraction=bad)
    with pytest.raises(mn.InvalidArgumentError, match="contain 0 strictly inside"):
        mn.VelocityPursuit.from_bounds(DI, STRAIGHT, ([0.0, -1.0], [1.0, 1.0]))
    with pytest.raises(mn.InvalidArgumentError, match=r"x must have shape \(4,\)"):
        mn.VelocityPursuit(DI, STRAIGHT, braking=1.0)(0.0, np.zeros(3))


def _filtered(nominal, path=STRAIGHT, t_final=10.0):
    far = mn.Circles([[5.0, -40.0]], [0.5])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.CertificateWarning)
        ctrl = mn.PathFollowingController(
            DI, path, far, solver="osqp", nominal=nominal, bounds=(-5.0, 5.0), dt=0.005, c=PURSUIT_C
        )
        traj = mn.simulate(ctrl, np.zeros(4), t_final, dt=0.005, sample_dt=0.005)
    assert traj.success, traj.message
    return traj


def test_filtered_it_brakes_to_the_end_and_settles_there_without_a_limit_cycle():
    """The square root alone circles s* at 5e-5 m, its input reversing at every sample; the linear
    approach in the last metres settles it.  (The cruise, 1.41 m/s, is the box-capped tube's.)"""
    nu = mn.VelocityPursuit.from_bounds(DI, STRAIGHT, (-5.0, 5.0))
    traj = _filtered(nu)
    err = np.linalg.norm(traj.z - STRAIGHT.endpoint, axis=1)
    assert traj.time_to_goal(GOAL_TOL) < 7.6
    assert np.max(traj.z[:, 0]) < STRAIGHT.endpoint[0] + GOAL_TOL  # no overshoot past the tolerance
    assert err[-1] < 1e-6 and np.linalg.norm(traj.x[-1, 2:]) < 1e-6
    tail = traj.u[traj.t >= traj.t[-1] - 1.0, 0]
    assert np.count_nonzero(np.diff(np.sign(tail)) != 0) <= 2
    assert np.all(np.abs(traj.u) <= 5.0 + 1e-9)


def test_on_the_scene_where_the_path_nominal_missed_it_beats_the_baseline_by_the_goal():
    """random-2 of ``mininav bench --motion``: the tuned PathNominal took 0.89 of the CLF-CBF-QP's
    time; velocity pursuit, with the system's default pair and nothing tuned, at most 0.8."""
    full = random_planned(2)
    scene = MotionScene(full.name, full.obstacles, full.path, full.x0, 8.0)
    base = _run_baseline(scene, BOX)
    pair = dict(certificate=DI.default_certificate(), c=PURSUIT_C)
    ours = _run_mininav(scene, "pursuit", pair)
    assert base["reached"] and ours["reached"]
    assert ours["t_goal"] <= RATIO_GOAL * base["t_goal"], (ours["t_goal"], base["t_goal"])
    assert ours["tube"] and ours["broken"] == [] and ours["min_clearance"] > 0.0
    assert ours["max_u"] <= BOX + 1e-9
