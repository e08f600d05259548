"""The sampled-data design's per-sample finish (:class:`~mininav.sampled_design.SampledDesign`) over N rows.

Row by row it is :meth:`SampledDesign.finish` (the check of the held interval,
then the discrete governor) as array expressions, for the designs whose held
interval is exact linear algebra: a linear plant with the DARE pair
(:class:`~mininav.model.discrete.DiscreteQuadraticCertificate`).  There
``x(t_j) = Phi_j x + Gamma_j u`` on the hold's grid, ``V`` at the next
sample is a quadratic in the step toward the explicit law, and the clearance
bound along the hold (:meth:`~mininav.model.discrete.HoldModel.clearance`) is
one distance query for all the rows' grid points.  A nonlinear plant's hold
is an integration per robot (:meth:`~mininav.model.discrete.HoldModel.states`),
and :meth:`PathFollowingController.step_batch` loops ``control()`` for it.
"""

from __future__ import annotations

import numpy as np

from .filter.rows import reason_text
from .governor import REFINE, REFINE_TOL
from .model.discrete import DiscreteQuadraticCertificate

__all__ = ["FinishBatch", "finish_batch", "vectorizes"]

_NO_INPUT = "no input between the explicit law and the filtered one passed"


def vectorizes(design) -> bool:
    """True when :func:`finish_batch` applies: a linear plant with the DARE pair."""
    return design.hold.linear and isinstance(design.certificate, DiscreteQuadraticCertificate)


class FinishBatch:
    """What :func:`finish_batch` changes: the inputs, ``tau_dot``, and which rows the hold check moved
    (``moved``: status ``"modified"``, active) or failed (``failed``, with ``detail`` per row)."""

    __slots__ = ("U", "tau_dot", "moved", "failed", "detail")

    def __init__(self, U, tau_dot, moved, failed, detail) -> None:
        self.U, self.tau_dot, self.moved, self.failed, self.detail = U, tau_dot, moved, failed, detail


def _states(hold, X, U):
    """The hold's grid states per row, ``(N, J + 1, n)``: ``Phi_j x + Gamma_j u``."""
    return np.einsum("jab,nb->nja", hold._Phi, X) + np.einsum("jab,nb->nja", hold._Gam, U)


def _next(hold, X, U):
    """``x_{k+1} = Phi_h x + Gamma_h u`` per row."""
    return X @ hold._Phi[-1].T + U @ hold._Gam[-1].T


def _clearance(design, S, U):
    """:meth:`HoldModel.clearance` per row from the grid states ``S`` (N, J + 1, n)."""
    hold, obstacles = design.hold, design.obstacles
    N, J1, n = S.shape
    if len(obstacles) == 0:
        return np.full(N, np.inf)
    flat = S.reshape(N * J1, n)
    dist = np.asarray(obstacles.distance(design.system.h_batch(flat)), dtype=float).reshape(N, J1)
    sp = np.linalg.norm(S @ hold._CA.T + (U @ hold._CB.T)[:, None, :], axis=2)
    if not hold._affine_speed:
        sp = sp * hold._speed_growth
    L = np.maximum(sp[:, :-1], sp[:, 1:])
    delta = hold.h / hold.points
    return np.min(0.5 * (dist[:, :-1] + dist[:, 1:] - L * delta), axis=1)


def _pmax(a, b):
    """Python's ``max(a, b)`` per element: ``b`` only where ``b > a`` (NaN never wins)."""
    return np.where(b > a, b, a)


def _pmin(a, b):
    """Python's ``min(a, b)`` per element: ``b`` only where ``b < a``."""
    return np.where(b < a, b, a)


