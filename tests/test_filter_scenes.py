"""The paper's scene (NOTES, Fig. 1) with a naive nominal: it collides alone, and the filter makes it safe."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import mininav as mn


def _unfiltered_clearance(scene, t_final):
    """Negative control: integrate the plant under the nominal alone (no governor, no filter)."""
    system, nominal = scene.system, scene.nominal()
    sol = solve_ivp(
        lambda t, x: system.f(x) + system.g(x) @ nominal(t, x),
        (0.0, t_final),
        scene.x0,
        rtol=1e-9,
        atol=1e-11,
        max_step=0.01,
    )
    assert sol.success
    return float(np.min(scene.obstacles.distance(sol.y[: system.p].T)))


def test_naive_nominals_collide_unfiltered():
    """NOTES: PD to the goal dips to -0.159 inside the circle at (4, 1); go-to-goal also collides."""
    di = _unfiltered_clearance(mn.scenarios.paper("double_integrator"), 20.0)
    assert di == pytest.approx(-0.159, abs=2e-3)
    eu = _unfiltered_clearance(mn.scenarios.paper("extended_unicycle"), 30.0)
    assert eu < -0.05


@pytest.fixture(scope="module")
def di_runs():
    scene = mn.scenarios.paper("double_integrator")
    return {
        solver: mn.simulate(scene.controller(solver=solver, nominal=scene.nominal()), scene.x0, t_final=60.0)
        for solver in ("osqp", "clarabel", "closed-form")
    }


@pytest.mark.parametrize("solver", ["osqp", "clarabel", "closed-form"])
def test_filtered_double_integrator_is_safe_and_converges(solver, di_runs):
    traj = di_runs[solver]
    assert traj.success and traj.fallback_count == 0
    assert traj.min_clearance > 0.1  # NOTES: 0.177 with sigma = 0.5
    assert traj.tube_violation() <= 1e-9  # V <= d holds throughout
    assert np.all(np.diff(traj.tau) >= -1e-12)
    assert traj.time_tau_reached() < 20.0  # NOTES: about 12 s filtered
    assert traj.final_error < 0.01
    assert np.any(traj.status == "modified"), "the filter never acted: the scene does not test it"


def test_filtered_runs_agree_across_solvers(di_runs):
    ref = di_runs["closed-form"]
    for solver in ("osqp", "clarabel"):
        np.testing.assert_allclose(di_runs[solver].x, ref.x, atol=1e-4)


def test_filtered_extended_unicycle_is_safe_and_converges():
    """The stiff one (~5-10 s): LSODA, the certified backstepping pair and the level d_rot (NOTES E5, E6)."""
    scene = mn.scenarios.paper("extended_unicycle")
    with pytest.warns(mn.OutsideTubeWarning):  # x0 starts outside the tube; tau waits (NOTES)
        traj = mn.simulate(scene.controller(solver="osqp", nominal=scene.nominal()), scene.x0, t_final=300.0)
    assert traj.success and traj.fallback_count == 0
    assert traj.min_clearance > 0.1  # NOTES: 0.243
    assert traj.tube_violation() <= 1e-6  # once V <= d holds, it keeps holding
    assert np.isfinite(traj.time_tau_reached())
    assert traj.final_error < 0.05
    assert np.any(traj.status == "modified")
