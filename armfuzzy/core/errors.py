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


class MemoryBudgetError(InputError):
    """A run's recording would exceed its memory budget (raised before allocating).

    Attributes
    ----------
    nbytes, budget : int
        The recording's size and the budget [bytes].
    duration_fit : float s
        The longest run of the same settings whose recording fits.
    """

    def __init__(self, message: str, nbytes: int, budget: float, duration_fit: float):
        super().__init__(message)
        self.nbytes, self.budget, self.duration_fit = nbytes, budget, duration_fit


class OutputError(ArmfuzzyError, OSError):
    """An output file could not be written (a full disk, a quota, a vanished folder): the message
    names the file."""


class FrozenError(ArmfuzzyError, AttributeError):
    """A frozen object (a controller) was assigned a parameter after construction: build a new
    one with its ``with_(...)`` instead."""


class UnreachableError(ArmfuzzyError, ValueError):
    """An inverse-kinematics target lies outside the arm's workspace."""


class ArmfuzzyWarning(UserWarning):
    """Something armfuzzy did on the caller's behalf that changes the result (a rounded duration,
    a limit left during a run)."""


#: What made a batch member diverge, as named in :class:`SimulationDiverged` and in
#: ``result.meta["divergence"]``.
DIVERGENCE_CAUSES = {
    "controller": "the controller returned a non-finite torque",
    "disturbance": "the disturbance returned a non-finite torque",
    "dynamics": "the dynamics (ABA) gave a non-finite state from finite inputs",
    "bound": "the state left the divergence bound",
    "signal": "the controller recorded a non-finite signal",
}


class SimulationDiverged(ArmfuzzyError, RuntimeError):
    """A simulation produced a non-finite or runaway state.

    Input errors (a bad ``q0``, ``dt``, disturbance shape, ...) are :class:`InputError` raised
    before any work; this is raised only for what happens during a run.

    Attributes
    ----------
    time : float
        Simulation time [s] of the last finite state (the divergence happened during the tick
        that starts there).
    q, v : ndarray
        That state (rad, rad/s) of the diverged members: ``(n,)`` for a single run, ``(k, n)``
        for the k diverged members of a batch, in the order of ``members``.
    members : ndarray of int
        Batch members that diverged (``[0]`` for a single run).
    causes : list of str
        One key of :data:`DIVERGENCE_CAUSES` per member.
    detail : str
        Human-readable detail of the first member (which value, which bound).
    """

    def __init__(
        self,
        time: float,
        q: np.ndarray,
        v: np.ndarray,
        members: np.ndarray,
        causes: list[str] | None = None,
        detail: str = "",
    ):
        self.time = float(time)
        self.q = np.asarray(q)
        self.v = np.asarray(v)
        self.members = np.asarray(members)
        self.causes = list(causes) if causes is not None else ["bound"] * len(self.members)
        self.detail = detail
        with np.printoptions(precision=4, suppress=True, threshold=12):
            q0 = self.q[0] if self.q.ndim == 2 else self.q
            v0 = self.v[0] if self.v.ndim == 2 else self.v
            cause = DIVERGENCE_CAUSES.get(self.causes[0], self.causes[0]) if self.causes else ""
            msg = (
                f"simulation diverged at t = {self.time:.4f} s "
                f"(batch members {self.members.tolist()[:10]}): {cause}"
                f"{' (' + detail + ')' if detail else ''}; last finite state of member "
                f"{int(self.members[0])}: q = {q0} rad, v = {v0} rad/s"
            )
        super().__init__(msg)
