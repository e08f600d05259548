"""The sampled design asks its models for capabilities, not types (issue 20, item 3).

What ``dt=`` needs for a *bound* on the motion between samples: the system's ``hold_speeds`` (the hold
check's clearance), the certificate's ``output_speed_bound`` (the safe level's travel margin) and,
optionally, the system's closed-form ``hold_states``.  A subclass of a shipped model inherits them; a
user's own system without them gets a :class:`~mininav.HoldMarginWarning`, once, at construction.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.model.discrete import HoldModel, tube_speed_bound

EU = mn.scenarios.paper("extended_unicycle")


class MyExtendedUnicycle(mn.ExtendedUnicycle):
    """A user's subclass that keeps the maths (a label only)."""

    label = "my robot"


class MyPair(mn.model.certificates.ExtendedUnicycleCertificate):
    """A user's subclass of the shipped pair that keeps its maths."""


class MyUnicyclePair(mn.model.certificates.UnicycleCertificate):
    pass


def _unicycle_by_callables():
    """The kinematic unicycle as a user's own ControlAffineSystem (no capability)."""

    def g(x):
        return np.array([[math.cos(x[2]), 0.0], [math.sin(x[2]), 0.0], [0.0, 1.0]])

    return mn.ControlAffineSystem(f=lambda x: np.zeros(3), g=g, h=lambda x: x[:2].copy(), n=3, m=2, p=2)


class SpeedBoundedUnicycle(mn.ControlAffineSystem):
    """A user's own unicycle that bounds its output speed over a hold (``|z'| = |v|``)."""

    def __init__(self):
        base = _unicycle_by_callables()
        super().__init__(f=base.f, g=base.g, h=base.h, n=3, m=2, p=2, name="bounded")
        self.calls = 0

    def hold_speeds(self, X, u, delta):
        self.calls += 1
        return np.full(len(X), abs(float(u[0])))


def _controller(system, certificate, dt=0.1):
    return mn.PathFollowingController(
        system, EU.path, EU.obstacles, certificate=certificate, solver=None, dt=dt
    )


def _hold_warnings(build):
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        out = build()
    return out, [w for w in seen if issubclass(w.category, mn.HoldMarginWarning)]


def test_the_warning_is_a_mininav_warning_and_exported():
    assert issubclass(mn.HoldMarginWarning, mn.MininavWarning)
    assert mn.errors.HoldMarginWarning is mn.HoldMarginWarning


def test_a_subclass_of_a_shipped_certificate_keeps_the_exact_margin():
    """It inherits output_speed_bound: the same level as the shipped pair's, to the last bit."""
    shipped, _ = _hold_warnings(lambda: _controller(mn.ExtendedUnicycle(), EU.certificate))
    mine, seen = _hold_warnings(lambda: _controller(MyExtendedUnicycle(), MyPair()))
    assert seen == []
    assert tube_speed_bound(MyPair()) is not None
    assert mine.level.table is not None
    np.testing.assert_array_equal(mine.level.table[1], shipped.level.table[1])
    ze = EU.path(0.3)
    assert mine.level(EU.x0, ze) == shipped.level(EU.x0, ze)


def test_a_subclass_of_the_kinematic_pair_keeps_its_speed_bound():
    rho = np.linspace(0.0, 1.0, 5)
    mine, shipped = (
        tube_speed_bound(MyUnicyclePair(gain=7.0)),
        tube_speed_bound(mn.model.certificates.UnicycleCertificate(gain=7.0)),
    )
    np.testing.assert_array_equal(mine(rho), shipped(rho))


def test_a_subclass_of_a_shipped_system_keeps_the_bounded_speed_and_the_closed_form_hold():
    hold = HoldModel(MyExtendedUnicycle(), 0.1)
    assert hold.speed_bounded
    x, u = np.array([1.0, 2.0, 0.3, 0.5, -0.2]), np.array([0.4, 1.0])
    X = hold.states(x, u)
    np.testing.assert_array_equal(hold.speeds(X, u), np.abs(X[:, 3]))

    class MyUnicycle(mn.Unicycle):
        pass

    arc, ref = HoldModel(MyUnicycle(), 0.1), HoldModel(mn.Unicycle(), 0.1)
    x3 = np.array([1.0, 2.0, 0.3])
    np.testing.assert_array_equal(arc.states(x3, u), ref.states(x3, u))
    np.testing.assert_array_equal(arc.states(x3, u), mn.Unicycle().hold_states(x3, u, arc.offsets))


