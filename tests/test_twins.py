"""Every batched twin gives its scalar original's answers, row by row, from one registry (issue 20).

:data:`TWINS` maps each twin (``"Class.method_batch"``, ``"Class.batch"`` or a function's name) to
its scalar original and a builder of a few realistic cases: the objects it runs on and N input
rows, with the edge rows that matter to it (on the boundary of a test, falling back, outside the
tube, at the clamped ends of the path, NaN where the twin documents them).  One parametrized test
calls the twin once per case and the original once per row and compares the answers: numbers to
``rtol = 1e-12`` and ``atol = 1e-12 * scale`` (NaN and inf where the other has them), strings,
codes and flags for equality.

A discovery test walks the package: a public ``*_batch`` or ``batch`` defined in mininav that is
neither in :data:`TWINS` nor in :data:`NOT_TWINS` (with its reason) fails it, so a new twin without
a test is visible.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import math
import pkgutil
import types
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

import mininav as mn
from mininav.core.governor import Governor
from mininav.core.nominal import CheckedNominal
from mininav.core.safety import BoxCappedLevel, QuadraticLevel, RadialLevel, SampledLevel
from mininav.core.sampled import SampledDesign
from mininav.filter.batch import filter_batch, filter_batch_prepared
from mininav.info import ControlOutcome, FilterOutcome
from mininav.model.certificates.base import Certificate
from mininav.model.certificates.quadratic import QuadraticCertificate
from mininav.model.certificates.unicycle import ExtendedUnicycleCertificate, UnicycleCertificate
from mininav.model.discrete import DiscreteQuadraticCertificate, HoldModel

RTOL = 1e-12


# ---------------------------------------------------------------------------
# The comparison
# ---------------------------------------------------------------------------
@dataclass
class Case:
    """One comparison: ``batch()`` calls the twin once and gives one answer per row; ``scalar(i)``
    calls the original on row ``i``.  An answer is a tuple of numbers, arrays, strings, flags or None.

    ``owner`` is the object whose method is the twin: at least one case of an entry must resolve the
    method to the class the entry names (so that the registered definition, not an override, runs).
    ``scale`` is the size of the numbers (the absolute tolerance is ``1e-12 * scale``), one for the case
    or one per row (N,).
    """

    label: str
    n: int
    batch: Callable[[], list]
    scalar: Callable[[int], tuple]
    owner: object = None
    scale: float | np.ndarray = 1.0


def _is_text(v) -> bool:
    return v is None or isinstance(v, (str, np.str_, bool, np.bool_))


def _same(b, s, scale: float, where: str) -> None:
    """``b`` (the twin's) equals ``s`` (the original's): numbers to the tolerance, the rest exactly."""
    if isinstance(s, tuple):
        assert isinstance(b, tuple) and len(b) == len(s), f"{where}: {b!r} != {s!r}"
        for k, (bk, sk) in enumerate(zip(b, s, strict=True)):
            _same(bk, sk, scale, f"{where}[{k}]")
        return
    if _is_text(s) or _is_text(b):
        assert type(b) is type(s) or (_is_text(b) and _is_text(s) and b is not None and s is not None), (
            f"{where}: twin {b!r} != original {s!r}"
        )
        assert b == s, f"{where}: twin {b!r} != original {s!r}"
        return
    bs, ss = np.asarray(b, dtype=float), np.asarray(s, dtype=float)
    assert bs.shape == ss.shape, f"{where}: shape {bs.shape} != {ss.shape}"
    assert np.array_equal(np.isnan(bs), np.isnan(ss)), f"{where}: NaN pattern: twin {bs} != original {ss}"
    inf = np.isinf(ss) | np.isinf(bs)
    assert np.array_equal(bs[inf], ss[inf]), f"{where}: infinities: twin {bs} != original {ss}"
    fin = np.isfinite(ss) & np.isfinite(bs)
    size = max(scale, float(np.max(np.abs(ss[fin]), initial=0.0)))
    bad = ~(np.abs(bs[fin] - ss[fin]) <= RTOL * np.abs(ss[fin]) + RTOL * size)
    assert not bad.any(), f"{where}: twin {bs.tolist()} != original {ss.tolist()} (scale {size:g})"


def _run(case: Case) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        rows = case.batch()
        assert len(rows) == case.n, f"{case.label}: {len(rows)} rows for {case.n}"
        scale = np.broadcast_to(np.asarray(case.scale, dtype=float), (case.n,))
        for i in range(case.n):
            _same(rows[i], case.scalar(i), float(scale[i]), f"{case.label}, row {i}")


# ---------------------------------------------------------------------------
# Shared objects (built once)
# ---------------------------------------------------------------------------
@functools.cache
def _scene(name: str):
    return mn.scenarios.paper(name)


@functools.cache
def _damped():
    """A linear plant whose output speed is not affine in t (C A^2 != 0): a damped double integrator."""
    eye, zero = np.eye(2), np.zeros((2, 2))
    A = np.block([[zero, eye], [zero, -0.5 * eye]])
    return mn.LinearSystem(A, np.vstack([zero, eye]), np.hstack([eye, zero]), R=0.1)


@functools.cache
def _user_system():
    """A user's system (the base class's loops): a unicycle with a drift, from callables."""

    def f(x):
        return np.array([0.1 * x[1], -0.1 * x[0], 0.0])

    def g(x):
        return np.array([[math.cos(x[2]), 0.0], [math.sin(x[2]), 0.0], [0.0, 1.0]])

    return mn.ControlAffineSystem(f, g, lambda x: x[:2].copy(), 3, 2, 2, name="user")


@functools.cache
def _blowup_system():
    """``x1' = x1^2``: its hold from ``x1 = 10`` over 1 s escapes in finite time (a failed integration)."""
    return mn.ControlAffineSystem(
        lambda x: np.array([x[0] ** 2, 0.0]), lambda x: np.eye(2), lambda x: x.copy(), 2, 2, 2
    )


class _UserPair(Certificate):
    """A user's certificate (the base class's loops): the paper's quadratic pair, written out."""

    def __init__(self, base: QuadraticCertificate) -> None:
        self.system = base.system
        self._P, self._K, self._c3 = base.P, base.K, base.c3

    def evaluate(self, x, ze):
        e = x.copy()
        e[:2] -= ze
        return float(e @ self._P @ e), 2.0 * self._P @ e, self._K @ e

    def alpha3(self, V):
        return self._c3 * V


@functools.cache
def _ctrl(key: str):
    """The controllers the cases run (built once)."""
    name, _, kind = key.partition(":")
    sc = _scene(name)
    nominal = mn.PathNominal(sc.system, sc.path, lookahead=0.5)
    opts = {
        "cf": dict(solver="closed-form", nominal=nominal, nominal_batched=True),
        "cf-floor": dict(solver="closed-form", nominal=nominal, nominal_batched=True, floor=0.2),
        "cf-box": dict(solver="closed-form", nominal=nominal, nominal_batched=True, bounds=(-3.0, 3.0)),
        "explicit-box": dict(solver=None, bounds=(-3.0, 3.0)),
        "osqp-per-state": dict(solver="osqp", nominal=sc.nominal(), bounds=(-4.0, 4.0)),
        "dt-box": dict(
            solver="closed-form", nominal=nominal, nominal_batched=True, bounds=(-5.0, 5.0), dt=0.05
        ),
        "dt-explicit": dict(solver=None, dt=0.05),
        "dt": dict(solver="closed-form", nominal=nominal, nominal_batched=True, dt=0.1),
    }[kind]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        return sc.controller(**opts)


def _edge_taus(T: float, N: int, rng, path=None) -> np.ndarray:
    """N path parameters in ``[0, 2T]``: 0, T and 2T (the clamped ends), a breakpoint, and random ones."""
    tau = rng.uniform(0.0, 2.0 * T, N)
    edges = [0.0, T, 2.0 * T, T * (1.0 - 1e-15)]
    if path is not None:
        edges.append(float(path.breaks[1]))
    tau[: len(edges)] = edges
    return tau


