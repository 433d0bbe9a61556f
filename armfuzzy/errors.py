"""Exceptions raised by armfuzzy.

Every error derives from :class:`ArmfuzzyError`; input errors are also ``ValueError`` so that
callers catching the built-in keep working.
"""

from __future__ import annotations

import numpy as np


class ArmfuzzyError(Exception):
    """Base class of every armfuzzy error."""


class URDFError(ArmfuzzyError, ValueError):
    """A URDF file is missing, malformed or describes a non-physical robot."""


class InputError(ArmfuzzyError, ValueError):
    """An argument has the wrong shape, is not finite or is out of its valid range."""


class UnreachableError(ArmfuzzyError, ValueError):
    """An inverse-kinematics target lies outside the arm's workspace."""


class SimulationDiverged(ArmfuzzyError, RuntimeError):
    """A simulation produced a non-finite or runaway state.

    Attributes
    ----------
    time : float
        Simulation time [s] of the last finite state.
    q, v : ndarray
        That state (rad, rad/s), batch axis first for batched runs.
    members : ndarray of int
        Batch members that diverged (``[0]`` for a single run).
    """

    def __init__(self, time: float, q: np.ndarray, v: np.ndarray, members: np.ndarray):
        self.time = float(time)
        self.q = np.asarray(q)
        self.v = np.asarray(v)
        self.members = np.asarray(members)
        with np.printoptions(precision=4, suppress=True, threshold=12):
            q0 = self.q[self.members[0]] if self.q.ndim == 2 else self.q
            v0 = self.v[self.members[0]] if self.v.ndim == 2 else self.v
            msg = (
                f"simulation diverged at t = {self.time:.4f} s "
                f"(batch members {self.members.tolist()[:10]}): last finite state "
                f"q = {q0} rad, v = {v0} rad/s"
            )
        super().__init__(msg)
