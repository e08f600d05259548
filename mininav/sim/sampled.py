"""Sampled-data closed loop: a digital controller with zero-order hold.

At each sample ``t_k = k dt`` the controller reads the state and computes
``u_k, tau_dot_k = step(t_k, x_k, tau_k)``.  Both are held constant over
``[t_k, t_k + dt)``:

* the plant ``xdot = f(x) + g(x) u_k`` is integrated *exactly enough* between
  samples: by the exact discretization ``expm([[A, B], [0, 0]] h)`` for a
  linear system (machine precision), else by the design's own hold integrator
  (:func:`~mininav.model.discrete.held_flow`: the system's closed form where it has one, else
  DOP853 at ``rtol = 1e-10``) on each interval, so the only error left is the hold itself;
* the path parameter follows the held rate, ``tau(t) = clip(tau_k + tau_dot_k
  (t - t_k), 0, 2T)``.  Eq. (19) caps the rate at ``2T - tau_k``, so a held
  rate can overshoot ``2T`` only when ``dt > 1`` s; the clip keeps Remark 4's
  ``tau in [0, 2T]`` (it is the only change made to what the controller asked
  for).  ``tau`` stays monotone, since ``tau_dot_k >= 0``.

The controller designed for ``dt`` (the default)
-------------------------------------------------
By default (``redesign=True``) the loop runs the controller designed for
``dt`` (:meth:`~mininav.PathFollowingController.for_period`; Concepts,
"Sampled data"): the DARE pair of the ZOH model for a linear plant, a safe
level that covers the motion between samples, a governor that steps in
discrete time at the predicted next sample, and a check of each held
interval for the filter's answer.  On the paper scenes it keeps every promise
(clearance > 0 at every row, ``V <= d`` at every sample once it held) at
dt = 0.05, 0.1 and 0.2 s, and its largest safe period (``python
examples/sampled_dt.py``, scanned from 0.05 s) is: DI explicit and DI PD
filtered, every dt tried up to 2 s (explicit converged in 60 s up to 1.90 s);
EU explicit and EU go-to-goal filtered 0.90 s (the held backstepping law
goes unstable at 0.91 s).

Today's loop: how the margin depends on ``dt``
----------------------------------------------
With ``redesign=False`` a controller designed for continuous time
(``dt=None``) is held as it is.  Its guarantees (``V <= d`` invariant, hence
no collision) hold only for ``dt -> 0``: during a hold the state drifts away from where the
input was computed, and the governor advances ``tau`` on a stale ``V - d``.
For small ``dt`` the loss of clearance grows roughly linearly in ``dt``
(the drift ``|x(t) - x_k| = O(dt)``), and past a scene-dependent ``dt``
the loop goes unstable (the explicit laws have high gains: the LQR's
``|K| ~ 32`` and the backstepping's ``gain = 20``).

Measured on the paper scenes over their full horizons by
``python examples/sampled_dt.py --old`` (grid scan, then bisection to 2 %).  "Safe":
clearance > 0 at every row (rows every 0.01 s, inside the holds too) and
the final error below 0.01 (DI) or 0.05 (EU).  "Tube": ``V <= d``
still held after it first held (largest grid value).

=================================  ===============  ==============================
run                                largest safe dt  tube held up to (grid)
=================================  ===============  ==============================
DI, explicit LQR                   0.061 s          0.061 s (unstable at 0.0617:
                                                    the LQR's poles reach -32 1/s)
DI, PD filtered (osqp)             0.118 s          0.03 s (+2e-3 at 0.05, +0.06
                                                    at 0.1; diverges at 0.1194)
EU, explicit backstepping          0.561 s          0.1 s (+0.05 at 0.15)
EU, go-to-goal filtered (osqp)     0.0296 s         0.02 s (at 0.03 no collision,
                                                    but the loop stalls off goal)
=================================  ===============  ==============================

``tests/test_sampled.py`` checks the hold, the convergence to the continuous
loop as ``dt -> 0``, and the trend of the margin with ``dt`` (today's loop);
``tests/test_sampled_design.py`` the designed controller, with today's loop as
its negative control.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .._validation import as_vector, positive, real
from ..model.discrete import held_flow, zoh
from ..model.systems import LinearSystem
from .checks import check_promises, input_chatter, warn_broken, warn_chatter, warn_fallbacks
from .loop import ClosedLoop, GoalHold, designed_for
from .moving import moving_clearance, passive_promises
from .trajectory import Trajectory

__all__ = ["simulate_sampled"]


#: ``(Ad, Bd)`` with ``x(t + h) = Ad x(t) + Bd u`` for a held ``u`` (exact ZOH).
_linear_propagators = zoh


def _step_record(out) -> tuple[str, bool, float]:
    """``(status, fallback, solve_time)`` of one control step, for the trajectory's rows."""
    f = out.filter
    return ("explicit", False, 0.0) if f is None else (f.status, f.fallback, f.solve_time)


