"""Bad or edge input to the simulator and the controllers: each a clear armfuzzy error raised
before any work (never reported as a divergence), or a documented warning."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy import InputError, OpenLoop, SimulationDiverged, simulate
from armfuzzy.control.controllers import FSMC, make_controller
from armfuzzy.control.rules import fsmc_system
from armfuzzy.control.trajectories import high_speed
from armfuzzy.core.errors import ArmfuzzyWarning
from armfuzzy.sim.metrics import chattering

ZERO = OpenLoop(np.zeros(3))


def test_large_valid_angle_is_not_a_divergence(robot):
    """1e4 rad used to be the divergence bound on q as well: a valid (if odd) angle."""
    q0 = np.array([2.0e4, 0.0, 0.0])
    res = simulate(robot, ZERO, 0.05, q0)
    assert np.all(np.isfinite(res.q)) and res.q[0, 0] == 2.0e4


def test_initial_state_beyond_the_bound_is_an_input_error(robot):
    with pytest.raises(InputError, match="q0 has .* above position_bound"):
        simulate(robot, ZERO, 0.05, np.array([1e7, 0, 0]))
    with pytest.raises(InputError, match="v0 has .* above velocity_bound"):
        simulate(robot, ZERO, 0.05, np.zeros(3), np.array([0, 2e4, 0]))


@pytest.mark.parametrize("name", ["position_bound", "velocity_bound"])
@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, "big"])
def test_bad_bound(robot, name, value):
    with pytest.raises(InputError, match=name):
        simulate(robot, ZERO, 0.05, np.zeros(3), **{name: value})


def test_dt_longer_than_duration(robot):
    with pytest.raises(InputError, match="shorter than one control period"):
        simulate(robot, ZERO, 1e-4, np.zeros(3), dt=1e-3)


def test_duration_not_whole_ticks_warns_and_says_what_it_simulates(robot):
    with pytest.warns(ArmfuzzyWarning, match=r"not a whole number .* simulating 100 ticks"):
        res = simulate(robot, ZERO, 0.1004, np.zeros(3))
    assert res.t[-1] == pytest.approx(0.1)


def test_whole_ticks_do_not_warn(robot):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate(robot, ZERO, 0.3, np.zeros(3), dt=1e-3)  # 0.3 / 1e-3 is 299.99999999999994


def test_record_every_longer_than_the_run(robot):
    with pytest.raises(InputError, match="record_every = 500 keeps fewer than 2 samples"):
        simulate(robot, ZERO, 0.1, np.zeros(3), record_every=500)
    res = simulate(robot, ZERO, 0.1, np.zeros(3), record_every=100)
    assert res.t.shape == (2,) and np.isfinite(chattering(res))


def test_indices_of_a_single_sample_are_refused(robot):
    from dataclasses import replace

    res = simulate(robot, ZERO, 0.01, np.zeros(3))
    one = replace(res, t=res.t[:1], q=res.q[:1], v=res.v[:1], tau=res.tau[:1])
    with pytest.raises(InputError, match="at least 2 samples"):
        chattering(one)


def test_complex_state_is_refused_not_truncated(robot):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning either
        with pytest.raises(InputError, match="q0 must be real"):
            simulate(robot, ZERO, 0.05, np.array([0.1 + 1j, 0, 0]))


@pytest.mark.parametrize("q0", [None, "zero", [[0, 0, 0], [0, 0]], {"q": 1}])
def test_non_numeric_state(robot, q0):
    with pytest.raises(InputError, match="q0"):
        simulate(robot, ZERO, 0.05, q0)


def test_memory_estimate_refuses_before_work(robot):
    calls = []

    def torque(t, q, v):
        calls.append(t)
        return np.zeros(3)

    # The thesis arm's AFSMC for 5000 s would record ~1.7 GB: refused with the estimate.
    sc = high_speed(3)
    ctrl = make_controller("afsmc", robot, sc)
    with pytest.raises(InputError, match=r"would take 1\.[0-9]+ GB.*record_every >= 2"):
        simulate(robot, ctrl, 5000.0, np.zeros(3))
    with pytest.raises(InputError, match="memory_budget"):
        simulate(robot, OpenLoop(torque), 1.0, np.zeros(3), memory_budget=1e4)
    assert len(calls) == 1  # one controller call to learn the signals, no integration
    res = simulate(robot, OpenLoop(torque), 1.0, np.zeros(3), memory_budget=1e4, record_every=20)
    assert res.t.size == 51


def test_unknown_record_name(robot):
    ctrl = make_controller("smc", robot, high_speed(3))
    with pytest.raises(InputError, match=r"record names \['sdot_typo'\].*available"):
        simulate(robot, ctrl, 0.05, np.zeros(3), record=("e", "sdot_typo"))


def test_disturbance_returning_none(robot):
    dist = lambda t: None if t > 0.01 else 0.0  # noqa: E731
    with pytest.raises(InputError, match=r"disturbance\(t = 0\.01.* None"):
        simulate(robot, ZERO, 0.05, np.zeros(3), disturbance=dist)


def test_disturbance_changing_shape(robot):
    dist = lambda t: np.zeros(3) if t < 0.02 else np.zeros(2)  # noqa: E731
    with pytest.raises(InputError, match=r"returned shape \(2,\).*must keep one shape"):
        simulate(robot, ZERO, 0.05, np.zeros(3), disturbance=dist)


def test_disturbance_of_wrong_shape_from_the_start(robot):
    with pytest.raises(InputError, match=r"disturbance\(t\) must return"):
        simulate(robot, ZERO, 0.05, np.zeros(3), disturbance=lambda t: np.zeros(4))


def test_disturbance_that_raises(robot):
    def dist(t):
        return 1.0 / (t - t) if t > 0.01 else 0.0

    with pytest.raises(InputError, match="disturbance.*raised ZeroDivisionError"):
        simulate(robot, ZERO, 0.05, np.zeros(3), disturbance=dist)


def test_nan_disturbance_is_a_divergence_naming_the_disturbance(robot):
    dist = lambda t: np.nan if t > 0.01 else 0.0  # noqa: E731
    with pytest.raises(SimulationDiverged, match="the disturbance returned a non-finite"):
        simulate(robot, ZERO, 0.05, np.zeros(3), disturbance=dist)


@pytest.mark.parametrize("bad", [-1.0, 0.0, np.nan, "heavy"])
def test_mass_schedule_misbehaving_mid_run(robot, bad):
    sched = lambda t: bad if t > 0.02 else 1.0  # noqa: E731
    with pytest.raises(InputError, match=r"mass_scale\(t = 0\.02"):
        simulate(robot, ZERO, 0.05, np.zeros(3), mass_scale=sched)


def test_not_a_controller(robot):
    with pytest.raises(InputError, match="TorqueSource"):
        simulate(robot, lambda t: 0, 0.05, np.zeros(3))


@pytest.mark.parametrize(
    "controller, gains, match",
    [
        ("smc", {"kp": "fast"}, "gain kp must be a number"),
        ("smc", {"k": {"a": 1}}, "gain k must be a number"),
        ("smc", {"ki": None}, "gain ki must be a number"),
        ("smc", {"kd": [1.0, "x", 1.0]}, "gain kd must be numbers"),
        ("smc", {"boundary_layer": [0.1, 0.1]}, r"gain boundary_layer must be a scalar, \(3,\)"),
        ("smc", {"boundary_layer": "wide"}, "gain boundary_layer must be a number"),
        ("fsmc", {"scale_s": "x"}, "gain scale_s must be a number"),
        ("fsmc", {"kf": True}, "gain kf must be a number"),
        ("asmc", {"leak": [0.1]}, r"gain leak must be a scalar, \(3,\)"),
        ("fsmc", {"scale_s": [[1.0, 2.0, 3.0]]}, "per joint"),
        ("afsmc", {"supervisor": "nope"}, "unknown AFSMC supervisor preset 'nope'"),
        ("afsmc", {"supervisor": 3}, "supervisor must be a preset name"),
        ("pid", {"kp": [1.0, 2.0]}, r"gain kp must be a scalar, \(3,\)"),
        ("ctc", {"kd": 1 + 2j}, "gain kd must be real"),
    ],
)
def test_gain_of_the_wrong_type(robot, controller, gains, match):
    with pytest.raises(InputError, match=match):
        make_controller(controller, robot, high_speed(3), gains)


def test_user_fuzzy_system_keeps_its_scales(robot):
    mine = fsmc_system(2.0, 0.003)
    ctrl = FSMC(robot, high_speed(3), fuzzy=mine)
    assert ctrl.fuzzy.input_scales == (2.0, 0.003)
    ctrl = FSMC(robot, high_speed(3), fuzzy=mine, scale_s=4.0)
    assert ctrl.fuzzy.input_scales == (4.0, 0.003)
    assert FSMC(robot, high_speed(3)).fuzzy.input_scales == (5.0, 0.001)


class _Bad:
    """A torque source whose step misbehaves in the way ``mode`` names."""

    name = "bad"

    def __init__(self, mode: str):
        self.mode = mode

    def initial_state(self, t0, q0, v0):
        return {}

    def step(self, t, q, v, state):
        late = t > 0.01
        if self.mode == "short" and late:
            return np.zeros(2), state, {}
        if self.mode == "list":
            return [0.0, 0.0, 0.0], state, {}
        if self.mode == "none" and late:
            return None
        if self.mode == "raises" and late:
            raise ZeroDivisionError("user bug")
        if self.mode == "signal":
            return np.zeros_like(q), state, {"x": np.zeros((q.shape[0], 2 if late else 3))}
        return np.zeros_like(q), state, {}


@pytest.mark.parametrize(
    "mode, match",
    [
        ("short", r"returned a torque of shape \(2,\); need \(1, 3\)"),
        ("none", r"must return \(tau, next_state, signals\)"),
        ("raises", r"controller bad.step\(t = 0.011 s\) raised ZeroDivisionError: user bug"),
        ("signal", r"controller signal 'x' at t = 0.011 s"),
    ],
)
def test_misbehaving_torque_source_is_named(robot, mode, match):
    with pytest.raises(InputError, match=match):
        simulate(robot, _Bad(mode), 0.05, np.zeros(3))


def test_torque_source_returning_a_list_is_accepted(robot):
    res = simulate(robot, _Bad("list"), 0.02, np.zeros(3))
    assert res.tau.shape == (21, 3) and np.all(res.tau == 0)


def test_empty_batch(robot):
    with pytest.raises(InputError, match="has no arm to simulate"):
        simulate(robot, ZERO, 0.05, np.zeros((0, 3)))


def test_record_given_as_a_string(robot):
    ctrl = make_controller("smc", robot, high_speed(3))
    with pytest.raises(InputError, match="not the string 'edot'"):
        simulate(robot, ctrl, 0.05, np.zeros(3), record="edot")


@pytest.mark.parametrize("controller", ["smc", "fsmc", "afsmc", "asmc", "pid", "ctc"])
def test_batched_gains_must_match_the_batch(robot, controller):
    kp = np.ones((2, 3)) * (10.0 if controller not in ("pid", "ctc") else 100.0)
    ctrl = make_controller(controller, robot, high_speed(3), {"kp": kp})
    for q0 in (np.zeros((3, 3)), np.zeros(3)):
        with pytest.raises(InputError, match="gains are for a batch of 2 arms, the run has"):
            simulate(robot, ctrl, 0.02, q0)


@pytest.mark.parametrize("where", ["q", "v"])
@pytest.mark.parametrize("realistic", [False, True])
def test_a_controller_cannot_move_the_arm_by_writing_into_its_inputs(where, realistic):
    """The state handed to a controller is the plant's: read-only, so a controller that writes
    into it fails with a message saying so instead of changing the run (it set q to 0 and
    v to 420 rad/s before)."""
    robot = af.RobotModel()

    class Writer:
        name = "writer"

        def initial_state(self, t0, q0, v0):
            return {}

        def step(self, t, q, v, state):
            if t > 0.005:
                (q if where == "q" else v)[:] = 0.0
            return np.zeros_like(q), state, {}

    kw = {"realism": af.Realism(friction=af.JointFriction(viscous=1.0))} if realistic else {}
    with pytest.raises(af.InputError, match=r"writer.step\(t = 0.006 s\).*read-only.*copy them"):
        af.simulate(robot, Writer(), 0.02, np.full(3, 0.1), **kw)


def test_memory_budget_error_states_the_duration_that_fits(robot, capsys):
    """The error carries the longest run that fits: it fits, and 1 % more does not; the CLI
    names --duration instead of the library's options (verify --duration 1e9)."""
    from armfuzzy.cli import main
    from armfuzzy.core.errors import MemoryBudgetError

    with pytest.raises(MemoryBudgetError) as info:
        simulate(robot, ZERO, 1.0, np.zeros(3), memory_budget=1e4)
    fit = info.value.duration_fit
    assert 0 < fit < 1.0 and info.value.budget == 1e4 and info.value.nbytes > 1e4
    simulate(robot, ZERO, fit, np.zeros(3), memory_budget=1e4)  # fits
    with pytest.raises(MemoryBudgetError):
        simulate(robot, ZERO, fit * 1.01 + 2e-3, np.zeros(3), memory_budget=1e4)
    code = main(["verify", "--duration", "1e6", "--out", "unused-folder"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "may last at most" in err
    assert "record_every" not in err and "memory_budget" not in err


def test_a_controller_built_for_another_arm_is_named_not_a_q0_shape(robot):
    """A thesis-arm controller on the UR5 was a q0 shape error, or numpy's broadcast error from
    inside the control law."""
    from armfuzzy import robots

    ur5 = robots.load("ur5")
    ctrl = make_controller("smc", robot, high_speed(3))
    for q0 in (np.zeros(3), np.zeros(6), np.zeros((4, 6))):
        with pytest.raises(InputError, match="built for a 3-joint arm.*plant has 6 joints"):
            simulate(ur5, ctrl, 0.01, q0)


@pytest.mark.parametrize(
    "scale, fragment",
    [
        (np.ones(2), "shape (2,); this arm has 3 joints"),
        (np.ones(4), "shape (4,); this arm has 3 joints"),
        (np.ones((3, 1)), "shape (3, 1)"),
        ("heavy", "must be a number or 3 numbers"),
        ([1.0, -1.0, 1.0], "joint 'joint2' -1"),
        ([np.nan, 1.0, 1.0], "joint 'joint1' nan"),
        ([1.0, 1.0, 0.0], "joint 'joint3' 0"),
    ],
)
def test_set_mass_scale_names_shape_and_joint(scale, fragment):
    """np.ones(2) on the 3-joint arm was numpy's broadcast error."""
    model = af.RobotModel()
    with pytest.raises(InputError) as info:
        model.set_mass_scale(scale)
    assert fragment in str(info.value), str(info.value)
    np.testing.assert_array_equal(
        model.mass(np.ones(3)), af.RobotModel().mass(np.ones(3))
    )  # as it was


# ---- second adversarial pass (issue 21): inputs that were a traceback or silently wrong -------
@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"dt": 1.0, "duration": 0.1}, "0.1 control periods"),
        ({"duration": 1e308}, "inf control periods"),
        ({"dt": 1e-320}, "inf control periods"),
        ({"samples": float("nan"), "random": {"model_error": [0.8, 1.2]}}, "samples: must be"),
        ({"samples": float("inf"), "random": {"model_error": [0.8, 1.2]}}, "samples: must be"),
        ({"samples": 2**62, "random": {"model_error": [0.8, 1.2]}}, "split it into studies"),
        ({"duration": 1e6}, "lower chunk_size or duration, or raise dt"),
        ({"gains": {"smc": {"kp": [[1, 1, 1], [2, 2, 2]]}}}, "values per run go in [gain_grid]"),
    ],
)
def test_a_study_that_no_run_could_finish_is_refused_up_front(kwargs, fragment):
    """They ran with every row 'failed' (exit 0), or raised numpy's errors, or dropped gains."""
    from armfuzzy.studies.sweep import Study

    with pytest.raises(InputError) as info:
        Study(controllers=("smc",), scenario="payload", **kwargs).check()
    assert fragment in str(info.value), str(info.value)


