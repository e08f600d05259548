"""The unicycle pairs: eqs. 12-14 (NOTES E4) and the extended unicycle's (Sec. IV-C, NOTES E5, E6)."""

from __future__ import annotations

import math

import numpy as np

from ..._validation import inherits, positive
from ...errors import InvalidArgumentError
from ..systems import ExtendedUnicycle, Unicycle, register_default_certificate
from .base import Certificate

__all__ = ["UnicycleCertificate", "ExtendedUnicycleCertificate", "unicycle_radial_level"]

_P1 = np.array([[1.0, 1.0], [1.0, 2.0]])
_P1_MAX = float(np.linalg.eigvalsh(_P1)[-1])


def _zbar(e1, e2, c, s):
    """``zb = -R(theta)' (z - ze)`` (eq. 14), elementwise on arrays or floats."""
    return -(c * e1 + s * e2), s * e1 - c * e2


def _p3(v):
    """``v**3``: ``pow`` on scalars (as always), two products on arrays (numpy's power is ~100x slower)."""
    return v * v * v if type(v) is np.ndarray else v**3


def _p4(v):
    """``v**4``, the same way as :func:`_p3`."""
    if type(v) is np.ndarray:
        v2 = v * v
        return v2 * v2
    return v**4


def _unicycle_V(b1, b2):
    """``V = 1/2 zb' P1 zb + 1/4 zb1^4 + 1/4 zb2^4`` (eq. 12 with E4's squares)."""
    return 0.5 * (b1 * b1 + 2.0 * b1 * b2 + 2.0 * b2 * b2) + 0.25 * (_p4(b1) + _p4(b2))


def _unicycle_pair(e1, e2, c, s, gain):
    """``(V, grad V, u)`` of the unicycle pair (eqs. 12-14, E4), as tuples of floats or of arrays.

    ``e = z - ze`` and ``(c, s) = (cos theta, sin theta)``; the gradient is in
    ``[p1, p2, theta]``.  Plain arithmetic: one state or many rows alike.
    """
    b1, b2 = _zbar(e1, e2, c, s)
    g1 = b1 + b2 + _p3(b1)
    g2 = b1 + 2.0 * b2 + _p3(b2)
    grad = (-(c * g1 - s * g2), -(s * g1 + c * g2), g1 * b2 - g2 * b1)
    u = (gain * (b1 * b2 * b2 + 1.25 * _p3(b1) + _p3(b2)), gain * b1 * b2)
    return _unicycle_V(b1, b2), grad, u


def _extended_pair(e1, e2, c, s, v, w, gain, k, certified, mu=1.0):
    """``(W, grad W, u)`` of the extended unicycle (Sec. IV-C; E5), as tuples of floats or of arrays.

    ``W = V + mu/2 |e|^2`` with ``e = (v - u1, w - u2)``; the law is the certified
    backstepping one, or the printed one when ``certified`` is False (the paper's ``mu = 1``).
    Along the motion ``dV/dt = Vdot(u1, u2) - g1 e1 + (g1 zb2 - g2 zb1) e2``, so the backstepping law
    ``a = du1/dt + g1/mu - k e1``, ``q = du2/dt - (g1 zb2 - g2 zb1)/mu - k e2`` gives
    ``dW/dt = Vdot(u1, u2) - mu k |e|^2``.
    """
    b1, b2 = _zbar(e1, e2, c, s)
    u1 = gain * (b1 * b2 * b2 + 1.25 * _p3(b1) + _p3(b2))
    u2 = gain * b1 * b2
    e1, e2 = v - u1, w - u2
    g1 = b1 + b2 + _p3(b1)
    g2 = b1 + 2.0 * b2 + _p3(b2)
    # Jacobian of (u1, u2) with respect to zb.
    j11 = gain * (b2 * b2 + 3.75 * b1 * b1)
    j12 = gain * (2.0 * b1 * b2 + 3.0 * b2 * b2)
    j21, j22 = gain * b2, gain * b1
    # d zb / dt along the actual (v, w).
    db1, db2 = w * b2 - v, -w * b1
    du1 = j11 * db1 + j12 * db2
    du2 = j21 * db1 + j22 * db2
    W = _unicycle_V(b1, b2) + 0.5 * mu * (e1 * e1 + e2 * e2)
    # dW/dzb = g - mu Ju' e ; dzb/dz = -R', dzb/dtheta = (zb2, -zb1).
    h1 = g1 - mu * (j11 * e1 + j21 * e2)
    h2 = g2 - mu * (j12 * e1 + j22 * e2)
    grad = (-(c * h1 - s * h2), -(s * h1 + c * h2), h1 * b2 - h2 * b1, mu * e1, mu * e2)
    if certified:
        u = (du1 + g1 / mu - k * e1, du2 - (g1 * b2 - g2 * b1) / mu - k * e2)
    else:
        u = (du1 - e1, du2 - e2)
    return W, grad, u


