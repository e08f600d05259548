"""Filter N states at once: the QP of Remark 5 for many ``(x, z_e, nu)`` in one call.

With the closed-form backend the exact solution is vectorized in numpy over
the N rows: the half-space projection, or with input bounds the one-row-plus-box
QP by its active sets (:func:`~mininav.solvers.closed_form.project_row_box`).
The certificate's ``V``, ``grad V`` and ``u_ze`` (Assumption 2), the Lie
derivatives and the decay come from the models' own batch methods (:meth:`Certificate.evaluate_batch`,
:meth:`ControlAffineSystem.lie_derivatives_batch`,
:meth:`MinimallyInvasiveFilter.decay_batch`): array expressions for the
shipped models, a loop of the scalar maths for a user's own.  The row and the
check are those of the per-state filter (:mod:`mininav.filter.rows`).  Any
other backend or a slack run the per-state filter in a loop, so the
answers are those of :meth:`MinimallyInvasiveFilter.solve` either way (to
rounding).

It is meant for Monte Carlo studies and learning pipelines that filter many
states: see :meth:`mininav.MinimallyInvasiveFilter.filter_batch`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._validation import as_float_array, inherits
from ..errors import InvalidArgumentError, SolverError
from ..solvers.closed_form import ClosedFormBackend, project_row_box
from .rows import NU_OVERFLOW, degenerate, reason_text, row_rhs, tolerance, vacuous

_STATUS_DTYPE = np.dtype("<U9")  # "unchanged", "modified", "vacuous", "fallback"

__all__ = ["BatchInfo", "filter_batch", "filter_batch_prepared", "project_row_box_batch", "vectorizes"]


@dataclass(frozen=True)
class BatchInfo:
    """Per-row diagnostics of :func:`filter_batch` (the fields of :class:`~mininav.StepInfo`, as arrays).

    Attributes
    ----------
    status : ndarray (N,) of str
        ``"unchanged"``, ``"modified"``, ``"vacuous"`` or ``"fallback"``.
    active : ndarray (N,) of bool
        The CLF row is active at the returned input.
    fallback : ndarray (N,) of bool
        The explicit law ``u_ze(x)`` replaced the QP's answer.
    reason : ndarray (N,) of object
        Why the fallback ran, in detail (None where it did not).
    code : ndarray (N,) of object
        The fallback's stable code (:data:`mininav.info.REASONS`; None where it did not run).
    residual : ndarray (N,)
        ``a'u - b`` of the normalized CLF row (<= 0 when it holds), in the input's units.
    slack : ndarray (N,)
        Slack on the CLF row (0 without slack).
    iterations : ndarray (N,) of int
        Solver iterations (-1 where the solver reports none).
    solve_time : ndarray (N,)
        Backend time per row [s]; ``nan`` on the vectorized path, which has no per-row time.
    V : ndarray (N,)
        ``V_ze(x)`` per row.
    vectorized : bool
        True when the batch ran as numpy array expressions (closed form).
    wall_time : float
        Seconds for the whole batch.
    """

    status: np.ndarray
    active: np.ndarray
    fallback: np.ndarray
    reason: np.ndarray
    code: np.ndarray
    residual: np.ndarray
    slack: np.ndarray
    iterations: np.ndarray
    solve_time: np.ndarray
    V: np.ndarray
    vectorized: bool
    wall_time: float

    def __len__(self) -> int:
        return int(self.status.shape[0])


# ---------------------------------------------------------------------------
# Input checks
# ---------------------------------------------------------------------------
def _rows(name: str, value, width: int, n_rows: int | None) -> np.ndarray:
    arr = as_float_array(name, value)
    if arr.ndim == 1 and n_rows is not None and arr.shape[0] == width:
        arr = np.broadcast_to(arr, (n_rows, width))
    if arr.ndim != 2 or arr.shape[1] != width or (n_rows is not None and arr.shape[0] != n_rows):
        rows = "N" if n_rows is None else str(n_rows)
        extra = "" if n_rows is None else f" (or ({width},), the same for every row)"
        raise InvalidArgumentError(f"{name} must have shape ({rows}, {width}){extra}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise InvalidArgumentError(f"{name} must be finite, got a NaN or inf in row {bad}")
    return arr


# ---------------------------------------------------------------------------
# The batch filter
# ---------------------------------------------------------------------------
def filter_batch(filt, X, Ze, Unom):
    """Filter the nominal inputs ``Unom`` at the states ``X`` for the references ``Ze`` (Remark 5).

    Parameters
    ----------
    filt : MinimallyInvasiveFilter
    X : array (N, n)
        States, one per row.
    Ze : array (N, p) or (p,)
        Reference outputs ``z_e``; a single row applies to every state.
    Unom : array (N, m) or (m,)
        Nominal inputs ``nu``; a single row applies to every state.

    Returns
    -------
    U : ndarray (N, m)
        The filtered inputs, equal to those of :meth:`MinimallyInvasiveFilter.solve` row by row.
    info : BatchInfo

    Raises
    ------
    InvalidArgumentError
        Wrong shapes, or NaN/inf in the inputs.
    SolverError
        A row fell back and the filter is ``strict``.
    """
    system = filt.system
    X = _rows("X", X, system.n, None)
    N = X.shape[0]
    Ze = _rows("Ze", Ze, system.p, N)
    Unom = _rows("Unom", Unom, filt.m, N)
    start = time.perf_counter()
    if not vectorizes(filt):
        return _loop(filt, X, Ze, Unom, start)
    V, G, Uze = filt.certificate.evaluate_batch(X, Ze)
    with np.errstate(over="ignore", invalid="ignore"):  # overflowing nominals: the loop says why
        if not np.all(_rownorm(Unom) <= NU_OVERFLOW * np.maximum(1.0, _rownorm(Uze))):
            return _loop(filt, X, Ze, Unom, start)
    Lf, Lg = system.lie_derivatives_batch(X, G)
    try:
        alpha = filt.decay_batch(V, Lf, _rowdot(Lg, Uze))
    except Exception:  # a user's decay that fails on some row: the per-state filter records which
        return _loop(filt, X, Ze, Unom, start)
    return _closed_form(filt, Unom, V, Uze, Lf, Lg, np.asarray(alpha, dtype=float), start)


def vectorizes(filt) -> bool:
    """True when :func:`filter_batch_prepared` runs as array expressions: the closed form, with or
    without bounds, and no slack."""
    return inherits(filt.backend, ClosedFormBackend, "solve") and filt.rho is None


def filter_batch_prepared(filt, X, Unom, V, G, Uze, relax):
    """:func:`filter_batch` on prepared, unchecked rows: the batched twin of ``filter_prepared``.

    ``V, G, Uze`` are the certificate's :meth:`~mininav.Certificate.evaluate_batch` at ``X``, and
    ``relax`` (N,) the controller's floor relaxation per row (0 is the row of Remark 5).  The
    closed form (with or without bounds) runs as array expressions; any other backend or a slack loop
    :meth:`MinimallyInvasiveFilter.filter_prepared` over the rows (``info.vectorized`` says which).
    Row by row the answers are those of ``filter_prepared`` with the same ``relax``.
    """
    start = time.perf_counter()
    N = X.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):  # NaN, inf or overflowing rows: the loop says why
        odd = ~(_rownorm(Unom) <= NU_OVERFLOW * np.maximum(1.0, _rownorm(Uze)))
    if vectorizes(filt) and not odd.any():
        Lf, Lg = filt.system.lie_derivatives_batch(X, G)
        try:
            alpha = np.asarray(filt.decay_batch(V, Lf, _rowdot(Lg, Uze)), dtype=float)
        except Exception:
            alpha = None
        if alpha is not None:
            return _closed_form(filt, Unom, V, Uze, Lf, Lg, alpha, start, relax)
    return _loop_prepared(filt, X, Unom, V, G, Uze, relax, start, N)


def _loop_prepared(filt, X, Unom, V, G, Uze, relax, start, N):
    """``filter_prepared`` over the rows, with the controller's relaxation per row."""
    m = filt.m
    U = np.empty((N, m))
    status = np.empty(N, dtype=object)
    active = np.zeros(N, dtype=bool)
    fallback = np.zeros(N, dtype=bool)
    reason = np.full(N, None, dtype=object)
    code = np.full(N, None, dtype=object)
    residual = np.empty(N)
    slack = np.zeros(N)
    iters = np.full(N, -1, dtype=np.int64)
    st = np.empty(N)
    for i in range(N):
        out = filt.filter_prepared(X[i], np.array(Unom[i]), float(V[i]), G[i], Uze[i], float(relax[i]))
        U[i] = out.u
        status[i], active[i], fallback[i], reason[i], code[i] = (
            out.status,
            out.active,
            out.fallback,
            out.reason,
            out.code,
        )
        st[i], slack[i], residual[i] = out.solve_time, out.slack, out.residual
        if out.iterations is not None:
            iters[i] = out.iterations
    info = BatchInfo(
        status=status.astype(str),
        active=active,
        fallback=fallback,
        reason=reason,
        code=code,
        residual=residual,
        slack=slack,
        iterations=iters,
        solve_time=st,
        V=np.asarray(V, dtype=float),
        vectorized=False,
        wall_time=time.perf_counter() - start,
    )
    return U, info


