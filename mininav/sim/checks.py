"""The promises a simulated closed loop must keep, re-checked on every run.

An adaptive integrator whose right-hand side switches (fallbacks on and off,
held windows) can return a non-solution that looks successful.  So every run
is judged against what the theory promises along a true solution (eqs. 17-19,
Def. 2, Remark 4):

* ``clearance``: the output stays out of the obstacles, also between the
  recorded samples (checked on a finer grid of the integrator's dense output);
* ``tube``: once ``V <= d`` held, it holds at every later sample;
* ``tau``: the path parameter never decreases.

A broken promise sets ``Trajectory.success = False`` and warns
(:class:`~mininav.SimulationCheckWarning`), naming the promise and the time.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections import Counter
from types import FrameType
from typing import NamedTuple

import numpy as np

from ..errors import FallbackWarning, InputChatterWarning, SimulationCheckWarning

__all__ = [
    "BrokenPromise",
    "Chatter",
    "PromiseRows",
    "check_promises",
    "input_chatter",
    "warn_broken",
    "warn_chatter",
    "warn_fallbacks",
    "warn_start",
    "TUBE_RTOL",
]

#: ``V <= d (1 + TUBE_RTOL)`` counts as in the tube: the integrator's own error at the tube's edge.
TUBE_RTOL = 1e-4


class BrokenPromise(NamedTuple):
    """A promise of the closed loop that a simulated run broke.

    Attributes
    ----------
    promise : str
        ``"clearance"``, ``"tube"``, ``"tau"``, ``"integration"``, or among obstacles that move
        ``"obstacle_speed"`` (one moved faster than its declared bound; :mod:`mininav.sim.moving`).
    time : float
        When it first broke [s].
    detail : str
        What was seen.
    """

    promise: str
    time: float
    detail: str


class PromiseRows:
    """The promises of N runs (rows, robots), folded in sample by sample or block by block.

    The one definition of the promises (eqs. 17-19, Def. 2, Remark 4): :func:`check_promises`
    folds a whole run in at once, :func:`mininav.simulate_batch` folds each sample in as it comes
    (it keeps no rows with ``record="summary"``).  Each call takes the rows ``rows`` (default all)
    at the times ``t``, scalar or (K,) in increasing order, and values (len(rows),) or
    (len(rows), K):

    * :meth:`clearance`: negative means a collision; the first such time is the collision time;
    * :meth:`tube`: once ``V <= d`` held, ``V <= d (1 + TUBE_RTOL)`` at every later call;
    * :meth:`tau`: ``tau`` never decreases by more than ``1e-12 max(1, max |tau| so far)``
      from one sample to the next (a rounding tolerance).

    Attributes
    ----------
    min_clearance : ndarray (N,)
        The smallest clearance seen.
    collision_time : ndarray (N,)
        The first time the clearance was negative (nan: never).
    entry_time, tube_exit_time : ndarray (N,)
        The first time ``V <= d``; the first later time the tube was left (nan: never).
    tau_drop_time : ndarray (N,)
        The first time ``tau`` decreased (nan: never).

    Notes
    -----
    Where the two old definitions differed: ``tau``'s rounding tolerance was ``1e-12 max(1, max |tau|)``
    over the whole run for one run and ``1e-12 max(1, |tau_k|)`` for a batch; it is now the running
    maximum, which a batch can fold in without the future and which lies between the two (both
    agree for a ``tau`` that rises, as eq. (19) makes it).
    """

    def __init__(self, N: int):
        self.N = N
        self.t0 = np.full(N, np.nan)  # the first sample (a collision there: the start was inside)
        self.min_clearance = np.full(N, np.inf)
        self.collision_time = np.full(N, np.nan)
        self.entry_time = np.full(N, np.nan)
        self.tube_exit_time = np.full(N, np.nan)
        self._worst = np.full(N, -np.inf)  # max V / max(d, 1e-300) after entry, at _worst_t
        self._worst_Vd = np.full((N, 2), np.nan)
        self._worst_t = np.full(N, np.nan)
        self._tau_last = np.full(N, np.nan)
        self._tau_scale = np.ones(N)
        self._tau_drop = np.zeros(N)  # the largest decrease seen
        self.tau_drop_time = np.full(N, np.nan)

    def _block(self, rows, t, *values):
        rows = np.arange(self.N) if rows is None else np.asarray(rows)
        t = np.array([t], dtype=float) if np.ndim(t) == 0 else np.asarray(t, dtype=float)
        out = [np.asarray(v, dtype=float).reshape(len(rows), len(t)) for v in values]
        return rows, t, out

    def clearance(self, t, c, rows=None) -> None:
        """Fold in the clearance ``c`` of ``rows`` at the times ``t``."""
        if rows is not None and np.ndim(t) == 0 and np.ndim(c) == 1:  # one sample (the batch's grid): lean
            self.min_clearance[rows] = np.minimum(self.min_clearance[rows], c)
            hit = c < 0.0
            if hit.any():
                self.collision_time[rows[hit]] = np.fmin(self.collision_time[rows[hit]], float(t))
            return
        rows, t, (c,) = self._block(rows, t, c)
        if not c.size:
            return
        self.min_clearance[rows] = np.minimum(self.min_clearance[rows], np.min(c, axis=1))
        if not (c < 0.0).any():
            return
        first = np.min(np.where(c < 0.0, t, np.inf), axis=1)
        hit = np.isfinite(first)
        self.collision_time[rows[hit]] = np.fmin(self.collision_time[rows[hit]], first[hit])

    def tube(self, t, V, d, rows=None) -> None:
        """Fold in ``V`` and ``d`` of ``rows`` at the instants ``t`` where the tube is promised."""
        rows, t, (V, d) = self._block(rows, t, V, d)
        if not V.size:
            return
        ins = V <= d
        prior = ~np.isnan(self.entry_time[rows])  # entered before this block
        new = ~prior & ins.any(axis=1)
        self.entry_time[rows[new]] = t[np.argmax(ins[new], axis=1)]
        after = prior[:, None] | np.logical_or.accumulate(ins, axis=1)
        if not after.any():
            return
        over = after & (V - d * (1.0 + TUBE_RTOL) > 0.0)
        if over.any():
            out = np.isnan(self.tube_exit_time[rows]) & over.any(axis=1)
            self.tube_exit_time[rows[out]] = t[np.argmax(over[out], axis=1)]
        ratio = np.where(after, V / np.maximum(d, 1e-300), -np.inf)
        j = np.argmax(ratio, axis=1)
        r = np.arange(len(rows))
        better = ratio[r, j] > self._worst[rows]
        sel, jj = rows[better], j[better]
        self._worst[sel] = ratio[r[better], jj]
        self._worst_Vd[sel] = np.stack([V[r[better], jj], d[r[better], jj]], axis=1)
        self._worst_t[sel] = t[jj]

    def tau(self, t, tau, rows=None) -> None:
        """Fold in the path parameter ``tau`` of ``rows`` at the times ``t`` (after the last call's)."""
        rows, t, (tau,) = self._block(rows, t, tau)
        if not tau.size:
            return
        self.t0[rows] = np.fmin(self.t0[rows], t[0])
        seq = np.concatenate([self._tau_last[rows][:, None], tau], axis=1)
        drop = np.diff(seq, axis=1)  # nan after a row's first sample
        scale = np.fmax(self._tau_scale[rows][:, None], np.fmax.accumulate(np.abs(tau), axis=1))
        self._tau_scale[rows] = scale[:, -1]
        self._tau_last[rows] = tau[:, -1]
        if not (drop < 0.0).any():
            return
        bad = drop < -1e-12 * scale
        self._tau_drop[rows] = np.fmax(
            self._tau_drop[rows], np.max(np.where(np.isnan(drop), -np.inf, -drop), axis=1)
        )
        new = np.isnan(self.tau_drop_time[rows]) & bad.any(axis=1)
        self.tau_drop_time[rows[new]] = t[np.argmax(bad[new], axis=1)]

    @property
    def kept(self) -> np.ndarray:
        """(N,) of bool: the row broke no promise."""
        return np.isnan(self.collision_time) & np.isnan(self.tube_exit_time) & np.isnan(self.tau_drop_time)

    def broken(self, i: int) -> list[BrokenPromise]:
        """The promises row ``i`` broke, in the order clearance, tau, tube, with what was seen."""
        found = []
        tc = self.collision_time[i]
        if not np.isnan(tc):
            where = (
                f"{_AT_START} at t = {tc:.6g} s"
                if tc <= self.t0[i]
                else f"the output is inside an obstacle at t = {tc:.6g} s"
            )
            found.append(
                BrokenPromise(
                    "clearance",
                    float(tc),
                    f"{where} (clearance {self.min_clearance[i]:.3g} at the worst point)",
                )
            )
        tt = self.tau_drop_time[i]
        if not np.isnan(tt):
            found.append(
                BrokenPromise(
                    "tau",
                    float(tt),
                    f"tau decreased at t = {tt:.6g} s (by {self._tau_drop[i]:.3g}); "
                    "eq. (19) keeps it monotone",
                )
            )
        te = self.tube_exit_time[i]
        if not np.isnan(te):
            Vw, dw = self._worst_Vd[i]
            found.append(
                BrokenPromise(
                    "tube",
                    float(te),
                    f"the state left the safe tube at t = {te:.6g} s after entering it at "
                    f"t = {self.entry_time[i]:.6g} s "
                    f"(V/d up to {Vw / dw:.3g} at t = {self._worst_t[i]:.6g} s)",
                )
            )
        return found


def check_promises(t, V, d, tau, clearance, fine_t=None, fine_clearance=None, tube_rows=None):
    """The promises broken by a run with samples ``t`` and, optionally, a finer clearance grid.

    One run, or N of them as rows: the definition is :class:`PromiseRows`'s, the one
    :func:`mininav.simulate_batch` folds in sample by sample.

    Parameters
    ----------
    t : ndarray (K,)
        The sample times, shared by the rows.
    V, d, tau, clearance : ndarray (K,), or (N, K) for N runs
        The runs' samples (a (K,) array beside (N, K) ones is every row's).
    fine_t : ndarray (M,), optional
        The times of a finer clearance grid between the samples.
    fine_clearance : ndarray (M,), or (N, M), optional
        The clearance there.
    tube_rows : ndarray of int, optional
        The samples (columns) at which ``V <= d`` is promised (a sampled loop: its sampling
        instants); default every sample.

    Returns
    -------
    list of BrokenPromise, or, for (N, K) arrays, a list of N of them (row by row)
    """
    t = np.asarray(t, dtype=float)
    one = all(np.ndim(a) == 1 for a in (V, d, tau, clearance))
    V, d, tau, clearance = np.broadcast_arrays(
        *(np.atleast_2d(np.asarray(a, float)) for a in (V, d, tau, clearance))
    )
    rows = PromiseRows(V.shape[0])
    rows.clearance(t, clearance)
    if fine_t is not None:
        fine_t = np.asarray(fine_t, dtype=float)
        rows.clearance(fine_t, np.asarray(fine_clearance, dtype=float).reshape(V.shape[0], len(fine_t)))
    rows.tau(t, tau)
    cols = slice(None) if tube_rows is None else np.asarray(tube_rows)
    rows.tube(t[cols], V[:, cols], d[:, cols])
    verdicts = [rows.broken(i) for i in range(rows.N)]
    return verdicts[0] if one else verdicts


#: The start of a broken clearance promise's detail when the run started inside an obstacle.
_AT_START = "the start x0 is inside an obstacle"


def warn_start(controller, x0: np.ndarray, stacklevel: int | None = None) -> float:
    """Warn (:class:`~mininav.SimulationCheckWarning`) when ``x0``'s output lies inside an obstacle.

    The run cannot keep its no-collision promise from its first sample: the
    warning says so at the start, naming ``x0`` and its clearance, instead of
    leaving the end-of-run check to look like an integration problem.  Returns
    the clearance (``inf`` with no obstacles).
    """
    obstacles = controller.obstacles
    if getattr(obstacles, "moving", False):
        obstacles = obstacles.at(0.0)  # where they are at the start
    if not len(obstacles):
        return float("inf")
    z = controller.system.h_batch(np.asarray(x0, dtype=float)[None, :])
    c = float(np.asarray(obstacles.distance(z), dtype=float)[0])
    if c < 0.0:
        warnings.warn(
            f"x0 = {np.asarray(x0).tolist()} starts inside an obstacle: its output z = h(x0) = "
            f"{z[0].tolist()} has clearance {c:.4g} < 0, so the run breaks its no-collision promise at "
            "t = 0 (Trajectory.success will be False, Trajectory.broken names 'clearance'); move x0 out of "
            "the obstacles",
            SimulationCheckWarning,
            stacklevel or user_stacklevel(),
        )
    return c


_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def user_stacklevel() -> int:
    """The ``stacklevel`` that points a warning at the first frame outside mininav (the user's call)."""
    level = 1
    frame: FrameType | None = sys._getframe(1)
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_PACKAGE + os.sep):
        frame = frame.f_back
        level += 1
    return level


