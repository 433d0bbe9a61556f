"""`import armfuzzy` in a fresh interpreter, beside the imports it cannot avoid (numpy and
pinocchio) in the same run: scipy.interpolate is loaded only by sampled references, numba at
the first kernel call (goal, issue 14: <= 0.4 s)."""

from __future__ import annotations

import subprocess
import sys

import pytest

_TIMER = "import time; t = time.perf_counter(); {stmt}; print(time.perf_counter() - t)"


def _import_time(stmt: str) -> float:
    out = subprocess.run(
        [sys.executable, "-c", _TIMER.format(stmt=stmt)], capture_output=True, text=True, check=True
    )
    return float(out.stdout)


@pytest.mark.benchmark(group="import time (fresh interpreter)")
@pytest.mark.parametrize(
    "stmt", ["import numpy, pinocchio", "import armfuzzy"], ids=["numpy+pinocchio", "armfuzzy"]
)
def test_import_time(benchmark, stmt):
    # What `import armfuzzy` leaves unloaded is tests/test_fused_paths.py's to check.
    seconds = benchmark.pedantic(_import_time, (stmt,), rounds=3, iterations=1)
    assert seconds > 0
