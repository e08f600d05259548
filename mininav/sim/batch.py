"""N robots at once under a zero-order hold: :func:`simulate_batch`.

The loop of :func:`mininav.simulate` with ``dt=`` (:mod:`mininav.sim.sampled`)
over N states: at each sample ``t_k = k dt`` one
:meth:`~mininav.PathFollowingController.step_batch` computes every robot's
``u_k`` and ``tau_dot_k``, held over ``[t_k, t_k + h)``.  Between samples a
linear plant moves by its exact discretization (``expm``, the propagators of
the single loop) as one matrix product over the batch; a nonlinear plant is
integrated robot by robot with the single loop's integrator
(:func:`scipy.integrate.solve_ivp`, DOP853, the same tolerances), so the two
agree.  The controller is the one designed for ``dt``
(:func:`mininav.sim.loop.designed_for`), with the same guarantee between
samples as the single loop.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .._validation import as_float_array, positive
from ..errors import InvalidArgumentError
from ..model.systems import LinearSystem
from .loop import designed_for
from .sampled import _linear_propagators

__all__ = ["BatchTrajectory", "BatchSummary", "simulate_batch"]


@dataclass(frozen=True)
class BatchSummary:
    """Per-robot numbers of a batch run, each an array (N,), computed at every sample.

    Attributes
    ----------
    min_clearance : ndarray (N,)
        The smallest signed distance from ``z`` to the obstacles at the samples (negative: collision).
    final_error : ndarray (N,)
        ``|z(t_final) - s*|``.
    time_to_goal : ndarray (N,)
        The sample time [s] after which ``|z - s*| <= goal_tol`` holds for the rest of the run;
        ``nan`` if the robot is outside that ball at the last sample.
    fallbacks : ndarray (N,) of int
        Controller steps where the explicit law took over.
    success : ndarray (N,) of bool
        The robot reached ``t_final`` without diverging and never collided at a sample.
    """

    min_clearance: np.ndarray
    final_error: np.ndarray
    time_to_goal: np.ndarray
    fallbacks: np.ndarray
    success: np.ndarray


@dataclass(frozen=True)
class BatchTrajectory:
    """N sampled closed loops, robot-major: ``x[i]`` is robot i's ``Trajectory.x`` at the kept samples.

    Attributes
    ----------
    t : ndarray (K,)
        The kept sample times [s] (every ``every``-th sample, and ``t_final``).
    x : ndarray (N, K, n) or None
        States (None with ``record="summary"``, as are the other per-sample arrays).
    u : ndarray (N, K, m) or None
        The input held from each sample.
    tau, V, d, clearance : ndarray (N, K) or None
    fallback : ndarray (N, K) of bool, or None
    x_final, tau_final : ndarray (N, n), (N,)
        The state and path parameter at ``t_final``.
    summary : BatchSummary
    wall_time : float
        Seconds for the run.
    steps : int
        Controller steps taken (samples, ``t_final`` included).
    vectorized : bool
        Every controller step ran as array expressions (see ``step_batch``).
    """

    t: np.ndarray
    x: np.ndarray | None
    u: np.ndarray | None
    tau: np.ndarray | None
    V: np.ndarray | None
    d: np.ndarray | None
    clearance: np.ndarray | None
    fallback: np.ndarray | None
    x_final: np.ndarray
    tau_final: np.ndarray
    summary: BatchSummary
    wall_time: float
    steps: int
    vectorized: bool

    def __len__(self) -> int:
        return int(self.x_final.shape[0])


def simulate_batch(
    controller,
    X0,
    t_final: float,
    dt: float,
    nominal=None,
    *,
    tau0=0.0,
    record: str = "all",
    every: int = 1,
    goal_tol: float = 0.01,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    divergence: float = 1e6,
) -> BatchTrajectory:
    """Simulate N robots under a zero-order hold of period ``dt`` [s] on ``[0, t_final]``.

    Parameters
    ----------
    controller : PathFollowingController
        Run designed for ``dt`` (:func:`~mininav.sim.loop.designed_for`: as given if its ``dt``
        matches, a copy for the period if it was built with ``dt=None``; another ``dt`` raises).
    X0 : array (N, n)
        Initial states, one per robot.
    t_final, dt : float
        Horizon and sampling period [s]; the last hold is shortened to end at ``t_final``.
    nominal : callable, optional
        ``nominal(t, X) -> (N, m)``: a batched policy whose actions the controller filters at every
        sample (``Nu`` of ``step_batch``; needs a QP).  None: the controller's own nominal.
    tau0 : float or array (N,)
        Initial path parameters.
    record : {"all", "summary"}
        ``"all"``: keep the per-sample arrays (every ``every``-th sample); ``"summary"``: keep only
        the final state and :class:`BatchSummary` (for N = 1e5).
    every : int
        Keep every ``every``-th sample (the last, at ``t_final``, always).
    goal_tol : float
        The distance to ``s*`` that counts as arrived, for ``summary.time_to_goal``.
    rtol, atol : float
        Tolerances of the between-sample integration of a nonlinear plant (those of the single loop).
    divergence : float
        A robot whose ``|x|`` or ``|u|`` exceeds it stops there (``success=False``), as in the
        single loop.

    Returns
    -------
    BatchTrajectory
    """
    dt = positive("dt", dt)
    t_final = positive("t_final", t_final)
    ctrl = designed_for(controller, dt)
    system = ctrl.system
    n, m = system.n, system.m
    X = np.array(as_float_array("X0", X0), dtype=float)
    if X.ndim != 2 or X.shape[1] != n:
        raise InvalidArgumentError(f"X0 must have shape (N, {n}), one state per row, got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise InvalidArgumentError("X0 must be finite")
    N = X.shape[0]
    if record not in ("all", "summary"):
        raise InvalidArgumentError(f"record must be 'all' or 'summary', got {record!r}")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InvalidArgumentError(f"every must be an integer >= 1, got {every!r}")
    if nominal is not None and not callable(nominal):
        raise InvalidArgumentError(f"nominal must be a callable nominal(t, X) -> (N, m), got {nominal!r}")
    if nominal is not None and ctrl.filter is None:
        raise InvalidArgumentError("nominal needs a QP: the controller has solver=None (the explicit law)")
    Tau = np.empty(N)
    Tau[:] = tau0
    Tau = np.array([ctrl.governor.check(float(v), "tau0") for v in Tau]) if N else Tau
    goal_tol = positive("goal_tol", goal_tol)
    n_holds = max(1, int(math.ceil(t_final / dt - 1e-9)))
    keep = [k for k in range(n_holds) if k % every == 0] + [n_holds]
    K = len(keep)
    full = record == "all"
    rec: dict[str, np.ndarray] = {}
    if full:
        rec = {
            "x": np.full((N, K, n), np.nan),
            "u": np.full((N, K, m), np.nan),
            "tau": np.full((N, K), np.nan),
            "V": np.full((N, K), np.nan),
            "d": np.full((N, K), np.nan),
            "clearance": np.full((N, K), np.nan),
            "fallback": np.zeros((N, K), dtype=bool),
        }
    endpoint = ctrl.path.endpoint
    obstacles = ctrl.obstacles
    min_clear = np.full(N, np.inf)
    t_goal = np.full(N, np.nan)
    n_fb = np.zeros(N, dtype=np.int64)
    alive = np.ones(N, dtype=bool)
    vectorized = True
    linear = isinstance(system, LinearSystem)
    props: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    f, g = system.f, system.g
    start = time.perf_counter()
    slot = 0
    steps = 0
    for k in range(n_holds + 1):
        tk = k * dt if k < n_holds else t_final
        idx = np.flatnonzero(alive)
        if not len(idx):
            break
        Xa = X[idx]
        Nu = None if nominal is None else np.asarray(nominal(tk, Xa), dtype=float)
        U, Td, info = ctrl.step_batch(tk, Xa, Tau[idx], Nu)
        steps += 1
        vectorized = vectorized and info.vectorized
        n_fb[idx] += info.fallback
        Z = system.h_batch(Xa)
        clear = obstacles.distance(Z) if len(obstacles) else np.full(len(idx), np.inf)
        min_clear[idx] = np.minimum(min_clear[idx], clear)
        err = np.linalg.norm(Z - endpoint, axis=1)
        inside = err <= goal_tol
        arrived = np.isnan(t_goal[idx]) & inside
        t_goal[idx[arrived]] = tk
        t_goal[idx[~inside]] = np.nan  # left the ball again: not arrived yet
        if full and slot < K and keep[slot] == k:
            rec["x"][idx, slot] = Xa
            rec["u"][idx, slot] = U
            rec["tau"][idx, slot] = Tau[idx]
            rec["V"][idx, slot] = info.V
            rec["d"][idx, slot] = info.d
            rec["clearance"][idx, slot] = clear
            rec["fallback"][idx, slot] = info.fallback
        if full and slot < K and keep[slot] == k:
            slot += 1
        if k == n_holds:
            break
        h_k = min(dt, t_final - tk)
        big = ~((np.max(np.abs(U), axis=1) <= divergence) & (np.max(np.abs(Xa), axis=1) <= divergence))
        if big.any():
            alive[idx[big]] = False
            ok = ~big
            idx, Xa, U, Td = idx[ok], Xa[ok], U[ok], Td[ok]
        if linear:
            key = round(h_k, 15)
            if key not in props:
                props[key] = _linear_propagators(system, h_k)
            Ad, Bd = props[key]
            Xn = Xa @ Ad.T + U @ Bd.T
        else:
            Xn = np.empty_like(Xa)
            for j in range(len(idx)):
                uj = U[j]

                def plant(t, y, uj=uj):
                    return f(y) + g(y) @ uj

                sol = solve_ivp(plant, (tk, tk + h_k), Xa[j], method="DOP853", rtol=rtol, atol=atol)
                Xn[j] = sol.y[:, -1] if sol.success else np.nan
        bad = ~np.all(np.isfinite(Xn), axis=1)
        if bad.any():
            alive[idx[bad]] = False
        good = ~bad
        X[idx[good]] = Xn[good]
        Tau[idx[good]] = np.clip(Tau[idx[good]] + Td[good] * h_k, 0.0, 2.0 * ctrl.path.length)
    final_err = np.linalg.norm(system.h_batch(X) - endpoint, axis=1)
    summary = BatchSummary(
        min_clearance=min_clear,
        final_error=final_err,
        time_to_goal=t_goal,
        fallbacks=n_fb,
        success=alive & (min_clear > 0.0),
    )
    t = np.array([k * dt if k < n_holds else t_final for k in keep])
    return BatchTrajectory(
        t=t,
        x=rec.get("x"),
        u=rec.get("u"),
        tau=rec.get("tau"),
        V=rec.get("V"),
        d=rec.get("d"),
        clearance=rec.get("clearance"),
        fallback=rec.get("fallback"),
        x_final=X,
        tau_final=Tau,
        summary=summary,
        wall_time=time.perf_counter() - start,
        steps=steps,
        vectorized=vectorized,
    )
