"""The engine's pieces, shared by both backends and the realistic loop: the validated run, the
checked controller call, the plant's time functions (disturbance, mass schedule), the recorder,
the RK4 tick of the reference backend, the divergence guard and the result.

* :func:`validate` checks every argument of :func:`~armfuzzy.sim.simulate.simulate` before any
  work and raises :class:`~armfuzzy.core.errors.InputError`;
* :class:`Recorder` preallocates the time series (after a memory estimate) and fills them;
* :func:`integrate_tick` advances the plant over one control period (RK4 substeps);
* :class:`DivergenceGuard` finds, per batch member, a non-finite or runaway state at the tick it
  happens, names its cause, and raises or freezes that member;
* :func:`make_result` turns a finished loop into a :class:`~armfuzzy.sim.result.SimulationResult`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..control.protocol import State, TorqueSource
from ..core.errors import (
    ArmfuzzyError,
    ArmfuzzyWarning,
    InputError,
    MemoryBudgetError,
    SimulationDiverged,
)
from ..core.validation import as_float_array, as_vector_batch, choice, positive_float, positive_int
from ..robot.model import RobotModel
from ..robot.payload import Payload
from . import _rk4_kernel as _rk4
from . import memory as _memory
from .result import JointLimits, SimulationResult
from .waveforms import Waveform

if TYPE_CHECKING:  # pragma: no cover
    pass

#: Disturbance torque ``tau_d(t) -> scalar, (n,) or (B, n)`` N m, or a mass-scale schedule
#: ``(t) -> scale`` (a float, or an array of those shapes).
TimeFunction = Callable[[float], ArrayLike]

#: Default bound on |v| [rad/s or m/s] beyond which a run has diverged.
VELOCITY_BOUND = 1e4
#: Default bound on |q| [rad or m]: far beyond any physical angle, but a position this large has
#: lost the precision that sin/cos need (1e6 rad: steps of ~1e-10 rad).
POSITION_BOUND = 1e6
#: Default budget [bytes] for the recorded time series of one call (see ``memory_budget``).
MEMORY_BUDGET = 2**30


# ---------------------------------------------------------------------------------- validation
@dataclass(frozen=True)
class Run:
    """Everything :func:`simulate` checked, in the form the loop uses."""

    q0: np.ndarray  # (B, n)
    v0: np.ndarray  # (B, n)
    batched: bool
    n_ticks: int
    dt: float
    substeps: int
    record_every: int
    position_bound: float
    velocity_bound: float
    on_diverge: str
    memory_budget: float


#: The most control periods one run may have (10^10 ticks: 116 days at 1 kHz).
MAX_TICKS = 1e10


def validate(
    plant: RobotModel,
    controller: TorqueSource,
    duration: object,
    q0: object,
    v0: object,
    dt: object,
    substeps: object,
    record_every: object,
    position_bound: object,
    velocity_bound: object,
    on_diverge: str,
    memory_budget: object,
) -> Run:
    """Check every argument of :func:`simulate`; raise :class:`InputError` naming the first bad
    one. A duration that is not a whole number of ticks is rounded with an
    :class:`ArmfuzzyWarning`."""
    if not isinstance(plant, RobotModel):
        raise InputError(f"plant must be a RobotModel, got {type(plant).__name__}")
    if not (
        callable(getattr(controller, "step", None))
        and callable(getattr(controller, "initial_state", None))
    ):
        raise InputError(
            f"controller must have step() and initial_state() (TorqueSource), got {controller!r}"
        )
    nominal = getattr(controller, "model", None)
    if isinstance(nominal, RobotModel) and nominal.n != plant.n:
        # Before q0: a q0 sized for either arm would otherwise be blamed for the mismatch.
        raise InputError(
            f"the controller ({type(controller).__name__}) was built for a {nominal.n}-joint arm "
            f"(its model and gains); the plant has {plant.n} joints: build the controller for "
            "this robot (make_controller(name, robot, reference))"
        )
    duration_f = positive_float(duration, "duration", "s")
    dt_f = positive_float(dt, "dt", "s")
    substeps_i = positive_int(substeps, "substeps")
    record_every_i = positive_int(record_every, "record_every")
    choice(on_diverge, ("raise", "freeze"), "on_diverge mode")
    q_bound = positive_float(position_bound, "position_bound", "rad")
    v_bound = positive_float(velocity_bound, "velocity_bound", "rad/s")
    budget = positive_float(memory_budget, "memory_budget", "bytes")

    n = plant.n
    q0a = as_vector_batch(q0, n, "q0")
    if q0a.ndim > 2:
        raise InputError(f"q0 must be (n,) or (B, n), got shape {q0a.shape}")
    q = np.atleast_2d(q0a).astype(float, copy=True)
    if q.shape[0] == 0:
        raise InputError(f"q0 of shape {q0a.shape} has no arm to simulate")
    if v0 is None:
        v = np.zeros_like(q)
    else:
        v0a = as_vector_batch(v0, n, "v0")
        try:
            v = np.broadcast_to(v0a, q.shape).copy()
        except ValueError:
            raise InputError(f"v0 of shape {v0a.shape} does not match q0 {q0a.shape}") from None
    for name, x, bound, what in (
        ("q0", q, q_bound, "position_bound"),
        ("v0", v, v_bound, "velocity_bound"),
    ):
        if np.abs(x).max() > bound:
            raise InputError(
                f"{name} has |value| {np.abs(x).max():.6g} above {what} = {bound:.6g}: raise "
                f"{what} to simulate from there (it is the divergence bound, not a joint limit)"
            )

    ratio = duration_f / dt_f
    if not ratio <= MAX_TICKS:  # inf too (a subnormal dt)
        raise InputError(
            f"duration {duration_f:g} s at dt = {dt_f:g} s is {ratio:.3g} control periods, beyond "
            f"{MAX_TICKS:.0e}: give a larger dt or a shorter duration"
        )
    n_ticks = int(round(ratio))
    if n_ticks < 1:
        raise InputError(
            f"duration {duration_f} s is shorter than one control period dt = {dt_f} s"
        )
    if abs(n_ticks - ratio) > 1e-9 * max(1.0, ratio):
        warnings.warn(
            f"duration {duration_f} s is not a whole number of control periods dt = {dt_f} s: "
            f"simulating {n_ticks} ticks = {n_ticks * dt_f:.12g} s",
            ArmfuzzyWarning,
            stacklevel=3,
        )
    if n_ticks // record_every_i < 1:
        raise InputError(
            f"record_every = {record_every_i} keeps fewer than 2 samples of a {n_ticks}-tick run; "
            f"use record_every <= {n_ticks}"
        )
    controller_dt = getattr(controller, "dt", None)
    if controller_dt is not None and abs(controller_dt - dt_f) > 1e-12 * dt_f:
        raise InputError(
            f"controller runs at dt = {controller_dt} s but the simulation at {dt_f} s"
        )
    return Run(
        q0=q,
        v0=v,
        batched=q0a.ndim == 2,
        n_ticks=n_ticks,
        dt=dt_f,
        substeps=substeps_i,
        record_every=record_every_i,
        position_bound=q_bound,
        velocity_bound=v_bound,
        on_diverge=on_diverge,
        memory_budget=budget,
    )


# --------------------------------------------------------------------------- the controller
def controller_step(controller: TorqueSource, t: float, q, v, state, shape: tuple[int, int]):
    """``controller.step`` with its output checked: ``(tau (B, n), next_state, signals)``.

    A torque source that raises, or returns anything but a real torque of a shape that
    broadcasts to ``(B, n)``, is an :class:`InputError` naming it and the time (the common
    return, a float64 ``(B, n)`` array, costs one type and one shape comparison).

    The state ``q, v`` is handed over read-only: a controller that writes into it fails loudly
    instead of moving the arm.
    """
    q.flags.writeable = v.flags.writeable = False
    try:
        out = controller.step(t, q, v, state)
    except (ArmfuzzyError, KeyboardInterrupt):
        raise
    except Exception as exc:
        hint = (
            " (q and v are the plant's state, handed over read-only: copy them to change them)"
            if isinstance(exc, ValueError) and "read-only" in str(exc)
            else ""
        )
        raise InputError(
            f"controller {controller_name(controller)}.step(t = {t:.6g} s) raised "
            f"{type(exc).__name__}: {exc}{hint}"
        ) from exc
    if type(out) is not tuple or len(out) != 3:
        raise InputError(
            f"controller {controller_name(controller)}.step(t = {t:.6g} s) must return "
            f"(tau, next_state, signals), got {type(out).__name__}"
        )
    tau, next_state, signals = out
    if not (type(tau) is np.ndarray and tau.shape == shape and tau.dtype == np.float64):
        tau = as_float_array(
            tau, f"torque of controller {controller_name(controller)} at t = {t:.6g} s"
        )
        try:
            tau = np.ascontiguousarray(np.broadcast_to(tau, shape))
        except ValueError:
            raise InputError(
                f"controller {controller_name(controller)}.step(t = {t:.6g} s) returned a "
                f"torque of shape {tau.shape}; need {shape} (or ({shape[1]},))"
            ) from None
    if type(signals) is not dict or type(next_state) is not dict:
        raise InputError(
            f"controller {controller_name(controller)}.step(t = {t:.6g} s) must return dicts of "
            "next_state and signals"
        )
    return tau, next_state, signals


def controller_name(controller) -> str:
    """The controller's ``name`` (its class name if it has none), for messages."""
    return str(getattr(controller, "name", type(controller).__name__))


