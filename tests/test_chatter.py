"""Bounded inputs that chattered in the sampled loop (issue 19, item 5), and the sampled loop's chatter rule.

On the paper's double integrator at dt = 0.1 s inside |u_i| <= 3, with an LQR nominal aimed at the goal,
the held input reversed direction at nearly every sample.  Two causes, both fixed:

* the discrete governor took eq. (19) at the sample (forward Euler) and the test at the next one, so
  tau_{k+1} landed on the tube's edge (V = d_h), where the next rate is 0: the reference moved every
  other sample.  It now takes eq. (19) at the end of the step (backward Euler), which leaves the margin
  d_h - V >= (tau_{k+1} - tau_k) / (c h) at the next sample;
* the QP's answer to a nominal far outside the box is its part along the CLF row, which swung with the
  row from sample to sample.  A controller designed for a period with bounds saturates the nominal to
  the box first (the constraints, hence the guarantee, are the same).

The sampled loop now flags an input that reverses direction at more than half the samples of some 20
consecutive ones (``InputChatterWarning``, ``Trajectory.chatter``).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.core.governor import Governor
from mininav.sim.checks import CHATTER_WINDOW, input_chatter

DT = 0.1
BOX = ([-3.0, -3.0], [3.0, 3.0])
SCENE = mn.scenarios.paper("double_integrator")
GOAL_STATE = np.concatenate([SCENE.path.endpoint, np.zeros(2)])
K = SCENE.system.default_certificate().K


def lqr_to_goal(t, x):
    """The default pair's LQR gain on the error to the goal: ~57 m/s^2 at the start, far outside the box."""
    return K @ (x - GOAL_STATE)


def bounded(nominal, **kw):
    return mn.PathFollowingController(
        SCENE.system, SCENE.path, SCENE.obstacles, nominal=nominal, solver="osqp", bounds=BOX, dt=DT, **kw
    )


def run(ctrl, t_final=30.0):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = mn.simulate(ctrl, SCENE.x0, t_final, sample_dt=DT)  # one row per sampling instant
    return traj, [w for w in caught if issubclass(w.category, mn.ChatterWarning)]


@pytest.mark.parametrize(
    "nominal", [lqr_to_goal, mn.PathNominal(SCENE.system, SCENE.path)], ids=["lqr-to-goal", "path-nominal"]
)
def test_the_bounded_lqr_loop_of_the_issue_no_longer_chatters(nominal):
    traj, chatter = run(bounded(nominal))
    assert traj.success and traj.min_clearance > 0.0
    assert np.all(np.abs(traj.u) <= 3.0 + 1e-12)
    assert np.isfinite(traj.time_to_goal(0.05))
    assert traj.chatter == () and not chatter
    # the rule's own count, per component, stays under the threshold
    for j in range(2):
        assert len(input_chatter(traj.t, traj.u[:, [j]])) == 0


def test_the_governor_leaves_the_backward_euler_margin_at_every_sample():
    """d_h - V >= (tau_k - tau_{k-1}) / (c h) at each sample: the reference never lands on the tube's edge
    (the plant is the exact ZOH model, so the governor's prediction is the next sample itself)."""
    ctrl = bounded(lqr_to_goal)
    traj, _ = run(ctrl, 15.0)
    inside = np.flatnonzero(traj.V <= traj.d)
    k0 = int(inside[0])
    margin = (traj.d - traj.V)[k0 + 1 :]
    step = np.diff(traj.tau)[k0:]
    tol = 1e-9 * max(1.0, float(np.max(traj.d)))
    assert np.all(margin >= step / (ctrl.c * DT) - tol)
    moving = step > 0.0
    assert moving.sum() > 0.9 * np.count_nonzero(traj.tau[k0:-1] < SCENE.path.length)  # no stop-go
    assert np.all(margin[moving] > 0.0)


