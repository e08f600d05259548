"""mn.scenarios.barn: BARN's task, its score and the recommended controller (issue 21, Build 2)."""

from __future__ import annotations

import math
import pathlib
from types import SimpleNamespace

import numpy as np
import pytest

import mininav as mn
from mininav.scenarios import BarnScenario
from mininav.scenarios_barn import BARN_FOOTPRINT_RADIUS

BARN = pathlib.Path(__file__).parent / "data" / "barn" / "BARN"
FULL = pathlib.Path(__file__).parents[2] / "shared" / "data" / "barn" / "BARN"

#: One cylinder at (-1.65, 8), 0.6 m off BARN's straight line x = -2.25; its path file holds one cell.
CYLINDER = (-1.65, 8.0)
CELL = (15, 0)  # x = 15 * 0.15 - 4.575 = -2.325, y = 5.075
#: BARN's optimal time for that path, by hand: start (-2.25, 3) -> (-2.325, 5.075) -> goal (-2.25, 13).
OT = (math.hypot(0.075, 2.075) + math.hypot(0.075, 7.925)) / 2.0


@pytest.fixture(scope="module")
def toy(tmp_path_factory) -> BarnScenario:
    folder = tmp_path_factory.mktemp("barn")
    (folder / "path_files").mkdir()
    np.save(folder / "path_files" / "path_7.npy", np.array([CELL]))
    (folder / "world_7.world").write_text(
        "<sdf version='1.6'><world name='default'><model name='unit_cylinder_0'><static>1</static>"
        f"<pose frame=''>{CYLINDER[0]} {CYLINDER[1]} 0 0 0 0</pose><link name='link'><collision name='c'>"
        "<geometry><cylinder><radius>0.075</radius><length>1</length></cylinder></geometry>"
        "</collision></link></model></world></sdf>"
    )
    return mn.scenarios.barn(folder / "world_7.world")


def straight(speed: float, t_end: float = 100.0, x: float = -2.25, dt: float = 0.01):
    """A hand-made run up the line x = ``x`` at ``speed`` from the start, sampled every ``dt``."""
    t = np.arange(0.0, t_end + dt / 2, dt)
    y = np.minimum(3.0 + speed * t, 13.0)
    return SimpleNamespace(t=t, z=np.column_stack([np.full_like(t, x), y]))


def test_the_task(toy):
    assert isinstance(toy.system, mn.Unicycle)
    np.testing.assert_allclose(toy.x0, [-2.25, 3.0, math.pi / 2])
    np.testing.assert_allclose(toy.goal, [-2.25, 13.0])
    assert toy.t_final == 100.0
    assert toy.robot_radius >= 0.27 > BARN_FOOTPRINT_RADIUS > 0.267
    # the cylinder exactly, not inflated
    np.testing.assert_allclose(toy.obstacles.centers, [CYLINDER])
    np.testing.assert_allclose(toy.obstacles.radii, [0.075])
    assert toy.optimal_time == pytest.approx(OT, rel=1e-12)


def test_extended_unicycle_task(toy):
    scene = mn.scenarios.barn(toy.world, system="extended_unicycle")
    assert isinstance(scene.system, mn.ExtendedUnicycle)
    np.testing.assert_allclose(scene.x0, [-2.25, 3.0, math.pi / 2, 0.0, 0.0])


def test_a_fast_run_scores_barn_maximum(toy):
    s = toy.score(straight(2.0))  # within 1 m of the goal at y = 12: 4.5 s, under 2 OT
    assert s.success and not s.collided and not s.timed_out
    assert s.time == pytest.approx(4.5, abs=0.011)
    assert s.metric == pytest.approx(0.5, rel=1e-12)  # OT / (2 OT)


def test_a_run_between_the_clips_scores_ot_over_its_time(toy):
    speed = 9.0 / (5.0 * OT)  # arrives at 5 OT
    s = toy.score(straight(speed))
    assert s.success
    assert s.metric == pytest.approx(OT / s.time, rel=1e-12)
    assert s.metric == pytest.approx(0.2, rel=1e-2)


