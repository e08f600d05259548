"""``mininav bench --motion --quick``: it runs, and its table and JSON say what the docs promise."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import mininav as mn
from mininav.tools.bench.motion import (
    BOX,
    GOAL_TOL,
    MotionScene,
    forest,
    format_motion,
    random_planned,
    run_motion,
    summarize,
)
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
        ("filtered pursuit", "system"),
        ("filtered pursuit", "tuned"),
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
    tuned = [r for r in report["rows"] if r["pair"] == "tuned" and r["method"] in ("explicit", "filtered PD")]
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
    for p in s["per_scene"]:  # the fastest of every mininav row, against the baseline at box 5
        ours = [r for r in rows if r["scene"] == p["scene"] and r["method"] != "cbf-qp" and r["reached"]]
        best = min(ours, key=lambda r: r["t_goal"])
        assert p["fastest"] == best["t_goal"] and p["fastest_method"] == f"{best['method']}, {best['pair']}"
        assert p["ratio"] == pytest.approx(best["t_goal"] / p["baseline"])
    assert s["worst_ratio"] == max(p["ratio"] for p in s["per_scene"]) and s["ratio_goal"] == 0.8


def test_a_scene_where_no_mininav_row_arrives_fails_the_ratio_goal(quick):
    """A scene that meets it, then one where every mininav row failed: the worst is NaN, not the first's."""
    _, report = quick
    failed = [dict(r, scene="copy") for r in report["rows"]]
    for r in failed:
        if r["method"] != "cbf-qp":
            r.update(reached=False, t_goal=math.nan)
    rows = report["rows"] + failed
    s = summarize(rows)
    assert s["per_scene"][0]["ratio"] <= 0.8 and math.isnan(s["per_scene"][1]["ratio"])
    assert math.isnan(s["worst_ratio"])
    tuning = dict(report["tuning"], copy=report["tuning"]["random-0"])
    assert "(goal <= 0.8: NOT met)" in format_motion(dict(report, rows=rows, summary=s, tuning=tuning))


def test_quick_scene_meets_the_goal_with_the_fixed_pair(quick):
    """The issue's per-scene goal on the quick scene: the faster tuned mininav mode is no later than the
    baseline, both tuned modes arrive, safe, in the box and in the tube (checked row by row above)."""
    _, report = quick
    assert report["tuning"]["random-0"]["how"] == "fixed pair"
    assert report["tuning"]["random-0"]["pursuit"]["how"] == "fixed pair"
    for p in report["summary"]["per_scene"]:
        assert p["both_tuned_arrive"]
        assert p["no_later"] and p["no_later_than_peer"], p
        assert p["ratio"] <= 0.8 and p["fastest_method"] == "filtered pursuit, system", p


def test_random_scene_keeps_its_circles_start_and_goal_with_a_planned_path():
    sc = mn.scenarios.random_scene(1)
    scene = random_planned(1)
    np.testing.assert_array_equal(scene.obstacles.centers, sc.obstacles.centers)
    np.testing.assert_array_equal(scene.x0, sc.x0)
    np.testing.assert_allclose(scene.path.start, sc.path.start, atol=1e-12)
    np.testing.assert_allclose(scene.path.endpoint, sc.path.endpoint, atol=1e-12)
    assert scene.obstacles.path_clearance(scene.path).clearance >= 0.2 - 1e-9
    for seed in (0, 1, 2):  # the scene's own polyline is a random walk 1.4 to 1.8 times the straight line
        own = mn.scenarios.random_scene(seed).path
        straight = np.linalg.norm(own.endpoint - own.start)
        assert 1.35 <= own.length / straight <= 1.85
        assert random_planned(seed).path.length < own.length


def test_a_negative_scene_count_is_refused(capsys):
    assert main(["bench", "--motion", "--scenes", "-1", "--no-progress"]) == 2
    assert "--scenes must be >= 0, got -1" in capsys.readouterr().err


@pytest.mark.slow
def test_unseen_scenes_meet_the_per_scene_goal_with_mn_tune():
    """Seed 3 of each random kind is not in the README's table (seeds 0-2): the goal holds there too."""
    report = run_motion(progress=False, scenes=[random_planned(3), forest(3)])
    assert [p["scene"] for p in report["summary"]["per_scene"]] == ["random-3", "forest-3"]
    for p in report["summary"]["per_scene"]:
        assert p["both_tuned_arrive"] and p["no_later"], p
        assert p["ratio"] <= 0.8, p  # issue 21: the fastest mode in at most 0.8 of the baseline's time
    for r in report["rows"]:
        if r["method"] != "cbf-qp":
            assert r["min_clearance"] > 0.0 and r["tube"] is True and r["max_u"] <= BOX + 1e-9


@pytest.mark.slow
def test_on_the_scenes_own_polyline_the_baseline_is_sooner_even_when_it_barely_detours():
    """tuning.md's table and motion.md's call: on random_scene 0 (own polyline 1.80 times the straight
    line), 6 and 8 (1.15 and 1.14) mininav, tuned on that polyline, is later than the baseline (the
    corners cost time too)."""
    own = []
    for seed in (0, 6, 8):
        sc = mn.scenarios.random_scene(seed)
        own.append(MotionScene(f"own-{seed}", sc.obstacles, sc.path, sc.x0, 60.0))
    report = run_motion(progress=False, scenes=own)
    expected = [(8.05, 5.21), (6.35, 4.79), (6.88, 6.11)]
    for p, (mine, base) in zip(report["summary"]["per_scene"], expected, strict=True):
        assert p["both_tuned_arrive"] and not p["no_later"], p
        assert p["best_tuned"] == pytest.approx(mine, abs=0.005)
        assert p["baseline"] == pytest.approx(base, abs=0.005)
