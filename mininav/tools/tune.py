"""Tuning the certificate's weights and the governor gain for the soonest safe arrival (:func:`tune`).

The figure of merit is the *simulated* time to the goal
(:meth:`~mininav.Trajectory.time_to_goal`: the time after which ``|z - s*| < goal_tol`` holds for the
rest of the run) on the user's own scene, in the sampled loop with a zero-order hold
(:func:`mininav.simulate` with ``dt``, the controller designed for that period).  A candidate is
feasible when

* its certificate passes the eq. (8) check (:func:`mininav.check_certificate`, forced on shipped pairs);
* the run keeps ``|u_i|`` inside the bounds at every sample;
* the tube holds: ``V <= d`` at every sample instant after it first holds (the promise of the
  sampled design; :meth:`~mininav.Trajectory.tube_violation` on the instants);
* the clearance stays positive, between the samples too (:attr:`~mininav.Trajectory.min_clearance`);
* it arrives within the horizon.

The search is deterministic: a fixed grid, then passes of a fixed refinement around each mode's best
so far (each parameter in turn moved either side by the square root of the previous pass's step, half
the grid's step on a log scale in the first pass).  The grid runs first with a cutoff of a
third of the horizon (a candidate that arrives by then beats every candidate cut there); a mode where
none arrives runs again over the whole horizon.  A candidate's run is simulated in pieces
and stops early once its arrival is certain (``tau = T`` and ``V`` below half the level whose sublevel
set lies inside the goal's ball, a set the certificate keeps), or once it collides, leaves the box or
the tube, or (in the refinement) is outside the goal's ball at the best time so far.  Every cut compares
with numbers fixed before its stage starts, never with results that arrive in a varying order, so any
executor gives the same choice.  The chosen candidate of each mode is then run once more over the whole
horizon, and that run's numbers are reported.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import itertools
import math
import os
import pickle
import warnings
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from .._progress import check_progress, progress_bar
from .._validation import as_vector, positive
from ..errors import CertificateWarning, InvalidArgumentError
from ..geometry import Obstacles, Path
from ..model.certificates import ExtendedUnicycleCertificate, QuadraticCertificate, UnicycleCertificate
from ..model.certificates.check import check_certificate
from ..model.systems import ExtendedUnicycle, LinearSystem, Unicycle
from .sweep import run_cases

__all__ = ["tune", "TuneResult", "TunedPair", "Candidate", "certificate_for", "default_grid", "MODES"]

#: The modes :func:`tune` can tune: the explicit law, and a nominal filtered by the QP.
MODES = ("explicit", "filtered")
#: Parameters of the loop, not of the certificate: the governor gain, and the filter's decay fraction.
_LOOP = ("c", "sigma")
#: Length of one piece of a candidate's run [s]: the early cuts are tested between pieces.
_PIECE = 2.5
#: Slack on the box test: the held input may touch a bound up to rounding.
_BOX_TOL = 1e-9
#: A tube violation up to this (relative to max(1, d)) counts as held (the solvers' tolerance).
_TUBE_TOL = 1e-6


# ---------------------------------------------------------------------------
# The tuned parameters of each kind of system
# ---------------------------------------------------------------------------
def default_grid(system) -> dict:
    """The default grid of :func:`tune` for ``system``: parameter name -> values.

    The certificate's weights:

    * :class:`~mininav.LinearSystem` (the double integrator): ``r`` (``R = r I``) and ``q_v``, the
      weight of the states the output does not see (``Q = C'C + q_v (I - C^+ C)``; for the double
      integrator ``Q = diag(1, 1, q_v, q_v)``);
    * :class:`~mininav.ExtendedUnicycle`: ``gain`` of the kinematic law (13), ``k``, the damping of
      the velocity error, and ``mu``, its weight in ``W`` (:class:`~mininav.ExtendedUnicycleCertificate`);
    * :class:`~mininav.Unicycle`: ``gain``.

    and for every system ``c``, the governor gain (eq. 19), and ``sigma``, the filter's decay fraction
    (filtered mode only).  Scaling ``Q`` and ``R`` together scales ``V`` and ``d`` alike, which ``c``
    already covers, so the position weight stays 1.
    """
    if isinstance(system, LinearSystem):
        return {"r": (3e-3, 1e-2, 3e-2), "q_v": (1e-3,), "c": (300.0, 3000.0), "sigma": (0.9,)}
    if isinstance(system, ExtendedUnicycle):
        return {
            "gain": (5.0, 10.0, 20.0), "k": (1.0, 3.0, 10.0), "mu": (0.03, 1.0), "c": (100.0, 1000.0),
            "sigma": (0.9,),
        }  # fmt: skip
    if isinstance(system, Unicycle):
        return {"gain": (5.0, 10.0, 20.0), "c": (100.0, 1000.0), "sigma": (0.9,)}
    raise InvalidArgumentError(
        f"system: tune knows the weights of LinearSystem, Unicycle and ExtendedUnicycle certificates, "
        f"got {type(system).__name__}"
    )


def certificate_for(system, weights: dict):
    """The certificate of ``system`` with the weights of :func:`default_grid` (other keys are ignored)."""
    if isinstance(system, LinearSystem):
        C = system.C
        null = np.eye(system.n) - np.linalg.pinv(C) @ C
        Q = C.T @ C + float(weights["q_v"]) * null
        return QuadraticCertificate.lqr(system, Q=0.5 * (Q + Q.T), R=float(weights["r"]))
    if isinstance(system, ExtendedUnicycle):
        return ExtendedUnicycleCertificate(
            gain=float(weights["gain"]), k=float(weights["k"]), mu=float(weights.get("mu", 1.0))
        )
    if isinstance(system, Unicycle):
        return UnicycleCertificate(gain=float(weights["gain"]))
    default_grid(system)  # raises, naming the system
    raise AssertionError  # pragma: no cover


# ---------------------------------------------------------------------------
# One candidate
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Candidate:
    """One point of the search: a mode and its parameters.

    Attributes
    ----------
    mode : {"explicit", "filtered"}
    params : tuple of (str, float)
        The certificate's weights, ``c`` and (filtered mode) ``sigma``: the names of :func:`default_grid`.
    stage : int
        0: the grid; k > 0: the k-th pass of the refinement.
    cutoff : float
        A run outside the goal's ball at this time [s] or later stops, not arrived: the horizon on
        the grid (or a third of it, see the module docstring), the best time so far in the refinement.
    t_final : float
        The horizon [s].
    """

    mode: str
    params: tuple
    stage: int
    cutoff: float
    t_final: float

    @property
    def label(self) -> str:
        return f"{self.mode}: " + ", ".join(f"{k}={v:g}" for k, v in self.params)


@dataclass(frozen=True)
class _Scene:
    """What every candidate's run shares."""

    system: object
    path: Path
    obstacles: Obstacles
    x0: np.ndarray
    bounds: tuple | None
    dt: float
    goal_tol: float
    nominal: object
    solver: str


