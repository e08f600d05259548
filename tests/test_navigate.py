"""``mininav navigate`` (issue 11): load, plan, drive, summarize; and figures for every obstacle set."""

from __future__ import annotations

import numpy as np
import pytest

import mininav as mn
from mininav.geometry import worlds
from mininav.tools.cli import main

pytest.importorskip("yaml")


def test_navigate_with_no_arguments_runs_the_generated_office(capsys):
    assert main(["navigate"]) == 0
    out = capsys.readouterr().out
    assert "a generated office floor plan" in out and "office.yaml" in out
    assert "goal:       reached to 0.01 m" in out and "(safe)" in out
    assert "a 10 ms zero-order hold" in out and "promises:   kept" in out
    # the run ends once the goal is held, not at the horizon (issue 19, item 8)
    assert "stopped at t = " in out and ": goal held (0.01 m, tau = T, for 1 s)" in out


def test_navigate_stops_the_run_once_the_goal_is_held():
    from mininav.sim.loop import GOAL_HOLD
    from mininav.tools.navigate import GOAL_TOL, navigate

    w = worlds.warehouse()
    path, ctrl, traj, *_ = navigate(w.obstacles, w.start, w.goal)
    horizon = 30.0 + 5.0 * path.length
    assert traj.stopped_at_goal and traj.success and traj.t[-1] < horizon
    tol = GOAL_TOL["double_integrator"]
    arrived = traj.time_to_goal(tol)
    assert arrived <= traj.t[-1] - GOAL_HOLD + 1e-9 and traj.final_error < tol


def test_navigate_fails_a_run_that_broke_its_promises(tmp_path, capsys):
    """In continuous time the office grid's run leaves its tube though it arrives clear: that is a
    failure (exit 1, the promise named), not a success."""
    yaml_path = worlds.write_office(tmp_path, width=10.0, height=8.0, resolution=0.1)
    w = worlds.office(width=10.0, height=8.0, resolution=0.1)
    args = ["navigate", str(yaml_path), "--start", *map(str, w.start), "--goal", *map(str, w.goal)]
    assert main([*args, "--continuous"]) == 1
    out = capsys.readouterr().out
    assert "continuous time" in out and "reached to 0.01 m" in out and "(safe)" in out
    assert "promises:   BROKEN: tube at t = " in out
    assert main([*args, "--dt", "0.02"]) == 0
    assert "a 20 ms zero-order hold" in capsys.readouterr().out
    assert main([*args, "--dt", "-1"]) == 2
    assert "dt must be a finite number > 0, got -1.0" in capsys.readouterr().out


