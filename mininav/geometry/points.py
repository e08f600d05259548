"""Point clouds: laser returns or depth points, each inflated by a radius, behind a KD-tree."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from .._validation import as_float_array, positive
from ..errors import InvalidArgumentError
from .obstacles import Obstacles, PathClearance
from .path import Path

__all__ = ["PointCloud"]


class PointCloud(Obstacles):
    """Points in ``R^p``, each the centre of a closed ball of ``radius`` (0: the bare points).

    Parameters
    ----------
    points : array (N, p)
        Finite.  ``N = 0`` is an empty set (nothing to avoid).
    radius : float
        >= 0, in the points' units.

    Notes
    -----
    The nearest point comes from a KD-tree (``scipy.spatial.cKDTree``), built
    once.  **Conservatism.**  Outside the balls :meth:`distance` is exact
    (``|z - p_nearest| - radius``).  Inside it is minus the depth into the
    nearest ball, which is exact for balls that do not overlap.
    :meth:`path_clearance` is exact (segment to point, over the candidates the
    tree returns).
    """

    def __init__(self, points, radius: float = 0.0) -> None:
        P = as_float_array("points", points, "array of points")
        if P.ndim == 1 and P.size == 0:
            P = P.reshape(0, 2)
        if P.ndim != 2 or P.shape[1] < 1:
            raise InvalidArgumentError(f"points must have shape (N, p), got shape {P.shape}")
        if not np.all(np.isfinite(P)):
            raise InvalidArgumentError("points must be finite")
        self.points = P.copy()
        self.points.setflags(write=False)
        self.radius = positive("radius", radius, allow_zero=True)
        self.dim = P.shape[1]
        self._tree = cKDTree(self.points) if len(P) else None

    def __len__(self) -> int:
        return len(self.points)

    def distance(self, z):
        """Signed distance to the nearest ball (negative inside), exact outside; ``inf`` when empty."""
        z = np.asarray(z, dtype=float)
        if z.shape[-1:] != (self.dim,) or z.ndim > 2:
            raise InvalidArgumentError(f"z must have shape ({self.dim},) or (N, {self.dim}), got {z.shape}")
        if not np.all(np.isfinite(z)):
            raise InvalidArgumentError("z must be finite (points in the output space)")
        if self._tree is None:
            return math.inf if z.ndim == 1 else np.full(z.shape[0], np.inf)
        d, _ = self._tree.query(z)
        return float(d) - self.radius if z.ndim == 1 else d - self.radius

    def path_clearance(self, path: Path, spacing: float | None = None) -> PathClearance:
        """The exact smallest signed distance from the polyline ``path`` to the balls.

        Per segment, every point that could be nearest lies within ``|m - p_m| + L/2``
        of the midpoint ``m`` (``p_m`` the point nearest ``m``, ``L`` the length):
        those candidates are measured exactly.  ``spacing`` is not used.
        """
        if self._tree is None:
            return PathClearance(math.inf, 0.0, -1)
        best = (math.inf, 0.0, -1)
        for s in range(len(path.points) - 1):
            a, b = path.points[s], path.points[s + 1]
            mid, half = 0.5 * (a + b), 0.5 * float(np.linalg.norm(b - a))
            dm, _ = self._tree.query(mid)
            idx = np.asarray(self._tree.query_ball_point(mid, float(dm) + half + 1e-12), dtype=int)
            if idx.size == 0:
                continue
            q = self.points[idx]
            d = b - a
            t = np.clip((q - a) @ d / float(d @ d), 0.0, 1.0)
            dist = np.linalg.norm(q - (a + t[:, None] * d), axis=1)
            k = int(np.argmin(dist))
            if dist[k] - self.radius < best[0]:
                best = (float(dist[k]) - self.radius, float(path.breaks[s] + t[k] * 2 * half), int(idx[k]))
        return PathClearance(*best)

    def describe(self, index: int) -> str:
        if not 0 <= index < len(self):
            return super().describe(index)
        where = ", ".join(f"{v:.4g}" for v in self.points[index])
        return f"point {index} at ({where}) (radius {self.radius:g})"

    def boundary_samples(self, points_per_unit: int):
        """The points themselves (radius 0, no gap), or ``points_per_unit`` points on each circle (planar)."""
        if len(self) == 0:
            return np.zeros((0, self.dim)), np.zeros(0)
        if self.radius == 0.0:
            return self.points.copy(), np.zeros(len(self))
        if self.dim != 2:
            return None
        from .circles import Circles

        return Circles(self.points, np.full(len(self), self.radius)).boundary_samples(points_per_unit)

    def quadratic_minimum(self, S):
        """Exact ``min over the balls of (q - ze)' S (q - ze)``, over the candidates the tree returns.

        Every minimizer's centre lies within ``r + sqrt(kappa) (d_n - r)`` of
        ``ze`` (``d_n``: the nearest centre, ``kappa``: the condition number of S).
        """
        S = 0.5 * (np.asarray(S, float) + np.asarray(S, float).T)
        eig = np.linalg.eigvalsh(S)
        kappa = float(eig[-1] / eig[0]) if eig[0] > 0 else math.inf
        r = self.radius

        def minimum(ze) -> float:
            if self._tree is None:
                return math.inf
            ze = np.asarray(ze, float)
            dn, _ = self._tree.query(ze)
            if dn <= r:
                return 0.0
            reach = r + math.sqrt(kappa) * (float(dn) - r) * (1 + 1e-9) + 1e-12
            idx = np.asarray(self._tree.query_ball_point(ze, reach), dtype=int)
            if r == 0.0:
                w = self.points[idx] - ze
                return float(np.min(np.einsum("ij,jk,ik->i", w, S, w)))
            from .circles import Circles

            return Circles(self.points[idx], np.full(idx.size, r)).quadratic_minimum(S)(ze)

        return minimum

    def extent(self):
        if len(self) == 0:
            return None
        return self.points.min(axis=0) - self.radius, self.points.max(axis=0) + self.radius

    def inflate(self, radius: float) -> PointCloud:
        """The same points with the radius grown by ``radius`` (exact)."""
        return PointCloud(self.points, self.radius + positive("radius", radius, allow_zero=True))

    def draw(self, ax, *, label: str | None = None, **style) -> None:
        """The points as dots (planar); ``label`` names them in a legend."""
        color = style.get("facecolor", style.get("color", "black"))
        ax.scatter(
            self.points[:, 0],
            self.points[:, 1],
            s=4,
            color=color,
            zorder=style.get("zorder", 3),
            label=label,
            linewidths=0,
        )

    def __repr__(self) -> str:
        return f"PointCloud(n={len(self)}, radius={self.radius:g})"
