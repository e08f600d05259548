"""The speed targets of the sampled design: the configuration users run (``dt=0.05``, ``|u_i| <= 5``).

On the paper's double-integrator scene (:func:`mininav.scenarios.paper`), with controllers built as
``sc.controller(solver=..., nominal=..., bounds=([-5, -5], [5, 5]), dt=0.05)``:

* :func:`sampled_hot_path_ratios`: ``ctrl.step`` with osqp and with the closed form (around the
  scene's naive nominal) and the explicit law (``solver=None``), at the sampling instants of a
  sampled run, against the bare native OSQP call on the QPs the osqp controller solves there
  (:func:`own_raw_osqp`: bounded, as its backend receives them), interleaved in blocks of one run
  (:func:`~mininav.tools.bench.measure.interleaved_ratios`); the continuous hot path's raw call
  (:func:`~mininav.tools.bench.measure.paper_di_raw_osqp`, unbounded QPs) is timed in the same
  blocks for reference.
* :func:`sampled_batch_ratios`: :func:`mininav.simulate_batch` of the explicit law against
  :func:`sampled_floor`, a bare numpy loop of the same law and hold, interleaved.

Only the controller's public interface is used (``step``, ``certificate``, ``path``,
``governor``, ``level`` in the tests, and :func:`mininav.simulate_batch`).
"""

from __future__ import annotations

import time
import warnings
from collections import Counter
from typing import Any

import numpy as np

from ... import scenarios
from ...model.discrete import zoh
from ...sim.batch import simulate_batch
from ...sim.continuous import simulate
from .measure import interleaved_ratios, paper_di_raw_osqp
from .raw import native_replay
from .recording import RecordingBackend, recording_filter

__all__ = [
    "DT",
    "BOUND",
    "sampled_controllers",
    "sampling_instants",
    "sampled_hot_path_ratios",
    "sampled_floor",
    "sampled_batch_ratios",
]

#: The sampling period [s] and the input bound of the configuration users run.
DT = 0.05
BOUND = 5.0


def _box(bound: float) -> tuple[list[float], list[float]]:
    return [-bound, -bound], [bound, bound]


def sampled_controllers(dt: float = DT, bound: float = BOUND) -> dict:
    """The three controllers of the targets, by name: ``step_osqp``, ``step_closed_form``, ``step_explicit``.

    The QP ones filter the paper scene's naive nominal (:meth:`~mininav.scenarios.Scenario.nominal`,
    PD to the goal); the explicit one is the law itself (``solver=None``, clipped to the box).
    """
    sc = scenarios.paper("double_integrator")
    box = _box(bound)
    return {
        "step_osqp": sc.controller(solver="osqp", nominal=sc.nominal(), bounds=box, dt=dt),
        "step_closed_form": sc.controller(solver="closed-form", nominal=sc.nominal(), bounds=box, dt=dt),
        "step_explicit": sc.controller(solver=None, nominal=None, bounds=box, dt=dt),
    }


def sampling_instants(traj, dt: float, n: int) -> list[tuple[float, np.ndarray, float]]:
    """``(t, x, tau)`` at ``n`` evenly spaced sampling instants ``t = k dt`` among a sampled run's rows.

    ``traj`` is a :class:`~mininav.Trajectory` of ``simulate(..., dt=dt)``, whose rows include the
    sub-samples of each hold; one row per instant is kept (all of them when there are ``n`` or fewer).
    """
    k = np.round(traj.t / dt)
    at = np.flatnonzero(np.abs(traj.t - k * dt) <= 1e-9 * np.maximum(1.0, traj.t))
    _, first = np.unique(k[at], return_index=True)  # one row per instant (the last hold may be cut)
    rows = at[first]
    pick = rows[np.unique(np.linspace(0, len(rows) - 1, min(n, len(rows))).round().astype(int))]
    return [(float(traj.t[i]), np.array(traj.x[i], dtype=float), float(traj.tau[i])) for i in pick]


