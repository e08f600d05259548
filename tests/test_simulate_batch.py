"""mn.simulate_batch equals N single sampled runs, and keeps the paper scenes collision-free (issue 12)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mininav as mn

pytestmark = pytest.mark.filterwarnings("ignore::mininav.OutsideTubeWarning")


def _starts(sc, N, seed, spread=0.05):
    rng = np.random.default_rng(seed)
    X0 = np.tile(np.asarray(sc.x0, float), (N, 1))
    X0[:, :2] += rng.normal(0.0, spread, (N, 2))
    return X0


def _ctrl(name, filtered):
    sc = mn.scenarios.paper(name)
    goal = sc.path.endpoint
    # The scene's own pair (the paper's); the default pair has its own test below.
    cert = sc.certificate
    if not filtered:
        return sc, mn.PathFollowingController(sc.system, sc.path, sc.obstacles, cert, solver=None)
    if name == "double_integrator":

        def nominal(t, x):
            return -4.0 * (x[..., :2] - goal) - 4.0 * x[..., 2:4]
    else:

        def nominal(t, x):
            return np.stack([0.5 - x[..., 3], -x[..., 4]], axis=-1)

    ctrl = mn.PathFollowingController(
        sc.system, sc.path, sc.obstacles, cert, solver="closed-form", nominal=nominal, nominal_batched=True
    )
    return sc, ctrl


@pytest.mark.parametrize("filtered", [False, True])
def test_simulate_batch_equals_single_runs_mid_run_with_the_default_pair(filtered):
    # The default pair's discrete governor often halves its step; without the bisection that refines
    # it, tau_{k+1} jumped by powers of two across a test's threshold and a batch and single runs that
    # differ by rounding parted by 0.14 at t = 8 s.
    sc = mn.scenarios.paper("double_integrator")
    goal = sc.path.endpoint

    def nominal(t, x):
        return -4.0 * (x[..., :2] - goal) - 4.0 * x[..., 2:4]

    kw = dict(solver="closed-form", nominal=nominal, nominal_batched=True) if filtered else dict(solver=None)
    ctrl = mn.PathFollowingController(sc.system, sc.path, sc.obstacles, **kw)
    X0 = _starts(sc, 4, seed=3)
    for t_final in (4.0, 8.0):
        bt = mn.simulate_batch(ctrl, X0, t_final, 0.1)
        for i in range(len(X0)):
            tr = mn.simulate(ctrl, X0[i], t_final, dt=0.1)
            np.testing.assert_allclose(bt.x_final[i], tr.x[-1], rtol=0, atol=1e-8)
            assert abs(bt.tau_final[i] - tr.tau[-1]) <= 1e-8


@pytest.mark.parametrize("filtered", [False, True])
@pytest.mark.parametrize("name, t_final", [("double_integrator", 8.0), ("extended_unicycle", 3.0)])
def test_simulate_batch_equals_single_sampled_runs(name, t_final, filtered):
    sc, ctrl = _ctrl(name, filtered)
    X0 = _starts(sc, 3, seed=1)
    bt = mn.simulate_batch(ctrl, X0, t_final, 0.1)
    K = int(round(t_final / 0.1)) + 1
    assert bt.t.shape == (K,) and bt.x.shape == (3, K, sc.system.n) and bt.u.shape == (3, K, sc.system.m)
    for i in range(3):
        tr = mn.simulate(ctrl, X0[i], t_final, dt=0.1)
        np.testing.assert_allclose(bt.x_final[i], tr.x[-1], rtol=0, atol=1e-8)
        np.testing.assert_allclose(bt.x[i, -1], tr.x[-1], rtol=0, atol=1e-8)
        assert abs(bt.tau_final[i] - tr.tau[-1]) <= 1e-8
        assert bt.summary.fallbacks[i] == tr.fallback_count
        # the clearance between samples too, on the single loop's grid (sample_dt = 0.01)
        assert abs(bt.summary.min_clearance[i] - np.min(tr.clearance)) <= 1e-8
    assert np.all(bt.summary.min_clearance <= np.nanmin(bt.clearance, axis=1))
    assert bt.broken == {} and bt.summary.success.all()


def test_simulate_batch_records_every_kth_sample_or_only_the_summary():
    sc, ctrl = _ctrl("double_integrator", False)
    X0 = _starts(sc, 5, seed=2)
    full = mn.simulate_batch(ctrl, X0, 3.0, 0.1)
    thin = mn.simulate_batch(ctrl, X0, 3.0, 0.1, every=10)
    summ = mn.simulate_batch(ctrl, X0, 3.0, 0.1, record="summary")
    np.testing.assert_allclose(thin.t, [0.0, 1.0, 2.0, 3.0], atol=1e-12)
    np.testing.assert_array_equal(thin.x, full.x[:, ::10])
    assert summ.x is None and summ.u is None and summ.clearance is None
    np.testing.assert_array_equal(summ.x_final, full.x_final)
    np.testing.assert_array_equal(summ.summary.min_clearance, full.summary.min_clearance)


def test_simulate_batch_follows_the_rule_for_sampled_runners():
    sc = mn.scenarios.paper("double_integrator")
    ctrl = mn.PathFollowingController(sc.system, sc.path, sc.obstacles, solver=None, dt=0.2)
    with pytest.raises(ValueError, match="designed for dt = 0.2"):
        mn.simulate_batch(ctrl, _starts(sc, 2, 0), 1.0, 0.1)
    with pytest.raises(mn.MininavError, match=r"X0 must have shape \(N, 4\)"):
        mn.simulate_batch(ctrl, np.zeros((2, 3)), 1.0, 0.2)
    with pytest.raises(ValueError, match="record must be"):
        mn.simulate_batch(ctrl, _starts(sc, 2, 0), 1.0, 0.2, record="some")


def test_simulate_batch_external_batched_nominal():
    sc, ctrl = _ctrl("double_integrator", True)
    goal = sc.path.endpoint
    bt = mn.simulate_batch(
        ctrl, _starts(sc, 4, 3), 5.0, 0.1, nominal=lambda t, X: -4.0 * (X[:, :2] - goal) - 4.0 * X[:, 2:]
    )
    ref = mn.simulate_batch(ctrl, _starts(sc, 4, 3), 5.0, 0.1)
    np.testing.assert_allclose(bt.x_final, ref.x_final, atol=1e-12)


def _no_collisions(name, N, t_final, filtered):
    sc, ctrl = _ctrl(name, filtered)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mn.FallbackWarning)
        bt = mn.simulate_batch(ctrl, _starts(sc, N, seed=N), t_final, 0.1, record="summary")
    assert np.all(bt.summary.min_clearance > 0.0), bt.summary.min_clearance.min()
    assert np.all(bt.summary.success)
    return bt


def test_no_collisions_in_a_batch_of_random_starts_fast():
    bt = _no_collisions("double_integrator", 100, 20.0, filtered=False)
    assert np.all(bt.summary.min_clearance > 0.0)


@pytest.mark.slow
@pytest.mark.parametrize("filtered", [False, True])
def test_no_collisions_in_a_batch_of_1000_random_starts_double_integrator(filtered):
    bt = _no_collisions("double_integrator", 1000, 60.0, filtered)
    assert np.all(bt.summary.final_error < 0.01)


@pytest.mark.slow
def test_no_collisions_in_a_batch_of_1000_random_starts_extended_unicycle():
    _no_collisions("extended_unicycle", 1000, 30.0, filtered=False)


def test_simulate_batch_sees_collisions_between_samples():
    """Three robots cross obstacles between samples (clear at every sample): the batch reports them,
    as the single loop does (same time, same worst clearance), in one aggregated warning; with
    sample_dt=None (the samples only) it cannot see them."""
    sc = mn.scenarios.paper("double_integrator")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.CertificateWarning)
        ctrl = mn.PathFollowingController(
            sc.system, sc.path, sc.obstacles, solver=None, dt=0.1, bounds=(-1, 1)
        )
    X0 = np.tile(np.asarray(sc.x0, float), (6, 1))
    X0[:3] = [[0.55, 0.0, 10.0, 0.0], [0.55, 0.05, 10.0, 0.0], [0.55, -0.05, 10.0, 0.0]]  # 1 m per sample
    with pytest.warns(mn.SimulationCheckWarning, match=r"3 of 6 robots broke their promises \(clearance: 3"):
        bt = mn.simulate_batch(ctrl, X0, 0.6, 0.1)
    assert np.all(bt.clearance > 0.1)  # clear at every sample
    assert bt.broken == {"clearance": 3}
    assert bt.summary.success.tolist() == [False] * 3 + [True] * 3
    assert np.all(bt.summary.min_clearance[:3] < -0.2) and np.all(np.isnan(bt.summary.collision_time[3:]))
    with pytest.warns(mn.SimulationCheckWarning):
        for i in range(6):
            tr = mn.simulate(ctrl, X0[i], 0.6, dt=0.1)
            assert [b.promise for b in tr.broken] == (["clearance"] if i < 3 else [])
            assert abs(bt.summary.min_clearance[i] - np.min(tr.clearance)) <= 1e-9
            if i < 3:
                assert abs(bt.summary.collision_time[i] - tr.broken[0].time) <= 1e-9
    with warnings.catch_warnings():
        warnings.simplefilter("error", mn.SimulationCheckWarning)
        blind = mn.simulate_batch(ctrl, X0, 0.6, 0.1, sample_dt=None)
    assert blind.broken == {} and blind.summary.success.all()


def test_simulate_batch_counts_fallbacks_in_one_warning():
    sc = mn.scenarios.paper("double_integrator")
    goal = sc.path.endpoint

    def nominal(t, x):  # NaN for every third robot
        u = -4.0 * (x[..., :2] - goal) - 4.0 * x[..., 2:4]
        u[::3] = np.nan
        return u

    ctrl = mn.PathFollowingController(
        sc.system, sc.path, sc.obstacles, solver="closed-form", nominal=nominal, nominal_batched=True
    )
    with pytest.warns(mn.FallbackWarning, match=r"of 3 of 7 robots fell back.*nominal_nonfinite") as rec:
        bt = mn.simulate_batch(ctrl, _starts(sc, 7, 2), 1.0, 0.1)
    assert len([w for w in rec if issubclass(w.category, mn.FallbackWarning)]) == 1
    assert bt.summary.fallbacks.tolist() == [11, 0, 0, 11, 0, 0, 11]
    assert bt.fallback_reasons == {"nominal_nonfinite": 33}


def test_simulate_batch_several_scenes():
    """One controller per robot (three scenes, interleaved): each scene's robots run as one batch and
    land in their rows, equal to that scene's own batch bit for bit; warnings are aggregated once."""
    scenes = [mn.scenarios.paper("double_integrator")] + [mn.scenarios.random_scene(s) for s in (1, 2)]
    ctrls = [
        mn.PathFollowingController(sc.system, sc.path, sc.obstacles, sc.certificate, solver=None, dt=0.1)
        for sc in scenes
    ]
    which = np.array([0, 1, 2, 2, 1, 0, 0, 2])
    X0 = np.array([np.asarray(scenes[j].x0, float) for j in which])
    X0[:, :2] += np.random.default_rng(3).normal(0.0, 0.02, (len(which), 2))
    bt = mn.simulate_batch([ctrls[j] for j in which], X0, 2.0, 0.1)
    assert bt.x.shape == (8, 21, 4) and bt.vectorized
    for j, ctrl in enumerate(ctrls):
        rows = np.flatnonzero(which == j)
        alone = mn.simulate_batch(ctrl, X0[rows], 2.0, 0.1)
        np.testing.assert_array_equal(bt.x[rows], alone.x)
        np.testing.assert_array_equal(bt.summary.min_clearance[rows], alone.summary.min_clearance)
        np.testing.assert_array_equal(bt.tau_final[rows], alone.tau_final)
    assert bt.summary.success.all()
    # a collision in one scene: one warning for the whole batch, naming the robot's row
    X0[6] = [0.55, 0.0, 10.0, 0.0]  # scene 0, crosses circles between samples
    with pytest.warns(mn.SimulationCheckWarning, match=r"1 of 8 robots .*first robot 6") as rec:
        bad = mn.simulate_batch([ctrls[j] for j in which], X0, 0.6, 0.1)
    assert len([w for w in rec if issubclass(w.category, mn.SimulationCheckWarning)]) == 1
    assert bad.broken == {"clearance": 1} and not bad.summary.success[6]
    with pytest.raises(mn.InvalidArgumentError, match="one row per controller"):
        mn.simulate_batch(ctrls, X0, 1.0, 0.1)
