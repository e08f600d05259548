"""Closed-loop simulation of ``[x; tau]`` (eq. 19) with the controller in the right-hand side."""

from __future__ import annotations

import math
import time
import warnings
from collections import Counter
from typing import Literal, get_args

import numpy as np
from scipy.integrate import OdeSolver, solve_ivp

from .._validation import as_vector, positive
from ..errors import ChatterWarning, InvalidArgumentError, OutsideTubeWarning
from .loop import ClosedLoop
from .sampled import simulate_sampled
from .trajectory import Trajectory

__all__ = ["simulate"]

_IvpMethod = Literal["LSODA", "RK45", "RK23", "DOP853", "Radau", "BDF"]
_METHODS: tuple[_IvpMethod, ...] = get_args(_IvpMethod)


def simulate(
    controller,
    x0,
    t_final: float = 60.0,
    *,
    tau0: float = 0.0,
    dt: float | None = None,
    sample_dt: float = 0.01,
    method: _IvpMethod | type[OdeSolver] = "LSODA",
    rtol: float = 1e-7,
    atol: float = 1e-9,
    max_step: float = 0.05,
    window: float = 5.0,
    rhs_budget: int = 20000,
    hold_dt: float = 1e-3,
) -> Trajectory:
    """Simulate the closed loop (19) from ``x0``, ``tau(0) = tau0``, on ``[0, t_final]``.

    Parameters
    ----------
    controller : PathFollowingController
    x0 : array (n,)
    t_final : float
        Horizon [s].
    tau0 : float
        Initial path parameter (0).
    dt : float, optional
        Sampled-data mode: hold each input constant for ``dt`` [s] (a digital
        controller with zero-order hold), see :mod:`mininav.sampled`.
        None (default): continuous time, the controller inside the
        right-hand side.
    sample_dt : float
        Spacing of the output samples [s] (continuous mode).
    method, rtol, atol, max_step
        Passed to :func:`scipy.integrate.solve_ivp`.  LSODA switches to a
        stiff method when it must: the extended unicycle under the filter is
        stiff, and RK45 can take millions of steps on it.
    window, rhs_budget, hold_dt
        Chattering guard.  The horizon is integrated in windows of
        ``window`` seconds.  A window that needs more than ``rhs_budget``
        right-hand-side calls has a discontinuous closed loop (typically a
        nominal law that is not Lipschitz, such as a bearing ``atan2`` at its
        goal): the adaptive integrator's step collapses there.  That window is
        then integrated with the controller sampled every ``hold_dt`` seconds
        and its input held (a 1 kHz digital controller), a
        :class:`~mininav.ChatterWarning` is issued, and the window is listed
        in :attr:`Trajectory.held_windows`.  Ordinary runs of the shipped
        scenes use at most ~2000 calls per second of simulated time.

    Warns
    -----
    OutsideTubeWarning
        ``x0`` lies outside the safe tube; the governor then waits until the
        state enters it (Fig. 3 starts so).
    """
    if not hasattr(controller, "control"):
        raise InvalidArgumentError(
            f"controller must be a mininav.PathFollowingController, got {type(controller).__name__}"
        )
    x0 = as_vector("x0", x0, controller.system.n)
    t_final = positive("t_final", t_final)
    tau0 = controller.governor.check(tau0, "tau0")
    V0, d0 = controller.tube(x0, tau0)
    if V0 > d0:
        warnings.warn(
            f"x0 lies outside the safe tube (V = {V0:.4g} > d = {d0:.4g}); the governor holds the "
            "reference until the state enters it",
            OutsideTubeWarning,
            stacklevel=2,
        )
    if dt is not None:
        return simulate_sampled(controller, x0, t_final, tau0=tau0, dt=positive("dt", dt))
    sample_dt = positive("sample_dt", sample_dt)
    if not (method in _METHODS or (isinstance(method, type) and issubclass(method, OdeSolver))):
        raise InvalidArgumentError(
            f"method must be one of {', '.join(_METHODS)} or a scipy OdeSolver subclass, got {method!r}"
        )
    system = controller.system
    n = system.n
    control = controller.control
    f, g = system.f, system.g
    reasons: Counter = Counter()
    calls = [0]
    window = positive("window", window)
    hold_dt = positive("hold_dt", hold_dt)
    if isinstance(rhs_budget, bool) or not isinstance(rhs_budget, (int, np.integer)) or rhs_budget < 100:
        raise InvalidArgumentError(f"rhs_budget must be an integer >= 100, got {rhs_budget!r}")

    def rhs(t, y):
        calls[0] += 1
        if calls[0] > limit[0]:
            raise _Chatter
        x = y[:n]
        out = control(t, x, y[n])
        res = out.filter
        if res is not None and res.fallback:
            reasons[res.reason] += 1
        dy = np.empty(n + 1)
        dy[:n] = f(x) + g(x) @ out.u
        dy[n] = out.tau_dot
        return dy

    start = time.perf_counter()
    n_samples = int(math.floor(t_final / sample_dt + 1e-9)) + 1
    t_eval = np.linspace(0.0, (n_samples - 1) * sample_dt, n_samples)
    if t_eval[-1] < t_final:
        t_eval = np.append(t_eval, t_final)
    limit = [math.inf]
    y = np.append(x0, tau0)
    T_out, Y_out, held = [], [], []
    success, message = True, "reached t_final"
    skip, backoff = 0, 1
    edges = np.append(np.arange(0.0, t_final, window), t_final)
    for ta, tb in zip(edges[:-1], edges[1:], strict=True):
        last = tb >= t_final
        te = t_eval[(t_eval >= ta) & ((t_eval <= tb) if last else (t_eval < tb))]
        sol = None
        if skip == 0:
            limit[0] = calls[0] + rhs_budget
            try:
                sol = solve_ivp(
                    rhs,
                    (ta, tb),
                    y,
                    method=method,
                    t_eval=np.append(te, tb) if not last else te,
                    rtol=rtol,
                    atol=atol,
                    max_step=max_step,
                )
            except _Chatter:
                sol = None
            limit[0] = math.inf
        if sol is None:
            Ys, y = _hold_window(controller, y, ta, tb, te, hold_dt, reasons)
            held.append((float(ta), float(tb)))
            skip, backoff = (backoff, backoff * 2) if skip == 0 else (skip - 1, backoff)
            T_out.append(te)
            Y_out.append(Ys)
            continue
        backoff = 1
        if not sol.success:
            success, message = False, str(sol.message)
            keep = sol.t <= sol.t[-1] if len(sol.t) else slice(0, 0)
            T_out.append(sol.t[keep])
            Y_out.append(sol.y.T[keep])
            break
        k = len(te)
        T_out.append(sol.t[:k])
        Y_out.append(sol.y.T[:k])
        y = sol.y[:, -1].copy()
    if held:
        warnings.warn(
            f"the closed loop chattered (over {rhs_budget} right-hand-side calls in a {window:g} s window) "
            f"on {len(held)} window(s) starting at t = {held[0][0]:g} s; they were integrated with the "
            f"controller sampled every {hold_dt:g} s (zero-order hold). A nominal law that is not "
            "Lipschitz (e.g. a bearing atan2 at its goal) is the usual cause.",
            ChatterWarning,
            stacklevel=2,
        )
    t = np.concatenate(T_out) if T_out else np.zeros(0)
    Y = np.vstack(Y_out) if Y_out else np.zeros((0, n + 1))
    return _assemble(controller, t, Y, reasons, calls[0], success, message, start, held=tuple(held))


