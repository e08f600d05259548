"""ctrl.step_batch equals ctrl.step row by row (issue 12, item 1), and the bounded batch filter."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mininav as mn

RNG_SEED = 12
SYSTEMS = ["double_integrator", "extended_unicycle"]


def _states(sc, N, rng):
    n = sc.system.n
    X = np.asarray(sc.x0, float) + rng.normal(0.0, 0.3, (N, n))
    X[:, :2] = rng.uniform([0.0, -0.5], [5.0, 1.5], (N, 2))
    T = sc.path.length
    Tau = rng.uniform(0.0, 2.0 * T, N)
    Tau[:3], Tau[3:6] = 0.0, T  # the clamped ends of the path
    return X, Tau


def _nominal(name, goal):
    if name == "double_integrator":
        return lambda t, x: -4.0 * (x[..., :2] - goal) - 4.0 * x[..., 2:4]
    return lambda t, x: np.stack([0.5 - x[..., 3], -x[..., 4]], axis=-1)


def _close(a, b, tol=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    both = np.isfinite(a) & np.isfinite(b)
    assert np.array_equal(np.isfinite(a), np.isfinite(b))
    assert np.all(np.abs(a[both] - b[both]) <= tol * np.maximum(1.0, np.abs(b[both])))


def _compare(ctrl, X, Tau, Nu=None, t=0.3):
    U, Td, info = ctrl.step_batch(t, X, Tau, Nu)
    assert U.shape == (len(X), ctrl.system.m) and Td.shape == (len(X),) and len(info) == len(X)
    for i in range(len(X)):
        u, td, si = ctrl.step(t, X[i], Tau[i], None if Nu is None else Nu[i])
        _close(U[i], u)
        _close(Td[i], td)
        _close(info.V[i], si.V)
        _close(info.d[i], si.d)
        _close(info.z_e[i], si.z_e)
        assert info.status[i] == si.status, (i, info.status[i], si.status)
        assert info.code[i] == si.code and info.fallback[i] == si.fallback
        assert info.active[i] == si.active
    return info


CASES = [
    dict(solver=None),
    dict(solver=None, bounds=(-3.0, 3.0)),
    dict(solver="closed-form"),
    dict(solver="closed-form", nominal="batched"),
    dict(solver="closed-form", nominal="batched", floor=0.2),
    dict(solver="osqp", nominal="batched", bounds=(-3.0, 3.0)),
    dict(solver="clarabel", nominal="per-state"),
    dict(solver="closed-form", safe_level="sampled", nominal="batched"),
    dict(solver="closed-form", nominal="batched", bounds=(-3.0, 3.0)),
    dict(solver="closed-form", nominal="batched", bounds=([-2.0, -np.inf], [1.5, 2.5]), floor=0.2),
    dict(solver="closed-form", nominal="batched", bounds=(-3.0, 3.0), slack=10.0),
]


@pytest.mark.parametrize("name", SYSTEMS)
@pytest.mark.parametrize("case", range(len(CASES)))
def test_step_batch_equals_step(name, case):
    kw = dict(CASES[case])
    if kw.get("solver") == "clarabel" and "clarabel" not in mn.available_solvers():
        pytest.skip("clarabel is not installed")
    sc = mn.scenarios.paper(name)
    rng = np.random.default_rng(RNG_SEED + case)
    X, Tau = _states(sc, 60, rng)
    kind = kw.pop("nominal", None)
    if kind is not None:
        kw["nominal"] = _nominal(name, sc.path.endpoint)
        kw["nominal_batched"] = kind == "batched"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.CertificateWarning)
        ctrl = mn.PathFollowingController(sc.system, sc.path, sc.obstacles, **kw)
    if kind == "per-state":
        with pytest.warns(mn.MininavWarning, match="once per row"):
            info = _compare(ctrl, X, Tau)
        assert not info.vectorized
    else:
        info = _compare(ctrl, X, Tau)
        plain = kw["solver"] is None or (kw["solver"] == "closed-form" and "slack" not in kw)
        assert info.vectorized == plain


@pytest.mark.parametrize("name", SYSTEMS)
def test_step_batch_polygons_and_external_actions(name):
    sc = mn.scenarios.paper(name)
    poly = mn.Polygons([[[1.5, 0.8], [2.5, 0.8], [2.0, 1.3]]]) | sc.obstacles
    ctrl = mn.PathFollowingController(sc.system, sc.path, poly, solver="closed-form")
    rng = np.random.default_rng(3)
    X, Tau = _states(sc, 40, rng)
    Nu = rng.normal(0.0, 5.0, (40, sc.system.m))
    info = _compare(ctrl, X, Tau, Nu)
    assert info.vectorized and (info.status == "modified").any()


@pytest.mark.parametrize("name", SYSTEMS)
def test_step_batch_bounded_closed_form_external_actions(name):
    """Large external actions against a box: the row and the box active together, infeasible rows
    (the box misses the half-space) fall back to the clipped explicit law, all equal to ``step``."""
    sc = mn.scenarios.paper(name)
    lb, ub = np.array([-2.0, -1.6]), np.array([2.0, 1.6])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.CertificateWarning)
        ctrl = mn.PathFollowingController(
            sc.system, sc.path, sc.obstacles, solver="closed-form", bounds=(lb, ub)
        )
    rng = np.random.default_rng(8)
    X, Tau = _states(sc, 120, rng)  # far from the reference: the first 20 rows
    X[20:, :2] = ctrl.path(Tau[20:]) + rng.normal(0.0, 0.1, (100, 2))  # near it: the other 100
    X[20:, 2:] = np.asarray(sc.x0, float)[2:] + rng.normal(0.0, 0.1, (100, sc.system.n - 2))
    Nu = rng.normal(0.0, 4.0, (120, sc.system.m))
    U, _, info = ctrl.step_batch(0.0, X, Tau, Nu)
    assert info.vectorized
    assert np.all((U >= lb) & (U <= ub))
    mod = info.status == "modified"
    at_box = mod & np.any(np.isclose(U, lb) | np.isclose(U, ub), axis=1)
    assert (info.active & at_box).sum() >= 10 and (info.code == "no_solution").sum() >= 1
    _compare(ctrl, X, Tau, Nu)


@pytest.mark.parametrize("name", SYSTEMS)
def test_step_batch_faults(name):
    """A nominal with NaN and overflowing rows, and one that raises: the reason codes per row."""
    sc = mn.scenarios.paper(name)
    base = _nominal(name, sc.path.endpoint)

    def faulty(t, x):
        u = base(t, x)
        if u.ndim == 2:
            u = u.copy()
            u[::5] = np.nan
            u[1::7] = 1e300
            return u
        return u

    ctrl = mn.PathFollowingController(
        sc.system, sc.path, sc.obstacles, solver="closed-form", nominal=faulty, nominal_batched=True
    )
    X, Tau = _states(sc, 35, np.random.default_rng(5))
    U, _, info = ctrl.step_batch(0.0, X, Tau)
    assert list(np.flatnonzero(info.code == "nominal_nonfinite")) == sorted(
        set(range(0, 35, 5)) | set(range(1, 35, 7))
    )
    bad = info.fallback
    _, _, uze = ctrl.certificate.evaluate_batch(X, ctrl.path(Tau))
    np.testing.assert_allclose(U[bad], uze[bad], rtol=1e-12, atol=1e-12)

    def raises(t, x):
        raise RuntimeError("boom")

    ctrl = mn.PathFollowingController(
        sc.system, sc.path, sc.obstacles, solver="closed-form", nominal=raises, nominal_batched=True
    )
    info = _compare(ctrl, X, Tau)
    assert np.all(info.code == "nominal_raised")


DESIGNED = [
    dict(solver=None),
    dict(solver=None, bounds=(-3.0, 3.0)),
    dict(solver="closed-form"),
    dict(solver="closed-form", nominal="batched", bounds=(-3.0, 3.0)),
    dict(solver="closed-form", nominal="batched", floor=0.3, bounds=([-2.0, -np.inf], [1.5, 2.5])),
    dict(solver="osqp", nominal="batched", floor=0.2),
]


@pytest.mark.parametrize("case", range(len(DESIGNED)))
def test_step_batch_designed_for_period_vectorized(case):
    """dt= on a linear plant: the hold check and the discrete governor as array expressions, equal
    to step row by row, including rows moved toward the explicit law and rows that fail the check."""
    sc = mn.scenarios.paper("double_integrator")
    kw = dict(DESIGNED[case])
    if kw.pop("nominal", None):
        kw.update(nominal=_nominal("double_integrator", sc.path.endpoint), nominal_batched=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.CertificateWarning)
        ctrl = mn.PathFollowingController(sc.system, sc.path, sc.obstacles, dt=0.1, **kw)
    rng = np.random.default_rng(20 + case)
    X, Tau = _states(sc, 80, rng)  # rows 40..79 near the reference
    X[40:, :2] = ctrl.path(Tau[40:]) + rng.normal(0.0, 0.05, (40, 2))
    X[40:, 2:] = rng.normal(0.0, 0.05, (40, 2))
    info = _compare(ctrl, X, Tau)
    assert info.vectorized == (kw["solver"] != "osqp")
    assert (info.tau_dot > 0.0).sum() >= 10
    if kw["solver"] is not None:
        U0 = ctrl._continuous_batch(0.3, X, Tau, None)[0]  # before the hold check
        U1 = ctrl.step_batch(0.3, X, Tau)[0]
        failed = np.flatnonzero(info.code == "hold_check_failed")
        assert len(failed) >= 1
        for i in failed:  # the detail names the same numbers
            assert info.reason[i] == ctrl.step(0.3, X[i], Tau[i])[2].reason
        if "nominal" in kw:
            assert ((~info.fallback) & np.any(U0 != U1, axis=1)).sum() >= 5  # moved by the hold check


def test_step_batch_designed_for_period_nonlinear_loops():
    sc = mn.scenarios.paper("extended_unicycle")
    ctrl = mn.PathFollowingController(sc.system, sc.path, sc.obstacles, solver="closed-form", dt=0.1)
    X, Tau = _states(sc, 6, np.random.default_rng(7))
    info = _compare(ctrl, X, Tau)
    assert not info.vectorized


def test_step_batch_bad_input():
    sc = mn.scenarios.paper("double_integrator")
    ctrl = mn.PathFollowingController(sc.system, sc.path, sc.obstacles, solver=None)
    with pytest.raises(mn.MininavError, match=r"X must have shape \(N, 4\)"):
        ctrl.step_batch(0.0, np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="Tau must"):
        ctrl.step_batch(0.0, np.zeros((3, 4)), np.zeros(2))
    with pytest.raises(ValueError, match="Nu needs a QP"):
        ctrl.step_batch(0.0, np.zeros((3, 4)), np.zeros(3), np.zeros((3, 2)))


def test_unicycle_radial_level_on_arrays_is_the_scalar_one():
    """The heading-free level over an array (the batched safe level) equals the scalar Newton to
    rounding, from r = 0 to 1e6, and is increasing.  (Bit for bit held on one numpy and not on
    numpy 1.23: the tolerance is a few ulps of the value.)"""
    from mininav.model.certificates.unicycle import _radial_scalar, unicycle_radial_level

    rng = np.random.default_rng(0)
    r = np.concatenate(
        [[0.0, -1.0, 1e-300, 1e-8, 0.3, 1e6], rng.uniform(0.0, 3.0, 2000), 10 ** rng.uniform(-6, 4, 2000)]
    )
    got = unicycle_radial_level(r.reshape(2, -1)).reshape(-1)
    np.testing.assert_allclose(got, [_radial_scalar(float(v)) for v in r], rtol=1e-14, atol=0.0)
    assert abs(unicycle_radial_level(0.3) - 0.0184) < 1e-4
    s = np.sort(r[r > 0])
    assert np.all(np.diff(unicycle_radial_level(s)) >= 0.0)