# ------------------------------------------------------------------------- time functions
class Disturbance:
    """``tau_d(t)`` checked at every call: a real array of the shape of its first call, which
    must broadcast to ``(B, n)``. The values of the current tick are kept, so that a divergence
    can be traced to a non-finite disturbance without checking every call on the hot path."""

    def __init__(self, fn: TimeFunction | None, shape: tuple[int, int]):
        self.fn = fn
        self.shape = shape
        self.is_zero = fn is None
        self.tick_values: list[tuple[float, float | np.ndarray]] = []
        #: The value of a zero disturbance (read-only: it is handed out every tick).
        self.zero = np.zeros(shape)
        self.zero.setflags(write=False)
        if fn is None:
            return
        if not callable(fn):
            raise InputError(f"disturbance must be a callable t -> tau_d, got {fn!r}")
        first = self._call(0.0)
        try:
            np.broadcast_to(first, shape)
        except ValueError:
            raise InputError(
                f"disturbance(t) must return a scalar, ({shape[1]},) or {shape} N m; "
                f"at t = 0 it returned shape {np.shape(first)}"
            ) from None
        self.value_shape = np.shape(first)

    def packed(self) -> np.ndarray:
        """The disturbance as the compiled loop's kernels take it (a :class:`Waveform` only:
        see :attr:`compiled`)."""
        assert isinstance(self.fn, Waveform)
        return self.fn.packed(self.shape[1])

    @property
    def compiled(self) -> bool:
        """Whether the compiled loop can evaluate this disturbance itself: none, or a
        :class:`~armfuzzy.sim.waveforms.Waveform` whose values fit the batch (any other callable is
        called by the reference loop, once per stage time)."""
        fn = self.fn
        if fn is None:
            return True
        # Exactly a Waveform: a subclass may compute its values otherwise (its own __call__).
        if type(fn) is not Waveform:
            return False
        n = self.shape[1]
        if any(term.size() not in (None, n) for term in fn.terms):
            return False  # values the reference loop broadcasts (or refuses, naming them)
        shape = fn.value_shape(n)
        return len(shape) < 2 or shape == self.shape

    def _call(self, t: float) -> float | np.ndarray:
        assert self.fn is not None
        try:
            raw = self.fn(t)
            # The common returns skip the full conversion (it costs ~2 us a call, 3 calls a tick).
            if type(raw) is float or (type(raw) is np.ndarray and raw.dtype == np.float64):
                return raw
        except InputError:
            raise
        except Exception as exc:
            raise InputError(
                f"disturbance(t = {t:.6g} s) raised {type(exc).__name__}: {exc}"
            ) from exc
        return as_float_array(raw, f"disturbance(t = {t:.6g} s)")

    def __call__(self, t: float) -> float | np.ndarray:
        if self.fn is None:
            return self.zero
        d = self._call(t)
        if (d.shape if isinstance(d, np.ndarray) else ()) != self.value_shape:
            raise InputError(
                f"disturbance(t = {t:.6g} s) returned shape {np.shape(d)}; it returned "
                f"{self.value_shape} at t = 0 and must keep one shape"
            )
        self.tick_values.append((t, d))
        return d

    def first_bad(self, member: int) -> tuple[float, np.ndarray] | None:
        """The first value of the current tick that is non-finite for ``member``."""
        for t, d in self.tick_values:
            row = np.broadcast_to(d, self.shape)[member]
            if not np.all(np.isfinite(row)):
                return t, row
        return None


