"""Robots that avoid each other: :func:`mininav.simulate_batch` with ``fleet=``.

``N`` robots sample together at ``t_k = k dt``.  At each sample the fleet
(:class:`~mininav.Fleet`) takes every robot's position, and each robot's controller, built
with ``obstacles = static | fleet.cell(i)``, steps against the outside of its buffered cell
(:mod:`mininav.geometry.fleet`) as against any obstacle set that moves: its hold check keeps the
held interval inside the cell, and an input that would leave it falls back to the explicit law,
else to holding the robot still.  Each robot's hold is integrated by the single loop's integrator
(:func:`~mininav.model.discrete.held_flow`).

The run is judged against the truth, on the ``sample_dt`` grid between samples too: a robot's
clearance is the least of its distance to the static obstacles and its gap to every other robot's
disc, and any contact breaks ``"clearance"``, named with the other robot (Concepts, "Robots among
robots": the promise is full avoidance, not only passive safety).  ``tau`` must never decrease.
The tube is not promised: a neighbour's half of a gap can shrink the cell at the next sample.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np

from .._progress import progress_bar
from .._validation import as_float_array
from ..core.fleet_step import FleetStep
from ..core.moving import moving_parts, static_part
from ..errors import InvalidArgumentError
from ..geometry.fleet import Fleet, RobotCell
from ..model.discrete import held_flow
from .batch_results import (
    BatchSummary,
    BatchTrajectory,
    arrival_times,
    batch_warnings,
    broken_rows,
    tau0_array,
)
from .checks import BrokenPromise, PromiseRows

__all__ = ["simulate_fleet", "check_fleet"]


def check_fleet(controllers, fleet) -> None:
    """Refuse a fleet run whose controllers do not each see their own cell of ``fleet``."""
    if not isinstance(fleet, Fleet):
        raise InvalidArgumentError(f"fleet must be a mininav.Fleet, got {type(fleet).__name__}")
    if len(controllers) != len(fleet):
        raise InvalidArgumentError(
            f"fleet= needs one controller per robot: got {len(controllers)} controllers for a fleet "
            f"of {len(fleet)}"
        )
    for i, c in enumerate(controllers):
        if sum(1 for d in controllers if d is c) > 1:
            raise InvalidArgumentError(
                f"controller {i} drives more than one robot of the fleet: each robot needs its own "
                "(its cell, its sensor and its tau are its own)"
            )
        seen = getattr(c, "obstacles", None)
        cells = [] if seen is None else [p for p in moving_parts(seen) if isinstance(p, RobotCell)]
        if not any(p.fleet is fleet and p.index == i for p in cells):
            raise InvalidArgumentError(
                f"controller {i} does not see robot {i}'s cell of this fleet: build it with "
                f"obstacles = static | fleet.cell({i})"
            )


def simulate_fleet(
    controllers, X0, t_final: float, dt: float, fleet: Fleet, *, tau0=0.0, goal_tol: float, sample_dt, rtol,
    atol, divergence, progress=False, batched: bool = True,
) -> BatchTrajectory:  # fmt: skip
    """The loop of :func:`~mininav.simulate_batch` with ``fleet=`` (see the module); the arguments
    are checked there, except those that only a fleet has.

    Controllers of one design (:meth:`~mininav.PathFollowingController.same_design`) step as one array
    step (:class:`~mininav.core.fleet_step.FleetStep`; ``vectorized`` True when no row ever left it
    for its own controller), others robot by robot; ``batched=False`` steps them robot by robot in
    any case (the same answers, to rounding)."""
    ctrls = list(controllers)
    check_fleet(ctrls, fleet)
    N = len(ctrls)
    X = np.array(as_float_array("X0", X0), dtype=float)
    systems = [c.system for c in ctrls]
    if X.ndim != 2 or X.shape[0] != N or any(X.shape[1] != s.n for s in systems):
        raise InvalidArgumentError(f"X0 must have shape (N, n) = ({N}, {systems[0].n}), got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise InvalidArgumentError("X0 must be finite")
    for i, c in enumerate(ctrls):
        if c.dt is None or abs(c.dt - dt) > 1e-12 * dt:
            raise InvalidArgumentError(
                f"controller {i} is designed for dt = {c.dt!r}, the run samples at dt = {dt:g}"
            )
    Z = np.stack([s.h(x) for s, x in zip(systems, X, strict=True)])
    gap = fleet.gaps(Z)
    if np.min(gap) <= 0.0:
        a, b = np.unravel_index(int(np.argmin(gap)), gap.shape)
        raise InvalidArgumentError(f"X0: robots {a} and {b} overlap at t = 0 (gap {gap[a, b]:.3g} m)")
    still = [static_part(c.obstacles) for c in ctrls]
    Tau = np.array(
        [c.governor.check(float(t0), "tau0") for c, t0 in zip(ctrls, tau0_array(tau0, N), strict=True)]
    )
    for c in ctrls:
        c.sensor.reset()
    fleet.reset(Z)  # a new run starts at t = 0
    array_step = FleetStep.of(ctrls, fleet) if batched else None
    governor, lengths = ctrls[0].governor, np.array([c.path.length for c in ctrls])
    reasons: Counter = Counter()
    control_time = 0.0  # seconds in the controllers' steps
    looped = array_step is None  # a robot stepped on its own controller
    sub = 1 if sample_dt is None else max(1, int(math.ceil(dt / sample_dt - 1e-9)))
    n_holds = max(1, int(math.ceil(t_final / dt - 1e-9)))
    K = n_holds + 1
    n, m, p = systems[0].n, systems[0].m, systems[0].p
    rec = {
        "x": np.full((N, K, n), np.nan), "u": np.full((N, K, m), np.nan), "tau": np.full((N, K), np.nan),
        "V": np.full((N, K), np.nan), "d": np.full((N, K), np.nan), "clearance": np.full((N, K), np.nan),
        "fallback": np.zeros((N, K), dtype=bool), "z": np.full((N, K, p), np.nan),
        "status": np.full((N, K), "", dtype=object), "code": np.full((N, K), None, dtype=object),
    }  # fmt: skip
    promises = PromiseRows(N)
    culprit = np.full(N, -2)  # who the first contact was with: -1 a static obstacle, j robot j
    t_grid = np.empty(K)
    start = time.perf_counter()
    alive = np.ones(N, dtype=bool)
    with progress_bar(K, "simulate_batch (fleet)", progress, unit="step") as bar:
        for k in range(K):
            tk = min(k * dt, t_final)
            t_grid[k] = tk
            Z = np.stack([s.h(x) for s, x in zip(systems, X, strict=True)])
            fleet.observe(tk, Z)
            begin = time.perf_counter()
            if array_step is not None:
                step = array_step.control(tk, X, Tau)
                U, tau_dot = step.U, step.tau_dot
                rec["V"][:, k], rec["d"][:, k], rec["status"][:, k] = step.V, step.d, step.status
                rec["fallback"][:, k], rec["code"][:, k] = step.fallback, step.code
                reasons.update(step.code[step.fallback].tolist())
                looped |= bool(step.looped.any())
            else:
                U, tau_dot = np.empty((N, m)), np.empty(N)
                for i, c in enumerate(ctrls):
                    out = c.control(tk, X[i], float(Tau[i]))
                    U[i], tau_dot[i] = out.u, out.tau_dot
                    f = out.filter
                    rec["V"][i, k], rec["d"][i, k] = out.V, out.d
                    rec["status"][i, k] = "explicit" if f is None else f.status
                    rec["fallback"][i, k] = f is not None and f.fallback
                    rec["code"][i, k] = f.code if f is not None and f.fallback else None
                    if f is not None and f.fallback:
                        reasons[f.code] += 1
            control_time += time.perf_counter() - begin
            rec["x"][:, k], rec["u"][:, k], rec["z"][:, k] = X, U, Z
            rec["tau"][:, k] = Tau
            clear, who = _clearance(fleet, still, Z[None])
            rec["clearance"][:, k] = clear[0]
            _fold(promises, culprit, tk, clear[0], who[0])
            promises.tau(tk, rec["tau"][:, k])
            bar.update(1)
            if k == n_holds:
                break
            h_k = min(dt, t_final - tk)
            offsets = h_k * np.arange(1, sub + 1) / sub
            Y = _held(systems, X, U, np.append(0.0, offsets), alive, rtol, atol, divergence, array_step)
            Zs = np.stack([s.h_batch(Y[i]) for i, s in enumerate(systems)], axis=0)  # (N, sub, p)
            clear, who = _clearance(fleet, still, np.swapaxes(Zs, 0, 1))
            for j in range(sub):
                _fold(promises, culprit, tk + offsets[j], clear[j], who[j])
            X = Y[:, -1].copy()
            Tau = governor.advance(Tau, tau_dot, h_k, lengths)
    endpoint = np.stack([c.path.endpoint for c in ctrls])
    err = np.linalg.norm(rec["z"] - endpoint[:, None, :], axis=2)
    summary = BatchSummary(
        min_clearance=promises.min_clearance.copy(),
        final_error=err[:, -1].copy(),
        time_to_goal=arrival_times(t_grid, err, goal_tol),
        fallbacks=rec["fallback"].sum(axis=1),
        success=alive & promises.kept,
        collision_time=promises.collision_time.copy(),
        tube_exit_time=np.full(N, np.nan),
        tau_decreased=~np.isnan(promises.tau_drop_time),
        broken=_named(broken_rows(promises), culprit),
    )
    broken = batch_warnings(summary, reasons, N)
    return BatchTrajectory(
        t=t_grid, **rec, x_final=X, tau_final=Tau, summary=summary,
        wall_time=time.perf_counter() - start, steps=K, control_time=control_time,
        vectorized=not looped,
        fallback_reasons=dict(reasons),
        broken=broken, dt=dt, every=1, endpoint=endpoint,
        path_length=np.array([c.path.length for c in ctrls]),
    )  # fmt: skip


def _held(systems, X, U, offsets, alive, rtol, atol, divergence, array_step) -> np.ndarray:
    """Every robot's states at ``offsets[1:]`` into the hold, ``(N, sub, n)``: the system's closed form
    over the rows (one design), else :func:`~mininav.model.discrete.held_flow` robot by robot.  A robot
    that diverges (or did before) fails (``alive`` False) and stands where it was last seen."""
    Y = np.repeat(X[:, None, :], len(offsets) - 1, axis=1)  # a failed robot stands where it was
    closed = None if array_step is None else systems[0].hold_states_batch(X, U, offsets)
    if closed is not None:
        with np.errstate(invalid="ignore"):
            ok = alive & np.all(np.abs(closed) <= divergence, axis=(1, 2))  # (NaN fails it)
        ok &= np.all(np.abs(U) <= divergence, axis=1)
        Y[ok] = closed[ok, 1:]
        alive &= ok
        return Y
    for i, s in enumerate(systems):
        flow = held_flow(s, X[i], U[i], offsets, rtol, atol)[0] if alive[i] else None
        if flow is not None and np.all(np.abs(flow) <= divergence) and np.all(np.abs(U[i]) <= divergence):
            Y[i] = flow[1:]
        else:
            alive[i] = False
    return Y


def _clearance(fleet: Fleet, still: list, Zs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per time and robot, the least of the static clearance and the gaps to the other discs, and who
    it is to (-1: a static obstacle, j: robot j).  ``Zs`` is ``(T, N, p)``; both results ``(T, N)``."""
    G = fleet.gaps(Zs)  # (T, N, N)
    who = np.argmin(G, axis=2)
    clear = np.take_along_axis(G, who[..., None], axis=2)[..., 0]
    for i, s in enumerate(still):
        if s is not None and len(s):
            ds = np.asarray(s.distance(Zs[:, i]), dtype=float)
            lower = ds < clear[:, i]
            clear[lower, i] = ds[lower]
            who[lower, i] = -1
    return clear, who


def _fold(promises: PromiseRows, culprit: np.ndarray, t: float, clear: np.ndarray, who: np.ndarray) -> None:
    first = np.isnan(promises.collision_time) & (clear < 0.0)
    culprit[first] = who[first]
    promises.clearance(float(t), clear, np.arange(len(clear)))


def _named(broken: np.ndarray, culprit: np.ndarray) -> np.ndarray:
    """The broken ``clearance`` promises with whom the first contact was."""
    out = broken.copy()
    for i, items in enumerate(broken):
        if culprit[i] < -1:
            continue
        what = "a static obstacle" if culprit[i] == -1 else f"robot {int(culprit[i])}'s disc"
        out[i] = tuple(
            BrokenPromise(b.promise, b.time, f"{b.detail}: the first contact is with {what}")
            if b.promise == "clearance"
            else b
            for b in items
        )
    return out
