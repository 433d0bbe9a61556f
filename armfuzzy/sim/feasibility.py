"""Whether a task is within the arm's limits at all, before any controller runs.

The torque any controller must give to track the reference exactly is its inverse dynamics
on the plant (its payload and mass schedule included) plus the plant's declared friction,
less the disturbance: ``tau_need(t) = M q̈_d + C q̇_d + g + tau_f(q̇_d) - tau_d(t)``. Where
``|tau_need|`` exceeds a joint's effort limit, or ``|q̇_d|`` its velocity limit, no controller
can track within the limits: :func:`check_feasibility` names the joint, the ratio and the time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..robot.model import RobotModel
from ..robot.payload import Payload

#: Samples of the reference per second (at most; every control period for short runs).
SAMPLE_RATE = 200.0


@dataclass(frozen=True)
class Feasibility:
    """The limits a reference needs, per joint ``(n,)``.

    Attributes
    ----------
    joint_names : list of str
    units : tuple of str
        ``"rad"`` or ``"m"`` per joint.
    effort_ratio : (n,)
        max_t |tau_need| / effort limit (0 where the joint declares none).
    effort_time : (n,) s
        When that maximum is reached.
    velocity_ratio : (n,)
        max_t |q̇_d| / velocity limit (0 where none).
    velocity_time : (n,) s
    peak_effort : (n,) N m (N)
        max_t |tau_need|.
    """

    joint_names: list[str]
    units: tuple[str, ...]
    effort_ratio: np.ndarray
    effort_time: np.ndarray
    velocity_ratio: np.ndarray
    velocity_time: np.ndarray
    peak_effort: np.ndarray

    @property
    def feasible(self) -> bool:
        """True when every joint's needs are within its effort and velocity limits."""
        return bool(np.all(self.effort_ratio <= 1.0) and np.all(self.velocity_ratio <= 1.0))

    def problems(self) -> list[str]:
        """One phrase per limit the reference needs more of, e.g. ``"joint 2 (shoulder) needs
        1.04x its effort limit at t = 1.3 s"``, worst first."""
        found = []
        for what, ratio, when in (
            ("effort", self.effort_ratio, self.effort_time),
            ("velocity", self.velocity_ratio, self.velocity_time),
        ):
            for j in np.flatnonzero(ratio > 1.0):
                found.append(
                    (
                        float(ratio[j]),
                        f"joint {j + 1} ({self.joint_names[j]}) needs {ratio[j]:.3g}x its {what} "
                        f"limit at t = {when[j]:.3g} s",
                    )
                )
        return [text for _, text in sorted(found, key=lambda item: -item[0])]

    def __str__(self) -> str:
        problems = self.problems()
        if not problems:
            worst = max(self.effort_ratio.max(initial=0.0), self.velocity_ratio.max(initial=0.0))
            return f"within limits (at most {worst:.0%} of any effort or velocity limit)"
        return "infeasible: " + "; ".join(problems)


def check_feasibility(
    plant: RobotModel,
    reference: Callable[[float], tuple],
    duration: float,
    *,
    disturbance: Callable[[float], float | np.ndarray] | None = None,
    mass_scale: Callable[[float], float | np.ndarray] | None = None,
    payload: Payload | None = None,
    sample_rate: float = SAMPLE_RATE,
) -> Feasibility:
    """What tracking ``reference`` exactly for ``duration`` seconds needs of each joint.

    Parameters
    ----------
    plant : RobotModel
        The true robot (not modified).
    reference : callable
        ``reference(t) -> (q_d, v_d, a_d)``, each ``(n,)`` rad, rad/s, rad/s² (m for prismatic).
    duration : float s
    disturbance, mass_scale : callable, optional
        As for :func:`~armfuzzy.sim.simulate.simulate`.
    payload : Payload, optional
        The plant's point mass and its window.
    sample_rate : float 1/s
        Reference samples per second (default :data:`SAMPLE_RATE`).
    """
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a finite number > 0 s, got {duration!r}")
    n = plant.n
    times = np.linspace(0.0, float(duration), max(2, int(math.ceil(duration * sample_rate)) + 1))
    carrying = payload.attach(plant) if payload is not None else None
    if carrying is not None:
        carrying.set_payload_active(True)  # attached inactive: simulate switches it per tick
    bare = plant.copy()
    damping = np.asarray(getattr(plant, "joint_damping", np.zeros(n)), dtype=float)
    coulomb = np.asarray(getattr(plant, "joint_friction", np.zeros(n)), dtype=float)
    need = np.empty((times.size, n))
    speed = np.empty((times.size, n))
    for i, t in enumerate(times):
        qd, vd, ad = (np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in reference(t))
        carried = carrying is not None and payload is not None and payload.active(float(t))
        arm = carrying if carried and carrying is not None else bare
        if mass_scale is not None:
            arm.set_mass_scale(np.broadcast_to(np.asarray(mass_scale(float(t)), float), (n,)))
        tau = arm.inverse_dynamics(qd, vd, ad) + damping * vd + coulomb * np.sign(vd)
        if disturbance is not None:
            tau = tau - np.broadcast_to(np.asarray(disturbance(float(t)), dtype=float), (n,))
        need[i], speed[i] = np.abs(tau), np.abs(vd)
    effort, velocity = plant.effort_limit, plant.velocity_limit
    with np.errstate(divide="ignore", invalid="ignore"):
        e_ratio = np.where(np.isfinite(effort), need / effort, 0.0)
        v_ratio = np.where(np.isfinite(velocity), speed / velocity, 0.0)
    ie, iv = e_ratio.argmax(axis=0), v_ratio.argmax(axis=0)
    cols = np.arange(n)
    return Feasibility(
        joint_names=list(plant.joint_names),
        units=tuple(getattr(plant, "joint_units", ("rad",) * n)),
        effort_ratio=e_ratio[ie, cols],
        effort_time=times[ie],
        velocity_ratio=v_ratio[iv, cols],
        velocity_time=times[iv],
        peak_effort=need.max(axis=0),
    )
