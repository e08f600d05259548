"""``"qpsolvers:<name>"``: any QP solver that qpsolvers has installed.

Each call is one ``qpsolvers.solve_qp(P, q, G, h, lb=, ub=, solver=name)``:
no persistent workspace, so it costs ~150-450 us more than the native
backends (measured here), but it reaches every solver qpsolvers knows.
"""

from __future__ import annotations

import warnings

import numpy as np
import qpsolvers
import scipy.sparse as sp

from .base import Backend, BackendResult, option_error
from .quiet import muted

__all__ = ["QpSolversBackend", "qpsolvers_names", "QPSOLVERS_OPTIONS"]

#: Per-solver settings tight enough for the filter's post-solve check
#: (relative 1e-6 on the CLF row); the users' ``solver_options`` override them.
#: ProxSuite can report success at a wrong point unless ``check_duality_gap``, with
#: duality-gap tolerances of its own: its defaults left errors of 1e-6 relative on a unit problem.
#: HiGHS prints a banner from C (past ``sys.stdout``) unless ``output_flag`` is off.
QPSOLVERS_OPTIONS: dict[str, dict] = {
    "osqp": dict(eps_abs=1e-9, eps_rel=1e-9, polishing=True, polish_refine_iter=3, max_iter=10000),
    "clarabel": dict(tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12),
    "daqp": dict(primal_tol=1e-10),
    "proxqp": dict(
        eps_abs=1e-10, eps_rel=0.0, check_duality_gap=True, eps_duality_gap_abs=1e-10, eps_duality_gap_rel=0.0
    ),
    "piqp": dict(eps_abs=1e-10, eps_rel=1e-10),
    "scs": dict(eps_abs=1e-10, eps_rel=1e-10),
    "qpalm": dict(eps_abs=1e-10, eps_rel=1e-10),
    "cvxopt": dict(abstol=1e-12, reltol=1e-12, feastol=1e-12),
    "ecos": dict(abstol=1e-12, reltol=1e-12, feastol=1e-12),
    "highs": dict(primal_feasibility_tolerance=1e-10, dual_feasibility_tolerance=1e-10, output_flag=False),
}

# osqp 1.1 warns (PendingDeprecationWarning) on every solve() without an explicit raise_error; qpsolvers
# hands raise_error to solve() from 4.13 on, and to setup() before, where osqp refuses it.
if tuple(int(p) for p in qpsolvers.__version__.split(".")[:2]) >= (4, 13):
    QPSOLVERS_OPTIONS["osqp"]["raise_error"] = False

#: The solvers whose time limit qpsolvers passes through under this keyword.
_TIME_LIMIT_KEY = {
    "osqp": "time_limit",
    "clarabel": "time_limit",
    "daqp": "time_limit",
    "highs": "time_limit",
}


# osqp (through qpsolvers) prints "Polishing not needed" to sys.stdout (osqp/osqp#785): each solve
# runs muted(), which installs the one guard on first use (quiet.py), not at import.


def qpsolvers_names() -> list[str]:
    """The solvers qpsolvers has installed here (``qpsolvers.available_solvers``)."""
    return list(qpsolvers.available_solvers)


