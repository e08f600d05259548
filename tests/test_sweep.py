"""mininav.sweep: the grid in a fixed order, the same results in this process, a pool and Dask."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import pytest

import mininav as mn
from mininav.tools.sweep import Case, cases, run_cases

GRID = dict(scenes=["paper", 2], systems=["double_integrator"], backends=["closed-form", None], t_final=3.0)


def _deterministic(rows):
    """Every field but the wall time (the only one that differs between runs)."""
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


@pytest.fixture(scope="module")
def serial():
    return mn.sweep(**GRID, workers=1)


def test_the_grid_is_scene_major_then_system_then_backend():
    grid = cases(["paper", 3], ["double_integrator", "extended_unicycle"], ["osqp", None])
    assert [(c.scene, c.system, c.backend) for c in grid] == [
        (sc, sy, b)
        for sc in ("paper", 3)
        for sy in ("double_integrator", "extended_unicycle")
        for b in ("osqp", None)
    ]
    assert grid[1].label == "paper/double_integrator/explicit"


def test_serial_results_are_in_grid_order_and_describe_the_runs(serial):
    assert [(r["scene"], r["backend"]) for r in serial] == [
        ("paper", "closed-form"),
        ("paper", None),
        (2, "closed-form"),
        (2, None),
    ]
    for r in serial:
        assert r["error"] is None and r["success"]
        assert r["min_clearance"] > 0.0  # 3 s in, the runs are safe
        assert r["samples"] == 301 and r["t_final"] == 3.0
    # The explicit law never solves a QP; the filtered naive nominal is modified on most samples.
    assert serial[1]["active_fraction"] == 0.0
    assert serial[0]["active_fraction"] > 0.5


def test_the_same_case_gives_the_same_result_as_a_direct_simulation(serial):
    sc = mn.scenarios.paper("double_integrator")
    traj = mn.simulate(sc.controller(solver="closed-form", nominal=sc.nominal()), sc.x0, 3.0)
    assert serial[0]["final_error"] == traj.final_error
    assert serial[0]["min_clearance"] == traj.min_clearance


def test_a_process_pool_gives_the_serial_results(serial):
    assert _deterministic(mn.sweep(**GRID, workers=2)) == _deterministic(serial)


def test_any_executor_gives_the_serial_results(serial):
    with ThreadPoolExecutor(max_workers=2) as ex:
        rows = mn.sweep(**GRID, executor=ex)
    assert _deterministic(rows) == _deterministic(serial)


@pytest.mark.parametrize("processes", [False, True], ids=["threads", "processes"])
def test_a_dask_cluster_gives_the_serial_results(serial, processes, capsys):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=processes, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        capsys.readouterr()
        by_client = mn.sweep(**GRID, client=client, progress=True)  # a step per case as Dask returns it
        err = capsys.readouterr().err
        as_executor = mn.sweep(**GRID, executor=client)
    assert "sweep" in err and "4/4" in err
    assert _deterministic(by_client) == _deterministic(serial)
    assert _deterministic(as_executor) == _deterministic(serial)


def test_a_dask_scheduler_address_gives_the_serial_results(serial):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        rows = mn.sweep(**GRID, scheduler=cluster.scheduler_address)
    assert _deterministic(rows) == _deterministic(serial)


def _flaky(case: Case) -> dict:
    if case.scene == 2:
        raise RuntimeError("boom")
    return {"value": case.system}


def test_a_failing_case_is_reported_and_the_sweep_goes_on():
    rows = run_cases(cases(["paper", 2], ["double_integrator"], [None]), task=_flaky, workers=1)
    assert rows[0]["value"] == "double_integrator" and rows[0]["error"] is None
    assert rows[1]["error"] == "RuntimeError: boom"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(scenes=["paper", -1]), "scenes must hold 'paper' or non-negative integer seeds"),
        (dict(scenes=["fig1"]), "scenes must hold 'paper'"),
        (dict(systems=["bicycle"]), "systems must hold names in"),
        (dict(backends=["gurobi"]), "backends must hold installed solvers"),
        (dict(nominal="greedy"), "nominal must be one of"),
        (dict(t_final=-1.0), "t_final must be a finite number > 0"),
        (dict(backends=[]), "at least one entry"),
        (dict(workers=0), "workers must be a positive integer"),
        (dict(executor=object()), "executor must be a concurrent.futures.Executor"),
        (dict(scheduler="localhost:8786"), "scheduler must be a Dask scheduler address"),
        (dict(workers=1, task=3), "task must be a callable"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, match):
    args = dict(GRID)
    args.update(kwargs)
    with pytest.raises(mn.InvalidArgumentError, match=match):
        mn.sweep(**args)


def test_executor_and_client_are_exclusive():
    with ThreadPoolExecutor(1) as ex, pytest.raises(mn.InvalidArgumentError, match="at most one of executor"):
        mn.sweep(**GRID, executor=ex, scheduler="tcp://127.0.0.1:1")
