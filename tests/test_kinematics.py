"""Tool kinematics: closed form, finite differences and IK round trips."""

from __future__ import annotations

import numpy as np
import pytest

from armfuzzy import UnreachableError


def _fk_closed_form(q):
    a1, a12, a123 = q[0], q[0] + q[1], q.sum()
    return np.array(
        [
            np.cos(a1) + np.cos(a12) + np.cos(a123),
            np.sin(a1) + np.sin(a12) + np.sin(a123),
            np.angle(np.exp(1j * a123)),
        ]
    )


def test_fk_matches_closed_form(robot, rng):
    for q in rng.uniform(-np.pi, np.pi, (100, 3)):
        np.testing.assert_allclose(robot.fk(q), _fk_closed_form(q), atol=1e-12)


def test_world_frame_is_vertical_plane(robot):
    """Arm plane x-z with z up: q1 = +90 deg points the stretched arm straight up."""
    np.testing.assert_allclose(robot.tool_position([np.pi / 2, 0, 0]), [0, 0, 3], atol=1e-12)
    np.testing.assert_allclose(robot.tool_position([0, 0, 0]), [3, 0, 0], atol=1e-12)


def test_jacobian_matches_finite_differences(robot, rng):
    eps = 1e-6
    for q in rng.uniform(-np.pi, np.pi, (100, 3)):
        J = robot.jacobian(q)
        fd = np.empty((3, 3))
        for j in range(3):
            dq = np.zeros(3)
            dq[j] = eps
            diff = robot.fk(q + dq) - robot.fk(q - dq)
            diff[2] = np.angle(np.exp(1j * diff[2]))
            fd[:, j] = diff / (2 * eps)
        np.testing.assert_allclose(J, fd, atol=1e-7)
        np.testing.assert_allclose(np.linalg.det(J), np.sin(q[1]), atol=1e-9)


@pytest.mark.parametrize("elbow", ["up", "down"])
def test_ik_round_trip(robot, rng, elbow):
    q_true = rng.uniform(-np.pi, np.pi, (200, 3))
    targets = robot.fk(q_true)
    q = robot.ik(targets, elbow=elbow)
    np.testing.assert_allclose(robot.fk(q), targets, atol=1e-9)
    assert np.all(q[:, 1] <= 1e-12) if elbow == "up" else np.all(q[:, 1] >= -1e-12)


def test_ik_recovers_the_configuration_of_its_elbow(robot):
    q = np.array([0.3, -0.7, 1.1])
    np.testing.assert_allclose(robot.ik(robot.fk(q), elbow="up"), q, atol=1e-12)


def test_ik_out_of_reach(robot):
    with pytest.raises(UnreachableError, match="out of reach"):
        robot.ik([3.5, 0.0, 0.0])
    with pytest.raises(UnreachableError, match="out of reach"):
        robot.ik(np.array([[1.0, 1.0, 0.0], [5.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="elbow"):
        robot.ik([1.0, 1.0, 0.0], elbow="sideways")