def test_the_backward_step_keeps_the_reference_moving_on_the_tube_edge():
    """At V = d the forward rate c (d - V) is 0; the backward step advances if the next sample has room."""
    gov = Governor(10.0, 5.0)
    tau = gov.step(1.0, 0.2, 0.2, 0.1, margin=lambda t: 0.1 - (t - 1.0))  # V = d now, room at the next sample
    assert tau > 1.0 and 0.1 - (tau - 1.0) >= (tau - 1.0) / (10.0 * 0.1) - 1e-15
    assert gov.step(1.0, 0.2, 0.2, 0.1, accept=lambda t: True) == 1.0  # the forward (bool) test waits there


def test_a_period_design_filters_the_nominal_saturated_to_the_box():
    ctrl = bounded(None)
    x, tau = np.array([1.198, 0.843, 0.672, -0.236]), 1.816  # a sample of the chattering run, CLF row active
    far = np.array([40.7, 2.9])  # the LQR nominal there
    u_far, _, info_far = ctrl.step(0.0, x, tau, nu=far)
    u_clip, _, info_clip = ctrl.step(0.0, x, tau, nu=np.clip(far, *BOX))
    assert info_clip.active
    assert np.array_equal(u_far, u_clip)  # the answer depends on the saturated nominal only
    assert np.array_equal(info_far.nominal, far)  # the record keeps what was given
    assert info_far.status != "unchanged"  # u is not the nominal given
    assert np.all(np.abs(u_far) <= 3.0)
    # N rows at once: the same answers, row by row
    X = np.array([x, x + 0.05])
    Nu = np.array([far, [-40.0, 2.0]])
    U, _, binfo = ctrl.step_batch(0.0, X, np.array([tau, tau]), Nu)
    for i in range(2):
        u_i, _, info_i = ctrl.step(0.0, X[i], tau, nu=Nu[i])
        np.testing.assert_allclose(U[i], u_i, rtol=1e-12, atol=1e-12)
        assert binfo.status[i] == info_i.status
    np.testing.assert_array_equal(binfo.nominal, Nu)


def test_the_warning_fires_on_a_deliberately_chattering_loop():
    """A nominal that flips sign at every sample: the filter keeps the loop safe, and the input chatters."""

    def flip(t, x):
        return 3.0 * (-1.0) ** round(t / DT) * np.ones(2)

    ctrl = mn.PathFollowingController(
        SCENE.system, SCENE.path, SCENE.obstacles, nominal=flip, solver="osqp", dt=DT
    )
    with pytest.warns(mn.InputChatterWarning, match=r"u\[\d\] reversed direction \d+ times in 20 samples"):
        traj = mn.simulate(ctrl, SCENE.x0, 6.0, sample_dt=0.05)
    assert issubclass(mn.InputChatterWarning, mn.ChatterWarning)
    assert traj.chatter and traj.min_clearance > 0.0
    c = traj.chatter[0]
    assert c.reversals > CHATTER_WINDOW // 2 and c.window == CHATTER_WINDOW and c.total >= c.reversals
    assert c.samples == round(6.0 / DT) + 1  # counted at the sampling instants, not the finer rows


def test_the_rule_is_scale_aware_and_ignores_slow_oscillations():
    k = np.arange(200)
    t = 0.1 * k
    alternating = np.where(k % 2, 1.0, -1.0)
    assert [c.component for c in input_chatter(t, alternating[:, None] * [1e-3, 5.0])] == [0, 1]
    slow = np.sin(2 * np.pi * k / 5.0)  # a period of 5 samples: 8 reversals in 20
    assert input_chatter(t, slow[:, None]) == []
    # flips of a negligible component (below a tenth of its largest value) do not count
    noisy = np.concatenate([[50.0], 1e-3 * alternating[1:]])
    assert input_chatter(t, noisy[:, None]) == []
    assert input_chatter(t[:10], alternating[:10, None]) == []  # shorter than a window
