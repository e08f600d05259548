"""``mininav bench --swap 8,32``: robots swapping places on a circle, against ORCA on the same seeds.

For each size ``n`` and seed ``0..S-1`` (``--seeds S``, default 5), :func:`mininav.scenarios.swap`
sets ``n`` unicycles (discs of 0.2 m, ``|v| <= 2 m/s``) on a circle, each bound for its antipode;
``scene.run()`` simulates them with ``simulate_batch(..., fleet=)``, each robot keeping to its
buffered cell (Concepts, "Robots among robots").  The same starts and goals then run under ORCA
(:func:`mininav.baselines.orca.orca_swap`: RVO2's holonomic agents at the same top speed, radius
and time step; needs ``pip install "mininav[orca]"``, else its rows say so).  Both are judged
alike:

* *arrived*: within 0.1 m of its goal at the end, and since its arrival time;
* *contacts*: robots whose disc touched another's (ours: the run's ``"clearance"`` promise, on the
  0.01 s grid between samples; ORCA's: at its steps, beyond its single precision,
  :data:`ORCA_ROUNDING`);
* *deadlocked*: not arrived, and moved less than 0.01 m over the last 5 s;
* *makespan*: the last arrival, over the runs where every robot arrived (the median of those);
* *step*: wall time per time step of the whole fleet [ms] (the run's integration and checks
  included); *control*: of it, the controllers' (our fleet's array step,
  :class:`~mininav.core.fleet_step.FleetStep`; ``BatchTrajectory.control_time``).
"""

from __future__ import annotations

import math
import sys
import time
import warnings

import numpy as np

from ...errors import InvalidArgumentError, MininavError
from .report import write_outputs

__all__ = [
    "run_swap",
    "run_ours",
    "run_orca",
    "fleet_step_ms",
    "deadlocked",
    "format_swap",
    "plot_swap",
    "main",
    "GOAL_TOL",
    "STALL",
]

#: Arrived: within this distance of the goal [m], and staying.
GOAL_TOL = 0.1
#: Deadlocked: moved less than ``STALL[0]`` metres over the last ``STALL[1]`` seconds, not arrived.
STALL = (0.01, 5.0)
#: RVO2 stores positions in single precision: an ORCA gap counts as a contact below ``-ORCA_ROUNDING`` [m].
ORCA_ROUNDING = 1e-5


def deadlocked(t: np.ndarray, Z: np.ndarray, arrived: np.ndarray) -> np.ndarray:
    """``(N,)``: not arrived, and moved less than ``STALL[0]`` over the last ``STALL[1]`` s.

    ``Z`` holds the outputs, ``(N, K, 2)`` at the times ``t`` ``(K,)``."""
    late = t >= t[-1] - STALL[1]
    W = Z[:, late]
    moved = np.max(np.linalg.norm(W - W[:, -1:], axis=2), axis=1)
    return ~arrived & (moved < STALL[0])


def _scene(n: int, seed: int, ring: float | None):
    """The swap scene; ``ring``: its arcs pass ``ring`` times the radius from the centre (None: 0.7)."""
    from ... import scenarios
    from ...scenarios_swap import default_radius

    return scenarios.swap(n, seed=seed, ring=None if ring is None else ring * default_radius(n))


def run_ours(n: int, seed: int, ring: float | None = None) -> dict:
    """One swap under the recommended controllers (see the module; ``ring`` as for :func:`run_swap`)."""
    scene = _scene(n, seed, ring)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the fallbacks to holding still are counted, not printed
        bt = scene.run(goal_tol=GOAL_TOL)
    s = bt.summary
    assert bt.z is not None
    arrived = np.isfinite(s.time_to_goal)
    return dict(
        n=n, seed=seed, method="mininav", arrived=int(arrived.sum()),
        contacts=int(np.count_nonzero(~np.isnan(s.collision_time))),
        deadlocked=int(deadlocked(bt.t, bt.z, arrived).sum()),
        makespan=float(np.max(s.time_to_goal)) if arrived.all() else math.nan,
        min_gap=float(np.min(s.min_clearance)), step_ms=1e3 * bt.wall_time / bt.steps,
        control_ms=1e3 * bt.control_time / bt.steps, vectorized=bool(bt.vectorized),
        broken=sorted(bt.broken), error=None,
    )  # fmt: skip


