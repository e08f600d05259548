"""The minimally invasive QP of Remark 5, with the explicit law as fallback.

At a state ``x`` and reference ``z_e``::

    u = argmin |u - nu|^2   s.t.   L_g V(x) u <= -alpha3 - L_f V(x)     (CLF row)
                                    lb <= u <= ub                         (optional)

The row is normalized (``|L_g V| = 1``) and the problem scaled to unit size
before it reaches the backend, so that absolute solver tolerances act as
relative ones.  Every answer is checked: finite, the row held to ``rtol``
(relative), the bounds held.  Any failure - an exception, no solution, NaN, a
failed status, a violated row, the time limit - yields the explicit law
``u_ze(x)`` and is recorded in :class:`~mininav.StepInfo`; with
``strict=True`` it raises :class:`~mininav.SolverError` instead.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from ._validation import as_vector, in_range, positive
from .errors import InvalidArgumentError, SolverError
from .info import QuadraticProgram, StepInfo
from .solvers import make_backend

__all__ = ["MinimallyInvasiveFilter"]

_perf = time.perf_counter
_NAN = float("nan")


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
    sigma : float
        In ``(0, 1]``; 0.5 by default.
    bounds : (lb, ub), optional
        Input box bounds (arrays of length m; ``-inf``/``inf`` allowed).
    slack : float, optional
        Weight ``rho > 0`` of a slack ``delta >= 0`` on the CLF row (cost
        ``rho delta^2``), for when bounds make the row infeasible.
    rtol : float
        Relative tolerance of the post-solve check (1e-6).
    time_limit : float, optional
        Seconds; a solve that takes longer falls back (and is passed to the
        backend where it supports one).
    strict : bool
        Raise :class:`SolverError` instead of falling back.
    solver_options : dict, optional
        Passed to the backend.
    """

    def __init__(
        self,
        system,
        certificate=None,
        solver: str = "osqp",
        *,
        alpha3: str | float | Callable[[float], float] = "sigma",
        sigma: float = 0.5,
        bounds=None,
        slack: float | None = None,
        rtol: float = 1e-6,
        time_limit: float | None = None,
        strict: bool = False,
        solver_options: dict | None = None,
    ) -> None:
        if certificate is None:
            certificate = system.default_certificate()
        if certificate.system is not None and certificate.system.n != system.n:
            raise InvalidArgumentError(
                f"certificate is for a system with n={certificate.system.n}, got system with n={system.n}"
            )
        if not getattr(certificate, "certified", True):
            raise InvalidArgumentError(
                "certificate is not certified (its explicit law does not make V decrease; "
                "see NOTES E5): use ExtendedUnicycleCertificate(law='backstepping') for the QP"
            )
        self.system = system
        self.certificate = certificate
        self.m = m = system.m
        self.sigma = in_range("sigma", sigma, 0.0, 1.0)
        self._alpha_fn = None
        if isinstance(alpha3, str):
            if alpha3 == "certificate":
                self._alpha_fn = certificate.alpha3
            elif alpha3 != "sigma":
                raise InvalidArgumentError(
                    f"alpha3 must be 'sigma', 'certificate', a positive float or a callable, got {alpha3!r}"
                )
        elif callable(alpha3):
            self._alpha_fn = alpha3
        else:
            c3 = positive("alpha3", alpha3)
            self._alpha_fn = lambda V: c3 * V
        self.alpha3 = alpha3
        self.rtol = positive("rtol", rtol)
        self.time_limit = None if time_limit is None else positive("time_limit", time_limit)
        self.strict = bool(strict)
        self.rho = None if slack is None else positive("slack", slack)
        lb = ub = None
        if bounds is not None:
            try:
                lo, hi = bounds
            except (TypeError, ValueError):
                raise InvalidArgumentError("bounds must be a pair (lb, ub) of arrays of length m") from None
            lb = np.broadcast_to(np.asarray(lo, float), (m,)).copy()
            ub = np.broadcast_to(np.asarray(hi, float), (m,)).copy()
            if np.any(np.isnan(lb)) or np.any(np.isnan(ub)) or np.any(lb > ub):
                raise InvalidArgumentError(f"bounds must satisfy lb <= ub without NaN, got lb={lb}, ub={ub}")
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
        self.backend = make_backend(solver, P, 1, blb, bub, **options)
        self._q = np.zeros(k)
        self._G = np.zeros((1, k))
        if self.rho is not None:
            self._G[0, m] = -1.0
        self._h = np.zeros(1)

    # ------------------------------------------------------------------ rows
    def constraint(self, x, ze):
        """The CLF row ``(a, b)`` with ``a = L_g V``, ``b = -alpha3 - L_f V`` (Remark 5), unnormalized."""
        x = as_vector("x", x, self.system.n)
        ze = as_vector("ze", ze, self.system.p)
        V, grad, u_ze = self.certificate.evaluate(x, ze)
        Lf, Lg = self.system.lie_derivatives(x, grad)
        return Lg, -self._decay(V, Lf, Lg, u_ze) - Lf

    def _decay(self, V, Lf, Lg, u_ze) -> float:
        if self._alpha_fn is None:
            return self.sigma * -(Lf + float(Lg @ u_ze))
        return float(self._alpha_fn(V))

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
        return QuadraticProgram(self._P.copy(), q, G, h,
                                None if self._blb is None else self._blb.copy(),
                                None if self._bub is None else self._bub.copy())

    # ----------------------------------------------------------------- solve
    def solve(self, x, ze, nu) -> tuple[np.ndarray, StepInfo]:
        """Filter the nominal input ``nu`` at state ``x`` for reference ``ze``.

        Returns
        -------
        u : ndarray (m,)
        info : StepInfo
            ``d``, ``tau`` and ``tau_dot`` are ``nan`` (no governor here).
        """
        x = as_vector("x", x, self.system.n)
        ze = as_vector("ze", ze, self.system.p)
        nu = as_vector("nu", nu, self.m)
        V, grad, u_ze = self.certificate.evaluate(x, ze)
        out = self._filter(x, nu, V, grad, u_ze)
        u = out[0]
        return u, StepInfo(out[1], out[2], out[3], out[4], self.solver, out[5], out[6], out[7], out[8],
                           V, _NAN, _NAN, _NAN, ze, nu)

    def _fail(self, reason: str, u_ze):
        if self.strict:
            raise SolverError(f"solver {self.solver!r} failed: {reason}")
        return u_ze

    def _filter(self, x, nu, V, grad, u_ze):
        """Core of one filter call; returns a tuple for the controller's hot path.

        ``(u, status, active, fallback, reason, solve_time, slack, residual, iterations)``
        """
        Lf, Lg = self.system.lie_derivatives(x, grad)
        if self._alpha_fn is None:
            alpha = self.sigma * -(Lf + float(Lg @ u_ze))
        else:
            try:
                alpha = float(self._alpha_fn(V))
            except Exception as exc:
                u = self._fail(f"alpha3 raised {type(exc).__name__}: {exc}", u_ze)
                return u, "fallback", False, True, f"alpha3 raised {type(exc).__name__}", 0.0, 0.0, _NAN, None
        b = -alpha - Lf
        na = math.sqrt(float(Lg @ Lg))
        m = self.m
        scale_terms = (abs(alpha) + abs(Lf))
        if na == 0.0 or not math.isfinite(na):
            tol = self.rtol * scale_terms
            if b >= -tol and self._blb is None:
                return nu.copy(), "vacuous", False, False, None, 0.0, 0.0, -b, 0
            if na == 0.0 and b < -tol:
                reason = "L_g V = 0 and the decay alpha3 cannot be met by any input"
                return self._fail(reason, u_ze), "fallback", False, True, reason, 0.0, 0.0, -b, None
        a = Lg / na
        bh = b / na
        s = max(float(np.max(np.abs(nu))), float(np.max(np.abs(u_ze))), abs(bh), 1e-300)
        inv = 1.0 / s
        q = self._q
        q[:m] = nu
        q[:m] *= -inv
        self._G[0, :m] = a
        self._h[0] = bh * inv
        lb = ub = None
        if self._blb is not None:
            lb = self._blb * inv
            ub = self._bub * inv
        t0 = _perf()
        try:
            res = self.backend.solve(q, self._G, self._h, lb, ub)
        except Exception as exc:  # any backend fault falls back (or raises in strict mode)
            dt = _perf() - t0
            reason = f"solver raised {type(exc).__name__}: {exc}"
            return self._fail(reason, u_ze), "fallback", False, True, reason, dt, 0.0, _NAN, None
        dt = _perf() - t0
        y = None if res is None else res.x
        if y is None:
            reason = "no solution" if res is None else f"no solution (status {res.status})"
            return self._fail(reason, u_ze), "fallback", False, True, reason, dt, 0.0, _NAN, None
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape[0] != self._k or not np.all(np.isfinite(y)):
            reason = "non-finite or misshapen solution"
            return self._fail(reason, u_ze), "fallback", False, True, reason, dt, 0.0, _NAN, res.iterations
        u = y[:m] * s
        slack = float(y[m]) * s if self.rho is not None else 0.0
        residual = float(a @ u) - slack - bh
        unorm = float(np.max(np.abs(u)))
        tol = self.rtol * (scale_terms / na + unorm + abs(bh))
        reason = None
        if not res.ok:
            reason = f"solver status {res.status}"
        elif residual > tol:
            reason = f"CLF row violated by {residual:.3g} (tolerance {tol:.3g})"
        elif self.lb is not None and (np.any(u < self.lb - tol) or np.any(u > self.ub + tol)):
            reason = "input bounds violated"
        elif slack < -tol:
            reason = f"negative slack {slack:.3g}"
        elif self.time_limit is not None and dt > self.time_limit:
            reason = f"time limit exceeded ({dt:.3g} s > {self.time_limit:.3g} s)"
        if reason is not None:
            return self._fail(reason, u_ze), "fallback", False, True, reason, dt, 0.0, residual, res.iterations
        active = float(a @ nu) - bh > 0.0
        return u, ("modified" if active else "unchanged"), active, False, None, dt, slack, residual, res.iterations

    def filter_batch(self, X, Ze, Unom):
        """Filter N states at once (rows of ``X``, ``Ze``, ``Unom``); see :mod:`mininav.batch`."""
        from .batch import filter_batch

        return filter_batch(self, X, Ze, Unom)

    def __repr__(self) -> str:
        return f"MinimallyInvasiveFilter(solver={self.solver!r}, alpha3={self.alpha3!r}, sigma={self.sigma})"
