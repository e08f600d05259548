"""Issue 10, items 1 and 5: nothing silent, and the error contract everywhere.

Each test here failed on the code before the fix (the defect it pins is in its docstring).
"""

from __future__ import annotations

import functools
import sys
import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.solvers import make_backend

SCENE = mn.scenarios.paper("double_integrator")
DI = SCENE.system
X0 = SCENE.x0
X_OFF = X0 + np.array([0.3, 0.1, 0.0, 0.0])  # off the path: the CLF row is not vacuous


# ---------------------------------------------------------------------------
# StepInfo.in_tube
# ---------------------------------------------------------------------------
def test_in_tube_is_none_for_the_filter_alone():
    """Was False: the standalone filter knows no obstacles, so d is nan and the answer is unknown."""
    filt = mn.MinimallyInvasiveFilter(DI, None, solver="osqp")
    _, info = filt.solve(X_OFF, [0.0, 0.0], [1.0, 1.0])
    assert np.isnan(info.d)
    assert info.in_tube is None


def test_in_tube_is_a_bool_in_the_controller():
    ctrl = SCENE.controller(solver="osqp")
    _, _, info = ctrl.step(0.0, X0, 0.0)
    assert info.in_tube is True
    _, _, info = ctrl.step(0.0, X0 + np.array([5.0, 5.0, 0.0, 0.0]), 0.0)
    assert info.in_tube is False


# ---------------------------------------------------------------------------
# A huge nominal is treated like NaN
# ---------------------------------------------------------------------------
def test_an_overflowing_nu_falls_back_like_nan():
    """Was returned unchanged and labelled "modified", the row violated by 7.8e182 (tolerance ~ |nu|)."""
    filt = mn.MinimallyInvasiveFilter(DI, None, solver="osqp")
    u, info = filt.solve(X_OFF, [0.0, 0.0], [1e200, 1e200])
    assert info.status == "fallback" and info.code == "nominal_nonfinite"
    assert (
        info.reason
        == "nominal returned a non-finite or overflowing input: |nu| = 1.41e+200 > 1e15 max(1, |u_ze(x)|)"
    )
    np.testing.assert_array_equal(u, DI.default_certificate().law(X_OFF, [0.0, 0.0]))
    # below the threshold (1e15 max(1, |u_ze|)) the filter works as usual, and its answer holds the row
    u, info = filt.solve(X_OFF, [0.0, 0.0], [1e13, 1e13])
    assert info.status == "modified" and not info.fallback
    assert info.residual <= 1e-6 * 1e13


def test_an_overflowing_external_action_falls_back():
    ctrl = SCENE.controller(solver="osqp")
    u, _, info = ctrl.step(0.0, X_OFF, 0.0, nu=[1e200, -1e200])
    assert info.code == "nominal_nonfinite"
    assert np.all(np.abs(u) < 100.0)


def test_an_overflowing_nominal_falls_back_and_warns():
    ctrl = SCENE.controller(solver="osqp", nominal=lambda t, x: np.array([1e200, 1e200]))
    with pytest.warns(mn.FallbackWarning, match=r"top reasons: nominal_nonfinite \(\d+\)"):
        traj = mn.simulate(ctrl, X0, 1.0, dt=0.05)
    assert set(traj.fallback_reasons) == {"nominal_nonfinite"}
    _, _, info = ctrl.step(0.0, X0, 0.0)
    assert info.reason.endswith(": |nu| = 1.41e+200 > 1e15 max(1, |u_ze(x)|)")
    strict = SCENE.controller(solver="osqp", nominal=lambda t, x: np.array([1e200, 1e200]), strict="nominal")
    with pytest.raises(mn.InvalidArgumentError, match=r"nominal\(t, x\) returned an overflowing input"):
        strict.step(0.0, X0, 0.0)


# ---------------------------------------------------------------------------
# The nominal's signature, strict="nominal"
# ---------------------------------------------------------------------------
class _Policy:
    def __call__(self, t, x):
        return -x[:2]

    def act(self, t, x):
        return -x[:2]


def _with_gain(k, t, x):
    return -k * x[:2]


@pytest.mark.parametrize(
    "nominal",
    [
        functools.partial(_with_gain, 2.0),
        _Policy().act,
        _Policy(),
        lambda *args: -args[1][:2],
        lambda t, x, gain=1.0: -gain * x[:2],
        np.maximum,  # a ufunc: no introspectable signature, accepted (its calls tell)
    ],
    ids=["partial", "bound-method", "callable-object", "star-args", "default-arg", "ufunc"],
)
def test_nominals_that_take_t_and_x_are_accepted(nominal):
    SCENE.controller(solver="osqp", nominal=nominal)


