"""The shipped path-following nominal (mininav.PathNominal) and the path's projection."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mininav as mn

PATH = mn.Path.paper()
#: Each system, and the rest of its state after the position: at rest, heading along the first segment.
SYSTEMS = {
    "double_integrator": (mn.DoubleIntegrator(), [0.0, 0.0]),
    "unicycle": (mn.Unicycle(), [np.pi / 4]),
    "extended_unicycle": (mn.ExtendedUnicycle(), [np.pi / 4, 0.0, 0.0]),
}


def _zoh_run(system, nominal, X0, t_final, dt=0.01):
    """N robots under ``nominal`` (batched), each input held over ``dt`` (RK4 of the plant, 4 substeps)."""
    X = np.array(X0, dtype=float)
    Z = [system.h_batch(X)]
    h = dt / 4
    for _ in range(round(t_final / dt)):
        U = nominal(0.0, X)
        for _ in range(4):
            k1 = system.dynamics_batch(X, U)
            k2 = system.dynamics_batch(X + 0.5 * h * k1, U)
            k3 = system.dynamics_batch(X + 0.5 * h * k2, U)
            k4 = system.dynamics_batch(X + h * k3, U)
            X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        Z.append(system.h_batch(X))
    return np.array(Z)  # (K, N, p)


def test_project_is_the_closest_point_of_the_path():
    rng = np.random.default_rng(0)
    Z = rng.uniform([-1, -1], [6, 2], size=(300, 2))
    t = PATH.project(Z)
    ts, ps = PATH.sample(1e-3)
    dense = np.min(np.linalg.norm(Z[:, None] - ps[None], axis=2), axis=1)
    got = np.linalg.norm(Z - PATH(t), axis=1)
    assert np.all(got <= dense + 1e-12)  # no sample of the path is closer
    assert np.all(got >= dense - 1e-3)  # and the dense samples are 1e-3 apart
    assert np.all((t >= 0) & (t <= PATH.length))
    assert [PATH.project(z) for z in Z[:20]] == t[:20].tolist()
    assert PATH.project([2.5, 0.5]) == pytest.approx(2.5 * np.sqrt(2))  # on the third segment
    assert PATH.project([-3.0, -1.0]) == 0.0 and PATH.project([9.0, 1.0]) == PATH.length


@pytest.mark.parametrize("name", SYSTEMS)
def test_follows_the_path_to_its_end_without_obstacles(name):
    """From three starts 0.14-0.35 off s(0): never farther from the path than the start, past every
    corner, and on to s* (measured: corners within 0.23, 0.18, 0.12; final errors 3e-6, 0.027, 0.044)."""
    system, rest = SYSTEMS[name]
    nominal = mn.PathNominal(system, PATH, lookahead=0.5, bounds=(-5.0, 5.0))
    X0 = [start + rest for start in ([-0.25, 0.25], [0.1, -0.1], [0.0, 0.2])]
    Z = _zoh_run(system, nominal, X0, 25.0 if name == "double_integrator" else 50.0)
    K, N, p = Z.shape
    flat = Z.reshape(-1, p)
    deviation = np.linalg.norm(flat - PATH(PATH.project(flat)), axis=1).reshape(K, N)
    assert deviation.max() <= deviation[0].max() + 1e-3  # 0.354 at the start
    if name == "double_integrator":
        assert deviation[500:].max() < 0.2  # after 5 s: the corner cuts (measured 0.152)
    # along the path, not straight to the goal: it passes every corner closely
    for vertex in PATH.points[1:-1]:
        assert np.min(np.linalg.norm(Z - vertex, axis=2), axis=0).max() < 0.3
    error = np.linalg.norm(Z[-1] - PATH.endpoint, axis=1)
    assert error.max() < (1e-3 if name == "double_integrator" else 0.05)


@pytest.mark.parametrize("bounds", [None, (-2.0, 3.0)])
@pytest.mark.parametrize("name", SYSTEMS)
def test_batched_form_equals_the_per_state_form(name, bounds):
    system, _ = SYSTEMS[name]
    nominal = mn.PathNominal(system, PATH, lookahead=0.7, bounds=bounds)
    rng = np.random.default_rng(1)
    X = rng.normal(size=(64, system.n))
    X[:, :2] = rng.uniform([-1, -1], [7, 2], size=(64, 2))  # before, along and past the path
    U = nominal(0.0, X)
    assert U.shape == (64, system.m)
    rows = np.array([nominal(0.0, x) for x in X])
    np.testing.assert_allclose(U, rows, rtol=0, atol=1e-12)
    if bounds is not None:
        assert np.all((U >= -2.0) & (U <= 3.0)) and np.any(U == 3.0)
    else:
        assert np.abs(U).max() > 3.0  # the box of the other case does bite


@pytest.mark.parametrize("scene_name", ["double_integrator", "extended_unicycle"])
def test_serves_step_batch_as_a_batched_nominal(scene_name):
    scene = mn.scenarios.paper(scene_name)
    nominal = mn.PathNominal(scene.system, scene.path)
    ctrl = scene.controller(solver="closed-form", nominal=nominal, nominal_batched=True)
    rng = np.random.default_rng(2)
    X = np.array(scene.x0) + 0.05 * rng.normal(size=(16, scene.system.n))
    Tau = rng.uniform(0.0, 1.0, size=16)
    with warnings.catch_warnings():
        warnings.simplefilter("error", mn.MininavWarning)  # no per-row loop warning: it is batched
        U, _, info = ctrl.step_batch(0.0, X, Tau)
    np.testing.assert_allclose(info.nominal, nominal(0.0, X), rtol=0, atol=1e-12)
    rows = np.array([ctrl.step(0.0, x, tau)[0] for x, tau in zip(X, Tau, strict=True)])
    np.testing.assert_allclose(U, rows, rtol=1e-9, atol=1e-9)


def test_aims_at_the_carrot_with_the_certificates_law():
    system = mn.DoubleIntegrator()
    cert = system.default_certificate()
    nominal = mn.PathNominal(system, PATH, cert, lookahead=0.5)
    x = np.array([0.3, 0.25, 0.1, -0.2])
    carrot = PATH(PATH.project(x[:2]) + 0.5)
    np.testing.assert_allclose(nominal(0.0, x), cert.evaluate(x, carrot)[2], atol=1e-15)
    np.testing.assert_allclose(nominal.carrot([5.2, 0.9]), PATH.endpoint)  # capped at T


def _filtered_run(scene, nominal_of):
    """The scene under the filter with |u_i| <= 5, a 5 ms hold, an LQR pair of gentle gains, c = 100."""
    cert = mn.QuadraticCertificate.lqr(scene.system, Q=np.diag([1, 1, 0.01, 0.01]), R=1e-2)
    ctrl = scene.controller(
        certificate=cert, c=100.0, nominal=nominal_of(scene, cert), bounds=(-5.0, 5.0), dt=0.005
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.OutsideTubeWarning)  # the paper's x0 starts just outside
        return mn.simulate(ctrl, scene.x0, 16.0, dt=0.005)


def _path_nominal(scene, cert):
    return mn.PathNominal(scene.system, scene.path, cert, bounds=(-5.0, 5.0))


def _pd(scene, cert):
    return mn.scenarios.pd_to_goal(scene.path.endpoint)


def _assert_safe_and_sooner(scene):
    run = _filtered_run(scene, _path_nominal)
    assert run.success and not run.broken
    assert run.min_clearance > 0.1
    assert run.tube_violation() <= 0.0
    assert np.abs(run.u).max() <= 5.0 + 1e-9
    arrival = run.time_to_goal(0.05)
    assert arrival < _filtered_run(scene, _pd).time_to_goal(0.05)
    return arrival


def test_under_the_filter_on_the_paper_scene_it_is_safe_and_arrives_before_pd():
    arrival = _assert_safe_and_sooner(mn.scenarios.paper("double_integrator"))
    assert arrival < 8.0  # measured 7.26 s; the PD 9.03 s


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_under_the_filter_on_random_scenes_it_is_safe_and_arrives_before_pd(seed):
    """The measured 0.56-0.80 of the PD's time to the goal (median 0.73) on these ten scenes."""
    _assert_safe_and_sooner(mn.scenarios.random_scene(seed))


