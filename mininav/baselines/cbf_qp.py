"""The CLF-CBF-QP baseline: a PD to the goal filtered by one high-order barrier per circle.

This is the field's standard comparison for a double integrator ``x = [p, v]``,
``p'' = u`` (Ames et al. 2019; Xiao and Belta 2019, high-order CBF), not
mininav's method.  For each circle ``i`` (centre ``c_i``, radius ``r_i``)

* ``h_i(x) = |p - c_i|^2 - r_i^2``, relative degree 2;
* ``psi_i = h_i' + a1 h_i`` with ``h_i' = 2 (p - c_i)' v``;
* the constraint ``psi_i' + a2 psi_i >= 0``, which is affine in ``u``::

      -2 (p - c_i)' u  <=  2 |v|^2 + (a1 + a2) h_i' + a1 a2 h_i          (CBF row i)

Then ``u = argmin |u - nu|^2`` subject to every CBF row and the input box
``lb <= u <= ub``, with the nominal ``nu = -kp (p - goal) - kd v``.  Each row
is divided by ``|2 (p - c_i)|`` before it reaches the backend, so that one
tolerance fits every row (the same reason the filter's QP arrives normalized).

The QP is solved by the backends of :mod:`mininav.solvers` (``"osqp"``,
``"clarabel"``, ``"daqp"``, ``"qpsolvers:<name>"``) with their settings, and
every answer is checked against its rows and box (:data:`CHECK_TOL`).  The box
and the barrier rows can conflict (a high-order CBF with input limits is not
always feasible).  Then the QP is solved again with one slack ``s >= 0`` that
relaxes every CBF row (``G u - s <= h``, weight :data:`SLACK_WEIGHT`), which
is always feasible; the same happens when the backend's answer fails its check for another
reason (OSQP stopping at its iteration cap).  If that fails too, the input brakes
(``u = clip(-kd v)``).
Each step says which of the three it used (:class:`CBFOutcome.mode`).

The barrier's guarantee holds in continuous time and only while the rows are
feasible; with a zero-order hold and a box it is a heuristic, as in practice.
The baseline is known to deadlock: with the start, a circle's centre and the
goal collinear, the nominal points straight into the barrier and the robot
stops in front of the circle (``tests/test_baseline_cbf.py``).
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from .._validation import as_vector, positive
from ..errors import InvalidArgumentError
from ..filter.qp import parse_bounds
from ..geometry.circles import Circles
from ..model.discrete import held_flow, zoh
from ..model.systems import ControlAffineSystem, DoubleIntegrator, LinearSystem
from ..sim.trajectory import Trajectory
from ..solvers import make_backend

__all__ = ["CBFQP", "CBFOutcome", "simulate_cbf", "held_clearance", "CHECK_TOL", "SLACK_WEIGHT"]

#: Largest violation of a (normalized) CBF row or of the box an answer may have.
CHECK_TOL = 1e-6

#: Weight of the slack in the relaxed QP (the cost is ``|u - nu|^2 + SLACK_WEIGHT s^2``).  OSQP
#: converges on it at 1e3 (measured on a braking case: at 1e4 it hit 4000 iterations 8e-4 off, at
#: 1e6 0.6 off), and 1e3 already makes a unit of violation cost as much as 30 m/s^2 of deviation.
SLACK_WEIGHT = 1e3

#: Settings of the relaxed QP over mininav's defaults (OSQP needed 2175 to 6475 iterations there).
_RELAXED_OPTIONS = {"osqp": dict(max_iter=20000)}


class CBFOutcome(NamedTuple):
    """One step of :class:`CBFQP`.

    Attributes
    ----------
    u : ndarray (2,)
        The input applied [m/s^2].
    nominal : ndarray (2,)
        The PD's input before filtering.
    mode : str
        ``"nominal"`` (every row held by the nominal: no solve), ``"qp"`` (the
        hard QP), ``"relaxed"`` (the slack QP: the hard answer failed its check,
        because the rows and the box conflict or the backend did not converge;
        OSQP at its 4000-iteration cap on two nearly parallel active rows, for one)
        or ``"brake"`` (both solves failed their check).
    status : str
        The backend's status of the last solve (``"skipped"`` without one).
    violation : float
        Largest violation of a normalized CBF row by ``u`` (<= 0: every row holds).
    psi : ndarray (N,)
        ``psi_i' + a2 psi_i`` at ``u``, per circle (>= 0: row i holds).
    solve_time : float
        Seconds spent in the backend.
    """

    u: np.ndarray
    nominal: np.ndarray
    mode: str
    status: str
    violation: float
    psi: np.ndarray
    solve_time: float


class CBFQP:
    """CLF-CBF-QP for a double integrator among circles (the module's equations).

    Parameters
    ----------
    obstacles : Circles
        The circles, in the plane or in R^p.
    goal : array (p,)
        Where the PD drives ``p``.
    bounds : (lb, ub)
        The input box [m/s^2]: numbers or arrays of length p.
    kp, kd : float
        PD gains [1/s^2], [1/s]; ``nu = -kp (p - goal) - kd v``.
    a1, a2 : float
        The class-K gains of the high-order barrier [1/s], > 0.
    solver : str
        A backend of :func:`mininav.available_solvers` that takes several rows (not ``"closed-form"``).
    solver_options : dict, optional
        The backend's own settings, over mininav's defaults for it.
    """

    def __init__(
        self,
        obstacles: Circles,
        goal,
        *,
        bounds=(-5.0, 5.0),
        kp: float = 4.0,
        kd: float = 4.0,
        a1: float = 2.0,
        a2: float = 2.0,
        solver: str = "osqp",
        solver_options: dict | None = None,
    ) -> None:
        if not isinstance(obstacles, Circles):
            raise InvalidArgumentError(
                f"obstacles must be mininav.Circles (one barrier per circle), got {type(obstacles).__name__}"
            )
        if len(obstacles) == 0:
            raise InvalidArgumentError("obstacles must hold at least one circle")
        if solver == "closed-form":
            raise InvalidArgumentError(
                "solver='closed-form' projects on one half-space; the CBF-QP has one row per circle "
                "and a box: use 'osqp', 'clarabel', 'daqp' or 'qpsolvers:<name>'"
            )
        self.obstacles = obstacles
        self.centers = np.asarray(obstacles.centers, dtype=float)
        self.radii = np.asarray(obstacles.radii, dtype=float)
        p = self.centers.shape[1]
        self.system: ControlAffineSystem = DoubleIntegrator(dim=p)
        self.goal = as_vector("goal", goal, p).copy()
        self.lb, self.ub = parse_bounds(bounds, p)
        if not (np.all(np.isfinite(self.lb)) and np.all(np.isfinite(self.ub))):
            raise InvalidArgumentError(f"bounds must be finite, got lb={self.lb}, ub={self.ub}")
        if np.any(self.lb > 0) or np.any(self.ub < 0):
            raise InvalidArgumentError(
                f"bounds must contain u = 0 (the robot must be able to coast), got lb={self.lb}, ub={self.ub}"
            )
        self.kp, self.kd = positive("kp", kp), positive("kd", kd)
        self.a1, self.a2 = positive("a1", a1), positive("a2", a2)
        self.solver = solver
        opts = dict(solver_options or {})
        N = len(self.radii)
        self._hard = make_backend(solver, np.eye(p), N, self.lb, self.ub, **opts)
        P = np.eye(p + 1)
        P[p, p] = SLACK_WEIGHT
        self._slb = np.append(self.lb, 0.0)
        self._sub = np.append(self.ub, np.inf)
        soft_opts = {**_RELAXED_OPTIONS.get(solver, {}), **opts}
        self._soft = make_backend(solver, P, N, self._slb, self._sub, **soft_opts)
        self._p = p  # inputs
        self._n = 2 * p  # state size

    def rows(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(G, h, scale)``: the CBF rows ``G u <= h`` at ``x``, divided by ``scale_i = |2 (p - c_i)|``."""
        p = self._p
        x = np.asarray(x, dtype=float)
        pos, vel = x[:p], x[p:]
        dp = pos - self.centers  # (N, p)
        h = np.einsum("ij,ij->i", dp, dp) - self.radii * self.radii
        hdot = 2.0 * (dp @ vel)
        rhs = 2.0 * float(vel @ vel) + (self.a1 + self.a2) * hdot + self.a1 * self.a2 * h
        scale = 2.0 * np.sqrt(np.einsum("ij,ij->i", dp, dp))
        scale = np.maximum(scale, 1e-12)
        return (-2.0 * dp) / scale[:, None], rhs / scale, scale

    def nominal(self, x) -> np.ndarray:
        """The PD to the goal, ``-kp (p - goal) - kd v``."""
        p = self._p
        return -self.kp * (x[:p] - self.goal) - self.kd * x[p:]

    def brake(self, x) -> np.ndarray:
        """The last resort, when both solves fail their check: ``clip(-kd v)``."""
        return np.clip(-self.kd * x[self._p :], self.lb, self.ub)

    def control(self, x) -> CBFOutcome:
        """The filtered input at the state ``x``, checked (the module's fallback order)."""
        x = as_vector("x", x, self._n)
        nu = self.nominal(x)
        G, h, scale = self.rows(x)
        box_nu = np.clip(nu, self.lb, self.ub)
        viol = G @ box_nu - h
        if np.max(viol) <= 0.0 and np.array_equal(box_nu, nu):
            return CBFOutcome(nu, nu, "nominal", "skipped", float(np.max(viol)), -viol * scale, 0.0)
        t0 = time.perf_counter()
        res = self._hard.solve(-nu, G, h, self.lb, self.ub)
        spent = time.perf_counter() - t0
        u = self._checked(res, G, h)
        mode, status = "qp", res.status
        if u is None:
            Gs = np.hstack([G, -np.ones((len(h), 1))])
            t0 = time.perf_counter()
            res = self._soft.solve(np.append(-nu, 0.0), Gs, h, self._slb, self._sub)
            spent += time.perf_counter() - t0
            mode, status = "relaxed", res.status
            u = None
            if res.ok and res.x is not None:
                y = np.asarray(res.x, dtype=float)
                if (
                    np.all(np.isfinite(y))
                    and np.all(y[: self._p] >= self.lb - CHECK_TOL)
                    and np.all(y[: self._p] <= self.ub + CHECK_TOL)
                    and np.max(Gs @ y - h) <= CHECK_TOL
                ):
                    u = np.clip(y[: self._p], self.lb, self.ub)
            if u is None:
                mode = "brake"
                u = self.brake(x)
        viol = G @ u - h
        return CBFOutcome(u, nu, mode, status, float(np.max(viol)), -viol * scale, spent)

    def _checked(self, res, G, h):
        """The backend's answer if it holds every row and the box to :data:`CHECK_TOL`, else None."""
        if res.x is None:
            return None
        u = np.asarray(res.x, dtype=float)[: self._p]
        if not np.all(np.isfinite(u)):
            return None
        if np.any(u < self.lb - CHECK_TOL) or np.any(u > self.ub + CHECK_TOL):
            return None
        if np.max(G @ u - h) > CHECK_TOL:
            return None
        return np.clip(u, self.lb, self.ub)


def held_clearance(obstacles, X, U, dt: float, sub: int = 8) -> float:
    """The smallest clearance of a double integrator's zero-order-hold run, between the samples too.

    Row ``k`` holds ``U[k]`` over ``[k dt, (k + 1) dt)`` from ``X[k] = [p, v]``, so inside the hold
    ``p(s) = p_k + v_k s + U[k] s^2 / 2`` exactly; the clearance is evaluated at ``sub`` points of
    every hold (its ends included).  Within a hold ``p`` moves by at most ``|v| dt + |u| dt^2 / 2``,
    so the points are ``(|v| dt + |u| dt^2 / 2) / sub`` apart: at dt = 5 ms and |v| < 2 m/s, 1.3 mm.
    """
    X, U = np.asarray(X, dtype=float), np.asarray(U, dtype=float)
    p = X.shape[1] // 2
    s = dt * np.linspace(0.0, 1.0, int(sub) + 1)
    pos = (
        X[:-1, None, :p]
        + X[:-1, None, p:] * s[None, :, None]
        + 0.5 * U[:-1, None, :] * (s * s)[None, :, None]
    )
    d = obstacles.distance(pos.reshape(-1, p))
    return float(min(np.min(d), np.min(obstacles.distance(X[-1:, :p]))))


def _hold(system, x, u, dt: float, sub: int = 8):
    """``(x(dt), z at sub points inside the hold)`` for a nonlinear plant under a held ``u``: mininav's
    own hold integrator (:func:`~mininav.model.discrete.held_flow`), so both loops run the same hold;
    NaN where it fails."""
    s = dt * np.arange(1, sub + 1) / sub
    Y = held_flow(system, np.asarray(x, dtype=float), np.asarray(u, dtype=float), s)[0]
    if Y is None:
        return np.full(system.n, np.nan), np.full((sub, system.p), np.nan)
    return Y[-1].copy(), system.h_batch(Y)


def simulate_cbf(baseline: CBFQP, x0, t_final: float, *, dt: float = 0.005) -> tuple[Trajectory, dict]:
    """The baseline in a closed loop with a zero-order hold of period ``dt`` [s].

    The double integrator is propagated by its exact ZOH; a nonlinear plant (the extended
    unicycle of :class:`~mininav.baselines.LookaheadCBFQP`) by mininav's hold integrator on each hold
    (:func:`~mininav.model.discrete.held_flow`, DOP853 at ``rtol = 1e-10``), its clearance checked at
    8 points inside every hold.

    Returns
    -------
    (Trajectory, dict)
        One row per sample (``mode="sampled"``; ``tau``, ``V`` and ``d`` are NaN: the baseline has
        no path nor tube), and the step diagnostics: ``modes`` (count of each
        :attr:`CBFOutcome.mode`), ``max_violation`` (largest normalized row violation over the
        hard-QP steps, which the check bounds by :data:`CHECK_TOL`) and ``solve_time`` (s, total).
    """
    dt = positive("dt", dt)
    t_final = positive("t_final", t_final)
    system = baseline.system
    n = system.n
    x = as_vector("x0", x0, n).copy()
    K = max(1, int(math.ceil(t_final / dt - 1e-9)))
    linear = isinstance(system, LinearSystem)
    if linear:
        Ad, Bd = zoh(system, dt)
    between = np.inf
    X = np.empty((K + 1, n))
    U = np.empty((K + 1, system.m))
    modes: dict[str, int] = {}
    worst, spent = -np.inf, 0.0
    start = time.perf_counter()
    for k in range(K + 1):
        out = baseline.control(x)
        X[k], U[k] = x, out.u
        modes[out.mode] = modes.get(out.mode, 0) + 1
        if out.mode in ("qp", "nominal"):
            worst = max(worst, out.violation)
        spent += out.solve_time
        if k < K:
            if linear:
                x = Ad @ x + Bd @ out.u
            else:
                x, inside = _hold(system, x, out.u, dt)
                between = min(between, float(np.min(baseline.obstacles.distance(inside))))
    t = dt * np.arange(K + 1)
    Z = system.h_batch(X)
    if linear:
        between = held_clearance(baseline.obstacles, X, U, dt)
    clearance = np.asarray(baseline.obstacles.distance(Z), dtype=float)
    nan = np.full(K + 1, np.nan)
    traj = Trajectory(
        t=t,
        x=X,
        z=Z,
        tau=nan,
        u=U,
        V=nan,
        d=nan,
        clearance=clearance,
        status=np.array(["cbf"] * (K + 1)),
        fallback=np.zeros(K + 1, dtype=bool),
        solve_time=np.zeros(K + 1),
        fallback_count=0,
        wall_time=time.perf_counter() - start,
        success=bool(np.all(np.isfinite(X))),
        message="reached t_final",
        endpoint=baseline.goal.copy(),
        path_length=float("nan"),
        mode="sampled",
        between_clearance=between,
    )
    return traj, dict(modes=modes, max_violation=float(worst), solve_time=spent)