_PSI_LO = 1.5 * math.pi  # h'(psi) < 0 here for every r > 0
_PSI_HI = 2.0 * math.pi - math.atan(2.0)  # the quadratic's minimizer: h'(psi) > 0 here for every r > 0


def _radial_scalar(r: float) -> float:
    """``g(r)`` for one radius: safeguarded Newton on ``h'(psi) = 0`` over the bracket."""
    if r <= 0.0:
        return 0.0
    r2 = r * r
    r4 = r2 * r2
    lo, hi = _PSI_LO, _PSI_HI
    ps = 0.5 * (lo + hi)
    cos, sin = math.cos, math.sin
    for _ in range(60):
        c1, s1, c2, s2 = cos(ps), sin(ps), cos(2.0 * ps), sin(2.0 * ps)
        d1 = 0.5 * r2 * (0.5 * s1 + c1) - 0.125 * r4 * s2
        d2 = 0.5 * r2 * (0.5 * c1 - s1) - 0.25 * r4 * c2
        if d2 > 0.0:
            step = d1 / d2
            if abs(step) <= 1e-9:  # Newton converges quadratically: g is exact to rounding
                ps -= step
                break
        if d1 > 0.0:
            hi = ps
        else:
            lo = ps
        nxt = ps - d1 / d2 if d2 > 0.0 else 0.5 * (lo + hi)
        if not lo < nxt < hi:
            nxt = 0.5 * (lo + hi)
        ps = nxt
    return 0.5 * r2 * (1.5 - 0.5 * cos(ps) + sin(ps)) + 0.25 * r4 * (0.75 + 0.25 * cos(2.0 * ps))


def unicycle_radial_level(r):
    """Heading-free level ``g(r) = min over phi of V`` at ``|zb| = r`` (NOTES E6).

    With ``zb = r (cos phi, sin phi)``, ``zb' P1 zb = r^2 (3/2 - 1/2 cos 2phi + sin 2phi)``
    and ``zb1^4 + zb2^4 = r^4 (3/4 + 1/4 cos 4phi)``.  In ``psi = 2 phi`` the
    global minimizer lies in ``[3 pi/2, 2 pi - atan 2]`` for every ``r`` (the
    derivative is negative at the left end and positive at the right end),
    where a safeguarded Newton iteration finds it to machine precision.
    ``g`` is increasing, and ``g(0.3) = 0.0184``.
    """
    if type(r) is float or isinstance(r, (int, np.floating)):
        return _radial_scalar(float(r))
    r = np.asarray(r, dtype=float)
    if r.size <= _SMALL:  # a few radii: the scalar iteration each (a masked array loop costs ~0.1 ms a call)
        return np.array([_radial_scalar(v) for v in r.reshape(-1).tolist()]).reshape(r.shape)
    return _radial_array(r)


#: Arrays of at most this many radii are solved radius by radius (:func:`unicycle_radial_level`).
_SMALL = 24


def _radial_level_batch(r) -> np.ndarray:
    """:func:`unicycle_radial_level` over an array of radii, each Newton iteration started at the
    minimizer interpolated from a table (two or three iterations instead of four to six).

    ``h(psi)`` is strictly convex on the bracket for every ``r`` (``h'' >= 0.15 (r^2 + r^4)``,
    checked on 2000 radii from 1e-4 to 1e4 and 20001 angles), so its minimizer is unique and any
    start in the bracket reaches it: the same ``g``, to rounding.
    """
    r = np.asarray(r, dtype=float)
    if r.size <= _SMALL:
        return unicycle_radial_level(r)
    return _radial_array(r, start=_psi_guess(r))


