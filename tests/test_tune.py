"""mn.tune: a certified, safe, sooner pair on the user's own scene; deterministic; bad input named."""

from __future__ import annotations

import concurrent.futures as cf
import math
import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.tools.tune import certificate_for, default_grid

BOX = ([-5.0, -5.0], [5.0, 5.0])
DT = 0.005
#: A small grid around the paper scene's tuned point (the slow test runs the default grid).
SMALL = {"r": (0.0074,), "q_v": (1e-3,), "c": (3000.0,), "sigma": (0.9,)}


@pytest.fixture(scope="module")
def scene():
    return mn.scenarios.paper("double_integrator")


@pytest.fixture(scope="module")
def tuned(scene):
    return mn.tune(
        scene.system, scene.path, scene.obstacles, x0=scene.x0, bounds=BOX, grid=SMALL, refine=0, workers=1
    )


def _run(ctrl, x0, t_final=30.0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mn.simulate(ctrl, x0, t_final, dt=DT)


def _assert_safe_and_arrives(traj, tol=0.05):
    assert traj.min_clearance > 0.0
    idx = np.flatnonzero(traj.V <= traj.d)
    assert len(idx) and np.max((traj.V - traj.d)[idx[0] :]) <= 1e-6 * max(1.0, float(np.max(traj.d)))
    assert np.all(traj.u >= np.array(BOX[0]) - 1e-9) and np.all(traj.u <= np.array(BOX[1]) + 1e-9)
    assert math.isfinite(traj.time_to_goal(tol))


def test_tune_returns_a_certified_pair_whose_run_is_safe_and_arrives(scene, tuned):
    assert set(tuned.modes) == {"explicit", "filtered"}
    for mode, pair in tuned.modes.items():
        # eq. (8), checked on the pair itself and on the sampled pair the controller designs from it
        assert mn.check_certificate(pair.certificate, scene.system, scene.path, force=True).ok
        ctrl = tuned.controller(mode)
        assert ctrl.c == pair.c and ctrl.dt == DT
        assert mn.check_certificate(ctrl.certificate, scene.system, scene.path, force=True).ok
        traj = _run(ctrl, scene.x0)
        _assert_safe_and_arrives(traj)
        # what tune reports is what the tuned controller does
        assert traj.time_to_goal(0.05) == pytest.approx(pair.time_to_goal, abs=1e-9)
        assert float(np.max(np.abs(traj.u))) == pytest.approx(pair.max_abs_u)
    assert tuned.time_to_goal == min(p.time_to_goal for p in tuned.modes.values())
    assert tuned.certificate is tuned.modes[tuned.mode].certificate


def test_certificate_and_c_alone_rebuild_the_tuned_loop(scene, tuned):
    """The issue's interface: ``tn.certificate`` and ``tn.c``.  The filtered pair carries its sigma
    (0.9) as the certificate's decay fraction; with the default 0.5 the same pair arrived at 7.81 s
    instead of 6.87 s, past the paper scene's 7.0 s goal."""
    assert tuned.mode == "filtered" and tuned.modes["filtered"].sigma == 0.9
    assert (
        tuned.certificate.decay_fraction == 0.9 and tuned.modes["explicit"].certificate.decay_fraction is None
    )
    pd = mn.scenarios.pd_to_goal(scene.path.endpoint)
    kw = dict(certificate=tuned.certificate, c=tuned.c, bounds=BOX, solver="osqp", nominal=pd)
    ctrl = mn.PathFollowingController(scene.system, scene.path, scene.obstacles, **kw)  # no dt, no sigma
    assert ctrl.filter.sigma == 0.9
    traj = _run(ctrl, scene.x0)  # the sampled loop designs its copy for DT, keeping sigma
    assert (
        traj.time_to_goal(0.05) == pytest.approx(tuned.time_to_goal, abs=1e-9) and tuned.time_to_goal <= 7.0
    )
    halfway = mn.PathFollowingController(scene.system, scene.path, scene.obstacles, sigma=0.5, **kw)
    assert halfway.filter.sigma == 0.5  # a sigma given wins over the certificate's
    assert _run(halfway, scene.x0).time_to_goal(0.05) > 7.0


def test_tuned_pair_is_faster_than_the_paper_pair_on_the_same_scene(scene, tuned):
    with pytest.warns(mn.CertificateWarning, match="crawl"):  # Q = I, R = 1e-3 (Sec. IV-B) in the box
        paper = scene.controller(c=10.0, solver=None, bounds=BOX, dt=DT)
    t_paper = _run(paper, scene.x0).time_to_goal(0.05)
    assert tuned.time_to_goal < (math.inf if math.isnan(t_paper) else t_paper)


def test_tuned_weights_build_the_named_certificate(scene):
    cert = certificate_for(scene.system, {"r": 0.01, "q_v": 0.01})
    np.testing.assert_allclose(cert.Q, np.diag([1.0, 1.0, 0.01, 0.01]))
    np.testing.assert_allclose(cert.R, 0.01 * np.eye(2))
    uni = certificate_for(mn.ExtendedUnicycle(), {"gain": 5.0, "k": 3.0})
    assert (uni.gain, uni.k, uni.mu, uni.certified) == (5.0, 3.0, 1.0, True)
    weighted = certificate_for(mn.ExtendedUnicycle(), {"gain": 5.0, "k": 3.0, "mu": 0.03})
    assert (weighted.gain, weighted.k, weighted.mu) == (5.0, 3.0, 0.03)
    assert set(default_grid(mn.ExtendedUnicycle())) == {"gain", "k", "mu", "c", "sigma"}
    assert set(default_grid(scene.system)) == {"r", "q_v", "c", "sigma"}


def test_tune_is_deterministic_with_any_executor(scene):
    grid = {"r": (0.0074, 0.03), "q_v": (1e-3,), "c": (3000.0,), "sigma": (0.9,)}
    kw = dict(x0=scene.x0, bounds=BOX, grid=grid, refine=0, modes=("explicit",))
    serial = mn.tune(scene.system, scene.path, scene.obstacles, workers=1, **kw)
    with cf.ThreadPoolExecutor(2) as ex:
        threaded = mn.tune(scene.system, scene.path, scene.obstacles, executor=ex, **kw)
    assert serial.candidates == threaded.candidates
    assert (serial.weights, serial.c, serial.time_to_goal) == (
        threaded.weights,
        threaded.c,
        threaded.time_to_goal,
    )
    # the faster candidate of the two won
    times = [r["time_to_goal"] for r in serial.candidates]
    assert serial.time_to_goal == pytest.approx(np.nanmin(times))
    distributed = pytest.importorskip("distributed")
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as cl:
        on_dask = mn.tune(scene.system, scene.path, scene.obstacles, client=cl, **kw)
    assert on_dask.candidates == serial.candidates


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(x0=[0.0, 0.0]), "x0"),
        (dict(bounds=([1.0, 1.0], [-1.0, -1.0])), "bounds|lb|ub"),
        (dict(modes=("fast",)), "modes"),
        (dict(modes=()), "modes"),
        (dict(grid={"zeta": (1.0,)}), "grid"),
        (dict(grid={"r": (-1.0,)}), r"grid\['r'\]"),
        (dict(grid={"sigma": (1.5,)}), r"grid\['sigma'\]"),
        (dict(grid=[1, 2]), "grid"),
        (dict(dt=0.0), "dt"),
        (dict(goal_tol=-1.0), "goal_tol"),
        (dict(t_final=float("nan")), "t_final"),
        (dict(refine=-1), "refine"),
        (dict(refine=True), "refine"),
        (dict(workers=0), "workers"),
        (dict(executor="pool"), "executor"),
        (dict(solver="nope"), "solver"),
        (dict(nominal=3), "nominal"),
    ],
)
def test_bad_arguments_raise_errors_that_name_them(scene, kwargs, match):
    args = dict(x0=scene.x0, bounds=BOX, workers=1)
    args.update(kwargs)
    with pytest.raises(mn.InvalidArgumentError, match=match):
        mn.tune(scene.system, scene.path, scene.obstacles, **args)


