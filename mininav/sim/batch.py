"""N robots at once under a zero-order hold: :func:`simulate_batch`.

The loop of :func:`mininav.simulate` with ``dt=`` (:mod:`mininav.sim.sampled`)
over N states: at each sample ``t_k = k dt`` one
:meth:`~mininav.PathFollowingController.step_batch` computes every robot's
``u_k`` and ``tau_dot_k``, held over ``[t_k, t_k + h)``.  Between samples a
linear plant moves by its exact discretization (``expm``, the propagators of
the single loop) as one matrix product over the batch; a nonlinear plant is
integrated robot by robot with the single loop's integrator
(:func:`~mininav.model.discrete.held_flow`: the system's closed-form hold where it has one, else
DOP853 at the same tolerances), so the two agree.  The controller is the one designed for ``dt``
(:func:`mininav.sim.loop.designed_for`), with the same guarantee between
samples as the single loop.

The run is judged as the single loop judges its own (:mod:`mininav.sim.checks`):
the clearance at the samples *and between them*, on a grid of ``sample_dt``
(a linear plant's exact discretization at the sub-steps, a nonlinear plant's
integrator output there), the tube (once ``V <= d`` at a sample, at every
later sample) and ``tau`` never decreasing.  The robots that broke a promise
are named in the summary, and one :class:`~mininav.SimulationCheckWarning`
says how many robots broke which promise; one
:class:`~mininav.FallbackWarning` counts the steps that fell back, by reason.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np

from .._progress import check_progress, progress_bar
from .._validation import as_float_array, positive, real
from ..errors import InvalidArgumentError
from ..model.discrete import held_flow
from ..model.systems import LinearSystem
from .batch_results import BatchSummary, BatchTrajectory, batch_warnings, broken_rows, tau0_array
from .checks import PromiseRows
from .fleet import simulate_fleet
from .loop import designed_for
from .sampled import _linear_propagators

__all__ = ["BatchTrajectory", "BatchSummary", "simulate_batch"]


def simulate_batch(
    controller,
    X0,
    t_final: float,
    dt: float,
    nominal=None,
    *,
    tau0=0.0,
    record: str = "all",
    every: int = 1,
    goal_tol: float = 0.01,
    sample_dt: float | None = 0.01,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    divergence: float = 1e6,
    progress: bool | None = None,
    fleet=None,
) -> BatchTrajectory:
    """Simulate N robots under a zero-order hold of period ``dt`` [s] on ``[0, t_final]``.

    Parameters
    ----------
    controller : PathFollowingController, or a sequence of N of them
        Run designed for ``dt`` (:func:`~mininav.sim.loop.designed_for`: as given if its ``dt``
        matches, a copy for the period if it was built with ``dt=None``; another ``dt`` raises).
        A sequence gives each robot its own controller (its own scene: path, obstacles, ...,
        for domain randomization); the robots that share a controller object are simulated as
        one batch, group after group, and the result has the rows in the order of ``X0``.  Each
        group costs the per-call overhead of a batch, so groups of hundreds of robots keep the
        speed of one scene; a controller built with ``dt=None`` is designed once per group.
    X0 : array (N, n)
        Initial states, one per robot.
    t_final, dt : float
        Horizon and sampling period [s]; the last hold is shortened to end at ``t_final``.
    nominal : callable, optional
        ``nominal(t, X) -> (N, m)``: a batched policy whose actions the controller filters at every
        sample (``Nu`` of ``step_batch``; needs a QP).  None: the controller's own nominal.  With
        several controllers it is called once per group, with that group's rows.
    tau0 : float or array (N,)
        Initial path parameters.
    record : {"all", "summary"}
        ``"all"``: keep the per-sample arrays (every ``every``-th sample); ``"summary"``: keep only
        the final state and :class:`BatchSummary` (for N = 1e5).
    every : int
        Keep every ``every``-th sample (the last, at ``t_final``, always).
    goal_tol : float
        The distance to ``s*`` that counts as arrived, for ``summary.time_to_goal``.
    sample_dt : float or None
        Largest spacing [s] of the clearance check between samples, as in the single loop: each
        hold is cut into ``ceil(dt / sample_dt)`` steps (a collision can happen mid-hold).  For a
        linear plant each sub-step is one more matrix product over the batch and one distance
        query; for a nonlinear one, the integrator's output at those times.  None: the samples only.
    rtol, atol : float
        Tolerances of the between-sample integration of a nonlinear plant (those of the single loop).
    divergence : float
        A robot whose ``|x|`` or ``|u|`` exceeds it stops there (``success=False``), as in the
        single loop.
    progress : bool or None
        A progress bar on stderr, one step per sample of the time loop (of every group, with several
        controllers): True draws it, False does not, None (default) draws it when stderr is a
        terminal.  The results are the same either way.
    fleet : Fleet, optional
        Robots that avoid each other (:mod:`mininav.sim.fleet`): ``controller`` is a sequence of N
        controllers, robot ``i``'s built with ``obstacles = static | fleet.cell(i)`` and ``dt=``;
        the robots sample together, the fleet shares their positions at every sample, and each
        keeps to its buffered cell (Concepts, "Robots among robots").  Controllers of one design
        (:meth:`~mininav.PathFollowingController.same_design`: they differ only in their paths,
        cells and nominals' paths) step as one array step
        (:class:`~mininav.core.fleet_step.FleetStep`, the per-robot answers to rounding; ``vectorized``
        True when no row left it for its own controller); others step one by one (``vectorized``
        False).  A contact with another robot
        breaks ``"clearance"``.  Needs ``record="all"``, ``every=1`` and no ``nominal``.

    Returns
    -------
    BatchTrajectory

    Warns
    -----
    SimulationCheckWarning
        Once, when robots broke a promise: how many robots broke which, and the first of each.
    FallbackWarning
        Once, when controller steps fell back to the explicit law: how many, of how many robots,
        and the top reason codes.
    """
    # Every number is a real number (a string such as t_final="10" is refused, naming it).
    t_final, dt = positive("t_final", real("t_final", t_final, "s")), positive("dt", real("dt", dt, "s"))
    sample_dt = None if sample_dt is None else positive("sample_dt", real("sample_dt", sample_dt, "s"))
    goal_tol = positive("goal_tol", real("goal_tol", goal_tol))
    divergence = positive("divergence", real("divergence", divergence))
    rtol, atol = positive("rtol", real("rtol", rtol)), positive("atol", real("atol", atol))
    options = dict(
        record=record, every=every, goal_tol=goal_tol, sample_dt=sample_dt, rtol=rtol, atol=atol,
        divergence=divergence,
    )  # fmt: skip
    draw = check_progress(progress)
    if fleet is not None:
        if not isinstance(controller, (list, tuple)):
            raise InvalidArgumentError(
                "fleet= needs a sequence of controllers, one per robot (each its own cell)"
            )
        if nominal is not None or record != "all" or every != 1:
            raise InvalidArgumentError(
                "fleet= runs each robot's own nominal and records every sample: give no nominal, "
                f"record='all' and every=1 (got nominal={nominal!r}, record={record!r}, every={every!r})"
            )
        return simulate_fleet(
            controller, X0, t_final, dt, fleet, tau0=tau0, goal_tol=goal_tol, sample_dt=sample_dt,
            rtol=rtol, atol=atol, divergence=divergence, progress=draw,
        )  # fmt: skip
    if isinstance(controller, (list, tuple)):
        return _scenes(list(controller), X0, t_final, dt, nominal, tau0, options, draw)
    return _simulate(controller, X0, t_final, dt, nominal, tau0=tau0, warn=True, progress=draw, **options)


def _simulate(
    controller, X0, t_final, dt, nominal, *, tau0, record, every, goal_tol, sample_dt, rtol, atol, divergence,
    warn, progress=False,
) -> BatchTrajectory:  # fmt: skip
    """:func:`simulate_batch` for one controller (one scene); ``warn=False`` leaves the warnings out.

    ``progress``: draw a bar of this run's steps (a bool), or advance the caller's bar (``_scenes``).
    """
    dt = positive("dt", dt)
    t_final = positive("t_final", t_final)
    ctrl = designed_for(controller, dt)
    X = _checked_starts(ctrl, X0, record, every, nominal)
    N = X.shape[0]
    Tau = tau0_array(tau0, N)
    Tau = np.array([ctrl.governor.check(float(v), "tau0") for v in Tau]) if N else Tau
    goal_tol = positive("goal_tol", goal_tol)
    sub = 1 if sample_dt is None else max(1, int(math.ceil(dt / positive("sample_dt", sample_dt) - 1e-9)))
    n_holds = max(1, int(math.ceil(t_final / dt - 1e-9)))
    keep = [k for k in range(n_holds) if k % every == 0] + [n_holds]
    own_bar = isinstance(progress, bool)
    bar = progress_bar(n_holds + 1, "simulate_batch", progress, unit="step") if own_bar else progress
    rec = _new_rows(ctrl.system, N, len(keep)) if record == "all" else {}
    run = _Run(ctrl, X, Tau, nominal, goal_tol=goal_tol, sub=sub, rtol=rtol, atol=atol, divergence=divergence)
    start = time.perf_counter()
    run.run(t_final, dt, n_holds, keep, rec, bar)
    if own_bar:
        bar.close()
    summary = run.summary()
    broken = batch_warnings(summary, run.reasons, N, warn)
    t = np.array([k * dt if k < n_holds else t_final for k in keep])
    return BatchTrajectory(
        t=t,
        x=rec.get("x"),
        u=rec.get("u"),
        tau=rec.get("tau"),
        V=rec.get("V"),
        d=rec.get("d"),
        clearance=rec.get("clearance"),
        fallback=rec.get("fallback"),
        x_final=run.X,
        tau_final=run.Tau,
        summary=summary,
        wall_time=time.perf_counter() - start,
        steps=run.steps,
        control_time=run.control_time,
        vectorized=run.vectorized,
        fallback_reasons=dict(run.reasons),
        broken=broken,
        status=rec.get("status"),
        code=rec.get("code"),
        z=rec.get("z"),
        dt=float(dt),
        every=int(every),
        endpoint=np.tile(run.endpoint, (N, 1)),
        path_length=np.full(N, float(ctrl.path.length)),
    )


def _checked_starts(ctrl, X0, record, every, nominal) -> np.ndarray:
    """``X0`` as a float array (N, n), after checking it and ``record``, ``every`` and ``nominal``.

    Raises
    ------
    InvalidArgumentError
        ``X0`` is not a finite (N, n) array, ``record`` is not ``"all"`` or ``"summary"``, ``every``
        is not an integer >= 1, or ``nominal`` is not a callable (or is given to the explicit law).
    """
    if getattr(ctrl, "sensor", None) is not None:
        raise InvalidArgumentError(
            "simulate_batch does not run obstacles that move yet: simulate each robot with "
            "mn.simulate(ctrl, x0, t_final), which judges the run against where the obstacles were"
        )
    n = ctrl.system.n
    X = np.array(as_float_array("X0", X0), dtype=float)
    if X.ndim != 2 or X.shape[1] != n:
        raise InvalidArgumentError(f"X0 must have shape (N, {n}), one state per row, got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise InvalidArgumentError("X0 must be finite")
    if record not in ("all", "summary"):
        raise InvalidArgumentError(f"record must be 'all' or 'summary', got {record!r}")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InvalidArgumentError(f"every must be an integer >= 1, got {every!r}")
    if nominal is not None and not callable(nominal):
        raise InvalidArgumentError(f"nominal must be a callable nominal(t, X) -> (N, m), got {nominal!r}")
    if nominal is not None and ctrl.filter is None:
        raise InvalidArgumentError("nominal needs a QP: the controller has solver=None (the explicit law)")
    return X


def _new_rows(system, N: int, K: int) -> dict[str, np.ndarray]:
    """The per-sample arrays of ``record="all"`` for N robots and K kept samples, not yet filled."""
    return {
        "x": np.full((N, K, system.n), np.nan),
        "u": np.full((N, K, system.m), np.nan),
        "tau": np.full((N, K), np.nan),
        "V": np.full((N, K), np.nan),
        "d": np.full((N, K), np.nan),
        "clearance": np.full((N, K), np.nan),
        "fallback": np.zeros((N, K), dtype=bool),
        "z": np.full((N, K, system.p), np.nan),
        "status": np.full((N, K), "", dtype=object),
        "code": np.full((N, K), None, dtype=object),
    }


class _Run:
    """One scene's batch as its time loop advances it: the robots' states and the running verdicts.

    ``X``, ``Tau`` (the states and path parameters, updated in place), ``alive`` (the robots still
    simulated), the promises folded in so far (:class:`~mininav.sim.checks.PromiseRows`), the time
    to the goal, the fallback counts and the propagators of the holds met so far.
    """

    def __init__(self, ctrl, X, Tau, nominal, *, goal_tol, sub, rtol, atol, divergence) -> None:
        system = ctrl.system
        N = X.shape[0]
        self.ctrl, self.system, self.X, self.Tau, self.nominal = ctrl, system, X, Tau, nominal
        self.goal_tol, self.sub, self.rtol, self.atol, self.divergence = goal_tol, sub, rtol, atol, divergence
        self.endpoint = ctrl.path.endpoint
        self.obstacles = ctrl.obstacles
        self.promises = PromiseRows(
            N
        )  # the promises, as check_promises defines them, folded in sample by sample
        self.t_goal = np.full(N, np.nan)
        self.n_fb = np.zeros(N, dtype=np.int64)
        self.reasons: Counter = Counter()
        self.cached = np.full(N, np.nan)  # the clearance at the next sample, when a hold computed it
        self.linear = isinstance(system, LinearSystem)
        # z' affine in t over a hold (C A^2 = 0, C A B = 0): the bound of _linear_grid applies
        self.affine_speed = self.linear and bool(
            np.allclose(system.C @ system.A @ system.A, 0.0)
            and np.allclose(system.C @ system.A @ system.B, 0.0)
        )
        self.alive = np.ones(N, dtype=bool)
        self.vectorized = True
        self.steps = 0
        self.control_time = 0.0  # seconds in step_batch
        self.props: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def run(self, t_final: float, dt: float, n_holds: int, keep: list[int], rec: dict, bar) -> None:
        """The time loop: a controller step at each sample ``k dt`` (and ``t_final``), then its hold.

        The samples in ``keep`` are written to ``rec`` (when it holds the arrays of ``record="all"``);
        the loop ends early when every robot has stopped.
        """
        instant_end = abs(t_final / dt - round(t_final / dt)) <= 1e-9  # t_final is a sampling instant
        slot = 0
        for k in range(n_holds + 1):
            tk = k * dt if k < n_holds else t_final
            idx = np.flatnonzero(self.alive)
            if not len(idx):
                break
            Xa = self.X[idx]
            U, Td, info, Z, clear = self.sample(k, tk, idx, Xa, tube=k < n_holds or instant_end)
            bar.update()
            if rec and slot < len(keep) and keep[slot] == k:
                _keep_row(rec, slot, idx, Xa, U, self.Tau[idx], info, Z, clear)
                slot += 1
            if k == n_holds:
                break
            self.hold(tk, min(dt, t_final - tk), idx, Xa, U, Td, clear)

    def sample(self, k: int, tk: float, idx: np.ndarray, Xa: np.ndarray, tube: bool):
        """The controller step of the robots ``idx`` at sample ``k`` (time ``tk``), and its verdicts.

        Counts the fallbacks, folds the clearance, ``tau`` and (when ``tube``: at a sampling
        instant) the tube into the promises, and updates the time to the goal.  Returns
        ``(U, Td, info, Z, clearance)`` of ``step_batch`` and the outputs.
        """
        Nu = None if self.nominal is None else np.asarray(self.nominal(tk, Xa), dtype=float)
        begin = time.perf_counter()
        U, Td, info = self.ctrl.step_batch(tk, Xa, self.Tau[idx], Nu)
        self.control_time += time.perf_counter() - begin
        self.steps += 1
        self.vectorized = self.vectorized and info.vectorized
        self.n_fb[idx] += info.fallback
        if info.fallback.any():
            self.reasons.update(c for c in info.code[info.fallback] if c is not None)
        Z = self.system.h_batch(Xa)
        clear = self._clearance(k, idx, Z)
        self.promises.clearance(tk, clear, idx)
        self.promises.tau(tk, self.Tau[idx], idx)
        if tube:  # the tube is promised at the sampling instants
            self.promises.tube(tk, info.V, info.d, idx)
        err = np.linalg.norm(Z - self.endpoint, axis=1)
        inside = err <= self.goal_tol
        arrived = np.isnan(self.t_goal[idx]) & inside
        self.t_goal[idx[arrived]] = tk
        self.t_goal[idx[~inside]] = np.nan  # left the ball again: not arrived yet
        return U, Td, info, Z, clear

    def _clearance(self, k: int, idx: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """The clearance of the outputs ``Z`` of the robots ``idx`` at sample ``k`` (inf: no obstacles)."""
        if not len(self.obstacles):
            return np.full(len(idx), np.inf)
        if k > 0 and not np.isnan(self.cached[idx]).any():
            return self.cached[idx]  # computed at the end of the last hold, from the same states
        return self.obstacles.distance(Z)

    def hold(self, tk, h_k, idx, Xa, U, Td, clear) -> None:
        """Hold ``U`` over ``[tk, tk + h_k)``: the robots over ``divergence`` stop, the others move.

        The clearance between the samples is checked on the ``sample_dt`` grid; a robot whose state
        became non-finite stops; the others take their new state and ``tau``.
        """
        big = ~(
            (np.max(np.abs(U), axis=1) <= self.divergence) & (np.max(np.abs(Xa), axis=1) <= self.divergence)
        )
        if big.any():
            self.alive[idx[big]] = False
            ok = ~big
            idx, Xa, U, Td, clear = idx[ok], Xa[ok], U[ok], Td[ok], clear[ok]
        inner = tk + h_k * np.arange(1, self.sub) / self.sub  # the check's times inside the hold
        if self.linear:
            Xn = self._hold_linear(h_k, idx, Xa, U, clear, inner)
        else:
            Xn = self._hold_nonlinear(tk, h_k, idx, Xa, U, inner)
        bad = ~np.all(np.isfinite(Xn), axis=1)
        if bad.any():
            self.alive[idx[bad]] = False
        good = ~bad
        self.X[idx[good]] = Xn[good]
        self.Tau[idx[good]] = self.ctrl.governor.advance(self.Tau[idx[good]], Td[good], h_k)

    def _propagators(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """The exact discretization ``(A_h, B_h)`` of the linear plant over ``h`` [s], computed once."""
        key = round(h, 15)
        if key not in self.props:
            self.props[key] = _linear_propagators(self.system, h)
        return self.props[key]

    def _hold_linear(self, h_k, idx, Xa, U, clear, inner) -> np.ndarray:
        """A linear plant's states after the hold (one matrix product), with the between-sample check.

        Only the robots whose clearance could dip below their record inside the hold need the grid:
        with ``|z'|`` convex in t (z' affine: C A^2 = 0, C A B = 0), the clearance over the hold is at
        least ``(c_k + c_{k+1} - L h) / 2``, L the larger end speed.
        """
        system, obstacles = self.system, self.obstacles
        Ad, Bd = self._propagators(h_k)
        Xn = Xa @ Ad.T + U @ Bd.T
        if self.sub > 1 and len(obstacles):
            nxt = np.asarray(obstacles.distance(system.h_batch(Xn)), dtype=float)
            self.cached[idx] = nxt
            need = np.ones(len(idx), dtype=bool)
            if self.affine_speed:
                CA, CB = system.C @ system.A, system.C @ system.B
                BUz = U @ CB.T
                L = np.maximum(
                    np.linalg.norm(Xa @ CA.T + BUz, axis=1), np.linalg.norm(Xn @ CA.T + BUz, axis=1)
                )
                need = 0.5 * (clear + nxt - L * h_k) < self.promises.min_clearance[idx]
            if need.any():
                self._linear_grid(h_k, idx[need], Xa[need], U[need], inner)
        return Xn

    def _linear_grid(self, h_k, sel, Xs, Us, inner) -> None:
        """The clearance of the robots ``sel`` at the ``inner`` times of the hold, folded into the promises.

        The single loop's rows: ``x_{j+1} = A_s x_j + B_s u`` with the propagators of ``h_k / sub``.
        """
        As, Bs = self._propagators(h_k / self.sub)
        BU = Us @ Bs.T
        grid = np.empty((len(inner),) + Xs.shape)
        for j in range(len(inner)):
            Xs = grid[j] = Xs @ As.T + BU
        dist = np.asarray(self.obstacles.distance(self.system.h_batch(grid.reshape(-1, Xs.shape[1]))))
        dist = dist.reshape(len(inner), len(sel))  # one distance query for the whole grid
        for j, tj in enumerate(inner):
            self.promises.clearance(tj, dist[j], sel)

    def _hold_nonlinear(self, tk, h_k, idx, Xa, U, inner) -> np.ndarray:
        """A nonlinear plant's states after the hold, robot by robot (the single loop's integrator,
        :func:`~mininav.model.discrete.held_flow`).

        The integrator's outputs at the ``inner`` times are checked for clearance (a failed
        integration: nan states, no verdict between the samples).
        """
        system = self.system
        Xn = np.empty_like(Xa)
        Zi = np.empty((len(idx), len(inner), system.p))
        offsets = np.append(inner - tk, h_k)
        for j in range(len(idx)):
            Y = held_flow(system, Xa[j], U[j], offsets, self.rtol, self.atol)[0]
            Xn[j] = np.nan if Y is None else Y[-1]
            Zi[j] = np.nan if Y is None else system.h_batch(Y[:-1])
        if len(inner) and len(self.obstacles):
            for c in range(len(inner)):
                fine = self.obstacles.distance(Zi[:, c])
                self.promises.clearance(inner[c], np.where(np.isnan(fine), np.inf, fine), idx)
        return Xn

    def summary(self) -> BatchSummary:
        """The per-robot numbers of the run so far (:class:`BatchSummary`)."""
        promises = self.promises
        return BatchSummary(
            min_clearance=promises.min_clearance,
            final_error=np.linalg.norm(self.system.h_batch(self.X) - self.endpoint, axis=1),
            time_to_goal=self.t_goal,
            fallbacks=self.n_fb,
            success=self.alive & promises.kept,
            collision_time=promises.collision_time,
            tube_exit_time=promises.tube_exit_time,
            tau_decreased=~np.isnan(promises.tau_drop_time),
            broken=broken_rows(promises),
        )


def _keep_row(rec: dict, slot: int, idx, Xa, U, Tau, info, Z, clear) -> None:
    """Write the sample of the robots ``idx`` to column ``slot`` of the ``record="all"`` arrays."""
    rec["x"][idx, slot] = Xa
    rec["u"][idx, slot] = U
    rec["tau"][idx, slot] = Tau
    rec["V"][idx, slot] = info.V
    rec["d"][idx, slot] = info.d
    rec["clearance"][idx, slot] = clear
    rec["fallback"][idx, slot] = info.fallback
    rec["z"][idx, slot] = Z
    rec["status"][idx, slot] = info.status
    rec["code"][idx, slot] = info.code


def _scenes(ctrls: list, X0, t_final, dt, nominal, tau0, options, draw: bool = False) -> BatchTrajectory:
    """:func:`simulate_batch` with one controller per robot: a batch per controller, rows merged."""
    X = np.array(as_float_array("X0", X0), dtype=float)
    if X.ndim != 2 or len(ctrls) != X.shape[0]:
        raise InvalidArgumentError(
            f"with a sequence of controllers, X0 must have one row per controller: got {len(ctrls)} "
            f"controllers and X0 of shape {X.shape}"
        )
    N = X.shape[0]
    if not N:
        raise InvalidArgumentError("the sequence of controllers is empty")
    system = ctrls[0].system
    for i, c in enumerate(ctrls):
        if not hasattr(c, "step_batch"):
            raise InvalidArgumentError(f"controller {i} is not a PathFollowingController: {c!r}")
        if (c.system.n, c.system.m) != (system.n, system.m):
            raise InvalidArgumentError(
                f"controller {i} is for a system with (n, m) = {(c.system.n, c.system.m)}, controller 0 "
                f"for {(system.n, system.m)}: one batch holds one kind of robot"
            )
    Tau0 = tau0_array(tau0, N)
    groups: dict[int, list[int]] = {}
    for i, c in enumerate(ctrls):
        groups.setdefault(id(c), []).append(i)
    start = time.perf_counter()
    parts = []
    holds = max(1, int(math.ceil(positive("t_final", t_final) / positive("dt", dt) - 1e-9)))
    with progress_bar(len(groups) * (holds + 1), "simulate_batch", draw, unit="step") as bar:
        for rows in groups.values():
            r = np.array(rows)
            bt = _simulate(
                ctrls[rows[0]], X[r], t_final, dt, nominal, tau0=Tau0[r], warn=False, progress=bar, **options
            )
            parts.append((r, bt))
    first = parts[0][1]

    def merged(name, source):
        values = [getattr(source(bt), name) for _, bt in parts]
        if values[0] is None:
            return None
        out = np.empty((N,) + values[0].shape[1:], dtype=values[0].dtype)
        for (r, _), v in zip(parts, values, strict=True):
            out[r] = v
        return out

    summary = BatchSummary(**{f: merged(f, lambda bt: bt.summary) for f in BatchSummary.__dataclass_fields__})
    reasons: Counter = Counter()
    for _, bt in parts:
        reasons.update(bt.fallback_reasons)
    broken = batch_warnings(summary, reasons, N)
    fields = ["x", "u", "tau", "V", "d", "clearance", "fallback", "x_final", "tau_final", "status", "code"]
    fields += ["z", "endpoint", "path_length"]
    return BatchTrajectory(
        t=first.t,
        **{f: merged(f, lambda bt: bt) for f in fields},
        summary=summary,
        wall_time=time.perf_counter() - start,
        steps=max(bt.steps for _, bt in parts),
        control_time=sum(bt.control_time for _, bt in parts),
        vectorized=all(bt.vectorized for _, bt in parts),
        fallback_reasons=dict(reasons),
        broken=broken,
        dt=first.dt,
        every=first.every,
    )
