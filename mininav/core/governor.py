"""The reference governor: the dynamics of the path parameter ``tau`` (eq. 19)."""

from __future__ import annotations

import math

import numpy as np

from .._validation import check_tau, positive
from ..errors import InvalidArgumentError

__all__ = ["Governor"]


#: At most this many evaluations refine the discrete governor's bracket (:meth:`Governor.step`)
REFINE = 60
#: ... until the bracket is this narrow, relative to ``max(1, tau)``.
REFINE_TOL = 1e-15
#: At most this many halvings of the step look for a passing candidate (:meth:`Governor.step`, ``accept=``).
TRIES = 12

_SCALARS = (float, int)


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


def _off_the_ends(lo: float, hi: float, mid: float) -> float:
    """The point tried when the secant ``mid`` is not inside ``(lo, hi)``: the next float past the end it
    rounded onto (the root is within a float of it, so one more evaluation closes the bracket), else the
    midpoint (a margin that is not finite)."""
    if mid <= lo:
        nxt = math.nextafter(lo, hi)
    elif mid >= hi:
        nxt = math.nextafter(hi, lo)
    else:
        return 0.5 * (lo + hi)
    return nxt if lo < nxt < hi else 0.5 * (lo + hi)


def _refine(lo: float, g_lo: float, hi: float, g_hi: float, test) -> float:
    """``[lo (test >= 0), hi (test < 0)]`` narrowed by regula falsi (Anderson-Bjorck); its passing end.

    Each step tries the secant point; when the same end is kept twice in a row, its value is
    scaled by ``1 - g / g_kept`` (Anderson and Bjorck, BIT 13, 1973; 0.5 where that is not
    positive, as Illinois does), which keeps the convergence superlinear where plain regula falsi
    stalls.  Where the secant rounds onto an end (the root within a float of it) the next float
    past that end is tried, and where it is not a number (a test that is not finite) the
    midpoint.  :func:`_refine_batch` runs the same steps over N rows.
    """
    side = 0
    tol = REFINE_TOL
    for _ in range(REFINE):
        half = 0.5 * (lo + hi)  # _narrow(lo, hi), inline
        if hi - lo <= tol * (hi if hi > 1.0 else (-hi if hi < -1.0 else 1.0)) or not lo < half < hi:
            break
        if g_lo == 0.0:  # lo is on the test's boundary
            break
        mid = lo + g_lo * (hi - lo) / (g_lo - g_hi)
        if not (lo < mid < hi):
            mid = _off_the_ends(lo, hi, mid)
        g = test(mid)
        if g >= 0.0:
            if side == 1:
                f = 1.0 - g / g_lo
                g_hi *= f if f > 0.0 else 0.5
            lo, g_lo, side = mid, g, 1
        else:
            if side == -1:
                f = 1.0 - g / g_hi
                g_lo *= f if f > 0.0 else 0.5
            hi, g_hi, side = mid, g, -1
    return lo


def _fails_surely(upper, need):
    """The test ``margin - need >= 0`` fails for sure when the margin's upper bound is below ``need``
    by more than rounding (a relative 1e-9, an absolute 1e-12): floats or arrays."""
    return upper * (1.0 + 1e-9) + 1e-12 < need


