"""filter_batch: the vectorized closed form agrees with the per-state filter, row by row."""

from __future__ import annotations

import numpy as np
import pytest

import mininav as mn


def _random_rows(rng, system, N, scale=1.0):
    X = scale * rng.standard_normal((N, system.n))
    Ze = rng.uniform(-2.0, 2.0, (N, system.p))
    U = 3.0 * rng.standard_normal((N, system.m))
    return X, Ze, U


def _per_state(filt, X, Ze, U):
    outs = [filt.solve(X[i], Ze[i], U[i]) for i in range(len(X))]
    return np.array([o[0] for o in outs]), [o[1] for o in outs]


def _assert_agree(U, info, ref, infos, rtol=1e-12):
    scale = np.maximum(1.0, np.abs(ref))
    assert np.max(np.abs(U - ref) / scale) <= rtol
    assert info.status.tolist() == [i.status for i in infos]
    assert info.active.tolist() == [i.active for i in infos]
    assert info.fallback.tolist() == [i.fallback for i in infos]
    res = np.array([i.residual for i in infos])
    assert np.allclose(info.residual, res, rtol=1e-9, atol=1e-9 * np.nanmax(np.abs(res)), equal_nan=True)
    assert info.code.tolist() == [i.code for i in infos]
    assert np.allclose(info.V, [i.V for i in infos], rtol=1e-12, atol=0)


INSTALLED = mn.available_solvers()

SYSTEMS = [
    pytest.param(mn.DoubleIntegrator(), id="double_integrator"),
    pytest.param(mn.Unicycle(), id="unicycle"),
    pytest.param(mn.ExtendedUnicycle(), id="extended_unicycle"),
]


@pytest.mark.parametrize("system", SYSTEMS)
@pytest.mark.parametrize("seed", [0, 1])
def test_closed_form_batch_matches_the_per_state_filter(system, seed):
    rng = np.random.default_rng(seed)
    filt = mn.MinimallyInvasiveFilter(system, solver="closed-form")
    X, Ze, U0 = _random_rows(rng, system, 400, scale=[0.3, 1.0][seed])
    U, info = filt.filter_batch(X, Ze, U0)
    assert info.vectorized
    ref, infos = _per_state(filt, X, Ze, U0)
    _assert_agree(U, info, ref, infos)
    # Both outcomes occur, so both branches were compared.
    assert {"modified", "unchanged"} <= set(info.status.tolist())


