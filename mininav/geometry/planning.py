"""``plan_path``: a polyline from a start to a goal that keeps a clearance from any obstacle set.

How it works, with the set's ``distance`` (a lower bound of the true
distance, which is 1-Lipschitz) and, where the set has one, its
``exact_distance`` (an occupancy grid's ``distance`` falls short by up to a
cell diagonal; the exact distance to its squares is cheap near a wall):

1. **A lattice of nodes** over the map (a grid's extent, with nodes on its
   cell corners or on a refinement of them, where the middle of every
   passage between cells lies) or, for sets without one, the bounding box of
   the start, the goal and the obstacles grown by ``margin``.  A node is free
   when its distance is at least ``clearance``: exactly so near the
   obstacles, where the distance is sharpened.
2. **Edges** (8 neighbours in the plane, 26 in R^3) between free nodes.  An
   edge of length ``l`` between nodes at distances ``d1, d2`` keeps
   ``(d1 + d2 - l) / 2`` (the Lipschitz bound); the few edges near a wall
   that this does not settle are certified by bisection, all at once.
3. **A shortest path** (``scipy.sparse.csgraph.dijkstra``) whose edge cost
   prefers room, like Nav2's inflation cost: length times
   ``1 + weight * ((room - d) / (room - clearance))^2`` below ``room``: the
   path runs through the middle of a passage narrower than ``2 room``.
   Start and goal are joined to nearby free nodes by certified segments.
4. **Shortcut smoothing**: a vertex is skipped when the straight segment
   that replaces the stretch is certified to keep ``clearance`` and as much
   room as the stretch had (up to ``room``).

A segment is *certified* at a level ``c`` by sampling it and bisecting: on a
piece of length ``l`` between samples with bounds ``d1, d2``, the true
distance is at least ``(d1 + d2 - l) / 2``.  So the returned path keeps at
least ``clearance`` everywhere, not only at samples.  When no path is found,
the lattice is refined (up to twice, unless the widest route's narrowest
node is below ``clearance - h sqrt(p) / 2``: then no finer lattice can do
better) and the message gives the narrowest passage of the widest route
found, which is what is known.  In R^3 the same
algorithm runs on a voxel lattice (26 neighbours); it is coarser for the
same ``max_nodes``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.ndimage import label
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .._validation import as_vector, positive
from ..errors import InfeasibleError, InvalidArgumentError
from .obstacles import Obstacles, _check_obstacles
from .path import Path

__all__ = ["plan_path", "certify_segment", "DEFAULT_CLEARANCE", "DEFAULT_ROOM"]

#: Default ``clearance`` [m] (see ``mininav bench --maps``: time to goal against clearance).
DEFAULT_CLEARANCE = 0.25
#: Default ``room`` as a multiple of ``clearance``.  Measured (``mininav bench --maps``, the double
#: integrator's explicit law to 0.01 m at clearance 0.25): room = 1x, 2x, 3x the clearance reached the
#: goal in 31.9, 29.1, 27.8 s (office), 51.9, 43.1, 39.3 s (warehouse), 22.3, 19.6, 16.0 s (the paper's
#: circles); a larger clearance than 0.25 lengthened the office's path through its doors and was slower.
DEFAULT_ROOM = 3.0
_WEIGHT = 4.0
_DEPTH = 8  # bisections of a lattice edge near a wall (pieces down to 1/256 of it)


class _Sharp:
    """The set's distance, sharpened by its ``exact_distance`` (when it has one) below a level."""

    def __init__(self, obstacles: Obstacles) -> None:
        self.obstacles = obstacles
        p = obstacles.dim
        self.exact = obstacles.exact_distance(np.zeros((1, p))) is not None  # the capability, asked once

    def __call__(self, Z: np.ndarray, below: float = math.inf) -> np.ndarray:
        return self.sharpen(Z, np.asarray(self.obstacles.distance(Z), dtype=float).reshape(-1), below)

    def sharpen(self, Z: np.ndarray, d: np.ndarray, below: float, into=None) -> np.ndarray:
        """``d`` (the set's distance at ``Z``) with the exact distance where it is in ``[0, below)``;
        ``into=(D, ids)`` writes the result into ``D[ids]`` and returns ``D``."""
        if self.exact:
            near = np.flatnonzero((d >= 0.0) & (d < below))
            if len(near):
                e = np.asarray(self.obstacles.exact_distance(Z[near]), dtype=float).reshape(-1)
                d = np.array(d, dtype=float)  # never the caller's array
                d[near] = np.maximum(d[near], e)
        if into is not None:
            D, ids = into
            D[ids] = d
            return D
        return d