def test_a_slow_run_is_clipped_at_8_ot(toy):
    s = toy.score(straight(9.0 / 90.0))  # arrives at 90 s > 8 OT, within 100 s
    assert s.success and 89.9 < s.time <= 90.01
    assert s.metric == pytest.approx(1.0 / 8.0, rel=1e-12)


def test_a_run_that_does_not_arrive_is_a_timeout(toy):
    s = toy.score(straight(0.05))  # 5 m in 100 s
    assert not s.success and not s.collided and s.timed_out
    assert s.time == math.inf and s.metric == 0.0
    late = toy.score(straight(9.0 / 120.0, t_end=130.0))  # arrives at 120 s, after t_final
    assert late.timed_out and late.metric == 0.0


def test_a_collision_with_the_exact_cylinder_fails_the_run(toy):
    # up the line x = -0.3: 0.3 - 0.075 = 0.225 m from the cylinder's surface, under the disc's 0.27
    s = toy.score(straight(2.0, x=CYLINDER[0] - 0.3))
    assert s.collided and not s.success and not s.timed_out
    assert s.metric == 0.0
    assert s.clearance < 0


def test_a_near_miss_is_no_collision_but_coarse_rows_are_judged_with_their_gaps(toy):
    x = CYLINDER[0] - (0.075 + toy.robot_radius + 0.01)  # 1 cm clear of the disc
    fine = toy.score(straight(2.0, x=x))
    assert not fine.collided and fine.success
    assert 0 < fine.clearance < 0.01
    # rows 4 cm apart (2 m/s sampled at 0.02 s): half a row, 2 cm, is more than the 1 cm margin
    coarse = toy.score(straight(2.0, x=x, dt=0.02))
    assert coarse.collided


def test_barn_refuses_a_disc_that_does_not_cover_the_footprint(toy):
    with pytest.raises(mn.InvalidArgumentError, match=r"robot_radius must be at least 0\.2671"):
        mn.scenarios.barn(toy.world, robot_radius=0.25)
    with pytest.raises(mn.InvalidArgumentError, match=r"system must be 'unicycle' or 'extended_unicycle'"):
        mn.scenarios.barn(toy.world, system="double_integrator")


def test_a_world_without_path_file_has_no_optimal_time(tmp_path, toy):
    other = tmp_path / "mine.world"
    other.write_text(pathlib.Path(toy.world).read_text())
    scene = mn.scenarios.barn(other)
    assert scene.optimal_time is None
    s = scene.score(straight(2.0))
    assert s.success and math.isnan(s.metric)
    assert mn.scenarios.barn(other, optimal_time=5.0).score(straight(2.0)).metric == pytest.approx(0.5)


def test_vendored_world_task():
    scene = mn.scenarios.barn(BARN / "world_1.world")
    assert len(scene.obstacles) > 100
    np.testing.assert_allclose(scene.obstacles.radii, 0.075)
    # BARN's reference path is at least the 10 m straight line, at 2 m/s
    assert 5.0 < scene.optimal_time < 10.0
    # the path the controller follows keeps off the cylinders inflated by the disc
    grown = scene.obstacles.inflate(scene.robot_radius)
    ts, ps = scene.path.sample(0.01)
    assert np.min(grown.distance(ps)) > 0
    np.testing.assert_allclose(scene.path.start, [-2.25, 3.0])
    np.testing.assert_allclose(scene.path.endpoint, [-2.25, 13.0])


def test_the_recommended_controller_meets_the_limits():
    scene = mn.scenarios.barn(BARN / "world_8.world")
    ctrl = scene.controller()
    assert ctrl.dt >= 0.05
    lb, ub = ctrl.filter.lb, ctrl.filter.ub
    np.testing.assert_allclose(np.abs(lb), [2.0, 4.0])
    np.testing.assert_allclose(np.abs(ub), [2.0, 4.0])


