"""The exact one-row QP, with or without a box: the lower bound of every backend.

Without bounds it is the projection onto one half-space (Remark 5); with a box
``lb <= y <= ub`` (the input bounds, and the slack's ``delta >= 0``) it is the
exact solution by enumerating the active sets, :func:`project_row_box`, which
runs over N rows at once (the batched filter) and over one (the per-state filter).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidArgumentError
from .base import Backend, BackendResult

__all__ = ["ClosedFormBackend", "project_halfspace", "project_row_box", "project_row_box_one"]


def project_halfspace(y0: np.ndarray, a: np.ndarray, b: float, w: np.ndarray | None = None) -> np.ndarray:
    """``argmin (y - y0)' W (y - y0) s.t. a'y <= b`` for a diagonal ``W = diag(w)`` (Remark 5).

    ``y = y0 - max(0, a'y0 - b) / (a' W^-1 a) W^-1 a``.
    """
    viol = float(a @ y0) - b
    if viol <= 0.0:
        return y0.copy()
    wa = a if w is None else a / w
    return y0 - (viol / float(a @ wa)) * wa


def project_row_box(Unom, A, b, lb, ub):
    """The exact QP of one row plus a box, per row: ``argmin |u - nu|^2 s.t. a'u <= b, lb <= u <= ub``.

    By the KKT conditions ``u = clip(nu - lambda a, lb, ub)`` with ``lambda >= 0``
    the smallest multiplier with ``phi(lambda) = a' clip(nu - lambda a) <= b``.
    ``phi`` is nonincreasing and piecewise linear; coordinate ``j`` is free
    (strictly inside its bounds) for ``lambda`` between its two breaks, where
    ``nu_j - lambda a_j`` meets ``ub_j`` and ``lb_j``.  Enumerating the active
    sets is sorting the ``2 m`` breaks, evaluating ``phi`` at them and, on the
    segment that crosses ``b``, solving ``phi(l0) - S (lambda - l0) = b`` with
    ``S`` the sum of ``a_j^2`` over the coordinates free there: exact up to
    rounding, in array expressions over the N rows.  Infinite bounds are
    allowed (their breaks are at infinity).  The box misses the half-space
    exactly when ``min_{lb <= u <= ub} a'u > b``.

    Parameters
    ----------
    Unom, A : array (N, m)
        Nominal inputs and rows ``a`` (``L_g V``).
    b : array (N,)
        Right sides.
    lb, ub : array (m,) or (N, m)
        The box, ``lb <= ub``.

    Returns
    -------
    U : ndarray (N, m)
        The solutions (``nan`` rows where the box and the half-space do not meet).
    lam : ndarray (N,)
        The multipliers of the row (0 where the clipped nominal satisfies it).
    feasible : ndarray (N,) of bool
    """
    Unom = np.asarray(Unom, dtype=float)
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    lb = np.asarray(lb, dtype=float)
    ub = np.asarray(ub, dtype=float)
    N, m = Unom.shape
    pos, neg = A > 0.0, A < 0.0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        safe = np.where(pos | neg, A, 1.0)
        q_ub, q_lb = (Unom - ub) / safe, (Unom - lb) / safe
        # enter: where the coordinate leaves its first bound; leave: where it reaches the other one
        enter = np.where(pos, q_ub, np.where(neg, q_lb, np.inf))
        leave = np.where(pos, q_lb, np.where(neg, q_ub, np.inf))
    enter = np.maximum(enter, 0.0)
    leave = np.maximum(leave, 0.0)
    lams = np.sort(np.concatenate([np.zeros((N, 1)), enter, leave], axis=1), axis=1)  # (N, 2m + 1)
    # phi at the breaks; at an infinite break, its limit: the corner that minimizes a'u over the box
    corner = np.where(pos, lb, np.where(neg, ub, np.clip(Unom, lb, ub)))
    fin = np.isfinite(lams)
    lf = np.where(fin, lams, 0.0)
    with np.errstate(over="ignore"):  # a break far out (a tiny a_j) times a large a_k: past the box, clipped
        Uc = np.clip(Unom[:, None, :] - lf[:, :, None] * A[:, None, :], lb[..., None, :], ub[..., None, :])
    Uc = np.where(fin[:, :, None], Uc, np.broadcast_to(corner, (N, m))[:, None, :])
    phi = (Uc * A[:, None, :]).sum(axis=2)
    ok = phi <= b[:, None]
    feasible = ok[:, -1]
    first = np.argmax(ok, axis=1)  # the first break where the row holds
    rows = np.arange(N)
    k0 = np.maximum(first - 1, 0)
    l0, l1, p0 = lams[rows, k0], lams[rows, first], phi[rows, k0]
    free = (enter <= l0[:, None]) & (leave >= l1[:, None])
    S = (np.where(free, A * A, 0.0)).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # S subnormal: a step past l1
        step = np.where(S > 0.0, (p0 - b) / np.where(S > 0.0, S, 1.0), 0.0)
        lam = np.where(first == 0, 0.0, l0 + np.clip(step, 0.0, l1 - l0))
    lam = np.where(feasible, lam, 0.0)
    with np.errstate(over="ignore"):
        U = np.clip(Unom - lam[:, None] * A, lb, ub)
    U[~feasible] = np.nan
    lam[~feasible] = np.nan
    return U, lam, feasible


def project_row_box_one(nu: list, a: list, b: float, lb: list, ub: list) -> list | None:
    """:func:`project_row_box` for one row on Python floats (the per-state filter: m is small, and
    numpy calls on 2-vectors cost more than the arithmetic).  None when the box misses the half-space.

    ``phi(lam) = a' clip(nu - lam a)`` is evaluated at ``0`` and at the breaks in increasing order
    until it meets ``b``; the sums run in the order of ``sum()`` over the coordinates.
    """
    inf = math.inf
    coords = list(zip(nu, a, lb, ub, strict=True))
    breaks = [0.0]
    enter, leave = [], []
    for v, w, lo, hi in coords:
        if w > 0.0:
            e, x = (v - hi) / w, (v - lo) / w
        elif w < 0.0:
            e, x = (v - lo) / w, (v - hi) / w
        else:
            e = x = inf
        e = e if e > 0.0 else 0.0
        x = x if x > 0.0 else 0.0
        enter.append(e)
        leave.append(x)
        breaks.append(e)
        breaks.append(x)
    breaks.sort()
    p0 = 0.0
    for v, w, lo, hi in coords:
        c = v if v > lo else lo  # min(max(v, lo), hi), as max and min pick it
        p0 += w * (c if c < hi else hi)
    if p0 <= b:
        lam = 0.0
    else:
        l0 = 0.0
        for l1 in breaks[1:]:
            p1 = 0.0
            if l1 == inf:  # every coordinate at its corner
                for v, w, lo, hi in coords:
                    p1 += w * (lo if w > 0.0 else (hi if w < 0.0 else min(max(v, lo), hi)))
            else:
                for v, w, lo, hi in coords:
                    c = v - l1 * w
                    c = c if c > lo else lo
                    p1 += w * (c if c < hi else hi)
            if p1 <= b:
                break
            l0, p0 = l1, p1
        else:
            return None  # min over the box of a'u > b
        S = 0.0
        for (_, w, _, _), e, x in zip(coords, enter, leave, strict=True):
            if e <= l0 and x >= l1:
                S += w * w
        step = (p0 - b) / S if S > 0.0 else 0.0
        lam = l0 + min(max(step, 0.0), l1 - l0)
    out = []
    for v, w, lo, hi in coords:
        c = v - lam * w
        c = c if c > lo else lo
        out.append(c if c < hi else hi)
    return out


class ClosedFormBackend(Backend):
    """``"closed-form"``: the exact solution of the one-row QP, with or without a box.

    Without bounds the projection onto the half-space; with bounds (and the
    slack's ``delta >= 0``) the active-set enumeration of
    :func:`project_row_box`.  A box that misses the half-space returns no
    solution (status ``"infeasible"``).  Valid for one constraint row and a
    diagonal cost.
    """

    name = "closed-form"
    supports_bounds = True

    def __init__(self, P, n_rows, lb=None, ub=None, **options):
        super().__init__(P, n_rows, lb, ub, **options)
        if self.n_rows != 1:
            raise InvalidArgumentError(f"solver='closed-form' handles one constraint row, got {n_rows}")
        self._w = np.diag(self.P).copy()
        self._unit = bool(np.all(self._w == 1.0))
        self._sw = np.sqrt(self._w)

    def solve(self, q, G, h, lb=None, ub=None):
        a = G[0]
        y0 = -q if self._unit else -q / self._w
        if lb is None and ub is None:
            y = project_halfspace(y0, a, float(h[0]), None if self._unit else self._w)
            return BackendResult(y, "solved", True, 0)
        k = len(y0)
        lo = [-math.inf] * k if lb is None else np.asarray(lb, dtype=float).tolist()
        hi = [math.inf] * k if ub is None else np.asarray(ub, dtype=float).tolist()
        h0 = float(h[0])
        if self._unit:
            y = project_row_box_one(y0.tolist(), a.tolist(), h0, lo, hi)
            return (
                BackendResult(None, "infeasible", False, 0)
                if y is None
                else BackendResult(y, "solved", True, 0)
            )
        sw = self._sw  # in z = sqrt(W) y the cost is |z - z0|^2
        z = project_row_box_one(
            (y0 * sw).tolist(),
            (a / sw).tolist(),
            h0,
            (np.array(lo) * sw).tolist(),
            (np.array(hi) * sw).tolist(),
        )
        if z is None:
            return BackendResult(None, "infeasible", False, 0)
        return BackendResult(np.asarray(z) / sw, "solved", True, 0)
