"""Sampled-data mode: zero-order hold of period dt, the plant integrated exactly between samples.

Most tests here run *today's loop*: a controller designed for continuous time
(dt=None) held over dt as given (``simulate_sampled(..., redesign=False)``),
the negative control of tests/test_sampled_design.py, where the controller
designed for its period is tested.  Its margin degrades with dt: measured on the paper scenes by
``python examples/sampled_dt.py`` (largest safe dt: DI explicit LQR 0.061 s,
where the sampled LQR loses stability; DI filtered PD 0.118 s; EU explicit
backstepping 0.561 s; EU filtered go-to-goal 0.0296 s; the table is in
:mod:`mininav.sampled`).
These tests check the hold itself, convergence to the continuous loop as
dt -> 0, and the trend of the margin with dt, on short horizons.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.sim import simulate_sampled

DI_SCENE = mn.scenarios.paper("double_integrator")
EU_SCENE = mn.scenarios.paper("extended_unicycle")


def _run(scene, t_final, dt=None, **opts):
    """The continuous loop (dt=None), or today's sampled loop: the dt=None controller held as given."""
    design = opts.pop("dt_design", None)
    ctrl = scene.controller(dt=design, **opts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        # These loops are held as designed for continuous time, and some break their promises on
        # purpose: the tests judge them by traj.broken, which the warning lists.
        warnings.simplefilter("ignore", mn.SimulationCheckWarning)
        if dt is None:
            return ctrl, mn.simulate(ctrl, scene.x0, t_final)
        return ctrl, simulate_sampled(ctrl, scene.x0, t_final, dt=dt, redesign=False)


def _sample_rows(traj, per_hold):
    return np.append(np.arange(0, len(traj.t) - 1, per_hold), len(traj.t) - 1)


def test_hold_is_exact_for_the_double_integrator():
    """Within a hold, p(s) = p_k + v_k s + u_k s^2 / 2 and v(s) = v_k + u_k s, to rounding."""
    ctrl, traj = _run(DI_SCENE, 3.0, dt=0.05, solver=None)
    assert traj.mode == "sampled"
    assert len(traj.t) == 60 * 5 + 1  # 5 rows per hold (sample_dt = 0.01), and t_final
    for k in range(0, 60, 7):
        rows = slice(5 * k, 5 * k + 6)  # the hold and the next sample
        t, x, u = traj.t[rows], traj.x[rows], traj.u[5 * k]
        s = (t - t[0])[:, None]
        p = x[0, :2] + x[0, 2:] * s + 0.5 * u * s**2
        v = x[0, 2:] + u * s
        np.testing.assert_allclose(x[:, :2], p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(x[:, 2:], v, rtol=0, atol=1e-12)
        assert np.all(traj.u[5 * k : 5 * k + 5] == u)  # held


def test_hold_is_exact_for_the_extended_unicycle():
    """With a, q held: v and w are linear in s and theta quadratic (DOP853 between the samples)."""
    ctrl, traj = _run(EU_SCENE, 2.0, dt=0.04, solver=None)
    for k in range(0, 50, 6):
        rows = slice(4 * k, 4 * k + 5)
        t, x, (a, q) = traj.t[rows], traj.x[rows], traj.u[4 * k]
        s = t - t[0]
        np.testing.assert_allclose(x[:, 3], x[0, 3] + a * s, rtol=0, atol=1e-9)
        np.testing.assert_allclose(x[:, 4], x[0, 4] + q * s, rtol=0, atol=1e-9)
        np.testing.assert_allclose(x[:, 2], x[0, 2] + x[0, 4] * s + 0.5 * q * s**2, rtol=0, atol=1e-9)


def test_inputs_and_tau_follow_the_controller_at_the_samples():
    ctrl, traj = _run(DI_SCENE, 5.0, dt=0.02, solver="osqp", nominal=DI_SCENE.nominal(), dt_design=0.02)
    rows = _sample_rows(traj, 2)
    for i in rows[::25]:
        u, tau_dot, info = ctrl.step(traj.t[i], traj.x[i], traj.tau[i])
        np.testing.assert_allclose(traj.u[i], u, rtol=1e-9, atol=1e-12)  # OSQP warm start: ulps
        assert traj.status[i] == info.status
        if i + 2 < len(traj.t):  # the held rate, over the hold
            assert traj.tau[i + 2] == pytest.approx(min(traj.tau[i] + 0.02 * tau_dot, 2 * ctrl.path.length))
    assert np.all(np.diff(traj.tau) >= 0.0)
    assert traj.tau.max() <= 2 * ctrl.path.length


def test_tau_is_clipped_to_2T_with_a_long_hold():
    """A held rate could overshoot 2T only if dt > 1 s; the clip keeps tau in [0, 2T] (Remark 4)."""
    ctrl = DI_SCENE.controller(solver=None)
    T = ctrl.path.length
    traj = mn.simulate(ctrl, np.array([5.0, 1.0, 0.0, 0.0]), 6.0, tau0=1.9 * T, dt=2.0)
    assert traj.tau.max() == 2 * T
    assert np.all(np.diff(traj.tau) >= 0.0)


def test_sampled_converges_to_the_continuous_loop_as_dt_shrinks():
    _, cont = _run(DI_SCENE, 8.0, solver=None)
    errs = []
    for dt in (0.04, 0.02, 0.01):
        _, samp = _run(DI_SCENE, 8.0, dt=dt, solver=None)
        idx = np.minimum(np.searchsorted(samp.t, cont.t - 1e-9), len(samp.t) - 1)
        np.testing.assert_allclose(samp.t[idx], cont.t, atol=1e-9)
        errs.append(float(np.max(np.abs(samp.x[idx, :2] - cont.x[:, :2]))))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 5e-3
    assert errs[0] / errs[2] > 2.5  # roughly first order in dt


@pytest.mark.parametrize(
    "opts", [dict(solver=None), dict(solver="osqp", nominal=DI_SCENE.nominal())], ids=["explicit", "filtered"]
)
def test_a_small_dt_keeps_the_paper_scene_safe(opts):
    """dt = 0.01 s: safe, converged, and the tube holds, as in continuous time."""
    _, traj = _run(DI_SCENE, 25.0, dt=0.01, **opts)
    _, cont = _run(DI_SCENE, 25.0, **opts)
    assert traj.min_clearance > 0.0
    assert traj.min_clearance == pytest.approx(cont.min_clearance, abs=2e-3)
    assert traj.tube_violation() <= 0.0
    assert traj.final_error < 0.01
    assert traj.fallback_count == 0


def test_the_margin_degrades_as_dt_grows_double_integrator():
    """Filtered PD: the tube holds at small dt and is violated more and more as dt grows; the
    explicit LQR's sampled loop turns unstable near dt = 0.062 s (its poles reach -32 1/s)."""
    pd = dict(solver="osqp", nominal=DI_SCENE.nominal())
    runs = [_run(DI_SCENE, 15.0, dt=dt, **pd)[1] for dt in (0.01, 0.05, 0.1)]
    viol = [r.tube_violation() for r in runs]
    assert viol[0] < 0.0 < viol[1] < viol[2]
    assert runs[0].broken == () and all("tube" in _promises(r) for r in runs[1:])  # flagged, not silent
    _, fine = _run(DI_SCENE, 15.0, dt=0.03, solver=None)
    _, coarse = _run(DI_SCENE, 15.0, dt=0.08, solver=None)
    assert fine.min_clearance > 0.35 and fine.success
    assert coarse.min_clearance < 0.0  # collides
    assert not coarse.success and "clearance" in _promises(coarse)


def test_a_diverged_sampled_loop_stops_and_says_so():
    """Past the LQR's sampling limit the loop blows up: the run stops with success=False."""
    _, traj = _run(DI_SCENE, 60.0, dt=0.08, solver=None)
    assert not traj.success
    assert "the sampled loop diverged at t = " in traj.message
    assert traj.t[-1] < 60.0
    assert np.all(np.isfinite(traj.x))


def test_the_margin_degrades_as_dt_grows_extended_unicycle():
    """Backstepping: the tube holds at dt = 0.05 s; at dt = 0.3 s W exceeds d by far."""
    _, small = _run(EU_SCENE, 20.0, dt=0.05, solver=None)
    _, large = _run(EU_SCENE, 20.0, dt=0.3, solver=None)
    assert small.min_clearance > 0.2
    assert small.tube_violation() < 1e-3
    assert large.tube_violation() > 0.1
    assert large.tube_violation() > 100 * max(small.tube_violation(), 1e-6)
    assert "tube" in _promises(large) and not large.success


def _promises(traj) -> list[str]:
    return [b.promise for b in traj.broken]
