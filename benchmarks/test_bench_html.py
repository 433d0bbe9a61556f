"""Size of the exported HTML page for one and six runs of a mesh robot (UR5, Panda): each mesh
is embedded once and shared by every copy, so six runs cost little more than one."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy.core.errors import ArmfuzzyWarning
from armfuzzy.report.animation import export_html


def _runs(arm, count: int):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmfuzzyWarning)
        q0 = np.clip(np.zeros(arm.n), arm.position_lower, arm.position_upper)
        q0 = np.where(
            np.isfinite(arm.position_lower), 0.5 * (arm.position_lower + arm.position_upper), q0
        )
        res = af.simulate(arm, af.OpenLoop(arm.gravity(q0)), 1.0, q0)
    return {f"run {k + 1}": res for k in range(count)}


@pytest.mark.benchmark(group="HTML export: one and six runs")
@pytest.mark.parametrize("count", [1, 6])
@pytest.mark.parametrize("arm_name", ["ur5", "panda"])
def test_html_size(benchmark, tmp_path, arm_name, count):
    arm = af.robots.load(arm_name)
    runs = _runs(arm, count)
    path = tmp_path / f"{arm_name}_{count}.html"
    benchmark.pedantic(export_html, (runs, path, arm), rounds=1, iterations=1)
    size_mb = path.stat().st_size / 1e6
    benchmark.extra_info["size_mb"] = size_mb
    print(f"\n{arm_name}, {count} run(s): {size_mb:.2f} MB")
    one = _runs(arm, 1)
    single = tmp_path / "single.html"
    export_html(one, single, arm)
    assert path.stat().st_size <= 1.1 * single.stat().st_size
