"""A controller designed for its sampling period: the zero-order-hold (ZOH) model and its certificate.

A digital controller reads ``x_k = x(k h)``, computes ``u_k`` and holds it over
``[k h, (k + 1) h)``.  This module gives what the sampled design of
:class:`~mininav.PathFollowingController` (``dt=h``) needs:

* :func:`zoh` - the exact discretization ``x(t) = Phi(t) x_k + Gamma(t) u_k``
  of a linear plant, from ``expm([[A, B], [0, 0]] t)``;
* :class:`DiscreteQuadraticCertificate` - ``V = e' P_d e`` and ``u = u_e + K_d e``
  from the discrete Riccati equation (DARE) on the ZOH model, with the
  continuous weights scaled by the period (``Q h``, ``R h``), together with
  the factor ``s_h`` of the level that covers the motion *between* samples;
* :class:`HoldModel` - the held interval predicted from ``(x_k, u_k)``:
  exactly for a linear plant, by DOP853 otherwise, with a lower bound on the
  clearance along the whole interval;
* :func:`tube_speed_bound` - a bound on the output speed ``|z'|`` over a
  sublevel set of the shipped unicycle pairs (the Lipschitz margin of the
  nonlinear design, in the spirit of Breeden et al. 2022).

The guarantee and its assumptions are stated in the Concepts page
("Sampled data").
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

from .._validation import positive, positive_definite
from ..errors import InfeasibleError, InvalidArgumentError
from .certificates.quadratic import QuadraticCertificate
from .systems import LinearSystem

__all__ = ["zoh", "DiscreteQuadraticCertificate", "HoldModel", "held_flow", "tube_speed_bound"]

#: Points of the t-grid on which ``lambda_min(S(t))`` is minimized over one hold.
HOLD_GRID = 400
#: The tolerances of the held interval's integration (DOP853), for the design and the simulators alike.
HOLD_RTOL, HOLD_ATOL = 1e-10, 1e-12


def held_flow(system, x, u, t, rtol: float = HOLD_RTOL, atol: float = HOLD_ATOL):
    """The states ``(len(t), n)`` at the offsets ``t`` (increasing, from 0) under ``u`` held from ``x``.

    The one held-input integrator of the package: the sampled design's hold
    (:class:`HoldModel`) and the simulators (:func:`~mininav.sim.simulate_sampled`,
    :func:`~mininav.simulate_batch` with ``dt=``) call it, so the interval the design checks is the
    interval the simulation runs.  A system's closed form
    (:meth:`~mininav.ControlAffineSystem.hold_states`) when it has one, else
    :func:`scipy.integrate.solve_ivp` (DOP853, ``rtol``, ``atol``).  Returns ``(X, nfev, message)``:
    ``X`` None when the integration failed or left the finite numbers, with ``message`` saying why.
    """
    t = np.asarray(t, dtype=float)
    X = system.hold_states(x, u, t)
    if X is not None:
        return (X, 0, "") if np.all(np.isfinite(X)) else (None, 0, "the closed-form hold is not finite")
    f, g = system.f, system.g

    def plant(_t, y):
        return f(y) + g(y) @ u

    sol = solve_ivp(plant, (0.0, float(t[-1])), x, method="DOP853", rtol=rtol, atol=atol, t_eval=t)
    if not sol.success or sol.y.shape[1] != len(t) or not np.all(np.isfinite(sol.y)):
        return None, sol.nfev, sol.message if not sol.success else "the state became non-finite"
    return sol.y.T, sol.nfev, ""


def zoh(system, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma)`` with ``x(t) = Phi x(0) + Gamma u`` for ``u`` held over ``[0, t]`` (exact ZOH).

    From ``expm([[A, B], [0, 0]] t)`` (machine precision).
    """
    n, m = system.n, system.m
    M = np.zeros((n + m, n + m))
    M[:n, :n] = system.A
    M[:n, n:] = system.B
    E = scipy.linalg.expm(M * t)
    return E[:n, :n], E[:n, n:]