def test_a_numpy_integer_chunk_size_is_an_integer():
    from armfuzzy.studies.sweep import Study

    assert Study(controllers=("smc",), chunk_size=np.int64(2)).chunk_size == 2


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda r: None, "got NoneType"),
        (lambda r: {"t": r.t}, "got dict"),
        (lambda r: _replace(r, q=r.q[:, :2]), "result.v has shape"),
        (lambda r: _replace(r, t=r.t[:3]), "T = 3 samples"),
        (lambda r: _replace(r, t=r.t[::-1].copy()), "must increase"),
        (lambda r: _replace(r, diverged=np.zeros(2, bool)), "result.diverged has shape (2,)"),
    ],
)
def test_compute_indices_names_a_result_that_is_not_one(robot, make, fragment):
    """A reversed time axis gave a negative ITAE; the others raised numpy or attribute errors."""
    from armfuzzy.sim.metrics import compute_indices

    res = simulate(robot, make_controller("smc", robot, high_speed(3)), 0.05, np.zeros(3))
    with pytest.raises(InputError) as info:
        compute_indices(make(res))
    assert fragment in str(info.value), str(info.value)


def _replace(result, **changes):
    import dataclasses

    return dataclasses.replace(result, **changes)


@pytest.mark.parametrize("kind", ["fifo", "loop", "dangling", "folder", "empty"])
def test_input_files_that_are_not_files_are_named(tmp_path, kind):
    import os

    from armfuzzy.control.gains import load_gains
    from armfuzzy.studies.sweep import Study

    path = tmp_path / "in"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "loop":
        path.symlink_to(tmp_path / "other")
        (tmp_path / "other").symlink_to(path)
    elif kind == "dangling":
        path.symlink_to(tmp_path / "nowhere")
    elif kind == "folder":
        path.mkdir()
    words = {"fifo": "FIFO", "loop": "loop of symbolic links", "dangling": "dangling"}
    words |= {"folder": "is a folder", "empty": "is empty"}
    given = "" if kind == "empty" else path
    for call in (load_gains, Study.from_toml):
        with pytest.raises(InputError, match=words[kind]):
            call(given)  # a FIFO used to hang the spec reader
    if kind != "empty":
        with pytest.raises(af.URDFError, match=words[kind] if kind != "folder" else "folder"):
            af.RobotModel(given)


