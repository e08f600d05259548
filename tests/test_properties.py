"""Property-based safety on random scenes (hypothesis), for both systems, explicit and filtered.

Scenes come from :func:`mininav.scenarios.random_scene`: polylines of 4-6
segments with corners up to 90 degrees, 7-13 circles at least 0.25 from the
path, and a start at the path's start, at rest (inside the tube: V = 0).
Along the continuous closed loop (:func:`mininav.simulate`, LSODA) we assert:

* the clearance stays above 0 (no collision);
* ``V <= d`` holds once it has held (tolerance 1e-6 for the integration);
* tau is monotone and at most 2T, and reaches T (double integrator: within
  60 s; extended unicycle: in the slow profile, whose horizon allows it);
* for filtered runs, the applied input satisfies the CLF row at the samples,
  recomputed with ``ctrl.filter.constraint(x, ze)``.

The default profile runs a few examples per case; ``pytest -m slow`` runs the
larger profile (``SLOW_EXAMPLES`` scenes per case, longer horizons).  Both
filter with OSQP, the acceptance's solver.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mininav as mn

FAST_EXAMPLES = 4
SLOW_EXAMPLES = 25
TUBE_TOL = 1e-6
# Horizons [s]: (default, slow).  The double integrator reaches the goal well within 60 s;
# the extended unicycle's safety checks need no 300 s, and tau reaches T within ~100 s.
HORIZON = {"double_integrator": (60.0, 60.0), "extended_unicycle": (25.0, 150.0)}

seeds = st.integers(min_value=0, max_value=2**31 - 1)


def _nominal(scene):
    goal = scene.path.endpoint
    if scene.name.startswith("random-double"):
        return mn.scenarios.pd_to_goal(goal)
    return mn.scenarios.go_to_goal(goal)


def check_closed_loop(seed: int, system: str, filtered: bool, slow: bool) -> mn.Trajectory:
    scene = mn.scenarios.random_scene(seed, system=system, clearance=0.25)
    # The scene is what the acceptance describes.
    assert 4 <= len(scene.path.points) - 1 <= 6
    assert 7 <= len(scene.obstacles) <= 13
    assert scene.obstacles.path_clearance(scene.path)[0] >= 0.25
    solver = "osqp"  # the acceptance's solver
    opts = dict(solver=solver, nominal=_nominal(scene)) if filtered else dict(solver=None)
    ctrl = scene.controller(**opts)
    V0, d0 = ctrl.tube(scene.x0, 0.0)
    assert V0 <= d0  # the start is inside the tube
    t_final = HORIZON[system][1 if slow else 0]
    traj = mn.simulate(ctrl, scene.x0, t_final)
    T = scene.path.length

    assert traj.success, traj.message
    assert traj.min_clearance > 0.0, f"seed {seed}: collision, min clearance {traj.min_clearance}"
    assert traj.tube_violation() <= TUBE_TOL, f"seed {seed}: V - d reached {traj.tube_violation()}"
    assert traj.first_in_tube() == 0.0
    assert np.all(np.diff(traj.tau) >= -1e-12), "tau must be monotone"
    assert traj.tau.max() <= 2 * T + 1e-9
    if system == "double_integrator" or slow:
        assert traj.time_tau_reached() < t_final, f"seed {seed}: tau never reached T = {T}"
    else:
        assert traj.tau[-1] > 0.0  # the reference moved
    if filtered:
        checked = 0
        # Inside V < floor d the controller relaxes the row by floor_rate (floor d - V) (its
        # documented regularization at V = 0); elsewhere the row is exact.
        floor, rate = getattr(ctrl, "_floor", 0.0), getattr(ctrl, "_floor_rate", 0.0)
        for x, tau, u, status, V, d in zip(
            traj.x, traj.tau, traj.u, traj.status, traj.V, traj.d, strict=True
        ):
            if status == "fallback":
                continue  # the explicit law, which meets the row by construction
            a, b = ctrl.filter.constraint(x, ctrl.path(float(tau)))
            b = float(b) + rate * max(0.0, floor * d - V)
            scale = 1.0 + float(np.linalg.norm(a) * np.linalg.norm(u)) + abs(float(b))
            assert float(a @ u) <= float(b) + 1e-5 * scale, f"seed {seed}: CLF row violated at tau={tau}"
            checked += 1
        assert checked > 0.9 * len(traj.t)
    return traj


CASES = [
    pytest.param("double_integrator", False, id="di-explicit"),
    pytest.param("double_integrator", True, id="di-filtered"),
    pytest.param("extended_unicycle", False, id="eu-explicit"),
    pytest.param("extended_unicycle", True, id="eu-filtered"),
]


@pytest.mark.parametrize("system, filtered", CASES)
@settings(
    max_examples=FAST_EXAMPLES, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(seed=seeds)
def test_random_scene_is_safe(system, filtered, seed):
    check_closed_loop(seed, system, filtered, slow=False)


@pytest.mark.slow
@pytest.mark.parametrize("system, filtered", CASES)
@settings(max_examples=SLOW_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=seeds)
def test_random_scene_is_safe_slow(system, filtered, seed):
    check_closed_loop(seed, system, filtered, slow=True)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=seeds, system=st.sampled_from(["double_integrator", "extended_unicycle"]))
def test_random_scene_generator_meets_the_acceptance_description(seed, system):
    scene = mn.scenarios.random_scene(seed, system=system)
    d = np.diff(scene.path.points, axis=0)
    assert 4 <= len(d) <= 6
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(heading) + np.pi) % (2 * np.pi) - np.pi)
    assert np.all(turn <= np.pi / 2 + 1e-12)
    assert 7 <= len(scene.obstacles) <= 13
    assert scene.obstacles.path_clearance(scene.path)[0] >= 0.25
    assert scene.obstacles.distance(scene.x0[:2]) > 0.25
    # Same seed, same scene.
    again = mn.scenarios.random_scene(seed, system=system)
    np.testing.assert_array_equal(again.path.points, scene.path.points)
    np.testing.assert_array_equal(again.obstacles.centers, scene.obstacles.centers)
