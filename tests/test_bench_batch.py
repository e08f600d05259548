"""``mininav bench --batch``: the rows and the flag (issue 12, item 5)."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from mininav.tools.bench import add_arguments
from mininav.tools.bench.batch import format_rows, run


def test_bench_batch_rows_and_table():
    rows = run(sizes=(50,), designed=False)
    assert len(rows) == 4
    assert {(r["system"], r["mode"]) for r in rows} == {
        (s, m) for s in ("double_integrator", "extended_unicycle") for m in ("explicit", "filtered")
    }
    # Times are measured, not asserted (they belong to `mininav bench --batch`): a timed bound here
    # failed CI on a loaded machine (0.74 against 0.75). What the rows promise is that each is a
    # measurement: positive rates and a finite positive ratio; the next test checks the pairing on
    # known rates.
    assert all(r["rate"] > 0 and r["floor"] > 0 and np.isfinite(r["ratio"]) and r["ratio"] > 0 for r in rows)
    table = format_rows(rows)
    assert "robot-steps/s" in table and "time/floor" in table


def test_bench_batch_pairs_each_row_with_its_own_floor(monkeypatch):
    """Against known rates (an independent reference): each system's floor has its state size, each
    mode its own loop, and the ratio is the time per robot-step over the floor's (> 1 when slower)."""
    from mininav.tools.bench import batch

    floors = {4: 1000.0, 5: 800.0}
    rates = {
        ("double_integrator", False): 500.0,
        ("double_integrator", True): 250.0,
        ("extended_unicycle", False): 400.0,
        ("extended_unicycle", True): 100.0,
    }
    monkeypatch.setattr(batch, "floor_rate", lambda N, n=4, seed=0: floors[n])
    monkeypatch.setattr(batch, "batch_rate", lambda name, filtered, N, seed=0: rates[name, filtered])
    rows = {(r["system"], r["mode"]): r for r in batch.run(sizes=(7,), designed=False, progress=False)}
    expected_ratio = {  # seconds per robot-step, ours over the floor's
        ("double_integrator", "explicit"): (1 / 500.0) / (1 / 1000.0),
        ("double_integrator", "filtered"): (1 / 250.0) / (1 / 1000.0),
        ("extended_unicycle", "explicit"): (1 / 400.0) / (1 / 800.0),
        ("extended_unicycle", "filtered"): (1 / 100.0) / (1 / 800.0),
    }
    for key, ratio in expected_ratio.items():
        assert rows[key]["N"] == 7
        assert rows[key]["ratio"] == pytest.approx(ratio, rel=1e-12)
    # slower loops have larger ratios, in the order of their times
    order = sorted(rows, key=lambda k: rows[k]["ratio"])
    assert order[-1] == ("extended_unicycle", "filtered") and order[0] == ("double_integrator", "explicit")


def test_bench_batch_flag():
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert parser.parse_args(["--batch"]).batch and not parser.parse_args([]).batch
