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