class DiscreteQuadraticCertificate(QuadraticCertificate):
    """The LQR pair of the ZOH model of period ``h``: ``V = e' P_d e``, ``u = u_e + K_d e`` held.

    ``P_d`` solves the DARE of ``(A_d, B_d) = zoh(system, h)`` with the weights
    ``Q h`` and ``R h`` (the continuous running cost ``e'Qe + u'Ru`` times the
    period: as ``h -> 0``, ``P_d -> P`` of CARE and ``K_d -> K``), and
    ``K_d = -(R h + B_d' P_d B_d)^-1 B_d' P_d A_d``.  Along the held law,
    ``V(e_{k+1}) - V(e_k) = -e_k' (Q h + K_d' R h K_d) e_k < 0`` exactly (ze fixed).

    **The motion between samples.**  Under the held law ``e(t) = M(t) e_k`` with
    ``M(t) = Phi(t) + Gamma(t) K_d``, so the output error ``z(t) - z_e`` lies in
    the ellipse ``C M(t) {e : e' P_d e <= V_k}``, i.e. ``|z(t) - z_e|^2 <= V_k / s_h``
    for every ``t`` in ``[0, h]`` with

    ``s_h = 1 / max_t |C M(t) P_d^-1/2|_2^2``.

    The maximum is taken on a grid of :data:`HOLD_GRID` points plus a rigorous
    Lipschitz bound in ``t`` between them (``dM/dt = A M + B K_d``, and
    ``|M(t)| <= e^{|A| h} (1 + h |B K_d|)``), so ``s_h`` never overstates the
    exact value.  The safe level ``d_h(z_e) = s_h dist(z_e, O)^2`` then keeps
    the whole held interval out of the obstacles (:attr:`hold_factor`).

    Parameters
    ----------
    system : LinearSystem
    h : float
        The sampling period [s].
    Q, R : ndarray, optional
        The continuous weights (default the system's ``Q`` and ``R``).
    """

    def __init__(self, system, h: float, Q=None, R=None) -> None:
        if not isinstance(system, LinearSystem):
            raise InvalidArgumentError(
                f"system must be a LinearSystem for a DARE certificate, got {type(system).__name__}"
            )
        h = positive("dt", h)
        Q = np.asarray(system.Q if Q is None else Q, dtype=float)
        R = np.asarray(system.R if R is None else R, dtype=float)
        positive_definite("Q", Q)
        positive_definite("R", R)
        Ad, Bd = zoh(system, h)
        try:
            Pd = scipy.linalg.solve_discrete_are(Ad, Bd, Q * h, R * h)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise InfeasibleError(
                f"the DARE of the ZOH model at dt = {h:g} s has no solution: {exc}"
            ) from None
        Pd = 0.5 * (Pd + Pd.T)
        Kd = -np.linalg.solve(R * h + Bd.T @ Pd @ Bd, Bd.T @ Pd @ Ad)
        closed = Ad + Bd @ Kd
        if np.max(np.abs(np.linalg.eigvals(closed))) >= 1.0:
            raise InfeasibleError(f"the DARE gain does not stabilize the ZOH model at dt = {h:g} s")
        super().__init__(system, Pd, Kd)
        self._plant: LinearSystem = system
        # Certified for the held law: V(e_{k+1}) - V(e_k) = -e_k' W_d e_k < 0 (W_d positive definite).
        self.certified = True
        self.Q, self.R = Q.copy(), R.copy()
        self.h = h
        self.Ad, self.Bd = Ad, Bd
        #: ``Q h + K_d' R h K_d``: ``V_k - V_{k+1} = e_k' W_d e_k`` along the held law.
        self.Wd = Q * h + Kd.T @ (R * h) @ Kd
        self.hold_factor = self._hold_factor()

    def _hold_factor(self) -> float:
        """``s_h = 1 / max_t |C M(t) P_d^-1/2|^2`` over ``t in [0, h]``, never overstated."""
        system, h, K = self._plant, self.h, self.K
        A, B, C = system.A, system.B, system.C
        L = np.linalg.cholesky(np.linalg.inv(self.P))  # P^-1 = L L'
        ts = np.linspace(0.0, h, HOLD_GRID + 1)
        step_phi, step_gam = zoh(system, ts[1])
        Phi, Gam = np.eye(system.n), np.zeros_like(B)
        sigma = 0.0
        for _ in ts:
            M = Phi + Gam @ K
            sigma = max(sigma, float(np.linalg.norm(C @ M @ L, 2)))
            Phi, Gam = step_phi @ Phi, step_phi @ Gam + step_gam
        nA, nBK = float(np.linalg.norm(A, 2)), float(np.linalg.norm(B @ K, 2))
        M_bar = math.exp(nA * h) * (1.0 + h * nBK)
        lip = float(np.linalg.norm(C, 2)) * (nA * M_bar + nBK) * float(np.linalg.norm(L, 2))
        sigma += 0.5 * (h / HOLD_GRID) * lip
        return 1.0 / (sigma * sigma)

    def hold_radial_level(self, r):
        """``s_h r^2``: the level that keeps the held interval in ``dist(z_e, O)`` (see the class).

        Not :meth:`radial_level` (the at-sample ``lambda_min(S) r^2`` it inherits, which the
        continuous maths keeps): :class:`~mininav.core.safety.SampledDataLevel` uses this one.
        """
        s = self.hold_factor
        if type(r) is float:
            return s * r * r
        r = np.asarray(r, dtype=float)
        return s * r * r


