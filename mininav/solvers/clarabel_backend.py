"""``"clarabel"``: native Clarabel, set up once and updated in place (``update(q, A, b)``)."""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from .base import Backend, BackendResult, option_error

__all__ = ["ClarabelBackend", "DEFAULT_CLARABEL_SETTINGS"]

#: Tight enough for the filter's post-solve check (relative 1e-6 on the CLF row)
#: and for agreement with the closed form to 1e-6 relative.  ``presolve_enable``
#: must stay off: Clarabel refuses in-place data updates when it is on.
DEFAULT_CLARABEL_SETTINGS = dict(
    verbose=False,
    presolve_enable=False,
    input_sparse_dropzeros=False,
    # The duality gap bounds the *squared* error of the solution: a gap of 1e-10
    # left errors of 3e-6 (relative) near the extended unicycle's goal; 1e-12
    # costs about two more iterations.
    tol_gap_abs=1e-12,
    tol_gap_rel=1e-12,
    tol_feas=1e-12,
    tol_ktratio=1e-8,
    max_iter=100,
    # With a slack and bounds, near V = 0 the CLF row lies far from the solution (normalized h ~ 120
    # against a box of 1): its KKT system is then so ill-conditioned that the default refinement
    # (abstol 1e-12) stalls, and Clarabel stops with InsufficientProgress.  Measured on the paper's
    # double integrator (naive nominal, slack=10, bounds=+-0.3, 30 s): 7202 of 17144 solves failed,
    # and the run took 10.5 s instead of 2.5; with 1e-14 none of them fails, the answers are unchanged
    # (1e-13 sufficed), and the cost per solve is unchanged on the other streams (18-45 us).
    iterative_refinement_abstol=1e-14,
)

# Clarabel's statuses by name; a status a release does not have (CallbackTerminated came after 0.10)
# cannot be returned by it, so the table holds those this release defines.
_STATUS_NAMES = {
    "Solved": "solved",
    "AlmostSolved": "almost_solved",
    "PrimalInfeasible": "primal_infeasible",
    "DualInfeasible": "dual_infeasible",
    "AlmostPrimalInfeasible": "almost_primal_infeasible",
    "AlmostDualInfeasible": "almost_dual_infeasible",
    "MaxIterations": "max_iterations",
    "MaxTime": "max_time",
    "NumericalError": "numerical_error",
    "InsufficientProgress": "insufficient_progress",
    "CallbackTerminated": "callback_terminated",
    "Unsolved": "unsolved",
}
_STATUS = {
    getattr(clarabel.SolverStatus, name): text
    for name, text in _STATUS_NAMES.items()
    if hasattr(clarabel.SolverStatus, name)
}
_SOLVED = clarabel.SolverStatus.Solved

# Clarabel 0.10 has in-place updates but no input_sparse_dropzeros setting (0.11 added it, to keep
# explicit zeros, which 0.10 never drops): our default is left out there, a user's is still refused.
_ABSENT_DEFAULTS = {k for k in ("input_sparse_dropzeros",) if not hasattr(clarabel.DefaultSettings(), k)}
_DEFAULTS = {k: v for k, v in DEFAULT_CLARABEL_SETTINGS.items() if k not in _ABSENT_DEFAULTS}


def _settings(opts: dict):
    """Clarabel's ``DefaultSettings`` with ``opts`` set (TypeError/ValueError when it refuses one)."""
    settings = clarabel.DefaultSettings()
    for key, value in opts.items():
        if not hasattr(settings, key):
            raise TypeError(f"Clarabel has no setting {key!r}")
        setattr(settings, key, value)
    if settings.presolve_enable:
        raise ValueError("presolve_enable=True forbids Clarabel's in-place updates, which every step uses")
    return settings


