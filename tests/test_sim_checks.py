"""The simulator checks its own answer: promises re-checked on every run, nothing silent.

Each defect here was reproduced on the code before the check existed: a collision between the
recorded rows reported as a positive clearance, a tube left without a word, fallbacks on every
call with no warning, and a crash when the integrator failed before a window's first sample.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.sim.checks import TUBE_RTOL, check_promises

SCENE = mn.scenarios.paper("double_integrator")


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*args, **kwargs)


def _quiet_runtime(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fn(*args, **kwargs)


def test_a_collision_between_coarse_rows_is_seen_and_breaks_the_run():
    """A safe level that lies (d = 100 everywhere) lets the explicit law cut a corner into a circle.

    With rows every 1.3 s the rows alone show a positive clearance; the check grid between them
    (1 ms of dense output) finds the collision, min_clearance reports it, and the run fails.
    """
    ctrl = SCENE.controller(solver=None, safe_level=lambda x, ze: 100.0)
    with pytest.warns(
        mn.SimulationCheckWarning, match=r"clearance: the output is inside an obstacle at t = 1\.8"
    ):
        traj = mn.simulate(ctrl, SCENE.x0, 20.0, sample_dt=1.3)
    assert np.min(traj.clearance) > 0.1  # what the rows alone would have said
    assert traj.between_clearance < -0.1
    assert traj.min_clearance == traj.between_clearance
    assert not traj.success and [b.promise for b in traj.broken] == ["clearance"]
    assert "broken: clearance" in traj.message


def test_without_the_check_grid_only_the_rows_are_judged():
    ctrl = SCENE.controller(solver=None, safe_level=lambda x, ze: 100.0)
    traj = _quiet(mn.simulate, ctrl, SCENE.x0, 20.0, sample_dt=1.3, check_dt=None)
    assert traj.between_clearance == np.inf and traj.min_clearance > 0.1 and traj.success


def test_leaving_the_tube_after_entering_it_breaks_the_run():
    """A level that collapses past x = 2 cannot be kept: the run says when the tube was left."""
    real = SCENE.controller(solver=None).level

    def level(x, ze):
        return real(x, ze) if ze[0] < 2.0 else 1e-6

    ctrl = SCENE.controller(solver=None, safe_level=level)
    with pytest.warns(mn.SimulationCheckWarning, match=r"tube: the state left the safe tube at t = "):
        traj = mn.simulate(ctrl, SCENE.x0, 20.0)
    assert not traj.success and [b.promise for b in traj.broken] == ["tube"]
    t_left = traj.broken[0].time
    k = int(np.searchsorted(traj.t, t_left))
    assert traj.V[k] > traj.d[k] * (1 + TUBE_RTOL) and np.all(traj.V[:k] <= traj.d[:k] * (1 + TUBE_RTOL))


def test_the_promise_checks_on_synthetic_runs():
    t = np.linspace(0.0, 1.0, 11)
    V = np.full(11, 0.5)
    d = np.ones(11)
    tau = np.linspace(0.0, 1.0, 11)
    clr = np.ones(11)
    assert check_promises(t, V, d, tau, clr) == []
    tau_bad = tau.copy()
    tau_bad[6] -= 0.2
    (b,) = check_promises(t, V, d, tau_bad, clr)
    assert b.promise == "tau" and b.time == pytest.approx(0.6)
    V_out = V.copy()
    V_out[0] = 2.0  # outside at the start is allowed (Fig. 3): the governor waits
    assert check_promises(t, V_out, d, tau, clr) == []
    V_out[8] = 1.01
    (b,) = check_promises(t, V_out, d, tau, clr)
    assert b.promise == "tube" and b.time == pytest.approx(0.8)
    # Only the listed rows carry the tube promise (a sampled loop's instants).
    assert check_promises(t, V_out, d, tau, clr, tube_rows=np.array([0, 2, 4, 6, 10])) == []
    (b,) = check_promises(t, V, d, tau, clr, fine_t=np.array([0.55]), fine_clearance=np.array([-0.01]))
    assert b.promise == "clearance" and b.time == pytest.approx(0.55)


@pytest.mark.parametrize("dt", [None, 0.01])
def test_silent_fallbacks_now_warn_with_the_count_and_the_code(dt):
    """A nominal of the wrong signature fell back on every call, and the run looked fine."""
    pd = SCENE.nominal()
    ctrl = SCENE.controller(solver="osqp", nominal=lambda t, x: pd(t, x) if t < 1.0 else [np.nan, 0.0])
    with pytest.warns(mn.FallbackWarning, match=r"control step\(s\) fell back .* nominal_nonfinite \(\d+\)"):
        traj = mn.simulate(ctrl, SCENE.x0, 3.0, dt=dt)
    assert set(traj.fallback_reasons) == {"nominal_nonfinite"} and traj.fallback_count > 0


def test_a_sound_run_warns_of_nothing_and_succeeds():
    ctrl = SCENE.controller(solver="osqp", nominal=SCENE.nominal())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        traj = mn.simulate(ctrl, SCENE.x0, 20.0)
    assert traj.success and traj.broken == () and np.isfinite(traj.between_clearance)
    assert traj.between_clearance >= traj.min_clearance > 0.15


class _Dies(mn.ControlAffineSystem):
    """``x1' = x1^2`` from ``x1 = 1 / 0.9``: the state escapes to infinity at t = 0.9 s."""

    def __init__(self):
        super().__init__(f=self.f, g=self.g, h=self.h, n=2, m=1, p=2)

    def f(self, x):
        return np.array([x[0] * x[0], 0.0])

    def g(self, x):
        return np.zeros((2, 1))

    def h(self, x):
        return x.copy()


def test_an_integrator_that_fails_before_the_first_sample_returns_a_failed_trajectory():
    """It crashed with AttributeError: 'list' object has no attribute 'T'."""
    system = _Dies()
    cert = _ZeroCert(system)
    path = mn.Path.polyline([[1.0, 0.0], [2.0, 0.0]])
    with pytest.warns(mn.CertificateWarning, match="unchecked"):  # V rises here: the check would refuse it
        ctrl = mn.PathFollowingController(
            system,
            path,
            mn.Circles([[0.5, 2.0]], [0.3]),
            certificate=cert,
            solver=None,
            check_certificate=False,
        )
    with pytest.warns(mn.SimulationCheckWarning, match="did not reach t_final"):
        # Windows of 0.25 s and rows every 0.5 s: the window [0.75, 1] holds no row, and fails in it.
        traj = _quiet_runtime(
            mn.simulate,
            ctrl,
            np.array([1.0 / 0.9, 0.0]),  # escapes at t = 0.9 s
            2.0,
            sample_dt=0.5,
            window=0.25,
            method="RK45",
            rhs_budget=10**7,
        )
    assert not traj.success and "integrator failed in [0.75, 1]" in traj.message
    assert traj.t.tolist() == [0.0, 0.5] and np.all(np.isfinite(traj.x))


class _ZeroCert(mn.Certificate):
    certified = False

    def __init__(self, system):
        self.system = system

    def evaluate(self, x, ze):
        e = x - ze
        return float(e @ e), 2.0 * e, np.zeros(1)

    def radial_level(self, r):
        return r * r
