"""The robustness campaign (issue 11): the tiny budget's campaign runs, without the adaptation
study, as one timing (what CI's tiny tests cost), beside the same runs through the reference
loops (issue 19: the campaign's per-arm mass and sensor-noise studies run in the compiled tick;
the ratio of the two is the speed-up, the tables are the same). The small and full budgets are
measured with ``armfuzzy robustness --budget small|full`` (docs/studies.md)."""

from __future__ import annotations

import pytest

pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

from armfuzzy.studies.robustness import n_runs, run_campaign  # noqa: E402


@pytest.mark.benchmark(group="robustness")
@pytest.mark.parametrize("loop", ["compiled", "reference"])
def test_tiny_campaign(benchmark, loop, monkeypatch):
    from armfuzzy.sim import compiled

    monkeypatch.setattr(compiled, "ENABLED", loop == "compiled")
    campaign = benchmark.pedantic(
        run_campaign, kwargs={"budget": "tiny", "adaptation": False}, rounds=1, iterations=1
    )
    assert len(campaign.table) == n_runs("tiny")
    benchmark.extra_info["runs"] = len(campaign.table)
