"""N states at once: :meth:`PathFollowingController.step_batch`, through the path of ``step``.

Per row it is :meth:`PathFollowingController.control`: ``z_e = s(tau)``, the
certificate's :meth:`~mininav.Certificate.evaluate_batch`, the safe level's
``batch``, the governor (eq. 19) and the floor relaxation as array expressions,
the nominal (batched, per row, or given), then the filter
(:func:`mininav.filter.batch.filter_batch_prepared`).  A controller designed
for its period (``dt=``) adds the check of the held interval and the discrete
governor (:func:`mininav.sampled_batch.finish_batch`), vectorized for a linear
plant with the DARE pair.  What does not vectorize loops the per-state path and
says so in ``info.vectorized``: a nonlinear plant designed for its period
(``control()`` per row: its hold is an integration per robot), a per-state
nominal, and a filter other than the closed form (a slack, an iterative backend).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ._validation import as_float_array, check_time
from .errors import InvalidArgumentError, MininavWarning
from .filter.batch import _rownorm, filter_batch_prepared
from .filter.rows import NU_OVERFLOW as _NU_OVERFLOW
from .filter.rows import reason_text
from .sampled_batch import finish_batch
from .sampled_batch import vectorizes as _finish_vectorizes

__all__ = ["BatchStepInfo", "step_batch"]


@dataclass(frozen=True)
class BatchStepInfo:
    """Diagnostics of :meth:`PathFollowingController.step_batch`: the fields of
    :class:`~mininav.StepInfo` as arrays, one row per robot.

    Attributes
    ----------
    status : ndarray (N,) of str
        ``"explicit"``, ``"unchanged"``, ``"modified"``, ``"vacuous"`` or ``"fallback"``.
    active, fallback : ndarray (N,) of bool
    code, reason : ndarray (N,) of object
        The fallback's stable code (:data:`mininav.info.REASONS`) and detail; None where none ran.
    solve_time, slack, residual : ndarray (N,)
        As in :class:`~mininav.StepInfo` (``solve_time`` is ``nan`` on the vectorized filter).
    V, d, tau, tau_dot : ndarray (N,)
    z_e : ndarray (N, p)
    nominal : ndarray (N, m) or None
        The nominal inputs the filter started from (None for the explicit law).
    vectorized : bool
        True when every stage ran as array expressions; False when a stage looped the per-state path.
    """

    status: np.ndarray
    active: np.ndarray
    fallback: np.ndarray
    code: np.ndarray
    reason: np.ndarray
    solve_time: np.ndarray
    slack: np.ndarray
    residual: np.ndarray
    V: np.ndarray
    d: np.ndarray
    tau: np.ndarray
    tau_dot: np.ndarray
    z_e: np.ndarray
    nominal: np.ndarray | None
    vectorized: bool

    def __len__(self) -> int:
        return int(self.status.shape[0])


def _check(ctrl, t, X, Tau, Nu):
    n, m = ctrl.system.n, ctrl.system.m
    X = as_float_array("X", X)
    if X.ndim != 2 or X.shape[1] != n:
        raise InvalidArgumentError(f"X must have shape (N, {n}), one state per row, got shape {X.shape}")
    N = X.shape[0]
    if not np.all(np.isfinite(X)):
        raise InvalidArgumentError(f"X must be finite, got a NaN or inf in row {_first_bad(X)}")
    Tau = as_float_array("Tau", Tau)
    if Tau.ndim == 0:
        Tau = np.full(N, float(Tau))
    if Tau.shape != (N,):
        raise InvalidArgumentError(f"Tau must have shape ({N},) or be a number, got shape {Tau.shape}")
    top = 2.0 * ctrl.path.length
    if not np.all((Tau >= 0.0) & (Tau <= top)):
        raise InvalidArgumentError(f"Tau must lie in [0, 2T] = [0, {top:.4g}] and be finite")
    t = check_time(t)
    if Nu is not None:
        if ctrl.filter is None:
            raise InvalidArgumentError(
                "Nu needs a QP: external actions are filtered by the QP, and this controller has "
                "solver=None (the explicit law); give solver= (e.g. 'osqp')"
            )
        Nu = as_float_array("Nu", Nu)
        if Nu.shape != (N, m):
            raise InvalidArgumentError(f"Nu must have shape ({N}, {m}), got shape {Nu.shape}")
        if not np.all(np.isfinite(Nu)):
            raise InvalidArgumentError(f"Nu must be finite, got a NaN or inf in row {_first_bad(Nu)}")
    return t, np.ascontiguousarray(X), np.ascontiguousarray(Tau), Nu


def _first_bad(A) -> int:
    A = A.reshape(len(A), -1)
    return int(np.flatnonzero(~np.all(np.isfinite(A), axis=1))[0])


def reference_batch(path, Tau: np.ndarray) -> np.ndarray:
    """``s(tau)`` per row, equal to the scalar ``path(tau)`` (the clamped ends are its own points)."""
    Ze = np.asarray(path(Tau), dtype=float).reshape(len(Tau), path.dim)
    Ze[Tau >= path.length] = path.endpoint
    Ze[Tau <= 0.0] = path.start
    return Ze


def governor_batch(gov, V, D, Tau):
    """Eq. (19) per row, the same operations as :meth:`Governor.rate`."""
    with np.errstate(invalid="ignore"):
        r = gov.c * (D - V)
        cap = gov._2T - Tau
        r = np.where(cap < r, cap, r)
        return np.where(r > 0.0, r, 0.0)


def relaxation_batch(ctrl, V, D):
    """:meth:`PathFollowingController.floor_relaxation` per row."""
    with np.errstate(invalid="ignore"):
        relax = ctrl._floor * D - V
        return np.where((relax > 0.0) & (relax < math.inf), ctrl._floor_rate * relax, 0.0)


def _looped(ctrl, t, X, Tau, Nu):
    """``ctrl.control`` row by row (a controller designed for its period)."""
    N, m = X.shape[0], ctrl.system.m
    U, Td = np.empty((N, m)), np.empty(N)
    V, D = np.empty(N), np.empty(N)
    Ze = np.empty((N, ctrl.system.p))
    status = np.empty(N, dtype=object)
    active, fallback = np.zeros(N, dtype=bool), np.zeros(N, dtype=bool)
    code, reason = np.full(N, None, dtype=object), np.full(N, None, dtype=object)
    st, slack, res = np.zeros(N), np.zeros(N), np.full(N, np.nan)
    nominal = None if ctrl.filter is None else np.empty((N, m))
    for i in range(N):
        out = ctrl.control(t, X[i], float(Tau[i]), None if Nu is None else Nu[i])
        U[i], Td[i], V[i], D[i], Ze[i] = out.u, out.tau_dot, out.V, out.d, out.z_e
        f = out.filter
        if f is None:
            status[i] = "explicit"
            continue
        if nominal is not None and out.nominal is not None:
            nominal[i] = out.nominal
        status[i], active[i], fallback[i], reason[i], code[i] = (
            f.status,
            f.active,
            f.fallback,
            f.reason,
            f.code,
        )
        st[i], slack[i], res[i] = f.solve_time, f.slack, f.residual
    return U, Td, BatchStepInfo(
        status.astype(str), active, fallback, code, reason, st, slack, res, V, D, Tau.copy(), Td, Ze,
        nominal, False,
    )  # fmt: skip


def _nominal_rows(ctrl, t, X, Uze):
    """The nominal per row: ``(Nu, codes, details, vectorized)``; failed rows hold ``u_ze``."""
    N, m = X.shape[0], ctrl.system.m
    codes = np.full(N, None, dtype=object)
    details = np.full(N, None, dtype=object)
    if not ctrl.nominal_batched:
        warnings.warn(
            "step_batch: the nominal is per state (nominal(t, x)), so it is called once per row; "
            "give nominal_batched=True with a nominal that takes (t, X) (N, n) -> (N, m) to batch it",
            MininavWarning,
            stacklevel=4,
        )
        Nu = np.empty((N, m))
        for i in range(N):
            nu, c, det = ctrl._nominal(t, X[i], Uze[i])
            Nu[i], codes[i], details[i] = nu, c, det
        return Nu, codes, details, False
    try:
        raw = ctrl.nominal(t, X)
    except Exception as exc:
        if ctrl._strict_nominal:
            raise
        codes[:] = "nominal_raised"
        details[:] = reason_text("nominal_raised", exc=f"{type(exc).__name__}: {exc}")
        return Uze.copy(), codes, details, True
    try:
        Nu = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"nominal(t, X) must return a numeric array of shape ({N}, {m}), got {type(raw).__name__}"
        ) from None
    if Nu.shape != (N, m):
        raise InvalidArgumentError(
            f"nominal(t, X) (nominal_batched=True) must return shape ({N}, {m}), got {Nu.shape}"
        )
    with np.errstate(over="ignore", invalid="ignore"):
        size = _rownorm(Nu)
        finite = np.all(np.isfinite(Nu), axis=1)
        small = (size <= _NU_OVERFLOW) | (size <= _NU_OVERFLOW * np.maximum(1.0, _rownorm(Uze)))
    bad = ~(finite & small)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        if ctrl._strict_nominal:
            raise InvalidArgumentError(f"nominal(t, X) returned a non-finite or overflowing input in row {i}")
        for i in np.flatnonzero(bad):
            codes[i] = "nominal_nonfinite"
            details[i] = reason_text("nominal_nonfinite")
            if finite[i]:
                details[i] += f": |nu| = {size[i]:.3g} > 1e15 max(1, |u_ze(x)|)"
        Nu[bad] = Uze[bad]
    return Nu, codes, details, True


def step_batch(ctrl, t, X, Tau, Nu=None):
    """See :meth:`PathFollowingController.step_batch`."""
    t, X, Tau, Nu = _check(ctrl, t, X, Tau, Nu)
    design = ctrl._design
    if design is None:
        return _continuous(ctrl, t, X, Tau, Nu)[:3]
    if not _finish_vectorizes(design):
        return _looped(ctrl, t, X, Tau, Nu)
    U, _, info, Uze = _continuous(ctrl, t, X, Tau, Nu)
    filt = ctrl.filter
    checked = np.zeros(len(X), dtype=bool) if filt is None else ~info.fallback
    box = None if filt is None or filt.lb is None else (filt.lb, filt.ub)
    path = design.path
    fin = finish_batch(
        design, ctrl.governor, ctrl.level, X, Tau, U, info.V, info.d, info.z_e, Uze, checked,
        lambda T: reference_batch(path, T), box,
    )  # fmt: skip
    if filt is None:
        return fin.U, fin.tau_dot, replace(info, tau_dot=fin.tau_dot)
    status, active, fallback = info.status.copy(), info.active.copy(), info.fallback.copy()
    code, reason, slack, res = info.code.copy(), info.reason.copy(), info.slack.copy(), info.residual.copy()
    status[fin.moved], active[fin.moved] = "modified", True
    bad = fin.failed
    status[bad], active[bad], fallback[bad] = "fallback", False, True
    code[bad], reason[bad], slack[bad], res[bad] = "hold_check_failed", fin.detail[bad], 0.0, np.nan
    info = replace(
        info, status=status, active=active, fallback=fallback, code=code, reason=reason, slack=slack,
        residual=res, tau_dot=fin.tau_dot,
    )  # fmt: skip
    return fin.U, fin.tau_dot, info


def _continuous(ctrl, t, X, Tau, Nu):
    """The continuous-time step (``control`` without the design for a period) per row, vectorized:
    ``(U, Tau_dot, info, U_ze)``."""
    N = X.shape[0]
    Ze = reference_batch(ctrl.path, Tau)
    V, G, Uze = ctrl.certificate.evaluate_batch(X, Ze)
    V = np.asarray(V, dtype=float).reshape(N)
    D = np.asarray(ctrl.level.batch(X, Ze), dtype=float).reshape(N)
    Td = governor_batch(ctrl.governor, V, D, Tau)
    filt = ctrl.filter
    nan = np.full(N, np.nan)
    if filt is None:
        U = np.clip(Uze, *ctrl._box) if ctrl._box is not None else np.array(Uze, dtype=float)
        none = np.full(N, None, dtype=object)
        info = BatchStepInfo(
            np.full(N, "explicit"), np.zeros(N, bool), np.zeros(N, bool), none, none.copy(),
            np.zeros(N), np.zeros(N), nan, V, D, Tau.copy(), Td, Ze, None, True,
        )  # fmt: skip
        return U, Td, info, Uze
    vec = True
    codes = None
    if Nu is not None:
        Nu = np.array(Nu, dtype=float)
    elif ctrl.nominal is None:
        Nu = np.array(Uze, dtype=float)
    else:
        Nu, codes, details, vec = _nominal_rows(ctrl, t, X, Uze)
    box = ctrl._nu_box  # a controller designed for a period saturates the nominal to its box (control())
    Nf = Nu if box is None else np.clip(Nu, *box)
    U, fi = filter_batch_prepared(filt, X, Nf, V, G, Uze, relaxation_batch(ctrl, V, D))
    status, active, fallback = fi.status.astype("<U9"), fi.active.copy(), fi.fallback.copy()
    if box is not None:
        status[np.any(Nf != Nu, axis=1) & (status == "unchanged")] = "modified"
    code, reason = fi.code.copy(), fi.reason.copy()
    st, slack, res = np.array(fi.solve_time, float), np.array(fi.slack, float), np.array(fi.residual, float)
    bad = None if codes is None else np.not_equal(codes, None)  # (one C loop, not a Python one)
    if bad is not None and bad.any():
        for i in np.flatnonzero(bad):
            U[i] = filt.fallback_input(Uze[i])
        status[bad], active[bad], fallback[bad] = "fallback", False, True
        code[bad], reason[bad] = codes[bad], details[bad]
        st[bad], slack[bad], res[bad] = 0.0, 0.0, np.nan
    info = BatchStepInfo(
        status, active, fallback, code, reason, st, slack, res, V, D, Tau.copy(), Td, Ze, Nu,
        vec and fi.vectorized,
    )  # fmt: skip
    return U, Td, info, Uze
