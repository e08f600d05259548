"""mininav bench: the report's structure and correctness (no test asserts a time)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import mininav as mn
from mininav import bench
from mininav.tools.bench.measure import batch_rate, level_cost, record_stream
from mininav.tools.bench.raw import native_replay
from mininav.tools.bench.recording import recording_filter
from mininav.tools.cli import main

INSTALLED = mn.available_solvers()
NATIVE = [s for s in ("osqp", "clarabel", "daqp") if s in INSTALLED]
BACKENDS = ["closed-form"] + NATIVE


@pytest.fixture(scope="module")
def report():
    return bench.run_bench(quick=True, random_scenes=1, backends=BACKENDS, progress=False, targets=False)


def test_every_system_and_backend_has_a_summary_row(report):
    rows = {(r["system"], r["backend"]) for r in report["summary"]}
    for system in ("double_integrator", "extended_unicycle"):
        for b in ["explicit"] + BACKENDS:
            assert (system, b) in rows
    assert report["errors"] == []
    assert report["scenes"] == ["paper", "0"]


def test_every_backend_solved_the_identical_stream(report):
    for system in ("double_integrator", "extended_unicycle"):
        rows = [r for r in report["summary"] if r["system"] == system and r["backend"] != "explicit"]
        assert len({r["solved"] for r in rows}) == 1 and rows[0]["solved"] > 0
        assert len({r["qps"] for r in rows}) == 1


def test_answers_hold_the_row_and_match_the_exact_projection(report):
    for r in report["summary"]:
        if r["backend"] == "explicit":
            assert r["solve"]["n"] == 0 and r["step"]["n"] > 0
            continue
        assert r["failures"] == 0 and r["fallbacks"] == 0
        assert r["max_violation"] <= 1e-8
        assert r["max_deviation"] <= 1e-6  # the agreement the filter promises (1e-5 relative)
        if r["backend"] == "closed-form":
            assert r["max_deviation"] == 0.0  # it is the reference
        else:
            assert r["max_violation_solver"] <= 1e-6


def test_latency_fields_and_ratios_are_present(report):
    for r in report["summary"]:
        assert r["step"]["median_us"] > 0 and r["step"]["p99_us"] >= r["step"]["median_us"]
        if r["backend"] == "explicit":
            continue
        assert r["solve"]["n"] == r["solved"] * report["profile"]["reps"]
        assert r["raw"]["n"] == r["solve"]["n"]
        assert r["ratio"] == pytest.approx(r["solve"]["median_us"] / r["raw"]["median_us"])
        assert r["raw_kind"].startswith("native " if r["backend"] in NATIVE else "closed-form")
    sims = [r for r in report["summary"] if r["sim_wall_time"] is not None]
    assert {r["backend"] for r in sims} == {"explicit", *BACKENDS}


def test_the_report_is_json_with_versions_and_machine(report):
    text = json.dumps({k: v for k, v in report.items() if not k.startswith("_")})
    back = json.loads(text)
    assert back["versions"]["numpy"] == np.__version__
    assert back["versions"]["mininav"] is not None
    assert back["machine"]["cpu_count"] >= 1 and back["machine"]["python"]
    assert len(back["cases"]) == 2 * 2 * (1 + len(BACKENDS))


def test_the_table_lists_every_backend(report):
    table = bench.format_table(report)
    for b in ["explicit"] + BACKENDS:
        assert f"\n{b} " in table
    assert "f/raw" in table and "double_integrator" in table


@pytest.mark.parametrize("solver", NATIVE)
def test_the_raw_baseline_solves_the_identical_qps(solver):
    stream = record_stream("paper", "double_integrator", 10.0, 40)
    filt = mn.scenarios.paper("double_integrator").controller(solver=solver).filter
    recorder = recording_filter(filt)
    assert f"recording:{solver}" in mn.available_solvers()
    try:
        for s in stream:
            recorder.filter_prepared(*s[3])
    finally:
        records = recorder.backend.stop()
    assert f"recording:{solver}" not in mn.available_solvers()
    assert len(records) == sum(s[5] == "modified" for s in stream) > 0
    fn, args, kind = native_replay(filt, records, [])
    assert kind.startswith("native")
    for (_, y), a in zip(records, args, strict=True):
        out = fn(*a)
        x = out[0] if isinstance(out, tuple) else out.x
        np.testing.assert_allclose(np.asarray(x)[:2], y, rtol=1e-6, atol=1e-8)


def test_targets_cover_the_issue(monkeypatch):
    # The sampled design's measurements at a smaller size (tests/test_bench_sampled.py checks them).
    sampled_hot = bench.sampled_hot_path_ratios
    monkeypatch.setattr(bench, "sampled_hot_path_ratios", lambda t, n: sampled_hot(t, 20, blocks=3))
    monkeypatch.setitem(bench._QUICK, "sampled_batch", dict(sizes=(8,), t_final=0.5, repeats=1))
    fleet = bench.fleet_step_ms
    monkeypatch.setattr(bench, "fleet_step_ms", lambda: fleet(8, warm=0.5, reps=3))
    report = bench.run_bench(
        quick=True, random_scenes=0, backends=["closed-form", "osqp", "clarabel"], progress=False
    )
    labels = " | ".join(t["target"] for t in report["targets"])
    for key in (
        "step solving a QP, closed-form",
        "step solving a QP, osqp",
        "filter/raw, osqp",
        "filter/raw, clarabel",
        "closed-form filter call",
        "100 s DI sim",
        "filter_batch",
        "exact d, double_integrator",
        "exact d, extended_unicycle",
        "ctrl.step / raw OSQP, osqp",
        "ctrl.step / raw OSQP, closed-form",
        "MinimallyInvasiveFilter.solve / raw OSQP, closed-form",
        # The sampled design users run (issue 20): measured in --quick too, met or not.
        "ctrl.step / raw OSQP, osqp, dt=0.05 |u_i|<=5",
        "ctrl.step / raw OSQP, closed-form, dt=0.05 |u_i|<=5",
        "ctrl.step / raw OSQP, explicit, dt=0.05 |u_i|<=5",
        "simulate_batch time / numpy floor's, explicit, dt=0.05 |u_i|<=5",
        # What checking a user's pair adds to a controller's construction, per system.
        "check_certificate, double_integrator's pair [ms]",
        "check_certificate, unicycle's pair [ms]",
        "check_certificate, extended_unicycle's pair [ms]",
        # A fleet's array step (issue 22: 128 robots in under 5 ms; 8 here).
        "fleet step, 8 swap robots, array step [ms]",
    ):
        assert key in labels
    # The check measured is the full one a user's pair gets, and the shipped pairs pass it.
    cc = report["extra"]["check_cost"]
    assert all(c["ok"] and c["states"] == 50 and c["median_ms"] > 0 for c in cc.values()), cc
    for t in report["targets"]:
        # Every target measured, and "met" is the comparison its bound states, recomputed here.
        op, bound = t["bound"].split()
        assert t["value"] is not None and op in ("<=", ">="), t
        assert t["met"] is (t["value"] <= float(bound) if op == "<=" else t["value"] >= float(bound)), t
    # The hot path's three goals are the interleaved ratios to the raw OSQP call of the same run.
    hot = report["extra"]["hot_path"]
    assert hot["kind"].startswith("native osqp") and hot["qps"] > 0
    by_label = {t["target"]: t["value"] for t in report["targets"]}
    for key, label in (
        ("step_osqp", "ctrl.step / raw OSQP, osqp (paper DI)"),
        ("step_closed_form", "ctrl.step / raw OSQP, closed-form (paper DI)"),
        ("solve_closed_form", "MinimallyInvasiveFilter.solve / raw OSQP, closed-form (paper DI)"),
    ):
        assert by_label[label] == hot["ratios"][key]
    assert set(hot["median_us"]) == {"raw_osqp", *hot["ratios"]}
    stream = record_stream("paper", "double_integrator", 15.0, 100)
    solving = [s for s in stream if s[5] not in ("unchanged", "vacuous")]
    assert hot["qps"] == len(solving)  # every stream QP that reaches the solver, none other
    sims = report["extra"]["sim_100s"]
    # With the explicit law as the nominal, the filter returns it unchanged: the same closed loop.
    assert sims["osqp_explicit_nominal"]["final_error"] == pytest.approx(
        sims["explicit"]["final_error"], abs=1e-9
    )


def test_filter_batch_throughput_is_measured_on_the_vectorized_path():
    out = batch_rate(500, seed=1)
    for name in ("double_integrator", "extended_unicycle"):
        assert out[name]["vectorized"] and out[name]["n"] == 500 and out[name]["qps_per_s"] > 0
        assert 0 < out[name]["modified"] < 500


def test_the_cost_of_d_is_measured_for_exact_and_sampled_levels():
    out = level_cost(0, circles=(1, 13), points=(45, 720), budget=1e-3)
    for name, exact in (("double_integrator", "RadialLevel"), ("extended_unicycle", "RadialLevel")):
        rows = out[name]
        assert [(r["circles"], r["points_per_circle"]) for r in rows] == [
            (1, 45),
            (1, 720),
            (13, 45),
            (13, 720),
        ]
        assert all(r["exact_class"] == exact for r in rows)
        # Times only (their comparison is the bench's target row, not a timed assert here).
        assert all(np.isfinite(r[k]) and r[k] > 0 for r in rows for k in ("exact_us", "sampled_us")), rows


def test_the_command_line_writes_json_and_a_plot(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    js, png = tmp_path / "bench.json", tmp_path / "lat.png"
    code = main(
        [
            "bench",
            "--quick",
            "--scenes",
            "0",
            "--backends",
            "closed-form,osqp",
            "--no-targets",
            "--no-progress",
            "--json",
            str(js),
            "--plot",
            str(png),
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "closed-form" in out and f"JSON report written to {js}" in out
    data = json.loads(js.read_text())
    assert data["backends"] == ["explicit", "closed-form", "osqp"]
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--workers", "0"], "--workers must be >= 1, got 0"),
        (["--scenes", "-2"], "--scenes must be >= 0, got -2"),
        (["--backends", "nosuch"], "backends must hold installed solvers .* got 'nosuch'"),
        (["--scheduler", "localhost"], "scheduler must be a Dask scheduler address"),
    ],
)
def test_bad_options_name_the_option(argv, match, capsys):
    assert main(["bench", "--quick", "--no-targets", "--no-progress"] + argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("mininav bench: error: ")
    assert re.search(match, err)