@pytest.mark.parametrize("system", SYSTEMS)
def test_vectorized_certificates_and_lie_derivatives_match_evaluate(system):
    rng = np.random.default_rng(3)
    X, Ze, _ = _random_rows(rng, system, 50)
    cert = system.default_certificate()
    V, G, Uze = cert.evaluate_batch(X, Ze)
    Lf, Lg = system.lie_derivatives_batch(X, G)
    U = rng.normal(size=(len(X), system.m))
    F, Gx, Xdot = system.f_batch(X), system.g_batch(X), system.dynamics_batch(X, U)
    for i in range(len(X)):
        v, g, u = cert.evaluate(X[i], Ze[i])
        lf, lg = system.lie_derivatives(X[i], g)
        np.testing.assert_allclose([V[i], Lf[i]], [v, lf], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(G[i], g, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Uze[i], u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Lg[i], lg, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(F[i], system.f(X[i]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Gx[i], system.g(X[i]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Xdot[i], system.dynamics(X[i], U[i]), rtol=1e-12, atol=1e-12)


def test_a_subclass_that_changes_the_scalar_maths_gets_it_batched_too():
    """A subclass overriding evaluate or lie_derivatives is never served the parent's vectorized maths."""

    class Scaled(mn.QuadraticCertificate):
        def evaluate(self, x, ze):
            V, g, u = super().evaluate(x, ze)
            return 2.0 * V, 2.0 * g, u

    class Drifting(mn.DoubleIntegrator):
        def lie_derivatives(self, x, grad):
            lf, lg = super().lie_derivatives(x, grad)
            return lf + 1.0, lg

    system = Drifting()
    base = mn.DoubleIntegrator().default_certificate()
    cert = Scaled(system, base.P, base.K)
    rng = np.random.default_rng(4)
    X, Ze, _ = _random_rows(rng, system, 20)
    V, G, _ = cert.evaluate_batch(X, Ze)
    Lf, _ = system.lie_derivatives_batch(X, G)
    for i in range(len(X)):
        v, g, _ = cert.evaluate(X[i], Ze[i])
        assert V[i] == pytest.approx(v, rel=1e-12)
        assert Lf[i] == pytest.approx(system.lie_derivatives(X[i], g)[0], rel=1e-12)


def test_satisfied_rows_are_returned_unchanged_and_modified_rows_hold_the_row():
    system = mn.DoubleIntegrator()
    filt = mn.MinimallyInvasiveFilter(system, solver="closed-form")
    rng = np.random.default_rng(5)
    X, Ze, U0 = _random_rows(rng, system, 300)
    U, info = filt.filter_batch(X, Ze, U0)
    same = info.status == "unchanged"
    assert np.array_equal(U[same], U0[same])
    mod = info.status == "modified"
    assert np.all(info.residual[mod] <= 1e-9) and np.all(info.residual[mod] >= -1e-9)  # active: on the row
    # The change is along L_g V (the projection), and it is the least change that meets the row.
    for i in np.flatnonzero(mod)[:20]:
        _, g, _ = filt.certificate.evaluate(X[i], Ze[i])
        lg = system.lie_derivatives(X[i], g)[1]
        d = U0[i] - U[i]
        assert abs(d[0] * lg[1] - d[1] * lg[0]) <= 1e-9 * np.linalg.norm(d) * np.linalg.norm(lg)


def test_the_vacuous_row_at_the_reference_is_the_nominal():
    """At ``x = x_e(z_e)`` every term of the row vanishes: ``0 u <= 0`` holds for any input."""
    system = mn.DoubleIntegrator()
    filt = mn.MinimallyInvasiveFilter(system, solver="closed-form")
    Ze = np.array([[1.0, 2.0], [0.5, -1.0], [0.0, 0.0]])
    X = np.hstack([Ze, np.zeros((3, 2))])
    U0 = np.array([[3.0, -1.0], [0.0, 0.0], [10.0, 5.0]])
    U, info = filt.filter_batch(X, Ze, U0)
    ref, infos = _per_state(filt, X, Ze, U0)
    _assert_agree(U, info, ref, infos)
    assert info.status.tolist() == ["vacuous"] * 3
    assert np.array_equal(U, U0)


def _decoupled():
    """``xdot = -x + [u, 0]``, ``z = x1``, with ``P = I`` and ``K = [-1, 0]``: ``L_g V = 2 e1`` exactly."""
    system = mn.LinearSystem(-np.eye(2), [[1.0], [0.0]], [[1.0, 0.0]])
    return system, mn.QuadraticCertificate(system, np.eye(2), [[-1.0, 0.0]])


@pytest.mark.parametrize("c3, status", [(1.0, "vacuous"), (3.0, "fallback")])
def test_a_degenerate_row_is_vacuous_or_falls_back_like_the_per_state_filter(c3, status):
    # At e1 = 0: L_g V = 0, L_f V = -2 e2^2 and alpha3 = c3 e2^2, so 0 u <= (2 - c3) e2^2.
    system, cert = _decoupled()
    filt = mn.MinimallyInvasiveFilter(system, cert, solver="closed-form", alpha3=c3)
    Ze = np.array([[0.5], [-1.0], [2.0]])
    X = np.column_stack([Ze[:, 0], [1.0, -0.5, 0.3]])
    U0 = np.array([[4.0], [-2.0], [0.0]])
    U, info = filt.filter_batch(X, Ze, U0)
    assert info.vectorized
    ref, infos = _per_state(filt, X, Ze, U0)
    _assert_agree(U, info, ref, infos)
    assert info.status.tolist() == [status] * 3
    if status == "fallback":
        assert np.allclose(U, Ze)  # u_ze = u_e + K e = z_e at e1 = 0
        assert all("L_g V = 0" in r for r in info.reason)


def test_strict_batch_raises_on_a_fallback():
    system, cert = _decoupled()
    filt = mn.MinimallyInvasiveFilter(system, cert, solver="closed-form", alpha3=3.0, strict=True)
    with pytest.raises(mn.SolverError, match="L_g V = 0.*row 0"):
        filt.filter_batch([[0.5, 1.0]], [0.5], [0.0])


class _NoisyGradient(mn.QuadraticCertificate):
    """The decoupled pair with the rounding a newer numpy leaves in the gradient (2e-16, not 0).

    numpy 2.4 on some CPUs computes the batched gradient's first entry as about 2e-16 where the
    per-state path gives exactly 0; a test of ``L_g V == 0`` then missed the degenerate row and the
    projection divided by |L_g V|^2, returning inputs of about -4.5e15 as "modified".
    """

    NOISE = 2.2e-16

    def evaluate(self, x, ze):
        V, g, u = super().evaluate(x, ze)
        return V, g + np.array([self.NOISE * abs(g[1]), 0.0]), u

    def evaluate_batch(self, X, Ze):
        V, G, U = super().evaluate_batch(X, Ze)
        return V, G + np.column_stack([self.NOISE * np.abs(G[:, 1]), np.zeros(len(G))]), U


@pytest.mark.parametrize("c3, status", [(1.0, "vacuous"), (3.0, "fallback")])
def test_a_row_whose_input_term_is_rounding_noise_is_degenerate_per_state_and_batched(c3, status):
    system, _ = _decoupled()
    cert = _NoisyGradient(system, np.eye(2), [[-1.0, 0.0]])
    filt = mn.MinimallyInvasiveFilter(system, cert, solver="closed-form", alpha3=c3)
    Ze = np.array([[0.5], [-1.0], [2.0]])
    X = np.column_stack([Ze[:, 0], [1.0, -0.5, 0.3]])
    U0 = np.array([[4.0], [-2.0], [0.0]])
    U, info = filt.filter_batch(X, Ze, U0)
    ref, infos = _per_state(filt, X, Ze, U0)
    _assert_agree(U, info, ref, infos)
    assert info.status.tolist() == [status] * 3
    assert np.all(np.abs(U) <= 10.0)  # never the 1e15 of a projection onto a noise row
    if status == "fallback":
        assert info.code.tolist() == ["row_infeasible"] * 3
        strict = mn.MinimallyInvasiveFilter(system, cert, solver="closed-form", alpha3=c3, strict=True)
        with pytest.raises(mn.SolverError, match="L_g V = 0.*row 0"):
            strict.filter_batch(X, Ze, U0)
        with pytest.raises(mn.SolverError, match="L_g V = 0"):
            strict.solve(X[0], Ze[0], U0[0])


@pytest.mark.parametrize("solver", ["closed-form", "osqp"])
def test_an_overflowing_answer_falls_back_per_state_and_batched(solver):
    """A row that is not degenerate but whose answer is past the overflow bound is not "modified".

    ``nu = 1e14`` is a nominal the filter accepts (below 1e15 max(1, |u_ze|)); ``alpha3 = 1e16 V``
    makes the row demand ``u = -1e16``, which no actuator means: the explicit law takes over.
    """
    system, cert = _decoupled()
    filt = mn.MinimallyInvasiveFilter(system, cert, solver=solver, alpha3=1e16)
    X, Ze, U0 = np.array([[1.5, 1.0]]), np.array([[0.5]]), np.array([[1e14]])
    U, info = filt.filter_batch(X, Ze, U0)
    u, one = filt.solve(X[0], Ze[0], U0[0])
    assert one.fallback and one.code == "solution_nonfinite" and "overflow" in one.reason
    assert info.fallback.tolist() == [True] and info.code.tolist() == ["solution_nonfinite"]
    assert np.allclose(U[0], u) and abs(u[0]) < 10.0
    strict = mn.MinimallyInvasiveFilter(system, cert, solver=solver, alpha3=1e16, strict=True)
    with pytest.raises(mn.SolverError, match="overflow"):
        strict.filter_batch(X, Ze, U0)


@pytest.mark.parametrize("alpha3", [1.4, "certificate"])
def test_constant_and_certificate_decays_are_vectorized(alpha3):
    system = mn.DoubleIntegrator()
    paper = mn.QuadraticCertificate.lqr(system, Q=np.eye(4), R=1e-3)  # the scale the tolerances assume
    filt = mn.MinimallyInvasiveFilter(system, paper, solver="closed-form", alpha3=alpha3)
    X, Ze, U0 = _random_rows(np.random.default_rng(7), system, 200)
    U, info = filt.filter_batch(X, Ze, U0)
    assert info.vectorized
    _assert_agree(U, info, *_per_state(filt, X, Ze, U0))


def test_a_callable_decay_is_looped_and_the_projection_stays_vectorized():
    system = mn.DoubleIntegrator()
    filt = mn.MinimallyInvasiveFilter(system, solver="closed-form", alpha3=lambda V: 1.2 * V)
    X, Ze, U0 = _random_rows(np.random.default_rng(8), system, 50)
    U, info = filt.filter_batch(X, Ze, U0)
    assert info.vectorized
    _assert_agree(U, info, *_per_state(filt, X, Ze, U0))


def test_a_decay_that_raises_runs_the_per_state_loop_and_records_the_code():
    system = mn.DoubleIntegrator()

    def alpha3(V):
        if V > 1.0:
            raise ArithmeticError("too far")
        return 1.2 * V

    paper = mn.QuadraticCertificate.lqr(system, Q=np.eye(4), R=1e-3)  # V > 1 on some rows, not all
    filt = mn.MinimallyInvasiveFilter(system, paper, solver="closed-form", alpha3=alpha3)
    X, Ze, U0 = _random_rows(np.random.default_rng(8), system, 50, scale=3.0)
    U, info = filt.filter_batch(X, Ze, U0)
    assert not info.vectorized
    raised = info.code == "alpha3_raised"
    assert raised.any() and (~raised).any()
    assert all(r == "alpha3 raised ArithmeticError: too far" for r in info.reason[raised])
    _assert_agree(U, info, *_per_state(filt, X, Ze, U0), rtol=0.0)


@pytest.mark.parametrize(
    "solver",
    [
        pytest.param(s, marks=pytest.mark.skipif(s not in INSTALLED, reason=f"{s} not installed"))
        for s in ("osqp", "clarabel", "daqp")
    ],
)
def test_other_backends_loop_and_agree_with_the_closed_form(solver):
    system = mn.ExtendedUnicycle()
    X, Ze, U0 = _random_rows(np.random.default_rng(9), system, 60, scale=0.5)
    U, info = mn.MinimallyInvasiveFilter(system, solver=solver).filter_batch(X, Ze, U0)
    assert not info.vectorized
    assert not info.fallback.any()
    exact, _ = mn.MinimallyInvasiveFilter(system, solver="closed-form").filter_batch(X, Ze, U0)
    assert np.max(np.abs(U - exact) / np.maximum(1.0, np.abs(exact))) <= 1e-5


def test_a_single_reference_and_nominal_apply_to_every_row():
    system = mn.DoubleIntegrator()
    filt = mn.MinimallyInvasiveFilter(system, solver="closed-form")
    X = np.random.default_rng(10).standard_normal((20, 4))
    U1, _ = filt.filter_batch(X, [1.0, 0.5], [2.0, -1.0])
    U2, _ = filt.filter_batch(X, np.tile([1.0, 0.5], (20, 1)), np.tile([2.0, -1.0], (20, 1)))
    assert np.array_equal(U1, U2)


@pytest.mark.parametrize(
    "X, Ze, U, match",
    [
        (np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((3, 2)), r"X must have shape \(N, 4\)"),
        (np.zeros((3, 4)), np.zeros((2, 2)), np.zeros((3, 2)), r"Ze must have shape \(3, 2\)"),
        (np.zeros((3, 4)), np.zeros((3, 2)), np.zeros((3, 3)), r"Unom must have shape \(3, 2\)"),
        (np.full((3, 4), np.nan), np.zeros((3, 2)), np.zeros((3, 2)), r"X must be finite.*row 0"),
        ("abc", np.zeros((3, 2)), np.zeros((3, 2)), "X must be a numeric array"),
    ],
)
def test_bad_input_names_the_argument(X, Ze, U, match):
    filt = mn.MinimallyInvasiveFilter(mn.DoubleIntegrator(), solver="closed-form")
    with pytest.raises(mn.InvalidArgumentError, match=match):
        filt.filter_batch(X, Ze, U)