def _states(sc, N: int, rng, spread: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """States near the path (the tube), a few far from it (outside the tube), one at the reference."""
    T = sc.path.length
    Tau = _edge_taus(T, N, rng, sc.path)
    n = sc.system.n
    X = np.zeros((N, n))
    X[:, :2] = sc.path(Tau) + rng.normal(0.0, spread, (N, 2))
    X[:, 2:] = rng.normal(0.0, 0.3, (N, n - 2))
    X[-2, :2] += 3.0  # outside the tube
    X[-3, :2] += [0.0, 1.5]
    X[-1] = 0.0  # at the reference, at rest: V = 0
    X[-1, :2] = sc.path(float(Tau[-1]))
    return X, Tau


# ---------------------------------------------------------------------------
# Systems: h, f, g, dynamics, Lie derivatives
# ---------------------------------------------------------------------------
class _OwnF(mn.LinearSystem):
    """A linear plant whose ``f`` is overridden: the batched maths must loop it."""

    def f(self, x):
        return self.A @ x + 0.0


def _systems(cls_name: str):
    return {
        "ControlAffineSystem": [_user_system()],
        "LinearSystem": [_damped(), _OwnF(_damped().A, _damped().B, _damped().C), mn.DoubleIntegrator(3)],
        "DoubleIntegrator": [mn.DoubleIntegrator(), mn.DoubleIntegrator(1)],
        "Unicycle": [mn.Unicycle()],
        "ExtendedUnicycle": [mn.ExtendedUnicycle()],
    }[cls_name]


def _system_cases(cls_name: str, method: str) -> list[Case]:
    cases = []
    for k, system in enumerate(_systems(cls_name)):
        rng = np.random.default_rng(100 + k)
        N, n, m = 9, system.n, system.m
        X = rng.normal(0.0, 2.0, (N, n))
        X[0] = 0.0
        X[1] *= 1e6  # large states
        if n >= 3:
            X[2, 2] = math.pi  # a heading at +-pi
        U = rng.normal(0.0, 3.0, (N, m))
        G = rng.normal(0.0, 5.0, (N, n))
        G[3] = 0.0
        batch_fn = getattr(system, method + "_batch")
        scalar_fn = getattr(system, method)
        if method in ("h", "f", "g"):

            def batch(X=X, fn=batch_fn):
                return [(r,) for r in fn(X)]

            def scalar(i, X=X, fn=scalar_fn):
                return (fn(X[i]),)
        elif method == "dynamics":

            def batch(X=X, U=U, fn=batch_fn):
                return [(r,) for r in fn(X, U)]

            def scalar(i, X=X, U=U, fn=scalar_fn):
                return (fn(X[i], U[i]),)
        elif method == "hold_states":
            t = np.linspace(0.0, 0.1, 6)

            def batch(X=X, U=U, t=t, fn=batch_fn):
                S = fn(X, U, t)
                return [(None,)] * len(X) if S is None else [(r,) for r in S]

            def scalar(i, X=X, U=U, t=t, fn=scalar_fn):
                return (fn(X[i], U[i], t),)
        elif method == "hold_speeds":
            S3 = X[:, None, :] + rng.normal(0.0, 0.1, (N, 4, n))

            def batch(S3=S3, U=U, fn=batch_fn):
                sp = fn(S3, U, 0.01)
                return [(None,)] * len(S3) if sp is None else [(r,) for r in sp]

            def scalar(i, S3=S3, U=U, fn=scalar_fn):
                return (fn(S3[i], U[i], 0.01),)
        elif method == "rest_input":

            def batch(X=X, fn=batch_fn):
                R = fn(X)
                return [(None if np.isnan(r).all() else r,) for r in R]

            def scalar(i, X=X, fn=scalar_fn):
                return (fn(X[i]),)
        else:

            def batch(X=X, G=G, fn=batch_fn):
                Lf, Lg = fn(X, G)
                return list(zip(Lf, Lg, strict=True))

            def scalar(i, X=X, G=G, fn=scalar_fn):
                Lf, Lg = fn(X[i], G[i])
                return (Lf, Lg)

        cases.append(Case(f"{system!r}", N, batch, scalar, owner=system, scale=1e7))
    return cases


# ---------------------------------------------------------------------------
# Certificates
# ---------------------------------------------------------------------------
def _certificates(cls_name: str):
    """``(label, certificate, scene or None)``."""
    di = _scene("double_integrator")
    if cls_name == "QuadraticCertificate":
        return [
            ("the paper's LQR pair", di.certificate, di),
            (
                "the DARE pair",
                DiscreteQuadraticCertificate(di.system, 0.05, Q=np.eye(4), R=1e-3 * np.eye(2)),
                di,
            ),
            ("a damped plant's LQR pair", QuadraticCertificate.lqr(_damped(), R=0.1), di),
        ]
    if cls_name == "Certificate":
        return [("a user's pair", _UserPair(di.certificate), di)]
    eu = _scene("extended_unicycle")
    if cls_name == "UnicycleCertificate":
        return [("the kinematic pair", UnicycleCertificate(), None)]
    return [
        ("backstepping", ExtendedUnicycleCertificate(), eu),
        ("the printed law", ExtendedUnicycleCertificate(law="paper", k=2.0), eu),
        ("backstepping, velocity weight 0.1", ExtendedUnicycleCertificate(mu=0.1, gain=10.0, k=3.0), eu),
    ]


def _certificate_states(cert, sc, rng, N=10):
    n = cert.system.n
    if sc is None:  # the kinematic unicycle
        Ze = rng.uniform(0.0, 5.0, (N, 2))
        X = np.column_stack([Ze + rng.normal(0.0, 0.4, (N, 2)), rng.uniform(-math.pi, math.pi, N)])
        X[0, :2] = Ze[0]
        X[1, 2] = math.pi
        return X, Ze
    X, Tau = _states(sc, N, rng)
    return X[:, :n], sc.path(Tau)


def _evaluate_cases(cls_name: str, value_only: bool = False) -> list[Case]:
    """``evaluate_batch`` against ``evaluate``; with ``value_only``, ``value_batch`` (V alone) against
    ``evaluate``'s V."""
    cases = []
    for k, (label, cert, sc) in enumerate(_certificates(cls_name)):
        rng = np.random.default_rng(200 + k)
        X, Ze = _certificate_states(cert, sc, rng)

        def batch(cert=cert, X=X, Ze=Ze):
            if value_only:
                return [(v,) for v in cert.value_batch(X, Ze)]
            V, G, U = cert.evaluate_batch(X, Ze)
            return list(zip(V, G, U, strict=True))

        def scalar(i, cert=cert, X=X, Ze=Ze):
            out = tuple(cert.evaluate(X[i], Ze[i]))
            return out[:1] if value_only else out

        cases.append(Case(label, len(X), batch, scalar, owner=cert, scale=1e3))
    return cases


def _alpha3_cases(cls_name: str) -> list[Case]:
    cases = []
    for label, cert, _ in _certificates(cls_name):
        V = np.array([0.0, 1e-300, 0.5, 3.0, 1e8, np.inf, np.nan])

        def batch(cert=cert, V=V):
            return [(a,) for a in cert.alpha3_batch(V)]

        def scalar(i, cert=cert, V=V):
            return (cert.alpha3(float(V[i])),)

        cases.append(Case(label, len(V), batch, scalar, owner=cert, scale=1e8))
    return cases


def _radial_cases(cls_name: str) -> list[Case]:
    cert = UnicycleCertificate() if cls_name == "UnicycleCertificate" else ExtendedUnicycleCertificate()
    rng = np.random.default_rng(7)
    r = np.concatenate([[0.0, 1e-300, 1e-6, 1e4, 3e4], rng.uniform(0.0, 0.5, 40), rng.uniform(0.5, 50.0, 10)])

    def batch(cert=cert, r=r):
        return [(g,) for g in cert.radial_level_batch(r)]

    def scalar(i, cert=cert, r=r):
        return (cert.radial_level(float(r[i])),)

    return [
        Case(
            f"{cls_name}: {len(r)} radii, 0 to 3e4",
            len(r),
            batch,
            scalar,
            owner=cert,
            scale=np.maximum(1.0, r**4),
        )
    ]


# ---------------------------------------------------------------------------
# Safe levels
# ---------------------------------------------------------------------------
def _level_rows(sc, rng, N=10):
    X, Tau = _states(sc, N, rng)
    Ze = sc.path(Tau)
    c, r = sc.obstacles.centers, sc.obstacles.radii
    Ze[1] = c[0] + [r[0], 0.0]  # on an obstacle's boundary: dist 0
    Ze[2] = c[1]  # inside an obstacle: dist < 0
    return X, Ze


def _level_case(label, level, sc, seed, scale=1.0) -> Case:
    X, Ze = _level_rows(sc, np.random.default_rng(seed))

    def batch():
        return [(d,) for d in level.batch(X, Ze)]

    def scalar(i):
        return (level(X[i], Ze[i]),)

    return Case(label, len(X), batch, scalar, owner=level, scale=scale)


def _level_cases(cls_name: str) -> list[Case]:
    di, eu, eup = _scene("double_integrator"), _scene("extended_unicycle"), _scene("extended_unicycle_paper")
    none = mn.Circles(np.zeros((0, 2)), np.zeros(0))
    if cls_name == "SafeLevel":
        S = np.array([[3.0, 0.5], [0.5, 1.0]])
        return [
            _level_case("QuadraticLevel", QuadraticLevel(S, di.obstacles), di, 300),
            _level_case(
                "SampledLevel, margin", SampledLevel(ExtendedUnicycleCertificate(), eu.obstacles, 60), eu, 301
            ),
            _level_case(
                "SampledLevel, raw", SampledLevel(eup.certificate, eup.obstacles, 60, False), eup, 302
            ),
            _level_case(
                "SampledLevel, no obstacles", SampledLevel(ExtendedUnicycleCertificate(), none, 60), eu, 303
            ),
        ]
    if cls_name == "RadialLevel":
        return [
            _level_case("RadialLevel", _ctrl("double_integrator:cf").level, di, 310),
            _level_case("RadialLevel, no obstacles", RadialLevel(di.certificate.radial_level, none), di, 311),
            _level_case("SampledDataLevel, DARE", _ctrl("double_integrator:dt-explicit").level, di, 312),
            _level_case("SampledDataLevel, table", _ctrl("extended_unicycle:dt").level, eu, 313),
        ]
    damped = QuadraticCertificate.lqr(_damped(), R=0.1)  # u_e = 0 here too: the cap is a constant
    plain = _ctrl("double_integrator:cf").level
    return [
        _level_case("BoxCappedLevel", _ctrl("double_integrator:cf-box").level, di, 320),
        _level_case(
            "BoxCappedLevel of a callable", BoxCappedLevel(plain.__call__, damped, -1.0, 1.0), di, 321
        ),
        _level_case("BoxCappedLevel, unicycle", _ctrl("extended_unicycle:cf-box").level, eu, 322),
    ]


# ---------------------------------------------------------------------------
# The governor
# ---------------------------------------------------------------------------
def _governor():
    return Governor(10.0, _scene("double_integrator").path.length)


def _rate_cases() -> list[Case]:
    gov = _governor()
    T2 = 2.0 * gov.T
    V = np.array([0.0, 0.5, 1.0, 2.0, 0.5, 0.5, 0.5, np.nan, 0.0, 0.3])
    D = np.array([1.0, 1.0, 1.0, 1.0, 1.0, np.inf, 1.0, 1.0, 0.0, np.nan])
    Tau = np.array([0.0, 1.0, 1.0, 1.0, T2, 2.0, T2 - 1e-3, 1.0, 1.0, 1.0])

    def batch():
        return [(r,) for r in gov.rate_batch(V, D, Tau)]

    def scalar(i):
        return (gov.rate(float(V[i]), float(D[i]), float(Tau[i])),)

    return [Case("rate", len(V), batch, scalar, owner=gov, scale=100.0)]


def _advance_cases() -> list[Case]:
    gov = _governor()
    T2 = 2.0 * gov.T
    Tau = np.array([0.0, 1.0, T2, T2 - 0.01, 0.001, 3.0])
    Td = np.array([0.0, 5.0, 1.0, 10.0, -1.0, 0.25])
    H = np.array([0.0, 0.01, 0.05, 0.5, 1.0, 3.0])

    def rows_batch():
        return [(t,) for t in gov.advance(Tau, Td, 0.05)]

    def rows_scalar(i):
        return (gov.advance(float(Tau[i]), float(Td[i]), 0.05),)

    def offsets_batch():
        return [(t,) for t in gov.advance(13.0, 1.5, H)]

    def offsets_scalar(i):
        return (gov.advance(13.0, 1.5, float(H[i])),)

    return [
        Case("N robots", len(Tau), rows_batch, rows_scalar, owner=gov, scale=20.0),
        Case("offsets in one hold", len(H), offsets_batch, offsets_scalar, owner=gov, scale=20.0),
    ]


def _step_cases() -> list[Case]:
    """The discrete governor on the margin of a design (paper DI, dt = 0.05) and on synthetic margins."""
    gov = _governor()
    sc = _scene("double_integrator")
    ctrl = _ctrl("double_integrator:dt-explicit")
    level, cert, path, h = ctrl.level, ctrl.certificate, sc.path, 0.05
    rng = np.random.default_rng(400)
    N = 12
    X, Tau = _states(sc, N, rng, spread=0.05)
    X[:, 2:] *= 0.1
    X[4, :] = np.nan  # a state that is not finite: NaN margins, the reference waits
    V = np.full(N, 0.5)
    D = np.full(N, 1.0)
    V[5], V[6], V[7] = 1.0, 1.0 + 1e-12, np.nan  # on the tube's edge, just outside, NaN

    def margin(rows, Tc):
        Zc = path(Tc)
        return level.batch(X[rows], Zc) - cert.evaluate_batch(X[rows], Zc)[0]

    def batch():
        return [(t,) for t in gov.step_batch(Tau, V, D, h, margin)]

    def scalar(i):
        def m(tc):
            zc = path(tc)
            return float(level(X[i], zc)) - float(cert.evaluate(X[i], zc)[0])

        return (gov.step(float(Tau[i]), float(V[i]), float(D[i]), h, margin=m),)

    # Synthetic margins, one kind per row: linear (an exact root), 0 at tau_k (the test's boundary),
    # constant (the top passes), negative at tau_k (waits), NaN past a point (the midpoint fallback),
    # a steep drop (the root within a float of tau_k), a curved one.
    Tau2 = np.array([1.0, 2.0, 3.0, 0.0, 5.0, 4.0, 13.0, 14.0, 6.0])

    def synthetic(k, tau0, t):
        dt = t - tau0
        return [
            0.3 - 2.0 * dt,
            0.0 - 1.0 * dt,
            5.0 + 0.0 * dt,
            -0.1 - dt,
            np.where(dt > 0.01, np.nan, 0.2 - dt),
            1e-3 - 1e6 * dt,
            0.2 * np.cos(40.0 * dt) - dt,
            0.5 + 0.0 * dt,
            np.exp(-5.0 * dt) - 0.9,
        ][k]

    V2, D2 = np.full(len(Tau2), 0.1), np.full(len(Tau2), 1.0)

    def margin2(rows, Tc):
        return np.array([synthetic(int(k), Tau2[k], t) for k, t in zip(rows, Tc, strict=True)], dtype=float)

    def batch2():
        return [(t,) for t in gov.step_batch(Tau2, V2, D2, h, margin2)]

    def scalar2(i):
        return (gov.step(float(Tau2[i]), 0.1, 1.0, h, margin=lambda t: float(synthetic(i, Tau2[i], t))),)

    return [
        Case("a design's margin", N, batch, scalar, owner=gov, scale=20.0),
        Case("synthetic margins", len(Tau2), batch2, scalar2, owner=gov, scale=20.0),
    ]


# ---------------------------------------------------------------------------
# The nominal
# ---------------------------------------------------------------------------
def _faulty(t, x):
    """A PD nominal with fault rows picked by the state (so one row or N rows give the same answers)."""
    x = np.asarray(x, dtype=float)
    u = -2.0 * (x[..., :2] - 1.0) - x[..., 2:4]
    u = np.where((x[..., 0] > 4.0)[..., None], np.nan, u)  # non-finite
    u = np.where((x[..., 1] > 1.2)[..., None], 1e17, u)  # overflowing
    u = np.where((x[..., 1] < -0.9)[..., None], np.array([1e15, 0.0]), u)  # exactly the overflow bound
    u = np.where((x[..., 2] > 5.0)[..., None], np.inf, u)
    return u


def _raises(t, x):
    raise RuntimeError("the nominal failed")


def _nominal_cases() -> list[Case]:
    rng = np.random.default_rng(500)
    N = 10
    X = rng.uniform(-0.5, 3.0, (N, 4))
    X[1, 0] = 4.5
    X[2, 1] = 1.5
    X[3, 1] = -1.0
    X[4, 2] = 6.0
    X[5, 1], X[5, 0] = 1.5, 0.0
    Uze = rng.normal(0.0, 2.0, (N, 2))
    Uze[5] = 1e3  # the overflow bound grows with |u_ze|: 1e17 is not overflowing here
    cases = []
    for label, fn, batched in (
        ("batched", _faulty, True),
        ("per state", _faulty, False),
        ("raises", _raises, True),
        ("raises, per state", _raises, False),
    ):
        cn = CheckedNominal(fn, 2, batched=batched)

        def batch(cn=cn):
            Nu, codes, details, _ = cn.batch(0.3, X, Uze)
            return list(zip(Nu, codes, details, strict=True))

        def scalar(i, cn=cn):
            return tuple(cn(0.3, X[i], Uze[i]))

        cases.append(Case(label, N, batch, scalar, owner=cn, scale=1e17))
    return cases


# ---------------------------------------------------------------------------
# The hold model (mininav/model/discrete.py)
# ---------------------------------------------------------------------------
@functools.cache
def _hold_inputs():
    """``(label, HoldModel, X, U)``: linear (affine speed and not), the unicycles, a failing hold."""
    out = []
    rng = np.random.default_rng(600)
    N = 8
    sc = _scene("double_integrator")
    X, _ = _states(sc, N, rng)
    U = rng.normal(0.0, 3.0, (N, 2))
    c, r = sc.obstacles.centers[0], sc.obstacles.radii[0]
    X[0] = [c[0] - r - 0.05, c[1], 2.0, 0.0]  # heading into an obstacle
    X[1, :2] = c  # inside one
    out.append(("double integrator", HoldModel(sc.system, 0.05), X, U))
    out.append(("damped linear", HoldModel(_damped(), 0.1), X, U))
    Xu = np.column_stack([X[:, :2], rng.uniform(-math.pi, math.pi, N)])
    Uu = rng.normal(0.0, 1.0, (N, 2))
    Uu[2, 1], Uu[3, 1], Uu[4] = 0.0, 1e-5, 0.0  # w = 0, the small-angle series, at rest
    out.append(("unicycle", HoldModel(mn.Unicycle(), 0.1), Xu, Uu))
    Xe = np.column_stack([Xu, rng.normal(0.0, 0.5, (N, 2))])[:4]
    out.append(("extended unicycle", HoldModel(mn.ExtendedUnicycle(), 0.1), Xe, Uu[:4]))
    Xb = np.array([[0.1, 0.0], [10.0, 0.0], [-1.0, 2.0]])
    out.append(("a failing hold", HoldModel(_blowup_system(), 1.0), Xb, np.zeros((3, 2))))
    return tuple(out)


def _nan_if_none(a, shape):
    return np.full(shape, np.nan) if a is None else a


def _hold_cases(method: str) -> list[Case]:
    cases = []
    obstacles = _scene("double_integrator").obstacles
    none = mn.Circles(np.zeros((0, 2)), np.zeros(0))
    for label, hm, X, U in _hold_inputs():
        N, J1, n = len(X), hm.points + 1, X.shape[1]
        if method == "states":

            def batch(hm=hm, X=X, U=U):
                return [(s,) for s in hm.states_batch(X, U)]

            def scalar(i, hm=hm, X=X, U=U, shape=(J1, n)):
                return (_nan_if_none(hm.states(X[i], U[i]), shape),)

            cases.append(Case(label, N, batch, scalar, owner=hm, scale=10.0))
            continue
        if method == "next_state":

            def batch(hm=hm, X=X, U=U):
                return [(s,) for s in hm.next_state_batch(X, U)]

            def scalar(i, hm=hm, X=X, U=U, shape=(n,)):
                return (_nan_if_none(hm.next_state(X[i], U[i]), shape),)

            cases.append(Case(label, N, batch, scalar, owner=hm, scale=10.0))
            continue
        S = hm.states_batch(X, U)
        ok = np.all(np.isfinite(S), axis=(1, 2))  # speeds and clearances are of held intervals
        S, Uo, Xo = S[ok], U[ok], X[ok]
        if method == "speeds":

            def batch(hm=hm, S=S, U=Uo):
                return [(s,) for s in hm.speeds_batch(S, U)]

            def scalar(i, hm=hm, S=S, U=Uo):
                return (hm.speeds(S[i], U[i]),)

            cases.append(Case(label, len(S), batch, scalar, owner=hm, scale=10.0))
            continue
        for olabel, obs in (("", obstacles), (", no obstacles", none)):
            if method == "clearance":

                def batch(hm=hm, S=S, U=Uo, obs=obs):
                    return [(c,) for c in hm.clearance_batch(obs, S, U)]

                def scalar(i, hm=hm, S=S, U=Uo, obs=obs):
                    return (hm.clearance(obs, S[i], U[i]),)
            else:
                X1 = S[:, -1]

                def batch(hm=hm, X=Xo, X1=X1, U=Uo, obs=obs):
                    out = hm.end_clearance_batch(obs, X, X1, U)
                    return [(None,)] * len(X) if out is None else [(c,) for c in out]

                def scalar(i, hm=hm, X=Xo, X1=X1, U=Uo, obs=obs):
                    return (hm.end_clearance(obs, X[i], X1[i], U[i]),)

            cases.append(Case(label + olabel, len(S), batch, scalar, owner=hm, scale=10.0))
    return cases


# ---------------------------------------------------------------------------
# The sampled design (mininav/core/sampled.py)
# ---------------------------------------------------------------------------
@functools.cache
def _design(kind: str) -> SampledDesign:
    sc = _scene("double_integrator")
    if kind == "paper":
        design = SampledDesign(sc.system, sc.path, sc.obstacles, sc.certificate, 0.05)
    else:
        design = SampledDesign(
            _damped(), sc.path, sc.obstacles, QuadraticCertificate.lqr(_damped(), R=0.1), 0.1
        )
    design.sigma, design.floor = 0.5, 1e-4  # the controller's defaults
    assert design.batchable
    return design


def _design_rows(design, seed, N=14):
    """States near the path, near an obstacle heading into it, outside the tube; inputs of every kind."""
    sc = _scene("double_integrator")
    rng = np.random.default_rng(seed)
    X, Tau = _states(sc, N, rng, spread=0.08)
    X[:, 2:] *= 0.5
    c, r = sc.obstacles.centers, sc.obstacles.radii
    for k in range(3):  # just outside an obstacle, heading into it
        X[k + 3] = [c[k][0] - r[k] - 0.03, c[k][1], 1.5, 0.0]
        Tau[k + 3] = float(sc.path.project(X[k + 3, :2]))
    Ze = sc.path(Tau)
    V, _, Uze = design.certificate.evaluate_batch(X, Ze)
    D = design.level.batch(X, Ze)
    U = Uze + rng.normal(0.0, 1.0, Uze.shape)
    U[0::5] = Uze[0::5]  # the explicit law itself
    U[1::5] = Uze[1::5] + rng.normal(0.0, 40.0, (len(U[1::5]), 2))  # far from it: the decrease cuts lam
    U[3:6] = Uze[3:6] + [8.0, 0.0]  # toward the obstacle: the clearance decides
    return X, Tau, Ze, V, D, U, Uze


def _unicycle_design_rows(seed, N=16):
    """A unicycle's design at 10 Hz on the paper scene's path and circles, and rows near the path: some
    inputs that pass as they are, some far from the law (the fitted root cuts them), some into a circle."""
    sc = _scene("double_integrator")
    design = SampledDesign(mn.Unicycle(), sc.path, sc.obstacles, UnicycleCertificate(), 0.1)
    design.sigma, design.floor = 0.5, 1e-4
    rng = np.random.default_rng(seed)
    Tau = rng.uniform(0.0, sc.path.length, N)
    Z = sc.path(Tau) + rng.normal(0.0, 0.05, (N, 2))
    c, r = sc.obstacles.centers, sc.obstacles.radii
    for k in range(3):  # just outside a circle, facing it
        Z[k + 3] = [c[k][0] - r[k] - 0.05, c[k][1]]
        Tau[k + 3] = float(sc.path.project(Z[k + 3]))
    X = np.c_[Z, rng.uniform(-np.pi, np.pi, N)]
    X[3:6, 2] = 0.0
    Ze = sc.path(Tau)
    V, _, Uze = design.certificate.evaluate_batch(X, Ze)
    D = design.level.batch(X, Ze)
    U = Uze + rng.normal(0.0, 0.3, Uze.shape)
    U[0::5] = Uze[0::5]
    U[1::5] = Uze[1::5] + rng.normal(0.0, 3.0, (len(U[1::5]), 2))
    U[3:6] = [2.0, 0.0]  # full speed into the circle
    return design, X, Ze, V, D, U, Uze


def _hold_check_cases() -> list[Case]:
    cases = []
    for kind, seed in (("paper", 700), ("damped", 701), ("unicycle", 702)):
        if kind == "unicycle":
            design, X, Ze, V, D, U, Uze = _unicycle_design_rows(seed)
        else:
            design = _design(kind)
            X, _, Ze, V, D, U, Uze = _design_rows(design, seed)
        rows = np.ones(len(X), dtype=bool)
        rows[[2, 7]] = False  # left as they are

        def batch(design=design, X=X, U=U, Ze=Ze, V=V, D=D, Uze=Uze, rows=rows):
            Uh, Xn, ok, moved, detail = design.hold_check_batch(X, U, Ze, V, D, Uze, rows)
            nan_u, nan_x = np.full(U.shape[1], np.nan), np.full(X.shape[1], np.nan)
            return [
                (bool(ok[i]), Uh[i] if ok[i] else nan_u, Xn[i] if ok[i] else nan_x, bool(moved[i]), detail[i])
                for i in range(len(X))
            ]

        def scalar(i, design=design, X=X, U=U, Ze=Ze, V=V, D=D, Uze=Uze, rows=rows):
            nan_u, nan_x = np.full(U.shape[1], np.nan), np.full(X.shape[1], np.nan)
            if not rows[i]:
                return (False, nan_u, nan_x, False, None)
            u = U[i]
            held, x1, detail = design.hold_check(
                X[i], u, Ze[i], float(V[i]), float(D[i]), Uze[i], design.sigma, design.floor
            )
            if held is None:
                return (False, nan_u, nan_x, False, detail)
            return (True, held, x1, held is not u, detail)

        cases.append(Case(kind, len(X), batch, scalar, owner=design, scale=100.0))
    return cases


def _finish_cases() -> list[Case]:
    cases = []
    gov = _governor()
    lb, ub = np.array([-5.0, -5.0]), np.array([5.0, 5.0])
    for kind, seed, boxed in (("paper, bounds", 710, True), ("paper", 711, False), ("damped", 712, False)):
        design = _design(kind.split(",")[0])
        X, Tau, Ze, V, D, U, Uze = _design_rows(design, seed)
        level = design.level
        fallback_input = None
        if boxed:
            level = BoxCappedLevel(design.level, design.certificate, lb, ub)
            D = level.batch(X, Ze)
            filt = mn.MinimallyInvasiveFilter(
                design.system, design.certificate, "closed-form", bounds=(lb, ub)
            )
            fallback_input = filt.fallback_input
            U = np.clip(U, lb, ub)
        checked = np.ones(len(X), dtype=bool)
        checked[[4, 9]] = False  # the filter fell back there: its answer is not checked
        U[~checked] = Uze[~checked] if not boxed else np.clip(Uze[~checked], lb, ub)

        def batch(
            design=design, level=level, X=X, Tau=Tau, U=U, V=V, D=D, Ze=Ze, Uze=Uze, c=checked, b=boxed
        ):
            fin = design.finish_batch(gov, level, X, Tau, U, V, D, Ze, Uze, c, (lb, ub) if b else None)
            return [
                (fin.U[i], fin.tau_dot[i], bool(fin.moved[i]), bool(fin.failed[i]), fin.detail[i])
                for i in range(len(X))
            ]

        def scalar(
            i, design=design, level=level, X=X, Tau=Tau, U=U, V=V, D=D, Ze=Ze, c=checked, fb=fallback_input
        ):
            if c[i]:
                fo = FilterOutcome(U[i], "unchanged", False, False, None, None, 0.0, 0.0, -1.0, 0)
            else:
                fo = FilterOutcome(
                    U[i], "fallback", False, True, "row violated", "row_violated", 0.0, 0.0, 1.0, 0
                )
            out = ControlOutcome(U[i], 0.0, float(V[i]), float(D[i]), Ze[i], None, fo)
            res = design.finish(gov, level, X[i], float(Tau[i]), out, fb)
            f = res.filter
            failed = f.code == "hold_check_failed"
            return (res.u, res.tau_dot, f.status == "modified", failed, f.reason if failed else None)

        cases.append(Case(kind, len(X), batch, scalar, owner=design, scale=100.0))
    return cases


# ---------------------------------------------------------------------------
# The controller
# ---------------------------------------------------------------------------
_CONTROLLERS = (
    "double_integrator:cf",
    "double_integrator:cf-floor",
    "double_integrator:cf-box",
    "double_integrator:explicit-box",
    "double_integrator:osqp-per-state",
    "double_integrator:dt-box",
    "double_integrator:dt-explicit",
    "extended_unicycle:cf",
    "extended_unicycle:dt",
)


def _controller_rows(key: str, seed: int, N: int = 10):
    sc = _scene(key.split(":")[0])
    ctrl = _ctrl(key)
    X, Tau = _states(sc, N, np.random.default_rng(seed))
    Nu = None
    if ctrl.filter is not None and "per-state" not in key:
        Nu = np.random.default_rng(seed + 1).normal(0.0, 4.0, (N, sc.system.m))
    return ctrl, X, Tau, Nu


def _info_row(info, i):
    return (info.status[i], bool(info.active[i]), bool(info.fallback[i]), info.code[i], info.reason[i])


def _step_batch_cases() -> list[Case]:
    cases = []
    for k, key in enumerate(_CONTROLLERS):
        for with_nu in (False, True):
            ctrl, X, Tau, Nu = _controller_rows(key, 800 + k)
            if with_nu and Nu is None:
                continue
            Nu = Nu if with_nu else None

            def batch(ctrl=ctrl, X=X, Tau=Tau, Nu=Nu):
                U, Td, info = ctrl.step_batch(0.3, X, Tau, Nu)
                return [
                    (U[i], Td[i], info.V[i], info.d[i], info.z_e[i], info.slack[i]) + _info_row(info, i)
                    for i in range(len(X))
                ]

            def scalar(i, ctrl=ctrl, X=X, Tau=Tau, Nu=Nu):
                u, td, si = ctrl.step(0.3, X[i], float(Tau[i]), None if Nu is None else Nu[i])
                return (
                    u,
                    td,
                    si.V,
                    si.d,
                    si.z_e,
                    si.slack,
                    si.status,
                    si.active,
                    si.fallback,
                    si.code,
                    si.reason,
                )

            label = key + (", external actions" if with_nu else "")
            cases.append(Case(label, len(X), batch, scalar, owner=ctrl, scale=100.0))
    return cases


def _control_batch_cases() -> list[Case]:
    cases = []
    for k, key in enumerate(_CONTROLLERS):
        ctrl, X, Tau, Nu = _controller_rows(key, 850 + k)

        def batch(ctrl=ctrl, X=X, Tau=Tau, Nu=Nu):
            U, Td, info = ctrl.control_batch(0.3, X, Tau, Nu)
            return [
                (U[i], Td[i], info.V[i], info.d[i], info.z_e[i]) + _info_row(info, i) for i in range(len(X))
            ]

        def scalar(i, ctrl=ctrl, X=X, Tau=Tau, Nu=Nu):
            out = ctrl.control(0.3, X[i], float(Tau[i]), None if Nu is None else Nu[i])
            f = out.filter
            flags = ("explicit", False, False, None, None) if f is None else (
                f.status, bool(f.active), bool(f.fallback), f.code, f.reason
            )  # fmt: skip
            return (out.u, out.tau_dot, out.V, out.d, out.z_e) + flags

        cases.append(Case(key, len(X), batch, scalar, owner=ctrl, scale=100.0))
    return cases


def _floor_cases() -> list[Case]:
    cases = []
    for key in ("double_integrator:cf", "double_integrator:cf-floor"):
        ctrl = _ctrl(key)
        phi = ctrl.floor_relaxation_batch(np.array([0.0]), np.array([1.0]))[0] / 10.0  # floor * d at V = 0
        V = np.array([0.0, 0.5 * phi, phi, 1.5 * phi, 0.0, np.nan, 0.0, 1e-300])
        D = np.array([1.0, 1.0, 1.0, 1.0, np.inf, 1.0, 0.0, 1.0])

        def batch(ctrl=ctrl, V=V, D=D):
            return [(r,) for r in ctrl.floor_relaxation_batch(V, D)]

        def scalar(i, ctrl=ctrl, V=V, D=D):
            return (ctrl.floor_relaxation(float(V[i]), float(D[i])),)

        cases.append(Case(key, len(V), batch, scalar, owner=ctrl, scale=10.0))
    return cases


# ---------------------------------------------------------------------------
# The filter
# ---------------------------------------------------------------------------
@functools.cache
def _filters():
    di, eu = _scene("double_integrator"), _scene("extended_unicycle")
    F = mn.MinimallyInvasiveFilter
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        return (
            ("closed form", F(di.system, di.certificate, "closed-form"), di),
            ("closed form, bounds", F(di.system, di.certificate, "closed-form", bounds=(-3.0, 3.0)), di),
            ("osqp, bounds", F(di.system, di.certificate, "osqp", bounds=([-3.0, -np.inf], [2.0, 3.0])), di),
            ("alpha3 certificate", F(di.system, di.certificate, "closed-form", alpha3="certificate"), di),
            ("alpha3 callable", F(di.system, di.certificate, "closed-form", alpha3=lambda V: 0.5 * V), di),
            (
                "closed form, slack",
                F(di.system, di.certificate, "closed-form", bounds=(-1.0, 1.0), slack=10.0),
                di,
            ),
            ("extended unicycle", F(eu.system, eu.certificate, "closed-form"), eu),
            (
                "extended unicycle, bounds",
                F(eu.system, eu.certificate, "closed-form", bounds=(-2.0, 2.0)),
                eu,
            ),
        )


def _filter_rows(filt, sc, seed, N=12):
    rng = np.random.default_rng(seed)
    X, Tau = _states(sc, N, rng)
    Ze = sc.path(Tau)
    V, G, Uze = filt.certificate.evaluate_batch(X, Ze)
    Unom = rng.normal(0.0, 6.0, (N, filt.m))
    Unom[0] = Uze[0]  # the explicit law: unchanged
    Unom[1] = Uze[1] + 1e-13  # on the row's boundary, to rounding
    Unom[2] = -20.0 * Uze[2]  # far on the wrong side
    return X, Ze, Unom, V, G, Uze


def _overflowing(Unom, Uze):
    """Nominals past the overflow bound ``|nu| > 1e15 max(1, |u_ze|)`` (the original falls back,
    ``"nominal_nonfinite"``), one just inside it, and one at 1e300."""
    Unom = Unom.copy()
    Unom[3] = [1e16, 1e16]
    Unom[4] = [-3e15, 2e15]
    Unom[5] = [1e300, -1e300]
    Unom[6] = 0.5e15 * max(1.0, float(np.hypot(*Uze[6]))) * np.array([1.0, 1.0])  # inside: 0.71e15
    return Unom


def _filter_result_row(u, info, i):
    return (u, info.status[i], bool(info.active[i]), bool(info.fallback[i]), info.code[i], info.reason[i],
            info.residual[i], info.slack[i])  # fmt: skip


def _filter_cases(kind: str) -> list[Case]:
    cases = []
    rows = [(label, filt, _filter_rows(filt, sc, 900 + k)) for k, (label, filt, sc) in enumerate(_filters())]
    for label, filt, (X, Ze, Unom, V, G, Uze) in rows[:3]:
        rows.append((f"{label}, overflowing nominals", filt, (X, Ze, _overflowing(Unom, Uze), V, G, Uze)))
    for label, filt, (X, Ze, Unom, V, G, Uze) in rows:
        if kind == "prepared":
            relax = np.where(np.arange(len(X)) % 3 == 0, 2.0, 0.0)

            def batch(filt=filt, X=X, Unom=Unom, V=V, G=G, Uze=Uze, relax=relax):
                U, info = filter_batch_prepared(filt, X, Unom, V, G, Uze, relax)
                return [_filter_result_row(U[i], info, i) for i in range(len(X))]

            def scalar(i, filt=filt, X=X, Unom=Unom, V=V, G=G, Uze=Uze, relax=relax):
                o = filt.filter_prepared(X[i], Unom[i], float(V[i]), G[i], Uze[i], float(relax[i]))
                return (
                    o.u,
                    o.status,
                    bool(o.active),
                    bool(o.fallback),
                    o.code,
                    o.reason,
                    o.residual,
                    o.slack,
                )
        else:
            call = filt.filter_batch if kind == "method" else functools.partial(filter_batch, filt)

            def batch(call=call, X=X, Ze=Ze, Unom=Unom):
                U, info = call(X, Ze, Unom)
                return [_filter_result_row(U[i], info, i) for i in range(len(X))]

            def scalar(i, filt=filt, X=X, Ze=Ze, Unom=Unom):
                u, si = filt.solve(X[i], Ze[i], Unom[i])
                return (
                    u,
                    si.status,
                    bool(si.active),
                    bool(si.fallback),
                    si.code,
                    si.reason,
                    si.residual,
                    si.slack,
                )

        # The QP's own scale: |u| <= |nu| + |b| (a nominal near the overflow bound, 1e15, is solved to
        # the backend's accuracy relative to it).
        scale = np.maximum(100.0, np.hypot(Unom[:, 0], Unom[:, 1]))
        cases.append(Case(label, len(X), batch, scalar, owner=filt, scale=scale))
    return cases


def _decay_cases() -> list[Case]:
    cases = []
    for k, (label, filt, sc) in enumerate(_filters()):
        X, _, _, V, G, Uze = _filter_rows(filt, sc, 950 + k)
        Lf, Lg = filt.system.lie_derivatives_batch(X, G)
        lg_uze = np.einsum("ij,ij->i", Lg, Uze)

        def batch(filt=filt, V=V, Lf=Lf, lg_uze=lg_uze):
            return [(a,) for a in np.broadcast_to(filt.decay_batch(V, Lf, lg_uze), V.shape)]

        def scalar(i, filt=filt, V=V, Lf=Lf, Lg=Lg, Uze=Uze):
            return (filt.decay(float(V[i]), float(Lf[i]), Lg[i], Uze[i]),)

        cases.append(Case(label, len(V), batch, scalar, owner=filt, scale=1e3))
    return cases


# ---------------------------------------------------------------------------
# The path, and the simulators
# ---------------------------------------------------------------------------
def _path_cases() -> list[Case]:
    cases = []
    for label, path in (
        ("paper", mn.Path.paper()),
        ("3-D", mn.Path(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 2.0], [0.0, 2.0, 2.0]]))),
    ):
        T = path.length
        t = np.concatenate(
            [[-1.0, 0.0, T, T + 1.0, 2.0 * T], path.breaks, path.breaks + 1e-9, [0.3 * T, 0.71 * T]]
        )

        def batch(path=path, t=t):
            return [(z,) for z in path(t)]

        def scalar(i, path=path, t=t):
            return (path(float(t[i])),)

        cases.append(Case(label, len(t), batch, scalar, owner=path, scale=10.0))
    return cases


