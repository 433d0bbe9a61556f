"""The fused (compiled) hot paths against the numpy reference paths they replace: bit-identical."""

from __future__ import annotations

import numpy as np
import pytest

from armfuzzy import RobotModel
from armfuzzy.control.controllers import FSMC, _fused_step, make_controller
from armfuzzy.core.errors import InputError
from armfuzzy.studies.scenarios import get_scenario

CASES = [
    ("smc", {}),
    ("smc", {"boundary_layer": 0.1}),
    ("smc", {"boundary_layer": [0.1, 0.0, 0.2]}),
    ("fsmc", {}),
    ("fsmc", {"scale_s": [5.0, 4.0, 3.0], "sdot_filter": 0.01}),
    ("afsmc", {}),
    ("afsmc", {"kf_min": [4000.0, 3000.0, 2000.0]}),
    ("afsmc", {"kp": np.linspace(5.0, 15.0, 12).reshape(4, 3)}),
]


@pytest.fixture(scope="module")
def robot():
    return RobotModel()


@pytest.mark.parametrize(("name", "gains"), CASES)
def test_fused_step_is_bit_identical_to_numpy_step(robot, name, gains):
    ctrl = make_controller(name, robot, get_scenario("high-speed").reference, gains)
    rng = np.random.default_rng(3)
    B = ctrl.batch_size or 5
    q = rng.normal(scale=0.3, size=(B, 3))
    v = rng.normal(size=(B, 3))
    state = ctrl.initial_state(0.0, q, v)
    for k in range(40):
        t = k * ctrl.dt
        tau, nxt, sig = ctrl.step(t, q, v, state)
        tau_ref, nxt_ref, sig_ref = ctrl.numpy_step(t, q, v, state)
        assert _fused_step(ctrl, ctrl._plan, t, q, v, state) is not None  # the fused path ran
        assert np.array_equal(tau, tau_ref)
        assert nxt.keys() == nxt_ref.keys() and sig.keys() == sig_ref.keys()
        for got, want in ((nxt, nxt_ref), (sig, sig_ref)):
            for key in want:
                assert np.array_equal(np.broadcast_to(got[key], np.shape(want[key])), want[key])
        state = nxt
        q = q + ctrl.dt * v + 0.002 * rng.normal(size=q.shape)


def test_subclass_with_its_own_law_takes_the_numpy_path(robot):
    class Halved(FSMC):
        def switching(self, s, sdot, e, ed, state):
            tau, extra = super().switching(s, sdot, e, ed, state)
            return 0.5 * tau, extra

    ref = get_scenario("high-speed").reference
    q = np.array([[0.3, -0.5, 0.8]])
    v = np.zeros((1, 3))
    half, full = Halved(robot, ref), FSMC(robot, ref)
    tau_h, _, sig = half.step(0.1, q, v, half.initial_state(0.0, q, v))
    tau_f, _, _ = full.step(0.1, q, v, full.initial_state(0.0, q, v))
    assert half._plan is False
    assert np.allclose(tau_h - sig["tau_eq"], 0.5 * (tau_f - sig["tau_eq"]))


