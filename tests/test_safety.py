"""The safe level d (eqs. 23-30): exact levels against the paper's boundary sampling."""

import numpy as np
import pytest

import mininav as mn
from mininav.core.safety import QuadraticLevel, RadialLevel, SampledLevel


@pytest.fixture(scope="module")
def obstacles():
    return mn.scenarios.paper_obstacles()


def reference_points(n=200, seed=0):
    path = mn.Path.paper()
    rng = np.random.default_rng(seed)
    return path(rng.uniform(0, path.length, n))


def test_exact_quadratic_level_is_eq_26_without_discretization(obstacles):
    cert = mn.scenarios.paper("double_integrator").certificate  # the paper's pair: eta = 1.00047 |q - ze|^2
    exact = mn.make_safe_level(cert, obstacles, "exact")
    raw = SampledLevel(cert, obstacles, 180, margin=False)
    safe = SampledLevel(cert, obstacles, 180, margin=True)
    dense = SampledLevel(cert, obstacles, 180 * 32, margin=False)  # a superset of the 180 samples
    assert isinstance(exact, RadialLevel)
    x = np.zeros(4)
    for ze in reference_points(60):
        de, dr, ds, dd = exact(x, ze), raw(x, ze), safe(x, ze), dense(x, ze)
        assert de == pytest.approx(1.00047 * obstacles.distance(ze) ** 2, rel=1e-4)
        assert de <= dr + 1e-15, "the exact level never exceeds the sampled one"
        assert ds <= de + 1e-15, "the conservative sampled level never exceeds the exact one"
        # both agree to the discretization error: chord sagitta r (1 - cos(pi/M)) ~ 4.6e-5 r
        assert dr - de <= 2 * 1.00047 * 2 * np.sqrt(de) * 0.3 * (1 - np.cos(np.pi / 180)) + 1e-12
        assert dd == pytest.approx(de, rel=2e-6, abs=1e-12)


def test_anisotropic_quadratic_level_is_exact(obstacles):
    S = np.array([[2.0, 0.6], [0.6, 0.5]])

    class Aniso:
        quadratic_form = S

        def eta(self, q, ze, x=None):
            dq = np.atleast_2d(q) - ze
            return np.einsum("ij,jk,ik->i", dq, S, dq)

    level = QuadraticLevel(S, obstacles)
    dense = SampledLevel(Aniso(), obstacles, 8000, margin=False)
    for ze in reference_points(30, seed=1):
        d = level(None, ze)
        assert d <= dense(None, ze) + 1e-14
        assert d == pytest.approx(dense(None, ze), rel=5e-6)


def test_unicycle_levels_heading_free_below_heading_dependent(obstacles):
    cert = mn.ExtendedUnicycleCertificate()
    d_rot = mn.make_safe_level(cert, obstacles, "exact")
    raw = SampledLevel(cert, obstacles, 180, margin=False)
    safe = SampledLevel(cert, obstacles, 180, margin=True)
    dense = SampledLevel(cert, obstacles, 180 * 28, margin=False)  # a superset of the 180 samples
    rng = np.random.default_rng(2)
    for ze in reference_points(30, seed=2):
        x = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi), 0.0, 0.0])
        d_theta = dense(x, ze)  # eq. 30 to high accuracy
        assert d_rot(x, ze) <= d_theta + 1e-15
        assert safe(x, ze) <= d_theta + 1e-15
        assert raw(x, ze) >= d_theta - 1e-15  # fewer samples, larger minimum
        assert raw(x, ze) - safe(x, ze) <= 0.2 * raw(x, ze)  # the first-order margin costs <= 20% here
    assert d_rot(None, np.array([0.0, 0.0])) == pytest.approx(
        mn.certificates.unicycle_radial_level(obstacles.distance(np.zeros(2)))
    )


def test_tube_sublevel_set_misses_the_obstacles(obstacles):
    # Def. 2: {q : eta(q) <= d} must not reach O; check on dense boundary samples.
    cert = mn.DoubleIntegrator().default_certificate()
    level = mn.make_safe_level(cert, obstacles)
    q = obstacles.boundary(3000)
    for ze in reference_points(50, seed=3):
        assert np.min(cert.eta(q, ze)) >= level(np.zeros(4), ze) * (1 - 1e-12)


def test_unknown_level_kind_is_an_error(obstacles):
    with pytest.raises(mn.MininavError, match="safe_level must be"):
        mn.make_safe_level(mn.UnicycleCertificate(), obstacles, "fast")


@pytest.mark.parametrize("kind", ["exact", "sampled"])
@pytest.mark.parametrize("system", ["double_integrator", "extended_unicycle"])
def test_batched_levels_equal_the_scalar_level_row_by_row(kind, system):
    scene = mn.scenarios.paper(system)
    ctrl = scene.controller(solver=None, safe_level=kind, points_per_circle=45)
    rng = np.random.default_rng(11)
    N = 30
    Ze = ctrl.path(rng.uniform(0.0, ctrl.path.length, N))
    X = np.tile(np.asarray(scene.x0, float), (N, 1))
    X[:, :2] += rng.normal(scale=0.3, size=(N, 2))
    D = ctrl.level.batch(X, Ze)
    ref = np.array([ctrl.level(X[i], Ze[i]) for i in range(N)])
    np.testing.assert_allclose(D, ref, rtol=1e-12, atol=0.0)
    assert np.all(D > 0)


def test_a_batched_radial_level_without_obstacles_is_infinite():
    cert = mn.DoubleIntegrator().default_certificate()
    level = RadialLevel(cert.radial_level, mn.Circles(np.zeros((0, 2)), []))
    assert np.all(level.batch(np.zeros((3, 4)), np.zeros((3, 2))) == np.inf)