def warn_broken(broken: list[BrokenPromise], mode: str, stacklevel: int | None = None) -> None:
    """One :class:`~mininav.SimulationCheckWarning` listing the broken promises."""
    if not broken:
        return
    lines = "; ".join(f"{b.promise}: {b.detail}" for b in broken)
    at_start = all(b.detail.startswith(_AT_START) for b in broken)
    hint = (
        " The run started there: move x0 out of the obstacles."
        if at_start
        else " A continuous-time run whose right-hand side switches (fallbacks, held windows) can be a "
        "non-solution: simulate the sampled loop instead, mininav.simulate(ctrl, x0, t_final, dt=...)."
        if mode == "continuous"
        else ""
    )
    warnings.warn(
        f"the simulated run broke its promises ({lines}).{hint}",
        SimulationCheckWarning,
        stacklevel or user_stacklevel(),
    )


def warn_fallbacks(reasons: Counter, stacklevel: int | None = None, mode: str = "sampled") -> None:
    """A :class:`~mininav.FallbackWarning` with the count and the top reason codes, if any step fell back.

    ``mode="continuous"``: when the nominal was at fault (``"nominal_raised"``,
    ``"nominal_nonfinite"``), the text points to the sampled loop, where each
    fault is one held step instead of a switch inside the integrator's right-hand side.
    """
    total = sum(reasons.values())
    if not total:
        return
    top = ", ".join(f"{code} ({n})" for code, n in reasons.most_common(3))
    hint = ""
    if mode == "continuous" and any(code.startswith("nominal_") for code in reasons):
        hint = (
            " The nominal failed: in continuous time each fault switches the integrator's right-hand "
            "side, and the run may not be a solution of the closed loop; fix the nominal, or simulate "
            "the sampled loop, mininav.simulate(ctrl, x0, t_final, dt=...), where a fault is one held step."
        )
    warnings.warn(
        f"{total} control step(s) fell back to the explicit law; top reasons: {top}. "
        f"Trajectory.fallback_reasons counts them all; StepInfo.reason has each step's detail.{hint}",
        FallbackWarning,
        stacklevel or user_stacklevel(),
    )


