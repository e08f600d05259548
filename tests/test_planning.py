"""plan_path (issue 11): paths keep their clearance by an independent check, no-path cases raise,
and closed loops on maps reach the goal without touching an occupied cell."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import mininav as mn
from mininav.errors import InfeasibleError
from mininav.geometry import worlds

pytest.importorskip("yaml")


def exact_to_cells(grid: mn.OccupancyGrid, Z: np.ndarray) -> np.ndarray:
    """Brute force: the exact distance from each row of Z to the occupied squares and the outside."""
    occ = grid.occupied
    res, (ox, oy) = grid.resolution, grid.origin
    ii, jj = np.nonzero(occ)
    out = np.empty(len(Z))
    R, C = occ.shape
    for k in range(0, len(Z), 500):
        z = Z[k : k + 500]
        x0, y0 = ox + jj * res, oy + ii * res
        dx = np.maximum(0, np.maximum(x0[None] - z[:, :1], z[:, :1] - (x0[None] + res)))
        dy = np.maximum(0, np.maximum(y0[None] - z[:, 1:], z[:, 1:] - (y0[None] + res)))
        d = np.min(np.hypot(dx, dy), axis=1)
        if grid.outside == "occupied":
            border = np.minimum.reduce(
                [z[:, 0] - ox, z[:, 1] - oy, ox + C * res - z[:, 0], oy + R * res - z[:, 1]]
            )
            d = np.minimum(d, border)
        out[k : k + 500] = d
    return out


def independent_clearance(obstacles, path, spacing=2e-3):
    """The smallest distance at dense samples of the path, by an exact reference for the set."""
    _, pts = path.sample(spacing)
    if isinstance(obstacles, mn.OccupancyGrid):
        return float(np.min(exact_to_cells(obstacles, pts)))
    if isinstance(obstacles, mn.Circles):
        return float(np.min(np.linalg.norm(pts[:, None] - obstacles.centers[None], axis=2) - obstacles.radii))
    if isinstance(obstacles, mn.PointCloud):
        return float(np.min(np.linalg.norm(pts[:, None] - obstacles.points[None], axis=2)) - obstacles.radius)
    return float(np.min(obstacles.distance(pts)))  # polygons: exact, tested against a reference


def small_office():
    return worlds.office(width=10.0, height=8.0, resolution=0.1)


SCENES = {
    "circles": lambda: (mn.scenarios.paper("double_integrator").obstacles, [-0.25, 0.25], [5.0, 1.0]),
    "office grid": lambda: (small_office().obstacles, small_office().start, small_office().goal),
    "warehouse polygons": lambda: (lambda w: (w.obstacles, w.start, w.goal))(
        worlds.warehouse(aisles=2, shelves=3)
    ),
    "points": lambda: (
        mn.PointCloud(np.random.default_rng(0).uniform([0.5, -1.0], [4.5, 2.0], size=(60, 2)), 0.05),
        [0.0, 0.5],
        [5.0, 0.5],
    ),
}


@pytest.mark.parametrize("scene", list(SCENES))
@pytest.mark.parametrize("clearance", [0.15, 0.3])
def test_planned_path_keeps_its_clearance_by_an_independent_check(scene, clearance):
    obstacles, start, goal = SCENES[scene]()
    path = mn.plan_path(obstacles, start, goal, clearance=clearance)
    assert np.array_equal(path.points[0], np.asarray(start, float))
    assert np.array_equal(path.points[-1], np.asarray(goal, float))
    assert independent_clearance(obstacles, path) >= clearance - 1e-9
    assert obstacles.path_clearance(path).clearance > 0  # the controller accepts it


def test_a_straight_shot_is_one_segment_and_an_empty_set_plans_straight():
    obstacles = mn.Circles([[0.0, 3.0]], [0.5])
    path = mn.plan_path(obstacles, [-2.0, 0.0], [2.0, 0.0], clearance=0.2)
    assert path.points.tolist() == [[-2.0, 0.0], [2.0, 0.0]]
    empty = mn.PointCloud(np.zeros((0, 2)))
    assert mn.plan_path(empty, [0, 0], [1, 1]).length == pytest.approx(math.sqrt(2))


def test_room_widens_the_path():
    obstacles, start, goal = SCENES["circles"]()
    tight = mn.plan_path(obstacles, start, goal, clearance=0.1, room=0.1)
    roomy = mn.plan_path(obstacles, start, goal, clearance=0.1, room=0.4)
    assert obstacles.path_clearance(roomy).clearance > obstacles.path_clearance(tight).clearance
    assert tight.length <= roomy.length


def test_planning_in_three_dimensions():
    balls = mn.Circles([[1.0, 0.0, 0.0], [2.0, 0.3, -0.2]], [0.5, 0.4])
    path = mn.plan_path(balls, [0.0, 0.0, 0.0], [3.0, 0.0, 0.0], clearance=0.1)
    assert path.dim == 3 and independent_clearance(balls, path, 5e-3) >= 0.1 - 1e-9


def test_start_or_goal_too_close_names_it_and_the_clearance():
    obstacles = mn.Circles([[0.0, 0.0]], [1.0])
    with pytest.raises(InfeasibleError, match=r"the start \[0.5, 0.0\] lies inside an obstacle"):
        mn.plan_path(obstacles, [0.5, 0.0], [3.0, 0.0], clearance=0.2)
    with pytest.raises(
        InfeasibleError, match=r"the goal \[1.1, 0.0\] lies 0.1 from .*closer than clearance = 0.2"
    ):
        mn.plan_path(obstacles, [-3.0, 0.0], [1.1, 0.0], clearance=0.2)


def test_no_path_raises_and_says_whether_the_clearance_is_the_cause():
    occ = np.zeros((40, 60), bool)
    occ[:, 28:32] = True  # a wall across the map
    wall = mn.OccupancyGrid(occ, 0.1)
    with pytest.raises(InfeasibleError, match="separate free regions"):
        mn.plan_path(wall, [1.0, 2.0], [5.0, 2.0], clearance=0.2)
    occ[18:22, 28:32] = False  # a 0.4 m door: passable with 0.1, not with 0.3
    door = mn.OccupancyGrid(occ, 0.1)
    path = mn.plan_path(door, [1.0, 2.0], [5.0, 2.0], clearance=0.1)
    assert independent_clearance(door, path) >= 0.1
    with pytest.raises(InfeasibleError, match=r"keeps clearance = 0.3: a path with less clearance exists"):
        mn.plan_path(door, [1.0, 2.0], [5.0, 2.0], clearance=0.3)
    ring = mn.Circles(
        [[2 * math.cos(a), 2 * math.sin(a)] for a in np.linspace(0, 2 * math.pi, 40)], [0.2] * 40
    )
    with pytest.raises(InfeasibleError, match="separate free regions"):
        mn.plan_path(ring, [0.0, 0.0], [4.0, 0.0], clearance=0.05)


def test_bad_arguments():
    c = mn.Circles([[0.0, 0.0]], [1.0])
    with pytest.raises(mn.InvalidArgumentError, match="clearance"):
        mn.plan_path(c, [-2, 0], [2, 2], clearance=0.0)
    with pytest.raises(mn.InvalidArgumentError, match="room must be >= clearance"):
        mn.plan_path(c, [-2, 0], [2, 2], clearance=0.3, room=0.1)
    with pytest.raises(mn.InvalidArgumentError, match="start and goal must differ"):
        mn.plan_path(c, [2, 2], [2, 2])
    with pytest.raises(mn.InvalidArgumentError, match="goal must have length 2"):
        mn.plan_path(c, [2, 2], [2, 2, 2])
    with pytest.raises(mn.InvalidArgumentError, match="obstacles must be a mininav obstacle set"):
        mn.plan_path("map.yaml", [0, 0], [1, 1])


# --------------------------------------------------------------------------- closed loops on maps
#: Sampling periods of the map loops [s]: the sampled design promises V <= d at every sampling instant
#: and the clearance between them.  (A continuous-time run on a grid is judged apart, below.)
DT = {"double_integrator": 0.01, "extended_unicycle": 0.1}


def _run(system, obstacles, path, *, filtered=False):
    goal = path.endpoint
    L = path.length
    if system == "double_integrator":
        sys_ = mn.DoubleIntegrator()
        x0 = np.r_[path.start, 0.0, 0.0]
        nominal = (lambda t, x: -4.0 * (x[:2] - goal) - 4.0 * x[2:]) if filtered else None
        ctrl = mn.PathFollowingController(
            sys_, path, obstacles, nominal=nominal, solver="osqp" if filtered else None
        )
        t_final, tol = 30.0 + 5.0 * L, 0.01
    else:
        sys_ = mn.ExtendedUnicycle()
        d0 = path.points[1] - path.points[0]
        x0 = np.r_[path.start, math.atan2(d0[1], d0[0]), 0.0, 0.0]
        ctrl = mn.PathFollowingController(sys_, path, obstacles, solver=None)
        t_final, tol = 300.0 + 20.0 * L, 0.05
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)
        traj = mn.simulate(ctrl, x0, t_final, dt=DT[system])
    return traj, tol


def _check(traj, tol, obstacles):
    assert traj.final_error < tol, traj.final_error
    assert traj.broken == (), traj.broken  # the tube at every sampling instant, the clearance between
    assert np.all(traj.clearance > 0)
    if isinstance(obstacles, mn.OccupancyGrid):
        assert np.min(exact_to_cells(obstacles, traj.z[:, :2])) > 0  # judged against the exact cells
    assert np.min(traj.clearance) > 0


@pytest.mark.parametrize(
    "system, filtered",
    [("double_integrator", False), ("double_integrator", True), ("extended_unicycle", False)],
    ids=["DI explicit", "DI PD filtered", "extended unicycle explicit"],
)
def test_closed_loop_on_the_office_map_from_files(system, filtered, tmp_path):
    yaml_path = worlds.write_office(tmp_path, width=10.0, height=8.0, resolution=0.1)
    grid = mn.OccupancyGrid.from_ros(yaml_path)
    w = small_office()
    assert np.array_equal(grid.occupied, w.obstacles.occupied)
    path = mn.plan_path(grid, w.start, w.goal)
    traj, tol = _run(system, grid, path, filtered=filtered)
    _check(traj, tol, grid)


def test_a_continuous_time_run_on_a_grid_that_leaves_its_tube_says_so():
    """On a grid the level d(tau) has a kink at every cell corner the reference passes, and an adaptive
    integrator steps over them: the continuous-time run of the office map leaves its tube (V/d up to
    1.06), though it stays clear and arrives.  It must not look like success: the run's checks name it."""
    w = small_office()
    path = mn.plan_path(w.obstacles, w.start, w.goal)
    with pytest.warns(mn.SimulationCheckWarning, match="left the safe tube"):
        ctrl = mn.PathFollowingController(mn.DoubleIntegrator(), path, w.obstacles, solver=None)
        traj = mn.simulate(ctrl, np.r_[path.start, 0.0, 0.0], 30.0 + 5.0 * path.length)
    assert traj.tube_violation() > 0.0 and [b.promise for b in traj.broken] == ["tube"]
    assert not traj.success and traj.min_clearance > 0.0 and traj.final_error < 0.01


@pytest.mark.parametrize("world", ["warehouse", "scan"])
def test_closed_loop_double_integrator_on_polygons_and_points(world):
    w = (
        worlds.warehouse(aisles=2, shelves=3)
        if world == "warehouse"
        else worlds.scan_world(beams=360, aisles=2, shelves=3)
    )
    path = mn.plan_path(w.obstacles, w.start, w.goal)
    traj, tol = _run("double_integrator", w.obstacles, path)
    _check(traj, tol, w.obstacles)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize(
    "system, filtered",
    [("double_integrator", False), ("double_integrator", True), ("extended_unicycle", False)],
)
def test_closed_loops_on_full_size_generated_maps(seed, system, filtered):
    w = worlds.office(seed=seed)
    path = mn.plan_path(w.obstacles, w.start, w.goal)
    traj, tol = _run(system, w.obstacles, path, filtered=filtered)
    _check(traj, tol, w.obstacles)
    wh = worlds.warehouse(seed=seed)
    path = mn.plan_path(wh.obstacles, wh.start, wh.goal)
    traj, tol = _run(system, wh.obstacles, path, filtered=filtered)
    _check(traj, tol, wh.obstacles)
