"""Filter N states at once: the QP of Remark 5 for many ``(x, z_e, nu)`` in one call.

With the closed-form backend the whole batch is vectorized in numpy: the
certificate's ``V``, ``grad V`` and ``u_ze`` (Assumption 2), the Lie
derivatives, the decay ``alpha3`` and the half-space projection are array
expressions over the N rows, with no Python loop.  This covers the shipped
pairs (:class:`~mininav.QuadraticCertificate` on a linear system, eq. 11;
:class:`~mininav.UnicycleCertificate`, eqs. 12-13 with NOTES E4;
:class:`~mininav.ExtendedUnicycleCertificate`, NOTES E5) and the decays
``"sigma"``, a constant ``c3`` and the quadratic pair's ``"certificate"``.
Any other backend, certificate, system or decay runs the per-state filter
in a loop, so the answers are those of :meth:`MinimallyInvasiveFilter.solve`
either way (to rounding).

It is meant for Monte Carlo studies and learning pipelines that filter many
states: see :meth:`mininav.MinimallyInvasiveFilter.filter_batch`.
"""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass

import numpy as np

from .._validation import as_float_array
from ..errors import InvalidArgumentError, SolverError
from ..model.certificates import ExtendedUnicycleCertificate, QuadraticCertificate, UnicycleCertificate
from ..model.systems import DoubleIntegrator, ExtendedUnicycle, LinearSystem, Unicycle
from ..solvers.closed_form import ClosedFormBackend

_STATUS_DTYPE = np.dtype("<U9")  # "unchanged", "modified", "vacuous", "fallback"

__all__ = ["BatchInfo", "filter_batch", "certificate_batch", "lie_derivatives_batch"]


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
        Why the fallback ran (None where it did not).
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
# Vectorized certificates and Lie derivatives
# ---------------------------------------------------------------------------
def _method_is(obj, name: str, cls: type) -> bool:
    """True when ``obj`` is a ``cls`` whose method ``name`` is ``cls``'s own (not overridden)."""
    return isinstance(obj, cls) and getattr(type(obj), name) is getattr(cls, name)


def _unicycle_core(X, Ze):
    c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
    e1, e2 = X[:, 0] - Ze[:, 0], X[:, 1] - Ze[:, 1]
    b1, b2 = -(c * e1 + s * e2), s * e1 - c * e2  # zb = -R(theta)'(z - ze), eq. 14
    q1, q2 = b1 * b1, b2 * b2
    c1, c2 = q1 * b1, q2 * b2
    g1 = b1 + b2 + c1
    g2 = b1 + 2.0 * b2 + c2
    V = 0.5 * (q1 + 2.0 * b1 * b2 + 2.0 * q2) + 0.25 * (q1 * q1 + q2 * q2)
    return c, s, b1, b2, g1, g2, V, q1, q2, c1, c2


def certificate_batch(cert, X: np.ndarray, Ze: np.ndarray):
    """``(V, grad V, u_ze)`` for the rows of ``X`` (N, n) and ``Ze`` (N, p), or None.

    Vectorized forms of :meth:`Certificate.evaluate` for the shipped pairs:
    the LQR pair ``V = e'Pe``, ``u = u_e + K e`` with ``e = x - E_x z_e``
    (Example 3, NOTES E2); the unicycle pair (eqs. 12-13, NOTES E4); the
    extended unicycle's ``W = V + |e|^2 / 2`` with the backstepping or the
    printed law (NOTES E5).  Returns None for any other certificate (or a
    subclass that overrides ``evaluate``).
    """
    if _method_is(cert, "evaluate", QuadraticCertificate):
        E = X - Ze @ cert.Ex.T
        G = E @ cert._2P.T
        U = E @ cert.K.T
        if not cert._zero_ue:
            U = U + Ze @ cert.Eu.T
        return 0.5 * np.einsum("ij,ij->i", E, G), G, U
    if _method_is(cert, "evaluate", UnicycleCertificate):
        c, s, b1, b2, g1, g2, V, q1, q2, c1, c2 = _unicycle_core(X, Ze)
        G = np.stack([-(c * g1 - s * g2), -(s * g1 + c * g2), g1 * b2 - g2 * b1], axis=1)
        k = cert.gain
        U = np.stack([k * (b1 * q2 + 1.25 * c1 + c2), k * b1 * b2], axis=1)
        return V, G, U
    if _method_is(cert, "evaluate", ExtendedUnicycleCertificate):
        c, s, b1, b2, g1, g2, V, q1, q2, c1, c2 = _unicycle_core(X, Ze)
        v, w = X[:, 3], X[:, 4]
        k = cert.gain
        b12 = b1 * b2
        u1 = k * (b1 * q2 + 1.25 * c1 + c2)
        u2 = k * b12
        e1, e2 = v - u1, w - u2
        j11 = k * (q2 + 3.75 * q1)
        j12 = k * (2.0 * b12 + 3.0 * q2)
        j21, j22 = k * b2, k * b1
        db1, db2 = w * b2 - v, -w * b1
        du1 = j11 * db1 + j12 * db2
        du2 = j21 * db1 + j22 * db2
        W = V + 0.5 * (e1 * e1 + e2 * e2)
        h1 = g1 - (j11 * e1 + j21 * e2)
        h2 = g2 - (j12 * e1 + j22 * e2)
        G = np.stack([-(c * h1 - s * h2), -(s * h1 + c * h2), h1 * b2 - h2 * b1, e1, e2], axis=1)
        if cert.certified:
            kk = cert.k
            U = np.stack([du1 + g1 - kk * e1, du2 - (g1 * b2 - g2 * b1) - kk * e2], axis=1)
        else:
            U = np.stack([du1 - e1, du2 - e2], axis=1)
        return W, G, U
    return None


