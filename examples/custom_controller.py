"""Your own controller beside the built-in ones: PD plus gravity compensation on a Panda.

A controller is any object with ``initial_state`` and ``step`` (the ``TorqueSource`` protocol:
explicit state in, explicit state out). Registering a ``ControllerSpec`` makes it known to
``make_controller``, gains files, ``compare``, tuning, plots and the HTML colours.

    python examples/custom_controller.py --out custom-output [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import armfuzzy as af
from armfuzzy.report.plotting import plot_comparison
from armfuzzy.sim.metrics import compute_indices
from armfuzzy.studies.scenarios import get_scenario


class GravityPD:
    """tau = K_p e + K_d edot + g(q): PD with model-based gravity compensation.

    Parameters
    ----------
    model : RobotModel
        Nominal model (for g).
    reference : callable ``t -> (q_d, v_d, a_d)``
    kp, kd : gains [N m/rad], [N m s/rad]: scalars, per joint ``(n,)`` or per arm of a batch
        ``(B, n)`` (what PSO passes when it evaluates a swarm as one batch)
    dt : float s
        Control period.
    """

    name = "gpd"

    def __init__(self, model: af.RobotModel, reference, *, kp=100.0, kd=10.0, dt: float = 1e-3):
        self.model, self.reference, self.dt = model, reference, dt
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        for name, gain in (("kp", self.kp), ("kd", self.kd)):
            if gain.ndim > 2 or (gain.ndim and gain.shape[-1] != model.n):
                raise af.InputError(f"{name} must be a scalar, ({model.n},) or (B, {model.n})")

    def initial_state(self, t0, q0, v0):
        return {}

    def step(self, t, q, v, state):
        qd, vd, _ = self.reference(t)
        e, ed = qd - q, vd - v
        tau = self.kp * e + self.kd * ed + self.model.gravity(q)
        return tau, state, {"q_d": qd, "v_d": vd, "e": e, "edot": ed}


def _sized_gains(robot: af.RobotModel, reference, dt: float) -> dict[str, object]:
    # Reuse the PID sizing (kp, kd from the effective inertia) for a fair comparison.
    pid = af.default_gains("pid", robot, reference, dt=dt)
    return {"kp": pid["kp"], "kd": pid["kd"]}


SPEC = af.ControllerSpec(
    name="gpd",
    label="PD+g",
    cls=GravityPD,
    law="tau = K_p e + K_d edot + g(q)",
    colour="#8c564b",
    gains=(af.GainSpec("kp", "N m/rad", "stiffness"), af.GainSpec("kd", "N m s/rad", "damping")),
    thesis_defaults={"kp": 5000.0, "kd": 500.0},
    robot_defaults=_sized_gains,
    tuned=("kp", "kd"),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="custom-output", help="output folder")
    parser.add_argument("--quick", action="store_true", help="2 s instead of the full scenario")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    if "gpd" not in af.REGISTRY:
        af.register(SPEC)
    panda = af.robots.load("panda")
    scenario = get_scenario("disturbance-1", panda)
    if args.quick:
        scenario = scenario.with_(duration=2.0)
    runs = af.compare(scenario, ("gpd", "pid", "ctc", "afsmc"), panda)
    for name, res in runs.items():
        idx = compute_indices(res)
        print(f"{name:6s} ITAE {idx['itae']:.4g} rad s^2, RMS error {idx['rmse']:.4g} rad")
    figure = plot_comparison(runs, out / "custom_controller.png", "Panda, disturbance-1")
    print(f"figure: {figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
