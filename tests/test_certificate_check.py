"""User certificates are checked, not trusted (issue 10, item 2): the construction check and its outcomes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mininav as mn

SCENE = mn.scenarios.paper("double_integrator")
DI = SCENE.system
LQR = mn.QuadraticCertificate.lqr(DI)


class UserPair(mn.Certificate):
    """A user's quadratic-ish pair for the double integrator: ``V = q + c q^2`` with ``q = e' P e``.

    ``kind`` breaks it on purpose: ``"good"``, ``"grad_scale"``, ``"grad_flip"``, ``"rise"`` (a law
    that makes V rise), ``"shape"`` (a gradient of the wrong shape).
    """

    def __init__(self, P, K, c=0.0, kind="good", scale=1.0):
        self.system = DI
        self.P, self.K, self.c, self.kind, self.scale = P, K, c, kind, scale
        S = np.linalg.inv(np.linalg.inv(P)[:2, :2])
        self._smin = float(np.linalg.eigvalsh(0.5 * (S + S.T))[0])

    def evaluate(self, x, ze):
        e = x.copy()
        e[:2] -= ze
        q = float(e @ self.P @ e)
        V = q + self.c * q * q
        grad = (1.0 + 2.0 * self.c * q) * 2.0 * (self.P @ e)
        u = self.K @ e
        if self.kind == "grad_scale":
            grad = self.scale * grad
        elif self.kind == "grad_flip":
            grad = -grad
        elif self.kind == "rise":  # u + k L_gV with k |L_gV|^2 = 2 |Vdot|: Vdot flips sign
            a = grad @ DI.g(x)
            vdot = float(grad @ (DI.f(x) + DI.g(x) @ u))
            if a @ a > 0:
                u = u + a * (2.0 * abs(vdot) / float(a @ a))
        elif self.kind == "shape":
            grad = grad[:3]
        return V, grad, u

    def radial_level(self, r):
        q = self._smin * np.asarray(r, dtype=float) ** 2
        out = q + self.c * q * q
        return float(out) if np.ndim(out) == 0 else out


class NoLevel(UserPair):
    """Neither ``eta`` nor ``radial_level``: the safe level has nothing to work with."""

    radial_level = mn.Certificate.radial_level


def _controller(cert, **kw):
    return mn.PathFollowingController(DI, SCENE.path, SCENE.obstacles, certificate=cert, solver=None, **kw)


# ------------------------------------------------------------------ certified is opt-in
def test_certified_is_opt_in_and_the_shipped_pairs_are_certified_by_their_maths():
    assert mn.Certificate.certified is False
    assert UserPair(LQR.P, LQR.K).certified is False
    assert LQR.certified and mn.UnicycleCertificate().certified and mn.ExtendedUnicycleCertificate().certified
    assert not mn.ExtendedUnicycleCertificate("paper").certified
    # A quadratic pair whose W = -(A_cl' P + P A_cl) is not positive definite is not certified.
    bad = mn.QuadraticCertificate(DI, np.diag([1.0, 1.0, 1e-3, 1e-3]), LQR.K)
    assert np.linalg.eigvalsh(bad.W)[0] < 0 and not bad.certified
    with pytest.raises(mn.InvalidArgumentError, match="not certified"):
        mn.MinimallyInvasiveFilter(DI, bad, "closed-form")


def test_shipped_pairs_are_not_checked_but_their_overriding_subclasses_are():
    ctrl = SCENE.controller(solver=None)
    assert ctrl.certificate_report.skipped and ctrl.certificate_report.states == 0

    class Tweaked(mn.QuadraticCertificate):
        def evaluate(self, x, ze):
            V, g, u = super().evaluate(x, ze)
            return V, 2.0 * g, u  # a wrong gradient

    tweaked = Tweaked(DI, LQR.P, LQR.K)
    with pytest.raises(mn.InvalidArgumentError, match=r"certificate Tweaked failed .* the gradient is wrong"):
        _controller(tweaked)
    # The shipped pair on another system is checked too (its maths certifies its own system only).
    other = mn.LinearSystem(DI.A, 3.0 * DI.B, DI.C)
    assert not mn.check_certificate(LQR, other).skipped


# ------------------------------------------------------------------ the defects of issue 10
def test_a_law_that_makes_V_rise_is_refused_by_the_controller_and_the_filter():
    """Before: the filter used it, and the tube was violated by 20.6 with no warning."""
    rise = UserPair(LQR.P, LQR.K, kind="rise")
    with pytest.raises(
        mn.InvalidArgumentError, match=r"certificate UserPair failed the construction check"
    ) as exc:
        _controller(rise)
    msg = str(exc.value)
    assert "eq. (8) fails: V does not decrease along the explicit law" in msg
    assert "at x = [" in msg and "ze = [" in msg and "certified = True" in msg
    with pytest.raises(mn.InvalidArgumentError, match=r"eq. \(8\) fails"):
        mn.MinimallyInvasiveFilter(DI, rise, "osqp")
    with pytest.raises(mn.InvalidArgumentError, match=r"eq. \(8\) fails"):
        SCENE.controller(certificate=rise, solver="osqp", nominal=SCENE.nominal())


def test_neither_eta_nor_radial_level_is_refused_at_construction():
    """Before: accepted, then an empty NotImplementedError at the first step."""
    with pytest.raises(
        mn.InvalidArgumentError,
        match=r"certificate NoLevel cannot serve PathFollowingController: SampledLevel needs NoLevel.eta",
    ):
        _controller(NoLevel(LQR.P, LQR.K))
    rep = mn.check_certificate(NoLevel(LQR.P, LQR.K), DI)
    assert "implements neither eta" in rep.structural[0]
    # The standalone filter needs no level: it accepts it.
    mn.MinimallyInvasiveFilter(DI, NoLevel(LQR.P, LQR.K), "closed-form")
    # A level of the user's own needs nothing of the certificate.
    _controller(NoLevel(LQR.P, LQR.K), safe_level=lambda x, ze: 0.05)


def test_a_gradient_of_the_wrong_shape_is_a_clear_error():
    """Before: a raw numpy broadcast error inside the step."""
    with pytest.raises(
        mn.InvalidArgumentError, match=r"UserPair.evaluate: grad V must be shape \(4,\), got shape \(3,\)"
    ):
        _controller(UserPair(LQR.P, LQR.K, kind="shape"))
    with pytest.raises(mn.InvalidArgumentError, match=r"grad V must be shape \(4,\)"):
        mn.MinimallyInvasiveFilter(DI, UserPair(LQR.P, LQR.K, kind="shape"), "osqp")


def test_arguments_in_the_wrong_order_are_named():
    """Before: check_certificate(system, cert) failed inside with "'ExtendedUnicycle' object has no
    attribute 'n'"-like AttributeErrors."""
    cert = mn.ExtendedUnicycleCertificate()
    with pytest.raises(
        mn.InvalidArgumentError, match=r"certificate must be the pair to check, got a ExtendedUnicycle"
    ):
        mn.check_certificate(cert.system, cert)
    with pytest.raises(
        mn.InvalidArgumentError, match=r"system must be a mininav.ControlAffineSystem .* got Path"
    ):
        mn.check_certificate(cert, mn.Path.paper())
    assert mn.check_certificate(cert, cert.system, mn.Path.paper(), force=True).ok


