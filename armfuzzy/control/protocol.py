"""What the simulator needs of a controller: the torque-source protocol every controller follows,
the compiled-law declaration a controller gives the compiled backend, and the open-loop source.

A controller maps ``(t, q, v, state)`` to ``(tau, next_state, signals)`` and never changes itself
during a run (:class:`TorqueSource`); everything that changes is in the explicit ``state`` the
simulator carries and records. A controller that also declares a :class:`TickLaw` runs in the
compiled backend, whose tests hold it bit for bit to the same controller's ``step``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ..core.errors import InputError
from ..core.validation import as_float_array
from . import workspace as ws

if TYPE_CHECKING:  # pragma: no cover
    from ..robot.model import RobotModel

State = dict[str, np.ndarray]


class TorqueSource(Protocol):
    """What the simulator needs from a controller.

    ``initial_state`` returns the controller's internal state for a batch ``q0, v0: (B, n)``
    (a dict of ``(B, ...)`` arrays, possibly empty). ``step`` maps ``(t, q, v, state)`` to
    ``(tau (B, n) N m, next_state, signals)``; ``signals`` is a dict of arrays to record: per-arm
    values ``(B, ...)`` with at least 2 dimensions, or values shared by every arm (a reference
    ``(n,)``, a scalar) with at most 1, which are recorded for each arm (e.g. ``q_d``, ``e``,
    ``s``). ``step`` must not mutate its inputs.
    """

    name: str

    def initial_state(self, t0: float, q0: np.ndarray, v0: np.ndarray) -> State:
        """The internal state at ``t0`` for a batch ``q0, v0: (B, n)``."""
        ...

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, state: State
    ) -> tuple[np.ndarray, State, dict[str, np.ndarray]]:
        """``(tau (B, n) N m, next_state, signals)`` at time ``t`` [s]."""
        ...


class OpenLoop:
    """Open-loop torque ``tau(t, q, v) -> (n,) or (B, n)`` N m as a torque source (no state)."""

    name = "open-loop"

    def __init__(self, torque: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | np.ndarray):
        if callable(torque):
            self._torque = torque
        else:
            const = as_float_array(torque, "open-loop torque")
            self._torque = lambda t, q, v: const

    def initial_state(self, t0: float, q0: np.ndarray, v0: np.ndarray) -> State:
        """No state."""
        return {}

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, state: State
    ) -> tuple[np.ndarray, State, dict[str, np.ndarray]]:
        """The torque function at ``(t, q, v)``, broadcast to ``(B, n)``."""
        tau = as_float_array(self._torque(t, q, v), "open-loop torque")
        try:
            return np.broadcast_to(tau, q.shape), state, {}
        except ValueError:
            raise InputError(
                f"open-loop torque at t = {t} s has shape {tau.shape}; need (), "
                f"({q.shape[1]},) or {q.shape}"
            ) from None


@dataclass(frozen=True, eq=False)
class TickLaw:
    """What the compiled tick needs of a controller (built by its ``tick_law``): the law protocol's
    compiled half, held bit for bit to the controller's ``step`` by the tests.

    Attributes
    ----------
    law : int
        A law code of :mod:`armfuzzy.control.kernels` (SMC, FSMC, AFSMC, ASMC) or
        :mod:`armfuzzy.control.workspace` (CTC, PID), for the built-in kernels; ignored when
        ``step`` is given.
    gains, params : ndarray
        The law's gain block ``(rows, R, n)`` (R = 1, or one row set per arm of a batch) and its
        parameter vector.
    rows : dict
        Recorded name -> workspace row, for every signal and ``state.*`` entry the controller
        reports.
    rnea_model : RobotModel or None
        The nominal model whose RNEA of W[ACC] the tick calls (None: no RNEA).
    reference : Reference
        The controller's reference (sampled in blocks of ticks).
    state_rows : dict
        Each entry of the controller's state -> the workspace row that holds it (loaded from
        ``initial_state``, zeroed for a frozen arm, as the reference loop's hold does).
    torque : int
        How the torque is formed (:data:`~armfuzzy.control.workspace.TORQUE_SW`: W[TAU_SW];
        ``TORQUE_EQ``: the RNEA; ``TORQUE_EQ_SW``: the RNEA plus W[TAU_SW]).
    advance : tuple of (int, int)
        ``(state row, next-state row)`` pairs: after a tick, W[state row] = W[next-state row].
    step : callable, optional
        A law of one's own: a numba-compiled ``step(W, ref_row, G, P) -> int`` that reads the
        state ``W[Q], W[V]``, the reference ``ref_row`` ``(3, n)`` (q_d, v_d, a_d) and its state
        rows, and writes W[ACC] (with an RNEA), W[TAU_SW], its signals' and next state's rows
        (:data:`~armfuzzy.control.workspace.USER` onwards are free for it); returns 0, or 2 to
        let the reference loop run instead. The loop names none of the law's internals.
    """

    law: int
    gains: np.ndarray
    params: np.ndarray
    rows: dict[str, int]
    rnea_model: RobotModel | None
    reference: object
    state_rows: dict[str, int]
    torque: int
    advance: tuple[tuple[int, int], ...]
    step: Callable[..., int] | None = None

    def __post_init__(self):
        # The kernels index the workspace without bounds checks: every row is checked here.
        def row(value: object, what: str) -> int:
            if not (isinstance(value, int | np.integer) and 0 <= int(value) < ws.N_ROWS):
                raise InputError(
                    f"TickLaw {what} = {value!r} is not a workspace row (0 .. {ws.N_ROWS - 1})"
                )
            return int(value)

        base = {"q", "v", "tau", "tau_command", "tau_d"}
        for name, value in self.rows.items():
            if name in base:
                raise InputError(f"TickLaw rows may not map {name!r}: the loop records it itself")
            row(value, f"rows[{name!r}]")
        for name, value in self.state_rows.items():
            row(value, f"state_rows[{name!r}]")
        pairs = tuple(tuple(pair) for pair in self.advance)
        if any(len(pair) != 2 for pair in pairs):
            raise InputError(f"TickLaw advance must be (state row, next row) pairs, got {pairs}")
        for a, b in pairs:
            row(a, "advance state row")
            row(b, "advance next-state row")
        object.__setattr__(self, "advance", pairs)
        if self.torque not in (ws.TORQUE_SW, ws.TORQUE_EQ, ws.TORQUE_EQ_SW):
            raise InputError(
                f"TickLaw torque = {self.torque!r}: one of TORQUE_SW, TORQUE_EQ, TORQUE_EQ_SW"
            )
        if self.torque != ws.TORQUE_SW and self.rnea_model is None:
            raise InputError("TickLaw torque with an RNEA term needs rnea_model")
        for name, ndim in (("gains", 3), ("params", 1)):
            value = getattr(self, name)
            if not (isinstance(value, np.ndarray) and value.ndim == ndim and value.dtype == float):
                raise InputError(f"TickLaw {name} must be a float64 array of {ndim} dimensions")
        if self.step is not None and not hasattr(self.step, "py_func"):
            raise InputError(
                "TickLaw step must be a numba-compiled function (numba.njit), got "
                f"{type(self.step).__name__}"
            )
