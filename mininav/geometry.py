"""Paths with endpoint (Def. 1) and circular obstacles (eq. 22).

The geometry knows nothing of systems: points in, points out.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from ._validation import as_matrix
from .errors import InvalidArgumentError

__all__ = ["Path", "Circles"]


class Path:
    """A normalized path with endpoint (Def. 1): ``|s'| = 1`` on ``[0, T]``, ``s(t) = s*`` for ``t >= T``.

    Build one with :meth:`polyline` or :meth:`paper`.  Calling the path
    evaluates it at arc length ``t`` (scalar or array), clamped to ``[0, T]``.

    Attributes
    ----------
    points : ndarray (k, p)
        The vertices, with repeated points dropped.
    length : float
        ``T``, the arc length in the output's units.
    endpoint : ndarray (p,)
        ``s* = s(T)``.
    breaks : ndarray (k,)
        The arc length at each vertex.
    """

    def __init__(self, points: np.ndarray) -> None:
        pts = as_matrix("points", points, (None, None))
        if pts.shape[0] < 1 or pts.shape[1] < 1:
            raise InvalidArgumentError(f"points must have shape (k, p) with k >= 2, got {pts.shape}")
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0.0
        pts = pts[keep]
        if len(pts) < 2:
            raise InvalidArgumentError(
                "points must hold at least 2 distinct consecutive points, got "
                f"{len(pts)} after dropping repeats"
            )
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        self.points = pts
        self.dim = pts.shape[1]
        self.breaks = np.concatenate([[0.0], np.cumsum(lengths)])
        self.length = float(self.breaks[-1])
        self.endpoint = pts[-1].copy()
        self.start = pts[0].copy()
        self._dirs = seg / lengths[:, None]
        # Python-float copies for the scalar fast path of __call__.
        self._b = self.breaks.tolist()
        self._p = [tuple(p) for p in pts.tolist()]
        self._d = [tuple(d) for d in self._dirs.tolist()]
        self._nseg = len(lengths)
        for arr in (self.points, self.breaks, self.endpoint, self.start, self._dirs):
            arr.setflags(write=False)

    @classmethod
    def polyline(cls, points) -> Path:
        """A polyline through ``points`` (shape ``(k, p)``), parametrized by arc length.

        Repeated consecutive points are dropped; fewer than 2 distinct points,
        or a non-finite value, raise :class:`InvalidArgumentError`.
        """
        return cls(points)

    @classmethod
    def paper(cls) -> Path:
        """The zig-zag of eq. (21): (0,0), (1,1), ..., (5,1); ``T = 5 sqrt(2)``, ``s* = (5, 1)``."""
        return cls(np.array([[0, 0], [1, 1], [2, 0], [3, 1], [4, 0], [5, 1]], dtype=float))

    def __call__(self, t):
        """``s(t)``: the point at arc length ``t`` (clamped: ``s(t) = s*`` for ``t >= T``)."""
        if isinstance(t, (float, int)) and not isinstance(t, bool):
            if t >= self.length:
                return self.endpoint.copy()
            if t <= 0.0:
                return self.start.copy()
            if t != t:
                raise InvalidArgumentError("t must be a finite arc length, got nan")
            i = bisect.bisect_right(self._b, t) - 1
            ds = t - self._b[i]
            p, d = self._p[i], self._d[i]
            if self.dim == 2:
                return np.array((p[0] + ds * d[0], p[1] + ds * d[1]))
            return np.array([pk + ds * dk for pk, dk in zip(p, d, strict=True)])
        tt = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(tt)):
            raise InvalidArgumentError("t must be finite")
        tc = np.clip(tt, 0.0, self.length)
        i = np.clip(np.searchsorted(self.breaks, tc, side="right") - 1, 0, self._nseg - 1)
        out = self.points[i] + (tc - self.breaks[i])[..., None] * self._dirs[i]
        return out

    def tangent(self, t):
        """``s'(t)``: the unit tangent on ``[0, T)``, zero for ``t >= T``."""
        tt = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.breaks, tt, side="right") - 1, 0, self._nseg - 1)
        out = self._dirs[i].copy()
        out[tt >= self.length] = 0.0
        return out

    def sample(self, spacing: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
        """Arc lengths and points every ``spacing`` (plus every vertex)."""
        n = max(2, int(math.ceil(self.length / spacing)) + 1)
        t = np.union1d(np.linspace(0.0, self.length, n), self.breaks)
        return t, self(t)

    def __repr__(self) -> str:
        return f"Path(points={len(self.points)}, length={self.length:.4g}, endpoint={self.endpoint.tolist()})"


class Circles:
    """A union of closed balls ``O = U_i B_{r_i}(c_i)`` (eq. 22), discs in the plane.

    Parameters
    ----------
    centers : array (N, p)
    radii : array (N,)
        Strictly positive.
    """

    def __init__(self, centers, radii) -> None:
        c = np.asarray(centers, dtype=float) if not isinstance(centers, np.ndarray) else centers
        c = as_matrix("centers", np.atleast_2d(c) if np.size(c) else np.zeros((0, 2)), (None, None))
        try:
            r = np.asarray(radii, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidArgumentError(f"radii must be numeric, got {radii!r}") from None
        if r.shape[0] != c.shape[0]:
            raise InvalidArgumentError(
                f"radii must have one entry per center: got {r.shape[0]} radii for {c.shape[0]} centers"
            )
        if not np.all(np.isfinite(r)) or np.any(r <= 0):
            bad = int(np.flatnonzero(~(np.isfinite(r) & (r > 0)))[0])
            raise InvalidArgumentError(f"radii must be finite and > 0, got radii[{bad}] = {float(r[bad])!r}")
        self.centers = c.copy()
        self.radii = r.copy()
        self.dim = c.shape[1]
        self.centers.setflags(write=False)
        self.radii.setflags(write=False)
        self._cx = self.centers[:, 0].copy() if len(c) else np.zeros(0)
        self._cy = self.centers[:, 1].copy() if len(c) and self.dim > 1 else np.zeros(0)
        # Python floats for the scalar fast path: a plain loop beats numpy below ~30 circles.
        self._small = (
            list(zip(self._cx.tolist(), self._cy.tolist(), self.radii.tolist(), strict=True))
            if self.dim == 2 and 0 < len(self.radii) <= 32
            else None
        )

    def __len__(self) -> int:
        return len(self.radii)

    def distance(self, z) -> np.ndarray | float:
        """Signed distance from the point(s) ``z`` to the union (negative inside).

        ``z`` of shape ``(p,)`` gives a float; shape ``(N, p)`` gives ``(N,)``.
        With no circles the distance is ``inf``.
        """
        if self._small is not None and type(z) is np.ndarray and z.shape == (2,):
            z0, z1 = z.tolist()
            best = math.inf
            hypot = math.hypot
            for cx, cy, r in self._small:
                v = hypot(cx - z0, cy - z1) - r
                if v < best:
                    best = v
            if best < math.inf:  # else z is not finite: the checks below say so
                return best
        z = np.asarray(z, dtype=float)
        if z.shape[-1] != self.dim:
            raise InvalidArgumentError(f"z must have {self.dim} coordinates per point, got shape {z.shape}")
        if not np.all(np.isfinite(z)):
            raise InvalidArgumentError("z must be finite (points in the output space)")
        if len(self.radii) == 0:
            return math.inf if z.ndim == 1 else np.full(z.shape[0], np.inf)
        if z.ndim == 1:
            if self.dim == 2:
                return float(np.min(np.hypot(self._cx - z[0], self._cy - z[1]) - self.radii))
            return float(np.min(np.linalg.norm(self.centers - z, axis=1) - self.radii))
        diff = z[:, None, :] - self.centers[None, :, :]
        return np.min(np.linalg.norm(diff, axis=2) - self.radii[None, :], axis=1)

    def nearest(self, z) -> tuple[int, float]:
        """Index of the circle nearest to the point ``z``, and the signed distance to it."""
        z = np.asarray(z, dtype=float)
        dist = np.linalg.norm(self.centers - z, axis=1) - self.radii
        i = int(np.argmin(dist))
        return i, float(dist[i])

    def boundary(self, points_per_circle: int = 180) -> np.ndarray:
        """Points on the circles' boundaries, ``q^i`` of eq. (23); shape ``(N * M, 2)``."""
        if isinstance(points_per_circle, bool) or not isinstance(points_per_circle, (int, np.integer)):
            raise InvalidArgumentError(
                f"points_per_circle must be an integer >= 3, got {points_per_circle!r}"
            )
        M = int(points_per_circle)
        if M < 3:
            raise InvalidArgumentError(f"points_per_circle must be >= 3, got {points_per_circle!r}")
        if self.dim != 2:
            raise InvalidArgumentError("boundary sampling is implemented for planar circles (p = 2)")
        phi = 2.0 * np.pi * np.arange(M) / M
        ring = np.stack([np.cos(phi), np.sin(phi)], axis=1)
        return (self.centers[:, None, :] + self.radii[:, None, None] * ring[None]).reshape(-1, 2)

    def path_clearance(self, path: Path, spacing: float | None = None) -> tuple[float, float, int]:
        """Smallest signed distance from the path to the obstacles, exactly (segment to center).

        Returns ``(clearance, arc_length, circle_index)`` of the closest approach.
        """
        if len(self.radii) == 0:
            return math.inf, 0.0, -1
        a = path.points[:-1][:, None, :]  # (S, 1, p)
        d = path._dirs[:, None, :]
        L = np.diff(path.breaks)[:, None]
        w = self.centers[None, :, :] - a  # (S, N, p)
        s = np.clip(np.sum(w * d, axis=2), 0.0, L)  # (S, N)
        closest = a + s[..., None] * d
        dist = np.linalg.norm(self.centers[None] - closest, axis=2) - self.radii[None]
        k = np.unravel_index(int(np.argmin(dist)), dist.shape)
        return float(dist[k]), float(path.breaks[k[0]] + s[k]), int(k[1])

    def __repr__(self) -> str:
        return f"Circles(n={len(self)})"
