"""Open-loop model verification (thesis section 3.4, Figures 3.3-3.5).

From q(0) = (30, 40, 20) deg, v(0) = 0 the arm runs 10 s open loop under a constant torque
tau = 0, (+20, 0, 0) or (-20, 0, 0) N m. The thesis's prose says q1 *rises* under +20 N m; with the
arm's own gravity (about 380 N m on joint 1 at q(0)) 20 N m cannot hold it, so the arm falls in
all three cases. This module reproduces the scenario faithfully and reports what the physics does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.protocol import OpenLoop
from ..robot.model import RobotModel
from ..sim.result import SimulationResult
from ..sim.simulate import simulate

#: Initial joint angles of the thesis's verification runs [rad].
VERIFICATION_Q0 = np.deg2rad([30.0, 40.0, 20.0])

#: The three constant torques of Figures 3.3, 3.4 and 3.5 [N m].
VERIFICATION_TORQUES: dict[str, np.ndarray] = {
    "tau=0": np.array([0.0, 0.0, 0.0]),
    "tau1=+20": np.array([20.0, 0.0, 0.0]),
    "tau1=-20": np.array([-20.0, 0.0, 0.0]),
}


@dataclass(frozen=True)
class VerificationRun:
    """One open-loop run with its summary numbers."""

    name: str
    torque: np.ndarray
    result: SimulationResult
    energy_drift: float  #: max |E(t) - E(0)| [J]; meaningful only for tau = 0 (conservative)

    def summary(self) -> dict:
        """Initial and final angles, q1's range, whether q1 rises at first, the energy drift."""
        q = self.result.q
        return {
            "torque_Nm": self.torque.tolist(),
            "q_initial_rad": q[0].tolist(),
            "q_final_rad": q[-1].tolist(),
            "q1_min_rad": float(q[:, 0].min()),
            "q1_max_rad": float(q[:, 0].max()),
            "q1_rises_at_start": bool(q[min(100, len(q) - 1), 0] > q[0, 0]),
            "energy_drift_J": self.energy_drift,
        }


def run_open_loop_verification(
    robot: RobotModel | None = None, duration: float = 10.0, dt: float = 1e-3, substeps: int = 1
) -> dict[str, VerificationRun]:
    """Run the three open-loop cases, keyed ``"tau=0"``, ``"tau1=+20"``, ``"tau1=-20"``."""
    robot = robot if robot is not None else RobotModel()
    q0 = VERIFICATION_Q0 if robot.n == 3 else np.zeros(robot.n)
    runs = {}
    for name, torque in VERIFICATION_TORQUES.items():
        tau = torque if robot.n == 3 else np.zeros(robot.n)
        res = simulate(
            robot,
            OpenLoop(tau),
            duration,
            q0,
            dt=dt,
            substeps=substeps,
            meta={"scenario": f"open-loop {name}"},
        )
        energy = robot.energy(res.q, res.v)
        runs[name] = VerificationRun(name, tau, res, float(np.abs(energy - energy[0]).max()))
    return runs
