"""The minimally invasive filter (Remark 5): a feasible nominal kept, agreement, faults, nominal=None."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import mininav as mn
from mininav.errors import InvalidArgumentError, SolverError
from mininav.solvers import Backend, BackendResult, register_backend, unregister_backend

BACKENDS = [
    pytest.param(n, marks=pytest.mark.skipif(n not in mn.available_solvers(), reason=f"{n} not installed"))
    for n in [
        "closed-form",
        "osqp",
        "clarabel",
        "daqp",
        "qpsolvers:osqp",
        "qpsolvers:clarabel",
        "qpsolvers:daqp",
        "qpsolvers:proxqp",
        "qpsolvers:quadprog",
    ]
]
coord = st.floats(-3.0, 3.0)


@st.composite
def state(draw, n):
    return (
        np.array([draw(coord) for _ in range(n)]),
        np.array([draw(coord), draw(coord)]),
        np.array([draw(st.floats(-10, 10)), draw(st.floats(-10, 10))]),
    )


def _filter_tolerance(f, x, ze, u, nu):
    """The filter's own post-solve tolerance on the normalized row, in units of u (mininav/filter/core.py).

    ``rtol (scale / |L_gV| + |u| + |b| / |L_gV| + |nu|)`` with ``scale = |alpha3| + |L_fV|``, rebuilt
    here from the system maps and the default decay ``alpha3 = sigma (-<grad V, f(x, u_ze)>)``.
    """
    V, grad, u_ze = f.certificate.evaluate(x, ze)
    Lf, Lg = grad @ f.system.f(x), grad @ f.system.g(x)
    alpha = f.sigma * -(Lf + Lg @ u_ze)
    na = np.linalg.norm(Lg)
    b = -alpha - Lf
    return f.rtol * ((abs(alpha) + abs(Lf)) / na + np.linalg.norm(u) + abs(b) / na + np.linalg.norm(nu))


@pytest.mark.parametrize("solver", BACKENDS)
@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(data=state(5))
# OSQP returned u = [-2.3e-29, 0] here: |a| = 4e-64 and b = -9e-128, so a tolerance without |nu| was ~1e-99.
@example(data=(np.array([0.0, 0.0, 1.0, -4.23858e-64, 0.0]), np.zeros(2), np.array([-1.0, 0.0])))
def test_feasible_nominal_is_returned_unchanged(solver, data):
    """When nu satisfies the row, the filter returns nu itself (it is the QP's unique minimizer)."""
    system = mn.ExtendedUnicycle()
    x, ze, nu = data
    f = mn.MinimallyInvasiveFilter(system, solver=solver)
    a, b = f.constraint(x, ze)
    u, info = f.solve(x, ze, nu)
    if a @ nu <= b - 1e-9 * (abs(b) + np.linalg.norm(a) * np.linalg.norm(nu)):
        assert info.status in ("unchanged", "vacuous") and not info.active
        np.testing.assert_array_equal(u, nu)
    else:  # otherwise the row holds at u to the filter's tolerance, and u moved only along L_g V
        assert info.status == "modified" and not info.fallback, info.reason
        na = np.linalg.norm(a)
        tol = _filter_tolerance(f, x, ze, u, nu)
        assert (a @ u - b) / na <= tol
        d = u - nu
        assert abs(d[0] * a[1] - d[1] * a[0]) / na <= tol


@settings(max_examples=60, deadline=None)
@given(data=state(4))
def test_acceptance_agreement_osqp_clarabel_closed_form(data):
    """The acceptance criterion: "osqp", "clarabel" and "closed-form" give the same u to 1e-5 relative."""
    system = mn.DoubleIntegrator()
    x, ze, nu = data
    ref, _ = mn.MinimallyInvasiveFilter(system, solver="closed-form").solve(x, ze, nu)
    for solver in ("osqp", "clarabel"):
        u, info = mn.MinimallyInvasiveFilter(system, solver=solver).solve(x, ze, nu)
        assert not info.fallback
        # Relative to the size of the problem (|nu|): a component of u may vanish, and an interior
        # point method is accurate to ~sqrt(tolerance) where the row is only weakly active.
        assert np.linalg.norm(u - ref) <= 1e-5 * max(np.linalg.norm(ref), np.linalg.norm(nu))


def test_build_exposes_the_normalized_qp(double_integrator):
    import qpsolvers

    f = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp")
    x, ze, nu = np.array([0.5, -0.3, 1.0, 0.2]), np.array([0.0, 0.1]), np.array([4.0, -1.0])
    a, b = f.constraint(x, ze)
    qp = f.build(x, ze, nu)
    np.testing.assert_allclose(qp.G[0], a / np.linalg.norm(a))
    np.testing.assert_allclose(qp.h[0], b / np.linalg.norm(a))
    np.testing.assert_array_equal(qp.P, np.eye(2))
    np.testing.assert_array_equal(qp.q, -nu)
    assert qp.lb is None and qp.ub is None
    y = qpsolvers.solve_qp(qp.P, qp.q, qp.G, qp.h, solver="daqp")
    u, _ = f.solve(x, ze, nu)
    np.testing.assert_allclose(u, y, rtol=1e-9)


def test_alpha3_choices(double_integrator):
    cert = double_integrator.default_certificate()
    x, ze = np.array([0.5, -0.3, 1.0, 0.2]), np.array([0.0, 0.1])
    V, grad, u_ze = cert.evaluate(x, ze)
    Lf, Lg = double_integrator.lie_derivatives(x, grad)
    sigma = mn.MinimallyInvasiveFilter(double_integrator, solver="closed-form", sigma=0.25)
    np.testing.assert_allclose(sigma.constraint(x, ze)[1], 0.25 * (Lf + Lg @ u_ze) - Lf)
    c3 = mn.MinimallyInvasiveFilter(double_integrator, solver="closed-form", alpha3=1.2)
    np.testing.assert_allclose(c3.constraint(x, ze)[1], -1.2 * V - Lf)
    fn = mn.MinimallyInvasiveFilter(double_integrator, solver="closed-form", alpha3=lambda v: v**2)
    np.testing.assert_allclose(fn.constraint(x, ze)[1], -V * V - Lf)
    with pytest.raises(InvalidArgumentError, match="alpha3 must be 'sigma', 'certificate'"):
        mn.MinimallyInvasiveFilter(double_integrator, alpha3="fast")
    with pytest.raises(InvalidArgumentError, match="sigma must lie in"):
        mn.MinimallyInvasiveFilter(double_integrator, sigma=0.0)


def test_a_certificate_can_carry_the_decay_fraction_its_filters_demand(double_integrator):
    cert = double_integrator.default_certificate()
    x, ze = np.array([0.5, -0.3, 1.0, 0.2]), np.array([0.0, 0.1])
    _, grad, u_ze = cert.evaluate(x, ze)
    Lf, Lg = double_integrator.lie_derivatives(x, grad)
    carried = cert.with_decay_fraction(0.8)
    assert cert.decay_fraction is None and carried is not cert  # the given pair is not changed
    f = mn.MinimallyInvasiveFilter(double_integrator, carried, solver="closed-form")
    assert f.sigma == 0.8
    np.testing.assert_allclose(f.constraint(x, ze)[1], 0.8 * (Lf + Lg @ u_ze) - Lf)
    assert mn.MinimallyInvasiveFilter(double_integrator, cert, solver="closed-form").sigma == 0.5
    assert (
        mn.MinimallyInvasiveFilter(double_integrator, carried, solver="closed-form", sigma=0.3).sigma == 0.3
    )
    assert carried.with_decay_fraction(None).decay_fraction is None
    for bad in (0.0, 1.5, "fast", float("nan")):
        with pytest.raises(InvalidArgumentError, match="sigma must"):
            cert.with_decay_fraction(bad)


def test_vacuous_row_at_the_reference(double_integrator):
    """At x = x_e the gradient vanishes: L_g V = 0 and the row 0 u <= 0 holds for every input."""
    f = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp")
    u, info = f.solve(np.array([1.0, 2.0, 0.0, 0.0]), np.array([1.0, 2.0]), np.array([3.0, -4.0]))
    assert info.status == "vacuous" and not info.fallback
    np.testing.assert_array_equal(u, [3.0, -4.0])
    boxed = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp", bounds=([-1, -1], [1, 1]))
    u, info = boxed.solve(np.array([1.0, 2.0, 0.0, 0.0]), np.array([1.0, 2.0]), np.array([3.0, -4.0]))
    assert info.status == "vacuous"
    np.testing.assert_array_equal(u, [1.0, -1.0])


def test_non_finite_decay_falls_back(double_integrator):
    f = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp", alpha3=lambda v: float("nan"))
    x, ze = np.array([0.5, -0.3, 1.0, 0.2]), np.array([0.0, 0.1])
    u, info = f.solve(x, ze, np.array([4.0, -1.0]))
    assert info.fallback and "non-finite CLF row" in info.reason
    np.testing.assert_array_equal(u, double_integrator.default_certificate().law(x, ze))


# ----------------------------------------------------------------- fault injection
_SOLUTION = np.array([0.1, 0.2])


class _Raises(Backend):
    def solve(self, q, G, h, lb=None, ub=None):
        raise RuntimeError("boom")


class _ReturnsNone(Backend):
    def solve(self, q, G, h, lb=None, ub=None):
        return BackendResult(None, "no_solution", False)


class _ReturnsNaN(Backend):
    def solve(self, q, G, h, lb=None, ub=None):
        return BackendResult(np.array([np.nan, 0.0]), "solved", True, 1)


class _Infeasible(Backend):
    def solve(self, q, G, h, lb=None, ub=None):
        return BackendResult(np.zeros(2), "primal_infeasible", False, 7)


class _Misshapen(Backend):
    def solve(self, q, G, h, lb=None, ub=None):
        return BackendResult(np.zeros(3), "solved", True, 1)


class _WrongType(Backend):
    def solve(self, q, G, h, lb=None, ub=None):
        return (0.0, 0.0)


class _Violates(Backend):
    """Claims success at a point that ignores the row: the post-solve check must catch it."""

    def solve(self, q, G, h, lb=None, ub=None):
        return BackendResult(-q.copy(), "solved", True, 1)


class _Slow(Backend):
    def solve(self, q, G, h, lb=None, ub=None):
        time.sleep(2e-3)
        y = -q.copy()
        viol = G[0] @ y - h[0]
        return BackendResult(y - max(0.0, viol) * G[0], "solved", True, 1)  # the right answer, but late


FAULTS = {
    "fault-raises": (_Raises, "solver raised RuntimeError: boom", "solver_raised"),
    "fault-none": (_ReturnsNone, r"no solution \(status no_solution\)", "no_solution"),
    "fault-nan": (_ReturnsNaN, "non-finite or overflowing solution", "solution_nonfinite"),
    "fault-infeasible": (_Infeasible, "solver status primal_infeasible", "solver_status"),
    "fault-misshapen": (_Misshapen, "misshapen solution", "misshapen"),
    "fault-type": (_WrongType, "solver returned tuple, not a BackendResult", "bad_result"),
    "fault-violates": (_Violates, "CLF row violated by", "row_violated"),
    "fault-slow": (_Slow, r"time limit exceeded \(.* s > 0.001 s\)", "time_limit"),
}


@pytest.fixture
def faults():
    """The fault-injection backends, registered for one test and removed afterwards."""
    for name, (cls, *_) in FAULTS.items():
        register_backend(name, cls)
    yield FAULTS
    for name in FAULTS:
        unregister_backend(name)


@pytest.fixture(scope="module")
def di_scene():
    return mn.scenarios.paper("double_integrator")


@pytest.mark.parametrize("name", list(FAULTS))
def test_fault_falls_back_to_the_explicit_law(name, di_scene, faults):
    _, reason, code = faults[name]
    opts = dict(time_limit=1e-3) if name == "fault-slow" else {}
    ctrl = di_scene.controller(solver=name, nominal=di_scene.nominal(), **opts)
    # One step where the PD nominal violates the row: the fallback is the explicit law, recorded in StepInfo.
    x = np.array([0.3, 0.4, 1.0, -0.5])
    u, _, info = ctrl.step(0.0, x, 0.5)
    assert info.fallback and info.status == "fallback"
    import re

    assert re.search(reason, info.reason), info.reason
    assert info.code == code and code in mn.info.REASONS
    np.testing.assert_array_equal(u, ctrl.certificate.law(x, ctrl.path(0.5)))
    # The closed loop goes on, with every fallback counted on the Trajectory.  Switching between
    # the nominal and the explicit law is discontinuous, so run it as a digital controller
    # (zero-order hold): an adaptive integrator would grind on the switching surface.
    with pytest.warns(mn.FallbackWarning, match=rf"fell back to the explicit law; top reasons: {code} \("):
        traj = mn.simulate(ctrl, di_scene.x0, t_final=1.0, dt=0.01)
    assert traj.success and traj.t[-1] == pytest.approx(1.0)
    assert traj.fallback_count > 0
    assert set(traj.fallback_reasons) == {code}
    assert traj.fallback.any() and set(traj.status[traj.fallback]) == {"fallback"}
    assert traj.min_clearance > 0


@pytest.mark.parametrize("name", ["fault-raises", "fault-nan", "fault-violates"])
def test_strict_raises(name, di_scene, faults):
    ctrl = di_scene.controller(solver=name, nominal=di_scene.nominal(), strict=True)
    with pytest.raises(SolverError, match=f"solver '{name}' failed: "):
        ctrl.step(0.0, np.array([0.3, 0.4, 1.0, -0.5]), 0.5)
    with pytest.raises(SolverError, match="failed"):
        mn.simulate(ctrl, di_scene.x0, t_final=1.0, dt=0.01)


def test_no_finite_fallback_is_an_error(double_integrator, faults):
    """A failure with a non-finite explicit law has nothing safe to fall back on: SolverError, never NaN."""
    f = mn.MinimallyInvasiveFilter(double_integrator, solver="fault-raises")
    x, ze = np.array([0.5, -0.3, 1.0, 0.2]), np.array([0.0, 0.1])
    V, grad, _ = f.certificate.evaluate(x, ze)
    with pytest.raises(SolverError, match="explicit law .* is not finite either"):
        f.filter_prepared(x, np.array([4.0, -1.0]), V, grad, np.array([np.nan, 0.0]))


# ------------------------------------------------------------------ nominal = None
@pytest.mark.parametrize("solver", ["osqp", "closed-form"])
def test_nominal_none_is_the_explicit_closed_loop(solver, di_scene):
    explicit = mn.simulate(di_scene.controller(solver=None), di_scene.x0, t_final=20.0)
    filtered = mn.simulate(di_scene.controller(solver=solver, nominal=None), di_scene.x0, t_final=20.0)
    assert filtered.fallback_count == 0
    assert set(filtered.status) <= {"unchanged", "vacuous"}
    np.testing.assert_allclose(filtered.x, explicit.x, atol=1e-6)
    np.testing.assert_allclose(filtered.tau, explicit.tau, atol=1e-6)


def test_nominal_none_extended_unicycle():
    sc = mn.scenarios.paper("extended_unicycle")
    with pytest.warns(mn.OutsideTubeWarning):
        explicit = mn.simulate(sc.controller(solver=None), sc.x0, t_final=5.0)
    with pytest.warns(mn.OutsideTubeWarning):
        filtered = mn.simulate(sc.controller(solver="osqp", nominal=None), sc.x0, t_final=5.0)
    assert filtered.fallback_count == 0
    np.testing.assert_allclose(filtered.x, explicit.x, atol=1e-5)
