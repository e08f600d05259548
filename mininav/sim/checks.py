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

from ..errors import FallbackWarning, SimulationCheckWarning

__all__ = ["BrokenPromise", "check_promises", "warn_broken", "warn_fallbacks", "TUBE_RTOL"]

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
        broken.append(
            BrokenPromise(
                "clearance",
                float(times[k]),
                f"the output is inside an obstacle at t = {times[k]:.6g} s "
                f"(clearance {float(np.min(clr)):.3g} at the worst point)",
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
    hint = (
        " A continuous-time run whose right-hand side switches (fallbacks, held windows) can be a "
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
