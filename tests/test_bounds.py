"""Bounds are hard limits (issue 10, item 3): a level capped so that the explicit law stays in the box."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.core.safety import BoxCappedLevel
from mininav.solvers import available_solvers, make_backend, register_backend, unregister_backend
from mininav.solvers.base import Backend

SCENE = mn.scenarios.paper("double_integrator")
DI = SCENE.system
BOX = (-np.ones(2), np.ones(2))
GENTLE = mn.QuadraticCertificate.lqr(DI, R=0.1)  # its box level (0.025) binds below the obstacles' (0.09)


class _Raises(Backend):
    def solve(self, q, G, h, lb=None, ub=None):
        raise RuntimeError("boom")


class _Flaky(Backend):
    """Every third solve raises; the others are OSQP's."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.inner, self.calls = make_backend("osqp", *args, **kw), 0

    def solve(self, q, G, h, lb=None, ub=None):
        self.calls += 1
        if self.calls % 3 == 0:
            raise RuntimeError("flaky")
        return self.inner.solve(q, G, h, lb, ub)


@pytest.fixture
def box_faults():
    register_backend("box-raises", _Raises)
    register_backend("box-flaky", _Flaky)
    yield
    unregister_backend("box-raises")
    unregister_backend("box-flaky")


def _in_tube_states(ctrl, rng, count=4000):
    """Random states near the path, kept where V <= d_capped, with their reference."""
    T = ctrl.path.length
    n = ctrl.system.n
    out = []
    while len(out) < count:
        tau = float(rng.uniform(0.0, T))
        ze = ctrl.path(tau)
        x = np.zeros(n)
        x[:2] = ze
        x = x + np.exp(rng.uniform(np.log(1e-3), np.log(1.0))) * rng.normal(size=n)
        V = ctrl.certificate.evaluate(x, ze)[0]
        if V <= ctrl.level(x, ze):
            out.append((x, ze))
    return out


# ------------------------------------------------------------------ the cap
def test_quadratic_box_level_is_exact():
    """Inside {e'Pe <= d_box}, |K_i e| <= margin_i, with equality on the boundary (the cap wastes nothing)."""
    for cert in (SCENE.certificate or DI.default_certificate(), GENTLE):
        d = cert.box_level(None, *BOX)
        Pinv_half = np.linalg.inv(
            np.linalg.cholesky(cert.P).T
        )  # e = Pinv_half w, |w| = sqrt(d) on the boundary
        rng = np.random.default_rng(0)
        W = rng.normal(size=(20000, 4))
        E = (Pinv_half @ (np.sqrt(d) * W / np.linalg.norm(W, axis=1, keepdims=True)).T).T
        U = np.abs(E @ cert.K.T)
        assert U.max() <= 1.0 + 1e-12 and U.max() > 0.99
    assert SCENE.certificate.box_level(None, *BOX) == pytest.approx(3.0668e-5, rel=1e-4)  # the paper's pair


def test_the_cap_moves_with_an_equilibrium_input():
    """A plant with u_e(ze) != 0 (x' = -x + u, z = x): the cap runs from u_e(ze) to the nearer bound."""
    plant = mn.LinearSystem(-np.eye(2), np.eye(2), np.eye(2))
    cert = plant.default_certificate()
    assert cert.box_level(None, *BOX) is None  # depends on ze
    assert cert.box_level(np.array([2.0, 0.0]), *BOX) == 0.0  # u_e = ze = 2 is outside the box
    near, far = cert.box_level(np.array([0.5, 0.0]), *BOX), cert.box_level(np.zeros(2), *BOX)
    assert 0.0 < near < far


