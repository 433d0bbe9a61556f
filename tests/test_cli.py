"""The console script."""

from __future__ import annotations

import json
import os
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


def test_reproduce_quick_writes_figures_and_summary(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--quiet"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "open_loop_verification" in summary
    assert (tmp_path / "fig3_3-3_5_open_loop.png").stat().st_size > 10_000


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
    summary = json.loads((tmp_path / "open_loop_verification.json").read_text())
    assert set(summary) == {"tau=0", "tau1=+20", "tau1=-20"}
    assert (tmp_path / "open_loop_verification.png").stat().st_size > 10_000
