"""``mininav bench --motion``: how well the robot moves, mininav against the CLF-CBF-QP baseline.

Every run is a double integrator with a zero-order hold of :data:`DT` = 5 ms
and ``|u_i| <= 5`` (:data:`BOX`), in simulated seconds (deterministic).  Methods:

* ``cbf-qp``: :class:`mininav.baselines.CBFQP` (PD to the goal, one high-order
  barrier per circle, osqp), with the box ``|u_i| <= 5`` and, as the peer of the
  issue ran it, ``|u_i| <= 50`` (:data:`PEER_BOX`);
* ``filtered path``: :class:`mininav.PathNominal` (the explicit law aimed ahead along the path)
  filtered by osqp, with the tuned pair;
* ``filtered pursuit``: :class:`mininav.VelocityPursuit` (toward the carrot at the speed the rest
  of the path allows, :meth:`~mininav.VelocityPursuit.from_bounds`) filtered by osqp, with the
  system's default certificate and ``c = 1000`` (:data:`PURSUIT_C`, pair ``system``: nothing tuned
  per scene), and with the pair :func:`mininav.tune` chose for it on the scene (``tuned``: its
  filtered mode with this nominal; the fixed pair with ``--quick``);
* ``explicit`` and ``filtered PD`` (``solver="osqp"`` around the same PD,
  :func:`mininav.scenarios.pd_to_goal`), each with the scene's *default* pair
  (the scene's certificate, or the system's default, with ``c = 10``) and the
  *tuned* pair (:func:`mininav.tune` on the scene, or with ``--quick`` the fixed pair
  :data:`FIXED_PAIR`); the controller is
  built with ``dt = 5 ms`` and run by ``mn.simulate(ctrl, x0, t_final, dt=DT)``.

Columns (one row per method and scene):

* ``reached``: ``|z - s*| < 0.05`` (:data:`GOAL_TOL`) from some time to the end;
* ``t_goal``: that time (:meth:`mininav.Trajectory.time_to_goal`), NaN if not reached;
* ``deadlock``: not reached, and stopped away from the goal: ``|v| <`` :data:`STOP_SPEED`
  over the last :data:`STOP_WINDOW` seconds of the run;
* ``min_clearance``: the smallest signed distance to the circles, between the samples too
  (:func:`mininav.baselines.held_clearance`: the exact held motion at 8 points per hold);
* ``max_u``: ``max_i |u_i|`` over the run;
* ``tube``: mininav rows only: ``V <= d`` held at every sample after it first held.

Scenes: the paper's (Fig. 1); the baseline's known deadlock (:func:`collinear`: start, a
circle's centre and the goal on one line); the circles, start and goal of
:func:`mininav.scenarios.random_scene` for seeds 0, 1, 2, with a planned path
(:func:`random_planned`); and random circle forests between ``(0, 0)`` and ``(6, 0)`` with the
path from :func:`mininav.plan_path` (:func:`forest`).  ``--scenes N`` asks for N of each random kind.
The medians of the summary are over the random kinds only.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import scenarios
from ..._progress import check_progress, progress_bar
from ...baselines.cbf_qp import CBFQP, held_clearance, simulate_cbf
from ...core.controller import PathFollowingController
from ...core.path_nominal import PathNominal, VelocityPursuit
from ...errors import InfeasibleError, InvalidArgumentError
from ...geometry import Circles, Path
from ...geometry.planning import plan_path
from ...model.certificates import QuadraticCertificate
from ...model.systems import DoubleIntegrator
from ...sim.continuous import simulate
from .report import write_json

__all__ = [
    "DT",
    "BOX",
    "PEER_BOX",
    "GOAL_TOL",
    "STOP_SPEED",
    "STOP_WINDOW",
    "FIXED_PAIR",
    "PURSUIT_C",
    "RATIO_GOAL",
    "MotionScene",
    "forest",
    "collinear",
    "random_planned",
    "motion_scenes",
    "motion_metrics",
    "summarize",
    "run_motion",
    "format_motion",
    "format_scenes",
    "main",
]

#: The zero-order hold of every run [s].
DT = 0.005
#: ``|u_i| <= BOX`` for every method [m/s^2].
BOX = 5.0
#: The wider box of the issue's peer run of the baseline.
PEER_BOX = 50.0
#: Goal ball of the time to the goal [m].
GOAL_TOL = 0.05
#: A run deadlocks when, not reached, ``|v| < STOP_SPEED`` [m/s] over its last ``STOP_WINDOW`` [s].
STOP_SPEED = 0.01
STOP_WINDOW = 2.0
#: The tuned pair with ``--quick`` (no :func:`mininav.tune` run):
#: ``QuadraticCertificate.lqr(DoubleIntegrator(), Q=diag(1, 1, 0.01, 0.01), R=1e-2)``, ``c = 100``.
FIXED_PAIR = dict(Q=(1.0, 1.0, 0.01, 0.01), R=1e-2, c=100.0)
#: The governor gain of the ``filtered pursuit`` rows (with the system's default certificate).
PURSUIT_C = 1000.0
#: Issue 21's goal: mininav's fastest arrives in at most this fraction of the baseline's time (box 5).
RATIO_GOAL = 0.8


@dataclass(frozen=True)
class MotionScene:
    """A scene of the motion bench: circles, a path for mininav, the start at rest and a horizon [s]."""

    name: str
    obstacles: Circles
    path: Path
    x0: np.ndarray
    t_final: float
    certificate: Any = None


def forest(seed: int, n: int = 14, clearance: float = 0.2, t_final: float = 60.0) -> MotionScene:
    """A seeded random forest of ``n`` circles between ``(0, 0)`` and ``(6, 0)``, and a planned path.

    Centres uniform in ``[0.6, 5.4] x [-1.5, 1.5]``, radii in ``[0.15, 0.35]``, none within 0.5 m
    of the start or the goal nor overlapping another; the path is ``plan_path(circles, start,
    goal, clearance)``.  Raises :class:`~mininav.errors.InfeasibleError` if no path keeps the clearance.
    """
    rng = np.random.default_rng(1000 + int(seed))
    start, goal = np.zeros(2), np.array([6.0, 0.0])
    centers: list[np.ndarray] = []
    radii: list[float] = []
    while len(centers) < n:
        c = np.array([rng.uniform(0.6, 5.4), rng.uniform(-1.5, 1.5)])
        r = float(rng.uniform(0.15, 0.35))
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) < r + 0.5:
            continue
        if centers and np.min(np.linalg.norm(np.array(centers) - c, axis=1) - np.array(radii)) < r + 0.05:
            continue
        centers.append(c)
        radii.append(r)
    obstacles = Circles(np.array(centers), np.array(radii))
    path = plan_path(obstacles, start, goal, clearance)
    return MotionScene(f"forest-{seed}", obstacles, path, np.zeros(4), t_final)


def collinear(t_final: float = 30.0) -> MotionScene:
    """The baseline's known deadlock: start ``(0, 0)``, a circle of radius 0.5 at ``(2, 0)``, goal ``(4, 0)``.

    mininav follows a path planned around the circle (``plan_path``, clearance 0.2).
    """
    obstacles = Circles([[2.0, 0.0]], [0.5])
    path = plan_path(obstacles, np.zeros(2), np.array([4.0, 0.0]), 0.2)
    return MotionScene("collinear", obstacles, path, np.zeros(4), t_final)


def random_planned(seed: int, clearance: float = 0.2, t_final: float = 60.0) -> MotionScene:
    """:func:`mininav.scenarios.random_scene` ``(seed)``'s circles, start and goal, with a planned path.

    mininav follows ``plan_path(circles, start, goal, clearance)``, not the scene's own polyline: that
    polyline is a random walk 1.4-1.8 times longer than the straight line on seeds 0-2, and the
    baseline drives straight to the goal.  The scene's own path keeps at least 0.25 m from the
    circles, so the planner always finds one with ``clearance = 0.2``.
    """
    sc = scenarios.random_scene(seed)
    obstacles = _circles(sc.obstacles)
    path = plan_path(obstacles, sc.path.start, sc.path.endpoint, clearance)
    return MotionScene(f"random-{seed}", obstacles, path, np.asarray(sc.x0, float), t_final)


def _circles(obstacles) -> Circles:
    """The scene's circles (the baseline has one barrier per circle)."""
    if not isinstance(obstacles, Circles):
        raise InvalidArgumentError(f"the motion bench needs circles, got {type(obstacles).__name__}")
    return obstacles