DI = mn.DoubleIntegrator()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"system": "di"}, "system must be a mininav.ControlAffineSystem"),
        ({"path": [[0, 0], [1, 1]]}, "path must be a mininav.Path"),
        ({"path": mn.Path.polyline([[0, 0, 0], [1, 1, 1]])}, "path lives in R\\^3"),
        ({"certificate": mn.UnicycleCertificate()}, "certificate is for a system with n=3"),
        ({"certificate": "lqr"}, "certificate must be a mininav.Certificate"),
        ({"lookahead": 0.0}, "lookahead"),
        ({"lookahead": float("nan")}, "lookahead"),
        ({"bounds": (-1.0, [1.0, 2.0, 3.0])}, "bounds: ub must be a number or an array of length m = 2"),
        ({"bounds": (1.0, -1.0)}, "bounds must satisfy lb <= ub"),
    ],
)
def test_bad_arguments_raise_naming_them(kwargs, match):
    args = {"system": DI, "path": PATH, **kwargs}
    system, path = args.pop("system"), args.pop("path")
    with pytest.raises(mn.InvalidArgumentError, match=match):
        mn.PathNominal(system, path, **args)


def test_bad_states_raise_naming_them():
    nominal = mn.PathNominal(DI, PATH)
    with pytest.raises(mn.InvalidArgumentError, match=r"x must have shape \(4,\) or \(N, 4\)"):
        nominal(0.0, np.zeros(3))
    with pytest.raises(mn.InvalidArgumentError, match="x must be a numeric array"):
        nominal(0.0, "state")
    with pytest.raises(mn.InvalidArgumentError, match="z must be finite"):
        nominal(0.0, np.array([np.nan, 0.0, 0.0, 0.0]))
    with pytest.raises(mn.InvalidArgumentError, match=r"z must have shape \(2,\) or \(N, 2\)"):
        PATH.project(np.zeros(3))
