"""``mininav bench --swap``: the table of robots swapping places, ours against ORCA on the same seeds."""

from __future__ import annotations

import argparse
import math

import numpy as np

from mininav.tools.bench import swap


def test_the_swap_bench_counts_what_the_runs_did():
    report = swap.run_swap([4], seeds=1)
    ours = report["summary"]["mininav 4"]
    assert ours["runs"] == 1 and ours["errors"] == 0
    assert ours["contacts"] == 0  # the promise: no robot touches another
    row = next(r for r in report["rows"] if r["method"] == "mininav")
    assert row["min_gap"] > 0.0
    assert row["arrived"] + row["deadlocked"] <= 4
    assert row["vectorized"]  # the recommended controllers share one design: one array step
    assert 0.0 < row["control_ms"] <= row["step_ms"]  # the controllers' share of the fleet step
    if ours["complete"]:  # every robot arrived: the makespan is at least the straight line at 2 m/s
        assert ours["makespan"] >= 2 * 5.0 / 2.0
    else:
        assert math.isnan(ours["makespan"])
    text = swap.format_swap(report)
    assert "mininav 4" in text and "ORCA 4" in text


def test_a_robot_that_stands_still_short_of_its_goal_is_deadlocked():
    t = np.linspace(0.0, 10.0, 101)
    Z = np.zeros((2, 101, 2))
    Z[1, :, 0] = t  # robot 1 keeps moving
    dead = swap.deadlocked(t, Z, np.array([False, False]))
    assert dead.tolist() == [True, False]
    assert swap.deadlocked(t, Z, np.array([True, False])).tolist() == [False, False]  # arrived: not stuck


def test_bad_sizes_are_refused(capsys):
    args = argparse.Namespace(swap="8,x", seeds=None, json=None, plot=None)
    assert swap.main(args) == 2
    assert "--swap takes comma-separated robot counts" in capsys.readouterr().err
    args = argparse.Namespace(swap="1", seeds=None, json=None, plot=None)
    assert swap.main(args) == 2


def test_orca_rows_count_robots_in_contact_as_ours_do():
    import pytest

    pytest.importorskip("pyrvo")
    row = swap.run_orca(4, 0)
    assert row["error"] is None and row["method"] == "ORCA"
    assert 0 <= row["contacts"] <= 4  # robots, not pairs
    assert row["contact_pairs"] == 0 or row["contacts"] >= 2  # a pair in contact is two robots
    assert row["arrived"] == 4 and row["makespan"] >= 2 * 5.0 / 2.0  # at most 2 m/s on 10 m


def test_the_ring_option_bends_our_arcs_and_is_checked(capsys):
    import pytest

    from mininav.errors import InvalidArgumentError

    assert swap._scene(4, 0, 0.5).ring == 2.5 and swap._scene(4, 0, None).ring == 3.5  # radius 5
    report = swap.run_swap([4], seeds=1, ring=0.5)
    assert report["ring"] == 0.5 and "arcs 0.5 radius" in swap.format_swap(report)
    tight = next(r for r in report["rows"] if r["method"] == "mininav")
    wide = swap.run_ours(4, 0)
    assert tight["contacts"] == 0 and tight["min_gap"] < wide["min_gap"]  # tighter arcs pass closer
    for bad in (0.0, 1.0, -0.2, True, "0.5"):
        with pytest.raises(InvalidArgumentError, match="--ring"):
            swap.run_swap([4], seeds=1, ring=bad)
    args = argparse.Namespace(swap="4", seeds=1, ring=1.5, json=None, plot=None)
    assert swap.main(args) == 2
    assert "--ring must be a fraction of the radius in (0, 1)" in capsys.readouterr().err


def test_the_fleet_step_target_times_the_array_step_of_a_moving_swap():
    out = swap.fleet_step_ms(6, warm=0.5, reps=4)
    assert out["n"] == 6 and out["reps"] == 4 and out["warm"] == 0.5
    assert 0.0 < out["min_ms"] <= out["median_ms"]