def test_a_second_tune_to_the_same_gains_file_is_refused(robot, tmp_path, lock_holder):

    from armfuzzy.core.locks import lock_beside
    from armfuzzy.studies.tuning import tune

    out = tmp_path / "g.json"
    with lock_holder(lock_beside(out)) as pid:
        sc = af.get_scenario("disturbance-1").with_(duration=0.2)
        with pytest.raises(InputError, match=f"is being written by pid {pid}"):
            tune("smc", sc, robot, n_particles=2, iters=1, checkpoint=out)
    assert list(tmp_path.iterdir()) == []


def test_an_unknown_campaign_controller_is_named():
    from armfuzzy.studies.robustness import run_campaign

    with pytest.raises(InputError, match="unknown controller 'bogus'"):
        run_campaign(budget="tiny", controllers=["bogus"])


# ---- third adversarial pass (issue 21) ---------------------------------------------------
def test_library_inputs_of_the_third_pass_are_named(robot, tmp_path):
    from armfuzzy.report.animation import export_html
    from armfuzzy.report.plotting import plot_comparison
    from armfuzzy.sim.metrics import compute_indices
    from armfuzzy.studies.tuning import tune

    res = simulate(robot, make_controller("smc", robot, high_speed(3)), 0.05, np.zeros(3))
    cases = [
        (lambda: simulate(robot, ZERO, 0.01, np.zeros(3), meta=[1]), "meta must be a mapping"),
        (lambda: compute_indices(_replace(res, signals={})), "records no tracking error 'e'"),
        (lambda: compute_indices(_replace(res, t=res.t[:, None])), "result.t must be 1-D"),
        (
            lambda: compute_indices(
                _replace(res, signals={**res.signals, "e": np.full_like(res.signals["e"], np.nan)})
            ),
            "non-finite values for a member not flagged diverged",
        ),
        (lambda: tune("smc", executor=object()), "executor must be one of"),
        (lambda: export_html([res], tmp_path / "x.html"), "got list"),
        (lambda: export_html({}, tmp_path / "x.html"), "nothing to animate"),
        (
            lambda: export_html(
                {"nan": _replace(res, q=np.full_like(res.q, np.nan))}, tmp_path / "x.html"
            ),
            "non-finite positions",
        ),  # fmt: skip
        (lambda: plot_comparison({}, tmp_path / "p.png", "t"), "non-empty mapping"),
        (lambda: plot_comparison({"smc": res}, tmp_path / "p.xyz", "t"), ".xyz is not a figure"),
        (lambda: af.compare("disturbance-1", ("smc",), duration=1e9), "come from the scenario"),
    ]
    for call, fragment in cases:
        with pytest.raises(InputError) as info:
            call()
        assert fragment in str(info.value), (fragment, str(info.value))
    assert list(tmp_path.iterdir()) == []


def test_urdf_numbers_in_links_are_checked(tmp_path):
    """An inertial origin of NaN was dropped by urdfdom (the link lost its inertia, exit 0)."""
    text = af.default_urdf_path().read_text()
    import re

    m = re.search(r'(<inertial>\s*<origin xyz=")([^"]*)(")', text)
    assert m is not None
    bad = text[: m.start(2)] + "nan 0 0" + text[m.end(2) :]
    path = tmp_path / "bad.urdf"
    path.write_text(bad)
    with pytest.raises(af.URDFError, match=r"link 'link1' <origin xyz> must be finite"):
        af.RobotModel(path)
    m = re.search(r'(<box size=")([^"]*)(")', text) or re.search(
        r'(<cylinder radius=")([^"]*)(")', text
    )
    if m is not None:
        path.write_text(text[: m.start(2)] + "1 2" + text[m.end(2) :])
        with pytest.raises(af.URDFError, match="needs"):
            af.RobotModel(path)
