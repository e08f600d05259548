"""Argument checks shared by the public boundaries.

Each helper names the argument in its message, says what was wrong and what
is accepted, and never modifies the caller's data.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import InvalidArgumentError

_F64 = np.dtype(np.float64)


def as_float_array(name: str, value: Any, kind: str = "array") -> np.ndarray:
    """``value`` as a float64 array; complex or non-numeric values raise, naming ``name``."""
    if np.iscomplexobj(value):
        raise InvalidArgumentError(f"{name} must be real (float64), got a complex {kind}")
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(
            f"{name} must be a numeric {kind}, got {type(value).__name__}: {exc}"
        ) from None


def per_entry(name: str, value: Any, n: int, each: str, *, zero: bool = False) -> np.ndarray:
    """``value`` as ``n`` finite floats, one per ``each`` (a number broadcasts), ``> 0`` (``>= 0``
    with ``zero``, a speed bound); a copy.  A string, bytes or a bool is refused, not converted."""
    v = as_float_array(name, value)  # a non-numeric string raises here, naming the argument
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise InvalidArgumentError(
            f"{name} must be a number or an array ({n},), one per {each}, got {value!r}"
        )
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape != (n,):
        raise InvalidArgumentError(
            f"{name} must be a number or have one entry per {each}, shape ({n},), got shape {v.shape}"
        )
    ok = np.isfinite(v) & ((v >= 0) if zero else (v > 0))
    if not np.all(ok):
        bad = int(np.flatnonzero(~ok)[0])
        what = ">= 0 (a speed bound)" if zero else "> 0"
        raise InvalidArgumentError(f"{name} must be finite and {what}, got {name}[{bad}] = {float(v[bad])!r}")
    return v.copy()


def as_vector(name: str, value: Any, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float64 array (a copy when converted).

    A float64 array of the right shape is returned as is (it is never
    modified), after a cheap finiteness check: this is the hot path of a
    control loop.

    Raises
    ------
    InvalidArgumentError
        If ``value`` is not numeric, not 1-D (scalars are accepted when
        ``size == 1``), has the wrong length, or holds NaN or inf.
    """
    if (
        type(value) is np.ndarray
        and value.dtype is _F64
        and value.ndim == 1
        and (size is None or value.shape[0] == size)
    ):
        # Python's sum of the floats is cheaper than a numpy product on the short vectors of a
        # control loop; a NaN or an infinity makes it non-finite (a mere overflow of a finite
        # vector only sends it to the full check below).
        if math.isfinite(sum(value.tolist())):
            return value
    arr = as_float_array(name, value)
    if arr.ndim == 0 and size == 1:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        expected = f"shape ({size},)" if size is not None else "a 1-D array"
        raise InvalidArgumentError(f"{name} must be {expected}, got shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise InvalidArgumentError(f"{name} must have length {size}, got length {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def as_matrix(name: str, value: Any, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Return ``value`` as a finite 2-D float64 array of the given shape (None: any)."""
    arr = as_float_array(name, value, "matrix")
    if arr.ndim != 2 or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)):
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
        raise InvalidArgumentError(f"{name} must have shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(f"{name} must be finite")
    return arr


def _as_float(name: str, value: Any) -> float:
    """``float(value)``, refusing a string, bytes or a bool, which ``float`` would convert
    (``float("10")`` is 10.0, ``float(True)`` 1.0): the conversion every numeric check here shares."""
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise InvalidArgumentError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{name} must be a real number, got {value!r}") from None


def positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float that is > 0 (or >= 0 with ``allow_zero``)."""
    v = _as_float(name, value)
    ok = v >= 0.0 if allow_zero else v > 0.0
    if not math.isfinite(v) or not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidArgumentError(f"{name} must be a finite number {bound}, got {value!r}")
    return v


def real(name: str, value: Any, unit: str = "") -> float:
    """``value`` as a float, refusing what only converts to one: a string, bytes or a bool.

    Stricter than :func:`positive`'s conversion (which refuses those too): it
    also refuses a 1-element array, so a public argument of simulate or
    simulate_batch goes through it first.  Accepted: Python and numpy real numbers,
    and 0-d numeric arrays.  ``unit`` (e.g. ``"s"``) is named in the message.
    """
    ok = isinstance(value, numbers.Real) or (
        isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"
    )
    if not ok or isinstance(value, (bool, np.bool_)):
        what = f" [{unit}]" if unit else ""
        raise InvalidArgumentError(
            f"{name} must be a real number{what}, got {type(value).__name__} {value!r}"
        )
    return float(value)


def in_range(name: str, value: Any, low: float, high: float, *, low_open: bool = True) -> float:
    """Return ``value`` as a float in ``(low, high]`` (or ``[low, high]``)."""
    v = _as_float(name, value)
    ok = (v > low if low_open else v >= low) and v <= high
    if not math.isfinite(v) or not ok:
        lb = "(" if low_open else "["
        raise InvalidArgumentError(f"{name} must lie in {lb}{low}, {high}], got {value!r}")
    return v


def positive_definite(name: str, matrix: np.ndarray, *, semi: bool = False) -> np.ndarray:
    """Check that a square matrix is symmetric and positive (semi-)definite."""
    if matrix.shape[0] != matrix.shape[1]:
        raise InvalidArgumentError(f"{name} must be square, got shape {matrix.shape}")
    if not np.allclose(matrix, matrix.T, rtol=1e-10, atol=1e-12):
        raise InvalidArgumentError(f"{name} must be symmetric")
    eig = np.linalg.eigvalsh(matrix)
    if (eig.min() < -1e-12 * max(1.0, eig.max())) if semi else (eig.min() <= 0.0):
        kind = "positive semidefinite" if semi else "positive definite"
        raise InvalidArgumentError(f"{name} must be {kind}, got smallest eigenvalue {eig.min():.6g}")
    return matrix


def check_tau(tau: Any, name: str = "tau") -> float:
    """The path parameter as a finite float ``>= 0``."""
    tau = _as_float(name, tau)
    if not math.isfinite(tau) or tau < 0.0:
        raise InvalidArgumentError(f"{name} must be finite and >= 0 (the path parameter), got {tau!r}")
    return tau


def check_time(t: Any, name: str = "t") -> float:
    """A time [s] as a finite float."""
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f"{name} must be a real number (time in s), got {t!r}") from None
    if not math.isfinite(t):
        raise InvalidArgumentError(f"{name} must be finite (time in s), got {t!r}")
    return t


def inherits(obj: Any, cls: type, *names: str) -> bool:
    """True when ``obj`` is a ``cls`` whose methods ``names`` are ``cls``'s own, not overridden.

    A shipped model's batched maths may serve a subclass only when the subclass
    keeps the scalar maths it vectorizes.
    """
    t = type(obj)
    return isinstance(obj, cls) and all(getattr(t, n) is getattr(cls, n) for n in names)
