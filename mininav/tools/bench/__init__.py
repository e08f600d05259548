"""``mininav bench``: the QP backends compared on the QP streams of real closed-loop runs.

For each scene (the paper's, Fig. 1, and seeded random clutter) and system,
the closed loop is simulated once with the closed-form filter around the
scene's naive nominal, and at evenly spaced output samples the arguments
the controller hands its filter (the state, the nominal, ``V``, ``grad V``,
``u_ze`` and the row relaxation) are recorded: that is the QP stream.
Every backend then filters the *identical* stream, and the bench reports:

* the per-solve latency (median, p99) of the filter call, over the QPs that
  reach the solver (a nominal that already satisfies the CLF row is returned
  without a solve);
* the raw native solver call on the identical QPs (same data, same order,
  same settings; :mod:`mininav._benchraw`), timed in the same run, and the
  ratio filter/raw;
* the maximum constraint violation and the deviation from the exact
  reference (the closed form is the exact half-space projection of Remark 5:
  the scenes have no input bounds);
* solver failures and filter fallbacks;
* the whole controller step (``ctrl.step``) and, on the paper's scenes, the
  wall time of a whole simulation.

Then the speed targets: steps, filter overhead, the step of the sampled
design users run (``dt=0.05``, ``|u_i| <= 5``) against the raw OSQP call and
:func:`~mininav.simulate_batch` with it against a bare numpy loop
(:mod:`mininav.tools.bench.sampled`), a 100 s simulation against the explicit
law, :func:`~mininav.batch.filter_batch` throughput, and the cost of ``d``
against the number of circles and of boundary points, and what
:func:`~mininav.check_certificate` adds to a controller's construction for a
user's pair.  No test asserts these times; they live here.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from functools import partial
from typing import Any

import numpy as np

from ..._progress import check_progress, progress_bar
from ...errors import InvalidArgumentError, MininavError
from ..sweep import cases, run_cases
from .measure import (
    batch_rate,
    bench_case,
    check_cost,
    hot_path_ratios,
    level_cost,
    record_stream,
    sim_ratio,
    stats,
)
from .report import format_table, plot_latencies, write_json
from .sampled import BOUND, DT, sampled_batch_ratios, sampled_hot_path_ratios
from .swap import fleet_step_ms

__all__ = [
    "add_arguments",
    "run_from_args",
    "run_bench",
    "bench_case",
    "record_stream",
    "format_table",
    "plot_latencies",
    "BENCH_PACKAGES",
]

#: Packages whose versions go into the JSON report.
BENCH_PACKAGES = ("mininav", "numpy", "scipy", "osqp", "clarabel", "daqp", "qpsolvers", "dask", "distributed")

_FULL: dict[str, Any] = dict(
    random_scenes=3,
    qps=600,
    reps=3,
    stream_t={"double_integrator": 30.0, "extended_unicycle": 30.0},
    sim_t={"double_integrator": 60.0, "extended_unicycle": 30.0},
    batch_n=10_000,
    circles=(1, 4, 13, 40, 120),
    points=(45, 180, 720),
    sampled_batch=dict(sizes=(64, 1024), t_final=5.0, repeats=5),
)
_QUICK: dict[str, Any] = dict(
    random_scenes=1,
    qps=100,
    reps=2,
    stream_t={"double_integrator": 15.0, "extended_unicycle": 8.0},
    sim_t={"double_integrator": 10.0, "extended_unicycle": 3.0},
    batch_n=10_000,
    circles=(1, 13, 120),
    points=(45, 720),
    sampled_batch=dict(sizes=(64, 256), t_final=2.0, repeats=5),
)


# ---------------------------------------------------------------------------
# The speed targets, each a bound on a measured number
# ---------------------------------------------------------------------------
def _targets(results: list[dict], extra: dict) -> list[dict]:
    def case(system, backend, scene="paper"):
        for r in results:
            if r["scene"] == scene and r["system"] == system and r["backend"] == backend and not r["error"]:
                return r
        return None

    def agg_ratio(backend):
        s = [
            x
            for r in results
            if r["backend"] == backend and not r["error"]
            for x in r["samples"].get("solve", [])
        ]
        w = [
            x
            for r in results
            if r["backend"] == backend and not r["error"]
            for x in r["samples"].get("raw", [])
        ]
        return float(np.median(s) / np.median(w)) if s and w else None

    def med(r, key):
        return None if r is None or r.get(key) is None else r[key]["median_us"]

    di = "double_integrator"
    raw_osqp = med(case(di, "osqp"), "raw")

    def to_raw(value):  # a latency as a multiple of the bare native OSQP call on the same stream
        return None if value is None or not raw_osqp else value / raw_osqp

    hot = extra.get("hot_path", {}).get("ratios", {})

    rows = [
        # The hot path's goals: interleaved with the raw call (hot_path_ratios), else from the cases.
        (
            "ctrl.step / raw OSQP, osqp (paper DI)",
            hot.get("step_osqp", to_raw(med(case(di, "osqp"), "step"))),
            1.4,
            "<=",
        ),
        (
            "ctrl.step / raw OSQP, closed-form (paper DI)",
            hot.get("step_closed_form", to_raw(med(case(di, "closed-form"), "step"))),
            0.5,
            "<=",
        ),
        (
            "MinimallyInvasiveFilter.solve / raw OSQP, closed-form (paper DI)",
            hot.get("solve_closed_form", to_raw(med(case(di, "closed-form"), "solve_public"))),
            0.35,
            "<=",
        ),
        (
            "controller step solving a QP, closed-form (paper DI) [us]",
            med(case(di, "closed-form"), "step"),
            20.0,
            "<=",
        ),
        ("controller step solving a QP, osqp (paper DI) [us]", med(case(di, "osqp"), "step"), 50.0, "<="),
        ("filter/raw, osqp (all streams)", agg_ratio("osqp"), 1.5, "<="),
        ("filter/raw, clarabel (all streams)", agg_ratio("clarabel"), 1.5, "<="),
        ("closed-form filter call (paper DI) [us]", med(case(di, "closed-form"), "solve"), 5.0, "<="),
    ]
    # The sampled design users run (dt = 0.05, |u_i| <= 5): interleaved with the same raw OSQP call.
    if "sampled_hot_path" in extra:
        hp = extra["sampled_hot_path"]
        design = f"dt={hp.get('dt', DT):g} |u_i|<={hp.get('bound', BOUND):g}"
        for key, what, bound in (
            ("step_osqp", "osqp", 1.4),
            ("step_closed_form", "closed-form", 0.5),
            ("step_explicit", "explicit", 0.3),
        ):
            label = f"ctrl.step / raw OSQP, {what}, {design} (paper DI)"
            rows.append((label, hp.get("ratios", {}).get(key), bound, "<="))
    if "sampled_batch" in extra:  # time over the floor's: <= 2 is "within 2x the bare numpy loop"
        sb = extra["sampled_batch"]
        sizes = ",".join(str(r["N"]) for r in sb["rows"])
        label = (
            f"simulate_batch time / numpy floor's, explicit, dt={sb['dt']:g} |u_i|<={sb['bound']:g}, "
            f"worst of N={sizes} (paper DI)"
        )
        rows.append((label, sb["worst"], 2.0, "<="))
    sims = extra.get("sim_100s", {})
    if sims:
        rows.append(
            (
                "100 s DI sim, osqp (explicit nominal) / explicit",
                sims["osqp_explicit_nominal"]["ratio_to_explicit"],
                1.5,
                "<=",
            )
        )
        rows.append(
            (
                "100 s DI sim, osqp (naive nominal) / explicit",
                sims["osqp_naive_nominal"]["ratio_to_explicit"],
                1.5,
                "<=",
            )
        )
    for name, b in extra.get("batch", {}).items():
        rows.append((f"filter_batch closed-form, N={b['n']}, {name} [QPs/s]", b["qps_per_s"], 1e6, ">="))
    for name, lc in extra.get("level_cost", {}).items():
        # Exact d must not depend on the boundary points: time at the most points / at the fewest.
        k = max(r["circles"] for r in lc)
        by_points = {r["points_per_circle"]: r["exact_us"] for r in lc if r["circles"] == k}
        ratio = by_points[max(by_points)] / by_points[min(by_points)]
        label = (
            f"exact d, {name}: time at {max(by_points)} / {min(by_points)} points per circle ({k} circles)"
        )
        rows.append((label, ratio, 1.5, "<="))
    fs = extra.get("fleet_step")
    if fs:
        rows.append((f"fleet step, {fs['n']} swap robots, array step [ms]", fs["median_ms"], 5.0, "<="))
    for name, cc in extra.get("check_cost", {}).items():  # what a user's pair adds to construction
        rows.append((f"check_certificate, {name}'s pair [ms]", cc["median_ms"], 20.0, "<="))
    out = []
    for label, value, target, op in rows:
        met = None if value is None else (value <= target if op == "<=" else value >= target)
        out.append(dict(target=label, value=value, bound=f"{op} {target:g}", met=met))
    return out


# ---------------------------------------------------------------------------
# Orchestration, table, JSON, plot
# ---------------------------------------------------------------------------
def _versions() -> dict:
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in BENCH_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _machine() -> dict:
    return dict(
        platform=platform.platform(),
        machine=platform.machine(),
        processor=platform.processor(),
        cpu_count=os.cpu_count(),
        python=sys.version.split()[0],
        implementation=platform.python_implementation(),
    )


def _aggregate(results: list[dict]) -> list[dict]:
    """One row per (system, backend): medians and p99 over every stream, worst accuracy, sums of counts."""
    rows = []
    keys = []
    for r in results:
        k = (r["system"], r["backend"])
        if k not in keys:
            keys.append(k)
    for system, backend in keys:
        rs = [r for r in results if r["system"] == system and r["backend"] == backend and not r["error"]]
        if not rs:
            continue

        def cat(key, rs=rs):
            return [x for r in rs for x in r["samples"].get(key, [])]

        solve, raw, step = stats(cat("solve")), stats(cat("raw")), stats(cat("step"))
        step_all = stats(cat("step_all"))
        sims = [r["sim"] for r in rs if "sim" in r]
        has_qp = backend is not None
        rows.append(
            dict(
                system=system,
                backend=backend or "explicit",
                streams=len(rs),
                qps=sum(r["qps"] for r in rs),
                solved=sum(r.get("solved", 0) for r in rs) if has_qp else None,
                solve=solve,
                raw=raw,
                step=step,
                step_all=step_all,
                ratio=(solve["median_us"] / raw["median_us"]) if has_qp and raw["n"] and solve["n"] else None,
                raw_kind=rs[0].get("raw_kind"),
                max_violation=max(r["max_violation"] for r in rs) if has_qp else None,
                max_violation_solver=(
                    max((r["max_violation_solver"] or 0.0) for r in rs)
                    if has_qp and any(r["max_violation_solver"] is not None for r in rs)
                    else None
                ),
                max_deviation=max(r["max_deviation"] for r in rs) if has_qp else None,
                failures=sum(r["failures"] for r in rs) if has_qp else None,
                fallbacks=sum(r["fallbacks"] for r in rs) if has_qp else None,
                sim_wall_time=sum(s["wall_time"] for s in sims) if sims else None,
                sim_fallbacks=sum(s["fallbacks"] for s in sims) if sims else None,
            )
        )
    return rows


def run_bench(
    *,
    quick: bool = False,
    random_scenes: int | None = None,
    seed: int = 0,
    backends=None,
    workers: int = 1,
    scheduler: str | None = None,
    executor=None,
    progress: bool | None = None,
    targets: bool = True,
) -> dict:
    """Run the benchmark and return the report (the ``--json`` content, plus latency samples).

    Parameters
    ----------
    quick : bool
        The short profile (< 20 s): one random scene, 150 QPs per stream, short simulations.
    random_scenes : int, optional
        Seeded random scenes besides the paper's (``seed``, ``seed + 1``, ...).
    backends : list of str, optional
        Default: every installed backend (:func:`mininav.available_solvers`), plus the explicit law.
    workers, scheduler, executor
        Where the cases run (:func:`mininav.sweep.sweep`); ``workers=1`` (default) runs them here,
        which is what the timings want.
    progress : bool or None
        Progress bars on stderr: one step per case, then one per target measurement.  True draws
        them, False does not, None (default) draws them when stderr is a terminal.
    targets : bool
        Also measure the speed targets (the hot path and the sampled step against raw OSQP,
        ``simulate_batch`` with ``dt=`` against its numpy floor, 100 s simulation,
        ``filter_batch``, cost of ``d``, cost of :func:`mininav.check_certificate`).
    """
    from ...solvers import available_solvers

    draw = check_progress(progress)
    start = time.perf_counter()
    prof: dict[str, Any] = dict(_QUICK if quick else _FULL)
    n_random = prof["random_scenes"] if random_scenes is None else int(random_scenes)
    if n_random < 0:
        raise InvalidArgumentError(f"random_scenes must be >= 0, got {random_scenes!r}")
    scenes = ["paper"] + [seed + i for i in range(n_random)]
    names = [None] + (available_solvers() if backends is None else list(backends))
    systems = ("double_integrator", "extended_unicycle")
    grid = cases(scenes, systems, names)
    task = partial(
        bench_case, qps=prof["qps"], reps=prof["reps"], stream_t=prof["stream_t"], sim_t=prof["sim_t"]
    )
    results = run_cases(
        grid,
        task=task,
        workers=None if (executor or scheduler) else workers,
        executor=executor,
        scheduler=scheduler,
        progress=draw,
        label="mininav bench",
    )
    extra: dict = {}
    if targets:
        with progress_bar(8, "targets", draw, unit="target") as bar:
            measures = [
                ("hot_path", "hot path against raw OSQP",
                 lambda: hot_path_ratios(prof["stream_t"]["double_integrator"], prof["qps"])),
                ("sampled_hot_path", "sampled step (dt=0.05) against raw OSQP",
                 lambda: sampled_hot_path_ratios(prof["stream_t"]["double_integrator"], prof["qps"])),
                ("sampled_batch", "simulate_batch (dt=0.05) against its numpy floor",
                 lambda: sampled_batch_ratios(seed=seed, **prof["sampled_batch"])),
                ("sim_100s", "100 s simulations", lambda: sim_ratio(100.0)),
                ("batch", "filter_batch", lambda: batch_rate(prof["batch_n"], seed)),
                ("level_cost", "cost of d", lambda: level_cost(seed, prof["circles"], prof["points"])),
                ("check_cost", "check_certificate", check_cost),
                ("fleet_step", "a fleet of 128 robots", fleet_step_ms),
            ]  # fmt: skip
            for key, what, measure in measures:
                bar.set_postfix_str(what)
                extra[key] = measure()
                bar.update()
    report = dict(
        mininav_bench=1,
        quick=bool(quick),
        seed=int(seed),
        scenes=[str(s) for s in scenes],
        systems=list(systems),
        backends=[b or "explicit" for b in names],
        profile=dict(
            qps_per_stream=prof["qps"], reps=prof["reps"], stream_t=prof["stream_t"], sim_t=prof["sim_t"]
        ),
        workers=workers,
        scheduler=scheduler,
        machine=_machine(),
        versions=_versions(),
        summary=_aggregate(results),
        targets=_targets(results, extra) if targets else [],
        extra=extra,
        cases=[{k: v for k, v in r.items() if k != "samples"} for r in results],
        errors=[
            dict(case=f"{r['scene']}/{r['system']}/{r['backend']}", error=r["error"])
            for r in results
            if r["error"]
        ],
    )
    report["wall_time"] = time.perf_counter() - start
    report["_samples"] = [(r["system"], r["backend"] or "explicit", r.get("samples", {})) for r in results]
    return report


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the bench's options to the ``mininav bench`` subparser."""
    q, f = _QUICK, _FULL
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"the short profile: the paper's scene and {q['random_scenes']} random one, "
        f"{q['qps']} QPs a stream, {q['reps']} timing repeats and shorter runs "
        f"(the full profile: {f['random_scenes']} random scenes, {f['qps']} QPs, {f['reps']} repeats); "
        "with --maps, --batch, --integrations or --motion, that mode's short profile",
    )
    parser.add_argument(
        "--json",
        metavar="PATH",
        default=None,
        help="write the machine-readable report (with package versions and machine info)",
    )
    parser.add_argument(
        "--plot",
        metavar="PATH",
        default=None,
        help="write the latency distributions per backend (needs matplotlib); with --barn or --crowd, "
        "that mode's figure",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local processes for the cases (default 1: this process, the best for timings)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        default=None,
        help="run the cases on a Dask cluster (pip install 'mininav[dask]')",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the first random scene (default 0)")
    parser.add_argument(
        "--scenes",
        type=int,
        default=None,
        metavar="N",
        help="random scenes besides the paper's (default 3; 1 with --quick)",
    )
    parser.add_argument(
        "--backends",
        default=None,
        metavar="A,B",
        help="comma-separated backends (default: every installed one)",
    )
    parser.add_argument("--no-targets", action="store_true", help="skip the targets' extra measurements")
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar on stderr (by default one is drawn when stderr is a terminal)",
    )
    parser.add_argument(
        "--maps", action="store_true", help="measure maps instead: d per step, planning, time vs clearance"
    )
    parser.add_argument(
        "--batch", action="store_true", help="measure N robots at once (step_batch) against the numpy floor"
    )
    parser.add_argument(
        "--integrations",
        action="store_true",
        help="the Gymnasium wrappers' and the python-control shield's cost per step against ctrl.step",
    )
    parser.add_argument(
        "--motion",
        action="store_true",
        help="how the robot moves (time to goal, deadlock, clearance, max |u|) against a CLF-CBF-QP baseline",
    )
    parser.add_argument(
        "--barn",
        metavar="DIR",
        default=None,
        help="run every BARN world (DIR/world_N.world) with scene.controller() and score it as BARN does "
        "(--plot: the metric per world and the worst world's run)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=None,
        metavar="N",
        help="with --barn or --crowd: runs at once, in a process pool (default: every core; 1: in this "
        "process)",
    )
    parser.add_argument(
        "--robot",
        default=None,
        metavar="R",
        help="with --barn: unicycle (default), extended_unicycle, or cbf_qp (the look-ahead CLF-CBF-QP "
        "baseline on the extended unicycle, same limits); with --crowd: a comma-separated list of "
        "unicycle, double_integrator (default both)",
    )
    parser.add_argument(
        "--crowd",
        type=int,
        default=None,
        metavar="N",
        help="N seeded crowds (5-20 people crossing at up to 1 m/s) for each robot, with and without the "
        "people, and a negative control (a person faster than it declares) (--plot: the run of closest "
        "approach as a strip of frames)",
    )
    parser.add_argument(
        "--limit", type=int, default=None, metavar="N", help="with --barn: only the first N worlds (by N)"
    )
    parser.add_argument(
        "--social",
        action="store_true",
        help="with --crowd: the people avoid each other and the static circles (the social force model)",
    )
    parser.add_argument(
        "--swap",
        default=None,
        metavar="SIZES",
        help="robots swapping places on a circle (comma-separated counts, e.g. 8,32), each keeping to its "
        "buffered cell, against ORCA (pip install 'mininav[orca]') on the same seeds (--plot: one swap)",
    )
    parser.add_argument(
        "--seeds", type=int, default=None, metavar="S", help="with --swap: seeds per size (5)"
    )
    parser.add_argument(
        "--ring",
        type=float,
        default=None,
        metavar="F",
        help="with --swap: our arcs pass F times the radius from the centre, 0 < F < 1 (0.7)",
    )


