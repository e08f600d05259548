"""Scenes the controller was not tuned on: the acceptance criteria on seeded random clutter.

Polylines with 4-6 segments and corners up to 90 degrees, 7-13 circles at least 0.25
from the path, a start at rest at the path's origin (V = 0: the filtered QP's hardest start).
"""

import numpy as np
import pytest

import mininav as mn


def check_run(sc, tr, tol):
    assert tr.success
    assert tr.min_clearance > 0.0, "collision"
    assert tr.time_tau_reached() <= sc.t_final, "tau never reached T"
    assert tr.tube_violation() <= 1e-6, "V <= d failed after it had held"
    assert np.all(np.diff(tr.tau) >= -1e-12) and tr.tau.max() <= 2 * sc.path.length + 1e-9
    assert tr.final_error < tol


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("filtered", [False, True], ids=["explicit", "pd-filtered"])
def test_double_integrator_random_scenes(seed, filtered):
    sc = mn.scenarios.random_scene(seed, system="double_integrator")
    assert 4 <= len(sc.path.points) - 1 <= 6 and 7 <= len(sc.obstacles) <= 13
    assert sc.obstacles.path_clearance(sc.path)[0] >= 0.25
    nominal = mn.scenarios.pd_to_goal(sc.path.endpoint) if filtered else None
    ctrl = sc.controller(solver="osqp" if filtered else None, nominal=nominal)
    tr = mn.simulate(ctrl, sc.x0, 60.0)
    check_run(sc, tr, 0.01)
    if filtered:
        assert tr.fallback_count == 0
        assert np.any(tr.status == "modified"), "the filter never acted: the scene tests nothing"


@pytest.mark.parametrize("filtered", [False, True], ids=["explicit", "go-to-goal-filtered"])
def test_extended_unicycle_random_scene(filtered):
    sc = mn.scenarios.random_scene(0, system="extended_unicycle")
    nominal = mn.scenarios.go_to_goal(sc.path.endpoint) if filtered else None
    ctrl = sc.controller(solver="osqp" if filtered else None, nominal=nominal)
    tr = mn.simulate(ctrl, sc.x0, 300.0)
    check_run(sc, tr, 0.05)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1, 9))
@pytest.mark.parametrize("filtered", [False, True], ids=["explicit", "go-to-goal-filtered"])
def test_extended_unicycle_more_random_scenes(seed, filtered):
    sc = mn.scenarios.random_scene(seed, system="extended_unicycle")
    nominal = mn.scenarios.go_to_goal(sc.path.endpoint) if filtered else None
    ctrl = sc.controller(solver="osqp" if filtered else None, nominal=nominal)
    check_run(sc, mn.simulate(ctrl, sc.x0, 300.0), 0.05)
