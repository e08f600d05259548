"""The outputs of ``mininav bench``: the terminal table and the latency figure (see :mod:`mininav.bench`)."""

from __future__ import annotations

import json
import math
import sys

__all__ = ["format_table", "plot_latencies"]


def write_json(report, path: str) -> None:
    """Write a bench report as JSON (numpy scalars as floats) and say where: every ``--json PATH``."""
    with open(path, "w") as fh:
        json.dump(report, fh, indent=1, default=float)
    print(f"JSON report written to {path}")


def write_outputs(report, args, plot) -> int:
    """A bench report's ``--json FILE`` and ``--plot FILE`` (``plot(report, path)``): 0, or 2 when the
    plot needs matplotlib and it is missing (said on stderr)."""
    if getattr(args, "json", None):
        write_json(report, args.json)
    if getattr(args, "plot", None):
        try:
            plot(report, args.plot)
        except ImportError as exc:
            why = f"mininav bench: --plot needs matplotlib (pip install 'mininav[plot]'): {exc}"
            print(why, file=sys.stderr)
            return 2
    return 0


def _fmt(v, spec=".1f", none="-"):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return none
    return format(v, spec)


def format_table(report: dict) -> str:
    """The report as a terminal table (latencies in [us], medians unless marked p99)."""
    lines = []
    prof = report["profile"]
    lines.append(
        f"mininav bench{' --quick' if report['quick'] else ''}: scenes {', '.join(report['scenes'])}; "
        f"{prof['qps_per_stream']} QPs per stream x {prof['reps']} repeats; latencies in us"
    )
    head = (
        f"{'backend':<19}{'QPs':>6}{'solve':>8}{'p99':>8}{'raw':>8}{'f/raw':>7}{'viol':>9}{'dev':>9}"
        f"{'fail':>5}{'fb':>4}{'step':>8}{'sim s':>7}"
    )
    if (report["workers"] or 1) > 1 or report["scheduler"]:
        where = report["scheduler"] or f"{report['workers']} local processes"
        lines.append(f"(cases ran in parallel on {where}: latencies include their contention)")
    for system in report["systems"]:
        rows = [r for r in report["summary"] if r["system"] == system]
        if not rows:
            continue
        lines.append("")
        lines.append(f"{system} (sim: paper scene, {prof['sim_t'][system]:g} s)")
        lines.append(head)
        for r in rows:
            viol = r["max_violation_solver"] if r["max_violation_solver"] is not None else r["max_violation"]
            lines.append(
                f"{r['backend']:<19}{_fmt(r['solved'], 'd'):>6}{_fmt(r['solve']['median_us']):>8}"
                f"{_fmt(r['solve']['p99_us']):>8}{_fmt(r['raw']['median_us']):>8}{_fmt(r['ratio'], '.2f'):>7}"
                f"{_fmt(viol, '.1e'):>9}{_fmt(r['max_deviation'], '.1e'):>9}{_fmt(r['failures'], 'd'):>5}"
                f"{_fmt(r['fallbacks'], 'd'):>4}{_fmt(r['step']['median_us']):>8}"
                f"{_fmt(r['sim_wall_time'], '.2f'):>7}"
            )
    lines.append("")
    lines.append(
        "QPs: stream QPs that reach the solver; solve/p99: the filter call; "
        "raw: the bare native solver on the identical QPs;"
    )
    lines.append(
        "viol: max CLF-row violation of the solver's answer (unit-scaled QP); dev: max |u - u_exact| / "
        "max(1, |u_exact|);"
    )
    lines.append(
        "fail: solver failures; fb: filter fallbacks; step: ctrl.step at the samples whose QP reaches the "
        "solver; sim s: wall time of the simulation."
    )
    if report["targets"]:
        lines.append("")
        lines.append("targets")
        width = max(len(t["target"]) for t in report["targets"]) + 1
        for t in report["targets"]:
            v = t["value"]
            shown = "-" if v is None else (f"{v:,.0f}" if abs(v) >= 1e4 else f"{v:.2f}")
            mark = {True: "met", False: "MISSED", None: "n/a"}[t["met"]]
            lines.append(f"  {t['target']:<{width}}{shown:>10}  ({t['bound']})  {mark}")
        hot = report["extra"].get("hot_path", {}).get("median_us", {})
        if hot:
            names = (
                ("raw_osqp", "raw OSQP"),
                ("step_osqp", "step osqp"),
                ("step_closed_form", "step closed-form"),
                ("solve_closed_form", "solve closed-form"),
            )
            parts = [f"{label} {hot[key]:.1f}" for key, label in names if key in hot]
            lines.append("  hot path, paper DI, interleaved blocks (median us): " + ", ".join(parts))
        sampled = report["extra"].get("sampled_hot_path", {})
        if sampled.get("median_us"):
            med = sampled["median_us"]
            names = (
                ("raw_osqp", "raw OSQP"),
                ("step_osqp", "step osqp"),
                ("step_closed_form", "step closed-form"),
                ("step_explicit", "step explicit"),
            )
            parts = [f"{label} {med[key]:.1f}" for key, label in names if key in med]
            lines.append(
                f"  sampled step, dt={sampled['dt']:g} |u_i|<={sampled['bound']:g}, {sampled['states']} "
                "sampling instants, interleaved blocks (median us): " + ", ".join(parts)
            )
        sb = report["extra"].get("sampled_batch", {})
        if sb.get("rows"):
            parts = [
                f"N={r['N']}: {r['mininav_s'] * 1e3:.0f} ms / {r['floor_s'] * 1e3:.1f} ms = {r['ratio']:.1f}x"
                for r in sb["rows"]
            ]
            lines.append(
                f"  simulate_batch dt={sb['dt']:g} vs its numpy floor, {sb['t_final']:g} s "
                "(median wall, ours / floor): " + ", ".join(parts)
            )
        lc = report["extra"].get("level_cost", {})
        for name, rows in lc.items():
            parts = [
                f"{r['circles']}c/{r['points_per_circle']}p: {r['exact_us']:.1f}|{r['sampled_us']:.0f}"
                for r in rows
                if r["points_per_circle"] in (45, 720)
            ]
            lines.append(f"  cost of d, {name} (exact|sampled us): " + ", ".join(parts))
    if report["errors"]:
        lines.append("")
        for e in report["errors"]:
            lines.append(f"error in {e['case']}: {e['error']}")
    lines.append("")
    lines.append(
        f"total wall time {report['wall_time']:.1f} s on {report['machine']['cpu_count']} CPUs, "
        f"python {report['machine']['python']}"
    )
    return "\n".join(lines)