def test_a_barn_world_driven_end_to_end():
    """World 1, the issue's first failure (no arrival in 100 s with the defaults): now it arrives."""
    scene = mn.scenarios.barn(BARN / "world_1.world")
    ctrl = scene.controller()
    traj = mn.simulate(ctrl, scene.x0, 15.0, sample_dt=0.01)
    assert traj.success, traj.message
    assert np.max(np.abs(traj.u[:, 0])) <= 2.0 + 1e-9 and np.max(np.abs(traj.u[:, 1])) <= 4.0 + 1e-9
    # every row against the exact cylinders with the robot's disc, less half a row's motion
    step = np.linalg.norm(np.diff(traj.z, axis=0), axis=1)
    half = 0.5 * np.maximum(np.r_[step, 0.0], np.r_[0.0, step])
    assert np.min(scene.obstacles.distance(traj.z) - scene.robot_radius - half) > 0
    s = scene.score(traj)
    assert s.success and not s.collided
    assert s.time < 2 * scene.optimal_time  # BARN's top score
    assert s.metric == pytest.approx(0.5)


def test_a_narrow_passage_does_not_cap_the_reference_speed():
    """World 203: its passage's tube is so thin (d ~ 2e-3) that tau' = c (d - V) < c d held the
    reference below 2 m/s at c = 1000 (16.0 s, metric 0.353); the default gain lets it run."""
    scene = mn.scenarios.barn(BARN / "world_203.world")
    ctrl = scene.controller()
    traj = mn.simulate(ctrl, scene.x0, 2.0 * scene.optimal_time, sample_dt=0.01)
    assert traj.success, traj.message
    s = scene.score(traj)
    assert s.success and not s.collided and s.clearance > 0.0
    assert s.metric == pytest.approx(0.5)  # within 2 OT: BARN's top score
    # the passage's tube: at c = 1000 its c d is about the top speed, and c (d - V) well below it
    assert np.nanmin(traj.d) < 2.5e-3


@pytest.mark.slow
@pytest.mark.skipif(not FULL.is_dir(), reason="the 250 BARN worlds are not beside the repository")
def test_every_barn_world_arrives_without_collision():
    worlds = sorted(FULL.glob("world_*.world"))
    assert len(worlds) >= 200
    failures = []
    for w in worlds:
        scene = mn.scenarios.barn(w)
        traj = mn.simulate(scene.controller(), scene.x0, scene.t_final, sample_dt=0.01)
        s = scene.score(traj)
        if not (s.success and traj.success):
            failures.append((w.name, s))
    assert not failures


# ---------------------------------------------------------------------------
# mininav bench --barn
# ---------------------------------------------------------------------------
@pytest.fixture()
def two_worlds(tmp_path):
    (tmp_path / "path_files").mkdir()
    for i in (1, 8):
        (tmp_path / f"world_{i}.world").symlink_to(BARN / f"world_{i}.world")
        (tmp_path / "path_files" / f"path_{i}.npy").symlink_to(BARN / "path_files" / f"path_{i}.npy")
    return tmp_path


def test_bench_barn_runs_every_world_and_sums_up(two_worlds):
    from mininav.tools.bench.barn import format_barn, run_barn

    report = run_barn(two_worlds, jobs=1, t_final=12.0, progress=False)
    assert [r["world"] for r in report["worlds"]] == ["world_1", "world_8"]
    s = report["summary"]
    assert s["worlds"] == 2 and s["success"] == 2 and s["collisions"] == 0 and s["timeouts"] == 0
    assert s["errors"] == 0 and s["promises_broken"] == 0
    assert s["mean_metric"] == pytest.approx(0.5)
    assert all(r["clearance"] > 0 and r["time"] < 2 * r["optimal_time"] for r in report["worlds"])
    text = format_barn(report)
    assert "world_8" in text and "2/2 arrived, 0 collided, 0 timed out" in text
    assert "DWA in Gazebo (reference)" in text


def test_bench_barn_scores_the_cbf_qp_baseline_the_same_way():
    from mininav.tools.bench.barn import BASELINE, run_world

    row = run_world(BARN / "world_8.world", BASELINE, t_final=1.0)
    assert row["error"] is None
    assert row["system"] == "cbf_qp" and not row["collided"] and row["clearance"] > 0
    assert row["timed_out"] and row["metric"] == 0.0  # 1 s is not enough to arrive


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--barn", "nowhere"], "is not a folder of BARN worlds"),
        (["--barn", "."], "no world_N.world file"),
    ],
)
def test_bench_barn_bad_options(argv, message, capsys, tmp_path, monkeypatch):
    from mininav.tools.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["bench", *argv]) == 2
    assert message in capsys.readouterr().err


