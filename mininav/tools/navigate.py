"""mininav navigate: load a map, plan a path that keeps a clearance, drive it, and print a summary.

    mininav navigate                                   # a generated office floor plan (YAML + PGM)
    mininav navigate map.yaml --start 1 1 --goal 8 4   # a ROS map_server map
    mininav navigate map.yaml --start 1 1 --goal 8 4 --system extended_unicycle --plot run.png

The robot is driven in the sampled loop, as a real one is: a zero-order hold of
--dt seconds (default: 10 ms for the double integrator, 0.1 s for the extended
unicycle), the controller designed for that period, which promises V <= d at
every sampling instant and the clearance between them.
--continuous integrates the continuous-time loop instead (on a grid its
adaptive integrator can step over the kinks of the level, and the run's
checks then say so).

The run is judged by what a navigation user needs: the goal reached to the
tolerance (0.01 m for the double integrator, 0.05 m for the extended
unicycle) within 30 + 5 L or 300 + 20 L seconds for a path of length L, a
positive clearance all along, and the run's promises kept (Trajectory.broken
empty).  Those budgets are horizons, not durations: the run stops once the
goal is held (within the tolerance, with tau = T, for 1 s: simulate(...,
stop_at_goal=tol)), and the summary says when.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
import warnings

import numpy as np

__all__ = ["add_arguments", "run", "navigate", "DEFAULT_DT", "GOAL_TOL"]

_SYSTEMS = ("double_integrator", "extended_unicycle")
#: The default sampling period [s] of each system's loop.
DEFAULT_DT = {"double_integrator": 0.01, "extended_unicycle": 0.1}
#: The distance to the goal [m] that counts as arrived, per system (the run stops once it holds).
GOAL_TOL = {"double_integrator": 0.01, "extended_unicycle": 0.05}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``mininav navigate``."""
    parser.add_argument(
        "map", nargs="?", default=None, help="a ROS map YAML (default: a generated office floor plan)"
    )
    parser.add_argument(
        "--world",
        default=None,
        choices=["office", "warehouse", "scan"],
        help="a generated world instead of a map file: the office grid (the default), the polygon "
        "warehouse, or laser scans of it as a point cloud",
    )
    parser.add_argument("--start", nargs=2, type=float, metavar=("X", "Y"), help="start position [m]")
    parser.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), help="goal position [m]")
    parser.add_argument("--system", default="double_integrator", choices=_SYSTEMS, help="the robot model")
    parser.add_argument(
        "--solver",
        default="none",
        help="'none' (default): the explicit law; or a QP backend (osqp, clarabel, closed-form, ...) "
        "that filters a naive go-to-goal nominal",
    )
    parser.add_argument(
        "--clearance", type=float, default=None, help="the clearance the path keeps [m] (default: 0.25)"
    )
    parser.add_argument("--room", type=float, default=None, help="the clearance the path prefers [m]")
    parser.add_argument(
        "--robot-radius", type=float, default=0.0, help="inflate the obstacles by the robot's radius [m]"
    )
    parser.add_argument(
        "--unknown",
        default="occupied",
        choices=["occupied", "free"],
        help="what unknown cells are (default: occupied; never drive into the unknown)",
    )
    parser.add_argument(
        "--t-final",
        type=float,
        default=None,
        help="horizon [s] (default: 30 + 5 L or 300 + 20 L); the run stops earlier once the goal is held",
    )
    timing = parser.add_mutually_exclusive_group()
    timing.add_argument(
        "--dt",
        type=float,
        default=None,
        help="sampling period of the zero-order hold [s] (default: 0.01 double integrator, "
        "0.1 extended unicycle)",
    )
    timing.add_argument(
        "--continuous", action="store_true", help="integrate the continuous-time loop instead"
    )
    parser.add_argument(
        "--plot", metavar="PNG", default=None, help="write a figure of the run (needs matplotlib)"
    )