@pytest.mark.parametrize(
    "kind", ["double_integrator", "unicycle", "extended_unicycle", "extended_unicycle_mu"]
)
def test_the_explicit_law_never_leaves_the_box_inside_the_capped_tube(kind):
    rng = np.random.default_rng(1)
    if kind == "double_integrator":
        ctrl = SCENE.controller(certificate=GENTLE, solver="osqp", bounds=BOX)
    else:
        sc = mn.scenarios.paper("extended_unicycle")
        system = mn.Unicycle() if kind == "unicycle" else sc.system
        cert = None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if kind.endswith("_mu"):  # mu = 0.05 makes the law stiffer (g / mu): its box level is its own
                cert = mn.ExtendedUnicycleCertificate(mu=0.05, gain=5.0)
            ctrl = mn.PathFollowingController(
                system, sc.path, sc.obstacles, certificate=cert, solver="osqp", bounds=BOX
            )
        capped = [w for w in caught if "cap the safe level at d = 0.00116" in str(w.message)]
        assert len(capped) == kind.endswith("_mu")  # measured: d_box = 0.00116 for the weighted pair'
    assert isinstance(ctrl.level, BoxCappedLevel)
    worst = 0.0
    for x, ze in _in_tube_states(ctrl, rng):
        worst = max(worst, float(np.max(np.abs(ctrl.certificate.evaluate(x, ze)[2]))))
    assert worst <= 1.0, f"|u_ze| reached {worst} inside the capped tube"
    assert worst > 0.3  # the states reach near where the cap binds


@pytest.mark.parametrize("solver", [s for s in ("osqp", "clarabel", "daqp") if s in available_solvers()])
def test_the_bounded_qp_is_never_infeasible_inside_the_capped_tube(solver):
    ctrl = SCENE.controller(certificate=GENTLE, solver=solver, bounds=BOX)
    filt = ctrl.filter
    rng = np.random.default_rng(2)
    for x, ze in _in_tube_states(ctrl, rng, count=400):
        V, grad, u_ze = ctrl.certificate.evaluate(x, ze)
        nu = rng.normal(scale=5.0, size=2)
        out = filt.filter_prepared(x, nu, V, grad, u_ze)
        assert not out.fallback, (out.reason, x, ze)
        assert np.all(np.abs(out.u) <= 1.0)


# ------------------------------------------------------------------ the fallback stays in the box
def test_a_fallback_outside_the_tube_is_clipped_to_the_box(box_faults):
    """Before: |u| = 7.9 with bounds of 1 (the paper scene's start, a solver fault, the explicit law)."""
    with pytest.warns(
        mn.CertificateWarning, match=r"cap the safe level at d = 3.07e-05 where the obstacles allow"
    ):
        ctrl = SCENE.controller(solver="box-raises", nominal=SCENE.nominal(), bounds=BOX)
    u, _, info = ctrl.step(0.0, SCENE.x0, 0.0)
    assert info.fallback and np.all(np.abs(u) <= 1.0)
    assert np.max(np.abs(ctrl.certificate.law(SCENE.x0, SCENE.path(0.0)))) > 7.0  # what it returned before
    # A nominal that fails falls back into the box too.
    bad = SCENE.controller(
        solver="osqp", nominal=lambda t, x: np.full(2, np.nan), bounds=BOX, certificate=GENTLE
    )
    u, _, info = bad.step(0.0, SCENE.x0, 0.0)
    assert info.fallback and info.code == "nominal_nonfinite" and np.all(np.abs(u) <= 1.0)


def test_without_bounds_the_fallback_is_the_explicit_law_itself():
    filt = mn.MinimallyInvasiveFilter(DI, solver="osqp")
    u = np.array([7.0, -9.0])
    assert filt.fallback_input(u) is u


def test_a_certificate_without_a_box_level_warns_and_is_clipped():
    class Mine(mn.Certificate):
        def __init__(self):
            self.system = DI

        def evaluate(self, x, ze):
            return GENTLE.evaluate(x, ze)

        def radial_level(self, r):
            return GENTLE.radial_level(r)

    with pytest.warns(
        mn.CertificateWarning, match=r"has no box_level\(ze, lb, ub\): the safe level is not capped"
    ):
        ctrl = SCENE.controller(certificate=Mine(), solver="osqp", nominal=SCENE.nominal(), bounds=BOX)
    assert not isinstance(ctrl.level, BoxCappedLevel)


# ------------------------------------------------------------------ the closed loop
def _zoh_double_integrator(ctrl, x0, t_final, dt=0.01, sub=4):
    """A zero-order hold of the controller on the double integrator, integrated exactly (no simulator)."""
    x, tau, T = np.array(x0, float), 0.0, ctrl.path.length
    umax, clearance, fallbacks = 0.0, np.inf, 0
    for k in range(int(round(t_final / dt))):
        out = ctrl.control(k * dt, x, tau)
        u = out.u
        umax = max(umax, float(np.max(np.abs(u))))
        fallbacks += bool(out.filter is not None and out.filter.fallback)
        h = dt / sub
        for _ in range(sub):
            x = np.concatenate([x[:2] + h * x[2:] + 0.5 * h * h * u, x[2:] + h * u])
            clearance = min(clearance, float(ctrl.obstacles.distance(x[:2])))
        tau = min(max(tau + dt * out.tau_dot, 0.0), 2.0 * T)
    return umax, clearance, fallbacks, float(np.linalg.norm(x[:2] - ctrl.path.endpoint)), tau