def motion_scenes(quick: bool = False, n_random: int | None = None) -> list[MotionScene]:
    """The bench's scenes: paper, collinear, ``n_random`` (default 3) of random_scene and of forest each.

    ``quick``: random-0 alone, over 15 s.  Forest seeds whose path is infeasible are skipped
    (deterministically: the same ones every run).
    """
    if quick:
        return [random_planned(0, t_final=15.0)]
    n = 3 if n_random is None else int(n_random)
    p = scenarios.paper("double_integrator")
    out = [
        MotionScene("paper", _circles(p.obstacles), p.path, np.asarray(p.x0, float), 60.0, p.certificate),
        collinear(),
    ]
    out += [random_planned(seed) for seed in range(n)]
    seed = 0
    while sum(s.name.startswith("forest") for s in out) < n:
        try:
            out.append(forest(seed))
        except InfeasibleError:
            pass
        seed += 1
    return out


def _fixed_pair():
    cert = QuadraticCertificate.lqr(DoubleIntegrator(), Q=np.diag(FIXED_PAIR["Q"]), R=FIXED_PAIR["R"])
    return cert, float(FIXED_PAIR["c"])


def _box() -> tuple[np.ndarray, np.ndarray]:
    """The input box ``|u_i| <= BOX`` as ``(lb, ub)``."""
    return -BOX * np.ones(2), BOX * np.ones(2)


