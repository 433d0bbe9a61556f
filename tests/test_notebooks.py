"""The notebooks run top to bottom (shortened runs) and are stored without outputs; the thesis
notebook reads as a short paper: a section per SPEC §8 row with the thesis's claim, our numbers
(computed and printed by its cells) and why they differ, and every thesis figure named."""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import matplotlib
import pytest

from armfuzzy.report.figures import THESIS_FIGURE_NUMBERS

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
THESIS_NB = Path(__file__).resolve().parents[1] / "notebooks" / "thesis_reproduction.ipynb"

#: SPEC §8, one row per thesis item, as the notebook's section headings start.
SPEC_ROWS = (
    "Fig. 2.1 and 2.2",
    "Fig. 3.3–3.5",
    "Fig. 4.5",
    "Fig. 4.7",
    "Fig. 4.8",
    "Fig. 5.1–5.3",
    "Fig. 5.4–5.6",
    "Fig. 5.7–5.9",
    "Fig. 5.10–5.13",
    "Fig. 5.14–5.16",
    "Fig. 5.17–5.19",
    "Fig. 5.20",
    "Fig. 5.21",
    "Fig. 5.22",
    "Table 5.2",
    "Appendix A",
)
REALISM = "Realism"
CAMPAIGN = "Robustness campaign / does adaptation help?"


def _cells(path: Path) -> list[dict]:
    return json.loads(path.read_text())["cells"]


def _source(cell: dict) -> str:
    return "".join(cell["source"])


def _sections(cells: list[dict]) -> dict[str, list[int]]:
    """Heading (a markdown cell starting "## ") to the indices of its cells, heading included."""
    sections: dict[str, list[int]] = {}
    current = None
    for i, cell in enumerate(cells):
        text = _source(cell)
        if cell["cell_type"] == "markdown" and text.startswith("## "):
            current = text.splitlines()[0][3:].strip()
            assert current not in sections, f"two sections titled {current!r}"
            sections[current] = []
        if current is not None:
            sections[current].append(i)
    return sections


def _row_section(sections: dict[str, list[int]], row: str) -> list[int]:
    matches = [h for h in sections if h.startswith(f"{row}:")]
    assert len(matches) == 1, f"SPEC §8 row {row!r}: sections {matches}"
    return sections[matches[0]]


def test_there_are_notebooks():
    assert NOTEBOOKS, "notebooks/ has no notebook"


def test_every_spec_row_has_claim_numbers_and_reasons():
    cells = _cells(THESIS_NB)
    sections = _sections(cells)
    for row in SPEC_ROWS:
        idx = _row_section(sections, row)
        prose = "\n".join(_source(cells[i]) for i in idx if cells[i]["cell_type"] == "markdown")
        for marker in ("**Thesis.**", "**Here.**", "**Why they differ.**"):
            assert marker in prose, f"{row}: no {marker}"
        why = prose.split("**Why they differ.**", 1)[1]
        assert len(why.split()) >= 20, f"{row}: the reason is a stub"
        code = [_source(cells[i]) for i in idx if cells[i]["cell_type"] == "code"]
        assert code, f"{row}: no code cell"
        # a number computed in the cell, printed (f-string) or shown as a table
        assert any(re.search(r"print\(\s*f?[\"(]|display\(pd\.DataFrame", c) for c in code), row


def test_every_thesis_figure_number_appears_in_the_text():
    text = "\n".join(_source(c) for c in _cells(THESIS_NB) if c["cell_type"] == "markdown")
    missing = [n for n in THESIS_FIGURE_NUMBERS if not re.search(rf"(?<![\d.]){n}(?!\d)", text)]
    assert missing == []


def test_realism_section_runs_the_comparison_and_types_no_result():
    """The Realism section states the claim and prints its numbers from compare_under_realism on
    the thesis arm and the UR5; the prose carries no measured number."""
    cells = _cells(THESIS_NB)
    idx = _sections(cells)[REALISM]
    prose = "\n".join(_source(cells[i]) for i in idx if cells[i]["cell_type"] == "markdown")
    for marker in ("**Thesis.**", "**Here.**", "**Why they differ.**"):
        assert marker in prose, marker
    code = "\n".join(_source(cells[i]) for i in idx if cells[i]["cell_type"] == "code")
    assert code.count("compare_under_realism(") == 2 and 'load("ur5")' in code
    assert "plot_realism_torques(" in code and re.search(r"print\(\s*f", code)
    # decimals only the thesis's section and figure numbers; no typed ratio
    assert set(re.findall(r"\d+\.\d+", prose)) <= {"5.2", "5.20", "5.22"}
    assert not re.search(r"\d ?[x×]", prose), "a typed ratio"


