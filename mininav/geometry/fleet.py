"""Robots among robots: the positions a fleet shares at each sample, and each robot's buffered cell.

``N`` robots, discs of radii ``r_i``, sample together at ``t_k`` and share their positions
``p_i = z_i(t_k)``.  Robot ``i``'s *buffered Voronoi cell* (Zhou, Wang, Bandyopadhyay and
Schwager, "Fast, on-line collision avoidance for dynamic vehicles using buffered Voronoi cells",
IEEE RA-L 2017) is where it may put its centre until the next sample:

    C_i = { q : n_ij . (q - p_i) < g_ij / 2  for every j != i },
    n_ij = (p_j - p_i) / |p_j - p_i|,   g_ij = |p_j - p_i| - r_i - r_j,

each robot taking its half of every gap along the line joining the two centres: the reciprocal
share.  If robot ``i``'s centre stays in ``C_i`` and robot ``j``'s in ``C_j`` during the hold, then
``n_ij . (q_j - q_i) > |p_j - p_i| - g_ij = r_i + r_j``, so the two discs never touch, whatever else
the robots do.  Nothing about the other robots' speeds or inputs is assumed: only that every robot
keeps to its own cell, and that they sample together.

:class:`Fleet` holds the shared positions; :meth:`Fleet.cell` gives robot ``i`` its obstacle set, a
:class:`RobotCell`: a set that moves (its controller needs ``dt=``), whose sets at a sample are
the :class:`HalfPlanes` outside ``C_i`` (the same for every horizon up to the next sample: the
cell is the robot's for the whole hold).

The geometry knows nothing of systems: points in, sets out.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_float_array, check_time, per_entry
from ..errors import InvalidArgumentError
from .halfplanes import HalfPlanes
from .obstacles import Obstacles, PathClearance
from .path import Path

__all__ = ["Fleet", "RobotCell"]

#: :meth:`Fleet.cell_distance` first tries each robot's this many nearest half-planes (exact where
#: no farther one can hold the minimum).
NEAR = 12


class Fleet:
    """The discs of ``N`` robots and the positions they share at their common samples.

    Parameters
    ----------
    positions : array (N, p)
        The robots' centres at ``t = 0`` (pairwise apart: ``|p_i - p_j| > r_i + r_j``).
    radii : float or array (N,)
        Each robot's disc radius [m] (> 0; a number applies to every robot).

    Attributes
    ----------
    radii : ndarray (N,)
        Read-only.
    t : float
        The time of the positions held [s].
    positions : ndarray (N, p)
        The centres at ``t`` (read-only).
    """

    def __init__(self, positions, radii) -> None:
        P = self._checked("positions", positions, None)
        self.radii = per_entry("radii", radii, P.shape[0], "robot")
        self.radii.setflags(write=False)
        self.dim = P.shape[1]
        gap = self.gaps(P)
        if np.min(gap) <= 0.0:
            i, j = np.unravel_index(int(np.argmin(gap)), gap.shape)
            raise InvalidArgumentError(
                f"positions: robots {i} and {j} overlap at t = 0 (gap {gap[i, j]:.3g} m between their discs)"
            )
        self.t = 0.0
        self.positions = P
        self._cells: dict[int, HalfPlanes] = {}  # robot -> its cell's outside at self.t
        self._all: tuple[np.ndarray, np.ndarray] | None = None  # every cell at once, at self.t
        self._parts: list[np.ndarray] = []  # the cells' normals by component
        self._near: tuple | None = None  # the nearest half-planes per robot (cells())

    def __len__(self) -> int:
        return len(self.radii)

    def _checked(self, name: str, positions, n: int | None) -> np.ndarray:
        P = as_float_array(name, positions)
        if P.ndim != 2 or P.shape[1] < 1 or P.shape[0] < 1:
            raise InvalidArgumentError(
                f"{name} must have shape (N, p), one row per robot, got shape {P.shape}"
            )
        if n is not None and P.shape != (n, self.dim):
            raise InvalidArgumentError(
                f"{name} must have shape {(n, self.dim)} (one row per robot), got {P.shape}"
            )
        if not np.all(np.isfinite(P)):
            raise InvalidArgumentError(f"{name} must be finite")
        P = P.copy()
        P.setflags(write=False)
        return P

    def observe(self, t, positions) -> None:
        """The sample at ``t`` [s]: every robot's centre now, shape ``(N, p)`` (before any robot steps)."""
        t = check_time(t)
        if t < self.t:
            raise InvalidArgumentError(
                f"t must not go back: the fleet's last sample is at t = {self.t!r}, got {t!r}"
            )
        self.positions = self._checked("positions", positions, len(self))
        self.t = t
        self._cells.clear()
        self._all = None

    def reset(self, positions) -> None:
        """Start again at ``t = 0`` with the centres ``positions`` ``(N, p)`` (a new run)."""
        P = self._checked("positions", positions, len(self))
        self.t = 0.0
        self.positions = P
        self._cells.clear()
        self._all = None

    def gaps(self, positions=None) -> np.ndarray:
        """The gaps ``|p_i - p_j| - r_i - r_j`` between the discs, ``(..., N, N)`` (``inf`` on the
        diagonal) for centres ``(..., N, p)``: the held ones, or ``positions`` (any leading axes)."""
        P = self.positions if positions is None else np.asarray(positions, dtype=float)
        sq = None  # |p_i - p_j|^2 by components: the sum np.linalg.norm forms, without its strided reduce
        for q in range(P.shape[-1]):
            w = P[..., :, None, q] - P[..., None, :, q]
            sq = w * w if sq is None else sq + w * w
        assert sq is not None  # (p >= 1: Fleet checks it)
        D = np.sqrt(sq)
        G = D - self.radii[:, None] - self.radii[None, :]
        diag = np.arange(G.shape[-1])
        G[..., diag, diag] = np.inf
        return G

    def cell(self, i: int) -> RobotCell:
        """Robot ``i``'s obstacle set: the outside of its buffered cell, a set that moves."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < len(self):
            raise InvalidArgumentError(f"i must be a robot index in [0, {len(self)}), got {i!r}")
        return RobotCell(self, int(i))

    def outside_cell(self, i: int, t) -> HalfPlanes:
        """The half-planes outside robot ``i``'s buffered cell at the sample ``t`` (see the module)."""
        t = check_time(t)
        if t != self.t:
            raise InvalidArgumentError(
                f"the fleet holds the positions of t = {self.t!r}, not of t = {t!r}: call "
                "fleet.observe(t, positions) at every sample, before the robots step"
            )
        hit = self._cells.get(i)
        if hit is not None:
            return hit
        P, r = self.positions, self.radii
        others = np.delete(np.arange(len(self)), i)
        w = P[others] - P[i]
        D = np.linalg.norm(w, axis=1)
        if np.any(D <= 0.0):
            j = int(others[np.flatnonzero(D <= 0.0)[0]])
            raise InvalidArgumentError(
                f"robots {i} and {j} share a centre at t = {t!r}: no cell separates them"
            )
        n = w / D[:, None]
        g = D - r[i] - r[others]
        cell = _OutsideCell(n, n @ P[i] + 0.5 * g, others)
        self._cells[i] = cell
        return cell

    def cells(self) -> tuple[np.ndarray, np.ndarray]:
        """Every robot's cell at the held sample: ``(normals (N, N, p), offsets (N, N))``.

        Row ``i`` holds the half-planes ``n_ij . q >= c_ij`` outside robot ``i``'s cell
        (:meth:`outside_cell`'s, facing robot ``j``); the diagonal is no half-plane (normal 0,
        offset ``inf``).  Computed once per sample, for all robots at once.
        """
        if self._all is None:
            P, r = self.positions, self.radii
            N = len(self)
            W = P[None, :, :] - P[:, None, :]  # W[i, j] = p_j - p_i
            D = np.linalg.norm(W, axis=2)
            diag = np.arange(N)
            D[diag, diag] = np.inf
            if np.any(D <= 0.0):
                i, j = np.unravel_index(int(np.argmin(D)), D.shape)
                raise InvalidArgumentError(
                    f"robots {i} and {j} share a centre at t = {self.t!r}: no cell separates them"
                )
            n = W / D[..., None]  # 0 on the diagonal
            g = D - r[:, None] - r[None, :]
            offsets = np.einsum("ijp,ip->ij", n, P) + 0.5 * g  # inf on the diagonal
            n.setflags(write=False)
            offsets.setflags(write=False)
            self._all = (n, offsets)
            self._parts = [np.ascontiguousarray(n[..., q]) for q in range(n.shape[-1])]
            # Each robot's NEAR nearest half-gaps, and the next one: the pruned queries' test.
            K = min(N - 1, NEAR)
            half = 0.5 * g  # inf on the diagonal
            if K < N - 1:
                order = np.argpartition(half, K, axis=1)
                near = np.ascontiguousarray(order[:, :K])
                rows = np.arange(N)[:, None]
                self._near = (
                    offsets[rows, near], [a[rows, near] for a in self._parts],
                    np.min(half[rows, near], axis=1), half[rows[:, 0], order[:, K]],
                )  # fmt: skip
            else:
                self._near = None
        return self._all

    def cell_distance(self, Z, rows=None) -> np.ndarray:
        """Row by row, the distance of robot ``i``'s points ``Z[i]`` to the outside of its own cell.

        ``Z`` is ``(N, p)`` (one point a robot, giving ``(N,)``) or ``(N, K, p)`` (``K`` points a
        robot, giving ``(N, K)``); :meth:`outside_cell`'s ``distance``, for every robot in one call.
        ``rows`` (an index array): row ``k`` of ``Z`` is robot ``rows[k]``'s (default: every robot).
        """
        _, c = self.cells()
        Z = np.asarray(Z, dtype=float)
        if self._near is not None:
            return self._pruned(Z, rows)
        return self._full(Z, c, self._parts, rows)

    def _pruned(self, Z: np.ndarray, rows) -> np.ndarray:
        """:meth:`cell_distance` over each robot's ``NEAR`` nearest half-planes, where that is exact.

        With ``rho`` the farthest query point from the robot's centre ``p_i``, the half-plane facing
        ``j`` gives ``c_ij - n_ij . z = g_ij / 2 - n_ij . (z - p_i)`` within ``rho`` of ``g_ij / 2``,
        so where the next half-gap beyond the nearest ones exceeds the least of them by more than
        ``2 rho`` (and rounding), no other half-plane holds the minimum: the same terms, the same
        floats.  The other rows take every half-plane.
        """
        assert self._near is not None
        c_near, parts_near, least, beyond = self._near
        P = self.positions
        idx = np.arange(len(self)) if rows is None else np.asarray(rows)
        off = Z - (P[idx] if Z.ndim == 2 else P[idx][:, None, :])
        rho = np.sqrt(np.sum(off * off, axis=-1))
        if Z.ndim == 3:
            rho = np.max(rho, axis=1)
        lo, hi = least[idx] + rho, beyond[idx] - rho
        exact = hi > lo + 1e-9 * (1.0 + np.abs(lo) + np.abs(hi))  # (NaN fails it: every half-plane)
        if rows is None:
            out = self._full(Z, c_near, parts_near, None)
        else:
            out = self._full(Z, c_near[idx], [a[idx] for a in parts_near], None)
        rest = np.flatnonzero(~exact)
        if len(rest):
            _, c = self.cells()
            out[rest] = self._full(Z[rest], c, self._parts, idx[rest])
        return out

    @staticmethod
    def _full(Z: np.ndarray, c: np.ndarray, parts: list, rows) -> np.ndarray:
        """``min_j (c_ij - n_ij . z)`` per row over the half-planes given (``rows``: gather them first)."""
        if rows is not None:
            c, parts = c[rows], [a[rows] for a in parts]
        if Z.ndim == 2:
            dot = parts[0] * Z[:, :1]
            for q in range(1, len(parts)):
                dot += parts[q] * Z[:, q : q + 1]
            return np.min(c - dot, axis=1)
        dot = parts[0][:, None, :] * Z[:, :, :1]
        for q in range(1, len(parts)):
            dot += parts[q][:, None, :] * Z[:, :, q : q + 1]
        return np.min(c[:, None, :] - dot, axis=2)

    def __repr__(self) -> str:
        return f"Fleet(N={len(self)}, t={self.t:g})"