def _psi_guess(r: np.ndarray) -> np.ndarray:
    """The minimizer ``psi(r)`` interpolated in ``log r`` from a table of 961 radii (built once): within
    6e-6 of it on 0.01 to 0.5 m, so that two Newton steps meet the stopping rule."""
    global _GUESS
    if _GUESS is None:
        radii = np.geomspace(1e-4, 1e4, 961)
        _GUESS = (np.log(radii), _radial_array(radii, psi=True)[1])
    with np.errstate(divide="ignore"):
        return np.interp(np.log(np.where(r > 0.0, r, 1e-4)), *_GUESS)


_GUESS: tuple[np.ndarray, np.ndarray] | None = None


def _radial_array(r: np.ndarray, start=None, psi: bool = False):
    """:func:`_radial_scalar` over an array: the same safeguarded Newton, every radius at once
    (the rows still iterating are masked; each stops where the scalar one stops).  ``start``
    (r's shape): where each iteration starts (clipped to the bracket; default its midpoint, as the
    scalar one).  ``psi``: also return the minimizers, ``(g, psi)``."""
    shape = r.shape
    r = r.reshape(-1)
    out = np.zeros(r.shape)
    live = np.flatnonzero(r > 0.0)
    if not len(live):
        return (out.reshape(shape), np.full(r.shape, np.nan)) if psi else out.reshape(shape)
    rr = r[live]
    r2 = rr * rr
    r4 = r2 * r2
    lo = np.full(len(live), _PSI_LO)
    hi = np.full(len(live), _PSI_HI)
    if start is None:
        ps = 0.5 * (lo + hi)
    else:
        ps = np.clip(np.asarray(start, dtype=float).reshape(-1)[live], _PSI_LO, _PSI_HI)
    todo = np.arange(len(live))
    for _ in range(60):
        p, a2, a4 = ps[todo], r2[todo], r4[todo]
        c1, s1, c2, s2 = np.cos(p), np.sin(p), np.cos(2.0 * p), np.sin(2.0 * p)
        d1 = 0.5 * a2 * (0.5 * s1 + c1) - 0.125 * a4 * s2
        d2 = 0.5 * a2 * (0.5 * c1 - s1) - 0.25 * a4 * c2
        pos = d2 > 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(pos, d1 / np.where(pos, d2, 1.0), np.inf)
        done = pos & (np.abs(step) <= 1e-9)
        ps[todo[done]] = p[done] - step[done]
        go = ~done
        t, p, d1 = todo[go], p[go], d1[go]
        up = d1 > 0.0
        hi[t[up]] = p[up]
        lo[t[~up]] = p[~up]
        mid = 0.5 * (lo[t] + hi[t])
        nxt = np.where(pos[go], p - step[go], mid)
        nxt = np.where((lo[t] < nxt) & (nxt < hi[t]), nxt, mid)
        ps[t] = nxt
        todo = t
        if not len(todo):
            break
    out[live] = 0.5 * r2 * (1.5 - 0.5 * np.cos(ps) + np.sin(ps)) + 0.25 * r4 * (
        0.75 + 0.25 * np.cos(2.0 * ps)
    )
    if psi:
        angles = np.full(r.shape, np.nan)
        angles[live] = ps
        return out.reshape(shape), angles.reshape(shape)
    return out.reshape(shape)


def _law_terms(b1, b2, extended: bool, gain: float, k: float, mu: float = 1.0):
    """The explicit law at ``zb`` as ``c0 + M e`` (affine in the velocity error ``e``), and ``V(zb)``.

    Heading-free: the law depends on the position error only through ``zb``
    (take ``theta = 0``, so that ``z - ze = -zb``).  The kinematic law has no ``e`` (``M = 0``).
    """
    one, zero = np.ones_like(b1), np.zeros_like(b1)
    if not extended:
        _, _, u = _unicycle_pair(-b1, -b2, one, zero, gain)
        return np.stack(u), np.zeros((2, 2) + b1.shape), _unicycle_V(b1, b2)
    u1 = gain * (b1 * b2 * b2 + 1.25 * b1**3 + b2**3)
    u2 = gain * b1 * b2
    laws = []
    for e1, e2 in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)):
        _, _, u = _extended_pair(-b1, -b2, one, zero, u1 + e1, u2 + e2, gain, k, True, mu)
        laws.append(np.stack(u))
    c0 = laws[0]
    M = np.stack([laws[1] - c0, laws[2] - c0], axis=1)  # M[i, j] = d u_i / d e_j
    return c0, M, _unicycle_V(b1, b2)


