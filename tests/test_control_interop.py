"""python-control interop: LinearSystem.from_statespace and create_safety_iosystem."""

import numpy as np
import pytest

import mininav as mn

ct = pytest.importorskip("control")
from mininav.control import create_safety_iosystem  # noqa: E402

TIGHT = {"method": "LSODA", "rtol": 1e-8, "atol": 1e-10}
XS = [f"x[{i}]" for i in range(4)]


@pytest.fixture(scope="module")
def scene():
    sc = mn.scenarios.paper("double_integrator")
    goal = sc.path.endpoint
    ctrl = mn.PathFollowingController(
        sc.system, sc.path, sc.obstacles, nominal=lambda t, x: -4 * (x[:2] - goal) - 4 * x[2:]
    )
    return sc, ctrl


def test_from_statespace_matches_matrices():
    A, B, C = [[0, 1], [-1, -0.5]], [[0], [1]], [[1, 0]]
    sys = mn.LinearSystem.from_statespace(ct.ss(A, B, C, 0))
    np.testing.assert_array_equal(sys.A, A)
    np.testing.assert_array_equal(sys.B, B)
    np.testing.assert_array_equal(sys.C, C)
    assert (sys.n, sys.m, sys.p) == (2, 1, 1)


@pytest.mark.parametrize(
    "bad, match",
    [
        (lambda: ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 1), "ss must have D = 0"),
        (lambda: ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0, 0.1), "ss must be continuous time"),
        (lambda: ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0, True), "ss must be continuous time"),
        (lambda: np.eye(2), "ss must be a python-control StateSpace"),
    ],
)
def test_from_statespace_rejects(bad, match):
    with pytest.raises(mn.InvalidArgumentError, match=match) as err:
        mn.LinearSystem.from_statespace(bad())
    assert isinstance(err.value, ValueError)


def test_closed_loop_reproduces_simulate(scene):
    sc, ctrl = scene
    shield, closed = create_safety_iosystem(ctrl)
    assert (closed.ninputs, closed.nstates) == (0, 5)
    assert shield.ninputs == 6 and shield.noutputs == 2 and shield.nstates == 1
    T = np.linspace(0.0, 20.0, 201)
    res = ct.input_output_response(closed, T, initial_state=np.r_[sc.x0, 0.0], solve_ivp_kwargs=TIGHT)
    traj = mn.simulate(ctrl, sc.x0, t_final=20.0)
    ref = np.array([np.interp(T, traj.t, traj.x[:, i]) for i in range(4)])
    np.testing.assert_allclose(res.states[:4], ref, atol=1e-3)
    np.testing.assert_allclose(res.states[4], np.interp(T, traj.t, traj.tau), atol=1e-3)


def test_interconnect_plant_nominal_shield_has_no_algebraic_loop(scene):
    sc, ctrl = scene
    goal = sc.path.endpoint
    shield, _ = create_safety_iosystem(ctrl)
    nominal = ct.nlsys(
        None,
        lambda t, x, u, params=None: -4 * (u[:2] - goal) - 4 * u[2:],
        inputs=XS,
        outputs=["nu[0]", "nu[1]"],
        name="pd",
    )
    plant = ct.nlsys(
        lambda t, x, u, params=None: sc.system.f(x) + sc.system.g(x) @ u,
        None,
        inputs=["u[0]", "u[1]"],
        states=XS,
        outputs=XS,
        name="plant",
    )
    loop = ct.interconnect([plant, nominal, shield], inplist=[], outlist=XS)
    T = np.linspace(0.0, 5.0, 51)
    res = ct.input_output_response(loop, T, initial_state=np.r_[sc.x0, 0.0], solve_ivp_kwargs=TIGHT)
    traj = mn.simulate(ctrl, sc.x0, t_final=5.0)
    ref = np.array([np.interp(T, traj.t, traj.x[:, i]) for i in range(4)])
    np.testing.assert_allclose(res.states[:4], ref, atol=1e-3)


