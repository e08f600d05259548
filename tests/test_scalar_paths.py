"""The plain-float paths of the sampled step give their array originals' answers (issue 20).

The discrete governor evaluates its test many times a step at one predicted state; these paths
(:meth:`Path.point`, :meth:`Obstacles.distance_at`, :meth:`SafeLevel.at_reference`,
:meth:`Certificate.values_near`, :meth:`QuadraticCertificate.value_unchecked`) and the inline
closed-form box projection of the filter must agree with the array calls they replace: the same
floats where the arithmetic is the same, rounding (relative 1e-13) where it is an expansion.
"""

from __future__ import annotations

import math
import pathlib
import warnings

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import mininav as mn
from mininav.core.safety import BoxCappedLevel, RadialLevel, SafeLevel
from mininav.solvers.closed_form import ClosedFormBackend, project_row_box, project_row_box_one

WORLD = pathlib.Path(__file__).parent / "data" / "barn" / "BARN" / "world_1.world"


def _paper_sampled(solver=None, nominal=False):
    sc = mn.scenarios.paper("double_integrator")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = sc.controller(
            solver=solver, nominal=sc.nominal() if nominal else None, bounds=([-5, -5], [5, 5]), dt=0.05
        )
    return sc, ctrl


@given(st.floats(-1.0, 12.0, allow_nan=False))
def test_path_point_is_the_scalar_call(t):
    path = mn.Path.paper()
    assert np.array_equal(np.array(path.point(t)), path(t))
    assert all(type(v) is float for v in path.point(t))


def test_path_point_refuses_nan_as_the_call_does():
    with pytest.raises(mn.InvalidArgumentError, match="finite"):
        mn.Path.paper().point(math.nan)


def _obstacle_sets():
    rng = np.random.default_rng(3)
    few = mn.Circles([[1.0, 0.5], [3.0, 0.2]], [0.3, 0.4])
    many = mn.Circles(rng.uniform(-5, 5, (40, 2)), rng.uniform(0.1, 0.5, 40))  # buckets, then the loop
    boxes = mn.Polygons([[[0.0, 2.0], [1.0, 2.0], [1.0, 3.0], [0.0, 3.0]]])  # the default: distance()
    return {
        "few": few,
        "many": many,
        "inflated": few.inflate(0.2),
        "union": few | many.inflate(0.1),
        "mixed": few | boxes,
    }


@pytest.mark.parametrize("name", sorted(_obstacle_sets()))
def test_distance_at_is_distance(name):
    obs = _obstacle_sets()[name]
    rng = np.random.default_rng(0)
    for z in rng.uniform(-8, 8, (400, 2)):
        assert obs.distance_at(tuple(z.tolist())) == obs.distance(z)


def test_the_levels_at_a_reference_are_their_calls():
    """The sampled DI level (box-capped, over the hold's ellipse) and the BARN unicycle's (a tabulated
    Lipschitz margin) at a reference tuple equal ``level(x, ze)`` exactly."""
    _, ctrl = _paper_sampled()
    barn = mn.scenarios.barn(WORLD)
    levels = [ctrl.level, ctrl.level.level, barn.controller().level]
    rng = np.random.default_rng(1)
    for level in levels:
        assert isinstance(level, (BoxCappedLevel, RadialLevel)) and level.reference_only
        x = np.zeros(ctrl.system.n)
        for z in rng.uniform(-1, 6, (200, 2)):
            assert level.at_reference(tuple(z.tolist())) == level(x, z)


def test_a_state_dependent_level_says_so():
    assert not SafeLevel.reference_only
    with pytest.raises(NotImplementedError, match="depends on the state"):
        SafeLevel().at_reference((0.0, 0.0))


@settings(max_examples=200)
@given(
    st.lists(st.floats(-3, 3), min_size=4, max_size=4),
    st.lists(st.floats(-3, 3), min_size=2, max_size=2),
    st.lists(st.floats(-0.5, 0.5), min_size=2, max_size=2),
)
def test_values_near_expands_V_about_the_reference(x, ze, delta):
    """``values_near(x, ze)(z) = V_z(x)`` to rounding (relative 1e-13 of V and of the expansion's terms),
    for the DARE pair (a selector Ex) and a pair whose Ex is not a selector."""
    _, ctrl = _paper_sampled()
    x, ze = np.array(x), np.array(ze)
    z = ze + np.array(delta)
    for cert in (ctrl.certificate, mn.QuadraticCertificate.lqr(mn.DoubleIntegrator())):
        got = cert.values_near(x, ze)(tuple(z.tolist()))
        want = cert.evaluate(x, z)[0]
        scale = cert.evaluate(x, ze)[0] + float(np.linalg.norm(cert.P)) * (1 + float(z @ z))
        assert abs(got - want) <= 1e-13 * scale


