"""Dynamics calls for one state: armfuzzy API vs raw Pinocchio vs closed-form numpy.

Run: ``pytest benchmarks/ --benchmark-group-by=group``. The wrapper should cost at most ~2x
the raw Pinocchio call.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armfuzzy import OpenLoop, RobotModel, simulate

from . import closed_form_3r as cf

Q = np.array([0.3, -0.5, 0.8])
V = np.array([0.4, 0.2, -0.6])
TAU = np.array([100.0, 50.0, 10.0])


@pytest.fixture(scope="module")
def robot():
    return RobotModel()


def test_closed_form_baseline_is_correct(robot):
    np.testing.assert_allclose(cf.mass_matrix(Q), robot.mass(Q), atol=1e-10)
    np.testing.assert_allclose(cf.nonlinear_effects(Q, V), robot.nle(Q, V), atol=1e-10)
    np.testing.assert_allclose(
        cf.forward_dynamics(Q, V, TAU), robot.forward_dynamics(Q, V, TAU), atol=1e-9
    )


@pytest.mark.benchmark(group="mass M(q)")
@pytest.mark.parametrize("impl", ["armfuzzy", "pinocchio", "closed-form"])
def test_mass(benchmark, robot, impl):
    m, d = robot.model, robot.data
    fn = {
        "armfuzzy": lambda: robot.mass(Q),
        "pinocchio": lambda: pin.crba(m, d, Q),
        "closed-form": lambda: cf.mass_matrix(Q),
    }[impl]
    benchmark(fn)


@pytest.mark.benchmark(group="nle C(q,v)v+g")
@pytest.mark.parametrize("impl", ["armfuzzy", "pinocchio", "closed-form"])
def test_nle(benchmark, robot, impl):
    m, d = robot.model, robot.data
    fn = {
        "armfuzzy": lambda: robot.nle(Q, V),
        "pinocchio": lambda: pin.nonLinearEffects(m, d, Q, V),
        "closed-form": lambda: cf.nonlinear_effects(Q, V),
    }[impl]
    benchmark(fn)


@pytest.mark.benchmark(group="forward dynamics (ABA)")
@pytest.mark.parametrize("impl", ["armfuzzy", "pinocchio", "closed-form"])
def test_aba(benchmark, robot, impl):
    m, d = robot.model, robot.data
    fn = {
        "armfuzzy": lambda: robot.forward_dynamics(Q, V, TAU),
        "pinocchio": lambda: pin.aba(m, d, Q, V, TAU),
        "closed-form": lambda: cf.forward_dynamics(Q, V, TAU),
    }[impl]
    benchmark(fn)


@pytest.mark.benchmark(group="open-loop simulated second (1 kHz, RK4)")
def test_open_loop_second(benchmark, robot):
    source = OpenLoop(np.zeros(3))
    res = benchmark(simulate, robot, source, 1.0, np.deg2rad([30, 40, 20]))
    assert res.q.shape == (1001, 3)