def _simulate_cases() -> list[Case]:
    sc = _scene("double_integrator")
    ctrl = _ctrl("double_integrator:cf")
    X0 = np.array([sc.x0, [0.2, 0.1, 0.5, 0.0], [1.0, 0.6, 0.0, -0.3]], dtype=float)
    dt, t_final = 0.05, 0.4

    def batch():
        bt = mn.simulate_batch(ctrl, X0, t_final, dt, sample_dt=dt)
        return [(bt.t, bt.x[i], bt.u[i], bt.tau[i], bt.V[i], bt.d[i], bt.x_final[i]) for i in range(len(X0))]

    def scalar(i):
        tr = mn.simulate(ctrl, X0[i], t_final, dt=dt, sample_dt=dt)
        k = np.searchsorted(tr.t, np.linspace(0.0, t_final, round(t_final / dt) + 1) - 1e-12)
        return (tr.t[k], tr.x[k], tr.u[k], tr.tau[k], tr.V[k], tr.d[k], tr.x[-1])

    return [Case("paper DI, closed form", len(X0), batch, scalar, owner=None, scale=10.0)]


# ---------------------------------------------------------------------------
# THE REGISTRY: twin -> (its scalar original, the builder of its cases)
# ---------------------------------------------------------------------------
def _sys(cls, method):
    return (f"{cls}.{method}", functools.partial(_system_cases, cls, method))


