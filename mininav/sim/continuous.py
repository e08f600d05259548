"""Closed-loop simulation of ``[x; tau]`` (eq. 19) with the controller in the right-hand side."""

from __future__ import annotations

import contextlib
import math
import threading
import time
import warnings
from collections import Counter
from typing import Any, Literal, get_args

import numpy as np
import scipy
from scipy.integrate import OdeSolver, solve_ivp

from .._validation import as_vector, positive, real
from ..errors import ChatterWarning, InvalidArgumentError, OutsideTubeWarning, SimulationCheckWarning
from .checks import check_promises, warn_broken, warn_fallbacks, warn_start
from .loop import ClosedLoop, GoalHold, designed_for
from .sampled import simulate_sampled
from .trajectory import Trajectory

__all__ = ["simulate"]


class _Default:
    """The default of a continuous-only option, so that an option given with ``dt=`` can be refused."""

    def __init__(self, value) -> None:
        self.value = value

    def __repr__(self) -> str:
        return repr(self.value)


def _value(option) -> Any:
    """An option's value: the one given, or its default."""
    return option.value if isinstance(option, _Default) else option


#: The defaults of the continuous-only options.
_D_METHOD = _Default("LSODA")
_D_RTOL = _Default(1e-7)
_D_ATOL = _Default(1e-9)
_D_MAX_STEP = _Default(0.05)
_D_WINDOW = _Default(5.0)
_D_RHS_BUDGET = _Default(20000)
_D_HOLD_DT = _Default(1e-3)
_D_CHECK_DT = _Default(1e-3)

# scipy before 1.17 wraps ODEPACK's LSODA, one problem per process at a time: a second thread's
# solve_ivp(method="LSODA") raises IntegratorConcurrencyError (measured on 1.10, 1.15 and 1.16: three of
# four threaded runs of the paper scene ended at t = 0).  There the windows of LSODA runs take turns.
_SCIPY = tuple(int(p) for p in scipy.__version__.split(".")[:2])
_LSODA_LOCK = threading.Lock() if _SCIPY < (1, 17) else None


def _integrator_lock(method):
    """The lock that serializes LSODA windows across threads on scipy < 1.17, else a no-op."""
    if _LSODA_LOCK is not None and method == "LSODA":
        return _LSODA_LOCK
    return contextlib.nullcontext()


