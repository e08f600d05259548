"""``mininav bench --barn DIR``: every BARN world of a folder, driven by ``scene.controller()``.

Each world ``DIR/world_N.world`` is read (:func:`mininav.scenarios.barn`), its path planned, and
the recommended controller simulated for BARN's 100 s with output rows every 0.01 s
(``mn.simulate(ctrl, scene.x0, 100.0, sample_dt=0.01)``), then scored as BARN scores a run
(:meth:`~mininav.scenarios.BarnScenario.score`: success, collision against the exact cylinders
with the robot's disc, the first time within 1 m of the goal, ``success * OT / clip(AT, 2 OT,
8 OT)``).  The worlds run in a process pool (``--jobs``).  The table lists every world, then the
summary, with the DWA figures of BARN's own Gazebo runs (``SOURCE.md``) as a reference row.
"""

from __future__ import annotations

import math
import os
import re
import sys
import time
import warnings
from pathlib import Path as _FsPath

import numpy as np

from ..._progress import check_progress, progress_bar
from ...errors import InvalidArgumentError, MininavError
from ...geometry import Circles
from .report import write_outputs

__all__ = [
    "run_barn",
    "run_world",
    "format_barn",
    "plot_barn",
    "barn_worlds",
    "DWA_REFERENCE",
    "BASELINE",
    "main",
]

#: ROS move_base with DWA on BARN's 50 test worlds in Gazebo, 10 runs each (SOURCE.md).
DWA_REFERENCE = dict(
    controller="DWA (move_base, Gazebo; BARN's res/dwa_out.txt)",
    worlds=50,
    runs=500,
    success_rate=0.85,
    collision_rate=0.056,
    timeout_rate=0.094,
    mean_metric=0.159,
    mean_time=33.1,
)
#: ``--robot`` for the look-ahead CLF-CBF-QP baseline on the extended unicycle (BARN's limits, no path).
BASELINE = "cbf_qp"
#: Its zero-order hold [s]: 100 Hz, five times faster than mininav's, so that its rows are 0.01 s apart.
_BASELINE_DT = 0.01
_SYSTEMS = ("unicycle", "extended_unicycle", BASELINE)


def barn_worlds(folder) -> list[_FsPath]:
    """The ``world_N.world`` files of ``folder``, by N."""
    path = _FsPath(os.fspath(folder))
    if not path.is_dir():
        raise InvalidArgumentError(f"--barn: {os.fspath(path)!r} is not a folder of BARN worlds")
    found = []
    for f in path.iterdir():
        m = re.fullmatch(r"world_(\d+)\.world", f.name)
        if m:
            found.append((int(m.group(1)), f))
    if not found:
        raise InvalidArgumentError(f"--barn: no world_N.world file in {os.fspath(path)!r}")
    return [f for _, f in sorted(found)]


def run_world(world, system: str = "unicycle", t_final: float | None = None) -> dict:
    """One world: plan, simulate, score.  Never raises: an error goes into the row's ``error``."""
    name = _FsPath(os.fspath(world)).stem
    row: dict = dict(world=name, index=_index(name), system=system, error=None)
    start = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            scene, traj, between, sim_time = _drive(world, system, 100.0 if t_final is None else t_final)
        s = scene.score(traj)
        if between < 0.0:  # the baseline's disc touched a cylinder inside a hold (8 points per hold)
            s = s._replace(success=False, collided=True, metric=0.0 if s.optimal_time else s.metric)
        row.update(
            success=s.success,
            collided=s.collided,
            timed_out=s.timed_out,
            time=s.time,
            metric=s.metric,
            optimal_time=s.optimal_time,
            clearance=s.clearance,
            promise=bool(traj.success),
            fallbacks=int(traj.fallback_count),
            max_speed=_top_speed(traj),
            planning_time=0.0 if system == BASELINE else scene.planning_time,
            sim_time=sim_time,
            warnings=sorted({type(w.message).__name__ for w in caught}),
        )
    except (MininavError, ValueError, RuntimeError, FloatingPointError, OSError) as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["wall_time"] = time.perf_counter() - start
    return row


def _top_speed(traj) -> float:
    """The largest speed between output rows [m/s]."""
    dt = np.diff(traj.t)
    if len(dt) == 0:
        return 0.0
    step = np.linalg.norm(np.diff(traj.z, axis=0), axis=1)
    return float(np.max(step[dt > 0] / dt[dt > 0]))