def fleet_step_ms(n: int = 128, warm: float = 10.0, reps: int = 30, seed: int = 0) -> dict:
    """The median cost [ms] of one sample of ``n`` swap robots' controllers (the fleet's array step,
    :class:`~mininav.core.fleet_step.FleetStep`), at the state of the swap after ``warm`` seconds
    (robots on the move, cells that bind): the target "128 robots step in under 5 ms"."""
    from ...core.fleet_step import FleetStep
    from ...sim.batch import simulate_batch

    scene = _scene(n, seed, None)
    fleet = scene.fleet()
    ctrls = scene.controllers(fleet)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bt = simulate_batch(ctrls, scene.x0, warm, scene.dt, fleet=fleet, goal_tol=GOAL_TOL, progress=False)
    step = FleetStep.of(ctrls, fleet)
    if step is None:
        raise MininavError("the swap's controllers do not share one design: no array step to time")
    X, Tau, t = bt.x_final, bt.tau_final, float(bt.t[-1])
    times = []
    for _ in range(reps):
        fleet.observe(t, X[:, :2])
        begin = time.perf_counter()
        step.control(t, X, Tau)
        times.append(time.perf_counter() - begin)
    return dict(n=n, warm=warm, reps=reps, median_ms=1e3 * float(np.median(times)), min_ms=1e3 * min(times))


def run_orca(n: int, seed: int) -> dict:
    """The same starts and goals under ORCA (see the module): straight to the goal, whatever the arcs."""
    from ...baselines.orca import orca_swap

    scene = _scene(n, seed, None)
    res = orca_swap(
        scene.starts, scene.goals, scene.robot_radius, scene.bounds[1][0], scene.dt, scene.t_final,
        goal_tol=GOAL_TOL, seed=seed,
    )  # fmt: skip
    arrived = np.asarray(res.arrived, dtype=bool)
    Z = np.swapaxes(np.asarray(res.positions, dtype=float), 0, 1)  # (N, K, 2)
    # robots whose disc touched another's at a step, as ours count them
    touched = res.robot_min_gap < -ORCA_ROUNDING
    return dict(
        n=n, seed=seed, method="ORCA", arrived=int(arrived.sum()), contacts=int(touched.sum()),
        contact_pairs=int(res.contacts),
        deadlocked=int(deadlocked(np.asarray(res.t), Z, arrived).sum()),
        makespan=float(res.makespan) if arrived.all() else math.nan, min_gap=float(res.min_gap),
        step_ms=1e3 * res.wall_time / max(1, len(res.t) - 1), control_ms=math.nan, vectorized=False,
        broken=[], error=None,
    )  # fmt: skip


def run_swap(sizes, seeds: int = 5, ring: float | None = None) -> dict:
    """Every size and seed, ours and ORCA's; returns the report (rows and a summary per size).

    ``ring``: our robots' arcs pass ``ring`` times the circle's radius from the centre, in
    ``(0, 1)`` (None: the scene's default, 0.7); ORCA's agents go straight either way.
    """
    if not sizes or any(isinstance(n, bool) or not isinstance(n, int) or n < 2 for n in sizes):
        raise InvalidArgumentError(f"--swap needs robot counts >= 2, got {sizes!r}")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InvalidArgumentError(f"--seeds must be an integer >= 1, got {seeds!r}")
    numeric = isinstance(ring, (int, float)) and not isinstance(ring, bool)
    if ring is not None and not (numeric and 0.0 < ring < 1.0):
        raise InvalidArgumentError(f"--ring must be a fraction of the radius in (0, 1), got {ring!r}")
    start = time.perf_counter()
    rows = []
    for n in sizes:
        for seed in range(seeds):
            rows.append(run_ours(n, seed, ring))
            try:
                rows.append(run_orca(n, seed))
            except ImportError as exc:
                rows.append(dict(n=n, seed=seed, method="ORCA", error=f"{type(exc).__name__}: {exc}"))
    summary = {}
    for n in sizes:
        for method in ("mininav", "ORCA"):
            mine = [r for r in rows if r["n"] == n and r["method"] == method and r["error"] is None]
            spans = [r["makespan"] for r in mine if not math.isnan(r["makespan"])]
            summary[f"{method} {n}"] = dict(
                runs=len(mine), complete=len(spans),
                contacts=sum(r["contacts"] for r in mine), deadlocked=sum(r["deadlocked"] for r in mine),
                makespan=float(np.median(spans)) if spans else math.nan,
                step_ms=float(np.median([r["step_ms"] for r in mine])) if mine else math.nan,
                control_ms=float(np.median([r["control_ms"] for r in mine])) if mine else math.nan,
                errors=sum(1 for r in rows if r["n"] == n and r["method"] == method and r["error"]),
            )  # fmt: skip
    return dict(
        sizes=list(sizes),
        seeds=seeds,
        ring=0.7 if ring is None else float(ring),
        rows=rows,
        summary=summary,
        wall_time=time.perf_counter() - start,
    )


