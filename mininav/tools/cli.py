"""The ``mininav`` command: ``mininav demo``, ``mininav bench`` and ``mininav navigate``."""

from __future__ import annotations

import argparse
import re
import sys
import time

__all__ = ["main"]

#: What ``mininav --help`` says (the module docstring is reST, for the API pages).
DESCRIPTION = (
    "Safe navigation with Lyapunov guarantees: run a paper scene (demo), compare the QP backends "
    "(bench), or plan and drive a map (navigate)."
)

#: Which certificate each demo scene runs (``scene.certificate``, or the system's default when it is None).
_DEMO_PAIRS = {
    "double_integrator": "the paper's pair, scene.certificate (LQR, Q = I, R = 1e-3 I), "
    "not the system's default",
    "extended_unicycle": "the system's default (the certified backstepping law, errata E5)",
    "extended_unicycle_paper": "the paper's printed law (scene.certificate; not certified, errata E5)",
}

_ROLE = re.compile(r":[a-z]+(?::[a-z]+)?:`~?([^`<]*?)\s*(?:<[^`>]*>)?`")


def _plain_text(doc: str) -> str:
    """A docstring as a terminal shows it: reST roles and literals become their text.

    ``:func:`~mininav.simulate``` becomes ``simulate``, ``:attr:`Trajectory.broken``` becomes
    ``Trajectory.broken``, and a double-backquoted literal loses its backquotes.
    """

    def role(m: re.Match) -> str:
        target = m[1]
        return target.rsplit(".", 1)[-1] if m[0].split("`", 1)[1].startswith("~") else target

    return re.sub(r"``(.+?)``", r"\1", _ROLE.sub(role, doc))


def _demo(args: argparse.Namespace) -> int:
    import numpy as np

    from .. import scenarios
    from ..sim.continuous import simulate

    sc = scenarios.paper(args.system)
    t_final = sc.t_final if args.t_final is None else args.t_final
    solver = None if args.solver in (None, "none", "explicit") else args.solver
    nominal = sc.nominal() if (solver is not None and args.nominal == "naive") else None
    ctrl = sc.controller(solver=solver, nominal=nominal, c=args.c)
    label = (
        "explicit law"
        if solver is None
        else f"{'naive nominal' if nominal else 'explicit law'} filtered by {solver}"
    )
    print(f"mininav demo: {sc.name} on the paper's scene (Fig. 1), {label}, t_final = {t_final:g} s")
    print(f"  certificate:               {_DEMO_PAIRS[args.system]}")
    import warnings

    from ..errors import FallbackWarning, MininavWarning, OutsideTubeWarning

    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", OutsideTubeWarning)
        traj = simulate(ctrl, sc.x0, t_final)
    wall = time.perf_counter() - start
    for w in caught:
        if issubclass(w.category, OutsideTubeWarning):
            print(f"  note: {w.message} (as in Fig. 3)")
        elif issubclass(w.category, FallbackWarning):
            pass  # the count and the codes are printed below
        elif issubclass(w.category, MininavWarning):
            print(f"  warning ({w.category.__name__}): {w.message}")
        else:  # not ours: shown as Python would have shown it
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    s = traj.summary()
    goal_tol = args.tol
    reached = traj.time_to_goal(goal_tol)
    converged = traj.final_error < goal_tol
    print(
        f"  converged (|z - s*| < {goal_tol:g}): {'yes' if converged else 'no'}"
        f"  (final error {traj.final_error:.3g})"
    )
    print(
        f"  time to reach the goal:    {reached:.2f} s"
        if np.isfinite(reached)
        else "  time to reach the goal:    never"
    )
    print(
        f"  min clearance:             {s['min_clearance']:.3f}  "
        f"({'no collision' if s['min_clearance'] > 0 else 'COLLISION'})"
    )
    tt = s["tau_reached_T"]
    print(
        f"  tau reached T = {traj.path_length:.3f}:     {tt:.2f} s"
        if np.isfinite(tt)
        else "  tau reached T:             never"
    )
    print(
        f"  safe tube V <= d:          {'held' if traj.tube_violation() <= 1e-9 else 'violated'} "
        f"after t = {s['first_in_tube']:.2f} s"
    )
    reasons = sorted(traj.fallback_reasons.items(), key=lambda kv: -kv[1])
    codes = f"  ({', '.join(f'{code}: {n}' for code, n in reasons)})" if reasons else ""
    print(f"  fallbacks:                 {traj.fallback_count}{codes}")
    print(f"  wall time:                 {wall:.2f} s ({s['rhs_calls']} right-hand-side calls)")
    if args.plot:
        try:
            from ..plotting import plot_trajectory
        except ImportError as exc:
            print(f"  (no figure: {exc}; pip install 'mininav[plot]')")
        else:
            plot_trajectory(traj, ctrl, path=args.plot)
            print(f"  figure written to {args.plot}")
    return 0 if (converged and s["min_clearance"] > 0) else 1


def _bench(args: argparse.Namespace) -> int:
    from .bench import run_from_args

    return run_from_args(args)


def _navigate(args: argparse.Namespace) -> int:
    from .navigate import run

    return run(args)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(prog="mininav", description=DESCRIPTION)
    parser.add_argument(
        "--version", action="version", version=f"mininav {__version__}", help="print the version and exit"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo",
        help="run a paper scene and print a summary",
        description="Run one of the paper's scenes (Fig. 1-3) and print a summary.",
    )
    demo.add_argument(
        "--system",
        default="double_integrator",
        choices=["double_integrator", "extended_unicycle", "extended_unicycle_paper"],
        help="which scene (default: double_integrator)",
    )
    demo.add_argument(
        "--solver", default="osqp", help="QP backend, or 'none' for the explicit law (default: osqp)"
    )
    demo.add_argument(
        "--nominal",
        default="naive",
        choices=["naive", "explicit"],
        help="nominal controller for the filter: the naive go-to-goal law that ignores "
        "obstacles, or the explicit law (default: naive)",
    )
    demo.add_argument("--t-final", type=float, default=None, help="horizon in seconds (default: the scene's)")
    demo.add_argument("--c", type=float, default=10.0, help="governor gain c of eq. 19 (default: 10)")
    demo.add_argument(
        "--tol", type=float, default=None, help="goal tolerance (default: 0.01, 0.05 for the unicycle)"
    )
    demo.add_argument(
        "--plot", metavar="PNG", default=None, help="write a figure like Fig. 2/3 (needs matplotlib)"
    )
    demo.set_defaults(func=_demo)
    from .bench import add_arguments  # loaded when the parser is built, not on importing this module

    bench = sub.add_parser(
        "bench",
        help="compare the QP backends on closed-loop QP streams",
        description="Compare the installed QP backends on the QP streams of real closed-loop runs.",
    )
    add_arguments(bench)
    bench.set_defaults(func=_bench)
    from .navigate import __doc__ as nav_doc
    from .navigate import add_arguments as nav_arguments

    nav = sub.add_parser(
        "navigate",
        help="load a map, plan a safe path, drive it and print a summary",
        description=_plain_text(nav_doc or ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    nav_arguments(nav)
    nav.set_defaults(func=_navigate)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``mininav`` console script."""
    args = build_parser().parse_args(argv)
    if getattr(args, "tol", "x") is None:
        args.tol = 0.05 if "unicycle" in args.system else 0.01
    return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
