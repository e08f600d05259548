"""The minimally invasive QP of Remark 5, with the explicit law as fallback.

At a state ``x`` and reference ``z_e``::

    u = argmin |u - nu|^2   s.t.   L_g V(x) u <= -alpha3 - L_f V(x)     (CLF row)
                                    lb <= u <= ub                         (optional)

A nominal that already satisfies the row (and the bounds) is the QP's unique
minimizer: it is returned as it is, without a solve (status ``"unchanged"``).
Otherwise the row is normalized (``|L_g V| = 1``) and the problem scaled to
unit size before it reaches the backend, so that absolute solver tolerances
act as relative ones.  Every answer is checked: finite, the right shape, the
row held to ``rtol`` relative to its terms and to ``|nu|``
(``a'u - b <= rtol (|L_fV| + |alpha3|)/|L_gV| + rtol (|u| + |b| + |nu|)``),
the bounds held, the slack nonnegative, within ``time_limit``.  Any failure -
an exception, no solution, NaN, a misshapen answer, a failed status, a violated
row or bound, the time limit - yields the explicit law ``u_ze(x)`` and is
recorded in :class:`~mininav.StepInfo` (``fallback``, ``reason``); with
``strict=True`` it raises :class:`~mininav.SolverError` instead.  A fallback
whose explicit law is not finite raises :class:`~mininav.SolverError` too:
there is then no safe input to return.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from operator import mul as _mul

import numpy as np

from .._validation import as_vector, in_range, positive
from ..errors import InvalidArgumentError, SolverError
from ..info import FilterOutcome, QuadraticProgram, StepInfo
from ..model.certificates.check import CertificateReport, enforce, is_shipped_certificate
from ..model.certificates.check import check_certificate as _check_certificate
from ..solvers import BackendResult, make_backend
from ..solvers.closed_form import ClosedFormBackend, project_row_box_one
from .batch import filter_batch
from .rows import (
    DEGENERATE_RTOL,
    NU_OVERFLOW,
    decay_sigma,
    degenerate,
    overflows,
    reason_text,
    row_rhs,
    tolerance,
    vacuous,
)

__all__ = ["MinimallyInvasiveFilter", "DEFAULT_SIGMA", "decay_fraction"]

#: The decay fraction ``sigma`` of ``alpha3 = sigma * (-<grad V, f(x, u_ze(x))>)`` when neither the
#: filter nor its certificate gives one (NOTES: never infeasible; 0.5 worked on every scene tried).
DEFAULT_SIGMA = 0.5

_perf = time.perf_counter
#: ``_new(FilterOutcome, (...))`` builds the named tuple in C: ~0.2 us, against ~0.45 us for the
#: generated ``FilterOutcome(...)`` (a Python ``__new__``); the hot returns below use it.
_new = tuple.__new__
_isfinite = math.isfinite
_hypot = math.hypot
_INF = math.inf
_NAN = float("nan")
# NU_OVERFLOW (rows.py): a nominal larger than it times ``max(1, |u_ze(x)|)`` is treated like NaN
# (``"nominal_nonfinite"``): past it the post-solve check, relative to ``|nu|``, could not tell a
# solution from a violation; an answer that large is a fallback (``"solution_nonfinite"``).


def decay_fraction(certificate, sigma: float | None = None) -> float:
    """The ``sigma`` of the decay ``alpha3`` on the right of the CLF row (Remark 5; eq. (8) holds for
    every ``sigma`` in ``(0, 1]``) that a filter on ``certificate`` uses: ``sigma`` if given, else the
    certificate's :attr:`~mininav.Certificate.decay_fraction`, else :data:`DEFAULT_SIGMA`."""
    if sigma is None:
        sigma = getattr(certificate, "decay_fraction", None)
    return in_range("sigma", DEFAULT_SIGMA if sigma is None else sigma, 0.0, 1.0)


