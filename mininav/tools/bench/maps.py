"""``mininav bench --maps``: the costs and the trade-offs of navigating real maps (issue 11).

Three measurements, no timed asserts anywhere:

* **d per control step** - the safe level ``d(x, ze)`` the controller computes
  at every step (:func:`mininav.make_safe_level` for the double integrator:
  one ``distance`` call), for circles (13 and 1000), an occupancy grid of
  1e6 cells, a point cloud of 1e5 points and polygons of 1e3 edges.  Goal:
  at most 20 us each.
* **planning time** on a generated office of 1.7 million cells (goal: under
  1 s), with the grid's construction (two distance transforms) apart.
* **time to goal against path clearance** - the double integrator's
  explicit law on planned paths of growing ``clearance`` (and ``room``): a
  wider path means a larger safe level, so the governor moves faster.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..._progress import NoBar, check_progress, progress_bar
from ...core.controller import PathFollowingController
from ...core.safety import make_safe_level
from ...geometry import worlds
from ...geometry.circles import Circles
from ...geometry.grid import OccupancyGrid
from ...geometry.planning import plan_path
from ...geometry.points import PointCloud
from ...geometry.polygons import Polygons
from ...model import default_certificate
from ...model.systems import DoubleIntegrator
from ...sim.continuous import simulate
from .report import write_json

__all__ = ["level_costs", "planning_time", "clearance_tradeoff", "run_maps", "format_maps", "main"]


def _sets(rng):
    from ... import scenarios

    big = rng.uniform(0, 100, size=(1000, 2))
    squares = []
    for c in rng.uniform(0, 100, size=(250, 2)):  # 250 squares = 1000 edges
        squares.append(c + np.array([[0, 0], [1.5, 0], [1.5, 1.5], [0, 1.5]]))
    occ = rng.uniform(size=(1000, 1000)) < 0.02  # 1e6 cells of 0.1 m
    return {
        "circles (13)": scenarios.paper("double_integrator").obstacles,
        "circles (1000)": Circles(big, np.full(1000, 0.3)),
        "grid (1e6 cells)": OccupancyGrid(occ, 0.1),
        "point cloud (1e5)": PointCloud(rng.uniform(0, 100, size=(100_000, 2)), 0.05),
        "polygons (1e3 edges)": Polygons(squares),
    }


def level_costs(n: int = 2000, seed: int = 0) -> list[dict]:
    """Median and p99 time [us] of one ``d(x, ze)`` (and of one ``distance``) per obstacle set."""
    rng = np.random.default_rng(seed)
    cert = default_certificate(DoubleIntegrator())
    rows = []
    for name, obs in _sets(rng).items():
        lo, hi = obs.extent()
        level = make_safe_level(cert, obs)
        Z = rng.uniform(lo, hi, size=(n, 2))
        x = np.zeros(4)
        times_d, times_level = np.empty(n), np.empty(n)
        for k in range(n):
            z = Z[k]
            t0 = time.perf_counter()
            obs.distance(z)
            t1 = time.perf_counter()
            level(x, z)
            t2 = time.perf_counter()
            times_d[k], times_level[k] = t1 - t0, t2 - t1
        rows.append(
            dict(
                set=name,
                level=type(level).__name__,
                d_median_us=float(np.median(times_level) * 1e6),
                d_p99_us=float(np.percentile(times_level, 99) * 1e6),
                distance_median_us=float(np.median(times_d) * 1e6),
                goal_us=20.0,
            )
        )
    return rows


def planning_time(reps: int = 3, width: float = 65.0) -> dict:
    """Construction and planning time on a generated office of about 1.7 million cells (at 0.05 m)."""
    cells, start, goal = worlds.office_cells(width=width, height=width, resolution=0.05)
    t0 = time.perf_counter()
    grid = OccupancyGrid((cells == 100) | (cells == -1), 0.05)
    build = time.perf_counter() - t0
    times, path = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        path = plan_path(grid, start, goal)
        times.append(time.perf_counter() - t0)
    assert path is not None
    return dict(
        cells=int(grid.cells),
        build_s=build,
        plan_median_s=float(np.median(times)),
        plan_min_s=float(np.min(times)),
        vertices=len(path.points),
        length_m=path.length,
        clearance_m=grid.path_clearance(path).clearance,
        goal_s=1.0,
    )


def _drive(obstacles, start, goal, clearance, room):
    t0 = time.perf_counter()
    path = plan_path(obstacles, start, goal, clearance, room=room)
    plan_s = time.perf_counter() - t0
    ctrl = PathFollowingController(DoubleIntegrator(), path, obstacles, solver=None)
    traj = simulate(ctrl, np.r_[path.start, 0.0, 0.0], 30.0 + 5.0 * path.length)
    return dict(
        clearance=clearance,
        room=room,
        length_m=path.length,
        path_clearance_m=obstacles.path_clearance(path).clearance,
        time_to_goal_s=traj.time_to_goal(0.01),
        min_clearance_m=traj.min_clearance,
        plan_ms=plan_s * 1e3,
    )


def clearance_tradeoff(quick: bool = False, bar=None) -> list[dict]:
    """Time to the goal (DI, explicit law, to 0.01 m) against the planned path's clearance and room.

    ``bar``: a progress bar (:func:`run_maps`'s) that gains a step per drive.
    """
    from ... import scenarios

    bar = NoBar() if bar is None else bar

    scenes = {
        "office": worlds.office(),
        "warehouse": worlds.warehouse(),
        "paper circles": worlds.World(
            scenarios.paper("double_integrator").obstacles,
            np.array([-0.25, 0.25]),
            np.array([5.0, 1.0]),
            "paper",
        ),
    }
    if quick:
        scenes.pop("warehouse")
    clearances = (0.1, 0.25, 0.4) if quick else (0.1, 0.15, 0.25, 0.35, 0.5)
    factors = (1.0, 2.0) if quick else (1.0, 1.5, 2.0, 3.0)
    rows = []
    bar.total += len(scenes) * len(clearances) * len(factors)
    bar.refresh()
    for name, w in scenes.items():
        for c in clearances:
            for f in factors:
                bar.set_postfix_str(f"{name}, clearance {c:g}, room {f * c:g}")
                try:
                    r = _drive(w.obstacles, w.start, w.goal, c, f * c)
                except ValueError as exc:  # InfeasibleError: wider than the map allows
                    r = dict(clearance=c, room=f * c, error=str(exc).split(":")[0])
                rows.append(dict(scene=name, **r))
                bar.update()
    return rows


def run_maps(quick: bool = False, progress: bool | None = None) -> dict:
    """All three measurements, as one report.

    ``progress``: a bar on stderr, a step for the cost of ``d``, one for planning, then one per
    drive of the trade-off; True draws it, False does not, None (default) draws it when stderr is
    a terminal.
    """
    with progress_bar(2, "bench --maps", check_progress(progress), unit="step") as bar:
        bar.set_postfix_str("d per control step")
        costs = level_costs(500 if quick else 3000)
        bar.update()
        bar.set_postfix_str("planning")
        planning = planning_time(1 if quick else 3)
        bar.update()
        tradeoff = clearance_tradeoff(quick, bar=bar)
    return dict(level_costs=costs, planning=planning, tradeoff=tradeoff)


def format_maps(report: dict) -> str:
    """The report as three text tables."""
    out = ["d per control step (double integrator: RadialLevel, one distance call)", ""]
    out.append(f"{'obstacle set':<22} {'level':<12} {'d median':>9} {'d p99':>8} {'distance':>9} {'goal':>6}")
    for r in report["level_costs"]:
        ok = "ok" if r["d_median_us"] <= r["goal_us"] else "MISSED"
        out.append(
            f"{r['set']:<22} {r['level']:<12} {r['d_median_us']:>7.1f}us {r['d_p99_us']:>6.1f}us "
            f"{r['distance_median_us']:>7.1f}us {r['goal_us']:>4.0f}us {ok}"
        )
    p = report["planning"]
    out += [
        "",
        f"planning on a generated office of {p['cells'] / 1e6:.2f} million cells (0.05 m)",
        f"  grid construction (distance transforms): {p['build_s']:.2f} s",
        f"  plan_path: median {p['plan_median_s']:.2f} s, best {p['plan_min_s']:.2f} s "
        f"(goal < {p['goal_s']:g} s) -> {p['vertices']} vertices, L = {p['length_m']:.1f} m, "
        f"clearance {p['clearance_m']:.3f} m",
        "",
        "time to goal (DI explicit, 0.01 m) against the path's clearance (room = preferred clearance)",
        "",
        f"{'scene':<14} {'clearance':>9} {'room':>6} {'L [m]':>7} {'path clr':>9} {'t goal [s]':>10} "
        f"{'min clr':>8} {'plan':>7}",
    ]
    for r in report["tradeoff"]:
        if "error" in r:
            out.append(
                f"{r['scene']:<14} {r['clearance']:>9.2f} {r['room']:>6.2f}   infeasible ({r['error']})"
            )
            continue
        tg = r["time_to_goal_s"]
        out.append(
            f"{r['scene']:<14} {r['clearance']:>9.2f} {r['room']:>6.2f} {r['length_m']:>7.2f} "
            f"{r['path_clearance_m']:>9.3f} {tg if math.isfinite(tg) else float('nan'):>10.1f} "
            f"{r['min_clearance_m']:>8.3f} {r['plan_ms']:>5.0f}ms"
        )
    return "\n".join(out)


def main(args) -> int:
    """``mininav bench --maps [--quick] [--json PATH]``: print the tables (and write the JSON)."""
    report = run_maps(
        quick=bool(getattr(args, "quick", False)),
        progress=False if getattr(args, "no_progress", False) else None,
    )
    print(format_maps(report))
    if getattr(args, "json", None):
        write_json(report, args.json)
    return 0