def test_navigate_a_map_file_with_the_unicycle_and_a_figure(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    yaml_path = worlds.write_office(tmp_path, width=10.0, height=8.0, resolution=0.1)
    w = worlds.office(width=10.0, height=8.0, resolution=0.1)
    png = tmp_path / "run.png"
    args = [
        "navigate",
        str(yaml_path),
        "--start",
        *map(str, w.start),
        "--goal",
        *map(str, w.goal),
        "--system",
        "extended_unicycle",
        "--clearance",
        "0.3",
        "--plot",
        str(png),
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "extended unicycle, explicit law" in out and "reached to 0.05 m" in out and "(asked 0.3)" in out
    assert png.stat().st_size > 10_000


def test_navigate_filtered_and_with_a_robot_radius(tmp_path, capsys):
    yaml_path = worlds.write_office(tmp_path, width=10.0, height=8.0, resolution=0.1)
    w = worlds.office(width=10.0, height=8.0, resolution=0.1)
    args = ["navigate", str(yaml_path), "--start", *map(str, w.start), "--goal", *map(str, w.goal)]
    assert main([*args, "--solver", "osqp", "--robot-radius", "0.1"]) == 0
    assert "naive nominal filtered by osqp" in capsys.readouterr().out


def test_navigate_reports_what_went_wrong(tmp_path, capsys):
    assert main(["navigate", str(tmp_path / "missing.yaml"), "--start", "0", "0", "--goal", "1", "1"]) == 2
    assert "missing.yaml" in capsys.readouterr().out
    yaml_path = worlds.write_office(tmp_path)
    assert main(["navigate", str(yaml_path), "--start", "0.1", "0.1", "--goal", "5", "5"]) == 2
    # [0.1, 0.1] is in the band of unknown cells round the building (issue 19, item 8)
    assert "cannot plan: the start [0.1, 0.1] lies in unknown cells" in capsys.readouterr().out
    assert main(["navigate", str(yaml_path)]) == 2
    assert "--start" in capsys.readouterr().out


@pytest.mark.parametrize("world", ["office", "warehouse", "scan"])
def test_every_obstacle_set_is_drawn(world, tmp_path):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mininav.plotting import plot_trajectory

    w = {
        "office": lambda: worlds.office(width=10.0, height=8.0, resolution=0.1),
        "warehouse": lambda: worlds.warehouse(aisles=2, shelves=3),
        "scan": lambda: worlds.scan_world(beams=360, aisles=2, shelves=3),
    }[world]()
    obstacles = w.obstacles | mn.Circles([[0.2, 0.2]], [0.01]) if world == "warehouse" else w.obstacles
    path = mn.plan_path(obstacles, w.start, w.goal)
    ctrl = mn.PathFollowingController(mn.DoubleIntegrator(), path, obstacles, solver=None)
    traj = mn.simulate(ctrl, np.r_[w.start, 0.0, 0.0], 5.0, dt=0.01)
    assert traj.success
    png = tmp_path / f"{world}.png"
    fig = plot_trajectory(traj, ctrl, path=png, n_level_sets=2, resolution=80)
    assert png.stat().st_size > 10_000
    assert fig.axes[0].get_legend() is not None
    plt.close(fig)


@pytest.mark.parametrize("world", ["warehouse", pytest.param("scan", marks=pytest.mark.slow)])
def test_navigate_generated_polygon_and_point_worlds(world, capsys):
    assert main(["navigate", "--world", world]) == 0
    out = capsys.readouterr().out
    assert ("Polygons(" if world == "warehouse" else "PointCloud(") in out and "(safe)" in out


@pytest.mark.parametrize(
    "obstacles, match",
    [
        (mn.OccupancyGrid(np.pad(np.ones((4, 4), bool), 8), 0.1), r"occupied cell \(row \d+, col \d+\)"),
        (mn.Polygons([[[0.8, 0.8], [1.2, 0.8], [1.2, 1.2], [0.8, 1.2]]]), r"polygon 0 \(4 vertices"),
        (mn.PointCloud([[1.0, 1.0]], 0.1), r"point 0 at \(1, 1\)"),
    ],
)
def test_the_controller_names_the_obstacle_a_path_runs_through(obstacles, match):
    path = mn.Path.polyline([[0.3, 0.3], [1.7, 1.7]])
    with pytest.raises(mn.InfeasibleError, match=match):
        mn.PathFollowingController(mn.DoubleIntegrator(), path, obstacles, solver=None)


def test_bench_maps_measures_every_set():
    from mininav.tools.bench.maps import format_maps, level_costs

    rows = level_costs(n=50)
    assert [r["set"] for r in rows] == [
        "circles (13)",
        "circles (1000)",
        "grid (1e6 cells)",
        "point cloud (1e5)",
        "polygons (1e3 edges)",
    ]
    assert all(r["level"] == "RadialLevel" and r["d_median_us"] > 0 for r in rows)
    planning = dict(
        cells=1,
        build_s=0.1,
        plan_median_s=0.2,
        plan_min_s=0.2,
        vertices=3,
        length_m=1.0,
        clearance_m=0.3,
        goal_s=1.0,
    )
    trade = [
        dict(
            scene="x",
            clearance=0.1,
            room=0.2,
            length_m=1.0,
            path_clearance_m=0.1,
            time_to_goal_s=3.0,
            min_clearance_m=0.05,
            plan_ms=1.0,
        ),
        dict(scene="x", clearance=0.9, room=0.9, error="no path"),
    ]
    text = format_maps(dict(level_costs=rows, planning=planning, tradeoff=trade))
    assert "polygons (1e3 edges)" in text and "infeasible (no path)" in text


@pytest.mark.slow
def test_bench_maps_quick_runs_from_the_command_line(capsys):
    assert main(["bench", "--maps", "--quick"]) == 0
    assert "planning on a generated office" in capsys.readouterr().out