def test_bench_barn_refuses_zero_jobs(two_worlds, capsys):
    from mininav.tools.cli import main

    assert main(["bench", "--barn", str(two_worlds), "--jobs", "0"]) == 2
    assert "--jobs must be >= 1, got 0" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_barn_command_on_two_worlds(two_worlds, tmp_path, capsys):
    """The command as a user runs it: 100 s per world, --jobs 1, the JSON and the figure."""
    import json

    pytest.importorskip("matplotlib")
    from mininav.tools.cli import main

    out = tmp_path / "barn.json"
    assert main(["bench", "--barn", str(two_worlds), "--jobs", "1", "--json", str(out),
                 "--plot", str(tmp_path / "barn.png"), "--no-progress"]) == 0  # fmt: skip
    report = json.loads(out.read_text())
    assert report["summary"]["success"] == 2 and report["summary"]["collisions"] == 0
    assert (tmp_path / "barn.png").stat().st_size > 0
    assert "2/2 arrived" in capsys.readouterr().out


def test_the_unicycle_hold_is_its_exact_arc():
    """The sampled design predicts a held (v, w) in closed form (the speed change for BARN's 20 Hz
    hold): it agrees with a tight DOP853 integration, straight runs (w = 0) and tiny turns included."""
    from scipy.integrate import solve_ivp

    from mininav.model.discrete import HoldModel

    system = mn.Unicycle()
    hold = HoldModel(system, 0.05)
    rng = np.random.default_rng(0)
    for k in range(60):
        x = rng.normal(size=3) * 3.0
        u = rng.uniform(-1.0, 1.0, 2) * [2.0, 4.0]
        if k % 3 == 0:
            u[1] = (0.0, 1e-7, -3e-5)[k % 9 // 3]
        X = hold.states(x, u)
        ref = solve_ivp(
            lambda t, y, u=u: system.f(y) + system.g(y) @ u, (0.0, 0.05), x,
            method="DOP853", rtol=1e-12, atol=1e-13, t_eval=hold.offsets,
        ).y.T  # fmt: skip
        np.testing.assert_allclose(X, ref, rtol=0, atol=1e-11 * (1.0 + np.abs(x).max()))


def test_the_extended_unicycle_controller_keeps_its_limits_and_the_cylinders():
    """World 8 in 20 s: the recommended pair (mu = 0.1) arrives (measured: 18.1 s, metric 0.31);
    the system's default pair (the paper's: mu = 1, gain 20, k = 1) with the same loop has not
    covered half the way by then (it arrives at 48.6 s, BARN's floor 0.125)."""
    scene = mn.scenarios.barn(BARN / "world_8.world", system="extended_unicycle")
    assert (scene.certificate.mu, scene.certificate.gain, scene.certificate.k) == (0.1, 10.0, 3.0)
    ctrl = scene.controller()
    assert ctrl.dt >= 0.05
    np.testing.assert_allclose(ctrl.filter.ub, [4.0, 8.0])
    np.testing.assert_allclose(ctrl.filter.lb, [-4.0, -8.0])
    traj = mn.simulate(ctrl, scene.x0, 20.0, sample_dt=0.01)
    assert traj.success, traj.message
    assert np.max(np.abs(traj.u[:, 0])) <= 4.0 + 1e-9 and np.max(np.abs(traj.u[:, 1])) <= 8.0 + 1e-9
    assert np.max(np.abs(traj.x[:, 3])) <= 2.0  # its speed, a state
    s = scene.score(traj)
    assert s.success and not s.collided and s.clearance > 0
    assert s.time <= 20.0 and s.metric > 0.25
    paper_weight = scene.controller(certificate=mn.ExtendedUnicycleCertificate())
    slow = mn.simulate(paper_weight, scene.x0, 20.0, sample_dt=0.05)
    assert slow.success and not scene.score(slow).success
    covered = (slow.z[-1, 1] - scene.x0[1]) / (scene.goal[1] - scene.x0[1])
    assert 0.0 < covered < 0.5