def sampled_hot_path_ratios(
    t_final: float, n_qps: int, blocks: int = 30, dt: float = DT, bound: float = BOUND
) -> dict:
    """``ctrl.step`` of the sampled design over the bare native OSQP call, interleaved in blocks.

    The states are the sampling instants of ``simulate(ctrl_osqp, x0, t_final, dt=dt)`` (the
    osqp controller of :func:`sampled_controllers`; ``n_qps`` of them, evenly spaced), and every
    controller steps at the same ``(t, x, tau)``.  The baseline is the bare native OSQP call on the
    QPs the osqp controller hands its backend at those states (:func:`own_raw_osqp`: the bounded
    QPs, so that the osqp ratio is mininav's cost around the solver, as the continuous goal's is),
    timed in the same blocks as the steps (:func:`~mininav.tools.bench.measure.interleaved_ratios`),
    so each ratio comes from one run.  The continuous hot path's raw call
    (:func:`~mininav.tools.bench.measure.paper_di_raw_osqp`, 2-variable QPs without bounds) runs in
    the same blocks: ``ratios_to_continuous_raw`` gives the steps over it.

    Returns
    -------
    dict
        ``ratios`` (``step_osqp``, ``step_closed_form``, ``step_explicit``: medians over the
        blocks of the step's median latency over the raw call's), ``median_us`` (with
        ``raw_osqp``), ``kind`` (of the raw call), ``states`` (the sampling instants stepped at),
        ``qps`` (the raw call's QPs), ``blocks``, ``dt``, ``bound`` and ``status`` (per
        controller, how many of its steps ended with each ``StepInfo.status``).
    """
    raw_fn, raw_args, kind, _ = paper_di_raw_osqp(t_final, n_qps)
    if raw_fn is None:
        return dict(ratios={}, median_us={}, kind=kind)
    ctrls = sampled_controllers(dt, bound)
    sc = scenarios.paper("double_integrator")
    with warnings.catch_warnings():  # the paper pair at dt = 0.05 chatters, and x0 is outside the tube
        warnings.simplefilter("ignore")
        traj = simulate(ctrls["step_osqp"], sc.x0, t_final, dt=dt)
        states = sampling_instants(traj, dt, n_qps)
        status = {
            name: dict(Counter(str(ctrl.step(*s)[2].status) for s in states)) for name, ctrl in ctrls.items()
        }
        own_fn, own_args, own_kind = own_raw_osqp(ctrls["step_osqp"], states)
        calls: dict[str, Any] = {"raw_osqp": (own_fn, own_args)}
        calls.update({name: (ctrl.step, states) for name, ctrl in ctrls.items()})
        calls["raw_osqp_continuous"] = (raw_fn, raw_args)
        ratios, median_us = interleaved_ratios(calls, blocks)
    continuous = ratios.pop("raw_osqp_continuous", None)
    return dict(
        ratios=ratios,
        median_us=median_us,
        # the same steps over the continuous hot path's raw call (unbounded QPs), for reference
        ratios_to_continuous_raw=({k: v * continuous for k, v in ratios.items()} if continuous else {}),
        kind=own_kind,
        states=len(states),
        qps=len(raw_args),
        blocks=blocks,
        dt=dt,
        bound=bound,
        status=status,
    )


def own_raw_osqp(ctrl, states):
    """The bare native OSQP call on the QPs ``ctrl`` (osqp) hands its backend at ``states``.

    A twin of the controller (:meth:`~mininav.PathFollowingController.replace`) with its filter on a
    recording backend (:func:`~mininav.tools.bench.recording.recording_filter`) steps at each
    ``(t, x, tau)``; the QPs it records (bounded, normalized and scaled as the backend sees them)
    are replayed by :func:`~mininav.tools.bench.raw.native_replay`.  Returns ``(fn, args, kind)``.
    """
    twin = ctrl.replace()
    recorder = recording_filter(twin.filter)
    backend = recorder.backend
    assert isinstance(backend, RecordingBackend)
    twin.filter = recorder
    try:
        for s in states:
            twin.step(*s)
    finally:
        records = backend.stop()
    return native_replay(ctrl.filter, records, [])