TWINS: dict[str, tuple[str, Callable[[], list[Case]]]] = {
    # systems (mininav/model/systems.py): the shipped vectorized maths and the base class's loops
    **{
        f"{cls}.{method}_batch": _sys(cls, method)
        for cls, methods in (
            (
                "ControlAffineSystem",
                ("h", "f", "g", "dynamics", "lie_derivatives", "hold_states", "hold_speeds", "rest_input"),
            ),
            ("LinearSystem", ("h", "f", "g", "dynamics", "lie_derivatives")),
            ("DoubleIntegrator", ("h", "f", "dynamics", "lie_derivatives")),
            ("Unicycle", ("h", "f", "g", "lie_derivatives", "hold_states", "hold_speeds", "rest_input")),
            ("ExtendedUnicycle", ("h", "f", "g", "lie_derivatives")),
        )
        for method in methods
    },
    # certificates (mininav/model/certificates/)
    "Certificate.evaluate_batch": ("Certificate.evaluate", functools.partial(_evaluate_cases, "Certificate")),
    "Certificate.alpha3_batch": ("Certificate.alpha3", functools.partial(_alpha3_cases, "Certificate")),
    "QuadraticCertificate.evaluate_batch": (
        "QuadraticCertificate.evaluate",
        functools.partial(_evaluate_cases, "QuadraticCertificate"),
    ),
    "QuadraticCertificate.value_batch": (
        "QuadraticCertificate.evaluate",
        functools.partial(_evaluate_cases, "QuadraticCertificate", value_only=True),
    ),
    "QuadraticCertificate.alpha3_batch": (
        "QuadraticCertificate.alpha3",
        functools.partial(_alpha3_cases, "QuadraticCertificate"),
    ),
    "UnicycleCertificate.evaluate_batch": (
        "UnicycleCertificate.evaluate",
        functools.partial(_evaluate_cases, "UnicycleCertificate"),
    ),
    "UnicycleCertificate.value_batch": (
        "UnicycleCertificate.evaluate",
        functools.partial(_evaluate_cases, "UnicycleCertificate", value_only=True),
    ),
    "UnicycleCertificate.radial_level_batch": (
        "UnicycleCertificate.radial_level",
        functools.partial(_radial_cases, "UnicycleCertificate"),
    ),
    "ExtendedUnicycleCertificate.radial_level_batch": (
        "ExtendedUnicycleCertificate.radial_level",
        functools.partial(_radial_cases, "ExtendedUnicycleCertificate"),
    ),
    "ExtendedUnicycleCertificate.evaluate_batch": (
        "ExtendedUnicycleCertificate.evaluate",
        functools.partial(_evaluate_cases, "ExtendedUnicycleCertificate"),
    ),
    # safe levels (mininav/core/safety.py)
    "SafeLevel.batch": ("SafeLevel.__call__", functools.partial(_level_cases, "SafeLevel")),
    "RadialLevel.batch": ("RadialLevel.__call__", functools.partial(_level_cases, "RadialLevel")),
    "BoxCappedLevel.batch": ("BoxCappedLevel.__call__", functools.partial(_level_cases, "BoxCappedLevel")),
    # the governor (mininav/core/governor.py)
    "Governor.rate_batch": ("Governor.rate", _rate_cases),
    "Governor.step_batch": ("Governor.step", _step_cases),
    "Governor.advance": ("Governor.advance (on floats)", _advance_cases),
    # the nominal (mininav/core/nominal.py)
    "CheckedNominal.batch": ("CheckedNominal.__call__", _nominal_cases),
    # the hold (mininav/model/discrete.py)
    **{
        f"HoldModel.{m}_batch": (f"HoldModel.{m}", functools.partial(_hold_cases, m))
        for m in ("states", "next_state", "speeds", "clearance", "end_clearance")
    },
    # the sampled design (mininav/core/sampled.py)
    "SampledDesign.hold_check_batch": ("SampledDesign.hold_check", _hold_check_cases),
    "SampledDesign.finish_batch": ("SampledDesign.finish", _finish_cases),
    # the controller (mininav/core/controller.py)
    "PathFollowingController.step_batch": ("PathFollowingController.step", _step_batch_cases),
    "PathFollowingController.control_batch": ("PathFollowingController.control", _control_batch_cases),
    "PathFollowingController.floor_relaxation_batch": (
        "PathFollowingController.floor_relaxation",
        _floor_cases,
    ),
    # the filter (mininav/filter/)
    "MinimallyInvasiveFilter.filter_batch": (
        "MinimallyInvasiveFilter.solve",
        functools.partial(_filter_cases, "method"),
    ),
    "filter_batch": ("MinimallyInvasiveFilter.solve", functools.partial(_filter_cases, "function")),
    "filter_batch_prepared": (
        "MinimallyInvasiveFilter.filter_prepared",
        functools.partial(_filter_cases, "prepared"),
    ),
    "MinimallyInvasiveFilter.decay_batch": ("MinimallyInvasiveFilter.decay", _decay_cases),
    # the path (mininav/geometry/path.py): an array of arc lengths against one float at a time
    "Path.__call__": ("Path.__call__ (on a float)", _path_cases),
    # the simulators (mininav/sim/batch.py against mininav/sim/sampled.py)
    "simulate_batch": ("simulate (dt=)", _simulate_cases),
}

