"""Sweeps of scenes x systems x backends, in parallel on any executor or on a Dask cluster.

:func:`sweep` builds the grid of :class:`Case` objects in a fixed order
(scene, then system, then backend), hands one task per case to a
:class:`concurrent.futures.Executor` - local processes by default, a
``dask.distributed`` client (the optional ``dask`` extra), or the caller's
process with ``workers=1`` - and returns one plain ``dict`` per case, in the
grid's order whatever the order in which they finished.  The default task,
:func:`run_case`, simulates the case's closed loop (eqs. 17-19, Remark 5)
and summarizes it; ``mininav bench`` passes its own task.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import numbers
import os
import warnings
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from functools import lru_cache

from .._progress import check_progress, progress_bar
from ..errors import ExtraNotInstalledError, InvalidArgumentError

__all__ = ["Case", "cases", "run_case", "sweep", "SYSTEMS"]

#: The systems a sweep can pair with a scene.
SYSTEMS = ("double_integrator", "extended_unicycle")
_NOMINALS = ("naive", "explicit")
_DASK_EXTRA = "pip install 'mininav[dask]'"


@dataclass(frozen=True)
class Case:
    """One cell of a sweep's grid.

    Attributes
    ----------
    scene : "paper" or int
        The paper's scene (Fig. 1, :func:`mininav.scenarios.paper`) or the
        seed of :func:`mininav.scenarios.random_scene`.
    system : str
        ``"double_integrator"`` or ``"extended_unicycle"``.
    backend : str or None
        A QP backend (:func:`mininav.available_solvers`), or None for the
        explicit law without a QP.
    t_final : float or None
        Horizon [s]; None: the scene's own.
    nominal : str
        ``"naive"`` (the scene's go-to-goal law, filtered) or ``"explicit"``
        (the explicit law as the nominal).
    """

    scene: str | int
    system: str
    backend: str | None
    t_final: float | None = None
    nominal: str = "naive"

    def scenario(self):
        """The :class:`~mininav.scenarios.Scenario` of this case (cached per process)."""
        return _scenario(self.scene, self.system)

    def controller(self, **kwargs):
        """The case's :class:`~mininav.PathFollowingController` (keyword arguments override)."""
        sc = self.scenario()
        nominal = sc.nominal() if (self.nominal == "naive" and self.backend is not None) else None
        opts = dict(solver=self.backend, nominal=nominal)
        opts.update(kwargs)
        return sc.controller(**opts)

    @property
    def label(self) -> str:
        scene = "paper" if self.scene == "paper" else f"random-{self.scene}"
        return f"{scene}/{self.system}/{self.backend or 'explicit'}"


@lru_cache(maxsize=64)
def _scenario(scene, system):
    from .. import scenarios

    if scene == "paper":
        return scenarios.paper(system)
    return scenarios.random_scene(int(scene), system=system)


def _check_scene(scene):
    if scene == "paper":
        return scene
    if isinstance(scene, bool) or not isinstance(scene, numbers.Integral) or scene < 0:
        raise InvalidArgumentError(
            f"scenes must hold 'paper' or non-negative integer seeds of random_scene, got {scene!r}"
        )
    return int(scene)


def cases(
    scenes: Iterable = ("paper",),
    systems: Iterable[str] = ("double_integrator",),
    backends: Iterable[str | None] | None = None,
    *,
    t_final: float | None = None,
    nominal: str = "naive",
) -> list[Case]:
    """The grid ``scenes x systems x backends`` as :class:`Case` objects, scene-major.

    Parameters are those of :func:`sweep`.
    """
    from ..solvers import available_solvers

    if isinstance(scenes, (str, int)):
        scenes = [scenes]
    if isinstance(systems, str):
        systems = [systems]
    if backends is None:
        backends = available_solvers()
    elif isinstance(backends, str):
        backends = [backends]
    scenes, systems, backends = [_check_scene(s) for s in scenes], list(systems), list(backends)
    for s in systems:
        if s not in SYSTEMS:
            raise InvalidArgumentError(f"systems must hold names in {SYSTEMS}, got {s!r}")
    installed = available_solvers()
    for b in backends:
        if b is not None and b not in installed:
            raise InvalidArgumentError(
                f"backends must hold installed solvers ({', '.join(installed)}) or None, got {b!r}"
            )
    if nominal not in _NOMINALS:
        raise InvalidArgumentError(f"nominal must be one of {_NOMINALS}, got {nominal!r}")
    if t_final is not None and not (
        isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0
    ):
        raise InvalidArgumentError(f"t_final must be a finite number > 0 [s] or None, got {t_final!r}")
    if not scenes or not systems or not backends:
        raise InvalidArgumentError("scenes, systems and backends must each hold at least one entry")
    return [
        Case(sc, sy, b, None if t_final is None else float(t_final), nominal)
        for sc in scenes
        for sy in systems
        for b in backends
    ]


def run_case(case: Case) -> dict:
    """Simulate one case's closed loop and summarize it (the default task of :func:`sweep`).

    Returns
    -------
    dict
        The case's fields, then ``converged`` (final error below 0.01, 0.05
        for the unicycle), ``final_error``, ``min_clearance``,
        ``tau_reached_T`` [s] (None: never), ``tube_violation`` (max ``V - d`` once in the
        tube), ``fallbacks``, ``active_fraction`` (samples where the CLF row
        was active), ``rhs_calls``, ``samples``, ``success`` and
        ``wall_time`` [s], the only field that differs between runs.
    """
    import numpy as np

    from ..sim.continuous import simulate

    sc = case.scenario()
    ctrl = case.controller()
    t_final = sc.t_final if case.t_final is None else case.t_final
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # x0 outside the tube is legitimate (Fig. 3)
        traj = simulate(ctrl, sc.x0, t_final)
    tol = 0.05 if "unicycle" in case.system else 0.01
    return dict(
        converged=bool(traj.final_error < tol),
        final_error=float(traj.final_error),
        min_clearance=float(traj.min_clearance),
        tau_reached_T=_finite_or_none(traj.time_tau_reached()),
        tube_violation=float(traj.tube_violation()),
        fallbacks=int(traj.fallback_count),
        active_fraction=float(np.mean(traj.status == "modified")),
        rhs_calls=int(traj.rhs_calls),
        samples=int(len(traj.t)),
        success=bool(traj.success),
        wall_time=float(traj.wall_time),
    )


def _finite_or_none(v: float) -> float | None:
    """``v``, or None for ``nan`` ("never"), so that results compare equal and serialize to JSON."""
    return None if math.isnan(v) else float(v)


def _run(task: Callable[[Case], dict], case: Case) -> dict:
    """Run ``task(case)`` and return the case's fields and the task's dict (or the error)."""
    out = asdict(case)
    try:
        out.update(task(case))
        out["error"] = None
    except Exception as exc:  # a failing case is reported, the sweep goes on
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out


# ---------------------------------------------------------------------------
# Executors
# ---------------------------------------------------------------------------
def _dask_client(scheduler: str):
    try:
        from distributed import Client
    except ImportError:
        raise ExtraNotInstalledError(
            f"scheduler={scheduler!r} needs dask.distributed, which is not installed: {_DASK_EXTRA}"
        ) from None
    return Client(scheduler)


def _resolve(executor, client, scheduler, workers):
    """``(executor or None for in-process, cleanup callable)``."""
    given = [
        name
        for name, v in (("executor", executor), ("client", client), ("scheduler", scheduler))
        if v is not None
    ]
    if len(given) > 1:
        raise InvalidArgumentError(
            f"give at most one of executor, client and scheduler, got {', '.join(given)}"
        )
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InvalidArgumentError(f"workers must be a positive integer or None, got {workers!r}")
    if executor is not None and not isinstance(executor, cf.Executor):
        if hasattr(executor, "get_executor"):  # a dask.distributed.Client given as the executor
            client, executor = executor, None
        else:
            raise InvalidArgumentError(
                "executor must be a concurrent.futures.Executor or a dask.distributed.Client, "
                f"got {type(executor).__name__}"
            )
    if executor is not None:
        return executor, lambda: None
    if client is not None:
        if not hasattr(client, "get_executor"):
            raise InvalidArgumentError(
                f"client must be a dask.distributed.Client, got {type(client).__name__}"
            )
        return client.get_executor(), lambda: None
    if scheduler is not None:
        if not isinstance(scheduler, str) or "://" not in scheduler:
            raise InvalidArgumentError(
                f"scheduler must be a Dask scheduler address such as 'tcp://HOST:PORT', got {scheduler!r}"
            )
        cl = _dask_client(scheduler)
        return cl.get_executor(), cl.close
    if workers == 1:
        return None, lambda: None
    pool = cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1)
    return pool, lambda: pool.shutdown(wait=True)