def lie_derivatives_batch(system, X: np.ndarray, G: np.ndarray):
    """``(L_f V, L_g V)`` for rows of ``X`` and gradients ``G`` (N, n), or None.

    Vectorized :meth:`ControlAffineSystem.lie_derivatives` for the shipped
    systems (eqs. 4, 6, 28) and any :class:`~mininav.LinearSystem`.
    """
    if _method_is(system, "lie_derivatives", DoubleIntegrator):
        k = system.dim
        return np.einsum("ij,ij->i", G[:, :k], X[:, k:]), G[:, k:]
    if _method_is(system, "lie_derivatives", LinearSystem):
        return np.einsum("ij,ij->i", G, X @ system.A.T), G @ system.B
    if _method_is(system, "lie_derivatives", Unicycle):
        c, s = np.cos(X[:, 2]), np.sin(X[:, 2])
        return np.zeros(X.shape[0]), np.stack([G[:, 0] * c + G[:, 1] * s, G[:, 2]], axis=1)
    if _method_is(system, "lie_derivatives", ExtendedUnicycle):
        th, v = X[:, 2], X[:, 3]
        lf = v * (G[:, 0] * np.cos(th) + G[:, 1] * np.sin(th)) + G[:, 2] * X[:, 4]
        return lf, G[:, 3:5].copy()
    return None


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


def _vector_alpha(filt, V: np.ndarray):
    """``alpha3`` over the rows when it is an array expression, else None (``"sigma"`` is handled apart)."""
    a3 = filt.alpha3
    if isinstance(a3, numbers.Real) and not isinstance(a3, bool):
        return float(a3) * V
    if a3 == "certificate" and _method_is(filt.certificate, "alpha3", QuadraticCertificate):
        return filt.certificate.c3 * V
    return None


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
    backend = filt.backend  # the closed form has no bounds and no slack (it refuses them)
    vectorizable = (
        _method_is(backend, "solve", ClosedFormBackend)
        and filt.rho is None
        and filt.lb is None
        and (filt._alpha_fn is None or _vector_alpha(filt, np.zeros(1)) is not None)
    )
    parts = None
    if vectorizable:
        cert_out = certificate_batch(filt.certificate, X, Ze)
        if cert_out is not None:
            lie = lie_derivatives_batch(system, X, cert_out[1])
            if lie is not None:
                parts = cert_out, lie
    if parts is None:
        return _loop(filt, X, Ze, Unom, start)
    return _closed_form(filt, Unom, parts, start)


def _loop(filt, X, Ze, Unom, start):
    """The per-state filter over the rows (any backend, certificate or system)."""
    N, m = X.shape[0], filt.m
    U = np.empty((N, m))
    status = np.empty(N, dtype=object)
    active = np.zeros(N, dtype=bool)
    fallback = np.zeros(N, dtype=bool)
    reason = np.full(N, None, dtype=object)
    residual = np.empty(N)
    slack = np.zeros(N)
    iters = np.full(N, -1, dtype=np.int64)
    st = np.empty(N)
    Vs = np.empty(N)
    evaluate = filt.certificate.evaluate
    for i in range(N):
        x = X[i]
        V, grad, u_ze = evaluate(x, Ze[i])
        out = filt._filter(x, np.array(Unom[i]), V, grad, u_ze)
        U[i] = out[0]
        status[i], active[i], fallback[i], reason[i] = out[1], out[2], out[3], out[4]
        st[i], slack[i], residual[i] = out[5], out[6], out[7]
        if out[8] is not None:
            iters[i] = out[8]
        Vs[i] = V
    info = BatchInfo(
        status.astype(str),
        active,
        fallback,
        reason,
        residual,
        slack,
        iters,
        st,
        Vs,
        False,
        time.perf_counter() - start,
    )
    return U, info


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