def certify_segment(obstacles: Obstacles, a, b, level: float, *, spacing: float, depth: int = 14) -> bool:
    """Whether the segment ``a b`` keeps at least ``level`` from ``obstacles``, certified.

    Samples every ``spacing``, then bisects the pieces whose Lipschitz bound
    ``(d1 + d2 - l) / 2`` falls below ``level``, up to ``depth`` times.  The
    distance is the set's own, sharpened by its ``exact_distance`` where it has one.
    False means "not certified" (it may still be clear by a hair).
    """
    return _certify(_Sharp(obstacles), a, b, level, spacing=spacing, depth=depth)


def _certify(dist: _Sharp, a, b, level: float, *, spacing: float, depth: int = 14) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    n = max(1, int(math.ceil(length / spacing)))
    t = np.linspace(0.0, 1.0, n + 1)
    band = level + spacing
    d = dist(a + t[:, None] * (b - a), band)
    if np.any(d < level):
        return False
    t0, t1, d0, d1 = t[:-1], t[1:], d[:-1], d[1:]
    for _ in range(depth):
        bad = 0.5 * (d0 + d1 - (t1 - t0) * length) < level
        if not np.any(bad):
            return True
        t0, t1, d0, d1 = t0[bad], t1[bad], d0[bad], d1[bad]
        tm = 0.5 * (t0 + t1)
        dm = dist(a + tm[:, None] * (b - a), band)
        if np.any(dm < level):
            return False
        t0, t1, d0, d1 = (
            np.concatenate([t0, tm]),
            np.concatenate([tm, t1]),
            np.concatenate([d0, dm]),
            np.concatenate([dm, d1]),
        )
    return bool(np.all(0.5 * (d0 + d1 - (t1 - t0) * length) >= level))


def _certify_many(dist: _Sharp, A, B, dA, dB, level: float, depth: int = _DEPTH) -> np.ndarray:
    """For each segment ``A[k] B[k]`` (ends at distances ``dA, dB >= level``), whether it is certified
    to keep ``level``: the bisection of :func:`certify_segment`, run on every segment at once."""
    L = np.linalg.norm(B - A, axis=1)
    ok = np.ones(len(A), bool)
    e = np.arange(len(A))
    t0, t1, d0, d1 = np.zeros(len(A)), np.ones(len(A)), dA, dB
    band = level + float(np.max(L, initial=0.0))
    for _ in range(depth):
        bad = (0.5 * (d0 + d1 - (t1 - t0) * L[e]) < level) & ok[e]
        if not np.any(bad):
            return ok
        e, t0, t1, d0, d1 = e[bad], t0[bad], t1[bad], d0[bad], d1[bad]
        tm = 0.5 * (t0 + t1)
        dm = dist(A[e] + tm[:, None] * (B[e] - A[e]), band)
        ok[e[dm < level]] = False
        live = ok[e]
        e, t0, tm, t1, d0, dm, d1 = e[live], t0[live], tm[live], t1[live], d0[live], dm[live], d1[live]
        e, t0, t1, d0, d1 = (
            np.concatenate([e, e]),
            np.concatenate([t0, tm]),
            np.concatenate([tm, t1]),
            np.concatenate([d0, dm]),
            np.concatenate([dm, d1]),
        )
    ok[e[0.5 * (d0 + d1 - (t1 - t0) * L[e]) < level]] = False
    return ok


def _lattice(lo, hi, h):
    return [
        np.linspace(
            l, l + h * max(1, math.ceil((u - l) / h - 1e-9)), max(1, math.ceil((u - l) / h - 1e-9)) + 1
        )
        for l, u in zip(lo, hi, strict=True)
    ]


