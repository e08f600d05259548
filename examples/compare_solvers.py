"""Choose and compare the QP backends on the same stream of filter calls.

A reference run (the naive PD law filtered by the exact ``closed-form``
projection) gives a stream of states ``(t, x, tau)``.  Every installed backend
then filters the same stream: we record how far its input is from the
closed-form answer (relative), how often the QP was active, and the median
time of a ``ctrl.step`` call at the states where it was (elsewhere the
nominal is returned without a solve, at the same cost for every backend);
then it runs its own closed loop.  For the timing
tables of the project, use ``mininav bench``.

    python examples/compare_solvers.py           # every backend, 60 s runs
    python examples/compare_solvers.py --quick   # native backends, 15 s runs (CI)
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import mininav as mn


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        default=os.environ.get("MININAV_QUICK") == "1",
        help="native backends only, short runs (also MININAV_QUICK=1)",
    )
    parser.add_argument("--out", default="compare_solvers.png", help="PNG to write")
    args = parser.parse_args(argv)
    t_final = 15.0 if args.quick else 60.0

    scene = mn.scenarios.paper("double_integrator")
    nominal = scene.nominal()  # u = -4 (p - goal) - 4 v, ignores obstacles
    solvers = [s for s in mn.available_solvers() if not (args.quick and s.startswith("qpsolvers:"))]
    print("installed backends:", ", ".join(mn.available_solvers()))

    ref_ctrl = scene.controller(nominal=nominal, solver="closed-form")
    ref = mn.simulate(ref_ctrl, scene.x0, t_final)
    stream = list(zip(ref.t, ref.x, ref.tau, strict=True))
    u_ref = np.array([ref_ctrl.step(t, x, tau)[0] for t, x, tau in stream])

    rows = []
    for name in solvers:
        try:
            ctrl = scene.controller(nominal=nominal, solver=name)
        except mn.MininavError as exc:  # e.g. a backend that cannot take this QP
            print(f"{name:>22}: skipped ({exc})")
            continue
        us, times, active, fallbacks = [], [], 0, 0
        for t, x, tau in stream:
            start = time.perf_counter()
            u, _, info = ctrl.step(t, x, tau)
            elapsed = time.perf_counter() - start
            us.append(u)
            fallbacks += info.fallback
            if info.active:  # the QP changed the nominal: the backend did the work
                times.append(elapsed)
                active += 1
        us = np.array(us)
        scale = np.maximum(np.linalg.norm(u_ref, axis=1), 1e-9)
        rel = float(np.max(np.linalg.norm(us - u_ref, axis=1) / scale))
        traj = mn.simulate(ctrl, scene.x0, t_final)
        rows.append(
            dict(
                name=name,
                step_us=1e6 * float(np.median(times)) if times else float("nan"),
                rel=rel,
                active=active / len(stream),
                fallbacks=fallbacks,
                clearance=traj.min_clearance,
                error=traj.final_error,
                wall=traj.wall_time,
            )
        )

    print(
        f"\n{'backend':>22} | step [us] (row active) | max rel. diff to closed-form | row active | "
        f"fallbacks | min clearance | final error | sim wall [s]"
    )
    for r in rows:
        print(
            f"{r['name']:>22} | {r['step_us']:22.1f} | {r['rel']:28.1e} | {100 * r['active']:9.0f}% | "
            f"{r['fallbacks']:9d} | {r['clearance']:13.3f} | {r['error']:11.1e} | {r['wall']:12.2f}"
        )

    import matplotlib.pyplot as plt

    names = [r["name"] for r in rows]
    fig, (ax_t, ax_r) = plt.subplots(1, 2, figsize=(11, 0.45 * len(rows) + 2.2), layout="constrained")
    y = np.arange(len(rows))
    bars = ax_t.barh(y, [r["step_us"] for r in rows], color="tab:blue")
    ax_t.bar_label(bars, fmt="%.0f us", padding=3, fontsize=8)
    ax_t.set_yticks(y, names)
    ax_t.invert_yaxis()
    ax_t.margins(x=0.15)
    ax_t.set_xlabel("median ctrl.step() time where the CLF row is active [us]")
    n_active = int(round(rows[0]["active"] * len(stream))) if rows else 0
    ax_t.set_title(
        f"time per control step that solves the QP ({n_active} of {len(stream)} states)", fontsize=10
    )
    ax_t.grid(alpha=0.3, axis="x", which="both")
    bars = ax_r.barh(y, [max(r["rel"], 1e-16) for r in rows], color="tab:orange")
    ax_r.bar_label(
        bars,
        labels=["reference" if r["name"] == "closed-form" else f"{r['rel']:.0e}" for r in rows],
        padding=3,
        fontsize=8,
    )
    ax_r.axvline(1e-5, color="black", ls="--", lw=1, label="1e-5 (agreement target)")
    ax_r.set_yticks(y, names)
    ax_r.invert_yaxis()
    ax_r.set_xscale("log")
    ax_r.set_xlim(1e-17, 1e-2)
    ax_r.set_xlabel("max |u - u_closed-form| / |u_closed-form| (log)")
    ax_r.set_title("agreement with the exact projection", fontsize=10)
    ax_r.legend(fontsize=8, loc="lower right")
    ax_r.grid(alpha=0.3, axis="x", which="both")
    fig.savefig(args.out, dpi=130)
    print(f"\nfigure written to {args.out}")
    return 0 if all(r["clearance"] > 0 for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