def test_designed_for_a_period_gives_discrete_systems(scene):
    sc, ctrl = scene
    held = ctrl.for_period(0.1)
    shield, closed = create_safety_iosystem(held)
    assert shield.dt == 0.1 and closed.dt == 0.1
    T = np.arange(0.0, 10.0 + 1e-9, 0.1)
    res = ct.input_output_response(closed, T, initial_state=np.r_[sc.x0, 0.0])
    traj = mn.simulate(held, sc.x0, t_final=10.0, dt=0.1, sample_dt=0.1)
    np.testing.assert_allclose(res.states[:4].T, traj.x[: len(T)], atol=1e-9)


def test_explicit_law_shield_takes_the_state_alone(scene):
    sc, _ = scene
    ctrl = mn.PathFollowingController(sc.system, sc.path, sc.obstacles, solver=None)
    shield, closed = create_safety_iosystem(ctrl)
    assert shield.ninputs == 4
    T = np.linspace(0.0, 5.0, 51)
    res = ct.input_output_response(closed, T, initial_state=np.r_[sc.x0, 0.0], solve_ivp_kwargs=TIGHT)
    traj = mn.simulate(ctrl, sc.x0, t_final=5.0)
    ref = np.array([np.interp(T, traj.t, traj.x[:, i]) for i in range(4)])
    np.testing.assert_allclose(res.states[:4], ref, atol=1e-3)


def test_rejects_a_non_controller():
    with pytest.raises(mn.InvalidArgumentError, match="ctrl must be a mininav.PathFollowingController"):
        create_safety_iosystem(object())


def test_closed_runs_the_controller_once_per_evaluation_a_shield_block_once_per_pass():
    """What the module docstring says: interconnect's passes start from zero signals."""
    sc = mn.scenarios.paper("double_integrator")
    goal = sc.path.endpoint
    for dt in (None, 0.1):
        ctrl = mn.PathFollowingController(
            sc.system, sc.path, sc.obstacles, nominal=lambda t, x: -4 * (x[:2] - goal) - 4 * x[2:], dt=dt
        )
        seen = []
        control = ctrl.control

        def spy(t, x, tau, nu=None, control=control, seen=seen):
            seen.append((x.copy(), None if nu is None else nu.copy()))
            return control(t, x, tau, nu)

        ctrl.control = spy
        shield, closed = create_safety_iosystem(ctrl)
        x = np.r_[sc.path(0.5) + 0.02, 0.3, 0.0]
        rhs = closed.dynamics(0.1, np.r_[x, 0.4], np.zeros(0))
        assert len(seen) == 1 and np.array_equal(seen[0][0], x)
        u = control(0.1, x, 0.4).u
        np.testing.assert_allclose(closed.output(0.1, np.r_[x, 0.4], np.zeros(0)), np.r_[x, u], atol=1e-12)
        if dt is None:
            np.testing.assert_allclose(rhs, np.r_[x[2:], u, ctrl.control(0.1, x, 0.4).tau_dot], atol=1e-12)
        seen.clear()
        plant = ct.nlsys(
            lambda t, s, v, params=None: np.r_[s[2:], v], None, inputs=["u[0]", "u[1]"], states=XS,
            outputs=XS, dt=0 if dt is None else dt, name="plant",
        )  # fmt: skip
        nominal = ct.nlsys(
            None, lambda t, s, v, params=None: -4 * (v[:2] - goal) - 4 * v[2:], inputs=XS,
            outputs=["nu[0]", "nu[1]"], dt=0 if dt is None else dt, name="pd",
        )  # fmt: skip
        loop = ct.interconnect([plant, nominal, shield], inplist=[], outlist=XS)
        loop.dynamics(0.1, np.r_[x, 0.4], np.zeros(0))
        assert len(seen) == 3
        assert not seen[0][0].any() and not seen[0][1].any()  # the first pass: zero signals
        np.testing.assert_array_equal(seen[2][0], x)
        np.testing.assert_allclose(seen[2][1], -4 * (x[:2] - goal) - 4 * x[2:])


