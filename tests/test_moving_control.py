"""A controller among obstacles that move (issue 22): what it sees, what it promises, the verdict."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mininav as mn
from mininav.core.moving import ObstacleSensor, static_part

BOX = ([-2.0, -4.0], [2.0, 4.0])
PATH = mn.Path.polyline([[0.0, 0.0], [8.0, 0.0]])


def _crossing(start: float, speed: float = 1.0, declared: float | None = None) -> mn.MovingCircles:
    """Two people crossing the path (x = 3 upwards, x = 5 downwards) from ``start`` s on."""

    def centers(t):
        a = max(0.0, t - start)
        b = max(0.0, t - start - 0.5)
        return np.array([[3.0, -3.0 + speed * a], [5.0, 3.0 - speed * b]])

    return mn.MovingCircles(centers, [0.5, 0.5], speed if declared is None else declared)


def _unicycle(obstacles, **kw):
    system = mn.Unicycle()
    nominal = mn.PathNominal(system, PATH, lookahead=0.6, bounds=BOX)
    return mn.PathFollowingController(
        system, PATH, obstacles, solver="closed-form", nominal=nominal, bounds=BOX, dt=0.1, **kw
    )


def test_obstacles_that_move_need_a_controller_designed_for_its_period():
    with pytest.raises(mn.InvalidArgumentError, match="give dt="):
        mn.PathFollowingController(mn.Unicycle(), PATH, _crossing(0.0), solver="closed-form")


def test_a_static_scene_has_no_sensor_and_the_static_part_is_checked_against_the_path():
    ctrl = _unicycle(mn.Circles([[4.0, 1.0]], [0.3]))
    assert ctrl.sensor is None
    with pytest.raises(mn.InfeasibleError, match="path passes through"):
        _unicycle(mn.Circles([[4.0, 0.0]], [0.3]) | _crossing(0.0))
    both = mn.Circles([[4.0, 1.0]], [0.3]) | _crossing(0.0)
    assert static_part(both) is not None and not static_part(both).moving
    assert static_part(_crossing(0.0)) is None


@pytest.mark.parametrize("start", [0.0, 1.0, 2.0])
def test_people_crossing_the_path_never_meet_the_moving_robot(start):
    """The kinematic unicycle among two people crossing its path at 1 m/s: it arrives, and no contact
    happens while it moves (passive safety holds; here no contact at all)."""
    ctrl = _unicycle(_crossing(start))
    with warnings.catch_warnings():
        warnings.simplefilter("error", mn.MininavWarning)  # no speed-bound warning: the people keep theirs
        traj = mn.simulate(ctrl, np.zeros(3), 25.0)
    assert traj.success, traj.message
    assert not [b for b in traj.broken if b.promise in ("clearance", "obstacle_speed")]
    assert traj.min_clearance > 0.0
    assert traj.final_error < 0.1


def test_a_person_faster_than_declared_is_named_and_the_run_fails():
    """The negative control: a person walking at 1 m/s declared at 0.5 m/s; the controller sees it from
    the positions at its samples, warns naming it, and the run is not a success, contact or not."""
    ctrl = _unicycle(_crossing(0.5, speed=1.0, declared=0.5))
    with pytest.warns(mn.MininavWarning, match=r"moving circle \d .* over its declared bound 0.5"):
        traj = mn.simulate(ctrl, np.zeros(3), 25.0)
    assert not traj.success
    (b,) = [b for b in traj.broken if b.promise == "obstacle_speed"]
    assert "moving circle" in b.detail and "0.5 m/s" in b.detail


def test_a_contact_at_rest_is_not_the_robots_doing():
    """A person walks straight through a robot that has arrived: the robot holds still (the unicycle's
    rest input), the contact happens at rest, and the promise of passive safety is kept."""
    path = mn.Path.polyline([[0.0, 0.0], [1.0, 0.0]])

    def centers(t):
        return np.array([[1.0, -4.0 + 1.0 * max(0.0, t - 3.0)]])

    system = mn.Unicycle()
    ctrl = mn.PathFollowingController(
        system, path, mn.MovingCircles(centers, [0.4], 1.0), solver=None, bounds=BOX, dt=0.1
    )
    with pytest.warns(mn.FallbackWarning, match="hold_check_failed"):  # the steps it held still
        traj = mn.simulate(ctrl, np.array([1.0, 0.0, 0.0]), 10.0, tau0=path.length)
    assert traj.min_clearance < 0.0  # the person walked into it
    assert traj.success, traj.message  # ... while it stood still
    hit = traj.clearance < 0.0
    assert np.all(np.abs(traj.u[hit, 0]) <= 1e-12)  # v = 0 through the contact


def test_the_rest_input_holds_the_state_still_where_the_system_can():
    assert np.allclose(mn.Unicycle().rest_input(np.array([1.0, 2.0, 0.3])), 0.0)
    di = mn.DoubleIntegrator()
    assert di.rest_input(np.array([0.0, 0.0, 1.0, 0.0])) is None  # it must brake first
    u = di.rest_input(np.zeros(4))
    assert u is not None and np.allclose(di.f(np.zeros(4)) + di.g(np.zeros(4)) @ u, 0.0)
    assert mn.ExtendedUnicycle().rest_input(np.array([0.0, 0.0, 0.0, 1.0, 0.0])) is None


def test_simulate_batch_refuses_obstacles_that_move():
    ctrl = _unicycle(_crossing(0.0))
    with pytest.raises(mn.InvalidArgumentError, match="obstacles that move"):
        mn.simulate_batch(ctrl, np.zeros((2, 3)), 1.0, 0.1)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=1, max_size=4),
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=4, max_size=4),
    st.floats(0.0, 5.0),
    st.floats(0.01, 0.3),
    st.tuples(st.floats(-4, 4), st.floats(-4, 4)),
)
def test_the_wider_set_of_one_sample_holds_the_next_samples_set(starts, vels, t, h, z):
    """The governor's test at t_k reads swept(t_k, 2h); the next sample's level reads swept(t_k + h, h),
    which lies inside it for obstacles within their speed bound: so the distance, hence the level,
    can only grow from the one the test used (the decrease of d over a hold never exceeds the bound)."""
    k = len(starts)
    c0 = np.array(starts, dtype=float)
    v = np.array(vels[:k], dtype=float)
    vbar = np.linalg.norm(v, axis=1) + 1e-12
    people = mn.MovingCircles(lambda s: c0 + s * v, np.full(k, 0.3), vbar)
    z = np.array(z, dtype=float)
    wide = float(people.swept(t, 2.0 * h).distance(z))
    nxt = float(people.swept(t + h, h).distance(z))
    assert nxt >= wide - 1e-12
    truth = min(float(people.at(t + s * h).distance(z)) for s in np.linspace(0.0, 1.0, 11))
    assert float(people.swept(t, h).distance(z)) <= truth + 1e-12  # the hold's reach covers the truth


def test_the_sensor_reads_positions_at_the_samples_only():
    calls = []

    def centers(t):
        calls.append(t)
        return np.array([[3.0, -3.0 + t]])

    sensor = ObstacleSensor(mn.MovingCircles(centers, [0.3], 1.0), 0.1)
    calls.clear()
    for k in range(5):
        sensor.observe(0.1 * k)
        sensor.widen()
    assert calls and max(calls) <= 0.4 + 1e-12  # never a time after the last sample


@pytest.mark.parametrize("start", [0.0, 1.0, 2.0])
def test_the_double_integrator_brakes_so_that_any_contact_finds_it_at_rest(start):
    """|u_i| <= 5 at 10 Hz among three people crossing at 1 m/s: the double integrator cannot stop at
    once, so it accepts an input only when braking from the next state stays clear of their reach, and
    brakes otherwise. People may walk into it, but never while it moves."""

    def centers(t):
        a = max(0.0, t - start)
        return np.array([[3.0, -3.0 + a], [5.0, 3.0 - max(0.0, a - 0.5)], [6.5, -3.0 + max(0.0, a - 1.0)]])

    system = mn.DoubleIntegrator()
    box = ([-5.0, -5.0], [5.0, 5.0])
    people = mn.MovingCircles(centers, [0.5, 0.5, 0.5], 1.0)
    nominal = mn.PathNominal(system, PATH, lookahead=0.6, bounds=box)
    ctrl = mn.PathFollowingController(
        system, PATH, people, solver="closed-form", nominal=nominal, bounds=box, dt=0.1
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.FallbackWarning)
        traj = mn.simulate(ctrl, np.zeros(4), 30.0)
    assert traj.success, traj.message
    assert traj.final_error < 0.05
    hit = traj.clearance < 0.0
    if hit.any():  # any contact found the robot at rest
        from mininav.sim.moving import MOVING_SPEED, output_speeds

        assert np.all(output_speeds(traj.t, traj.z)[hit] <= MOVING_SPEED)


@settings(max_examples=40, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.02, 0.3), st.floats(0.5, 6.0))
def test_the_braking_manoeuvre_stays_on_its_segment_and_ends_at_rest(v0, v1, h, a_max):
    """DoubleIntegrator.braking, held as a sampled loop holds it: every output lies on the segment it
    returns, and the state is at rest after `duration` (inside the box at every step)."""
    system = mn.DoubleIntegrator()
    x = np.array([1.0, -2.0, v0, v1])
    box = (np.full(2, -a_max), np.full(2, a_max))
    u, seg, duration = system.braking(x, h, *box)
    Ad, Bd = mn.model.discrete.zoh(system, h)
    a, b = seg[0], seg[-1]
    fine = np.linspace(0.0, 1.0, 11)
    t = 0.0
    while t < duration - 1e-12:
        u = system.braking(x, h, *box)[0]
        assert np.all(np.abs(u) <= a_max * (1 + 1e-12))
        for s in fine:  # the outputs inside the hold lie on the segment
            p, g = mn.model.discrete.zoh(system, s * h) if s > 0 else (np.eye(4), np.zeros((4, 2)))
            z = (p @ x + g @ u)[:2]
            ab = b - a
            lam = 0.0 if not ab.any() else float(np.clip((z - a) @ ab / (ab @ ab), 0.0, 1.0))
            assert np.linalg.norm(z - (a + lam * ab)) <= 1e-9 * (1 + np.linalg.norm(ab))
        x = Ad @ x + Bd @ u
        t += h
    assert np.linalg.norm(x[2:]) <= 1e-9 * (1 + abs(v0) + abs(v1))


def test_step_batch_among_moving_obstacles_is_the_step_row_by_row():
    """N robots through step_batch among people get the per-state step's inputs, passive fallbacks
    (braking) included: the batched design defers to the per-state step when obstacles move."""
    system = mn.DoubleIntegrator()
    box = ([-5.0, -5.0], [5.0, 5.0])
    people = mn.MovingCircles(lambda t: np.array([[3.0, -1.0 + t]]), [0.5], 1.0)
    ctrl = mn.PathFollowingController(system, PATH, people, solver="closed-form", bounds=box, dt=0.1)
    rng = np.random.default_rng(2)
    X = np.c_[rng.uniform(1.5, 3.5, 12), rng.uniform(-0.3, 0.3, 12), rng.uniform(0.0, 2.0, 12), np.zeros(12)]
    Tau = np.clip(X[:, 0], 0.0, PATH.length)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        U, _, info = ctrl.step_batch(0.5, X, Tau)
        rows = [ctrl.step(0.5, X[i], float(Tau[i])) for i in range(len(X))]
    assert not info.vectorized
    for i, (u, _, si) in enumerate(rows):
        np.testing.assert_allclose(U[i], u, rtol=1e-12, atol=1e-12)
        assert info.code[i] == si.code
    assert any("brakes" in (si.reason or "") for _, _, si in rows)  # some rows had to brake
