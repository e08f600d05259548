"""The baseline of ``mininav bench``: the bare native solvers on the identical QPs, and a call timer.

:func:`native_replay` takes the QPs a filter handed its backend (recorded
data ``(q, G, h, lb, ub)``, already normalized and scaled) and returns a
function that solves QP ``i`` with the solver's own Python API and nothing
else: for OSQP a persistent workspace set up once, then ``update(q, Ax,
u)`` + ``solve()``; for Clarabel ``update(q, A, b)`` + ``solve()`` (presolve
off); for DAQP one ``daqp.solve``; for the closed form the projection
formula of Remark 5.  Settings are the backend's own, and the QPs are solved
in the stream's order, so warm starts match.  Any other backend falls back
on its :meth:`~mininav.solvers.Backend.raw_call` (the bare call on the
last problem).
"""

from __future__ import annotations

import gc
import time
from functools import partial

import numpy as np

# osqp 1.1 prints "Polishing not needed" on sys.stdout even with verbose=False: the bare calls run
# muted, through the one thread-safe guard of the backends (no rebinding of sys.stdout).
from ...solvers.quiet import muted as _quiet_stdout

__all__ = ["native_replay", "time_calls"]


def time_calls(fn, args_list, reps: int = 1) -> np.ndarray:
    """Seconds per call of ``fn(*args)`` for each args in ``args_list``, ``reps`` times over (GC off)."""
    perf = time.perf_counter
    out = np.empty(len(args_list) * reps)
    k = 0
    enabled = gc.isenabled()
    gc.disable()
    try:
        with _quiet_stdout():
            for _ in range(reps):
                for args in args_list:
                    t0 = perf()
                    fn(*args)
                    out[k] = perf() - t0
                    k += 1
    finally:
        if enabled:
            gc.enable()
    return out


def _osqp(backend, data, boxes=None):
    """The bare OSQP loop on the recorded QPs: one persistent workspace, ``update`` + ``solve``.

    ``boxes`` (one ``(lb, ub)`` per QP) adds the identity rows of the input box below the CLF row,
    as the backend builds them (column-major: each column holds its CLF entry, then its box 1).
    """
    import osqp
    import scipy.sparse as sp

    k = len(data[0][0])
    s = osqp.OSQP()
    if boxes is None:
        A = sp.csc_matrix(np.ones((1, k)))
        lo, hi = np.array([-np.inf]), np.array([0.0])
    else:
        A = sp.csc_matrix(np.vstack([np.ones((1, k)), np.eye(k)]))
        lo, hi = np.r_[-np.inf, -np.ones(k)], np.r_[0.0, np.ones(k)]
    with _quiet_stdout():
        s.setup(sp.triu(sp.eye(k, format="csc"), format="csc"), np.zeros(k), A, lo, hi, **backend.settings)
    update = s.update
    # As the backend calls it: osqp 1.1 warns on every solve() without an explicit raise_error.
    try:
        with _quiet_stdout():
            s.solve(raise_error=False)
        solve = partial(s.solve, raise_error=False)
    except TypeError:  # osqp < 1.1
        solve = s.solve
    if boxes is None:
        prepared = [(q, np.ascontiguousarray(G[0]), h) for q, G, h in data]

        def call(i):
            q, ax, h = prepared[i]
            update(q=q, Ax=ax, u=h)
            return solve()

        return call
    ones = np.ones(k)
    full = [
        (q, np.column_stack([G[0], ones]).reshape(-1), np.r_[-np.inf, lb], np.r_[h, ub])
        for (q, G, h), (lb, ub) in zip(data, boxes, strict=True)
    ]

    def call_boxed(i):
        q, ax, l_, u_ = full[i]
        update(q=q, Ax=ax, l=l_, u=u_)
        return solve()

    return call_boxed


def _clarabel(backend, data):
    import clarabel
    import scipy.sparse as sp

    k = len(data[0][0])
    settings = clarabel.DefaultSettings()
    for key, value in backend.settings.items():
        if value is not None:
            setattr(settings, key, value)
    s = clarabel.DefaultSolver(
        sp.triu(sp.eye(k, format="csc"), format="csc"),
        np.zeros(k),
        sp.csc_matrix(np.ones((1, k))),
        np.zeros(1),
        [clarabel.NonnegativeConeT(1)],
        settings,
    )
    update, solve = s.update, s.solve
    prepared = [(q, np.ascontiguousarray(G[0]), np.array(h, dtype=float)) for q, G, h in data]

    def call(i):
        q, ax, b = prepared[i]
        update(q=q, A=ax, b=b)
        return solve()

    return call


def _daqp(backend, data):
    from ctypes import c_int

    import daqp

    k = len(data[0][0])
    H = np.eye(k)
    sense = np.zeros(1, dtype=c_int)
    blower = np.array([-1e30])
    opts = {key: v for key, v in backend.settings.items() if v is not None}
    prepared = [
        (np.ascontiguousarray(q), np.ascontiguousarray(G), np.array(h, dtype=float)) for q, G, h in data
    ]

    def call(i):
        q, G, h = prepared[i]
        return daqp.solve(H, q, G, h, blower, sense, **opts)

    return call


def native_replay(filt, records, rows):
    """``(fn, args_list, kind)`` timing the bare native solver on the filter's recorded QPs.

    Parameters
    ----------
    filt : MinimallyInvasiveFilter
    records : list of ((q, G, h, lb, ub), solution)
        What the backend received, in order.
    rows : list of (a, bh, nu)
        The normalized rows and nominals of the QPs that needed a solve (the
        closed form's data: its projection runs inline, with no backend call).

    ``fn`` is None when no baseline applies (no QP reached the solver).
    """
    from ...solvers.closed_form import project_halfspace

    backend = filt.backend
    name = getattr(backend, "name", type(backend).__name__)
    if name == "closed-form":
        if not rows:
            return None, [], "closed-form projection"
        return (
            project_halfspace,
            [(np.array(nu, dtype=float), a, float(bh)) for a, bh, nu in rows],
            "closed-form projection (numpy)",
        )
    if not records:
        return None, [], None
    unbounded = all(lb is None and ub is None for (_, _, _, lb, ub), _ in records)
    boxed = all(lb is not None and ub is not None for (_, _, _, lb, ub), _ in records)
    data = [(q, G, h) for (q, G, h, _, _), _ in records]
    makers = {"osqp": _osqp, "clarabel": _clarabel, "daqp": _daqp}
    one_row = all(G.shape[0] == 1 for _, G, _ in data)
    if unbounded and name in makers and hasattr(backend, "settings") and one_row:
        fn = makers[name](backend, data)
        return fn, [(i,) for i in range(len(data))], f"native {name} (update + solve)"
    if boxed and name == "osqp" and hasattr(backend, "settings") and one_row:  # the bounded QPs
        boxes = [(np.asarray(lb, float), np.asarray(ub, float)) for (_, _, _, lb, ub), _ in records]
        fn = _osqp(backend, data, boxes)
        return fn, [(i,) for i in range(len(data))], "native osqp (update + solve, with the box)"
    # Any other backend: its own bare call on each recorded problem.
    calls = []
    for (q, G, h, lb, ub), _ in records:
        backend.solve(q, G, h, lb, ub)
        call = backend.raw_call()
        if call is None:
            return None, [], None
        calls.append((call,))
    return (lambda c: c()), calls, f"{name} raw_call()"