def tube_speed_bound(certificate):
    """``vbar(rho)``: a bound on ``|z'|`` at the states of ``{V_ze <= g(rho)}``, or None.

    The certificate's :meth:`~mininav.Certificate.output_speed_bound` (a capability: None when the
    pair has none, or is not a :class:`~mininav.Certificate`).  The shipped unicycle pairs give
    ``1.2501 gain rho^3`` (kinematic) and that plus ``sqrt(2 g(rho) / mu)`` (extended, certified law).
    """
    probe = getattr(certificate, "output_speed_bound", None)
    return probe() if callable(probe) else None


def hold_margin_table(radial, speed, h: float, r_max: float, points: int = 2001):
    """``(r, rho)``: the largest ``rho <= r`` with ``rho + h vbar(rho) <= r``, tabulated on ``[0, r_max]``.

    ``rho + h vbar(rho)`` is convex and increasing (``vbar`` is), so ``rho(r)``
    is concave and its linear interpolation never overstates it.
    """
    rho = np.linspace(0.0, r_max, 4 * points)
    reach = rho + h * np.asarray(speed(rho), dtype=float)
    r = np.linspace(0.0, r_max, points)
    # The largest tabulated rho whose reach is <= r (a lower bound of the exact one).
    idx = np.searchsorted(reach, r, side="right") - 1
    return r, rho[np.maximum(idx, 0)]


