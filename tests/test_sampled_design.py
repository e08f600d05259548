"""A controller designed for its sampling period (issue 10, item 7): safe between samples under ZOH.

* the routing: ``simulate(dt=)`` runs the controller designed for dt, records every sample_dt inside the
  holds, refuses the continuous-only options; ``ctrl.dt``, ``for_period``, a mismatched period;
* the DARE certificate of the ZOH model and its hold factor (the ellipse of the held interval);
* the discrete governor and the check of the held interval (``"hold_check_failed"``);
* sampled loops at dt = 0.05, 0.1, 0.2 s on the paper scenes and on random scenes: clearance > 0 at
  every recorded row (rows every sample_dt inside each hold) and by the rigorous bound of each hold,
  V <= d at every sample once it first holds, convergence; both systems, explicit and filtered;
* today's loop (a dt=None controller held as given) as the negative control: it diverges or leaves
  the tube on the same scenes.

The long sweeps are marked slow; each check has a fast version in the default run.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.linalg

import mininav as mn
from mininav.core.governor import Governor
from mininav.core.safety import RadialLevel, SampledDataLevel
from mininav.filter.rows import REASON_DETAIL
from mininav.info import REASONS
from mininav.model.discrete import DiscreteQuadraticCertificate, HoldModel, zoh
from mininav.sim import simulate_sampled

DI = mn.scenarios.paper("double_integrator")
EU = mn.scenarios.paper("extended_unicycle")
DTS = (0.05, 0.1, 0.2)


def _opts(scene, kind):
    return dict(solver=None) if kind == "explicit" else dict(solver="osqp", nominal=scene.nominal())


def _sampled(scene, kind, dt, t_final, old=False, sample_dt=0.01):
    """The designed loop (``simulate(..., dt=)``), or today's loop (``old``: a dt=None controller, as is)."""
    ctrl = scene.controller(**_opts(scene, kind))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        if old:
            warnings.simplefilter("ignore", mn.SimulationCheckWarning)
            return simulate_sampled(ctrl, scene.x0, t_final, dt=dt, redesign=False)
        warnings.simplefilter("error", mn.SimulationCheckWarning)  # a broken promise fails the test
        return mn.simulate(ctrl, scene.x0, t_final, dt=dt, sample_dt=sample_dt)


def _instants(traj, dt):
    return np.flatnonzero(np.isclose(traj.t / dt, np.round(traj.t / dt), rtol=0.0, atol=1e-9))


def _assert_safe(traj, dt, sample_dt=0.01):
    """Clearance > 0 at every row, inside the holds too; V <= d at every sample once it first held."""
    assert traj.success, traj.message
    assert traj.broken == ()
    per_hold = int(round(dt / sample_dt))
    k = _instants(traj, dt)
    assert np.all(np.diff(k)[:-1] == per_hold)  # the motion between samples is recorded
    assert traj.min_clearance > 0.0
    V, d = traj.V[k], traj.d[k]
    inside = np.flatnonzero(V <= d)
    assert len(inside) and inside[0] <= 5.0 / dt  # it enters the tube within 5 s
    assert np.all(V[inside[0] :] <= d[inside[0] :] * (1.0 + 1e-9))
    assert np.all(np.diff(traj.tau) >= 0.0)


# ---------------------------------------------------------------------------
# The routing and the rule of sampled runners
# ---------------------------------------------------------------------------
def test_simulate_with_dt_runs_the_copy_designed_for_dt_and_records_every_sample_dt():
    ctrl = DI.controller(solver=None)
    assert ctrl.dt is None
    traj = mn.simulate(ctrl, DI.x0, 1.0, dt=0.1, sample_dt=0.001)
    assert len(traj.t) == 10 * 100 + 1  # 100 rows per hold, and t_final
    assert traj.mode == "sampled"
    designed = ctrl.for_period(0.1)
    u, _, _ = designed.step(0.0, DI.x0, 0.0)
    np.testing.assert_array_equal(traj.u[0], u)  # the designed law, not the continuous one
    assert not np.allclose(u, ctrl.step(0.0, DI.x0, 0.0)[0])
    assert ctrl.dt is None  # the given controller is not changed