def test_a_wrong_gradient_names_its_worst_component():
    with pytest.raises(
        mn.InvalidArgumentError,
        match=r"the gradient is wrong: component \d of grad V is .*, central finite differences of V give",
    ):
        _controller(UserPair(LQR.P, LQR.K, kind="grad_scale", scale=1.5))


def test_a_missing_evaluate_and_an_evaluate_that_raises():
    class Empty(mn.Certificate):
        def __init__(self):
            self.system = DI

        def radial_level(self, r):
            return r * r

    with pytest.raises(mn.InvalidArgumentError, match=r"Empty.evaluate\(x, ze\) is not implemented"):
        _controller(Empty())

    class Raises(UserPair):
        def evaluate(self, x, ze):
            raise KeyError("oops")

    with pytest.raises(mn.InvalidArgumentError, match=r"Raises.evaluate raised KeyError: 'oops' at x ="):
        _controller(Raises(LQR.P, LQR.K))


def test_a_level_claim_that_overstates_V_is_refused():
    class Greedy(UserPair):
        def radial_level(self, r):  # g(r) = 10 s r^2 > eta: the tube would reach the obstacles
            return 10.0 * super().radial_level(r)

    with pytest.raises(mn.InvalidArgumentError, match=r"the safe level claims V_ze\(x\) >= radial_level"):
        _controller(Greedy(LQR.P, LQR.K))


# ------------------------------------------------------------------ opting out: a warning instead
def test_certified_true_turns_a_numeric_failure_into_a_warning():
    class Trusted(UserPair):
        certified = True

    with pytest.warns(
        mn.CertificateWarning, match=r"certificate Trusted says certified = True, but .* eq. \(8\)"
    ):
        ctrl = _controller(Trusted(LQR.P, LQR.K, kind="rise"))
    assert not ctrl.certificate_report.ok
    # The structure still raises: it would crash later anyway.
    with pytest.raises(mn.InvalidArgumentError, match="grad V must be shape"):
        _controller(Trusted(LQR.P, LQR.K, kind="shape"))
    # A correct trusted pair: no warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error", mn.CertificateWarning)
        _controller(Trusted(LQR.P, LQR.K))


