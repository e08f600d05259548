"""mininav bench --integrations: the rows it reports (its times are not asserted anywhere)."""

import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("control")

from mininav.tools.bench.integrations import format_rows, run  # noqa: E402


def test_the_rows_measure_what_they_say():
    rows = run(calls=4, blocks=1, sizes=(2,))
    names = [r["integration"] for r in rows]
    assert names == [
        "SafetyFilterWrapper.step",
        "VectorSafetyFilterWrapper.step",
        "shield.output (continuous)",
        "closed.dynamics (continuous)",
        "interconnect([plant, pd, shield]) (continuous)",
        "shield.output (discrete)",
        "closed.dynamics (discrete)",
        "interconnect([plant, pd, shield]) (discrete)",
    ]
    # the state is one where the filter modifies the action: the QP runs in every timed call
    assert all(r["status"] == "modified" for r in rows)
    runs = {r["integration"]: r.get("controller_runs") for r in rows}
    assert runs["shield.output (continuous)"] == runs["closed.dynamics (discrete)"] == 1
    assert runs["interconnect([plant, pd, shield]) (discrete)"] == 3
    for r in rows:
        assert r["integration_us"] > 0 and r["reference_us"] > 0 and r["env_us"] >= 0
    assert len(format_rows(rows).splitlines()) == len(rows) + 1


def test_the_times_are_charged_to_the_work_they_name(monkeypatch):
    """Under a clock that only the controller advances (1 us per outermost call, per row for a batch),
    the rows must find what the bench claims: the reference is one controller call, the integration
    costs as many as it runs (``controller_runs``), and the overhead, the rest, is never negative.
    A timed reset, a reference block that ran more or fewer calls, or an integration answered from a
    cache would each break one of these."""
    import functools
    import types

    from mininav.core.controller import PathFollowingController
    from mininav.tools.bench import integrations

    clock, depth = [0.0], [0]

    def charged(name, method):
        @functools.wraps(method)
        def wrapper(self, *args, **kwargs):
            depth[0] += 1
            try:
                return method(self, *args, **kwargs)
            finally:
                depth[0] -= 1
                if depth[0] == 0:  # the outermost call: a step that calls control is one call
                    clock[0] += 1e-6 * (len(args[1]) if name == "step_batch" else 1)

        return wrapper

    for name in ("step", "control", "step_batch"):
        monkeypatch.setattr(
            PathFollowingController, name, charged(name, getattr(PathFollowingController, name))
        )
    monkeypatch.setattr(integrations, "time", types.SimpleNamespace(perf_counter=lambda: clock[0]))
    rows = integrations.run(calls=4, blocks=1, sizes=(2,))
    for r in rows:
        runs = r.get("controller_runs") or 1
        where = r["integration"]
        assert r["reference_us"] == pytest.approx(1.0, rel=1e-9), where
        assert r["integration_us"] == pytest.approx(runs, rel=1e-9), where
        assert r["overhead_us"] >= -1e-9, where  # the parts add up to no more than the whole
        assert r["reference_us"] + r["env_us"] <= r["integration_us"] + 1e-9, where