def test_a_subclass_that_changes_the_maths_loses_the_capability():
    """The shipped bound holds for the shipped maths only: a changed law must bring its own."""

    class Faster(mn.model.certificates.UnicycleCertificate):
        def evaluate(self, x, ze):
            V, grad, u = super().evaluate(x, ze)
            return V, grad, 2.0 * u

    class Slipping(mn.Unicycle):
        def g(self, x):
            return 2.0 * super().g(x)

    assert Faster().output_speed_bound() is None
    assert Slipping().hold_speeds(np.zeros((2, 3)), np.ones(2), 0.01) is None
    assert Slipping().hold_states(np.zeros(3), np.ones(2), np.linspace(0, 0.1, 3)) is None


def test_a_users_own_system_without_the_capability_is_warned_once():
    ctrl, seen = _hold_warnings(lambda: _controller(_unicycle_by_callables(), MyUnicyclePair()))
    assert len(seen) == 1
    message = str(seen[0].message)
    assert "check, not a bound" in message and "ControlAffineSystem has no hold_speeds" in message
    assert "output_speed_bound" not in message  # the pair has its bound
    assert not ctrl._design.hold.speed_bounded
    # the steps do not warn again
    with warnings.catch_warnings():
        warnings.simplefilter("error", mn.HoldMarginWarning)
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        for k in range(3):
            ctrl.step(0.1 * k, np.array([0.05 * k, 0.0, 0.0]), 0.0)


def test_a_certificate_without_a_speed_bound_is_named_in_the_warning():
    """The printed extended-unicycle law has no speed bound (not certified, NOTES E5)."""
    _, seen = _hold_warnings(
        lambda: mn.PathFollowingController(
            mn.ExtendedUnicycle(),
            EU.path,
            EU.obstacles,
            certificate=mn.model.certificates.ExtendedUnicycleCertificate(law="paper"),
            solver=None,
            dt=0.1,
            check_certificate=False,
        )
    )
    assert len(seen) == 1
    message = str(seen[0].message)
    assert "ExtendedUnicycleCertificate has no output_speed_bound" in message
    assert "hold_speeds" not in message


def test_a_users_own_system_with_hold_speeds_is_not_warned_and_its_method_is_called():
    system = SpeedBoundedUnicycle()
    ctrl, seen = _hold_warnings(lambda: _controller(system, MyUnicyclePair()))
    assert seen == []
    assert ctrl._design.hold.speed_bounded
    probed = system.calls
    hold = ctrl._design.hold
    x, u = np.array([0.0, 0.0, 0.2]), np.array([0.7, 0.3])
    X = hold.states(x, u)
    np.testing.assert_array_equal(hold.speeds(X, u), np.full(len(X), 0.7))
    assert system.calls == probed + 1
    assert hold.clearance(EU.obstacles, X, u) == pytest.approx(
        HoldModel(mn.Unicycle(), 0.1).clearance(EU.obstacles, X, u), rel=1e-12
    )


def test_the_shipped_designs_do_not_warn():
    for scene, dt in ((EU, 0.1), (mn.scenarios.paper("double_integrator"), 0.05)):
        _, seen = _hold_warnings(lambda s=scene, h=dt: s.controller(solver=None, dt=h))
        assert seen == []


@pytest.mark.parametrize("name", ["double_integrator", "unicycle"])
def test_the_end_speed_bounds_the_outputs_speed_over_the_whole_hold(name):
    # L of the ends-first clearance (HoldModel.end_speeds_batch): at least |z'| anywhere in the hold,
    # and attained at an end, up to the linear plant's inflation (the unicycle's |z'| = |v|).
    system = mn.DoubleIntegrator() if name == "double_integrator" else mn.Unicycle()
    hold = HoldModel(system, 0.1, points=200)
    rng = np.random.default_rng(4)
    X0 = rng.normal(0.0, 1.0, (6, system.n))
    U = rng.normal(0.0, 2.0, (6, system.m))
    S = hold.states_batch(X0, U)
    L = hold.end_speeds_batch(X0, S[:, -1], U)
    Z = system.h_batch(S.reshape(-1, system.n)).reshape(6, 201, -1)
    speed = np.linalg.norm(np.diff(Z, axis=1), axis=2) / (0.1 / 200)  # chords: at most the speed
    assert np.all(speed <= L[:, None] * (1.0 + 1e-9) + 1e-12)
    # tight: the larger end speed, inflated for a linear plant by at most e^{|A| h} (10 % here)
    slack = 1.0 if name == "unicycle" else math.exp(float(np.linalg.norm(system.A, 2)) * 0.1)
    assert np.all(L <= np.max(speed, axis=1) * slack * (1.0 + 1e-3))


def test_no_end_speed_without_a_speed_bound():
    system = mn.ControlAffineSystem(
        f=lambda x: np.zeros(2), g=lambda x: np.eye(2), h=lambda x: x.copy(), n=2, m=2, p=2
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hold = HoldModel(system, 0.1)
    assert hold.end_speeds_batch(np.zeros((2, 2)), np.ones((2, 2)), np.ones((2, 2))) is None
