"""A recording backend: what a filter hands its QP backend, kept for the benchmark's replays.

It is registered with :func:`mininav.solvers.register_backend` under
``"recording:<name>"`` and wraps the backend ``<name>``: the filter under test is
an ordinary :class:`~mininav.MinimallyInvasiveFilter` that calls it like any
backend.  Nothing in the library is patched.
"""

from __future__ import annotations

import numpy as np

from ...filter import MinimallyInvasiveFilter
from ...solvers import Backend, BackendResult, make_backend, register_backend, unregister_backend

__all__ = ["RecordingBackend", "recording_filter"]


class RecordingBackend(Backend):
    """Forwards every solve to the backend ``inner`` and records ``((q, G, h, lb, ub), solution)``."""

    inner = "osqp"
    registered_as = "recording:osqp"

    def __init__(self, P, n_rows, lb=None, ub=None, **options) -> None:
        super().__init__(P, n_rows, lb, ub, **options)
        self.name = self.registered_as
        self.backend = make_backend(self.inner, P, n_rows, lb, ub, **options)
        self.records: list = []
        self.failures = 0

    def solve(self, q, G, h, lb=None, ub=None) -> BackendResult:
        data = (
            q.copy(),
            G.copy(),
            h.copy(),
            None if lb is None else lb.copy(),
            None if ub is None else ub.copy(),
        )
        try:
            res = self.backend.solve(q, G, h, lb, ub)
        except Exception:
            self.failures += 1
            self.records.append((data, None))
            raise
        if res is None or res.x is None or not res.ok:
            self.failures += 1
        # A backend may hand back a view of its workspace, which the next solve overwrites.
        self.records.append((data, None if res is None or res.x is None else np.array(res.x, dtype=float)))
        return res

    def stop(self) -> list:
        """Unregister this recording backend and return what it recorded."""
        unregister_backend(self.registered_as)
        return self.records


def recording_filter(filt: MinimallyInvasiveFilter) -> MinimallyInvasiveFilter:
    """A copy of ``filt`` (same system, certificate, decay, bounds, slack and options) on a recording backend.

    Call ``.backend.stop()`` on the result when done: it unregisters the backend.
    """
    name = f"recording:{filt.solver}"
    cls = type("RecordingBackend", (RecordingBackend,), {"inner": filt.solver, "registered_as": name})
    register_backend(name, cls)
    try:
        return MinimallyInvasiveFilter(
            filt.system,
            filt.certificate,
            name,
            alpha3=filt.alpha3,
            sigma=filt.sigma,
            bounds=None if filt.lb is None else (filt.lb, filt.ub),
            slack=filt.rho,
            rtol=filt.rtol,
            time_limit=filt.time_limit,
            strict=filt.strict,
            solver_options=dict(filt.backend.options),
        )
    except Exception:
        unregister_backend(name)
        raise