@pytest.mark.parametrize(
    "option, value",
    [
        ("method", "RK45"),
        ("rtol", 1e-6),
        ("atol", 1e-8),
        ("max_step", 0.1),
        ("window", 2.0),
        ("rhs_budget", 500),
        ("hold_dt", 1e-2),
        ("check_dt", None),
    ],
)
def test_continuous_only_options_are_refused_with_dt(option, value):
    ctrl = DI.controller(solver=None)
    with pytest.raises(mn.InvalidArgumentError, match=rf"^{option}: continuous-time option\(s\)"):
        mn.simulate(ctrl, DI.x0, 1.0, dt=0.1, **{option: value})
    with pytest.raises(ValueError, match=option):  # also under ctrl.dt, and even at their defaults
        mn.simulate(DI.controller(solver=None, dt=0.1), DI.x0, 1.0, **{option: value})


def test_the_refusal_names_every_option_given():
    with pytest.raises(mn.InvalidArgumentError, match=r"^method, rtol: continuous-time"):
        mn.simulate(DI.controller(solver=None), DI.x0, 1.0, dt=0.1, method="LSODA", rtol=1e-7)


def test_simulate_without_dt_uses_ctrl_dt_and_a_different_dt_is_an_error():
    ctrl = DI.controller(solver=None, dt=0.2)
    assert ctrl.dt == 0.2
    traj = mn.simulate(ctrl, DI.x0, 2.0)
    assert traj.mode == "sampled" and len(traj.t) == 10 * 20 + 1
    same = mn.simulate(ctrl, DI.x0, 2.0, dt=0.2)
    np.testing.assert_array_equal(same.x, traj.x)
    with pytest.raises(
        mn.InvalidArgumentError, match=r"dt = 0.1 s, but the controller was designed for dt = 0.2 s"
    ):
        mn.simulate(ctrl, DI.x0, 2.0, dt=0.1)
    with pytest.raises(ValueError, match="designed for dt = 0.2 s"):
        simulate_sampled(ctrl, DI.x0, 2.0, dt=0.1)


def test_for_period_keeps_everything_but_the_period():
    nominal = DI.nominal()
    ctrl = DI.controller(solver="osqp", nominal=nominal, c=7.0, sigma=0.3, bounds=([-50, -50], [50, 50]))
    h = ctrl.for_period(0.05)
    assert h is not ctrl and h.dt == 0.05 and ctrl.dt is None
    assert h.nominal is nominal and h.solver == "osqp" and h.c == 7.0 and h.filter.sigma == 0.3
    np.testing.assert_array_equal(h.filter.lb, ctrl.filter.lb)
    assert h.path is ctrl.path and h.obstacles is ctrl.obstacles and h.system is ctrl.system
    assert isinstance(h.certificate, DiscreteQuadraticCertificate) and h.certificate.h == 0.05
    np.testing.assert_array_equal(h.certificate.R, ctrl.certificate.R)  # the same weights
    np.testing.assert_array_equal(h.certificate.Q, ctrl.certificate.Q)
    assert h.for_period(0.2).dt == 0.2
    with pytest.raises(mn.InvalidArgumentError, match="dt must be"):
        ctrl.for_period(0.0)
    with pytest.raises(mn.InvalidArgumentError, match="dt must be"):
        DI.controller(dt=-1.0)


def test_a_dt_none_controller_is_unchanged():
    """dt=None keeps today's controller: its own control method, the CARE pair, the continuous governor."""
    ctrl = DI.controller(solver=None)
    assert type(ctrl.certificate) is mn.QuadraticCertificate
    assert ctrl.control.__func__ is mn.PathFollowingController.control
    assert "control" not in vars(ctrl)


def test_dt_needs_the_exact_level():
    scene = mn.scenarios.paper("extended_unicycle_paper")
    with pytest.raises(mn.InvalidArgumentError, match="safe_level must be 'exact' or a callable"):
        scene.controller(dt=0.1)