def test_a_nominal_that_cannot_reach_a_process_pool_is_named(scene):
    goal = scene.path.endpoint
    with cf.ProcessPoolExecutor(1) as ex, pytest.raises(mn.InvalidArgumentError, match="nominal: .*pickle"):
        mn.tune(
            scene.system,
            scene.path,
            scene.obstacles,
            x0=scene.x0,
            bounds=BOX,
            executor=ex,
            nominal=lambda t, x: -4.0 * (x[:2] - goal) - 4.0 * x[2:],
        )


def test_bad_system_path_and_obstacles_are_named(scene):
    with pytest.raises(mn.InvalidArgumentError, match="path"):
        mn.tune(scene.system, [[0, 0], [1, 1]], scene.obstacles, x0=scene.x0)
    with pytest.raises(mn.InvalidArgumentError, match="obstacles"):
        mn.tune(scene.system, scene.path, [[1, 0]], x0=scene.x0)
    odd = mn.ControlAffineSystem(
        f=lambda x: np.zeros(2), g=lambda x: np.eye(2), h=lambda x: x.copy(), n=2, m=2, p=2
    )
    with pytest.raises(mn.InvalidArgumentError, match="system"):
        mn.tune(odd, scene.path, scene.obstacles, x0=np.zeros(2))


def test_an_impossible_box_is_reported_with_the_reasons(scene):
    with pytest.raises(mn.InfeasibleError, match="bounds: no candidate arrived"):
        mn.tune(
            scene.system,
            scene.path,
            scene.obstacles,
            x0=scene.x0,
            bounds=([-0.05, -0.05], [0.05, 0.05]),
            grid=SMALL,
            refine=0,
            modes="explicit",
            t_final=3.0,
            workers=1,
        )