def test_values_near_of_a_pair_without_the_expansion_calls_evaluate():
    cert = mn.UnicycleCertificate()
    x, ze = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.1])
    for z in ((0.2, 0.0), (0.1, 0.1), (-0.4, 0.3)):
        assert cert.values_near(x, ze)(z) == cert.evaluate(x, np.array(z))[0]


def test_value_unchecked_is_evaluates_V_bit_for_bit():
    _, ctrl = _paper_sampled()
    cert = ctrl.certificate
    rng = np.random.default_rng(2)
    for _ in range(2000):
        x = rng.normal(0, 10.0 ** rng.uniform(-6, 2), 4)
        ze = rng.normal(0, 3, 2)
        assert cert.value_unchecked(x, ze) == cert.evaluate(x, ze)[0]


@settings(max_examples=300)
@given(
    st.lists(st.floats(-10, 10), min_size=1, max_size=3),
    st.lists(st.floats(-2, 2), min_size=3, max_size=3),  # zeros and subnormal entries included
    st.floats(-5, 5),
    st.floats(0.1, 4),
)
@example([0.0, 0.0, 0.0], [0.0, 2.0, 1.1125369292536007e-308], 0.0, 1.0)  # found by hypothesis: it warned
@example([0.0], [1.3859012311961853e-159, 0.0, 0.0], 1.0, 1.0)  # a_j^2 subnormal: the step overflowed
def test_project_row_box_one_is_the_batched_projection(nu, a, b, half):
    """The per-state and the batched projection agree, on rows with zero and subnormal entries too
    (a break far out times a large entry overflows past the box: no warning, the clipped answer)."""
    m = len(nu)
    a = a[:m]
    lb, ub = [-half] * m, [half] * m
    one = project_row_box_one(nu, a, b, lb, ub)
    U, _, feasible = project_row_box(np.array([nu]), np.array([a]), np.array([b]), np.array(lb), np.array(ub))
    assert (one is not None) == bool(feasible[0])
    if one is not None:
        assert np.allclose(one, U[0], rtol=1e-12, atol=1e-12)
        assert sum(w * u for w, u in zip(a, one, strict=True)) <= b + 1e-9 * (1 + abs(b))
        assert all(-half <= u <= half for u in one)


class _ViaBackend(ClosedFormBackend):
    """The closed form called as any backend (an override of solve): the filter's generic path."""

    def solve(self, q, G, h, lb=None, ub=None):
        return super().solve(q, G, h, lb, ub)


def test_the_inline_box_projection_is_the_backend_call_bit_for_bit():
    """The filter's inline closed form with a box gives, at every sampling instant of a run, the floats
    the closed-form backend gives through the generic path (a subclass overriding solve)."""
    sc, ctrl = _paper_sampled("closed-form", nominal=True)
    filt = ctrl.filter
    assert filt._closed_box
    via = ctrl.replace(solver="closed-form")
    via.filter.backend = _ViaBackend(np.eye(2), 1, filt.lb, filt.ub)
    via.filter._solve = via.filter.backend.solve
    via.filter._closed_box = False
    with warnings.catch_warnings():  # x0 outside the tube; the paper pair chatters at this period
        warnings.simplefilter("ignore")
        traj = mn.simulate(ctrl, sc.x0, 4.0, dt=0.05)
    rng = np.random.default_rng(4)
    seen = set()
    for i in range(0, len(traj.t), 5):
        x, tau = traj.x[i], float(traj.tau[i])
        x = x + rng.normal(0, 0.05, 4)
        ze = ctrl.path(tau)
        V, grad, u_ze = ctrl.certificate.evaluate(x, ze)
        nu = rng.normal(0, 8, 2)
        a = filt.filter_prepared(x, nu, V, grad, u_ze)
        b = via.filter.filter_prepared(x, nu, V, grad, u_ze)
        assert np.array_equal(a.u, b.u) and a.status == b.status and a.residual == b.residual
        seen.add(a.status)
    assert "modified" in seen


