"""The measurements of ``mininav bench``: QP streams, one backend on one stream, and the targets' extras.

A *QP stream* is what a controller asks of its filter along a real closed
loop: the scene is simulated with the closed-form filter around its naive
nominal (eqs. 17-19, Remark 5), and at evenly spaced output samples the
arguments of the filter call are captured.  :func:`bench_case` then runs one
backend on the identical stream.  See :mod:`mininav.bench`.
"""

from __future__ import annotations

import time
import warnings
from functools import lru_cache
from typing import Any

import numpy as np

from .raw import native_replay, time_calls
from .recording import RecordingBackend, recording_filter

__all__ = [
    "record_stream",
    "bench_case",
    "paper_di_raw_osqp",
    "interleaved_ratios",
    "hot_path_ratios",
    "sim_ratio",
    "batch_rate",
    "level_cost",
    "check_cost",
    "stats",
]


# ---------------------------------------------------------------------------
# The QP stream of a closed-loop run
# ---------------------------------------------------------------------------
@lru_cache(maxsize=16)
def record_stream(scene, system: str, t_final: float, n_qps: int) -> tuple:
    """The QP stream of one scene: ``((t, x, tau, filter_args, u_ref, status_ref), ...)``.

    The closed loop is simulated with the closed-form filter around the
    scene's naive nominal (eqs. 17-19, Remark 5); at ``n_qps`` evenly spaced
    output samples the controller is stepped with its filter call captured
    (the row relaxation the controller applies near ``V = 0`` included).
    ``u_ref`` is the closed form's answer: the exact projection.
    """
    from ...sim.continuous import simulate
    from ..sweep import Case

    case = Case(scene, system, "closed-form", t_final)
    sc, ctrl = case.scenario(), case.controller()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = simulate(ctrl, sc.x0, t_final)
    idx = np.unique(np.linspace(0, len(traj.t) - 1, n_qps).round().astype(int))
    stream = []
    for i in idx:
        t, x, tau = float(traj.t[i]), traj.x[i].copy(), float(traj.tau[i])
        out = ctrl.control(t, x, tau)
        V, grad, u_ze = ctrl.certificate.evaluate(x, out.z_e)
        args = (x, np.array(out.nominal, dtype=float), V, grad, u_ze, ctrl.floor_relaxation(out.V, out.d))
        res = ctrl.filter.filter_prepared(*args)
        stream.append((t, x, tau, args, np.array(res.u), res.status))
    return tuple(stream)


def _row(filt, args):
    """The normalized CLF row ``(a, bh)`` of a filter call (Remark 5, with the controller's relaxation)."""
    x, nu, V, grad, u_ze = args[:5]
    relax = args[5] if len(args) > 5 else 0.0
    Lf, Lg = filt.system.lie_derivatives(x, grad)
    b = relax - filt.decay(V, Lf, Lg, u_ze) - Lf
    na = float(np.linalg.norm(Lg))
    return (Lg / na, b / na) if na > 0 else (Lg, b)


def stats(samples) -> dict:
    a = np.asarray(samples, dtype=float)
    if a.size == 0:
        return dict(n=0, median_us=None, p99_us=None, mean_us=None)
    return dict(
        n=int(a.size),
        median_us=float(np.median(a) * 1e6),
        p99_us=float(np.percentile(a, 99) * 1e6),
        mean_us=float(a.mean() * 1e6),
    )


