"""The robustness campaign (armfuzzy.studies.robustness) and the adaptation study
(armfuzzy.studies.adaptation)
at the tiny budget: the table, its reproducibility, the summary's numbers, the heat maps, K_f."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

import armfuzzy.studies.sweep  # noqa: E402
from armfuzzy.cli import main  # noqa: E402
from armfuzzy.core.errors import InputError  # noqa: E402
from armfuzzy.studies.campaign_table import CAMPAIGN_CONTROLLERS, COLUMNS, FAMILIES  # noqa: E402
from armfuzzy.studies.robustness import (  # noqa: E402
    BUDGETS,
    n_runs,
    recovery_time,
    run_campaign,
    supervisor_gains,
)
from armfuzzy.studies.variants import (  # noqa: E402
    noise_realism,
    noise_seed,
    parse_variant,
    variant_scenario,
)

HEAT = ("disturbance-payload",)


@pytest.fixture(scope="module")
def heat_campaign(tmp_path_factory):
    """The heat-map family alone at the tiny budget (a few seconds): the fast end-to-end run."""
    c = run_campaign(budget="tiny", families=HEAT, adaptation=False)
    out = tmp_path_factory.mktemp("heat")
    return c, c.write(out)


@pytest.fixture(scope="module")
def tiny_campaign(tmp_path_factory):
    """Every family and the adaptation study at the tiny budget."""
    c = run_campaign(budget="tiny")
    out = tmp_path_factory.mktemp("tiny")
    return c, c.write(out)


def test_table_columns_rows_and_controllers(heat_campaign):
    c, _ = heat_campaign
    t = c.table
    assert list(t.columns) == list(COLUMNS)
    b = BUDGETS["tiny"]
    assert len(t) == n_runs("tiny", families=HEAT)
    assert len(t) == len(CAMPAIGN_CONTROLLERS) * len(b.disturbance_scales) * len(b.payload_scales)
    assert list(dict.fromkeys(t["controller"])) == list(CAMPAIGN_CONTROLLERS)
    assert t["run_id"].tolist() == list(range(len(t)))
    assert (t["status"] == "ok").all()
    # Every grid point once per controller.
    for _, sub in t.groupby("controller"):
        pairs = set(zip(sub["disturbance_scale"], sub["payload_scale"]))
        assert len(pairs) == len(sub) == len(b.disturbance_scales) * len(b.payload_scales)
    assert np.isfinite(t["itae"]).all() and (t["itae"] > 0).all()


def test_heavier_plant_and_disturbance_raise_the_error(heat_campaign):
    """The indices respond to what the campaign varies (a table of constants would pass the
    shape checks)."""
    t = heat_campaign[0].table
    for name, sub in t.groupby("controller"):
        light = sub[(sub["payload_scale"] == 1.0) & (sub["disturbance_scale"] == 0.0)]
        heavy = sub[(sub["payload_scale"] == 5.0) & (sub["disturbance_scale"] == 0.0)]
        assert float(heavy["itae"].iloc[0]) > float(light["itae"].iloc[0]), name


def test_heat_maps_written(heat_campaign):
    _, written = heat_campaign
    for name in ("heatmap_itae.png", "heatmap_peak_error.png", "heatmap_kf.png"):
        data = written[name].read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    back = pd.read_parquet(written["campaign.parquet"])
    pd.testing.assert_frame_equal(back, heat_campaign[0].table)


def _summary_rows(text: str) -> dict[str, list[str]]:
    """The per-controller table of summary.md: controller -> its cells."""
    block = text.split("## Per controller")[1].split("\n## ")[0]
    rows = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 10 and cells[0] in CAMPAIGN_CONTROLLERS:
            rows[cells[0]] = cells[1:]
    return rows


def _close(cell: str, value: float) -> bool:
    if cell == "nan":
        return math.isnan(value)
    if cell == "inf":
        return value == math.inf
    return math.isclose(float(cell), value, rel_tol=6e-4, abs_tol=0.0)


def _check_summary(c, text: str) -> None:
    rows = _summary_rows(text)
    assert set(rows) == set(c.table["controller"])
    head = re.search(r"^(\d+) runs \((\d+) diverged", text, re.M)
    assert head and int(head.group(1)) == len(c.table)
    assert int(head.group(2)) == int(c.table["diverged"].sum())
    for name, cells in rows.items():
        sub = c.table[c.table["controller"] == name]
        ok = sub[sub["status"] == "ok"]
        itae = np.sort(ok["itae"].to_numpy())
        rec = ok["recovery_time"].dropna().to_numpy()
        expected = [
            len(sub),
            int(sub["diverged"].sum()),
            itae[0],
            float(np.median(itae)),
            itae[-1],
            ok["peak_error"].max(),
            float(np.median(ok["chattering"])),
            ok["saturation_fraction"].max(),
            rec.max() if rec.size else math.nan,
        ]
        assert int(cells[0]) == expected[0] and int(cells[1]) == expected[1]
        for cell, value in zip(cells[2:], expected[2:]):
            assert _close(cell, float(value)), (name, cell, value)


def test_summary_numbers_equal_the_table(heat_campaign):
    c, written = heat_campaign
    text = written["summary.md"].read_text()
    _check_summary(c, text)
    # The AFSMC-FSMC line, against a pairing done here by hand.
    t = c.table
    keys = ["disturbance_scale", "payload_scale"]
    a = t[t["controller"] == "afsmc"].set_index(keys)["itae"]
    f = t[t["controller"] == "fsmc"].set_index(keys)["itae"]
    ratio = (a / f).to_numpy()
    m = re.search(
        r"Paired conditions: (\d+); AFSMC ITAE lower by more than 1 %: (\d+); higher by more "
        r"than 1 %: (\d+); ratio AFSMC/FSMC min (\S+), median (\S+), max (\S+)\.",
        text,
    )
    assert m, text
    assert int(m.group(1)) == ratio.size
    assert int(m.group(2)) == int((ratio < 0.99).sum())
    assert int(m.group(3)) == int((ratio > 1.01).sum())
    for cell, value in zip(m.groups()[3:], (ratio.min(), np.median(ratio), ratio.max())):
        assert _close(cell, value), (cell, value)


def test_same_seed_same_table_other_seed_other_draws():
    kw = {"budget": "tiny", "families": ("model-error",), "controllers": ("smc", "pid")}
    a = run_campaign(seed=0, adaptation=False, **kw).table
    b = run_campaign(seed=0, adaptation=False, **kw).table
    c = run_campaign(seed=1, adaptation=False, **kw).table
    pd.testing.assert_frame_equal(a, b)
    assert not np.allclose(a["model_error"], c["model_error"])
    assert not np.allclose(a["itae"], c["itae"])
    # Common random numbers: every controller meets the same plants.
    me = a.groupby("controller")["model_error"].apply(tuple)
    assert me["smc"] == me["pid"]
    assert ((a["model_error"] >= 0.5) & (a["model_error"] <= 1.5)).all()


def test_supervisor_gains_are_the_recorded_k_f():
    """K_f recomputed from e and v (what the campaign does with its series) equals the gain
    the controller applied, tick by tick."""
    from armfuzzy.control.controllers import make_controller
    from armfuzzy.robot.robots import load
    from armfuzzy.sim.simulate import simulate

    robot = load("thesis")
    sc = variant_scenario("campaign/impulse", robot, 0.6)
    ctrl = make_controller("afsmc", robot, sc.reference)
    q0, v0 = sc.initial_state(robot.n)
    res = simulate(
        robot, ctrl, sc.duration, np.tile(q0, (2, 1)), np.tile(v0, (2, 1)),
        disturbance=sc.disturbance, record=("e", "v_d", "K_f"),
    )  # fmt: skip
    kf = supervisor_gains(ctrl, res.signal("e"), res.signal("v_d") - res.v)
    np.testing.assert_allclose(kf, res.signal("K_f"), rtol=1e-12)
    assert np.ptp(res.signal("K_f")) > 100  # the impulse moves it: the check is not vacuous


def test_k_f_stays_in_the_supervisor_range(heat_campaign):
    t = heat_campaign[0].table
    a = t[t["controller"] == "afsmc"]
    lo, hi = 4000.0, 7500.0  # the default kf_min, kf_max
    assert a["kf_min_seen"].notna().all()
    assert (a["kf_min_seen"] >= lo - 1e-9).all() and (a["kf_max_seen"] <= hi + 1e-9).all()
    assert (a["kf_min_seen"] <= a["kf_max_seen"]).all()
    # The fraction is the joint that swept most of its own range: no more than the sweep over
    # every joint together, and more than nothing on the disturbed runs.
    used = (a["kf_max_seen"] - a["kf_min_seen"]) / (hi - lo)
    assert (a["kf_range_used"] >= 0).all() and (a["kf_range_used"] <= used + 1e-12).all()
    assert (a.loc[a["disturbance_scale"] > 0, "kf_range_used"] > 0.01).all()
    assert t[t["controller"] != "afsmc"][["kf_min_seen", "kf_range_used"]].isna().all().all()


def test_recovery_time_against_a_hand_made_error():
    t = np.arange(0.0, 6.0, 0.001)
    e = np.full((t.size, 2, 3), 1e-4)
    e[(t >= 2.0) & (t < 4.5), 0, 1] = 0.05  # still off 0.5 s after the payload left at 4 s
    e[t >= 5.0, 1, 2] = 0.05  # off again from 5 s to the end: never recovered
    r = recovery_time(t, e, 2.0, 4.0)
    assert r[0] == pytest.approx(0.5, abs=2e-3)
    assert r[1] == math.inf
    calm = recovery_time(t, np.full((t.size, 1, 3), 1e-4), 2.0, 4.0)
    assert calm[0] == 0.0


@pytest.mark.parametrize(
    "name, fragment",
    [
        ("campaign/wobble", "unknown campaign scenario"),
        ("campaign/tool-mass", "needs a number"),
        ("campaign/tool-mass/-1", "mass >= 0"),
        ("campaign/impulse/3", "takes no value"),
        ("campaign/noise/x/1/high-speed", "noise level must be"),
        ("campaign/noise/-1/1/high-speed", "noise level must be"),
        ("campaign/noise/1/-2/high-speed", "noise seed must be"),
        ("campaign/noise/1/2", "LEVEL/SEED/BASE"),
        ("campaign/noise/1/2/windy", "unknown base scenario 'windy'"),
        ("campaign/noise/1/2/realistic", "unknown base scenario 'realistic'"),
        ("campaign/noise/1/2/campaign/noise/1/2/high-speed", "noise on a noisy"),
        ("campaign/noise/1/2/campaign/tool-mass/-1", "mass >= 0"),
    ],
)
def test_bad_variant_names(name, fragment):
    with pytest.raises(InputError, match=fragment):
        parse_variant(name)
    with pytest.raises(InputError, match="scenario"):
        armfuzzy.studies.sweep.Study(controllers=("smc",), scenario=name)


def test_bad_campaign_input_before_any_run(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the input was checked")

    monkeypatch.setattr(armfuzzy.studies.sweep, "run_study", forbidden)
    with pytest.raises(InputError, match="unknown budget 'huge'"):
        run_campaign(budget="huge")
    with pytest.raises(InputError, match="unknown family 'wind'"):
        run_campaign(budget="tiny", families=("wind",))
    with pytest.raises(InputError, match="unknown controller"):
        run_campaign(budget="tiny", controllers=("smc", "lqr"), adaptation=False)
    with pytest.raises(InputError, match="afsmc and fsmc"):
        run_campaign(budget="tiny", controllers=("smc",))
    tiny = BUDGETS["tiny"]
    for levels, fragment in (
        ((0.0, -1.0), "sensor noise level -1.0 must be"),
        ((0.0, math.nan), "sensor noise level nan must be"),
        ((0.0, "1"), "sensor noise level '1' must be"),
        ((1.0, 1.0), r"levels \[1.0, 1.0\] repeat"),
    ):
        with pytest.raises(InputError, match=fragment):
            run_campaign(budget=replace(tiny, noise=levels))
    with pytest.raises(InputError, match="unknown noise family 'wind'"):
        run_campaign(budget=replace(tiny, noise_families=("wind",)))
    for seed in (-1, 1.5, True, "0"):
        with pytest.raises(InputError, match=r"seed must be an int >= 0"):
            run_campaign(budget="tiny", seed=seed)
    with pytest.raises(InputError, match="empty axis offsets"):
        run_campaign(budget=replace(tiny, offsets=()))
    with pytest.raises(InputError, match="model_error_samples must be >= 1"):
        run_campaign(budget=replace(tiny, model_error_samples=0))


def _cli(argv, capsys):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--budget", "huge"], "invalid choice: 'huge'"),
        (["--robot", "nope"], "unknown robot 'nope'"),
        (["--seed", "-1"], "--seed"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_cli_bad_input_is_one_line(extra, fragment, tmp_path, capsys, monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the input was checked")

    monkeypatch.setattr(armfuzzy.studies.sweep, "run_study", forbidden)
    code, _, err = _cli(["robustness", "--out", tmp_path / "o", *extra], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("armfuzzy: error: ") and fragment in lines[0], err
    assert not (tmp_path / "o").exists()


def test_cli_out_is_a_file(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(armfuzzy.studies.sweep, "run_study", None)
    f = tmp_path / "file"
    f.write_text("")
    code, _, err = _cli(["robustness", "--out", f / "x", "--budget", "tiny"], capsys)
    assert code == 2 and err.count("\n") == 1 and "is a file, not a folder" in err


@pytest.mark.slow
def test_tiny_campaign_every_family(tiny_campaign):
    c, written = tiny_campaign
    t = c.table
    assert list(dict.fromkeys(t["family"])) == list(FAMILIES)
    assert len(t) == n_runs("tiny")
    for fam, sub in t.groupby("family"):
        assert set(sub["controller"]) == set(CAMPAIGN_CONTROLLERS), fam
    # Recovery time exactly where a payload comes and goes.
    windowed = t["family"].isin(["mass-change", "tool-mass"])
    assert t.loc[windowed, "recovery_time"].notna().all()
    assert t.loc[~windowed, "recovery_time"].isna().all()
    off = t[t["family"] == "initial-offset"]
    assert np.allclose(off["peak_error"], off["initial_offset"], rtol=0.05)
    _check_summary(c, written["summary.md"].read_text())


@pytest.mark.slow
def test_tiny_adaptation_study(tiny_campaign):
    c, written = tiny_campaign
    a = c.adaptation
    s = a.sweep
    af = s[s["controller"] == "afsmc"]
    assert (af["kf_min_seen"] >= af["kf_min"] - 1e-9).all()
    assert (af["kf_max_seen"] <= af["kf_max"] + 1e-9).all()
    # The scaled universe is the default AFSMC's own error level: it must move K_f more than
    # the default +-0.01 universe does on the same mild disturbance.
    mild = af[(af["condition"] == "disturbance-1") & (af["scale"] == 1.0)]
    default = mild[mild["factor"].isna()]["kf_range_used"].iloc[0]
    scaled = mild[mild["factor"] == 1.0]["kf_range_used"].iloc[0]
    assert scaled > default
    assert set(a.pso["controller"]) == {"afsmc", "fsmc"}
    text = written["summary.md"].read_text()
    assert "**Verdict.**" in text and "PSO with equal budgets" in text
    # The PSO numbers in the verdict are the table's.
    for name in ("afsmc", "fsmc"):
        best = float(a.pso.loc[a.pso["controller"] == name, "best_itae"].iloc[0])
        assert f"{best:.4g}" in text
    assert written["adaptation.parquet"].is_file() and written["pso.parquet"].is_file()


def test_adaptation_gains_are_sized_to_another_arm():
    """On the UR5 the budget's 4000-7500 N m range runs as the same multiples of each joint's
    own default gain (tens of N m), not as thousands of N m on 150 N m joints."""
    from armfuzzy.robot.robots import load
    from armfuzzy.studies.adaptation import THESIS_GAIN, evaluate_config, gain_scale
    from armfuzzy.studies.sweep import cached_scenario

    assert (
        gain_scale(load("thesis"), cached_scenario("thesis", "disturbance-1", None).reference)
        is None
    )
    ur5 = load("ur5")
    scale = gain_scale(ur5, cached_scenario("ur5", "disturbance-1", 0.3).reference)
    assert scale.shape == (6,) and (scale * THESIS_GAIN < ur5.effort_limit).all()
    cfg = {
        "robot": "ur5", "duration": 0.3, "controller": "afsmc", "condition": "disturbance-1",
        "scales": (1.0, 10.0), "preset": "amer2011", "kf_min": 4000.0, "kf_max": 7500.0,
        "universe_e": 1e-3, "universe_edot": 1e-2,
    }  # fmt: skip
    out = evaluate_config(cfg)
    assert (out["kf_min_seen"] >= 4000.0 * scale.min() - 1e-9).all()
    assert (out["kf_max_seen"] <= 7500.0 * scale.max() + 1e-9).all()
    assert (out["kf_range_used"] > 0).all() and (out["kf_range_used"] <= 1 + 1e-12).all()
    fixed = evaluate_config({**cfg, "controller": "fsmc", "kf": 5750.0, "preset": ""})
    assert np.isfinite(fixed["itae"]).all() and not fixed["diverged"].any()


@pytest.mark.slow
def test_cli_tiny_run_on_another_robot(tmp_path, capsys):
    """``armfuzzy robustness --robot ur5 --budget tiny``: every family and controller, the
    disturbances sized from the UR5's torques, K_f inside the UR5's own ranges."""
    import armfuzzy as af
    from armfuzzy.studies.variants import disturbance_peak

    code, out, err = _cli(
        ["robustness", "--out", tmp_path, "--budget", "tiny", "--robot", "ur5"], capsys
    )
    assert code == 0, err
    assert "runs" in out and "summary.md" in out
    assert "[1/" in err  # progress lines
    t = pd.read_parquet(tmp_path / "campaign.parquet")
    assert len(t) == n_runs("tiny") and (t["status"] == "ok").all()
    assert list(dict.fromkeys(t["family"])) == list(FAMILIES)
    assert set(t["controller"]) == set(CAMPAIGN_CONTROLLERS)
    assert (tmp_path / "heatmap_itae.png").is_file()
    ur5 = af.robots.load("ur5")
    # Disturbance I x1 is a tenth of each joint's usable torque, not the thesis's 98 N m.
    assert (disturbance_peak(ur5) <= 0.1 * ur5.effort_limit + 1e-9).all()
    # The robot preset's range is [0.7, 1.3] K with K at most the effort limit (sizing: half of
    # it, plus the rated payload's model error).
    a = t[t["controller"] == "afsmc"]  # noisy runs too: K_f is recorded with the series
    assert a["kf_min_seen"].notna().all()
    assert (a["kf_min_seen"] > 0).all()
    assert (a["kf_max_seen"] <= 1.3 * ur5.effort_limit.max() + 1e-9).all()
    s = pd.read_parquet(tmp_path / "adaptation.parquet")
    assert s["kf_max_seen"].max() < ur5.effort_limit.max()
    assert "on ur5 joint j ran with the value x" in (tmp_path / "summary.md").read_text()


@pytest.mark.slow
def test_dask_workers_give_the_same_table():
    pytest.importorskip("dask.distributed")
    kw = {
        "budget": "tiny",
        "families": ("model-error", "tool-mass", "sinusoid"),  # sinusoid: a noisy study too
        "controllers": ("afsmc", "pid"),
        "adaptation": False,
    }
    here = run_campaign(**kw).table
    there = run_campaign(workers=2, **kw).table
    pd.testing.assert_frame_equal(here, there)


# ------------------------------------------------------------------------------ sensor noise
NOISY = {"families": ("step",), "controllers": ("smc", "fsmc"), "adaptation": False}


def _noisy_budget(levels=(0.0, 1.0, 10.0)):
    return replace(BUDGETS["tiny"], noise=levels, noise_families=("step",))


@pytest.fixture(scope="module")
def noisy_tables():
    """The step family at noise x0, x1, x10, twice with seed 0 and once with seed 1."""
    b = _noisy_budget()
    return (
        run_campaign(budget=b, seed=0, **NOISY).table,
        run_campaign(budget=b, seed=0, **NOISY).table,
        run_campaign(budget=b, seed=1, **NOISY).table,
    )


def test_noise_column_takes_its_levels(noisy_tables):
    t = noisy_tables[0]
    b = _noisy_budget()
    assert len(t) == n_runs(b, **{k: NOISY[k] for k in ("families", "controllers")})
    assert len(t) == 3 * len(b.shock_scales) * 2
    assert sorted(t["sensor_noise"].unique()) == [0.0, 1.0, 10.0]
    assert (t["status"] == "ok").all()
    for level, sub in t.groupby("sensor_noise"):
        assert set(sub["controller"]) == {"smc", "fsmc"}
        if level == 0:
            assert (sub["scenario"] == "disturbance-2").all()
        else:
            assert sub["scenario"].str.match(rf"campaign/noise/{level:g}/\d+/disturbance-2$").all()
    # Noise degrades FSMC's tracking, more at x10 than at x1 (same draws, scaled).
    f = t[t["controller"] == "fsmc"].groupby("sensor_noise")["itae"].median()
    assert f[0.0] < f[1.0] < f[10.0]


def test_kf_under_noise_is_what_the_supervisor_set():
    """AFSMC's K_f columns under sensor noise come from the K_f it recorded (the supervisor saw
    the measured errors): inside its range, and moved by the noise more than without it."""
    campaign = run_campaign(
        budget=_noisy_budget((0.0, 1.0)), families=("step",), controllers=("afsmc",),
        adaptation=False,
    )  # fmt: skip
    t = campaign.table
    assert t["kf_range_used"].notna().all()
    assert (t["kf_min_seen"] >= 4000.0 - 1e-9).all() and (t["kf_max_seen"] <= 7500.0 + 1e-9).all()
    used = t.groupby("sensor_noise")["kf_range_used"].median()
    assert used[1.0] > used[0.0]
    summary = campaign.summary_markdown()
    assert "## K_f of AFSMC under sensor noise, per level" in summary
    assert "## K_f of AFSMC, per family (noise-free runs)" in summary


def test_noise_seeds_reproducible_and_distinct(noisy_tables):
    a, b, c = noisy_tables
    pd.testing.assert_frame_equal(a, b)
    ideal, noisy = a["sensor_noise"] == 0, a["sensor_noise"] > 0
    # The campaign seed changes the noise and nothing else here (the step family draws none).
    pd.testing.assert_frame_equal(a[ideal], c[ideal])
    assert not np.allclose(a.loc[noisy, "itae"], c.loc[noisy, "itae"], rtol=1e-6, atol=0)
    assert set(a.loc[noisy, "scenario"]).isdisjoint(c.loc[noisy, "scenario"])


def test_noise_x0_is_the_ideal_run(noisy_tables):
    t = noisy_tables[0]
    alone = run_campaign(budget=_noisy_budget((0.0,)), **NOISY).table
    pd.testing.assert_frame_equal(
        t[t["sensor_noise"] == 0].reset_index(drop=True).drop(columns="run_id"),
        alone.drop(columns="run_id"),
    )
    # A level-0 name is the plain scenario too (no realism path at all).
    robot = armfuzzy.studies.sweep.cached_robot("thesis")
    assert variant_scenario("campaign/noise/0/5/disturbance-2", robot).realism is None
    assert noise_realism(robot, 0.0, 5) is None


def test_noise_variant_is_rebuilt_from_its_name():
    """What a Dask worker does: the sweep's scenario lookup from the name alone."""
    from armfuzzy.studies.scenarios import realistic_effects

    robot = armfuzzy.studies.sweep.cached_robot("thesis")
    name = "campaign/noise/10/123/campaign/tool-mass/2"
    sc = armfuzzy.studies.sweep.cached_scenario("thesis", name, 1.0)
    assert sc.name == name and sc.duration == 1.0
    assert sc.payload is not None and sc.payload.mass == 2.0  # the base variant survives
    real = realistic_effects(robot)
    assert np.allclose(sc.realism.noise.q_std, 10 * np.asarray(real.noise.q_std))
    assert np.all(np.asarray(sc.realism.noise.v_std) > 0) and sc.realism.seed == 123
    assert sc.realism.friction is None and sc.realism.delay is None
    armfuzzy.studies.sweep.Study(controllers=("smc",), scenario=name).check()
    assert noise_seed(0, "step", "disturbance-2") != noise_seed(1, "step", "disturbance-2")
    assert noise_seed(0, "step", "disturbance-2") != noise_seed(0, "impulse", "disturbance-2")


