"""The obstacle interface, and the composite sets built from any obstacle set.

An obstacle set is a closed set ``O`` in the output space ``R^p``.  The
controller and the safe levels need one thing of it: a signed, vectorized
distance that never overstates the true distance to ``O`` (negative inside).
Everything else is an optional capability that a safe level or a figure asks
for by name, never by type:

* :meth:`Obstacles.boundary_samples` - points on the boundary with a bound on
  the gap between them (the sampled level of eqs. 23, 26, 30);
* :meth:`Obstacles.quadratic_minimum` - the exact ``min over O of
  (q - ze)' S (q - ze)`` (the anisotropic quadratic level of eq. 26);
* :meth:`Obstacles.draw` - figures;
* :meth:`Obstacles.extent` - a bounding box (the planner).

A set that moves (:class:`~mininav.MovingCircles`, or a union holding one) has
``moving`` True and no distance without a time: :meth:`Obstacles.at` gives the
static set at an instant, :meth:`Obstacles.swept` the static set of every place
it can reach over a horizon.  A static set is its own answer to both.

The geometry knows nothing of systems: points in, numbers out.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from .._validation import check_time, positive
from ..errors import InvalidArgumentError
from .path import Path

__all__ = ["Obstacles", "PathClearance", "Union", "Inflated"]


class PathClearance(NamedTuple):
    """The closest approach of a path to an obstacle set.

    Attributes
    ----------
    clearance : float
        A lower bound of the smallest signed distance from the path to ``O``
        (exact for the sets that compute it exactly; see each set).
    arc_length : float
        The arc length of the closest approach.
    index : int
        The primitive obstacle closest there (-1 when the set has no primitives).
    """

    clearance: float
    arc_length: float
    # The field shadows tuple.index (a documented name, kept): mypy flags the override.
    index: int  # type: ignore[assignment]


class Obstacles:
    """A closed obstacle set in ``R^dim``: the interface every obstacle set implements.

    Subclasses set :attr:`dim` and implement :meth:`distance`; they may
    override :meth:`path_clearance` with an exact version and implement the
    optional capabilities (:meth:`boundary_samples`,
    :meth:`quadratic_minimum`, :meth:`draw`, :meth:`extent`).

    Attributes
    ----------
    dim : int
        ``p``, the dimension of the output space.
    moving : bool
        True when some part of the set moves (then :meth:`at` / :meth:`swept` give static sets,
        and :meth:`distance` needs a time); False for a static set.
    """

    dim: int
    moving: bool = False

    # ------------------------------------------------------------- required
    def distance(self, z):
        """Signed distance from the point(s) ``z`` to the set (negative inside).

        ``z`` of shape ``(p,)`` gives a float; ``(N, p)`` gives ``(N,)``.  The
        value never exceeds the true signed distance; ``inf`` for an empty set.
        """
        raise NotImplementedError(f"{type(self).__name__} must implement distance(z)")

    def __len__(self) -> int:
        """The number of primitive obstacles (0: nothing to avoid)."""
        raise NotImplementedError(f"{type(self).__name__} must implement __len__")

    def distance_at(self, z: tuple) -> float:
        """:meth:`distance` at one point given as a tuple of Python floats, as a float: the distance the safe
        level (eqs. 23-30) reads at a reference.

        The scalar loops (the discrete governor's tests along a path, :meth:`~mininav.Path.point`) call
        it; sets with a plain-Python distance override it with the same arithmetic.
        """
        return float(self.distance(np.array(z, dtype=float)))

    # ------------------------------------------------------------ defaults
    def path_clearance(self, path: Path, spacing: float | None = None) -> PathClearance:
        """A lower bound of the smallest signed distance from ``path`` to the set.

        The default samples the path every ``spacing`` (default: 1/200 of its
        length, at most 0.01) and subtracts ``spacing / 2``: the true distance
        is 1-Lipschitz and the path is at most ``spacing / 2`` from a sample,
        so the result never overstates the clearance.
        """
        if len(self) == 0:
            return PathClearance(math.inf, 0.0, -1)
        h = min(0.01, path.length / 200.0) if spacing is None else positive("spacing", spacing)
        t, pts = path.sample(h)
        dist = np.asarray(self.distance(pts), dtype=float)
        k = int(np.argmin(dist))
        return PathClearance(float(dist[k]) - 0.5 * h, float(t[k]), -1)

    def describe(self, index: int) -> str:
        """A short description of primitive ``index``, for messages."""
        return f"an obstacle of {type(self).__name__}" if index < 0 else f"obstacle {index}"

    # -------------------------------------------------------- capabilities
    def boundary_samples(self, points_per_unit: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Points on the boundary and, per point, a bound on the gap to the nearest sample.

        Returns ``(Q, delta)``: every boundary point lies within ``delta[i]``
        of some ``Q[i]``.  None when the set cannot sample its boundary.
        """
        return None

    def quadratic_minimum(self, S: np.ndarray) -> Callable[[np.ndarray], float] | None:
        """A function ``ze -> min over O of (q - ze)' S (q - ze)`` (exact), or None if unavailable."""
        return None

    def extent(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(lo, hi)``: a box holding every obstacle, or None for an unbounded or empty set."""
        return None

    def exact_distance(self, z) -> np.ndarray | None:
        """A tighter lower bound of the distance at the points ``z`` (N, p): exact outside the set.

        For sets whose :meth:`distance` is conservative (an occupancy grid's falls short by up to a
        cell diagonal); the planner asks for it near a bottleneck.  None (the default) when the
        set's :meth:`distance` is already as good as it knows.
        """
        return None

    def lattice_distance(self, axes, cap: float) -> np.ndarray:
        """:meth:`distance` at every node of the lattice ``axes[0] x axes[1] (x axes[2])`` (``"ij"``
        order), as an array of that shape: exactly it wherever it is below ``cap``, elsewhere any
        lower bound of the true distance that is at least ``cap``.  The planner's lattice; the default
        asks :meth:`distance` at every node, a set may answer faster (circles stamp each disc's window).
        """
        shape = tuple(len(a) for a in axes)
        mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))
        return np.asarray(self.distance(mesh), dtype=float).reshape(shape)

    def locate(self, z) -> str | None:
        """Where the point ``z`` lies, for messages: ``"inside an obstacle"`` (or, for a map,
        ``"outside the map"`` / ``"in unknown cells"``), None when it is outside the set."""
        return "inside an obstacle" if float(self.distance(np.asarray(z, dtype=float))) < 0 else None

    def draw(self, ax, *, label: str | None = None, **style) -> None:
        """Draw the set on matplotlib axes (planar sets); ``label`` names it in a legend."""
        raise InvalidArgumentError(f"obstacles of type {type(self).__name__} cannot be drawn")

    # ---------------------------------------------------------------- time
    def at(self, t) -> Obstacles:
        """The set at time ``t`` [s], a static set: a static set returns itself."""
        check_time(t)
        return self

    def swept(self, t, horizon) -> Obstacles:
        """A static set holding every point any obstacle can occupy during ``[t, t + horizon]``.

        ``horizon`` [s] is finite and >= 0.  A static set returns itself.
        """
        check_time(t)
        positive("horizon", horizon, allow_zero=True)
        return self

    # ---------------------------------------------------------- combinators
    def __or__(self, other: Obstacles) -> Obstacles:
        return Union([self, other])

    def inflate(self, radius: float) -> Obstacles:
        """The set grown by ``radius`` >= 0: what a robot of that radius must avoid with its centre."""
        return Inflated(self, radius)


def _check_obstacles(name: str, value) -> Obstacles:
    if not isinstance(value, Obstacles):
        raise InvalidArgumentError(
            f"{name} must be a mininav obstacle set (Circles, Polygons, PointCloud, OccupancyGrid, ...), "
            f"got {type(value).__name__}"
        )
    return value


class Union(Obstacles):
    """The union of obstacle sets of one dimension: ``distance`` is the smallest of theirs.

    Build one with ``a | b``.  It is as exact as its parts.  It moves (``moving``) when a part
    does: then :meth:`at` and :meth:`swept` give the union of the parts' static sets (the static
    parts as they are), and the queries without a time raise, as the moving parts do.
    """

    parts: tuple[Obstacles, ...]

    def __init__(self, parts) -> None:
        flat: list[Obstacles] = []
        for i, part in enumerate(parts):
            part = _check_obstacles(f"parts[{i}]", part)
            flat.extend(part.parts if isinstance(part, Union) else [part])
        if not flat:
            raise InvalidArgumentError("parts must hold at least one obstacle set")
        dims = {p.dim for p in flat}
        if len(dims) != 1:
            raise InvalidArgumentError(f"parts must share one dimension, got dimensions {sorted(dims)}")
        self.parts = tuple(flat)
        self.dim = flat[0].dim
        self.moving = any(p.moving for p in flat)

    def at(self, t) -> Obstacles:
        """The union at time ``t`` [s]: each part's set at ``t`` (itself when static)."""
        if not self.moving:
            return super().at(t)
        return Union([p.at(t) for p in self.parts])

    def swept(self, t, horizon) -> Obstacles:
        """The union of the parts' swept sets over ``[t, t + horizon]`` (static parts as they are)."""
        if not self.moving:
            return super().swept(t, horizon)
        return Union([p.swept(t, horizon) for p in self.parts])

    def inflate(self, radius: float) -> Obstacles:
        """The union grown by ``radius``; a moving union grows each part (exact: growing distributes
        over a union), so that its moving parts stay moving."""
        if not self.moving:
            return super().inflate(radius)
        return Union([p.inflate(radius) for p in self.parts])

    def __len__(self) -> int:
        return sum(len(p) for p in self.parts)

    def distance(self, z):
        out = None
        for p in self.parts:
            d = p.distance(z)
            out = d if out is None else np.minimum(out, d)
        return float(out) if np.ndim(out) == 0 else out

    def distance_at(self, z: tuple) -> float:
        best = math.inf
        for p in self.parts:
            d = p.distance_at(z)
            if d < best or d != d:  # NaN propagates, as np.minimum does
                best = d
        return best

    def path_clearance(self, path: Path, spacing: float | None = None) -> PathClearance:
        best, offset = PathClearance(math.inf, 0.0, -1), 0
        for p in self.parts:
            c = p.path_clearance(path, spacing)
            if c.clearance < best.clearance:
                best = PathClearance(c.clearance, c.arc_length, -1 if c.index < 0 else c.index + offset)
            offset += len(p)
        return best

    def describe(self, index: int) -> str:
        for p in self.parts:
            if 0 <= index < len(p):
                return p.describe(index)
            index -= len(p)
        return super().describe(-1)

    def exact_distance(self, z):
        exact = [p.exact_distance(z) for p in self.parts]
        if all(e is None for e in exact):
            return None
        ds = [p.distance(z) if e is None else e for p, e in zip(self.parts, exact, strict=True)]
        return np.min(np.asarray(ds, dtype=float).reshape(len(ds), -1), axis=0)

    def lattice_distance(self, axes, cap: float) -> np.ndarray:
        return np.minimum.reduce([p.lattice_distance(axes, cap) for p in self.parts])

    def locate(self, z):
        return next((w for w in (p.locate(z) for p in self.parts) if w is not None), None)

    def boundary_samples(self, points_per_unit: int):
        parts = []
        for p in self.parts:
            if len(p):
                s = p.boundary_samples(points_per_unit)
                if s is None:
                    return None
                parts.append(s)
        if not parts:
            return np.zeros((0, self.dim)), np.zeros(0)
        return np.vstack([s[0] for s in parts]), np.concatenate([s[1] for s in parts])

    def quadratic_minimum(self, S):
        fns = [p.quadratic_minimum(S) for p in self.parts if len(p)]
        if any(f is None for f in fns):
            return None
        return lambda ze: min((f(ze) for f in fns), default=math.inf)

    def extent(self):
        boxes = [p.extent() for p in self.parts if len(p)]
        if not boxes or any(b is None for b in boxes):
            return None
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    def draw(self, ax, *, label: str | None = None, **style) -> None:
        for i, p in enumerate(self.parts):
            p.draw(ax, label=label if i == 0 else None, **style)

    def __repr__(self) -> str:
        return " | ".join(repr(p) for p in self.parts)


class Inflated(Obstacles):
    """The set ``O`` grown by ``radius``: ``distance = d_O - radius`` (exact where ``d_O`` is, outside ``O``).

    Built by :meth:`Obstacles.inflate` for sets that cannot inflate themselves
    exactly (circles can: their radii grow).
    """

    def __init__(self, base: Obstacles, radius: float) -> None:
        self.base = _check_obstacles("base", base)
        self.radius = positive("radius", radius, allow_zero=True)
        self.dim = base.dim
        self.moving = base.moving

    def at(self, t) -> Obstacles:
        """The base set at time ``t``, grown (itself when static)."""
        return self.base.at(t).inflate(self.radius) if self.moving else super().at(t)

    def swept(self, t, horizon) -> Obstacles:
        """The base set's swept set, grown (itself when static)."""
        return self.base.swept(t, horizon).inflate(self.radius) if self.moving else super().swept(t, horizon)

    def __len__(self) -> int:
        return len(self.base)

    def distance(self, z):
        return self.base.distance(z) - self.radius

    def distance_at(self, z: tuple) -> float:
        return self.base.distance_at(z) - self.radius

    def path_clearance(self, path: Path, spacing: float | None = None) -> PathClearance:
        c = self.base.path_clearance(path, spacing)
        return PathClearance(c.clearance - self.radius, c.arc_length, c.index)

    def describe(self, index: int) -> str:
        return f"{self.base.describe(index)} inflated by {self.radius:g}"

    def lattice_distance(self, axes, cap: float) -> np.ndarray:
        return self.base.lattice_distance(axes, cap + self.radius) - self.radius

    def exact_distance(self, z):
        e = self.base.exact_distance(z)
        return None if e is None else e - self.radius

    def locate(self, z):
        where = self.base.locate(z)
        if where is None and float(self.distance(np.asarray(z, dtype=float))) < 0:
            return f"within {self.radius:g} of an obstacle (inside the inflated set)"
        return where

    def extent(self):
        box = self.base.extent()
        return None if box is None else (box[0] - self.radius, box[1] + self.radius)

    def draw(self, ax, *, label: str | None = None, **style) -> None:
        self.base.draw(ax, label=label, **style)

    def inflate(self, radius: float) -> Obstacles:
        return Inflated(self.base, self.radius + positive("radius", radius, allow_zero=True))

    def __repr__(self) -> str:
        return f"{self.base!r}.inflate({self.radius:g})"
