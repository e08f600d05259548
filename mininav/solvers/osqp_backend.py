"""``"osqp"``: a native, persistent OSQP workspace (set up once, ``update()`` per step)."""

from __future__ import annotations

import sys

import numpy as np
import osqp
import scipy.sparse as sp

from .base import Backend, BackendResult

__all__ = ["OSQPBackend", "DEFAULT_OSQP_SETTINGS"]

#: Tight enough to meet the filter's post-solve check (the defaults violate the
#: CLF row by up to 3e-3), polished so that an active row holds exactly.
DEFAULT_OSQP_SETTINGS = dict(
    eps_abs=1e-9,
    eps_rel=1e-9,
    polishing=True,
    polish_refine_iter=3,
    warm_starting=True,
    max_iter=4000,
    verbose=False,
)


class _Sink:
    """Swallows osqp 1.1's "Polishing not needed" line (printed even with verbose=False)."""

    def write(self, s):
        return len(s)

    def flush(self):
        pass


_SINK = _Sink()


class OSQPBackend(Backend):
    """Native OSQP with a persistent workspace.

    The constraint matrix is ``[G; I]`` (``I`` only with bounds) stored with a
    fixed dense sparsity pattern, so that every step is an ``update(q, Ax,
    l, u)`` followed by ``solve()``.
    """

    name = "osqp"

    def __init__(self, P, n_rows, lb=None, ub=None, **options):
        super().__init__(P, n_rows, lb, ub, **options)
        k, r = self.k, self.n_rows
        settings = dict(DEFAULT_OSQP_SETTINGS)
        settings.update(options)
        self.settings = settings
        rows = r + (k if self.has_bounds else 0)
        # Column-major dense pattern of G, then the identity for the bounds.
        indices, indptr, data = [], [0], []
        for j in range(k):
            indices.extend(range(r))
            data.extend([1.0] * r)
            if self.has_bounds:
                indices.append(r + j)
                data.append(1.0)
            indptr.append(len(indices))
        self._A = sp.csc_matrix((np.array(data), np.array(indices), np.array(indptr)), shape=(rows, k))
        self._gmask = np.array([i < r for i in indices])
        self._Ax = np.array(data)
        lo = np.full(rows, -np.inf)
        hi = np.zeros(rows)
        if self.has_bounds:
            lo[r:] = -np.inf if self.lb is None else self.lb
            hi[r:] = np.inf if self.ub is None else self.ub
        self._l, self._u = lo, hi
        self._P = sp.triu(sp.csc_matrix(self.P), format="csc")
        self._solver = osqp.OSQP()
        self._solver.setup(self._P, np.zeros(k), self._A, lo, hi, **settings)
        self._last = None

    def solve(self, q, G, h, lb=None, ub=None):
        self._Ax[self._gmask] = G.T.reshape(-1)
        r = self.n_rows
        self._u[:r] = h
        s = self._solver
        if lb is not None:
            self._l[r:] = lb
            self._u[r:] = ub
            s.update(q=q, Ax=self._Ax, l=self._l, u=self._u)
        else:
            s.update(q=q, Ax=self._Ax, u=self._u)
        out = sys.stdout
        sys.stdout = _SINK
        try:
            res = s.solve()
        finally:
            sys.stdout = out
        status = str(res.info.status).lower()
        ok = res.info.status_val == 1
        x = res.x if res.x is not None and res.x.shape == (self.k,) else None
        return BackendResult(None if x is None else np.array(x), status, ok, int(res.info.iter))

    def raw_call(self):
        s = self._solver

        def call():
            out = sys.stdout
            sys.stdout = _SINK
            try:
                return s.solve()
            finally:
                sys.stdout = out

        return call