def _near(axes, z, radius):
    """The flat ids of the lattice nodes within ``radius`` of ``z``, nearest first."""
    box = [
        np.arange(int(np.searchsorted(a, zk - radius)), int(np.searchsorted(a, zk + radius, side="right")))
        for a, zk in zip(axes, z, strict=True)
    ]
    if any(len(b) == 0 for b in box):
        return np.zeros(0, np.intp)
    idx = np.stack(np.meshgrid(*box, indexing="ij"), axis=-1).reshape(-1, len(axes))
    pts = np.column_stack([a[i] for a, i in zip(axes, idx.T, strict=True)])
    dd = np.linalg.norm(pts - z, axis=1)
    keep = np.argsort(dd)[: int(np.count_nonzero(dd <= radius))]
    return np.ravel_multi_index(tuple(idx[keep].T), tuple(len(a) for a in axes))


def _offsets(p):
    return [o for o in itertools.product((-1, 0, 1), repeat=p) if o > (0,) * p]


def _edges(shape, free, D, clearance, room, h):
    """Undirected lattice edges between free nodes (full-grid ids) that the Lipschitz bound certifies
    to keep ``clearance``, with their room-preferring weights; and the edges it leaves unsure (near a
    wall), as ``(a, b, length)``, for :func:`_certify_many`."""
    ids = np.arange(int(np.prod(shape))).reshape(shape)
    rows, cols, wts, unsure = [], [], [], []
    for o in _offsets(len(shape)):
        src = tuple(slice(max(0, -k), n - max(0, k)) for k, n in zip(o, shape, strict=True))
        dst = tuple(slice(max(0, k), n - max(0, -k)) for k, n in zip(o, shape, strict=True))
        ok = free[src] & free[dst]
        a, b = ids[src][ok], ids[dst][ok]
        da, db = D[src][ok], D[dst][ok]
        length = h * math.sqrt(sum(k * k for k in o))
        sure = 0.5 * (da + db - length) >= clearance
        unsure.append((a[~sure], b[~sure], np.full(int(np.count_nonzero(~sure)), length)))
        rows.append(a[sure])
        cols.append(b[sure])
        wts.append(_weight(np.minimum(da, db)[sure], length, clearance, room))
    edges = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
    return edges, tuple(np.concatenate([u[k] for u in unsure]) for k in range(3))


def _weight(dmin, length, clearance, room):
    pen = np.clip((room - dmin) / (room - clearance), 0.0, None) ** 2 if room > clearance else 0.0
    return np.broadcast_to(length * (1.0 + _WEIGHT * pen), np.shape(dmin))


def _where(obstacles: Obstacles, z, d: float) -> str:
    where = obstacles.locate(z) if d < 0 else None
    if where is not None:
        return where
    if d < 0:
        return "inside an obstacle"
    return f"{d:.4g} from the nearest obstacle"


def _cell_lattice(obstacles: Obstacles):
    """``(origin, resolution)`` of the cell lattice the set is made of (an occupancy grid, grown or in a
    union), when there is exactly one; else None."""
    found = set()
    stack = [obstacles]
    while stack:
        o = stack.pop()
        stack.extend(getattr(o, "parts", ()))
        base = getattr(o, "base", None)
        if base is not None:
            stack.append(base)
        res, origin = getattr(o, "resolution", None), getattr(o, "origin", None)
        if isinstance(res, float) and origin is not None and np.shape(origin) == (obstacles.dim,):
            found.add((tuple(np.asarray(origin, float).tolist()), res))
    if len(found) != 1:
        return None
    origin, res = found.pop()
    return np.array(origin), res