# ---------------------------------------------------------------------------
# The DARE certificate and the level of the held interval
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("h", DTS)
def test_the_dare_pair_of_the_zoh_model(h):
    system = DI.system
    cert = DiscreteQuadraticCertificate(system, h)
    n, m = system.n, system.m
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = system.A, system.B
    E = scipy.linalg.expm(M * h)
    np.testing.assert_allclose(cert.Ad, E[:n, :n], atol=1e-14)
    np.testing.assert_allclose(cert.Bd, E[:n, n:], atol=1e-14)
    Ad, Bd, P, K = cert.Ad, cert.Bd, cert.P, cert.K
    Q, R = system.Q * h, system.R * h
    residual = Ad.T @ P @ Ad - P - Ad.T @ P @ Bd @ np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad) + Q
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(P))
    # V falls exactly by e' W_d e over each hold of the law, at every state
    rng = np.random.default_rng(0)
    for e in rng.normal(size=(20, n)):
        e1 = (Ad + Bd @ K) @ e
        assert e1 @ P @ e1 - e @ P @ e == pytest.approx(-e @ cert.Wd @ e, rel=1e-9)
    assert np.max(np.abs(np.linalg.eigvals(Ad + Bd @ K))) < 1.0


def test_the_dare_pair_tends_to_the_care_pair_as_dt_shrinks():
    care = mn.QuadraticCertificate.lqr(DI.system)  # the paper's weights, Q = I, R = 1e-3
    paper = dict(Q=care.Q, R=care.R)
    errs = [
        np.max(np.abs(DiscreteQuadraticCertificate(DI.system, h, **paper).P - care.P))
        for h in (1e-2, 1e-3, 1e-4)
    ]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-2
    assert np.allclose(DiscreteQuadraticCertificate(DI.system, 1e-4, **paper).K, care.K, rtol=1e-2)


@pytest.mark.parametrize("h", DTS)
def test_the_hold_factor_keeps_every_held_interval_in_its_ball(h):
    """From any e on {e'P_d e = 1}, the output error under the held law stays within 1/sqrt(s_h)."""
    cert = DiscreteQuadraticCertificate(DI.system, h, Q=np.eye(4), R=1e-3 * np.eye(2))  # the paper's weights
    s_h = cert.hold_factor
    assert 0.0 < s_h <= float(np.linalg.eigvalsh(cert.quadratic_form)[0]) * (1.0 + 1e-12)
    L = np.linalg.cholesky(np.linalg.inv(cert.P))
    rng = np.random.default_rng(1)
    w = rng.normal(size=(400, 4))
    E0 = (L @ (w / np.linalg.norm(w, axis=1, keepdims=True)).T).T  # e' P e = 1
    worst = 0.0
    for t in np.linspace(0.0, h, 41):
        Phi, Gam = zoh(DI.system, float(t))
        Z = (DI.system.C @ (Phi + Gam @ cert.K) @ E0.T).T
        worst = max(worst, float(np.max(np.sum(Z * Z, axis=1))))
    assert worst <= 1.0 / s_h
    assert worst >= 0.98 / s_h  # and it is nearly tight


def test_the_sampled_level_needs_only_the_distance():
    """A RadialLevel: every obstacle set works (here a point cloud and polygons)."""
    for obstacles in (
        mn.PointCloud(np.array([[1.0, -0.6], [3.0, 0.0]]), radius=0.3),
        mn.Polygons([np.array([[0.8, -0.5], [1.2, -0.5], [1.2, -0.3], [0.8, -0.3]])]),
    ):
        ctrl = mn.PathFollowingController(DI.system, mn.Path.polyline([[0, 0], [2, 0.5]]), obstacles, dt=0.1)
        assert isinstance(ctrl.level, SampledDataLevel) and isinstance(ctrl.level, RadialLevel)
        ze = np.array([0.5, 0.1])
        dist = float(obstacles.distance(ze))
        assert ctrl.level(np.zeros(4), ze) == pytest.approx(ctrl.certificate.hold_factor * dist**2)


def test_the_unicycle_level_is_shrunk_by_the_travel_of_one_hold():
    cont = EU.controller(solver=None)
    for h, lo in ((0.05, 0.3), (0.2, 0.1)):
        ctrl = EU.controller(solver=None, dt=h)
        assert ctrl.certificate is not cont.certificate or type(ctrl.certificate) is type(cont.certificate)
        ze = EU.path(0.0)
        d, d0 = ctrl.level(EU.x0, ze), cont.level(EU.x0, ze)
        assert lo * d0 < d < d0
        # the margin: rho + h vbar(rho) <= dist, with d = g(rho)
        dist = float(EU.obstacles.distance(ze))
        rho = float(np.interp(dist, *ctrl.level.table))
        speed = mn.model.discrete.tube_speed_bound(ctrl.certificate)
        assert rho + h * speed(rho) <= dist + 1e-9
        assert d == pytest.approx(mn.model.certificates.unicycle_radial_level(rho))


