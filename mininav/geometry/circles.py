"""Circular obstacles: a union of closed balls (eq. 22), discs in the plane."""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_matrix, positive
from ..errors import InvalidArgumentError
from .obstacles import Obstacles, PathClearance
from .path import Path

__all__ = ["Circles"]


class Circles(Obstacles):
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
        # From 8 planar circles on: a bucket grid, each bucket with the circles that can be nearest in
        # it (the paper's 13 circles: 2.5 per bucket, 0.7 us a query instead of 1.2 us; outside the
        # grid the loop above answers, with the same arithmetic).
        self._buckets = self._build_buckets() if self.dim == 2 and len(self.radii) >= 8 else None
        self._tree: object | None = None  # a k-d tree of the centres, for large batches (built on first need)

    def _build_buckets(self):
        """Per bucket of a uniform grid over the discs (grown by two buckets), the discs whose signed
        distance at the bucket's centre is within one bucket diagonal of the smallest: every disc
        that can be nearest to a point of the bucket (exact; crowded buckets keep None)."""
        n = len(self.radii)
        lo = np.min(self.centers - self.radii[:, None], axis=0)
        hi = np.max(self.centers + self.radii[:, None], axis=0)
        size = math.sqrt(max(float(np.prod(np.maximum(hi - lo, 1e-9))), 1e-12) / (4.0 * n))
        lo, hi = lo - 2 * size, hi + 2 * size
        nx, ny = (int(v) for v in np.ceil((hi - lo) / size))
        if nx * ny > 200_000:
            return None
        cx = lo[0] + (np.arange(nx) + 0.5) * size
        cy = lo[1] + (np.arange(ny) + 0.5) * size
        C = np.column_stack([np.repeat(cx, ny), np.tile(cy, nx)])
        circles = list(zip(self._cx.tolist(), self._cy.tolist(), self.radii.tolist(), strict=True))
        buckets: list = []
        step = max(1, 2_000_000 // n)
        for k in range(0, len(C), step):
            c = C[k : k + step]
            D = np.hypot(c[:, :1] - self._cx[None], c[:, 1:] - self._cy[None]) - self.radii[None]
            near = D <= D.min(axis=1, keepdims=True) + math.sqrt(2.0) * size + 1e-12
            for row in near:
                idx = np.flatnonzero(row)
                buckets.append([circles[i] for i in idx.tolist()] if len(idx) <= 48 else None)
        self._grid = (float(lo[0]), float(lo[1]), size, nx, ny)
        return buckets

    def __len__(self) -> int:
        return len(self.radii)

    def _planar(self, z0: float, z1: float) -> float:
        """The distance at the planar point ``(z0, z1)`` by the Python loops (bucket, else all circles);
        ``inf`` when neither answers (z not finite, or many circles and z outside the bucket grid)."""
        if self._buckets is not None and math.isfinite(z0 + z1):
            x0, y0, size, nx, ny = self._grid
            ix, iy = int((z0 - x0) // size), int((z1 - y0) // size)
            if 0 <= ix < nx and 0 <= iy < ny:
                bucket = self._buckets[ix * ny + iy]
                if bucket is not None:
                    best = math.inf
                    hypot = math.hypot
                    for cx, cy, r in bucket:
                        v = hypot(cx - z0, cy - z1) - r
                        if v < best:
                            best = v
                    return best
        best = math.inf
        if self._small is not None:
            hypot = math.hypot
            for cx, cy, r in self._small:
                v = hypot(cx - z0, cy - z1) - r
                if v < best:
                    best = v
        return best

    def distance_at(self, z: tuple) -> float:
        """:meth:`distance` at one point given as a tuple of floats (the same value, without numpy)."""
        if self.dim == 2 and len(z) == 2 and (self._small is not None or self._buckets is not None):
            best = self._planar(z[0], z[1])
            if best < math.inf:
                return best
        return super().distance_at(z)

    def distance(self, z) -> np.ndarray | float:
        """Signed distance from the point(s) ``z`` to the union (negative inside).

        ``z`` of shape ``(p,)`` gives a float; shape ``(N, p)`` gives ``(N,)``.
        With no circles the distance is ``inf``.
        """
        if (
            type(z) is np.ndarray
            and z.shape == (2,)
            and (self._small is not None or self._buckets is not None)
        ):
            best = self._planar(*z.tolist())
            if best < math.inf:  # else z is not finite (or outside the loops' reach): the checks below
                return best
        z = np.asarray(z, dtype=float)
        if z.shape[-1] != self.dim:
            raise InvalidArgumentError(f"z must have {self.dim} coordinates per point, got shape {z.shape}")
        if not np.isfinite(z).all():
            raise InvalidArgumentError("z must be finite (points in the output space)")
        if len(self.radii) == 0:
            return math.inf if z.ndim == 1 else np.full(z.shape[0], np.inf)
        if z.ndim == 1:
            if self.dim == 2:
                return float(np.min(np.hypot(self._cx - z[0], self._cy - z[1]) - self.radii))
            return float(np.min(np.linalg.norm(self.centers - z, axis=1) - self.radii))
        if len(self.radii) > 16 and len(z) * len(self.radii) > 20_000:
            return self._batch_by_tree(z)
        if self.dim == 2:  # the planar case by hypot, without the (N, k, 2) difference array
            D = np.hypot(z[:, :1] - self._cx, z[:, 1:] - self._cy)
            D -= self.radii
            return D.min(axis=1)
        diff = z[:, None, :] - self.centers[None, :, :]
        return np.min(np.linalg.norm(diff, axis=2) - self.radii[None, :], axis=1)

    def _batch_by_tree(self, z: np.ndarray) -> np.ndarray:
        """The batch distance through a k-d tree of the centres (exact).

        The ``k`` nearest centres give a candidate value; a row is settled when no farther disc can
        beat it (a farther centre is at least the ``k``-th distance away, so its signed distance is at
        least that less the largest radius).  Unsettled rows ask for more centres, then for all.
        ``N log M`` instead of ``N M``: 237 BARN cylinders against a planning lattice of 30 000
        nodes in about 20 ms instead of 0.5 s.
        """
        from scipy.spatial import cKDTree

        tree = self._tree
        if not isinstance(tree, cKDTree):
            tree = self._tree = cKDTree(self.centers)
        n, rmax = len(self.radii), float(np.max(self.radii))
        if float(np.min(self.radii)) == rmax:  # equal radii: the nearest centre is the nearest disc
            dist, idx = (np.asarray(v) for v in tree.query(z, k=1))
            return self._signed(z, self.centers[idx], self.radii[idx])
        d = np.empty(len(z))
        rows = np.arange(len(z))
        for k in (2, 16, n):
            k = min(k, n)
            if k == n:  # the rest in full, in blocks
                for s in range(0, len(rows), 2048):
                    r = rows[s : s + 2048]
                    d[r] = np.min(self._signed(z[r, None, :], self.centers[None], self.radii[None]), axis=1)
                break
            dist, idx = (np.asarray(v) for v in tree.query(z[rows], k=k))
            dk = np.min(self._signed(z[rows, None, :], self.centers[idx], self.radii[idx]), axis=1)
            bound = dist[:, -1] - rmax
            settled = dk <= bound - 1e-12 * (1.0 + np.abs(bound))
            d[rows[settled]] = dk[settled]
            rows = rows[~settled]
            if len(rows) == 0:
                break
        return d

    def _signed(self, z, c, r):
        if self.dim == 2:
            return np.hypot(z[..., 0] - c[..., 0], z[..., 1] - c[..., 1]) - r
        return np.linalg.norm(z - c, axis=-1) - r

    def lattice_distance(self, axes, cap: float) -> np.ndarray:
        """The distance at every node of a lattice (see :meth:`Obstacles.lattice_distance`): each disc
        stamps the box of nodes within ``cap`` of it; a node outside every box is more than ``cap``
        from every disc, and reads ``cap``.  237 BARN cylinders on 250 000 nodes: about 20 ms."""
        axes = [np.asarray(a, dtype=float) for a in axes]
        D = np.full(tuple(len(a) for a in axes), float(cap))
        for c, r in zip(self.centers.tolist(), self.radii.tolist(), strict=True):
            box = []
            for a, ck in zip(axes, c, strict=True):
                i0 = int(np.searchsorted(a, ck - r - cap, side="left"))
                i1 = int(np.searchsorted(a, ck + r + cap, side="right"))
                box.append(slice(i0, i1))
            if any(b.start >= b.stop for b in box):
                continue
            u = [a[bx] - ck for a, bx, ck in zip(axes, box, c, strict=True)]
            if len(u) == 2:
                d = np.hypot(u[0][:, None], u[1][None, :]) - r
            else:
                d = (
                    np.sqrt(u[0][:, None, None] ** 2 + u[1][None, :, None] ** 2 + u[2][None, None, :] ** 2)
                    - r
                )
            block = D[tuple(box)]
            np.minimum(block, d, out=block)
        return D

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

    def path_clearance(self, path: Path, spacing: float | None = None) -> PathClearance:
        """Smallest signed distance from the path to the obstacles, exactly (segment to center).

        Returns ``(clearance, arc_length, circle_index)`` of the closest approach
        (``spacing`` is not used: the computation is exact).
        """
        if len(self.radii) == 0:
            return PathClearance(math.inf, 0.0, -1)
        a = path.points[:-1][:, None, :]  # (S, 1, p)
        d = path.directions[:, None, :]
        L = np.diff(path.breaks)[:, None]
        w = self.centers[None, :, :] - a  # (S, N, p)
        s = np.clip(np.sum(w * d, axis=2), 0.0, L)  # (S, N)
        closest = a + s[..., None] * d
        dist = np.linalg.norm(self.centers[None] - closest, axis=2) - self.radii[None]
        k = np.unravel_index(int(np.argmin(dist)), dist.shape)
        return PathClearance(float(dist[k]), float(path.breaks[k[0]] + s[k]), int(k[1]))

    def describe(self, index: int) -> str:
        if not 0 <= index < len(self):
            return super().describe(index)
        return f"obstacle {index} (center {self.centers[index].tolist()}, radius {self.radii[index]:g})"

    def boundary_samples(self, points_per_unit: int):
        """``M`` points per circle (eq. 23) and the gap bound ``2 r sin(pi / 2M)`` of each."""
        if len(self) == 0:
            return np.zeros((0, self.dim)), np.zeros(0)
        M = int(points_per_unit)
        points = self.boundary(M)
        return points, np.repeat(2.0 * self.radii * math.sin(math.pi / (2 * M)), M)

    def quadratic_minimum(self, S):
        """Exact ``min over the discs of (q - ze)' S (q - ze)`` (eqs. 26-27, no discretization).

        For each disc with ``z_e`` outside it, the minimizer on the disc solves
        ``S (q - ze) + lambda (q - c) = 0``; ``lambda >= 0`` is the root of the
        secular equation ``|(S + lambda I)^-1 S (ze - c)| = r``, found by Newton's
        method on ``1/|y(lambda)| - 1/r`` (monotone and nearly linear).
        """
        S = 0.5 * (np.asarray(S, float) + np.asarray(S, float).T)
        s, U = np.linalg.eigh(S)
        centers = self.centers @ U  # centres in the eigenbasis
        radii = self.radii
        s_row = s[None, :]

        def minimum(ze) -> float:
            if len(radii) == 0:
                return math.inf
            w = (np.asarray(ze, float) @ U)[None, :] - centers  # (N, p): ze - c
            nw = np.linalg.norm(w, axis=1)
            if np.any(nw <= radii):
                return 0.0
            lam = np.zeros(len(radii))
            for _ in range(60):
                y = s_row * w / (s_row + lam[:, None])
                ny = np.linalg.norm(y, axis=1)
                # phi(lam) = 1/|y| - 1/r ; phi' = (y . dy/dlam) / -|y|^3, dy/dlam = -y/(s+lam)
                dphi = np.sum(y * y / (s_row + lam[:, None]), axis=1) / ny**3
                step = (1.0 / ny - 1.0 / radii) / dphi
                lam = np.maximum(lam - step, 0.0)
                if np.all(np.abs(step) <= 1e-15 * (1.0 + lam)):
                    break
            y = s_row * w / (s_row + lam[:, None])
            dq = y - w  # q - ze in the eigenbasis
            return float(np.min(np.sum(s_row * dq * dq, axis=1)))

        return minimum

    def extent(self):
        if len(self) == 0:
            return None
        r = self.radii[:, None]
        return np.min(self.centers - r, axis=0), np.max(self.centers + r, axis=0)

    def inflate(self, radius: float) -> Circles:
        """The same circles with every radius grown by ``radius`` (exact)."""
        return Circles(self.centers, self.radii + positive("radius", radius, allow_zero=True))

    def draw(self, ax, *, label: str | None = None, **style) -> None:
        """Discs as matplotlib patches (planar circles); ``label`` goes on the first one."""
        from matplotlib.patches import Circle

        style = {"facecolor": "black", "edgecolor": "black", **style}
        for i, (c, r) in enumerate(zip(self.centers, self.radii, strict=True)):
            ax.add_patch(Circle(tuple(c[:2]), float(r), label=label if i == 0 else None, **style))

    def __repr__(self) -> str:
        return f"Circles(n={len(self)})"
