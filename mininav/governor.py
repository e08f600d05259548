"""The reference governor: the dynamics of the path parameter ``tau`` (eq. 19)."""

from __future__ import annotations

import math

import numpy as np

from ._validation import check_tau, positive
from .errors import InvalidArgumentError

__all__ = ["Governor"]


#: At most this many evaluations refine the discrete governor's step once halving found a passing candidate
REFINE = 60
#: ... until the bracket is this narrow, relative to ``max(1, tau)``.
REFINE_TOL = 1e-15


def _narrow(lo: float, hi: float) -> bool:
    mid = 0.5 * (lo + hi)
    return hi - lo <= REFINE_TOL * max(1.0, abs(hi)) or not lo < mid < hi


def _bisect(lo: float, hi: float, accept) -> float:
    """The bracket ``[lo (passes), hi (fails)]`` narrowed by bisection; its passing end."""
    for _ in range(REFINE):
        if _narrow(lo, hi):
            break
        mid = 0.5 * (lo + hi)
        if accept(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _illinois(lo: float, g_lo: float, hi: float, g_hi: float, margin) -> float:
    """``[lo (margin >= 0), hi (margin < 0)]`` narrowed by regula falsi (Illinois); its passing end.

    Falls back to the midpoint where the secant leaves the bracket (a margin
    that is not finite, or a kink).  ``sampled_batch`` runs the same steps over
    N rows.
    """
    side = 0
    for _ in range(REFINE):
        if _narrow(lo, hi) or g_lo == 0.0:  # lo is on the test's boundary
            break
        mid = lo + g_lo * (hi - lo) / (g_lo - g_hi)
        if not (lo < mid < hi):
            mid = 0.5 * (lo + hi)
        g = margin(mid)
        if g >= 0.0:
            lo, g_lo = mid, g
            if side == 1:
                g_hi *= 0.5
            side = 1
        else:
            hi, g_hi = mid, g
            if side == -1:
                g_lo *= 0.5
            side = -1
    return lo


class Governor:
    """``tau' = max{0, min{c (d - V), 2T - tau}}`` (eq. 19, with the sign of NOTES E1).

    The reference ``s(tau)`` advances only while the state is strictly inside
    the safe sublevel set (``V < d``), at a rate proportional to the margin;
    ``tau`` is monotone and stays in ``[0, 2T]`` (Remark 4).

    Parameters
    ----------
    c : float
        Governor gain, ``> 0`` (the paper uses 10), in [1/s per unit of V].
    length : float
        ``T``, the path length.
    """

    def __init__(self, c: float, length: float) -> None:
        self.c = positive("c", c)
        self.T = positive("length", length)
        self._2T = 2.0 * self.T

    def rate(self, V: float, d: float, tau: float) -> float:
        """``tau'`` for the current ``V``, ``d`` and ``tau`` (eq. 19)."""
        r = self.c * (d - V)
        cap = self._2T - tau
        if cap < r:
            r = cap
        return r if r > 0.0 else 0.0

    __call__ = rate

    def check(self, tau, name: str = "tau0") -> float:
        """``tau`` as a float in ``[0, 2T]`` (Remark 4), or :class:`InvalidArgumentError` naming ``name``."""
        tau = check_tau(tau, name)
        if tau > self._2T:
            raise InvalidArgumentError(f"{name} must lie in [0, 2T] = [0, {self._2T:.4g}], got {tau}")
        return tau

    def step(
        self, tau: float, V: float, d: float, h: float, accept=None, tries: int = 12, margin=None
    ) -> float:
        """``tau_{k+1}`` of the discrete-time governor of a controller designed for the period ``h``.

        The largest ``tau`` in ``[tau_k, tau_k + h c (d - V)]`` (clipped to
        ``2T``) that passes the controller's test ``V_{s(tau)}(x_{k+1}) <=
        d_h(s(tau))`` at the *predicted* next sample: ``accept(tau)`` (a
        bool), or ``margin(tau) >= 0`` with ``margin = d_h - V`` (a float).
        The top of the interval is tried first; when it fails, the step is
        halved until a candidate passes (``tries`` times at most), and the
        bracket between the first passed and the last failed candidates is
        then narrowed to a relative width of ``REFINE_TOL`` (at most ``REFINE``
        evaluations): by regula falsi (Illinois) on ``margin``, or by
        bisection with ``accept``, keeping the largest candidate that passes.
        Without that refinement ``tau_{k+1}`` jumps by powers of two as ``x_k``
        moves across a test's threshold, and two runs that differ by rounding
        (a batch and a single run) part by the step's size.  ``tau_k`` itself
        when no candidate passes (it passes whenever V does not increase over
        the hold).  Only tested candidates are returned, so the guarantee is
        that of the test.
        """
        if (accept is None) == (margin is None):
            raise InvalidArgumentError("Governor.step needs exactly one of accept= and margin=")
        top = self.advance(tau, self.rate(V, d, tau), h)
        cand = top
        g_hi = math.nan
        for _ in range(tries):
            if cand <= tau:
                break
            g = margin(cand) if margin is not None else (1.0 if accept(cand) else -1.0)
            if g >= 0.0:
                if cand == top:
                    return cand
                hi = tau + 2.0 * (cand - tau)
                if margin is None:
                    return _bisect(cand, hi, accept)
                return _illinois(cand, g, hi, g_hi, margin)
            g_hi = g
            cand = tau + 0.5 * (cand - tau)
        return tau

    def advance(self, tau, tau_dot: float, h):
        """``tau`` after holding the rate ``tau_dot`` for ``h`` seconds, clipped to ``[0, 2T]`` (Remark 4).

        The one place where ``tau`` is advanced and clipped.  Eq. (19) caps
        the rate at ``2T - tau``, so a held rate overshoots ``2T`` only when
        ``h > 1`` s; the clip keeps Remark 4's ``tau in [0, 2T]``.  ``h`` may be
        an array of offsets (the rows inside one hold).
        """
        if type(h) is float or type(h) is int:
            t = tau + tau_dot * h
            return self._2T if t > self._2T else (t if t > 0.0 else 0.0)
        return np.clip(tau + tau_dot * np.asarray(h, dtype=float), 0.0, self._2T)
