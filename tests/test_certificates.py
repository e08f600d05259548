"""Certificates (Assumption 2): the paper's values, analytic gradients, decrease along the explicit laws."""

import math

import numpy as np
import pytest
from mininav.certificates import unicycle_radial_level

import mininav as mn


def numeric_grad(cert, x, ze, h=1e-6):
    g = np.zeros_like(x)
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h
        g[i] = (cert.value(x + e, ze) - cert.value(x - e, ze)) / (2 * h)
    return g


# --- the paper's values (NOTES E3) -------------------------------------------------------------
def test_double_integrator_lqr_matches_errata_E3():
    cert = mn.scenarios.paper("double_integrator").certificate  # the paper's pair (the default is tuned)
    assert np.array_equal(cert.Q, np.eye(4)) and np.array_equal(cert.R, 1e-3 * np.eye(2))
    I2 = np.eye(2)
    np.testing.assert_allclose(cert.P[:2, :2], 1.03114 * I2, atol=1e-3)
    np.testing.assert_allclose(cert.P[:2, 2:], 0.03162 * I2, atol=1e-3)
    np.testing.assert_allclose(cert.P[2:, 2:], 0.03261 * I2, atol=1e-3)
    K = np.array([[-31.623, 0, -32.607, 0], [0, -31.623, 0, -32.607]])
    np.testing.assert_allclose(cert.K, K, atol=1e-3)
    P11, P12, P22 = cert.P[:2, :2], cert.P[:2, 2:], cert.P[2:, 2:]
    schur = P11 - P12 @ np.linalg.solve(P22, P12.T)
    np.testing.assert_allclose(schur, 1.00047 * I2, atol=1e-3)
    np.testing.assert_allclose(cert.quadratic_form, schur, rtol=1e-10)
    assert cert.isotropic
    # NOTES, "Choosing alpha3": the LQR's own decay rate.
    assert cert.c3 == pytest.approx(1.4731, abs=1e-4)