class QpSolversBackend(Backend):
    """One ``qpsolvers.solve_qp`` per call.

    Box bounds go to ``lb``/``ub`` when they are all finite.  With some
    infinite entries (a slack has no upper bound) the finite ones become rows
    of ``G`` instead, because qpsolvers' solvers differ on what they make of an
    infinite bound.  Sparse solvers get ``P`` and ``G`` as CSC matrices, dense
    ones as arrays.  A ``None`` answer (qpsolvers found no solution) is
    reported as ``status="no_solution"``.

    Parameters
    ----------
    solver : str
        A name in :func:`qpsolvers_names`.
    options
        Solver settings over :data:`QPSOLVERS_OPTIONS`; ``time_limit`` [s] is
        passed to the solvers that take one.
    """

    name = "qpsolvers"

    def __init__(self, P, n_rows, lb=None, ub=None, *, solver: str, **options):
        super().__init__(P, n_rows, lb, ub, **options)
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        opts = dict(QPSOLVERS_OPTIONS.get(solver, {}))
        options = dict(options)
        limit = options.pop("time_limit", None)
        if limit is not None and solver in _TIME_LIMIT_KEY:
            opts[_TIME_LIMIT_KEY[solver]] = limit
        opts.update(options)
        self.settings = opts
        self._sparse = solver in qpsolvers.sparse_solvers
        self._Pm = sp.csc_matrix(self.P) if self._sparse else self.P.copy()
        k = self.k
        lo = np.full(k, -np.inf) if self.lb is None else self.lb
        hi = np.full(k, np.inf) if self.ub is None else self.ub
        self._box = self.has_bounds and bool(np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)))
        self._iub = (
            np.flatnonzero(np.isfinite(hi)) if self.has_bounds and not self._box else np.array([], int)
        )
        self._ilb = (
            np.flatnonzero(np.isfinite(lo)) if self.has_bounds and not self._box else np.array([], int)
        )
        rows = len(self._iub) + len(self._ilb)
        self._E = np.zeros((rows, k))
        self._E[np.arange(len(self._iub)), self._iub] = 1.0
        self._E[len(self._iub) + np.arange(len(self._ilb)), self._ilb] = -1.0
        self._last = None
        if self._sparse:
            # One CSC matrix with a fixed pattern (every entry of G, the nonzeros of the bound
            # rows), refilled in place: building a new one from a dense array cost ~40 us a call.
            pattern = np.vstack([np.ones((self.n_rows, k)), self._E])
            self._Gs = sp.csc_matrix(pattern)
            cols = np.repeat(np.arange(k), np.diff(self._Gs.indptr))
            self._gidx = (self._Gs.indices.copy(), cols)
        user = {key: v for key, v in options.items() if key != "time_limit"}
        if user:  # qpsolvers passes them to the solver at the first solve: try them here, by name
            defaults = dict(opts)
            for key in user:
                defaults.pop(key, None)
                if key in QPSOLVERS_OPTIONS.get(solver, {}):
                    defaults[key] = QPSOLVERS_OPTIONS[solver][key]
            try:
                self._trial(opts)
            except Exception as exc:
                raise option_error(
                    f"qpsolvers:{solver}", user, lambda o: self._trial({**defaults, **o}), exc
                ) from None

    def _trial(self, settings: dict) -> None:
        """One solve of a trivial QP of this structure with ``settings``: raises if the solver refuses."""
        k, r = self.k, self.n_rows
        lb = np.full(k, -np.inf) if self.lb is None else self.lb
        ub = np.full(k, np.inf) if self.ub is None else self.ub
        P, q, G, h, lbs, ubs = self._problem(np.zeros(k), np.zeros((r, k)), np.ones(r), lb, ub)
        with muted(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            qpsolvers.solve_qp(P, q, G, h, lb=lbs, ub=ubs, solver=self.solver, **settings)

    def _problem(self, q, G, h, lb, ub):
        """``(P, q, G, h, lb, ub)`` as handed to ``solve_qp``."""
        if self._box:
            Gs, hs, lbs, ubs = G, h, lb, ub
        elif len(self._E):
            Gs = np.vstack([G, self._E])
            hs = np.concatenate([h, ub[self._iub], -lb[self._ilb]])
            lbs = ubs = None
        else:
            Gs, hs, lbs, ubs = G, h, None, None
        if self._sparse:
            self._Gs.data[:] = Gs[self._gidx]
            Gs = self._Gs
        return self._Pm, np.array(q, dtype=float), Gs, np.array(hs, dtype=float), lbs, ubs

    def solve(self, q, G, h, lb=None, ub=None):
        args = self._problem(q, G, h, lb, ub)
        self._last = args
        x = self._call(args)
        if x is None:
            return BackendResult(None, "no_solution", False, None)
        return BackendResult(np.asarray(x, dtype=float), "solved", True, None)

    def _call(self, args):
        P, q, G, h, lb, ub = args
        with muted(), warnings.catch_warnings():  # muted: osqp 1.1 prints "Polishing not needed"
            warnings.simplefilter("ignore")  # status warnings: a None answer reports them
            return qpsolvers.solve_qp(P, q, G, h, lb=lb, ub=ub, solver=self.solver, **self.settings)

    def raw_call(self):
        """``qpsolvers.solve_qp`` on the last problem."""
        P, q, G, h, lb, ub = self._last
        args = (P, q, G.copy(), h, lb, ub)

        def call():
            return self._call(args)

        return call
