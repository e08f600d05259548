"""``mininav bench --batch``: the rows and the flag (issue 12, item 5)."""

from __future__ import annotations

import argparse

import numpy as np

from mininav.tools.bench import add_arguments
from mininav.tools.bench.batch import format_rows, run


def test_bench_batch_rows_and_table():
    rows = run(sizes=(50,), designed=False)
    assert len(rows) == 4
    assert {(r["system"], r["mode"]) for r in rows} == {
        (s, m) for s in ("double_integrator", "extended_unicycle") for m in ("explicit", "filtered")
    }
    assert all(
        r["rate"] > 0 and r["floor"] > 0 and np.isclose(r["ratio"], r["floor"] / r["rate"]) for r in rows
    )
    table = format_rows(rows)
    assert "robot-steps/s" in table and "time/floor" in table


def test_bench_batch_flag():
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert parser.parse_args(["--batch"]).batch and not parser.parse_args([]).batch