def _drive(world, system: str, horizon: float):
    """``(scene, traj, clearance inside the holds, seconds)`` of one run of ``system`` on ``world``."""
    from ... import scenarios
    from ...sim import simulate

    if system == BASELINE:
        from ...baselines import LookaheadCBFQP, simulate_cbf

        scene = scenarios.barn(world, "extended_unicycle")
        grown = scene.obstacles.inflate(scene.robot_radius)
        assert isinstance(grown, Circles)  # a BARN world's cylinders, grown exactly
        base = LookaheadCBFQP(grown, scene.goal, bounds=scene.bounds)
        t0 = time.perf_counter()
        traj, _ = simulate_cbf(base, scene.x0, horizon, dt=_BASELINE_DT)
        return scene, traj, float(traj.between_clearance), time.perf_counter() - t0
    scene = scenarios.barn(world, system)
    ctrl = scene.controller()
    t0 = time.perf_counter()
    traj = simulate(ctrl, scene.x0, horizon, sample_dt=0.01)
    return scene, traj, math.inf, time.perf_counter() - t0


def _index(name: str) -> int | None:
    m = re.fullmatch(r"world_(\d+)", name)
    return int(m.group(1)) if m else None


def _summary(rows: list[dict], wall: float) -> dict:
    ok = [r for r in rows if r["error"] is None]
    succ = [r for r in ok if r["success"]]
    metrics = [r["metric"] for r in ok if not math.isnan(r["metric"])]
    # a world that errored counts as a failure with metric 0 (it has an optimal time if the file has)
    metric_all = metrics + [0.0] * (len(rows) - len(ok))
    times = [r["time"] for r in succ]
    # the worst world: a failure first, then the lowest metric, then the longest time
    worst = min(
        ok,
        key=lambda r: (r["success"], -1.0 if math.isnan(r["metric"]) else r["metric"], -r["time"]),
        default=None,
    )
    return dict(
        worlds=len(rows),
        success=len(succ),
        collisions=sum(r["collided"] for r in ok),
        timeouts=sum(r["timed_out"] for r in ok),
        errors=len(rows) - len(ok),
        promises_broken=sum(not r["promise"] for r in ok),
        mean_metric=float(np.mean(metric_all)) if metric_all else math.nan,
        median_time=float(np.median(times)) if times else math.nan,
        max_time=float(np.max(times)) if times else math.nan,
        median_planning_time=float(np.median([r["planning_time"] for r in ok])) if ok else math.nan,
        max_planning_time=float(np.max([r["planning_time"] for r in ok])) if ok else math.nan,
        median_sim_time=float(np.median([r["sim_time"] for r in ok])) if ok else math.nan,
        cpu_time=float(sum(r["wall_time"] for r in rows)),
        wall_time=wall,
        worst=None if worst is None else worst["world"],
    )


def run_barn(
    folder,
    *,
    system: str = "unicycle",
    jobs: int | None = None,
    limit: int | None = None,
    t_final: float | None = None,
    progress: bool | None = None,
) -> dict:
    """Run every BARN world of ``folder`` and return the report (the ``--json`` content).

    Parameters
    ----------
    folder : str or os.PathLike
        Holds ``world_N.world`` (and, for the metric, ``path_files/path_N.npy``).
    system : {"unicycle", "extended_unicycle", "cbf_qp"}
        ``"cbf_qp"``: :class:`~mininav.baselines.LookaheadCBFQP` on the extended unicycle, with
        its bounds (``|a| <= 4``, ``|q| <= 8``), the cylinders grown by the robot's radius, its PD
        to the goal as the nominal and a 100 Hz hold; its speed is not capped.
    jobs : int, optional
        Worlds run at once, each in its own process; 1 runs them here; None: every core.
    limit : int, optional
        Only the first ``limit`` worlds (by N).
    t_final : float, optional
        The simulated horizon [s]; default BARN's 100 s.
    progress : bool or None
        A bar on stderr (None: when stderr is a terminal).
    """
    if system not in _SYSTEMS:
        raise InvalidArgumentError(f"--robot must be one of {', '.join(_SYSTEMS)}, got {system!r}")
    draw = check_progress(progress)
    worlds = barn_worlds(folder)
    if limit is not None:
        if limit < 1:
            raise InvalidArgumentError(f"--limit must be >= 1, got {limit}")
        worlds = worlds[:limit]
    n_jobs = (os.cpu_count() or 1) if jobs is None else int(jobs)
    if n_jobs < 1:
        raise InvalidArgumentError(f"--jobs must be >= 1, got {jobs}")
    n_jobs = min(n_jobs, len(worlds))
    start = time.perf_counter()
    rows: list[dict] = []
    with progress_bar(len(worlds), f"BARN ({system})", draw, unit="world") as bar:
        if n_jobs == 1:
            for w in worlds:
                rows.append(run_world(w, system, t_final))
                bar.update()
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(max_workers=n_jobs) as pool:
                futures = [pool.submit(run_world, os.fspath(w), system, t_final) for w in worlds]
                for fut in as_completed(futures):
                    rows.append(fut.result())
                    bar.update()
    rows.sort(key=lambda r: (r["index"] is None, r["index"], r["world"]))
    wall = time.perf_counter() - start
    return dict(
        mininav_bench_barn=1,
        folder=os.fspath(folder),
        system=system,
        jobs=n_jobs,
        t_final=100.0 if t_final is None else float(t_final),
        summary=_summary(rows, wall),
        reference=DWA_REFERENCE,
        worlds=rows,
    )


