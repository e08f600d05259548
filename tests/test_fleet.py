"""Robots among robots: half-planes, buffered cells, and fleet runs that never touch (issue 22, item 3)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import mininav as mn
from mininav.geometry.fleet import RobotCell

_coord = st.floats(-5.0, 5.0, allow_nan=False)


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.FallbackWarning)
        return fn(*args, **kwargs)


# ----------------------------------------------------------------- half-planes
@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    arrays(float, (4, 2), elements=st.floats(-1.0, 1.0)),
    arrays(float, (4,), elements=_coord),
    arrays(float, (30, 2), elements=_coord),
)
def test_the_distance_to_half_planes_is_the_distance_to_their_union(normals, offsets, Z):
    norms = np.linalg.norm(normals, axis=1)
    assume(np.all(norms > 0.1))
    H = mn.HalfPlanes(normals, offsets)
    d = H.distance(Z)
    # brute force: the nearest point of each half-space {n.q >= c} is the projection on its boundary
    n = normals / norms[:, None]
    c = offsets / norms
    depth = Z @ n.T - c  # >= 0 inside half-space i
    outside = np.all(depth < 0, axis=1)
    assert np.allclose(d[outside], np.min(-depth[outside], axis=1), atol=1e-12)
    assert np.all(d[~outside] <= 0.0)
    # outside the union the value is the true distance: the projection on the nearest boundary is in the set
    for z, di in zip(Z[outside], d[outside], strict=True):
        i = int(np.argmin(-(n @ z - c)))
        q = z + di * n[i]
        assert H.distance(q) == pytest.approx(0.0, abs=1e-9)
        assert np.linalg.norm(q - z) == pytest.approx(di, abs=1e-12)


def test_the_quadratic_minimum_of_a_half_plane_is_attained_on_its_boundary():
    H = mn.HalfPlanes([[1.0, 0.0], [0.0, 2.0]], [2.0, 6.0])  # x >= 2 or y >= 3
    S = np.array([[2.0, 0.3], [0.3, 1.0]])
    f = H.quadratic_minimum(S)
    ze = np.array([0.5, -0.5])
    # brute force over the two boundary lines
    s = np.linspace(-40.0, 40.0, 400001)
    best = np.inf
    for q in (np.c_[np.full_like(s, 2.0), s], np.c_[s, np.full_like(s, 3.0)]):
        e = q - ze
        best = min(best, float(np.min(np.einsum("ki,ij,kj->k", e, S, e))))
    assert f(ze) == pytest.approx(best, rel=1e-6)
    assert f(np.array([2.5, 0.0])) == 0.0  # inside


def test_the_path_clearance_of_half_planes_is_exact_at_a_vertex():
    H = mn.HalfPlanes([[0.0, 1.0]], [1.0])  # y >= 1
    path = mn.Path(np.array([[0.0, 0.0], [2.0, 0.5], [4.0, -1.0]]))
    pc = H.path_clearance(path)
    assert pc.clearance == pytest.approx(0.5)
    assert pc.arc_length == pytest.approx(path.breaks[1])
    _, pts = path.sample(0.001)
    assert pc.clearance <= float(np.min(H.distance(pts))) + 1e-12


@pytest.mark.parametrize(
    "normals, offsets, match",
    [([[0.0, 0.0]], [1.0], "normals\\[0\\] is zero"), ([[1.0, 0.0]], [1.0, 2.0], "offsets"),
     ([[np.nan, 1.0]], [0.0], "finite"), ([1.0, 0.0], [0.0], "normals")],
)  # fmt: skip
def test_bad_half_planes_are_refused_by_name(normals, offsets, match):
    with pytest.raises(mn.InvalidArgumentError, match=match):
        mn.HalfPlanes(normals, offsets)


# ------------------------------------------------------------------ the cells
@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    arrays(float, (5, 2), elements=st.floats(-3.0, 3.0)),
    arrays(float, (5,), elements=st.floats(0.05, 0.4)),
    st.integers(0, 2**32 - 1),
)
def test_points_in_two_cells_keep_the_discs_apart(P, radii, seed):
    """The reciprocal share: wherever robot i's centre is in its cell and robot j's in its own, the
    discs do not touch (the promise of Concepts, "Robots among robots")."""
    gaps = np.linalg.norm(P[:, None] - P[None], axis=2) - radii[:, None] - radii[None]
    np.fill_diagonal(gaps, np.inf)
    assume(np.min(gaps) > 1e-3)
    fleet = mn.Fleet(P, radii)
    cells = [fleet.outside_cell(i, 0.0) for i in range(5)]
    for i in range(5):
        assert cells[i].distance(P[i]) > 0.0  # each robot starts in its own cell
    rng = np.random.default_rng(seed)
    samples = []
    for i in range(5):  # random points of each cell, near its robot
        Q = P[i] + rng.uniform(-2.0, 2.0, (400, 2))
        samples.append(Q[cells[i].distance(Q) > 0.0])
    for i in range(5):
        for j in range(i + 1, 5):
            if len(samples[i]) and len(samples[j]):
                D = np.linalg.norm(samples[i][:, None] - samples[j][None], axis=2)
                assert np.min(D) >= radii[i] + radii[j] - 1e-9


def test_the_fleet_refuses_what_would_give_a_wrong_cell():
    with pytest.raises(mn.InvalidArgumentError, match="robots 0 and 1 overlap"):
        mn.Fleet([[0.0, 0.0], [0.3, 0.0]], 0.2)
    with pytest.raises(mn.InvalidArgumentError, match="radii"):
        mn.Fleet([[0.0, 0.0], [3.0, 0.0]], [0.2, -1.0])
    for bad in (True, "0.2"):  # refused, not read as 1.0 or parsed
        with pytest.raises(mn.InvalidArgumentError, match="radii"):
            mn.Fleet([[0.0, 0.0], [3.0, 0.0]], bad)
    with pytest.raises(mn.InvalidArgumentError, match="max_speed"):
        mn.MovingCircles([[0.0, 0.0]], 0.3, max_speed=True)
    fleet = mn.Fleet([[0.0, 0.0], [3.0, 0.0]], 0.2)
    with pytest.raises(mn.InvalidArgumentError, match="shape"):
        fleet.observe(0.1, [[0.0, 0.0]])
    fleet.observe(0.5, [[0.0, 0.0], [2.0, 0.0]])
    with pytest.raises(mn.InvalidArgumentError, match="must not go back"):
        fleet.observe(0.2, [[0.0, 0.0], [2.0, 0.0]])
    with pytest.raises(mn.InvalidArgumentError, match="call fleet.observe"):
        fleet.outside_cell(0, 0.6)  # a sample the fleet has not seen: never last sample's cell
    cell = fleet.cell(0)
    assert isinstance(cell, RobotCell) and cell.moving
    with pytest.raises(mn.InvalidArgumentError, match="without a time"):
        cell.distance(np.zeros(2))
    with pytest.raises(mn.InvalidArgumentError, match="inflate the static obstacles only"):
        (mn.Circles([[5.0, 5.0]], [0.3]) | cell).inflate(0.1)
    with pytest.raises(mn.InvalidArgumentError, match="robot index"):
        fleet.cell(2)
    # the cell at the sample: robot 0 may go up to half the gap towards robot 1 (gap 1.6 m)
    assert cell.swept(0.5, 0.1).distance(np.zeros(2)) == pytest.approx(0.8)
    assert "robot 1" in cell.describe(0)


# ------------------------------------------------------------------ fleet runs
def _head_on(fleet_aware: bool, nominal_at=None):
    """Two unicycles on one line, each to the other's start, straight at each other."""
    system = mn.Unicycle()
    bounds = ([-2.0, -4.0], [2.0, 4.0])
    starts = np.array([[0.0, 0.0], [4.0, 0.0]])
    fleet = mn.Fleet(starts, 0.2)
    ctrls = []
    for i in range(2):
        path = mn.Path(np.array([starts[i], starts[1 - i]]))
        obstacles = fleet.cell(i) if fleet_aware else mn.Circles(np.zeros((0, 2)), np.zeros(0))
        nominal = None if nominal_at is None else nominal_at(i)
        ctrls.append(
            mn.PathFollowingController(system, path, obstacles, c=100.0, solver="closed-form", bounds=bounds,
                                       dt=0.1, nominal=nominal)
        )  # fmt: skip
    X0 = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, np.pi]])
    return ctrls, X0, fleet