def test_summary_noise_section_equals_the_table(noisy_tables):
    from armfuzzy.studies.robustness import Campaign

    t = noisy_tables[0]
    text = Campaign(t, "thesis", "tiny", 0, 1.0, "in-process").summary_markdown()
    block = text.split("## Sensor noise")[1].split("\n## ")[0]
    rows = [ln for ln in block.splitlines() if ln.startswith("| x")]
    assert [r.split("|")[1].strip() for r in rows] == ["x0", "x1", "x10"]
    for row, level in zip(rows, (0.0, 1.0, 10.0)):
        sub = t[t["sensor_noise"] == level]
        med = sub.groupby("controller")["itae"].median().sort_values()
        rank = row.split("|")[3]
        assert [p.split()[0] for p in rank.split(",")] == list(med.index)
        for part in rank.split(","):
            k, v = part.split()
            assert _close(v, float(med[k]))
        if level:
            ideal = t[t["sensor_noise"] == 0].set_index(["controller", "disturbance_scale"])
            ratio = sub.set_index(["controller", "disturbance_scale"])["itae"] / ideal["itae"]
            for part in row.split("|")[4].split(","):
                k, v = part.split()
                assert _close(v, float(ratio.loc[k].median()))


@pytest.mark.parametrize("fixed_gains", [2, 4, 1, True])
def test_adaptation_needs_an_odd_number_of_fixed_gains(fixed_gains):
    # The "FSMC at the middle of its range" comparison needs the middle among the fixed gains.
    from armfuzzy.studies.adaptation import AdaptationBudget, run_adaptation

    with pytest.raises(InputError, match="fixed_gains must be an odd integer >= 3"):
        run_adaptation("thesis", AdaptationBudget(fixed_gains=fixed_gains))