def _tune(scene: MotionScene, progress: bool, **options):
    """:func:`mininav.tune` on the scene, under the bench's box, hold and goal tolerance."""
    from ..tune import tune  # loaded for a full run only

    return tune(
        DoubleIntegrator(),
        scene.path,
        scene.obstacles,
        x0=scene.x0,
        bounds=_box(),
        dt=DT,
        goal_tol=GOAL_TOL,
        progress=progress,
        **options,
    )


def _options(pair, sigma: bool = True) -> dict:
    """A tuned pair as controller options: ``certificate``, ``c`` and (``sigma``) its ``sigma`` if any."""
    kw: dict[str, Any] = dict(certificate=pair.certificate, c=float(pair.c))
    if sigma and pair.sigma is not None:
        kw["sigma"] = float(pair.sigma)
    return kw


def _record(kw: dict) -> dict:
    """A row's options as the report's ``tuning`` holds them."""
    return dict(c=kw["c"], sigma=kw.get("sigma"), P=np.asarray(kw["certificate"].P).tolist())


def _tuned_pairs(scene: MotionScene, quick: bool, progress: bool = False) -> tuple[dict, str]:
    """``({"explicit": kw, "filtered": kw}, how)``: each mode's tuned controller options.

    ``kw`` holds ``certificate`` and ``c`` (and ``sigma`` for the filtered mode when
    :func:`mininav.tune` chose it); from :func:`mininav.tune` on the scene (with the same PD as the
    filtered rows, its default), or the fixed pair (:data:`FIXED_PAIR`) for both modes.
    """
    if quick:
        cert, c = _fixed_pair()
        return {m: dict(certificate=cert, c=c) for m in ("explicit", "filtered")}, "fixed pair"
    tn = _tune(scene, progress)
    out = {}
    for mode in ("explicit", "filtered"):
        pair = tn.modes.get(mode)
        if pair is None:  # no feasible candidate: the fastest mode's pair stands in, and the report says so
            pair = tn.modes[tn.mode]
        out[mode] = _options(pair, sigma=mode == "filtered")
    missing = [m for m in ("explicit", "filtered") if m not in tn.modes]
    return out, "mn.tune" + (f" (no feasible {', '.join(missing)}: {tn.mode}'s pair)" if missing else "")