class MassSchedule:
    """``scale(t)`` checked at every tick and applied to the plant (one model per member for a
    ``(B, n)`` schedule)."""

    def __init__(self, fn: TimeFunction | None, plant: RobotModel, batch: int):
        self.fn = fn
        self.target: RobotModel | MemberPlants = plant
        if fn is None:
            return
        if not callable(fn):
            raise InputError(f"mass_scale must be a callable t -> scale, got {fn!r}")
        scale0 = self._value(0.0)
        self.value_shape = scale0.shape
        if scale0.ndim == 2:
            if scale0.shape != (batch, plant.n):
                raise InputError(
                    f"mass_scale(t) of shape {scale0.shape} does not match ({batch}, {plant.n})"
                )
            self.target = MemberPlants(plant, batch)
        elif scale0.ndim == 1 and scale0.shape != (plant.n,):
            raise InputError(
                f"mass_scale(t) must be a scalar, ({plant.n},) or ({batch}, {plant.n}); "
                f"got shape {scale0.shape}"
            )
        self.apply(0.0, scale0)

    def _value(self, t: float) -> np.ndarray:
        assert self.fn is not None
        try:
            raw = self.fn(t)
        except InputError:
            raise
        except Exception as exc:
            raise InputError(
                f"mass_scale(t = {t:.6g} s) raised {type(exc).__name__}: {exc}"
            ) from exc
        return as_float_array(raw, f"mass_scale(t = {t:.6g} s)")

    def apply(self, t: float, scale: np.ndarray | None = None) -> None:
        """Set the plant's masses to ``scale`` (default: the schedule at ``t`` [s], checked)."""
        if self.fn is None:
            return
        if scale is None:
            scale = self._value(t)
            if scale.shape != self.value_shape:
                raise InputError(
                    f"mass_scale(t = {t:.6g} s) returned shape {scale.shape}; it returned "
                    f"{self.value_shape} at t = 0 and must keep one shape"
                )
        try:
            self.target.set_mass_scale(scale)
        except InputError as exc:
            raise InputError(f"mass_scale(t = {t:.6g} s): {exc}") from None