#: Public ``*_batch`` / ``batch`` names that are not twins of a scalar original, each with its reason.
NOT_TWINS: dict[str, str] = {
    "HoldModel.end_speeds_batch": (
        "the speed bound L of end_clearance_batch (a registered twin), which the scalar end_clearance "
        "computes inline on the sampled hot path; its own bound is tested in tests/test_hold_capability.py"
    ),
}

#: Cases whose twin disagrees with its original beyond rounding (defects): {(twin, case label): reason}.
#: The equivalence test skips them and :func:`test_known_mismatch` runs each as an
#: ``xfail(strict=True)``, so the defect stays visible and its fix is noticed (then remove the entry).
KNOWN_MISMATCHES: dict[tuple[str, str], str] = {}


# ---------------------------------------------------------------------------
# The equivalence test
# ---------------------------------------------------------------------------
def _build(name: str) -> list[Case]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mn.MininavWarning)
        return TWINS[name][1]()


@pytest.mark.parametrize("name", list(TWINS))
def test_twin_gives_its_originals_answers_row_by_row(name):
    cases = _build(name)
    assert cases, f"{name}: no cases"
    labels = [c.label for c in cases]
    assert len(set(labels)) == len(labels), f"{name}: two cases share a label: {labels}"
    known = {label for twin, label in KNOWN_MISMATCHES if twin == name}
    assert known <= set(labels), (
        f"{name}: KNOWN_MISMATCHES names cases it has not: {sorted(known - set(labels))}"
    )
    if "." in name:  # the registered definition runs, not only an override or a parent's
        cls_name, attr = name.rsplit(".", 1)
        resolved = {_resolve(type(c.owner), attr) for c in cases if c.owner is not None}
        assert cls_name in resolved, f"{name}: no case runs {cls_name}.{attr} (they run {sorted(resolved)})"
    for case in cases:
        if case.label not in known:
            _run(case)