def _label(system: str) -> str:
    return "CLF-CBF-QP, extended unicycle" if system == BASELINE else f"mininav, {system}"


def _f(v, spec: str) -> str:
    if v is None or (isinstance(v, float) and (math.isnan(v) or math.isinf(v))):
        return "-"
    return format(v, spec)


def format_barn(report: dict, *, per_world: bool = True) -> str:
    """The report as a terminal table: one row per world, the summary, and the DWA reference."""
    s = report["summary"]
    lines = [
        f"mininav bench --barn {report['folder']}: {s['worlds']} worlds, {report['system']}, "
        f"{'LookaheadCBFQP at 100 Hz' if report['system'] == BASELINE else 'scene.controller()'}, "
        f"{report['t_final']:g} s at 0.01 s rows, {report['jobs']} job(s)"
    ]
    if per_world:
        lines.append(
            f"{'world':<11}{'result':>9}{'time s':>8}{'OT s':>7}{'metric':>8}{'clear m':>9}{'v max':>7}"
            f"{'plan s':>8}{'sim s':>7}"
        )
        for r in report["worlds"]:
            if r["error"]:
                lines.append(f"{r['world']:<11}{'error':>9}  {r['error'][:90]}")
                continue
            result = "success" if r["success"] else "collided" if r["collided"] else "timeout"
            if not r["promise"]:
                result += "!"
            lines.append(
                f"{r['world']:<11}{result:>9}{_f(r['time'], '.2f'):>8}{_f(r['optimal_time'], '.2f'):>7}"
                f"{_f(r['metric'], '.3f'):>8}{_f(r['clearance'], '.3f'):>9}{_f(r['max_speed'], '.2f'):>7}"
                f"{_f(r['planning_time'], '.2f'):>8}{_f(r['sim_time'], '.2f'):>7}"
            )
        lines.append("")
    n = max(1, s["worlds"])
    ref = report["reference"]
    lines += [
        f"{'':<34}{'success':>9}{'collided':>10}{'timeout':>9}{'metric':>8}{'median s':>10}",
        f"{_label(report['system']):<34}{s['success'] / n:>9.1%}{s['collisions'] / n:>10.1%}"
        f"{s['timeouts'] / n:>9.1%}{_f(s['mean_metric'], '.3f'):>8}{_f(s['median_time'], '.2f'):>10}",
        f"{'DWA in Gazebo (reference)':<34}{ref['success_rate']:>9.1%}{ref['collision_rate']:>10.1%}"
        f"{ref['timeout_rate']:>9.1%}{ref['mean_metric']:>8.3f}{'mean ' + format(ref['mean_time'], 'g'):>10}",
        "",
        f"{s['success']}/{s['worlds']} arrived, {s['collisions']} collided, {s['timeouts']} timed out, "
        f"{s['errors']} errors, {s['promises_broken']} runs broke a promise (!); mean metric "
        f"{_f(s['mean_metric'], '.4f')} (max 0.5); time to goal median {_f(s['median_time'], '.2f')} s, "
        f"max {_f(s['max_time'], '.2f')} s",
        f"planning median {_f(s['median_planning_time'], '.2f')} s, "
        f"max {_f(s['max_planning_time'], '.2f')} s; "
        f"simulation median {_f(s['median_sim_time'], '.2f')} s; wall time {s['wall_time']:.1f} s "
        f"({s['cpu_time']:.1f} s in the workers)",
        "The DWA row is BARN's own Gazebo figure on its 50 test worlds (not these): a reference, "
        "not a rerun.",
    ]
    return "\n".join(lines)