def _refine_batch(lo, g_lo, hi, g_hi, live, test) -> None:
    """:func:`_refine` on the rows ``live`` of the brackets ``[lo, hi]``, in place (``lo``: the answers)."""
    side = np.zeros(lo.shape[0], dtype=int)
    for _ in range(REFINE):
        half = 0.5 * (lo + hi)
        live &= ~((hi - lo <= REFINE_TOL * np.maximum(1.0, np.abs(hi))) | ~((lo < half) & (half < hi)))
        live &= g_lo != 0.0  # lo is on the test's boundary
        p = np.flatnonzero(live)
        if not len(p):
            return
        l, u, gl, gu = lo[p], hi[p], g_lo[p], g_hi[p]
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            mid = l + gl * (u - l) / (gl - gu)
        # where the secant rounds onto an end, the next float past it (_off_the_ends)
        nxt = np.where(mid <= l, np.nextafter(l, u), np.where(mid >= u, np.nextafter(u, l), np.nan))
        off = np.where((l < nxt) & (nxt < u), nxt, 0.5 * (l + u))
        mid = np.where((l < mid) & (mid < u), mid, off)
        g = test(p, mid)
        acc = g >= 0.0
        sp = side[p]
        with np.errstate(invalid="ignore", divide="ignore"):
            f_hi = 1.0 - g / gl  # the kept end's scale (Anderson-Bjorck), 0.5 where not positive
            f_lo = 1.0 - g / gu
        f_hi = np.where(f_hi > 0.0, f_hi, 0.5)
        f_lo = np.where(f_lo > 0.0, f_lo, 0.5)
        g_hi[p] = np.where(acc & (sp == 1), gu * f_hi, gu)
        g_lo[p] = np.where(~acc & (sp == -1), gl * f_lo, gl)
        lo[p[acc]], g_lo[p[acc]] = mid[acc], g[acc]
        hi[p[~acc]], g_hi[p[~acc]] = mid[~acc], g[~acc]
        side[p] = np.where(acc, 1, -1)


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

    def rate_batch(self, V, D, Tau) -> np.ndarray:
        """:meth:`rate` per row of the arrays ``V``, ``D``, ``Tau`` (N,): the same operations, per element."""
        with np.errstate(invalid="ignore"):
            r = self.c * (np.asarray(D, dtype=float) - V)
            cap = self._2T - np.asarray(Tau, dtype=float)
            r = np.where(cap < r, cap, r)
            return np.where(r > 0.0, r, 0.0)

    def check(self, tau, name: str = "tau0") -> float:
        """``tau`` as a float in ``[0, 2T]`` (Remark 4), or :class:`InvalidArgumentError` naming ``name``."""
        tau = check_tau(tau, name)
        if tau > self._2T:
            raise InvalidArgumentError(f"{name} must lie in [0, 2T] = [0, {self._2T:.4g}], got {tau}")
        return tau

    def step(
        self,
        tau: float,
        V: float,
        d: float,
        h: float,
        accept=None,
        tries: int = TRIES,
        margin=None,
        bound=None,
    ) -> float:
        """``tau_{k+1}`` of the discrete-time governor of a controller designed for the period ``h``.

        With ``margin`` (the controller's test, ``margin(tau) = d_h(s(tau)) - V_{s(tau)}(x_{k+1})``
        at the *predicted* next sample): eq. (19) taken at the end of the step (backward Euler),

        ``tau_{k+1} - tau_k <= h c margin(tau_{k+1})``, i.e. ``margin(tau) - (tau - tau_k) / (c h) >= 0``,

        for the largest ``tau`` the search finds in ``[tau_k, tau_k + h (2T - tau_k)]`` (the rate cap
        of eq. (19), clipped to ``2T``), while the state is in the tube (``V <= d`` at the sample;
        outside it the reference waits, as eq. (19)'s rate is 0).  The candidates are a ladder: the
        top, then the step halved, ``tries`` rungs at most, tried from the top.  The highest rung
        that passes wins when it is the top; otherwise the bracket between it and the rung above
        (``[tau_k, the lowest rung]`` when none passes and ``tau_k`` does) is narrowed by regula
        falsi (Anderson-Bjorck) to a relative width of ``REFINE_TOL`` (at most ``REFINE``
        evaluations), keeping its passing end.  The test need not be monotone in ``tau``: past a
        corner of the path the reference can come back near the robot, so the rung, not the first
        root above ``tau_k``, picks the bracket (on the paper's double integrator at ``dt = 0.05``
        inside ``|u_i| <= 5``: about six evaluations of ``margin`` a step with ``bound``, thirteen
        without).  Every returned ``tau`` passes
        ``margin >= (tau - tau_k) / (c h) >= 0``, so the guarantee is that of the test
        ``V <= d_h`` at the next sample; ``tau_k`` when ``tau_k`` itself fails it.

        ``bound(deltas)`` (optional) gives upper bounds on ``margin(tau_k + delta)`` for an array of
        offsets (the level's :meth:`~mininav.core.safety.SafeLevel.upper_along`, as ``V >= 0``), or
        ``bound`` is a float that bounds every margin (a level's constant box cap,
        :attr:`~mininav.core.safety.BoxCappedLevel.constant_cap`): a
        rung whose bound is below its linear term fails for sure and is skipped without an
        evaluation (with a relative slack of 1e-9 against rounding), the same rungs fail, and the
        answer is the same; its value is computed only when it brackets the root.

        Why not eq. (19) at the sample (forward Euler, the top ``tau_k + h c (d - V)``): the test at
        the next sample then lands ``tau_{k+1}`` on the tube's edge, ``V = d_h``, where the next
        forward rate is 0, so the reference moved every other sample and the input reversed
        direction at each (on the paper's double integrator at ``dt = 0.1`` inside ``|u_i| <= 3``:
        a reversal at nearly every sample, ``tests/test_chatter.py``).  The backward step leaves
        the margin ``(tau_{k+1} - tau_k) / (c h)`` that keeps the reference moving.

        With ``accept`` (a bool test, kept for users' own tests): the forward-Euler step, the largest
        ``tau`` in ``[tau_k, tau_k + h c (d - V)]`` that passes, by halving the step (``tries``
        times at most) and bisecting between the first passed and the
        last failed candidate.  Only tested candidates are returned.
        """
        if (accept is None) == (margin is None):
            raise InvalidArgumentError("Governor.step needs exactly one of accept= and margin=")
        if accept is not None:
            return self._step_forward(tau, V, d, h, accept, tries)
        if not V <= d:  # outside the tube (or NaN): the reference waits
            return tau
        cap = self._2T - tau
        top = self.advance(tau, cap if cap > 0.0 else 0.0, h)
        if not top > tau:
            return tau
        lead = 1.0 / (self.c * h)

        def test(tc: float) -> float:
            return margin(tc) - (tc - tau) * lead

        ub = None
        if isinstance(bound, (float, int)):  # one bound for every rung: those above its reach fail for sure
            reach = bound * (1.0 + 1e-9) + 1e-12  # _fails_surely(bound, need) is reach < need
        else:
            reach = math.inf
            if bound is not None:  # the bounds of the whole ladder, in one call
                ladder = [top]
                for _ in range(tries - 1):
                    cand = tau + 0.5 * (ladder[-1] - tau)
                    if not cand > tau:
                        break
                    ladder.append(cand)
                ub = np.asarray(bound(np.array(ladder) - tau), dtype=float).tolist()
        hi, g_hi = math.nan, math.nan
        g_hi_known = True  # False: hi failed for sure, without an evaluation
        cand = top  # the top, then the step halved while it stays above tau_k
        for i in range(tries):  # from the top until a rung passes
            if i:
                cand = tau + 0.5 * (cand - tau)
                if not cand > tau:
                    break
            need = (cand - tau) * lead
            if reach < need or (ub is not None and _fails_surely(ub[i], need)):
                hi, g_hi_known = cand, False  # its value only if it brackets the root
                continue
            g = margin(cand) - need  # test(cand)
            if g >= 0.0:
                if cand == top:
                    return cand
                return _refine(cand, g, hi, g_hi if g_hi_known else test(hi), test)
            hi, g_hi, g_hi_known = cand, g, True
        if not g_hi_known:
            g_hi = test(hi)
        g_lo = margin(tau)  # none passed: the bracket [tau_k, the smallest failed candidate]
        return _refine(tau, g_lo, hi, g_hi, test) if g_lo >= 0.0 else tau

    def step_batch(self, Tau, V, D, h: float, margin, bound=None, lengths=None) -> np.ndarray:
        """:meth:`step` (with ``margin=``) per row: ``tau_{k+1}`` for N robots, one masked loop.

        ``margin(rows, Tc)`` gives the margins of the rows ``rows`` (an index array) at the
        candidates ``Tc`` (same length); a row whose state is not finite should give NaN (it then
        keeps ``tau_k``, as it fails every test).  ``bound(deltas, rows)`` (optional, or a float for
        every row) bounds the margins from above, as :meth:`step`'s ``bound`` does per row.  Row by row
        the steps are those of :meth:`step`.  ``lengths`` (N,): each row's own ``T`` (robots on paths
        of their own, with this governor's gain); default this governor's.
        """
        Tau = np.asarray(Tau, dtype=float)
        N = Tau.shape[0]
        lead = 1.0 / (self.c * h)
        two_T = self._2T if lengths is None else 2.0 * np.asarray(lengths, dtype=float)
        top = self.advance(Tau, np.maximum(two_T - Tau, 0.0), h, lengths)
        live = (np.asarray(V) <= D) & (top > Tau)

        def test(rows, tc):
            return margin(rows, tc) - (tc - Tau[rows]) * lead

        lo, hi = Tau.copy(), np.full(N, np.nan)
        g_lo, g_hi = np.full(N, np.nan), np.full(N, np.nan)
        cand = top.copy()
        pending = live.copy()
        unknown = np.zeros(N, dtype=bool)  # hi failed for sure, without an evaluation
        left = np.full(N, TRIES)  # the rungs each row may still try
        if isinstance(bound, (float, int)):  # skip the rungs above the bound's reach, for every row at once
            reach = bound * (1.0 + 1e-9) + 1e-12  # _fails_surely(bound, need) is reach < need
            for _ in range(TRIES):
                sure = pending & (reach < (cand - Tau) * lead)
                if not sure.any():
                    break
                hi[sure], g_hi[sure], unknown[sure] = cand[sure], np.nan, True
                left -= sure
                cand = np.where(sure, Tau + 0.5 * (cand - Tau), cand)
                pending &= (cand > Tau) & (left > 0)
            bound = None  # the rungs below the reach are below it all the way down
        for _ in range(TRIES):  # halve the step until a candidate passes
            p = p_all = np.flatnonzero(pending)
            if not len(p):
                break
            if bound is not None:
                ub = np.asarray(bound(cand[p] - Tau[p], p), dtype=float)
                sure = _fails_surely(ub, (cand[p] - Tau[p]) * lead)
                s_ = p[sure]
                hi[s_], g_hi[s_], unknown[s_] = cand[s_], np.nan, True
                p = p[~sure]
            g = test(p, cand[p]) if len(p) else np.zeros(0)
            acc = g >= 0.0
            unknown[p[~acc]] = False  # a rung that failed on evaluation is the new hi
            lo[p[acc]], g_lo[p[acc]] = cand[p[acc]], g[acc]
            hi[p[~acc]], g_hi[p[~acc]] = cand[p[~acc]], g[~acc]
            pending[p[acc]] = False
            won = p[acc]
            live[won[cand[won] == top[won]]] = False  # the top passed: no bracket to narrow
            cand = np.where(pending, Tau + 0.5 * (cand - Tau), cand)
            pending &= cand > Tau
            left[p_all] -= 1  # the rows tried this round used a rung of their budget
            pending &= left > 0
        q = np.flatnonzero(live & unknown & ~np.isnan(hi))  # the skipped rungs that bracket a root
        if len(q):
            g_hi[q] = test(q, hi[q])
        p = np.flatnonzero(live & np.isnan(g_lo))  # none passed: [tau_k, the smallest failed candidate]
        if len(p):
            g_lo[p] = margin(p, Tau[p])
            live[p[~(g_lo[p] >= 0.0)]] = False
        _refine_batch(lo, g_lo, hi, g_hi, live, test)
        return lo

    def _step_forward(self, tau: float, V: float, d: float, h: float, accept, tries: int) -> float:
        """The forward-Euler step with a bool test (see :meth:`step`)."""
        top = self.advance(tau, self.rate(V, d, tau), h)
        cand = top
        for _ in range(tries):
            if cand <= tau:
                break
            if accept(cand):
                if cand == top:
                    return cand
                return _bisect(cand, tau + 2.0 * (cand - tau), accept)
            cand = tau + 0.5 * (cand - tau)
        return tau

    def advance(self, tau, tau_dot: float, h, lengths=None):
        """``tau`` after holding the rate ``tau_dot`` for ``h`` seconds, clipped to ``[0, 2T]`` (Remark 4).

        The one place where ``tau`` is advanced and clipped.  Eq. (19) caps
        the rate at ``2T - tau``, so a held rate overshoots ``2T`` only when
        ``h > 1`` s; the clip keeps Remark 4's ``tau in [0, 2T]``.  Scalars give a float; any of
        ``tau``, ``tau_dot`` and ``h`` may be an array (N robots, or the offsets inside one hold),
        giving an array, element by element the scalar answer.  ``lengths`` (an array): each row's own
        ``T``, clipping row ``i`` to ``[0, 2 T_i]`` (robots on paths of their own).
        """
        if type(h) in _SCALARS and type(tau) in _SCALARS and type(tau_dot) in _SCALARS and lengths is None:
            t = tau + tau_dot * h
            return self._2T if t > self._2T else (t if t > 0.0 else 0.0)
        two_T = self._2T if lengths is None else 2.0 * np.asarray(lengths, dtype=float)
        return np.clip(np.asarray(tau, dtype=float) + np.asarray(tau_dot, dtype=float) * h, 0.0, two_T)
