"""References: minimum-jerk through waypoints, sampled splines at rest, user functions."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from armfuzzy import InputError, robots
from armfuzzy.control.trajectories import (
    FunctionReference,
    MinimumJerkReference,
    SampledReference,
    ShapedProfile,
    high_speed,
    high_speed_profile,
)

WAYPOINTS = np.array([[0.0, 1.0, -0.5], [0.8, 1.0, 0.5], [-0.4, 0.2, 0.5], [0.1, 0.3, -1.0]])
DURATIONS = np.array([1.5, 0.7, 2.0])


def _quintic(q0: float, q1: float, T: float) -> np.ndarray:
    """Coefficients (ascending powers of t) of the quintic with rest at both ends, by solving
    its six boundary conditions rather than from the closed form the module uses."""
    A = np.array(
        [
            [1, 0, 0, 0, 0, 0],
            [0, 1, 0, 0, 0, 0],
            [0, 0, 2, 0, 0, 0],
            [1, T, T**2, T**3, T**4, T**5],
            [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
            [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3],
        ],
        dtype=float,
    )
    return np.linalg.solve(A, [q0, 0, 0, q1, 0, 0])


def _independent(t: float):
    times = np.concatenate(([0.0], np.cumsum(DURATIONS)))
    k = min(np.searchsorted(times, t, side="right") - 1, len(DURATIONS) - 1)
    tau = t - times[k]
    out = []
    for j in range(WAYPOINTS.shape[1]):
        c = _quintic(WAYPOINTS[k, j], WAYPOINTS[k + 1, j], DURATIONS[k])
        poly = np.polynomial.Polynomial(c)
        out.append([poly(tau), poly.deriv(1)(tau), poly.deriv(2)(tau)])
    return np.array(out).T  # (3, n)


def test_min_jerk_matches_an_independent_quintic():
    ref = MinimumJerkReference(WAYPOINTS, DURATIONS)
    for t in np.linspace(0.01, DURATIONS.sum() - 0.01, 97):
        q, v, a = ref(t)
        expect = _independent(t)
        np.testing.assert_allclose(q, expect[0], atol=1e-12)
        np.testing.assert_allclose(v, expect[1], atol=1e-10)
        np.testing.assert_allclose(a, expect[2], atol=1e-9)


def test_min_jerk_derivatives_are_finite_differences_of_the_position():
    ref = MinimumJerkReference(WAYPOINTS, DURATIONS)
    t = np.linspace(0.02, DURATIONS.sum() - 0.02, 400)
    h = 1e-6
    q, v, a = ref.sample(t)
    qp, vp, _ = ref.sample(t + h)
    qm, vm, _ = ref.sample(t - h)
    np.testing.assert_allclose(v, (qp - qm) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=1e-6)


def test_min_jerk_stops_at_every_waypoint_and_holds_the_ends():
    ref = MinimumJerkReference(WAYPOINTS, DURATIONS)
    times = np.concatenate(([0.0], np.cumsum(DURATIONS)))
    assert ref.duration == pytest.approx(DURATIONS.sum())
    np.testing.assert_allclose(ref.times, times)
    for k, tk in enumerate(times):
        for t in (tk, tk + 1e-12, max(tk - 1e-12, 0.0)):
            q, v, a = ref(t)
            np.testing.assert_allclose(q, WAYPOINTS[k], atol=1e-9)
            np.testing.assert_allclose(v, 0.0, atol=1e-9)
            np.testing.assert_allclose(a, 0.0, atol=1e-9)
    for t in (ref.duration + 0.5, 100.0):
        q, v, a = ref(t)
        np.testing.assert_array_equal(q, WAYPOINTS[-1])
        assert not v.any() and not a.any()
    q, v, a = ref(-1.0)
    np.testing.assert_array_equal(q, WAYPOINTS[0])
    assert not v.any() and not a.any()


def test_min_jerk_sample_equals_calls_and_peaks_are_the_closed_form():
    ref = MinimumJerkReference(WAYPOINTS, DURATIONS)
    t = np.linspace(-0.5, ref.duration + 0.5, 2001)
    qs, vs, as_ = ref.sample(t)
    calls = [ref(float(x)) for x in t]
    np.testing.assert_allclose(qs, [c[0] for c in calls], atol=1e-12)
    np.testing.assert_allclose(vs, [c[1] for c in calls], atol=1e-12)
    np.testing.assert_allclose(as_, [c[2] for c in calls], atol=1e-12)
    dense = np.linspace(0, ref.duration, 200001)
    _, v, a = ref.sample(dense)
    np.testing.assert_allclose(np.abs(v).max(0), ref.peak_velocity, rtol=1e-6)
    np.testing.assert_allclose(np.abs(a).max(0), ref.peak_acceleration, rtol=1e-4)


def test_min_jerk_at_times_and_one_joint():
    ref = MinimumJerkReference.at_times([0.0, 2.0, 1.0], [0.0, 1.0, 3.0])
    assert ref.n_joints == 1
    np.testing.assert_allclose(ref.durations, [1.0, 2.0])
    assert ref(0.5)[0][0] == pytest.approx(1.0)  # half-way in time is half-way in position


def test_non_increasing_waypoint_times_are_refused():
    with pytest.raises(InputError, match=r"strictly increasing: times\[2\] = 1.0 s follows"):
        MinimumJerkReference.at_times(WAYPOINTS[:3], [0.0, 1.0, 1.0])
    with pytest.raises(InputError, match="must start at 0 s"):
        MinimumJerkReference.at_times(WAYPOINTS[:2], [0.5, 1.0])


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf])
def test_segment_durations_must_be_positive(bad):
    with pytest.raises(InputError, match=r"durations must be finite and > 0 s .*segment 1 has"):
        MinimumJerkReference(WAYPOINTS, [1.0, bad, 1.0])


def test_waypoint_and_duration_shapes_are_checked():
    with pytest.raises(InputError, match=r"4 waypoints need 3 segment durations, got 2"):
        MinimumJerkReference(WAYPOINTS, [1.0, 1.0])
    with pytest.raises(InputError, match=r"shape \(K >= 2, n\), got shape \(1, 3\)"):
        MinimumJerkReference(WAYPOINTS[:1], [])
    with pytest.raises(InputError, match="waypoint 1 is not finite"):
        MinimumJerkReference([[0.0, 0.0], [np.nan, 1.0]], [1.0])


# ------------------------------------------------------------------ sized from a robot
@pytest.fixture(scope="module")
def ur5():
    return robots.load("ur5")


@pytest.fixture(scope="module")
def panda():
    return robots.load("panda")


def test_for_robot_paces_each_segment_by_its_slowest_joint(panda):
    home = np.array([0.0, 0.0, 0.0, -1.5708, 0.0, 1.8675, 0.0])
    target = home + np.array([1.0, 0.2, 0.0, 0.5, 1.5, 0.1, 0.0])
    ref = MinimumJerkReference.for_robot(panda, [home, target, home], velocity_fraction=0.5)
    # Joint 5 moves 1.5 rad against a 2.61 rad/s limit: T = 1.875 * 1.5 / (0.5 * 2.61).
    np.testing.assert_allclose(ref.durations, [1.875 * 1.5 / (0.5 * 2.61)] * 2)
    t = np.linspace(0, ref.duration, 100001)
    _, v, _ = ref.sample(t)
    frac = np.abs(v).max(0) / panda.velocity_limit
    assert frac.max() == pytest.approx(0.5, rel=1e-6)
    assert np.all(frac <= 0.5 + 1e-9)
    # Joint 1: 1 rad against 2.175 rad/s in the same time: 1/1.5 * 2.61/2.175 * 50 %.
    assert frac[0] == pytest.approx(0.5 * 2.61 / 2.175 / 1.5, rel=1e-6)


def test_for_robot_min_duration_and_prepended_initial_state(ur5):
    q0 = np.zeros(6)
    ref = MinimumJerkReference.for_robot(ur5, np.full(6, 0.01), q0=q0, min_duration=0.8)
    assert ref.waypoints.shape == (2, 6)  # a single (n,) target: q0 was prepended
    np.testing.assert_array_equal(ref.waypoints[0], q0)
    np.testing.assert_allclose(ref.durations, [0.8])  # 1 cm needs far less than 0.8 s
    np.testing.assert_array_equal(ref(0.0)[0], q0)
    same = MinimumJerkReference.for_robot(ur5, [q0, np.ones(6)], q0=q0)
    assert same.waypoints.shape == (2, 6)  # already starting at q0: nothing prepended


def test_for_robot_waypoint_outside_the_limits_names_index_joint_and_limit(panda):
    home = np.array([0.0, 0.0, 0.0, -1.5708, 0.0, 1.8675, 0.0])
    bad = home.copy()
    bad[3] = 0.0  # the Panda's joint 4 range is [-3.0718, -0.0698]
    with pytest.raises(
        InputError,
        match=r"waypoint 2: joint 'panda_joint4' = 0 rad is above its upper position limit "
        r"-0.0698 rad",
    ):
        MinimumJerkReference.for_robot(panda, [home, home, bad])
    with pytest.raises(InputError, match=r"initial state q0: joint 'panda_joint4' = 0 rad"):
        MinimumJerkReference.for_robot(panda, [home], q0=np.zeros(7))
    low = home.copy()
    low[1] = -2.0
    with pytest.raises(
        InputError, match=r"waypoint 0: joint 'panda_joint2' = -2 rad is below its lower"
    ):
        MinimumJerkReference.for_robot(panda, [low, home])


def test_for_robot_waypoint_length_mismatch_names_both(ur5):
    with pytest.raises(
        InputError, match=r"waypoints have 5 values per waypoint .* but the robot has 6 joints"
    ):
        MinimumJerkReference.for_robot(ur5, np.zeros((3, 5)))
    with pytest.raises(InputError, match=r"q0 must be finite with shape \(6,\)"):
        MinimumJerkReference.for_robot(ur5, np.zeros((3, 6)), q0=np.zeros(5))


def test_for_robot_checks_its_settings():
    arm = SimpleNamespace(
        n=1,
        joint_names=["j"],
        position_lower=np.array([-1.0]),
        position_upper=np.array([1.0]),
        velocity_limit=np.array([np.inf]),
    )
    ref = MinimumJerkReference.for_robot(arm, [0.0, 0.5, -0.5], min_duration=0.3)
    np.testing.assert_allclose(ref.durations, [0.3, 0.3])  # no velocity limit: the minimum
    with pytest.raises(InputError, match=r"velocity_fraction must be in \(0, 1\]"):
        MinimumJerkReference.for_robot(arm, [0.0, 0.5], velocity_fraction=1.5)
    with pytest.raises(InputError, match="min_duration must be a finite number > 0"):
        MinimumJerkReference.for_robot(arm, [0.0, 0.5], min_duration=0.0)
    with pytest.raises(InputError, match="at least 2 waypoints"):
        MinimumJerkReference.for_robot(arm, [0.5])


# ------------------------------------------------------------------ sampled spline
def test_sampled_reference_starts_and_ends_at_rest():
    t = np.linspace(0.0, 3.0, 31)
    q = np.column_stack([0.5 * np.sin(t), np.cos(2 * t)])  # moving at both ends
    ref = SampledReference(t, q)
    for te in (0.0, 3.0):
        qe, ve, _ = ref(te)
        np.testing.assert_allclose(ve, 0.0, atol=1e-12)
        np.testing.assert_allclose(qe, q[0] if te == 0 else q[-1], atol=1e-12)
    for ti, qi in zip(t, q, strict=True):  # still interpolates every sample
        np.testing.assert_allclose(ref(ti)[0], qi, atol=1e-12)
    for te, qe in ((-1.0, q[0]), (5.0, q[-1])):
        qh, vh, ah = ref(te)
        np.testing.assert_array_equal(qh, qe)
        assert not vh.any() and not ah.any()
    natural = SampledReference(t, q, boundary="natural")
    assert np.abs(natural(0.0)[1]).max() > 0.1  # the natural spline does not stop
    np.testing.assert_allclose(natural(0.0)[2], 0.0, atol=1e-9)


def test_sampled_reference_sample_matches_calls():
    t = np.linspace(0.0, 2.0, 11)
    ref = SampledReference(t, np.column_stack([t**2, np.sin(t)]))
    ts = np.linspace(-0.5, 2.5, 301)
    qs, vs, as_ = ref.sample(ts)
    for k, ti in enumerate(ts):
        q, v, a = ref(float(ti))
        np.testing.assert_allclose(qs[k], q, atol=1e-12)
        np.testing.assert_allclose(vs[k], v, atol=1e-12)
        np.testing.assert_allclose(as_[k], a, atol=1e-12)
    with pytest.raises(InputError, match="boundary must be 'rest' or 'natural'"):
        SampledReference(t, t, boundary="clamped")


# ------------------------------------------------------------------ user functions
def _old_function_reference(fn, n):
    """The previous implementation (three np.broadcast_to), kept to compare outputs."""

    def call(t):
        q, v, a = fn(t)
        return tuple(np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in (q, v, a))

    return call


@pytest.mark.parametrize(
    "fn",
    [
        lambda t: high_speed(3)(t),
        lambda t: (np.sin(t), [1, 2, 3], np.float32(t)),
        lambda t: (np.full(3, t, dtype=np.float32), 0.0, np.array([t, 2 * t, 3 * t])),
    ],
    ids=["float64-arrays", "mixed", "float32"],
)
def test_function_reference_outputs_are_bit_identical_to_before(fn):
    new, old = FunctionReference(fn, 3), _old_function_reference(fn, 3)
    for t in np.linspace(0, 2, 17):
        for a, b in zip(new(t), old(t), strict=True):
            assert a.shape == (3,) and a.dtype == np.float64
            np.testing.assert_array_equal(a, b)


def test_function_reference_passes_float64_arrays_through():
    out = (np.zeros(2), np.ones(2), np.full(2, 2.0))
    ref = FunctionReference(lambda t: out, 2)
    assert all(a is b for a, b in zip(ref(0.0), out, strict=True))


def test_function_reference_checks_shapes_on_the_first_call():
    with pytest.raises(InputError, match=r"reference v_d must be a scalar or shape \(3,\), got"):
        FunctionReference(lambda t: (np.zeros(3), np.zeros(2), 0.0), 3)(0.0)
    with pytest.raises(InputError, match=r"must return \(q_d, v_d, a_d\)"):
        FunctionReference(lambda t: np.zeros(2), 3)(0.0)


def test_shaped_profile_is_the_thesis_profile_about_its_midpoint():
    ref = ShapedProfile(high_speed_profile, np.array([1.0, 0.5]), np.array([1.0, 0.2]), 2.0)
    for t in np.linspace(0, 6, 13):
        q, v, a = ref(t)
        c = np.cos(np.pi * t / 2)
        s = np.sin(np.pi * t / 2)
        np.testing.assert_allclose(q, [1.0 - c, 0.5 - 0.2 * c], atol=1e-12)
        np.testing.assert_allclose(v, [np.pi / 2 * s, 0.2 * np.pi / 2 * s], atol=1e-12)
        np.testing.assert_allclose(
            a, [(np.pi / 2) ** 2 * c, 0.2 * (np.pi / 2) ** 2 * c], atol=1e-12
        )
    with pytest.raises(InputError, match=r"must both be \(n,\)"):
        ShapedProfile(high_speed_profile, np.zeros(2), np.zeros(3))
