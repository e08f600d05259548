"""Per-step diagnostics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StepInfo", "QuadraticProgram"]


@dataclass(frozen=True, slots=True)
class StepInfo:
    """Diagnostics of one control step.

    Attributes
    ----------
    status : str
        ``"explicit"`` (no QP), ``"unchanged"`` (the nominal already satisfied
        the CLF row), ``"modified"`` (the QP changed the nominal),
        ``"vacuous"`` (``L_g V = 0`` and the row holds for every input) or
        ``"fallback"`` (the explicit law took over).
    active : bool
        True when the CLF row is active at the returned input.
    fallback : bool
        True when the explicit law ``u_ze(x)`` replaced the QP's answer.
    reason : str or None
        Why the fallback ran (solver exception, non-finite answer, status,
        violated row, time limit), else None.
    solver : str or None
        The backend's name (None with ``solver=None``).
    solve_time : float
        Wall time of the backend call, in [s] (0 without a QP).
    slack : float
        The slack used on the CLF row (0 without slack).
    residual : float
        ``a'u - b`` of the normalized row at the returned input (<= 0 when it holds).
    iterations : int or None
        Solver iterations, when reported.
    V : float
        ``V_ze(x)``.
    d : float
        The safe level ``d(x, ze)``; ``nan`` for the filter used alone.
    tau : float
        The path parameter (``nan`` for the filter used alone).
    tau_dot : float
        ``tau'`` from the governor (eq. 19); ``nan`` for the filter used alone.
    z_e : ndarray
        The reference point ``s(tau)``.
    nominal : ndarray or None
        The nominal input ``nu(t, x)`` the filter started from.
    """

    status: str
    active: bool
    fallback: bool
    reason: str | None
    solver: str | None
    solve_time: float
    slack: float
    residual: float
    iterations: int | None
    V: float
    d: float
    tau: float
    tau_dot: float
    z_e: np.ndarray
    nominal: np.ndarray | None

    @property
    def in_tube(self) -> bool:
        """``V <= d``: the state is in the safe sublevel set (Def. 2)."""
        return self.V <= self.d


@dataclass(frozen=True)
class QuadraticProgram:
    """The QP the filter built, in physical units (Remark 5)::

        minimize 1/2 y'Py + q'y  s.t.  G y <= h,  lb <= y <= ub

    ``y = u`` (or ``[u, slack]`` with a slack).  The CLF row is normalized to
    ``|L_g V| = 1``.  Hand it to any solver, e.g.
    ``qpsolvers.solve_qp(qp.P, qp.q, qp.G, qp.h, lb=qp.lb, ub=qp.ub, solver=...)``.
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray
    h: np.ndarray
    lb: np.ndarray | None
    ub: np.ndarray | None


def step_info(out, solver, V, d, tau, tau_dot, ze, nu) -> StepInfo:
    """A :class:`StepInfo` from the filter's hot-path tuple ``out`` and the governor's values.

    ``out = (u, status, active, fallback, reason, solve_time, slack, residual, iterations)``.
    """
    return StepInfo(
        out[1], out[2], out[3], out[4], solver, out[5], out[6], out[7], out[8], V, d, tau, tau_dot, ze, nu
    )