def hold_check_batch(design, X, U, Ze, V, D, Uze, rows):
    """:meth:`SampledDesign.hold_check` on the rows ``rows`` (bool (N,)).

    Returns ``(U_held, X_next, ok, moved, detail)``: ``ok`` where an input passed, ``moved`` where
    it is not the filter's own (a step toward the explicit law), ``detail`` where none passed.
    Rows not in ``rows`` are left as they are (``ok`` False, ``X_next`` NaN).
    """
    cert, hold, sigma, floor = design.certificate, design.hold, design.sigma, design.floor
    N = len(X)
    Uh = U.copy()
    Xn = np.full(X.shape, np.nan)
    ok = np.zeros(N, dtype=bool)
    moved = np.zeros(N, dtype=bool)
    detail = np.full(N, None, dtype=object)
    idx = np.flatnonzero(rows)
    if not len(idx):
        return Uh, Xn, ok, moved, detail
    x, u, ze, v, d, uze = X[idx], U[idx], Ze[idx], V[idx], D[idx], Uze[idx]
    x_ex = _next(hold, x, uze)
    V_ex = cert.evaluate_batch(x_ex, ze)[0]
    cap = v - sigma * (v - V_ex)
    cap = np.where(v <= d, _pmin(cap, d), cap)
    with np.errstate(invalid="ignore"):
        cap = _pmax(cap, floor * d)
    du = u - uze
    a = x_ex - ze @ cert.Ex.T
    b = du @ cert.Bd.T
    Pa, Pb = a @ cert.P.T, b @ cert.P.T
    c0, c1, c2 = (a * Pa).sum(axis=1), 2.0 * (a * Pb).sum(axis=1), (b * Pb).sum(axis=1)
    lam = np.ones(len(idx))
    cut = (c0 + c1 + c2 > cap) & (c2 > 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = c1 * c1 - 4.0 * c2 * (c0 - cap)
        root = (-c1 + np.sqrt(_pmax(disc, 0.0))) / (2.0 * c2)
    root = _pmax(np.zeros_like(root), _pmin(np.ones_like(root), root))
    lam = np.where(cut, root * (1.0 - 1e-9), lam)
    # The last reason per row, as (kind, value), written out only for the rows that fail.
    kind = np.where(lam < 1.0, 1, 0)
    value = np.where(lam < 1.0, c0 + c1 + c2, np.nan)
    lam0 = lam.copy()
    pending = np.ones(len(idx), dtype=bool)
    limit = cap + 1e-12 * _pmax(np.ones_like(v), v)
    for _ in range(4):
        pending &= ~(lam <= 1e-3)
        p = np.flatnonzero(pending)
        if not len(p):
            break
        lp = lam[p]
        uc = np.where((lp == 1.0)[:, None], u[p], uze[p] + lp[:, None] * du[p])
        S = _states(hold, x[p], uc)
        Vn = cert.evaluate_batch(S[:, -1], ze[p])[0]
        clr = _clearance(design, S, uc)
        high = ~np.isfinite(Vn) | (Vn > limit[p])
        blocked = ~high & ~(clr > 0.0)
        good = ~high & ~blocked
        kind[p[high]], value[p[high]] = 2, Vn[high]
        kind[p[blocked]], value[p[blocked]] = 3, clr[blocked]
        g = p[good]
        Uh[idx[g]] = uc[good]
        Xn[idx[g]] = S[good, -1]
        ok[idx[g]] = True
        moved[idx[g]] = lp[good] != 1.0
        pending[g] = False
        lam[p] *= 0.5
    for i in np.flatnonzero(~ok[idx]):
        k, val = int(kind[i]), value[i]
        if k == 1:
            text = (
                f"V at the next sample {val:.3g} > {cap[i]:.3g}; only lam <= {lam0[i]:.2g} of the way "
                "from the explicit law meets the decrease"
            )
        elif k == 2:
            text = f"V at the next sample {val:.3g} > {cap[i]:.3g}"
        elif k == 3:
            text = f"clearance along the hold {val:.3g} <= 0"
        else:
            text = _NO_INPUT
        detail[idx[i]] = text
    return Uh, Xn, ok, moved, detail


def finish_batch(
    design, governor, level, X, Tau, U, V, D, Ze, Uze, checked, reference, fallback_box=None
) -> FinishBatch:
    """:meth:`SampledDesign.finish` over N rows (a design for which :func:`vectorizes` holds).

    Parameters
    ----------
    X, Tau, U, V, D, Ze, Uze
        The continuous step per row: states, path parameters, inputs, ``V``, ``d``, ``z_e`` and the
        certificate's explicit law (unclipped).
    checked : ndarray (N,) of bool
        The rows whose input is the filter's answer (no fallback): the hold check runs on them.
    reference : callable
        ``reference(Tau) -> (N, p)``, the path's points ``s(tau)`` per row.
    fallback_box : (lb, ub), optional
        The filter's bounds: the explicit law the hold check moves toward is clipped to them.
    """
    N = len(X)
    hold, h = design.hold, design.h
    uze = Uze if fallback_box is None else np.clip(Uze, *fallback_box)
    Uh, Xn, ok, moved, detail = hold_check_batch(design, X, U, Ze, V, D, uze, checked)
    failed = checked & ~ok
    U_out = np.where(failed[:, None], uze, Uh)
    todo = ~ok
    if todo.any():
        Xn[todo] = _next(hold, X[todo], U_out[todo])
    # The discrete governor (Governor.step): eq. (19) at the end of the step (backward Euler), the largest
    # tau in [tau_k, tau_k + h (2T - tau_k)] with margin(tau) - (tau - tau_k) / (c h) >= 0 at the predicted
    # next sample, for the rows in the tube (V <= d): halving from the top, then the bracket narrowed.
    lead = 1.0 / (governor.c * h)
    top = np.clip(Tau + h * np.maximum(governor._2T - Tau, 0.0), 0.0, governor._2T)
    live = (V <= D) & (top > Tau) & np.all(np.isfinite(Xn), axis=1)

    def margin(rows, tc):
        Zc = reference(tc)
        d_next = np.asarray(level.batch(Xn[rows], Zc), dtype=float)
        return d_next - design.certificate.evaluate_batch(Xn[rows], Zc)[0] - (tc - Tau[rows]) * lead

    lo = Tau.copy()
    hi = np.full(N, np.nan)
    g_lo = np.full(N, np.nan)
    g_hi = np.full(N, np.nan)
    cand = top.copy()
    pending = live.copy()
    for _ in range(12):  # halve the step until a candidate passes (Governor.step's tries)
        p = np.flatnonzero(pending)
        if not len(p):
            break
        g = margin(p, cand[p])
        acc = g >= 0.0
        lo[p[acc]], g_lo[p[acc]] = cand[p[acc]], g[acc]
        hi[p[~acc]], g_hi[p[~acc]] = cand[p[~acc]], g[~acc]
        pending[p[acc]] = False
        won = p[acc]
        live[won[cand[won] == top[won]]] = False  # the top passed: no bracket to narrow
        cand = np.where(pending, Tau + 0.5 * (cand - Tau), cand)
        pending &= cand > Tau
    # none passed: the bracket [tau_k, the smallest failed candidate], if tau_k passes
    p = np.flatnonzero(live & np.isnan(g_lo))
    if len(p):
        g_lo[p] = margin(p, Tau[p])
        live[p[~(g_lo[p] >= 0.0)]] = False
    side = np.zeros(N, dtype=int)
    for _ in range(REFINE):
        half = 0.5 * (lo + hi)
        live &= ~((hi - lo <= REFINE_TOL * np.maximum(1.0, np.abs(hi))) | ~((lo < half) & (half < hi)))
        live &= g_lo != 0.0  # on the boundary (Governor.step)
        p = np.flatnonzero(live)
        if not len(p):
            break
        l, u, gl, gu = lo[p], hi[p], g_lo[p], g_hi[p]
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            mid = l + gl * (u - l) / (gl - gu)
        # where the secant rounds onto an end, the next float past it (Governor.step's _off_the_ends)
        nxt = np.where(mid <= l, np.nextafter(l, u), np.where(mid >= u, np.nextafter(u, l), np.nan))
        off = np.where((l < nxt) & (nxt < u), nxt, 0.5 * (l + u))
        mid = np.where((l < mid) & (mid < u), mid, off)
        g = margin(p, mid)
        acc = g >= 0.0
        sp = side[p]
        # Illinois: the end kept twice in a row has its margin halved
        g_hi[p] = np.where(acc & (sp == 1), 0.5 * gu, g_hi[p])
        g_lo[p] = np.where(~acc & (sp == -1), 0.5 * gl, g_lo[p])
        lo[p[acc]], g_lo[p[acc]] = mid[acc], g[acc]
        hi[p[~acc]], g_hi[p[~acc]] = mid[~acc], g[~acc]
        side[p] = np.where(acc, 1, -1)
    tau_next = lo
    reasons = np.full(N, None, dtype=object)
    for i in np.flatnonzero(failed):
        reasons[i] = reason_text("hold_check_failed", detail=detail[i])
    return FinishBatch(U_out, (tau_next - Tau) / h, moved, failed, reasons)