def test_nan_input_is_named_as_before(robot):
    ctrl = make_controller("afsmc", robot, get_scenario("high-speed").reference)
    q = np.array([[0.3, np.nan, 0.8]])
    state = ctrl.initial_state(0.0, np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(InputError, match="NaN"):
        ctrl.step(0.1, q, np.zeros((1, 3)), state)


def test_wrong_state_shape_is_not_read_out_of_bounds(robot):
    ctrl = make_controller("smc", robot, get_scenario("high-speed").reference)
    q = np.zeros((2, 3))
    state = ctrl.initial_state(0.0, np.zeros((1, 3)), np.zeros((1, 3)))  # one arm, run has two
    tau, _, _ = ctrl.step(0.1, q, q, state)  # the numpy path broadcasts, as it always did
    tau_ref, _, _ = ctrl.numpy_step(0.1, q, q, state)
    assert np.array_equal(tau, tau_ref)


@pytest.mark.parametrize(
    "fn",
    [
        lambda t: (0.5 * t, 2, np.float64(-1.5)),
        lambda t: ([0.5 * t] * 3, (1, 2, 3), np.array(-1.5)),
        lambda t: (np.full(3, 0.5 * t), np.arange(3), np.full(3, -1.5, dtype=np.float32)),
    ],
)
def test_function_reference_without_broadcasting_keeps_values(fn):
    from armfuzzy.control.trajectories import FunctionReference

    ref = FunctionReference(fn, 3)
    for t in (0.0, 0.3):
        got = ref(t)
        want = [np.broadcast_to(np.asarray(x, dtype=float), (3,)) for x in fn(t)]
        for g, w in zip(got, want):
            assert g.shape == (3,) and g.dtype == np.float64
            assert np.array_equal(g, w)


def test_plain_import_loads_neither_numba_nor_plotting_libraries():
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", "import sys, armfuzzy; print(sorted(sys.modules))"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for heavy in ("numba", "scipy", "matplotlib", "meshcat", "pandas"):
        assert f"'{heavy}'" not in out, heavy


def test_kernels_compile_at_first_call_and_replace_themselves():
    from armfuzzy.sim import _rk4_kernel

    q = np.zeros((1, 3))
    out = np.empty((2, 1, 3))
    assert _rk4_kernel.combine_into(q, q, q, q, q, q, q, q, q, 1e-3, 1.0, 1.0, out)
    assert type(_rk4_kernel.combine_into).__name__ == "CPUDispatcher"


def test_threads_setting_rebuilds_the_pool_and_keeps_results(robot):
    q = np.random.default_rng(0).normal(size=(20, 3))
    one = robot.copy()
    two = robot.copy()
    two.threads = 2
    assert two.threads == 2 and one.threads == 1
    assert np.array_equal(one._aba(q, q, q), two._aba(q, q, q))
    assert np.array_equal(one._rnea(q, q, q), two._rnea(q, q, q))
    with pytest.raises(InputError, match="threads"):
        two.threads = 0


def test_fused_step_with_user_systems_of_other_sizes(robot):
    """Packed systems of 3 and 5 sets, consequents far apart (the segment range the kernel
    visits must still hold every fired set)."""
    from armfuzzy.control.controllers import AFSMC
    from armfuzzy.control.fuzzy import FuzzyVariable, MamdaniSystem

    three = ("N", "Z", "P")
    five = ("NB", "NS", "Z", "PS", "PB")
    fuzzy = MamdaniSystem(
        (FuzzyVariable.uniform("s", -1, 1, three), FuzzyVariable.uniform("sd", -1, 1, five)),
        FuzzyVariable("u", (-1.0, -0.2, 0.1, 0.5, 1.0), five),
        [
            ["PB", "NB", "PB", "NB", "Z"],
            ["NB", "PB", "Z", "PB", "NB"],
            ["Z", "NS", "PS", "NB", "PB"],
        ],
        input_scales=(4.0, 0.002),
    )
    supervisor = MamdaniSystem(
        (
            FuzzyVariable.uniform("e", -0.02, 0.02, five),
            FuzzyVariable.uniform("ed", -0.1, 0.1, three),
        ),
        FuzzyVariable.uniform("K", 3000.0, 8000.0, three),
        [[2, 0, 2], [0, 2, 0], [1, 1, 1], [2, 0, 2], [0, 0, 2]],
    )
    ctrl = AFSMC(robot, get_scenario("high-speed").reference, fuzzy=fuzzy, supervisor=supervisor)
    rng = np.random.default_rng(5)
    q = rng.normal(scale=0.05, size=(6, 3))
    v = rng.normal(scale=0.5, size=(6, 3))
    state = ctrl.initial_state(0.0, q, v)
    for k in range(30):
        got = ctrl.step(k * ctrl.dt, q, v, state)
        want = ctrl.numpy_step(k * ctrl.dt, q, v, state)
        assert _fused_step(ctrl, ctrl._plan, k * ctrl.dt, q, v, state) is not None
        assert np.array_equal(got[0], want[0])
        assert np.array_equal(got[2]["K_f"], want[2]["K_f"])
        state = got[1]
        q = q + 0.01 * rng.normal(size=q.shape)


def test_inputs_numba_cannot_type_take_the_numpy_path(robot):
    # An object array makes numba's typing fail (a NumbaError, not a TypeError): the fused step
    # gives way to the numpy path instead of raising.
    ctrl = make_controller("fsmc", robot, get_scenario("high-speed").reference)
    q = np.array([[0.3, -0.5, 0.8]])
    state = ctrl.initial_state(0.0, q, np.zeros((1, 3)))
    ctrl.step(0.1, q, np.zeros((1, 3)), state)  # builds the plan
    assert _fused_step(ctrl, ctrl._plan, 0.1, q.astype(object), np.zeros((1, 3)), state) is None


def test_a_kernel_failure_is_not_hidden_by_the_numpy_path(robot, monkeypatch):
    from armfuzzy.control import kernels as _fuzzy_kernel

    ctrl = make_controller("fsmc", robot, get_scenario("high-speed").reference)
    q = np.array([[0.3, -0.5, 0.8]])
    state = ctrl.initial_state(0.0, q, np.zeros((1, 3)))

    def broken(*args):
        raise RuntimeError("kernel bug")

    monkeypatch.setattr(_fuzzy_kernel, "sliding_step", broken)
    with pytest.raises(RuntimeError, match="kernel bug"):
        ctrl.step(0.1, q, np.zeros((1, 3)), state)
