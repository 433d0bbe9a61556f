"""Studies (issue 12): 2,000 short runs on 2 local Dask workers against in-process, the
per-chunk overhead, and peak memory as a study grows.

Goals: 2 workers >= 1.6x in-process on a 2-core machine (cluster start-up excluded: it is paid
once per study, reported separately); peak memory flat in the number of runs (results are
streamed to part files, not held).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("pyarrow")

from armfuzzy.studies.executors import make_executor  # noqa: E402
from armfuzzy.studies.sweep import Study, run_study  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# 2 controllers x 10 disturbance scales x 100 model-error samples = 2,000 runs of 0.25 s on
# the thesis arm, in 20 chunks of 100.
STUDY = Study(
    controllers=("smc", "pid"),
    scenario="disturbance-1",
    duration=0.25,
    grid={"disturbance_scale": [0.25 * k for k in range(1, 11)]},
    random={"model_error": [0.8, 1.2]},
    samples=100,
    chunk_size=100,
    indices=("itae", "rmse", "chattering"),
)


@pytest.fixture(scope="module")
def cluster():
    start = time.perf_counter()
    ex = make_executor(workers=2)
    startup = time.perf_counter() - start
    # Warm the workers (imports, numba JIT, the robot) so the timing is the steady state.
    warm = Study.from_dict({**STUDY.to_dict(), "samples": 2, "chunk_size": 2})
    ex.client.run(lambda: None)
    yield ex, startup, warm
    ex.close()


def test_sweep_2000_runs_in_process_vs_two_workers(benchmark, cluster, tmp_path):
    ex, startup, warm = cluster
    run_study(warm, tmp_path / "warm-here.parquet")
    run_study(warm, tmp_path / "warm-there.parquet", executor=ex)
    here = run_study(STUDY, tmp_path / "here.parquet")

    def on_two_workers():
        out = tmp_path / "there.parquet"
        out.unlink(missing_ok=True)
        return run_study(STUDY, out, executor=ex)

    there = benchmark.pedantic(on_two_workers, rounds=1, iterations=1)
    assert there.n_runs == here.n_runs == 2000
    assert (tmp_path / "here.parquet").read_bytes() == (tmp_path / "there.parquet").read_bytes()
    benchmark.extra_info.update(
        {
            "runs": 2000,
            "in_process_s": round(here.wall_time, 3),
            "two_workers_s": round(there.wall_time, 3),
            "speed_up": round(here.wall_time / there.wall_time, 2),
            "cluster_startup_s": round(startup, 2),
        }
    )


def test_per_chunk_overhead(benchmark, cluster, tmp_path):
    """200 chunks of one 10 ms run: in-process the cost of a chunk (controller, setup, part
    file); on 2 workers the same plus Dask's task round trip, halved by the two workers."""
    ex, _, _ = cluster
    tiny = Study(
        controllers=("pid",),
        duration=0.01,
        grid={"model_error": [1.0] * 200},
        chunk_size=1,
        indices=("itae",),
    )
    run_study(tiny, tmp_path / "warm.parquet", executor=ex)
    here = run_study(tiny, tmp_path / "here.parquet")

    def on_two_workers():
        out = tmp_path / "there.parquet"
        out.unlink(missing_ok=True)
        return run_study(tiny, out, executor=ex)

    there = benchmark.pedantic(on_two_workers, rounds=1, iterations=1)
    benchmark.extra_info.update(
        {
            "chunks": 200,
            "in_process_ms_per_chunk": round(1e3 * here.wall_time / 200, 2),
            "two_workers_ms_per_chunk": round(1e3 * there.wall_time / 200, 2),
        }
    )


_MEMORY = """
import json, resource, sys, tempfile
from pathlib import Path
from armfuzzy.studies.sweep import Study, run_study
samples = int(sys.argv[1])
study = Study(controllers=("pid",), duration=0.02, random={"model_error": [0.8, 1.2]},
              samples=samples, chunk_size=100, indices=("itae", "rmse"))
with tempfile.TemporaryDirectory() as d:
    run_study(study, Path(d) / "r.parquet")
print(json.dumps({"runs": study.n_runs,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def test_peak_memory_flat_as_the_study_grows(benchmark):
    def peaks():
        out = {}
        for samples in (1_000, 10_000):
            proc = subprocess.run(
                [sys.executable, "-c", _MEMORY, str(samples)],
                cwd=ROOT,
                capture_output=True,
                text=True,
                check=True,
            )
            doc = json.loads(proc.stdout.strip().splitlines()[-1])
            out[f"peak_rss_mb_{doc['runs']}_runs"] = round(doc["peak_rss_mb"], 1)
        return out

    stats = benchmark.pedantic(peaks, rounds=1, iterations=1)
    benchmark.extra_info.update(stats)
    small, large = stats.values()
    assert large < small + 100  # 10x the runs, not 10x the memory