# ---------------------------------------------------------------------------
# Sizes and finiteness where python-control hands a user's arrays to mininav (issue 19, item 8)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("dt", [None, 0.1])
@pytest.mark.parametrize(
    "call, match",
    [
        (
            lambda shield, closed: shield.output(0.0, [0.0], np.zeros(3)),
            r"the shield's input \[x; nu\] \(n \+ m = 4 \+ 2\) must have length 6, got length 3",
        ),
        (
            lambda shield, closed: shield.dynamics(0.0, [0.0], np.zeros(5)),
            r"the shield's input \[x; nu\] .* must have length 6, got length 5",
        ),
        (
            lambda shield, closed: shield.output(0.0, [0.0, 0.0], np.zeros(6)),
            r"the shield's state tau must have length 1, got length 2",
        ),
        (
            lambda shield, closed: closed.dynamics(0.0, np.zeros(4), np.zeros(0)),
            r"the closed loop's state \[x; tau\] must have length n \+ 1 = 5, got length 4",
        ),
        (
            lambda shield, closed: closed.output(0.0, np.zeros(6), np.zeros(0)),
            r"the closed loop's state \[x; tau\] must have length n \+ 1 = 5, got length 6",
        ),
        (
            lambda shield, closed: shield.output(0.0, [0.0], np.r_[np.nan, 0.0, 0.0, 0.0, 1.0, 0.0]),
            r"the shield's input \[x; nu\] .*: the state x = \[nan, 0.0, 0.0, 0.0\] is not finite",
        ),
        (
            lambda shield, closed: closed.dynamics(0.0, np.r_[0.0, np.inf, 0.0, 0.0, 0.0], np.zeros(0)),
            r"the closed loop's state \[x; tau\] .*: the state x = \[0.0, inf, 0.0, 0.0\] is not finite",
        ),
    ],
    ids=["shield-short", "shield-dynamics-short", "shield-tau", "closed-short", "closed-long", "shield-nan",
         "closed-inf"],
)  # fmt: skip
def test_a_wrong_size_or_a_non_finite_state_is_named(scene, dt, call, match):
    """python-control's output() and dynamics() pass a user's arrays through unchecked: mininav names them."""
    sc, ctrl = scene
    shield, closed = create_safety_iosystem(ctrl if dt is None else ctrl.for_period(dt))
    with pytest.raises(mn.InvalidArgumentError, match=match):
        call(shield, closed)


def test_the_explicit_law_shield_names_its_input_x(scene):
    sc, _ = scene
    shield, _ = create_safety_iosystem(
        mn.PathFollowingController(sc.system, sc.path, sc.obstacles, solver=None)
    )
    with pytest.raises(
        mn.InvalidArgumentError, match=r"the shield's input x \(n = 4\) must have length 4, got length 6"
    ):
        shield.output(0.0, [0.0], np.zeros(6))
    with pytest.raises(mn.InvalidArgumentError, match=r"the state x = \[nan, .*\] is not finite"):
        shield.output(0.0, [0.0], np.r_[np.nan, 0.0, 0.0, 0.0])  # the explicit law would give NaN silently


def test_a_nan_reaching_the_closed_loop_through_python_control_is_named(scene):
    """The NaN state was reported as a solver failure (SolverError: the explicit law is not finite either)."""
    sc, ctrl = scene
    _, closed = create_safety_iosystem(ctrl)
    with pytest.raises(mn.InvalidArgumentError, match=r"the state x = \[nan, .*\] is not finite"):
        ct.input_output_response(
            closed, np.linspace(0.0, 0.1, 3), initial_state=np.r_[np.nan, sc.x0[1:], 0.0]
        )


def test_a_non_finite_action_to_filter_falls_back_and_is_recorded(scene):
    """nu is the action to filter, not the state: NaN there falls back to the explicit law, as everywhere."""
    sc, ctrl = scene
    shield, _ = create_safety_iosystem(ctrl)
    u = shield.output(0.0, [0.0], np.r_[sc.x0, np.nan, 0.0])
    out = ctrl.control(0.0, np.asarray(sc.x0, float), 0.0, np.array([np.nan, 0.0]))
    assert out.filter.fallback and out.filter.code == "nominal_nonfinite"
    assert np.all(np.isfinite(u))
    np.testing.assert_allclose(u, out.u)