def _tuned_pursuit(scene: MotionScene, quick: bool, progress: bool = False) -> tuple[dict, str]:
    """``(kw, how)``: the ``filtered pursuit, tuned`` row's options, from :func:`mininav.tune` of the
    filtered mode with :class:`~mininav.VelocityPursuit` as the nominal (the fixed pair with ``quick``)."""
    if quick:
        cert, c = _fixed_pair()
        return dict(certificate=cert, c=c), "fixed pair"
    nominal = VelocityPursuit.from_bounds(DoubleIntegrator(), scene.path, _box())
    pair = _tune(scene, progress, nominal=nominal, modes=("filtered",)).modes.get("filtered")
    if pair is None:  # no feasible candidate: the untuned row's pair stands in, and the report says so
        return _untuned_pursuit(), "no feasible pair: the system's"
    return _options(pair), "mn.tune"


def _untuned_pursuit() -> dict:
    """The ``filtered pursuit, system`` row's options: the system's default pair, ``c = PURSUIT_C``."""
    return dict(certificate=DoubleIntegrator().default_certificate(), c=PURSUIT_C)


def motion_metrics(traj, obstacles) -> dict:
    """The columns of one run (the module's definitions) from a double integrator's sampled trajectory."""
    t_goal = traj.time_to_goal(GOAL_TOL)
    reached = bool(np.isfinite(t_goal))
    last = traj.t >= traj.t[-1] - STOP_WINDOW
    speed = np.linalg.norm(traj.x[last, 2:], axis=1)
    err = np.linalg.norm(traj.z[last] - traj.endpoint, axis=1)
    deadlock = bool(not reached and np.max(speed) < STOP_SPEED and np.min(err) >= GOAL_TOL)
    return dict(
        reached=reached,
        t_goal=float(t_goal),
        deadlock=deadlock,
        final_error=traj.final_error,
        min_clearance=held_clearance(obstacles, traj.x, traj.u, DT),
        max_u=float(np.max(np.abs(traj.u))),
    )


def _run_baseline(scene: MotionScene, box: float) -> dict:
    base = CBFQP(scene.obstacles, scene.path.endpoint, bounds=(-box, box))
    traj, diag = simulate_cbf(base, scene.x0, scene.t_final, dt=DT)
    row = motion_metrics(traj, scene.obstacles)
    row.update(tube=None, modes=diag["modes"], max_row_violation=diag["max_violation"])
    return row


def _run_mininav(scene: MotionScene, nominal: str | None, pair: dict) -> dict:
    """``nominal``: None (the explicit law), or ``"pd"`` / ``"path"`` (:class:`PathNominal`) /
    ``"pursuit"`` (:class:`VelocityPursuit`) filtered.

    ``pair``: ``certificate`` and optionally ``c`` and ``sigma`` (absent: the controller's defaults).
    """
    box = _box()
    kw: dict[str, Any] = dict(pair, bounds=box, dt=DT)
    cert = pair["certificate"]
    if nominal == "pd":
        kw.update(solver="osqp", nominal=scenarios.pd_to_goal(scene.path.endpoint))
    elif nominal == "path":
        nu = PathNominal(DoubleIntegrator(), scene.path, certificate=cert, bounds=box)
        kw.update(solver="osqp", nominal=nu)
    elif nominal == "pursuit":
        kw.update(solver="osqp", nominal=VelocityPursuit.from_bounds(DoubleIntegrator(), scene.path, box))
    else:
        kw["solver"] = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctrl = PathFollowingController(DoubleIntegrator(), scene.path, scene.obstacles, **kw)
        traj = simulate(ctrl, scene.x0, scene.t_final, dt=DT, sample_dt=DT)
    row = motion_metrics(traj, scene.obstacles)
    row.update(
        tube=bool(traj.tube_violation() <= 1e-9),
        broken=[b.promise for b in traj.broken],
        fallbacks=traj.fallback_count,
        warnings=sorted({w.category.__name__ for w in caught}),
    )
    return row


