"""Normalized paths with endpoint (Def. 1), arc-length parametrized.

The geometry knows nothing of systems: points in, points out.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from .._validation import as_matrix
from ..errors import InvalidArgumentError

__all__ = ["Path"]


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
    directions : ndarray (k - 1, p)
        The unit direction of each segment.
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
        self.directions = seg / lengths[:, None]
        # Python-float copies for the scalar fast path of __call__.
        self._b = self.breaks.tolist()
        self._p = [tuple(p) for p in pts.tolist()]
        self._d = [tuple(d) for d in self.directions.tolist()]
        self._nseg = len(lengths)
        # The array call's table: per piece [start point, start arc length, direction], then s* with
        # direction 0; _ends are the pieces' end arc lengths (searchsorted finds a piece in one call).
        self._pieces = np.vstack(
            [
                np.hstack([pts[:-1], self.breaks[:-1, None], self.directions]),
                np.hstack([pts[-1:], self.breaks[-1:, None], np.zeros((1, self.dim))]),
            ]
        )
        self._ends = self.breaks[1:].copy()
        for arr in (self.points, self.breaks, self.endpoint, self.start, self.directions):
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
        """``s(t)``: the point at arc length ``t`` (clamped: ``s(t) = s*`` for ``t >= T``).

        ``t`` is a number, giving (p,), or an array of them, giving ``t.shape + (p,)``; element by
        element the array call equals the scalar one.
        """
        if type(t) is float or (isinstance(t, (float, int)) and not isinstance(t, bool)):
            return np.array(self.point(t))
        tt = np.asarray(t, dtype=float)
        if not np.isfinite(tt).all():
            raise InvalidArgumentError("t must be finite")
        # One gather from the pieces' table (start point, start arc length, direction), with a last
        # piece at s* of direction 0 for t >= T: the clamped ends are the path's own points, as in the
        # scalar call (s* + 0 and s(0) + 0 d, not a rounding away).
        tc = np.maximum(tt, 0.0)
        piece = self._pieces[np.searchsorted(self._ends, tc, side="right")]
        dim = self.dim
        return piece[..., :dim] + (tc - piece[..., dim])[..., None] * piece[..., dim + 1 :]

    def point(self, t: float) -> tuple[float, ...]:
        """``s(t)`` of Def. 1 for one arc length ``t``, as a tuple of Python floats (the scalar call without
        numpy).

        The same floats as ``self(t)``: the scalar loops (the discrete governor's tests) use it.
        """
        if t >= self.length:
            return self._p[-1]
        if t <= 0.0:
            return self._p[0]
        if t != t:
            raise InvalidArgumentError("t must be a finite arc length, got nan")
        i = bisect.bisect_right(self._b, t) - 1
        ds = t - self._b[i]
        p, d = self._p[i], self._d[i]
        if self.dim == 2:
            return (p[0] + ds * d[0], p[1] + ds * d[1])
        return tuple([pk + ds * dk for pk, dk in zip(p, d, strict=True)])

    def tangent(self, t):
        """``s'(t)``: the unit tangent on ``[0, T)``, zero for ``t >= T``."""
        tt = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.breaks, tt, side="right") - 1, 0, self._nseg - 1)
        out = self.directions[i].copy()
        out[tt >= self.length] = 0.0
        return out

    def project(self, z):
        """``argmin_t |s(t) - z|`` on ``[0, T]``: the arc length of the path (Def. 1) nearest to z.

        ``z`` is one point (p,), giving a float, or N points (N, p), giving (N,).  Each
        segment's closest point is its clamped orthogonal projection; of equally close
        segments the earliest wins.  Vectorized over points and segments.
        """
        zz = np.asarray(z, dtype=float)
        one = zz.ndim == 1
        Z = zz.reshape(1, -1) if one else zz
        if Z.ndim != 2 or Z.shape[1] != self.dim:
            raise InvalidArgumentError(
                f"z must have shape ({self.dim},) or (N, {self.dim}), got shape {zz.shape}"
            )
        if not np.all(np.isfinite(Z)):
            raise InvalidArgumentError("z must be finite")
        a, d = self.points[:-1], self.directions  # (S, p)
        seglen = np.diff(self.breaks)
        rel = Z[:, None, :] - a[None]  # (N, S, p)
        along = np.clip(np.einsum("nsp,sp->ns", rel, d), 0.0, seglen)
        off = rel - along[..., None] * d[None]
        k = np.argmin(np.einsum("nsp,nsp->ns", off, off), axis=1)
        t = self.breaks[k] + along[np.arange(len(Z)), k]
        return float(t[0]) if one else t

    def sample(self, spacing: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
        """Arc lengths and points every ``spacing`` (plus every vertex)."""
        n = max(2, int(math.ceil(self.length / spacing)) + 1)
        t = np.union1d(np.linspace(0.0, self.length, n), self.breaks)
        return t, self(t)

    def __repr__(self) -> str:
        return f"Path(points={len(self.points)}, length={self.length:.4g}, endpoint={self.endpoint.tolist()})"


class PathStack:
    """``N`` normalized paths (Def. 1) row by row: row ``i`` of every call is ``paths[i]``'s answer
    (N robots, N paths).

    The paths' tables are padded to the longest (a padded piece is ``s*`` with direction 0, a padded
    segment repeats the last one), so a call is one gather over the rows; element by element the
    answers are those of each :class:`Path`.

    Parameters
    ----------
    paths : sequence of Path
        At least one, all in the same dimension.
    """

    def __init__(self, paths) -> None:
        paths = list(paths)
        if not paths or not all(isinstance(p, Path) for p in paths):
            raise InvalidArgumentError("paths must be a non-empty sequence of mininav.Path")
        dim = paths[0].dim
        if any(p.dim != dim for p in paths):
            raise InvalidArgumentError("paths must all live in the same dimension")
        self.paths = paths
        self.dim = dim
        N, S = len(paths), max(len(p.points) - 1 for p in paths)
        #: ``T`` per row, (N,).
        self.lengths = np.array([p.length for p in paths])
        self._pieces = np.empty((N, S + 1, 2 * dim + 1))
        self._ends = np.full((N, S), np.inf)
        self._a = np.empty((N, S, dim))  # segment starts, directions and lengths (for project)
        self._dir = np.empty((N, S, dim))
        self._seglen = np.empty((N, S))
        self._starts = np.empty((N, S))
        for i, p in enumerate(paths):
            k = len(p.points) - 1  # Path's own table of pieces, from its public arrays
            self._pieces[i, :k, :dim] = p.points[:-1]
            self._pieces[i, :k, dim] = p.breaks[:-1]
            self._pieces[i, :k, dim + 1 :] = p.directions
            self._pieces[i, k:, :dim] = p.endpoint
            self._pieces[i, k:, dim] = p.length
            self._pieces[i, k:, dim + 1 :] = 0.0
            self._ends[i, :k] = p.breaks[1:]
            self._a[i, :k], self._a[i, k:] = p.points[:-1], p.points[-2]
            self._dir[i, :k], self._dir[i, k:] = p.directions, p.directions[-1]
            lens = np.diff(p.breaks)
            self._seglen[i, :k], self._seglen[i, k:] = lens, lens[-1]
            self._starts[i, :k], self._starts[i, k:] = p.breaks[:-1], p.breaks[-2]
        self._rows = np.arange(N)

    def __len__(self) -> int:
        return len(self.paths)

    def __call__(self, Tau, rows=None) -> np.ndarray:
        """``s_i(tau_i)`` per row, ``(len(rows), p)``: ``Tau`` (k,) for the rows ``rows`` (all by default)."""
        rows = self._rows if rows is None else rows
        tc = np.maximum(np.asarray(Tau, dtype=float), 0.0)
        k = np.count_nonzero(self._ends[rows] <= tc[:, None], axis=1)  # searchsorted(side="right") per row
        piece = self._pieces[rows, k]
        dim = self.dim
        return piece[:, :dim] + (tc - piece[:, dim])[:, None] * piece[:, dim + 1 :]

    def project(self, Z) -> np.ndarray:
        """:meth:`Path.project` per row: the arc length of ``paths[i]`` nearest to ``Z[i]``, (N,)."""
        Z = np.asarray(Z, dtype=float)
        rel = Z[:, None, :] - self._a  # (N, S, p)
        along = np.clip(np.einsum("nsp,nsp->ns", rel, self._dir), 0.0, self._seglen)
        off = rel - along[..., None] * self._dir
        k = np.argmin(np.einsum("nsp,nsp->ns", off, off), axis=1)
        return self._starts[self._rows, k] + along[self._rows, k]