class _Chatter(Exception):
    """Raised inside the right-hand side when a window exceeds its call budget."""


def _hold_window(controller, y, ta, tb, te, hold_dt, reasons):
    """Integrate ``[ta, tb]`` with the controller sampled every ``hold_dt`` and its input held.

    The plant is advanced by two classical Runge-Kutta steps per hold (the held
    input makes it smooth); ``tau`` follows the held rate, clipped to
    ``[0, 2T]``.  Returns the states at the times ``te`` and the state at ``tb``.
    """
    system = controller.system
    n = system.n
    f, g = system.f, system.g
    loop = ClosedLoop(controller)
    loop.reset(float(y[n]))
    x = y[:n].copy()
    out = np.empty((len(te), n + 1))
    j = 0
    steps = max(1, int(round((tb - ta) / hold_dt)))
    h = (tb - ta) / steps
    for k in range(steps + 1):
        t = ta + k * h
        while j < len(te) and te[j] <= t + 0.5 * h:
            out[j, :n], out[j, n] = x, loop.tau
            j += 1
        if k == steps:
            break
        u = loop.act(t, x).u
        sub = 0.5 * h
        for _ in range(2):
            k1 = f(x) + g(x) @ u
            k2 = f(x + 0.5 * sub * k1) + g(x + 0.5 * sub * k1) @ u
            k3 = f(x + 0.5 * sub * k2) + g(x + 0.5 * sub * k2) @ u
            k4 = f(x + sub * k3) + g(x + sub * k3) @ u
            x = x + (sub / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        loop.advance(h)
    reasons.update(loop.fallbacks)
    return out, np.append(x, loop.tau)


def _assemble(
    controller, t, Y, reasons, rhs_calls, success, message, start, u=None, mode="continuous", held=()
):
    """Evaluate the controller at every sample and pack a :class:`Trajectory`."""
    system = controller.system
    n, m = system.n, system.m
    X, tau = Y[:, :n], Y[:, n]
    N = len(t)
    U = np.empty((N, m)) if u is None else u
    V = np.empty(N)
    D = np.empty(N)
    status = np.empty(N, dtype=object)
    fb = np.zeros(N, dtype=bool)
    st = np.zeros(N)
    for i in range(N):
        out = controller.control(t[i], X[i], tau[i])
        if u is None:
            U[i] = out.u
        V[i], D[i] = out.V, out.d
        res = out.filter
        if res is None:
            status[i] = "explicit"
        else:
            status[i], fb[i], st[i] = res.status, res.fallback, res.solve_time
    Z = system.h_batch(X)
    clearance = controller.obstacles.distance(Z) if len(controller.obstacles) else np.full(N, np.inf)
    return Trajectory(
        t=t,
        x=X,
        z=Z,
        tau=tau,
        u=U,
        V=V,
        d=D,
        clearance=clearance,
        status=status.astype(str),
        fallback=fb,
        solve_time=st,
        fallback_count=int(sum(reasons.values())),
        fallback_reasons=dict(reasons),
        rhs_calls=int(rhs_calls),
        wall_time=time.perf_counter() - start,
        success=bool(success),
        message=str(message),
        endpoint=controller.path.endpoint.copy(),
        path_length=controller.path.length,
        mode=mode,
        held_windows=held,
    )
