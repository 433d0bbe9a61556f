"""Fixed-step simulation of a digital controller on a Pinocchio plant.

The controller runs every ``dt`` (default 1 ms) and its torque is held constant until the next
tick (zero-order hold). Within a tick the plant ``M a + C v + g = tau + tau_d`` is integrated by
``substeps`` classical RK4 steps; the disturbance ``tau_d(t)`` is a physical torque and is
evaluated at the RK4 stage times. One code path serves one arm and a batch of arms: states are
``(B, n)`` throughout, and a single run is a batch of one whose result drops the batch axis.

A torque source (controller) follows :class:`TorqueSource`: explicit state in, explicit state
out, so the same inputs give bit-identical runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
import pinocchio as pin

from ._rk4_kernel import combine as rk4_combine
from ._rk4_kernel import stage as rk4_stage
from ._validation import as_vector_batch, choice, positive_float
from .errors import InputError, SimulationDiverged
from .model import RobotModel
from .result import SimulationResult

#: Disturbance torque ``tau_d(t) -> (n,) or (B, n)`` N m, or a mass-scale schedule ``(t) -> scale``.
TimeFunction = Callable[[float], np.ndarray]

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
            const = np.asarray(torque, dtype=float)
            self._torque = lambda t, q, v: const

    def initial_state(self, t0: float, q0: np.ndarray, v0: np.ndarray) -> State:
        """No state."""
        return {}

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, state: State
    ) -> tuple[np.ndarray, State, dict[str, np.ndarray]]:
        """The torque function at ``(t, q, v)``, broadcast to ``(B, n)``."""
        tau = np.broadcast_to(np.asarray(self._torque(t, q, v), dtype=float), q.shape)
        return tau, state, {}


def _time_function(fn: TimeFunction | None, shape: tuple[int, int], name: str):
    """Wrap an optional ``fn(t)`` into a float array function, checked once to broadcast to
    ``shape``; returns ``(function, is_zero)``."""
    if fn is None:
        zero = np.zeros(shape)
        return lambda t: zero, True

    def wrapped(t: float) -> np.ndarray:
        # Broadcasting happens in ``tau + tau_d``: no per-call broadcast_to (~3 us) here.
        return np.asarray(fn(t), dtype=float)

    try:
        np.broadcast_to(wrapped(0.0), shape)
    except ValueError as exc:
        raise InputError(f"{name}(t) must return a scalar, (n,) or {shape}: {exc}") from None
    return wrapped, False


class _MemberPlants:
    """One plant model per batch member, for schedules that give each arm its own masses."""

    def __init__(self, plant: RobotModel, batch: int):
        self.members = [plant.copy() for _ in range(batch)]

    def set_mass_scale(self, scale: np.ndarray) -> None:
        for member, row in zip(self.members, scale):
            member.set_mass_scale(row)

    def _aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = np.empty_like(q)
        for i, member in enumerate(self.members):
            out[i] = pin.aba(member.model, member.data, q[i], v[i], tau[i])
        return out


def simulate(
    plant: RobotModel,
    controller: TorqueSource,
    duration: float,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    *,
    dt: float = 1e-3,
    substeps: int = 1,
    disturbance: TimeFunction | None = None,
    mass_scale: TimeFunction | None = None,
    record_every: int = 1,
    record: Sequence[str] | None = None,
    state_limit: float = 1e4,
    on_diverge: str = "raise",
    meta: dict | None = None,
) -> SimulationResult:
    """Simulate ``controller`` driving ``plant`` for ``duration`` seconds.

    Parameters
    ----------
    plant : RobotModel
        The true robot. It is copied, so the caller's model (its masses) is never changed.
    controller : TorqueSource
        Runs every ``dt``; see :class:`TorqueSource`. :class:`OpenLoop` wraps a torque function.
    duration : float s
        Simulated time; the run has ``round(duration / dt)`` ticks.
    q0, v0 : (n,) or (B, n) rad, rad/s
        Initial state (``v0`` default 0). A 2-D ``q0`` makes a batched run of B arms.
    dt : float s
        Control period (zero-order hold). ``substeps`` RK4 steps integrate each tick.
    disturbance : callable, optional
        ``tau_d(t) -> (n,) or (B, n)`` N m added to the controller torque at the plant joints.
    mass_scale : callable, optional
        ``scale(t) -> scalar, (n,) or (B, n)``: the plant's body inertias relative to the URDF at
        time t (the payload scenario); ``(B, n)`` gives each arm of a batch its own masses
        (Monte-Carlo studies). Sampled at each tick, constant within it.
    record_every : int
        Record every k-th tick (the controller still runs every tick).
    record : sequence of str, optional
        Controller signals (and ``state.*`` states) to keep; default all. ``q``, ``v`` and ``tau``
        are always kept. Large batches keep only what their indices need (``("e",)`` for ITAE).
    state_limit : float
        A state with ``|q|`` (rad) or ``|v|`` (rad/s) above this, or non-finite, has diverged.
    on_diverge : {"raise", "freeze"}
        ``"raise"``: stop with :class:`SimulationDiverged` naming the time and state. ``"freeze"``
        (batched tuning): hold the diverged members at their last finite state with zero
        torque, flag them in ``result.diverged`` and go on with the others.
    meta : dict, optional
        Provenance stored in ``result.meta`` (scenario name, gains, ...).

    Returns
    -------
    SimulationResult
    """
    duration = positive_float(duration, "duration", "s")
    dt = positive_float(dt, "dt", "s")
    if int(substeps) != substeps or substeps < 1:
        raise InputError(f"substeps must be an integer >= 1, got {substeps!r}")
    if int(record_every) != record_every or record_every < 1:
        raise InputError(f"record_every must be an integer >= 1, got {record_every!r}")
    choice(on_diverge, ("raise", "freeze"), "on_diverge mode")
    n = plant.n
    q0a = as_vector_batch(q0, n, "q0")
    if q0a.ndim > 2:
        raise InputError(f"q0 must be (n,) or (B, n), got shape {q0a.shape}")
    batched = q0a.ndim == 2
    q = np.atleast_2d(q0a).astype(float, copy=True)
    B = q.shape[0]
    v = (
        np.zeros_like(q)
        if v0 is None
        else np.broadcast_to(as_vector_batch(v0, n, "v0"), q.shape).copy()
    )
    n_ticks = int(round(duration / dt))
    if n_ticks < 1:
        raise InputError(f"duration {duration} s is shorter than one control period dt = {dt} s")
    h = dt / substeps
    half_h = 0.5 * h
    controller_dt = getattr(controller, "dt", None)
    if controller_dt is not None and abs(controller_dt - dt) > 1e-12 * dt:
        raise InputError(f"controller runs at dt = {controller_dt} s but the simulation at {dt} s")

    plant = plant.copy()
    dist, no_dist = _time_function(disturbance, (B, n), "disturbance")
    scale_fn = None
    target = plant
    if mass_scale is not None:
        scale_fn = mass_scale
        scale0 = np.asarray(scale_fn(0.0), dtype=float)
        if scale0.ndim == 2:
            if scale0.shape != (B, n):
                raise InputError(f"mass_scale(t) of shape {scale0.shape} does not match ({B}, {n})")
            target = _MemberPlants(plant, B)
        target.set_mass_scale(scale0)
    aba = target._aba
    keep = None if record is None else set(record)

    state = controller.initial_state(0.0, q.copy(), v.copy())
    n_rec = n_ticks // record_every + 1
    t_rec = np.empty(n_rec)
    q_rec = np.empty((n_rec, B, n))
    v_rec = np.empty((n_rec, B, n))
    tau_rec = np.empty((n_rec, B, n))
    # Without a disturbance tau_d is zero throughout: a read-only view costs no memory.
    d_rec = np.broadcast_to(0.0, (n_rec, B, n)) if no_dist else np.empty((n_rec, B, n))
    sig_rec: dict[str, np.ndarray] = {}
    diverged = np.zeros(B, dtype=bool)
    active = np.ones(B, dtype=bool)
    any_frozen = False

    def record(k_rec: int, t: float, tau, tau_d, signals, state):
        t_rec[k_rec] = t
        q_rec[k_rec] = q
        v_rec[k_rec] = v
        tau_rec[k_rec] = tau
        if not no_dist:
            d_rec[k_rec] = tau_d
        for prefix, values in (("", signals), ("state.", state)):
            for key, val in values.items():
                name = prefix + key
                if keep is not None and name not in keep:
                    continue
                buf = sig_rec.get(name)
                if buf is None:
                    shape = np.shape(val)
                    per_arm = shape if len(shape) >= 2 else (B, *shape)
                    buf = sig_rec[name] = np.empty((n_rec, *per_arm))
                buf[k_rec] = val

    for k in range(n_ticks + 1):
        t = k * dt
        if scale_fn is not None:
            target.set_mass_scale(np.asarray(scale_fn(t), dtype=float))
        tau, next_state, signals = controller.step(t, q, v, state)
        if any_frozen:
            tau = np.where(active[:, None], tau, 0.0)
        d0 = dist(t)
        if k % record_every == 0:
            record(k // record_every, t, tau, d0, signals, state)
        if k == n_ticks:
            break
        state = next_state
        q_prev, v_prev = q, v
        for j in range(substeps):
            ts = t + j * h
            if no_dist:
                u1 = u2 = u3 = tau
            else:
                u1 = tau + (d0 if j == 0 else dist(ts))
                u2 = tau + dist(ts + 0.5 * h)
                u3 = tau + dist(ts + h)
            a1 = aba(q, v, u1)
            q2, v2 = rk4_stage(q, v, v, a1, half_h)
            a2 = aba(q2, v2, u2)
            q3, v3 = rk4_stage(q, v, v2, a2, half_h)
            a3 = aba(q3, v3, u2)
            q4, v4 = rk4_stage(q, v, v3, a3, h)
            a4 = aba(q4, v4, u3)
            q, v, peak = rk4_combine(q, v, v2, v3, v4, a1, a2, a3, a4, h)
        if any_frozen:
            q = np.where(active[:, None], q, q_prev)
            v = np.where(active[:, None], v, 0.0)
            peak = max(float(np.abs(q).max()), float(np.abs(v).max()))
        # Whole-batch test first (the RK4 kernel's peak); per member only when something is off.
        if not peak <= state_limit:  # NaN fails <= too
            bound = np.maximum(np.abs(q).max(axis=1), np.abs(v).max(axis=1))
            bad = ~(bound <= state_limit)
            if on_diverge == "raise" or not batched:
                members = np.flatnonzero(bad)
                raise SimulationDiverged(
                    t,
                    q_prev[members] if batched else q_prev[0],
                    v_prev[members] if batched else v_prev[0],
                    members,
                )
            # Freeze the new casualties at their last finite state; the others go on.
            q = np.where(bad[:, None], q_prev, q)
            v = np.where(bad[:, None], 0.0, v)
            diverged |= bad
            active = ~diverged
            any_frozen = True
            state = {
                key: np.where(active.reshape(-1, *([1] * (val.ndim - 1))), val, 0.0)
                for key, val in state.items()
            }

    sl = slice(None) if batched else 0
    return SimulationResult(
        t=t_rec,
        q=q_rec[:, sl],
        v=v_rec[:, sl],
        tau=tau_rec[:, sl],
        tau_d=d_rec[:, sl],
        signals={key: buf[:, sl] for key, buf in sig_rec.items()},
        dt=dt,
        substeps=int(substeps),
        diverged=diverged if batched else np.asarray(diverged[0]),
        meta={"controller": getattr(controller, "name", type(controller).__name__), **(meta or {})},
    )
