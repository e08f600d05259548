"""The vectorized exact filter with bounds (one CLF row plus a box) against the per-state backends."""

from __future__ import annotations

import numpy as np
import pytest

import mininav as mn
from mininav.filter.batch import project_row_box_batch

BACKENDS = ["osqp", "clarabel"]


def test_known_answers():
    # a'u <= b with a = (1, 0), b = 1, box [-2, 2]^2: nu = (3, 5) -> (1, 2); nu = (0, 0) unchanged
    U, lam, feas = project_row_box_batch(
        np.array([[3.0, 5.0], [0.0, 0.0], [3.0, 0.0]]),
        np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]),
        np.array([1.0, 1.0, -3.0]),
        np.array([-2.0, -2.0]),
        np.array([2.0, 2.0]),
    )
    np.testing.assert_allclose(U[:2], [[1.0, 2.0], [0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(lam[:2], [2.0, 0.0])
    assert feas.tolist() == [True, True, False] and np.all(np.isnan(U[2]))


@pytest.mark.parametrize("solver", BACKENDS)
@pytest.mark.parametrize("name", ["double_integrator", "extended_unicycle"])
def test_matches_the_per_state_backends(name, solver):
    if solver not in mn.available_solvers():
        pytest.skip(f"{solver} is not installed")
    sc = mn.scenarios.paper(name)
    system = sc.system
    lb, ub = np.array([-6.0, -5.0]), np.array([6.0, 5.0])
    filt = mn.MinimallyInvasiveFilter(system, None, solver=solver, bounds=(lb, ub))
    rng = np.random.default_rng(4)
    N = 200
    Ze = sc.path(rng.uniform(0.0, 7.0, N))
    X = np.zeros((N, system.n))
    X[:, :2] = Ze + rng.normal(0.0, 0.1, (N, 2))
    X[:, 2:] = rng.normal(0.0, 0.1, (N, system.n - 2))
    Nu = rng.normal(0.0, 8.0, (N, 2))
    V, G, Uze = filt.certificate.evaluate_batch(X, Ze)
    Lf, Lg = system.lie_derivatives_batch(X, G)
    b = -filt.decay_batch(V, Lf, np.einsum("ij,ij->i", Lg, Uze)) - Lf
    U, lam, feasible = project_row_box_batch(Nu, Lg, b, lb, ub)
    assert (lam > 0).sum() > 50 and ((lam > 0) & np.any(np.isclose(np.abs(U), ub), axis=1)).sum() > 20
    compared = 0
    for i in range(N):
        u, info = filt.solve(X[i], Ze[i], Nu[i])
        if not feasible[i]:  # the box misses the half-space: no input meets the row
            assert info.fallback
        elif not info.fallback:  # (an iterative backend may also give up on a feasible row)
            assert np.linalg.norm(u - U[i]) <= 1e-6 * max(1.0, np.linalg.norm(Nu[i]))
            compared += 1
    assert compared >= 150


@pytest.mark.parametrize("solver", BACKENDS)
@pytest.mark.parametrize("name", ["double_integrator", "extended_unicycle"])
def test_bounded_closed_form_filter_batch_matches_the_backends(name, solver):
    """filter_batch with solver='closed-form' and bounds runs vectorized, and each row is the QP's
    solution by OSQP or Clarabel on the same state; rows it reports infeasible fall back there too."""
    if solver not in mn.available_solvers():
        pytest.skip(f"{solver} is not installed")
    sc = mn.scenarios.paper(name)
    system = sc.system
    bounds = (np.array([-6.0, -np.inf]), np.array([6.0, 5.0]))
    exact = mn.MinimallyInvasiveFilter(system, None, solver="closed-form", bounds=bounds)
    ref = mn.MinimallyInvasiveFilter(system, None, solver=solver, bounds=bounds)
    rng = np.random.default_rng(5)
    N = 150
    Ze = sc.path(rng.uniform(0.0, 7.0, N))
    X = np.zeros((N, system.n))
    X[:, :2] = Ze + rng.normal(0.0, 0.1, (N, 2))
    X[:, 2:] = rng.normal(0.0, 0.1, (N, system.n - 2))
    Nu = rng.normal(0.0, 8.0, (N, 2))
    U, info = exact.filter_batch(X, Ze, Nu)
    assert info.vectorized and (info.status == "modified").sum() > 50
    assert np.all((U >= bounds[0]) & (U <= bounds[1]))
    compared = 0
    for i in range(N):
        u, si = ref.solve(X[i], Ze[i], Nu[i])
        if info.code[i] == "no_solution":
            assert si.fallback
        elif not si.fallback:
            assert not info.fallback[i]
            assert np.linalg.norm(u - U[i]) <= 1e-6 * max(1.0, np.linalg.norm(Nu[i]))
            compared += 1
    assert compared >= 100
