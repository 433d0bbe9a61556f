"""``python -m benchmarks.tick_breakdown`` stays runnable: each piece is called (once, not timed)
with the signatures the loop uses today."""

from __future__ import annotations

import pytest

from benchmarks import tick_breakdown


@pytest.fixture
def once(monkeypatch):
    def call_once(fn, calls: int = 1, repeat: int = 1) -> float:
        fn()
        return 1.0

    monkeypatch.setattr(tick_breakdown, "_cpu_us", call_once)


@pytest.mark.parametrize(("arm", "name"), [("thesis", "afsmc"), ("ur5", "ctc"), ("thesis", "pid")])
def test_breakdown_runs(once, capsys, arm, name):
    tick_breakdown.main(arm, name)
    out = capsys.readouterr().out
    assert "one tick, compiled loop" in out and "baseline: 1 RNEA + 4 ABA" in out


def test_batch_comparison_runs(capsys):
    tick_breakdown.batch(arms=3, repeat=1)
    assert "ratio" in capsys.readouterr().out
