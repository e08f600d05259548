"""The exact projection onto one half-space: the lower bound of every backend."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidArgumentError
from .base import Backend, BackendResult

__all__ = ["ClosedFormBackend", "project_halfspace"]


def project_halfspace(y0: np.ndarray, a: np.ndarray, b: float, w: np.ndarray | None = None) -> np.ndarray:
    """``argmin (y - y0)' W (y - y0) s.t. a'y <= b`` for a diagonal ``W = diag(w)`` (Remark 5).

    ``y = y0 - max(0, a'y0 - b) / (a' W^-1 a) W^-1 a``.
    """
    viol = float(a @ y0) - b
    if viol <= 0.0:
        return y0.copy()
    wa = a if w is None else a / w
    return y0 - (viol / float(a @ wa)) * wa


class ClosedFormBackend(Backend):
    """``"closed-form"``: the exact solution of the one-row QP without bounds.

    Valid for one constraint row and a diagonal cost; asked for with bounds
    it raises :class:`InvalidArgumentError`.
    """

    name = "closed-form"
    supports_bounds = False

    def __init__(self, P, n_rows, lb=None, ub=None, **options):
        super().__init__(P, n_rows, lb, ub, **options)
        if self.has_bounds:
            raise InvalidArgumentError(
                "solver='closed-form' is the exact projection onto the CLF row alone and accepts no "
                "bounds (nor a slack, whose delta >= 0 is a bound); with bounds or slack use "
                "'osqp', 'clarabel', 'daqp' or 'qpsolvers:<name>'"
            )
        if self.n_rows != 1:
            raise InvalidArgumentError(f"solver='closed-form' handles one constraint row, got {n_rows}")
        self._w = np.diag(self.P).copy()
        self._unit = bool(np.all(self._w == 1.0))

    def solve(self, q, G, h, lb=None, ub=None):
        a = G[0]
        y0 = -q if self._unit else -q / self._w
        y = project_halfspace(y0, a, float(h[0]), None if self._unit else self._w)
        return BackendResult(y, "solved", True, 0)
