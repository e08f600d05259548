"""The CLF-CBF-QP baseline: its known deadlock, its safety on the paper scene, its checks and backends."""

from __future__ import annotations

import numpy as np
import pytest

import mininav as mn
from mininav.baselines import CBFQP, CHECK_TOL, LookaheadCBFQP, held_clearance, simulate_cbf
from mininav.errors import InvalidArgumentError
from mininav.tools.bench.motion import STOP_SPEED, motion_metrics

BACKENDS = ["osqp", "clarabel", "daqp", "qpsolvers:quadprog"]


def _backend(name):
    if name not in mn.available_solvers():
        pytest.skip(f"{name} is not installed")
    return name


def test_collinear_circle_deadlocks_without_collision():
    # start, centre and goal on one line: the PD points straight into the barrier
    obs = mn.Circles([[2.0, 0.0]], [0.5])
    base = CBFQP(obs, [4.0, 0.0])
    traj, diag = simulate_cbf(base, [0.0, 0.0, 0.0, 0.0], 20.0)
    p_end, v_end = traj.x[-1, :2], traj.x[-1, 2:]
    assert np.linalg.norm(p_end - [4.0, 0.0]) > 2.0  # stopped in front of the circle, far from the goal
    assert p_end[0] < 1.5 + 1e-6
    assert np.linalg.norm(v_end) < 1e-6
    # the barrier's equilibrium is its boundary: never inside, between the samples too
    assert traj.min_clearance > -1e-9
    assert diag["max_violation"] <= CHECK_TOL
    m = motion_metrics(traj, obs)
    assert m["deadlock"] and not m["reached"] and np.isnan(m["t_goal"])
    assert STOP_SPEED > 0


def test_safe_on_the_paper_scene_and_rows_hold_at_every_solve():
    sc = mn.scenarios.paper("double_integrator")
    base = CBFQP(sc.obstacles, sc.path.endpoint, bounds=(-5.0, 5.0))
    traj, diag = simulate_cbf(base, sc.x0, 20.0)
    assert traj.min_clearance > 0.0
    assert held_clearance(sc.obstacles, traj.x, traj.u, 0.005) > 0.0
    assert diag["modes"].get("qp", 0) > 100  # the barrier was active
    assert "brake" not in diag["modes"] and "relaxed" not in diag["modes"]
    assert diag["max_violation"] <= CHECK_TOL
    assert np.max(np.abs(traj.u)) <= 5.0 + 1e-12
    assert np.isfinite(traj.time_to_goal(0.05))
    # each applied input satisfies every barrier row at its own state
    for x, u in zip(traj.x, traj.u, strict=True):
        G, h, _ = base.rows(x)
        assert np.max(G @ u - h) <= CHECK_TOL


def _active_states():
    sc = mn.scenarios.paper("double_integrator")
    base = CBFQP(sc.obstacles, sc.path.endpoint)
    traj, _ = simulate_cbf(base, sc.x0, 10.0)
    states = [x for x in traj.x[::10] if base.control(x).mode == "qp"]
    return sc, states[:40]


@pytest.mark.parametrize("solver", BACKENDS)
def test_box_and_barrier_conflict_relaxes_inside_the_box(solver):
    # 2 m/s towards a circle 0.5 m ahead with |u_i| <= 1: the row needs u_1 <= -2.5
    obs = mn.Circles([[1.0, 0.0]], [0.5])
    base = CBFQP(obs, [3.0, 0.0], bounds=(-1.0, 1.0), solver=_backend(solver))
    out = base.control([0.0, 0.0, 2.0, 0.0])
    assert out.mode == "relaxed"
    assert out.violation > 0  # the row is violated: that is what relaxed means
    assert np.all(np.abs(out.u) <= 1.0)
    np.testing.assert_allclose(out.u, [-1.0, 0.0], atol=1e-5)  # full braking