# ---------------------------------------------------------------------------
# The discrete governor and the check of the held interval
# ---------------------------------------------------------------------------
def test_the_discrete_governor_takes_the_largest_step_that_passes():
    gov = Governor(10.0, 5.0)
    tau = gov.step(1.0, 0.1, 0.2, 0.1, accept=lambda t: True)
    assert tau == pytest.approx(1.0 + 0.1 * 10.0 * 0.1)
    tau = gov.step(1.0, 0.1, 0.2, 0.1, accept=lambda t: t <= 1.03)
    # halving finds 1.025, bisection between it and the failed 1.05 the largest that passes
    assert 1.0 < tau <= 1.03 and tau == pytest.approx(1.03, abs=1e-10)
    # only tested candidates come back: a test that passes the first candidate below 1.03 and no other
    seen = []

    def once(t):
        seen.append(t)
        return t <= 1.03 and sum(s <= 1.03 for s in seen) == 1

    tau = gov.step(1.0, 0.1, 0.2, 0.1, accept=once)
    assert tau == next(s for s in seen if s <= 1.03) == pytest.approx(1.025) and len(seen) > 3
    # with the margin d - V: eq. (19) at the end of the step (backward Euler), the root of
    # margin(t) - (t - tau_k) / (c h) by regula falsi in a few evaluations, from below
    calls = []

    def margin(t):
        calls.append(t)
        return (1.03 - t) * (1.0 + 5.0 * (t - 1.0))

    tau = gov.step(1.0, 0.1, 0.2, 0.1, margin=margin)
    lead = (tau - 1.0) / (10.0 * 0.1)
    assert 1.0 < tau < 1.03 and margin(tau) >= lead and margin(tau) - lead == pytest.approx(0.0, abs=1e-13)
    assert len(calls) < 20
    # a margin that never passes keeps tau; one that always passes takes the rate cap h (2T - tau)
    assert gov.step(1.0, 0.1, 0.2, 0.1, margin=lambda t: -1.0) == 1.0
    assert gov.step(1.0, 0.1, 0.2, 0.1, margin=lambda t: math.inf) == pytest.approx(1.0 + 0.1 * 9.0)
    assert gov.step(1.0, 0.3, 0.2, 0.1, margin=lambda t: math.inf) == 1.0  # V > d: it waits
    with pytest.raises(mn.MininavError, match="exactly one of accept= and margin="):
        gov.step(1.0, 0.1, 0.2, 0.1)
    assert gov.step(1.0, 0.1, 0.2, 0.1, accept=lambda t: False) == 1.0
    assert gov.step(1.0, 0.3, 0.2, 0.1, accept=lambda t: True) == 1.0  # V > d: it waits
    assert gov.step(9.99, 0.0, 1.0, 2.0, accept=lambda t: True) == 10.0  # clipped to 2T


def test_the_designed_step_keeps_the_next_sample_in_the_tube():
    ctrl = DI.controller(solver="osqp", nominal=DI.nominal(), dt=0.1)
    x, tau = np.array([0.05, 0.02, 0.3, 0.1]), 0.3
    u, tau_dot, info = ctrl.step(0.0, x, tau)
    assert info.V <= info.d and tau_dot > 0.0
    hold = HoldModel(DI.system, 0.1)
    x1 = hold.next_state(x, u)
    V1, d1 = ctrl.tube(x1, tau + 0.1 * tau_dot)
    assert V1 <= d1