def _loop(filt, X, Ze, Unom, start):
    """The per-state filter over the rows (any backend, certificate or system), with no relaxation."""
    N = X.shape[0]
    evaluate = filt.certificate.evaluate
    rows = [evaluate(X[i], Ze[i]) for i in range(N)]
    V = np.array([r[0] for r in rows], dtype=float)
    G = np.array([r[1] for r in rows], dtype=float).reshape(N, X.shape[1])
    Uze = np.array([r[2] for r in rows], dtype=float).reshape(N, filt.m)
    return _loop_prepared(filt, X, Unom, V, G, Uze, np.zeros(N), start, N)


def _rowdot(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Row-wise dot product, a sum over the (few) columns."""
    out = A[:, 0] * B[:, 0]
    for j in range(1, A.shape[1]):
        out += A[:, j] * B[:, j]
    return out


def _rownorm(A: np.ndarray) -> np.ndarray:
    """Row-wise Euclidean norm (``math.hypot`` per row, as the per-state filter computes it)."""
    if A.shape[1] == 2:
        return np.hypot(A[:, 0], A[:, 1])
    return np.sqrt(_rowdot(A, A))


def _closed_form(filt, Unom, V, Uze, Lf, Lg, alpha, start, relax=0.0):
    """The closed-form filter as array expressions: the exact half-space projection per row.

    Row by row this is :meth:`MinimallyInvasiveFilter.filter_prepared` with
    the closed form (Remark 5), through the same row and check
    (:mod:`mininav.filter.rows`): a nominal that satisfies the row is returned
    as it is, else ``u = nu - (a'nu - b) / |a|^2 a``; the same tolerance; the
    same treatment of ``L_g V = 0`` (vacuous row, or the explicit law).
    """
    N = V.shape[0]
    b, scale = row_rhs(alpha, Lf, relax)
    na = _rownorm(Lg)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        finite_row = np.isfinite(b) & np.isfinite(na)
        nnorm = _rownorm(Unom)
        uze_norm = _rownorm(Uze)
        # L_g V = 0, or rounding noise (the same rule as per state: rows.degenerate), or so small
        # that the normalized row overflows.
        flat = degenerate(na, nnorm + uze_norm, scale)
        inv_na = 1.0 / np.where(flat, 1.0, na)
        bh = b * inv_na
        degen = finite_row & (flat | ~np.isfinite(inv_na) | ~np.isfinite(bh))
        good = finite_row & ~degen
        viol = (_rowdot(Lg, Unom) - b) * inv_na
        boxed = filt.lb is not None
        if boxed:
            modified = good & ~((viol <= 0.0) & _in_box(Unom, filt.lb, filt.ub))
            U, infeasible = _solve_box(filt, Unom, Lg, inv_na, bh, viol, nnorm, modified)
        else:
            modified = good & (viol > 0.0)
            infeasible = np.zeros(N, dtype=bool)
            c = np.where(modified, viol * inv_na, 0.0)
            U = Unom - c[:, None] * Lg
            tiny = np.isinf(c)  # |L_g V| near the smallest float: project along the unit normal instead
            if tiny.any():
                U[tiny] = Unom[tiny] - viol[tiny, None] * (Lg[tiny] * inv_na[tiny, None])
        residual = (_rowdot(Lg, U) - b) * inv_na
        unorm = _rownorm(U)
        tol = tolerance(filt.rtol, scale, inv_na, unorm, bh, nnorm)
    status = np.where(modified, "modified", "unchanged").astype(_STATUS_DTYPE)
    with np.errstate(invalid="ignore"):  # NaN, inf or overflowing answers (rows.overflows)
        sane = np.isfinite(residual) & (unorm <= NU_OVERFLOW * np.maximum(1.0, uze_norm))
    nonfinite = modified & ~infeasible & ~sane
    violated = modified & ~infeasible & ~nonfinite & ~(residual <= tol)
    fallback = infeasible | nonfinite | violated
    iters = np.zeros(N, dtype=np.int64)
    reason = np.full(N, None, dtype=object)
    code = np.full(N, None, dtype=object)
    if boxed:  # the per-state checks of a backend's answer: in the box to tol, then clipped into it
        lb, ub = filt.lb, filt.ub
        ok = modified & ~fallback
        out = ok & ~np.all((U >= lb - tol[:, None]) & (U <= ub + tol[:, None]), axis=1)
        for i in np.flatnonzero(out):
            code[i] = "bounds_violated"
            reason[i] = reason_text("bounds_violated", u=U[i].tolist())
        fallback |= out
        clip = ok & ~out & ~_in_box(U, lb, ub)
        if clip.any():
            U[clip] = np.clip(U[clip], lb, ub)
            with np.errstate(over="ignore", invalid="ignore"):
                residual[clip] = (_rowdot(Lg[clip], U[clip]) - b[clip]) * inv_na[clip]
        for i in np.flatnonzero(infeasible):
            code[i] = "no_solution"
            reason[i] = reason_text("no_solution", status="infeasible")
        residual[infeasible] = np.nan
    active = modified & ~fallback & (residual >= -tol)
    for i in np.flatnonzero(nonfinite):
        code[i] = "solution_nonfinite"
        reason[i] = reason_text("solution_nonfinite", u=U[i].tolist(), slack=0.0)
    for i in np.flatnonzero(violated):
        code[i] = "row_violated"
        reason[i] = reason_text("row_violated", residual=residual[i], tol=tol[i])
    if not finite_row.all():
        bad = ~finite_row
        fallback |= bad
        residual[bad] = np.nan
        iters[bad] = -1
        for i in np.flatnonzero(bad):
            code[i] = "row_nonfinite"
            reason[i] = reason_text("row_nonfinite", Lf=Lf[i], na=na[i], alpha=alpha[i])
    if degen.any():  # L_g V = 0: the row holds for every input (vacuous) or for none
        vac = degen & vacuous(b, filt.rtol, scale)
        none = degen & ~vac
        U[degen] = Unom[degen] if filt.lb is None else np.clip(Unom[degen], filt.lb, filt.ub)
        residual[degen] = -b[degen]
        status[vac] = "vacuous"
        fallback |= none
        iters[none] = -1
        for i in np.flatnonzero(none):
            code[i] = "row_infeasible"
            reason[i] = reason_text("row_infeasible", b=b[i])
    if fallback.any():
        i = int(np.flatnonzero(fallback)[0])
        if filt.strict:
            raise SolverError(f"solver {filt.solver!r} failed: {reason[i]} (row {i})")
        if not np.all(np.isfinite(Uze[fallback])):
            raise SolverError(
                f"solver {filt.solver!r} failed ({reason[i]}, row {i}) and the explicit law u_ze(x) "
                "is not finite either: there is no safe input to fall back on"
            )
        U[fallback] = Uze[fallback] if filt.lb is None else np.clip(Uze[fallback], filt.lb, filt.ub)
        status[fallback] = "fallback"
        active[fallback] = False
    info = BatchInfo(
        status=status,
        active=active,
        fallback=fallback,
        reason=reason,
        code=code,
        residual=residual,
        slack=np.zeros(N),
        iterations=iters,
        solve_time=np.full(N, np.nan),
        V=V,
        vectorized=True,
        wall_time=time.perf_counter() - start,
    )
    return U, info


#: The exact one-row-plus-box QP over N rows (:func:`mininav.solvers.closed_form.project_row_box`).
project_row_box_batch = project_row_box


def _in_box(U, lb, ub):
    """``lb <= u <= ub`` per row, exactly."""
    return np.all((U >= lb) & (U <= ub), axis=1)


def _solve_box(filt, Unom, Lg, inv_na, bh, viol, nnorm, rows):
    """The closed form's box QP on ``rows``, scaled as the per-state filter scales it for a backend.

    Returns ``(U, infeasible)``; other rows keep ``Unom``.
    """
    U = Unom.copy()
    infeasible = np.zeros(len(U), dtype=bool)
    if not rows.any():
        return U, infeasible
    abh = np.abs(bh[rows])
    s = np.maximum(np.where(viol[rows] > 0.0, abh, np.minimum(abh, filt.box_scale)), nnorm[rows])
    s = np.where(s == 0.0, 1.0, s)
    inv = 1.0 / s
    ic = inv[:, None]
    Y, _, feasible = project_row_box(
        Unom[rows] * ic, Lg[rows] * inv_na[rows, None], bh[rows] * inv, filt.lb * ic, filt.ub * ic
    )
    U[rows] = Y * s[:, None]
    infeasible[rows] = ~feasible
    return U, infeasible
