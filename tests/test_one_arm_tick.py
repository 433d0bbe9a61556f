"""The one-arm tick calls ``pin.aba`` on 1-D rows instead of through the ``(B, n)`` closure: the
same Pinocchio calls on the same values, so the same bits, with and without a disturbance."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from armfuzzy import OpenLoop, RobotModel

sim = importlib.import_module("armfuzzy.sim.simulate")
engine = importlib.import_module("armfuzzy.sim.engine")


@pytest.mark.parametrize("disturbed", [False, True], ids=["no-disturbance", "disturbance"])
@pytest.mark.parametrize("substeps", [1, 3])
def test_rows_path_is_bit_identical_to_the_closure(disturbed, substeps):
    robot = RobotModel()
    n = robot.n
    q = np.array([[0.3, -0.7, 1.1]])
    v = np.array([[0.5, 2.0, -1.5]])
    tau = np.array([[4.0, -12.0, 3.0]])
    fn = (lambda t: np.array([1.0 + t, -2.0 * t, 0.5])) if disturbed else None
    results = []
    for rows in (False, True):
        dist = engine.Disturbance(fn, (1, n))
        work = tuple(np.empty((6, 1, n)))
        one_arm = (*robot._aba_one(), tuple(w[0] for w in work)) if rows else None
        q1, v1, bad = engine.integrate_tick(
            robot._aba_fn(), dist, q, v, tau, dist(0.0), 0.0, 1e-3 / substeps, substeps,
            1e6, 1e4, work, (2, 1, n), one_arm,
        )  # fmt: skip
        assert bad is None
        results.append((q1, v1))
    (qa, va), (qb, vb) = results
    assert qa.shape == qb.shape == (1, n)
    assert np.array_equal(qa, qb) and np.array_equal(va, vb)
    assert not np.array_equal(qa, q)  # the tick moved the arm


def test_simulate_one_arm_equals_the_closure_path(monkeypatch):
    # The same run with the rows path switched off (as for a mimic-joint model): same bits.
    robot = RobotModel()
    ctrl = OpenLoop(np.array([2.0, -5.0, 1.0]))
    kwargs = dict(substeps=2, disturbance=lambda t: np.array([0.0, 3.0 * t, -1.0]))
    rows = sim.simulate(robot, ctrl, 0.05, np.array([0.1, 0.2, 0.3]), **kwargs)
    monkeypatch.setattr(RobotModel, "_aba_one", lambda self: None)
    closure = sim.simulate(robot, ctrl, 0.05, np.array([0.1, 0.2, 0.3]), **kwargs)
    assert np.array_equal(rows.q, closure.q) and np.array_equal(rows.v, closure.v)
    assert np.abs(rows.v[-1]).max() > 0