class HoldModel:
    """The held interval ``[t_k, t_k + h]`` from ``(x_k, u_k)``: states on a grid, and the clearance along it.

    Linear plants are propagated exactly (:func:`zoh` on each grid step), systems with a closed-form
    hold (:meth:`~mininav.ControlAffineSystem.hold_states`: the kinematic unicycle, a held ``(v, w)``
    drives it along a circular arc) exactly too; others by
    :func:`held_flow` (DOP853 at :data:`HOLD_RTOL`), as :func:`~mininav.sim.simulate_sampled`
    integrates them.

    Parameters
    ----------
    system : ControlAffineSystem
    h : float
        The period [s].
    points : int
        Grid steps per hold (the clearance bound is rigorous between them
        where ``|z'|`` is convex in ``t``; see :meth:`clearance`).
    """

    def __init__(self, system, h: float, points: int = 10) -> None:
        self.system = system
        self.h = positive("dt", h)
        self.points = int(points)
        self.offsets = np.linspace(0.0, self.h, self.points + 1)
        self.linear = isinstance(system, LinearSystem)
        self._n = system.n
        if self.linear:
            step_phi, step_gam = zoh(system, self.h / self.points)
            Phi = np.empty((self.points + 1, system.n, system.n))
            Gam = np.empty((self.points + 1, system.n, system.m))
            Phi[0], Gam[0] = np.eye(system.n), 0.0
            for j in range(
                self.points
            ):  # Phi(t + delta) = Phi(delta) Phi(t), Gam(t + delta) = Phi(delta) Gam(t) + Gam(delta)
                Phi[j + 1] = step_phi @ Phi[j]
                Gam[j + 1] = step_phi @ Gam[j] + step_gam
            self._Phi, self._Gam = Phi, Gam  # (J+1, n, n), (J+1, n, m)
            self._Phi1, self._Gam1 = Phi[-1].copy(), Gam[-1].copy()  # the whole hold (contiguous)
            self._C = system.C
            self._CA, self._CB = system.C @ system.A, system.C @ system.B
            self._CB_zero = not np.any(self._CB)  # z' = C A x alone (the double integrator)
            # z' = C A x + C B u is affine in t when C A^2 = 0 and C A B = 0 (the double integrator).
            self._affine_speed = bool(
                np.allclose(self._CA @ system.A, 0.0) and np.allclose(self._CA @ system.B, 0.0)
            )
            nA = float(np.linalg.norm(system.A, 2))
            self._speed_growth = math.exp(nA * self.h / self.points)
            self._hold_growth = math.exp(nA * self.h)  # the same bound over the whole hold
        # The capabilities, probed once: a bound on the output's speed over a grid step, and a
        # closed-form hold (ControlAffineSystem.hold_speeds / hold_states; None where there is none).
        delta = self.h / self.points
        self.speed_bounded = self.linear or (
            system.hold_speeds(np.zeros((2, system.n)), np.zeros(system.m), delta) is not None
        )

    def states(self, x: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        """The states at the grid's offsets, ``(J + 1, n)``; None when the integration fails."""
        if self.linear:
            return self._Phi @ x + self._Gam @ u
        return held_flow(self.system, np.asarray(x, dtype=float), np.asarray(u, dtype=float), self.offsets)[0]

    def states_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """:meth:`states` per row: ``(N, J + 1, n)``; NaN rows where the integration failed."""
        X, U = np.asarray(X, dtype=float), np.asarray(U, dtype=float)
        if self.linear:
            return np.einsum("jab,nb->nja", self._Phi, X) + np.einsum("jab,nb->nja", self._Gam, U)
        closed = self.system.hold_states_batch(X, U, self.offsets)
        if closed is not None:  # the system's closed form over the rows (held_flow's, row by row)
            bad = ~np.all(np.isfinite(closed), axis=(1, 2))
            closed[bad] = np.nan
            return closed
        out = np.full((X.shape[0], self.points + 1, self._n), np.nan)
        for i in range(X.shape[0]):
            S = self.states(X[i], U[i])
            if S is not None:
                out[i] = S
        return out

    def next_state(self, x: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        """``x_{k+1}``: the state one period later under the held ``u``."""
        if self.linear:  # ndarray.dot: the BLAS product of @, bit for bit, at less cost a call
            return self._Phi1.dot(x) + self._Gam1.dot(u)
        X = self.states(x, u)
        return None if X is None else X[-1]

    def next_state_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """:meth:`next_state` per row, ``(N, n)``; NaN rows where the integration failed."""
        if self.linear:
            return np.asarray(X, dtype=float) @ self._Phi[-1].T + np.asarray(U, dtype=float) @ self._Gam[-1].T
        return self.states_batch(X, U)[:, -1]

    def speeds(self, X: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``|z'|`` at the grid's states: the larger of two neighbours bounds it over their grid step.

        Exact for linear plants (from ``A, B, C``) and for systems with
        :meth:`~mininav.ControlAffineSystem.hold_speeds`; otherwise a finite-difference speed
        times 1.5 (a check, not a bound: :attr:`speed_bounded` is False).
        """
        if self.linear:
            s = np.linalg.norm(X @ self._CA.T + self._CB @ u, axis=1)
            return s if self._affine_speed else s * self._speed_growth
        system = self.system
        sp = system.hold_speeds(X, u, self.h / self.points)
        if sp is not None:
            return np.asarray(sp, dtype=float)
        eps = 1e-6
        Z = system.h_batch(X)
        Xd = np.array([system.f(x) + system.g(x) @ u for x in X])
        return 1.5 * np.linalg.norm(system.h_batch(X + eps * Xd) - Z, axis=1) / eps

    def speeds_batch(self, S: np.ndarray, U: np.ndarray) -> np.ndarray:
        """:meth:`speeds` per row of the grid states ``S`` (N, J + 1, n) and inputs ``U`` (N, m)."""
        if self.linear:
            sp = np.linalg.norm(S @ self._CA.T + (U @ self._CB.T)[:, None, :], axis=2)
            return sp if self._affine_speed else sp * self._speed_growth
        sp = self.system.hold_speeds_batch(S, U, self.h / self.points)
        if sp is not None:
            return np.asarray(sp, dtype=float)
        return np.array([self.speeds(S[i], U[i]) for i in range(len(S))], dtype=float).reshape(S.shape[:2])

    def clearance(self, obstacles, X: np.ndarray, u: np.ndarray) -> float:
        """A lower bound on the clearance of ``z(t)`` over the whole hold, from the grid's states.

        On each grid step ``[t_j, t_{j+1}]`` of length ``delta``, with ``L`` the
        larger of the two end speeds, ``dist(z(t)) >= (dist_j + dist_{j+1} - L delta) / 2``.
        It is rigorous when ``|z'|`` is convex on the step: the double
        integrator (``z'`` affine in t), the unicycles (``|z'| = |v|``, with
        ``v`` held or affine in t) and the systems whose
        :meth:`~mininav.ControlAffineSystem.hold_speeds` bounds it; for other linear plants the
        speed is inflated by ``e^{|A| delta}``; for other systems the grid speed by 1.5 (a check,
        not a proof).
        """
        if len(obstacles) == 0:
            return math.inf
        dist = np.asarray(obstacles.distance(self.system.h_batch(X)), dtype=float)
        sp = self.speeds(X, u)
        L = np.maximum(sp[:-1], sp[1:])
        delta = self.h / self.points
        return float(np.min(0.5 * (dist[:-1] + dist[1:] - L * delta)))

    def clearance_batch(self, obstacles, S: np.ndarray, U: np.ndarray) -> np.ndarray:
        """:meth:`clearance` per row of the grid states ``S`` (N, J + 1, n): one distance query for all."""
        N, J1, n = S.shape
        if len(obstacles) == 0:
            return np.full(N, np.inf)
        dist = np.asarray(obstacles.distance(self.system.h_batch(S.reshape(N * J1, n))), dtype=float)
        return self.clearance_from(dist.reshape(N, J1), S, U)

    def clearance_from(self, dist: np.ndarray, S: np.ndarray, U: np.ndarray) -> np.ndarray:
        """:meth:`clearance_batch` from the distances ``dist`` (N, J + 1) of the grid's outputs, each row
        to its own obstacle set (robots that each see their own, :meth:`~mininav.Fleet.cell_distance`)."""
        sp = self.speeds_batch(S, U)
        L = np.maximum(sp[:, :-1], sp[:, 1:])
        delta = self.h / self.points
        return np.min(0.5 * (dist[:, :-1] + dist[:, 1:] - L * delta), axis=1)

    def end_clearance(
        self, obstacles, x0: np.ndarray, x1: np.ndarray, u: np.ndarray, d0: float | None = None
    ) -> float | None:
        """A lower bound on the clearance over the whole hold from its two ends: the grid of one step.

        ``(dist(z_0) + dist(z_1) - L h) / 2`` with ``L`` the larger end speed (:meth:`clearance` with
        ``points = 1``).  Where ``|z'|`` is convex in ``t`` (the double integrator, the unicycles) it
        never exceeds the bound of the finer grid, so a positive value passes the check that
        :meth:`clearance` would pass, at the cost of two distance queries.  None when the speed over
        the hold has no bound (:attr:`speed_bounded` False).  ``d0``: ``dist(z_0)`` when the caller
        has it (the hold check tries several inputs from one ``x0``).
        """
        if len(obstacles) == 0:
            return math.inf
        if self.linear:
            CA = self._CA
            if self._CB_zero:
                s0 = math.hypot(*CA.dot(x0).tolist())
                s1 = math.hypot(*CA.dot(x1).tolist())
            else:
                CBu = self._CB.dot(u)
                s0 = math.hypot(*(CA.dot(x0) + CBu).tolist())
                s1 = math.hypot(*(CA.dot(x1) + CBu).tolist())
            L = max(s0, s1) if self._affine_speed else max(s0, s1) * self._hold_growth
        elif self.speed_bounded:
            sp = self.system.hold_speeds(np.stack((x0, x1)), u, self.h)
            if sp is None:
                return None
            L = float(np.max(sp))
        else:
            return None
        h_of = self.system.h
        if d0 is None:
            d0 = float(obstacles.distance(h_of(x0)))
        d1 = float(obstacles.distance(h_of(x1)))
        return 0.5 * (d0 + d1 - L * self.h)

    def end_clearance_batch(self, obstacles, X0: np.ndarray, X1: np.ndarray, U: np.ndarray):
        """:meth:`end_clearance` per row, ``(N,)``, or None (no speed bound)."""
        N = X0.shape[0]
        if len(obstacles) == 0:
            return np.full(N, np.inf)
        L = self.end_speeds_batch(X0, X1, U)
        if L is None:
            return None
        Z = self.system.h_batch(np.concatenate((X0, X1)))
        dist = np.asarray(obstacles.distance(Z), dtype=float)
        return 0.5 * (dist[:N] + dist[N:] - L * self.h)

    def end_speeds_batch(self, X0: np.ndarray, X1: np.ndarray, U: np.ndarray) -> np.ndarray | None:
        """``L`` of :meth:`end_clearance` per row, ``(N,)``: the larger end speed (inflated by
        ``e^{|A| h}`` for a linear plant whose ``z'`` is not affine in ``t``), or None (no speed bound)."""
        if self.linear:
            s0 = np.linalg.norm(X0 @ self._CA.T + U @ self._CB.T, axis=1)
            s1 = np.linalg.norm(X1 @ self._CA.T + U @ self._CB.T, axis=1)
            return np.maximum(s0, s1) if self._affine_speed else np.maximum(s0, s1) * self._hold_growth
        if not self.speed_bounded:
            return None
        sp = self.system.hold_speeds_batch(np.stack((X0, X1), axis=1), U, self.h)
        return None if sp is None else np.max(np.asarray(sp, dtype=float), axis=1)