def plan_path(
    obstacles: Obstacles,
    start,
    goal,
    clearance: float = DEFAULT_CLEARANCE,
    *,
    room: float | None = None,
    spacing: float | None = None,
    margin: float | None = None,
    max_nodes: int = 250_000,
) -> Path:
    """A polyline from exactly ``start`` to exactly ``goal`` that keeps ``clearance`` from ``obstacles``.

    Parameters
    ----------
    obstacles : Obstacles
        Any obstacle set (circles, polygons, points, grids, unions, inflated sets), in R^2 or R^3.
    start, goal : array (p,)
    clearance : float
        The smallest distance the path keeps [m], > 0, certified between samples: by the set's
        exact distance where it has one (:meth:`Obstacles.exact_distance`: an occupancy grid's
        squares), else by its own (conservative) distance.
    room : float, optional
        The clearance the path prefers where there is space (the cost grows
        below it, as Nav2's inflation cost); default ``3 * clearance`` (measured: see ``DEFAULT_ROOM``).  A
        wider path gives a larger safe level, so the governor moves faster.
    spacing : float, optional
        The lattice spacing ``h``; default ``max(clearance / 2, (volume / max_nodes)^(1/p))`` (for a
        grid, the cell side times the power of two at or below it), halved up to twice (while the
        lattice stays within ``2 max_nodes``) when a path with less clearance exists but none was
        found with it, unless the widest route found proves
        that none exists (its narrowest node below ``clearance - h sqrt(p) / 2``, by an exact distance).
    margin : float, optional
        For sets with no extent of their own, the search box is the bounding
        box of the start, the goal and the obstacles, grown by ``margin``
        (default ``2 * room + 4 h``).  A grid's own extent is used as it is.
    max_nodes : int
        The lattice size the default spacing aims at.

    Returns
    -------
    Path
        Starts at ``start``, ends at ``goal``, and keeps ``clearance``.

    Raises
    ------
    InfeasibleError
        The start or the goal lies closer than ``clearance`` to an obstacle
        (the message names which, and whether it lies outside the map, in
        unknown cells or inside an obstacle), or no path was found that keeps
        ``clearance`` (the message says whether the two lie in separate free
        regions, or gives the narrowest passage of the widest route found).
    """
    obstacles = _check_obstacles("obstacles", obstacles)
    p = obstacles.dim if len(obstacles) else np.size(start)
    if p not in (2, 3):
        raise InvalidArgumentError(f"plan_path plans in R^2 or R^3, got obstacles in R^{p}")
    start, goal = as_vector("start", start, p), as_vector("goal", goal, p)
    clearance = positive("clearance", clearance)
    room = DEFAULT_ROOM * clearance if room is None else positive("room", room)
    if room < clearance:
        raise InvalidArgumentError(f"room must be >= clearance = {clearance:g}, got room = {room:g}")
    if np.array_equal(start, goal):
        raise InvalidArgumentError(f"start and goal must differ, both are {start.tolist()}")
    if len(obstacles) == 0:
        return Path.polyline(np.array([start, goal]))
    dist = _Sharp(obstacles)
    for name, z in (("start", start), ("goal", goal)):
        dz = float(dist(z[None], clearance)[0])
        if dz < clearance:
            where = _where(obstacles, z, dz)
            if where.endswith("from the nearest obstacle"):
                raise InfeasibleError(
                    f"the {name} {z.tolist()} lies {where}, closer than clearance = {clearance:g}: "
                    "no path from it can keep that clearance"
                )
            raise InfeasibleError(
                f"the {name} {z.tolist()} lies {where}: no path from it can keep clearance = {clearance:g}"
            )
    box = obstacles.extent()
    own = box is not None and getattr(obstacles, "outside", None) == "occupied"
    pts = [start, goal] + ([np.asarray(box[0], float), np.asarray(box[1], float)] if box is not None else [])
    lo, hi = np.min(pts, axis=0), np.max(pts, axis=0)
    vol = float(np.prod(np.maximum(hi - lo, 1e-9)))
    cells = _cell_lattice(obstacles)
    if spacing is not None:
        h = positive("spacing", spacing)
    else:
        h = max(0.5 * clearance, (vol / max(1, int(max_nodes))) ** (1.0 / p))
        if cells is not None:  # the cell side times a power of two: passages' middles are nodes
            h = cells[1] * 2.0 ** math.floor(math.log2(h / cells[1]) + 1e-9)
    if not own:
        m = (2.0 * room + 4.0 * h) if margin is None else positive("margin", margin, allow_zero=True)
        lo, hi = lo - m, hi + m
    if cells is not None:  # nodes on the cell corners (or their refinement)
        lo = cells[0] + np.floor((lo - cells[0]) / h + 1e-9) * h
    tries = 1 if spacing is not None else 3
    why = ""
    for attempt in range(tries):
        path, why, kind = _search(obstacles, dist, start, goal, clearance, room, h, lo, hi)
        if path is not None:
            return path
        if attempt + 1 == tries or kind != "clearance":  # only a finer lattice may find the gap
            break
        n_next = float(np.prod(np.ceil((hi - lo) / (h / 2)) + 1))
        if n_next > 2 * max_nodes:  # a 4x lattice costs 4x; a BARN world's 570 000 nodes found nothing
            break
        h = h / 2
    raise InfeasibleError(why)


