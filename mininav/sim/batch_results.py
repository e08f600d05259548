"""What :func:`mininav.simulate_batch` returns: :class:`BatchTrajectory` and its :class:`BatchSummary`,
and the verdicts and warnings every batch runner (one scene, several, a fleet) shares."""

from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ..errors import FallbackWarning, InvalidArgumentError, SimulationCheckWarning
from .checks import PromiseRows, input_chatter, user_stacklevel
from .trajectory import Trajectory

__all__ = ["BatchSummary", "BatchTrajectory", "broken_rows", "tau0_array", "batch_warnings", "arrival_times"]


@dataclass(frozen=True)
class BatchSummary:
    """Per-robot numbers of a batch run, each an array (N,), computed at every sample.

    ``success``, ``collision_time``, ``tube_exit_time``, ``tau_decreased`` and ``broken`` are those
    of :class:`mininav.sim.checks.PromiseRows` (the definition
    :func:`~mininav.sim.checks.check_promises` uses for one run), folded in at every sample.

    Attributes
    ----------
    min_clearance : ndarray (N,)
        The smallest signed distance from ``z`` to the obstacles at the samples and on the
        ``sample_dt`` grid between them (negative: collision).
    final_error : ndarray (N,)
        ``|z(t_final) - s*|``.
    time_to_goal : ndarray (N,)
        The sample time [s] after which ``|z - s*| <= goal_tol`` holds for the rest of the run;
        ``nan`` if the robot is outside that ball at the last sample.
    fallbacks : ndarray (N,) of int
        Controller steps where the explicit law took over.
    success : ndarray (N,) of bool
        The robot reached ``t_final`` without diverging and broke no promise.
    collision_time : ndarray (N,)
        The first time [s] the clearance was negative (at a sample or between samples); ``nan``: never.
    tube_exit_time : ndarray (N,)
        The first sample time at which ``V > d (1 + TUBE_RTOL)`` after ``V <= d`` held at an
        earlier (or the same) sample; ``nan``: never.
    tau_decreased : ndarray (N,) of bool
        ``tau`` decreased from one sample to the next (eq. 19 keeps it monotone).
    broken : ndarray (N,) of tuple of BrokenPromise
        Each robot's broken promises, as ``Trajectory.broken`` names them (empty: none).
    """

    min_clearance: np.ndarray
    final_error: np.ndarray
    time_to_goal: np.ndarray
    fallbacks: np.ndarray
    success: np.ndarray
    collision_time: np.ndarray
    tube_exit_time: np.ndarray
    tau_decreased: np.ndarray
    broken: np.ndarray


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
    control_time : float
        Of ``wall_time``, the seconds spent in the controllers' steps (the rest: the hold's
        integration and the run's checks); ``control_time / steps`` is the cost of one sample of
        every robot.
    vectorized : bool
        Every controller step ran as array expressions (see ``step_batch``).
    fallback_reasons : dict
        Controller steps that fell back to the explicit law, by reason code (all robots).
    broken : dict
        How many robots broke each promise (``"clearance"``, ``"tube"``, ``"tau"``); empty: none.
    status : ndarray (N, K) of str, or None
        ``StepInfo.status`` of the step at each kept sample.
    code : ndarray (N, K) of object, or None
        The fallback's reason code at each kept sample (None where none ran).
    z : ndarray (N, K, p) or None
        Outputs ``h(x)``.
    dt, every : float, int
        The sampling period and the ``every`` of the run.
    endpoint : ndarray (N, p)
        Each robot's path endpoint ``s*``.
    path_length : ndarray (N,)
        Each robot's path length ``T``.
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
    fallback_reasons: dict = field(default_factory=dict)
    broken: dict = field(default_factory=dict)
    status: np.ndarray | None = None
    code: np.ndarray | None = None
    z: np.ndarray | None = None
    dt: float = float("nan")
    every: int = 1
    endpoint: np.ndarray | None = None
    path_length: np.ndarray | None = None
    control_time: float = float("nan")

    def __len__(self) -> int:
        return int(self.x_final.shape[0])

    def robot(self, i: int) -> Trajectory:
        """Robot ``i``'s run: the ``Trajectory`` of ``mn.simulate(ctrl, X0[i], t_final, dt=dt)``.

        Its rows are the sampling instants (the single loop's rows at ``t_k = k dt`` and
        ``t_final``); ``success`` and ``broken`` are the batch's own verdicts (the promises
        checked on the ``sample_dt`` grid too), ``min_clearance`` includes that grid, and
        ``chatter`` is :func:`~mininav.sim.checks.input_chatter` of the held inputs.  A robot that
        stopped (diverged) ends at its last recorded sample.  ``rhs_calls`` is 0 and ``wall_time``
        the batch's.

        Raises
        ------
        InvalidArgumentError
            ``i`` is not an integer in ``[-N, N)``, or the run did not record every sample
            (``record="summary"``, or ``every > 1``).
        """
        N = len(self)
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise InvalidArgumentError(
                f"robot(i): i must be an integer robot index, got {type(i).__name__} {i!r}"
            )
        if not -N <= i < N:
            raise InvalidArgumentError(f"robot(i): i = {i} is out of range for a batch of N = {N} robots")
        if self.x is None:
            raise InvalidArgumentError(
                "robot(i) needs the per-sample rows, and this run kept only the final state and the "
                "summary (record='summary'): run simulate_batch(..., record='all')"
            )
        if self.every != 1 or self.status is None:
            raise InvalidArgumentError(
                f"robot(i) needs every sample, and this run kept every {self.every}-th one only "
                f"(every={self.every}): run simulate_batch(..., every=1)"
            )
        i = int(i) % N
        assert self.u is not None and self.tau is not None and self.V is not None and self.d is not None
        assert self.clearance is not None and self.fallback is not None and self.code is not None
        assert self.endpoint is not None and self.path_length is not None and self.z is not None
        ok = np.all(np.isfinite(self.x[i]), axis=1)
        rows = np.arange(len(ok) if ok.all() else int(np.argmin(ok)))  # a robot that stopped: its samples
        x = self.x[i, rows]
        t = self.t[rows]
        fallback = self.fallback[i, rows]
        reasons = Counter(c for c in self.code[i, rows][fallback] if c is not None)
        instants = np.flatnonzero(np.isclose(t / self.dt, np.round(t / self.dt), rtol=0.0, atol=1e-9))
        summary = self.summary
        broken = tuple(summary.broken[i])
        alive = len(rows) == len(self.t)
        message = (
            "reached t_final"
            if alive
            else f"the run stopped at t = {t[-1] if len(t) else 0.0:.6g} s: |x| or |u| exceeded divergence, "
            "or the state became non-finite"
        )
        if broken:
            message = f"{message}; broken: {', '.join(b.promise for b in broken)}"
        return Trajectory(
            t=t,
            x=x,
            z=self.z[i, rows],
            tau=self.tau[i, rows],
            u=self.u[i, rows],
            V=self.V[i, rows],
            d=self.d[i, rows],
            clearance=self.clearance[i, rows],
            status=np.array(self.status[i, rows], dtype=str),
            fallback=fallback,
            solve_time=np.full(len(rows), np.nan),
            fallback_count=int(summary.fallbacks[i]),
            fallback_reasons=dict(reasons),
            wall_time=self.wall_time,
            success=bool(summary.success[i]),
            message=message,
            endpoint=self.endpoint[i].copy(),
            path_length=float(self.path_length[i]),
            mode="sampled",
            chatter=tuple(input_chatter(t[instants], self.u[i, rows][instants])),
            between_clearance=float(summary.min_clearance[i]),
            broken=broken,
        )


