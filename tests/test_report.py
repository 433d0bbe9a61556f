"""The shared report module: tables, figure lists, K_f(t), the thesis-conditions transients and
the open-loop energy check."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy.control.controllers import CONTROLLERS, default_gains
from armfuzzy.core.errors import InputError
from armfuzzy.report import figures as report
from armfuzzy.report.plotting import plot_kf
from armfuzzy.sim.metrics import THESIS_ITAE_DISTURBANCE_1, compute_indices
from armfuzzy.studies.experiment import run_scenario
from armfuzzy.studies.scenarios import get_scenario
from armfuzzy.studies.verification import run_open_loop_verification

PNG = b"\x89PNG\r\n\x1a\n"
ITAE = {"smc": 2.0, "fsmc": 1.0, "afsmc": 0.5, "pid": 4.0}


def test_indices_table_text_and_markdown():
    rows = {"smc": {"itae": 1.23456789, "settling_time": math.inf}, "pid": {"itae": 2.0}}
    text = report.indices_table(rows).splitlines()
    assert text[0].split() == ["controller", *report.INDEX_COLUMNS]
    assert set(text[1]) == {"-"} and len(text[1]) == len(text[0])
    smc = text[2].split()
    assert smc[0] == "smc" and smc[1] == "1.2346"
    assert smc[1 + report.INDEX_COLUMNS.index("settling_time")] == "inf"
    assert text[3].split()[2] == "-"  # a missing index
    md = report.indices_table(rows, ("itae", "iae"), fmt="markdown").splitlines()
    assert md == ["| controller | itae | iae |", "|---|---|---|", "| SMC | 1.2346 | - |",
                  "| PID | 2 | - |"]  # fmt: skip
    with pytest.raises(InputError, match="fmt"):
        report.indices_table(rows, fmt="html")


def test_the_cli_prints_the_report_table(capsys):
    from armfuzzy.cli import main

    assert main(["simulate", "--controller", "ctc", "--scenario", "high-speed"]) == 0
    out = capsys.readouterr().out
    idx = compute_indices(run_scenario("ctc", "high-speed"))
    assert report.indices_table({"ctc": idx}) in out


def test_itae_table_rows_and_columns():
    table = report.itae_table(
        {"a": {"smc": {"itae": 1.0}, "fsmc": {"itae": 0.25}}, "b": {"smc": 3.0, "fsmc": 2.0}}
    ).splitlines()
    assert table == ["| scenario | SMC | FSMC |", "|---|---|---|", "| a | 1 | 0.25 |",
                     "| b | 3 | 2 |"]  # fmt: skip
    with pytest.raises(InputError, match="'b'.*afsmc"):
        report.itae_table({"a": {"afsmc": 1.0}, "b": {"smc": 1.0}})


def test_table5_2_values_ratios_and_order():
    doc = report.table5_2(ITAE)
    assert doc["armfuzzy"] == ITAE and doc["thesis"] == THESIS_ITAE_DISTURBANCE_1
    assert doc["ratio_to_smc"] == {"smc": 1.0, "fsmc": 0.5, "afsmc": 0.25, "pid": 2.0}
    assert doc["thesis_ratio_to_smc"]["afsmc"] == pytest.approx(5.12 / 10.02)
    assert doc["sliding_order_best_first"] == ["afsmc", "fsmc", "smc"]
    md = report.table5_2_markdown({**ITAE, "afsmc": 3.0})
    assert "| AFSMC | 3 | 5.12 | 1.5 | 0.511 |" in md and "| PID | 4 | - | 2 | - |" in md
    assert md.rstrip().endswith("fsmc < smc < afsmc (thesis: afsmc < fsmc < smc).")
    with pytest.raises(InputError, match="afsmc"):
        report.table5_2({"smc": 1.0, "fsmc": 1.0})


def test_figure_lists_cover_the_thesis_numbers_once():
    numbered = [f.number for f in (*report.PER_CONTROLLER_FIGURES, *report.COMPARISON_FIGURES)]
    assert sorted(n for n in numbered if n) == sorted(f"5.{k}" for k in range(1, 23))
    names = [f.filename() for f in (*report.PER_CONTROLLER_FIGURES, *report.COMPARISON_FIGURES)]
    assert len(set(names)) == len(names)
    paths = [f for f in report.PER_CONTROLLER_FIGURES if f.kind == "xy_path"]
    # the thesis prints one tool path (SMC's, Fig. 5.11); no other is titled 5.11
    assert [(f.controller, f.number) for f in paths] == [
        ("smc", "5.11"),
        ("fsmc", None),
        ("afsmc", None),
    ]
    assert "thesis Fig. 5.11 " in paths[0].title()
    for f in paths[1:]:
        assert f.title().count("5.11") == 1 and "no thesis figure" in f.title()
    fig = report.figures_for("high-speed", "smc")
    assert [f.number for f in fig] == ["5.1", "5.2", "5.3"]
    assert fig[0].filename() == "fig5_01_smc_high-speed_tracking.png"
    assert fig[2].filename("_x") == "fig5_03_smc_high-speed_error_x.png"
    assert "-1.5" in fig[2].title()  # the thesis's numbers in the title
    assert "10.02" in report.COMPARISON_FIGURES[0].title()


def test_kf_is_recorded_stays_in_range_and_its_figure_is_written(tmp_path):
    gains = default_gains("afsmc")
    lo, hi = gains["kf_min"], gains["kf_max"]
    # the thesis-conditions start sweeps most of the range; the built-in one hardly moves
    scenario = report.thesis_conditions(get_scenario("high-speed").with_(duration=1.5))
    res = run_scenario("afsmc", scenario)
    kf = res.signal("K_f")
    assert kf.shape == res.q.shape and np.all(np.isfinite(kf))
    assert np.all(kf >= lo - 1e-9) and np.all(kf <= hi + 1e-9)
    assert (kf.max() - kf.min()) > 0.5 * (hi - lo)  # it does adapt here
    path = plot_kf(res, lo, hi, tmp_path / "kf.png", "K_f")
    assert path.read_bytes()[:8] == PNG
    doc = report.draw_kf(res, "high-speed", tmp_path, "_x", "note")
    assert doc["figure"] == "fig_kf_high-speed_x.png" and (doc["kf_min"], doc["kf_max"]) == (lo, hi)
    assert doc["min_per_joint"] == kf.min(axis=0).tolist()
    data = (tmp_path / doc["figure"]).read_bytes()
    assert data[:8] == PNG and len(data) > 10_000


def test_draw_figure_writes_every_kind(tmp_path, robot):
    res = run_scenario("smc", get_scenario("pick-and-place").with_(duration=0.2), robot)
    for fig in report.figures_for("pick-and-place", "smc"):
        name = report.draw_figure(fig, res, robot, tmp_path, "_v")
        assert name == fig.filename("_v") and (tmp_path / name).read_bytes()[:8] == PNG
    with pytest.raises(InputError, match="comparison"):
        report.draw_figure(report.COMPARISON_FIGURES[0], res, robot, tmp_path)


def test_thesis_conditions_produce_the_thesis_transients():
    base = get_scenario("high-speed")
    scenario = report.thesis_conditions(base)
    assert scenario.name == "high-speed-thesis-conditions"
    np.testing.assert_array_equal(scenario.q0, report.THESIS_CONDITIONS_Q0)
    plain = report.transient_summary(run_scenario("smc", base))
    assert max(plain["peak_error"]) < 0.01  # why the thesis's transients never appeared
    tr = report.transient_summary(run_scenario("smc", scenario))
    np.testing.assert_allclose(tr["initial_error"], [-1.5, -1.2, -1.5], atol=1e-9)
    np.testing.assert_allclose(tr["peak_error"], [1.5, 1.2, 1.5], atol=0.01)
    # overshoot of the order the thesis reports (0.5 rad on joint 1), settling within seconds
    assert all(0.2 < o < 1.0 for o in tr["overshoot"])
    assert all(0.5 < t < 6.0 for t in tr["settling_time"])
    with pytest.raises(InputError, match="q0"):
        report.thesis_conditions(base, q0=[[1.0]])


def test_transient_summary_on_a_hand_made_error():
    class Fake:
        t = np.linspace(0.0, 4.0, 5)
        e = np.array([[-1.0, 0.0], [0.3, 0.0], [0.04, 0.0], [0.0, 0.0], [0.0, 0.2]])

    tr = report.transient_summary(Fake(), band=0.05)
    assert tr["initial_error"] == [-1.0, 0.0]
    assert tr["overshoot"] == pytest.approx([0.3, 0.0])  # e(0) = 0 counts as positive
    assert tr["settling_time"] == [2.0, math.inf]


def test_open_loop_energy_check_says_drift_only_for_zero_torque(robot):
    runs = run_open_loop_verification(robot, duration=0.5)
    free = report.open_loop_energy_check(runs["tau=0"], robot)
    assert set(free) == {"energy_drift_J"} and free["energy_drift_J"] < 1e-6
    for name in ("tau1=+20", "tau1=-20"):
        check = report.open_loop_energy_check(runs[name], robot)
        assert set(check) == {"work_by_torque_J", "energy_change_J", "energy_balance_error_J"}
        assert abs(check["work_by_torque_J"]) > 1.0  # the torque does real work...
        assert check["energy_change_J"] == pytest.approx(check["work_by_torque_J"], rel=1e-6)
        assert check["energy_balance_error_J"] < 1e-6  # ...and the energy balance closes


def test_every_thesis_figure_number_is_listed():
    assert len(set(report.THESIS_FIGURE_NUMBERS)) == len(report.THESIS_FIGURE_NUMBERS) == 30
    assert all(re.fullmatch(r"\d\.\d{1,2}", n) for n in report.THESIS_FIGURE_NUMBERS)
    assert set(CONTROLLERS) >= set(report.SLIDING)


def test_comparison_error_axes_keep_alike_controllers_readable_and_name_the_others():
    from armfuzzy.report.plotting import OFF_SCALE_FACTOR, _error_limit

    # Four controllers within 2x of each other and one 30x larger: the axis fits the four.
    peaks = {"fsmc": 1e-4, "afsmc": 1.2e-4, "asmc": 2e-4, "ctc": 1.5e-4, "pid": 3e-3}
    limit, off = _error_limit(peaks)
    assert off == ["pid"] and limit == pytest.approx(1.3 * 2e-4)
    assert 3e-3 > OFF_SCALE_FACTOR * np.median(list(peaks.values()))
    # All alike (or too few to judge): matplotlib's own limits.
    assert _error_limit({"a": 1.0, "b": 2.0, "c": 3.0}) == (None, [])
    assert _error_limit({"a": 1.0, "b": 50.0}) == (None, [])


def test_comparison_shades_the_scenario_windows_and_draws_the_disturbance(tmp_path):
    import matplotlib

    from armfuzzy.report.plotting import JOINT_COLOURS, controller_colour, plot_comparison
    from armfuzzy.report.reproduce import scenario_windows

    windows = scenario_windows(af.scenarios.get_scenario("disturbance-2", 3))
    assert windows == [(2.0, 4.0, "disturbance step")]
    assert scenario_windows(af.scenarios.get_scenario("payload", 3))[0][:2] == (2.0, 4.0)
    runs = af.compare(
        af.scenarios.get_scenario("disturbance-1", 3).with_(duration=0.3),
        ("smc", "fsmc"),
        af.RobotModel(),
    )
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        text = plot_comparison(runs, tmp_path / "c.svg", "t", [(0.1, 0.2, "a window")]).read_text()
    assert "τ_d [N·m]" in text and "a window" in text
    # No joint colour is a controller's.
    colours = {controller_colour(c).lower() for c in af.CONTROLLERS}
    assert not colours & {c.lower() for c in JOINT_COLOURS}