def _weights(params) -> dict:
    return {k: v for k, v in dict(params).items() if k not in _LOOP}


def _controller(scene: _Scene, mode: str, params, certificate=None, **overrides):
    """The controller of a candidate, as the search runs it."""
    from ..core.controller import PathFollowingController
    from ..scenarios import naive_nominal

    params = dict(params)
    cert = certificate_for(scene.system, params) if certificate is None else certificate
    opts: dict = dict(certificate=cert, c=params["c"], bounds=scene.bounds, dt=scene.dt)
    if mode == "explicit":
        opts.update(solver=None)
    else:
        nominal = scene.nominal
        if nominal is None:
            nominal = naive_nominal(scene.system, scene.path.endpoint)
        opts.update(solver=scene.solver, nominal=nominal, sigma=params.get("sigma"))
    opts.update(overrides)
    return PathFollowingController(scene.system, scene.path, scene.obstacles, **opts)


def _tube_gap(t, V, d, dt: float, entered: bool) -> float | None:
    """``max (V - d) / max(1, d)`` at the sample instants from the first one inside the tube on (all
    of them when ``entered``); None when none is inside.  The sampled design keeps ``V <= d`` at the
    instants; the rows between them see a reference that moves with ``tau`` inside the hold."""
    k = t / dt
    at = np.abs(k - np.round(k)) <= 1e-6 * np.maximum(1.0, k)
    V, d = V[at], d[at]
    inside = np.flatnonzero(V <= d)
    if not entered and not len(inside):
        return None
    first = 0 if entered else int(inside[0])
    return float(np.max((V - d)[first:] / np.maximum(1.0, np.abs(d[first:]))))


def _shifted(nominal, t0: float):
    """``nominal`` on the clock of the whole run, for a piece that starts at ``t0``."""
    return lambda t, x: nominal(t + t0, x)