def sweep(
    scenes: Iterable = ("paper",),
    systems: Iterable[str] = ("double_integrator",),
    backends: Iterable[str | None] | None = None,
    *,
    t_final: float | None = None,
    nominal: str = "naive",
    task: Callable[[Case], dict] | None = None,
    executor=None,
    client=None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> list[dict]:
    """Run every case of ``scenes x systems x backends`` and return one dict per case, in grid order.

    Parameters
    ----------
    scenes : iterable of "paper" or int
        The paper's scene and/or seeds of :func:`mininav.scenarios.random_scene`.
    systems : iterable of str
        ``"double_integrator"`` and/or ``"extended_unicycle"``.
    backends : iterable of str or None, optional
        QP backends (None in the list: the explicit law); default every
        installed backend, :func:`mininav.available_solvers`.
    t_final : float, optional
        Horizon of every simulation [s]; default each scene's own.
    nominal : {"naive", "explicit"}
        The nominal the filter wraps.
    task : callable, optional
        ``task(case) -> dict``, run once per case; default :func:`run_case`.
        It must be picklable (a module-level function or a
        :func:`functools.partial` of one) for process pools and Dask.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Where the tasks run; it is not shut down.
    client : dask.distributed.Client, optional
        Run on this Dask cluster.
    scheduler : str, optional
        A Dask scheduler address ``"tcp://HOST:PORT"``: connect, run, disconnect
        (needs the ``dask`` extra).
    workers : int, optional
        Size of the default local :class:`~concurrent.futures.ProcessPoolExecutor`
        (default: the CPU count); ``workers=1`` runs the cases in this process.
    progress : bool or None
        A progress bar on stderr, one step per case as it finishes (on a pool or Dask too): True
        draws it, False does not, None (default) draws it when stderr is a terminal.

    Returns
    -------
    list of dict
        The case's fields (``scene``, ``system``, ``backend``, ``t_final``,
        ``nominal``), the task's fields, and ``error`` (None, or the
        exception a case raised: one failing case does not stop the sweep).
    """
    grid = cases(scenes, systems, backends, t_final=t_final, nominal=nominal)
    return run_cases(
        grid,
        task=task,
        executor=executor,
        client=client,
        scheduler=scheduler,
        workers=workers,
        progress=progress,
    )


def run_cases(
    grid: list,
    *,
    task=None,
    executor=None,
    client=None,
    scheduler=None,
    workers=None,
    progress: bool | None = None,
    label: str = "sweep",
    bar=None,
) -> list[dict]:
    """Run ``task`` on each :class:`Case` of ``grid`` (see :func:`sweep`); results in ``grid``'s order.

    Any frozen dataclass with a ``label`` serves as a case (:class:`mininav.tools.tune.Candidate`, say).
    ``bar``: a progress bar of the caller's (:func:`mininav.tools.tune.tune` keeps one over its
    stages), advanced once per case and left open; else one of ``len(grid)`` steps, labelled
    ``label``, drawn as ``progress`` says (:func:`sweep`).
    """
    enabled = check_progress(progress)
    task = run_case if task is None else task
    if not callable(task):
        raise InvalidArgumentError(f"task must be a callable task(case) -> dict, got {type(task).__name__}")
    ex, cleanup = _resolve(executor, client, scheduler, workers)
    own = bar is None
    if own:
        bar = progress_bar(len(grid), label, enabled, unit="case")
    results: list[dict | None] = [None] * len(grid)
    try:
        if ex is None:
            for i, case in enumerate(grid):
                results[i] = _run(task, case)
                bar.set_postfix_str(case.label, refresh=False)
                bar.update()
        else:
            futures = {ex.submit(_run, task, case): i for i, case in enumerate(grid)}
            for fut in cf.as_completed(futures):
                i = futures[fut]
                results[i] = fut.result()
                bar.set_postfix_str(grid[i].label, refresh=False)
                bar.update()
    finally:
        if own:
            bar.close()
        cleanup()
    return results  # type: ignore[return-value]