def _search(obstacles, dist, start, goal, clearance, room, h, lo, hi):
    p = len(start)
    axes = _lattice(lo, hi, h)
    shape = tuple(len(a) for a in axes)
    n = int(np.prod(shape))

    def at(ids):  # the nodes' coordinates (the full mesh is never built)
        return np.column_stack([a[i] for a, i in zip(axes, np.unravel_index(ids, shape), strict=True)])

    slack = 0.5 * h * math.sqrt(p)
    # Exact below the cap, >= it elsewhere: beyond room and an edge's length nothing reads the value.
    D = obstacles.lattice_distance(axes, max(room, clearance) + 2.0 * h * math.sqrt(p)).reshape(-1)
    if dist.exact:  # exact near the clearance, where it decides
        near = np.flatnonzero((D >= 0.0) & (D < clearance + slack))
        D = dist.sharpen(at(near), D[near], clearance + slack, into=(D, near))
    D = D.reshape(shape)  # exact near the clearance, where it decides
    free = D >= clearance
    flatfree = free.ravel()
    (r, c, w), (ua, ub, ul) = _edges(shape, free, D, clearance, room, h)
    s_id, g_id = n, n + 1
    check = 0.25 * h
    ds, dg = (float(v) for v in dist(np.array([start, goal]), clearance + check))
    extra = []
    for z, dz, zid, name in ((start, ds, s_id, "start"), (goal, dg, g_id, "goal")):
        joined = False
        for reach in (1.5, 3.0, 6.0):
            cand = _near(axes, z, reach * h * math.sqrt(p))
            cand = cand[flatfree[cand]][:24]
            Z = np.broadcast_to(z, (len(cand), p))
            good = cand[_certify_many(dist, Z, at(cand), np.full(len(cand), dz), D.ravel()[cand], clearance)]
            for k in good.tolist():
                extra.append((zid, k, max(float(np.linalg.norm(at([k])[0] - z)), 1e-12)))
            if len(good):
                joined = True
                break
        if not joined:
            return (
                None,
                f"the {name} {z.tolist()} keeps clearance = {clearance:g} but cannot be joined to the "
                f"search lattice (spacing {h:.3g}) with it; lower the clearance or pass a smaller spacing",
                "clearance",
            )
    if _certify(dist, start, goal, min(room, ds, dg), spacing=check):
        return Path.polyline(np.array([start, goal])), None, None
    e = np.array(extra)
    r = np.concatenate([r, e[:, 0].astype(np.intp)])
    c = np.concatenate([c, e[:, 1].astype(np.intp)])
    w = np.concatenate([w, e[:, 2]])
    graph = coo_matrix((w, (r, c)), shape=(n + 2, n + 2)).tocsr()
    cost, pred = dijkstra(graph, directed=False, indices=s_id, return_predecessors=True)
    if not math.isfinite(cost[g_id]) and len(ua):  # then the edges near the walls, certified at once
        Df = D.ravel()
        good = _certify_many(dist, at(ua), at(ub), Df[ua], Df[ub], clearance)
        ua, ub = ua[good], ub[good]
        r, c = np.concatenate([r, ua]), np.concatenate([c, ub])
        w = np.concatenate([w, _weight(np.minimum(Df[ua], Df[ub]), ul[good], clearance, room)])
        graph = coo_matrix((w, (r, c)), shape=(n + 2, n + 2)).tocsr()
        cost, pred = dijkstra(graph, directed=False, indices=s_id, return_predecessors=True)
    if not math.isfinite(cost[g_id]):
        return (None, *_diagnose(D, axes, start, goal, clearance, h, slack))
    chain = [g_id]
    while chain[-1] != s_id:
        chain.append(int(pred[chain[-1]]))
    chain = chain[::-1]
    P = np.vstack([start, at(np.array(chain[1:-1], np.intp)).reshape(-1, p), goal])
    dv = np.array([ds] + [D.ravel()[k] for k in chain[1:-1]] + [dg])
    path = _shortcut(dist, P, dv, clearance, room, check, slack)
    return Path.polyline(_collinear(path)), None, None