def _reach_level(c0, M, V, margin, mu: float = 1.0):
    """``V(zb) + mu/2 rho_i(zb)^2``: the smallest level ``W`` at ``zb`` where ``|u_i|`` reaches ``margin_i``.

    ``rho_i = max(0, margin_i - |c0_i|) / |M_i|`` is the smallest ``|e|`` with
    ``|c0_i + M_i e| >= margin_i`` (an affine function of ``e``).
    """
    out = np.full(V.shape, np.inf)
    for i in range(2):
        gap = np.maximum(0.0, margin[i] - np.abs(c0[i]))
        mn = np.hypot(M[i, 0], M[i, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = np.where(gap <= 0.0, 0.0, np.where(mn > 0.0, gap / np.where(mn > 0.0, mn, 1.0), np.inf))
        out = np.minimum(out, V + 0.5 * mu * (rho * rho))
    return out


#: The computed box level is shrunk by this factor: a conservative margin over the sampling error.
_BOX_SAFETY = 0.98


def unicycle_box_level(
    margin, extended: bool = False, gain: float = 20.0, k: float = 1.0, mu: float = 1.0
) -> float:
    """The largest level ``d`` with ``|u_i| <= margin_i`` on all of ``{V <= d}`` (``{W <= d}``), numerically.

    ``d_box = min_i inf over zb of [V(zb) + mu/2 rho_i(zb)^2]`` (see :func:`_reach_level`;
    ``rho_i = 0`` for the kinematic law): every state of a smaller level has
    ``|u_i| < margin_i``.  For the kinematic law the infimum is a minimum over
    directions of a closed form (:func:`_kinematic_box_level`); for the
    extended one it is taken on a polar grid of ``zb``
    (360 directions x 200 log-spaced radii in ``[1e-4, 100]``), refined on a
    61 x 61 grid around the best point, and the result is multiplied by 0.98,
    a margin far above the sampling error of the refined grid (the function is
    smooth; its relative error there is ~1e-5).  It depends on the margins
    and the gains only, not on ``z_e`` (``u_e = 0``).
    """
    margin = np.asarray(margin, dtype=float)
    if np.any(margin <= 0.0):
        return 0.0
    if np.all(np.isinf(margin)):
        return math.inf
    key = (tuple(margin.tolist()), bool(extended), float(gain), float(k), float(mu))
    if key in _BOX_LEVELS:
        return _BOX_LEVELS[key]
    if not extended:
        out = _BOX_LEVELS[key] = _BOX_SAFETY * _kinematic_box_level(margin, gain)
        return out
    phi = np.linspace(0.0, 2.0 * math.pi, 360, endpoint=False)
    r = np.geomspace(1e-4, 100.0, 200)
    P, R = np.meshgrid(phi, r, indexing="ij")
    c0, M, V = _law_terms(R * np.cos(P), R * np.sin(P), extended, gain, k, mu)
    F = _reach_level(c0, M, V, margin, mu)
    i, j = np.unravel_index(int(np.argmin(F)), F.shape)
    best = float(F[i, j])
    if not math.isfinite(best):
        return math.inf
    dphi, lr = phi[1] - phi[0], math.log(r[1] / r[0])
    p2, r2 = np.meshgrid(
        phi[i] + np.linspace(-dphi, dphi, 61), r[j] * np.exp(np.linspace(-lr, lr, 61)), indexing="ij"
    )
    c0, M, V = _law_terms(r2 * np.cos(p2), r2 * np.sin(p2), extended, gain, k, mu)
    F2 = _reach_level(c0, M, V, margin, mu)
    out = _BOX_LEVELS[key] = _BOX_SAFETY * min(best, float(np.min(F2)))
    return out


_BOX_LEVELS: dict[tuple, float] = {}  # (margins, extended, gain, k, mu) -> d_box


def _kinematic_box_level(margin, gain: float) -> float:
    """``min over phi and i of V(r_i(phi), phi)``: along each ray ``zb = r (cos phi, sin phi)`` the law
    ``u1 = gain r^3 (c s^2 + 5/4 c^3 + s^3)``, ``u2 = gain r^2 c s`` grows with ``r``, and reaches
    ``margin_i`` at ``r_i(phi)`` in closed form.  The minimum over 20000 directions is refined by
    golden-section search on the best bracket."""

    def level(phi):
        c, s = np.cos(phi), np.sin(phi)
        p1, p2 = np.abs(c * s * s + 1.25 * c**3 + s**3), np.abs(c * s)
        with np.errstate(divide="ignore"):
            r1 = np.where(p1 > 0, np.cbrt(margin[0] / (gain * np.where(p1 > 0, p1, 1.0))), np.inf)
            r2 = np.where(p2 > 0, np.sqrt(margin[1] / (gain * np.where(p2 > 0, p2, 1.0))), np.inf)
        r = np.minimum(r1, r2)
        with np.errstate(invalid="ignore"):
            v = _unicycle_V(r * c, r * s)
        return np.where(np.isfinite(r), v, np.inf)

    phi = np.linspace(0.0, 2.0 * math.pi, 20000, endpoint=False)
    F = level(phi)
    i = int(np.argmin(F))
    best = float(F[i])
    if not math.isfinite(best):
        return math.inf
    h = phi[1] - phi[0]
    a, b = phi[i] - h, phi[i] + h
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    for _ in range(60):
        c1, c2 = b - g * (b - a), a + g * (b - a)
        if float(level(np.array([c1]))[0]) < float(level(np.array([c2]))[0]):
            b = c2
        else:
            a = c1
    return min(best, float(level(np.array([0.5 * (a + b)]))[0]))


class _UnicycleEta:
    """The projection shared by the unicycle and the extended unicycle (eqs. 29, 30)."""

    def eta(self, q, ze, x):
        """``eta_ze([q, theta]) = V_ze([q, theta])`` at the state's heading (eq. 30)."""
        q = np.atleast_2d(q)
        c, s = math.cos(x[2]), math.sin(x[2])
        b1, b2 = _zbar(q[:, 0] - ze[0], q[:, 1] - ze[1], c, s)
        return _unicycle_V(b1, b2)

    def eta_lipschitz(self, rho):
        """``|grad_q V| = |P1 zb + zb^3| <= lambda_max(P1) rho + rho^3``."""
        rho = np.asarray(rho)
        return _P1_MAX * rho + rho**3

    def radial_level(self, r):
        """The heading-free level of NOTES E6 (``d_rot``)."""
        return unicycle_radial_level(r)

    def _radial_batch(self, r):
        """:meth:`radial_level` over an array of radii, started near each minimizer
        (:func:`_radial_level_batch`): the same level to rounding, in fewer iterations."""
        if not inherits(self, _UnicycleEta, "radial_level"):
            return np.asarray(self.radial_level(np.asarray(r, dtype=float)), dtype=float)
        return _radial_level_batch(r)

    def box_level(self, ze, lb, ub):
        """The level below which the law stays in ``[lb, ub]`` (:func:`unicycle_box_level`; ``u_e = 0``).

        Computed once per box and cached: it does not depend on ``ze``.
        """
        key = (tuple(np.asarray(lb, dtype=float).tolist()), tuple(np.asarray(ub, dtype=float).tolist()))
        cache = self.__dict__.setdefault("_box_cache", {})
        if key not in cache:
            margin = np.minimum(np.asarray(ub, dtype=float), -np.asarray(lb, dtype=float))
            extended = isinstance(self, ExtendedUnicycleCertificate)
            cache[key] = (
                0.0
                if extended and not self.certified
                else unicycle_box_level(
                    margin, extended, self.gain, getattr(self, "k", 1.0), getattr(self, "mu", 1.0)
                )
            )
        return cache[key]


#: ``max |c s^2 + 5/4 c^3 + s^3|`` over the unit circle (``c, s = cos phi, sin phi``): 1.25, at phi = 0,
#: found on 2e6 angles; plus the grid's Lipschitz margin (|d/dphi| <= 9.75, spacing 3.2e-6): 1.2501.
_CUBIC_MAX = 1.2501


class UnicycleCertificate(_UnicycleEta, Certificate):
    """The kinematic unicycle pair: V of eq. (12) (NOTES E4) and the law (13).

    ``V = 1/2 zb' P1 zb + 1/4 zb1^4 + 1/4 zb2^4`` with ``zb = -R(theta)'(z - ze)``
    and ``u = gain [zb1 zb2^2 + 5/4 zb1^3 + zb2^3, zb1 zb2]`` (the paper uses gain 20).
    """

    certified = True  # by its maths: eq. (8) with alpha3 of Example 4 (NOTES E4)

    def radial_level_batch(self, r):
        """:meth:`radial_level` (NOTES E6) over an array of radii, in fewer iterations (the same level to
        rounding)."""
        return self._radial_batch(r)

    def __init__(self, gain: float = 20.0) -> None:
        self.system = Unicycle()
        self.gain = positive("gain", gain)

    def evaluate(self, x, ze):
        """V (eq. 12, E4), its gradient in ``[p1, p2, theta]`` and the law (13)."""
        c, s = math.cos(x[2]), math.sin(x[2])
        V, grad, u = _unicycle_pair(x[0] - ze[0], x[1] - ze[1], c, s, self.gain)
        return V, np.array(grad), np.array(u)

    def evaluate_batch(self, X, Ze):
        """:meth:`evaluate` over the rows of ``X`` (N, 3) and ``Ze`` (N, 2), with the same maths."""
        if not inherits(self, UnicycleCertificate, "evaluate"):
            return super().evaluate_batch(X, Ze)
        c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
        V, grad, u = _unicycle_pair(X[:, 0] - Ze[:, 0], X[:, 1] - Ze[:, 1], c, s, self.gain)
        return V, np.stack(grad, axis=1), np.stack(u, axis=1)

    def value_batch(self, X, Ze):
        """``V`` (eq. 12, E4) alone over the rows: :meth:`evaluate_batch`'s first answer, the same floats,
        without the gradient and the law (the batched governor's test evaluates only ``V``)."""
        if not inherits(self, UnicycleCertificate, "evaluate", "evaluate_batch"):
            return self.evaluate_batch(X, Ze)[0]
        b1, b2 = _zbar(X[:, 0] - Ze[:, 0], X[:, 1] - Ze[:, 1], np.cos(X[:, 2]), np.sin(X[:, 2]))
        return _unicycle_V(b1, b2)

    def output_speed_bound(self):
        """``vbar(rho) = 1.2501 gain rho^3`` (``|z'| = |u1|``), or None when :meth:`evaluate` is overridden.

        ``V >= g(|zb|)`` gives ``|zb| <= rho`` on ``{V <= g(rho)}`` (``g`` the heading-free level
        ``d_rot``, NOTES E6), and ``|u1| = gain |zb1 zb2^2 + 5/4 zb1^3 + zb2^3|``: the cubic's
        maximum on the unit circle is 5/4.
        """
        if not inherits(self, UnicycleCertificate, "evaluate", "radial_level"):
            return None
        gain, coef = self.gain, _CUBIC_MAX
        return lambda rho: gain * coef * rho**3

    def alpha3(self, V):
        """``alpha3(V) = 5/2 (alpha2^-1(V))^4`` with ``alpha2(r) = lmax(P1)/2 r^2 + 1/2 r^4`` (Example 4)."""
        r2 = -0.5 * _P1_MAX + math.sqrt(0.25 * _P1_MAX**2 + 2.0 * V)
        return 2.5 * r2 * r2


class ExtendedUnicycleCertificate(_UnicycleEta, Certificate):
    """The extended unicycle pair (Sec. IV-C) with ``W = V + mu/2 |e|^2``, ``e = (v - u1, w - u2)``.

    Parameters
    ----------
    law : {"backstepping", "paper"}
        ``"backstepping"`` (default, certified, NOTES E5):
        ``a = du1/dt + g1/mu - k e1``, ``q = du2/dt - (g1 zb2 - g2 zb1)/mu - k e2``
        with ``g = grad_zb V``, so that ``dW/dt = Vdot(u1, u2) - mu k |e|^2 <= 0``.
        ``"paper"``: the law printed in Sec. IV-C, ``a = -e1 + du1/dt``,
        ``q = -e2 + du2/dt``.  It reproduces Fig. 3, but W is *not* a
        Lyapunov function for it (NOTES E5), so it may not serve the filter.
    k : float
        Damping of the velocity error (the paper's law uses 1).
    gain : float
        Gain of the kinematic law (13) (20 in the paper).
    mu : float
        Weight of the velocity error in ``W`` (the paper's 1; backstepping law only).  The tube
        ``{W <= d}`` holds the speed within ``sqrt(2 d / mu)`` of the kinematic law's, whose
        speed is cubic in the position error: in a thin tube a smaller ``mu`` lets the robot
        move faster, at the price of a stiffer law (``g / mu``) and so, under input bounds, a
        lower box level.  The position part, and so the safe level, is ``V``'s for every ``mu``
        (``W >= V``).
    """

    def radial_level_batch(self, r):
        """:meth:`radial_level` over an array of radii, in fewer iterations (the same level to rounding)."""
        return self._radial_batch(r)

    def __init__(
        self, law: str = "backstepping", k: float = 1.0, gain: float = 20.0, mu: float = 1.0
    ) -> None:
        if law not in ("backstepping", "paper"):
            raise InvalidArgumentError(f"law must be 'backstepping' or 'paper', got {law!r}")
        self.system = ExtendedUnicycle()
        self.certified = law == "backstepping"
        self.k = positive("k", k)
        self.gain = positive("gain", gain)
        self.mu = positive("mu", mu)
        if not self.certified and self.mu != 1.0:
            raise InvalidArgumentError(
                f"mu: the printed law (law='paper') is the paper's pair, with mu = 1; got mu={mu!r}"
            )

    def evaluate(self, x, ze):
        """W, its gradient in ``[p1, p2, theta, v, w]``, and the law (E5)."""
        c, s = math.cos(x[2]), math.sin(x[2])
        W, grad, u = _extended_pair(
            x[0] - ze[0], x[1] - ze[1], c, s, x[3], x[4], self.gain, self.k, self.certified, self.mu
        )
        return W, np.array(grad), np.array(u)

    def evaluate_batch(self, X, Ze):
        """:meth:`evaluate` over the rows of ``X`` (N, 5) and ``Ze`` (N, 2), with the same maths."""
        if not inherits(self, ExtendedUnicycleCertificate, "evaluate"):
            return super().evaluate_batch(X, Ze)
        c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
        W, grad, u = _extended_pair(
            X[:, 0] - Ze[:, 0], X[:, 1] - Ze[:, 1], c, s, X[:, 3], X[:, 4], self.gain, self.k, self.certified,
            self.mu,
        )  # fmt: skip
        return W, np.stack(grad, axis=1), np.stack(u, axis=1)

    def output_speed_bound(self):
        """``vbar(rho) = 1.2501 gain rho^3 + sqrt(2 g(rho) / mu)`` (``|z'| = |v|``), certified law only.

        ``|v| <= |u1| + |v - u1|`` with ``|u1|`` bounded as for the kinematic pair and
        ``|v - u1| <= sqrt(2 W / mu) <= sqrt(2 g(rho) / mu)``.  None for the printed law (NOTES E5) or when
        :meth:`evaluate` is overridden.
        """
        if not (self.certified and inherits(self, ExtendedUnicycleCertificate, "evaluate", "radial_level")):
            return None
        gain, coef, mu = self.gain, _CUBIC_MAX, self.mu
        return lambda rho: gain * coef * rho**3 + np.sqrt(2.0 * unicycle_radial_level(rho) / mu)

    def alpha3(self, V):
        """No K-infinity decay of W is feasible at ``e = 0`` (NOTES); use ``alpha3="sigma"``."""
        raise InvalidArgumentError(
            "alpha3: the extended unicycle has no decay proportional to W that is feasible "
            "everywhere; use alpha3='sigma' (the default)"
        )


register_default_certificate(Unicycle, lambda system: UnicycleCertificate())
register_default_certificate(ExtendedUnicycle, lambda system: ExtendedUnicycleCertificate())
