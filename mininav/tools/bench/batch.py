"""``mininav bench --batch``: robot-steps per second of the batched closed loop, against a numpy floor.

For N robots on the paper scene (13 circles, the zig-zag of eq. 21) and each
system, explicit (``solver=None``) and filtered (closed form, a batched
naive nominal: PD to the goal for the double integrator, a go-straight
body-frame law for the extended unicycle), one step is
:meth:`~mininav.PathFollowingController.step_batch` plus the plant's update
under a zero-order hold of ``dt = 0.01`` s: the exact ZOH
(:func:`mininav.model.discrete.zoh`, one matrix product) for the double
integrator, one explicit Euler step of ``dynamics_batch`` for the unicycle
(the bench's plant, not the simulator's DOP853).  The controller is the
continuous-time one (``dt=None``).  The last rows time :func:`mininav.simulate_batch`
with the controller designed for ``dt = 0.1`` (explicit and filtered): the
double integrator's hold check and discrete governor run as array
expressions, the extended unicycle's hold is integrated per robot.

The floor (issue 12) is a bare numpy loop that does only the unavoidable work
of one explicit step of the double integrator: the path point, the distance to
every circle, V, the governor, the law and an exact ZOH update.  The
extended unicycle is compared against the same floor with n = 5 (its own
law and plant cost more, so the ratio is an upper bound on its overhead).
"""

from __future__ import annotations

import time
from types import SimpleNamespace
from typing import Any

import numpy as np

from ... import scenarios
from ..._progress import check_progress, progress_bar
from ...core.controller import PathFollowingController
from ...model.discrete import zoh

__all__ = ["floor_rate", "batch_rate", "run", "format_rows", "main"]

SIZES = (100, 1_000, 4_000, 10_000, 100_000)
#: The rows of :func:`mininav.simulate_batch` itself (system, N), explicit and filtered.
_DESIGNED = (("double_integrator", 1000), ("double_integrator", 4000), ("extended_unicycle", 100))
_DT = 0.01


def _nominal(name, goal):
    if name == "double_integrator":
        return lambda t, x: -4.0 * (x[..., :2] - goal) - 4.0 * x[..., 2:4]
    return lambda t, x: np.stack([0.5 - x[..., 3], -x[..., 4]], axis=-1)


def _starts(sc, N, rng):
    X = np.tile(np.asarray(sc.x0, float), (N, 1))
    X[:, :2] += rng.normal(0.0, 0.02, (N, 2))
    return X


