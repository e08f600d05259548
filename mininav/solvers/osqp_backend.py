"""``"osqp"``: a native, persistent OSQP workspace (set up once, updated and solved per step)."""

from __future__ import annotations

import re
from functools import partial

import numpy as np
import osqp
import scipy.sparse as sp

from .base import Backend, BackendResult, option_error
from .quiet import call_muted

__all__ = ["OSQPBackend", "DEFAULT_OSQP_SETTINGS"]

#: Settings for the filter's QP, which arrives normalized (``|a| = 1``) and
#: scaled to unit size, so that one set fits every state.  Measured here on
#: 859 active QPs of both shipped systems (random, near-goal and closed-loop
#: states):
#:
#: * OSQP's defaults violate the CLF row by up to 3e-3; without polishing,
#:   ``eps = 1e-9`` still leaves relative errors up to 3e-7 against the closed
#:   form.  Polishing (``polish_refine_iter=3``; with 1 it was reported failed on
#:   15% of the solves) recovers the exact active-set solution, 1e-13 from the
#:   closed form, at ~2 us of C time.
#: * ``eps = 1e-9`` keeps the ADMM answer itself within the post-solve check
#:   should polishing ever fail; looser eps saved at most 2 us of C time
#:   (25 instead of 50 iterations) out of a ~17 us filter call.
#: * ``rho = 1`` suits the unit-scaled problem: at most 50 iterations, against
#:   150 with the default 0.1; ``adaptive_rho`` stays on (off: 125 iterations).
#: * ``warm_starting``: successive control steps are close.
DEFAULT_OSQP_SETTINGS = dict(
    eps_abs=1e-9,
    eps_rel=1e-9,
    rho=1.0,
    polishing=True,
    polish_refine_iter=3,
    warm_starting=True,
    max_iter=4000,
    verbose=False,
)

_OK = 1  # OSQP_SOLVED
# solve(raise_error=False) is explicit: osqp 1.1 warns (PendingDeprecationWarning) on every call
# without it, which also costs ~1 us.

# osqp 1.1 prints "Polishing not needed" to sys.stdout even with verbose=False (osqp/osqp#785): every
# solve runs through call_muted(), which drops this thread's writes through the one guard it installs
# on the first solve (quiet.py); importing this module changes nothing.

#: OSQP_INFTY: OSQP's public update() clips l and u to it; the lean calls do the same.
_INFTY = float(osqp.constant("OSQP_INFTY"))
_new = tuple.__new__

#: The osqp releases whose compiled workspace the lean calls were checked against, as
#: ``[low, high)``: 1.1.0, 1.1.1, 1.1.2 and 1.1.3 (each one's ``interface.py`` calls
#: ``update_data_vec(q=, l=, u=)``, ``update_data_mat(P_x=, P_i=, A_x=, A_i=)`` and ``solve()``, and
#: the answers equal the public API's bit for bit, ``tests/test_osqp_lean.py``).  Another release
#: goes through osqp's public ``update()`` and ``solve()``: same answers, ~13 us more per step.
LEAN_OSQP_VERSIONS = ((1, 1, 0), (1, 1, 4))


def _lean_tested(version: str) -> bool:
    """Whether osqp ``version`` (a version string) is in :data:`LEAN_OSQP_VERSIONS`."""
    m = re.match(r"(\d+)\.(\d+)\.(\d+)", version)
    if m is None:
        return False
    low, high = LEAN_OSQP_VERSIONS
    return low <= tuple(int(g) for g in m.groups()) < high


#: The installed osqp is one the lean calls were tested on (read once, at import).
_LEAN_OK = _lean_tested(getattr(osqp, "__version__", ""))


class _LeanCalls:
    """The compiled workspace's own calls, under OSQP's public ``update()`` and ``solve()``.

    osqp's Python ``update()`` clips ``l, u`` to ``OSQP_INFTY`` (looking the
    constant up on every call) and then calls the workspace's
    ``update_data_vec`` and ``update_data_mat``; its ``solve()`` calls the
    workspace's ``solve`` and then copies the 19 fields of ``info`` into a fresh
    namespace.  Measured here, those wrappers took ~13 of the ~28 us of an
    update-and-solve of the filter's 2-variable QP.  The backend makes the
    same compiled calls with the same clipped data (so the answers are the
    same, bit for bit) and reads ``info`` and ``solution`` once.  It skips what
    it does not use: the cache of OSQP's adjoint derivatives and the
    deprecation bookkeeping.  The calls pass keywords, the names osqp's own
    ``update()`` passes, so that a reordering of the compiled parameters cannot
    swap ``l`` and ``u``.  :meth:`of` returns None outside the tested releases
    (:data:`LEAN_OSQP_VERSIONS`) or where the workspace does not expose these
    calls: the backend then goes through the public API.
    """

    __slots__ = ("update_vec", "update_mat", "solve", "workspace")

    def __init__(self, workspace) -> None:
        self.workspace = workspace
        self.update_vec = workspace.update_data_vec
        self.update_mat = workspace.update_data_mat
        self.solve = workspace.solve

    @classmethod
    def of(cls, solver) -> _LeanCalls | None:
        if not _LEAN_OK:
            return None
        workspace = getattr(solver, "_solver", None)
        needed = ("update_data_vec", "update_data_mat", "solve", "info", "solution")
        if workspace is None or not all(hasattr(type(workspace), k) for k in needed):
            return None
        return cls(workspace)


