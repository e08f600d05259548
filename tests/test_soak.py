"""Soak: many controller steps in a loop, with no memory growth and deterministic outputs.

By default: 2*10^4 steps (closed form) and 5*10^3 (OSQP) for determinism, and
tracemalloc over 5*10^3 and 3*10^3 steps (tracing costs ~5x; a leak of 22
bytes per step would show).  ``pytest -m slow``: 10^5 steps of each, traced.
"""

from __future__ import annotations

import gc
import hashlib
import tracemalloc
import warnings

import numpy as np
import pytest

import mininav as mn

SCENE = mn.scenarios.paper("double_integrator")


def _inputs(n_states: int = 997, seed: int = 7):
    """A fixed sequence of states around the scene and of path parameters in [0, 2T]."""
    rng = np.random.default_rng(seed)
    X = SCENE.x0 + rng.normal(scale=0.4, size=(n_states, 4))
    tau = rng.uniform(0.0, 2.0 * SCENE.path.length, size=n_states)
    return X, tau


def _run(ctrl, n_steps: int, X, tau) -> tuple[np.ndarray, int]:
    """Step ``n_steps`` times over the cycled inputs; return the outputs and the fallback count."""
    out = np.empty((n_steps, ctrl.system.m + 1))
    fallbacks = 0
    k = len(X)
    for i in range(n_steps):
        u, tau_dot, info = ctrl.step(0.01 * i, X[i % k], float(tau[i % k]))
        out[i, :-1] = u
        out[i, -1] = tau_dot
        fallbacks += info.fallback
    return out, fallbacks


def _memory_growth(solver: str, n_steps: int) -> tuple[int, int]:
    """Traced bytes still allocated after ``n_steps`` steps, beyond a warmed-up baseline."""
    X, tau = _inputs()
    ctrl = SCENE.controller(solver=solver, nominal=SCENE.nominal())
    _run(ctrl, 500, X, tau)  # warm-up: caches, workspaces, lazy imports
    gc.collect()
    # pytest records every warning in a list, which would count as growth here (osqp 1.1 emits a
    # PendingDeprecationWarning per solve): silence them for the traced loop only.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _traced(ctrl, n_steps, X, tau)


def _traced(ctrl, n_steps, X, tau):
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        k = len(X)
        fallbacks = 0
        for i in range(n_steps):
            _, _, info = ctrl.step(0.01 * i, X[i % k], float(tau[i % k]))
            fallbacks += info.fallback
        gc.collect()
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
    return growth, fallbacks


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


@pytest.mark.parametrize("solver, n_steps", [("closed-form", 5_000), ("osqp", 3_000)])
def test_no_memory_growth(solver, n_steps):
    growth, fallbacks = _memory_growth(solver, n_steps)
    assert fallbacks == 0
    assert growth < 64 * 1024, f"{growth} bytes retained after {n_steps} steps"


@pytest.mark.parametrize("solver, n_steps", [("closed-form", 20_000), ("osqp", 5_000)])
def test_same_inputs_give_identical_outputs(solver, n_steps):
    X, tau = _inputs()
    a, fa = _run(SCENE.controller(solver=solver, nominal=SCENE.nominal()), n_steps, X, tau)
    b, fb = _run(SCENE.controller(solver=solver, nominal=SCENE.nominal()), n_steps, X, tau)
    assert np.all(np.isfinite(a)) and fa == fb == 0
    assert _digest(a) == _digest(b)  # bit for bit


def test_closed_form_is_stateless():
    """The closed form keeps no state between steps: a step repeated gives the same bits."""
    X, tau = _inputs(50)
    ctrl = SCENE.controller(solver="closed-form", nominal=SCENE.nominal())
    first, _ = _run(ctrl, 50, X, tau)
    _run(ctrl, 1000, *_inputs(300, seed=3))
    again, _ = _run(ctrl, 50, X, tau)
    assert _digest(first) == _digest(again)


def test_simulate_is_deterministic():
    a = mn.simulate(SCENE.controller(solver="osqp", nominal=SCENE.nominal()), SCENE.x0, 5.0)
    b = mn.simulate(SCENE.controller(solver="osqp", nominal=SCENE.nominal()), SCENE.x0, 5.0)
    assert _digest(a.x) == _digest(b.x) and _digest(a.u) == _digest(b.u)
    s1 = mn.simulate(SCENE.controller(solver="osqp", nominal=SCENE.nominal()), SCENE.x0, 5.0, dt=0.02)
    s2 = mn.simulate(SCENE.controller(solver="osqp", nominal=SCENE.nominal()), SCENE.x0, 5.0, dt=0.02)
    assert _digest(s1.x) == _digest(s2.x)


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["closed-form", "osqp"])
def test_soak_1e5_steps(solver):
    growth, fallbacks = _memory_growth(solver, 100_000)
    assert fallbacks == 0
    assert growth < 64 * 1024, f"{growth} bytes retained after 10^5 steps"
    X, tau = _inputs()
    a, _ = _run(SCENE.controller(solver=solver, nominal=SCENE.nominal()), 100_000, X, tau)
    b, _ = _run(SCENE.controller(solver=solver, nominal=SCENE.nominal()), 100_000, X, tau)
    assert _digest(a) == _digest(b)