def parse_bounds(bounds, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``bounds = (lb, ub)``: each a number (every input) or an array of length m, with ``lb <= ub``.

    Returns float copies; a wrong shape, NaN or ``lb > ub`` is an :class:`InvalidArgumentError`.
    """
    try:
        lo, hi = bounds
    except (TypeError, ValueError):
        raise InvalidArgumentError("bounds must be a pair (lb, ub) of arrays of length m") from None
    lb, ub = _bound("lb", lo, m), _bound("ub", hi, m)
    if np.any(np.isnan(lb)) or np.any(np.isnan(ub)) or np.any(lb > ub):
        raise InvalidArgumentError(f"bounds must satisfy lb <= ub without NaN, got lb={lb}, ub={ub}")
    return lb, ub


def _bound(name: str, value, m: int) -> np.ndarray:
    """One side of ``bounds``: a number (every input) or an array of length m, as a float array."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"bounds: {name} must be a number or an array of length m = {m}, got {type(value).__name__}"
        ) from None
    if arr.ndim == 0:
        return np.full(m, float(arr))
    if arr.shape != (m,):
        raise InvalidArgumentError(
            f"bounds: {name} must be a number or an array of length m = {m} (one entry per input), "
            f"got shape {arr.shape}"
        )
    return arr.copy()


