"""mn.scenarios.crowd and ``mininav bench --crowd`` (issue 22, Build 4 and the negative control of 5)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import mininav as mn
from mininav.scenarios import CrowdScenario
from mininav.scenarios_crowd import LIAR_FACTOR, START_CLEARANCE

#: Small scenes: few people on a short corridor, short horizons (fast).
SMALL = dict(n_people=4, length=5.0, t_final=30.0)


def centers_over(scene, t_end: float, dt: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, t_end + dt / 2, dt)
    return t, np.array([scene.people.centers_at(ti) for ti in t])


def test_the_scene_is_seeded_and_deterministic():
    a, b = mn.scenarios.crowd(3, (5, 20)), mn.scenarios.crowd(3, (5, 20))
    c = mn.scenarios.crowd(4, (5, 20))
    assert isinstance(a, CrowdScenario) and 5 <= len(a.people) <= 20
    np.testing.assert_array_equal(a.goal, b.goal)
    np.testing.assert_array_equal(a.people.max_speed, b.people.max_speed)
    for t in (0.0, 3.7, 20.0):
        np.testing.assert_array_equal(a.people.centers_at(t), b.people.centers_at(t))
    assert not np.allclose(a.goal, c.goal)


@pytest.mark.parametrize("system", ["unicycle", "double_integrator"])
def test_the_scene_fields(system):
    scene = mn.scenarios.crowd(0, 10, system)
    assert scene.system_name == system and len(scene.people) == 10
    np.testing.assert_allclose(scene.path.start, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(scene.path.endpoint, scene.goal)
    assert np.linalg.norm(scene.goal) == pytest.approx(10.0)
    # the people's discs hold the robot's radius: 0.3 + 0.2
    np.testing.assert_allclose(scene.people.radii, 0.5)
    assert scene.t_final == 60.0 and scene.obstacles is scene.people
    x0 = scene.x0
    if system == "unicycle":
        assert isinstance(scene.system, mn.Unicycle)
        assert np.arctan2(scene.goal[1], scene.goal[0]) == pytest.approx(x0[2])
    else:
        assert isinstance(scene.system, mn.DoubleIntegrator)
        np.testing.assert_array_equal(x0, np.zeros(4))


@pytest.mark.parametrize("seed", range(6))
def test_the_declared_bound_is_the_true_speed_and_people_cross(seed):
    scene = mn.scenarios.crowd(seed, (5, 20), speed=1.0)
    t, C = centers_over(scene, 30.0)
    speed = np.linalg.norm(np.diff(C, axis=0), axis=2) / np.diff(t)[:, None]  # (T-1, k)
    vbar = scene.people.max_speed
    assert np.all(speed <= vbar * (1 + 1e-9))
    np.testing.assert_allclose(speed.max(axis=0), vbar, rtol=1e-9)  # attained: the bound is tight
    assert np.all((vbar >= 0.5 - 1e-12) & (vbar <= 1.0 + 1e-12))
    # every track crosses the path's line within the scene's horizon, between its two ends
    e = scene.goal / np.linalg.norm(scene.goal)
    n = np.array([-e[1], e[0]])
    side = C @ n
    assert np.all(np.any(np.diff(np.sign(side), axis=0) != 0, axis=0))
    at_cross = np.argmin(np.abs(side), axis=0)
    along = np.einsum("kp,p->k", C[at_cross, np.arange(len(vbar))], e)
    assert np.all((along > 0.5) & (along < 9.5))


@pytest.mark.parametrize("seed", range(20))
def test_nobody_starts_within_a_metre_of_the_start_or_the_goal(seed):
    scene = mn.scenarios.crowd(seed, (5, 20), "unicycle")
    c0, r = scene.people.centers_at(0.0), scene.people.radii
    for point in (np.zeros(2), scene.goal):
        assert np.all(np.linalg.norm(c0 - point, axis=1) - r >= START_CLEARANCE - 1e-9)
    liar = mn.scenarios.crowd(seed, (5, 20), liar=0)
    c0 = liar.people.centers_at(0.0)
    for point in (np.zeros(2), liar.goal):
        assert np.all(np.linalg.norm(c0 - point, axis=1) - r >= START_CLEARANCE - 1e-9)


def test_static_circles_keep_clear_of_the_path():
    scene = mn.scenarios.crowd(1, 5, n_static=4)
    assert scene.static is not None and len(scene.static) == 4
    assert scene.static.path_clearance(scene.path).clearance >= 0.6 - 1e-9
    empty = scene.without_people()
    assert empty.obstacles is scene.static and empty.people is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(system="ackermann"), "system must be one of"),
        (dict(speed=0.0), "speed"),
        (dict(n_people=-1), "n_people must be an integer >= 0"),
        (dict(n_people=(5, 2)), "n_people must be an integer >= 0 or a pair"),
        (dict(n_people=3, liar=3), r"liar must be None or a person's index in 0\.\.2"),
        (dict(length=2.0), "length must be at least 4 m"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(mn.InvalidArgumentError, match=match):
        mn.scenarios.crowd(0, **kwargs)


@pytest.mark.parametrize("seed", range(3))
def test_small_unicycle_crowds_arrive_without_an_at_fault_contact(seed):
    scene = mn.scenarios.crowd(seed, system="unicycle", **SMALL)
    traj = mn.simulate(scene.controller(), scene.x0, scene.t_final)
    assert "clearance" not in [b.promise for b in traj.broken]
    assert traj.success, traj.message
    assert np.isfinite(traj.time_to_goal(0.05))
    # the truth, recomputed here: no contact at any row where the robot moved
    from mininav.sim.moving import MOVING_SPEED, moving_clearance, output_speeds

    moving = output_speeds(traj.t, traj.z) > MOVING_SPEED
    clear = moving_clearance(scene.obstacles, traj.t, traj.z)
    assert np.all(clear[moving] >= 0.0)


def test_without_people_is_the_same_corridor_empty():
    scene = mn.scenarios.crowd(2, system="unicycle", **SMALL)
    empty = scene.without_people()
    assert isinstance(empty, CrowdScenario) and len(empty.obstacles) == 0 and empty.people is None
    np.testing.assert_array_equal(empty.x0, scene.x0)
    np.testing.assert_array_equal(empty.path.points, scene.path.points)
    traj = mn.simulate(empty.controller(), empty.x0, empty.t_final)
    assert traj.success and np.isfinite(traj.time_to_goal(0.05))


@pytest.mark.parametrize("system", ["unicycle", "double_integrator"])
def test_the_negative_control_warns_and_fails(system):
    scene = mn.scenarios.crowd(0, system=system, liar=0, **{**SMALL, "t_final": 3.0})
    t, C = centers_over(scene, 3.0)
    speed = np.linalg.norm(np.diff(C[:, 0], axis=0), axis=1) / np.diff(t)
    assert speed.max() == pytest.approx(LIAR_FACTOR * scene.people.max_speed[0], rel=1e-9)
    with pytest.warns(mn.MininavWarning, match=r"moving circle 0 .*over its declared bound"):
        traj = mn.simulate(scene.controller(), scene.x0, scene.t_final)
    assert not traj.success
    assert "obstacle_speed" in [b.promise for b in traj.broken]


def test_the_recommended_controller():
    uni = mn.scenarios.crowd(0, 3, "unicycle").controller()
    di = mn.scenarios.crowd(0, 3, "double_integrator").controller()
    assert uni.dt == pytest.approx(0.1) and di.dt == pytest.approx(0.1)
    assert isinstance(uni.nominal, mn.PurePursuit) and uni.c == pytest.approx(1000.0)
    assert (uni.nominal.speed, uni.nominal.turn_rate) == (2.0, 4.0)
    slow = mn.scenarios.crowd(0, 3, "unicycle").controller(bounds=([-1.0, -3.0], [1.0, 2.0]))
    assert (slow.nominal.speed, slow.nominal.turn_rate) == (1.0, 2.0)  # the pursuit keeps to the box given
    assert mn.scenarios.crowd(0, 3).controller(c=5.0).c == pytest.approx(5.0)  # keywords override
    u, _, _ = di.step(0.0, np.zeros(4), 0.0)
    assert np.all(np.abs(u) <= 5.0 + 1e-9)
    u, _, _ = uni.step(0.0, mn.scenarios.crowd(0, 3, "unicycle").x0, 0.0)
    assert abs(u[0]) <= 2.0 + 1e-9 and abs(u[1]) <= 4.0 + 1e-9


# --------------------------------------------------------------------- the bench
@pytest.fixture(scope="module")
def report():
    from mininav.tools.bench.crowd import run_crowd

    return run_crowd(2, systems="unicycle", jobs=1, liars=1, t_final=15.0, progress=False)


def test_bench_rows_and_counts_agree(report):
    from mininav.tools.bench.crowd import format_crowd

    runs, neg = report["runs"], report["negative_runs"]
    assert [(r["seed"], r["system"]) for r in runs] == [(0, "unicycle"), (1, "unicycle")]
    assert [(r["seed"], r["liar"]) for r in neg] == [(0, 0)]
    s = report["summary"]["unicycle"]
    assert s["scenes"] == 2 and s["errors"] == 0
    assert s["at_fault"] == sum(r["at_fault"] for r in runs) == 0
    assert s["contact"] == sum(r["contact"] for r in runs)
    assert s["timeouts"] + s["arrived"] == 2
    assert all(r["timed_out"] == (not r["arrived"]) for r in runs)
    assert all(r["contact"] == (r["min_clearance"] < 0) for r in runs)
    for r in runs:
        assert 5 <= r["people"] <= 20 and np.isfinite(r["empty_time_to_goal"])
    n = report["negative"]["unicycle"]
    assert n == dict(runs=1, errors=0, warned=1, failed=1, obstacle_speed=1)
    assert "declared bound" in neg[0]["speed_warnings"][0]
    text = format_crowd(report)
    assert "unicycle" in text and "1 runs: 1 warned, 1 with success False" in text
    json.dumps(report)  # the --json content is plain JSON


def test_bench_cli_bad_robot(capsys):
    from mininav.tools.cli import main

    assert main(["bench", "--crowd", "1", "--robot", "ackermann", "--no-progress"]) == 2
    assert "--robot with --crowd must be a comma-separated list" in capsys.readouterr().err


def test_bench_cli_refuses_zero_scenes(capsys):
    from mininav.tools.cli import main

    assert main(["bench", "--crowd", "0", "--no-progress"]) == 2
    assert "--crowd must be a number of scenes >= 1" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_cli_writes_the_json(tmp_path, capsys):
    from mininav.tools.cli import main

    out = tmp_path / "crowd.json"
    code = main(["bench", "--crowd", "1", "--robot", "unicycle", "--jobs", "1", "--json", str(out),
                 "--no-progress"])  # fmt: skip
    report = json.loads(out.read_text())
    assert report["scenes"] == 1 and report["systems"] == ["unicycle"]
    assert len(report["runs"]) == 1 and len(report["negative_runs"]) == 1
    assert code == (0 if report["summary"]["unicycle"]["at_fault"] == 0 else 1)
    assert "negative control" in capsys.readouterr().out


def test_build_controller_layers_the_options_and_makes_the_path_nominal():
    """Scenario.build_controller: defaults < the scene's certificate and options < keyword arguments;
    a lookahead gives PathNominal saturated to the bounds, unless a nominal is given."""
    scene = mn.scenarios.crowd(0, n_people=5)
    box = ([-1.0, -2.0], [1.0, 2.0])
    ctrl = scene.build_controller(scene.obstacles, dict(c=5.0, bounds=box, dt=0.1), lookahead=0.6, c=7.0)
    assert ctrl.c == 7.0 and ctrl.dt == 0.1
    assert isinstance(ctrl.nominal, mn.PathNominal)
    u = ctrl.nominal(0.0, np.array([0.0, 0.0, 0.0]))
    assert np.all(u >= np.array(box[0]) - 1e-12) and np.all(u <= np.array(box[1]) + 1e-12)
    own = scene.build_controller(scene.obstacles, dict(bounds=box, dt=0.1), lookahead=0.6, nominal=None)
    assert own.nominal is None  # a given nominal (here: none, the explicit law) is kept