def test_the_path_array_call_is_the_scalar_call_at_the_ends_and_the_breaks():
    """The array call (one gather from the pieces' table) gives the scalar call's floats everywhere: inside
    the pieces, on the breaks, before the start and past the end (the path's own points), in 2-D and 3-D,
    and keeps the input's shape."""
    rng = np.random.default_rng(6)
    paths = [mn.Path.paper(), mn.Path.polyline(rng.normal(size=(30, 2)).cumsum(0))]
    paths.append(mn.Path.polyline(rng.normal(size=(6, 3)).cumsum(0)))
    for path in paths:
        T = path.length
        t = np.r_[rng.uniform(-1.0, T + 1.0, 2000), 0.0, -0.0, T, np.nextafter(T, 0.0), path.breaks]
        got = path(t)
        assert np.array_equal(got, np.array([path(float(v)) for v in t]))
        assert np.array_equal(got[t >= T], np.broadcast_to(path.endpoint, got[t >= T].shape))
        assert np.array_equal(got[t <= 0.0], np.broadcast_to(path.start, got[t <= 0.0].shape))
        assert path(t.reshape(-1, 2)).shape == (len(t) // 2, 2, path.dim)
    with pytest.raises(mn.InvalidArgumentError, match="finite"):
        mn.Path.paper()(np.array([0.0, np.inf]))


def test_value_batch_is_evaluate_batchs_V_bit_for_bit():
    """The batched governor's test reads V alone: the same floats as evaluate_batch's, for the DARE pair
    and the LQR pair."""
    _, ctrl = _paper_sampled()
    rng = np.random.default_rng(8)
    X, Ze = rng.normal(0, 3, (500, 4)), rng.normal(0, 3, (500, 2))
    for cert in (ctrl.certificate, mn.QuadraticCertificate.lqr(mn.DoubleIntegrator())):
        assert np.array_equal(cert.value_batch(X, Ze), cert.evaluate_batch(X, Ze)[0])


class _Halved(RadialLevel):
    """A user's level that computes d its own way: half the radial level."""

    def __call__(self, x, ze):
        return 0.5 * super().__call__(x, ze)


class _Scaled(mn.QuadraticCertificate):
    """A user's pair whose V is its own: twice the quadratic's (its gradient too)."""

    def evaluate(self, x, ze):
        V, g, u = super().evaluate(x, ze)
        return 2.0 * V, 2.0 * g, u


def test_a_subclass_that_computes_its_own_numbers_is_never_bypassed_by_the_float_paths():
    """A RadialLevel or BoxCappedLevel subclass that overrides __call__ is not reference_only (the governor
    then calls it), and a QuadraticCertificate subclass that overrides evaluate gets its own V from
    values_near, value_unchecked and value_batch."""
    obs = mn.Circles([[1.0, 1.0]], [0.3])
    level = _Halved(lambda r: r * r, obs)
    assert not level.reference_only
    assert RadialLevel(lambda r: r * r, obs).reference_only

    class _Capped(BoxCappedLevel):
        def __call__(self, x, ze):
            return 0.0

    base = mn.QuadraticCertificate.lqr(mn.DoubleIntegrator())
    capped = _Capped(RadialLevel(lambda r: r * r, obs), base, [-5, -5], [5, 5])
    assert not capped.reference_only and capped.constant_cap is None  # no bound from a level it overrides
    plain = BoxCappedLevel(RadialLevel(lambda r: r * r, obs), base, [-5, -5], [5, 5])
    assert plain.reference_only and plain.constant_cap is not None
    cert = _Scaled(mn.DoubleIntegrator(), base.P, base.K)
    x, ze = np.array([0.3, -0.2, 0.5, 0.1]), np.array([0.1, 0.4])
    want = cert.evaluate(x, ze)[0]
    assert want == 2.0 * base.evaluate(x, ze)[0]
    assert cert.values_near(x, ze)((0.1, 0.4)) == want
    assert cert.value_unchecked(x, ze) == want
    assert cert.value_batch(x[None], ze[None])[0] == want
