"""Polygonal obstacles in the plane: floor plans, shelves, walls.

The distance is exact (point to edge); a polygon's inside is decided by the
even-odd rule.  A bucket grid keeps, for each small square of the plane, the
edges that can be nearest there and the polygons that can contain it, so a
query looks at a few edges only (and gets the same answer as looking at all).

numpy, not shapely, by measurement (250 squares, 1000 edges, shapely 2.2):
one query costs 6.6 us here against 20 us for ``shapely.distance`` plus
``contains_xy`` on a prepared geometry; in batches shapely's 7 us per point
beat the all-edges numpy path (69 us), which the bucket grid brings down
where the points fall inside it.  The control step is a single query, so
numpy wins where it matters, without a dependency.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._validation import as_float_array
from ..errors import InvalidArgumentError
from .obstacles import Obstacles, PathClearance
from .path import Path

__all__ = ["Polygons"]

#: Points times edges per chunk of a batched query (memory bound, ~16 MB of float64).
_CHUNK = 2_000_000
#: From this many edges on, scalar queries go through a bucket grid (pure Python over a few edges).
_BUCKETS_FROM = 48


def _point_segment_sq(px, py, ax, ay, dx, dy, inv):
    """Squared distances from points (px, py) (broadcast) to segments a + t d, t in [0, 1]."""
    wx, wy = px - ax, py - ay
    t = np.clip((wx * dx + wy * dy) * inv, 0.0, 1.0)
    ex, ey = wx - t * dx, wy - t * dy
    return ex * ex + ey * ey


class Polygons(Obstacles):
    """A union of simple polygons in the plane, each a closed region with its inside.

    Parameters
    ----------
    polygons : sequence of arrays (k, 2)
        The vertices of each polygon, in either orientation, ``k >= 3``; the
        last vertex connects back to the first (do not repeat it).

    Notes
    -----
    **Conservatism.**  Outside the polygons, :meth:`distance` is the exact
    Euclidean distance to the nearest edge.  Inside, it is minus the distance
    to the nearest edge of any polygon, which is exact for polygons that do
    not overlap and never above the true signed distance when they do.
    :meth:`path_clearance` is exact (segment to segment); :meth:`quadratic_minimum`
    is exact (a convex quadratic is minimized on the boundary).
    """

    def __init__(self, polygons) -> None:
        if isinstance(polygons, np.ndarray) and polygons.ndim == 2:
            polygons = [polygons]
        polys = []
        for i, poly in enumerate(polygons):
            v = as_float_array(f"polygons[{i}]", poly, "array of vertices")
            if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
                raise InvalidArgumentError(f"polygons[{i}] must have shape (k, 2) with k >= 3, got {v.shape}")
            if not np.all(np.isfinite(v)):
                raise InvalidArgumentError(f"polygons[{i}] must be finite")
            if np.allclose(v[-1], v[0]):
                v = v[:-1]
            x, y = v[:, 0], v[:, 1]
            area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
            if v.shape[0] < 3 or abs(area) <= 1e-12 * max(1.0, float(np.ptp(v)) ** 2):
                raise InvalidArgumentError(f"polygons[{i}] has zero area: its vertices are collinear")
            polys.append(v.copy())
        self.polygons = tuple(polys)
        for v in self.polygons:
            v.setflags(write=False)
        self.dim = 2
        if polys:
            a = np.vstack(polys)
            b = np.vstack([np.roll(v, -1, axis=0) for v in polys])
            owner = np.concatenate([np.full(len(v), k) for k, v in enumerate(polys)])
        else:
            a = b = np.zeros((0, 2))
            owner = np.zeros(0, dtype=int)
        d = b - a
        self._ax, self._ay = a[:, 0].copy(), a[:, 1].copy()
        self._bx, self._by = b[:, 0].copy(), b[:, 1].copy()
        self._dx, self._dy = d[:, 0].copy(), d[:, 1].copy()
        self._inv = 1.0 / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
        # even-odd rule: x of the crossing of the horizontal line through z, per edge
        self._slope = np.divide(self._dx, self._dy, out=np.zeros_like(self._dx), where=self._dy != 0)
        self._owner = owner
        self._npoly = len(polys)
        self._buckets: Any = self._build_buckets() if self.n_edges >= _BUCKETS_FROM else None

    def _build_buckets(self) -> list | None:
        """A uniform grid of buckets over the polygons' box (grown by two buckets), for the scalar query.

        Each bucket keeps every edge that can be nearest to a point in it (those within
        ``min distance + bucket diagonal`` of its centre) and the polygons whose box meets it (for the
        even-odd rule): both exact, so the fast path returns exactly what the full computation does.
        A bucket with too much to keep falls back to the full computation.
        """
        allv = np.vstack(self.polygons)
        lo, hi = allv.min(axis=0), allv.max(axis=0)
        size = math.sqrt(max(float(np.prod(np.maximum(hi - lo, 1e-9))), 1e-12) / (4.0 * self.n_edges))
        lo, hi = lo - 2 * size, hi + 2 * size
        nx, ny = (int(v) for v in np.ceil((hi - lo) / size))
        if nx * ny > 200_000:
            return None
        cx = lo[0] + (np.arange(nx) + 0.5) * size
        cy = lo[1] + (np.arange(ny) + 0.5) * size
        C = np.column_stack([np.repeat(cx, ny), np.tile(cy, nx)])  # bucket (ix, iy) at ix * ny + iy
        D = np.empty((len(C), self.n_edges))
        step = max(1, _CHUNK // self.n_edges)
        for k in range(0, len(C), step):
            D[k : k + step] = np.sqrt(
                _point_segment_sq(
                    C[k : k + step, :1],
                    C[k : k + step, 1:],
                    self._ax,
                    self._ay,
                    self._dx,
                    self._dy,
                    self._inv,
                )
            )
        near = D <= D.min(axis=1, keepdims=True) + math.sqrt(2.0) * size + 1e-12
        boxes = np.array(
            [[v[:, 0].min(), v[:, 1].min(), v[:, 0].max(), v[:, 1].max()] for v in self.polygons]
        )
        half = 0.5 * size
        edges = list(
            zip(
                self._ax.tolist(),
                self._ay.tolist(),
                self._dx.tolist(),
                self._dy.tolist(),
                self._inv.tolist(),
                self._by.tolist(),
                self._slope.tolist(),
                strict=True,
            )
        )
        first = np.concatenate([[0], np.cumsum([len(v) for v in self.polygons])])
        buckets: list = []
        meets = (
            (boxes[None, :, 0] <= C[:, None, 0] + half)
            & (boxes[None, :, 2] >= C[:, None, 0] - half)
            & (boxes[None, :, 1] <= C[:, None, 1] + half)
            & (boxes[None, :, 3] >= C[:, None, 1] - half)
        )
        counts = np.diff(first)
        n_in = meets @ counts
        n_cand = near.sum(axis=1)
        per_poly = [edges[first[m] : first[m + 1]] for m in range(len(self.polygons))]
        self._bucket_arrays: list = []  # per bucket: candidate edge ids, and the edge ids of the polygons
        for g in range(len(C)):
            if n_cand[g] > 48 or n_in[g] > 96:
                buckets.append(None)
                self._bucket_arrays.append(None)
                continue
            cand = np.flatnonzero(near[g])
            meet = np.flatnonzero(meets[g])
            buckets.append(([edges[e] for e in cand.tolist()], [per_poly[m] for m in meet.tolist()]))
            pe = np.concatenate([np.arange(first[m], first[m + 1]) for m in meet]) if meet.size else cand[:0]
            self._bucket_arrays.append((cand, pe))
        self._grid = (float(lo[0]), float(lo[1]), size, nx, ny)
        return buckets

    def _batch_buckets(self, z: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` for the rows of ``z`` in a bucket, group by group; returns the rows left over."""
        x0, y0, size, nx, ny = self._grid
        ix = np.floor((z[:, 0] - x0) / size).astype(np.intp)
        iy = np.floor((z[:, 1] - y0) / size).astype(np.intp)
        ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        g = np.where(ok, ix * ny + iy, -1)
        rows = np.flatnonzero(ok)
        order = rows[np.argsort(g[rows], kind="stable")]
        keys, starts = np.unique(g[order], return_index=True)
        left = [np.flatnonzero(~ok)]
        for key, a, b in zip(keys.tolist(), starts.tolist(), [*starts[1:].tolist(), len(order)], strict=True):
            idx = order[a:b]
            arrays = self._bucket_arrays[key]
            if arrays is None:
                left.append(idx)
                continue
            cand, pe = arrays
            zx, zy = z[idx, 0:1], z[idx, 1:2]
            d = np.sqrt(
                np.min(
                    _point_segment_sq(
                        zx,
                        zy,
                        self._ax[cand],
                        self._ay[cand],
                        self._dx[cand],
                        self._dy[cand],
                        self._inv[cand],
                    ),
                    axis=1,
                )
            )
            if pe.size:
                ay, by = self._ay[pe], self._by[pe]
                cross = ((ay > zy) != (by > zy)) & (zx < self._ax[pe] + (zy - ay) * self._slope[pe])
                r, c = np.nonzero(cross)
                own = self._owner[pe]
                counts = np.bincount(r * self._npoly + own[c], minlength=len(idx) * self._npoly)
                inside = np.any(counts.reshape(len(idx), self._npoly) % 2 == 1, axis=1)
                d = np.where(inside, -d, d)
            out[idx] = d
        return np.concatenate(left)

    def _fast(self, zx: float, zy: float):
        """The scalar distance through the buckets, or None outside them (or in a crowded bucket)."""
        x0, y0, size, nx, ny = self._grid
        ix, iy = int((zx - x0) // size), int((zy - y0) // size)
        if not (0 <= ix < nx and 0 <= iy < ny):
            return None
        bucket = self._buckets[ix * ny + iy]
        if bucket is None:
            return None
        cand, polys = bucket
        best = math.inf
        for ax, ay, dx, dy, inv, _, _ in cand:
            wx, wy = zx - ax, zy - ay
            t = (wx * dx + wy * dy) * inv
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            ex, ey = wx - t * dx, wy - t * dy
            v = ex * ex + ey * ey
            if v < best:
                best = v
        d = math.sqrt(best)
        for edges in polys:
            odd = False
            for ax, ay, _, _, _, by, slope in edges:
                if ((ay > zy) != (by > zy)) and zx < ax + (zy - ay) * slope:
                    odd = not odd
            if odd:
                return -d
        return d

    # ------------------------------------------------------------------ basics
    def __len__(self) -> int:
        return self._npoly

    @property
    def n_edges(self) -> int:
        """The number of edges over all polygons."""
        return len(self._ax)

    def _inside(self, zx, zy):
        """Whether each point lies inside some polygon (even-odd rule per polygon); broadcast (N, 1)."""
        up = (self._ay > zy) != (self._by > zy)
        xc = self._ax + (zy - self._ay) * self._slope
        cross = up & (zx < xc)
        if self._npoly == 1:
            return (np.count_nonzero(cross, axis=-1) % 2).astype(bool)
        if np.ndim(cross) == 1:
            return bool(np.any(np.bincount(self._owner[cross], minlength=self._npoly) % 2))
        rows, cols = np.nonzero(cross)
        counts = np.bincount(rows * self._npoly + self._owner[cols], minlength=cross.shape[0] * self._npoly)
        return np.any(counts.reshape(cross.shape[0], self._npoly) % 2 == 1, axis=1)

    def distance(self, z):
        """Signed distance from the point(s) ``z`` to the polygons (negative inside); exact outside.

        ``z`` of shape ``(2,)`` gives a float; ``(N, 2)`` gives ``(N,)``; ``inf`` with no polygons.
        """
        if self._buckets is not None and type(z) is np.ndarray and z.shape == (2,) and z.dtype == np.float64:
            zx, zy = z.tolist()
            if math.isfinite(zx + zy):
                fast = self._fast(zx, zy)
                if fast is not None:
                    return fast
        z = np.asarray(z, dtype=float)
        if z.shape[-1:] != (2,) or z.ndim > 2:
            raise InvalidArgumentError(f"z must have shape (2,) or (N, 2), got shape {z.shape}")
        if not np.all(np.isfinite(z)):
            raise InvalidArgumentError("z must be finite (points in the plane)")
        if self._npoly == 0:
            return math.inf if z.ndim == 1 else np.full(z.shape[0], np.inf)
        if z.ndim == 1:
            zx, zy = float(z[0]), float(z[1])
            if self._buckets is not None:
                fast = self._fast(zx, zy)
                if fast is not None:
                    return fast
            d = math.sqrt(
                float(np.min(_point_segment_sq(zx, zy, self._ax, self._ay, self._dx, self._dy, self._inv)))
            )
            return -d if self._inside(zx, zy) else d
        out = np.empty(z.shape[0])
        rest = np.arange(z.shape[0]) if self._buckets is None else self._batch_buckets(z, out)
        step = max(1, _CHUNK // max(1, self.n_edges))
        for s in range(0, rest.size, step):
            sel = rest[s : s + step]
            zx, zy = z[sel, 0:1], z[sel, 1:2]
            d = np.sqrt(
                np.min(_point_segment_sq(zx, zy, self._ax, self._ay, self._dx, self._dy, self._inv), 1)
            )
            out[sel] = np.where(self._inside(zx, zy), -d, d)
        return out

    # ------------------------------------------------------------- clearance
    def path_clearance(self, path: Path, spacing: float | None = None) -> PathClearance:
        """The exact smallest signed distance from the polyline ``path`` to the polygons.

        Segment to segment (``spacing`` is not used).  When the path enters a
        polygon, the result is the sampled lower bound of the base class, at most 0.
        """
        if self._npoly == 0:
            return PathClearance(math.inf, 0.0, -1)
        if path.dim != 2:
            raise InvalidArgumentError(f"path must be planar for Polygons, got a path in R^{path.dim}")
        p = path.points
        a, b = p[:-1], p[1:]
        # does any path segment cross an edge, or a path vertex lie inside?
        if np.any(self.distance(p) <= 0.0) or self._segments_cross(a, b):
            base = super().path_clearance(path, spacing)
            z = path(base.arc_length)
            near = _point_segment_sq(z[0], z[1], self._ax, self._ay, self._dx, self._dy, self._inv)
            return PathClearance(min(base.clearance, 0.0), base.arc_length, int(self._owner[np.argmin(near)]))
        # path vertices to edges
        d1 = _point_segment_sq(p[:, 0:1], p[:, 1:2], self._ax, self._ay, self._dx, self._dy, self._inv)
        # polygon vertices to path segments
        sd = b - a
        sinv = 1.0 / np.einsum("ij,ij->i", sd, sd)
        wx = self._ax[:, None] - a[None, :, 0]
        wy = self._ay[:, None] - a[None, :, 1]
        t = np.clip((wx * sd[None, :, 0] + wy * sd[None, :, 1]) * sinv[None, :], 0.0, 1.0)
        ex, ey = wx - t * sd[None, :, 0], wy - t * sd[None, :, 1]
        d2 = ex * ex + ey * ey  # (E, S)
        k1 = np.unravel_index(int(np.argmin(d1)), d1.shape)
        k2 = np.unravel_index(int(np.argmin(d2)), d2.shape)
        if d1[k1] <= d2[k2]:
            return PathClearance(math.sqrt(d1[k1]), float(path.breaks[k1[0]]), int(self._owner[k1[1]]))
        e, s = k2
        arc = float(path.breaks[s] + t[e, s] * (path.breaks[s + 1] - path.breaks[s]))
        return PathClearance(math.sqrt(d2[k2]), arc, int(self._owner[e]))

    def _segments_cross(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether any segment a_i b_i touches any edge (orientation tests, closed segments)."""

        def orient(px, py, qx, qy, rx, ry):
            return (qx - px) * (ry - py) - (qy - py) * (rx - px)

        ax, ay, bx, by = a[:, 0:1], a[:, 1:2], b[:, 0:1], b[:, 1:2]
        cx, cy, dx, dy = self._ax, self._ay, self._bx, self._by
        o1 = orient(ax, ay, bx, by, cx, cy)
        o2 = orient(ax, ay, bx, by, dx, dy)
        o3 = orient(cx, cy, dx, dy, ax, ay)
        o4 = orient(cx, cy, dx, dy, bx, by)
        touch = (o1 * o2 <= 0) & (o3 * o4 <= 0)
        # collinear pairs pass the sign test; they touch only if their boxes overlap
        col = (o1 == 0) & (o2 == 0)
        if np.any(touch & col):
            overlap = (
                (np.minimum(ax, bx) <= np.maximum(cx, dx))
                & (np.minimum(cx, dx) <= np.maximum(ax, bx))
                & (np.minimum(ay, by) <= np.maximum(cy, dy))
                & (np.minimum(cy, dy) <= np.maximum(ay, by))
            )
            touch = touch & (~col | overlap)
        return bool(np.any(touch))

    def describe(self, index: int) -> str:
        if not 0 <= index < len(self):
            return super().describe(index)
        v = self.polygons[index]
        lo, hi = v.min(axis=0), v.max(axis=0)
        return (
            f"polygon {index} ({len(v)} vertices, x in [{lo[0]:.4g}, {hi[0]:.4g}], "
            f"y in [{lo[1]:.4g}, {hi[1]:.4g}])"
        )

    # ---------------------------------------------------------- capabilities
    def boundary_samples(self, points_per_unit: int):
        """Samples along every edge, ``points_per_unit`` per unit of length (at least one per edge).

        Each sample is the midpoint of a piece of its edge, so every boundary
        point lies within half a piece (``delta``) of one.
        """
        if self._npoly == 0:
            return np.zeros((0, 2)), np.zeros(0)
        length = np.hypot(self._dx, self._dy)
        n = np.maximum(1, np.ceil(length * float(points_per_unit))).astype(int)
        edge = np.repeat(np.arange(len(n)), n)
        start = np.cumsum(n) - n
        k = np.arange(int(n.sum())) - np.repeat(start, n)
        t = (k + 0.5) / n[edge]
        q = np.column_stack([self._ax[edge] + t * self._dx[edge], self._ay[edge] + t * self._dy[edge]])
        return q, 0.5 * length[edge] / n[edge]

    def quadratic_minimum(self, S):
        """Exact ``min over the polygons of (q - ze)' S (q - ze)``: 0 inside, else the best edge point."""
        S = 0.5 * (np.asarray(S, float) + np.asarray(S, float).T)
        s11, s12, s22 = float(S[0, 0]), float(S[0, 1]), float(S[1, 1])
        dx, dy = self._dx, self._dy
        dSd = s11 * dx * dx + 2 * s12 * dx * dy + s22 * dy * dy

        def minimum(ze) -> float:
            if self._npoly == 0:
                return math.inf
            zx, zy = float(ze[0]), float(ze[1])
            if self._inside(zx, zy):
                return 0.0
            wx, wy = self._ax - zx, self._ay - zy
            wSd = s11 * wx * dx + s12 * (wx * dy + wy * dx) + s22 * wy * dy
            t = np.clip(-wSd / dSd, 0.0, 1.0)
            ex, ey = wx + t * dx, wy + t * dy
            return max(float(np.min(s11 * ex * ex + 2 * s12 * ex * ey + s22 * ey * ey)), 0.0)

        return minimum

    def extent(self):
        if self._npoly == 0:
            return None
        allv = np.vstack(self.polygons)
        return allv.min(axis=0), allv.max(axis=0)

    def draw(self, ax, *, label: str | None = None, **style) -> None:
        """The polygons as matplotlib patches; ``label`` goes on the first one."""
        from matplotlib.patches import Polygon as Patch

        style = {"facecolor": "black", "edgecolor": "black", **style}
        for i, v in enumerate(self.polygons):
            ax.add_patch(Patch(v, closed=True, label=label if i == 0 else None, **style))

    def __repr__(self) -> str:
        return f"Polygons(n={len(self)}, edges={self.n_edges})"
