"""The nominal controller ``nu(t, x)``, checked: the stage between the governor and the filter (Remark 5).

:class:`CheckedNominal` calls the user's nominal for one state (``__call__``)
or for N states (:meth:`CheckedNominal.batch`) and owns what the controller
promises about it: an exception, a non-finite output or an overflowing one
(``|nu| > NU_OVERFLOW max(1, |u_ze(x)|)``) falls back to the explicit law with
a reason code (``"nominal_raised"``, ``"nominal_nonfinite"``), or raises in
strict mode; an output of the wrong shape always raises.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from ..errors import InvalidArgumentError, MininavWarning
from ..filter.rows import NU_OVERFLOW, reason_text

__all__ = ["CheckedNominal", "check_signature", "overflow_detail"]

_F64 = np.dtype(np.float64)


def _rownorm(A: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", A, A))


def overflow_detail(size: float) -> str:
    """The fallback's detail for a nominal of size ``|nu|`` over the overflow bound."""
    return f"{reason_text('nominal_nonfinite')}: |nu| = {size:.3g} > 1e15 max(1, |u_ze(x)|)"


def check_signature(nominal, n: int) -> None:
    """Refuse a nominal that cannot be called as ``nominal(t, x)`` (it would fail at every step).

    Callables without an introspectable signature (builtins, some C extensions) are accepted: their
    first call tells.  ``functools.partial``, bound methods, callable objects and ``*args`` work.
    """
    try:
        sig = inspect.signature(nominal)
    except (TypeError, ValueError):
        return
    try:
        sig.bind(0.0, np.zeros(n))
    except TypeError as exc:
        name = getattr(nominal, "__name__", None) or type(nominal).__name__
        raise InvalidArgumentError(
            f"nominal must be callable as nominal(t, x) -> u (t the time in s, x the state, as "
            f"python-control and scipy call controllers), got {name}{sig}: {exc}; "
            "for a policy of the state alone, pass lambda t, x: policy(x)"
        ) from None


class CheckedNominal:
    """``nu(t, x)`` with its failures turned into fallbacks (or errors, ``strict``).

    Parameters
    ----------
    nominal : callable
        ``nu(t, x) -> (m,)``; with ``batched``, also ``nu(t, X) -> (N, m)``.
    m : int
        The input's length.
    strict : bool
        True: an exception or a non-finite or overflowing output raises.
    batched : bool
        True: :meth:`batch` calls ``nominal(t, X)`` once; False: once per row, with a warning.
    """

    def __init__(self, nominal, m: int, strict: bool = False, batched: bool = False) -> None:
        self.nominal = nominal
        self.m = int(m)
        self.strict = bool(strict)
        self.batched = bool(batched)
        self._shape = (self.m,)

    def __call__(self, t, x, u_ze):
        """``(nu, code, detail)``: the checked nominal at one state; on a failure ``nu = u_ze``."""
        try:
            raw = self.nominal(t, x)
        except Exception as exc:
            if self.strict:
                raise
            return u_ze, "nominal_raised", reason_text("nominal_raised", exc=f"{type(exc).__name__}: {exc}")
        if type(raw) is np.ndarray and raw.dtype is _F64 and raw.shape == self._shape:
            if math.hypot(*raw.tolist()) <= NU_OVERFLOW:  # finite and small (NaN and inf fail it)
                return raw, None, None
            nu = raw
        else:
            try:
                nu = np.asarray(raw, dtype=float)
            except (TypeError, ValueError):
                raise InvalidArgumentError(
                    f"nominal(t, x) must return a numeric input of shape ({self.m},), "
                    f"got {type(raw).__name__}"
                ) from None
        if nu.shape != self._shape:
            if nu.size != self.m or nu.dtype == object:
                raise InvalidArgumentError(
                    f"nominal(t, x) must return an input of shape ({self.m},), got shape {np.shape(raw)}"
                )
            nu = nu.reshape(-1)
        nl = nu.tolist()
        if not all(map(math.isfinite, nl)):
            if self.strict:
                raise InvalidArgumentError(f"nominal(t, x) returned a non-finite input {nl}")
            return u_ze, "nominal_nonfinite", reason_text("nominal_nonfinite")
        size = math.hypot(*nl)
        if not (size <= NU_OVERFLOW or size <= NU_OVERFLOW * max(1.0, math.hypot(*u_ze.tolist()))):
            if self.strict:
                raise InvalidArgumentError(
                    f"nominal(t, x) returned an overflowing input {nl}: larger than 1e15 max(1, |u_ze(x)|)"
                )
            return u_ze, "nominal_nonfinite", overflow_detail(size)
        return nu, None, None

    def batch(self, t, X, Uze):
        """The checked nominal per row: ``(Nu, codes, details, vectorized)``; failed rows hold ``u_ze``.

        Row by row the answers, codes and details are those of ``__call__``.
        """
        N, m = X.shape[0], self.m
        codes = np.full(N, None, dtype=object)
        details = np.full(N, None, dtype=object)
        if not self.batched:
            import warnings

            warnings.warn(
                "step_batch: the nominal is per state (nominal(t, x)), so it is called once per row; "
                "give nominal_batched=True with a nominal that takes (t, X) (N, n) -> (N, m) to batch it",
                MininavWarning,
                stacklevel=4,
            )
            Nu = np.empty((N, m))
            for i in range(N):
                Nu[i], codes[i], details[i] = self(t, X[i], Uze[i])
            return Nu, codes, details, False
        try:
            raw = self.nominal(t, X)
        except Exception as exc:
            if self.strict:
                raise
            codes[:] = "nominal_raised"
            details[:] = reason_text("nominal_raised", exc=f"{type(exc).__name__}: {exc}")
            return Uze.copy(), codes, details, True
        try:
            Nu = np.array(raw, dtype=float)
        except (TypeError, ValueError):
            raise InvalidArgumentError(
                f"nominal(t, X) must return a numeric array of shape ({N}, {m}), got {type(raw).__name__}"
            ) from None
        if Nu.shape != (N, m):
            raise InvalidArgumentError(
                f"nominal(t, X) (nominal_batched=True) must return shape ({N}, {m}), got {Nu.shape}"
            )
        Nu, codes, details = self.check_rows(Nu, Uze)
        return Nu, codes, details, True

    def check_rows(self, Nu: np.ndarray, Uze: np.ndarray):
        """The check of :meth:`batch` on given nominal rows ``Nu`` (N, m), a copy: ``(Nu, codes,
        details)``, the failed rows (non-finite, or larger than ``NU_OVERFLOW max(1, |u_ze|)``) holding
        ``u_ze`` with their codes and details (``strict``: raises instead)."""
        N = Nu.shape[0]
        Nu = np.array(Nu, dtype=float)
        codes = np.full(N, None, dtype=object)
        details = np.full(N, None, dtype=object)
        with np.errstate(over="ignore", invalid="ignore"):
            size = _rownorm(Nu)
            finite = np.all(np.isfinite(Nu), axis=1)
            small = (size <= NU_OVERFLOW) | (size <= NU_OVERFLOW * np.maximum(1.0, _rownorm(Uze)))
        bad = ~(finite & small)
        if bad.any():
            if self.strict:
                first = int(np.flatnonzero(bad)[0])
                raise InvalidArgumentError(
                    f"nominal(t, X) returned a non-finite or overflowing input in row {first}"
                )
            for i in np.flatnonzero(bad).tolist():
                codes[i] = "nominal_nonfinite"
                details[i] = overflow_detail(size[i]) if finite[i] else reason_text("nominal_nonfinite")
            Nu[bad] = Uze[bad]
        return Nu, codes, details