class ClarabelBackend(Backend):
    """Native Clarabel with a persistent solver.

    The conic form is ``A y + s = b, s >= 0`` (one ``NonnegativeConeT``
    block).  ``A`` stacks the rows of ``G`` (stored densely, with explicit
    entries, so that the sparsity never changes), then ``e_j'`` for every
    finite upper bound and ``-e_j'`` for every finite lower bound.  Infinite
    bounds get no row: Clarabel without presolve does not accept ``inf`` in
    ``b``.  Which bounds are finite is fixed when the backend is made, as the
    :class:`Backend` contract says; each call is then ``update(q=, A=, b=)``
    followed by ``solve()``.

    Options are Clarabel settings (``DefaultSettings`` attributes), over
    :data:`DEFAULT_CLARABEL_SETTINGS`; ``time_limit`` is in [s].
    """

    name = "clarabel"

    def __init__(self, P, n_rows, lb=None, ub=None, **options):
        super().__init__(P, n_rows, lb, ub, **options)
        k, r = self.k, self.n_rows
        self._iub = np.array([] if self.ub is None else np.flatnonzero(np.isfinite(self.ub)), dtype=int)
        self._ilb = np.array([] if self.lb is None else np.flatnonzero(np.isfinite(self.lb)), dtype=int)
        nb_u, nb_l = len(self._iub), len(self._ilb)
        rows = r + nb_u + nb_l
        # Column-major: column j holds the r entries of G[:, j], then its bound rows.
        indices, indptr, data = [], [0], []
        ub_row = {j: r + i for i, j in enumerate(self._iub)}
        lb_row = {j: r + nb_u + i for i, j in enumerate(self._ilb)}
        for j in range(k):
            indices.extend(range(r))
            data.extend([1.0] * r)
            for row, sign in ((ub_row.get(j), 1.0), (lb_row.get(j), -1.0)):
                if row is not None:
                    indices.append(row)
                    data.append(sign)
            indptr.append(len(indices))
        A = sp.csc_matrix((np.array(data), np.array(indices), np.array(indptr)), shape=(rows, k))
        self._Ax = np.array(data)
        self._gpos = np.flatnonzero(np.array(indices) < r)  # data slots of G, column-major
        self._b = np.zeros(rows)
        if nb_u:
            self._b[r : r + nb_u] = self.ub[self._iub]
        if nb_l:
            self._b[r + nb_u :] = -self.lb[self._ilb]
        opts = {**_DEFAULTS, **options}
        if opts.get("time_limit") is None:
            opts.pop("time_limit", None)
        try:
            settings = _settings(opts)
        except (TypeError, ValueError, OverflowError) as exc:
            user = {k: v for k, v in options.items() if not (k == "time_limit" and v is None)}
            raise option_error("Clarabel", user, lambda o: _settings({**_DEFAULTS, **o}), exc) from None
        self.settings = opts
        Pu = sp.triu(sp.csc_matrix(self.P), format="csc")
        self._solver = clarabel.DefaultSolver(
            Pu, np.zeros(k), A, self._b.copy(), [clarabel.NonnegativeConeT(rows)], settings
        )
        self._r, self._nbu = r, nb_u
        self._last_q = np.zeros(k)
        self._plain = r == 1 and rows == 1
        self._G = None

    def solve(self, q, G, h, lb=None, ub=None):
        self._last_q = q
        s = self._solver
        if self._plain:  # one row, no bounds: A's data is G[0] and b is h
            if G is not self._G:  # the filter passes the same buffers every step: keep the view
                self._G, self._Ax = G, G[0]
            self._b = h
            s.update(q=q, A=self._Ax, b=h)
        else:
            r, nbu = self._r, self._nbu
            self._Ax[self._gpos] = G.T.reshape(-1)
            b = self._b
            b[:r] = h
            if lb is not None:
                if nbu:
                    b[r : r + nbu] = ub[self._iub]
                if len(self._ilb):
                    b[r + nbu :] = -lb[self._ilb]
            s.update(q=q, A=self._Ax, b=b)
        sol = s.solve()
        st = sol.status
        if st == _SOLVED:
            return BackendResult(sol.x, "solved", True, sol.iterations)
        return BackendResult(sol.x, _STATUS.get(st) or str(st).lower(), False, sol.iterations)

    def raw_call(self):
        """``update(q, A, b)`` with the last data, then ``solve()``: a native Clarabel loop's step."""
        s, Ax, b = self._solver, np.array(self._Ax), np.array(self._b)
        q = self._last_q.copy()

        def call():
            s.update(q=q, A=Ax, b=b)
            return s.solve()

        return call