def plot_latencies(report: dict, path: str) -> None:
    """Latency distributions per backend (filter call and raw native call), one panel per system."""
    import matplotlib
    from matplotlib.figure import Figure  # no pyplot: the caller's backend and figures are left alone

    samples = report["_samples"]
    systems = report["systems"]
    fig = Figure(figsize=(6.5 * len(systems), 4.5))
    axes = fig.subplots(1, len(systems), squeeze=False)
    for ax, system in zip(axes[0], systems, strict=True):
        data, labels = [], []
        for b in report["backends"]:
            if b == "explicit":
                continue
            rows = [s for sy, bb, s in samples if sy == system and bb == b]
            for key, tag in (("solve", ""), ("raw", " raw")):
                vals = [x * 1e6 for s in rows for x in s.get(key, [])]
                if vals:
                    data.append(vals)
                    labels.append(b + tag)
        if data:
            horizontal = (
                {"orientation": "horizontal"}
                if tuple(int(v) for v in matplotlib.__version__.split(".")[:2]) >= (3, 10)
                else {"vert": False}
            )
            ax.boxplot(data, whis=(1, 99), showfliers=False, **horizontal)
            ax.set_yticks(range(1, len(labels) + 1), labels)
            ax.set_xscale("log")
        ax.set_xlabel("latency per QP [us] (whiskers: p1-p99)")
        ax.set_title(system)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
