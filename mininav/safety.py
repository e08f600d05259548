"""The safe level ``d(x, z_e)`` taken from the obstacle boundaries (eqs. 23-30).

``d`` is the largest sublevel value such that the projected sublevel set
``{q : eta_ze(q) <= d}`` does not reach an obstacle (Def. 2).  Three
implementations:

* :class:`RadialLevel` - exact, ``d = g(dist(z_e, O))`` when ``eta`` is
  bounded below by a monotone function ``g`` of ``|q - z_e|`` that it attains:
  the isotropic quadratic of eq. (27) (``g(r) = s r^2``) and the heading-free
  unicycle level ``d_rot`` of NOTES E6.  O(circles) per call.
* :class:`QuadraticLevel` - exact for an anisotropic quadratic ``eta`` over
  discs (secular equation of the trust-region problem).
* :class:`SampledLevel` - the paper's boundary points (eqs. 23, 26, 30), minus
  a rigorous discretization margin (footnote 1) so that it never overstates
  the exact level.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidArgumentError
from .geometry import Circles

__all__ = ["SafeLevel", "RadialLevel", "QuadraticLevel", "SampledLevel", "make_safe_level"]


class SafeLevel:
    """``d(x, z_e)``, a positive level (Def. 2).  Call it as ``level(x, ze)``."""

    exact: bool = False
    depends_on_state: bool = False

    def __call__(self, x: np.ndarray, ze: np.ndarray) -> float:
        raise NotImplementedError


class RadialLevel(SafeLevel):
    """Exact ``d(z_e) = g(max(0, dist(z_e, O)))`` (eq. 26 for isotropic eta; ``d_rot`` of NOTES E6).

    Parameters
    ----------
    radial : callable
        Increasing ``g(r)`` with ``eta_ze(q) >= g(|q - ze|)`` for every state.
    obstacles : Circles
    """

    exact = True

    def __init__(self, radial, obstacles: Circles) -> None:
        self.radial = radial
        self.obstacles = obstacles

    def __call__(self, x, ze):
        dist = self.obstacles.distance(ze)
        if dist == math.inf:
            return math.inf
        return float(self.radial(max(dist, 0.0)))

    def batch(self, Ze: np.ndarray) -> np.ndarray:
        """The level at many reference points (rows of ``Ze``)."""
        dist = np.maximum(self.obstacles.distance(np.asarray(Ze, float)), 0.0)
        return np.asarray(self.radial(dist), dtype=float)


class QuadraticLevel(SafeLevel):
    """Exact ``d(z_e) = min over O of (q - ze)' S (q - ze)`` for discs (eqs. 26-27, no discretization).

    For each disc with ``z_e`` outside it, the minimizer on the disc solves
    ``S (q - ze) + lambda (q - c) = 0``; ``lambda >= 0`` is the root of the
    secular equation ``|(S + lambda I)^-1 S (ze - c)| = r``, found by Newton's
    method on ``1/|y(lambda)| - 1/r`` (monotone and nearly linear).
    """

    exact = True

    def __init__(self, S: np.ndarray, obstacles: Circles) -> None:
        S = 0.5 * (np.asarray(S, float) + np.asarray(S, float).T)
        self.s, self.U = np.linalg.eigh(S)
        self.obstacles = obstacles
        self._c = obstacles.centers @ self.U  # centres in the eigenbasis
        self._r = obstacles.radii

    def __call__(self, x, ze):
        if len(self._r) == 0:
            return math.inf
        w = (np.asarray(ze, float) @ self.U)[None, :] - self._c  # (N, p): ze - c
        s, r = self.s[None, :], self._r
        nw = np.linalg.norm(w, axis=1)
        if np.any(nw <= r):
            return 0.0
        lam = np.zeros(len(r))
        for _ in range(60):
            y = s * w / (s + lam[:, None])
            ny = np.linalg.norm(y, axis=1)
            # phi(lam) = 1/|y| - 1/r ; phi' = (y . dy/dlam) / -|y|^3, dy/dlam = -y/(s+lam)
            dphi = np.sum(y * y / (s + lam[:, None]), axis=1) / ny**3
            step = (1.0 / ny - 1.0 / r) / dphi
            lam = np.maximum(lam - step, 0.0)
            if np.all(np.abs(step) <= 1e-15 * (1.0 + lam)):
                break
        y = s * w / (s + lam[:, None])
        dq = y - w  # q - ze in the eigenbasis
        return float(np.min(np.sum(s * dq * dq, axis=1)))


class SampledLevel(SafeLevel):
    """The paper's boundary-point level (eqs. 23, 26, 30), made conservative.

    ``d = min_i [eta(q_i) - delta_i L(|q_i - ze| + delta_i)]`` where ``delta_i``
    bounds the distance from any boundary point to the nearest sample and
    ``L(rho)`` bounds ``|grad eta|`` within ``rho`` of ``z_e``.  With
    ``margin=False`` it is the paper's level exactly (it may then overstate the
    true level by the discretization error, footnote 1).

    Parameters
    ----------
    certificate : Certificate
        Provides ``eta(q, ze, x)`` and ``eta_lipschitz(rho)``.
    obstacles : Circles
    points_per_circle : int
        ``M`` of eq. (23) per circle (180 in NOTES).
    margin : bool
        Subtract the discretization margin (default True).
    """

    def __init__(self, certificate, obstacles: Circles, points_per_circle: int = 180, margin: bool = True):
        self.certificate = certificate
        self.obstacles = obstacles
        self.points = obstacles.boundary(points_per_circle) if len(obstacles) else np.zeros((0, 2))
        M = int(points_per_circle)
        self.delta = np.repeat(2.0 * obstacles.radii * math.sin(math.pi / (2 * M)), M)
        self.margin = bool(margin)
        self.depends_on_state = not isinstance(getattr(certificate, "quadratic_form", None), np.ndarray)

    def __call__(self, x, ze):
        if len(self.points) == 0:
            return math.inf
        vals = self.certificate.eta(self.points, ze, x)
        if self.margin:
            rho = np.hypot(self.points[:, 0] - ze[0], self.points[:, 1] - ze[1])
            vals = vals - self.delta * self.certificate.eta_lipschitz(rho + self.delta)
        return max(float(np.min(vals)), 0.0)


def make_safe_level(certificate, obstacles: Circles, kind="exact", points_per_circle: int = 180) -> SafeLevel:
    """Choose the safe level for a certificate.

    Parameters
    ----------
    kind : {"exact", "sampled", "sampled-raw"} or callable
        ``"exact"`` (default): :class:`RadialLevel` for an isotropic quadratic
        eta or the unicycle's heading-free ``d_rot``, :class:`QuadraticLevel`
        for an anisotropic quadratic, and :class:`SampledLevel` otherwise.
        ``"sampled"``: the paper's boundary points with the conservative
        margin (eq. 26; eq. 30 for the unicycles, heading-dependent).
        ``"sampled-raw"``: the paper's level exactly, without margin.
        A callable ``d(x, ze) -> float`` is used as given.
    """
    if callable(kind) and not isinstance(kind, str):
        return kind
    if kind == "exact":
        S = getattr(certificate, "quadratic_form", None)
        if S is not None:
            if getattr(certificate, "isotropic", False):
                return RadialLevel(certificate.radial_level, obstacles)
            return QuadraticLevel(S, obstacles)
        try:
            radial = certificate.radial_level(1.0)
        except NotImplementedError:
            radial = None
        if radial is not None:
            return RadialLevel(certificate.radial_level, obstacles)
        return SampledLevel(certificate, obstacles, points_per_circle)
    if kind in ("sampled", "sampled-raw"):
        return SampledLevel(certificate, obstacles, points_per_circle, margin=kind == "sampled")
    raise InvalidArgumentError(
        f"safe_level must be 'exact', 'sampled', 'sampled-raw' or a callable d(x, ze), got {kind!r}"
    )
