"""Property-based tests over the public API: every call either succeeds with finite output or
raises an armfuzzy error -- never a raw numpy/Pinocchio exception, never NaN."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from armfuzzy import ArmfuzzyError, OpenLoop, RobotModel, simulate
from armfuzzy.control.controllers import CONTROLLERS, make_controller
from armfuzzy.control.trajectories import high_speed
from armfuzzy.sim.metrics import compute_indices

ROBOT = RobotModel()
SETTINGS = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,  # reproducible in CI: the same examples every run
    suppress_health_check=[HealthCheck.too_slow],
)

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(-1e3, 1e3, allow_nan=False)
weird_scalars = st.one_of(
    floats,
    st.integers(-5, 5),
    st.booleans(),
    st.none(),
    st.text(max_size=3),
    st.complex_numbers(max_magnitude=5),
)
arrays_any = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.float32, np.int64, np.complex128, np.bool_]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
    elements=None,
)
vectors = st.one_of(
    arrays_any,
    weird_scalars,
    st.lists(weird_scalars, max_size=4),
    st.lists(st.lists(finite, min_size=2, max_size=4), min_size=1, max_size=3),
)


def _outcome(fn):
    """Run ``fn``; an armfuzzy error is fine, any other exception fails the property."""
    try:
        return fn()
    except ArmfuzzyError:
        return None


def _finite(x) -> bool:
    return bool(np.all(np.isfinite(np.asarray(x, dtype=float))))


@SETTINGS
@given(q=vectors)
def test_mass_and_gravity_any_input(q):
    for method in (ROBOT.mass, ROBOT.gravity, ROBOT.fk, ROBOT.jacobian):
        out = _outcome(lambda m=method: m(q))
        assert out is None or _finite(out)


@SETTINGS
@given(q=vectors, v=vectors, tau=vectors)
def test_dynamics_any_input(q, v, tau):
    for out in (
        _outcome(lambda: ROBOT.nle(q, v)),
        _outcome(lambda: ROBOT.forward_dynamics(q, v, tau)),
        _outcome(lambda: ROBOT.inverse_dynamics(q, v, tau)),
    ):
        assert out is None or _finite(out)


@SETTINGS
@given(
    duration=st.one_of(st.floats(-1, 0.03), weird_scalars),
    dt=st.one_of(st.sampled_from([1e-3, 2e-3, 5e-4, 0.05, 0.0]), weird_scalars),
    substeps=st.one_of(st.integers(-1, 3), weird_scalars),
    record_every=st.one_of(st.integers(-1, 40), weird_scalars),
    q0=vectors,
    v0=st.one_of(st.none(), vectors),
)
def test_simulate_any_arguments(duration, dt, substeps, record_every, q0, v0):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a rounded duration warns; that is documented
        res = _outcome(
            lambda: simulate(
                ROBOT,
                OpenLoop(np.zeros(3)),
                duration,
                q0,
                v0,
                dt=dt,
                substeps=substeps,
                record_every=record_every,
            )
        )
    if res is not None:
        assert _finite(res.q) and _finite(res.v) and _finite(res.tau)
        assert res.t.size >= 2


gain_values = st.one_of(
    st.floats(-10, 1e4),
    floats,
    weird_scalars,
    st.lists(st.floats(-10, 1e4), min_size=1, max_size=4),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
)


@SETTINGS
@given(
    controller=st.sampled_from(CONTROLLERS),
    gain=st.sampled_from(
        [
            "kp",
            "ki",
            "kd",
            "k",
            "kf",
            "boundary_layer",
            "scale_s",
            "scale_sdot",
            "sdot_filter",
            "k0",
            "gamma",
            "dead_zone",
            "leak",
            "k_min",
            "k_max",
            "supervisor",
            "nonsense",
        ]
    ),
    value=gain_values,
)
def test_controllers_any_gain(controller, gain, value):
    ctrl = _outcome(lambda: make_controller(controller, ROBOT, high_speed(3), {gain: value}))
    if ctrl is None:
        return
    res = _outcome(lambda: simulate(ROBOT, ctrl, 0.02, np.zeros(3)))
    if res is not None:
        indices = compute_indices(res)
        assert isinstance(indices.pop("limit_verdict"), str)  # words, not a number
        for key, val in indices.items():
            if key != "settling_time":
                assert _finite(val), (key, val)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_default_controller_is_finite(controller):
    ctrl = make_controller(controller, ROBOT, high_speed(3))
    res = simulate(ROBOT, ctrl, 0.05, np.zeros(3))
    assert _finite(res.tau) and not res.diverged