@pytest.mark.parametrize("solver", ["osqp", "box-raises", "box-flaky"])
def test_the_bounded_closed_loop_stays_in_the_box_safe_and_converges(solver, box_faults):
    ctrl = SCENE.controller(certificate=GENTLE, solver=solver, nominal=SCENE.nominal(), bounds=BOX)
    # 120 s: with every solve failing, the clipped explicit law alone (capped at 0.025) arrives by ~100 s.
    umax, clearance, fallbacks, error, tau = _zoh_double_integrator(ctrl, SCENE.x0, 120.0)
    assert umax <= 1.0, f"|u| reached {umax} with bounds of 1"
    assert clearance > 0.0
    assert tau >= ctrl.path.length and error < 0.05
    if solver != "osqp":
        assert fallbacks > 100


def test_the_bounded_continuous_closed_loop_with_every_solve_failing(box_faults):
    """The continuous simulator, with every solve falling back: the clipped law alone, still in the box."""
    ctrl = SCENE.controller(certificate=GENTLE, solver="box-raises", nominal=SCENE.nominal(), bounds=BOX)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.FallbackWarning)
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        warnings.simplefilter("ignore", mn.ChatterWarning)  # at V ~ 0, between the fallback and "vacuous"
        traj = mn.simulate(ctrl, SCENE.x0, t_final=120.0)
    assert np.max(np.abs(traj.u)) <= 1.0 and traj.min_clearance > 0.0
    assert traj.fallback[:1000].all() and traj.final_error < 0.05


def test_the_explicit_law_honours_the_bounds_too():
    """solver=None with bounds: the tube is capped and the law clipped (a no-op inside the capped tube)."""
    ctrl = SCENE.controller(certificate=GENTLE, solver=None, bounds=BOX)
    assert isinstance(ctrl.level, BoxCappedLevel)
    free = SCENE.controller(certificate=GENTLE, solver=None)
    rng = np.random.default_rng(3)
    inside = 0
    for _ in range(400):  # states around s(0.7): the law is not touched inside the capped tube
        x = np.concatenate([SCENE.path(0.7), np.zeros(2)]) + 0.05 * rng.normal(size=4)
        V, d = ctrl.tube(x, 0.7)
        if V <= d:
            inside += 1
            np.testing.assert_array_equal(ctrl.step(0.0, x, 0.7)[0], free.step(0.0, x, 0.7)[0])
    assert inside > 20
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        traj = mn.simulate(ctrl, SCENE.x0, t_final=120.0)
    assert np.max(np.abs(traj.u)) <= 1.0 and traj.min_clearance > 0.0 and traj.final_error < 0.05
    u, _, _ = ctrl.step(0.0, SCENE.x0, 0.0)  # outside the tube: clipped
    assert np.all(np.abs(u) <= 1.0)


def test_the_cap_warning_suggests_an_lqr_only_for_a_quadratic_pair():
    """The LQR hint fits a quadratic certificate; it was printed for the unicycle's pair too."""
    path = mn.Path(np.array([[0.0, 0.0], [10.0, 0.0]]))
    far = mn.Circles([[0.0, -50.0]], [0.1])
    box = ([-2.0, -4.0], [2.0, 4.0])
    with pytest.warns(mn.CertificateWarning, match="cap the safe level") as caught:
        mn.PathFollowingController(mn.Unicycle(), path, far, solver="closed-form", bounds=box, dt=0.1)
    text = " ".join(str(w.message) for w in caught)
    assert "UnicycleCertificate" in text and "QuadraticCertificate.lqr" not in text
    with pytest.warns(mn.CertificateWarning, match=r"QuadraticCertificate\.lqr\(system, R=\.\.\.\)"):
        SCENE.controller(solver="osqp", nominal=SCENE.nominal(), bounds=BOX)
