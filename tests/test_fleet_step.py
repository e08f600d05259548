"""The fleet's array step (mininav/core/fleet_step.py) gives the per-robot controllers' answers, row by row.

Its parts first (paths row by row, the margin tables, every cell at once), then one sample of packed
robots against each robot's own ``control``, then whole runs, array step against robot by robot.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mininav as mn
from mininav import scenarios
from mininav.core.fleet_step import FleetStep
from mininav.core.safety import TableRows
from mininav.geometry.path import PathStack
from mininav.model.certificates.unicycle import unicycle_radial_level
from mininav.model.discrete import hold_margin_table
from mininav.sim.fleet import simulate_fleet


def _polyline(rng, k):
    return mn.Path(np.cumsum(rng.normal(0.0, 1.0, (k, 2)), axis=0))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), N=st.integers(1, 6))
def test_a_path_stack_answers_each_row_as_its_own_path(seed, N):
    rng = np.random.default_rng(seed)
    paths = [_polyline(rng, int(k)) for k in rng.integers(2, 9, N)]
    stack = PathStack(paths)
    T = np.array([p.length for p in paths])
    assert np.array_equal(stack.lengths, T)
    tau = rng.uniform(-0.2, 1.2, N) * T
    tau[0] = -0.5  # the clamped ends too
    tau[-1] = T[-1] + 1.0 if N > 1 else tau[-1]
    got = stack(tau)
    want = np.array([p(float(t)) for p, t in zip(paths, tau, strict=True)])
    assert np.array_equal(got, want)  # the same gather, bit for bit
    rows = rng.permutation(N)[: max(1, N // 2)]
    assert np.array_equal(stack(tau[rows], rows), want[rows])
    Z = rng.normal(0.0, 3.0, (N, 2))
    proj = stack.project(Z)
    ref = np.array([p.project(z) for p, z in zip(paths, Z, strict=True)])
    assert np.allclose(proj, ref, rtol=0.0, atol=1e-12 * (1.0 + np.abs(ref)))


def test_a_path_stack_refuses_what_is_not_paths():
    with pytest.raises(mn.InvalidArgumentError, match="paths"):
        PathStack([])
    with pytest.raises(mn.InvalidArgumentError, match="paths"):
        PathStack([np.zeros((2, 2))])
    with pytest.raises(mn.InvalidArgumentError, match="dimension"):
        PathStack([mn.Path([[0, 0], [1, 0]]), mn.Path([[0, 0, 0], [1, 0, 0]])])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_margin_tables_row_by_row_are_np_interp_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    speed = lambda rho: 25.0 * rho**3  # noqa: E731
    tables = [
        hold_margin_table(unicycle_radial_level, speed, 0.1, float(r), points=201)
        for r in rng.uniform(0.5, 20, 5)
    ]
    rows_tab = TableRows(tables)
    rows = rng.integers(0, 5, 200)
    x = rng.uniform(-1.0, 25.0, 200)
    x[:20] = rows_tab.XP[rows[:20], rng.integers(0, 201, 20)]  # on the grid, the last point among them
    x[20] = rows_tab.XP[rows[20], -1]
    got = rows_tab(x, rows)
    want = np.array([np.interp(v, *tables[r]) for v, r in zip(x, rows, strict=True)])
    assert np.array_equal(got, want)


def test_every_cell_at_once_is_each_robots_own_cell():
    rng = np.random.default_rng(3)
    P = np.c_[np.arange(7.0), rng.normal(0.0, 2.0, 7)] * 1.5
    fleet = mn.Fleet(P, rng.uniform(0.1, 0.3, 7))
    fleet.observe(0.5, P)
    Z = P + rng.normal(0.0, 0.4, P.shape)
    ZK = P[:, None, :] + rng.normal(0.0, 0.4, (7, 5, 2))
    one = np.array([fleet.outside_cell(i, 0.5).distance(Z[i]) for i in range(7)])
    many = np.array([fleet.outside_cell(i, 0.5).distance(ZK[i]) for i in range(7)])
    assert np.allclose(fleet.cell_distance(Z), one, rtol=0.0, atol=1e-12)
    assert np.allclose(fleet.cell_distance(ZK), many, rtol=0.0, atol=1e-12)
    rows = np.array([4, 1])
    assert np.allclose(fleet.cell_distance(Z[rows], rows), one[rows], rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("spread", [0.05, 0.5, 50.0], ids=["near", "a neighbour away", "far"])
def test_a_cell_distance_from_the_nearest_half_planes_is_the_distance_to_all(spread):
    # 30 robots: each query tries the 12 nearest half-planes first; points near the robot are decided
    # there, points far from it need every half-plane, and both give each cell's own distance.
    rng = np.random.default_rng(11)
    P = np.c_[np.repeat(np.arange(6.0), 5), np.tile(np.arange(5.0), 6)] * 1.3 + rng.normal(0, 0.1, (30, 2))
    fleet = mn.Fleet(P, 0.2)
    fleet.observe(1.0, P)
    Z = P + rng.normal(0.0, spread, P.shape)
    ZK = P[:, None, :] + rng.normal(0.0, spread, (30, 4, 2))
    one = np.array([fleet.outside_cell(i, 1.0).distance(Z[i]) for i in range(30)])
    many = np.array([fleet.outside_cell(i, 1.0).distance(ZK[i]) for i in range(30)])
    tol = 1e-12 * (1.0 + spread)
    assert np.allclose(fleet.cell_distance(Z), one, rtol=0.0, atol=tol)
    assert np.allclose(fleet.cell_distance(ZK), many, rtol=0.0, atol=tol)
    rows = np.array([29, 3, 3, 17])
    assert np.allclose(fleet.cell_distance(Z[rows], rows), one[rows], rtol=0.0, atol=tol)


def _packed_samples(n=12, trials=20, seed=5, pillar=False, bounds=True):
    """Samples of ``n`` swap robots scattered near their paths (cells that bind, holds that move)."""
    sc = scenarios.swap(n, seed=3)
    fleet = sc.fleet()
    static = mn.Circles([[0.0, 0.0]], [0.6]) if pillar else None
    ctrls = (
        sc.controllers(fleet, **({} if bounds else {"bounds": None}))
        if static is None
        else [
            mn.PathFollowingController(
                sc.system, c.path, static | fleet.cell(i), c=100.0, solver="closed-form", bounds=sc.bounds,
                dt=sc.dt, nominal=c.nominal,
            )
            for i, c in enumerate(sc.controllers(fleet))
        ]
    )  # fmt: skip
    rng = np.random.default_rng(seed)
    out = []
    for trial in range(trials):
        tau = rng.uniform(0.0, [c.path.length for c in ctrls])
        Z = np.array([c.path(float(t)) for c, t in zip(ctrls, tau, strict=True)]) + rng.normal(
            0, 0.15, (n, 2)
        )
        if fleet.gaps(Z).min() <= 0.02 or (static is not None and np.min(static.distance(Z)) <= 0.05):
            continue
        X = np.c_[Z, rng.uniform(-np.pi, np.pi, n)]
        out.append((0.1 * (trial + 1), X, tau))
    return ctrls, fleet, out


@pytest.mark.parametrize(
    "pillar, bounds", [(False, True), (True, True), (False, False)],
    ids=["cells", "cells and a pillar", "cells without bounds"],
)  # fmt: skip
def test_the_array_step_gives_each_robots_own_step(pillar, bounds):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        ctrls, fleet, samples = _packed_samples(pillar=pillar, bounds=bounds)
        assert len(samples) >= 10
        looped, moved = 0, 0
        for t, X, tau in samples:
            fleet.observe(t, X[:, :2])
            step = FleetStep.of(ctrls, fleet)
            assert step is not None
            out = step.control(t, X, tau)
            looped += int(out.looped.sum())
            for i, c in enumerate(ctrls):
                o = c.control(t, X[i], float(tau[i]))
                f = o.filter
                assert np.allclose(out.U[i], o.u, rtol=0.0, atol=1e-12 * 5.0), (t, i)
                assert abs(out.tau_dot[i] - o.tau_dot) <= 1e-12 * max(1.0, abs(o.tau_dot)) / 0.1, (t, i)
                assert abs(out.V[i] - o.V) <= 1e-12 * max(1.0, o.V) and abs(out.d[i] - o.d) <= 1e-12
                assert out.status[i] == ("explicit" if f is None else f.status), (t, i)
                assert bool(out.fallback[i]) == (f is not None and f.fallback)
                moved += int(f is not None and f.status == "modified")
    # the branches ran: inputs moved by the hold check or the box, and rows stepped on their own
    assert moved > 0
    assert looped > 0


def _run(n, t_final, batched, **kw):
    sc = scenarios.swap(n, seed=0, **kw)
    fleet = sc.fleet()
    ctrls = sc.controllers(fleet)
    return simulate_fleet(
        ctrls, sc.x0, t_final, sc.dt, fleet, goal_tol=0.1, sample_dt=0.01, rtol=1e-10, atol=1e-12,
        divergence=1e6, batched=batched,
    )  # fmt: skip


def test_a_swap_run_as_one_array_step_is_the_run_robot_by_robot():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        a = _run(8, 4.0, True, ring=2.0)
        b = _run(8, 4.0, False, ring=2.0)
    assert a.vectorized and not b.vectorized
    assert np.allclose(a.x, b.x, rtol=0.0, atol=1e-9)
    assert np.allclose(a.tau, b.tau, rtol=0.0, atol=1e-9)
    assert np.array_equal(a.status, b.status)
    assert np.array_equal(a.summary.success, b.summary.success) and a.summary.success.all()
    assert np.allclose(a.summary.min_clearance, b.summary.min_clearance, rtol=0.0, atol=1e-9)
    assert a.fallback_reasons == b.fallback_reasons
    assert np.min(a.summary.min_clearance) > 0.0  # and the promise held: no contact
    for bt in (a, b):  # the controllers' share of the wall time
        assert 0.0 < bt.control_time <= bt.wall_time


def test_a_batch_run_tells_the_controllers_share_of_its_time():
    sc = mn.scenarios.paper("double_integrator")
    ctrl = sc.controller(dt=0.05)
    X0 = np.array(sc.x0) + 0.01 * np.random.default_rng(0).standard_normal((4, 4))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        bt = mn.simulate_batch(ctrl, X0, 0.5, dt=0.05, progress=False)
        two = mn.simulate_batch([ctrl, ctrl, ctrl.replace(), ctrl], X0, 0.5, dt=0.05, progress=False)
    assert 0.0 < bt.control_time <= bt.wall_time
    assert 0.0 < two.control_time <= two.wall_time  # two groups: their shares summed


def test_controllers_of_other_designs_step_robot_by_robot():
    sc = scenarios.swap(4, seed=0)
    fleet = sc.fleet()
    ctrls = sc.controllers(fleet)
    assert FleetStep.of(ctrls, fleet) is not None
    other = sc.controllers(fleet)
    other[2] = other[2].replace(c=50.0)  # another gain
    assert FleetStep.of(other, fleet) is None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        osqp = sc.controllers(fleet, solver="osqp")  # a backend without the array filter
    assert FleetStep.of(osqp, fleet) is None
    assert FleetStep.of(ctrls[::-1], fleet) is None  # robot i must see its own cell
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        bt = mn.simulate_batch(other, sc.x0, 0.5, sc.dt, fleet=fleet, goal_tol=0.1, progress=False)
    assert not bt.vectorized and bt.summary.success.all()


def test_the_array_step_needs_the_fleets_sample():
    sc = scenarios.swap(3, seed=0)
    fleet = sc.fleet()
    step = FleetStep.of(sc.controllers(fleet), fleet)
    assert step is not None
    with pytest.raises(mn.InvalidArgumentError, match="fleet.observe"):
        step.control(0.3, sc.x0, np.zeros(3))


def test_an_explicit_fleet_steps_as_its_robots_do():
    # solver=None: the explicit law in the box, its hold checked only by the passive check
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        ctrls, fleet, samples = _packed_samples(trials=12)
        ctrls = [c.replace(solver=None, nominal=None) for c in ctrls]
        assert all(c.explicit_box is not None and c.filter is None for c in ctrls)
        for t, X, tau in samples:
            fleet.observe(t, X[:, :2])
            step = FleetStep.of(ctrls, fleet)
            assert step is not None
            out = step.control(t, X, tau)
            for i, c in enumerate(ctrls):
                o = c.control(t, X[i], float(tau[i]))
                assert np.allclose(out.U[i], o.u, rtol=0.0, atol=5e-12), (t, i)
                assert abs(out.tau_dot[i] - o.tau_dot) <= 1e-11 * max(1.0, abs(o.tau_dot)), (t, i)
                assert out.status[i] == "explicit"
