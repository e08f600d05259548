"""The hot path's scalar shortcuts give the numbers of the array expressions they replace, bit for bit.

Each shortcut (Python floats on the planar case, inline checks) is held to
the plain numpy expression on many random inputs, signs of zero and
non-finite entries included, and the slow path it defers to is exercised.
"""

from __future__ import annotations

import numpy as np
import pytest

from mininav.scenarios import pd_to_goal


def _identical(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return (
        a.dtype == b.dtype
        and a.shape == b.shape
        and np.array_equal(a, b, equal_nan=True)
        and np.array_equal(np.signbit(a), np.signbit(b))
    )


@pytest.mark.parametrize("kp, kd", [(4.0, 4.0), (3, 2), (np.float64(1.7), 0.3)])
def test_planar_pd_to_goal_equals_its_array_expression(kp, kd):
    rng = np.random.default_rng(1)
    goal = np.array([5.0, 1.0])
    nu = pd_to_goal(goal, kp, kd)
    states = [rng.standard_normal(4) * 10 ** rng.uniform(-8, 3) for _ in range(3000)]
    states += [np.array([5.0, 1.0, 0.0, -0.0]), np.array([np.nan, 1.0, np.inf, -np.inf])]
    for x in states:
        assert _identical(nu(0.0, x), -kp * (x[:2] - goal) - kd * x[2:])


def test_pd_to_goal_takes_other_inputs_through_the_array_expression():
    goal = np.array([5.0, 1.0])
    nu = pd_to_goal(goal)
    for x in ([1.0, 2.0, 3.0, 4.0], np.arange(4), np.arange(4, dtype=np.float32)):
        xa = np.asarray(x)
        assert _identical(nu(0.0, xa), -4.0 * (xa[:2] - goal) - 4.0 * xa[2:])
    assert _identical(pd_to_goal([1.0, 2.0, 3.0])(0.0, np.ones(6)), -4.0 * (np.ones(3) - [1, 2, 3]) - 4.0)
    gains = np.array([1.0, 2.0])  # per-axis gains: the array expression
    assert _identical(pd_to_goal(goal, gains, 1.0)(0.0, np.ones(4)), -gains * (1.0 - goal) - 1.0)


@pytest.mark.parametrize("solver", ["closed-form", "osqp"])
def test_the_filters_unrolled_planar_sums_equal_the_generic_ones(solver, double_integrator):
    import mininav as mn

    rng = np.random.default_rng(5)
    unrolled = mn.MinimallyInvasiveFilter(double_integrator, solver=solver)
    generic = mn.MinimallyInvasiveFilter(double_integrator, solver=solver)
    assert unrolled._two
    generic._two = False  # the sum(map(mul, ...)) path of any m
    cert = double_integrator.default_certificate()
    statuses = set()
    for k in range(400):
        x, ze = rng.uniform(-3, 3, 4), rng.uniform(-3, 3, 2)
        nu = 10.0 * rng.standard_normal(2) if k % 7 else np.array([0.0, -0.0])
        V, grad, u_ze = cert.evaluate(x, ze)
        relax = 0.0 if k % 3 else 0.1
        a = unrolled.filter_prepared(x, nu, V, grad, u_ze, relax)
        b = generic.filter_prepared(x, nu, V, grad, u_ze, relax)
        assert _identical(a.u, b.u)
        assert a[1:6] == b[1:6] and a[7:] == b[7:]  # all but the solve time
        statuses.add(a.status)
    assert {"unchanged", "modified"} <= statuses


@pytest.mark.parametrize("n", [8, 13, 32])
def test_the_bucket_grid_of_a_few_circles_gives_the_loops_distance(n):
    from mininav.geometry import Circles
    from mininav.scenarios import paper_obstacles

    rng = np.random.default_rng(n)
    obs = paper_obstacles() if n == 13 else Circles(rng.uniform(-3, 3, (n, 2)), rng.uniform(0.05, 0.6, n))
    assert obs._buckets is not None and obs._small is not None
    loop = Circles(obs.centers, obs.radii)
    loop._buckets = None  # the plain loop over every circle
    lo, hi = obs.centers.min(axis=0) - 3.0, obs.centers.max(axis=0) + 3.0  # inside and outside the grid
    points = rng.uniform(lo, hi, (20000, 2))
    inside = 0
    for z in points:
        d = obs.distance(z)
        assert d == loop.distance(z)
        inside += d < 0.0
    assert inside > 0
    assert np.array_equal(obs.distance(points), loop.distance(points))  # the vectorized query as before