class _OutsideCell(HalfPlanes):
    """The :class:`HalfPlanes` outside one robot's cell, half-plane ``k`` facing robot ``others[k]``
    (its description is written when asked for, not at every sample for every neighbour)."""

    def __init__(self, normals, offsets, others: np.ndarray) -> None:
        super().__init__(normals, offsets)
        self._others = others

    def describe(self, index: int) -> str:
        if not 0 <= index < len(self):
            return super().describe(index)
        j = int(self._others[index])
        return f"the half of the gap to robot {j} that is robot {j}'s"


class RobotCell(Obstacles):
    """Robot ``i``'s obstacle set among a :class:`Fleet`: the outside of its buffered cell (see the module).

    A set that moves: at a sample ``t`` (the fleet's, after :meth:`Fleet.observe`) :meth:`at` and
    :meth:`swept` give the :class:`HalfPlanes` outside ``C_i``, for any horizon up to the next
    sample (the other robots keep to their own cells).  It has no distance without a time.  Its
    "speed bound" is ``inf``: the promise needs none (each robot keeps to its cell instead).
    """

    moving = True

    def __init__(self, fleet: Fleet, i: int) -> None:
        self.fleet = fleet
        self.index = i
        self.dim = fleet.dim
        self.max_speed = np.full(len(fleet) - 1, np.inf)
        self.max_speed.setflags(write=False)

    def __len__(self) -> int:
        return len(self.fleet) - 1

    def centers_at(self, t) -> np.ndarray:
        """The other robots' centres at the sample ``t``, ``(N - 1, p)``."""
        check_time(t)
        if float(t) != self.fleet.t:
            self.fleet.outside_cell(self.index, t)  # raises, naming the times
        return np.delete(self.fleet.positions, self.index, axis=0)

    def at(self, t) -> HalfPlanes:
        return self.fleet.outside_cell(self.index, t)

    def swept(self, t, horizon) -> HalfPlanes:
        """The cell's outside at the sample ``t``: valid until the next sample (any ``horizon``)."""
        out = self.fleet.outside_cell(self.index, t)
        if not horizon >= 0.0:
            raise InvalidArgumentError(f"horizon must be >= 0, got {horizon!r}")
        return out

    def inflate(self, radius: float) -> Obstacles:
        raise InvalidArgumentError(
            "a robot's cell already accounts for the robots' radii (Fleet(positions, radii)): inflate "
            "the static obstacles only, before the union with fleet.cell(i)"
        )

    def _no_time(self, what: str) -> InvalidArgumentError:
        return InvalidArgumentError(
            f"{self!r} has no {what} without a time: the robots move; use .at(t).{what}(...) at a sample"
        )

    def distance(self, z):
        raise self._no_time("distance")

    def path_clearance(self, path: Path, spacing: float | None = None) -> PathClearance:
        raise self._no_time("path_clearance")

    def describe(self, index: int) -> str:
        if not 0 <= index < len(self):
            return super().describe(index)
        j = index if index < self.index else index + 1
        return f"robot {j} (radius {self.fleet.radii[j]:g}, robot {self.index}'s neighbour)"

    def __repr__(self) -> str:
        return f"RobotCell(robot {self.index} of {len(self.fleet)})"
