"""The examples/ scripts run (shortened with --quick) and write what they promise."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(script: str, out: Path) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@pytest.mark.slow
def test_ur5_afsmc_payload(tmp_path):
    text = _run("ur5_afsmc_payload.py", tmp_path)
    for name in ("smc", "fsmc", "afsmc"):
        assert f"\n{name}" in "\n" + text
    page = tmp_path / "ur5_afsmc_payload.html"
    assert page.stat().st_size > 1e6 and b"<html" in page.read_bytes()[:2000].lower()


@pytest.mark.slow
def test_custom_controller(tmp_path):
    text = _run("custom_controller.py", tmp_path)
    assert text.startswith("gpd") and "ctc" in text
    assert (tmp_path / "custom_controller.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_tune_own_urdf(tmp_path):
    _run("tune_own_urdf.py", tmp_path)
    doc = json.loads((tmp_path / "fsmc_two_link_gains.json").read_text())
    assert doc["controller"] == "fsmc" and len(doc["gains"]["kp"]) == 2
    assert (tmp_path / "pso_two_link.png").exists() and (tmp_path / "two_link.urdf").exists()