def test_paper_double_integrator_tuned_point_arrives_within_7_s(scene):
    """The fast version of the slow test below: the point the default tune finds, run as-is."""
    cert = certificate_for(scene.system, {"r": 0.007401, "q_v": 1e-3})
    ctrl = scene.controller(
        certificate=cert,
        c=3000.0,
        solver="osqp",
        nominal=mn.scenarios.pd_to_goal(scene.path.endpoint),
        sigma=0.9,
        bounds=BOX,
        dt=DT,
    )
    traj = _run(ctrl, scene.x0, 15.0)
    _assert_safe_and_arrives(traj)
    assert traj.time_to_goal(0.05) <= 7.0


@pytest.mark.slow
def test_paper_double_integrator_default_tune_arrives_within_7_s(scene):
    tn = mn.tune(scene.system, scene.path, scene.obstacles, x0=scene.x0, bounds=BOX, workers=2)
    assert tn.time_to_goal <= 7.0
    _assert_safe_and_arrives(_run(tn.controller(), scene.x0))


# ------------------------------------------------------------------ the defaults (tuned with mn.tune)
def _held_out_run(sc, cert, mode):
    nominal = mn.scenarios.pd_to_goal(sc.path.endpoint) if mode == "filtered" else None
    solver = "osqp" if mode == "filtered" else None
    ctrl = sc.controller(certificate=cert, solver=solver, nominal=nominal)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mn.simulate(ctrl, sc.x0, 60.0)


@pytest.mark.parametrize("mode", ["explicit", "filtered"])
def test_the_default_pair_passes_the_held_out_criteria_and_beats_the_paper_pair(mode):
    """DESIGN.md's criteria on a scene the defaults were not chosen on (random_scene(11)), with c = 10."""
    sc = mn.scenarios.random_scene(11)
    assert sc.certificate is None  # the system's default
    default = sc.system.default_certificate()
    assert mn.check_certificate(default, sc.system, sc.path, force=True).ok
    traj = _held_out_run(sc, None, mode)
    assert traj.min_clearance > 0.0
    assert math.isfinite(traj.time_tau_reached())
    assert traj.final_error < 0.01
    assert traj.tube_violation() <= 1e-6 * max(1.0, float(np.max(traj.d)))
    paper = mn.QuadraticCertificate.lqr(sc.system, Q=np.eye(4), R=1e-3)
    assert traj.time_to_goal(0.05) < _held_out_run(sc, paper, mode).time_to_goal(0.05)


def test_the_default_pair_arrives_inside_the_box_where_the_paper_pair_crawls(scene):
    """|u_i| <= 5 with a 5 ms hold: the default arrives within 10 s; the paper pair does not in 20 s."""
    default = scene.controller(certificate=scene.system.default_certificate(), solver=None, bounds=BOX, dt=DT)
    traj = _run(default, scene.x0, 20.0)
    _assert_safe_and_arrives(traj)
    assert traj.time_to_goal(0.05) < 10.0
    with pytest.warns(mn.CertificateWarning, match="crawl"):
        paper = scene.controller(solver=None, bounds=BOX, dt=DT)
    assert math.isnan(_run(paper, scene.x0, 20.0).time_to_goal(0.05))


