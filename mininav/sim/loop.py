"""The stateful closed loop that every sampled runner drives.

A digital controller reads the state at ``t_k``, computes ``u_k`` and
``tau_dot_k``, and holds both over ``[t_k, t_k + h)``.  :class:`ClosedLoop`
keeps what persists between samples - the path parameter ``tau`` and the
fallbacks so far - so that the sampled simulator, the chatter guard's held
windows and integrations (Gymnasium wrappers, batched loops) share one
implementation of eq. (19) under a zero-order hold.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from ..errors import InvalidArgumentError
from ..info import ControlOutcome

__all__ = ["ClosedLoop", "GoalHold", "GOAL_HOLD", "designed_for"]

#: How long [s] the goal must hold before ``simulate(..., stop_at_goal=tol)`` ends the run.
GOAL_HOLD = 1.0


def designed_for(controller, dt: float):
    """The controller a sampled runner of period ``dt`` [s] runs (DESIGN, "the rule for sampled runners").

    The controller itself when it was designed for ``dt``; a copy designed for
    ``dt`` (:meth:`~mininav.PathFollowingController.for_period`) when it was
    built with ``dt=None``; an :class:`~mininav.InvalidArgumentError` when it
    was designed for another period.
    """
    own = getattr(controller, "dt", None)
    if own is None:
        return controller.for_period(dt)
    if abs(own - dt) <= 1e-12 * max(own, dt):
        return controller
    raise InvalidArgumentError(
        f"dt = {dt:g} s, but the controller was designed for dt = {own:g} s: give dt={own:g}, or build "
        f"the controller with dt=None (each sampled runner then designs a copy for its period), or use "
        f"ctrl.for_period({dt:g})"
    )


class ClosedLoop:
    """A controller with its path parameter: reset, act at a state, advance over a held interval.

    Parameters
    ----------
    controller : PathFollowingController

    Attributes
    ----------
    tau : float
        The path parameter now.
    last : ControlOutcome or None
        The outcome of the latest :meth:`act`.
    fallbacks : collections.Counter
        Fallbacks since :meth:`reset`, by reason code (:data:`mininav.info.REASONS`).
    """

    def __init__(self, controller) -> None:
        if not hasattr(controller, "control"):
            raise InvalidArgumentError(
                f"controller must be a mininav.PathFollowingController, got {type(controller).__name__}"
            )
        self.controller = controller
        self._governor = controller.governor
        self._control = controller.control
        self.tau = 0.0
        self.last: ControlOutcome | None = None
        self.fallbacks: Counter = Counter()

    def reset(self, tau0: float = 0.0) -> None:
        """Start again at ``tau = tau0`` (in ``[0, 2T]``), with no fallbacks recorded."""
        self.tau = self._governor.check(tau0, "tau0")
        self.last = None
        self.fallbacks.clear()

    def act(self, t: float, x: np.ndarray, nu: np.ndarray | None = None) -> ControlOutcome:
        """The controller's step at the sample ``(t, x)`` and the current ``tau`` (unchecked arguments)."""
        out = self._control(t, x, self.tau, nu)
        f = out.filter
        if f is not None and f.fallback:
            self.fallbacks[f.code] += 1
        self.last = out
        return out

    def advance(self, h: float) -> float:
        """Hold the latest rate for ``h`` seconds: the new ``tau``, clipped to ``[0, 2T]``."""
        if self.last is None:
            raise InvalidArgumentError("advance() needs a rate: call act() first")
        self.tau = self._governor.advance(self.tau, self.last.tau_dot, h)
        return self.tau

    def tau_within(self, offsets: np.ndarray) -> np.ndarray:
        """``tau`` at the given offsets [s] into the current hold (the rows between samples)."""
        if self.last is None:
            raise InvalidArgumentError("tau_within() needs a rate: call act() first")
        return self._governor.advance(self.tau, self.last.tau_dot, offsets)


class GoalHold:
    """The stop rule of ``simulate(..., stop_at_goal=tol)``: the goal held for :data:`GOAL_HOLD` seconds.

    The goal holds at a sample when ``|z - s*| < tol`` and ``tau >= T`` (the
    reference has arrived, eq. 19); the run may end at the first sample at which
    it has held, sample after sample, for ``hold`` seconds.  Passing through the
    goal's ball on the way does not stop the run: the clock restarts at every
    sample outside it.

    Parameters
    ----------
    controller : PathFollowingController
    tol : float
        The goal's radius, in the output's units (m).
    hold : float
        How long [s] the goal must hold (:data:`GOAL_HOLD`).
    """

    def __init__(self, controller, tol: float, hold: float = GOAL_HOLD) -> None:
        self.endpoint = np.asarray(controller.path.endpoint, dtype=float)
        self.length = float(controller.path.length)
        self.tol = float(tol)
        self.hold = float(hold)
        self.since: float | None = None  # the first sample of the current streak

    def scan(self, t, Z, tau) -> int | None:
        """The index of the first sample ``(t, z, tau)`` that completes the hold, or None.

        The samples come in time order; the streak carries over from one call to the next.
        """
        ok = (np.linalg.norm(np.asarray(Z) - self.endpoint, axis=1) < self.tol) & (
            np.asarray(tau) >= self.length * (1.0 - 1e-9)
        )
        for i, (ti, oki) in enumerate(zip(np.asarray(t, dtype=float).tolist(), ok.tolist(), strict=True)):
            if not oki:
                self.since = None
                continue
            if self.since is None:
                self.since = ti
            if ti - self.since >= self.hold - 1e-9:
                return i
        return None

    def describe(self) -> str:
        """What held, for :attr:`Trajectory.message`."""
        return (
            f"goal held (|z - s*| < {self.tol:g} and tau >= T for {self.hold:g} s, "
            f"since t = {self.since:.6g} s)"
        )