def run_from_args(args: argparse.Namespace) -> int:
    """Run ``mininav bench`` from parsed arguments.

    Returns 0 on success, 1 when a case failed, 2 on a bad option (the
    message goes to stderr).
    """
    if getattr(args, "barn", None):
        from .barn import main as barn_main

        return barn_main(args)
    if getattr(args, "swap", None) is not None:
        from .swap import main as swap_main

        return swap_main(args)
    if getattr(args, "crowd", None) is not None:
        from .crowd import main as crowd_main

        return crowd_main(args)
    if getattr(args, "maps", False):
        from .maps import main as maps_main

        return maps_main(args)
    if getattr(args, "batch", False):
        from .batch import main as batch_main

        return batch_main(args)
    if getattr(args, "integrations", False):
        from .integrations import main as integrations_main

        return integrations_main(args)
    if getattr(args, "motion", False):
        from .motion import main as motion_main

        return motion_main(args)
    try:
        if args.workers is not None and args.workers < 1:
            raise InvalidArgumentError(f"--workers must be >= 1, got {args.workers}")
        if args.scenes is not None and args.scenes < 0:
            raise InvalidArgumentError(f"--scenes must be >= 0, got {args.scenes}")
        backends = (
            None if args.backends is None else [b.strip() for b in args.backends.split(",") if b.strip()]
        )
        report = run_bench(
            quick=args.quick,
            random_scenes=args.scenes,
            seed=args.seed,
            backends=backends,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=False if args.no_progress else None,
            targets=not args.no_targets,
        )
    except MininavError as exc:
        print(f"mininav bench: error: {exc}", file=sys.stderr)
        return 2
    print(format_table(report))
    if args.json:
        write_json({k: v for k, v in report.items() if not k.startswith("_")}, args.json)
    if args.plot:
        try:
            plot_latencies(report, args.plot)
        except ImportError as exc:
            print(f"(no figure: {exc}; pip install 'mininav[plot]')")
        else:
            print(f"latency figure written to {args.plot}")
    return 1 if report["errors"] else 0