def test_two_robots_head_on_never_touch_and_blind_ones_collide():
    ctrls, X0, fleet = _head_on(True)
    bt = _quiet(mn.simulate_batch, ctrls, X0, 10.0, 0.1, fleet=fleet)
    assert bt.summary.min_clearance.min() > 0.0
    assert not bt.broken
    # the gap between the two discs, from the recorded outputs, on every sample
    gap = np.linalg.norm(bt.z[0] - bt.z[1], axis=1) - 0.4
    assert np.all(gap > 0.0)
    # the negative control: the same robots, blind to each other, drive through each other
    blind, X0, _ = _head_on(False)
    gaps = []
    for c, x0 in zip(blind, X0, strict=True):
        gaps.append(mn.simulate(c, x0, 10.0, dt=0.1).z)
    n = min(len(gaps[0]), len(gaps[1]))
    assert np.min(np.linalg.norm(gaps[0][:n] - gaps[1][:n], axis=1)) < 0.4


def test_robots_whose_nominals_chase_each_other_still_never_touch():
    """Whatever the nominal: each wants to drive into the other at full speed; the cells forbid it."""

    def chaser(i):
        def nu(t, x):
            return np.array([2.0, 4.0 * (-1.0) ** i])  # full speed, turning

        return nu

    ctrls, X0, fleet = _head_on(True, chaser)
    bt = _quiet(mn.simulate_batch, ctrls, X0, 8.0, 0.1, fleet=fleet, sample_dt=0.005)
    assert bt.summary.min_clearance.min() > 0.0
    assert np.all(bt.summary.success)
    assert np.max(np.abs(bt.u[:, :, 0])) > 1.0  # the nominal was followed where it was safe: the robots moved