def _f(v, spec: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def format_swap(report: dict) -> str:
    """The report as a terminal table: one row per method and size."""
    lines = [
        f"mininav bench --swap {','.join(map(str, report['sizes']))}: seeds 0..{report['seeds'] - 1}, "
        f"unicycles of radius 0.2 m at up to 2 m/s, 10 Hz, arcs {report.get('ring', 0.7):g} radius from the "
        f"centre, arrival within {GOAL_TOL:g} m",
        f"{'method':<14}{'runs':>6}{'complete':>10}{'contacts':>10}{'deadlocked':>12}{'makespan':>10}"
        f"{'step ms':>9}{'control ms':>12}{'errors':>8}",
    ]
    for name, s in report["summary"].items():
        lines.append(
            f"{name:<14}{s['runs']:>6d}{s['complete']:>10d}{s['contacts']:>10d}{s['deadlocked']:>12d}"
            f"{_f(s['makespan'], '.1f'):>10}{_f(s['step_ms'], '.2f'):>9}{_f(s.get('control_ms'), '.2f'):>12}"
            f"{s['errors']:>8d}"
        )
    lines += [
        "",
        "complete: runs where every robot arrived; contacts: robots whose disc touched another's; "
        "deadlocked: robots not arrived that moved < 1 cm over the last 5 s (summed over runs); "
        "makespan: median last arrival of the complete runs [s]; step: wall time per fleet step (its "
        "integration and checks included); control: of it, the controllers' share (the fleet's array step).",
        f"wall time {report['wall_time']:.1f} s",
    ]
    return "\n".join(lines)


def plot_swap(report: dict, path: str) -> None:
    """Draw the first size's seed-0 swap under our controllers: each robot's trace, and its disc at
    the start, at the run's closest approach, half-way to the last arrival and at the end, to
    ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = report["sizes"][0]
    scene = _scene(n, 0, report.get("ring"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bt = scene.run(goal_tol=GOAL_TOL)
    assert bt.z is not None
    Z = bt.z
    G = np.linalg.norm(Z[:, None] - Z[None], axis=3) - 2 * scene.robot_radius  # (N, N, K)
    G[np.arange(n), np.arange(n)] = np.inf
    k_close = int(np.argmin(np.min(G, axis=(0, 1))))
    last = bt.summary.time_to_goal
    t_mid = 0.5 * float(np.nanmax(last)) if np.isfinite(last).any() else 0.5 * float(bt.t[-1])
    k_mid = int(np.argmin(np.abs(bt.t - t_mid)))
    frames = sorted(
        {0: "start", k_close: "closest approach", k_mid: "half-way", len(bt.t) - 1: "end"}.items()
    )
    fig, axes = plt.subplots(1, len(frames), figsize=(4.3 * len(frames), 4.6))
    colours = plt.cm.hsv(np.linspace(0.0, 1.0, n, endpoint=False))
    for ax, (k, what) in zip(np.atleast_1d(axes), frames, strict=True):
        for i in range(n):
            ax.plot(Z[i, : k + 1, 0], Z[i, : k + 1, 1], color=colours[i], lw=0.8)
            ax.add_patch(plt.Circle(tuple(Z[i, k]), scene.robot_radius, color=colours[i], alpha=0.8))
            ax.plot(*scene.goals[i], "x", color=colours[i], ms=4)
        ax.set_aspect("equal")
        lim = scene.radius + 0.6
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_title(f"{what}: t = {bt.t[k]:.1f} s, least gap {float(np.min(G[:, :, k])):.2f} m")
    fig.suptitle(f"mininav bench --swap: {scene.name}, each robot in its buffered cell")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"figure written to {path} ({scene.name})")


def _sizes(value: str) -> list[int]:
    try:
        return [int(v) for v in str(value).split(",") if v.strip()]
    except ValueError:
        raise InvalidArgumentError(
            f"--swap takes comma-separated robot counts (8,32), got {value!r}"
        ) from None


def main(args) -> int:
    """``mininav bench --swap 8,32 [--seeds S] [--json PATH]``: 0 when no run of ours had a contact
    (the promise), 1 otherwise, 2 on a bad option."""
    try:
        report = run_swap(_sizes(args.swap), getattr(args, "seeds", None) or 5, getattr(args, "ring", None))
    except MininavError as exc:
        print(f"mininav bench: error: {exc}", file=sys.stderr)
        return 2
    print(format_swap(report))
    if write_outputs(report, args, plot_swap):
        return 2
    ours = [s for name, s in report["summary"].items() if name.startswith("mininav")]
    return 0 if all(s["contacts"] == 0 for s in ours) else 1
