"""The reference governor, eq. (19) with the sign of NOTES E1."""

import numpy as np
import pytest

import mininav as mn


def test_tau_advances_only_inside_the_tube():
    gov = mn.Governor(c=10.0, length=5.0)
    assert gov.rate(V=0.1, d=0.3, tau=1.0) == pytest.approx(2.0)  # c (d - V), not c (V - d)
    assert gov.rate(V=0.3, d=0.1, tau=1.0) == 0.0
    assert gov.rate(V=0.2, d=0.2, tau=1.0) == 0.0


def test_tau_is_capped_at_2T():
    gov = mn.Governor(c=10.0, length=5.0)
    assert gov.rate(V=0.0, d=1.0, tau=9.5) == pytest.approx(0.5)
    assert gov.rate(V=0.0, d=1.0, tau=10.0) == 0.0
    assert gov.rate(V=0.0, d=1.0, tau=10.5) == 0.0


def test_gain_must_be_positive():
    with pytest.raises(mn.MininavError, match="c must be a finite number > 0"):
        mn.Governor(c=0.0, length=1.0)


def _paper_di_sampled():
    """The level, certificate, path and governor of the paper DI designed for dt = 0.05 in |u_i| <= 5."""
    import warnings

    sc = mn.scenarios.paper("double_integrator")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = sc.controller(solver=None, bounds=([-5, -5], [5, 5]), dt=0.05)
    return ctrl.level, ctrl.certificate, ctrl.path, ctrl.governor


def test_the_level_bound_skips_only_rungs_that_fail_and_changes_no_answer():
    """Governor.step with bound= (the safe level's upper_along, or its constant box cap as a float)
    returns what it returns without it, on the paper DI scene designed for dt = 0.05 inside
    |u_i| <= 5 and at random states, while calling margin fewer times; and the bound is an upper bound
    of the level within delta of the reference."""
    level, cert, path, gov = _paper_di_sampled()
    rng = np.random.default_rng(5)
    calls = {"with": 0, "without": 0, "cap": 0, "cap64": 0}
    cap = level.constant_cap
    assert cap is not None and cap == level(np.zeros(4), path(0.0)) < level.level(np.zeros(4), path(0.0))
    for _ in range(300):
        tau = float(rng.uniform(0.0, path.length))
        ze = path(tau)
        x1 = np.r_[ze + rng.normal(0.0, 0.05, 2), rng.normal(0.0, 0.1, 2)]
        V, d = cert.evaluate(x1, ze)[0], level(x1, ze)
        bound = level.upper_along(ze)
        deltas = rng.uniform(0.0, 1.0, 8)
        for delta, ub in zip(deltas, bound(deltas), strict=True):  # an upper bound within delta
            for _ in range(3):
                tc = min(tau + delta * rng.uniform(), 2 * path.length)
                assert level(x1, path(tc)) <= ub * (1 + 1e-12) + 1e-15

        def margin(tc, key, x1=x1):
            calls[key] += 1
            zc = path(tc)
            return float(level(x1, zc)) - float(cert.evaluate(x1, zc)[0])

        a = gov.step(tau, V, d, 0.05, margin=lambda tc: margin(tc, "with"), bound=bound)
        b = gov.step(tau, V, d, 0.05, margin=lambda tc: margin(tc, "without"))
        c = gov.step(tau, V, d, 0.05, margin=lambda tc: margin(tc, "cap"), bound=cap)  # a float bound
        c64 = gov.step(tau, V, d, 0.05, margin=lambda tc: margin(tc, "cap64"), bound=np.float64(cap))
        assert a == b == c == c64
    assert calls["with"] < 0.7 * calls["without"]
    assert calls["cap"] < 0.7 * calls["without"]


def test_step_batch_with_the_box_cap_as_its_bound_gives_the_unbounded_answers():
    """step_batch(..., bound=cap) (the float the sampled design passes) returns, row by row, what it
    returns without a bound and what the scalar step returns, on the paper DI designed for dt = 0.05."""
    level, cert, path, gov = _paper_di_sampled()
    rng = np.random.default_rng(7)
    N = 200
    Tau = rng.uniform(0.0, path.length, N)
    Ze = path(Tau)
    X1 = np.c_[Ze + rng.normal(0.0, 0.05, (N, 2)), rng.normal(0.0, 0.1, (N, 2))]
    V = cert.evaluate_batch(X1, Ze)[0]
    D = level.batch(X1, Ze)

    def margin(rows, tc):
        Zc = path(tc)
        return level.batch(X1[rows], Zc) - cert.evaluate_batch(X1[rows], Zc)[0]

    capped = gov.step_batch(Tau, V, D, 0.05, margin, level.constant_cap)
    plain = gov.step_batch(Tau, V, D, 0.05, margin)
    assert np.array_equal(capped, plain)
    moved = capped > Tau
    assert 0.2 * N < moved.sum() < N  # rows that advance and rows that wait
    for i in range(0, N, 20):
        one = gov.step(
            float(Tau[i]), float(V[i]), float(D[i]), 0.05,
            margin=lambda tc, i=i: float(margin(np.array([i]), np.array([tc]))[0]),
        )  # fmt: skip
        assert abs(one - capped[i]) <= 1e-12 * max(1.0, one)