#: The chatter rule of the sampled loop (:func:`input_chatter`): windows of this many consecutive
#: intervals between sampling instants ...
CHATTER_WINDOW = 20
#: ... in which an input component reverses direction at more than this fraction of them ...
CHATTER_FRACTION = 0.5
#: ... counting only reversals between values above this fraction of the component's largest ``|u|``.
CHATTER_FLOOR = 0.1


class Chatter(NamedTuple):
    """An input component that chattered in a sampled run (:func:`input_chatter`).

    Attributes
    ----------
    component : int
        Which input (the index into ``u``).
    time : float
        The first sampling instant of the window with the most reversals [s].
    reversals : int
        Reversals in that window.
    window : int
        Intervals in the window (:data:`CHATTER_WINDOW`).
    total : int
        Reversals of that component over the run.
    samples : int
        Sampling instants in the run.
    """

    component: int
    time: float
    reversals: int
    window: int
    total: int
    samples: int


def input_chatter(
    t, U, window: int = CHATTER_WINDOW, fraction: float = CHATTER_FRACTION, floor: float = CHATTER_FLOOR
) -> list[Chatter]:
    """The input components that chattered, from the held inputs ``U`` (K, m) at the sampling instants ``t``.

    Component ``j`` *reverses* between instants ``k - 1`` and ``k`` when ``u_{k-1,j}`` and ``u_{k,j}``
    have opposite signs and both exceed ``floor * max_k |u_{k,j}|`` in magnitude: the rule is
    relative to each component's own scale, and a negligible input (rounding near the goal, a
    component that stays near 0) does not count.  It *chattered* when it reverses at more than
    ``fraction * window`` of some ``window`` consecutive intervals: with the defaults, more than 10
    reversals in 20 intervals, a sustained oscillation with a period under 4 samples, at the loop's
    own rate.  A maneuver (braking, a turn, an oscillation slower than that) is not flagged.

    Returns one :class:`Chatter` per component that chattered (empty for a sound run, and for runs
    shorter than ``window + 1`` instants).
    """
    U = np.asarray(U, dtype=float)
    t = np.asarray(t, dtype=float)
    if U.ndim != 2 or len(U) < window + 1:
        return []
    found = []
    for j in range(U.shape[1]):
        u = U[:, j]
        big = np.abs(u) > floor * float(np.max(np.abs(u)))
        rev = (np.sign(u[1:]) * np.sign(u[:-1]) < 0.0) & big[1:] & big[:-1]
        counts = np.convolve(rev.astype(int), np.ones(window, dtype=int), mode="valid")
        k = int(np.argmax(counts))
        if counts[k] > fraction * window:
            found.append(Chatter(j, float(t[k]), int(counts[k]), window, int(rev.sum()), len(u)))
    return found


def warn_chatter(chatter: list[Chatter], stacklevel: int | None = None) -> None:
    """One :class:`~mininav.InputChatterWarning` naming each component that chattered and its counts."""
    if not chatter:
        return
    what = "; ".join(
        f"u[{c.component}] reversed direction {c.reversals} times in {c.window} samples from "
        f"t = {c.time:.6g} s ({c.total} times in the run's {c.samples} samples)"
        for c in chatter
    )
    warnings.warn(
        f"the held input chattered: {what}. Trajectory.chatter records it; StepInfo.status, .fallback and "
        ".code per sample show which stage switched. Seen causes: a nominal whose gains are too high for "
        "the period (lower them or shorten dt); a nominal far larger than the explicit law, whose part "
        "along the CLF row swings as the row turns (saturate it, e.g. PathNominal(..., bounds=...), or "
        "give the controller bounds=); a certificate too stiff for the period (the paper's "
        "double-integrator pair, |K| ~ 32, at dt >= 0.05 s: the system's default pair is gentler)",
        InputChatterWarning,
        stacklevel or user_stacklevel(),
    )
