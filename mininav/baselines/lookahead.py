"""The CBF-QP baseline for the extended unicycle, on a look-ahead point (near-identity diffeomorphism).

For ``x = [p, theta, v, w]``, ``u = [a, q]`` and a look-ahead ``l > 0``, the point
``z_l = p + l e`` (``e = (cos theta, sin theta)``, ``e_perp = (-sin theta, cos theta)``) has
relative degree 2 with an invertible decoupling matrix::

    z_l'  = v e + l w e_perp
    z_l'' = M u + b,   M = [e, l e_perp],   b = v w e_perp - l w^2 e

so it is handled as the double integrator of :mod:`mininav.baselines.cbf_qp`: one high-order
barrier per circle, on the circle grown by ``l`` (``h_i = |z_l - c_i|^2 - (r_i + l)^2``; then
``|p - c_i| >= |z_l - c_i| - l >= r_i``), the row ``psi_i' + a2 psi_i >= 0``::

    -2 (z_l - c_i)' M u  <=  2 |z_l'|^2 + 2 (z_l - c_i)' b + (a1 + a2) h_i' + a1 a2 h_i

and the PD ``z_l'' = -kp (z_l - goal) - kd z_l'`` mapped to ``u = M^-1 (z_l'' - b)`` as the nominal,
with the box on ``u = [a, q]`` itself.  The look-ahead point, not the body, converges to the
goal: the body stops within ``l`` of it.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import positive
from ..errors import InvalidArgumentError
from ..geometry.circles import Circles
from ..model.systems import ExtendedUnicycle
from .cbf_qp import CBFQP

__all__ = ["LookaheadCBFQP"]


class LookaheadCBFQP(CBFQP):
    """CBF-QP for the extended unicycle among circles in the plane, on the look-ahead point.

    Parameters
    ----------
    obstacles : Circles
        Circles in the plane.
    goal : array (2,)
        Where the PD drives the look-ahead point.
    lookahead : float
        ``l`` [m], > 0.
    bounds : (lb, ub)
        The box on ``u = [a, q]`` ([m/s^2], [rad/s^2]).
    kp, kd, a1, a2, solver, solver_options
        As for :class:`CBFQP`, on the look-ahead point.
    """

    def __init__(
        self,
        obstacles: Circles,
        goal,
        *,
        lookahead: float = 0.2,
        bounds=(-5.0, 5.0),
        kp: float = 1.0,
        kd: float = 2.0,
        a1: float = 1.0,
        a2: float = 1.0,
        solver: str = "osqp",
        solver_options: dict | None = None,
    ) -> None:
        if isinstance(obstacles, Circles) and obstacles.dim != 2:
            raise InvalidArgumentError(
                f"obstacles must be circles in the plane, got dimension {obstacles.dim}"
            )
        super().__init__(
            obstacles, goal, bounds=bounds, kp=kp, kd=kd, a1=a1, a2=a2, solver=solver,
            solver_options=solver_options,
        )  # fmt: skip
        self.lookahead = positive("lookahead", lookahead)
        self.system = ExtendedUnicycle()
        self._n = 5

    def _frame(self, x):
        c, s = math.cos(x[2]), math.sin(x[2])
        e, ep = np.array([c, s]), np.array([-s, c])
        v, w, ll = x[3], x[4], self.lookahead
        zl = x[:2] + ll * e
        zd = v * e + ll * w * ep
        M = np.column_stack([e, ll * ep])
        b = v * w * ep - ll * w * w * e
        return zl, zd, M, b, e, ep

    def point(self, x) -> np.ndarray:
        """The look-ahead point ``z_l = p + l e``."""
        return self._frame(np.asarray(x, dtype=float))[0]

    def rows(self, x):
        """``(G, h, scale)``: the CBF rows ``G u <= h`` at ``x`` (module docstring), each row normalized."""
        zl, zd, M, b, _, _ = self._frame(np.asarray(x, dtype=float))
        dp = zl - self.centers
        R = self.radii + self.lookahead
        h = np.einsum("ij,ij->i", dp, dp) - R * R
        hdot = 2.0 * (dp @ zd)
        rhs = 2.0 * float(zd @ zd) + 2.0 * (dp @ b) + (self.a1 + self.a2) * hdot + self.a1 * self.a2 * h
        G = -2.0 * dp @ M
        scale = np.maximum(np.linalg.norm(G, axis=1), 1e-12)
        return G / scale[:, None], rhs / scale, scale

    def nominal(self, x) -> np.ndarray:
        """The PD on the look-ahead point, ``u = M^-1 (-kp (z_l - goal) - kd z_l' - b)``."""
        zl, zd, _, b, e, ep = self._frame(np.asarray(x, dtype=float))
        mu = -self.kp * (zl - self.goal) - self.kd * zd - b
        return np.array([e @ mu, (ep @ mu) / self.lookahead])

    def brake(self, x) -> np.ndarray:
        """``clip(-kd [v, w])``."""
        return np.clip(-self.kd * np.asarray(x[3:5], dtype=float), self.lb, self.ub)
