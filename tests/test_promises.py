"""One definition of each promise (issue 20, item 2): a batch's verdicts are the single runs' verdicts.

``check_promises`` judges one run or N rows; ``simulate_batch`` folds the same definition
(``PromiseRows``) in sample by sample; ``BatchTrajectory.robot(i)`` is robot i's ``Trajectory``.
"""

from __future__ import annotations

import numpy as np
import pytest

import mininav as mn
from mininav.sim.checks import TUBE_RTOL, PromiseRows, check_promises

pytestmark = pytest.mark.filterwarnings(
    "ignore::mininav.OutsideTubeWarning",
    "ignore::mininav.SimulationCheckWarning",
    "ignore::mininav.FallbackWarning",
    "ignore::mininav.InputChatterWarning",
)

SC = mn.scenarios.paper("double_integrator")
DT, T_FINAL = 0.1, 3.0
# The scene's start, a nearby one, one far outside the tube (V/d ~ 6) and one inside the obstacle at (1, 0).
X0 = np.array([SC.x0, [-0.2, 0.3, 0.1, 0.0], [0.0, 0.0, 3.0, -3.0], [1.0, 0.1, 0.0, 0.0]], float)


def _ctrl(filtered: bool):
    if not filtered:
        return mn.PathFollowingController(SC.system, SC.path, SC.obstacles, solver=None)
    goal = SC.path.endpoint

    def nominal(t, x):
        return -4.0 * (x[..., :2] - goal) - 4.0 * x[..., 2:4]

    return mn.PathFollowingController(
        SC.system, SC.path, SC.obstacles, solver="closed-form", nominal=nominal, nominal_batched=True
    )


def _instants(t):
    return np.flatnonzero(np.isclose(t / DT, np.round(t / DT), rtol=0.0, atol=1e-9))


def _close(a, b, what, i):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(1.0, float(np.max(np.abs(b[np.isfinite(b)]), initial=0.0)))
    np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9 * scale, err_msg=f"robot {i}: {what}")


def _promises(broken):
    return [b.promise for b in broken]


@pytest.mark.parametrize("filtered", [False, True])
def test_each_robot_is_its_single_run(filtered):
    ctrl = _ctrl(filtered)
    assert ctrl.tube(X0[2], 0.0)[0] > ctrl.tube(X0[2], 0.0)[1]  # robot 2 starts outside the tube
    assert SC.obstacles.distance(X0[3:, :2])[0] < 0.0  # robot 3 starts inside an obstacle
    bt = mn.simulate_batch(ctrl, X0, T_FINAL, DT)
    assert not bt.summary.success[3]
    for i in range(len(X0)):
        r, s = bt.robot(i), mn.simulate(ctrl, X0[i], T_FINAL, dt=DT)
        k = _instants(s.t)  # the single run's rows at the sampling instants, the batch's rows
        assert isinstance(r, mn.Trajectory) and len(r.t) == len(k)
        _close(r.t, s.t[k], "t", i)
        for name in ("x", "z", "tau", "u", "V", "d", "clearance"):
            _close(getattr(r, name), getattr(s, name)[k], name, i)
        # the clearance between the samples too (the single loop's rows every sample_dt)
        assert abs(r.min_clearance - s.min_clearance) <= 1e-9
        assert r.success == s.success and _promises(r.broken) == _promises(s.broken)
        assert [b.detail for b in r.broken] == [b.detail for b in s.broken]
        assert r.fallback_count == s.fallback_count and r.fallback_reasons == s.fallback_reasons
        assert list(r.status) == list(s.status[k]) and np.array_equal(r.fallback, s.fallback[k])
        assert bt.summary.broken[i] == r.broken


@pytest.mark.parametrize("filtered", [False, True])
def test_check_promises_over_rows_gives_the_single_runs_verdicts(filtered):
    # Samples only on both sides (no grid between them), so that the rows hold all the run saw.
    ctrl = _ctrl(filtered)
    bt = mn.simulate_batch(ctrl, X0, T_FINAL, DT, sample_dt=None)
    verdicts = check_promises(bt.t, bt.V, bt.d, bt.tau, bt.clearance)
    assert len(verdicts) == len(X0)
    for i in range(len(X0)):
        s = mn.simulate(ctrl, X0[i], T_FINAL, dt=DT, sample_dt=DT)
        assert len(s.t) == len(bt.t)
        assert verdicts[i] == list(s.broken), f"robot {i}"
        assert (not verdicts[i]) == s.success == bool(bt.summary.success[i])
        assert verdicts[i] == list(bt.robot(i).broken)
        # one run as a row of one: the same answer
        assert check_promises(s.t, s.V, s.d, s.tau, s.clearance) == verdicts[i]
    assert _promises(verdicts[3]) == ["clearance"] and "start x0 is inside" in verdicts[3][0].detail