@pytest.mark.parametrize(
    "name, label",
    [
        pytest.param(name, label, marks=pytest.mark.xfail(strict=True, reason=reason), id=f"{name}: {label}")
        for (name, label), reason in KNOWN_MISMATCHES.items()
    ],
)
def test_known_mismatch(name, label):
    (case,) = [c for c in _build(name) if c.label == label]
    _run(case)


def _resolve(cls: type, attr: str) -> str:
    for klass in cls.__mro__:
        if attr in vars(klass):
            return klass.__qualname__
    return "?"


# ---------------------------------------------------------------------------
# Discovery: every public twin of the package is in the registry
# ---------------------------------------------------------------------------
def _is_twin_name(name: str) -> bool:
    return not name.startswith("_") and (name == "batch" or name.endswith("_batch"))


def twins_in(modules) -> set[str]:
    """The public ``*_batch`` / ``batch`` functions and methods defined in ``modules``: a function as
    its name, a method as ``"Class.method"``, on classes defined in that module (``__module__``)."""
    found = set()
    for module in modules:
        mod = module.__name__
        for name, obj in vars(module).items():
            if name.startswith("_") or not str(getattr(obj, "__module__", "")).startswith("mininav"):
                continue
            if getattr(obj, "__module__", None) != mod:
                continue  # re-exported from elsewhere: counted where it is defined
            if inspect.isfunction(obj) and _is_twin_name(name):
                found.add(name)
            elif inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if _is_twin_name(attr) and (
                        callable(member) or isinstance(member, (staticmethod, classmethod))
                    ):
                        found.add(f"{obj.__qualname__}.{attr}")
    return found


