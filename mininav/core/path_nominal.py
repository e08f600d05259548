"""Nominal controllers shipped for users who have none: a path follower built on the certificate.

:class:`PathNominal` is the certificate's explicit law ``u_ze(x)`` (Assumption 2) aimed at a
*carrot*: the path's point a lookahead ahead of the robot's projection onto the path (pure
pursuit).  It ignores the obstacles; wrap it in a :class:`~mininav.PathFollowingController`
with a QP (``solver="osqp"``, ...) and the filter of Remark 5 keeps it in the safe tube.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_float_array, positive
from ..errors import InvalidArgumentError
from ..filter.qp import parse_bounds
from ..geometry import Path

__all__ = ["PathNominal"]


class PathNominal:
    """The explicit law aimed ahead along the path: ``nu(t, x) = u_ze(x)`` with ``ze`` the carrot.

    With ``z = h(x)`` the robot's output, ``s_p = argmin_t |s(t) - z|`` its projection onto the
    path (:meth:`mininav.Path.project`) and ``L`` the lookahead, the carrot is
    ``ze = s(min(s_p + L, T))`` (Def. 1: the path ends at ``s*``), and the nominal is the
    certificate's law toward it, ``u_ze(x)`` of Assumption 2: for the double integrator's LQR pair
    ``u = K (x - [ze, 0])`` (Example 3), a PD toward the carrot; for the unicycles their laws
    (13) and (E5).  Near the end the carrot is ``s*`` itself, so the robot converges to ``s*``
    under the law's own guarantee.

    It is a nominal: it ignores the obstacles and ``tau``.  It takes one state, ``nu(t, x)`` with
    ``x`` (n,) returning (m,), or N states, ``nu(t, X)`` with ``X`` (N, n) returning (N, m), so it
    serves :meth:`~mininav.PathFollowingController.step_batch` and
    :func:`~mininav.simulate_batch` with ``nominal_batched=True``.

    Parameters
    ----------
    system : ControlAffineSystem
        The system; its output ``z = h(x)`` lives where the path does.
    path : Path
        The path to follow.
    certificate : Certificate, optional
        Whose explicit law to aim; None: the system's default certified pair.
    lookahead : float
        ``L`` [output units, m], > 0 (default 1.0).  Larger: faster along straight stretches,
        wider cuts at the corners.
    bounds : (lb, ub), optional
        Actuator limits: each a number or an array of length m.  The output is saturated to the
        box componentwise (``np.clip``).  None (default): not saturated.

    Raises
    ------
    InvalidArgumentError
        A bad argument; the message names it.
    """

    def __init__(self, system, path, certificate=None, *, lookahead: float = 1.0, bounds=None) -> None:
        if not hasattr(system, "lie_derivatives") or not hasattr(system, "h_batch"):
            raise InvalidArgumentError(
                f"system must be a mininav.ControlAffineSystem, got {type(system).__name__}"
            )
        if not isinstance(path, Path):
            raise InvalidArgumentError(f"path must be a mininav.Path, got {type(path).__name__}")
        if path.dim != system.p:
            raise InvalidArgumentError(
                f"path lives in R^{path.dim}, but the system's output z is in R^{system.p}"
            )
        cert = system.default_certificate() if certificate is None else certificate
        if not callable(getattr(cert, "evaluate", None)):
            raise InvalidArgumentError(
                f"certificate must be a mininav.Certificate or None, got {type(certificate).__name__}"
            )
        if cert.system is not None and cert.system.n != system.n:
            raise InvalidArgumentError(
                f"certificate is for a system with n={cert.system.n}, got system with n={system.n}"
            )
        self.system = system
        self.path = path
        self.certificate = cert
        #: The lookahead ``L`` [m].
        self.lookahead = positive("lookahead", lookahead)
        #: The box ``(lb, ub)`` the output is saturated to, or None.
        self.bounds = None if bounds is None else parse_bounds(bounds, system.m)

    def carrot(self, z):
        """The carrot ``s(min(s_p(z) + L, T))`` for one output (p,) or N outputs (N, p)."""
        return self.path(self.path.project(z) + self.lookahead)

    def __call__(self, t, x):
        """``u_ze(x)`` toward the carrot: ``x`` (n,) gives (m,), ``X`` (N, n) gives (N, m), row by row."""
        X = as_float_array("x", x)
        n = self.system.n
        if X.ndim == 1 and X.shape[0] == n:
            ze = self.carrot(self.system.h(X))
            u = np.asarray(self.certificate.evaluate(X, ze)[2], dtype=float)
        elif X.ndim == 2 and X.shape[1] == n:
            Ze = self.carrot(self.system.h_batch(X)).reshape(len(X), self.path.dim)
            u = np.asarray(self.certificate.evaluate_batch(X, Ze)[2], dtype=float)
        else:
            raise InvalidArgumentError(f"x must have shape ({n},) or (N, {n}), got shape {X.shape}")
        if self.bounds is not None:
            u = np.clip(u, *self.bounds)
        return u

    def __repr__(self) -> str:
        return (
            f"PathNominal({type(self.system).__name__}, lookahead={self.lookahead:g}, "
            f"bounds={'None' if self.bounds is None else 'box'})"
        )