class MemberPlants:
    """One plant model per batch member, for schedules that give each arm its own masses."""

    def __init__(self, plant: RobotModel, batch: int):
        self.members = [plant.copy() for _ in range(batch)]

    def set_mass_scale(self, scale: np.ndarray) -> None:
        """Each member's masses from its row of ``scale`` ``(B, n)``."""
        for member, row in zip(self.members, scale):
            member.set_mass_scale(row)

    def set_payload_active(self, active: bool) -> None:
        """Switch every member's point masses in or out."""
        for member in self.members:
            member.set_payload_active(active)

    def _aba_fn(self):
        return self._aba

    def _aba_one(self) -> None:
        """No one-arm fast path: each member has its own model."""
        return None

    def _aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = np.empty_like(q)
        for i, member in enumerate(self.members):
            # The member's own ABA: a mimic model's forward dynamics is not pin.aba's.
            out[i] = member._aba(q[i : i + 1], v[i : i + 1], tau[i : i + 1])[0]
        return out


# ---------------------------------------------------------------------------------- recorder
class Recorder:
    """Preallocated time series of one run: ``(T, B, ...)`` arrays filled sample by sample.

    Built from the first tick's controller output, when the recorded signals are known; refuses
    a run whose recording would exceed ``budget`` bytes, before allocating.
    """

    def __init__(
        self,
        run: Run,
        n: int,
        has_disturbance: bool,
        signals: dict[str, np.ndarray],
        state: State,
        keep: set[str] | None,
        command: bool = False,
    ):
        B = run.q0.shape[0]
        self.B = B
        self.n_rec = run.n_ticks // run.record_every + 1
        self.has_disturbance = has_disturbance
        self.keep = keep
        self.scratch: dict[str, np.ndarray] = {}  # buffers a compiled loop fills for its caller
        shapes: dict[str, tuple[int, ...]] = {}
        for prefix, values in (("", signals), ("state.", state)):
            for key, val in values.items():
                name = prefix + key
                if keep is not None and name not in keep:
                    continue
                shape = np.shape(val)
                shapes[name] = shape if len(shape) >= 2 else (B, *shape)
        if keep is not None:
            unknown = sorted(keep - set(shapes) - {"q", "v", "tau"})
            if unknown:
                available = sorted([*signals, *("state." + k for k in state)])
                raise InputError(
                    f"record names {unknown} are not recorded by the controller; "
                    f"available: q, v, tau, {', '.join(available)}"
                )
        self.command = command
        per_sample = (3 + has_disturbance + command) * B * n + sum(
            math.prod(shape) for shape in shapes.values()
        )
        self.nbytes = 8 * self.n_rec * (per_sample + 1)
        if self.nbytes > run.memory_budget:
            fits = max(1, math.ceil(self.nbytes / run.memory_budget)) * run.record_every
            samples_fit = max(1, math.floor(run.memory_budget / (8 * (per_sample + 1))) - 1)
            raise MemoryBudgetError(
                f"recording {self.n_rec} samples of {B} arm(s) would take "
                f"{self.nbytes / 1e9:.2f} GB, above memory_budget = "
                f"{run.memory_budget / 1e9:.2f} GB: decimate (record_every >= {fits}), keep fewer "
                f"signals (record=('e',)) or raise memory_budget",
                self.nbytes,
                run.memory_budget,
                samples_fit * run.record_every * run.dt,
            )
        self.t = np.empty(self.n_rec)
        self.q = _memory.empty((self.n_rec, B, n))
        self.v = _memory.empty((self.n_rec, B, n))
        self.tau = _memory.empty((self.n_rec, B, n))
        # Without a disturbance tau_d is zero throughout: a read-only view costs no memory.
        self.tau_d = (
            _memory.empty((self.n_rec, B, n))
            if has_disturbance
            else np.broadcast_to(0.0, (self.n_rec, B, n))
        )
        self.signals = {name: _memory.empty((self.n_rec, *shape)) for name, shape in shapes.items()}
        if command:
            self.signals["tau_command"] = _memory.empty((self.n_rec, B, n))
        self._items = [
            (prefix, key, prefix + key)
            for prefix, values in (("", signals), ("state.", state))
            for key in values
            if prefix + key in self.signals
        ]
        # (buffer, key) pairs, so that a sample costs one lookup and one copy per signal.
        self._signal_items = [(self.signals[name], key) for p, key, name in self._items if not p]
        self._state_items = [(self.signals[name], key) for p, key, name in self._items if p]

    def record(self, k_rec: int, t: float, q, v, tau, tau_d, signals, state, tau_cmd) -> None:
        """Store sample ``k_rec`` (time ``t`` [s]; ``(B, n)`` arrays and the controller's
        signals and state)."""
        self.t[k_rec] = t
        self.q[k_rec] = q
        self.v[k_rec] = v
        self.tau[k_rec] = tau
        if self.has_disturbance:
            self.tau_d[k_rec] = tau_d
        if self.command:
            self.signals["tau_command"][k_rec] = tau_cmd
        try:
            for buf, key in self._signal_items:
                buf[k_rec] = signals[key]
            for buf, key in self._state_items:
                buf[k_rec] = state[key]
        except (KeyError, ValueError, TypeError):
            self._name_bad_signal(k_rec, t, signals, state)
            raise

    def _name_bad_signal(self, k_rec: int, t: float, signals, state) -> None:
        """Raise an :class:`InputError` naming the first signal that cannot be recorded."""
        for prefix, key, name in self._items:
            try:
                self.signals[name][k_rec] = (signals if not prefix else state)[key]
            except (KeyError, ValueError, TypeError) as exc:
                raise InputError(
                    f"controller signal {name!r} at t = {t:.6g} s: {type(exc).__name__} "
                    f"({exc}); a signal must keep its name and shape "
                    f"{self.signals[name].shape[1:]} for the whole run"
                ) from None

    def recorded_names(self) -> list[str]:
        """The names of every recorded ``(T, B, n)`` array: ``q``, ``v``, ``tau``, ``tau_d``
        (with a disturbance; zero without) and the kept signals."""
        return ["q", "v", "tau", *(["tau_d"] if self.has_disturbance else []), *self.signals]

    def stack(self, names: Sequence[str], scratch: Sequence[str] = ()) -> np.ndarray:
        """One ``(len(names) + len(scratch), T, B, n)`` block whose rows become the arrays
        ``names`` (of :meth:`recorded_names`, each ``(T, B, n)``), then the buffers
        :attr:`scratch` (recorded for the caller, not part of the result): a compiled loop fills
        them in one array."""
        first = self.q
        block = _memory.empty((len(names) + len(scratch), *first.shape))
        for row, name in zip(block, names):
            if name in ("q", "v", "tau", "tau_d"):
                setattr(self, name, row)
            else:
                self.signals[name] = row
        self.scratch = dict(zip(scratch, block[len(names) :]))
        return block

    def take_over(self, names: Sequence[str]) -> list[np.ndarray | None]:
        """The buffers of signals ``names`` that the caller fills itself (``buf[k_rec] = x``)
        instead of :meth:`record` looking them up in the controller's signals: a loop that adds
        signals of its own then builds no merged dict per sample. None for a name not kept."""
        mine = set(names)
        self._items = [item for item in self._items if item[0] or item[1] not in mine]
        self._signal_items = [(buf, key) for buf, key in self._signal_items if key not in mine]
        return [self.signals.get(name) for name in names]

    def arrays(self) -> dict[str, np.ndarray]:
        """Every recorded array by name (``q``, ``v``, ``tau``, ``tau_d``, signals)."""
        return {"q": self.q, "v": self.v, "tau": self.tau, "tau_d": self.tau_d, **self.signals}


