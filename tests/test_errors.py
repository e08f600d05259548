"""Bad input gets a clear error (never a wrong answer), and the loop survives a faulty nominal.

Each case of ``BAD_INPUTS`` calls one public boundary with one bad argument and
pins the message: it must name the argument, say what was wrong and what is
accepted.  Every error is a :class:`mininav.MininavError` and a ``ValueError``
(``except ValueError`` keeps working in users' code).
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

import mininav as mn

DI = mn.DoubleIntegrator()
SCENE = mn.scenarios.paper("double_integrator")
X0 = SCENE.x0


@pytest.fixture(scope="module")
def ctrl():
    return SCENE.controller(solver="osqp")


def _controller(**kw):
    return SCENE.controller(**kw)


def _system(f=lambda x: np.zeros(2), g=lambda x: np.ones((2, 1)), h=lambda x: x, n=2, m=1, p=2):
    return mn.ControlAffineSystem(f=f, g=g, h=h, n=n, m=m, p=p)


def _lqr(**kw):
    return mn.QuadraticCertificate.lqr(DI, **kw)


# (id, call, match): call(ctrl) must raise a MininavError that is a ValueError, matching `match`.
BAD_INPUTS = [
    # --- bad arrays: wrong length, NaN, inf, complex, wrong rank, not numeric
    ("x0-short", lambda c: mn.simulate(c, [0.0, 0.0, 0.0], 1.0), r"x0 must have length 4, got length 3"),
    ("x0-long", lambda c: mn.simulate(c, np.zeros(5), 1.0), r"x0 must have length 4, got length 5"),
    ("x0-nan", lambda c: mn.simulate(c, [np.nan, 0, 0, 0], 1.0), r"x0 must be finite, got \[nan"),
    ("x0-inf", lambda c: mn.simulate(c, [0, -np.inf, 0, 0], 1.0), r"x0 must be finite, got \[0.0, -inf"),
    ("x0-complex", lambda c: mn.simulate(c, np.zeros(4) + 1j, 1.0), r"x0 must be real"),
    (
        "x0-2d",
        lambda c: mn.simulate(c, np.zeros((2, 2)), 1.0),
        r"x0 must be shape \(4,\), got shape \(2, 2\)",
    ),
    ("x0-str", lambda c: mn.simulate(c, "abcd", 1.0), r"x0 must be a numeric array, got str"),
    ("x0-sampled-nan", lambda c: mn.simulate(c, [0, 0, np.nan, 0], 1.0, dt=0.01), r"x0 must be finite"),
    ("step-x-short", lambda c: c.step(0.0, [0.0, 0.0], 0.0), r"x must have length 4, got length 2"),
    ("step-x-nan", lambda c: c.step(0.0, [0, 0, np.nan, 0], 0.0), r"x must be finite"),
    ("step-x-inf", lambda c: c.step(0.0, [np.inf, 0, 0, 0], 0.0), r"x must be finite"),
    ("step-tau-nan", lambda c: c.step(0.0, X0, np.nan), r"tau must be finite and >= 0"),
    ("step-tau-negative", lambda c: c.step(0.0, X0, -0.5), r"tau must be finite and >= 0"),
    ("step-tau-str", lambda c: c.step(0.0, X0, "a"), r"tau must be a real number"),
    ("step-t-nan", lambda c: c.step(np.nan, X0, 0.0), r"t must be finite \(time in s\)"),
    ("step-t-str", lambda c: c.step("now", X0, 0.0), r"t must be a real number \(time in s\)"),
    ("tube-x-nan", lambda c: c.tube([np.nan, 0, 0, 0], 0.0), r"x must be finite"),
    (
        "dynamics-u-long",
        lambda c: DI.dynamics(np.zeros(4), [1.0, 2.0, 3.0]),
        r"u must have length 2, got length 3",
    ),
    ("dynamics-u-nan", lambda c: DI.dynamics(np.zeros(4), [1.0, np.nan]), r"u must be finite"),
    ("dynamics-x-short", lambda c: DI.dynamics(np.zeros(3), [1.0, 2.0]), r"x must have length 4"),
    (
        "filter-nu-long",
        lambda c: c.filter.solve(X0, [0, 0], [1, 2, 3]),
        r"nu must have length 2, got length 3",
    ),
    ("filter-nu-nan", lambda c: c.filter.solve(X0, [0, 0], [1, np.nan]), r"nu must be finite"),
    ("filter-ze-long", lambda c: c.filter.solve(X0, [0, 0, 0], [1, 2]), r"ze must have length 2"),
    ("cert-value-x-short", lambda c: c.certificate.value([0.0, 0.0], [0.0, 0.0]), r"x must have length 4"),
    ("cert-law-nan", lambda c: c.certificate.law([np.nan, 0, 0, 0], [0.0, 0.0]), r"x must be finite"),
    ("tau0-negative", lambda c: mn.simulate(c, X0, 1.0, tau0=-1.0), r"tau0 must be finite and >= 0"),
    ("tau0-above-2T", lambda c: mn.simulate(c, X0, 1.0, tau0=100.0), r"tau0 must lie in \[0, 2T\]"),
    (
        "t_final-negative",
        lambda c: mn.simulate(c, X0, -1.0),
        r"t_final must be a finite number > 0, got -1.0",
    ),
    ("t_final-nan", lambda c: mn.simulate(c, X0, np.nan), r"t_final must be a finite number > 0"),
    ("dt-zero", lambda c: mn.simulate(c, X0, 1.0, dt=0.0), r"dt must be a finite number > 0, got 0"),
    ("dt-negative", lambda c: mn.simulate(c, X0, 1.0, dt=-0.1), r"dt must be a finite number > 0"),
    (
        "sample_dt-zero",
        lambda c: mn.simulate(c, X0, 1.0, sample_dt=0.0),
        r"sample_dt must be a finite number > 0",
    ),
    (
        "simulate-not-a-controller",
        lambda c: mn.simulate("ctrl", X0, 1.0),
        r"controller must be a mininav.Path",
    ),
    # --- numbers given as strings or bools (float("10") is 10.0, float(True) is 1.0; issue 19, item 8)
    ("t_final-str", lambda c: mn.simulate(c, X0, "10"), r"t_final must be a real number \[s\], got str '10'"),
    (
        "t_final-bool",
        lambda c: mn.simulate(c, X0, True),
        r"t_final must be a real number \[s\], got bool True",
    ),
    ("dt-str", lambda c: mn.simulate(c, X0, 1.0, dt="0.1"), r"dt must be a real number \[s\], got str '0.1'"),
    (
        "sample_dt-str",
        lambda c: mn.simulate(c, X0, 1.0, sample_dt="0.01"),
        r"sample_dt must be a real number \[s\], got str",
    ),
    (
        "sampled-sample_dt-bool",
        lambda c: mn.simulate(c, X0, 1.0, dt=0.1, sample_dt=True),
        r"sample_dt must be a real number \[s\], got bool",
    ),
    ("tau0-str", lambda c: mn.simulate(c, X0, 1.0, tau0="0"), r"tau0 must be a real number, got str '0'"),
    ("window-str", lambda c: mn.simulate(c, X0, 1.0, window="1"), r"window must be a real number \[s\]"),
    ("max_step-str", lambda c: mn.simulate(c, X0, 1.0, max_step="0.1"), r"max_step must be a real number"),
    ("rtol-bool", lambda c: mn.simulate(c, X0, 1.0, rtol=True), r"rtol must be a real number, got bool"),
    (
        "batch-t_final-str",
        lambda c: mn.simulate_batch(c, np.tile(X0, (2, 1)), "10", 0.1),
        r"t_final must be a real number \[s\], got str '10'",
    ),
    (
        "batch-dt-bool",
        lambda c: mn.simulate_batch(c, np.tile(X0, (2, 1)), 1.0, True),
        r"dt must be a real number \[s\], got bool",
    ),
    (
        "batch-sample_dt-str",
        lambda c: mn.simulate_batch(c, np.tile(X0, (2, 1)), 1.0, 0.1, sample_dt="0.01"),
        r"sample_dt must be a real number \[s\], got str",
    ),
    # --- simulate_batch's tau0: a number, or one per robot
    (
        "batch-tau0-length",
        lambda c: mn.simulate_batch(c, np.tile(X0, (2, 1)), 1.0, 0.1, tau0=[0.0, 0.0, 0.0]),
        r"tau0 must be a number or an array of length N = 2 \(one per robot, a row of X0\), got shape \(3,\)",
    ),
    (
        "batch-scenes-tau0-length",
        lambda c: mn.simulate_batch([c, c, c], np.tile(X0, (3, 1)), 1.0, 0.1, tau0=np.zeros(2)),
        r"tau0 must be a number or an array of length N = 3",
    ),
    (
        "batch-tau0-str",
        lambda c: mn.simulate_batch(c, np.tile(X0, (2, 1)), 1.0, 0.1, tau0="0"),
        r"tau0 must be a real number or an array of N = 2 of them, got str '0'",
    ),
    # --- bad geometry
    ("radius-zero", lambda c: mn.Circles([[0, 0]], [0.0]), r"radii must be finite and > 0, got radii\[0\]"),
    ("radius-negative", lambda c: mn.Circles([[0, 0], [1, 1]], [0.2, -1.0]), r"radii\[1\] = .*-1.0"),
    ("radius-nan", lambda c: mn.Circles([[0, 0]], [np.nan]), r"radii must be finite and > 0"),
    (
        "radii-count",
        lambda c: mn.Circles([[0, 0], [1, 1]], [0.3]),
        r"radii must have one entry per center: got 1",
    ),
    ("centers-nan", lambda c: mn.Circles([[np.nan, 0]], [0.3]), r"centers must be finite"),
    ("path-one-point", lambda c: mn.Path.polyline([[0, 0]]), r"points must hold at least 2 distinct"),
    (
        "path-repeated-point",
        lambda c: mn.Path.polyline([[1, 1], [1, 1], [1, 1]]),
        r"at least 2 distinct consecutive points, got 1 after dropping repeats",
    ),
    ("path-nan", lambda c: mn.Path.polyline([[0, 0], [np.nan, 1]]), r"points must be finite"),
    (
        "path-1d",
        lambda c: mn.Path.polyline([0.0, 1.0, 2.0]),
        r"points must have shape \(any, any\), got shape \(3,\)",
    ),
    ("path-eval-nan", lambda c: mn.Path.paper()(float("nan")), r"t must be a finite arc length"),
    ("path-eval-nan-array", lambda c: mn.Path.paper()(np.array([0.0, np.nan])), r"t must be finite"),
    ("distance-nan", lambda c: c.obstacles.distance(np.array([np.nan, 1.0])), r"z must be finite"),
    ("distance-dim", lambda c: c.obstacles.distance([1.0, 2.0, 3.0]), r"z must have 2 coordinates per point"),
    (
        "path-dim",
        lambda c: mn.PathFollowingController(
            DI, mn.Path.polyline([[0, 0, 0], [1, 1, 1]]), mn.Circles([[5, 5]], [0.1])
        ),
        r"path lives in R\^3",
    ),
    (
        "path-type",
        lambda c: mn.PathFollowingController(DI, [[0, 0], [1, 1]], c.obstacles),
        r"path must be a mininav.Path",
    ),
    (
        "obstacles-type",
        lambda c: mn.PathFollowingController(DI, c.path, [[1, 1]]),
        r"obstacles must be a mininav obstacle set",
    ),
    (
        "system-type",
        lambda c: mn.PathFollowingController("di", c.path, c.obstacles),
        r"system must be a mininav.Control",
    ),
    # --- a path through an obstacle: the arc length and the circle
    (
        "path-through-obstacle",
        lambda c: mn.PathFollowingController(
            DI, mn.Path.polyline([[0, 0], [2, 0]]), mn.Circles([[5, 5], [1.0, 0.1]], [0.2, 0.3])
        ),
        r"path passes through obstacle 1 \(center \[1.0, 0.1\], radius 0.3\) at arc length 1\b",
    ),
    (
        "path-through-paper-obstacle",
        lambda c: mn.PathFollowingController(DI, mn.Path.paper(), mn.Circles([[2.5, 0.5]], [0.1])),
        r"obstacle 0 .* at arc length 3.53[56]",
    ),
    # --- bad certificates
    (
        "not-stabilizable",
        lambda c: mn.QuadraticCertificate.lqr(mn.LinearSystem(np.eye(2), [[1.0], [0.0]], np.eye(2))),
        r"\(A, B\) must be stabilizable",
    ),
    ("Q-not-pd", lambda c: _lqr(Q=-np.eye(4)), r"Q must be positive definite, got smallest eigenvalue -1"),
    ("Q-singular", lambda c: _lqr(Q=np.diag([1.0, 1.0, 0.0, 1.0])), r"Q must be positive definite"),
    ("Q-not-symmetric", lambda c: _lqr(Q=np.eye(4) + np.triu(np.ones((4, 4)), 1)), r"Q must be symmetric"),
    ("Q-nan", lambda c: _lqr(Q=np.full((4, 4), np.nan)), r"Q must be finite"),
    ("Q-shape", lambda c: _lqr(Q=np.eye(3)), r"Q must have shape \(4, 4\), got shape \(3, 3\)"),
    (
        "R-not-pd",
        lambda c: _lqr(R=np.zeros((2, 2))),
        r"R must be positive definite, got smallest eigenvalue 0",
    ),
    ("R-negative-scalar", lambda c: _lqr(R=-1.0), r"R must be a finite number > 0, got -1.0"),
    ("R-shape", lambda c: _lqr(R=np.eye(3)), r"R must have shape \(2, 2\)"),
    (
        "P-not-pd",
        lambda c: mn.QuadraticCertificate(DI, -np.eye(4), np.zeros((2, 4))),
        r"P must be positive definite",
    ),
    (
        "K-not-hurwitz",
        lambda c: mn.QuadraticCertificate(DI, np.eye(4), np.zeros((2, 4))),
        r"K must make A \+ B K Hurwitz",
    ),
    (
        "eu-law",
        lambda c: mn.ExtendedUnicycleCertificate(law="pd"),
        r"law must be 'backstepping' or 'paper', got 'pd'",
    ),
    ("eu-k", lambda c: mn.ExtendedUnicycleCertificate(k=-1.0), r"k must be a finite number > 0"),
    ("unicycle-gain", lambda c: mn.UnicycleCertificate(gain=0.0), r"gain must be a finite number > 0"),
    (
        "uncertified-in-filter",
        lambda c: mn.MinimallyInvasiveFilter(
            mn.ExtendedUnicycle(), mn.ExtendedUnicycleCertificate(law="paper")
        ),
        r"certificate is not certified",
    ),
    (
        "certificate-mismatch",
        lambda c: _controller(certificate=mn.ExtendedUnicycleCertificate()),
        r"certificate is for a system with n=5, got system with n=4",
    ),
    # --- the nominal controller
    (
        "nominal-not-callable",
        lambda c: _controller(nominal=3),
        r"nominal must be a callable nu\(t, x\) or None, got int",
    ),
    (
        "nominal-wrong-shape-step",
        lambda c: _controller(nominal=lambda t, x: np.zeros(3)).step(0.0, X0, 0.0),
        r"nominal\(t, x\) must return an input of shape \(2,\), got shape \(3,\)",
    ),
    (
        "nominal-wrong-shape-simulate",
        lambda c: mn.simulate(_controller(nominal=lambda t, x: [1.0]), X0, 0.1),
        r"nominal\(t, x\) must return an input of shape \(2,\), got shape \(1,\)",
    ),
    (
        "nominal-none",
        lambda c: _controller(nominal=lambda t, x: None).step(0.0, X0, 0.0),
        r"must return an input of shape \(2,\)",
    ),
    (
        "nominal-nan-strict",
        lambda c: _controller(nominal=lambda t, x: np.array([np.nan, 0.0]), strict=True).step(0.0, X0, 0.0),
        r"nominal\(t, x\) returned a non-finite input \[nan, 0.0\]",
    ),
    (
        "nominal-inf-strict",
        lambda c: _controller(nominal=lambda t, x: np.array([1.0, np.inf]), strict=True).step(0.0, X0, 0.0),
        r"returned a non-finite input",
    ),
    (
        "nominal-str",
        lambda c: _controller(nominal=lambda t, x: "ab").step(0.0, X0, 0.0),
        r"nominal\(t, x\) must return a numeric input of shape \(2,\), got str",
    ),
    (
        "simulate-method-unknown",
        lambda c: mn.simulate(c, X0, 1.0, method="euler"),
        r"method must be one of LSODA, RK45, .* or a scipy OdeSolver subclass, got 'euler'",
    ),
    # --- solver names
    (
        "solver-unknown",
        lambda c: _controller(solver="gurobi-x"),
        r"solver must be one of 'closed-form', 'osqp'.* or None, got 'gurobi-x'",
    ),
    (
        "solver-qpsolvers-unknown",
        lambda c: _controller(solver="qpsolvers:nope"),
        r"qpsolvers has no installed solver 'nope'; installed: ",
    ),
    ("solver-not-str", lambda c: _controller(solver=3), r"solver must be a string, got int"),
    # --- parameters
    ("c-negative", lambda c: _controller(c=-1.0), r"c must be a finite number > 0, got -1.0"),
    ("c-zero", lambda c: _controller(c=0), r"c must be a finite number > 0"),
    ("c-inf", lambda c: _controller(c=math.inf), r"c must be a finite number > 0"),
    ("sigma-zero", lambda c: _controller(sigma=0.0), r"sigma must lie in \(0.0, 1.0\], got 0.0"),
    ("sigma-above-one", lambda c: _controller(sigma=1.5), r"sigma must lie in \(0.0, 1.0\]"),
    ("alpha3-negative", lambda c: _controller(alpha3=-1.0), r"alpha3 must be a finite number > 0"),
    ("alpha3-unknown", lambda c: _controller(alpha3="fast"), r"alpha3 must be 'sigma', 'certificate'"),
    (
        "safe_level-unknown",
        lambda c: _controller(safe_level="approx"),
        r"safe_level must be 'exact', 'sampled'",
    ),
    (
        "points_per_circle-small",
        lambda c: _controller(safe_level="sampled", points_per_circle=2),
        r"points_per_circle must be an integer >= 3, got 2",
    ),
    (
        "points_per_circle-float",
        lambda c: _controller(points_per_circle=3.7),
        r"points_per_circle must be an integer >= 3, got 3.7",
    ),
    ("bounds-inverted", lambda c: _controller(bounds=(1.0, 0.0)), r"bounds must satisfy lb <= ub"),
    (
        "slack-without-qp",
        lambda c: _controller(solver=None, slack=1.0),
        r"slack needs a QP",
    ),
    (
        "bounds-inverted-explicit",
        lambda c: _controller(solver=None, bounds=(1.0, 0.0)),
        r"bounds must satisfy lb <= ub",
    ),
    ("slack-negative", lambda c: _controller(slack=-1.0), r"slack must be a finite number > 0"),
    ("rtol-zero", lambda c: _controller(rtol=0.0), r"rtol must be a finite number > 0"),
    (
        "time_limit-negative",
        lambda c: _controller(time_limit=-1.0),
        r"time_limit must be a finite number > 0",
    ),
    ("governor-length", lambda c: mn.Governor(10.0, 0.0), r"length must be a finite number > 0, got 0.0"),
    ("governor-c", lambda c: mn.Governor(math.nan, 1.0), r"c must be a finite number > 0, got nan"),
    # --- a user's own system
    ("system-n-zero", lambda c: _system(n=0), r"n must be a positive integer, got 0"),
    (
        "system-f-shape",
        lambda c: _system(f=lambda x: np.zeros(3)),
        r"f\(x\) must return shape \(2,\), got shape \(3,\)",
    ),
    ("system-f-nan", lambda c: _system(f=lambda x: np.full(2, np.nan)), r"f\(x\) must return finite values"),
    ("system-g-shape", lambda c: _system(g=lambda x: np.ones((2, 2))), r"g\(x\) must return shape \(2, 1\)"),
    ("system-g-not-callable", lambda c: _system(g=3), r"g must be callable, got int"),
    ("system-h-raises", lambda c: _system(h=lambda x: 1 / 0), r"h\(x\) raised ZeroDivisionError"),
    ("double-integrator-dim", lambda c: mn.DoubleIntegrator(0), r"dim must be a positive integer, got 0"),
    (
        "linear-A-not-square",
        lambda c: mn.LinearSystem(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2))),
        r"A must be square, got shape \(2, 3\)",
    ),
    (
        "linear-B-rows",
        lambda c: mn.LinearSystem(np.zeros((2, 2)), np.zeros((3, 1)), np.zeros((1, 2))),
        r"B must have shape \(2, any\), got shape \(3, 1\)",
    ),
    # --- bounds of the wrong length, backend options, the nominal's signature, strict (issue 10)
    (
        "bounds-lb-length",
        lambda c: _controller(bounds=([-1.0, -1.0, -1.0], [1.0, 1.0])),
        r"bounds: lb must be a number or an array of length m = 2 \(one entry per input\), got shape \(3,\)",
    ),
    (
        "bounds-ub-length",
        lambda c: mn.MinimallyInvasiveFilter(DI, bounds=(-1.0, np.ones((2, 2)))),
        r"bounds: ub must be a number or an array of length m = 2 .*got shape \(2, 2\)",
    ),
    (
        "bounds-not-numeric",
        lambda c: _controller(bounds=("low", 1.0)),
        r"bounds: lb must be a number .*got str",
    ),
    (
        "osqp-option-unknown",
        lambda c: _controller(solver="osqp", solver_options=dict(max_iters=10)),
        r"solver_options: OSQP rejected max_iters=10 \(ValueError: Unrecognized settings",
    ),
    (
        "osqp-option-value",
        lambda c: _controller(solver="osqp", solver_options=dict(max_iter=100, rho=-1.0)),
        r"solver_options: OSQP rejected rho=-1.0 \(ValueError: OSQP's setup refused",
    ),
    (
        "clarabel-option-unknown",
        lambda c: _controller(solver="clarabel", solver_options=dict(tolerance=1e-9)),
        r"solver_options: Clarabel rejected tolerance=1e-09 \(TypeError: Clarabel has no setting 'tolerance'",
    ),
    (
        "clarabel-option-type",
        lambda c: _controller(solver="clarabel", solver_options=dict(max_iter="many")),
        r"solver_options: Clarabel rejected max_iter='many' \(TypeError: argument 'max_iter'",
    ),
    (
        "clarabel-option-presolve",
        lambda c: _controller(solver="clarabel", solver_options=dict(presolve_enable=True)),
        r"Clarabel rejected presolve_enable=True \(ValueError: presolve_enable=True forbids",
    ),
    (
        "daqp-option-unknown",
        lambda c: _controller(solver="daqp", solver_options=dict(eps=1e-9)),
        r"solver_options: DAQP rejected eps=1e-09 \(TypeError: DAQP has no setting eps\)",
    ),
    (
        "daqp-option-type",
        lambda c: _controller(solver="daqp", solver_options=dict(primal_tol="tight")),
        r"solver_options: DAQP rejected primal_tol='tight' \(TypeError: must be real number",
    ),
    (
        "qpsolvers-option-unknown",
        lambda c: _controller(solver="qpsolvers:osqp", solver_options=dict(nope=1)),
        r"solver_options: qpsolvers:osqp rejected nope=1 \(ValueError: Unrecognized settings",
    ),
    (
        "nominal-of-x-alone",
        lambda c: _controller(nominal=lambda x: -x[:2]),
        r"nominal must be callable as nominal\(t, x\) -> u .*got <lambda>\(x\): too many positional",
    ),
    (
        "nominal-three-arguments",
        lambda c: _controller(nominal=lambda t, x, k: -x[:2]),
        r"nominal must be callable as nominal\(t, x\).*\(t, x, k\): missing a required argument: 'k'",
    ),
    ("strict-unknown", lambda c: _controller(strict="solver"), r"strict must be True, False or 'nominal'"),
    # --- scenes
    ("scene-unknown", lambda c: mn.scenarios.paper("quadrotor"), r"name must be one of double_integrator"),
    (
        "random-scene-system",
        lambda c: mn.scenarios.random_scene(0, system="quadrotor"),
        r"system must be 'double_integrator' or 'extended_unicycle'",
    ),
]


@pytest.mark.parametrize("call, match", [c[1:] for c in BAD_INPUTS], ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_gives_a_clear_error(ctrl, call, match):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        with pytest.raises(mn.MininavError, match=match) as exc:
            call(ctrl)
    assert isinstance(exc.value, ValueError), type(exc.value).__mro__


def test_bad_input_table_holds_distinct_checks():
    """Each case is its own check: a unique id, and no two cases make the same call for the same message."""
    ids = [c[0] for c in BAD_INPUTS]
    assert len(ids) == len(set(ids)), sorted(i for i in ids if ids.count(i) > 1)
    checks = [
        (c[1].__code__.co_code, repr(c[1].__code__.co_consts), c[1].__code__.co_names, c[2])
        for c in BAD_INPUTS
    ]
    same = [ids[i] for i, k in enumerate(checks) if checks.index(k) != i]
    assert not same, f"cases repeating an earlier one: {same}"


def test_unknown_solver_lists_the_installed_ones():
    with pytest.raises(mn.InvalidArgumentError) as exc:
        _controller(solver="no-such-solver")
    for name in mn.available_solvers():
        assert repr(name) in str(exc.value)


def test_unknown_qpsolvers_name_lists_the_installed_ones():
    with pytest.raises(mn.SolverNotInstalledError) as exc:
        _controller(solver="qpsolvers:no-such-solver")
    installed = [s.split(":", 1)[1] for s in mn.available_solvers() if s.startswith("qpsolvers:")]
    for name in installed:
        assert name in str(exc.value)


def test_the_callers_arrays_are_not_modified(ctrl):
    x = X0.copy()
    u, _, _ = ctrl.step(0.0, x, 0.0)
    mn.simulate(ctrl, x, 0.2)
    mn.simulate(ctrl, x, 0.2, dt=0.05)
    np.testing.assert_array_equal(x, X0)


# ---------------------------------------------------------------------------
# A start outside the safe tube: a warning, and the governor waits
# ---------------------------------------------------------------------------
def test_start_outside_the_tube_warns_and_the_governor_waits():
    """Fig. 3: under the paper's law W(x0) = 0.891 > d = 0.259; tau stays 0 until V <= d (about 0.5 s)."""
    scene = mn.scenarios.paper("extended_unicycle_paper")
    ctrl = scene.controller(solver=None)
    V0, d0 = ctrl.tube(scene.x0, 0.0)
    assert V0 == pytest.approx(0.891, abs=5e-4)
    assert d0 == pytest.approx(0.259, abs=5e-3)
    with pytest.warns(mn.OutsideTubeWarning, match=r"x0 lies outside the safe tube \(V = 0.89"):
        traj = mn.simulate(ctrl, scene.x0, 1.5)
    entered = traj.first_in_tube()
    assert 0.3 < entered < 0.8
    before = traj.t < entered
    assert np.all(traj.tau[before] == 0.0)
    assert np.all(traj.V[before] > traj.d[before])
    assert traj.tau[-1] > 0.0  # it moves once the state is inside
    assert traj.tube_violation() <= 1e-6


