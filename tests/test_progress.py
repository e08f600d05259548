"""progress= of the long calls: a tqdm bar on stderr with the total, nothing when off, auto follows
stderr's isatty, the same results either way, and a bad value named."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import mininav as mn
from mininav._progress import check_progress


@pytest.fixture(scope="module")
def ctrl():
    return mn.scenarios.paper("double_integrator").controller(solver=None, dt=0.1)


def _X0(n=3):
    sc = mn.scenarios.paper("double_integrator")
    return np.tile(sc.x0, (n, 1)) + 0.01 * np.arange(n)[:, None]


def _same(a, b):
    for name in ("t", "x", "u", "tau", "V", "d", "clearance", "x_final", "tau_final"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.summary.min_clearance, b.summary.min_clearance)


def test_check_progress_follows_isatty_when_none(monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert check_progress(None) is True
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert check_progress(None) is False
    assert check_progress(True) is True and check_progress(False) is False


@pytest.mark.parametrize("bad", ["yes", 1, 0, "auto"])
def test_a_bad_progress_is_refused_naming_it(ctrl, bad):
    with pytest.raises(mn.InvalidArgumentError, match="progress must be True"):
        mn.simulate_batch(ctrl, _X0(), 1.0, 0.1, progress=bad)


def test_simulate_batch_draws_its_steps_on_stderr_only_when_asked(ctrl, capsys):
    on = mn.simulate_batch(ctrl, _X0(), 2.0, 0.1, progress=True)
    err = capsys.readouterr().err
    assert "simulate_batch" in err and "21/21" in err  # 20 holds and the sample at t_final
    off = mn.simulate_batch(ctrl, _X0(), 2.0, 0.1, progress=False)
    assert capsys.readouterr().err == ""
    _same(on, off)


@pytest.mark.parametrize("tty", [True, False])
def test_simulate_batch_auto_follows_stderr_isatty(ctrl, capsys, monkeypatch, tty):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: tty)
    mn.simulate_batch(ctrl, _X0(), 1.0, 0.1)
    err = capsys.readouterr().err
    assert ("11/11" in err) is tty
    if not tty:
        assert err == ""


def test_simulate_batch_with_several_scenes_counts_every_group(ctrl, capsys):
    other = mn.scenarios.paper("double_integrator").controller(solver=None, dt=0.1)
    ctrls = [ctrl, other, ctrl]
    on = mn.simulate_batch(ctrls, _X0(), 1.0, 0.1, progress=True)
    assert "22/22" in capsys.readouterr().err  # two groups of 11 steps
    off = mn.simulate_batch(ctrls, _X0(), 1.0, 0.1, progress=False)
    assert capsys.readouterr().err == ""
    _same(on, off)


def _cheap(case) -> dict:
    """A task that costs nothing: the sweep's own machinery is what is tested."""
    return {"label": case.label}


SWEEP = dict(scenes=["paper", 1, 2], systems=["double_integrator"], backends=[None], task=_cheap)


def test_sweep_draws_one_step_per_case_in_this_process_and_on_a_pool(capsys):
    from concurrent.futures import ThreadPoolExecutor

    serial = mn.sweep(**SWEEP, workers=1, progress=True)
    err = capsys.readouterr().err
    assert "sweep" in err and "3/3" in err
    with ThreadPoolExecutor(2) as ex:
        pooled = mn.sweep(**SWEEP, executor=ex, progress=True)
    assert "3/3" in capsys.readouterr().err
    quiet = mn.sweep(**SWEEP, workers=1, progress=False)
    assert capsys.readouterr().err == ""
    assert serial == pooled == quiet


@pytest.mark.parametrize("tty", [True, False])
def test_sweep_auto_follows_stderr_isatty(capsys, monkeypatch, tty):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: tty)
    mn.sweep(**SWEEP, workers=1)
    err = capsys.readouterr().err
    assert ("3/3" in err) is tty
    if not tty:
        assert err == ""


