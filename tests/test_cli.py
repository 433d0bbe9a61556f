"""The console script."""

from __future__ import annotations

import base64
import json
import math
import os
import re
import subprocess
import sys

import pytest

from armfuzzy.cli import build_parser, main

SUBCOMMANDS = sorted(build_parser()._subparsers._group_actions[0].choices)  # noqa: SLF001


@pytest.mark.parametrize("sub", [None, *SUBCOMMANDS])
def test_help(sub, capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"] if sub is None else [sub, "--help"])
    assert info.value.code == 0
    assert "usage:" in capsys.readouterr().out


def _strict(text: str):
    """json.loads that refuses NaN / Infinity (Python's json accepts them by default)."""

    def refuse(name):
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def _page_commands(html: str) -> list[dict]:
    """The meshcat commands an exported page replays (msgpack in data: URLs)."""
    import umsgpack

    commands = html.split("var viewer = new MeshCat.Viewer", 1)[1]
    blobs = re.findall(r'fetch\("data:[^;]*;base64,([^"]+)"\)', commands)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


FINITE_INDICES = ("itae", "iae", "ise", "rmse", "peak_error", "control_effort", "chattering")
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_reproduce_quick_writes_every_output(tmp_path):
    from armfuzzy.control.controllers import CONTROLLERS
    from armfuzzy.control.gains import load_gains
    from armfuzzy.report.reproduce import _COMPARISON_FIGURES, _FIGURES
    from armfuzzy.studies.scenarios import THESIS_SCENARIOS as SCENARIOS

    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--quiet"]) == 0
    summary = _strict((tmp_path / "summary.json").read_text())

    # every controller on every scenario, with its indices
    indices = summary["closed_loop"]["indices"]
    assert set(indices) == set(SCENARIOS)
    for scenario, rows in indices.items():
        assert set(rows) == set(CONTROLLERS), scenario
        for controller, idx in rows.items():
            where = f"{controller} on {scenario}"
            for name in FINITE_INDICES:
                assert isinstance(idx[name], float) and math.isfinite(idx[name]), (where, name)
                assert idx[name] >= 0, (where, name)
            assert idx["itae"] > 0, where
            assert len(idx["itae_per_joint"]) == 3
            assert sum(idx["itae_per_joint"]) == pytest.approx(idx["itae"], rel=1e-12)
            # null: still outside the band at the end of the (2 s, quick) run
            settle = idx["settling_time"]
            assert settle is None or 0.0 <= settle <= 2.0, (where, settle)
    # the quick pick-and-place has not settled: strict JSON must have written null there
    assert any(r["settling_time"] is None for r in indices["pick-and-place"].values())
    assert summary["closed_loop"]["table5_2"]["armfuzzy"] == {
        c: indices["disturbance-1"][c]["itae"] for c in CONTROLLERS
    }

    # PSO: one gains file per tuned controller, loadable, strict, and what the summary says
    pso = summary["pso"]
    for name in ("afsmc", "fsmc", "smc"):
        path = tmp_path / f"pso_gains_{name}.json"
        doc = _strict(path.read_text())
        assert doc["controller"] == name and doc["interrupted"] is False
        assert doc["iterations_completed"] == pso["settings"]["iters"]
        assert load_gains(path, name) == pso[name]["best_gains"] == doc["gains"]
        assert doc["best_cost"] == pso[name]["best_cost"] and math.isfinite(doc["best_cost"])
        assert len(doc["cost_history"]) == pso["settings"]["iters"]
        assert pso[name]["itae_tuned"] == pytest.approx(doc["best_cost"], rel=1e-9)

    # one self-contained comparison page per scenario, with the three sliding controllers
    assert summary["closed_loop"]["animations"] == [f"animation_{s}.html" for s in SCENARIOS]
    for scenario in SCENARIOS:
        html = (tmp_path / f"animation_{scenario}.html").read_text()
        assert "<script src=" not in html and "MeshCat.Viewer" in html
        commands = _page_commands(html)
        arms = {
            c["path"].split("/")[3]
            for c in commands
            if c.get("path", "").startswith("/meshcat/armfuzzy/")
        }
        assert arms == {"smc", "fsmc", "afsmc"}, scenario
        assert sum(c["type"] == "set_animation" for c in commands) == 1

    # every figure named by the reproduction, as a real PNG
    figures = ["fig3_3-3_5_open_loop.png", "table5_2_itae.png", "fig2_1_smc_chattering.png"]
    figures += ["fig2_2_smc_phase_portrait.png", "appendixA_pso_convergence.png"]
    figures += ["appendixA_pso_tuned_comparison.png", "fig4_5_fsmc_surface.png"]
    figures += [f"fig{f}_{s}_comparison.png" for s, f in _COMPARISON_FIGURES.items()]
    for (scenario, ctrl), numbers in _FIGURES.items():
        kinds = ("tracking", "xy_path", "torque", "error")
        figures += [
            f"fig{n}_{ctrl}_{scenario}_{k}.png" for n, k in zip(numbers, kinds) if n is not None
        ]
    for name in figures:
        data = (tmp_path / name).read_bytes()
        assert data[:8] == PNG and len(data) > 10_000, name
    assert sorted(tmp_path.glob("*.tmp")) == [] and sorted(tmp_path.glob(".*")) == []


def test_simulate_json_is_strict_with_null_for_a_settling_time_never_reached(tmp_path, capsys):
    weak = tmp_path / "weak.json"  # PID this weak never brings the arm within 0.01 rad
    weak.write_text(json.dumps({"controller": "pid", "gains": {"kp": 1, "ki": 0, "kd": 1}}))
    argv = ["simulate", "--controller", "pid", "--scenario", "high-speed", "--gains", str(weak)]
    assert main([*argv, "--json"]) == 0
    out = capsys.readouterr().out
    assert "Infinity" not in out and "NaN" not in out
    doc = _strict(out)
    assert doc["indices"]["settling_time"] is None
    assert math.isfinite(doc["indices"]["itae"]) and doc["indices"]["itae"] > 1


def test_compare_json_is_strict_and_applies_gains(tmp_path, capsys):
    weak = tmp_path / "weak.json"
    weak.write_text(json.dumps({"controller": "pid", "gains": {"kp": 1, "ki": 0, "kd": 1}}))
    plot = tmp_path / "c.png"
    argv = ["compare", "--scenario", "high-speed", "--plot", str(plot), "--gains", str(weak)]
    assert main([*argv, "--json"]) == 0
    doc = _strict(capsys.readouterr().out)
    assert doc["indices"]["pid"]["settling_time"] is None  # the weak gains were applied
    assert doc["indices"]["ctc"]["settling_time"] is not None
    assert doc["plot"] == str(plot) and plot.read_bytes()[:8] == PNG


def test_console_script_from_another_directory(tmp_path):
    """The installed package finds its URDF from any working directory."""
    code = "import armfuzzy; r = armfuzzy.RobotModel(); print(r.n, r.urdf_path.is_file())"
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": ""},
        check=True,
    )
    assert out.stdout.split() == ["3", "True"]


def test_verify_command(tmp_path):
    assert main(["verify", "--out", str(tmp_path), "--duration", "1"]) == 0
    summary = _strict((tmp_path / "open_loop_verification.json").read_text())
    assert set(summary) == {"tau=0", "tau1=+20", "tau1=-20"}
    assert (tmp_path / "open_loop_verification.png").stat().st_size > 10_000
