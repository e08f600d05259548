"""``plan_path``: a polyline from a start to a goal that keeps a clearance from any obstacle set.

How it works, in four steps, with only the set's own ``distance`` (a lower
bound of the true distance, which is 1-Lipschitz):

1. **A lattice of nodes** over the map (a grid's extent) or, for sets
   without one, the bounding box of the start, the goal and the obstacles
   grown by ``margin``.  A node is free when its distance is at least
   ``clearance + h sqrt(p) / 2`` (``h`` the spacing): then every edge to a
   free neighbour (8 in the plane, 26 in R^3) keeps ``clearance``, since no
   point of an edge is farther than half its length from an end.
2. **A shortest path** (``scipy.sparse.csgraph.dijkstra``) whose edge cost
   prefers room, like Nav2's inflation cost: length times
   ``1 + weight * ((room - d) / (room - clearance))^2`` below ``room``.
3. **Start and goal** are joined to nearby free nodes by segments that are
   certified (below).
4. **Shortcut smoothing**: a vertex is skipped when the straight segment
   that replaces the stretch is certified to keep ``clearance`` and as much
   room as the stretch had (up to ``room``).

A segment is *certified* at a level ``c`` by sampling it and bisecting: on a
piece of length ``l`` between samples with bounds ``d1, d2``, the true
distance is at least ``(d1 + d2 - l) / 2``.  So the returned path keeps at
least ``clearance`` by the set's own distance, everywhere, not only at
samples.  In R^3 the same algorithm runs on a voxel lattice (26
neighbours); it is coarser for the same ``max_nodes``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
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


def certify_segment(obstacles: Obstacles, a, b, level: float, *, spacing: float, depth: int = 14) -> bool:
    """Whether the segment ``a b`` keeps at least ``level`` from ``obstacles``, certified.

    Samples every ``spacing``, then bisects the pieces whose Lipschitz bound
    ``(d1 + d2 - l) / 2`` falls below ``level``, up to ``depth`` times.
    False means "not certified" (it may still be clear by a hair).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    n = max(1, int(math.ceil(length / spacing)))
    t = np.linspace(0.0, 1.0, n + 1)
    d = np.asarray(obstacles.distance(a + t[:, None] * (b - a)), dtype=float).reshape(-1)
    if np.any(d < level):
        return False
    t0, t1, d0, d1 = t[:-1], t[1:], d[:-1], d[1:]
    for _ in range(depth):
        bad = 0.5 * (d0 + d1 - (t1 - t0) * length) < level
        if not np.any(bad):
            return True
        t0, t1, d0, d1 = t0[bad], t1[bad], d0[bad], d1[bad]
        tm = 0.5 * (t0 + t1)
        dm = np.asarray(obstacles.distance(a + tm[:, None] * (b - a)), dtype=float).reshape(-1)
        if np.any(dm < level):
            return False
        t0, t1, d0, d1 = (
            np.concatenate([t0, tm]),
            np.concatenate([tm, t1]),
            np.concatenate([d0, dm]),
            (np.concatenate([dm, d1])),
        )
    return bool(np.all(0.5 * (d0 + d1 - (t1 - t0) * length) >= level))


def _lattice(lo, hi, h):
    axes = [
        np.linspace(l, l + h * max(1, math.ceil((u - l) / h)), max(1, math.ceil((u - l) / h)) + 1)
        for l, u in zip(lo, hi, strict=True)
    ]
    return axes


def _edges(shape, free, D, clearance, room, h):
    """Undirected lattice edges between free nodes (full-grid ids) with their room-preferring weights."""
    p = len(shape)
    ids = np.arange(int(np.prod(shape))).reshape(shape)
    rows, cols, wts = [], [], []
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=p) if o > (0,) * p]
    for o in offsets:
        src = tuple(slice(max(0, -k), n - max(0, k)) for k, n in zip(o, shape, strict=True))
        dst = tuple(slice(max(0, k), n - max(0, -k)) for k, n in zip(o, shape, strict=True))
        ok = free[src] & free[dst]
        a, b = ids[src][ok], ids[dst][ok]
        dmin = np.minimum(D[src][ok], D[dst][ok])
        length = h * math.sqrt(sum(k * k for k in o))
        pen = np.clip((room - dmin) / (room - clearance), 0.0, None) ** 2 if room > clearance else 0.0
        rows.append(a)
        cols.append(b)
        wts.append(np.broadcast_to(length * (1.0 + _WEIGHT * pen), a.shape))
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)