def run_motion(
    quick: bool = False,
    progress: bool | None = None,
    n_random: int | None = None,
    scenes: list[MotionScene] | None = None,
) -> dict:
    """Every method on every scene (the module's table), the summary, and the wall time [s].

    ``scenes``: these instead of :func:`motion_scenes` ``(quick, n_random)``.  ``progress``: a bar
    on stderr, one step per scene, naming the run in progress (and :func:`mininav.tune`'s own bar
    below it while a scene is tuned); True draws it, False does not, None (default) draws it when
    stderr is a terminal.
    """
    draw = check_progress(progress)
    start = time.perf_counter()
    rows: list[dict] = []
    tuning: dict[str, dict] = {}
    todo = motion_scenes(quick, n_random) if scenes is None else list(scenes)
    with progress_bar(len(todo), "bench --motion", draw, unit="scene") as bar:
        for scene in todo:
            cases: list[tuple[str, str, Any]] = [
                ("cbf-qp", f"box {BOX:g}", lambda s=scene: _run_baseline(s, BOX)),
                ("cbf-qp", f"box {PEER_BOX:g}", lambda s=scene: _run_baseline(s, PEER_BOX)),
            ]
            t0 = time.perf_counter()
            bar.set_postfix_str(f"{scene.name}: tuning")
            tuned, how = _tuned_pairs(scene, quick, draw)
            tuning[scene.name] = dict(
                how=how, seconds=time.perf_counter() - t0, **{mode: _record(kw) for mode, kw in tuned.items()}
            )
            default = dict(certificate=scene.certificate)
            for nominal, label, mode in ((None, "explicit", "explicit"), ("pd", "filtered PD", "filtered")):
                cases.append((label, "default", lambda s=scene, f=nominal, d=default: _run_mininav(s, f, d)))
                cases.append(
                    (label, "tuned", lambda s=scene, f=nominal, k=tuned[mode]: _run_mininav(s, f, k))
                )
            cases.append(
                ("filtered path", "tuned", lambda s=scene, k=tuned["filtered"]: _run_mininav(s, "path", k))
            )
            untuned = _untuned_pursuit()
            cases.append(
                ("filtered pursuit", "system", lambda s=scene, k=untuned: _run_mininav(s, "pursuit", k))
            )
            t0 = time.perf_counter()
            bar.set_postfix_str(f"{scene.name}: tuning the pursuit")
            tuned_vp, how_vp = _tuned_pursuit(scene, quick, draw)
            seconds = time.perf_counter() - t0
            tuning[scene.name]["pursuit"] = dict(how=how_vp, seconds=seconds, **_record(tuned_vp))
            cases.append(
                ("filtered pursuit", "tuned", lambda s=scene, k=tuned_vp: _run_mininav(s, "pursuit", k))
            )
            for method, pair, fn in cases:
                bar.set_postfix_str(f"{scene.name}: {method}, {pair}")
                t0 = time.perf_counter()
                row = dict(scene=scene.name, method=method, pair=pair, **fn())
                row["wall_s"] = time.perf_counter() - t0
                rows.append(row)
            bar.update()
    return dict(
        mininav_bench_motion=1,
        quick=bool(quick),
        dt=DT,
        box=BOX,
        goal_tol=GOAL_TOL,
        rows=rows,
        tuning=tuning,
        summary=summarize(rows),
        wall_time=time.perf_counter() - start,
    )


