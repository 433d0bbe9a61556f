"""The robustness campaign (issue 11): the tiny budget's campaign runs, without the adaptation
study, as one timing (what CI's tiny tests cost). The small and full budgets are measured with
``armfuzzy robustness --budget small|full`` (README, "Robustness campaign")."""

from __future__ import annotations

import pytest

pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

from armfuzzy.studies.robustness import n_runs, run_campaign  # noqa: E402


@pytest.mark.benchmark(group="robustness")
def test_tiny_campaign(benchmark):
    campaign = benchmark.pedantic(
        run_campaign, kwargs={"budget": "tiny", "adaptation": False}, rounds=1, iterations=1
    )
    assert len(campaign.table) == n_runs("tiny")
    benchmark.extra_info["runs"] = len(campaign.table)
