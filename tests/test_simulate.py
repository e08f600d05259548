"""simulate(): continuous-time closed loop, its samples, and the chattering guard."""

import numpy as np
import pytest

import mininav as mn


@pytest.fixture(scope="module")
def scene():
    return mn.scenarios.paper("double_integrator")


def test_samples_and_shapes(scene):
    ctrl = scene.controller(solver=None)
    tr = mn.simulate(ctrl, scene.x0, 2.0, sample_dt=0.05)
    assert tr.t.shape == (41,) and tr.x.shape == (41, 4) and tr.u.shape == (41, 2)
    np.testing.assert_allclose(tr.z, tr.x[:, :2])
    np.testing.assert_allclose(tr.clearance, scene.obstacles.distance(tr.z))
    # the recorded input is the controller's at the sample
    u, _, _ = ctrl.step(tr.t[7], tr.x[7], tr.tau[7])
    np.testing.assert_allclose(tr.u[7], u)
    assert tr.held_windows == () and tr.mode == "continuous"


def test_windows_do_not_change_the_solution(scene):
    ctrl = scene.controller(solver=None)
    a = mn.simulate(ctrl, scene.x0, 12.0, window=12.0)
    b = mn.simulate(ctrl, scene.x0, 12.0, window=0.7)
    np.testing.assert_allclose(a.x, b.x, atol=1e-6)


def bang_bang(goal):
    # not Lipschitz: the sign of the velocity error flips at every crossing
    def nu(t, x):
        return -3.0 * np.sign(x[2:] - 0.2 * np.sign(goal - x[:2]) - 1e-3 * (goal - x[:2]))

    return nu


def test_chattering_nominal_is_held_and_the_run_completes(scene):
    ctrl = scene.controller(solver="closed-form", nominal=bang_bang(scene.path.endpoint))
    with pytest.warns(mn.ChatterWarning, match="chattered"):
        tr = mn.simulate(ctrl, scene.x0, 20.0, rhs_budget=3000)
    assert tr.success and tr.t[-1] == 20.0
    assert len(tr.held_windows) >= 1
    assert tr.min_clearance > 0.0  # the filter still keeps it safe
    assert tr.tube_violation() <= 1e-3


def test_guard_arguments_are_checked(scene):
    ctrl = scene.controller(solver=None)
    with pytest.raises(mn.MininavError, match="rhs_budget must be an integer >= 100"):
        mn.simulate(ctrl, scene.x0, 1.0, rhs_budget=5)
    with pytest.raises(mn.MininavError, match="window"):
        mn.simulate(ctrl, scene.x0, 1.0, window=0.0)


def test_without_obstacles_the_filter_still_enforces_the_decay():
    # d = inf: the floor must not relax the row to nothing, or a biased nominal would never converge.
    path = mn.Path.polyline([[0, 0], [2, 0]])
    goal = path.endpoint

    def biased(t, x):
        return -4 * (x[:2] - goal) - 4 * x[2:] + np.array([0.0, 3.0])

    ctrl = mn.PathFollowingController(
        mn.DoubleIntegrator(), path, mn.Circles(np.zeros((0, 2)), []), nominal=biased, solver="closed-form"
    )
    # 15 s: converged to 4e-8 already.  Past about 25 s LSODA fails on the goal's chattering (and the
    # run says so): the earlier 30 s version passed on a run that had stopped short.
    tr = mn.simulate(ctrl, np.array([0.5, 0.5, 0, 0]), 15.0)
    assert tr.success and tr.t[-1] == 15.0
    assert np.all(np.isinf(tr.d))
    assert tr.final_error < 1e-3  # the bias alone would leave it 0.75 off
    held = mn.simulate(ctrl, np.array([0.5, 0.5, 0, 0]), 30.0, dt=0.005)  # the sampled loop: O(dt) off
    assert held.success and held.t[-1] == 30.0 and held.final_error < 0.01


def test_time_to_goal_is_when_the_robot_stays_in_the_ball(scene):
    # Issue 13's figure of merit: a pass through the goal's ball that leaves it again is no arrival.
    import dataclasses

    tr = mn.simulate(scene.controller(solver=None), scene.x0, 1.0, sample_dt=0.1)
    goal = scene.path.endpoint
    offsets = np.array([1.0, 0.5, 0.01, 0.02, 0.3, 0.04, 0.03, 0.02, 0.01, 0.0, 0.0])
    z = goal + offsets[:, None] * np.array([1.0, 0.0])
    fake = dataclasses.replace(tr, z=z)
    np.testing.assert_allclose(fake.error, offsets)
    assert fake.time_to_goal(0.05) == pytest.approx(0.5)  # left at 0.4 s, back for good at 0.5 s
    assert fake.time_to_goal(0.05, stay=False) == pytest.approx(0.2)
    assert np.isnan(dataclasses.replace(tr, z=z[::-1]).time_to_goal(0.05))  # ends outside