def _pick(rows, scene, method, pair):
    for r in rows:
        if (r["scene"], r["method"], r["pair"]) == (scene, method, pair):
            return r
    raise KeyError((scene, method, pair))


def summarize(rows: list[dict]) -> dict:
    """The issue's goals: per scene, the faster tuned mininav against the baseline; medians; deadlocks.

    ``best_tuned`` is the smaller time to the goal of the tuned explicit law and the tuned
    filtered PD (NaN if neither arrives); ``no_later`` compares it with the baseline at
    ``|u_i| <= 5`` (True when the baseline does not arrive and mininav does).  The medians are over
    the random scenes (random_scene and forest) where that baseline arrives.

    ``fastest`` is the smallest time to the goal of every mininav row of the scene (its ``method``
    in ``fastest_method``), and ``ratio`` that over the baseline's time at ``|u_i| <= 5`` (0 when
    the baseline does not arrive, NaN when no mininav row does); ``worst_ratio`` is the largest
    over the scenes, against :data:`RATIO_GOAL`.
    """
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    per_scene = []
    for s in scenes:
        base = _pick(rows, s, "cbf-qp", f"box {BOX:g}")
        peer = _pick(rows, s, "cbf-qp", f"box {PEER_BOX:g}")
        tuned = [_pick(rows, s, m, "tuned") for m in ("explicit", "filtered PD")]
        times = [r["t_goal"] for r in tuned if r["reached"]]
        best = min(times) if times else float("nan")

        ours = [r for r in rows if r["scene"] == s and r["method"] != "cbf-qp" and r["reached"]]
        quickest = min(ours, key=lambda r: r["t_goal"]) if ours else None
        fastest = quickest["t_goal"] if quickest else float("nan")
        if not base["reached"]:
            ratio = 0.0 if quickest else float("nan")
        else:
            ratio = fastest / base["t_goal"]

        def no_later(b, best=best):
            return bool(np.isfinite(best) and (not b["reached"] or best <= b["t_goal"] + 1e-9))

        per_scene.append(
            dict(
                scene=s,
                best_tuned=best,
                baseline=base["t_goal"],
                peer=peer["t_goal"],
                no_later=no_later(base),
                no_later_than_peer=no_later(peer),
                both_tuned_arrive=all(r["reached"] for r in tuned),
                fastest=fastest,
                fastest_method=None if quickest is None else f"{quickest['method']}, {quickest['pair']}",
                ratio=ratio,
            )
        )
    rand = [
        p for p in per_scene if p["scene"].startswith(("random", "forest")) and np.isfinite(p["baseline"])
    ]

    def med(key):
        return float(np.median([p[key] for p in rand])) if rand else float("nan")

    bases = [r for r in rows if r["method"] == "cbf-qp" and r["pair"] == f"box {BOX:g}"]
    return dict(
        per_scene=per_scene,
        random_scenes_baseline_arrives=len(rand),
        median_t_goal_baseline=med("baseline"),
        median_t_goal_best_tuned=med("best_tuned"),
        baseline_deadlocks=sum(r["deadlock"] for r in bases),
        baseline_runs=len(bases),
        worst_ratio=_worst([p["ratio"] for p in per_scene]),
        ratio_goal=RATIO_GOAL,
    )


def _worst(ratios: list[float]) -> float:
    """The largest ratio; NaN when there is none or a scene has none (no mininav row arrived)."""
    if not ratios or any(math.isnan(r) for r in ratios):
        return float("nan")
    return float(max(ratios))


def _f(v, fmt):
    return "-" if v is None else ("nan" if isinstance(v, float) and math.isnan(v) else format(v, fmt))


def _cell(r: dict) -> str:
    if r["reached"]:
        return f"{r['t_goal']:.2f}"
    return "deadlock" if r["deadlock"] else "not reached"