def test_sweep_and_tune_refuse_a_bad_progress_naming_it():
    with pytest.raises(mn.InvalidArgumentError, match="progress must be True"):
        mn.sweep(**SWEEP, workers=1, progress="yes")
    sc = mn.scenarios.paper("double_integrator")
    with pytest.raises(mn.InvalidArgumentError, match="progress must be True"):
        mn.tune(sc.system, sc.path, sc.obstacles, x0=sc.x0, workers=1, progress="yes")


def test_tune_draws_each_candidate_run_and_the_verification(capsys):
    # A 1 m path keeps the runs short: what is tested is the bar, not the search.
    path = mn.Path(np.array([[0.0, 0.0], [1.0, 0.0]]))
    obstacles = mn.Circles(np.array([[0.5, 1.0]]), np.array([0.2]))
    grid = {"r": (0.0074,), "q_v": (1e-3,), "c": (3000.0,)}
    kw = dict(x0=np.zeros(4), bounds=([-5.0, -5.0], [5.0, 5.0]), grid=grid, refine=0, modes=("explicit",))
    kw.update(t_final=4.5, workers=1)
    on = mn.tune(mn.DoubleIntegrator(), path, obstacles, progress=True, **kw)
    err = capsys.readouterr().err
    assert "tune" in err and "2/2" in err  # the candidate, then its run over the whole horizon
    off = mn.tune(mn.DoubleIntegrator(), path, obstacles, progress=False, **kw)
    assert capsys.readouterr().err == ""
    assert on.candidates == off.candidates
    assert (on.weights, on.c, on.time_to_goal) == (off.weights, off.c, off.time_to_goal)


@pytest.mark.parametrize(
    "mode, module, name",
    [
        ([], "mininav.tools.bench", "run_bench"),
        (["--motion"], "mininav.tools.bench.motion", "run_motion"),
        (["--maps"], "mininav.tools.bench.maps", "run_maps"),
        (["--batch"], "mininav.tools.bench.batch", "run"),
        (["--integrations"], "mininav.tools.bench.integrations", "run"),
    ],
)
def test_every_bench_mode_draws_on_a_terminal_unless_no_progress(monkeypatch, mode, module, name):
    import importlib

    from mininav.tools.cli import main

    seen = []

    class Stop(Exception):
        pass

    def spy(*args, progress="missing", **kwargs):
        seen.append(progress)
        raise Stop

    monkeypatch.setattr(importlib.import_module(module), name, spy)
    for flags in ([], ["--no-progress"]):
        with pytest.raises(Stop):
            main(["bench", *mode, "--quick", *flags])
    assert seen == [None, False]  # None: a bar when stderr is a terminal


def test_bench_motion_draws_one_step_per_scene(capsys):
    from mininav.tools.bench.motion import MotionScene, run_motion

    tiny = MotionScene(
        "tiny",
        mn.Circles(np.array([[0.5, 1.0]]), np.array([0.2])),
        mn.Path(np.array([[0.0, 0.0], [1.0, 0.0]])),
        np.zeros(4),
        2.0,
    )
    on = run_motion(quick=True, progress=True, scenes=[tiny])
    err = capsys.readouterr().err
    assert "bench --motion" in err and "1/1" in err
    off = run_motion(quick=True, progress=False, scenes=[tiny])
    assert capsys.readouterr().err == ""
    keys = ("scene", "method", "pair", "reached", "t_goal", "min_clearance", "max_u")
    np.testing.assert_equal(  # NaN (not reached) equals NaN here
        [[r[k] for k in keys] for r in on["rows"]], [[r[k] for k in keys] for r in off["rows"]]
    )


def test_bench_batch_draws_one_step_per_row(capsys):
    from mininav.tools.bench.batch import run

    rows = run(sizes=(10,), designed=False, progress=True)
    err = capsys.readouterr().err
    assert len(rows) == 4 and "bench --batch" in err and "4/4" in err
    run(sizes=(10,), designed=False, progress=False)
    assert capsys.readouterr().err == ""