# ------------------------------------------------------------------ interrupt, resume, lock
def _stop_at(line_start: str):
    """A progress callable that presses Ctrl-C when a line starting with ``line_start`` comes."""

    def say(line: str) -> None:
        if line.startswith(line_start):
            raise KeyboardInterrupt

    return say


@pytest.mark.slow
def test_interrupted_campaign_keeps_its_studies_and_resume_equals_a_whole_run(
    tiny_campaign, tmp_path, capsys, monkeypatch
):
    from armfuzzy.studies.robustness import CampaignInterrupted

    _, whole = tiny_campaign
    out = tmp_path / "camp"
    with pytest.raises(CampaignInterrupted, match="3 of 11 studies saved") as info:
        run_campaign(budget="tiny", out=out, progress=_stop_at("[3/11]"))
    studies = out / "studies"
    assert info.value.folder == studies and info.value.done == 3
    saved = sorted(p.name for p in studies.glob("study-*.parquet"))
    assert saved == [f"study-{i:03d}.parquet" for i in range(3)]
    assert json.loads((studies / "campaign.json").read_text())["state"] == "interrupted"
    assert not (out / "campaign.parquet").exists()

    code, _, err = _cli(["robustness", "--out", out, "--budget", "tiny"], capsys)
    assert code == 2 and "pass --resume" in err and err.count("\n") == 1
    code, _, err = _cli(
        ["robustness", "--out", out, "--budget", "tiny", "--resume", "--seed", "1"], capsys
    )
    assert code == 2 and "other settings" in err

    ran = []
    real = armfuzzy.studies.sweep.run_study
    monkeypatch.setattr(
        armfuzzy.studies.sweep,
        "run_study",
        lambda study, o, **kw: ran.append(o) or real(study, o, **kw),
    )
    code, printed, err = _cli(["robustness", "--out", out, "--budget", "tiny", "--resume"], capsys)
    assert code == 0, err
    assert err.count("saved by an earlier run") == 3 and len(ran) == 8
    for name in ("campaign.parquet", "adaptation.parquet", "pso.parquet"):
        assert (out / name).read_bytes() == whole[name].read_bytes(), name
    assert not studies.exists()  # the finished campaign's working folder is gone

    ran.clear()
    code, printed, err = _cli(["robustness", "--out", out, "--budget", "tiny", "--resume"], capsys)
    assert code == 0 and ran == [] and "nothing to resume" in err and "90 runs" in printed


