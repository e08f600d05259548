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
        ``"clearance"``, ``"tube"``, ``"tau"`` or ``"integration"``.
    time : float
        When it first broke [s].
    detail : str
        What was seen.
    """

    promise: str
    time: float
    detail: str


def check_promises(
    t, V, d, tau, clearance, fine_t=None, fine_clearance=None, tube_rows=None
) -> list[BrokenPromise]:
    """The promises broken by a run with samples ``t`` and, optionally, a finer clearance grid.

    Parameters
    ----------
    t, V, d, tau, clearance : ndarray (N,)
        The run's samples.
    fine_t, fine_clearance : ndarray (M,), optional
        The clearance on a finer grid between the samples.
    tube_rows : ndarray of int, optional
        The rows at which ``V <= d`` is promised (a sampled loop: its sampling
        instants); default every row.
    """
    broken = []
    times = np.concatenate([t, fine_t]) if fine_t is not None else t
    clr = np.concatenate([clearance, fine_clearance]) if fine_clearance is not None else clearance
    hit = np.flatnonzero(clr < 0.0)
    if len(hit):
        k = hit[np.argmin(times[hit])]
        where = (
            f"{_AT_START} at t = {times[k]:.6g} s"
            if len(clearance) and clearance[0] < 0.0 and times[k] <= t[0]
            else f"the output is inside an obstacle at t = {times[k]:.6g} s"
        )
        broken.append(
            BrokenPromise(
                "clearance",
                float(times[k]),
                f"{where} (clearance {float(np.min(clr)):.3g} at the worst point)",
            )
        )
    if len(tau) > 1:
        drop = np.diff(tau)
        scale = max(1.0, float(np.max(np.abs(tau))))
        bad = np.flatnonzero(drop < -1e-12 * scale)
        if len(bad):
            k = int(bad[0]) + 1
            broken.append(
                BrokenPromise(
                    "tau",
                    float(t[k]),
                    f"tau decreased at t = {t[k]:.6g} s (by {-float(np.min(drop)):.3g}); "
                    "eq. (19) keeps it monotone",
                )
            )
    if tube_rows is not None:
        t, V, d = t[tube_rows], V[tube_rows], d[tube_rows]
    inside = np.flatnonzero(V <= d)
    if len(inside):
        after = slice(int(inside[0]), None)
        over = V[after] - d[after] * (1.0 + TUBE_RTOL)
        bad = np.flatnonzero(over > 0.0)
        if len(bad):
            k = int(inside[0]) + int(bad[0])
            worst = int(inside[0]) + int(np.argmax(V[after] / np.maximum(d[after], 1e-300)))
            broken.append(
                BrokenPromise(
                    "tube",
                    float(t[k]),
                    f"the state left the safe tube at t = {t[k]:.6g} s after entering it at "
                    f"t = {t[inside[0]]:.6g} s (V/d up to {V[worst] / d[worst]:.3g} at t = {t[worst]:.6g} s)",
                )
            )
    return broken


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
