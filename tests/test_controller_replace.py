"""PathFollowingController.replace: a new controller from the same arguments, some of them changed."""

import numpy as np
import pytest

import mininav as mn


@pytest.fixture(scope="module")
def scene():
    return mn.scenarios.paper("double_integrator")


def test_replace_changes_only_the_named_arguments(scene):
    nominal = lambda t, x: -2.0 * x[2:]  # noqa: E731
    ctrl = mn.PathFollowingController(scene.system, scene.path, scene.obstacles, c=5.0, nominal=nominal)
    bounded = ctrl.replace(bounds=([-30.0, -30.0], [30.0, 30.0]))
    assert bounded is not ctrl
    np.testing.assert_array_equal(bounded.filter.lb, [-30.0, -30.0])
    assert bounded.c == 5.0 and bounded.nominal is nominal and bounded.path is ctrl.path
    assert bounded.solver == ctrl.solver and bounded.dt is None
    # the original is untouched: no bounds, the same level, the same answers
    assert ctrl.filter.lb is None
    x = np.r_[scene.x0[:2] + 0.3, 40.0, -40.0]
    u0, _, _ = ctrl.step(0.0, x, 0.0)
    ub, _, _ = bounded.step(0.0, x, 0.0)
    assert np.abs(ub).max() <= 30.0 + 1e-9 < np.abs(u0).max()
    again = ctrl.replace()
    np.testing.assert_array_equal(again.step(0.0, x, 0.0)[0], u0)


def test_replace_checks_as_the_constructor_does_and_names_unknown_arguments(scene):
    ctrl = mn.PathFollowingController(scene.system, scene.path, scene.obstacles)
    with pytest.raises(mn.InvalidArgumentError, match="unknown argument.*bound, gain"):
        ctrl.replace(gain=3.0, bound=None)
    with pytest.raises(mn.InvalidArgumentError, match="c must"):
        ctrl.replace(c=-1.0)
    assert ctrl.c == 10.0


def test_for_period_is_replace_with_dt(scene):
    ctrl = mn.PathFollowingController(scene.system, scene.path, scene.obstacles, c=4.0)
    a, b = ctrl.for_period(0.1), ctrl.replace(dt=0.1)
    assert a.dt == b.dt == 0.1 and a.c == b.c == 4.0 and ctrl.dt is None
    x = np.r_[scene.x0[:2] + 0.2, 0.5, 0.0]
    ua, ta, _ = a.step(0.0, x, 0.0)
    ub, tb, _ = b.step(0.0, x, 0.0)
    np.testing.assert_array_equal(ua, ub)
    assert ta == tb