def test_real_sigint_leaves_the_finished_studies(tmp_path):
    """SIGINT to the CLI process (not a simulated KeyboardInterrupt): exit 130, one line, the
    studies finished so far in --out/studies/."""
    import signal
    import subprocess
    import sys

    out = tmp_path / "camp"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from armfuzzy.cli import main; sys.exit(main())",
            "robustness",
            "--budget",
            "tiny",
            "--out",
            str(out),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if line.startswith("[2/11]"):
            proc.send_signal(signal.SIGINT)
            break
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130, rest
    assert "campaign interrupted" in rest and "rerun with --resume" in rest
    assert "Traceback" not in rest
    kept = sorted(p.name for p in (out / "studies").glob("study-*.parquet"))
    assert kept[:2] == ["study-000.parquet", "study-001.parquet"]


def test_a_second_campaign_writer_is_refused_naming_the_holder(tmp_path, monkeypatch, lock_holder):

    out = tmp_path / "camp"
    out.mkdir()
    lock = out / ".armfuzzy.lock"
    with lock_holder(lock) as pid:
        monkeypatch.setattr(armfuzzy.studies.sweep, "run_study", None)
        with pytest.raises(InputError, match=f"--out {out} is being written by pid {pid}"):
            run_campaign(budget="tiny", out=out, resume=True)
    assert list(out.iterdir()) == []
