"""simulate(): continuous-time closed loop, its samples, and the chattering guard."""

import warnings

import numpy as np
import pytest
from scipy.integrate import RK45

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


# ---------------------------------------------------------------------------
# stop_at_goal: the run ends once the goal held for GOAL_HOLD seconds (issue 19, item 8)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("dt", [None, 0.05])
def test_stop_at_goal_ends_the_run_once_the_goal_held(scene, dt):
    from mininav.sim.loop import GOAL_HOLD

    ctrl = scene.controller(solver=None)
    tol = 0.05
    tr = mn.simulate(ctrl, scene.x0, 30.0, dt=dt, stop_at_goal=tol)
    assert tr.stopped_at_goal and tr.success and tr.t[-1] < 30.0
    assert tr.message.startswith(f"stopped at t = {tr.t[-1]:.6g} s: goal held")
    held = tr.t >= tr.t[-1] - GOAL_HOLD - 1e-9
    assert np.all(tr.error[held] < tol) and np.all(tr.tau[held] >= tr.path_length * (1 - 1e-9))
    assert tr.time_to_goal(tol) <= tr.t[-1] - GOAL_HOLD + 1e-9
    # the same run as without the stop, up to where it stopped
    full = mn.simulate(ctrl, scene.x0, 30.0, dt=dt)
    assert not full.stopped_at_goal and full.t[-1] == 30.0
    k = len(tr.t)
    np.testing.assert_array_equal(full.t[:k], tr.t)
    np.testing.assert_allclose(full.x[:k], tr.x, rtol=0.0, atol=1e-9)


def test_stop_at_goal_in_a_held_window(scene):
    """The chatter guard's held windows stop at the goal too, and the fine clearance grid ends there."""
    ctrl = scene.controller(solver="closed-form", nominal=bang_bang(scene.path.endpoint))
    x0 = np.r_[ctrl.path.endpoint + [0.0, 0.2], 0.0, 0.0]  # near the goal, the reference arrived
    with pytest.warns(mn.ChatterWarning):
        tr = mn.simulate(
            ctrl,
            x0,
            10.0,
            tau0=ctrl.path.length,
            rhs_budget=1000,
            window=1.0,
            hold_dt=5e-3,
            stop_at_goal=0.05,
        )
    assert tr.stopped_at_goal and tr.success and tr.t[-1] < 10.0
    assert tr.held_windows and tr.held_windows[-1][0] <= tr.t[-1] <= tr.held_windows[-1][1]


def test_the_goal_hold_restarts_when_the_robot_leaves_the_ball(scene):
    from mininav.sim.loop import GoalHold

    ctrl = scene.controller(solver=None)
    T, s = ctrl.path.length, ctrl.path.endpoint
    watch = GoalHold(ctrl, 0.1, hold=1.0)
    t = np.arange(0.0, 3.01, 0.5)
    Z = np.tile(s, (len(t), 1))
    Z[2] += 0.5  # out of the ball at t = 1.0
    tau = np.full(len(t), T)
    tau[0] = 0.5 * T  # the reference had not arrived at t = 0
    assert watch.scan(t[:3], Z[:3], tau[:3]) is None
    assert watch.scan(t[3:], Z[3:], tau[3:]) == 2  # held from t = 1.5 to t = 2.5, across two calls
    assert watch.since == 1.5


@pytest.mark.parametrize("bad", ["0.05", True, 0.0, -1.0])
def test_stop_at_goal_is_a_positive_number(scene, bad):
    with pytest.raises(mn.InvalidArgumentError, match="stop_at_goal must be a"):
        mn.simulate(scene.controller(solver=None), scene.x0, 1.0, stop_at_goal=bad)


# ---------------------------------------------------------------------------
# A failed integration window ends the run, whatever scipy raises (issue 19, item 8)
# ---------------------------------------------------------------------------
class _StallingRK45(RK45):
    """RK45 whose one step "succeeds" without advancing t, as LSODA's do after repeated convergence
    failures (t + h = t): solve_ivp's dense output then raises "ts must be strictly increasing"."""

    def _step_impl(self):
        if self.t > 0.3 and not getattr(self, "stalled", False):
            self.stalled = True
            self.t_old = self.t
            return True, None
        return super()._step_impl()


def test_scipy_raising_inside_a_window_ends_the_run_with_the_reason(scene):
    ctrl = scene.controller(solver=None)
    with pytest.warns(mn.SimulationCheckWarning, match="did not reach t_final"):
        tr = mn.simulate(ctrl, scene.x0, 6.0, window=1.0, method=_StallingRK45)
    assert not tr.success
    assert (
        "the integrator failed in [0, 1] s: scipy's solve_ivp (_StallingRK45) raised ValueError" in tr.message
    )
    assert "strictly increasing" in tr.message
    # the state at the start of the failed window is the last row
    assert tr.t[-1] == 0.0 and np.array_equal(tr.x[-1], scene.x0)


def test_a_controller_error_inside_the_integrator_still_propagates(scene):
    """Only scipy's own failures become success=False: strict=True raises, from inside solve_ivp too."""
    pd = scene.nominal()

    def nu(t, x):
        return np.array([np.nan, 0.0]) if t > 0.2 else pd(t, x)

    ctrl = scene.controller(solver="osqp", nominal=nu, strict=True)
    with pytest.raises(mn.MininavError, match="non-finite"):
        mn.simulate(ctrl, scene.x0, 1.0)


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


@pytest.mark.slow
def test_a_huge_nominal_under_lsoda_ends_in_a_trajectory():
    """random_scene(1) with |nu| = 1e6 along the PD direction (osqp): LSODA failed there with scipy's
    "ts must be strictly increasing" in [30, 35] s (scipy 1.17.1); whatever it does, simulate returns."""
    sc = mn.scenarios.random_scene(1)
    goal = sc.path.endpoint
    ctrl = sc.controller(solver="osqp", nominal=lambda t, x: 1e6 * _unit(-(x[:2] - goal) - x[2:]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = mn.simulate(ctrl, sc.x0, 35.0)
    assert isinstance(tr, mn.Trajectory)
    if tr.t[-1] < 35.0:
        assert not tr.success and "the integrator failed" in tr.message