# ---------------------------------------------------------------------------
# One case: a backend on one scene's stream
# ---------------------------------------------------------------------------
def bench_case(case, *, qps: int, reps: int, stream_t: dict, sim_t: dict, sim_scenes=("paper",)) -> dict:
    """Measure ``case.backend`` on the stream of ``case``'s scene (the task of :func:`run_bench`).

    Returns plain summaries (``solve``, ``raw``, ``step`` - over the samples
    whose QP reaches the solver - and ``step_all``: latency stats in
    [us]; with the closed form also ``solve_public``, the public
    :meth:`~mininav.MinimallyInvasiveFilter.solve` on those samples;
    ``ratio``; ``max_violation``; ``max_deviation``; ``failures``;
    ``fallbacks``; ``sim``) and the latency samples [s] under ``samples``.
    """
    stream = record_stream(case.scene, case.system, stream_t[case.system], qps)
    ctrl = case.controller()
    out: dict = dict(qps=len(stream))
    steps = [(t, x, tau) for t, x, tau, *_ in stream]
    out_samples: dict = {}
    step_t = time_calls(ctrl.step, steps, reps)
    # The steps at the samples whose QP reaches the solver (the rest return the nominal unsolved).
    solving = np.tile([st not in ("unchanged", "vacuous") for *_, st in stream], reps)
    out["step"] = stats(step_t[solving])
    out["step_all"] = stats(step_t)
    out_samples["step"] = step_t[solving].tolist()
    out_samples["step_all"] = step_t.tolist()
    if case.backend is not None:
        out.update(_filter_measures(ctrl, stream, reps, out_samples))
    if case.backend == "closed-form":  # the public MinimallyInvasiveFilter.solve(x, ze, nu), as users call it
        calls = [
            (x, ctrl.path(tau), args[1])
            for _, x, tau, args, _, st in stream
            if st not in ("unchanged", "vacuous")
        ]
        public = time_calls(ctrl.filter.solve, calls, reps)
        out["solve_public"] = stats(public)
        out_samples["solve_public"] = public.tolist()
    if case.scene in sim_scenes:
        out["sim"] = _simulate(case, sim_t[case.system])
    out["samples"] = out_samples
    return out


def _filter_measures(ctrl, stream, reps, out_samples) -> dict:
    filt = ctrl.filter
    solved = [k for k, s in enumerate(stream) if s[5] != "unchanged" and s[5] != "vacuous"]
    if filt.solver == "closed-form":  # the projection runs inline: no backend call to record
        outs = [filt.filter_prepared(*s[3]) for s in stream]
        records, failures = [], 0
    else:
        recorder = recording_filter(filt)
        backend = recorder.backend
        assert isinstance(backend, RecordingBackend)  # what recording_filter builds on
        try:
            outs = [recorder.filter_prepared(*s[3]) for s in stream]
        finally:
            records = backend.stop()
        failures = backend.failures
    viol, dev = 0.0, 0.0
    for s, o in zip(stream, outs, strict=True):
        a, bh = _row(filt, s[3])
        u, ref = np.asarray(o.u, float), s[4]
        viol = max(viol, (float(a @ u) - bh) / max(1.0, float(np.max(np.abs(u)))))
        dev = max(dev, float(np.max(np.abs(u - ref))) / max(1.0, float(np.max(np.abs(ref)))))
    solver_viol = 0.0
    for (_, G, h, _, _), y in records:
        if y is not None:
            solver_viol = max(solver_viol, float(np.max(G @ y[: G.shape[1]] - h)))
    solve_args = [stream[k][3] for k in solved]
    lat = time_calls(filt.filter_prepared, solve_args, reps)
    every = time_calls(filt.filter_prepared, [s[3] for s in stream], reps)
    raw_fn, raw_args, raw_kind = native_replay(filt, records, [_row(filt, a) + (a[1],) for a in solve_args])
    raw = time_calls(raw_fn, raw_args, reps) if raw_fn is not None else np.zeros(0)
    out_samples.update(solve=lat.tolist(), raw=raw.tolist())
    sl, rl = stats(lat), stats(raw)
    return dict(
        solved=len(solved),
        solve=sl,
        solve_all=stats(every),
        raw=rl,
        raw_kind=raw_kind,
        ratio=(sl["median_us"] / rl["median_us"]) if rl["n"] and sl["n"] else None,
        max_violation=max(viol, 0.0),
        max_violation_solver=max(solver_viol, 0.0) if records else None,
        max_deviation=dev,
        failures=int(failures),
        fallbacks=int(sum(o.fallback for o in outs)),
        modified=int(sum(o.status == "modified" for o in outs)),
    )


def paper_di_raw_osqp(t_final: float, n_qps: int):
    """The bare native OSQP call on the paper DI stream: ``(fn, args_list, kind, solving)``.

    ``solving`` holds the samples of :func:`record_stream` whose QP reaches the solver; their QPs,
    as the osqp filter hands them to its backend, are replayed by
    :func:`~mininav.tools.bench.raw.native_replay` (``fn(*args)`` for each args, in order).
    ``fn`` is None when no native OSQP baseline applies.  The baseline of every ratio to the raw
    OSQP call (:func:`hot_path_ratios`, :func:`mininav.tools.bench.sampled.sampled_hot_path_ratios`).
    """
    from ..sweep import Case

    system = "double_integrator"
    stream = record_stream("paper", system, t_final, n_qps)
    solving = [s for s in stream if s[5] not in ("unchanged", "vacuous")]
    filt = Case("paper", system, "osqp").controller().filter
    recorder = recording_filter(filt)
    backend = recorder.backend
    assert isinstance(backend, RecordingBackend)  # what recording_filter builds on
    try:
        for s in solving:
            recorder.filter_prepared(*s[3])
    finally:
        records = backend.stop()
    raw_fn, raw_args, kind = native_replay(filt, records, [])
    if raw_fn is None or not (kind or "").startswith("native osqp"):
        return None, [], kind, solving
    return raw_fn, raw_args, kind, solving