def plot_barn(report: dict, path: str) -> None:
    """The metric per world, and the worst world's run drawn on its map (re-simulated here)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in report["worlds"] if r["error"] is None]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw=dict(width_ratios=[2.2, 1]))
    idx = np.array([k if r["index"] is None else r["index"] for k, r in enumerate(rows)])
    colors = ["tab:green" if r["success"] else "tab:red" if r["collided"] else "tab:orange" for r in rows]
    ax1.bar(idx, [0.0 if math.isnan(r["metric"]) else r["metric"] for r in rows], color=colors, width=0.8)
    ax1.axhline(0.5, color="k", lw=0.8, ls="--", label="BARN's maximum (0.5)")
    ax1.axhline(DWA_REFERENCE["mean_metric"], color="tab:gray", lw=0.8, ls=":", label="DWA mean (Gazebo)")
    if len(rows) <= 40:
        ax1.set_xticks(idx, [str(r["index"]) for r in rows], fontsize=8)
    ax1.set_xlabel("world N")
    ax1.set_ylabel("BARN metric")
    ax1.set_ylim(0, 0.55)
    ax1.set_title(f"{report['system']}: mean metric {report['summary']['mean_metric']:.3f}")
    ax1.legend(loc="lower right")
    worst_name = report["summary"]["worst"]
    if worst_name is not None:
        world = os.path.join(report["folder"], worst_name + ".world")
        scene, traj, _, _ = _drive(world, report["system"], report["t_final"])
        scene.obstacles.draw(ax2, facecolor="tab:blue", edgecolor="tab:blue")
        P = scene.path.points
        ax2.plot(P[:, 0], P[:, 1], "k--", lw=0.8, label="planned path")
        s = scene.score(traj)
        keep = traj.t <= (s.time + 0.5 if math.isfinite(s.time) else traj.t[-1])
        zk, tk = traj.z[keep], traj.t[keep]
        sc = ax2.scatter(zk[::5, 0], zk[::5, 1], c=tk[::5], s=3, cmap="viridis", label="robot")
        fig.colorbar(sc, ax=ax2, label="t [s]")
        # the robot's disc where it came closest to a cylinder
        k = int(np.argmin(np.asarray(scene.obstacles.distance(zk))))
        ax2.add_patch(plt.Circle(tuple(zk[k]), scene.robot_radius, fill=False, color="tab:red", lw=1.0))
        ax2.plot(*scene.x0[:2], "g^", ms=8)
        ax2.add_patch(plt.Circle(tuple(scene.goal), 1.0, fill=False, color="k", lw=0.8))
        ax2.set_title(f"worst: {worst_name}, time {s.time:.2f} s, metric {s.metric:.3f}")
        ax2.set_aspect("equal")
        ax2.set_xlim(-5.5, 1.0)
        ax2.set_ylim(-0.5, 14.5)
        ax2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"figure written to {path}")


def main(args) -> int:
    """``mininav bench --barn DIR [--jobs N] [--robot R] [--limit N] [--json PATH] [--plot PATH]``.

    Returns 0 when every world arrived without collision, 1 otherwise, 2 on a bad option.
    """
    try:
        report = run_barn(
            args.barn,
            system=getattr(args, "robot", None) or "unicycle",
            jobs=getattr(args, "jobs", None),
            limit=getattr(args, "limit", None),
            progress=False if getattr(args, "no_progress", False) else None,
        )
    except MininavError as exc:
        print(f"mininav bench: error: {exc}", file=sys.stderr)
        return 2
    print(format_barn(report))
    if write_outputs(report, args, plot_barn):
        return 2
    s = report["summary"]
    return 0 if s["success"] == s["worlds"] else 1