def _where(obstacles: Obstacles, z, d: float) -> str:
    if d < 0:
        return "inside an obstacle"
    return f"{d:.4g} from the nearest obstacle"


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
        The smallest distance the path keeps [m], > 0, by the set's own
        (conservative) distance, certified between samples.
    room : float, optional
        The clearance the path prefers where there is space (the cost grows
        below it, as Nav2's inflation cost); default ``3 * clearance`` (measured: see ``DEFAULT_ROOM``).  A
        wider path gives a larger safe level, so the governor moves faster.
    spacing : float, optional
        The lattice spacing ``h``; default ``max(clearance / 2, (volume / max_nodes)^(1/p))``,
        halved up to twice when a path with less clearance exists but none was found with it.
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
        (the message names which), or no path keeps ``clearance`` (the
        message says whether a path with less clearance exists).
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
    for name, z in (("start", start), ("goal", goal)):
        dz = float(obstacles.distance(z))
        if dz < clearance:
            raise InfeasibleError(
                f"the {name} {z.tolist()} lies {_where(obstacles, z, dz)}, closer than "
                f"clearance = {clearance:g}: no path from it can keep that clearance"
            )
    box = obstacles.extent()
    own = box is not None and getattr(obstacles, "outside", None) == "occupied"
    pts = [start, goal] + ([np.asarray(box[0], float), np.asarray(box[1], float)] if box is not None else [])
    lo, hi = np.min(pts, axis=0), np.max(pts, axis=0)
    vol = float(np.prod(np.maximum(hi - lo, 1e-9)))
    h = (
        positive("spacing", spacing)
        if spacing is not None
        else max(0.5 * clearance, (vol / max(1, int(max_nodes))) ** (1.0 / p))
    )
    if not own:
        m = (2.0 * room + 4.0 * h) if margin is None else positive("margin", margin, allow_zero=True)
        lo, hi = lo - m, hi + m
    tries = 1 if spacing is not None else 3
    last = None
    for attempt in range(tries):
        path, last = _search(obstacles, start, goal, clearance, room, h, lo, hi)
        if path is not None:
            return path
        if attempt + 1 < tries and "clearance is what" in last:  # a finer lattice may find the gap
            n_next = float(np.prod(np.ceil((hi - lo) / (h / 2)) + 1))
            if n_next > 4 * max_nodes:
                break
            h = h / 2
    raise InfeasibleError(last)


def _search(obstacles, start, goal, clearance, room, h, lo, hi):
    p = len(start)
    axes = _lattice(lo, hi, h)
    shape = tuple(len(a) for a in axes)
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, p)
    D = np.asarray(obstacles.distance(mesh), dtype=float).reshape(shape)
    slack = 0.5 * h * math.sqrt(p)
    free = D >= clearance + slack
    flatfree = free.ravel()
    r, c, w = _edges(shape, free, D, clearance, room, h)
    n = mesh.shape[0]
    s_id, g_id = n, n + 1
    check = 0.25 * h
    extra = []
    for z, zid, name in ((start, s_id, "start"), (goal, g_id, "goal")):
        joined = False
        for reach in (1.5, 3.0, 6.0):
            cand = np.flatnonzero(flatfree & (np.linalg.norm(mesh - z, axis=1) <= reach * h * math.sqrt(p)))
            cand = cand[np.argsort(np.linalg.norm(mesh[cand] - z, axis=1))][:24]
            for k in cand.tolist():
                if certify_segment(obstacles, z, mesh[k], clearance, spacing=check):
                    length = float(np.linalg.norm(mesh[k] - z))
                    extra.append((zid, k, max(length, 1e-12)))
                    joined = True
            if joined:
                break
        if not joined:
            return None, (
                f"the {name} {z.tolist()} keeps clearance = {clearance:g} but cannot be joined to the search "
                f"lattice (spacing {h:.3g}) with it; lower the clearance or pass a smaller spacing"
            )
    direct = certify_segment(
        obstacles,
        start,
        goal,
        min(room, float(obstacles.distance(start)), float(obstacles.distance(goal))),
        spacing=check,
    )
    if direct:
        return Path.polyline(np.array([start, goal])), None
    if extra:
        e = np.array(extra)
        r = np.concatenate([r, e[:, 0].astype(np.intp)])
        c = np.concatenate([c, e[:, 1].astype(np.intp)])
        w = np.concatenate([w, e[:, 2]])
    graph = coo_matrix((w, (r, c)), shape=(n + 2, n + 2)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=s_id, return_predecessors=True)
    if not math.isfinite(dist[g_id]):
        loose = D >= slack  # the same lattice with (almost) no clearance
        rr, cc, _ = _edges(shape, loose, D, 0.0, 0.0, h)
        gl = coo_matrix((np.ones(len(rr)), (rr, cc)), shape=(n, n)).tocsr()
        ks = int(np.argmin(np.linalg.norm(mesh - start, axis=1)))
        kg = int(np.argmin(np.linalg.norm(mesh - goal, axis=1)))
        reach = dijkstra(gl, directed=False, indices=ks, unweighted=True)[kg]
        if math.isfinite(reach):
            why = (
                f"no path from the start {start.tolist()} to the goal {goal.tolist()} keeps "
                f"clearance = {clearance:g}: a path with less clearance exists, so the clearance is what "
                "makes the plan infeasible"
            )
        else:
            why = (
                f"no path from the start {start.tolist()} to the goal {goal.tolist()}: they lie in "
                f"separate free regions (searched at spacing {h:.3g})"
            )
        return None, why
    chain = [g_id]
    while chain[-1] != s_id:
        chain.append(int(pred[chain[-1]]))
    chain = chain[::-1]
    P = np.array([start] + [mesh[k] for k in chain[1:-1]] + [goal])
    dv = np.array(
        [float(obstacles.distance(start))]
        + [D.ravel()[k] for k in chain[1:-1]]
        + [float(obstacles.distance(goal))]
    )
    return Path.polyline(_collinear(_shortcut(obstacles, P, dv, clearance, room, check, slack))), None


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


def _shortcut(obstacles, P, dv, clearance, room, check, slack):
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
        return certify_segment(obstacles, P[i], P[j], level, spacing=check)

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