def test_lqr_solves_care_for_a_3d_double_integrator():
    sys3 = mn.DoubleIntegrator(dim=3)
    Q = np.diag([2.0, 1.0, 3.0, 0.5, 0.5, 0.5])
    R = np.diag([0.1, 0.2, 0.3])
    cert = mn.QuadraticCertificate.lqr(sys3, Q=Q, R=R)
    A, B, P = sys3.A, sys3.B, cert.P
    residual = A.T @ P + P @ A + Q - P @ B @ np.linalg.solve(R, B.T) @ P
    assert np.abs(residual).max() < 1e-8 * np.abs(P).max()
    assert np.all(np.linalg.eigvals(A + B @ cert.K).real < 0)
    xe, ue = cert.equilibrium(np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(xe, [1, 2, 3, 0, 0, 0])
    np.testing.assert_allclose(ue, 0.0)


def test_double_integrator_V_has_the_velocity_terms_E2():
    cert = mn.DoubleIntegrator().default_certificate()
    ze = np.array([0.5, -0.2])
    x = np.array([0.7, 0.1, 0.3, -0.4])
    e = np.array([x[0] - ze[0], x[1] - ze[1], x[2], x[3]])
    assert cert.value(x, ze) == pytest.approx(e @ cert.P @ e, rel=1e-12)
    np.testing.assert_allclose(cert.law(x, ze), cert.K @ e, rtol=1e-12)


# --- gradients --------------------------------------------------------------------------------
CERTS = {
    "lqr": (mn.DoubleIntegrator().default_certificate(), 4),
    "unicycle": (mn.UnicycleCertificate(), 3),
    "backstepping": (mn.ExtendedUnicycleCertificate("backstepping"), 5),
    "paper": (mn.ExtendedUnicycleCertificate("paper"), 5),
    "backstepping-mu": (mn.ExtendedUnicycleCertificate(mu=0.03, gain=10.0, k=2.0), 5),
}


@pytest.mark.parametrize("name", list(CERTS))
def test_analytic_gradient_matches_finite_differences(name):
    cert, n = CERTS[name]
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = rng.uniform(-1.0, 1.0, n)
        ze = rng.uniform(-1.0, 1.0, 2)
        g = cert.gradient(x, ze)
        gn = numeric_grad(cert, x, ze)
        np.testing.assert_allclose(g, gn, rtol=1e-5, atol=1e-6 * (1 + np.abs(g).max()))


# --- decrease along the explicit laws ------------------------------------------------------------
def vdot(cert, x, ze):
    V, grad, u = cert.evaluate(x, ze)
    return float(grad @ cert.system.dynamics(x, u)), V


def test_lqr_decrease_is_exactly_minus_eWe():
    cert = mn.DoubleIntegrator().default_certificate()
    rng = np.random.default_rng(2)
    for _ in range(200):
        x, ze = rng.normal(size=4), rng.normal(size=2)
        dv, V = vdot(cert, x, ze)
        e = x - np.array([ze[0], ze[1], 0, 0])
        assert dv == pytest.approx(-e @ cert.W @ e, rel=1e-9)
        assert dv <= -cert.c3 * V * (1 - 1e-9)


def test_unicycle_error_dynamics_E4():
    # zb1' = w zb2 - v, zb2' = -w zb1 along the unicycle (NOTES E4).
    from mininav.model.certificates.unicycle import _zbar

    rng = np.random.default_rng(3)
    uni = mn.Unicycle()
    for _ in range(20):
        x, ze, u = rng.normal(size=3), rng.normal(size=2), rng.normal(size=2)
        h = 1e-6

        def zb(xx, ze=ze):
            return np.array(_zbar(xx[0] - ze[0], xx[1] - ze[1], math.cos(xx[2]), math.sin(xx[2])))

        xd = uni.dynamics(x, u)
        num = (zb(x + h * xd) - zb(x - h * xd)) / (2 * h)
        b1, b2 = zb(x)
        np.testing.assert_allclose(num, [u[1] * b2 - u[0], -u[1] * b1], rtol=1e-6, atol=1e-8)


def test_unicycle_V_decreases_along_law_13():
    cert = mn.UnicycleCertificate()
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(5000):
        x = np.append(rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi))
        dv, V = vdot(cert, x, np.zeros(2))
        assert dv <= 0.0
        worst = max(worst, dv)
    # the printed fourth powers would break alpha2; with E4's squares V is quartic at worst
    assert cert.value(np.array([0.1, 0.0, 0.0]), np.zeros(2)) == pytest.approx(0.5 * 0.01 + 0.25 * 1e-4)


def test_backstepping_W_never_increases_but_paper_law_does_E5():
    back = mn.ExtendedUnicycleCertificate("backstepping")
    paper = mn.ExtendedUnicycleCertificate("paper")
    rng = np.random.default_rng(5)
    positive_back = 0
    for _ in range(20000):
        x = np.concatenate([rng.uniform(-1.5, 1.5, 2), rng.uniform(-np.pi, np.pi, 1), rng.uniform(-2, 2, 2)])
        dv, V = vdot(back, x, np.zeros(2))
        positive_back += dv > 1e-12 * max(1.0, V)
    assert positive_back == 0
    # The printed law is not certified: near the goal dW/dt > 0 (NOTES E5 found +2.5e-7 at 1e-3).
    found = 0
    for _ in range(20000):
        x = 1e-3 * rng.normal(size=5)
        dv, _ = vdot(paper, x, np.zeros(2))
        found += dv > 0
    assert found > 0, "the paper's law should make W increase somewhere near the goal (NOTES E5)"
    assert back.certified and not paper.certified


@pytest.mark.parametrize("mu", [1.0, 0.1, 0.01])
def test_weighted_backstepping_decrease_is_the_kinematic_one_less_mu_k_e_squared(mu):
    """With ``W = V + mu/2 |e|^2`` the law gives ``dW/dt = Vdot(u1, u2) - mu k |e|^2`` exactly, where
    ``Vdot(u1, u2)`` is the kinematic pair's decrease along its own law (eq. 13) at the same pose."""
    cert = mn.ExtendedUnicycleCertificate(mu=mu, gain=10.0, k=3.0)
    kin = mn.UnicycleCertificate(gain=10.0)
    rng = np.random.default_rng(6)
    for _ in range(500):
        x = np.concatenate([rng.uniform(-1.5, 1.5, 2), rng.uniform(-np.pi, np.pi, 1), rng.uniform(-3, 3, 2)])
        ze = rng.uniform(-1.0, 1.0, 2)
        dW, W = vdot(cert, x, ze)
        V, grad_v, u_kin = kin.evaluate(x[:3], ze)
        e = x[3:] - u_kin
        expected = float(grad_v @ kin.system.dynamics(x[:3], u_kin)) - mu * 3.0 * float(e @ e)
        law, grad = cert.law(x, ze), cert.gradient(x, ze)
        scale = 1.0 + abs(expected) + float(np.abs(law).max()) * float(np.abs(grad).max())
        assert dW == pytest.approx(expected, abs=1e-11 * scale)
        assert W == pytest.approx(V + 0.5 * mu * float(e @ e), rel=1e-13, abs=1e-15)