def test_the_paper_scene_keeps_the_paper_pair_and_the_system_its_tuned_default(scene):
    np.testing.assert_array_equal(scene.certificate.Q, np.eye(4))
    np.testing.assert_array_equal(scene.certificate.R, 1e-3 * np.eye(2))
    assert scene.controller().c == 10.0
    default = mn.DoubleIntegrator().default_certificate()
    np.testing.assert_array_equal(default.Q, np.diag([100.0, 100.0, 0.1, 0.1]))
    np.testing.assert_array_equal(default.R, 0.75 * np.eye(2))
    # the scale: the default pair with c = 10 is the unscaled tuned pair with c = 1000
    unscaled = mn.QuadraticCertificate.lqr(scene.system, Q=np.diag([1, 1, 1e-3, 1e-3]), R=7.5e-3)
    np.testing.assert_allclose(default.K, unscaled.K, rtol=1e-9)
    np.testing.assert_allclose(default.P, 100.0 * unscaled.P, rtol=1e-9)


# ------------------------------------------------------------------ the extended unicycle
EU_BOX = ([-10.0, -10.0], [10.0, 10.0])


def test_tune_tunes_the_extended_unicycle_gains_into_a_certified_safe_pair():
    system = mn.ExtendedUnicycle()
    path = mn.Path.polyline([[0, 0], [1.0, 0.0], [1.6, 0.6]])
    obstacles = mn.Circles([[0.6, 0.45], [1.5, 0.0]], [0.15, 0.15])
    grid = {"gain": (20.0,), "k": (30.0,), "mu": (1.0,), "c": (1000.0,)}
    tn = mn.tune(
        system,
        path,
        obstacles,
        x0=np.zeros(5),
        bounds=EU_BOX,
        dt=0.01,
        t_final=30.0,
        grid=grid,
        refine=0,
        workers=1,
        modes="explicit",
    )
    assert isinstance(tn.certificate, mn.ExtendedUnicycleCertificate)
    assert (tn.certificate.gain, tn.certificate.k, tn.certificate.mu, tn.c) == (20.0, 30.0, 1.0, 1000.0)
    assert mn.check_certificate(tn.certificate, system, path, force=True).ok
    traj = tn.modes["explicit"].trajectory
    assert traj.min_clearance > 0.0 and math.isfinite(traj.time_to_goal(0.05))
    assert np.all(np.abs(traj.u) <= 10.0 + 1e-9)


#: The goal on the paper's EU scene: half of the 79 s the default pair takes with c = 10, no box,
#: in continuous time (tuning.md).
EU_GOAL = 39.5
_EU_DEFAULT_RUNS: dict = {}


def _eu_default_run(mode):
    """The system's default pair and c on the same box and hold, run to the goal's time (cached per mode)."""
    if mode not in _EU_DEFAULT_RUNS:
        sc = mn.scenarios.paper("extended_unicycle")
        kw = dict(solver=None) if mode == "explicit" else dict(solver="osqp", nominal=sc.nominal())
        ctrl = sc.controller(certificate=sc.system.default_certificate(), bounds=EU_BOX, dt=0.01, **kw)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _EU_DEFAULT_RUNS[mode] = mn.simulate(ctrl, sc.x0, EU_GOAL, dt=0.01)
    return _EU_DEFAULT_RUNS[mode]


@pytest.mark.slow
@pytest.mark.parametrize(
    "mode, k, c, sigma",
    # measured arrivals (not asserted): 37.33, 35.56, 37.64, 35.80 s; the defaults' 86.5 s and none in 100 s
    [
        ("explicit", 30.0, 1500.0, None),  # tuning.md's grid
        ("filtered", 30.0, 1000.0, 0.6),
        ("explicit", 24.67, 1000.0, None),  # the default grid (485 s of wall time)
        ("filtered", 18.26, 1000.0, 0.7348),
    ],
)
def test_paper_extended_unicycle_tuned_point_arrives_in_half_of_79_s(mode, k, c, sigma):
    """The points tune chose on the paper's EU scene (|a|, |q| <= 10, 10 ms hold): within the goal, and
    sooner than the system's default pair, which has not arrived by then."""
    sc = mn.scenarios.paper("extended_unicycle")
    cert = certificate_for(sc.system, {"gain": 20.0, "k": k})
    kw = dict(solver=None) if mode == "explicit" else dict(solver="osqp", nominal=sc.nominal(), sigma=sigma)
    ctrl = sc.controller(certificate=cert, c=c, bounds=EU_BOX, dt=0.01, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = mn.simulate(ctrl, sc.x0, 60.0, dt=0.01)
    assert traj.min_clearance > 0.0 and np.all(np.abs(traj.u) <= 10.0 + 1e-9)
    arrival = traj.time_to_goal(0.05)
    assert arrival <= EU_GOAL
    default = _eu_default_run(mode)
    assert default.min_clearance > 0.0
    assert not default.time_to_goal(0.05) <= arrival  # NaN: the default has not arrived by the goal's time