def sampled_floor(ctrl, X0, steps: int, bound: float = BOUND, taus=None, record: bool = False):
    """The floor of :func:`mininav.simulate_batch` with a ``dt=`` design: a bare numpy loop.

    For the explicit law of a controller designed for its period ``h = ctrl.dt`` on a linear plant
    whose equilibria have ``u_e = 0`` (the double integrator), each of the ``steps`` samples does:

    * the reference ``z_e = s(tau)`` of each robot, on the polyline (eq. 21);
    * ``V = e' P_d e`` with ``e = x - E_x z_e`` and ``d = min(s_h max(dist(z_e, O), 0)^2, d_box)``:
      the DARE pair's level over the held interval and its box cap (``ctrl.certificate``'s
      ``hold_factor`` and ``box_level``), the distance to every circle by numpy;
    * the law ``u = clip(K_d e, -bound, bound)`` (the DARE explicit law, clipped to the box);
    * the hold ``x_{k+1} = Phi x_k + Gamma u`` (:func:`mininav.model.discrete.zoh`);
    * the governor at its cheapest: eq. (19)'s forward rate at the sample, held,
      ``tau_{k+1} = clip(tau + h max(0, min(c (d - V), 2T - tau)), 0, 2T)``.

    That is the work no implementation of the law and the hold can skip; it leaves out what
    :func:`mininav.simulate_batch` adds (the backward-Euler governor's test of ``V <= d_h`` at the
    predicted next sample, :meth:`mininav.Governor.step`, input and state checks, the recorded
    rows, the promises' checks and the clearance between samples).

    Parameters
    ----------
    ctrl : PathFollowingController
        Designed for its period (``dt=``), ``solver=None``, on the double integrator.
    X0 : array (N, n)
    steps : int
        Holds to take.
    bound : float
        The input box ``|u_i| <= bound``.
    taus : array (N, steps), optional
        The path parameters to use at each sample instead of the floor's own governor (a replay of
        another run's ``tau``: the law and the hold alone).
    record : bool
        True: return the states at every sample, (N, steps + 1, n), and the path parameters,
        (N, steps + 1); False (what is timed): the final states (N, n) and path parameters (N,).
    """
    cert, path, gov = ctrl.certificate, ctrl.path, ctrl.governor
    h = float(ctrl.dt)
    lb, ub = np.array(_box(bound))
    cap = cert.box_level(None, lb, ub)  # a constant: u_e = 0
    s_h = float(cert.hold_factor)
    Phi, Gamma = zoh(ctrl.system, h)
    PhiT, GammaT, KT, ExT = Phi.T.copy(), Gamma.T.copy(), cert.K.T.copy(), cert.Ex.T.copy()
    P = cert.P
    obs: Any = ctrl.obstacles
    C, R = obs.centers, obs.radii
    pts, brk, dirs, T = path.points, path.breaks, path.directions, path.length
    c, top = gov.c, 2.0 * path.length
    X = np.array(X0, dtype=float)
    tau = np.zeros(len(X))
    if record:
        xs, ts = np.empty((len(X), steps + 1, X.shape[1])), np.empty((len(X), steps + 1))
        xs[:, 0], ts[:, 0] = X, tau
    for k in range(steps):
        if taus is not None:
            tau = taus[:, k]
        i = np.clip(np.searchsorted(brk, tau, side="right") - 1, 0, len(dirs) - 1)
        ze = pts[i] + (np.minimum(tau, T) - brk[i])[:, None] * dirs[i]
        dist = (np.sqrt(((ze[:, None, :] - C[None]) ** 2).sum(-1)) - R).min(axis=1)
        d = np.minimum(s_h * np.maximum(dist, 0.0) ** 2, cap)
        E = X - ze @ ExT
        V = np.einsum("ij,jk,ik->i", E, P, E)
        U = np.clip(E @ KT, lb, ub)
        X = X @ PhiT + U @ GammaT
        tau = np.clip(tau + h * np.clip(np.minimum(c * (d - V), top - tau), 0.0, None), 0.0, top)
        if record:
            xs[:, k + 1], ts[:, k + 1] = X, tau
    return (xs, ts) if record else (X, tau)


def _starts(x0, N: int, seed: int) -> np.ndarray:
    X = np.tile(np.asarray(x0, dtype=float), (N, 1))
    X[:, :2] += np.random.default_rng(seed).normal(0.0, 0.02, (N, 2))
    return X


def sampled_batch_ratios(
    sizes=(64, 1024),
    t_final: float = 5.0,
    repeats: int = 5,
    seed: int = 0,
    dt: float = DT,
    bound: float = BOUND,
) -> dict:
    """Wall time of :func:`mininav.simulate_batch` with the ``dt=`` design over :func:`sampled_floor`'s.

    For each N, N robots start near the scene's ``x0`` (seeded), and the explicit controller of
    :func:`sampled_controllers` runs ``simulate_batch(ctrl, X0, t_final, dt, progress=False)``
    (its defaults: every row recorded, the clearance checked between samples every 0.01 s) while
    the floor takes the same ``t_final / dt`` holds from the same states; the two run one after the
    other, ``repeats`` times, and each pair gives a ratio.

    Returns
    -------
    dict
        ``rows``: per N, ``N``, ``steps``, ``mininav_s`` and ``floor_s`` (median wall times [s]) and
        ``ratio`` (the median over the pairs of mininav's time over the floor's; > 1: slower);
        ``worst``: the largest ratio; ``t_final``, ``dt``, ``bound``, ``repeats``.
    """
    ctrl = sampled_controllers(dt, bound)["step_explicit"]
    x0 = scenarios.paper("double_integrator").x0
    steps = int(round(t_final / dt))
    rows = []
    for N in sizes:
        X0 = _starts(x0, int(N), seed)
        ours, floor = [], []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for _ in range(repeats):
                t0 = time.perf_counter()
                sampled_floor(ctrl, X0, steps, bound)
                floor.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                simulate_batch(ctrl, X0, t_final, dt, progress=False)
                ours.append(time.perf_counter() - t0)
        ratio = float(np.median(np.array(ours) / np.array(floor)))
        rows.append(
            dict(
                N=int(N),
                steps=steps,
                mininav_s=float(np.median(ours)),
                floor_s=float(np.median(floor)),
                ratio=ratio,
            )
        )
    return dict(
        rows=rows,
        worst=max(r["ratio"] for r in rows) if rows else None,
        t_final=t_final,
        dt=dt,
        bound=bound,
        repeats=repeats,
    )
