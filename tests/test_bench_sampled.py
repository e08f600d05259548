"""mininav bench: the sampled design's speed targets (issue 20), their rows and floor; no time asserted."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.tools import bench
from mininav.tools.bench.sampled import (
    sampled_batch_ratios,
    sampled_controllers,
    sampled_floor,
    sampled_hot_path_ratios,
    sampling_instants,
)

pytestmark = pytest.mark.skipif("osqp" not in mn.available_solvers(), reason="the baseline is native OSQP")

#: The four targets, by the start of their labels, with their bounds.
TARGETS = {
    "ctrl.step / raw OSQP, osqp, dt=0.05 |u_i|<=5": 1.4,
    "ctrl.step / raw OSQP, closed-form, dt=0.05 |u_i|<=5": 0.5,
    "ctrl.step / raw OSQP, explicit, dt=0.05 |u_i|<=5": 0.3,
    "simulate_batch time / numpy floor's, explicit, dt=0.05 |u_i|<=5": 2.0,
}
STEPS = {"step_osqp", "step_closed_form", "step_explicit"}


@pytest.fixture(scope="module")
def hot():
    return sampled_hot_path_ratios(4.0, 20, blocks=2)


@pytest.fixture(scope="module")
def batch():
    return sampled_batch_ratios(sizes=(4, 16), t_final=0.3, repeats=1)


def _quiet_controllers():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sampled_controllers()


def test_the_controllers_are_the_configuration_users_run():
    ctrls = _quiet_controllers()
    assert set(ctrls) == STEPS
    for name, ctrl in ctrls.items():
        assert ctrl.dt == pytest.approx(0.05)
        assert (ctrl.solver is None) == (name == "step_explicit")
        u, _, _ = ctrl.step(0.0, [3.0, -3.0, 2.0, 2.0], 0.0)  # far off the path: the box binds
        assert np.all(np.abs(u) <= 5.0 * (1 + 1e-12)), (name, u)


def test_the_sampling_instants_are_the_held_samples_of_the_run():
    """Independent reference: stepping the controller at each instant gives back the input the run held."""
    ctrl = _quiet_controllers()["step_osqp"]
    sc = mn.scenarios.paper("double_integrator")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = mn.simulate(ctrl, sc.x0, 1.0, dt=0.05)
        states = sampling_instants(traj, 0.05, 8)
        assert len(states) == 8
        times = np.array([t for t, _, _ in states])
        assert np.all(np.diff(times) > 0) and times[0] == 0.0
        np.testing.assert_allclose(times / 0.05, np.round(times / 0.05), atol=1e-9)
        for t, x, tau in states:
            row = int(np.flatnonzero(np.isclose(traj.t, t, rtol=0, atol=1e-12))[0])
            u, _, _ = ctrl.step(t, x, tau)
            np.testing.assert_allclose(u, traj.u[row], rtol=1e-9, atol=1e-12)
    assert len(sampling_instants(traj, 0.05, 1000)) == 21  # every instant of [0, 1] s, once


def test_the_sampled_steps_are_timed_against_the_raw_osqp_call(hot):
    # The baseline is the bare OSQP loop on the bounded QPs the osqp controller solved at these states.
    assert hot["kind"] == "native osqp (update + solve, with the box)" and hot["qps"] > 0
    assert set(hot["ratios"]) == STEPS and set(hot["median_us"]) == {
        "raw_osqp",
        "raw_osqp_continuous",
        *STEPS,
    }
    assert set(hot["ratios_to_continuous_raw"]) == STEPS
    assert all(np.isfinite(v) and v > 0 for v in [*hot["ratios"].values(), *hot["median_us"].values()])
    assert hot["states"] == 20 and hot["blocks"] == 2
    # Every controller stepped at every instant; the QP ones through their filter, the explicit one not.
    for name, counts in hot["status"].items():
        assert sum(counts.values()) == hot["states"], (name, counts)
    assert set(hot["status"]["step_explicit"]) == {"explicit"}
    assert (
        "explicit" not in hot["status"]["step_osqp"] and "explicit" not in hot["status"]["step_closed_form"]
    )


def test_the_floor_replays_simulate_batch_exactly_with_its_tau():
    """Independent reference for the floor's law and hold: with simulate_batch's own tau at each sample,
    the bare loop lands on simulate_batch's states (the explicit law held by the exact ZOH)."""
    ctrl = _quiet_controllers()["step_explicit"]
    sc = mn.scenarios.paper("double_integrator")
    X0 = np.tile(sc.x0, (5, 1)) + np.random.default_rng(3).normal(0.0, 0.05, (5, 4))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bt = mn.simulate_batch(ctrl, X0, 1.0, 0.05, progress=False)
    xs, _ = sampled_floor(ctrl, X0, 20, taus=bt.tau, record=True)
    assert xs.shape == bt.x.shape
    np.testing.assert_allclose(xs, bt.x, rtol=1e-9, atol=1e-12)