def test_campaign_section_reads_its_numbers_from_the_campaign():
    """The campaign section states the claim, runs the campaign (tiny when quick, as in CI) and
    prints its verdict from the tables: no number of the campaign typed into the prose."""
    cells = _cells(THESIS_NB)
    idx = _sections(cells)[CAMPAIGN]
    prose = "\n".join(_source(cells[i]) for i in idx if cells[i]["cell_type"] == "markdown")
    for marker in ("**Thesis.**", "**Here.**", "**Why they differ.**"):
        assert marker in prose, marker
    code = "\n".join(_source(cells[i]) for i in idx if cells[i]["cell_type"] == "code")
    assert re.search(r"run_campaign\([^)]*\"tiny\" if QUICK else \"small\"", code)
    for call in ("verdict(campaign)", "paired_ratio(", "kf_range_used", "heatmap_"):
        assert call in code, call
    # The campaign's measured values (ratios, counts of wins) are printed, never typed: the
    # prose's decimals are the thesis's (Table 5.2, figure and section numbers, the supervisor's
    # +-0.01 universe) and the campaign's inputs (model errors x0.5 ... x1.5).
    decimals = set(re.findall(r"\d+\.\d+", prose))
    inputs = {"5.12", "8.25", "10.02", "5.2", "5.20", "5.22", "0.01", "0.5", "1.5"}
    assert decimals <= inputs, decimals - inputs


def test_fig_2_2_uses_the_controllers_surface():
    """Fig. 2.2 must use the controller's surface, not the proportional line ė = −K_p e."""
    text = "\n".join(_source(c) for c in _cells(THESIS_NB))
    assert "plot_phase_portrait(" in text
    assert not re.search(r"plot_phase_portrait\([^)]*kp", text)


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_and_is_clean(path, tmp_path, monkeypatch):
    cells = _cells(path)
    code_cells = [c for c in cells if c["cell_type"] == "code"]
    for cell in code_cells:
        assert cell["outputs"] == [] and cell["execution_count"] is None, "store notebooks cleared"
    matplotlib.use("Agg")
    monkeypatch.setenv("ARMFUZZY_QUICK", "1")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__main__"}
    printed: dict[int, str] = {}
    for i, cell in enumerate(cells):
        if cell["cell_type"] != "code":
            continue
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):  # outside IPython, display() prints too
            exec(compile(_source(cell), f"{path.name}[cell {i}]", "exec"), namespace)  # noqa: S102
        printed[i] = buffer.getvalue()
    figures = list((tmp_path / "notebook-figures").glob("*.png"))
    assert len(figures) >= 30
    assert (tmp_path / "notebook-figures" / "pick_and_place.html").stat().st_size > 1e5
    if path == THESIS_NB:
        sections = _sections(cells)
        for row in SPEC_ROWS:
            out = "".join(printed.get(i, "") for i in _row_section(sections, row))
            assert re.search(r"\d\.\d", out), f"{row}: its cells printed no computed number"
        for name in ("fig_kf_high-speed.png", "fig_kf_high-speed_thesis-conditions.png"):
            assert (tmp_path / "notebook-figures" / name).stat().st_size > 10_000, name
        campaign_out = "".join(printed.get(i, "") for i in sections[CAMPAIGN])
        assert "budget tiny: " in campaign_out and "AFSMC against FSMC" in campaign_out
        assert "PSO with equal budgets" in campaign_out  # the verdict, from the tables
        campaign_dir = tmp_path / "notebook-figures" / "campaign"
        for name in ("heatmap_itae.png", "heatmap_peak_error.png", "heatmap_kf.png", "summary.md"):
            assert (campaign_dir / name).stat().st_size > 1_000, name