def simulate_sampled(
    controller,
    x0,
    t_final: float,
    *,
    tau0: float = 0.0,
    dt: float,
    sample_dt: float = 0.01,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    divergence: float = 1e6,
    redesign: bool = True,
    stop_at_goal: float | None = None,
):
    """Simulate the loop with a zero-order hold of period ``dt`` [s] on ``[0, t_final]``.

    Parameters
    ----------
    controller : PathFollowingController
    x0 : array (n,)
        Initial state.
    t_final : float
        Horizon [s]; the last hold is shortened to end there.
    tau0 : float
        Initial path parameter, in ``[0, 2T]``.
    dt : float
        Sampling period of the controller [s], ``> 0``.
    sample_dt : float
        Largest spacing of the output rows [s]: each hold is cut into
        ``ceil(dt / sample_dt)`` rows, so that the clearance is seen between
        the samples too (a collision can happen mid-hold).
    rtol, atol : float
        Tolerances of the between-sample integration (nonlinear plants).
    divergence : float
        The run stops, with ``success=False``, at the first sample where
        ``|x|`` or ``|u|`` (max norm) exceeds this value: the sampled loop
        has gone unstable.  Without it a diverged hold can take hours to
        integrate (a turn rate of 1e8 rad/s held over dt, say).
    redesign : bool
        True (default): run the controller designed for ``dt`` (the rule of
        every sampled runner: the one given if its ``dt`` matches, a copy
        :meth:`~mininav.PathFollowingController.for_period` if it was built
        with ``dt=None``; another ``dt`` raises).  False: run the controller as
        given, even one designed for continuous time - the old loop, safe only
        as ``dt -> 0`` (the table above; kept as a negative control).
    stop_at_goal : float, optional
        End the run at the first sampling instant at which ``|z - s*| <
        stop_at_goal`` and ``tau >= T`` have held at every instant for
        :data:`~mininav.sim.loop.GOAL_HOLD` = 1 s (see :func:`mininav.simulate`).
        None: run to ``t_final``.

    Returns
    -------
    Trajectory
        ``mode="sampled"``.  ``u`` is the input held at each row, and
        ``status``, ``fallback`` and ``solve_time`` are those of the step that
        computed it; ``fallback_count`` counts the controller steps (one per
        hold, plus the last row at ``t_final``) where the explicit law took
        over, by reason in ``fallback_reasons``; ``rhs_calls`` counts
        the plant evaluations of the integrator.
    """
    dt = positive("dt", real("dt", dt, "s"))
    if redesign:
        controller = designed_for(controller, dt)
    system = controller.system
    n = system.n
    x = as_vector("x0", x0, n).copy()
    t_final = positive("t_final", real("t_final", t_final, "s"))
    sample_dt = positive("sample_dt", real("sample_dt", sample_dt, "s"))
    divergence = positive("divergence", real("divergence", divergence))
    rtol, atol = positive("rtol", real("rtol", rtol)), positive("atol", real("atol", atol))
    watch = None
    if stop_at_goal is not None:
        watch = GoalHold(controller, positive("stop_at_goal", real("stop_at_goal", stop_at_goal)))
    stopped = False
    loop = ClosedLoop(controller)
    loop.reset(real("tau0", tau0))
    if getattr(controller, "sensor", None) is not None:
        controller.sensor.reset()  # a new run: no positions seen yet
    sub = max(1, int(math.ceil(dt / sample_dt - 1e-9)))
    n_holds = max(1, int(math.ceil(t_final / dt - 1e-9)))
    linear = isinstance(system, LinearSystem)
    props: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    T_rows, X_rows, tau_rows, U_rows = [], [], [], []
    status_rows, fb_rows, st_rows = [], [], []

    def keep_last(tk, x, u, status, fallback, solve_time) -> None:
        """The sample at ``tk`` as the run's last row (where it diverged, or where the goal held)."""
        T_rows.append(np.array([tk]))
        X_rows.append(x[None, :])
        tau_rows.append(np.array([loop.tau]))
        U_rows.append(u[None, :])
        status_rows.append(status)
        fb_rows.append(fallback)
        st_rows.append(solve_time)

    nfev = 0
    success, message = True, "reached t_final"
    start = time.perf_counter()
    for k in range(n_holds):
        tk = k * dt
        h_k = min(dt, t_final - tk)
        out = loop.act(tk, x)
        status, fallback, solve_time = _step_record(out)
        u = np.array(out.u, dtype=float)
        if not (np.max(np.abs(u)) <= divergence and np.max(np.abs(x)) <= divergence):
            success = False
            message = (
                f"the sampled loop diverged at t = {tk:.6g}: |x| = {np.max(np.abs(x)):.3g}, "
                f"|u| = {np.max(np.abs(u)):.3g} > divergence = {divergence:.3g}"
            )
            if np.all(np.isfinite(x)):  # keep the sample where it was seen
                keep_last(tk, x, u, status, fallback, solve_time)
            break
        if watch is not None and watch.scan([tk], system.h_batch(x[None, :]), [loop.tau]) is not None:
            # The goal held: this instant is the last row, with the input the controller applies there.
            stopped, message = True, f"stopped at t = {tk:.6g} s: {watch.describe()}"
            keep_last(tk, x, u, status, fallback, solve_time)
            break
        times = tk + h_k * np.arange(sub) / sub
        # Rows inside the hold [tk, tk + h_k).
        if linear:
            h = h_k / sub
            key = round(h, 15)
            if key not in props:
                props[key] = _linear_propagators(system, h)
            Ad, Bd = props[key]
            xs = np.empty((sub, n))
            xs[0] = x
            bu = Bd @ u
            for j in range(1, sub):
                xs[j] = Ad @ xs[j - 1] + bu
            x_next = Ad @ xs[-1] + bu
        else:  # the design's own hold integrator: the interval it checked is the one that runs
            Y, fev, why = held_flow(system, x, u, np.append(times - tk, h_k), rtol, atol)
            nfev += fev
            if Y is None:
                success, message = False, f"integration failed on [{tk:.6g}, {tk + h_k:.6g}]: {why}"
                break
            xs = Y[:-1]
            x_next = Y[-1].copy()
        T_rows.append(times)
        X_rows.append(xs)
        tau_rows.append(loop.tau_within(times - tk))
        U_rows.append(np.broadcast_to(u, (sub, len(u))))
        status_rows += [status] * sub
        fb_rows += [fallback] * sub
        st_rows += [solve_time] * sub
        if not np.all(np.isfinite(x_next)):
            success, message = False, f"state became non-finite at t = {tk + h_k:.6g}"
            break
        x = x_next
        loop.advance(h_k)
    else:
        # The last row, at t_final, carries the input the controller would apply there.
        out = loop.act(t_final, x)
        status, fallback, solve_time = _step_record(out)
        T_rows.append(np.array([t_final]))
        X_rows.append(x[None, :])
        tau_rows.append(np.array([loop.tau]))
        U_rows.append(np.asarray(out.u, float)[None, :])
        status_rows.append(status)
        fb_rows.append(fallback)
        st_rows.append(solve_time)
    reasons = loop.fallbacks

    t = np.concatenate(T_rows)
    X = np.vstack(X_rows)
    tau_arr = np.concatenate(tau_rows)
    U = np.vstack(U_rows)
    bad = np.flatnonzero(~np.all(np.isfinite(X), axis=1))
    if len(bad):  # a diverged hold: keep the rows before the state left the floats
        keep = int(bad[0])
        t, X, tau_arr, U = t[:keep], X[:keep], tau_arr[:keep], U[:keep]
        status_rows, fb_rows, st_rows = status_rows[:keep], fb_rows[:keep], st_rows[:keep]
        success, message = False, f"state became non-finite at t = {t[-1] if keep else 0.0:.6g}"
    V = np.empty(len(t))
    D = np.empty(len(t))
    sensor = getattr(controller, "sensor", None)
    shown = None
    for i in range(len(t)):
        if sensor is not None:  # the tube as the controller saw it at the row's sample
            tk = dt * math.floor(t[i] / dt + 1e-9)
            if tk != shown:  # the rows of one hold share their sample's set
                sensor.show(tk, dt)
                shown = tk
        V[i], D[i] = controller.tube(X[i], tau_arr[i])
    Z = system.h_batch(X)
    obstacles = controller.obstacles
    # V <= d is promised at the sampling instants t_k = k dt (the first row of each hold).
    instants = np.flatnonzero(np.isclose(t / dt, np.round(t / dt), rtol=0.0, atol=1e-9))
    if sensor is None:
        clearance = obstacles.distance(Z) if len(obstacles) else np.full(len(t), np.inf)
        broken = check_promises(t, V, D, tau_arr, clearance, tube_rows=instants)
    else:  # obstacles that move: the truth at each row, and the promise of passive safety
        clearance = moving_clearance(obstacles, t, Z)
        broken = passive_promises(t, Z, V, D, tau_arr, clearance, sensor)
    chatter = input_chatter(t[instants], U[instants])  # the held inputs, one per sampling instant
    if broken:
        success = False
        message = f"{message}; broken: {', '.join(b.promise for b in broken)}"
    traj = Trajectory(
        t=t,
        x=X,
        z=Z,
        tau=tau_arr,
        u=U,
        V=V,
        d=D,
        clearance=clearance,
        status=np.array(status_rows, dtype=str),
        fallback=np.array(fb_rows, dtype=bool),
        solve_time=np.array(st_rows, dtype=float),
        fallback_count=int(sum(reasons.values())),
        fallback_reasons=dict(reasons),
        rhs_calls=int(nfev),
        wall_time=time.perf_counter() - start,
        success=success,
        message=message,
        endpoint=controller.path.endpoint.copy(),
        path_length=controller.path.length,
        mode="sampled",
        broken=tuple(broken),
        chatter=tuple(chatter),
        stopped_at_goal=stopped,
    )
    warn_broken(broken, "sampled")
    warn_fallbacks(reasons)
    warn_chatter(chatter)
    return traj