def format_scenes(report: dict) -> str:
    """One line per scene: each method's time to the goal [s] (or deadlock / not reached), and the goal.

    ``no later``: the faster of the tuned explicit law and the tuned filtered PD arrives no later than
    the baseline at ``|u_i| <= 5`` (and at ``|u_i| <= 50``).
    """
    cols = [(m, p) for m, p in dict.fromkeys((r["method"], r["pair"]) for r in report["rows"])]
    head = " | ".join(f"{m}, {p}" for m, p in cols)
    out = [f"| scene | {head} | no later (box 5 / 50) |", "|---" * (len(cols) + 2) + "|"]
    per = {p["scene"]: p for p in report["summary"]["per_scene"]}
    for scene in per:
        cells = " | ".join(_cell(_pick(report["rows"], scene, m, p)) for m, p in cols)
        g = per[scene]
        out.append(
            f"| {scene} | {cells} | {'yes' if g['no_later'] else 'no'} / "
            f"{'yes' if g['no_later_than_peer'] else 'no'} |"
        )
    return "\n".join(out)


def _tuning_line(scene: str, v: dict) -> str:
    vp = v["pursuit"]
    how = "" if vp["how"] == v["how"] else f", {vp['how']}"
    return (
        f"{scene}: {v['how']}, c = {v['explicit']['c']:g} (explicit), {v['filtered']['c']:g} (filtered), "
        f"{vp['c']:g} (pursuit{how})"
    )


def format_motion(report: dict) -> str:
    """The report as a markdown table and the summary lines."""
    out = [
        "| scene | method | pair | reached | t_goal [s] | deadlock | min clearance | max abs(u_i) | V<=d |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in report["rows"]:
        tube = "-" if r["tube"] is None else ("held" if r["tube"] else "VIOLATED")
        out.append(
            f"| {r['scene']} | {r['method']} | {r['pair']} | {'yes' if r['reached'] else 'no'} | "
            f"{_f(r['t_goal'], '.2f')} | {'yes' if r['deadlock'] else 'no'} | "
            f"{_f(r['min_clearance'], '.3f')} | {_f(r['max_u'], '.2f')} | {tube} |"
        )
    s = report["summary"]
    out += ["", format_scenes(report)]
    out += [
        "",
        f"median time to goal over the {s['random_scenes_baseline_arrives']} random scenes where the "
        f"baseline (box 5) arrives: baseline {_f(s['median_t_goal_baseline'], '.2f')} s, "
        f"best tuned mininav {_f(s['median_t_goal_best_tuned'], '.2f')} s",
        f"baseline deadlocks: {s['baseline_deadlocks']} of {s['baseline_runs']} scenes",
        "fastest mininav / baseline (box 5), per scene: "
        + ", ".join(f"{p['scene']} {_f(p['ratio'], '.2f')}" for p in s["per_scene"])
        + f"; worst {_f(s['worst_ratio'], '.2f')} (goal <= {s['ratio_goal']:g}: "
        + ("met" if s["worst_ratio"] <= s["ratio_goal"] else "NOT met")
        + ")",
        "tuned pairs: " + "; ".join(_tuning_line(k, v) for k, v in report["tuning"].items()),
        f"wall time: {report['wall_time']:.1f} s",
    ]
    return "\n".join(out)


def main(args) -> int:
    """``mininav bench --motion [--quick] [--scenes N] [--json PATH]``: print the table (and the JSON).

    ``--scenes N``: N scenes of each random kind (default 3).  Returns 0, or 2 on a bad option.
    """
    n = getattr(args, "scenes", None)
    if n is not None and n < 0:
        print(f"mininav bench: error: --scenes must be >= 0, got {n}", file=sys.stderr)
        return 2
    report = run_motion(
        quick=bool(getattr(args, "quick", False)),
        progress=False if getattr(args, "no_progress", False) else None,
        n_random=n,
    )
    print(format_motion(report))
    if getattr(args, "json", None):
        write_json(report, args.json)
    return 0