def test_a_nominal_of_the_state_alone_is_refused_at_construction():
    """Was accepted, then fell back on every call (3230 of 3230) with no warning."""
    with pytest.raises(
        mn.InvalidArgumentError, match=r"nominal must be callable as nominal\(t, x\) -> u"
    ) as exc:
        SCENE.controller(solver="osqp", nominal=lambda x: -x[:2])
    assert "lambda t, x: policy(x)" in str(exc.value)


def _nan_nominal(t, x):
    return np.array([np.nan, 0.0])


def _raising_nominal(t, x):
    raise RuntimeError("sensor dropout")


def test_strict_nominal_raises_on_nominal_faults():
    ctrl = SCENE.controller(solver="osqp", nominal=_nan_nominal, strict="nominal")
    with pytest.raises(
        mn.InvalidArgumentError, match=r"nominal\(t, x\) returned a non-finite input \[nan, 0.0\]"
    ):
        ctrl.step(0.0, X0, 0.0)
    ctrl = SCENE.controller(solver="osqp", nominal=_raising_nominal, strict="nominal")
    with pytest.raises(RuntimeError, match="sensor dropout"):
        ctrl.step(0.0, X0, 0.0)


def test_strict_nominal_lets_solver_hiccups_fall_back():
    """A time limit no solve meets: strict="nominal" falls back, strict=True raises (as before)."""
    ctrl = SCENE.controller(solver="osqp", nominal=SCENE.nominal(), time_limit=1e-12, strict="nominal")
    _, _, info = ctrl.step(0.0, X_OFF, 0.0, nu=[50.0, 50.0])
    assert info.fallback and info.code == "time_limit"
    assert ctrl.strict == "nominal" and ctrl.filter.strict is False
    hard = SCENE.controller(solver="osqp", nominal=SCENE.nominal(), time_limit=1e-12, strict=True)
    with pytest.raises(mn.SolverError, match="time limit exceeded"):
        hard.step(0.0, X_OFF, 0.0, nu=[50.0, 50.0])


# ---------------------------------------------------------------------------
# The continuous FallbackWarning points faulty nominals to the sampled loop
# ---------------------------------------------------------------------------
def _sometimes_nan(t, x):
    if (t % 0.5) < 0.1:
        return np.array([np.nan, 0.0])
    return -4.0 * (x[:2] - SCENE.path.endpoint) - 4.0 * x[2:]


def test_the_continuous_fallback_warning_points_to_the_sampled_loop():
    ctrl = SCENE.controller(solver="osqp", nominal=_sometimes_nan)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mn.simulate(ctrl, X0, 2.0)
    fallback = [w for w in caught if issubclass(w.category, mn.FallbackWarning)]
    assert len(fallback) == 1
    text = str(fallback[0].message)
    assert "top reasons: nominal_nonfinite" in text
    assert "simulate the sampled loop, mininav.simulate(ctrl, x0, t_final, dt=...)" in text


def test_the_sampled_fallback_warning_has_no_such_hint():
    ctrl = SCENE.controller(solver="osqp", nominal=_sometimes_nan)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mn.simulate(ctrl, X0, 2.0, dt=0.05)
    fallback = [w for w in caught if issubclass(w.category, mn.FallbackWarning)]
    assert len(fallback) == 1 and "sampled loop" not in str(fallback[0].message)


# ---------------------------------------------------------------------------
# mininav demo prints the fallbacks, by code
# ---------------------------------------------------------------------------
def test_the_demo_prints_the_fallback_count_and_codes(monkeypatch, capsys):
    from mininav.scenarios import Scenario
    from mininav.tools.cli import main

    monkeypatch.setattr(Scenario, "nominal", lambda self: _sometimes_nan)
    main(["demo", "--t-final", "2"])
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "fallbacks:" in ln)
    assert line.split(":", 1)[1].split()[0] != "0"
    assert "(nominal_nonfinite: " in line
    assert "warning (SimulationCheckWarning)" not in out or "promises" in out


