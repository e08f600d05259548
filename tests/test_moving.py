"""Obstacles that move (issue 22, the geometry): MovingCircles, its tracks, its sets and its errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mininav as mn
from mininav.errors import InvalidArgumentError

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def _random_track(seed: int):
    """Random piecewise-linear tracks: T knots at random increasing times, k discs in the plane or space."""
    rng = np.random.default_rng(seed)
    T, k, p = int(rng.integers(2, 7)), int(rng.integers(1, 5)), int(rng.choice([2, 3]))
    times = np.cumsum(rng.uniform(0.05, 2.0, T)) - rng.uniform(0, 3)
    centers = rng.uniform(-10, 10, (T, k, p))
    radii = rng.uniform(0.1, 1.0, k)
    return times, centers, radii


def _circling(t):
    t = float(t)
    return np.array([[np.cos(t), np.sin(t)], [2.0 + 0.5 * t, -1.0]])


# ------------------------------------------------------------------- speed bound of from_samples
@settings(max_examples=60, deadline=None, derandomize=True)
@given(seed=seeds)
def test_from_samples_bound_is_the_true_max_speed(seed):
    times, centers, radii = _random_track(seed)
    people = mn.MovingCircles.from_samples(times, centers, radii)
    vbar = people.max_speed
    # dense samples between (and beyond) the knots: no disc moves faster than its bound between
    # any two sample times (differences of positions, with a rounding allowance at their scale)
    ts = np.sort(np.concatenate([np.linspace(times[0] - 1, times[-1] + 1, 400), times]))
    C = np.stack([people.centers_at(t) for t in ts])  # (S, k, p)
    scale = 1e-12 * (1.0 + np.max(np.abs(centers)))
    for step in (1, 7, 50):
        disp = np.linalg.norm(C[step:] - C[:-step], axis=2)  # (S - step, k)
        assert np.all(disp <= vbar[None] * (ts[step:] - ts[:-step])[:, None] + scale)
    for i, j in ((0, len(ts) - 1), (3, 200)):
        assert np.all(np.linalg.norm(C[j] - C[i], axis=1) <= vbar * (ts[j] - ts[i]) + scale)
    # the bound is attained: some segment's measured speed equals it
    seg = np.stack([people.measured_speeds(a, b) for a, b in zip(times[:-1], times[1:], strict=True)])
    np.testing.assert_allclose(np.max(seg, axis=0), vbar, rtol=1e-12)
    assert np.all(seg <= vbar[None])


def test_from_samples_interpolates_and_holds():
    times = np.array([0.0, 1.0, 3.0])
    centers = np.array([[[0.0, 0.0]], [[1.0, 0.0]], [[1.0, 4.0]]])
    people = mn.MovingCircles.from_samples(times, centers, 0.3)
    np.testing.assert_allclose(people.centers_at(0.5), [[0.5, 0.0]])
    np.testing.assert_allclose(people.centers_at(2.0), [[1.0, 2.0]])
    np.testing.assert_allclose(people.centers_at(-5.0), [[0.0, 0.0]])
    np.testing.assert_allclose(people.centers_at(99.0), [[1.0, 4.0]])
    np.testing.assert_allclose(people.max_speed, [2.0], rtol=1e-14)
    assert people.max_speed[0] >= 2.0
    one = mn.MovingCircles.from_samples([2.0], centers[:1], 0.3)
    np.testing.assert_array_equal(one.max_speed, [0.0])
    np.testing.assert_allclose(one.centers_at(7.0), [[0.0, 0.0]])


# ------------------------------------------------------------------------------------ swept
@settings(max_examples=60, deadline=None, derandomize=True)
@given(seed=seeds)
def test_swept_holds_every_disc_over_the_horizon(seed):
    times, centers, radii = _random_track(seed)
    people = mn.MovingCircles.from_samples(times, centers, radii)
    rng = np.random.default_rng(seed + 1)
    for _ in range(5):
        t = float(rng.uniform(times[0] - 1, times[-1] + 1))
        h = float(rng.uniform(0.0, 2.0))
        S = people.swept(t, h)
        assert isinstance(S, mn.Circles) and not S.moving
        np.testing.assert_array_equal(S.centers, people.centers_at(t))
        for tp in rng.uniform(t, t + h, 20):
            # the disc at t' lies inside the swept disc: |c(t') - c(t)| + r <= r + v h
            gap = np.linalg.norm(people.centers_at(tp) - S.centers, axis=1) + people.radii
            assert np.all(gap <= S.radii + 1e-12 * (1.0 + np.max(np.abs(centers))))


def test_swept_of_a_callable_grows_by_speed_times_horizon():
    people = mn.MovingCircles(_circling, [0.3, 0.5], [1.0, 0.5])
    S = people.swept(2.0, 0.4)
    np.testing.assert_allclose(S.radii, [0.3 + 0.4, 0.5 + 0.2])
    np.testing.assert_allclose(S.centers, _circling(2.0))
    for tp in np.linspace(2.0, 2.4, 9):
        gap = np.linalg.norm(_circling(tp) - S.centers, axis=1) + people.radii
        assert np.all(gap <= S.radii + 1e-12)
    np.testing.assert_array_equal(people.swept(2.0, 0.0).radii, people.radii)


# ---------------------------------------------------------------------------------- at(t)
@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=seeds, k=st.integers(1, 40))
def test_at_distance_equals_circles_distance(seed, k):
    rng = np.random.default_rng(seed)
    times = np.array([0.0, 1.0, 2.5])
    centers = rng.uniform(-5, 5, (3, k, 2))
    people = mn.MovingCircles.from_samples(times, centers, rng.uniform(0.1, 0.6, k))
    t = float(rng.uniform(-0.5, 3.0))
    ref = mn.Circles(people.centers_at(t), people.radii)
    snap = people.at(t)
    Z = rng.uniform(-7, 7, (50, 2))
    np.testing.assert_allclose(snap.distance(Z), ref.distance(Z), rtol=0, atol=1e-12)
    for z in Z[:10]:
        assert abs(snap.distance(z) - ref.distance(z)) <= 1e-12
    assert snap.path_clearance(mn.Path([[-6.0, -6.0], [6.0, 6.0]])).clearance == pytest.approx(
        ref.path_clearance(mn.Path([[-6.0, -6.0], [6.0, 6.0]])).clearance, abs=1e-12
    )


def test_fixed_discs_stand_still():
    c = np.array([[1.0, 2.0], [3.0, -1.0], [0.0, 0.0]])
    people = mn.MovingCircles(c, 0.3, 0.0)
    assert people.moving and len(people) == 3 and people.dim == 2
    np.testing.assert_array_equal(people.centers_at(5.0), c)
    np.testing.assert_array_equal(people.at(5.0).radii, [0.3] * 3)
    np.testing.assert_array_equal(people.swept(5.0, 10.0).radii, [0.3] * 3)
    np.testing.assert_allclose(people.extent()[0], [-0.3, -1.3])
    np.testing.assert_allclose(people.extent()[1], [3.3, 2.3])
    c[0, 0] = 99.0  # the caller's array is copied
    assert people.centers_at(0.0)[0, 0] == 1.0


def test_read_only_attributes_and_messages():
    people = mn.MovingCircles(_circling, 0.3, [1.0, 0.25])
    for arr in (people.radii, people.max_speed):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 5.0
    assert people.describe(1) == "moving circle 1 (radius 0.3, at most 0.25 m/s)"
    assert "MovingCircles(n=2" in repr(people)
    np.testing.assert_allclose(
        people.measured_speeds(0.0, 0.5), np.linalg.norm(_circling(0.5) - _circling(0.0), axis=1) / 0.5
    )


def test_inflate_grows_the_radii_and_keeps_moving():
    people = mn.MovingCircles(_circling, [0.3, 0.5], 1.0)
    big = people.inflate(0.2)
    assert isinstance(big, mn.MovingCircles) and big.moving
    np.testing.assert_allclose(big.radii, [0.5, 0.7])
    np.testing.assert_array_equal(big.max_speed, people.max_speed)
    np.testing.assert_array_equal(people.radii, [0.3, 0.5])
    np.testing.assert_allclose(big.at(1.0).centers, people.at(1.0).centers)


# --------------------------------------------------------------------------- union with static
def test_union_with_static_circles():
    static = mn.Circles([[5.0, 5.0], [-4.0, 0.0]], [1.0, 0.5])
    people = mn.MovingCircles(_circling, 0.3, [1.0, 0.5])
    for u in (static | people, people | static):
        assert isinstance(u, mn.Union) and u.moving and len(u) == 4
        Z = np.random.default_rng(0).uniform(-6, 6, (40, 2))
        for t, h in ((0.0, 0.0), (1.3, 0.0), (1.3, 0.5)):
            S = u.swept(t, h) if h else u.at(t)
            assert not S.moving
            want = np.minimum(static.distance(Z), people.swept(t, h).distance(Z))
            np.testing.assert_allclose(S.distance(Z), want, atol=1e-12, rtol=0)
            assert S.distance(Z[0]) == pytest.approx(float(want[0]), abs=1e-12)
        assert static in u.at(2.0).parts  # the static part as it is
        with pytest.raises(InvalidArgumentError, match="no distance without a time"):
            u.distance(np.zeros(2))
        grown = u.inflate(0.1)
        assert grown.moving
        np.testing.assert_allclose(grown.at(1.0).distance(Z), u.at(1.0).distance(Z) - 0.1, atol=1e-12, rtol=0)
    assert (static | people).describe(3).startswith("moving circle 1")
    assert (people | static).describe(1).startswith("moving circle 1")
    # a static union is unchanged: its own answer at every time
    su = static | mn.Circles([[0.0, 0.0]], [1.0])
    assert not su.moving and su.at(3.0) is su and su.swept(3.0, 1.0) is su
    assert static.at(1.0) is static and static.swept(1.0, 2.0) is static


def test_inflated_moving_base_keeps_moving():
    people = mn.MovingCircles(_circling, 0.3, 1.0)
    wrapped = mn.Inflated(people, 0.2)
    assert wrapped.moving
    np.testing.assert_allclose(wrapped.at(0.5).radii, [0.5, 0.5])
    np.testing.assert_allclose(wrapped.swept(0.5, 1.0).radii, [1.5, 1.5])


# ---------------------------------------------------------------------------- no static answers
@pytest.mark.parametrize(
    "call",
    [
        lambda m: m.distance(np.zeros(2)),
        lambda m: m.path_clearance(mn.Path([[0.0, 0.0], [1.0, 1.0]])),
        lambda m: m.boundary_samples(36),
        lambda m: m.quadratic_minimum(np.eye(2)),
        lambda m: m.exact_distance(np.zeros((1, 2))),
        lambda m: m.lattice_distance([np.arange(3.0), np.arange(3.0)], 1.0),
        lambda m: m.locate(np.zeros(2)),
        lambda m: m.extent(),
    ],
)
def test_queries_without_a_time_raise(call):
    people = mn.MovingCircles(_circling, 0.3, 1.0)
    with pytest.raises(InvalidArgumentError, match=r"without a time.*\.at\(t\)"):
        call(people)
    with pytest.raises(InvalidArgumentError, match="without a time"):
        call(people | mn.Circles([[5.0, 5.0]], [1.0]))


def test_extent_of_sampled_tracks_covers_the_track():
    times, centers, radii = _random_track(3)
    people = mn.MovingCircles.from_samples(times, centers, radii)
    lo, hi = people.extent()
    for t in np.linspace(times[0] - 1, times[-1] + 1, 101):
        S = people.at(t)
        assert np.all(S.centers - S.radii[:, None] >= lo - 1e-12)
        assert np.all(S.centers + S.radii[:, None] <= hi + 1e-12)


# -------------------------------------------------------------------------------- validation
def _wrong_shape(t):
    return np.zeros((3, 2)) if t > 1 else np.zeros((2, 2))


def _goes_nan(t):
    return np.array([[np.nan if t > 1 else 0.0, 0.0]])


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((lambda t: np.zeros(3), 0.3, 1.0), r"centers\(t\) must return an array \(k, p\)"),
        ((lambda t: np.full((2, 2), np.inf), 0.3, 1.0), r"centers\(t\) must be finite.*t = 0"),
        ((lambda t: 1 / 0, 0.3, 1.0), r"centers\(t\) raised ZeroDivisionError at t = 0"),
        ((lambda t: "abc", 0.3, 1.0), r"centers\(t\) at t = 0.0 must be a numeric"),
        ((np.zeros(3), 0.3, 1.0), r"centers must be a callable t -> array \(k, p\) or an array"),
        (([[0.0, np.nan]], 0.3, 1.0), "centers must be finite"),
        ((np.zeros((2, 2)), [0.3, 0.3, 0.3], 1.0), r"radii must be a number or have one entry per disc"),
        ((np.zeros((2, 2)), [0.3, 0.0], 1.0), r"radii must be finite and > 0, got radii\[1\] = 0.0"),
        ((np.zeros((2, 2)), -1.0, 1.0), r"radii must be finite and > 0, got radii\[0\]"),
        ((np.zeros((2, 2)), "x", 1.0), "radii must be a numeric"),
        ((np.zeros((2, 2)), 0.3, -1.0), r"max_speed must be finite and >= 0.*max_speed\[0\] = -1.0"),
        ((np.zeros((2, 2)), 0.3, [1.0, np.inf]), r"max_speed must be finite and >= 0.*max_speed\[1\]"),
        ((np.zeros((2, 2)), 0.3, [1.0, 1.0, 1.0]), "max_speed must be a number or have one entry"),
    ],
)
def test_constructor_errors_name_the_argument(args, match):
    with pytest.raises(InvalidArgumentError, match=match):
        mn.MovingCircles(*args)


def test_centers_checked_at_every_call_naming_the_time():
    people = mn.MovingCircles(_wrong_shape, 0.3, 1.0)
    np.testing.assert_array_equal(people.at(0.5).centers, np.zeros((2, 2)))
    with pytest.raises(
        InvalidArgumentError, match=r"must return shape \(2, 2\).*got shape \(3, 2\) at t = 1.5"
    ):
        people.at(1.5)
    nan = mn.MovingCircles(_goes_nan, 0.3, 1.0)
    with pytest.raises(InvalidArgumentError, match=r"finite.*at t = 2.0"):
        nan.swept(2.0, 0.1)
    with pytest.raises(InvalidArgumentError, match="t must be finite"):
        nan.centers_at(float("nan"))


def test_time_arguments_checked():
    people = mn.MovingCircles(_circling, 0.3, 1.0)
    with pytest.raises(InvalidArgumentError, match="horizon must be a finite number >= 0"):
        people.swept(0.0, -0.1)
    with pytest.raises(InvalidArgumentError, match="horizon must be a finite number >= 0"):
        people.swept(0.0, float("inf"))
    with pytest.raises(InvalidArgumentError, match="t must be a real number"):
        people.at("soon")
    with pytest.raises(InvalidArgumentError, match="t1 must be later than t0"):
        people.measured_speeds(1.0, 1.0)
    with pytest.raises(InvalidArgumentError, match="horizon must be a finite number >= 0"):
        mn.Circles([[0.0, 0.0]], [1.0]).swept(0.0, -1.0)
    with pytest.raises(InvalidArgumentError, match="radius must be a finite number >= 0"):
        people.inflate(-0.1)


@pytest.mark.parametrize(
    ("times", "centers", "match"),
    [
        ([0.0, 1.0, 1.0], np.zeros((3, 1, 2)), r"times must be strictly increasing, got times\[1\]"),
        ([0.0, np.inf], np.zeros((2, 1, 2)), "times must be finite"),
        ([[0.0, 1.0]], np.zeros((2, 1, 2)), "times must be a 1-D array"),
        ([], np.zeros((0, 1, 2)), "times must be a 1-D array of at least one time"),
        ([0.0, 1.0], np.zeros((3, 1, 2)), r"centers must have shape \(T, k, p\) with T = len\(times\) = 2"),
        ([0.0, 1.0], np.zeros((2, 2)), r"centers must have shape \(T, k, p\)"),
        ([0.0, 1.0], np.full((2, 1, 2), np.nan), "centers must be finite"),
    ],
)
def test_from_samples_errors_name_the_argument(times, centers, match):
    with pytest.raises(InvalidArgumentError, match=match):
        mn.MovingCircles.from_samples(times, centers, 0.3)


def test_from_samples_radii_checked():
    with pytest.raises(InvalidArgumentError, match=r"radii must be finite and > 0"):
        mn.MovingCircles.from_samples([0.0, 1.0], np.zeros((2, 2, 2)), [0.3, 0.0])


def test_draw_at_a_time():
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    people = mn.MovingCircles(_circling, 0.3, 1.0)
    people.draw(ax, 1.0, label="people")
    (mn.Circles([[5.0, 5.0]], [1.0]) | people).draw(ax)
    assert len(ax.patches) == 5
    np.testing.assert_allclose(ax.patches[0].center, _circling(1.0)[0])
    plt.close(fig)


@pytest.mark.parametrize("p", [2, 3])
def test_no_discs_keep_their_dimension(p):
    for nobody in (
        mn.MovingCircles(lambda t: np.zeros((0, p)), 0.3, 1.0),
        mn.MovingCircles(np.zeros((0, p)), 0.3, 0.0),
        mn.MovingCircles.from_samples([0.0, 1.0], np.zeros((2, 0, p)), 0.3),
    ):
        assert len(nobody) == 0 and nobody.dim == p
        for S in (nobody.at(1.0), nobody.swept(1.0, 0.5)):
            assert S.dim == p and len(S) == 0
        u = nobody | mn.Circles(np.ones((1, p)), [1.0])
        assert u.at(1.0).distance(np.zeros(p)) == pytest.approx(np.sqrt(p) - 1.0)
        assert nobody.extent() is None