def interleaved_ratios(calls: dict, blocks: int) -> tuple[dict, dict]:
    """``(ratios, median_us)`` of the calls against ``calls["raw_osqp"]``, timed in interleaved blocks.

    ``calls`` maps a name to ``(fn, args_list)``.  Each block times every call once on each of its
    args, one call after the other (GC off); a block's ratio is the call's median latency over the
    raw call's in the same block, so that a machine whose load changes between blocks moves both.
    ``ratios`` holds the medians over the blocks, ``median_us`` the median latencies [us].
    """
    med: dict = {k: [] for k in calls}
    for _ in range(blocks):
        for key, (fn, args) in calls.items():
            med[key].append(float(np.median(time_calls(fn, args))))
    raw = np.array(med["raw_osqp"])
    ratios = {k: float(np.median(np.array(v) / raw)) for k, v in med.items() if k != "raw_osqp"}
    return ratios, {k: float(np.median(v) * 1e6) for k, v in med.items()}


def hot_path_ratios(t_final: float, n_qps: int, blocks: int = 30) -> dict:
    """The hot path against the bare native OSQP call, on the paper DI stream, interleaved in blocks.

    On the samples of :func:`record_stream` whose QP reaches the solver, each
    block times, one after the other, the bare OSQP call on the identical QPs
    (:func:`paper_di_raw_osqp`), ``ctrl.step`` with osqp,
    ``ctrl.step`` with the closed form and the public
    :meth:`~mininav.MinimallyInvasiveFilter.solve` with the closed form (each
    call once, GC off; :func:`interleaved_ratios`).  The result holds the
    medians over the blocks of the ratios (``ratios``) and the median
    latencies [us] (``median_us``).
    """
    from ..sweep import Case

    system = "double_integrator"
    raw_fn, raw_args, kind, solving = paper_di_raw_osqp(t_final, n_qps)
    if raw_fn is None:
        return dict(ratios={}, median_us={}, kind=kind)
    with_osqp = Case("paper", system, "osqp").controller()
    closed = Case("paper", system, "closed-form").controller()
    steps = [(t, x, tau) for t, x, tau, *_ in solving]
    calls = {
        "raw_osqp": (raw_fn, raw_args),
        "step_osqp": (with_osqp.step, steps),
        "step_closed_form": (closed.step, steps),
        "solve_closed_form": (
            closed.filter.solve,
            [(x, closed.path(tau), a[1]) for _, x, tau, a, *_ in solving],
        ),
    }
    ratios, median_us = interleaved_ratios(calls, blocks)
    return dict(ratios=ratios, median_us=median_us, kind=kind, qps=len(solving), blocks=blocks)


def _simulate(case, t_final: float) -> dict:
    from ...sim.continuous import simulate

    ctrl = case.controller()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = simulate(ctrl, case.scenario().x0, t_final)
    return dict(
        t_final=t_final,
        wall_time=float(traj.wall_time),
        rhs_calls=int(traj.rhs_calls),
        fallbacks=int(traj.fallback_count),
        min_clearance=float(traj.min_clearance),
        final_error=float(traj.final_error),
    )