class OSQPBackend(Backend):
    """Native OSQP with a persistent workspace.

    The constraint matrix is ``[G; I]`` (``I`` only with bounds) stored with a
    fixed dense sparsity pattern, so that every step is an update of ``q``,
    ``Ax`` and ``l, u`` followed by a solve: the compiled workspace's own
    calls in the osqp releases they were tested on (``_LeanCalls``), else OSQP's public
    ``update()`` and ``solve()``, with the same answers.  Options are OSQP
    settings over :data:`DEFAULT_OSQP_SETTINGS`; ``time_limit`` is in [s].
    """

    name = "osqp"

    def __init__(self, P, n_rows, lb=None, ub=None, **options):
        super().__init__(P, n_rows, lb, ub, **options)
        k, r = self.k, self.n_rows
        settings = dict(DEFAULT_OSQP_SETTINGS)
        settings.update(options)
        if settings.get("time_limit") is None:
            settings.pop("time_limit", None)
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
        self._gpos = np.flatnonzero(np.array(indices) < r)  # data slots of G, column-major
        self._Ax = np.array(data)
        # One row, no bounds: the data of A is G[0] itself.
        self._plain = r == 1 and not self.has_bounds
        lo = np.full(rows, -np.inf)
        hi = np.zeros(rows)
        if self.has_bounds:
            lo[r:] = -np.inf if self.lb is None else self.lb
            hi[r:] = np.inf if self.ub is None else self.ub
        self._l, self._u = lo, hi
        self._P = sp.triu(sp.csc_matrix(self.P), format="csc")
        self._solver = self._setup(lo, hi, settings)
        if self._solver is None:  # the user's options were rejected: name them

            def attempt(opts):
                self._setup(lo, hi, {**DEFAULT_OSQP_SETTINGS, **opts}, reraise=True)

            try:
                self._setup(lo, hi, settings, reraise=True)
            except Exception as exc:
                raise option_error("OSQP", dict(options), attempt, exc) from None
        self._q = np.zeros(k)
        self._G = None
        self._solve_quietly = partial(self._solver.solve, raise_error=False)
        self._lean = _LeanCalls.of(self._solver)

    def _setup(self, lo, hi, settings, reraise=False):
        """A set-up OSQP workspace, or None when OSQP rejects the settings (``reraise``: raise)."""
        solver = osqp.OSQP()
        try:
            solver.setup(self._P, np.zeros(self.k), self._A, lo, hi, **settings)
        except (TypeError, ValueError, osqp.OSQPException) as exc:  # unknown setting, bad value or type
            if not reraise:
                return None
            if isinstance(exc, osqp.OSQPException):  # its reason went to stderr, from C
                raise ValueError(
                    f"OSQP's setup refused the settings (error {exc}; the reason is on stderr)"
                ) from None
            raise
        return solver

    def solve(self, q, G, h, lb=None, ub=None):
        lean = self._lean
        if lean is None:
            return self._solve_public(q, G, h, lb, ub)
        self._q = q
        if self._plain:
            if G is not self._G:  # the filter passes the same buffers every step: keep the view
                self._G, self._Ax = G, G[0]
            self._u = h
            lean.update_vec(q=q, l=None, u=h if h[0] <= _INFTY else np.minimum(h, _INFTY))
        else:
            r = self.n_rows
            self._Ax[self._gpos] = G.T.reshape(-1)
            self._u[:r] = h
            if lb is not None:
                self._l[r:] = lb
                self._u[r:] = ub
                lean.update_vec(q=q, l=np.maximum(self._l, -_INFTY), u=np.minimum(self._u, _INFTY))
            else:
                lean.update_vec(q=q, l=None, u=np.minimum(self._u, _INFTY))
        lean.update_mat(P_x=None, P_i=None, A_x=self._Ax, A_i=None)
        call_muted(lean.solve)
        ws = lean.workspace
        info = ws.info
        # tuple.__new__: the named tuple built in C (~0.2 us less than BackendResult(...)).
        return _new(BackendResult, (ws.solution.x, info.status, info.status_val == _OK, info.iter))

    def _solve_public(self, q, G, h, lb=None, ub=None):
        """:meth:`solve` through OSQP's public ``update()`` and ``solve()`` (any osqp >= 1.0)."""
        s = self._solver
        self._q = q
        if self._plain:
            if G is not self._G:
                self._G, self._Ax = G, G[0]
            self._u = h
            s.update(q=q, Ax=self._Ax, u=h)
        else:
            r = self.n_rows
            self._Ax[self._gpos] = G.T.reshape(-1)
            self._u[:r] = h
            if lb is not None:
                self._l[r:] = lb
                self._u[r:] = ub
                s.update(q=q, Ax=self._Ax, l=self._l, u=self._u)
            else:
                s.update(q=q, Ax=self._Ax, u=self._u)
        res = call_muted(self._solve_quietly)
        info = res.info
        return BackendResult(res.x, info.status, info.status_val == _OK, info.iter)

    def raw_call(self):
        """``update(q, Ax, l, u)`` with the last data, then ``solve()``: a native OSQP loop's step."""
        s, solve = self._solver, self._solve_quietly
        q, Ax, lo, hi = self._q.copy(), np.array(self._Ax), self._l.copy(), np.array(self._u)
        data = dict(q=q, Ax=Ax, u=hi) if self._plain else dict(q=q, Ax=Ax, l=lo, u=hi)

        def call():
            s.update(**data)
            return call_muted(solve)

        return call