@pytest.mark.parametrize("solver", BACKENDS[1:])
def test_backends_agree_on_the_same_qps(solver):
    sc, states = _active_states()
    assert len(states) >= 20
    ref = CBFQP(sc.obstacles, sc.path.endpoint, solver="osqp")
    other = CBFQP(sc.obstacles, sc.path.endpoint, solver=_backend(solver))
    for x in states:
        a, b = ref.control(x), other.control(x)
        assert a.mode == b.mode == "qp"
        np.testing.assert_allclose(b.u, a.u, atol=1e-6)


def test_nominal_passes_untouched_when_every_row_holds():
    obs = mn.Circles([[0.0, 5.0]], [0.5])
    base = CBFQP(obs, [1.0, 0.0])
    out = base.control([0.0, 0.0, 0.0, 0.0])
    assert out.mode == "nominal"
    np.testing.assert_array_equal(out.u, base.nominal(np.zeros(4)))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(solver="closed-form"), "solver='closed-form'"),
        (dict(bounds=(1.0, 5.0)), "bounds must contain u = 0"),
        (dict(bounds=(-np.inf, 5.0)), "bounds must be finite"),
        (dict(a1=0.0), "a1"),
        (dict(kp=-1.0), "kp"),
    ],
)
def test_bad_arguments_are_named(kwargs, match):
    with pytest.raises(InvalidArgumentError, match=match):
        CBFQP(mn.Circles([[1.0, 0.0]], [0.3]), [2.0, 0.0], **kwargs)


def test_bad_obstacles_and_goal_are_named():
    with pytest.raises(InvalidArgumentError, match="obstacles must be mininav.Circles"):
        CBFQP(mn.PointCloud(np.zeros((3, 2)), 0.1), [2.0, 0.0])
    with pytest.raises(InvalidArgumentError, match="goal"):
        CBFQP(mn.Circles([[1.0, 0.0]], [0.3]), [2.0, 0.0, 1.0])


def test_lookahead_point_has_the_stated_second_derivative():
    from scipy.integrate import solve_ivp

    base = LookaheadCBFQP(mn.Circles([[2.0, 0.0]], [0.5]), [4.0, 0.0], lookahead=0.2)
    x, u = np.array([0.3, -0.2, 0.7, 0.8, -0.6]), np.array([1.3, -2.1])

    def plant(t, y):
        return base.system.f(y) + base.system.g(y) @ u

    h = 1e-3
    ahead = solve_ivp(plant, (0.0, h), x, rtol=1e-12, atol=1e-14).y[:, -1]
    behind = solve_ivp(plant, (0.0, -h), x, rtol=1e-12, atol=1e-14).y[:, -1]
    z = [base.point(y) for y in (behind, x, ahead)]
    acc = (z[2] - 2 * z[1] + z[0]) / h**2
    G, hrow, scale = base.rows(x)
    # the row is affine in u with the decoupling matrix: z_l'' = M u + b
    c, s = np.cos(x[2]), np.sin(x[2])
    M = np.array([[c, -0.2 * s], [s, 0.2 * c]])
    b = x[3] * x[4] * np.array([-s, c]) - 0.2 * x[4] ** 2 * np.array([c, s])
    np.testing.assert_allclose(acc, M @ u + b, atol=1e-5)
    dp = base.point(x) - np.array([2.0, 0.0])
    np.testing.assert_allclose(G[0] * scale[0], -2.0 * dp @ M)


def test_lookahead_baseline_deadlocks_on_the_collinear_circle_without_collision():
    obs = mn.Circles([[2.0, 0.0]], [0.5])
    base = LookaheadCBFQP(obs, [4.0, 0.0], lookahead=0.2)
    traj, diag = simulate_cbf(base, [0.0, 0.0, 0.0, 0.0, 0.0], 10.0)
    assert traj.x[-1, 0] < 1.5 and traj.final_error > 2.0  # stopped in front of the circle
    assert abs(traj.x[-1, 3]) < 1e-2
    assert traj.min_clearance > 0.0  # the body, checked inside every hold
    assert diag["max_violation"] <= CHECK_TOL
    assert np.max(np.abs(traj.u)) <= 5.0
