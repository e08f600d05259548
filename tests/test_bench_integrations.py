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
        assert r["integration_us"] > 0 and r["reference_us"] > 0
        assert r["overhead_us"] == pytest.approx(r["integration_us"] - r["reference_us"] - r["env_us"])
    assert len(format_rows(rows).splitlines()) == len(rows) + 1
