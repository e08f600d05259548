"""The reference runs of NOTES.md on the reconstructed Fig. 1 scene (c = 10)."""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mininav as mn


def unfiltered_clearance(sc, t_end):
    """Integrate the plant under the naive nominal alone (no mininav controller)."""
    nu = sc.nominal()
    sol = solve_ivp(
        lambda t, x: sc.system.f(x) + sc.system.g(x) @ nu(t, x),
        (0, t_end),
        sc.x0,
        max_step=0.01,
        rtol=1e-9,
        atol=1e-12,
    )
    return sc.obstacles.distance(sol.y[:2].T), sol.y[:, -1]


@pytest.fixture(scope="module")
def di_explicit():
    sc = mn.scenarios.paper("double_integrator")
    ctrl = sc.controller(solver=None)
    return sc, ctrl, mn.simulate(ctrl, sc.x0, 60.0)


def test_double_integrator_explicit_law_reproduces_NOTES(di_explicit):
    sc, ctrl, tr = di_explicit
    assert tr.success and tr.fallback_count == 0
    assert tr.time_to_goal(0.01, stay=False) == pytest.approx(20.6, abs=0.2)
    assert tr.min_clearance == pytest.approx(0.361, abs=0.002)
    assert tr.time_tau_reached() == pytest.approx(16.5, abs=0.3)
    assert tr.first_in_tube() == 0.0
    assert tr.tube_violation() <= 1e-9  # V <= d holds throughout
    assert tr.final_error < 1e-6
    assert np.all(np.diff(tr.tau) >= 0) and tr.tau.max() <= 2 * sc.path.length + 1e-9


def test_double_integrator_V_nonincreasing_while_tau_rests(di_explicit):
    # With tau fixed (tau' = 0) V decreases along the explicit law (eq. 8).
    _, _, tr = di_explicit
    still = np.flatnonzero(np.diff(tr.tau) == 0)
    still = still[still > 0]
    assert len(still) > 100
    assert np.all(np.diff(tr.V)[still] <= 1e-12)


def test_unfiltered_pd_collides():
    # Negative control: the naive PD of the acceptance criteria, with no filter, hits (4, 1).
    sc = mn.scenarios.paper("double_integrator")
    clearance, x_end = unfiltered_clearance(sc, 20.0)
    assert clearance.min() == pytest.approx(-0.159, abs=0.005)
    assert np.linalg.norm(x_end[:2] - sc.path.endpoint) < 0.01  # it gets there, through the obstacle


@pytest.fixture(scope="module")
def eu_backstepping():
    sc = mn.scenarios.paper("extended_unicycle")
    ctrl = sc.controller(solver=None)
    with pytest.warns(mn.OutsideTubeWarning):
        tr = mn.simulate(ctrl, sc.x0, 90.0)
    return sc, ctrl, tr


def test_extended_unicycle_backstepping_with_d_rot(eu_backstepping):
    sc, ctrl, tr = eu_backstepping
    assert tr.success and tr.fallback_count == 0
    assert tr.min_clearance > 0.2  # NOTES: 0.231
    assert tr.min_clearance == pytest.approx(0.231, abs=0.01)
    assert tr.time_tau_reached() < 90.0
    assert tr.tube_violation() <= 1e-7  # W <= d_rot holds once it holds
    assert tr.time_to_goal(0.01, stay=False) == pytest.approx(79.0, abs=3.0)


def test_extended_unicycle_with_a_light_velocity_weight_reaches_the_goal_in_under_15_s():
    """Issue 21's goal on the paper's scene: ``mu = 0.01`` (``W = V + mu/2 |e|^2``) and ``c = 1000``
    reach ``|z - s*| < 0.05`` for good at 10.9 s (measured), in the tube and clear of the circles;
    the paper's weight with the same ``c`` is not yet within 0.05 m at 20 s (it crawls at 0.19 m/s)."""
    sc = mn.scenarios.paper("extended_unicycle")
    light = sc.controller(certificate=mn.ExtendedUnicycleCertificate(mu=0.01), c=1000.0)
    tr = mn.simulate(light, sc.x0, 20.0)  # it starts in its tube: the start's speed error weighs less
    assert tr.success and tr.fallback_count == 0
    assert tr.min_clearance > 0.15  # measured 0.200
    assert tr.tube_violation() <= 1e-7
    assert tr.time_to_goal(0.05) <= 15.0
    paper = sc.controller(c=1000.0)
    with pytest.warns(mn.OutsideTubeWarning):
        slow = mn.simulate(paper, sc.x0, 20.0)
    assert slow.success and not slow.time_to_goal(0.05) <= 20.0  # NaN: not there


def test_extended_unicycle_starts_outside_the_tube_and_tau_waits(eu_backstepping):
    sc, ctrl, tr = eu_backstepping
    assert tr.V[0] == pytest.approx(0.891, abs=1e-3)  # NOTES: W(x0) = 0.891
    entered = tr.first_in_tube()
    assert entered > 0.0
    assert np.all(tr.tau[tr.t < entered] == 0.0)
    assert tr.tau[-1] > 0


def test_paper_law_with_heading_dependent_level_starts_as_in_fig_3():
    sc = mn.scenarios.paper("extended_unicycle_paper")
    ctrl = sc.controller(solver=None)
    V0, d0 = ctrl.tube(sc.x0, 0.0)
    assert V0 == pytest.approx(0.891, abs=1e-3)
    assert d0 == pytest.approx(0.259, abs=2e-3)  # eq. 30 at theta = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        tr = mn.simulate(ctrl, sc.x0, 30.0)
    assert tr.first_in_tube() == pytest.approx(0.5, abs=0.15)  # "tau waits at 0 until about t = 0.5 s"
    assert tr.min_clearance > 0.25
    assert tr.tube_violation() <= 1e-7


@pytest.mark.slow
def test_paper_law_full_run_reproduces_NOTES():
    sc = mn.scenarios.paper("extended_unicycle_paper")
    ctrl = sc.controller(solver=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        tr = mn.simulate(ctrl, sc.x0, 330.0)
    assert tr.min_clearance == pytest.approx(0.286, abs=0.01)
    assert tr.time_to_goal(0.01, stay=False) == pytest.approx(309.0, abs=10.0)


def test_unfiltered_go_to_goal_collides():
    sc = mn.scenarios.paper("extended_unicycle")
    clearance, _ = unfiltered_clearance(sc, 15.0)
    assert clearance.min() < -0.05  # NOTES: -0.148 with its go-to-goal law; ours reaches -0.087
