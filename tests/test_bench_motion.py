"""``mininav bench --motion --quick``: it runs, and its table and JSON say what the docs promise."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mininav.tools.bench.motion import BOX, GOAL_TOL, forest, format_motion
from mininav.tools.cli import main

COLUMNS = [
    "scene",
    "method",
    "pair",
    "reached",
    "t_goal [s]",
    "deadlock",
    "min clearance",
    "max abs(u_i)",
    "V<=d",
]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    path = tmp_path_factory.mktemp("motion") / "motion.json"
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(["bench", "--motion", "--quick", "--no-progress", "--json", str(path)])
    assert rc == 0
    return out.getvalue(), json.loads(path.read_text())


def test_table_has_the_documented_columns(quick):
    text, report = quick
    header = text.splitlines()[0]
    assert [c.strip() for c in header.strip("|").split("|")] == COLUMNS
    assert format_motion(report) in text
    methods = {(r["method"], r["pair"]) for r in report["rows"]}
    assert methods == {
        ("cbf-qp", "box 5"),
        ("cbf-qp", "box 50"),
        ("explicit", "default"),
        ("explicit", "tuned"),
        ("filtered PD", "default"),
        ("filtered PD", "tuned"),
        ("filtered path", "tuned"),
    }


def test_values_are_sane(quick):
    _, report = quick
    for r in report["rows"]:
        assert r["reached"] == math.isfinite(r["t_goal"])
        if r["reached"]:
            assert r["final_error"] < GOAL_TOL
            assert not r["deadlock"]
        assert r["min_clearance"] > 0.0  # every method is safe here, between the samples too
        if r["method"] != "cbf-qp" or r["pair"] == f"box {BOX:g}":
            assert r["max_u"] <= BOX + 1e-9
        if r["method"] == "cbf-qp":
            assert r["tube"] is None and r["max_row_violation"] <= 1e-6
        else:
            assert r["tube"] is True and r["broken"] == []
    tuned = [r for r in report["rows"] if r["pair"] == "tuned" and r["method"] != "filtered path"]
    assert all(r["reached"] for r in tuned)


def test_summary_agrees_with_the_rows(quick):
    _, report = quick
    rows, s = report["rows"], report["summary"]
    for p in s["per_scene"]:
        mine = [r["t_goal"] for r in rows if r["scene"] == p["scene"] and r["pair"] == "tuned"
                and r["method"] in ("explicit", "filtered PD") and r["reached"]]  # fmt: skip
        assert p["best_tuned"] == min(mine)
        base = next(r for r in rows if r["scene"] == p["scene"] and r["pair"] == f"box {BOX:g}")
        assert p["no_later"] == (not base["reached"] or min(mine) <= base["t_goal"] + 1e-9)
    deadlocks = sum(r["deadlock"] for r in rows if r["pair"] == f"box {BOX:g}")
    assert s["baseline_deadlocks"] == deadlocks


def test_forest_path_keeps_its_clearance():
    scene = forest(0)
    assert np.allclose(scene.path.start, [0.0, 0.0]) and np.allclose(scene.path.endpoint, [6.0, 0.0])
    assert scene.obstacles.path_clearance(scene.path).clearance >= 0.2 - 1e-9
    again = forest(0)
    np.testing.assert_array_equal(again.obstacles.centers, scene.obstacles.centers)  # seeded