def navigate(
    obstacles,
    start,
    goal,
    *,
    system="double_integrator",
    solver=None,
    clearance=None,
    room=None,
    t_final=None,
    dt="default",
):
    """Plan and drive: ``(path, controller, trajectory, plan_seconds, drive_seconds, warnings)``.

    ``dt``: the sampling period [s] of the zero-order hold (``"default"``: :data:`DEFAULT_DT` of the
    system), or None for the continuous-time loop.  The run stops once the goal is held
    (``stop_at_goal=`` :data:`GOAL_TOL` of the system, ``trajectory.stopped_at_goal``), else at the
    horizon ``t_final`` (default ``30 + 5 L`` or ``300 + 20 L``).
    """
    from ..core.controller import PathFollowingController
    from ..errors import OutsideTubeWarning
    from ..geometry.planning import DEFAULT_CLEARANCE, plan_path
    from ..model.systems import DoubleIntegrator, ExtendedUnicycle
    from ..sim.continuous import simulate

    t0 = time.perf_counter()
    path = plan_path(obstacles, start, goal, DEFAULT_CLEARANCE if clearance is None else clearance, room=room)
    plan_s = time.perf_counter() - t0
    L = path.length
    end = path.endpoint
    if system == "double_integrator":
        sys_ = DoubleIntegrator()
        x0 = np.r_[path.start, 0.0, 0.0]
        nominal = None if solver is None else (lambda t, x: -4.0 * (x[:2] - end) - 4.0 * x[2:])
        horizon = 30.0 + 5.0 * L
    else:
        sys_ = ExtendedUnicycle()
        d0 = path.points[1] - path.points[0]
        x0 = np.r_[path.start, math.atan2(d0[1], d0[0]), 0.0, 0.0]

        def nominal(t, x):  # go to the goal in the body frame, ignoring the obstacles
            c, s = math.cos(x[2]), math.sin(x[2])
            e = end - x[:2]
            v_ref, w_ref = 0.8 * (c * e[0] + s * e[1]), 1.5 * (-s * e[0] + c * e[1])
            return np.array([2.0 * (v_ref - x[3]), 2.0 * (w_ref - x[4])])

        nominal = None if solver is None else nominal
        horizon = 300.0 + 20.0 * L
    if isinstance(dt, str) and dt == "default":
        dt = DEFAULT_DT[system]
    ctrl = PathFollowingController(sys_, path, obstacles, nominal=nominal, solver=solver, dt=dt)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        traj = simulate(  # ctrl.dt: sampled, or not
            ctrl, x0, horizon if t_final is None else t_final, stop_at_goal=GOAL_TOL[system]
        )
    notes = [str(w.message) for w in caught if not issubclass(w.category, OutsideTubeWarning)]
    return path, ctrl, traj, plan_s, time.perf_counter() - t0, notes


def run(args: argparse.Namespace) -> int:
    """``mininav navigate``: 0 when the goal is reached safely, 1 when not, 2 when no plan or map."""
    from ..errors import MininavError
    from ..geometry.grid import OccupancyGrid
    from ..geometry.worlds import office, scan_world, warehouse, write_office

    world = getattr(args, "world", None)
    if world in ("warehouse", "scan"):
        w = warehouse() if world == "warehouse" else scan_world()
        obstacles = w.obstacles.inflate(args.robot_radius) if args.robot_radius > 0 else w.obstacles
        start = w.start if args.start is None else np.array(args.start)
        goal = w.goal if args.goal is None else np.array(args.goal)
        print(f"mininav navigate: the generated {w.name}: {w.obstacles!r}")
        return _drive_and_report(args, obstacles, start, goal)
    tmp = None
    if args.map is None:
        tmp = tempfile.TemporaryDirectory(prefix="mininav-office-")
        map_path = write_office(tmp.name)
        w = office()
        start = w.start if args.start is None else np.array(args.start)
        goal = w.goal if args.goal is None else np.array(args.goal)
        print(f"mininav navigate: a generated office floor plan, written to {map_path} (+ .pgm)")
    else:
        map_path = args.map
    try:  # the map first: a missing or bad file is named once, before anything else is asked
        grid = OccupancyGrid.from_ros(map_path, unknown=args.unknown)
    except MininavError as exc:
        print(f"mininav navigate: {exc}")
        return 2
    finally:
        if tmp is not None:
            tmp.cleanup()
    if args.map is not None:
        if args.start is None or args.goal is None:
            print(f"mininav navigate: {map_path}: give --start X Y and --goal X Y for a map of your own")
            return 2
        start, goal = np.array(args.start), np.array(args.goal)
        print(f"mininav navigate: {map_path}")
    R, C = grid.shape
    x1, y1 = grid.extent()[1]
    print(
        f"  map:        {C} x {R} cells at {grid.resolution:g} m ({R * C} cells), x in "
        f"[{grid.origin[0]:g}, {x1:g}], y in [{grid.origin[1]:g}, {y1:g}]; "
        f"{int(grid.occupied.sum())} occupied, {getattr(grid, 'unknown_cells', 0)} unknown "
        f"(counted as {args.unknown})"
    )
    obstacles = grid.inflate(args.robot_radius) if args.robot_radius > 0 else grid
    return _drive_and_report(args, obstacles, start, goal)


