"""Occupancy grids: a boolean map of square cells, with a distance that never overstates.

The exact distance is known at every cell *corner*.  The occupied set is a
union of closed lattice-aligned squares, so the point of it nearest to a
lattice vertex ``v`` is the clamp of ``v`` onto some square: a lattice vertex
itself.  One Euclidean distance transform
(``scipy.ndimage.distance_transform_edt``) over the vertices, with the
vertices that touch an occupied cell as its zeros, is therefore the exact
distance at every vertex.  Inside a cell the distance is 1-Lipschitz, so

    ``d(z) >= max over the cell's four corners v of (E(v) - |z - v|)``,

which is exact at the corners and at most one cell diagonal below the true
distance anywhere (each corner is within a diagonal, and some corner within
half of it, of ``z``).  This is the "interpolation where the bound
survives": the bilinear interpolant of ``E`` can overstate (next to a
diagonal neighbour), this cone bound never does.  Inside occupied space the
same bound on the free cells gives a lower bound of the (negative) signed
distance.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import distance_transform_edt

from .._validation import as_float_array, positive
from ..errors import InvalidArgumentError
from .obstacles import Obstacles, PathClearance
from .path import Path

__all__ = ["OccupancyGrid"]

_OUTSIDE = ("occupied", "free")


def _vertex_edt(touch: np.ndarray, res: float) -> np.ndarray:
    """Exact distance from each lattice vertex to the nearest ``touch`` vertex (inf if none)."""
    if not np.any(touch):
        return np.full(touch.shape, np.inf)
    return distance_transform_edt(~touch) * res


class OccupancyGrid(Obstacles):
    """A planar occupancy grid: occupied cells are obstacles, and so (by default) is the outside.

    Parameters
    ----------
    occupied : bool array (rows, cols)
        ``occupied[i, j]`` covers ``x in origin_x + [j, j + 1] * resolution`` and
        ``y in origin_y + [i, i + 1] * resolution``: row 0 is at the bottom
        (the ROS convention; :meth:`from_ros` flips the image, whose row 0 is the top).
    resolution : float
        The side of a cell [m].
    origin : (float, float)
        The lower-left corner of cell ``[0, 0]`` [m].
    outside : {"occupied", "free"}
        What the space outside the grid is.  It is unknown, so by default it
        is an obstacle: a path or a robot never leaves the map.

    Attributes
    ----------
    occupied, resolution, origin, outside
        As given (``occupied`` and ``origin`` read-only).
    source : str or None
        The map YAML it was read from (:meth:`from_ros`), else None.
    unknown_cells : int
        How many cells of that file were neither free nor occupied (they follow ``unknown=``).
    unknown : bool array (rows, cols) or None
        Which cells of that file were unknown (None for a grid not read from a file).

    Notes
    -----
    **Conservatism.**  :meth:`distance` is exact at cell corners and never
    above the true signed distance; it is at most one cell diagonal
    (``sqrt(2) * resolution``) below it (see the module docstring).
    :meth:`path_clearance` samples the path every quarter cell and subtracts
    half the spacing, so it is a lower bound too.
    """

    def __init__(self, occupied, resolution: float, origin=(0.0, 0.0), outside: str = "occupied") -> None:
        occ = np.asarray(occupied)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise InvalidArgumentError(f"occupied must be a 2-D array (rows, cols), got shape {occ.shape}")
        if occ.dtype != bool:
            if not np.all(np.isin(occ, (0, 1))):
                raise InvalidArgumentError("occupied must be boolean (or 0/1), got other values")
            occ = occ.astype(bool)
        self.resolution = positive("resolution", resolution)
        o = as_float_array("origin", origin)
        if o.shape != (2,) or not np.all(np.isfinite(o)):
            raise InvalidArgumentError(f"origin must be a finite (x, y) pair, got {origin!r}")
        if outside not in _OUTSIDE:
            raise InvalidArgumentError(f"outside must be 'occupied' or 'free', got {outside!r}")
        self.occupied = occ.copy()
        self.occupied.setflags(write=False)
        self.origin = o.copy()
        self.origin.setflags(write=False)
        self.outside = outside
        self.dim = 2
        self.shape = occ.shape
        self._n_occ = int(np.count_nonzero(occ))
        self._ox, self._oy = float(o[0]), float(o[1])
        R, C = occ.shape
        self._R, self._C = R, C
        self._hi = (self._ox + C * self.resolution, self._oy + R * self.resolution)
        pad = np.pad(occ, 1, constant_values=outside == "occupied")
        touch = pad[:-1, :-1] | pad[1:, :-1] | pad[:-1, 1:] | pad[1:, 1:]  # (R+1, C+1) vertices
        self._E = _vertex_edt(touch, self.resolution)
        self._Ef = self._E.ravel()
        self._F: np.ndarray | None = None  # distance from each vertex to the free cells, on first need
        self.source: str | None = None  # the map file it was read from, if any
        self.unknown_cells = 0  # cells that were unknown in that file
        self.unknown: np.ndarray | None = None  # which cells were unknown in that file, if read from one

    # ------------------------------------------------------------------ basics
    @classmethod
    def from_ros(cls, yaml_path, unknown: str = "occupied") -> OccupancyGrid:
        """Load a ROS ``map_server`` map (YAML + PGM/PNG), exactly as map_server reads it.

        A cell is free only where map_server would publish 0 and occupied where
        it would publish 100 (see :mod:`mininav.geometry.maps` for the modes,
        ``negate`` and the thresholds); every other cell follows ``unknown``.

        Parameters
        ----------
        yaml_path : str or path-like
            The map's YAML file; its ``image`` is relative to it.
        unknown : {"occupied", "free"}
            What the unknown cells (and the space outside the map) are.  By
            default occupied: a navigation library must not drive into the unknown.

        Raises
        ------
        MapFileError
            The YAML or the image does not exist (a ``FileNotFoundError`` and a ``ValueError``).
        InvalidArgumentError
            A missing or bad field, or an unreadable image; the message names the file.
        """
        from .maps import read_ros

        if unknown not in _OUTSIDE:
            raise InvalidArgumentError(f"unknown must be 'occupied' or 'free', got {unknown!r}")
        m = read_ros(yaml_path)
        known = (m.values == 0) | (m.values == 100)
        occupied = (m.values == 100) | (~known if unknown == "occupied" else False)
        grid = cls(occupied, m.resolution, m.origin, outside=unknown)
        grid.source = m.source
        grid.unknown_cells = int(np.count_nonzero(~known))
        grid.unknown = ~known
        grid.unknown.setflags(write=False)
        return grid

    def __len__(self) -> int:
        return self._n_occ + (1 if self.outside == "occupied" else 0)

    @property
    def cells(self) -> int:
        """The number of cells, ``rows * cols``."""
        return self._R * self._C

    def _free_edt(self) -> np.ndarray:
        F = self._F
        if F is None:
            pad = np.pad(~self.occupied, 1, constant_values=self.outside == "free")
            touch = pad[:-1, :-1] | pad[1:, :-1] | pad[:-1, 1:] | pad[1:, 1:]
            F = self._F = _vertex_edt(touch, self.resolution)
        return F

    def distance(self, z):
        """A lower bound of the signed distance from ``z`` to the occupied space (negative inside).

        Exact at cell corners, at most one cell diagonal below the true value.
        ``z`` of shape ``(2,)`` gives a float; ``(N, 2)`` gives ``(N,)``.
        """
        if type(z) is np.ndarray and z.shape == (2,) and z.dtype == np.float64:
            zx, zy = z.tolist()
            res = self.resolution
            u, w = (zx - self._ox) / res, (zy - self._oy) / res
            if 0.0 <= u < self._C and 0.0 <= w < self._R:  # the hot path: inside the map
                j, i = int(u), int(w)
                C1 = self._C + 1
                fu, fw = (u - j) * res, (w - i) * res
                gu, gw = res - fu, res - fw
                k = i * C1 + j
                if not self.occupied[i, j]:
                    E = self._Ef
                    return max(
                        E[k] - math.hypot(fu, fw),
                        E[k + 1] - math.hypot(gu, fw),
                        E[k + C1] - math.hypot(fu, gw),
                        E[k + C1 + 1] - math.hypot(gu, gw),
                    )
                F = self._free_edt().ravel()  # inside: minus the way to the nearest free corner
                return -min(
                    F[k] + math.hypot(fu, fw),
                    F[k + 1] + math.hypot(gu, fw),
                    F[k + C1] + math.hypot(fu, gw),
                    F[k + C1 + 1] + math.hypot(gu, gw),
                )
        z = np.asarray(z, dtype=float)
        if z.shape[-1:] != (2,) or z.ndim > 2:
            raise InvalidArgumentError(f"z must have shape (2,) or (N, 2), got shape {z.shape}")
        if not np.all(np.isfinite(z)):
            raise InvalidArgumentError("z must be finite (points in the plane)")
        out = self._batch(z.reshape(-1, 2))
        return float(out[0]) if z.ndim == 1 else out

    def _batch(self, Z: np.ndarray) -> np.ndarray:
        res, R, C = self.resolution, self._R, self._C
        lo = np.array([self._ox, self._oy])
        hi = np.array(self._hi)
        P = np.clip(Z, lo, hi)  # points outside the map are measured from the nearest map point
        off = np.hypot(Z[:, 0] - P[:, 0], Z[:, 1] - P[:, 1])
        outside = off > 0.0
        uv = (P - lo) / res
        j = np.clip(np.floor(uv[:, 0]).astype(np.intp), 0, C - 1)
        i = np.clip(np.floor(uv[:, 1]).astype(np.intp), 0, R - 1)
        fu = P[:, 0] - (self._ox + j * res)
        fw = P[:, 1] - (self._oy + i * res)
        gu, gw = res - fu, res - fw
        corners = ((0, 0, fu, fw), (0, 1, gu, fw), (1, 0, fu, gw), (1, 1, gu, gw))
        occ = self.occupied[i, j]
        if self.outside == "occupied":
            occ = occ | outside
        out = np.empty(len(Z))
        free = ~occ
        if np.any(free):
            Ei = np.full(int(free.sum()), -np.inf)
            for di, dj, a, b in corners:
                Ei = np.maximum(Ei, self._E[i[free] + di, j[free] + dj] - np.hypot(a[free], b[free]))
            out[free] = Ei - off[free]  # 1-Lipschitz from the clamped point (outside = "free")
        if np.any(occ):
            F = self._free_edt()
            Fi = np.full(int(occ.sum()), np.inf)
            for di, dj, a, b in corners:
                Fi = np.minimum(Fi, F[i[occ] + di, j[occ] + dj] + np.hypot(a[occ], b[occ]))
            out[occ] = -(Fi + off[occ])  # the depth is at most the way to the nearest free corner
        return out

    def exact_distance(self, z) -> np.ndarray:
        """The exact distance from each free point of ``z`` (N, 2) to the occupied squares (and the
        outside, when it is occupied); at occupied points, the same (negative) bound as :meth:`distance`.

        Local and vectorized: the cone bound of the four corners caps the true distance from above
        (``min E(v) + |z - v|``), so only the occupied cells within that reach are measured, each as a
        closed square.  Used by :func:`plan_path` near a bottleneck, where :meth:`distance` may fall
        short by up to a cell diagonal.
        """
        Z = np.asarray(z, dtype=float).reshape(-1, 2)
        out = self._batch(Z)
        res, (ox, oy) = self.resolution, (self._ox, self._oy)
        inside = (Z[:, 0] >= ox) & (Z[:, 0] < self._hi[0]) & (Z[:, 1] >= oy) & (Z[:, 1] < self._hi[1])
        todo = np.flatnonzero(inside & (out >= 0.0))
        if len(todo) == 0:
            return out
        P = Z[todo]
        j = np.minimum(((P[:, 0] - ox) / res).astype(np.intp), self._C - 1)
        i = np.minimum(((P[:, 1] - oy) / res).astype(np.intp), self._R - 1)
        fu, fw = P[:, 0] - (ox + j * res), P[:, 1] - (oy + i * res)
        up = np.full(len(P), np.inf)
        for di, dj, a, b in (
            (0, 0, fu, fw),
            (0, 1, res - fu, fw),
            (1, 0, fu, res - fw),
            (1, 1, res - fu, res - fw),
        ):
            up = np.minimum(up, self._E[i + di, j + dj] + np.hypot(a, b))
        reach = np.ceil(np.minimum(up, 1e9) / res).astype(np.intp) + 1  # cells either side
        fill = self.outside == "occupied"
        for W in np.unique(reach).tolist():
            sel = np.flatnonzero(reach == W)
            pad = np.pad(self.occupied, W, constant_values=fill)
            off = np.arange(-W, W + 1)
            for s in range(0, len(sel), max(1, 400_000 // (2 * W + 1) ** 2)):
                k = sel[s : s + max(1, 400_000 // (2 * W + 1) ** 2)]
                ci = i[k, None, None] + off[None, :, None]  # cell rows and columns of the window
                cj = j[k, None, None] + off[None, None, :]
                occ = pad[ci + W, cj + W]
                x0, y0 = ox + cj * res, oy + ci * res
                px, py = P[k, 0, None, None], P[k, 1, None, None]
                dx = np.maximum(0.0, np.maximum(x0 - px, px - (x0 + res)))
                dy = np.maximum(0.0, np.maximum(y0 - py, py - (y0 + res)))
                d = np.where(occ, np.hypot(dx, dy), np.inf)
                out[todo[k]] = np.min(d.reshape(len(k), -1), axis=1)
        return out

    def path_clearance(self, path: Path, spacing: float | None = None) -> PathClearance:
        """A lower bound of the clearance: samples every quarter cell (or ``spacing``), minus half of it."""
        if len(self) == 0:
            return PathClearance(math.inf, 0.0, -1)
        h = (
            min(0.25 * self.resolution, path.length / 8.0)
            if spacing is None
            else positive("spacing", spacing)
        )
        t, pts = path.sample(h)
        dist = self._batch(np.asarray(pts, float))
        k = int(np.argmin(dist))
        return PathClearance(float(dist[k]) - 0.5 * h, float(t[k]), self.nearest_cell(pts[k]))

    def locate(self, z) -> str | None:
        """``"outside the map"`` (when the outside is occupied), ``"in unknown cells"`` (a cell the map
        file left unknown, read as occupied), ``"inside an obstacle"`` (an occupied cell), else None."""
        z = np.asarray(z, dtype=float)
        res = self.resolution
        u, w = (float(z[0]) - self._ox) / res, (float(z[1]) - self._oy) / res
        if not (0.0 <= u <= self._C and 0.0 <= w <= self._R):
            return "outside the map" if self.outside == "occupied" else None
        j, i = min(int(u), self._C - 1), min(int(w), self._R - 1)
        if not self.occupied[i, j]:
            return None
        if self.unknown is not None and self.unknown[i, j]:
            return "in unknown cells"
        return "inside an obstacle"

    def nearest_cell(self, z) -> int:
        """The index (for :meth:`describe`) of the occupied cell nearest to ``z``; ``len(self) - 1``
        when the outside of the map is nearer (and counts as occupied)."""
        z = np.asarray(z, dtype=float)
        res = self.resolution
        border = math.inf
        if self.outside == "occupied":
            lo, hi = (self._ox, self._oy), self._hi
            border = max(0.0, min(z[0] - lo[0], z[1] - lo[1], hi[0] - z[0], hi[1] - z[1]))
        if self._n_occ == 0:
            return -1 if border == math.inf else self._n_occ
        reach = max(float(self.distance(z)), 0.0) + 2.0 * math.sqrt(2.0) * res
        reach = min(reach, border + 2 * res) if border < math.inf else reach
        j0 = max(0, int(math.floor((z[0] - reach - self._ox) / res)))
        j1 = min(self._C, int(math.ceil((z[0] + reach - self._ox) / res)) + 1)
        i0 = max(0, int(math.floor((z[1] - reach - self._oy) / res)))
        i1 = min(self._R, int(math.ceil((z[1] + reach - self._oy) / res)) + 1)
        ii, jj = np.nonzero(self.occupied[i0:i1, j0:j1])
        if ii.size == 0:
            return self._n_occ if border < math.inf else -1
        ii, jj = ii + i0, jj + j0
        dx = np.maximum(0.0, np.maximum(self._ox + jj * res - z[0], z[0] - (self._ox + (jj + 1) * res)))
        dy = np.maximum(0.0, np.maximum(self._oy + ii * res - z[1], z[1] - (self._oy + (ii + 1) * res)))
        k = int(np.argmin(np.hypot(dx, dy)))
        if border < float(np.hypot(dx[k], dy[k])):
            return self._n_occ
        flat = np.flatnonzero(self.occupied.ravel() == 1)
        return int(np.searchsorted(flat, ii[k] * self._C + jj[k]))

    def describe(self, index: int) -> str:
        if index == self._n_occ and self.outside == "occupied":
            return "the space outside the map (unknown, counted as occupied)"
        if not 0 <= index < self._n_occ:
            return super().describe(index)
        flat = np.flatnonzero(self.occupied.ravel())[index]
        i, j = divmod(int(flat), self._C)
        x0, y0 = self._ox + j * self.resolution, self._oy + i * self.resolution
        return (
            f"occupied cell (row {i}, col {j}) at x in [{x0:.4g}, {x0 + self.resolution:.4g}], "
            f"y in [{y0:.4g}, {y0 + self.resolution:.4g}]"
        )

    # ---------------------------------------------------------- capabilities
    def boundary_samples(self, points_per_unit: int):
        """Samples on the cell edges between occupied and free space (and the map's border when the
        outside is occupied), ``points_per_unit`` per unit length, at least one per edge."""
        res = self.resolution
        pad = np.pad(self.occupied, 1, constant_values=self.outside == "occupied")
        n = max(1, int(math.ceil(res * float(points_per_unit))))
        t = (np.arange(n) + 0.5) / n
        # horizontal edges: between rows i - 1 and i, for cell column j (y = oy + i res)
        hi_, hj = np.nonzero(pad[:-1, 1:-1] != pad[1:, 1:-1])
        vi, vj = np.nonzero(pad[1:-1, :-1] != pad[1:-1, 1:])
        hx = (self._ox + (hj[:, None] + t[None, :]) * res).ravel()
        hy = np.repeat(self._oy + hi_ * res, n)
        vx = np.repeat(self._ox + vj * res, n)
        vy = (self._oy + (vi[:, None] + t[None, :]) * res).ravel()
        q = np.column_stack([np.concatenate([hx, vx]), np.concatenate([hy, vy])])
        return q, np.full(len(q), 0.5 * res / n)

    def extent(self):
        return np.array([self._ox, self._oy]), np.array(self._hi)

    def draw(self, ax, *, label: str | None = None, **style) -> None:
        """The occupied cells as an image (free cells transparent); ``label`` names them in a legend."""
        from matplotlib.colors import ListedColormap

        color = style.get("facecolor", style.get("color", "black"))
        ax.imshow(
            self.occupied.astype(float),
            origin="lower",
            extent=(self._ox, self._hi[0], self._oy, self._hi[1]),
            cmap=ListedColormap([(1, 1, 1, 0), color]),
            vmin=0.0,
            vmax=1.0,
            interpolation="nearest",
            zorder=style.get("zorder", 3),
        )
        if label is not None:
            ax.plot([], [], "s", color=color, label=label)  # a legend entry for the image

    def __repr__(self) -> str:
        return (
            f"OccupancyGrid(shape={self.shape}, resolution={self.resolution:g}, "
            f"origin={self.origin.tolist()}, occupied={self._n_occ}, outside={self.outside!r})"
        )