# --------------------------------------------------------------------------------- the tick
def integrate_tick(
    aba,
    dist: Disturbance,
    q,
    v,
    tau,
    d0,
    t: float,
    h: float,
    substeps: int,
    q_bound: float,
    v_bound: float,
    work: tuple[np.ndarray, ...] | None = None,
    block_shape: tuple[int, ...] | None = None,
    one_arm: tuple[object, object, tuple[np.ndarray, ...]] | None = None,
):
    """Advance ``(q, v)`` over one control period with ``substeps`` RK4 steps of ``h`` under the
    held torque ``tau`` plus the disturbance at the stage times; ``(q, v, failure)`` where
    ``failure`` is None if every member stayed finite and within the bounds at every substep,
    else a :class:`Failure` (which members did not, and their state at the substep they first
    did). Every substep runs for every member whatever another does: a member leaving the
    bounds must not shorten the others' tick.

    ``work``: six ``(B, n)`` scratch arrays for the three intermediate stage states, reused from
    tick to tick (allocated here if None). The new ``q``, ``v`` are rows of a fresh ``(2, B, n)``
    block (the controller and the recorder may keep them); ``block_shape`` is that shape, built
    once by the caller (building ``(2, *q.shape)`` costs ~0.3 µs, a quarter of an ABA call).
    ``aba(q, v, tau) -> (B, n)`` must not keep its inputs.

    ``one_arm``: for B = 1, ``(model, data, rows)`` with ``rows`` the six ``(n,)`` rows of
    ``work``: ``pin.aba`` is then called on 1-D rows directly, the same call as through ``aba``
    without its row views (~0.4 µs of each ~1.5 µs call).
    """
    if work is None:
        work = tuple(np.empty((6, *q.shape)))
    if block_shape is None:
        block_shape = (2, *q.shape)
    q2, v2, q3, v3, q4, v4 = work
    # Looked up on the module, not imported by name: numba compiles them at the first call.
    rk4_stage, rk4_combine = _rk4.stage_into, _rk4.combine_into
    pin_aba = pin.aba
    half_h = 0.5 * h
    failure = None
    for j in range(substeps):
        ts = t + j * h
        if dist.is_zero:
            u1 = u2 = u3 = tau
        else:
            u1 = tau + (d0 if j == 0 else dist(ts))
            u2 = tau + dist(ts + half_h)
            u3 = tau + dist(ts + h)
        if one_arm is None:
            a1 = aba(q, v, u1)
            rk4_stage(q, v, v, a1, half_h, q2, v2)
            a2 = aba(q2, v2, u2)
            rk4_stage(q, v, v2, a2, half_h, q3, v3)
            a3 = aba(q3, v3, u2)
            rk4_stage(q, v, v3, a3, h, q4, v4)
            a4 = aba(q4, v4, u3)
        else:
            # The same four Pinocchio calls on the rows; [None] gives the kernels (1, n).
            model, data, (q2r, v2r, q3r, v3r, q4r, v4r) = one_arm
            u1r = u1[0]
            u2r = u1r if u2 is u1 else u2[0]
            u3r = u1r if u3 is u1 else u3[0]
            a1 = pin_aba(model, data, q[0], v[0], u1r)[None]
            rk4_stage(q, v, v, a1, half_h, q2, v2)
            a2 = pin_aba(model, data, q2r, v2r, u2r)[None]
            rk4_stage(q, v, v2, a2, half_h, q3, v3)
            a3 = pin_aba(model, data, q3r, v3r, u2r)[None]
            rk4_stage(q, v, v3, a3, h, q4, v4)
            a4 = pin_aba(model, data, q4r, v4r, u3r)[None]
        new = np.empty(block_shape)
        ok = rk4_combine(q, v, v2, v3, v4, a1, a2, a3, a4, h, q_bound, v_bound, new)
        q, v = new[0], new[1]  # indexing: unpacking an ndarray iterates it (~0.35 us more)
        if not ok:
            failure = Failure.note(failure, q, v, q_bound, v_bound)
    return q, v, failure


