"""mininav.plotting: the figures show what they claim (Fig. 2/3), and bad input is refused."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import mininav as mn  # noqa: E402
from mininav.plotting import (  # noqa: E402
    level_set_times,
    plot_comparison,
    plot_level_sets,
    plot_scene,
    plot_trajectory,
)


@pytest.fixture(scope="module")
def di_run():
    scene = mn.scenarios.paper("double_integrator")
    ctrl = scene.controller(nominal=scene.nominal(), solver="closed-form")
    return ctrl, mn.simulate(ctrl, scene.x0, 15.0)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _cyan_contours(ax):
    """Vertices of each contour line drawn in the level-set colour."""
    out = []
    for coll in ax.collections:
        if type(coll).__name__ not in ("QuadContourSet", "ContourSet"):
            continue
        for path in coll.get_paths():
            if len(path.vertices):
                out.append(path.vertices)
    return out


def test_import_mininav_does_not_import_matplotlib():
    code = "import sys, mininav; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_plot_trajectory_writes_png_with_scene_and_time_panels(di_run, tmp_path):
    ctrl, traj = di_run
    out = tmp_path / "fig2.png"
    fig = plot_trajectory(traj, ctrl, path=out, n_level_sets=5)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(fig.axes) == 4  # plane, inputs, tau, V and d
    plane, ax_u, ax_tau, _ = fig.axes
    assert len(plane.patches) == len(ctrl.obstacles)  # one black disc per obstacle
    np.testing.assert_allclose(plane.lines[0].get_xydata(), ctrl.path.points)  # the red path
    assert len(ax_u.lines) == ctrl.system.m
    tau_line = ax_tau.lines[0].get_ydata()
    np.testing.assert_allclose(tau_line, traj.tau)
    labels = [t.get_text() for t in plane.get_legend().get_texts()]
    assert "trajectory $z(t)$" in labels and any("safe sets" in s for s in labels)


def test_level_sets_are_the_circles_of_eq_27_and_miss_the_obstacles(di_run):
    """eta_ze(q) = 1.00047 |q - ze|^2 (NOTES E3): each cyan set is a circle of radius sqrt(d / 1.00047)."""
    ctrl, traj = di_run
    fig, ax = plt.subplots()
    plot_scene(ax, ctrl.path, ctrl.obstacles)
    idx = level_set_times(traj, 4)
    drawn = plot_level_sets(ax, traj, ctrl, idx, resolution=500)
    assert drawn == len(idx) == 4
    contours = _cyan_contours(ax)
    assert len(contours) == 4
    spacing = np.diff(ax.get_xlim())[0] / 500
    for i, verts in zip(idx, contours, strict=True):
        ze = ctrl.path(float(traj.tau[i]))
        radius = np.sqrt(traj.d[i] / 1.00047)
        np.testing.assert_allclose(np.linalg.norm(verts - ze, axis=1), radius, atol=2 * spacing)
        # Def. 2: the safe set does not reach into an obstacle (it may touch it).
        assert ctrl.obstacles.distance(verts).min() > -2 * spacing


def test_unicycle_level_sets_lie_in_the_heading_free_disc():
    """With d_rot (NOTES E6) the set at the current heading is inside the disc of radius dist(ze, O)."""
    scene = mn.scenarios.paper("extended_unicycle")
    ctrl = scene.controller(solver=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        traj = mn.simulate(ctrl, scene.x0, 6.0)
    fig, ax = plt.subplots()
    plot_scene(ax, ctrl.path, ctrl.obstacles)
    idx = level_set_times(traj, 3)
    assert plot_level_sets(ax, traj, ctrl, idx, resolution=400) == len(idx)
    spacing = np.diff(ax.get_xlim())[0] / 400
    for i, verts in zip(idx, _cyan_contours(ax), strict=True):
        ze = ctrl.path(float(traj.tau[i]))
        dist = ctrl.obstacles.distance(ze)
        assert np.linalg.norm(verts - ze, axis=1).max() <= dist + 2 * spacing


def test_level_set_times_span_the_run_until_tau_reaches_T(di_run):
    _, traj = di_run
    idx = level_set_times(traj, 6)
    assert idx[0] == 0 and np.all(np.diff(idx) > 0)
    assert traj.t[idx[-1]] == pytest.approx(traj.time_tau_reached(), abs=0.011)
    assert len(level_set_times(traj, 0)) == 0


def test_plot_trajectory_into_given_axes_draws_only_the_plane(di_run):
    ctrl, traj = di_run
    fig, ax = plt.subplots()
    out = plot_trajectory(traj, ctrl, ax=ax, n_level_sets=0)
    assert out is fig and len(fig.axes) == 1
    assert _cyan_contours(ax) == []
    (blue,) = [line for line in ax.lines if line.get_label() == "trajectory $z(t)$"]
    np.testing.assert_allclose(blue.get_xydata(), traj.z)


def test_plot_comparison_marks_the_collision_of_the_unfiltered_run(di_run, tmp_path):
    ctrl, safe = di_run
    scene = mn.scenarios.paper("double_integrator")
    # A straight line through the circle at (4, 1): a run that collides.
    t = np.linspace(0.0, 5.0, 51)
    z = np.column_stack([np.linspace(-0.25, 5.0, 51), np.linspace(0.25, 1.0, 51)])
    naive = type("Run", (), dict(t=t, z=z, clearance=scene.obstacles.distance(z)))()
    assert naive.clearance.min() < 0
    fig = plot_comparison(
        [(naive, ctrl), (safe, ctrl)], path=tmp_path / "cmp.png", labels=["naive", "filtered"]
    )
    assert (tmp_path / "cmp.png").stat().st_size > 10_000
    left, right = fig.axes[1], fig.axes[2]
    assert "collides" in left.get_title() and "safe" in right.get_title()
    assert any(line.get_label() == "first collision" for line in left.lines)
    assert not any(line.get_label() == "first collision" for line in right.lines)


def test_non_planar_scene_is_refused():
    system = mn.DoubleIntegrator(dim=3)
    path = mn.Path.polyline([[0, 0, 0], [1, 1, 1]])
    balls = mn.Circles([[2, 2, 2]], [0.3])
    ctrl = mn.PathFollowingController(system, path, balls, solver=None)
    traj = mn.simulate(ctrl, np.zeros(6), 0.5)
    with pytest.raises(mn.InvalidArgumentError, match="scene must be planar"):
        plot_trajectory(traj, ctrl)


def test_bad_arguments_are_refused(di_run):
    ctrl, traj = di_run
    with pytest.raises(mn.InvalidArgumentError, match="n_level_sets must be an integer >= 0"):
        plot_trajectory(traj, ctrl, n_level_sets=-1)
    with pytest.raises(mn.InvalidArgumentError, match="controller must be the PathFollowingController"):
        plot_trajectory(traj, object())
    with pytest.raises(mn.InvalidArgumentError, match="labels must have one entry per run"):
        plot_comparison([(traj, ctrl)], labels=["a", "b"])
    with pytest.raises(mn.InvalidArgumentError, match="runs must hold at least one"):
        plot_comparison([])


def _pixel(fig, ax, x, y):
    """The RGB colour [0, 1] that the rendered figure shows at data point (x, y)."""
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    px, py = ax.transData.transform((x, y))
    return rgba[int(round(rgba.shape[0] - py)), int(round(px)), :3] / 255.0


@pytest.mark.parametrize("unknown", ["occupied", "free"])
def test_unknown_map_cells_are_drawn_in_their_own_shade_with_a_legend_entry(tmp_path, unknown):
    """Walls black, unknown cells grey (whatever they count as), free cells white, and a legend says so."""
    cells = np.zeros((20, 30), dtype=int)
    cells[:, :4] = 100  # a wall on the left
    cells[:, -6:] = -1  # an unexplored band on the right
    from mininav.geometry.maps import write_ros

    grid = mn.OccupancyGrid.from_ros(write_ros(tmp_path / "u.yaml", cells, 0.1), unknown=unknown)
    path = mn.Path.polyline([[0.8, 1.0], [2.0, 1.0]])
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    plot_scene(ax, path, grid.inflate(0.05))  # drawn through the inflation too
    # The pixels before the legend, which matplotlib may place over them ("best" moves between releases).
    wall, unexplored, free = _pixel(fig, ax, 0.2, 1.5), _pixel(fig, ax, 2.7, 1.5), _pixel(fig, ax, 1.5, 1.5)
    ax.legend()
    assert np.all(wall < 0.1), wall
    assert np.ptp(unexplored) < 0.05 and 0.3 < unexplored.mean() < 0.9, unexplored  # a grey, not black
    assert np.all(free > 0.95), free
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(lab.startswith("unknown") and unknown in lab for lab in labels), labels


# --------------------------------------------------------------------- a crowd, frame by frame
@pytest.fixture(scope="module")
def crowd_run():
    scene = mn.scenarios.crowd(3, 12, "unicycle", t_final=6.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        traj = mn.simulate(scene.controller(), scene.x0, scene.t_final)
    return scene, traj


def test_crowd_frames_draw_one_panel_per_instant_and_colour_the_contacts(tmp_path, crowd_run):
    """One titled panel per instant, the file written, and a disc red exactly when the robot is inside it."""
    from mininav.plotting import CONTACT, PERSON, crowd_frame_times, plot_crowd_frames

    scene, traj = crowd_run
    out = tmp_path / "frames.png"
    fig = plot_crowd_frames(scene, traj, ncols=3, path=out)
    assert out.exists() and out.stat().st_size > 10_000
    instants = crowd_frame_times(traj)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == len(instants) == 8
    k = int(np.argmin(traj.clearance))
    assert traj.clearance[k] < 0, "this scene has a contact (a person walks into the robot at rest)"
    assert np.any(np.isclose(instants, traj.t[k])), "the closest approach is one of the frames"
    red, orange = matplotlib.colors.to_rgb(CONTACT), matplotlib.colors.to_rgb(PERSON)
    seen_red = 0
    for ax in panels:
        t = float(ax.get_title().split("t = ")[1].split(" s")[0])
        i = int(np.argmin(np.abs(traj.t - t)))
        discs = [p for p in ax.patches if isinstance(p, matplotlib.patches.Circle)]
        assert len(discs) == len(scene.people)
        centers = scene.people.centers_at(traj.t[i])
        for disc, c, r in zip(discs, centers, scene.people.radii, strict=True):
            inside = np.linalg.norm(traj.z[i] - c) < r
            assert np.allclose(disc.get_facecolor()[:3], red if inside else orange)
            seen_red += inside
        assert ("contact" in ax.get_title()) == any(np.allclose(d.get_facecolor()[:3], red) for d in discs)
    assert seen_red >= 1  # the person who walks into the robot at rest (t = 5.4 s) is drawn red
    fig = plot_crowd_frames(scene, traj, times=[0.0, 2.5, 6.0], ncols=4)
    assert [ax.get_title().split(",")[0] for ax in fig.axes if ax.get_visible()] == [
        "t = 0.0 s",
        "t = 2.5 s",
        "t = 6.0 s",
    ]


@pytest.mark.parametrize("times", [[], [[1.0, 2.0]], [float("nan")], [-1.0], [99.0], "soon", 0, True])
def test_crowd_frames_refuse_bad_times(crowd_run, times):
    from mininav.plotting import plot_crowd_frames

    scene, traj = crowd_run
    with pytest.raises(mn.InvalidArgumentError, match="times must be"):
        plot_crowd_frames(scene, traj, times=times)


def test_crowd_frames_refuse_bad_ncols_and_axes(crowd_run):
    from mininav.plotting import plot_crowd_frames

    scene, traj = crowd_run
    with pytest.raises(mn.InvalidArgumentError, match="ncols must be an integer >= 1"):
        plot_crowd_frames(scene, traj, ncols=0)
    _, axes = plt.subplots(1, 2)
    with pytest.raises(mn.InvalidArgumentError, match="axes must hold one Axes per instant: got 2 for 3"):
        plot_crowd_frames(scene, traj, times=[0.0, 1.0, 2.0], axes=axes)


def test_bench_crowd_plot_draws_the_run_of_closest_approach(tmp_path, capsys):
    """``mininav bench --crowd N --plot``: the figure is of the row with the smallest clearance."""
    from mininav.tools.bench.crowd import plot_crowd

    rows = [dict(seed=0, system="unicycle", min_clearance=0.2, error=None),
            dict(seed=1, system="unicycle", min_clearance=-0.1, error=None),
            dict(seed=2, system="unicycle", min_clearance=-9.0, error="SolverError: x")]  # fmt: skip
    report = dict(scenes=3, people=[5, 20], speed=1.0, t_final=3.0, systems=["unicycle"], runs=rows)
    out = tmp_path / "crowd.png"
    assert plot_crowd(report, str(out))["seed"] == 1
    assert out.stat().st_size > 10_000
    assert "crowd-unicycle-1" in capsys.readouterr().out
