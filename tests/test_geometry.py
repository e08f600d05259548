"""Paths (Def. 1, eq. 21) and circles (eqs. 22-23)."""

import math

import numpy as np
import pytest

import mininav as mn


def test_polyline_is_arc_length_normalized():
    pts = np.array([[0, 0], [1, 2], [3, 2], [3, -1]], float)
    path = mn.Path.polyline(pts)
    assert path.length == pytest.approx(math.sqrt(5) + 2 + 3)
    t = np.linspace(0, path.length, 20001)
    s = path(t)
    # An independent reference: linear interpolation of each coordinate in the cumulative length.
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    ref = np.column_stack([np.interp(t, cum, pts[:, 0]), np.interp(t, cum, pts[:, 1])])
    np.testing.assert_allclose(s, ref, rtol=0, atol=1e-12)
    # |s'| = 1 on every sampling interval that lies within one segment (a corner shortens the chord).
    within = np.searchsorted(cum, t[:-1], side="right") == np.searchsorted(cum, t[1:], side="left")
    assert within.sum() == len(t) - 1 - (len(pts) - 2)  # the 2 inner corners fall inside 2 intervals
    speed = np.linalg.norm(np.diff(s, axis=0), axis=1) / np.diff(t)
    np.testing.assert_allclose(speed[within], 1.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(path(path.breaks), pts, atol=1e-12)
    np.testing.assert_allclose(path(path.length + 5.0), [3, -1])
    np.testing.assert_allclose(path(-1.0), [0, 0])
    np.testing.assert_allclose(path(1.0), path(np.array([1.0]))[0])


def test_paper_path_is_eq_21():
    path = mn.Path.paper()
    assert path.length == pytest.approx(5 * math.sqrt(2))
    np.testing.assert_allclose(path.endpoint, [5, 1])
    r2 = math.sqrt(2)

    def s21(t):
        if t <= r2:
            return np.array([t, t]) / r2
        if t <= 2 * r2:
            return np.array([t, 2 * r2 - t]) / r2
        if t <= 3 * r2:
            return np.array([t, t - 2 * r2]) / r2
        if t <= 4 * r2:
            return np.array([t, 4 * r2 - t]) / r2
        if t <= 5 * r2:
            return np.array([t, t - 4 * r2]) / r2
        return np.array([5.0, 1.0])

    for t in np.linspace(0, 8, 161):
        np.testing.assert_allclose(path(float(t)), s21(t), atol=1e-12)


def test_repeated_points_are_dropped_and_degenerate_paths_refused():
    path = mn.Path.polyline([[0, 0], [0, 0], [1, 0], [1, 0], [1, 1]])
    assert len(path.points) == 3 and path.length == pytest.approx(2.0)
    with pytest.raises(mn.MininavError, match="at least 2 distinct"):
        mn.Path.polyline([[1, 1], [1, 1]])
    with pytest.raises(ValueError, match="finite"):
        mn.Path.polyline([[0, 0], [np.nan, 1]])


def test_signed_distance_matches_sampled_boundaries():
    obs = mn.scenarios.paper_obstacles()
    rng = np.random.default_rng(0)
    Z = rng.uniform([-1.5, -1], [6.5, 2.5], size=(150, 2))
    q = obs.boundary(1000)
    brute = np.min(np.linalg.norm(Z[:, None] - q[None], axis=2), axis=1)
    inside = np.any(np.linalg.norm(Z[:, None] - obs.centers[None], axis=2) < obs.radii, axis=1)
    d = obs.distance(Z)
    assert np.all((d < 0) == inside)
    gap = brute[~inside] - np.abs(d[~inside])  # samples are a subset of the boundary
    assert np.all(gap >= -1e-12) and np.all(gap <= np.pi * 0.3 / 1000)
    for z, dz in zip(Z[:20], d[:20], strict=True):
        assert obs.distance(z) == pytest.approx(dz, abs=1e-12)


def test_boundary_points_lie_on_the_circles():
    obs = mn.Circles([[0, 0], [2, 1]], [0.5, 0.25])
    q = obs.boundary(180).reshape(2, 180, 2)
    np.testing.assert_allclose(np.linalg.norm(q[0], axis=1), 0.5)
    np.testing.assert_allclose(np.linalg.norm(q[1] - [2, 1], axis=1), 0.25)


def test_paper_scene_clearances_from_NOTES():
    obs, path = mn.scenarios.paper_obstacles(), mn.Path.paper()
    clearance, arc, idx = obs.path_clearance(path)
    assert clearance == pytest.approx(0.300, abs=1e-3)
    assert obs.distance(np.array([-0.25, 0.25])) == pytest.approx(0.49, abs=0.01)
    # the straight line from x0 to s* hits the circle at (4, 1)
    line = np.linspace([-0.25, 0.25], [5, 1], 2001)
    hit = line[obs.distance(line) < 0]
    assert len(hit) and np.all(np.linalg.norm(hit - [4, 1], axis=1) < 0.3 + 1e-9)


def test_path_through_an_obstacle_is_an_error_naming_arc_length_and_circle():
    path = mn.Path.polyline([[0, 0], [4, 0]])
    obs = mn.Circles([[5, 5], [2, 0.1]], [0.3, 0.3])
    with pytest.raises(mn.MininavError, match=r"obstacle 1 .* arc length 2"):
        mn.PathFollowingController(mn.DoubleIntegrator(), path, obs, solver=None)