def test_start_outside_the_tube_warns_in_sampled_mode_too():
    scene = mn.scenarios.paper("extended_unicycle")  # backstepping: W(x0) = 0.891 > d_rot = 0.129
    ctrl = scene.controller(solver=None)
    with pytest.warns(mn.OutsideTubeWarning):
        traj = mn.simulate(ctrl, scene.x0, 1.5, dt=0.01)
    entered = traj.first_in_tube()
    assert 0.0 < entered < 1.5
    assert np.all(traj.tau[traj.t < entered] == 0.0)


@pytest.mark.parametrize("dt", [None, 0.05])
def test_a_start_inside_an_obstacle_is_named_at_the_start(ctrl, dt):
    """x0 in the circle at (1, 0), radius 0.3: one warning at the start names x0 and its clearance, and
    the run's failure names the broken promise, without blaming the integrator (issue 19, item 8)."""
    x0 = np.array([1.0, 0.0, 0.0, 0.0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = mn.simulate(ctrl, x0, 0.3, dt=dt)
    checks = [str(w.message) for w in caught if issubclass(w.category, mn.SimulationCheckWarning)]
    assert checks and re.match(
        r"x0 = \[1.0, 0.0, 0.0, 0.0\] starts inside an obstacle: its output z = h\(x0\) = \[1.0, 0.0\] has "
        r"clearance -0.3 < 0",
        checks[0],
    ), checks
    assert not any("non-solution" in m or "integrat" in m for m in checks), checks
    assert not traj.success
    assert traj.broken[0].promise == "clearance" and traj.broken[0].time == 0.0
    assert traj.broken[0].detail.startswith("the start x0 is inside an obstacle at t = 0 s")


def test_start_inside_the_tube_does_not_warn():
    ctrl = SCENE.controller(solver=None)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mn.OutsideTubeWarning)
        traj = mn.simulate(ctrl, X0, 0.5)
    assert traj.V[0] <= traj.d[0]


# ---------------------------------------------------------------------------
# Loop robustness: a faulty nominal falls back to the explicit law, counted
# ---------------------------------------------------------------------------
def _faulty_pd(kind: str, period: float = 0.5, width: float = 0.1):
    """The naive PD of the DI scene, faulty on ``[k period, k period + width)``; counts its faults."""
    pd = SCENE.nominal()
    faults = []

    def nu(t, x):
        if (t % period) < width:
            faults.append(t)
            if kind == "nan":
                return np.array([np.nan, 0.0])
            if kind == "inf":
                return np.array([0.0, -np.inf])
            raise RuntimeError("sensor dropout")
        return pd(t, x)

    return nu, faults


FAULTS = ["nan", "inf", "raise"]
REASON = {"nan": "nominal_nonfinite", "inf": "nominal_nonfinite", "raise": "nominal_raised"}


@pytest.mark.parametrize("kind", FAULTS)
def test_faulty_nominal_falls_back_and_is_counted_sampled(kind):
    """Sampled mode calls the controller once per hold: every injected fault is one counted fallback."""
    nu, faults = _faulty_pd(kind)
    ctrl = SCENE.controller(solver="osqp", nominal=nu)
    with pytest.warns(
        mn.FallbackWarning, match=rf"fell back to the explicit law; top reasons: {REASON[kind]}"
    ):
        traj = mn.simulate(ctrl, X0, 20.0, dt=0.02)
    assert len(faults) > 150
    assert traj.fallback_count == len(faults)  # every fault survived, counted once
    assert traj.fallback_reasons == {REASON[kind]: len(faults)}
    samples = np.append(np.arange(0, len(traj.t) - 1, 2), len(traj.t) - 1)  # rows at t_k (2 per hold)
    assert set(traj.t[samples][traj.fallback[samples]]) == set(faults)
    assert np.all(traj.status[traj.fallback] == "fallback")
    assert traj.success and traj.min_clearance > 0.0
    assert traj.time_tau_reached() < 20.0


@pytest.mark.parametrize("kind", FAULTS)
def test_faulty_nominal_falls_back_and_is_counted_continuous(kind):
    nu, faults = _faulty_pd(kind)
    ctrl = SCENE.controller(solver="osqp", nominal=nu)
    with pytest.warns(mn.FallbackWarning, match=rf"top reasons: {REASON[kind]} .*The nominal failed"):
        traj = mn.simulate(ctrl, X0, 20.0)
    assert traj.success
    assert traj.fallback_count > 0 and len(faults) > 0
    assert set(traj.fallback_reasons) == {REASON[kind]}
    hit = (traj.t % 0.5) < 0.1 - 1e-9
    assert np.all(traj.status[hit] == "fallback")
    assert traj.min_clearance > 0.0
    assert traj.tube_violation() <= 1e-6
    assert traj.time_tau_reached() < 20.0


@pytest.mark.parametrize(
    "kind, error",
    [("nan", mn.InvalidArgumentError), ("inf", mn.InvalidArgumentError), ("raise", RuntimeError)],
)
def test_faulty_nominal_raises_when_strict(kind, error):
    nu, _ = _faulty_pd(kind, period=1.0, width=0.3)
    ctrl = SCENE.controller(solver="osqp", nominal=nu, strict=True)
    match = "sensor dropout" if kind == "raise" else "non-finite input"
    with pytest.raises(error, match=match):
        mn.simulate(ctrl, X0, 2.0)
    with pytest.raises(error, match=match):
        ctrl.step(0.1, X0, 0.0)


def test_step_info_records_the_fallback():
    nu, _ = _faulty_pd("nan")
    ctrl = SCENE.controller(solver="osqp", nominal=nu)
    u, _, info = ctrl.step(0.05, X0, 0.0)
    V, grad, u_ze = ctrl.certificate.evaluate(X0, ctrl.path(0.0))
    assert info.fallback and info.status == "fallback"
    assert info.reason == "nominal returned a non-finite or overflowing input"
    np.testing.assert_array_equal(u, u_ze)  # the explicit law, exactly


@pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")
def test_solver_time_out_falls_back_and_is_counted():
    """A time limit no solve can meet: every step that needs the QP falls back to the explicit law."""
    ctrl = SCENE.controller(solver="osqp", nominal=SCENE.nominal(), time_limit=1e-12, dt=0.05)
    with pytest.warns(mn.FallbackWarning, match=r"top reasons: time_limit \("):
        traj = mn.simulate(ctrl, X0, 4.0)  # the sampled loop of the controller's own period
    samples = np.arange(0, len(traj.t), 5)  # dt / sample_dt = 5 rows per hold; row 5k is t_k
    assert len(samples) == 81
    st = traj.status[samples]
    # the nominal meets the CLF row (scaled toward the law by the hold check: "modified"), or the law
    assert "fallback" in set(st) <= {"unchanged", "modified", "fallback"}
    assert traj.fallback_count == int(np.sum(st == "fallback")) > 10
    assert sum(traj.fallback_reasons.values()) == traj.fallback_count
    assert set(traj.fallback_reasons) == {"time_limit"}
    for i in samples[st == "fallback"]:
        law = ctrl.certificate.law(traj.x[i], ctrl.path(float(traj.tau[i])))
        np.testing.assert_array_equal(traj.u[i], law)
    assert traj.min_clearance > 0.0


@pytest.mark.parametrize("value", ["10", b"10", True, np.bool_(True)])
def test_every_numeric_argument_refuses_what_only_converts_to_a_number(value):
    """One conversion (mininav._validation) serves every numeric check: a string or a bool is refused
    by the governor's gain, the controller's tau and a filter's sigma alike, not only by simulate."""
    scene = mn.scenarios.paper("double_integrator")
    with pytest.raises(mn.InvalidArgumentError, match="c must be a real number"):
        mn.PathFollowingController(scene.system, scene.path, scene.obstacles, c=value)
    ctrl = scene.controller()
    with pytest.raises(mn.InvalidArgumentError, match="tau must be a real number"):
        ctrl.step(0.0, scene.x0, value)