def broken_rows(promises: PromiseRows) -> np.ndarray:
    """Each row's broken promises (a tuple, empty for most), as an object array (N,)."""
    out = np.empty(promises.N, dtype=object)
    out[:] = [()] * promises.N
    for i in np.flatnonzero(~promises.kept):
        out[i] = tuple(promises.broken(int(i)))
    return out


def arrival_times(t: np.ndarray, err: np.ndarray, tol: float) -> np.ndarray:
    """Per robot, the time after which ``err <= tol`` holds to the end; nan when the last sample is out.

    ``err`` is ``(N, K)`` at the times ``t`` ``(K,)``: the arrival is the first sample of the final
    run of samples inside the ball (``t[0]`` when every sample is inside).
    """
    inside = np.asarray(err) <= tol
    outside = ~inside
    K = inside.shape[1]
    last_out = np.where(outside.any(axis=1), K - 1 - np.argmax(outside[:, ::-1], axis=1), -1)
    out = np.full(inside.shape[0], np.nan)
    arrived = inside[:, -1]
    out[arrived] = np.asarray(t)[last_out[arrived] + 1]
    return out


def tau0_array(tau0, N: int) -> np.ndarray:
    """``tau0`` of :func:`simulate_batch` as an array (N,): a number for every robot, or one per robot."""
    arr = np.asarray(tau0)
    if arr.dtype.kind not in "iuf":
        raise InvalidArgumentError(
            f"tau0 must be a real number or an array of N = {N} of them, got {type(tau0).__name__} {tau0!r}"
        )
    if arr.ndim == 0:
        return np.full(N, float(arr))
    if arr.shape != (N,):
        raise InvalidArgumentError(
            f"tau0 must be a number or an array of length N = {N} (one per robot, a row of X0), "
            f"got shape {arr.shape}"
        )
    return arr.astype(float)