def untested_twins(modules) -> set[str]:
    """The twins in ``modules`` with neither a registry entry nor a reason in :data:`NOT_TWINS`."""
    return twins_in(modules) - set(TWINS) - set(NOT_TWINS)


@functools.cache
def mininav_modules() -> tuple[types.ModuleType, ...]:
    """Every module of mininav but ``mininav.tools`` (the command line, sweeps, the benchmark) and
    ``__main__``; an integration whose optional dependency is not installed is skipped."""
    modules = [mn]
    for info in pkgutil.iter_modules(mn.__path__, "mininav."):
        if info.name in ("mininav.tools", "mininav.__main__"):
            continue
        names = [info.name]
        if info.ispkg:
            module = _import(info.name)
            if module is None:
                continue
            modules.append(module)
            names = [sub.name for sub in pkgutil.walk_packages(module.__path__, info.name + ".")]
        for name in names:
            if name.rsplit(".", 1)[-1] == "__main__":
                continue
            module = _import(name)
            if module is not None:
                modules.append(module)
    return tuple(modules)


def _import(name: str):
    try:
        return importlib.import_module(name)
    except ImportError as exc:  # an optional extra that is not installed (gymnasium, control, ...)
        if exc.name is not None and not exc.name.startswith("mininav"):
            return None
        raise