def _drive_and_report(args: argparse.Namespace, obstacles, start, goal) -> int:
    from ..errors import InfeasibleError, MininavError
    from ..geometry.planning import DEFAULT_CLEARANCE
    from ..sim.loop import GOAL_HOLD

    solver = None if args.solver in ("none", "explicit", None) else args.solver
    try:
        path, ctrl, traj, plan_s, drive_s, notes = navigate(
            obstacles,
            start,
            goal,
            system=args.system,
            solver=solver,
            clearance=args.clearance,
            room=args.room,
            t_final=args.t_final,
            dt=None if args.continuous else ("default" if args.dt is None else args.dt),
        )
    except InfeasibleError as exc:
        print(f"  cannot plan: {exc}")
        return 2
    except MininavError as exc:
        print(f"  error: {exc}")
        return 2
    for note in notes:
        print(f"  note:       {note}")
    tol = GOAL_TOL[args.system]
    L = path.length
    budget = (30.0 + 5.0 * L) if args.system == "double_integrator" else (300.0 + 20.0 * L)
    reached = traj.time_to_goal(tol)
    clear = obstacles.path_clearance(path).clearance
    mode = "explicit law" if solver is None else f"naive nominal filtered by {solver}"
    print(
        f"  plan:       {len(path.points)} vertices, length L = {L:.2f} m, clearance {clear:.3f} m "
        f"(asked {DEFAULT_CLEARANCE if args.clearance is None else args.clearance:g}), {plan_s * 1e3:.0f} ms"
    )
    hold = "continuous time" if ctrl.dt is None else f"a {ctrl.dt * 1e3:g} ms zero-order hold"
    print(
        f"  drive:      {args.system.replace('_', ' ')}, {mode}, {hold}, "
        + (
            f"stopped at t = {traj.t[-1]:.1f} s: goal held ({tol:g} m, tau = T, for {GOAL_HOLD:g} s)"
            if traj.stopped_at_goal
            else f"{traj.t[-1]:.0f} s simulated"
        )
        + f" in {drive_s:.1f} s"
    )
    ok_time = math.isfinite(reached) and reached <= budget
    print(
        f"  goal:       {'reached' if ok_time else 'NOT reached'} to {tol:g} m at t = {reached:.1f} s "
        f"(budget {budget:.0f} s), final error {traj.final_error:.2g} m"
        if math.isfinite(reached)
        else f"  goal:       NOT reached to {tol:g} m (final error {traj.final_error:.3g} m)"
    )
    cmin = float(np.min(traj.clearance))
    print(f"  clearance:  min {cmin:.3f} m along the run ({'safe' if cmin > 0 else 'COLLISION'})")
    broken = ", ".join(f"{b.promise} at t = {b.time:.3g} s" for b in traj.broken)
    print(f"  promises:   {'kept' if not broken else 'BROKEN: ' + broken}")
    if args.plot:
        try:
            from ..plotting import plot_trajectory
        except ImportError as exc:  # pragma: no cover
            print(f"  (no figure: {exc}; pip install 'mininav[plot]')")
        else:
            plot_trajectory(traj, ctrl, path=args.plot, n_level_sets=4)
            print(f"  figure:     {args.plot}")
    return 0 if (ok_time and cmin > 0 and not traj.broken) else 1
