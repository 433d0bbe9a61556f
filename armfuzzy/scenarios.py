"""The thesis scenarios as data: reference, duration, initial state, disturbance, plant changes.

=================  =====================================================================
high-speed         q_d = 1 − cos(πt), 6 s, q(0) = 0 (thesis §5.2)
pick-and-place     q_d = 1 + tanh(10 cos(0.25 t)), 12 s, q(0) = 0: starts ~2 rad off (§5.3)
disturbance-1      high-speed + τ_d = 20 + 20 sin(20(t−1)) + 30 sin(10(t−0.5))
                   + 20 u(t−0.5) + 20 u(t−1) N m on every joint (§5.4, Fig. 5.20)
disturbance-2      high-speed + τ_d = 30 N m on every joint for 2 ≤ t < 4 s (Fig. 5.21)
payload            high-speed; plant masses × 1.5 for 2 ≤ t < 4 s, controller nominal (Fig. 5.22)
=================  =====================================================================

The thesis does not say which reference its robustness runs use; armfuzzy uses the high-speed
one, and :func:`robustness` builds the same scenarios on any other reference.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ._validation import choice
from .trajectories import Reference, high_speed, pick_and_place


@dataclass(frozen=True)
class Scenario:
    """A closed-loop experiment.

    Attributes
    ----------
    name : str
    reference : Reference
    duration : float s
    q0, v0 : (n,) rad, rad/s, or None for zeros
    disturbance : callable ``t -> scalar or (n,)`` N m added at the plant joints (a scalar acts on
        every joint), or None
    mass_scale : callable ``t -> scalar or (n,)`` plant inertia scale, or None
    description : str
    """

    name: str
    reference: Reference
    duration: float
    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    disturbance: Callable[[float], np.ndarray] | None = None
    mass_scale: Callable[[float], float] | None = None
    description: str = ""

    def initial_state(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(q0, v0)``, each ``(n,)`` (rad, rad/s); zeros where the scenario sets none."""
        q0 = np.zeros(n) if self.q0 is None else np.asarray(self.q0, dtype=float)
        v0 = np.zeros(n) if self.v0 is None else np.asarray(self.v0, dtype=float)
        return q0, v0

    def with_(self, **changes) -> Scenario:
        """A copy with some fields changed (compose your own scenario)."""
        return replace(self, **changes)


def disturbance_1(t: float) -> float:
    """Thesis Fig. 5.20 disturbance [N m] (same on every joint)."""
    return (
        20.0
        + 20.0 * math.sin(20.0 * (t - 1.0))
        + 30.0 * math.sin(10.0 * (t - 0.5))
        + (20.0 if t >= 0.5 else 0.0)
        + (20.0 if t >= 1.0 else 0.0)
    )


def disturbance_2(t: float) -> float:
    """Thesis Fig. 5.21 disturbance [N m]: 30 for 2 ≤ t < 4 s."""
    return 30.0 if 2.0 <= t < 4.0 else 0.0


def payload_mass_scale(t: float) -> float:
    """Thesis Table 5.1: plant link masses × 1.5 for 2 ≤ t < 4 s."""
    return 1.5 if 2.0 <= t < 4.0 else 1.0


def robustness(reference: Reference, duration: float, prefix: str = "") -> dict[str, Scenario]:
    """Disturbance I, Disturbance II and payload scenarios on ``reference``."""
    return {
        f"{prefix}disturbance-1": Scenario(
            f"{prefix}disturbance-1",
            reference,
            duration,
            disturbance=disturbance_1,
            description="Disturbance I on every joint (thesis Fig. 5.20)",
        ),
        f"{prefix}disturbance-2": Scenario(
            f"{prefix}disturbance-2",
            reference,
            duration,
            disturbance=disturbance_2,
            description="30 N m on every joint for 2-4 s (thesis Fig. 5.21)",
        ),
        f"{prefix}payload": Scenario(
            f"{prefix}payload",
            reference,
            duration,
            mass_scale=payload_mass_scale,
            description="plant masses x1.5 for 2-4 s, nominal controller model (thesis Fig. 5.22)",
        ),
    }


def thesis_scenarios(n_joints: int = 3) -> dict[str, Scenario]:
    """All named scenarios for an arm of ``n_joints`` joints."""
    hs = high_speed(n_joints)
    scenarios = {
        "high-speed": Scenario(
            "high-speed", hs, 6.0, description="q_d = 1 - cos(pi t) on every joint (thesis 5.2)"
        ),
        "pick-and-place": Scenario(
            "pick-and-place",
            pick_and_place(n_joints),
            12.0,
            description="q_d = 1 + tanh(10 cos(0.25 t)) (thesis 5.3)",
        ),
    }
    scenarios.update(robustness(hs, 6.0))
    return scenarios


SCENARIOS = tuple(thesis_scenarios())


def get_scenario(name: str, n_joints: int = 3) -> Scenario:
    """The scenario called ``name``; an unknown name raises an error listing the valid ones."""
    choice(name, SCENARIOS, "scenario")
    return thesis_scenarios(n_joints)[name]