def test_every_public_twin_is_registered_or_explained():
    modules = mininav_modules()
    assert {"mininav.core.governor", "mininav.model.discrete", "mininav.filter.batch"} <= {
        m.__name__ for m in modules
    }
    assert not any(m.__name__.startswith("mininav.tools") for m in modules)
    missing = untested_twins(modules)
    assert not missing, (
        f"batched twins without an entry in tests/test_twins.py TWINS (or a reason in NOT_TWINS): "
        f"{sorted(missing)}"
    )
    # ... and no entry outlives its twin (renamed or removed): a registered *_batch / batch exists
    found = twins_in(modules)
    stale = {
        k for k in (set(TWINS) | set(NOT_TWINS)) if _is_twin_name(k.rsplit(".", 1)[-1]) and k not in found
    }
    assert not stale, f"registry entries whose twin is gone: {sorted(stale)}"


def test_discovery_reports_a_new_twin_without_an_entry():
    fake = types.ModuleType("mininav._fake_stage")

    def helper_batch(X):
        return X

    helper_batch.__module__ = fake.__name__
    Stage = type(
        "Stage",
        (),
        {
            "__module__": fake.__name__,
            "foo_batch": lambda self, X: X,
            "batch": lambda self, X: X,
            "foo": None,
        },
    )
    Stage.__qualname__ = "Stage"
    Elsewhere = type("Elsewhere", (), {"__module__": "mininav.other", "bar_batch": lambda self, X: X})
    fake.Stage, fake.helper_batch, fake.Elsewhere = Stage, helper_batch, Elsewhere
    fake._private_batch = helper_batch
    assert untested_twins([fake]) == {"Stage.foo_batch", "Stage.batch", "helper_batch"}
    # a registered name is not reported
    Governor_ = type("Governor", (), {"__module__": fake.__name__, "rate_batch": lambda self: None})
    fake2 = types.ModuleType("mininav._fake_stage")
    fake2.Governor = Governor_
    assert untested_twins([fake2]) == set()