_CONTINUOUS_ONLY = ("method", "rtol", "atol", "max_step", "window", "rhs_budget", "hold_dt", "check_dt")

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
    method: _IvpMethod | type[OdeSolver] = _D_METHOD,  # type: ignore[assignment]
    rtol: float = _D_RTOL,  # type: ignore[assignment]
    atol: float = _D_ATOL,  # type: ignore[assignment]
    max_step: float = _D_MAX_STEP,  # type: ignore[assignment]
    window: float = _D_WINDOW,  # type: ignore[assignment]
    rhs_budget: int = _D_RHS_BUDGET,  # type: ignore[assignment]
    hold_dt: float = _D_HOLD_DT,  # type: ignore[assignment]
    check_dt: float | None = _D_CHECK_DT,  # type: ignore[assignment]
    stop_at_goal: float | None = None,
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
        controller with zero-order hold), see :func:`mininav.sim.simulate_sampled`.
        It runs the controller designed for ``dt``: the one given if its
        ``dt`` matches, a copy (:meth:`~mininav.PathFollowingController.for_period`)
        if it was built with ``dt=None``; a different ``ctrl.dt`` is an
        :class:`~mininav.InvalidArgumentError`.  None (default): the
        controller's own ``dt`` if it has one, else continuous time, the
        controller inside the right-hand side.  The continuous-only options
        (``method``, ``rtol``, ``atol``, ``max_step``, ``window``,
        ``rhs_budget``, ``hold_dt``, ``check_dt``) are refused with ``dt``.
    sample_dt : float
        Spacing of the output samples [s]; in sampled mode, the largest
        spacing of the rows recorded inside each hold (the motion between
        samples).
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
    check_dt : float or None
        Step [s] of the finer grid on which the clearance is also checked
        between the output samples (the integrator's dense output; every hold
        of a held window).  None: the samples only.
    stop_at_goal : float, optional
        End the run early once the goal is held: ``|z - s*| < stop_at_goal``
        and ``tau >= T`` at every output sample (continuous time) or every
        sampling instant (``dt=``) for :data:`~mininav.sim.loop.GOAL_HOLD`
        = 1 s.  The last row is the sample that completes the hold;
        :attr:`Trajectory.stopped_at_goal` is True and the message says
        ``"stopped at t = ... s: goal held ..."``; ``success`` keeps its
        meaning (no promise broken, no integrator failure).  None (default):
        run to ``t_final``.  A distance in the output's units (m).

    Raises
    ------
    InvalidArgumentError
        A bad argument, named: ``x0`` of the wrong length or not finite; a
        number out of range, or given as a string (``t_final="10"``) or a bool.

    Warns
    -----
    OutsideTubeWarning
        ``x0`` lies outside the safe tube; the governor then waits until the
        state enters it (Fig. 3 starts so).
    SimulationCheckWarning
        At the start: ``x0`` lies inside an obstacle (its output's clearance
        is negative); the run goes on, and ends with ``success=False`` and
        the ``"clearance"`` promise broken at ``t = 0``.
    FallbackWarning
        Some control steps fell back to the explicit law (the count and the
        top reason codes).
    SimulationCheckWarning
        The run broke a promise of the closed loop (a collision, also between
        samples; ``V > d`` after entering the tube; ``tau`` decreasing), or the
        integrator failed (it returned a failure, or scipy raised inside a
        window: the run ends there, the exception in :attr:`Trajectory.message`);
        ``success`` is then False.
    """
    if not hasattr(controller, "control"):
        raise InvalidArgumentError(
            f"controller must be a mininav.PathFollowingController, got {type(controller).__name__}"
        )
    given = {
        name: value
        for name, value in zip(
            _CONTINUOUS_ONLY,
            (method, rtol, atol, max_step, window, rhs_budget, hold_dt, check_dt),
            strict=True,
        )
        if not isinstance(value, _Default)
    }
    if dt is None:
        dt = getattr(controller, "dt", None)
    if dt is not None:
        if given:
            raise InvalidArgumentError(
                f"{', '.join(given)}: continuous-time option(s) of simulate, meaningless with dt={dt!r} "
                "(the sampled loop holds each input over dt and integrates the plant exactly between "
                "samples); drop them, or drop dt"
            )
        controller = designed_for(controller, positive("dt", real("dt", dt, "s")))
    method, rtol, atol, max_step = _value(method), _value(rtol), _value(atol), _value(max_step)
    window, rhs_budget, hold_dt, check_dt = (
        _value(window),
        _value(rhs_budget),
        _value(hold_dt),
        _value(check_dt),
    )
    x0 = as_vector("x0", x0, controller.system.n)
    t_final = positive("t_final", real("t_final", t_final, "s"))
    tau0 = controller.governor.check(real("tau0", tau0), "tau0")
    sample_dt = positive("sample_dt", real("sample_dt", sample_dt, "s"))
    goal_tol = None if stop_at_goal is None else positive("stop_at_goal", real("stop_at_goal", stop_at_goal))
    V0, d0 = controller.tube(x0, tau0)
    if V0 > d0:
        warnings.warn(
            f"x0 lies outside the safe tube (V = {V0:.4g} > d = {d0:.4g}); the governor holds the "
            "reference until the state enters it",
            OutsideTubeWarning,
            stacklevel=2,
        )
    warn_start(controller, x0)
    if dt is not None:
        return simulate_sampled(
            controller, x0, t_final, tau0=tau0, dt=dt, sample_dt=sample_dt, stop_at_goal=goal_tol
        )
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
    window = positive("window", real("window", window, "s"))
    hold_dt = positive("hold_dt", real("hold_dt", hold_dt, "s"))
    check_dt = None if check_dt is None else positive("check_dt", real("check_dt", check_dt, "s"))
    rtol, atol = _tolerance("rtol", rtol), _tolerance("atol", atol)
    if not real("max_step", max_step, "s") > 0.0:  # scipy's default, inf, is allowed
        raise InvalidArgumentError(f"max_step must be a number > 0 [s] (inf allowed), got {max_step!r}")
    if isinstance(rhs_budget, bool) or not isinstance(rhs_budget, (int, np.integer)) or rhs_budget < 100:
        raise InvalidArgumentError(f"rhs_budget must be an integer >= 100, got {rhs_budget!r}")

    def rhs(t, y):
        calls[0] += 1
        if calls[0] > limit[0]:
            raise _Chatter
        if not math.isfinite(sum(y.tolist())):  # the step control probes a state that left the floats
            raise _NonFinite(t, y)
        x = y[:n]
        try:
            out = control(t, x, y[n])
        except Exception as exc:  # the controller's own error (strict=True, a user's system): not scipy's
            raised[0] = exc
            raise
        res = out.filter
        if res is not None and res.fallback:
            reasons[res.code] += 1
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
    raised: list[BaseException | None] = [None]
    watch = None if goal_tol is None else GoalHold(controller, goal_tol)
    stopped = False
    y = np.append(x0, tau0)
    T_out, Y_out, held = [], [], []
    dense: list = []  # (ta, tb, solution) per window, for the clearance between samples
    success, message = True, "reached t_final"
    skip, backoff = 0, 1
    edges = np.append(np.arange(0.0, t_final, window), t_final)
    for ta, tb in zip(edges[:-1], edges[1:], strict=True):
        if not np.all(np.isfinite(y)):
            success, message = (
                False,
                f"the integrator failed before t = {ta:.6g} s: the state left the floats",
            )
            break
        last = tb >= t_final
        te = t_eval[(t_eval >= ta) & ((t_eval <= tb) if last else (t_eval < tb))]
        sol = None
        if skip == 0:
            limit[0] = calls[0] + rhs_budget
            try:
                with _integrator_lock(method):
                    sol = solve_ivp(
                        rhs,
                        (ta, tb),
                        y,
                        method=method,
                        t_eval=np.append(te, tb) if not last else te,
                        rtol=rtol,
                        atol=atol,
                        max_step=max_step,
                        dense_output=check_dt is not None,
                    )
            except _Chatter:
                sol = None
            except Exception as exc:
                if exc is raised[0]:
                    raise
                # scipy's own failure (LSODA's repeated convergence failures can end in its dense output's
                # "ts must be strictly increasing"), or a probe at a state that is not finite: the run ends
                # at ta, whose state is known (the last window's end), with the reason.
                success = False
                name = getattr(method, "__name__", method)
                why = (
                    str(exc)
                    if isinstance(exc, _NonFinite)
                    else f"scipy's solve_ivp ({name}) raised {type(exc).__name__}: {exc}"
                )
                message = f"the integrator failed in [{ta:.6g}, {tb:.6g}] s: {why}"
                T_out.append(np.array([ta]))
                Y_out.append(y[None, :])
                break
            finally:
                limit[0] = math.inf
        if sol is None:
            Ys, y, fine = _hold_window(controller, y, ta, tb, te, hold_dt, reasons)
            held.append((float(ta), float(tb)))
            skip, backoff = (backoff, backoff * 2) if skip == 0 else (skip - 1, backoff)
            stop = None if watch is None else watch.scan(te, system.h_batch(Ys[:, :n]), Ys[:, n])
            if stop is not None:
                te, Ys, fine = (
                    te[: stop + 1],
                    Ys[: stop + 1],
                    (ta, te[stop], fine[2][fine[2][:, 0] <= te[stop]]),
                )
            dense.append(fine)
            T_out.append(te)
            Y_out.append(Ys)
            if stop is not None:
                stopped = True
                break
            continue
        backoff = 1
        if not sol.success:
            success = False
            message = f"the integrator failed in [{ta:.6g}, {tb:.6g}] s: {sol.message}"
            if len(sol.t):  # the samples it reached (none when it failed before the first)
                T_out.append(sol.t)
                Y_out.append(np.asarray(sol.y).T)
            break
        k = len(te)
        stop = None if watch is None else watch.scan(sol.t[:k], system.h_batch(sol.y[:n, :k].T), sol.y[n, :k])
        if stop is not None:
            k = stop + 1
        T_out.append(sol.t[:k])
        Y_out.append(sol.y.T[:k])
        if sol.sol is not None:
            dense.append((ta, tb if stop is None else sol.t[stop], sol.sol))
        if stop is not None:
            stopped = True
            break
        y = sol.y[:, -1].copy()
        if not np.all(np.isfinite(y)):
            success, message = (
                False,
                f"the integrator failed in [{ta:.6g}, {tb:.6g}] s: the state left the floats",
            )
            break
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
    finite = np.all(np.isfinite(Y), axis=1)
    if not finite.all():  # keep the rows before the state left the floats
        k = int(np.argmin(finite))
        t, Y = t[:k], Y[:k]
        success = False
    if stopped:
        message = f"stopped at t = {t[-1]:.6g} s: {watch.describe() if watch else ''}"
    fine_t, fine_clr = _between_samples(controller, dense, check_dt)
    traj = _assemble(
        controller,
        t,
        Y,
        reasons,
        calls[0],
        success,
        message,
        start,
        held=tuple(held),
        fine=(fine_t, fine_clr),
        stopped=stopped,
    )
    if not traj.success and not traj.broken:
        warnings.warn(
            f"simulate did not reach t_final: {traj.message.rstrip('.')}. Inputs this large or this fast "
            "usually mean a nominal the filter cannot bound (its one row does not limit |u|): give bounds=, "
            "or simulate the sampled loop, mininav.simulate(ctrl, x0, t_final, dt=...).",
            SimulationCheckWarning,
            stacklevel=2,
        )
    warn_broken(list(traj.broken), "continuous")
    warn_fallbacks(Counter(traj.fallback_reasons), mode="continuous")
    return traj


class _Chatter(Exception):
    """Raised inside the right-hand side when a window exceeds its call budget."""


class _NonFinite(Exception):
    """Raised inside the right-hand side when the integrator asks for it at a state that is not finite."""

    def __init__(self, t, y) -> None:
        super().__init__(f"the state [x; tau] = {np.asarray(y).tolist()} at t = {t:.6g} s is not finite")


def _tolerance(name, value):
    """``rtol`` or ``atol`` of :func:`scipy.integrate.solve_ivp`: a number > 0, or an array of them."""
    if np.ndim(value) == 0:
        return positive(name, real(name, value))
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf" or not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise InvalidArgumentError(f"{name} must be a number > 0 or an array of them, got {value!r}")
    return arr.astype(float)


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
    fine = []  # (t, x) at every hold, for the clearance between samples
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
        fine.append(np.append(t, x))
        sub = 0.5 * h
        for _ in range(2):
            k1 = f(x) + g(x) @ u
            k2 = f(x + 0.5 * sub * k1) + g(x + 0.5 * sub * k1) @ u
            k3 = f(x + 0.5 * sub * k2) + g(x + 0.5 * sub * k2) @ u
            k4 = f(x + sub * k3) + g(x + sub * k3) @ u
            x = x + (sub / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        loop.advance(h)
    reasons.update(loop.fallbacks)
    return out, np.append(x, loop.tau), (ta, tb, np.array(fine))


def _between_samples(controller, dense, check_dt):
    """``(times, clearance)`` on a grid of step ``check_dt`` inside the integrated windows."""
    obstacles = controller.obstacles
    if check_dt is None or not dense or len(obstacles) == 0:
        return None, None
    n = controller.system.n
    T, X = [], []
    for ta, tb, sol in dense:
        if isinstance(sol, np.ndarray):  # a held window: the state at every hold
            if len(sol):
                T.append(sol[:, 0])
                X.append(sol[:, 1 : n + 1])
            continue
        tf = np.arange(ta, tb, check_dt)
        if len(tf):
            T.append(tf)
            X.append(np.asarray(sol(tf))[:n].T)
    if not T:
        return None, None
    Xf = np.vstack(X)
    ok = np.all(np.isfinite(Xf), axis=1)
    Tf = np.concatenate(T)[ok]
    return Tf, np.asarray(obstacles.distance(controller.system.h_batch(Xf[ok])), dtype=float)


def _assemble(
    controller,
    t,
    Y,
    reasons,
    rhs_calls,
    success,
    message,
    start,
    u=None,
    mode="continuous",
    held=(),
    fine=(None, None),
    stopped=False,
):
    """Evaluate the controller at every sample, check the run's promises, and pack a :class:`Trajectory`."""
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
    fine_t, fine_clr = fine
    broken = check_promises(t, V, D, tau, clearance, fine_t, fine_clr)
    if broken:
        success = False
        message = f"{message}; broken: {', '.join(b.promise for b in broken)}"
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
        between_clearance=float(np.min(fine_clr)) if fine_clr is not None and len(fine_clr) else math.inf,
        broken=tuple(broken),
        stopped_at_goal=bool(stopped),
    )