def run_candidate(case: Candidate, scene: _Scene) -> dict:
    """Simulate one candidate in pieces of 2.5 s, with the early cuts of the module docstring.

    Returns
    -------
    dict
        ``status`` (``"arrived"`` or why not), ``time_to_goal`` [s] (nan unless arrived),
        ``min_clearance``, ``max_abs_u`` (the largest ``|u_i|`` at any sample), ``tube_violation``
        (max ``(V - d) / max(1, d)`` after the first entry), ``fallbacks`` and ``simulated`` [s].
    """
    from ..sim.continuous import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CertificateWarning)  # a crawling cap: the candidate's status tells
        ctrl = _controller(scene, case.mode, case.params)
    T = scene.path.length
    goal_level = 0.5 * float(ctrl.certificate.radial_level(scene.goal_tol))
    nominal = ctrl.nominal
    box = scene.bounds
    x, tau, t0 = np.asarray(scene.x0, dtype=float), 0.0, 0.0
    hold_piece = scene.dt * max(1, round(_PIECE / scene.dt))  # whole holds: the pieces keep the ZOH grid
    ts, errs = [], []
    entered, tube, clearance, umax, fallbacks = False, -math.inf, math.inf, 0.0, 0
    status = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # x0 outside the tube is legitimate (Fig. 3); the cuts judge
        while status is None:
            piece = min(hold_piece, case.t_final - t0)
            if nominal is not None:
                ctrl.nominal = _shifted(nominal, t0)
            tr = simulate(ctrl, x, piece, dt=scene.dt, tau0=tau)
            last = t0 + piece >= case.t_final - 1e-12
            keep = slice(None) if last else slice(0, -1)  # the next piece repeats the last row
            ts.append(tr.t[keep] + t0)
            errs.append(tr.error[keep])
            clearance = min(clearance, tr.min_clearance)
            umax = max(umax, float(np.max(np.abs(tr.u))))
            fallbacks += tr.fallback_count
            gap = _tube_gap(tr.t, tr.V, tr.d, scene.dt, entered)
            if gap is not None:
                tube, entered = max(tube, gap), True
            t0 += piece
            x, tau = tr.x[-1].copy(), float(tr.tau[-1])
            own = ("tube", "clearance")  # judged here, with the tube's entry over the whole run
            if not tr.success and not (tr.broken and all(b.promise in own for b in tr.broken)):
                status = f"run failed: {tr.message}"
            elif clearance <= 0.0:
                status = f"collides (clearance {clearance:.3g})"
            elif box is not None and (np.any(tr.u < box[0] - _BOX_TOL) or np.any(tr.u > box[1] + _BOX_TOL)):
                status = f"leaves the box (max |u| {umax:.3g})"
            elif tube > _TUBE_TOL:
                status = f"leaves the tube (V - d = {tube:.3g} max(1, d))"
            elif tau >= T * (1 - 1e-12) and tr.V[-1] < goal_level and tr.error[-1] < scene.goal_tol:
                status = "arrived"
            elif last:
                status = "not arrived within t_final"
            elif t0 >= case.cutoff and tr.error[-1] >= scene.goal_tol:
                status = (
                    f"slower than the best ({case.cutoff:.4g} s)"
                    if case.stage
                    else f"not arrived by {case.cutoff:.4g} s"
                )
    ttg = math.nan
    if status == "arrived" or (status == "not arrived within t_final" and errs[-1][-1] < scene.goal_tol):
        t, err = np.concatenate(ts), np.concatenate(errs)
        out = np.flatnonzero(err >= scene.goal_tol)
        ttg = float(t[out[-1] + 1]) if len(out) else float(t[0])
        status = "arrived"  # in the ball at the horizon: it counts, as time_to_goal counts it
    return dict(
        status=status,
        time_to_goal=ttg,
        min_clearance=float(clearance),
        max_abs_u=float(umax),
        tube_violation=float(tube) if entered else math.inf,
        fallbacks=int(fallbacks),
        simulated=float(t0),
    )


# ---------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class TunedPair:
    """The best feasible candidate of one mode, with the numbers of its run over the whole horizon.

    Attributes
    ----------
    mode : {"explicit", "filtered"}
    certificate : Certificate
        The continuous pair with the tuned weights (a controller built with ``dt=`` designs its
        sampled pair from these weights).  The filtered mode's pair carries its ``sigma`` as
        :attr:`~mininav.Certificate.decay_fraction`, so a controller built from ``certificate`` and
        ``c`` alone (with the bounds, the period and the nominal) runs the tuned loop.
    c : float
        Governor gain.
    sigma : float or None
        The filter's decay fraction (None for the explicit law).
    weights : dict
        The certificate's weights.
    time_to_goal, min_clearance, max_abs_u, tube_violation : float
        Of the verification run (``max_abs_u``: the largest ``|u_i|`` at any sample).
    trajectory : Trajectory
        The verification run.
    """

    mode: str
    certificate: object
    c: float
    sigma: float | None
    weights: dict
    time_to_goal: float
    min_clearance: float
    max_abs_u: float
    tube_violation: float
    trajectory: object = field(repr=False)


