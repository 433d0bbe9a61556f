"""The one result type of every simulation."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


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
        Controller torque held over ``[t_k, t_k + dt)`` (zero-order hold).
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
        Controller, scenario and simulation settings, for provenance.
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