def test_check_certificate_false_skips_the_numeric_check_with_a_warning():
    with pytest.warns(
        mn.CertificateWarning, match=r"used by PathFollowingController unchecked \(check_certificate=False\)"
    ):
        ctrl = _controller(UserPair(LQR.P, LQR.K, kind="rise"), check_certificate=False)
    assert ctrl.certificate_report.numeric == []
    with pytest.warns(mn.CertificateWarning, match="used by MinimallyInvasiveFilter unchecked"):
        mn.MinimallyInvasiveFilter(DI, UserPair(LQR.P, LQR.K, kind="rise"), "osqp", check_certificate=False)
    with pytest.raises(mn.InvalidArgumentError, match="grad V must be shape"):
        _controller(UserPair(LQR.P, LQR.K, kind="shape"), check_certificate=False)


def test_a_good_user_pair_is_accepted_and_runs_like_the_shipped_one():
    # Its cost is a bench target (`mininav bench`: check_certificate [ms]), not a timed assert here.
    good = UserPair(LQR.P, LQR.K)
    ctrl = _controller(good)
    rep = ctrl.certificate_report
    assert rep.ok and rep.states >= 40 and rep.worst_decrease < 0 and rep.worst_gradient_error < 1e-5
    u, _, _ = ctrl.step(0.0, SCENE.x0, 0.0)
    np.testing.assert_allclose(u, SCENE.controller(solver=None).step(0.0, SCENE.x0, 0.0)[0], rtol=1e-12)


def test_user_pairs_of_the_unicycles_pass_the_check():
    class MyUnicycle(mn.Certificate):
        def __init__(self, inner):
            self.inner, self.system = inner, inner.system

        def evaluate(self, x, ze):
            return self.inner.evaluate(x, ze)

        def radial_level(self, r):
            return self.inner.radial_level(r)

    sc = mn.scenarios.paper("extended_unicycle")
    for inner in (mn.UnicycleCertificate(), mn.ExtendedUnicycleCertificate()):
        cert = MyUnicycle(inner)
        rep = mn.check_certificate(cert, inner.system, sc.path, level="radial")
        assert rep.ok and rep.states == 50, rep.numeric + rep.structural
    # The printed law of Sec. IV-C is caught by the check when a user wraps it (NOTES E5).
    rep = mn.check_certificate(
        MyUnicycle(mn.ExtendedUnicycleCertificate("paper")), mn.ExtendedUnicycle(), sc.path
    )
    assert any("eq. (8) fails" in s for s in rep.numeric)


# ------------------------------------------------------------------ hypothesis: classified correctly
KINDS = ["good", "grad_scale", "grad_flip", "rise", "shape", "missing"]


@st.composite
def user_pairs(draw):
    """A random LQR-like pair for the double integrator (random Q, R, a quartic term), maybe broken."""
    diag = draw(st.lists(st.floats(0.1, 10.0), min_size=4, max_size=4))
    r = draw(st.floats(1e-2, 10.0))
    c = draw(st.sampled_from([0.0, draw(st.floats(0.01, 1.0))]))
    kind = draw(st.sampled_from(KINDS))
    scale = draw(st.one_of(st.floats(0.2, 0.95), st.floats(1.05, 3.0)))
    base = mn.QuadraticCertificate.lqr(DI, Q=np.diag(diag), R=r)
    cls = NoLevel if kind == "missing" else UserPair
    return cls(base.P, base.K, c=c, kind="good" if kind == "missing" else kind, scale=scale), kind


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(user_pairs())
def test_random_user_certificates_are_classified_correctly(case):
    cert, kind = case
    level = "sampled" if kind == "missing" else "radial"  # what make_safe_level picks for each
    rep = mn.check_certificate(cert, DI, SCENE.path, level=level)
    gradient = any("gradient is wrong" in s for s in rep.numeric)
    decrease = any("eq. (8) fails" in s for s in rep.numeric)
    if kind == "good":
        assert rep.ok, rep.structural + rep.numeric
    elif kind in ("grad_scale", "grad_flip"):
        assert not rep.structural and gradient, rep.numeric
    elif kind == "rise":
        assert not rep.structural and decrease and not gradient, rep.numeric
    elif kind == "shape":
        assert rep.structural and "grad V must be shape (4,)" in rep.structural[0]
    else:
        assert rep.structural and "SampledLevel needs" in rep.structural[0]


# ------------------------------------------------------------------ plots
def test_plots_work_with_any_certificate_the_controller_accepts(tmp_path):
    """Before: plot_trajectory crashed on a certificate with radial_level only (it called eta)."""
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    from mininav.plotting import plot_trajectory

    for cert, kw in (
        (UserPair(LQR.P, LQR.K), {}),
        (NoLevel(LQR.P, LQR.K), dict(safe_level=lambda x, ze: 0.05)),
    ):
        ctrl = _controller(cert, **kw)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", mn.OutsideTubeWarning)
            traj = mn.simulate(ctrl, SCENE.x0, t_final=2.0)
        out = tmp_path / f"{type(cert).__name__}.png"
        fig = plot_trajectory(traj, ctrl, str(out), n_level_sets=3, resolution=60)
        assert out.stat().st_size > 0 and fig.axes[0].collections  # the level sets were drawn
