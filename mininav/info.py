"""Named results: one filter call (:class:`FilterOutcome`), one control step (:class:`ControlOutcome`,
:class:`StepInfo`), the QP the filter built (:class:`QuadraticProgram`), and the fallback reason codes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["BatchStepInfo", "StepInfo", "QuadraticProgram", "FilterOutcome", "ControlOutcome", "REASONS"]

_NAN = float("nan")

#: The stable codes of a fallback (the explicit law took over), with what each means.  A
#: :class:`StepInfo` carries the code in ``code`` and the detail (numbers included) in ``reason``.
REASONS: dict[str, str] = {
    "nominal_raised": "the nominal controller raised an exception",
    "nominal_nonfinite": "the nominal controller returned a non-finite or overflowing input "
    "(|nu| > 1e15 max(1, |u_ze(x)|))",
    "alpha3_raised": "the decay alpha3 raised an exception",
    "row_nonfinite": "the CLF row (L_f V, L_g V or alpha3) is not finite",
    "row_infeasible": "L_g V = 0 and no input meets the decay",
    "solver_raised": "the QP backend raised an exception",
    "time_limit": "the QP backend exceeded the time limit",
    "bad_result": "the QP backend returned something other than a BackendResult",
    "no_solution": "the QP backend returned no solution",
    "misshapen": "the QP backend's solution has the wrong size",
    "solution_nonfinite": "the QP backend's solution is not finite, or larger than 1e15 max(1, |u_ze(x)|)",
    "solver_status": "the QP backend reported a failed status",
    "row_violated": "the QP backend's solution violates the CLF row",
    "bounds_violated": "the QP backend's solution violates the input bounds",
    "negative_slack": "the QP backend's slack is negative",
    "hold_check_failed": "the filtered input failed the check of the held interval (sampled design, dt=)",
}


class FilterOutcome(NamedTuple):
    """The outcome of one filter call (:meth:`MinimallyInvasiveFilter.filter_prepared`).

    Attributes
    ----------
    u : ndarray (m,)
        The input to apply.
    status : str
        ``"unchanged"``, ``"modified"``, ``"vacuous"`` or ``"fallback"`` (see :class:`StepInfo`).
    active : bool
        The CLF row is active at ``u``.
    fallback : bool
        The explicit law replaced the QP's answer.
    reason : str or None
        The fallback's detail, with numbers.
    code : str or None
        The fallback's stable code, a key of :data:`REASONS`.
    solve_time : float
        Wall time of the backend call [s].
    slack : float
        The slack used on the CLF row.
    residual : float
        ``a'u - b`` of the normalized row (<= 0 when it holds).
    iterations : int or None
        Solver iterations, when reported.
    """

    u: np.ndarray
    status: str
    active: bool
    fallback: bool
    reason: str | None
    code: str | None
    solve_time: float
    slack: float
    residual: float
    iterations: int | None


class ControlOutcome(NamedTuple):
    """The numbers of one control step (:meth:`PathFollowingController.control`).

    Attributes
    ----------
    u : ndarray (m,)
        The input to apply.
    tau_dot : float
        The governor's rate (eq. 19).
    V, d : float
        The certificate ``V_ze(x)`` and the safe level ``d(x, z_e)``.
    z_e : ndarray (p,)
        The reference point ``s(tau)``.
    nominal : ndarray or None
        The nominal input the filter started from (None for the explicit law).
    filter : FilterOutcome or None
        The filter's outcome (None without a QP).
    """

    u: np.ndarray
    tau_dot: float
    V: float
    d: float
    z_e: np.ndarray
    nominal: np.ndarray | None
    filter: FilterOutcome | None

    @property
    def fallback(self) -> bool:
        """True when the explicit law replaced the QP's answer."""
        return self.filter is not None and self.filter.fallback


@dataclass(slots=True)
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
        Why the fallback ran, in detail (solver exception, non-finite answer,
        status, violated row, time limit), else None.
    code : str or None
        The fallback's stable code, a key of :data:`mininav.info.REASONS`, else None.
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
    code: str | None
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
    def in_tube(self) -> bool | None:
        """``V <= d``: the state is in the safe sublevel set (Def. 2); None when ``d`` is unknown
        (``nan``: the filter used alone knows no obstacles)."""
        d = self.d
        if d != d:
            return None
        return self.V <= d

    @classmethod
    def from_outcome(
        cls,
        out: FilterOutcome,
        solver: str | None,
        V: float,
        d: float,
        tau: float,
        tau_dot: float,
        z_e,
        nominal,
    ) -> StepInfo:
        """The diagnostics of a step whose filter call returned ``out``."""
        # Positional: a slots dataclass built with 16 keywords costs 1.5 us, positionally 0.45 us.
        _, status, active, fallback, reason, code, solve_time, slack, residual, iterations = out
        return cls(
            status, active, fallback, reason, code, solver, solve_time, slack, residual, iterations,
            V, d, tau, tau_dot, z_e, nominal,
        )  # fmt: skip

    @classmethod
    def explicit(cls, V: float, d: float, tau: float, tau_dot: float, z_e) -> StepInfo:
        """The diagnostics of a step of the explicit law (no QP)."""
        return cls(
            "explicit", False, False, None, None, None, 0.0, 0.0, _NAN, None,
            V, d, tau, tau_dot, z_e, None,
        )  # fmt: skip


@dataclass(frozen=True)
class BatchStepInfo:
    """Diagnostics of :meth:`~mininav.PathFollowingController.step_batch`: the fields of
    :class:`~mininav.StepInfo` as arrays, one row per robot.

    Attributes
    ----------
    status : ndarray (N,) of str
        ``"explicit"``, ``"unchanged"``, ``"modified"``, ``"vacuous"`` or ``"fallback"``.
    active, fallback : ndarray (N,) of bool
    code, reason : ndarray (N,) of object
        The fallback's stable code (:data:`mininav.info.REASONS`) and detail; None where none ran.
    solve_time, slack, residual : ndarray (N,)
        As in :class:`~mininav.StepInfo` (``solve_time`` is ``nan`` on the vectorized filter).
    V, d, tau, tau_dot : ndarray (N,)
    z_e : ndarray (N, p)
    nominal : ndarray (N, m) or None
        The nominal inputs the filter started from (None for the explicit law).
    vectorized : bool
        True when every stage ran as array expressions; False when a stage looped the per-state path.
    """

    status: np.ndarray
    active: np.ndarray
    fallback: np.ndarray
    code: np.ndarray
    reason: np.ndarray
    solve_time: np.ndarray
    slack: np.ndarray
    residual: np.ndarray
    V: np.ndarray
    d: np.ndarray
    tau: np.ndarray
    tau_dot: np.ndarray
    z_e: np.ndarray
    nominal: np.ndarray | None
    vectorized: bool

    def __len__(self) -> int:
        return int(self.status.shape[0])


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