def test_the_floor_with_its_own_governor_stays_in_the_tube_and_keeps_pace():
    """The floor's run, judged by the controller's own ``tube`` (V and d) and simulate_batch's tau: it
    enters the tube, stays in it and clear of the circles, in the box, and its reference keeps the pace
    of simulate_batch's (a fair floor: the same motion, with less work per step)."""
    ctrl = _quiet_controllers()["step_explicit"]
    sc = mn.scenarios.paper("double_integrator")
    X0 = np.tile(sc.x0, (4, 1))
    X0[:, :2] += np.random.default_rng(0).normal(0.0, 0.02, (4, 2))
    xs, taus = sampled_floor(ctrl, X0, 120, record=True)  # 6 s
    T = ctrl.path.length
    assert np.all(np.diff(taus, axis=1) >= 0.0) and np.all((taus >= 0.0) & (taus <= 2 * T))
    assert np.min(sc.obstacles.distance(xs[..., :2].reshape(-1, 2))) > 0.0
    for x_i, tau_i in zip(xs, taus, strict=True):
        V, d = np.array([ctrl.tube(x, float(tau)) for x, tau in zip(x_i, tau_i, strict=True)]).T
        inside = np.flatnonzero(V <= d)
        assert len(inside) > 0
        assert np.all(V[inside[0] :] <= d[inside[0] :] * (1 + 1e-9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bt = mn.simulate_batch(ctrl, X0, 6.0, 0.05, record="summary", progress=False)
    assert np.all(bt.tau_final > 0.01 * T)  # the reference moved
    np.testing.assert_allclose(taus[:, -1], bt.tau_final, rtol=0.05)
    # Without the record: the final states (N, n) and taus (N,) of the same run.
    X, tau = sampled_floor(ctrl, X0, 120)
    np.testing.assert_allclose(X, xs[:, -1], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(tau, taus[:, -1], rtol=1e-12, atol=1e-14)


def test_simulate_batch_is_timed_against_the_floor_per_size(batch):
    assert [r["N"] for r in batch["rows"]] == [4, 16]
    for r in batch["rows"]:
        assert r["steps"] == 6
        assert all(np.isfinite(r[k]) and r[k] > 0 for k in ("mininav_s", "floor_s", "ratio")), r
    ratios = [r["ratio"] for r in batch["rows"]]
    assert batch["worst"] in ratios and all(batch["worst"] >= v for v in ratios)


def test_the_four_targets_are_rows_of_the_report(hot, batch):
    rows = bench._targets([], {"sampled_hot_path": hot, "sampled_batch": batch})
    for start, bound in TARGETS.items():
        (row,) = [t for t in rows if t["target"].startswith(start)]
        op, value = row["bound"].split()
        assert op == "<=" and float(value) == bound
        assert np.isfinite(row["value"]) and row["value"] > 0
        assert isinstance(row["met"], bool) and row["met"] is (row["value"] <= bound)
    (row,) = [t for t in rows if t["target"].startswith("simulate_batch")]
    assert "N=4,16" in row["target"]


def test_an_unmet_target_says_so():
    """Today's sampled step is several times the raw call: the rows say MISSED, not n/a or met."""
    hot = dict(ratios=dict(step_osqp=5.7, step_closed_form=0.2, step_explicit=2.2), dt=0.05, bound=5.0)
    worse = dict(rows=[dict(N=64, ratio=6.0)], worst=6.0, dt=0.05, bound=5.0)
    rows = {
        t["target"]: t["met"] for t in bench._targets([], {"sampled_hot_path": hot, "sampled_batch": worse})
    }
    met = {start: [m for label, m in rows.items() if label.startswith(start)][0] for start in TARGETS}
    assert list(met.values()) == [False, True, False, False]


def test_the_table_shows_the_sampled_lines(hot, batch):
    report = bench.run_bench(quick=True, random_scenes=0, backends=["osqp"], progress=False, targets=False)
    report["extra"] = {"sampled_hot_path": hot, "sampled_batch": batch}
    report["targets"] = bench._targets([], report["extra"])
    table = bench.format_table(report)
    assert "sampled step, dt=0.05 |u_i|<=5, 20 sampling instants" in table
    assert "simulate_batch dt=0.05 vs its numpy floor" in table and "N=16:" in table
    assert all(start in table for start in TARGETS)


def test_the_boxed_raw_replay_solves_the_controllers_own_qps():
    """Independent reference: the bare OSQP loop's answers are the osqp backend's on the same bounded QPs."""
    from mininav.tools.bench.raw import native_replay
    from mininav.tools.bench.recording import recording_filter

    ctrl = _quiet_controllers()["step_osqp"]
    sc = mn.scenarios.paper("double_integrator")
    rec = recording_filter(ctrl.filter)
    twin = ctrl.replace()
    twin.filter = rec
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            traj = mn.simulate(ctrl, sc.x0, 1.0, dt=0.05)
            for s in sampling_instants(traj, 0.05, 10):
                twin.step(*s)
    finally:
        records = rec.backend.stop()
    assert records and all(lb is not None for (_, _, _, lb, _), _ in records)
    fn, args, kind = native_replay(ctrl.filter, records, [])
    assert kind == "native osqp (update + solve, with the box)"
    for a, ((_, G, h, lb, ub), sol) in zip(args, records, strict=True):
        x = np.asarray(fn(*a).x)
        assert sol is not None
        np.testing.assert_allclose(x, sol, atol=1e-6)  # OSQP's tolerance, both polished
        assert G[0] @ x <= h[0] + 1e-6 and np.all(x >= lb - 1e-6) and np.all(x <= ub + 1e-6)
