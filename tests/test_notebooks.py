"""The notebooks run top to bottom (shortened runs) and are stored without outputs."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert NOTEBOOKS, "notebooks/ has no notebook"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_and_is_clean(path, tmp_path, monkeypatch):
    nb = json.loads(path.read_text())
    code_cells = [c for c in nb["cells"] if c["cell_type"] == "code"]
    for cell in code_cells:
        assert cell["outputs"] == [] and cell["execution_count"] is None, "store notebooks cleared"
    matplotlib.use("Agg")
    monkeypatch.setenv("ARMFUZZY_QUICK", "1")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__main__"}
    for i, cell in enumerate(code_cells):
        source = "".join(cell["source"])
        exec(compile(source, f"{path.name}[cell {i}]", "exec"), namespace)  # noqa: S102
    figures = list((tmp_path / "notebook-figures").glob("*.png"))
    assert len(figures) >= 30
    assert (tmp_path / "notebook-figures" / "pick_and_place.html").stat().st_size > 1e5