@dataclass
class Failure:
    """The members that left the healthy set during a tick (``members: (B,)``) and the state
    ``q, v: (B, n)`` each had at the substep it first did (other rows unset): the divergence is
    diagnosed there, not after the substeps that ran on from it."""

    members: np.ndarray
    q: np.ndarray
    v: np.ndarray

    @staticmethod
    def note(failure: Failure | None, q, v, q_bound: float, v_bound: float) -> Failure:
        """``failure`` with the members unhealthy in ``q, v: (B, n)`` added (new ones with
        this state)."""
        now = unhealthy(q, v, q_bound, v_bound)
        if failure is None:
            failure = Failure(np.zeros_like(now), np.empty_like(q), np.empty_like(v))
        first = now & ~failure.members
        failure.q[first], failure.v[first] = q[first], v[first]
        failure.members |= now
        return failure


def unhealthy(q: np.ndarray, v: np.ndarray, q_bound: float, v_bound: float) -> np.ndarray:
    """``(B,)`` True where some |q| or |v| of ``(B, n)`` states is non-finite or beyond its
    bound (NaN fails every comparison)."""
    with np.errstate(invalid="ignore"):
        return ~((np.abs(q) <= q_bound).all(axis=1) & (np.abs(v) <= v_bound).all(axis=1))