@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` chose and measured.

    Attributes
    ----------
    certificate, c, mode, weights, time_to_goal, min_clearance, max_abs_u
        Those of the fastest tuned mode, ``modes[mode]`` (:class:`TunedPair`).
    modes : dict
        ``mode -> TunedPair``, for each tuned mode that had a feasible candidate.
    candidates : list of dict
        Every candidate, in a fixed order: ``mode``, ``params`` (weights, ``c``, ``sigma``), ``stage``,
        ``status`` (``"arrived"`` or why not: the eq. (8) check, a collision, the box, the tube, the
        horizon, slower than the best so far), ``time_to_goal``, ``min_clearance``, ``max_abs_u``,
        ``tube_violation``, ``simulated`` [s].
    settings : dict
        ``bounds``, ``dt``, ``goal_tol``, ``t_final``, ``solver``.
    """

    certificate: object
    c: float
    mode: str
    weights: dict
    time_to_goal: float
    min_clearance: float
    max_abs_u: float
    modes: dict
    candidates: list
    settings: dict
    scene: _Scene = field(repr=False)

    def controller(self, mode: str | None = None, **overrides):
        """The tuned :class:`~mininav.PathFollowingController` of ``mode`` (default the fastest).

        Built as the search ran it: the tuned certificate, ``c``, the bounds, ``dt``, and for
        ``"filtered"`` the nominal, the solver and ``sigma``.  Keyword arguments override them.
        """
        mode = self.mode if mode is None else mode
        if mode not in self.modes:
            raise InvalidArgumentError(
                f"mode must be one of the tuned modes {sorted(self.modes)}, got {mode!r}"
            )
        pair = self.modes[mode]
        params = dict(c=pair.c) if pair.sigma is None else dict(c=pair.c, sigma=pair.sigma)
        return _controller(self.scene, mode, params, certificate=pair.certificate, **overrides)

    def table(self) -> str:
        """The candidates as a plain-text table, one line each."""
        lines = [f"{'mode':9} {'parameters':48} {'status':34} {'time':>7} {'clear':>6} {'max|u|':>6}"]
        for row in self.candidates:
            par = ", ".join(f"{k}={v:g}" for k, v in row["params"].items())
            lines.append(
                f"{row['mode']:9} {par:48} {row['status'][:34]:34} "
                f"{row['time_to_goal']:7.3f} {row['min_clearance']:6.3f} {row['max_abs_u']:6.2f}"
            )
        return "\n".join(lines)


# ---------------------------------------------------------------------------
# The search
# ---------------------------------------------------------------------------
def _check_grid(system, grid) -> dict:
    base = default_grid(system)
    if grid is None:
        return base
    if not isinstance(grid, dict):
        raise InvalidArgumentError(f"grid must be a dict of parameter -> values, got {type(grid).__name__}")
    unknown = sorted(set(grid) - set(base))
    if unknown:
        raise InvalidArgumentError(
            f"grid has unknown parameters {unknown} for {type(system).__name__}; it tunes {sorted(base)}"
        )
    out = dict(base)
    for name, values in grid.items():
        try:
            vals = np.atleast_1d(np.asarray(values, dtype=float))
        except (TypeError, ValueError):
            vals = np.array([np.nan])
        hi = 1.0 if name == "sigma" else math.inf
        if (
            vals.ndim != 1
            or not len(vals)
            or not np.all(np.isfinite(vals))
            or np.any(vals <= 0)
            or np.any(vals > hi)
        ):
            accepted = "numbers in (0, 1]" if name == "sigma" else "finite numbers > 0"
            raise InvalidArgumentError(
                f"grid[{name!r}] must be a non-empty sequence of {accepted}, got {values!r}"
            )
        out[name] = tuple(sorted(set(vals.tolist())))
    return out


def _step(values: tuple, best: float) -> float:
    """The grid's geometric step at ``best`` (the larger of its two sides; a lone value: 2.25)."""
    vals = sorted(values)
    if len(vals) == 1:
        return 2.25
    i = vals.index(best)
    sides = [vals[k + 1] / vals[k] for k in (i - 1, i) if 0 <= k < len(vals) - 1]
    return max(sides)


def _moved(value: float, ratio: float, name: str) -> list[float]:
    """``value / ratio`` and ``value * ratio`` (4 digits; ``sigma`` at most 1)."""
    out = []
    for v in (value / ratio, value * ratio):
        v = float(f"{min(v, 1.0) if name == 'sigma' else v:.4g}")
        if v != value and v not in out:
            out.append(v)
    return out


def _points(mode: str, space: dict) -> list[tuple]:
    names = [k for k in space if k != "sigma" or mode == "filtered"]
    return [tuple(zip(names, combo, strict=True)) for combo in itertools.product(*(space[k] for k in names))]


def _executor(executor, client, workers):
    """``(executor or None for this process, cleanup)``: one pool for every stage."""
    if executor is not None and client is not None:
        raise InvalidArgumentError("give at most one of executor and client, got both")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InvalidArgumentError(f"workers must be a positive integer or None, got {workers!r}")
    if client is not None:
        if not hasattr(client, "get_executor"):
            raise InvalidArgumentError(
                f"client must be a dask.distributed.Client, got {type(client).__name__}"
            )
        return client.get_executor(), lambda: None
    if executor is not None:
        if hasattr(executor, "get_executor") and not isinstance(executor, cf.Executor):
            return executor.get_executor(), lambda: None  # a Dask client given as the executor
        if not isinstance(executor, cf.Executor):
            raise InvalidArgumentError(
                "executor must be a concurrent.futures.Executor or a dask.distributed.Client, "
                f"got {type(executor).__name__}"
            )
        return executor, lambda: None
    if workers == 1:
        return None, lambda: None
    pool = cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1)
    return pool, lambda: pool.shutdown(wait=True)


def tune(
    system,
    path: Path,
    obstacles: Obstacles,
    *,
    x0,
    bounds=None,
    modes=MODES,
    nominal=None,
    solver: str = "osqp",
    dt: float = 0.005,
    goal_tol: float = 0.05,
    t_final: float | None = None,
    grid: dict | None = None,
    refine: int = 2,
    executor=None,
    client=None,
    workers: int | None = None,
    progress: bool | None = None,
) -> TuneResult:
    """Choose the certificate's weights and the governor gain ``c`` that arrive soonest, safely.

    The simulated time to the goal is minimized over a fixed grid and its fixed refinement (see the
    module docstring), subject to the bounds at every sample, the guarantee (eq. (8) checked, the tube
    held) and a positive clearance.  Runs are sampled with a zero-order hold of period ``dt``, by the
    controller designed for that period.

    Parameters
    ----------
    system : LinearSystem, Unicycle or ExtendedUnicycle
        Which weights are tuned: :func:`default_grid`.
    path : Path
    obstacles : Obstacles
    x0 : array (n,)
        Initial state.
    bounds : (lb, ub), optional
        Actuator limits, honoured by both modes (the safe level is capped to the box).
    modes : sequence of {"explicit", "filtered"}
        ``"explicit"``: the explicit law (``solver=None``); ``"filtered"``: ``nominal`` filtered by the
        QP.  The best of each is reported.
    nominal : callable, optional
        ``nu(t, x)`` of the filtered mode; default the system's naive nominal
        (:func:`mininav.scenarios.naive_nominal`: :func:`~mininav.scenarios.pd_to_goal` for the double
        integrator).  With a process pool or Dask it must be picklable (a module-level function).
    solver : str
        The QP backend of the filtered mode.
    dt : float
        Sampling period [s] of the zero-order hold (default 5 ms).
    goal_tol : float
        Radius [m] of the goal's ball in the time to the goal.
    t_final : float, optional
        Horizon of each run [s]; default 30 s for a linear system, 90 s for the unicycles.
    grid : dict, optional
        Parameter -> values, replacing those of :func:`default_grid` that it names.
    refine : int
        Passes of the refinement around each mode's best (0: the grid alone).
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Where the runs go (:func:`mininav.tools.sweep.run_cases`); it is not shut down.
    client : dask.distributed.Client, optional
        Run on this Dask cluster.
    workers : int, optional
        Size of the default process pool (default the CPU count); 1 runs in this process.
    progress : bool or None
        A progress bar on stderr, one step per candidate run (its total grows as each stage of the
        search starts) and per verification run: True draws it, False does not, None (default)
        draws it when stderr is a terminal.

    Returns
    -------
    TuneResult
        ``.certificate``, ``.c`` and the measured numbers of the fastest mode, ``.modes`` for each
        mode, ``.candidates`` (the table), and ``.controller()``, the tuned controller.

    Raises
    ------
    InvalidArgumentError
        A bad argument (the message names it).
    InfeasibleError
        No candidate of any mode arrived safely (the message gives each mode's most common reason).
    """
    from ..errors import InfeasibleError

    space, x0, bounds, modes, refine = _checked_scene(
        system, path, obstacles, x0, bounds, modes, nominal, grid, refine
    )
    draw = check_progress(progress)
    dt, goal_tol, t_final = _checked_run(system, path, modes, nominal, solver, dt, goal_tol, t_final)
    scene = _Scene(system, path, obstacles, x0, bounds, dt, goal_tol, nominal, solver)
    # One build up front: a path through an obstacle or a bad box raises here, naming it.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CertificateWarning)  # a crawling cap: the table will tell
        _controller(scene, modes[0], _points(modes[0], space)[0])
    ex, cleanup = _executor(executor, client, workers)
    _check_pickles(scene, ex, cleanup)
    grid0 = [(m, p) for m in modes for p in _points(m, space)]
    search = _Search(scene, modes, space, t_final, ex, progress_bar(len(grid0), "tune", draw, unit="run"))
    try:
        search.grid(grid0)
        search.refinement(refine)
        tuned = search.verified()
    finally:
        search.bar.close()
        cleanup()
    rows = search.rows
    if not tuned:
        reasons = "; ".join(f"{m}: {_common_reason(rows, m)}" for m in modes)
        raise InfeasibleError(
            f"bounds: no candidate arrived safely within t_final = {t_final:g} s ({reasons}); widen the "
            "bounds or the grid, or give a longer t_final"
        )
    winner = min(tuned.values(), key=lambda p: (p.time_to_goal, MODES.index(p.mode)))
    return TuneResult(
        certificate=winner.certificate,
        c=winner.c,
        mode=winner.mode,
        weights=dict(winner.weights),
        time_to_goal=winner.time_to_goal,
        min_clearance=winner.min_clearance,
        max_abs_u=winner.max_abs_u,
        modes=tuned,
        candidates=rows,
        settings=dict(bounds=bounds, dt=dt, goal_tol=goal_tol, t_final=t_final, solver=solver),
        scene=scene,
    )


def _checked_scene(system, path, obstacles, x0, bounds, modes, nominal, grid, refine):
    """The scene's arguments of :func:`tune`, checked: ``(space, x0, bounds, modes, refine)``.

    ``space`` is the grid (:func:`_check_grid`), ``x0`` a copy as a vector (n,), ``bounds`` a tuple of
    copies of ``(lb, ub)`` or None, ``modes`` a tuple and ``refine`` an int.

    Raises
    ------
    InvalidArgumentError
        The first bad argument, named, in the order of the signature.
    """
    from ..filter.qp import parse_bounds

    if not isinstance(path, Path):
        raise InvalidArgumentError(f"path must be a mininav.Path, got {type(path).__name__}")
    if not isinstance(obstacles, Obstacles):
        raise InvalidArgumentError(
            f"obstacles must be a mininav obstacle set, got {type(obstacles).__name__}"
        )
    space = _check_grid(system, grid)
    x0 = as_vector("x0", x0, system.n).copy()
    if bounds is not None:
        bounds = tuple(np.asarray(b, dtype=float).copy() for b in parse_bounds(bounds, system.m))
    modes = (modes,) if isinstance(modes, str) else tuple(modes)
    if not modes or any(m not in MODES for m in modes) or len(set(modes)) != len(modes):
        raise InvalidArgumentError(
            f"modes must be a non-empty sequence of distinct names in {MODES}, got {modes!r}"
        )
    if nominal is not None and not callable(nominal):
        raise InvalidArgumentError(
            f"nominal must be a callable nu(t, x) or None, got {type(nominal).__name__}"
        )
    if isinstance(refine, bool) or not isinstance(refine, (int, np.integer)) or refine < 0:
        raise InvalidArgumentError(f"refine must be a non-negative integer (passes), got {refine!r}")
    return space, x0, bounds, modes, int(refine)


def _checked_run(system, path, modes, nominal, solver, dt, goal_tol, t_final) -> tuple[float, float, float]:
    """The run's arguments of :func:`tune`, checked: ``(dt, goal_tol, t_final)``.

    ``t_final`` None becomes the default horizon (30 s for a linear system, 90 s for the unicycles).
    The filtered mode needs an installed ``solver``, and a nominal (given, or one shipped for the system).

    Raises
    ------
    InvalidArgumentError
        A bad number, solver or system without a shipped nominal, named.
    """
    from ..scenarios import naive_nominal
    from ..solvers import available_solvers

    dt = positive("dt", dt)
    goal_tol = positive("goal_tol", goal_tol)
    if t_final is None:
        t_final = 30.0 if isinstance(system, LinearSystem) else 90.0
    t_final = positive("t_final", t_final)
    if "filtered" in modes:
        if solver not in available_solvers():
            raise InvalidArgumentError(
                f"solver must be an installed QP backend ({', '.join(available_solvers())}), got {solver!r}"
            )
        if nominal is None:
            naive_nominal(system, path.endpoint)  # raises, naming the system, when none is shipped
    return dt, goal_tol, t_final


def _check_pickles(scene: _Scene, ex, cleanup) -> None:
    """Refuse a scene that cannot reach ``ex``'s workers (a process pool or Dask), after ``cleanup()``.

    Raises
    ------
    InvalidArgumentError
        The scene does not pickle (names the nominal, the usual cause, and the ways out).
    """
    if ex is None or isinstance(ex, cf.ThreadPoolExecutor):
        return
    try:  # a process pool or Dask ships the scene to its workers
        pickle.dumps(scene)
    except Exception as exc:
        cleanup()
        raise InvalidArgumentError(
            f"nominal: the scene (system, path, obstacles, nominal) must pickle to run on processes "
            f"or Dask, and it does not ({type(exc).__name__}: {exc}); give a module-level nominal, "
            "or run in this process (workers=1) or on threads (executor=ThreadPoolExecutor())"
        ) from None


class _Search:
    """The search of :func:`tune`: its stages append to ``rows``, the table of every candidate.

    ``scene``, ``modes``, ``space`` (the grid), ``t_final``, ``ex`` (the executor, None for this
    process) and ``bar`` (the progress bar, whose total grows as each stage starts) are those of the
    call; ``checked`` caches the eq. (8) verdict of each certificate's weights.
    """

    def __init__(self, scene: _Scene, modes: tuple, space: dict, t_final: float, ex, bar) -> None:
        self.scene, self.modes, self.space, self.t_final, self.ex, self.bar = (
            scene,
            modes,
            space,
            t_final,
            ex,
            bar,
        )
        self.rows: list[dict] = []
        self.checked: dict[tuple, str | None] = {}

    def certified(self, params: tuple) -> str | None:
        """None when the certificate of ``params`` passes the eq. (8) check, else why not."""
        key = tuple(sorted(_weights(params).items()))
        if key not in self.checked:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CertificateWarning)
                ctrl = _controller(self.scene, "explicit", params)
            report = check_certificate(ctrl.certificate, self.scene.system, self.scene.path, force=True)
            self.checked[key] = (
                None if report.ok else "eq. (8) check failed: " + "; ".join(report.numeric[:1])
            )
        return self.checked[key]

    def stage(
        self, points: list[tuple[str, tuple]], number: int, cutoff: dict, counted: bool = False
    ) -> None:
        """Run the certified ``points`` as stage ``number`` with each mode's ``cutoff``; add their rows.

        A point whose certificate fails the eq. (8) check gets its row without a run.  ``counted``:
        the bar's total already counts the points (the first stage).
        """
        bar = self.bar
        if not counted:  # the later stages' sizes are known as they start: the total grows
            bar.total += len(points)
            bar.refresh()
        todo = []
        for mode, params in points:
            why = self.certified(params)
            if why is not None:
                self.rows.append(_row(mode, params, number, dict(status=why)))
                bar.update()
            else:
                todo.append(Candidate(mode, params, number, cutoff[mode], self.t_final))
        results = run_cases(
            todo,
            task=functools.partial(run_candidate, scene=self.scene),
            executor=self.ex,
            workers=1 if self.ex is None else None,
            bar=bar,
        )
        for case, res in zip(todo, results, strict=True):
            if res.get("error"):
                res = dict(status=f"raised {res['error']}")
            self.rows.append(_row(case.mode, case.params, number, res))

    def grid(self, grid0: list[tuple[str, tuple]]) -> None:
        """The grid, first with a short cutoff: a candidate that arrives by then beats every one cut
        there; a mode where none arrives is run again over the whole horizon."""
        modes, t_final = self.modes, self.t_final
        short = t_final / 3.0
        self.stage(grid0, 0, {m: short for m in modes}, counted=True)
        late = [m for m in modes if _best(self.rows, m) is None]
        if late:
            self.rows[:] = [r for r in self.rows if r["mode"] not in late]
            self.stage([(m, p) for m, p in grid0 if m in late], 0, {m: t_final for m in modes})

    def refinement(self, refine: int) -> None:
        """``refine`` passes: each moves each parameter of each mode's best so far, in turn, by the
        square root of the previous step; its cutoff is that best's time."""
        rows = self.rows
        seen = {(r["mode"], tuple(r["params"].items())) for r in rows}
        steps = {}
        for mode in self.modes:
            best = _best(rows, mode)
            if best is not None:
                steps[mode] = {k: _step(self.space[k], v) for k, v in best["params"].items()}
        for number in range(1, refine + 1):
            refined, cutoff = [], {}
            for mode, step in steps.items():
                best = _best(rows, mode)
                assert best is not None  # steps holds the modes that have one
                cutoff[mode] = best["time_to_goal"]
                refined += _neighbours(mode, best["params"], step, seen)
            if refined:
                self.stage(refined, number, cutoff)

    def verified(self) -> dict[str, TunedPair]:
        """Each mode's fastest candidate, run once more over the whole horizon (the next one if it
        fails, its row then saying so): ``mode -> TunedPair`` for the modes where one passed."""
        rows, bar = self.rows, self.bar
        tuned: dict[str, TunedPair] = {}
        for mode in self.modes:
            ranked = sorted(
                (i for i, r in enumerate(rows) if r["mode"] == mode and r["status"] == "arrived"),
                key=lambda i: (rows[i]["time_to_goal"], rows[i]["max_abs_u"], i),
            )
            for i in ranked:
                bar.total += 1
                bar.set_postfix_str(f"{mode}: the run over the whole horizon", refresh=False)
                pair = _verify(self.scene, mode, rows[i]["params"], self.t_final)
                bar.update()
                if pair is not None:
                    tuned[mode] = pair
                    break
                rows[i]["status"] = "failed its run over the whole horizon"
        return tuned


def _neighbours(mode: str, best: dict, step: dict, seen: set) -> list[tuple[str, tuple]]:
    """The points of one refinement pass around ``best`` (a mode's best parameters) not ``seen`` yet.

    Each parameter in turn moves either side by the square root of its previous step (``step`` is
    updated in place); the new points are added to ``seen``.
    """
    out = []
    for name, value in best.items():
        step[name] = math.sqrt(step[name])
        for v in _moved(value, step[name], name):
            params = tuple((k, v if k == name else w) for k, w in best.items())
            if (mode, params) not in seen:
                seen.add((mode, params))
                out.append((mode, params))
    return out


def _row(mode: str, params: tuple, number: int, res: dict) -> dict:
    return dict(
        mode=mode,
        params=dict(params),
        stage=number,
        status=res.get("status", "?"),
        time_to_goal=res.get("time_to_goal", math.nan),
        min_clearance=res.get("min_clearance", math.nan),
        max_abs_u=res.get("max_abs_u", math.nan),
        tube_violation=res.get("tube_violation", math.nan),
        simulated=res.get("simulated", 0.0),
    )


def _best(rows: list[dict], mode: str) -> dict | None:
    ok = [
        (r["time_to_goal"], r["max_abs_u"], i)
        for i, r in enumerate(rows)
        if r["mode"] == mode and r["status"] == "arrived"
    ]
    return rows[min(ok)[2]] if ok else None


def _common_reason(rows: list[dict], mode: str) -> str:
    why = Counter(r["status"].split(" (")[0] for r in rows if r["mode"] == mode)
    return why.most_common(1)[0][0] if why else "no candidate"


def _verify(scene: _Scene, mode: str, params: dict, t_final: float) -> TunedPair | None:
    """The run over the whole horizon with the chosen parameters; None when it breaks a constraint."""
    from ..sim.continuous import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = _controller(scene, mode, params)
        traj = simulate(ctrl, scene.x0, t_final, dt=scene.dt)
    ttg = traj.time_to_goal(scene.goal_tol)
    box = scene.bounds
    in_box = box is None or bool(np.all(traj.u >= box[0] - _BOX_TOL) and np.all(traj.u <= box[1] + _BOX_TOL))
    gap = _tube_gap(traj.t, traj.V, traj.d, scene.dt, False)
    tube = math.inf if gap is None else gap
    if not (math.isfinite(ttg) and traj.min_clearance > 0.0 and in_box and tube <= _TUBE_TOL):
        return None
    sigma = float(params["sigma"]) if mode == "filtered" else None
    return TunedPair(
        mode=mode,
        # the filtered pair carries its sigma: certificate=..., c=... alone rebuild the tuned loop
        certificate=certificate_for(scene.system, params).with_decay_fraction(sigma),
        c=float(params["c"]),
        sigma=sigma,
        weights=_weights(params),
        time_to_goal=float(ttg),
        min_clearance=float(traj.min_clearance),
        max_abs_u=float(np.max(np.abs(traj.u))),
        tube_violation=tube,
        trajectory=traj,
    )