def test_a_swap_of_eight_robots_arrives_without_a_contact():
    scene = mn.scenarios.swap(8, seed=0)
    bt = _quiet(scene.run)
    s = bt.summary
    assert s.min_clearance.min() > 0.0  # no contact, static or robot, on the 0.01 s grid
    assert np.all(s.success) and not bt.broken
    assert np.all(np.isfinite(s.time_to_goal))  # every robot within 0.1 m of its goal, and stayed
    assert np.all(s.final_error < 0.1)
    # each robot's path is at least the straight line; the makespan at least its time at 2 m/s
    assert np.nanmax(s.time_to_goal) >= 2 * scene.radius / 2.0
    assert np.all(np.diff(bt.tau, axis=1) >= -1e-12)


def test_a_fleet_run_refuses_controllers_that_do_not_see_their_cells():
    ctrls, X0, fleet = _head_on(True)
    with pytest.raises(mn.InvalidArgumentError, match="controller 1 does not see robot 1's cell"):
        mn.simulate_batch([ctrls[0], ctrls[0].replace()], X0, 1.0, 0.1, fleet=fleet)
    with pytest.raises(mn.InvalidArgumentError, match="drives more than one robot"):
        mn.simulate_batch([ctrls[0], ctrls[0]], X0, 1.0, 0.1, fleet=fleet)
    with pytest.raises(mn.InvalidArgumentError, match="one controller per robot"):
        mn.simulate_batch(ctrls[:1], X0[:1], 1.0, 0.1, fleet=fleet)
    with pytest.raises(mn.InvalidArgumentError, match="no nominal"):
        mn.simulate_batch(ctrls, X0, 1.0, 0.1, fleet=fleet, nominal=lambda t, X: np.zeros((2, 2)))
    with pytest.raises(mn.InvalidArgumentError, match="sequence of controllers"):
        mn.simulate_batch(ctrls[0], X0, 1.0, 0.1, fleet=fleet)
    with pytest.raises(mn.InvalidArgumentError, match="overlap"):
        mn.simulate_batch(ctrls, np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]), 1.0, 0.1, fleet=fleet)


def test_the_judged_clearance_names_the_nearest_body_static_or_robot():
    from mininav.sim.fleet import _clearance

    fleet = mn.Fleet([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]], 0.2)
    pillar = mn.Circles([[5.0, 0.7]], [0.3])
    Z = np.array([[[0.0, 0.0], [0.5, 0.0], [5.0, 0.0]]])  # robots 0 and 1 overlap; robot 2 near the pillar
    clear, who = _clearance(fleet, [None, None, pillar], Z)
    assert clear[0].tolist() == pytest.approx([0.5 - 0.4, 0.5 - 0.4, 0.7 - 0.3])
    assert who[0].tolist() == [1, 0, -1]
    Z[0, 1] = [0.3, 0.0]  # now a contact: negative clearance, with robot 0
    clear, who = _clearance(fleet, [None, None, pillar], Z)
    assert clear[0, 1] == pytest.approx(-0.1) and who[0, 1] == 0