def _steps_for(N: int) -> int:
    return max(3, min(200, int(2e6 // N)))


def floor_rate(N: int, n: int = 4, seed: int = 0) -> float:
    """Robot-steps/s of the bare numpy loop (the issue's floor) for N robots with n states."""
    sc = scenarios.paper("double_integrator")
    path = sc.path
    obs: Any = sc.obstacles  # the paper's circles
    di: Any = sc.system
    cert = di.default_certificate()
    P = np.zeros((n, n))
    P[:4, :4] = cert.P
    K = np.zeros((2, n))
    K[:, :4] = cert.K
    A = np.zeros((n, n))
    A[0, 2] = A[1, 3] = 1.0
    B = np.zeros((n, 2))
    B[2, 0] = B[3, 1] = 1.0
    Ad, Bd = _zoh_ab(A, B)
    AdT, BdT, KT = Ad.T.copy(), Bd.T.copy(), K.T.copy()
    C, R = obs.centers, obs.radii
    pts, brk, dirs, T, c = path.points, path.breaks, path.directions, path.length, 10.0
    rng = np.random.default_rng(seed)
    X = np.zeros((N, n))
    X[:, :2] = rng.normal(0.0, 0.02, (N, 2))
    tau = np.zeros(N)
    steps = _steps_for(N)
    t0 = time.perf_counter()
    for _ in range(steps):
        i = np.clip(np.searchsorted(brk, tau, side="right") - 1, 0, len(dirs) - 1)
        ze = pts[i] + (np.minimum(tau, T) - brk[i])[:, None] * dirs[i]
        dist = (np.sqrt(((ze[:, None, :] - C[None]) ** 2).sum(-1)) - R).min(axis=1)
        d = cert.radial_level(np.maximum(dist, 0.0))
        E = X.copy()
        E[:, :2] -= ze
        V = np.einsum("ij,jk,ik->i", E, P, E)
        tau_dot = np.clip(np.minimum(c * (d - V), 2 * T - tau), 0.0, None)
        U = E @ KT
        X = X @ AdT + U @ BdT
        tau = tau + tau_dot * _DT
    return N * steps / (time.perf_counter() - t0)


def _zoh_ab(A, B):
    return zoh(SimpleNamespace(A=A, B=B, n=A.shape[0], m=B.shape[1]), _DT)


def batch_rate(name: str, filtered: bool, N: int, seed: int = 0) -> float:
    """Robot-steps/s of ``step_batch`` and the plant's update for N robots (see the module doc)."""
    sc = scenarios.paper(name)
    kw = (
        {"solver": "closed-form", "nominal": _nominal(name, sc.path.endpoint), "nominal_batched": True}
        if filtered
        else {"solver": None}
    )
    ctrl = PathFollowingController(sc.system, sc.path, sc.obstacles, **kw)
    system: Any = sc.system
    X = _starts(sc, N, np.random.default_rng(seed))
    Tau = np.zeros(N)
    linear = hasattr(system, "A")
    if linear:
        Ad, Bd = zoh(system, _DT)
        AdT, BdT = Ad.T.copy(), Bd.T.copy()
    top = 2.0 * sc.path.length
    steps = _steps_for(N)
    t0 = time.perf_counter()
    for k in range(steps):
        U, Td, _ = ctrl.step_batch(k * _DT, X, Tau)
        X = X @ AdT + U @ BdT if linear else X + _DT * system.dynamics_batch(X, U)
        Tau = np.minimum(Tau + Td * _DT, top)
    return N * steps / (time.perf_counter() - t0)


def designed_rate(name: str, N: int, seed: int = 0, filtered: bool = False) -> float:
    """Robot-steps/s of :func:`mininav.simulate_batch` (the controller designed for dt = 0.1)."""
    from ...sim.batch import simulate_batch

    sc = scenarios.paper(name)
    kw = (
        {"solver": "closed-form", "nominal": _nominal(name, sc.path.endpoint), "nominal_batched": True}
        if filtered
        else {"solver": None}
    )
    ctrl = PathFollowingController(sc.system, sc.path, sc.obstacles, dt=0.1, **kw)
    X0 = _starts(sc, N, np.random.default_rng(seed))
    bt = simulate_batch(ctrl, X0, 2.0, 0.1, record="summary", progress=False)  # the bench has its own
    return N * bt.steps / bt.wall_time


def run(sizes=SIZES, seed: int = 0, designed: bool = True, progress: bool | None = None) -> list[dict]:
    """The bench's rows: one per system, mode and N, with the floor timed right before it.

    ``progress``: a bar on stderr, one step per row; True draws it, False does not, None (default)
    draws it when stderr is a terminal.
    """
    draw = check_progress(progress)
    with progress_bar(
        4 * len(sizes) + (2 * len(_DESIGNED) if designed else 0), "bench --batch", draw, unit="row"
    ) as bar:
        return _rows(sizes, seed, designed, bar)


def _rows(sizes, seed: int, designed: bool, bar) -> list[dict]:
    rows = []
    for N in sizes:
        bar.set_postfix_str(f"N = {N}: the numpy floor")
        floors = {"double_integrator": floor_rate(N, 4, seed), "extended_unicycle": floor_rate(N, 5, seed)}
        for name in ("double_integrator", "extended_unicycle"):
            for filtered in (False, True):
                bar.set_postfix_str(f"N = {N}: {name}, {'filtered' if filtered else 'explicit'}")
                rate = batch_rate(name, filtered, N, seed)
                rows.append(
                    {
                        "system": name,
                        "mode": "filtered" if filtered else "explicit",
                        "N": N,
                        "rate": rate,
                        "floor": floors[name],
                        "ratio": floors[name] / rate,
                    }
                )
                bar.update()
    if designed:
        for name, N in _DESIGNED:
            for filtered in (False, True):
                mode = f"simulate_batch dt=0.1{' filt' if filtered else ''}"
                bar.set_postfix_str(f"N = {N}: {name}, {mode}")
                rate = designed_rate(name, N, seed, filtered)
                nan = float("nan")
                rows.append({"system": name, "mode": mode, "N": N, "rate": rate, "floor": nan, "ratio": nan})
                bar.update()
    return rows


def format_rows(rows: list[dict]) -> str:
    """The table, robot-steps/s and the ratio of times (ours / the floor's)."""
    out = [
        f"{'system':<18} {'mode':<26} {'N':>7} {'robot-steps/s':>14} {'floor':>12} {'time/floor':>10}",
    ]
    for r in rows:
        out.append(
            f"{r['system']:<18} {r['mode']:<26} {r['N']:>7d} {r['rate']:>14.4g} {r['floor']:>12.4g} "
            f"{r['ratio']:>10.2f}"
        )
    return "\n".join(out)


def main(args) -> int:
    """``mininav bench --batch`` (``--quick``: N up to 1e4, no designed rows)."""
    quick = bool(getattr(args, "quick", False))
    rows = run(
        SIZES[:4] if quick else SIZES,
        seed=getattr(args, "seed", 0) or 0,
        designed=not quick,
        progress=False if getattr(args, "no_progress", False) else None,
    )
    print(format_rows(rows))
    return 0
