"""The CLF row and the post-solve check, written once for the per-state and the batched filter.

At a state ``x`` with ``L_f V = <grad V, f(x)>`` and ``L_g V = grad V' g(x)``,
the row of Remark 5 is ``L_g V u <= b`` with ``b = relax - alpha3 - L_f V``
(``relax >= 0`` is the controller's floor near ``V = 0``).  The functions here
are plain arithmetic, so the same code serves Python floats (one state, the
hot path) and numpy arrays (one row per state).
"""

from __future__ import annotations

from ..info import REASONS

__all__ = [
    "NU_OVERFLOW",
    "DEGENERATE_RTOL",
    "REASON_DETAIL",
    "decay_sigma",
    "degenerate",
    "overflows",
    "row_rhs",
    "tolerance",
    "vacuous",
    "reason_text",
]

#: An input larger than ``NU_OVERFLOW max(1, |u_ze(x)|)`` is treated like NaN: a nominal of that size
#: falls back (``"nominal_nonfinite"``), and so does a filter answer (``"solution_nonfinite"``).
NU_OVERFLOW = 1e15

#: The row ``L_g V u <= b`` is degenerate when its input term, at the QP's own input size
#: ``|nu| + |u_ze|``, is below this fraction of the row's other terms: there ``L_g V`` cannot be told
#: from the rounding of the gradient (about 1e-16 of it), and dividing by ``|L_g V|^2`` would return
#: an input of 1e15 or more.  A constant far above rounding (4500 eps) and far below ``rtol``.
DEGENERATE_RTOL = 1e-12

#: The detail of each fallback code (:data:`mininav.info.REASONS`), with the numbers of the step.
REASON_DETAIL: dict[str, str] = {
    "nominal_raised": "nominal raised {exc}",
    "nominal_nonfinite": "nominal returned a non-finite or overflowing input",
    "alpha3_raised": "alpha3 raised {exc}",
    "row_nonfinite": "non-finite CLF row (L_fV = {Lf:.3g}, |L_gV| = {na:.3g}, alpha3 = {alpha:.3g})",
    "row_infeasible": "L_g V = 0 and the decay alpha3 cannot be met by any input (b = {b:.3g})",
    "solver_raised": "solver raised {exc}",
    "time_limit": "time limit exceeded ({dt:.3g} s > {limit:.3g} s)",
    "bad_result": "solver returned {kind}, not a BackendResult",
    "no_solution": "no solution (status {status})",
    "misshapen": "misshapen solution {y!r} (expected {k} numbers)",
    "solution_nonfinite": "non-finite or overflowing solution u = {u}, slack = {slack}",
    "solver_status": "solver status {status}",
    "row_violated": "CLF row violated by {residual:.3g} (tolerance {tol:.3g})",
    "bounds_violated": "input bounds violated: u = {u}",
    "negative_slack": "negative slack {slack:.3g}",
    "hold_check_failed": "held interval check failed: {detail}",
}
assert REASON_DETAIL.keys() == REASONS.keys()


def reason_text(code: str, **values) -> str:
    """The detail of a fallback: the template of ``code`` filled with the step's numbers."""
    return REASON_DETAIL[code].format(**values)


def decay_sigma(sigma, Lf, lg_uze):
    """``alpha3 = sigma * (-<grad V, f(x, u_ze(x))>)``: a fraction of the explicit law's decrease (NOTES)."""
    return sigma * -(Lf + lg_uze)


def row_rhs(alpha, Lf, relax):
    """``(b, scale)``: the row's right side ``relax - alpha3 - L_f V`` and the size of its terms."""
    return relax - alpha - Lf, abs(alpha) + abs(Lf) + relax


def degenerate(na, size, scale):
    """The row ``L_g V u <= b`` does not see the input: ``|L_g V| size <= DEGENERATE_RTOL scale``.

    ``na = |L_g V|``, ``size = |nu| + |u_ze|`` (the QP's own input size) and ``scale`` the size of
    the row's other terms (:func:`row_rhs`).  Scale-aware, so a gradient that a library's rounding
    leaves at 2e-16 instead of 0 is degenerate exactly as an exact zero is; ``na = 0`` always is.
    The same rule serves one state (floats) and N rows (arrays).
    """
    return na * size <= DEGENERATE_RTOL * scale


def overflows(unorm, uze_norm):
    """``|u| > NU_OVERFLOW max(1, |u_ze|)``, or not finite: an input no actuator means (like NaN)."""
    return not unorm <= NU_OVERFLOW * max(1.0, uze_norm)


def vacuous(b, rtol, scale):
    """With ``L_g V = 0`` the row ``0 u <= b`` holds for every input (to ``rtol``), or for none."""
    return b >= -rtol * scale


def tolerance(rtol, scale, inv_na, unorm, bh, nnorm):
    """How far past the normalized row ``a'u <= bh`` an answer may lie.

    Relative to the row's terms and to the QP's own scale ``|nu|``: an
    iterative solver's error is relative to its data, and ``|u| << |nu|``
    happens (``nu`` nearly opposite ``a``).
    """
    return rtol * (scale * inv_na + unorm + abs(bh) + nnorm)