def batch_warnings(summary: BatchSummary, reasons: Counter, N: int, warn: bool = True) -> dict:
    """The aggregated warnings of a batch run (when ``warn``); returns ``{promise: robots}``."""
    min_clear, n_fb = summary.min_clearance, summary.fallbacks
    parts, broken = [], {}
    hit = np.flatnonzero(~np.isnan(summary.collision_time))
    if len(hit):
        first = hit[np.argmin(summary.collision_time[hit])]
        broken["clearance"] = len(hit)
        parts.append(
            f"clearance: {len(hit)} robot(s) inside an obstacle (first robot {first} at "
            f"t = {summary.collision_time[first]:.6g} s; worst clearance {float(np.min(min_clear[hit])):.3g})"
        )
    out = np.flatnonzero(~np.isnan(summary.tube_exit_time))
    if len(out):
        first = out[np.argmin(summary.tube_exit_time[out])]
        broken["tube"] = len(out)
        parts.append(
            f"tube: {len(out)} robot(s) left the safe tube after entering it (first robot {first} at "
            f"t = {summary.tube_exit_time[first]:.6g} s)"
        )
    drop = np.flatnonzero(summary.tau_decreased)
    if len(drop):
        broken["tau"] = len(drop)
        parts.append(
            f"tau: decreased for {len(drop)} robot(s) (first robot {drop[0]}); eq. (19) keeps it monotone"
        )
    if parts and warn:
        robots = int(np.count_nonzero(~np.isnan(summary.collision_time) | ~np.isnan(summary.tube_exit_time)
                                      | summary.tau_decreased))  # fmt: skip
        warnings.warn(
            f"simulate_batch: {robots} of {N} robots broke their promises ({'; '.join(parts)}); "
            "summary.collision_time, tube_exit_time and tau_decreased name them",
            SimulationCheckWarning,
            user_stacklevel(),
        )
    total = sum(reasons.values())
    if total and warn:
        top = ", ".join(f"{code} ({n})" for code, n in reasons.most_common(3))
        warnings.warn(
            f"simulate_batch: {total} control step(s) of {int(np.count_nonzero(n_fb))} of {N} robots fell "
            f"back to the explicit law; top reasons: {top}. BatchTrajectory.fallback_reasons counts them "
            "all, summary.fallbacks per robot",
            FallbackWarning,
            user_stacklevel(),
        )
    return broken