def _closed_form(filt, Unom, parts, start):
    """The closed-form filter as array expressions: the exact half-space projection per row.

    Row by row this is :meth:`MinimallyInvasiveFilter._filter` with the closed
    form (Remark 5): the row ``a'u <= b`` with ``a = L_g V``,
    ``b = -alpha3 - L_f V``; a nominal that satisfies it is returned as it is,
    else ``u = nu - (a'nu - b) / |a|^2 a``; then the same check
    (``residual <= rtol (scale / |a| + |u| + |b| / |a| + |nu|)``) and the same
    treatment of ``L_g V = 0`` (vacuous row, or the explicit law).
    """
    (V, _, Uze), (Lf, Lg) = parts
    N = V.shape[0]
    alpha = filt.sigma * -(Lf + _rowdot(Lg, Uze)) if filt._alpha_fn is None else _vector_alpha(filt, V)
    b = -alpha - Lf
    na = _rownorm(Lg)
    scale = np.abs(alpha) + np.abs(Lf)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        finite_row = np.isfinite(b) & np.isfinite(na)
        inv_na = 1.0 / np.where(na == 0.0, 1.0, na)
        bh = b * inv_na
        degenerate = finite_row & ((na == 0.0) | ~np.isfinite(inv_na) | ~np.isfinite(bh))
        good = finite_row & ~degenerate
        viol = (_rowdot(Lg, Unom) - b) * inv_na
        c = np.where(good & (viol > 0.0), viol * inv_na, 0.0)
        U = Unom - c[:, None] * Lg
        residual = (_rowdot(Lg, U) - b) * inv_na
        unorm = _rownorm(U)
        tol = filt.rtol * (scale * inv_na + unorm + np.abs(bh) + _rownorm(Unom))
    modified = good & (viol > 0.0)
    active = modified & (residual >= -tol)
    status = np.where(modified, "modified", "unchanged").astype(_STATUS_DTYPE)
    checked = np.isfinite(residual) & np.isfinite(unorm) & (residual <= tol)
    fallback = modified & ~checked
    iters = np.zeros(N, dtype=np.int64)
    reason = np.full(N, None, dtype=object)
    for i in np.flatnonzero(fallback):
        if not (np.isfinite(residual[i]) and np.isfinite(unorm[i])):
            reason[i] = f"non-finite solution u = {U[i].tolist()}, slack = 0.0"
        else:
            reason[i] = f"CLF row violated by {residual[i]:.3g} (tolerance {tol[i]:.3g})"
    if not finite_row.all():
        bad = ~finite_row
        fallback |= bad
        residual[bad] = np.nan
        iters[bad] = -1
        for i in np.flatnonzero(bad):
            reason[i] = (
                f"non-finite CLF row (L_fV = {Lf[i]:.3g}, |L_gV| = {na[i]:.3g}, alpha3 = {alpha[i]:.3g})"
            )
    if degenerate.any():  # L_g V = 0: the row holds for every input (vacuous) or for none
        vac = degenerate & (b >= -filt.rtol * scale)
        none = degenerate & ~vac
        U[degenerate] = Unom[degenerate]
        residual[degenerate] = -b[degenerate]
        status[vac] = "vacuous"
        fallback |= none
        iters[none] = -1
        for i in np.flatnonzero(none):
            reason[i] = f"L_g V = 0 and the decay alpha3 cannot be met by any input (b = {b[i]:.3g})"
    if fallback.any():
        i = int(np.flatnonzero(fallback)[0])
        if filt.strict:
            raise SolverError(f"solver {filt.solver!r} failed: {reason[i]} (row {i})")
        if not np.all(np.isfinite(Uze[fallback])):
            raise SolverError(
                f"solver {filt.solver!r} failed ({reason[i]}, row {i}) and the explicit law u_ze(x) "
                "is not finite either: there is no safe input to fall back on"
            )
        U[fallback] = Uze[fallback]
        status[fallback] = "fallback"
        active[fallback] = False
    info = BatchInfo(
        status,
        active,
        fallback,
        reason,
        residual,
        np.zeros(N),
        iters,
        np.full(N, np.nan),
        V,
        True,
        time.perf_counter() - start,
    )
    return U, info