def test_a_fleet_keeps_clear_of_a_static_pillar_between_the_robots():
    system, box = mn.Unicycle(), ([-2.0, -4.0], [2.0, 4.0])
    starts = np.array([[0.0, 0.0], [4.0, 0.1]])
    fleet = mn.Fleet(starts, 0.2)
    pillar = mn.Circles([[2.0, 0.05]], [0.25]).inflate(0.2)
    via = ([2.0, -0.9], [2.0, 1.0])
    ctrls = []
    for i in range(2):
        path = mn.Path.polyline([starts[i], via[i], starts[1 - i]])
        nominal = mn.PathNominal(system, path, lookahead=0.6, bounds=box)
        ctrls.append(
            mn.PathFollowingController(system, path, pillar | fleet.cell(i), solver="closed-form",
                                       nominal=nominal, bounds=box, dt=0.1)
        )  # fmt: skip
    X0 = np.array([[0.0, 0.0, 0.0], [4.0, 0.1, np.pi]])
    bt = _quiet(mn.simulate_batch, ctrls, X0, 15.0, 0.1, fleet=fleet)
    assert bt.summary.min_clearance.min() > 0.0  # the pillar (inflated) and the other disc
    assert float(np.min(pillar.distance(bt.z.reshape(-1, 2)))) > 0.0
    assert np.all(bt.summary.final_error < 0.1)


def test_a_fleet_and_its_controllers_run_twice_alike():
    ctrls, X0, fleet = _head_on(True)
    a = _quiet(mn.simulate_batch, ctrls, X0, 3.0, 0.1, fleet=fleet)
    b = _quiet(mn.simulate_batch, ctrls, X0, 3.0, 0.1, fleet=fleet)  # the fleet starts again at t = 0
    assert np.array_equal(a.x, b.x) and np.array_equal(a.tau, b.tau)
    assert fleet.t == pytest.approx(3.0)


def test_gaps_over_leading_axes_are_the_gaps_at_each_time():
    fleet = mn.Fleet([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]], [0.2, 0.3, 0.1])
    np.testing.assert_allclose(fleet.gaps()[0, 1:], [1.0 - 0.5, 3.0 - 0.3])
    Z = np.random.default_rng(0).normal(scale=3.0, size=(4, 3, 2))
    G = fleet.gaps(Z)
    assert G.shape == (4, 3, 3)
    for t in range(4):
        np.testing.assert_array_equal(G[t], fleet.gaps(Z[t]))
        assert np.all(np.isinf(np.diag(G[t])))


def test_arrival_is_the_start_of_the_last_stay_in_the_ball():
    from mininav.sim.batch_results import arrival_times

    t = np.arange(6) * 0.5
    err = np.array([
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # inside throughout: t[0]
        [1.0, 0.05, 1.0, 0.1, 0.0, 0.0],  # in, out, in again at t[3] (the ball is closed)
        [1.0, 0.0, 0.0, 0.0, 0.0, 1.0],  # out at the end: not arrived
    ])  # fmt: skip
    np.testing.assert_array_equal(arrival_times(t, err, 0.1), [0.0, 1.5, np.nan])


def test_each_half_plane_of_a_cell_names_the_neighbour_it_faces():
    fleet = mn.Fleet([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]], 0.2)
    cell = fleet.outside_cell(1, 0.0)
    assert isinstance(cell, mn.HalfPlanes) and len(cell) == 2
    assert [cell.describe(k) for k in range(2)] == [
        "the half of the gap to robot 0 that is robot 0's",
        "the half of the gap to robot 2 that is robot 2's",
    ]
    # half-plane 0 faces robot 0 (to the left of robot 1), half-plane 1 faces robot 2
    np.testing.assert_allclose(cell.normals, [[-1.0, 0.0], [1.0, 0.0]])
    assert fleet.outside_cell(1, 0.0) is cell  # built once a sample
