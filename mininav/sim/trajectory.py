"""The record of one simulated closed loop."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """A simulated closed loop, one row per output sample.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times [s].
    x : ndarray (N, n)
        States.
    z : ndarray (N, p)
        Outputs ``h(x)``.
    tau : ndarray (N,)
        Path parameter.
    u : ndarray (N, m)
        Inputs the controller applies at the samples.
    V, d : ndarray (N,)
        The certificate and the safe level: ``V <= d`` is the safe tube.
    clearance : ndarray (N,)
        Signed distance from ``z`` to the obstacles (negative: collision).
    status : ndarray (N,) of str
        :attr:`StepInfo.status` at each sample.
    fallback : ndarray (N,) of bool
        Whether the explicit law took over at each sample.
    solve_time : ndarray (N,)
        Backend time at each sample [s].
    fallback_count : int
        Fallbacks over every controller call of the run (integrator stages
        included), with ``fallback_reasons`` counting them by reason code
        (:data:`mininav.info.REASONS`).
    rhs_calls : int
        Right-hand-side evaluations of the integrator.
    wall_time : float
        Seconds for the whole simulation (integration and sampling).
    success : bool
        The integrator reached ``t_final`` (or the run stopped at the goal, :attr:`stopped_at_goal`)
        and the run broke no promise (:attr:`broken`).
    message : str
        How the run ended: ``"reached t_final"``, ``"stopped at t = ... s: goal held ..."``, or
        what failed (the integrator's message, the exception scipy raised, a divergence), then the
        broken promises.
    endpoint : ndarray (p,)
        The path's endpoint ``s*``.
    path_length : float
        ``T``.
    mode : str
        ``"continuous"``, or ``"sampled"`` for ``simulate(..., dt=...)``.
    chatter : tuple of Chatter
        The input components that chattered in a sampled run
        (:func:`mininav.sim.checks.input_chatter`: reversals of direction at more
        than half the samples of some 20 consecutive ones), with their counts;
        empty for a sound run, and for a continuous one (see ``held_windows``).
    between_clearance : float
        The smallest clearance on the finer check grid between the samples
        (``check_dt`` of :func:`simulate`; ``inf`` where none was checked).
        :attr:`min_clearance` includes it.
    broken : tuple of BrokenPromise
        The promises of the closed loop the run broke (no collision, ``V <= d``
        after entry, ``tau`` monotone; see :mod:`mininav.sim.checks`); empty
        for a sound run.  Any entry sets ``success`` to False.
    held_windows : tuple of (float, float)
        Time windows of a continuous run where the closed loop chattered and
        was integrated with a 1 kHz zero-order hold instead (see
        :func:`simulate`); empty for an ordinary run.
    stopped_at_goal : bool
        The run ended before ``t_final`` because the goal held
        (``simulate(..., stop_at_goal=tol)``); the last row is the sample that
        completed the hold.
    """

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    tau: np.ndarray
    u: np.ndarray
    V: np.ndarray
    d: np.ndarray
    clearance: np.ndarray
    status: np.ndarray
    fallback: np.ndarray
    solve_time: np.ndarray
    fallback_count: int
    fallback_reasons: dict = field(default_factory=dict)
    rhs_calls: int = 0
    wall_time: float = 0.0
    success: bool = True
    message: str = ""
    endpoint: np.ndarray | None = None
    path_length: float = float("nan")
    mode: str = "continuous"
    held_windows: tuple = ()
    chatter: tuple = ()
    between_clearance: float = float("inf")
    broken: tuple = ()
    stopped_at_goal: bool = False

    @property
    def error(self) -> np.ndarray:
        """``|z(t) - s*|`` per sample."""
        return np.linalg.norm(self.z - self.endpoint, axis=1)

    @property
    def final_error(self) -> float:
        """``|z(t_final) - s*|``."""
        return float(self.error[-1])

    @property
    def min_clearance(self) -> float:
        """The smallest signed distance to the obstacles over the run, between the samples too."""
        rows = float(np.min(self.clearance)) if len(self.clearance) else float("inf")
        return min(rows, self.between_clearance)

    def time_to_goal(self, tol: float = 0.01, *, stay: bool = True) -> float:
        """The time after which ``|z - s*| < tol`` holds for the rest of the run (``nan`` if never).

        A robot that passes through the goal's ball and leaves it again has not arrived: the
        clock restarts when it leaves, and the result is ``nan`` when the last sample is
        outside the ball.  ``stay=False`` gives the first time inside the ball instead (the
        convention of the reference runs in the paper's NOTES).
        """
        inside = self.error < tol
        if not stay:
            idx = np.flatnonzero(inside)
            return float(self.t[idx[0]]) if len(idx) else float("nan")
        outside = np.flatnonzero(~inside)
        if not len(outside):
            return float(self.t[0]) if len(self.t) else float("nan")
        last = outside[-1]
        return float(self.t[last + 1]) if last + 1 < len(self.t) else float("nan")

    def time_tau_reached(self, value: float | None = None) -> float:
        """First time with ``tau >= value`` (default ``T``; ``nan`` if never)."""
        value = self.path_length if value is None else value
        idx = np.flatnonzero(self.tau >= value * (1 - 1e-9))
        return float(self.t[idx[0]]) if len(idx) else float("nan")

    def first_in_tube(self) -> float:
        """First sample time with ``V <= d`` (``nan`` if never)."""
        idx = np.flatnonzero(self.V <= self.d)
        return float(self.t[idx[0]]) if len(idx) else float("nan")

    def tube_violation(self) -> float:
        """``max (V - d)`` over the samples after ``V <= d`` first held (<= 0: the tube held)."""
        idx = np.flatnonzero(self.V <= self.d)
        if not len(idx):
            return float("inf")
        return float(np.max((self.V - self.d)[idx[0] :]))

    def summary(self) -> dict:
        """Headline numbers of the run."""
        return dict(
            converged=bool(self.final_error < 0.01),
            final_error=self.final_error,
            time_to_goal=self.time_to_goal(0.01),
            min_clearance=self.min_clearance,
            tau_reached_T=self.time_tau_reached(),
            first_in_tube=self.first_in_tube(),
            fallbacks=self.fallback_count,
            rhs_calls=self.rhs_calls,
            wall_time=self.wall_time,
        )
