"""A payload as a body: a point mass fixed to a frame of the plant for a time window.

The controller's nominal model never sees it (it is a plant change, like the thesis's ×1.5
mass scaling, which stays available as a mass-scale schedule). In a batch every arm carries the
same payload.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import InputError
from ..core.validation import as_vector_batch, real_float


@dataclass(frozen=True)
class Payload:
    """A point mass ``mass`` [kg] at ``offset`` [m] in ``frame``, in the plant for
    ``start <= t < stop`` [s].

    Parameters
    ----------
    frame : str
        A frame of the robot (e.g. its tool frame). Checked against the robot when simulated.
    mass : float kg
        >= 0 and finite.
    offset : (3,) m
        Position of the point mass in ``frame``.
    start, stop : float s
        The window in which the payload is carried (default: the whole run).
    """

    frame: str
    mass: float
    offset: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)
    start: float = 0.0
    stop: float = math.inf
    _offset: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.frame, str) or not self.frame:
            raise InputError(f"payload frame must be a frame name, got {self.frame!r}")
        mass = real_float(self.mass, "payload mass")
        if not (math.isfinite(mass) and mass >= 0):
            raise InputError(f"payload mass must be finite and >= 0 kg, got {self.mass!r}")
        start = real_float(self.start, "payload start")
        stop = real_float(self.stop, "payload stop")
        if not (math.isfinite(start) and start >= 0) or math.isnan(stop) or stop <= start:
            raise InputError(
                f"payload window must satisfy 0 <= start < stop [s], got start {self.start!r}, "
                f"stop {self.stop!r}"
            )
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "stop", stop)
        object.__setattr__(self, "_offset", as_vector_batch(self.offset, 3, "payload offset"))
        if self._offset.ndim != 1:
            raise InputError(f"payload offset must be (3,) m, got shape {self._offset.shape}")

    def active(self, t: float) -> bool:
        """Whether the payload is carried at time ``t`` [s]."""
        return self.start <= t < self.stop

    def attach(self, robot):
        """A copy of ``robot`` (a :class:`~armfuzzy.robot.model.RobotModel`) carrying this payload,
        switched off; the caller switches it with ``set_payload_active``."""
        arm = robot.with_point_mass(self.frame, self.mass, self._offset)
        arm.set_payload_active(False)
        return arm

    def describe(self) -> str:
        """One line for plots and tables."""
        window = (
            "whole run"
            if self.start == 0 and math.isinf(self.stop)
            else f"{self.start:g}-{self.stop:g} s"
        )
        return f"{self.mass:g} kg at {self.frame} {self._offset.tolist()} m, {window}"