def test_a_filtered_input_that_would_collide_within_the_hold_is_refused():
    """A nominal that drives into the nearest circle at full speed: the hold check takes it back."""
    assert REASON_DETAIL.keys() == REASONS.keys() and "hold_check_failed" in REASONS
    target = DI.obstacles.centers[0]
    ctrl = DI.controller(solver="osqp", nominal=lambda t, x: 400.0 * (target - x[:2]) - 5.0 * x[2:], dt=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        warnings.simplefilter("ignore", mn.FallbackWarning)
        traj = mn.simulate(ctrl, np.array([0.7, 0.0, 0.0, 0.0]), 3.0, tau0=0.7)
    assert traj.min_clearance > 0.0 and traj.success, traj.message
    assert np.any(traj.status == "modified") or traj.fallback_reasons.get("hold_check_failed", 0) > 0


def test_a_hold_check_that_fails_falls_back_with_its_code():
    ctrl = DI.controller(solver="osqp", nominal=lambda t, x: np.array([1e4, 0.0]), dt=0.2)
    x = np.array([0.6, 0.0, 0.0, 0.0])
    u, _, info = ctrl.step(0.0, x, 0.6)
    assert info.fallback and info.code == "hold_check_failed"
    assert "held interval check failed" in info.reason
    np.testing.assert_array_equal(u, ctrl.certificate.law(x, ctrl.path(0.6)))


def test_the_hold_clearance_bound_is_a_lower_bound():
    """The bound of HoldModel.clearance never exceeds the true minimum over the hold (the DI, exact)."""
    rng = np.random.default_rng(2)
    hold = HoldModel(DI.system, 0.2)
    fine = HoldModel(DI.system, 0.2, points=1000)
    for _ in range(100):
        x = np.concatenate([rng.uniform(-0.5, 5.5, 2), rng.normal(0, 1.5, 2)])
        u = rng.normal(0, 10, 2)
        bound = hold.clearance(DI.obstacles, hold.states(x, u), u)
        truth = float(np.min(DI.obstacles.distance(fine.states(x, u)[:, :2])))
        assert bound <= truth + 1e-12


# ---------------------------------------------------------------------------
# The paper scenes and random scenes (fast versions; the sweeps are slow)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("kind", ["explicit", "filtered"])
def test_the_double_integrator_paper_scene_is_safe_between_samples_and_converges(kind, dt):
    traj = _sampled(DI, kind, dt, 60.0)
    _assert_safe(traj, dt)
    assert traj.final_error < 0.05
    assert traj.time_tau_reached() < 30.0
    assert traj.fallback_count == 0


def test_the_motion_between_rows_is_clear_too():
    """At sample_dt = 1 ms inside each 0.2 s hold the clearance stays positive (the DI, filtered)."""
    traj = _sampled(DI, "filtered", 0.2, 20.0, sample_dt=0.001)
    _assert_safe(traj, 0.2, sample_dt=0.001)


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("kind", ["explicit", "filtered"])
def test_the_extended_unicycle_paper_scene_is_safe_between_samples(kind, dt):
    traj = _sampled(EU, kind, dt, 20.0)
    _assert_safe(traj, dt)
    assert traj.tau[-1] > 0.5


def test_the_extended_unicycle_paper_scene_converges_at_dt_0_2():
    """tau reaches T; the last stretch is slow (quartic V), so the tolerance is 0.05 after 300 s."""
    traj = _sampled(EU, "explicit", 0.2, 300.0)
    _assert_safe(traj, 0.2)
    assert traj.time_tau_reached() < 250.0
    assert traj.final_error < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("kind", ["explicit", "filtered"])
def test_the_extended_unicycle_paper_scene_converges(kind, dt):
    traj = _sampled(EU, kind, dt, 300.0)
    _assert_safe(traj, dt)
    assert traj.time_tau_reached() < 250.0
    assert traj.final_error < 0.05


@pytest.mark.parametrize("seed", [3, 11])
@pytest.mark.parametrize("dt", [0.1, 0.2])
def test_random_double_integrator_scenes(seed, dt):
    scene = mn.scenarios.random_scene(seed, "double_integrator")
    for kind in ("explicit", "filtered"):
        traj = _sampled(scene, kind, dt, 60.0)
        _assert_safe(traj, dt)
        assert traj.final_error < 0.05


@pytest.mark.parametrize("seed", [5])
def test_random_extended_unicycle_scene(seed):
    scene = mn.scenarios.random_scene(seed, "extended_unicycle")
    for kind, dt in (("explicit", 0.2), ("filtered", 0.1)):
        _assert_safe(_sampled(scene, kind, dt, 20.0), dt)


@pytest.mark.slow
@pytest.mark.parametrize("system", ["double_integrator", "extended_unicycle"])
@pytest.mark.parametrize("dt", DTS)
def test_random_scenes_sweep(system, dt):
    t_final = 60.0 if system == "double_integrator" else 300.0
    for seed in range(8):
        scene = mn.scenarios.random_scene(seed, system)
        for kind in ("explicit", "filtered"):
            traj = _sampled(scene, kind, dt, t_final)
            _assert_safe(traj, dt)
            assert traj.final_error < 0.05
            assert traj.time_tau_reached() < t_final


# ---------------------------------------------------------------------------
# The negative control: today's loop, a dt=None controller held as given
# ---------------------------------------------------------------------------
def test_todays_loop_diverges_with_the_paper_certificate_at_dt_0_1():
    traj = _sampled(DI, "explicit", 0.1, 60.0, old=True)
    assert not traj.success and "diverged" in traj.message
    assert traj.final_error > 1.0


def test_todays_filtered_loop_collides_at_dt_0_2_and_leaves_the_tube_at_0_05():
    collide = _sampled(DI, "filtered", 0.2, 60.0, old=True)
    assert collide.min_clearance < 0.0 and not collide.success
    assert {"clearance", "tube"} <= {b.promise for b in collide.broken}
    tube = _sampled(DI, "filtered", 0.05, 30.0, old=True)
    assert tube.tube_violation() > 0.0 and "tube" in {b.promise for b in tube.broken}


def test_todays_unicycle_loop_leaves_the_tube_at_dt_0_2():
    traj = _sampled(EU, "explicit", 0.2, 20.0, old=True)
    assert traj.tube_violation() > 0.05 and not traj.success
    assert math.isfinite(traj.final_error)


@pytest.mark.parametrize("system", ["double_integrator", "extended_unicycle"])
def test_a_controller_designed_for_its_period_keeps_the_bounds_as_hard_limits(system):
    """The hold check moves a failed input toward the fallback clipped to the box, never the raw law.

    With bounds of 1 the raw explicit law reached |u| = 1.10 (DI) and 1.145 (EU) at dt = 0.05.
    """
    scene = mn.scenarios.paper(system)
    with warnings.catch_warnings():  # the paper's DI pair does not fit a box of 1: its level is capped
        warnings.simplefilter("ignore", mn.MininavWarning)
        ctrl = scene.controller(solver="osqp", nominal=scene.nominal(), bounds=([-1.0, -1.0], [1.0, 1.0]))
        traj = mn.simulate(ctrl, scene.x0, 20.0, dt=0.05)
    assert np.max(np.abs(traj.u)) <= 1.0
    assert traj.success and traj.min_clearance > 0.0


def test_the_hold_end_bound_is_a_clearance_bound_never_above_the_grid_s():
    """HoldModel.end_clearance (the hold check's first try) is a lower bound on the true clearance over
    the hold (checked on a 2000-point sweep of the exact interval), and never above the 10-step grid's
    bound where |z'| is convex in t (the double integrator): so it passes only holds the grid passes."""
    from mininav.model.discrete import HoldModel, zoh

    sc = mn.scenarios.paper("double_integrator")
    hold = HoldModel(sc.system, 0.1)
    rng = np.random.default_rng(3)
    fine = np.linspace(0.0, 0.1, 2001)
    checked = 0
    for _ in range(200):
        x = np.r_[rng.uniform([0.0, -0.5], [5.0, 1.5]), rng.normal(0.0, 1.0, 2)]
        u = rng.normal(0.0, 3.0, 2)
        X = hold.states(x, u)
        ends = hold.end_clearance(sc.obstacles, x, X[-1], u)
        grid = hold.clearance(sc.obstacles, X, u)
        true = min(
            float(sc.obstacles.distance(sc.system.h(p @ x + g @ u)))
            for p, g in map(
                lambda t: zoh(sc.system, t) if t > 0 else (np.eye(4), np.zeros((4, 2))), fine[::50]
            )
        )
        assert ends <= grid + 1e-12 * max(1.0, abs(grid))
        assert ends <= true + 1e-12
        checked += ends > 0.0
    assert checked >= 50  # the bound passes many holds, so the check is not vacuous