def sim_ratio(t_final: float = 100.0, repeats: int = 3) -> dict:
    """Wall time of the paper's DI scene over ``t_final`` [s]: osqp filter against the explicit law.

    Each simulation runs ``repeats`` times, the four kinds interleaved, and the
    median wall time is kept (a run lasts a fraction of a second: one is noisy).
    """
    from ... import scenarios
    from ...sim.continuous import simulate

    sc = scenarios.paper("double_integrator")
    kinds = (
        ("explicit", None, None),
        ("osqp_explicit_nominal", "osqp", None),
        ("osqp_naive_nominal", "osqp", sc.nominal()),
        ("closed_form_naive_nominal", "closed-form", sc.nominal()),
    )
    walls: dict = {label: [] for label, _, _ in kinds}
    runs = {}
    for _ in range(repeats):
        for label, solver, nominal in kinds:
            traj = simulate(sc.controller(solver=solver, nominal=nominal), sc.x0, t_final)
            walls[label].append(float(traj.wall_time))
            runs[label] = dict(rhs_calls=int(traj.rhs_calls), final_error=float(traj.final_error))
    base = float(np.median(walls["explicit"]))
    for label, r in runs.items():
        r["wall_time"] = float(np.median(walls[label]))
        r["wall_times"] = walls[label]
        r["ratio_to_explicit"] = r["wall_time"] / base
    return runs


def batch_rate(n: int, seed: int) -> dict:
    """``filter_batch`` throughput with the closed form [QPs/s], on perturbed states of the paper scenes."""
    from ... import scenarios
    from ...filter import MinimallyInvasiveFilter

    rng = np.random.default_rng(seed)
    out = {}
    for name in ("double_integrator", "extended_unicycle"):
        sc = scenarios.paper(name)
        system: Any = sc.system
        filt = MinimallyInvasiveFilter(system, solver="closed-form")
        X = sc.x0 + 0.3 * rng.standard_normal((n, system.n))
        Ze = sc.path(rng.uniform(0, sc.path.length, n))
        U = 2.0 * rng.standard_normal((n, system.m))
        times = []
        for _ in range(7):
            t0 = time.perf_counter()
            _, info = filt.filter_batch(X, Ze, U)
            times.append(time.perf_counter() - t0)
        med = float(np.median(times))
        out[name] = dict(
            n=n,
            median_s=med,
            qps_per_s=n / med,
            vectorized=bool(info.vectorized),
            modified=int(np.sum(info.status == "modified")),
        )
    return out


def check_cost(reps: int = 5) -> dict:
    """Median wall time [ms] of :func:`mininav.check_certificate` on each paper system's default pair.

    ``force=True`` runs the full numeric check a user's own pair gets (shipped pairs normally skip it),
    on the paper scene's path with the radial level, as a controller's construction runs it.
    """
    from ...geometry import Path
    from ...model.certificates.check import check_certificate
    from ...model.systems import DoubleIntegrator, ExtendedUnicycle, Unicycle

    path = Path.paper()
    out = {}
    for name, system in (
        ("double_integrator", DoubleIntegrator()),
        ("unicycle", Unicycle()),
        ("extended_unicycle", ExtendedUnicycle()),
    ):
        cert = system.default_certificate()
        times, report = [], None
        for _ in range(reps):
            report = check_certificate(cert, system, path, level="radial", force=True)
            times.append(report.elapsed)
        assert report is not None
        ms = float(np.median(times) * 1e3)
        out[name] = dict(median_ms=ms, states=int(report.states), ok=bool(report.ok))
    return out


def level_cost(seed: int, circles=(1, 4, 13, 40, 120), points=(45, 180, 720), budget: float = 0.01) -> dict:
    """Median cost [us] of ``d(x, z_e)`` against circles and boundary points (exact and sampled levels).

    Each level is called until ``budget`` seconds have passed (at least 5 calls).
    """
    from ... import scenarios
    from ...core.safety import make_safe_level
    from ...geometry import Circles

    rng = np.random.default_rng(seed)
    out: dict = {}
    for name in ("double_integrator", "extended_unicycle"):
        sc = scenarios.paper(name)
        system: Any = sc.system
        cert = system.default_certificate()
        x, ze = sc.x0, np.array([0.5, 0.5])
        rows = []
        for k in circles:
            obs = Circles(rng.uniform(-3, 3, (k, 2)) + 10.0, rng.uniform(0.1, 0.3, k))
            for ppc in points:
                row = dict(circles=k, points_per_circle=ppc)
                for kind in ("exact", "sampled"):
                    level = make_safe_level(cert, obs, kind, ppc)
                    once = time_calls(level, [(x, ze)] * 3, 1)
                    n = int(min(2000, max(5, budget / max(float(np.min(once)), 1e-7))))
                    row[kind + "_us"] = float(np.median(time_calls(level, [(x, ze)] * n, 1)) * 1e6)
                row["exact_class"] = type(make_safe_level(cert, obs, "exact", ppc)).__name__
                rows.append(row)
        out[name] = rows
    return out
