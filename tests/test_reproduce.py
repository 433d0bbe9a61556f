"""The main job's additions: K_f(t) of every AFSMC run, the thesis-conditions variant of Figs
5.1-5.9, the tables from :mod:`armfuzzy.report.figures`, and drift reported only where it is
drift."""

from __future__ import annotations

import json

import pytest

from armfuzzy.report import figures as report
from armfuzzy.report.reproduce import reproduce
from armfuzzy.studies.scenarios import THESIS_SCENARIOS

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    reproduce(out, quick=True, quiet=True)
    return out, json.loads((out / "summary.json").read_text())


def _png(path):
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 10_000, path.name


@pytest.mark.slow
def test_kf_figure_and_range_for_every_afsmc_run(job):
    out, summary = job
    kf = summary["closed_loop"]["kf"]
    assert set(kf) == set(THESIS_SCENARIOS)
    for name, doc in kf.items():
        assert doc["figure"] == report.kf_figure_name(name)
        _png(out / doc["figure"])
        assert (doc["kf_min"], doc["kf_max"]) == (4000.0, 7500.0)
        for lo, hi in zip(doc["min_per_joint"], doc["max_per_joint"]):
            assert doc["kf_min"] <= lo <= hi <= doc["kf_max"], name


@pytest.mark.slow
def test_thesis_conditions_variant(job):
    out, summary = job
    tc = summary["closed_loop"]["thesis_conditions"]
    assert tc["q0"] == list(report.THESIS_CONDITIONS_Q0)
    expected = [
        f.filename(report.THESIS_CONDITIONS_VARIANT) for f in report.figures_for("high-speed")
    ]
    assert len(expected) == 9 and tc["figures"][:9] == expected
    assert tc["figures"][9] == "fig_kf_high-speed_thesis-conditions.png"
    for name in tc["figures"]:
        _png(out / name)
    for c in report.SLIDING:
        run = tc["default_gains"][c]
        assert run["initial_error"] == pytest.approx([-1.5, -1.2, -1.5])
        assert max(run["overshoot"]) > 0.2  # the thesis's transient, absent from the plain run
        plain = summary["closed_loop"]["indices"]["high-speed"][c]["peak_error"]
        assert plain < 0.01
        assert tc["thesis_box_gains"][c]["itae"] > 0.5  # a transient of the thesis's scale
    assert tc["thesis_box_gains"]["gains"] == {"kp": 2.0, "ki": 1.0, "kd": 1.0}


@pytest.mark.slow
def test_tables_and_figure_names_come_from_the_report_module(job):
    out, summary = job
    itae = summary["closed_loop"]["table5_2"]["armfuzzy"]
    assert (out / "table5_2_itae.md").read_text() == report.table5_2_markdown(itae)
    table = (out / "itae_all_scenarios.md").read_text()
    assert report.itae_table(summary["closed_loop"]["indices"]) in table
    for fig in (*report.PER_CONTROLLER_FIGURES, *report.COMPARISON_FIGURES):
        _png(out / fig.filename())
    assert not list(out.glob("*5_14b*")) and not list(out.glob("*5_17b*"))


@pytest.mark.slow
def test_open_loop_reports_drift_only_for_zero_torque(job):
    _, summary = job
    runs = summary["open_loop_verification"]
    assert "energy_drift_J" in runs["tau=0"] and "work_by_torque_J" not in runs["tau=0"]
    for name in ("tau1=+20", "tau1=-20"):
        assert "energy_drift_J" not in runs[name]
        assert runs[name]["energy_change_J"] == pytest.approx(runs[name]["work_by_torque_J"])
        assert runs[name]["energy_balance_error_J"] < 1e-6