class MinimallyInvasiveFilter:
    """The QP filter of Remark 5, for users' own loops.

    Parameters
    ----------
    system : ControlAffineSystem
    certificate : Certificate, optional
        A *certified* pair (Assumption 2); default ``system.default_certificate()``.
    solver : str
        ``"osqp"`` (default), ``"clarabel"``, ``"closed-form"``, ``"daqp"`` or
        ``"qpsolvers:<name>"``; see :func:`mininav.available_solvers`.
    alpha3 : "sigma", "certificate", float or callable
        The decay on the right of the CLF row.  ``"sigma"`` (default):
        ``alpha3 = sigma * (-<grad V, f(x, u_ze(x))>)``, a fraction of the
        explicit law's own decrease, never infeasible (NOTES).
        ``"certificate"``: the certificate's ``alpha3(V)``.  A float ``c3``:
        ``alpha3 = c3 V``.  A callable: ``alpha3(V) -> float``.
    sigma : float, optional
        In ``(0, 1]``.  Default: the certificate's
        :attr:`~mininav.Certificate.decay_fraction` when it sets one (a pair from
        :func:`mininav.tune` does), else :data:`DEFAULT_SIGMA` (0.5).
    bounds : (lb, ub), optional
        Input box bounds (arrays of length m; ``-inf``/``inf`` allowed).
    slack : float, optional
        Weight ``rho > 0`` of a slack ``delta >= 0`` on the CLF row (cost
        ``rho delta^2``), for when bounds make the row infeasible.  Measured
        here: OSQP needs ~200 iterations at ``rho = 10``, ~2000 at 100 and does
        not converge in 4000 at 1e4 (each such step falls back); Clarabel and
        DAQP are unaffected by rho.  Clarabel needed a tighter refinement
        (``iterative_refinement_abstol=1e-14``, its default here): with 1e-12,
        near ``V = 0`` with a slack and bounds (the row far from the box), 7202
        of 17144 solves of a 30 s run stopped with ``insufficient_progress``.
    rtol : float
        Relative tolerance of the post-solve check (1e-6).
    time_limit : float, optional
        Seconds; a solve that takes longer falls back (and is passed to the
        backend where it supports one).
    strict : bool
        Raise :class:`SolverError` instead of falling back.
    solver_options : dict, optional
        Passed to the backend.
    check_certificate : bool or CertificateReport
        True (default): a user's certificate is checked at construction
        (:func:`mininav.check_certificate`: shapes, the gradient against
        finite differences, eq. (8) along the explicit law) and a failure
        raises :class:`~mininav.InvalidArgumentError`; a class that says
        ``certified = True`` only warns (:class:`~mininav.CertificateWarning`).
        False: the structure only, with a warning.  A report of the same
        certificate (the controller's) is reused.  Shipped pairs are skipped.
    """

    def __init__(
        self,
        system,
        certificate=None,
        solver: str = "osqp",
        *,
        alpha3: str | float | Callable[[float], float] = "sigma",
        sigma: float | None = None,
        bounds=None,
        slack: float | None = None,
        rtol: float = 1e-6,
        time_limit: float | None = None,
        strict: bool = False,
        solver_options: dict | None = None,
        check_certificate: bool | CertificateReport = True,
    ) -> None:
        if certificate is None:
            certificate = system.default_certificate()
        if certificate.system is not None and certificate.system.n != system.n:
            raise InvalidArgumentError(
                f"certificate is for a system with n={certificate.system.n}, got system with n={system.n}"
            )
        if not getattr(certificate, "certified", False) and is_shipped_certificate(certificate, system):
            raise InvalidArgumentError(
                "certificate is not certified (its explicit law does not make V decrease; "
                "see NOTES E5): use ExtendedUnicycleCertificate(law='backstepping') for the QP"
            )
        # A user's certificate is checked, not trusted (a report of the same certificate is reused).
        if not (
            isinstance(check_certificate, CertificateReport) and check_certificate.certificate is certificate
        ):
            check = bool(check_certificate)
            report = _check_certificate(certificate, system, levels=False, numeric=check)
            enforce(report, "MinimallyInvasiveFilter", check=check)
        self.system = system
        self.certificate = certificate
        self.m = m = system.m
        #: The decay fraction in use (the ``sigma`` given, else the certificate's, else the default).
        self.sigma = decay_fraction(certificate, sigma)
        self._alpha_fn = None
        self._alpha_batch = None  # the decay over an array of V, when it has one
        if isinstance(alpha3, str):
            if alpha3 == "certificate":
                self._alpha_fn = certificate.alpha3
                self._alpha_batch = certificate.alpha3_batch
            elif alpha3 != "sigma":
                raise InvalidArgumentError(
                    f"alpha3 must be 'sigma', 'certificate', a positive float or a callable, got {alpha3!r}"
                )
        elif callable(alpha3):
            self._alpha_fn = alpha3
        else:
            c3 = positive("alpha3", alpha3)
            self._alpha_fn = self._alpha_batch = lambda V: c3 * V
        self.alpha3 = alpha3
        self.rtol = positive("rtol", rtol)
        self.time_limit = None if time_limit is None else positive("time_limit", time_limit)
        self.strict = bool(strict)
        self.rho = None if slack is None else positive("slack", slack)
        lb = ub = None
        if bounds is not None:
            lb, ub = parse_bounds(bounds, m)
        self.lb, self.ub = lb, ub
        k = m + (1 if self.rho is not None else 0)
        self._k = k
        P = np.eye(k)
        if self.rho is not None:
            P[m, m] = self.rho
        self._P = P
        blb = bub = None
        if lb is not None or self.rho is not None:
            blb = np.full(k, -np.inf)
            bub = np.full(k, np.inf)
            if lb is not None:
                blb[:m], bub[:m] = lb, ub
            if self.rho is not None:
                blb[m] = 0.0
        self._blb, self._bub = blb, bub
        options = dict(solver_options or {})
        if self.time_limit is not None:
            options.setdefault("time_limit", self.time_limit)
        self.solver = solver
        # The backend sees the slack as z = sqrt(rho) delta, so that its cost matrix is the
        # identity whatever rho (it did not cure OSQP's slow convergence at large rho, see slack).
        self._slack_unit = 1.0 if self.rho is None else 1.0 / math.sqrt(self.rho)
        self.backend = make_backend(solver, np.eye(k), 1, blb, bub, **options)
        self._q = np.zeros(k)
        self._G = np.zeros((1, k))
        if self.rho is not None:
            self._G[0, m] = -self._slack_unit
        self._h = np.zeros(1)
        self._lbs = None if blb is None else np.empty(k)
        self._ubs = None if bub is None else np.empty(k)
        self._lbl = None if lb is None else lb.tolist()
        self._ubl = None if ub is None else ub.tolist()
        self._g0 = self._G[0]
        #: The largest bound's size, ``max |lb_i|, |ub_i|`` (inf without bounds): the QP's scale, as
        #: ``|u| <= |nu| + |b|`` without bounds and a finite box caps it (the one-state and batched filters).
        self.box_scale = math.inf if lb is None else float(np.max(np.abs(np.concatenate([lb, ub]))))
        self._solve = self.backend.solve
        self._lie = system.lie_derivatives
        self._evaluate = certificate.evaluate
        self._n, self._p = system.n, system.p
        # The exact projection runs inline when the backend is the plain closed form without a box
        # (a subclass that overrides solve(), e.g. to inject faults, is called as any backend).
        plain = type(self.backend).solve is ClosedFormBackend.solve and self._k == m
        self._closed = plain and lb is None
        # ... and with a box (unit weights, no slack): its active-set enumeration inline, on the scaled QP
        # the backend would get (its floats, bit for bit), with the same checks after it.
        self._closed_box = plain and lb is not None and bool(getattr(self.backend, "_unit", False))
        self._two = m == 2

    # ------------------------------------------------------------------ rows
    def constraint(self, x, ze):
        """The CLF row ``(a, b)`` with ``a = L_g V``, ``b = -alpha3 - L_f V`` (Remark 5), unnormalized."""
        x = as_vector("x", x, self.system.n)
        ze = as_vector("ze", ze, self.system.p)
        V, grad, u_ze = self.certificate.evaluate(x, ze)
        Lf, Lg = self.system.lie_derivatives(x, grad)
        return Lg, -self.decay(V, Lf, Lg, u_ze) - Lf

    def decay(self, V, Lf, Lg, u_ze) -> float:
        """``alpha3`` at a state, from ``V``, the Lie derivatives and the explicit law ``u_ze``."""
        if self._alpha_fn is None:
            return decay_sigma(self.sigma, Lf, float(Lg @ u_ze))
        return float(self._alpha_fn(V))

    def decay_batch(self, V, Lf, lg_uze):
        """:meth:`decay` over rows: ``V``, ``L_f V`` and ``<L_g V, u_ze>`` are arrays ``(N,)``."""
        if self._alpha_fn is None:
            return decay_sigma(self.sigma, Lf, lg_uze)
        if self._alpha_batch is not None:
            return self._alpha_batch(V)
        return np.array([float(self._alpha_fn(v)) for v in np.asarray(V, dtype=float)])

    def build(self, x, ze, nu) -> QuadraticProgram:
        """The QP at ``(x, ze)`` for nominal ``nu``, in physical units, with the row normalized."""
        nu = as_vector("nu", nu, self.m)
        a, b = self.constraint(x, ze)
        na = float(np.linalg.norm(a))
        G = np.zeros((1, self._k))
        G[0, : self.m] = a / na if na > 0 else a
        if self.rho is not None:
            G[0, self.m] = -1.0
        q = np.zeros(self._k)
        q[: self.m] = -nu
        h = np.array([b / na if na > 0 else b])
        return QuadraticProgram(
            self._P.copy(),
            q,
            G,
            h,
            None if self._blb is None else self._blb.copy(),
            None if self._bub is None else self._bub.copy(),
        )

    # ----------------------------------------------------------------- solve
    def solve(self, x, ze, nu) -> tuple[np.ndarray, StepInfo]:
        """Filter the nominal input ``nu`` at state ``x`` for reference ``ze``.

        This is the QP alone: it knows nothing of obstacles.  Obstacle safety
        needs the governor and the safe level too, which
        :class:`~mininav.PathFollowingController` adds.

        Returns
        -------
        u : ndarray (m,)
        info : StepInfo
            ``d``, ``tau`` and ``tau_dot`` are ``nan`` (no governor here).
        """
        x = as_vector("x", x, self._n)
        ze = as_vector("ze", ze, self._p)
        nu = as_vector("nu", nu, self.m)
        V, grad, u_ze = self._evaluate(x, ze)
        out = self.filter_prepared(x, nu, V, grad, u_ze)
        return out.u, StepInfo.from_outcome(out, self.solver, V, _NAN, _NAN, _NAN, ze, nu)

    def _fallback(
        self, code: str, u_ze, solve_time=0.0, res=_NAN, iterations=None, **values
    ) -> FilterOutcome:
        """The explicit law ``u_ze(x)`` in place of a failed answer (or :class:`SolverError` if strict)."""
        reason = reason_text(code, **values)
        if self.strict:
            raise SolverError(f"solver {self.solver!r} failed: {reason}")
        if not all(map(_isfinite, u_ze.tolist())):
            raise SolverError(
                f"solver {self.solver!r} failed ({reason}) and the explicit law u_ze(x) = {u_ze.tolist()} "
                "is not finite either: there is no safe input to fall back on"
            )
        u = self.fallback_input(u_ze)
        return FilterOutcome(u, "fallback", False, True, reason, code, solve_time, 0.0, res, iterations)

    def fallback_input(self, u_ze: np.ndarray) -> np.ndarray:
        """The fallback: the explicit law ``u_ze(x)``, clipped to the bounds (bounds are hard limits).

        Inside the controller's capped tube (:class:`~mininav.core.safety.BoxCappedLevel`) the law is in
        the box already, and it is returned as it is; only outside it (a start outside the tube)
        does the clip act.  Without bounds it is ``u_ze`` itself.
        """
        lbl, ubl = self._lbl, self._ubl
        if lbl is None or ubl is None or self._in_box(u_ze.tolist()):
            return u_ze
        return np.clip(u_ze, self.lb, self.ub)

    def _in_box(self, u) -> bool:
        """``lb <= u <= ub`` (lists of floats), exactly."""
        for v, lo, hi in zip(u, self._lbl or (), self._ubl or (), strict=False):
            if not lo <= v <= hi:
                return False
        return True

    def _degenerate(self, nl, b, scale, u_ze) -> FilterOutcome:
        """``L_g V = 0``: the row ``0 u <= b`` holds for every input, or for none (Remark 5)."""
        lbl, ubl = self._lbl, self._ubl
        u = (
            nl
            if lbl is None or ubl is None
            else [min(max(v, lo), hi) for v, lo, hi in zip(nl, lbl, ubl, strict=False)]
        )
        if vacuous(b, self.rtol, scale):
            return FilterOutcome(np.array(u), "vacuous", False, False, None, None, 0.0, 0.0, -b, 0)
        if self.rho is not None:  # only the slack can meet the row: delta = -b
            return FilterOutcome(np.array(u), "modified", True, False, None, None, 0.0, -b, 0.0, 0)
        return self._fallback("row_infeasible", u_ze, res=-b, b=b)

    def filter_prepared(self, x, nu, V, grad, u_ze, relax: float = 0.0) -> FilterOutcome:
        """One filter call on prepared, unchecked arguments: the fast path of control loops.

        Parameters
        ----------
        x : ndarray (n,)
            The state (float64, finite: not checked).
        nu : ndarray (m,)
            The nominal input (float64).  A non-finite or overflowing one,
            ``|nu| > NU_OVERFLOW max(1, |u_ze|)`` (1e15), falls back
            (``"nominal_nonfinite"``), as NaN does.
        V, grad, u_ze
            The certificate's ``evaluate(x, ze)``.
        relax : float
            ``>= 0``; loosens the row to ``<grad V, f(x, u)> <= -alpha3 + relax``
            (the controller's floor near ``V = 0``; 0 is the row of Remark 5).

        Returns
        -------
        FilterOutcome

        Notes
        -----
        The scalar work is done on Python floats (``m`` is small): numpy
        calls on 2-vectors cost more than the arithmetic.  A nominal that
        already satisfies the row (and the bounds) is the QP's unique
        minimizer and is returned as it is, without a solve.
        """
        Lf, Lg = self._lie(x, grad)
        Lf = float(Lf)  # a numpy scalar would make every operation below slower (and warn)
        lg = Lg.tolist()
        nl = nu.tolist()
        # m = 2 (the shipped systems): the sums of products below written out, with the additions of
        # sum(map(mul, a, b)) in its order, ((0.0 + a0 b0) + a1 b1): the same numbers, bit for bit.
        two = self._two
        if two:
            lg0, lg1 = lg[0], lg[1]
            nl0, nl1 = nl
        nnorm = _hypot(*nl)
        if not nnorm <= NU_OVERFLOW and not nnorm <= NU_OVERFLOW * max(1.0, _hypot(*u_ze.tolist())):
            out = self._fallback("nominal_nonfinite", u_ze)  # NaN, inf or overflowing: like NaN
            if _isfinite(nnorm):
                out = out._replace(reason=f"{out.reason}: |nu| = {nnorm:.3g} > 1e15 max(1, |u_ze(x)|)")
            return out
        if self._alpha_fn is None:
            uz = u_ze.tolist()
            lg_uze = 0.0 + lg0 * uz[0] + lg1 * uz[1] if two else sum(map(_mul, lg, uz))
            alpha = decay_sigma(self.sigma, Lf, lg_uze)
        else:
            try:
                alpha = float(self._alpha_fn(V))
            except Exception as exc:
                return self._fallback("alpha3_raised", u_ze, exc=f"{type(exc).__name__}: {exc}")
        b, scale = row_rhs(alpha, Lf, relax)
        na = _hypot(*lg)
        if not (_isfinite(b) and _isfinite(na)):
            return self._fallback("row_nonfinite", u_ze, Lf=Lf, na=na, alpha=alpha)
        if na * nnorm <= DEGENERATE_RTOL * scale and degenerate(na, nnorm + _hypot(*u_ze.tolist()), scale):
            return self._degenerate(nl, b, scale, u_ze)  # L_g V is 0, or rounding noise (rows.degenerate)
        inv_na = 1.0 / na
        bh = b * inv_na  # the normalized row is a'u <= bh with a = L_gV / |L_gV|
        if not (inv_na < _INF and _isfinite(bh)):  # |L_g V| so small that the row overflows
            return self._degenerate(nl, b, scale, u_ze)
        viol = ((0.0 + lg0 * nl0 + lg1 * nl1 if two else sum(map(_mul, lg, nl))) - b) * inv_na
        lbl, ubl = self._lbl, self._ubl
        if viol <= 0.0 and (lbl is None or self._in_box(nl)):
            return _new(FilterOutcome, (nu.copy(), "unchanged", False, False, None, None, 0.0, 0.0, viol, 0))
        t0 = _perf()
        it: int | None
        if self._closed:  # the exact projection, inline (no bounds, no slack by construction)
            c = viol * inv_na
            if c < _INF and two:
                ul = [nl0 - c * lg0, nl1 - c * lg1]
            elif c < _INF:
                ul = [v - c * w for v, w in zip(nl, lg, strict=False)]
            else:  # |L_g V| near the smallest float: project along the unit normal instead
                ul = [v - viol * (w * inv_na) for v, w in zip(nl, lg, strict=False)]
            dt = _perf() - t0
            slack, it, ok, status = 0.0, 0, True, "solved"
        else:
            solved = self._solve_scaled(nl, lg, inv_na, bh, viol, nnorm, u_ze, t0)
            if isinstance(solved, FilterOutcome):  # a fallback
                return solved
            ul, slack, it, ok, status, dt = solved
        # A NaN anywhere in u or the slack makes the residual NaN; an infinity makes |u| infinite.
        residual = ((0.0 + lg0 * ul[0] + lg1 * ul[1] if two else sum(map(_mul, lg, ul))) - b) * inv_na - slack
        unorm = _hypot(*ul)
        tol = tolerance(self.rtol, scale, inv_na, unorm, bh, nnorm)
        if not (_isfinite(residual) and unorm <= NU_OVERFLOW) and (
            not _isfinite(residual) or overflows(unorm, _hypot(*u_ze.tolist()))
        ):
            return self._fallback("solution_nonfinite", u_ze, dt, residual, it, u=ul, slack=slack)
        if not ok:
            return self._fallback("solver_status", u_ze, dt, residual, it, status=status)
        if residual > tol:
            return self._fallback("row_violated", u_ze, dt, residual, it, residual=residual, tol=tol)
        if (
            lbl is not None
            and ubl is not None
            and not all(lo - tol <= v <= hi + tol for v, lo, hi in zip(ul, lbl, ubl, strict=False))
        ):
            return self._fallback("bounds_violated", u_ze, dt, residual, it, u=ul)
        if lbl is not None and ubl is not None and not self._in_box(ul):
            # Bounds are hard limits: the solver's last tolerance is clipped off (the row moves by as much).
            ul = [min(max(v, lo), hi) for v, lo, hi in zip(ul, lbl, ubl, strict=False)]
            residual = (sum(map(_mul, lg, ul)) - b) * inv_na - slack
        if slack < -tol:
            return self._fallback("negative_slack", u_ze, dt, residual, it, slack=slack)
        fields = (np.array(ul), "modified", residual >= -tol, False, None, None, dt, slack, residual, it)
        return _new(FilterOutcome, fields)

    def _solve_scaled(self, nl, lg, inv_na, bh, viol, nnorm, u_ze, t0):
        """The QP on the row ``a'u <= bh`` (``a = lg inv_na``) scaled by the solution's size: the closed form
        with a box inline, else the backend.  ``(u, slack, iterations, ok, status, solve time)`` as Python
        floats, or the fallback's :class:`FilterOutcome` when the backend fails."""
        lbl, ubl = self._lbl, self._ubl
        # The solution's size: |u|, delta <= |nu| + |bh| when nu violates the row; when only the
        # box is violated, the box caps it (scaling by a far-away |bh| cost Clarabel accuracy).
        s = max(abs(bh) if viol > 0.0 else min(abs(bh), self.box_scale), nnorm) or 1.0
        inv = 1.0 / s
        if self._closed_box:  # the backend's own arithmetic on the scaled QP, without its array calls
            assert lbl is not None and ubl is not None
            yl = project_row_box_one(
                [v * inv for v in nl],
                [w * inv_na for w in lg],
                bh * inv,
                [v * inv for v in lbl],
                [v * inv for v in ubl],
            )
            dt = _perf() - t0
            if yl is None:  # the box misses the half-space
                return self._fallback("no_solution", u_ze, dt, _NAN, 0, status="infeasible")
            ul = [v * s for v in yl]
            slack, it, ok, status = 0.0, 0, True, "solved"
        else:
            q, g0, h = self._q, self._g0, self._h
            for i, v in enumerate(nl):
                q[i] = -v * inv
                g0[i] = lg[i] * inv_na
            h[0] = bh * inv
            lb = ub = None
            blb, bub = self._blb, self._bub
            if blb is not None and bub is not None and lbl is not None:
                lb = np.multiply(blb, inv, out=self._lbs)
                ub = np.multiply(bub, inv, out=self._ubs)
            try:
                res = self._solve(q, self._G, h, lb, ub)
            except Exception as exc:  # any backend fault falls back (or raises in strict mode)
                return self._fallback("solver_raised", u_ze, _perf() - t0, exc=f"{type(exc).__name__}: {exc}")
            dt = _perf() - t0
            if self.time_limit is not None and dt > self.time_limit:
                return self._fallback("time_limit", u_ze, dt, dt=dt, limit=self.time_limit)
            if type(res) is not BackendResult:
                return self._fallback("bad_result", u_ze, dt, kind=type(res).__name__)
            y, status, ok, it = res
            if y is None:
                return self._fallback("no_solution", u_ze, dt, _NAN, it, status=status)
            try:
                yl = (
                    y
                    if type(y) is list
                    else (
                        y.tolist()
                        if type(y) is np.ndarray
                        else np.asarray(y, dtype=float).reshape(-1).tolist()
                    )
                )
                if len(yl) != self._k:
                    raise ValueError
                if self.rho is None:
                    ul = [v * s for v in yl]
                    slack = 0.0
                else:
                    ul = [v * s for v in yl[:-1]]
                    slack = float(yl[-1]) * (s * self._slack_unit)
            except (TypeError, ValueError):
                return self._fallback("misshapen", u_ze, dt, _NAN, it, y=y, k=self._k)
        return ul, slack, it, ok, status, dt

    def filter_batch(self, X, Ze, Unom):
        """Filter N states at once (rows of ``X``, ``Ze``, ``Unom``): :func:`mininav.filter.filter_batch`."""
        return filter_batch(self, X, Ze, Unom)

    def __repr__(self) -> str:
        return f"MinimallyInvasiveFilter(solver={self.solver!r}, alpha3={self.alpha3!r}, sigma={self.sigma})"
