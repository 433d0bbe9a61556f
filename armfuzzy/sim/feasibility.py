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
from ..core.validation import positive_float
from ..robot.model import RobotModel
from ..robot.payload import Payload

#: Samples of the reference per second.
SAMPLE_RATE = 200.0


def _rows(value, n: int, name: str, t: float) -> np.ndarray:
    """``value`` (scalar, (n,) or (B, n)) as (B, n) rows; an InputError naming it otherwise."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 or arr.shape == (n,):
        return np.broadcast_to(arr, (1, n))
    if arr.ndim == 2 and arr.shape[1] == n:
        return arr
    raise InputError(
        f"{name} at t = {t:g} s has shape {arr.shape}: give a scalar, ({n},) or (B, {n})"
    )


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
        """True when every joint's needs are within its effort and velocity limits (False
        where a need is undefined: a non-finite disturbance or mass schedule)."""
        return bool(np.all(self.effort_ratio <= 1.0) and np.all(self.velocity_ratio <= 1.0))

    def problems(self) -> list[str]:
        """One phrase per limit the reference needs more of, e.g. ``"joint 2 (shoulder) needs
        1.04x its effort limit at t = 1.3 s"``, worst first."""
        found = []
        for what, ratio, when in (
            ("effort", self.effort_ratio, self.effort_time),
            ("velocity", self.velocity_ratio, self.velocity_time),
        ):
            for j in np.flatnonzero(np.isnan(ratio)):
                found.append(
                    (
                        math.inf,
                        f"joint {j + 1} ({self.joint_names[j]}) needs an undefined {what} (a "
                        "non-finite disturbance or mass schedule)",
                    )
                )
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
    duration = positive_float(duration, "duration", "s")
    sample_rate = positive_float(sample_rate, "sample_rate", "1/s")
    n = plant.n
    times = np.linspace(0.0, float(duration), max(2, int(math.ceil(duration * sample_rate)) + 1))
    bare = plant.copy()
    carrying = payload.attach(plant) if payload is not None else bare
    carrying.set_payload_active(True)  # attached inactive: simulate switches it per tick
    damping = np.asarray(getattr(plant, "joint_damping", np.zeros(n)), dtype=float)
    coulomb = np.asarray(getattr(plant, "joint_friction", np.zeros(n)), dtype=float)
    need = np.empty((times.size, n))
    speed = np.empty((times.size, n))
    for i, t in enumerate(times):
        qd, vd, ad = (_rows(x, n, "reference(t)", t)[0] for x in reference(float(t)))
        arm = carrying if payload is not None and payload.active(float(t)) else bare
        scales = _rows(1.0 if mass_scale is None else mass_scale(float(t)), n, "mass_scale", t)
        forces = _rows(0.0 if disturbance is None else disturbance(float(t)), n, "disturbance", t)
        if len(scales) != len(forces) and 1 not in (len(scales), len(forces)):
            raise InputError(
                f"mass_scale gives {len(scales)} members and disturbance {len(forces)} at "
                f"t = {t:g} s: a batch has one member count"
            )
        taus = []
        for scale in scales:  # (B, n): each member's masses
            if mass_scale is not None:
                arm.set_mass_scale(scale)
            taus.append(arm.inverse_dynamics(qd, vd, ad) + damping * vd + coulomb * np.sign(vd))
        members = np.abs(np.array(taus) - forces)
        # The worst member counts; an undefined need (NaN) is never "within limits".
        worst = members.max(axis=0) if np.isfinite(members).all() else np.full(n, np.nan)
        need[i], speed[i] = worst, np.abs(vd)
    effort, velocity = plant.effort_limit, plant.velocity_limit
    with np.errstate(divide="ignore", invalid="ignore"):
        e_ratio = np.where(np.isfinite(effort), need / effort, 0.0)
        v_ratio = np.where(np.isfinite(velocity), speed / velocity, 0.0)
    # The first NaN (an undefined need) is the one reported; else the largest ratio.
    undefined = np.isnan(e_ratio)
    ie = np.where(
        undefined.any(axis=0),
        undefined.argmax(axis=0),
        np.where(undefined, -np.inf, e_ratio).argmax(axis=0),
    )
    iv = v_ratio.argmax(axis=0)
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
