"""Threads: one stdout guard (mininav/solvers/quiet.py), installed once; no solve rebinds sys.stdout.

osqp 1.1 prints "Polishing not needed" to sys.stdout even with verbose=False.  The backends used
to swap sys.stdout for a sink around every solve: four threads of solves interleaved their
save/restore and left the process writing into the sink.
"""

from __future__ import annotations

import io
import sys
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import mininav as mn
from mininav.solvers import make_backend
from mininav.solvers.quiet import StdoutGuard, muted

POLISH = "Polishing not needed"


def _solve_many(backend, n, seed, errors):
    rng = np.random.default_rng(seed)
    G = np.zeros((1, 2))
    try:
        for _ in range(n):
            a = rng.normal(size=2)
            G[0] = a / np.linalg.norm(a)
            res = backend.solve(rng.normal(size=2), G, np.array([rng.normal()]))
            assert res.ok, res.status
    except BaseException as exc:  # pragma: no cover - reported below
        errors.append(exc)


def _hammer(solver: str, threads: int = 4, n: int = 500) -> None:
    errors: list = []
    backends = [make_backend(solver, np.eye(2), 1) for _ in range(threads)]
    workers = [threading.Thread(target=_solve_many, args=(b, n, i, errors)) for i, b in enumerate(backends)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert not errors, errors


@pytest.mark.parametrize("solver", ["osqp", "qpsolvers:osqp"])
def test_threads_of_osqp_solves_leave_stdout_working(solver, capsys):
    if solver not in mn.available_solvers():
        pytest.skip(f"{solver} not installed")
    before = sys.stdout
    _hammer(solver)
    assert sys.stdout is before or isinstance(sys.stdout, StdoutGuard)
    print("still here")
    out = capsys.readouterr().out
    assert "still here" in out
    assert POLISH not in out


def test_no_solve_rebinds_sys_stdout():
    """After the first muted solve the guard stays put: 4 threads x 300 solves never rebind sys.stdout."""
    backend = make_backend("osqp", np.eye(2), 1)
    _solve_many(backend, 1, 0, [])  # installs the guard around whatever sys.stdout is now, if needed
    guard = sys.stdout
    assert isinstance(guard, StdoutGuard)
    seen = set()
    stop = threading.Event()

    def watch():
        while not stop.is_set():
            seen.add(id(sys.stdout))

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        _hammer("osqp", n=300)
    finally:
        stop.set()
        watcher.join()
    assert seen == {id(guard)}
    assert sys.stdout is guard


def test_mute_is_per_thread():
    """A muted thread's writes are dropped; another thread's, at the same time, are not."""
    buf = io.StringIO()
    guard = StdoutGuard(buf)
    inside, release = threading.Event(), threading.Event()

    def muted_writer():
        with muted():
            guard.write("hidden\n")
            inside.set()
            release.wait(5)
            guard.write("hidden too\n")

    t = threading.Thread(target=muted_writer)
    t.start()
    inside.wait(5)
    guard.write("shown\n")
    release.set()
    t.join()
    guard.write("shown again\n")
    assert buf.getvalue() == "shown\nshown again\n"


def test_a_user_replacing_sys_stdout_keeps_working():
    """The user's own stream, set after import: their prints arrive, osqp's line does not, nothing crashes."""
    saved = sys.stdout
    mine = io.StringIO()
    sys.stdout = mine
    try:
        backend = make_backend("osqp", np.eye(2), 1)
        _solve_many(backend, 50, 1, [])
        print("mine")
        sys.stdout.flush()
    finally:
        sys.stdout = saved
    assert mine.getvalue() == "mine\n"
    assert "mine" not in getattr(saved, "getvalue", lambda: "")()


def test_a_threaded_sweep_with_osqp_keeps_stdout(capsys):
    """mn.sweep on a ThreadPoolExecutor: the results match the serial ones, and print still works."""
    grid = dict(scenes=["paper", 1], systems=["double_integrator"], backends=["osqp"], t_final=3.0)
    serial = mn.sweep(**grid, workers=1)
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = mn.sweep(**grid, executor=pool)
    print("after the sweep")
    out = capsys.readouterr().out
    assert "after the sweep" in out
    assert POLISH not in out
    strip = [{k: v for k, v in r.items() if k != "wall_time"} for r in serial]
    assert [{k: v for k, v in r.items() if k != "wall_time"} for r in threaded] == strip
    assert all(r["error"] is None for r in threaded)
