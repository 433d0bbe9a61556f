"""The one result type of every simulation."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


@dataclass(frozen=True)
class JointLimits:
    """The plant's joint limits a run was checked against, per joint ``(n,)``.

    Attributes
    ----------
    effort : (n,) N m (N for prismatic joints); ``inf`` where the robot declares none
    velocity : (n,) rad/s (m/s); ``inf`` where none
    lower, upper : (n,) rad (m); ``-inf`` / ``inf`` where none
    saturating : bool
        Whether the plant clipped the controller's torque at ``effort`` (then the result's
        ``tau`` is the applied torque and ``signals["tau_command"]`` the controller's).
    placeholder : bool
        The limits are placeholders, not ratings (the thesis arm: the URDF format needs limits,
        the thesis has none), so leaving them is not warned about (still reported).
    units : tuple of str or None
        ``"rad"`` or ``"m"`` per joint (revolute or prismatic); None: every joint revolute.
    """

    effort: np.ndarray
    velocity: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    saturating: bool
    placeholder: bool = False
    units: tuple[str, ...] | None = None


@dataclass(frozen=True)
class SimulationResult:
    """Time series of one run, or of a batch of runs advanced together.

    Time is always axis 0. A single run has arrays ``(T, n)``; a batch of B runs ``(T, B, n)``.

    Attributes
    ----------
    t : (T,) s
        Sample times (the controller's ticks, every ``record_every``-th one).
    q, v : (T, [B,] n) rad, rad/s
        Plant joint positions and velocities at the sample times.
    tau : (T, [B,] n) N m
        Torque applied at the joints by the actuators, held over ``[t_k, t_k + dt)``
        (zero-order hold): the controller's torque, clipped at the effort limits when the plant
        saturates (``limits.saturating``; the unclipped torque is ``signals["tau_command"]``).
    tau_d : (T, [B,] n) N m
        Disturbance torque added at the plant's joints, at the sample times.
    signals : dict of str to ndarray
        What the controller reports each tick (``q_d``, ``v_d``, ``e``, ``s``, ``K_f``, ...) and its
        internal states (prefixed ``state.``), each ``(T, [B,] ...)``.
    dt : float s
        Control period. ``substeps`` RK4 steps of ``dt / substeps`` integrate the plant per tick.
    diverged : ([B],) bool
        Members stopped because their state became non-finite or ran away (batched runs with
        ``on_diverge="freeze"`` only; a single run raises instead).
    meta : dict
        Controller, scenario and simulation settings, for provenance; ``meta["divergence"]``
        maps each frozen member to its ``time``, ``cause`` and ``detail``.
    limits : JointLimits, optional
        The plant's joint limits and whether it saturated (see :mod:`armfuzzy.sim.metrics`'
        ``limit_report``).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_d: np.ndarray
    signals: dict[str, np.ndarray]
    dt: float
    substeps: int
    diverged: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    limits: JointLimits | None = None

    @property
    def batched(self) -> bool:
        """True if the arrays carry a batch axis (axis 1)."""
        return self.q.ndim == 3

    @property
    def n_joints(self) -> int:
        return int(self.q.shape[-1])

    @property
    def batch_size(self) -> int:
        return int(self.q.shape[1]) if self.batched else 1

    def signal(self, name: str) -> np.ndarray:
        """One recorded signal; a clear ``KeyError`` lists the available ones."""
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(
                f"signal {name!r} not recorded; available: {sorted(self.signals)}"
            ) from None

    @property
    def tau_command(self) -> np.ndarray:
        """The controller's torque before actuator saturation [N m] (``tau`` if none)."""
        return self.signals.get("tau_command", self.tau)

    @property
    def e(self) -> np.ndarray:
        """Tracking error q_d − q [rad], if the run had a reference."""
        return self.signal("e")

    def member(self, i: int) -> SimulationResult:
        """Member ``i`` of a batched result, as a single-run result."""
        if not self.batched:
            raise ValueError("member() needs a batched result")
        return replace(
            self,
            q=self.q[:, i],
            v=self.v[:, i],
            tau=self.tau[:, i],
            tau_d=self.tau_d[:, i],
            signals={k: a[:, i] for k, a in self.signals.items()},
            diverged=np.asarray(self.diverged[i]),
            meta={**self.meta, "member": i},
        )