# ------------------------------------------------------------------------------- divergence
class DivergenceGuard:
    """Per-member divergence bookkeeping: who diverged, when and why; raise or freeze."""

    def __init__(self, run: Run):
        self.run = run
        B = run.q0.shape[0]
        self.diverged = np.zeros(B, dtype=bool)
        self.active = np.ones(B, dtype=bool)
        self.any_frozen = False
        self.events: dict[int, dict[str, object]] = {}

    def healthy(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``(B,)`` True where every |q| and |v| is finite and within the bounds."""
        return ~unhealthy(q, v, self.run.position_bound, self.run.velocity_bound)

    def _cause(self, i: int, tau, dist: Disturbance, q, v) -> tuple[str, str]:
        if not np.all(np.isfinite(tau[i])):
            return "controller", f"tau = {np.asarray(tau[i]).tolist()} N m"
        bad = None if dist.is_zero else dist.first_bad(i)
        if bad is not None:
            return "disturbance", f"tau_d(t = {bad[0]:.6g} s) = {bad[1].tolist()} N m"
        if not (np.all(np.isfinite(q[i])) and np.all(np.isfinite(v[i]))):
            return "dynamics", "non-finite acceleration from a finite state and torque"
        vmax, qmax = float(np.abs(v[i]).max()), float(np.abs(q[i]).max())
        if vmax > self.run.velocity_bound:
            return "bound", f"|v| = {vmax:.6g} > velocity_bound = {self.run.velocity_bound:.6g}"
        return "bound", f"|q| = {qmax:.6g} > position_bound = {self.run.position_bound:.6g}"

    def hold(self, q_prev, q, v, next_state: State) -> tuple[np.ndarray, np.ndarray, State]:
        """``(q, v, next_state)`` with the frozen members held: at their previous position
        ``q_prev``, zero velocity, and a zeroed per-member controller state."""
        active = self.active
        B = active.size
        return (
            np.where(active[:, None], q, q_prev),
            np.where(active[:, None], v, 0.0),
            {
                key: np.where(active.reshape(-1, *([1] * (val.ndim - 1))), val, 0.0)
                if np.ndim(val) >= 1 and np.shape(val)[0] == B
                else val
                for key, val in next_state.items()
            },
        )

    def handle(self, t: float, bad: np.ndarray, tau, dist, q_prev, v_prev, q, v) -> None:
        """Members ``bad`` (B,) left the healthy set during the tick starting at ``t``: raise
        :class:`SimulationDiverged` or freeze them (``on_diverge="freeze"``, batched runs)."""
        new = np.flatnonzero(bad & self.active)
        if new.size == 0:
            return
        found = [self._cause(int(i), tau, dist, q, v) for i in new]
        causes = [c for c, _ in found]
        if self.run.on_diverge == "raise" or not self.run.batched:
            raise SimulationDiverged(
                t,
                q_prev[new] if self.run.batched else q_prev[0],
                v_prev[new] if self.run.batched else v_prev[0],
                new,
                causes,
                found[0][1],
            )
        for i, (cause, detail) in zip(new.tolist(), found):
            self.events[i] = {"time": t, "cause": cause, "detail": detail}
        self.diverged[new] = True
        self.active = ~self.diverged
        self.any_frozen = True

    def final_scan(self, arrays: dict[str, np.ndarray], t_rec: np.ndarray) -> None:
        """The safety net: a member not flagged as diverged must have only finite recordings
        (a controller may report a non-finite signal while its torque stays finite). Flags or
        raises for such a member; then zeroes the non-finite values of diverged members, so no
        result contains NaN or inf at all."""
        B = self.diverged.size
        for name, arr in arrays.items():
            if arr.ndim < 2 or not arr.flags.writeable:
                continue
            # A sum is finite only if every term is (NaN and inf propagate; a finite sum that
            # overflows only sends us to the full scan): one pass without a (T, B, n) mask,
            # ~10x cheaper than isfinite().all() on a clean recording, the common case.
            if not self.diverged.any() and math.isfinite(float(np.add.reduce(arr, axis=None))):
                continue
            flat = arr.reshape(arr.shape[0], B, -1)
            finite = np.isfinite(flat).all(axis=2)  # (T, B)
            clean = finite.all(axis=0)
            for i in np.flatnonzero(~clean & self.active):
                k = int(np.argmin(finite[:, i]))
                t = float(t_rec[k])
                detail = f"{name!r} at t = {t:.6g} s"
                if self.run.on_diverge == "raise" or not self.run.batched:
                    q = arrays["q"][max(k - 1, 0), i]
                    v = arrays["v"][max(k - 1, 0), i]
                    raise SimulationDiverged(t, q, v, np.array([i]), ["signal"], detail)
                self.events[int(i)] = {"time": t, "cause": "signal", "detail": detail}
                self.diverged[i] = True
                self.active[i] = False
            if self.diverged.any():
                rows = flat[:, self.diverged]
                flat[:, self.diverged] = np.where(np.isfinite(rows), rows, 0.0)


def make_result(
    run: Run,
    controller: TorqueSource,
    plant: RobotModel,
    limits: JointLimits,
    recorder: Recorder,
    guard: DivergenceGuard,
    payload: Payload | None,
    meta: dict,
    stacklevel: int = 4,
) -> SimulationResult:
    """The result of a finished loop (ideal or realistic): the final divergence scan, the
    provenance (``meta`` after the controller's name), the limit warning (``stacklevel`` names
    the caller of :func:`simulate`) and the batch axis dropped for a single run."""
    guard.final_scan(recorder.arrays(), recorder.t)
    sl = slice(None) if run.batched else 0
    info = {"controller": getattr(controller, "name", type(controller).__name__), **meta}
    if guard.events:
        info["divergence"] = guard.events
    if payload is not None:
        info["payload"] = payload.describe()
    warn_limits(plant, limits, recorder, guard.active, stacklevel)
    return SimulationResult(
        t=recorder.t,
        q=recorder.q[:, sl],
        v=recorder.v[:, sl],
        tau=recorder.tau[:, sl],
        tau_d=recorder.tau_d[:, sl],
        signals={key: buf[:, sl] for key, buf in recorder.signals.items()},
        dt=run.dt,
        substeps=run.substeps,
        diverged=guard.diverged if run.batched else np.asarray(guard.diverged[0]),
        meta=info,
        limits=limits,
    )


def warn_limits(
    plant: RobotModel, limits: JointLimits, rec: Recorder, active, stacklevel: int = 3
) -> None:
    """One warning naming every joint that left a limit (members that did not diverge)."""
    if limits.placeholder or not np.any(active):  # every arm diverged: nothing to report
        return
    q, v = rec.q[:, active], rec.v[:, active]
    tau = rec.signals.get("tau_command", rec.tau)[:, active]
    problems = []
    units = getattr(plant, "joint_units", ("rad",) * len(plant.joint_names))
    for j, name in enumerate(plant.joint_names):
        unit, effort_unit = units[j], "N" if units[j] == "m" else "N m"
        pos = float(np.mean((q[..., j] < limits.lower[j]) | (q[..., j] > limits.upper[j])))
        vel = float(np.mean(np.abs(v[..., j]) > limits.velocity[j]))
        if pos > 0:
            problems.append(
                f"{name} position outside [{limits.lower[j]:.4g}, {limits.upper[j]:.4g}] {unit} "
                f"{100 * pos:.3g} % of the time"
            )
        if vel > 0:
            problems.append(
                f"{name} |velocity| above {limits.velocity[j]:.4g} {unit}/s "
                f"{100 * vel:.3g} % of the time"
            )
        if not limits.saturating:
            eff = float(np.mean(np.abs(tau[..., j]) > limits.effort[j]))
            if eff > 0:
                problems.append(
                    f"{name} |{'force' if unit == 'm' else 'torque'}| above its effort limit "
                    f"{limits.effort[j]:.4g} {effort_unit} "
                    f"{100 * eff:.3g} % of the time (saturation off)"
                )
    if problems:
        warnings.warn(
            "the run left the robot's limits: " + "; ".join(problems),
            ArmfuzzyWarning,
            stacklevel=stacklevel,
        )
