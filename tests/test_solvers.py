"""The QP backends: optimality against the closed form, agreement with bounds and slack, KKT, registry."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize as so
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import mininav as mn
from mininav import solvers
from mininav.errors import InvalidArgumentError, SolverNotInstalledError
from mininav.solvers.closed_form import ClosedFormBackend

NATIVE = ["osqp", "clarabel", "daqp"]
QPSOLVERS = ["osqp", "clarabel", "daqp", "proxqp", "piqp", "quadprog", "cvxopt", "highs", "scs", "qpalm"]


def _param(name):
    return pytest.param(
        name, marks=pytest.mark.skipif(name not in mn.available_solvers(), reason=f"{name} not installed")
    )


#: Every QP backend here (a missing one skips only its own case).
BACKENDS = [_param(n) for n in NATIVE] + [_param(f"qpsolvers:{n}") for n in QPSOLVERS]

_HYP = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
coord = st.floats(-3.0, 3.0, allow_nan=False)
vec2 = st.tuples(st.floats(-10.0, 10.0), st.floats(-10.0, 10.0)).map(np.array)


@st.composite
def di_state(draw):
    x = np.array([draw(coord) for _ in range(4)])
    return x, np.array([draw(coord), draw(coord)]), draw(vec2)


@st.composite
def eu_state(draw):
    """Random states of the extended unicycle, half of them near the goal (|L_gV| down to ~1e-6)."""
    ze = np.array([draw(coord), draw(coord)])
    if draw(st.booleans()):
        r = draw(st.floats(1e-4, 1e-2))
        off = r * np.array([draw(st.floats(-1, 1)), draw(st.floats(-1, 1))])
        x = np.r_[
            ze + off, draw(st.floats(-np.pi, np.pi)), r * draw(st.floats(-1, 1)), r * draw(st.floats(-1, 1))
        ]
        nu = r * draw(vec2)
    else:
        x = np.r_[draw(coord), draw(coord), draw(st.floats(-np.pi, np.pi)), draw(coord), draw(coord)]
        nu = draw(vec2)
    return x, ze, nu


def _rel(u, ref, nu):
    return np.linalg.norm(u - ref) / max(np.linalg.norm(ref), np.linalg.norm(nu), 1e-300)


def _closed_form_case(system, solver, state):
    x, ze, nu = state
    u_ref, ref_info = mn.MinimallyInvasiveFilter(system, solver="closed-form").solve(x, ze, nu)
    assert not ref_info.fallback, ref_info.reason  # a reference that fell back is no reference
    u, info = mn.MinimallyInvasiveFilter(system, solver=solver).solve(x, ze, nu)
    assert not info.fallback, info.reason
    assert _rel(u, u_ref, nu) < 1e-6


@pytest.mark.parametrize("solver", BACKENDS)
@_HYP
@given(state=di_state())
def test_matches_closed_form_double_integrator(solver, state):
    _closed_form_case(mn.DoubleIntegrator(), solver, state)


@pytest.mark.parametrize("solver", BACKENDS)
@_HYP
@given(state=eu_state())
# |L_g V| = 2.2e-308: the closed form's step (a'nu - b) / |a|^2 overflowed and it fell back, while the
# backends projected correctly to [1, 0]; the test compared them with the fallback.
@example(state=(np.array([0.0, 0.0, 0.0, 0.0, np.finfo(float).tiny]), np.zeros(2), np.array([1.0, 4.0])))
def test_matches_closed_form_extended_unicycle(solver, state):
    _closed_form_case(mn.ExtendedUnicycle(), solver, state)


def test_closed_form_is_the_halfspace_projection(double_integrator):
    """The reference itself: u = nu - max(0, a'nu - b) a / |a|^2 (Remark 5), from the unnormalized row."""
    f = mn.MinimallyInvasiveFilter(double_integrator, solver="closed-form")
    x, ze, nu = np.array([0.5, -0.3, 1.0, 0.2]), np.array([0.0, 0.1]), np.array([4.0, -1.0])
    a, b = f.constraint(x, ze)
    assert a @ nu > b  # the nominal violates the row here
    u, info = f.solve(x, ze, nu)
    np.testing.assert_allclose(u, nu - (a @ nu - b) / (a @ a) * a, rtol=1e-12)
    assert info.status == "modified" and info.active
    assert abs(a @ u - b) <= 1e-12 * (abs(b) + np.linalg.norm(a) * np.linalg.norm(u))


@pytest.mark.parametrize("solver", BACKENDS)
def test_backend_returns_a_feasible_nominal(solver, double_integrator):
    """Minimal invasiveness at the backend itself: on the filter's QP with nu feasible, y = nu."""
    f = mn.MinimallyInvasiveFilter(double_integrator, solver="closed-form")
    x, ze, nu = np.array([0.5, -0.3, -1.0, 0.2]), np.array([0.0, 0.1]), np.array([-1.0, 0.5])
    qp = f.build(x, ze, nu)
    assert (qp.G @ nu)[0] < qp.h[0]
    backend = solvers.make_backend(solver, qp.P, 1)
    res = backend.solve(qp.q, qp.G, qp.h)
    assert res.ok
    np.testing.assert_allclose(np.asarray(res.x), nu, rtol=1e-6, atol=1e-7)


# --------------------------------------------------------------- bounds and slack
BOUNDS = ([-2.0, -1.0], [2.0, 1.5])


def _kkt_residual(qp, y):
    """Stationarity and feasibility of ``y`` for the QP, with the best nonnegative multipliers.

    Active constraints (within 1e-6 of their bound, relative) get multipliers from a
    nonnegative least-squares fit of ``P y + q + sum w_i n_i = 0``; the
    residual is that misfit plus the primal violation, relative to ``|q|``.
    """
    grad = qp.P @ y + qp.q
    normals, viol = [], max(0.0, float(qp.G[0] @ y - qp.h[0]))
    scale = max(1.0, np.linalg.norm(qp.q), abs(qp.h[0]))
    if qp.G[0] @ y - qp.h[0] > -1e-6 * scale:
        normals.append(qp.G[0])
    for j in range(len(y)):
        e = np.eye(len(y))[j]
        if qp.ub is not None and np.isfinite(qp.ub[j]):
            viol = max(viol, y[j] - qp.ub[j])
            if y[j] - qp.ub[j] > -1e-6 * scale:
                normals.append(e)
        if qp.lb is not None and np.isfinite(qp.lb[j]):
            viol = max(viol, qp.lb[j] - y[j])
            if qp.lb[j] - y[j] > -1e-6 * scale:
                normals.append(-e)
    if normals:
        _, misfit = so.nnls(np.array(normals).T, -grad)
    else:
        misfit = np.linalg.norm(grad)
    return (misfit + viol) / scale


@pytest.mark.parametrize("slack", [None, 10.0])
@pytest.mark.parametrize("system", [mn.DoubleIntegrator(), mn.ExtendedUnicycle()], ids=["DI", "EU"])
def test_bounded_backends_agree_and_meet_kkt(system, slack):
    real = NATIVE + [f"qpsolvers:{n}" for n in QPSOLVERS]  # not the fault backends other tests register
    names = [n for n in mn.available_solvers() if n in real]
    assert len(names) >= 3
    filters = {n: mn.MinimallyInvasiveFilter(system, solver=n, bounds=BOUNDS, slack=slack) for n in names}
    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(60):
        x, ze, nu = 0.4 * rng.normal(size=system.n), 0.4 * rng.normal(size=2), 3.0 * rng.normal(size=2)
        qp = filters[names[0]].build(x, ze, nu)
        out = {n: f.solve(x, ze, nu) for n, f in filters.items()}
        failed = {n for n, (_, info) in out.items() if info.fallback}
        if failed:  # infeasible without slack: every backend must say so
            assert slack is None and failed == set(names), {n: out[n][1].reason for n in failed}
            continue
        solved += 1
        ref = out["daqp" if "daqp" in out else names[0]][0]
        for n, (u, info) in out.items():
            assert np.linalg.norm(u - ref) <= 1e-5 * max(np.linalg.norm(ref), np.linalg.norm(nu)), n
            y = u if slack is None else np.r_[u, info.slack]
            assert _kkt_residual(qp, y) < 1e-6, n
            assert np.all(u >= np.array(BOUNDS[0]) - 1e-9) and np.all(u <= np.array(BOUNDS[1]) + 1e-9)
    assert solved >= 10


def test_slack_makes_the_bounded_row_feasible(double_integrator):
    """Where the box makes the row infeasible, the slack absorbs it: delta = a'u - b > 0 at a box corner."""
    x, ze, nu = np.array([2.0, 2.0, 3.0, 3.0]), np.zeros(2), np.array([1.0, 1.0])
    hard = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp", bounds=BOUNDS)
    u, info = hard.solve(x, ze, nu)
    assert info.fallback and "infeasible" in info.reason
    soft = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp", bounds=BOUNDS, slack=10.0)
    u, info = soft.solve(x, ze, nu)
    qp = soft.build(x, ze, nu)
    assert not info.fallback and info.slack > 0.1
    np.testing.assert_allclose(qp.G[0, :2] @ u - info.slack, qp.h[0], rtol=1e-6)
    assert _kkt_residual(qp, np.r_[u, info.slack]) < 1e-6


# -------------------------------------------------------------------- registry
def test_closed_form_with_bounds_and_slack_is_the_qp(double_integrator):
    """The closed form solves one row plus a box (and the slack's delta >= 0) exactly: OSQP agrees."""
    rng = np.random.default_rng(0)
    for kw in (dict(bounds=BOUNDS), dict(bounds=BOUNDS, slack=10.0)):
        exact = mn.MinimallyInvasiveFilter(double_integrator, solver="closed-form", **kw)
        ref = mn.MinimallyInvasiveFilter(double_integrator, solver="clarabel", **kw)
        moved = 0
        for _ in range(40):
            x, nu = rng.normal(0.0, 0.01, 4), rng.normal(0.0, 3.0, 2)
            u, info = exact.solve(x, np.zeros(2), nu)
            u_ref, info_ref = ref.solve(x, np.zeros(2), nu)
            assert info.fallback == info_ref.fallback
            if not info.fallback:
                assert np.all((u >= BOUNDS[0]) & (u <= BOUNDS[1]))
                np.testing.assert_allclose(u, u_ref, atol=1e-6 * max(1.0, np.linalg.norm(nu)))
                np.testing.assert_allclose(
                    info.slack, info_ref.slack, atol=1e-6 * max(1.0, np.linalg.norm(nu))
                )
                moved += info.status == "modified"
        assert moved >= 20


def test_unknown_solver_lists_installed(double_integrator):
    with pytest.raises(
        InvalidArgumentError, match=r"solver must be one of 'closed-form', 'osqp'.*got 'gurobi-ish'"
    ):
        mn.MinimallyInvasiveFilter(double_integrator, solver="gurobi-ish")
    with pytest.raises(
        SolverNotInstalledError, match=r"qpsolvers has no installed solver 'nope'; installed: .*osqp"
    ):
        mn.MinimallyInvasiveFilter(double_integrator, solver="qpsolvers:nope")


def test_missing_backend_names_its_extra(double_integrator, monkeypatch):
    monkeypatch.delitem(solvers._REGISTRY, "daqp")
    assert "daqp" not in mn.available_solvers()
    with pytest.raises(
        SolverNotInstalledError, match=r"solver='daqp' is not installed: pip install 'mininav\[daqp\]'"
    ):
        mn.MinimallyInvasiveFilter(double_integrator, solver="daqp")


def test_available_solvers_lists_qpsolvers():
    import qpsolvers

    names = mn.available_solvers()
    assert names[0] == "closed-form" and "osqp" in names
    assert [n for n in names if n.startswith("qpsolvers:")] == [
        f"qpsolvers:{n}" for n in qpsolvers.available_solvers
    ]


def test_register_backend_rejects_non_backends():
    with pytest.raises(InvalidArgumentError, match="cls must be a subclass of mininav.solvers.Backend"):
        solvers.register_backend("bad", dict)


def test_unregister_backend_removes_what_register_backend_added(double_integrator):
    class Mine(ClosedFormBackend):
        pass

    before = mn.available_solvers()
    solvers.register_backend("mine", Mine)
    try:
        assert sorted(mn.available_solvers()) == sorted(before + ["mine"])
        assert isinstance(mn.MinimallyInvasiveFilter(double_integrator, solver="mine").backend, Mine)
    finally:
        solvers.unregister_backend("mine")
    assert mn.available_solvers() == before
    with pytest.raises(InvalidArgumentError, match=r"solver must be one of .* got 'mine'"):
        mn.MinimallyInvasiveFilter(double_integrator, solver="mine")
    with pytest.raises(
        InvalidArgumentError, match=r"no backend is registered under 'mine'; registered: closed-form"
    ):
        solvers.unregister_backend("mine")


@pytest.mark.parametrize("solver", ["osqp", "clarabel", "daqp"])
def test_unknown_option_is_an_error(solver, double_integrator):
    if solver not in mn.available_solvers():
        pytest.skip(f"{solver} not installed")
    with pytest.raises((TypeError, ValueError)):
        mn.MinimallyInvasiveFilter(double_integrator, solver=solver, solver_options={"no_such_setting": 1})


def test_osqp_prints_nothing(double_integrator, capsys):
    """osqp 1.1 prints "Polishing not needed" even with verbose=False; the backend swallows it."""
    f = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp", bounds=BOUNDS)
    rng = np.random.default_rng(0)
    for _ in range(50):
        f.solve(rng.normal(size=4), rng.normal(size=2), 3 * rng.normal(size=2))
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize("solver", ["osqp", "clarabel", "daqp", "qpsolvers:osqp"])
def test_raw_call_solves_the_last_problem(solver, double_integrator):
    if solver not in mn.available_solvers():
        pytest.skip(f"{solver} not installed")
    """The bench's bare call re-solves the backend's last QP: its answer is that QP's projection."""
    f = mn.MinimallyInvasiveFilter(double_integrator, solver="closed-form")
    backend = solvers.make_backend(solver, np.eye(2), 1)
    x, ze = np.array([0.5, -0.3, 1.0, 0.2]), np.array([0.0, 0.1])
    for nu in (np.array([-3.0, 2.0]), np.array([4.0, -1.0])):  # the second one is the last problem
        qp = f.build(x, ze, nu)
        assert (qp.G @ nu)[0] > qp.h[0]  # nu violates the row: the answer is not nu
        assert backend.solve(qp.q, qp.G, qp.h).ok
    ref = nu - ((qp.G @ nu)[0] - qp.h[0]) * qp.G[0]  # the half-space projection (|G| = 1)
    out = backend.raw_call()()
    y = out[0] if isinstance(out, tuple) else getattr(out, "x", out)  # daqp: a tuple; osqp, clarabel: .x
    np.testing.assert_allclose(np.asarray(y, dtype=float), ref, rtol=1e-6, atol=1e-9)
