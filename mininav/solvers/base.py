"""The interface every QP backend implements.

A backend solves, many times over, QPs of one fixed structure::

    minimize    1/2 y' P y + q' y
    subject to  G y <= h,   lb <= y <= ub

``P`` (diagonal, positive), the number of rows of ``G`` and which variables
are bounded are fixed when the backend is made; ``q``, ``G``, ``h`` and the
bound values change at every call.
That lets native backends set up a workspace once and ``update()`` it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import SolverOptionError

__all__ = ["Backend", "BackendResult", "option_error"]


class BackendResult(NamedTuple):
    """What a backend returns (immutable; a named tuple, so cheap to make at every step).

    Attributes
    ----------
    x : ndarray, list of float, or None
        The solution ``y`` (None when the solver gave none).  A list is
        accepted as it is (Clarabel returns one), to save two conversions.
    status : str
        The solver's own status, lower case (``"solved"`` on success).
    ok : bool
        True when the solver reports an optimal solution.
    iterations : int or None
        Iterations, when the solver reports them.
    """

    x: np.ndarray | None
    status: str
    ok: bool
    iterations: int | None = None


class Backend:
    """Base class of the QP backends.

    Parameters
    ----------
    P : ndarray (k, k)
        The (diagonal, positive) cost matrix.
    n_rows : int
        Rows of ``G``.
    lb, ub : ndarray (k,) or None
        Box bounds (``-inf``/``inf`` entries allowed); None for no bounds.
    options : dict
        Backend settings passed through to the solver.
    """

    name = "base"
    supports_bounds = True

    def __init__(self, P, n_rows, lb=None, ub=None, **options) -> None:
        self.P = np.asarray(P, dtype=float)
        self.k = self.P.shape[0]
        self.n_rows = int(n_rows)
        self.lb = None if lb is None else np.asarray(lb, dtype=float)
        self.ub = None if ub is None else np.asarray(ub, dtype=float)
        self.options = options

    @property
    def has_bounds(self) -> bool:
        return self.lb is not None or self.ub is not None

    def solve(self, q: np.ndarray, G: np.ndarray, h: np.ndarray, lb=None, ub=None) -> BackendResult:
        """Solve one QP of the fixed structure (``G`` has shape ``(n_rows, k)``).

        ``lb``/``ub`` are given (possibly rescaled) exactly when the structure
        has bounds; infinite entries mean no bound.
        """
        raise NotImplementedError

    def raw_call(self):  # pragma: no cover - used by the benchmark
        """A zero-argument callable timing the bare solver on the last problem, for ``mininav bench``."""
        return None


def option_error(solver: str, options: dict, attempt, exc: BaseException) -> Exception:
    """The error to raise when a backend rejected its ``solver_options``: a :class:`SolverOptionError`.

    ``attempt(opts)`` sets the solver up with the user's options ``opts`` alone
    (over the backend's defaults) and raises if the solver rejects them; it is
    tried with each option on its own, so that the message names the culprit.
    Without user options the original exception is returned unchanged (a bug,
    not bad input).
    """
    if not options:
        return exc if isinstance(exc, Exception) else RuntimeError(str(exc))
    bad = []
    for key, value in options.items():
        try:
            attempt({key: value})
        except Exception:
            bad.append(key)
    named = bad or list(options)
    text = ", ".join(f"{k}={options[k]!r}" for k in named)
    detail = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return SolverOptionError(
        f"solver_options: {solver} rejected {text} ({type(exc).__name__}{': ' + detail if detail else ''}); "
        f"solver_options takes {solver}'s own settings with values of their documented types"
    )
