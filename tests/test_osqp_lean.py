"""The OSQP backend's lean calls (the compiled workspace's own update and solve) equal the public API's.

The backend skips osqp's Python ``update()``/``solve()`` wrappers on its hot
path; these tests hold it to the same answers, bit for bit, as the public
calls on the same QPs in the same order (warm starts included), with and
without bounds and slack, and check the public path it falls back on.
"""

from __future__ import annotations

import numpy as np
import pytest

import mininav as mn
from mininav.solvers import osqp_backend
from mininav.solvers.osqp_backend import OSQPBackend, _LeanCalls


def _twins(k, lb=None, ub=None):
    """Two backends of one structure: one on the lean calls, one on the public API."""
    lean, public = OSQPBackend(np.eye(k), 1, lb, ub), OSQPBackend(np.eye(k), 1, lb, ub)
    assert lean._lean is not None  # the installed osqp exposes the workspace's calls
    public._lean = None
    return lean, public


def _same(a, b):
    assert np.array_equal(np.asarray(a.x), np.asarray(b.x))
    assert (a.status, a.ok, a.iterations) == (b.status, b.ok, b.iterations)


@pytest.mark.parametrize("bounded", [False, True])
def test_lean_calls_equal_the_public_api_bit_for_bit(bounded):
    rng = np.random.default_rng(3)
    k = 3
    lb, ub = (np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, np.inf])) if bounded else (None, None)
    lean, public = _twins(k, lb, ub)
    G = np.zeros((1, k))
    modified = 0
    for _ in range(60):
        q = 2.0 * rng.standard_normal(k)
        G[0] = rng.standard_normal(k)
        if bounded:  # the last variable is a slack of the row, as the filter's: always feasible
            G[0, -1] = -1.0
        G[0] /= np.linalg.norm(G[0])
        h = np.array([rng.normal()])
        args = (q, G, h, None if lb is None else 0.5 * lb, None if ub is None else 0.5 * ub)
        a, b = lean.solve(*args), public.solve(*args)
        _same(a, b)
        assert a.ok
        y = np.asarray(a.x)
        assert G[0] @ y <= h[0] + 1e-7  # the row holds at the answer
        modified += not np.allclose(y, -q)
    assert modified > 10  # the row or the box was active on many of these QPs


def test_lean_calls_clip_an_infinite_row_bound_as_the_public_api_does():
    lean, public = _twins(2)
    G = np.array([[1.0, 0.0]])
    for h in (np.array([np.inf]), np.array([1e40]), np.array([-0.5])):
        q = np.array([-1.0, 0.5])
        a, b = lean.solve(q, G, h), public.solve(q, G, h)
        _same(a, b)
    assert np.allclose(a.x, [-0.5, -0.5], atol=1e-8)


def test_the_filter_gives_the_same_answers_on_both_paths(double_integrator):
    rng = np.random.default_rng(7)
    f1 = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp")
    f2 = mn.MinimallyInvasiveFilter(double_integrator, solver="osqp")
    f2.backend._lean = None
    solved = 0
    for _ in range(50):
        x, ze, nu = rng.uniform(-3, 3, 4), rng.uniform(-3, 3, 2), 10.0 * rng.standard_normal(2)
        (u1, i1), (u2, i2) = f1.solve(x, ze, nu), f2.solve(x, ze, nu)
        assert np.array_equal(u1, u2)
        assert (i1.status, i1.residual, i1.iterations, i1.fallback) == (
            i2.status,
            i2.residual,
            i2.iterations,
            i2.fallback,
        )
        solved += i1.status == "modified"
    assert solved > 10


def test_a_workspace_without_the_calls_uses_the_public_api():
    class Bare:
        pass

    assert _LeanCalls.of(Bare()) is None

    class Wrapper:
        _solver = Bare()

    assert _LeanCalls.of(Wrapper()) is None


def _qp_stream(n, k, seed):
    """``n`` QPs ``(q, G, h)`` of the filter's shape (one row, unit normal; its last variable a slack)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        g = rng.standard_normal(k)
        g[-1] = -1.0
        out.append((2.0 * rng.standard_normal(k), (g / np.linalg.norm(g))[None, :], np.array([rng.normal()])))
    return out


@pytest.mark.parametrize(
    "version, tested",
    [
        ("1.1.0", True),
        ("1.1.3", True),
        ("1.1.4.dev2+g1234", False),  # untested: the public API until someone checks it
        ("1.1.4", False),
        ("1.0.4", False),
        ("1.2.0", False),
        ("2.0.0rc1", False),
        ("", False),
        ("unknown", False),
    ],
)
def test_the_lean_calls_are_gated_on_the_tested_osqp_releases(version, tested):
    assert osqp_backend._lean_tested(version) is tested


def test_outside_the_tested_releases_the_public_api_gives_the_same_answers(monkeypatch):
    """The gate closed (an untested osqp): the backend takes the public path, with the fast path's answers."""
    k, lb, ub = 3, np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, np.inf])
    fast = OSQPBackend(np.eye(k), 1, lb, ub)
    assert fast._lean is not None
    monkeypatch.setattr(osqp_backend, "_LEAN_OK", False)
    public = OSQPBackend(np.eye(k), 1, lb, ub)
    assert public._lean is None
    calls, inner = [], public._solve_public
    monkeypatch.setattr(public, "_solve_public", lambda *a: calls.append(1) or inner(*a))
    active = 0
    for q, G, h in _qp_stream(80, k, seed=11):
        a, b = fast.solve(q, G, h, 0.5 * lb, 0.5 * ub), public.solve(q, G, h, 0.5 * lb, 0.5 * ub)
        _same(a, b)
        assert a.ok and G[0] @ np.asarray(a.x) <= h[0] + 1e-7
        active += not np.allclose(a.x, -q)
    assert len(calls) == 80 and active > 10


class _KeywordOnly:
    """A compiled workspace whose update calls take keywords only, in another order than today's."""

    def __init__(self, ws):
        self._ws = ws

    def update_data_vec(self, *, u, q, l):  # noqa: E741
        return self._ws.update_data_vec(q=q, l=l, u=u)

    def update_data_mat(self, *, A_i, A_x, P_i, P_x):
        return self._ws.update_data_mat(P_x=P_x, P_i=P_i, A_x=A_x, A_i=A_i)

    def solve(self):
        return self._ws.solve()

    @property
    def info(self):
        return self._ws.info

    @property
    def solution(self):
        return self._ws.solution


@pytest.mark.parametrize("bounded", [False, True])
def test_the_lean_calls_pass_keywords_so_a_reordered_workspace_gets_the_same_data(bounded):
    """A new osqp that reorders the compiled parameters keeps the names osqp's ``update()`` passes."""
    k = 3
    lb, ub = (np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, np.inf])) if bounded else (None, None)
    lean, public = _twins(k, lb, ub)
    lean._lean = _LeanCalls(_KeywordOnly(lean._solver._solver))
    for q, G, h in _qp_stream(40, k, seed=5):
        args = (q, G, h) + ((0.5 * lb, 0.5 * ub) if bounded else ())
        _same(lean.solve(*args), public.solve(*args))
