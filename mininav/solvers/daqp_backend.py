"""``"daqp"``: the dual active-set solver DAQP (optional: ``pip install 'mininav[daqp]'``)."""

from __future__ import annotations

import inspect
from ctypes import c_int

import daqp
import numpy as np

from .base import Backend, BackendResult, option_error

__all__ = ["DAQPBackend", "DEFAULT_DAQP_SETTINGS"]

#: DAQP's infinity: bounds beyond it are treated as absent.
_BIG = 1e30

#: DAQP's default ``primal_tol`` (1e-6, absolute) is the filter's whole
#: relative budget; 1e-10 leaves room (active rows hold to rounding anyway).
DEFAULT_DAQP_SETTINGS = dict(primal_tol=1e-10, dual_tol=1e-12, iter_limit=1000)

#: DAQP's keyword settings (those of ``daqp.solve`` after its problem data).
_SETTINGS = set(list(inspect.signature(daqp.solve).parameters)[6:]) - {"break_points", "is_avi"}

_EXITFLAGS = {
    1: "solved",
    2: "solved_soft",
    -1: "primal_infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "overdetermined_initial_active_set",
    -7: "time_limit",
}


class DAQPBackend(Backend):
    """DAQP through ``daqp.solve(H, f, A, bupper, blower, sense)``.

    Simple bounds go first in ``bupper``/``blower`` (one entry per variable,
    ``+-1e30`` for none), then the rows of ``G`` with ``blower = -1e30``.
    Options are DAQP settings over :data:`DEFAULT_DAQP_SETTINGS`;
    ``time_limit`` is in [s].
    """

    name = "daqp"

    def __init__(self, P, n_rows, lb=None, ub=None, **options):
        super().__init__(P, n_rows, lb, ub, **options)
        k, r = self.k, self.n_rows
        self._ms = ms = k if self.has_bounds else 0
        self._H = np.ascontiguousarray(self.P)
        self._bu = np.full(ms + r, _BIG)
        self._bl = np.full(ms + r, -_BIG)
        if ms:
            self._set_bounds(self.lb, self.ub)
        self._sense = np.zeros(ms + r, dtype=c_int)
        opts = dict(DEFAULT_DAQP_SETTINGS)
        opts.update(options)
        if opts.get("time_limit") is None:
            opts.pop("time_limit", None)
        try:
            self._trial(opts)
        except (TypeError, ValueError, OverflowError) as exc:
            raise option_error(
                "DAQP", dict(options), lambda o: self._trial({**DEFAULT_DAQP_SETTINGS, **o}), exc
            ) from None
        self.settings = opts
        self._last = None

    def _trial(self, opts: dict) -> None:
        """One solve of a trivial QP with the settings ``opts``: TypeError/ValueError if DAQP refuses them."""
        unknown = set(opts) - _SETTINGS
        if unknown:
            raise TypeError(f"DAQP has no setting {', '.join(sorted(unknown))}")
        k = self.k
        r = self._ms + self.n_rows
        bu, bl = np.full(r, _BIG), np.full(r, -_BIG)
        daqp.solve(self._H, np.zeros(k), np.zeros((self.n_rows, k)), bu, bl, np.zeros(r, dtype=c_int), **opts)

    def _set_bounds(self, lb, ub):
        ms = self._ms
        if ub is not None:
            np.clip(ub, -_BIG, _BIG, out=self._bu[:ms])
        if lb is not None:
            np.clip(lb, -_BIG, _BIG, out=self._bl[:ms])

    def solve(self, q, G, h, lb=None, ub=None):
        ms = self._ms
        if ms:
            if lb is not None:
                self._set_bounds(lb, ub)
            self._bu[ms:] = h
            bu = self._bu
        else:
            bu = h
        self._last = (q, G, bu)
        x, _, flag, info = daqp.solve(self._H, q, G, bu, self._bl, self._sense, **self.settings)
        return BackendResult(
            x if flag > 0 else None, _EXITFLAGS.get(flag) or f"exitflag_{flag}", flag == 1, info["iterations"]
        )

    def raw_call(self):
        """``daqp.solve`` on the last problem, as a native DAQP loop calls it."""
        H, sense, opts = self._H, self._sense, self.settings
        f, A, bu = (np.array(a) for a in self._last)
        bl = self._bl.copy()

        def call():
            return daqp.solve(H, f, A, bu, bl, sense, **opts)

        return call