def test_the_velocity_weight_widens_the_speed_a_level_allows():
    """On ``{W <= g(rho)}`` the speed stays within ``output_speed_bound()(rho)``, and reaches
    ``sqrt(2 g(rho) / mu)`` near the goal: at ``rho = 0.2`` (a level of 0.008) the paper's pair allows
    0.13 m/s off the kinematic law, mu = 0.01 ten times that."""
    rng = np.random.default_rng(7)
    for mu in (1.0, 0.01):
        cert = mn.ExtendedUnicycleCertificate(mu=mu)
        rho = 0.2
        level = unicycle_radial_level(rho)
        bound = cert.output_speed_bound()(rho)
        fastest = 0.0
        for _ in range(4000):  # poses from the goal out to rho, speeds out to the bound
            p = rng.uniform(-1.0, 1.0, 2) * rho * np.exp(rng.uniform(np.log(1e-3), 0.0))
            vw = [rng.uniform(-bound, bound), rng.uniform(-0.1, 0.1)]
            x = np.concatenate([p, rng.uniform(-np.pi, np.pi, 1), vw])
            if cert.value(x, np.zeros(2)) <= level:
                fastest = max(fastest, abs(x[3]))
        assert 0.95 * math.sqrt(2.0 * level / mu) < fastest <= bound  # near the goal: sqrt(2 W / mu)
    wide, narrow = mn.ExtendedUnicycleCertificate(mu=0.01), mn.ExtendedUnicycleCertificate()
    extra = wide.output_speed_bound()(0.2) - narrow.output_speed_bound()(0.2)
    assert extra == pytest.approx(9.0 * math.sqrt(2.0 * unicycle_radial_level(0.2)), rel=1e-12)


@pytest.mark.parametrize("mu", [0.0, -1.0, math.nan, math.inf, True, "0.1"])
def test_a_bad_velocity_weight_is_refused_by_name(mu):
    with pytest.raises(mn.InvalidArgumentError, match="mu"):
        mn.ExtendedUnicycleCertificate(mu=mu)


def test_the_printed_law_keeps_the_papers_weight():
    with pytest.raises(mn.InvalidArgumentError, match=r"mu: the printed law"):
        mn.ExtendedUnicycleCertificate("paper", mu=0.5)
    assert mn.ExtendedUnicycleCertificate("paper").mu == 1.0


def test_paper_law_is_refused_by_the_filter():
    with pytest.raises(mn.MininavError, match="not certified"):
        mn.MinimallyInvasiveFilter(
            mn.ExtendedUnicycle(), mn.ExtendedUnicycleCertificate("paper"), "closed-form"
        )


# --- the heading-free level of NOTES E6 ------------------------------------------------------------
def test_radial_level_is_the_minimum_over_headings():
    assert unicycle_radial_level(0.3) == pytest.approx(0.0184, abs=5e-5)
    phi = np.linspace(0, 2 * np.pi, 200001)
    cert = mn.UnicycleCertificate()
    for r in (0.05, 0.3, 0.7, 2.0, 4.0):
        # V at distance r from ze, every heading: zb covers the circle of radius r
        q = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
        brute = cert.eta(q, np.zeros(2), np.array([0.0, 0.0, 0.3])).min()
        g = unicycle_radial_level(r)
        assert g <= brute + 1e-15
        assert g == pytest.approx(brute, rel=1e-8)
    rs = np.linspace(0, 3, 500)
    assert np.all(np.diff(unicycle_radial_level(rs)) > 0)