def _diagnose(D, axes, start, goal, clearance, h, slack):
    """Why no path was found: separate free regions, or the narrowest passage of the widest route."""
    p = len(start)
    near_s = _near(axes, start, 1.5 * h * math.sqrt(p))
    near_g = _near(axes, goal, 1.5 * h * math.sqrt(p))
    structure = np.ones((3,) * p, bool)

    def joined(level):
        lab, _ = label(D >= level, structure=structure)
        ls, lg = set(lab.ravel()[near_s].tolist()) - {0}, set(lab.ravel()[near_g].tolist()) - {0}
        return bool(ls & lg)

    ends = f"from the start {start.tolist()} to the goal {goal.tolist()}"
    if not joined(slack):  # on the lattice with (almost) no clearance
        return (
            f"no path {ends}: they lie in separate free regions (searched at spacing {h:.3g})",
            "separate",
        )
    lo, hi = slack, clearance
    for _ in range(14):  # the widest route's narrowest node, by bisection
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if joined(mid) else (lo, mid)
    # The nodes nearest to a path that keeps c form an 8- (26-) connected chain, each within h sqrt(p) / 2
    # of it, so at distance >= c - slack: below that, no finer lattice can find one (the distance exact).
    hopeless = hi < clearance - slack  # hi: a level at which the ends are not joined
    return (
        f"no path {ends} found at this resolution (lattice spacing {h:.3g}) that keeps clearance = "
        f"{clearance:g}; the narrowest passage found is {lo:.3g} (the least distance to the obstacles "
        "along the widest route on the lattice): lower the clearance below it"
        + ("" if hopeless else ", or pass a smaller spacing"),
        "hopeless" if hopeless else "clearance",
    )


def _collinear(P: np.ndarray) -> np.ndarray:
    """Drop the vertices where the polyline goes straight on (the same set of points)."""
    keep = [0]
    for k in range(1, len(P) - 1):
        u, v = P[k] - P[keep[-1]], P[k + 1] - P[k]
        cross = np.linalg.norm(u) * np.linalg.norm(v) - float(u @ v)
        if cross > 1e-12 * (1.0 + float(u @ u) + float(v @ v)):
            keep.append(k)
    keep.append(len(P) - 1)
    return P[keep]


def _shortcut(dist, P, dv, clearance, room, check, slack):
    """Greedy string pulling: from each kept vertex, the farthest vertex joined by a certified segment.

    The segment must keep ``clearance`` and the room the stretch it replaces had, less the lattice's
    own slack ``h sqrt(p) / 2`` (up to ``room``).
    """
    keep = [0]
    i, n = 0, len(P)

    def ok(i, j):
        if j == i + 1:
            return True  # a lattice edge, or a certified join: clear by construction
        level = max(clearance, min(room, float(np.min(dv[i : j + 1]))) - slack)
        return _certify(dist, P[i], P[j], level, spacing=check)

    while i < n - 1:
        step, good = 1, i + 1
        while good + step < n and ok(i, good + step):  # gallop
            good += step
            step *= 2
        hi = min(n - 1, good + step)
        lo = good
        while hi - lo > 1:  # then bisect between the last good and the first bad
            mid = (lo + hi) // 2
            if ok(i, mid):
                lo = mid
            else:
                hi = mid
        if hi != lo and hi <= n - 1 and ok(i, hi):
            lo = hi
        keep.append(lo)
        i = lo
    return P[keep]