# ---------------------------------------------------------------------------
# Clarabel with a slack near V = 0
# ---------------------------------------------------------------------------
def test_clarabel_solves_the_far_row_qp_of_a_slack_near_v0():
    """A QP recorded near V = 0 (slack, bounds): Clarabel stopped with insufficient_progress."""
    backend = make_backend(
        "clarabel", np.eye(3), 1, np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, np.inf])
    )
    q = np.array([0.93720913, -0.3487679, 0.0])
    G = np.array([[0.99890764, 0.04672827, -0.31622777]])
    box = 0.89176044
    res = backend.solve(
        q, G, np.array([130.44668069]), np.array([-box, -box, 0.0]), np.array([box, box, np.inf])
    )
    assert res.ok, res.status
    np.testing.assert_allclose(res.x[:2], [-box, 0.3487679], atol=1e-7)
    assert 0.0 <= res.x[2] < 1e-6  # the slack: 0, to the interior point's own margin


def test_clarabel_solves_a_stream_of_far_row_qps():
    """300 QPs like those of a slack with bounds near V = 0 (the CLF row 100-200 box sizes away).

    With Clarabel's default refinement 242 of them stopped with insufficient_progress (in a 30 s run
    of the paper's DI with slack=10 and bounds=+-0.3: 7202 of 17144 solves fell back); none now.
    """
    rng = np.random.default_rng(0)
    backend = make_backend(
        "clarabel", np.eye(3), 1, np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, np.inf])
    )
    for _ in range(300):
        angle = rng.uniform(0.0, 2.0 * np.pi)
        q = np.append(rng.uniform(-1.2, 1.2, 2), 0.0)
        G = np.array([[np.cos(angle), np.sin(angle), -0.31622777]])
        box = rng.uniform(0.5, 1.0)
        lb, ub = np.array([-box, -box, 0.0]), np.array([box, box, np.inf])
        res = backend.solve(q, G, np.array([rng.uniform(100.0, 200.0)]), lb, ub)
        assert res.ok, res.status
        np.testing.assert_allclose(res.x[:2], np.clip(-q[:2], -box, box), atol=1e-7)


# ---------------------------------------------------------------------------
# The error contract: backend options (as TypeError too), random_scene, Dask, certificates
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "solver, options",
    [
        ("osqp", dict(nope=1)),
        ("clarabel", dict(nope=1)),
        ("daqp", dict(nope=1)),
        ("qpsolvers:osqp", dict(nope=1)),
    ],
)
def test_a_rejected_option_is_a_mininav_error_and_both_builtins(solver, options):
    if solver not in mn.available_solvers():
        pytest.skip(f"{solver} not installed")
    with pytest.raises(mn.SolverOptionError, match=r"solver_options: \S+ rejected nope=1") as exc:
        SCENE.controller(solver=solver, solver_options=options)
    assert isinstance(exc.value, mn.MininavError)
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, TypeError)


def test_random_scene_that_cannot_be_placed_is_an_infeasible_error(monkeypatch):
    """Was a bare RuntimeError."""
    monkeypatch.setattr(mn.scenarios, "_ATTEMPTS", 1)
    with pytest.raises(
        mn.InfeasibleError, match=r"random_scene\(seed=0\): no scene with \d+ segments and 400 circles"
    ):
        mn.scenarios.random_scene(0, n_circles=400, radius=(0.3, 0.35))


def test_a_missing_dask_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(
        mn.ExtraNotInstalledError, match=r"needs dask.distributed.*pip install 'mininav\[dask\]'"
    ) as exc:
        mn.sweep(scheduler="tcp://127.0.0.1:1", backends=["osqp"])
    assert isinstance(exc.value, ImportError) and isinstance(exc.value, ValueError)


class _Bare(mn.Certificate):
    system = DI
    certified = True


@pytest.mark.parametrize(
    "call, match",
    [
        (
            lambda c: c.evaluate(np.zeros(4), np.zeros(2)),
            r"_Bare.evaluate\(x, ze\) is not implemented: .*\(V, grad_V, u_ze\)",
        ),
        (lambda c: c.alpha3(1.0), r"_Bare.alpha3\(V\) is not implemented: a Certificate must return a float"),
        (
            lambda c: c.eta(np.zeros((1, 2)), np.zeros(2), np.zeros(4)),
            r"_Bare.eta\(q, ze, x\) is not implemented.*or radial_level",
        ),
        (lambda c: c.eta_lipschitz(1.0), r"_Bare.eta_lipschitz\(rho\) is not implemented"),
    ],
    ids=["evaluate", "alpha3", "eta", "eta_lipschitz"],
)
def test_a_missing_certificate_method_is_named(call, match):
    """Was an empty NotImplementedError."""
    with pytest.raises(mn.MissingMethodError, match=match) as exc:
        call(_Bare())
    assert isinstance(exc.value, NotImplementedError) and isinstance(exc.value, mn.MininavError)
