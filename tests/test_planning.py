"""plan_path (issue 11): paths keep their clearance by an independent check, no-path cases raise,
and closed loops on maps reach the goal without touching an occupied cell."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest
from scipy.ndimage import distance_transform_edt, label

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
    with pytest.raises(InfeasibleError, match=r"found at this resolution .* keeps clearance = 0.3;") as err:
        mn.plan_path(door, [1.0, 2.0], [5.0, 2.0], clearance=0.3)
    narrowest = float(re.search(r"the narrowest passage found is ([0-9.e-]+)", str(err.value)).group(1))
    assert narrowest == pytest.approx(0.2, abs=0.01)  # the door's half width
    # 0.2 < 0.3 - h sqrt(2) / 2: no finer lattice can find a path, so none is tried or suggested
    assert "smaller spacing" not in str(err.value) and "lattice spacing 0.1)" in str(err.value)
    ring = mn.Circles(
        [[2 * math.cos(a), 2 * math.sin(a)] for a in np.linspace(0, 2 * math.pi, 40)], [0.2] * 40
    )
    with pytest.raises(InfeasibleError, match="separate free regions"):
        mn.plan_path(ring, [0.0, 0.0], [4.0, 0.0], clearance=0.05)


# ----------------------------------------------------------------------- narrow rooms (issue 19, items 7-8)
def narrow_room(seed: int, feasible: bool = True):
    """A grid room split by a wall with one door; the clearance asked is 1-8 % below the door's half
    width (barely feasible) or 20 % above it (infeasible).  Start and goal lie on either side."""
    rng = np.random.default_rng(seed)
    res = float(rng.choice([0.05, 0.1]))
    R, C = int(rng.integers(30, 50)), int(rng.integers(50, 80))
    occ = np.zeros((R, C), bool)
    t = int(rng.integers(1, 4))  # the wall's thickness [cells]
    j0 = C // 2 - t // 2 + int(rng.integers(-3, 4))
    occ[:, j0 : j0 + t] = True
    k = int(rng.integers(3, 7))  # the door's width [cells]
    i0 = int(rng.integers(4, R - 4 - k))
    occ[i0 : i0 + k, j0 : j0 + t] = False
    for _ in range(int(rng.integers(0, 4))):  # a few boxes, away from the door
        bi, bj = int(rng.integers(0, R - 3)), int(rng.integers(0, C - 3))
        if abs(bj - j0) > 6:
            occ[bi : bi + int(rng.integers(1, 4)), bj : bj + int(rng.integers(1, 4))] = True
    origin = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)))
    half = 0.5 * k * res
    c = half * (1 - rng.uniform(0.01, 0.08)) if feasible else half * 1.2
    grid = mn.OccupancyGrid(occ, res, origin)
    ends = []
    for lo, hi in ((2, j0 - 2), (j0 + t + 2, C - 2)):  # a point on each side, well clear
        while True:
            z = np.array([origin[0] + rng.uniform(lo, hi) * res, origin[1] + rng.uniform(2, R - 2) * res])
            if exact_to_cells(grid, z[None])[0] >= c + 2 * res:
                ends.append(z)
                break
    return grid, ends[0], ends[1], c


def exact_on_fine_lattice(grid: mn.OccupancyGrid, n: int = 10) -> np.ndarray:
    """The exact distance to the occupied squares (and the outside) at every vertex of the grid refined
    n times: the squares are unions of fine squares, so the nearest point to a fine vertex is a fine
    vertex, and a Euclidean distance transform over the fine vertices is exact (checked below)."""
    occ = np.repeat(np.repeat(grid.occupied, n, 0), n, 1)
    pad = np.pad(occ, 1, constant_values=True)
    touch = pad[:-1, :-1] | pad[1:, :-1] | pad[:-1, 1:] | pad[1:, 1:]
    return distance_transform_edt(~touch) * (grid.resolution / n)


def feasible_by_flood_fill(grid: mn.OccupancyGrid, start, goal, c: float, n: int = 10) -> bool:
    """The reference: fine lattice points whose exact distance is >= c, 8-connected from start to goal."""
    lab, _ = label(exact_on_fine_lattice(grid, n) >= c, structure=np.ones((3, 3)))
    s = grid.resolution / n

    def at(z):
        return lab[int(round((z[1] - grid.origin[1]) / s)), int(round((z[0] - grid.origin[0]) / s))]

    return bool(at(start) > 0 and at(start) == at(goal))


def test_the_fine_reference_is_exact_against_brute_force():
    grid, *_ = narrow_room(3)
    E, n = exact_on_fine_lattice(grid), 10
    rng = np.random.default_rng(0)
    ii, jj = rng.integers(0, E.shape[0], 400), rng.integers(0, E.shape[1], 400)
    Z = np.column_stack(
        [grid.origin[0] + jj * grid.resolution / n, grid.origin[1] + ii * grid.resolution / n]
    )
    assert np.allclose(E[ii, jj], exact_to_cells(grid, Z), rtol=0, atol=1e-12 * grid.resolution)


@pytest.mark.parametrize("seed", range(30))
def test_every_certified_feasible_narrow_room_gets_a_path_that_keeps_the_clearance(seed):
    """Doors 1-8 % wider than twice the clearance: the grid's own distance falls short there by up to a
    cell diagonal, and a lattice node misses the door's middle line; both used to make the planner
    call these rooms infeasible (30 of 30 before, 0 after)."""
    grid, start, goal, c = narrow_room(seed)
    assert feasible_by_flood_fill(grid, start, goal, c)  # every room of the generator is feasible
    path = mn.plan_path(grid, start, goal, clearance=c)
    assert np.array_equal(path.points[0], start) and np.array_equal(path.points[-1], goal)
    _, pts = path.sample(1e-3)
    assert np.min(exact_to_cells(grid, pts)) >= c - 5e-4 - 1e-9  # exact, every mm (less half of it)
    assert grid.path_clearance(path).clearance > 0  # the controller accepts it


@pytest.mark.parametrize("seed", range(4))
def test_a_door_too_narrow_for_the_clearance_raises_and_gives_the_narrowest_passage(seed):
    grid, start, goal, c = narrow_room(seed, feasible=False)
    assert not feasible_by_flood_fill(grid, start, goal, c)
    with pytest.raises(
        InfeasibleError, match=r"found at this resolution .*the narrowest passage found is"
    ) as e:
        mn.plan_path(grid, start, goal, clearance=c)
    narrowest = float(re.search(r"narrowest passage found is ([0-9.e-]+)", str(e.value)).group(1))
    assert c / 1.2 - grid.resolution <= narrowest <= c / 1.2 + 1e-9  # the door's half width, or less


def test_the_grid_exact_distance_matches_brute_force_and_never_overstates():
    grid, *_ = narrow_room(5)
    lo, hi = grid.extent()
    Z = np.random.default_rng(1).uniform(lo - 0.2, hi + 0.2, size=(3000, 2))
    exact, ref = grid.exact_distance(Z), exact_to_cells(grid, Z)
    free = grid.distance(Z) >= 0
    assert np.allclose(exact[free], ref[free], rtol=0, atol=1e-12)
    assert np.all(exact <= np.where(free, ref, 0.0) + 1e-12)
    assert np.max(ref[free] - grid.distance(Z)[free]) > 0.5 * grid.resolution  # what it sharpens


@pytest.mark.parametrize("dim, equal", [(2, True), (2, False), (3, False)])
def test_the_circles_batch_distance_is_exact_on_large_batches(dim, equal):
    rng = np.random.default_rng(dim)
    circles = mn.Circles(
        rng.uniform(0, 5, (300, dim)), np.full(300, 0.345) if equal else rng.uniform(0.02, 0.6, 300)
    )
    Z = rng.uniform(-1, 6, (5000, dim))
    ref = np.min(np.linalg.norm(Z[:, None] - circles.centers[None], axis=2) - circles.radii[None], axis=1)
    assert np.allclose(circles.distance(Z), ref, rtol=0, atol=1e-12)


def test_a_barn_like_cylinder_field_plans_with_its_clearance_checked_exactly():
    """BARN's scale (issue 21, item 5): a 4.5 m x 4.5 m field of 0.075 m cylinders on a 0.15 m grid,
    grown by the robot's 0.27 m, 10 m from start to goal; the k-d tree answers the lattice's distances."""
    rng = np.random.default_rng(7)
    cells = np.argwhere(rng.random((30, 30)) < 0.12)
    centers = np.column_stack([-4.425 + 0.15 * cells[:, 0], 5.075 + 0.15 * cells[:, 1]])
    field = mn.Circles(centers, np.full(len(centers), 0.075)).inflate(0.27)
    path = mn.plan_path(field, [-2.25, 3.0], [-2.25, 13.0], clearance=0.05)
    assert independent_clearance(field, path) >= 0.05 - 1e-9
    assert field.path_clearance(path).clearance >= 0.05 - 1e-12  # exact, segment to centre


@pytest.mark.parametrize("dim", [2, 3])
def test_the_lattice_distance_is_the_distance_below_its_cap_and_a_bound_above(dim):
    rng = np.random.default_rng(dim)
    circles = mn.Circles(rng.uniform(0, 4, (60, dim)), rng.uniform(0.05, 0.5, 60))
    grid = mn.OccupancyGrid(rng.random((30, 30)) < 0.05, 0.15, (-0.5, -0.5))
    axes = [np.linspace(-1.0, 5.0, 41 + 6 * k) for k in range(dim)]
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    sets = [circles, circles.inflate(0.2)] + ([grid | circles, grid.inflate(0.1)] if dim == 2 else [])
    for obstacles in sets:
        cap = 0.4
        L = obstacles.lattice_distance(axes, cap).reshape(-1)
        ref = np.asarray(obstacles.distance(mesh))
        below = ref < cap
        assert np.allclose(L[below], ref[below], rtol=0, atol=1e-12)
        assert np.all(L[~below] >= cap - 1e-12) and np.all(L <= ref + 1e-12)


def test_start_and_goal_say_whether_they_lie_outside_the_map_in_unknown_cells_or_in_an_obstacle(tmp_path):
    grid = mn.OccupancyGrid.from_ros(worlds.write_office(tmp_path, width=10.0, height=8.0, resolution=0.1))
    w = small_office()
    assert grid.unknown is not None and grid.unknown[1, 1]  # the unknown band round the building
    wall = [0.55, 2.0]  # the building's outer wall (0.5-0.65 m), known and occupied
    for where, z in (
        ("outside the map", [-1.0, 2.0]),
        ("in unknown cells", [0.1, 2.0]),
        ("inside an obstacle", wall),
    ):
        assert grid.locate(z) == where
        with pytest.raises(InfeasibleError, match=rf"the start \[{z[0]}, {z[1]}\] lies {where}"):
            mn.plan_path(grid, z, w.goal)
        with pytest.raises(InfeasibleError, match=rf"the goal \[{z[0]}, {z[1]}\] lies {where}"):
            mn.plan_path(grid, w.start, z)
    assert grid.locate(w.start) is None
    with pytest.raises(InfeasibleError, match=r"the goal .* lies within 0.3 of an obstacle"):
        mn.plan_path(grid.inflate(0.3), w.start, [0.8, 2.0], clearance=0.05)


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