def test_check_promises_row_by_row_equals_one_run_at_a_time():
    rng = np.random.default_rng(7)
    N, K, M = 40, 30, 12
    t = np.linspace(0.0, 2.9, K)
    V = rng.uniform(0.0, 2.0, (N, K))
    d = np.ones((N, K))
    tau = np.cumsum(rng.uniform(0.0, 0.1, (N, K)), axis=1)
    tau[::3, 17] -= 0.5  # a drop every third row
    clearance = rng.uniform(-0.05, 1.0, (N, K))
    fine_t = np.sort(rng.uniform(0.0, 2.9, M))
    fine_c = rng.uniform(-0.1, 1.0, (N, M))
    rows = np.arange(0, K, 2)
    many = check_promises(t, V, d, tau, clearance, fine_t, fine_c, tube_rows=rows)
    for i in range(N):
        one = check_promises(t, V[i], d[i], tau[i], clearance[i], fine_t, fine_c[i], tube_rows=rows)
        assert many[i] == one
    assert {b.promise for v in many for b in v} == {"clearance", "tau", "tube"}


def test_folding_sample_by_sample_equals_the_whole_run():
    # simulate_batch folds one sample at a time: the verdict is check_promises' on the whole run.
    rng = np.random.default_rng(11)
    N, K = 25, 40
    t = np.arange(K) * 0.1
    V = rng.uniform(0.5, 1.0 + 3 * TUBE_RTOL, (N, K))
    d = np.ones((N, K))
    tau = np.cumsum(rng.uniform(0.0, 0.1, (N, K)), axis=1)
    tau[::4, 25] -= 0.01
    clearance = rng.uniform(-0.01, 1.0, (N, K))
    rows = PromiseRows(N)
    for k in range(K):
        live = np.arange(N)
        rows.clearance(t[k], clearance[:, k], live)
        rows.tau(t[k], tau[:, k], live)
        rows.tube(t[k], V[:, k], d[:, k], live)
    whole = check_promises(t, V, d, tau, clearance)
    assert [rows.broken(i) for i in range(N)] == whole
    assert np.array_equal(rows.kept, [not v for v in whole])


def test_robot_names_the_bad_index_and_the_rows_not_recorded():
    ctrl = _ctrl(False)
    bt = mn.simulate_batch(ctrl, X0[:2], 0.5, DT)
    assert np.array_equal(bt.robot(-1).x, bt.robot(1).x)
    with pytest.raises(mn.InvalidArgumentError, match=r"i = 2 is out of range for a batch of N = 2"):
        bt.robot(2)
    with pytest.raises(mn.InvalidArgumentError, match=r"i must be an integer.*got float 0.0"):
        bt.robot(0.0)
    summ = mn.simulate_batch(ctrl, X0[:2], 0.5, DT, record="summary")
    with pytest.raises(mn.InvalidArgumentError, match=r"record='summary'.*record='all'"):
        summ.robot(0)
    thin = mn.simulate_batch(ctrl, X0[:2], 0.5, DT, every=2)
    with pytest.raises(mn.InvalidArgumentError, match=r"every 2-th one only \(every=2\).*every=1"):
        thin.robot(0)


def test_robot_of_several_scenes():
    a, b = _ctrl(False), _ctrl(True)
    bt = mn.simulate_batch([a, b, a], X0[:3], 1.0, DT)
    for i, c in enumerate([a, b, a]):
        s = mn.simulate(c, X0[i], 1.0, dt=DT)
        _close(bt.robot(i).x, s.x[_instants(s.t)], "x", i)
        assert bt.robot(i).success == s.success


def test_the_tau_tolerance_is_the_running_maximum_so_the_two_old_definitions_meet():
    # The one edge where they differed: a drop of 1e-11 at tau = 0.5 in a run that later reaches 100.
    # The single run's old rule (1e-12 max |tau| over the whole run, 1e-10) let it pass; the batch's
    # (1e-12 max(1, |tau_k|)) broke it. The kept rule, 1e-12 max(1, max |tau| so far), needs no
    # future sample (a batch folds it in as it goes) and breaks it too: it is a decrease, 2e-11
    # relative, far above rounding.
    t = np.linspace(0.0, 1.0, 6)
    tau = np.array([0.0, 0.5, 0.5 - 1e-11, 50.0, 99.0, 100.0])
    V, d, clr = np.zeros(6), np.ones(6), np.ones(6)
    (b,) = check_promises(t, V, d, tau, clr)
    assert b.promise == "tau" and b.time == pytest.approx(t[2])
    rows = PromiseRows(1)
    for k in range(6):
        rows.tau(t[k], tau[k : k + 1], np.array([0]))
    assert rows.broken(0) == [b]
    # a decrease within rounding of the largest tau so far is not one
    tau_ok = np.array([0.0, 50.0, 50.0 - 1e-14, 60.0, 70.0, 100.0])
    assert check_promises(t, V, d, tau_ok, clr) == []
    # a robot whose rows end (it stopped: nan after its last sample) keeps its verdict
    tau_nan = np.append(tau_ok[:3], [np.nan] * 3)
    assert check_promises(t, V, d, np.stack([tau_ok, tau_nan]), np.stack([clr, clr])) == [[], []]
