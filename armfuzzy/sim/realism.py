"""What a real arm adds to the ideal plant: friction, actuators, sensors, delay.

Every effect is a small frozen object with per-joint parameters in SI units (a scalar applies to
every joint, an ``(n,)`` array gives each joint its own), checked when it is made; a
:class:`Realism` bundles any combination and :func:`~armfuzzy.sim.simulate.simulate` takes it as
``realism=``. Without it (the default) the simulation is the ideal one, bit for bit.

Signal path of one control tick ``t_k = k dt`` (true state ``q, v``)::

    q, v --[Encoder]--[SensorNoise]--[VelocityEstimator]--> q_m, v_m --> controller --> tau_c
    tau_c --[Delay k ticks]--[Actuator.torque_step]--[effort saturation]--> u   (the setpoint)
    u --[Actuator.time_constant: first-order lag]--> tau_a(t) --> plant (+ JointFriction,
                                                               + Actuator armature)

===========================  ==================================================================
:class:`JointFriction`       plant only: ``tau_f(v) = b v + (F_c + (F_s - F_c) exp(-(v/v_st)^2))
                             tanh(v / v_s)`` opposes the motion at every RK4 stage (the
                             controller's nominal model does not know it)
:class:`Actuator`            armature ``J_r N^2`` added to the plant's mass matrix (Pinocchio
                             ``model.armature``; the controller's model does not know it); the
                             torque quantised to ``torque_step``; the current loop as a first-order
                             lag ``T dtau_a/dt = u - tau_a``, integrated exactly: within a tick
                             ``tau_a(t_k + s) = u + (tau_a(t_k) - u) exp(-s / T)``, evaluated at the
                             RK4 stage times
:class:`Encoder`             ``q_m = r round(q / r)``, ``r = 2 pi / counts_per_rev``: error at most
                             half a count
:class:`SensorNoise`         Gaussian noise of standard deviation ``q_std`` [rad] / ``v_std``
                             [rad/s] added to the measured position / velocity
:class:`VelocityEstimator`   the velocity from the measured positions, as drives do: backward
                             difference ``(q_m,k - q_m,k-1) / dt``, then (``cutoff_hz``) a
                             first-order low-pass ``y_k = y_k-1 + beta (x_k - y_k-1)``,
                             ``beta = 1 - exp(-2 pi f_c dt)``; without it the velocity is measured
                             (true ``v`` plus noise)
:class:`Delay`               measurement-to-torque delay of whole control ticks: the setpoint at
                             tick k is the command computed at tick k - d
===========================  ==================================================================

Initial conditions: the run starts as if the loop had been running on its first command: the
delay line is filled with it and the lag starts settled on the first setpoint; the velocity
estimator starts at the true initial velocity.

Randomness comes only from the explicit ``seed`` of :class:`Realism`: an int, a
``numpy.random.Generator``, or one of those per member of a batch. A single seed (int) is
shared by every member of a batch (common random numbers: every particle of a tuning swarm sees
the same noise); a sequence of B seeds makes a Monte-Carlo batch whose member i is exactly the
run with seed ``seeds[i]`` alone. Each member draws its noise from its own generator, in blocks
of :data:`NOISE_BLOCK` ticks (a fixed size, so a member's noise never depends on the batch).

The result records the true signals (``q``, ``v``, and the tracking error
``signals["e"] = q_d - q`` that every index is computed from), the measured ones
(``signals["q_measured"]``, ``signals["v_measured"]``, and the error the controller saw,
``signals["e_measured"] = q_d - q_m``), the controller's command (``signals["tau_command"]``),
the setpoint after delay, quantisation and saturation (``signals["tau_setpoint"]``) and, as
``result.tau``, the torque the actuator applies at each tick ``tau_a(t_k)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..control import workspace as ws
from ..core.errors import InputError
from ..core.jit import njit
from ..core.validation import as_float_array, check_sign, nonnegative_float, short_repr
from . import _rk4_kernel as _rk4
from . import compiled as _compiled_loop
from .engine import Failure, integrate_tick

if TYPE_CHECKING:  # pragma: no cover
    from ..robot.model import RobotModel

#: Ticks of noise each member draws at a time (fixed: a member's stream never depends on B).
NOISE_BLOCK = 256

PerJoint = float | ArrayLike


def _per_joint(value: object, name: str, unit: str, *, positive: bool = False) -> np.ndarray:
    """A scalar or ``(n,)`` parameter: finite and >= 0 (> 0 with ``positive``), as a float array
    of ndim 0 or 1; the joint count is checked when the plant is known (:meth:`Realism.bind`)."""
    arr = as_float_array(value, name)
    if arr.ndim > 1:
        raise InputError(
            f"{name} must be a scalar or (n,) per joint [{unit}], got shape {arr.shape}"
        )
    check_sign(arr, name, short_repr(value), unit=unit, positive=positive)
    return arr.copy()


def _for_plant(arr: np.ndarray, n: int, name: str) -> np.ndarray:
    """``arr`` (scalar or (n,)) as an ``(n,)`` array for a plant of ``n`` joints."""
    if arr.ndim == 1 and arr.shape != (n,):
        raise InputError(
            f"{name} has shape {arr.shape}; the plant has {n} joints: need () or ({n},)"
        )
    return np.broadcast_to(arr, (n,)).astype(float).copy()


# --------------------------------------------------------------------------------- effects
@dataclass(frozen=True, eq=False)
class JointFriction:
    """Joint friction in the plant: viscous plus Coulomb with a smooth zero crossing.

    ``tau_f(v) = viscous v + (coulomb + (static - coulomb) exp(-(v / stribeck_velocity)^2))
    tanh(v / smoothing_velocity)`` [N m] opposes the joint velocity; it dissipates energy for
    every velocity (``v tau_f(v) >= 0``).

    Parameters
    ----------
    viscous : float or (n,) N m s/rad
        Viscous coefficient b >= 0.
    coulomb : float or (n,) N m
        Coulomb (kinetic) friction F_c >= 0.
    smoothing_velocity : float or (n,) rad/s
        Width v_s > 0 of the tanh zero crossing (a smooth stand-in for sign(v)).
    static : float or (n,) N m, optional
        Breakaway friction F_s >= 0 (the Stribeck peak at low speed); default ``coulomb``
        (no Stribeck effect).
    stribeck_velocity : float or (n,) rad/s
        Speed v_st > 0 over which friction falls from ``static`` to ``coulomb``.
    """

    viscous: PerJoint = 0.0
    coulomb: PerJoint = 0.0
    smoothing_velocity: PerJoint = 1e-2
    static: PerJoint | None = None
    stribeck_velocity: PerJoint = 0.1

    def __post_init__(self):
        put = object.__setattr__
        put(self, "viscous", _per_joint(self.viscous, "JointFriction.viscous", "N m s/rad"))
        put(self, "coulomb", _per_joint(self.coulomb, "JointFriction.coulomb", "N m"))
        put(
            self,
            "smoothing_velocity",
            _per_joint(
                self.smoothing_velocity, "JointFriction.smoothing_velocity", "rad/s", positive=True
            ),
        )
        static = self.coulomb if self.static is None else self.static
        put(self, "static", _per_joint(static, "JointFriction.static", "N m"))
        if np.any(np.asarray(self.static) < np.asarray(self.coulomb)):
            # Stribeck friction falls from breakaway to Coulomb; the reverse is not friction.
            raise InputError(
                f"JointFriction.static {short_repr(self.static)} N m must be >= coulomb "
                f"{short_repr(self.coulomb)} N m (breakaway friction is the larger)"
            )
        put(
            self,
            "stribeck_velocity",
            _per_joint(
                self.stribeck_velocity, "JointFriction.stribeck_velocity", "rad/s", positive=True
            ),
        )

    @property
    def active(self) -> bool:
        """False when every coefficient is zero (the plant is then left untouched)."""
        return bool(np.any(self.viscous) or np.any(self.coulomb) or np.any(self.static))

    def torque(self, v: np.ndarray) -> np.ndarray:
        """The friction torque ``tau_f(v)`` [N m] for velocities ``v`` ``(..., n)`` rad/s.

        Parameters
        ----------
        v : (..., n) rad/s
            Joint velocities.
        """
        v = np.asarray(v, dtype=float)
        b, fc, fs = (np.asarray(x) for x in (self.viscous, self.coulomb, self.static))
        stribeck = fc + (fs - fc) * np.exp(-((v / np.asarray(self.stribeck_velocity)) ** 2))
        return b * v + stribeck * np.tanh(v / np.asarray(self.smoothing_velocity))


@dataclass(frozen=True, eq=False)
class Actuator:
    """The drive between the controller and the joint: rotor inertia, gear, current loop,
    torque resolution.

    Parameters
    ----------
    rotor_inertia : float or (n,) kg m²
        Motor rotor inertia J_r >= 0 (motor side); the joint sees the armature ``J_r N²``.
    gear_ratio : float or (n,)
        Gear reduction N > 0 (motor turns per joint turn).
    time_constant : float or (n,) s
        Current-loop time constant T >= 0 of the first-order torque lag (0: instantaneous).
    torque_step : float or (n,) N m
        Torque resolution at the joint (the command's quantisation step), >= 0 (0: none).
    """

    rotor_inertia: PerJoint = 0.0
    gear_ratio: PerJoint = 1.0
    time_constant: PerJoint = 0.0
    torque_step: PerJoint = 0.0

    def __post_init__(self):
        put = object.__setattr__
        inertia = _per_joint(self.rotor_inertia, "Actuator.rotor_inertia", "kg m^2")
        put(self, "rotor_inertia", inertia)
        put(
            self,
            "gear_ratio",
            _per_joint(self.gear_ratio, "Actuator.gear_ratio", "-", positive=True),
        )
        put(self, "time_constant", _per_joint(self.time_constant, "Actuator.time_constant", "s"))
        put(self, "torque_step", _per_joint(self.torque_step, "Actuator.torque_step", "N m"))

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia ``J_r N²`` [kg m²], scalar or ``(n,)``."""
        return np.asarray(self.rotor_inertia) * np.asarray(self.gear_ratio) ** 2


@dataclass(frozen=True, eq=False)
class Encoder:
    """Position encoder: the measured angle is the true one rounded to a whole count.

    Parameters
    ----------
    counts_per_rev : int or (n,) ints
        Counts per revolution (> 0, whole numbers); the resolution is ``2 pi / counts`` rad
        (for a prismatic joint, read "per revolution" as "per 2 pi metres").
    """

    counts_per_rev: PerJoint = 2**17

    def __post_init__(self):
        counts = _per_joint(self.counts_per_rev, "Encoder.counts_per_rev", "counts", positive=True)
        if np.any(counts != np.round(counts)):
            raise InputError(
                f"Encoder.counts_per_rev must be whole numbers of counts, got "
                f"{short_repr(self.counts_per_rev)}"
            )
        object.__setattr__(self, "counts_per_rev", counts)

    @property
    def resolution(self) -> np.ndarray:
        """One count [rad], scalar or ``(n,)``."""
        return 2.0 * np.pi / np.asarray(self.counts_per_rev)


@dataclass(frozen=True, eq=False)
class SensorNoise:
    """Gaussian measurement noise, independent per joint and tick.

    Parameters
    ----------
    q_std : float or (n,) rad
        Standard deviation of the noise on the measured position (>= 0).
    v_std : float or (n,) rad/s
        Standard deviation of the noise on the measured (or estimated) velocity (>= 0).
    """

    q_std: PerJoint = 0.0
    v_std: PerJoint = 0.0

    def __post_init__(self):
        object.__setattr__(self, "q_std", _per_joint(self.q_std, "SensorNoise.q_std", "rad"))
        object.__setattr__(self, "v_std", _per_joint(self.v_std, "SensorNoise.v_std", "rad/s"))

    @property
    def active(self) -> bool:
        """False when both levels are zero everywhere (no random numbers are drawn then)."""
        return bool(np.any(self.q_std) or np.any(self.v_std))


@dataclass(frozen=True, eq=False)
class VelocityEstimator:
    """Velocity from the measured positions: backward difference, then an optional low-pass.

    Parameters
    ----------
    cutoff_hz : float Hz, optional
        Cutoff f_c > 0 of the first-order low-pass after the difference
        (``beta = 1 - exp(-2 pi f_c dt)``); None: the raw backward difference.
    """

    cutoff_hz: float | None = None

    def __post_init__(self):
        if self.cutoff_hz is not None:
            value = nonnegative_float(self.cutoff_hz, "VelocityEstimator.cutoff_hz", "Hz")
            if value == 0:
                raise InputError("VelocityEstimator.cutoff_hz must be > 0 Hz (None: no filter)")
            object.__setattr__(self, "cutoff_hz", value)

    def beta(self, dt: float) -> float:
        """The filter's gain per tick (1: no filter).

        Parameters
        ----------
        dt : float s
            Control period.
        """
        if self.cutoff_hz is None:
            return 1.0
        return 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * dt)


@dataclass(frozen=True, eq=False)
class Delay:
    """Measurement-to-torque delay of whole control ticks.

    Parameters
    ----------
    ticks : int, optional
        Delay d >= 0 in control periods.
    seconds : float s, optional
        The delay in seconds instead; it must be a whole number of the run's ``dt`` (checked by
        :func:`~armfuzzy.sim.simulate.simulate`). Give one of ``ticks`` and ``seconds``.
    """

    ticks: int | None = None
    seconds: float | None = None

    def __post_init__(self):
        if (self.ticks is None) == (self.seconds is None):
            raise InputError(
                f"Delay needs exactly one of ticks and seconds, got ticks={self.ticks!r}, "
                f"seconds={self.seconds!r}"
            )
        if self.ticks is not None:
            t = self.ticks
            if (
                isinstance(t, bool)
                or not isinstance(t, int | float | np.integer | np.floating)
                or not np.isfinite(t)
                or t < 0
                or int(t) != t
            ):
                raise InputError(f"Delay.ticks must be a whole number of ticks >= 0, got {t!r}")
            object.__setattr__(self, "ticks", int(t))
        else:
            object.__setattr__(
                self, "seconds", nonnegative_float(self.seconds, "Delay.seconds", "s")
            )

    def in_ticks(self, dt: float) -> int:
        """The delay in control periods of ``dt``; a delay in seconds that is not a whole number
        of ticks is an :class:`InputError`.

        Parameters
        ----------
        dt : float s
            Control period.
        """
        if self.ticks is not None:
            return self.ticks
        assert self.seconds is not None
        ratio = self.seconds / dt
        ticks = int(round(ratio))
        if abs(ticks - ratio) > 1e-9 * max(1.0, ratio):
            raise InputError(
                f"Delay.seconds = {self.seconds} s is not a whole number of control periods "
                f"dt = {dt} s ({ratio:.6g} ticks)"
            )
        return ticks


Seed = int | np.random.Generator | Sequence[int | np.random.Generator]


#: The effects a :class:`Realism` bundles, in the order of its fields (the CLI's ``--effects``).
EFFECTS = ("friction", "actuator", "encoder", "noise", "velocity", "delay")
_EFFECT_TYPES = (JointFriction, Actuator, Encoder, SensorNoise, VelocityEstimator, Delay)


@dataclass(frozen=True, eq=False)
class Realism:
    """A combination of plant, actuator and sensor effects for
    :func:`~armfuzzy.sim.simulate.simulate`.

    Parameters
    ----------
    friction : JointFriction, optional
    actuator : Actuator, optional
    encoder : Encoder, optional
    noise : SensorNoise, optional
    velocity : VelocityEstimator, optional
        None: the velocity is measured (true velocity plus ``noise.v_std``).
    delay : Delay, optional
    seed : int, numpy.random.Generator or a sequence of them, optional
        The noise's only source of randomness (default 0; None is refused: a run's noise is
        always reproducible from its arguments). One int is shared by every member
        of a batch; a sequence gives member i its own (exactly the run with ``seed[i]`` alone).
        A Generator is consumed by the run (a second run with it draws new numbers).

    Examples
    --------
    >>> realism = Realism(friction=JointFriction(viscous=0.5, coulomb=2.0),
    ...                   encoder=Encoder(2**17), delay=Delay(ticks=1), seed=7)
    """

    friction: JointFriction | None = None
    actuator: Actuator | None = None
    encoder: Encoder | None = None
    noise: SensorNoise | None = None
    velocity: VelocityEstimator | None = None
    delay: Delay | None = None
    seed: Seed = 0

    def __post_init__(self):
        for name, kind in zip(EFFECTS, _EFFECT_TYPES):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise InputError(
                    f"Realism.{name} must be an armfuzzy.sim.realism.{kind.__name__} or None, got "
                    f"{short_repr(value)}"
                )
        _check_seed(self.seed)

    def with_(self, **changes) -> Realism:
        """A copy with some effects (or the seed) replaced; ``None`` switches an effect off.

        Parameters
        ----------
        **changes
            ``friction``, ``actuator``, ``encoder``, ``noise``, ``velocity``, ``delay``,
            ``seed``.
        """
        valid = (*EFFECTS, "seed")
        unknown = sorted(set(changes) - set(valid))
        if unknown:
            raise InputError(f"unknown Realism fields {unknown}; valid: {', '.join(valid)}")
        values = {name: getattr(self, name) for name in valid}
        values.update(changes)
        return Realism(**values)

    @property
    def effects(self) -> tuple[str, ...]:
        """Names of the effects switched on (not None)."""
        return tuple(name for name in EFFECTS if getattr(self, name) is not None)

    def describe(self) -> dict[str, object]:
        """The effects and their parameters as plain data (for ``result.meta``)."""
        out: dict[str, object] = {}
        for name in self.effects:
            obj = getattr(self, name)
            out[name] = {
                key: (val.tolist() if isinstance(val, np.ndarray) else val)
                for key, val in obj.__dict__.items()
            }
        seed = self.seed
        out["seed"] = seed if isinstance(seed, int) else repr(seed)
        if isinstance(seed, Sequence) and not isinstance(seed, str):
            out["seed"] = [s if isinstance(s, int) else repr(s) for s in seed]
        return out

    def bind(self, n: int, batch: int, dt: float) -> _Bound:
        """Check the effects against a plant of ``n`` joints, a batch of ``batch`` arms and the
        control period ``dt``; the per-run machinery (parameters as ``(n,)`` arrays, the
        members' generators). Called by :func:`~armfuzzy.sim.simulate.simulate`.

        Parameters
        ----------
        n : int
            Joints of the plant.
        batch : int
            Arms simulated together.
        dt : float s
            Control period.
        """
        return _Bound(self, n, batch, dt)


def _check_seed(seed: object) -> None:
    def one(s: object) -> bool:
        return isinstance(s, np.random.Generator) or bool(
            isinstance(s, int | np.integer) and not isinstance(s, bool) and s >= 0
        )

    if one(seed):
        return
    if isinstance(seed, Sequence) and not isinstance(seed, str) and len(seed) > 0:
        if all(one(s) for s in seed):
            return
    raise InputError(
        "Realism.seed must be an int >= 0, a numpy.random.Generator, or a non-empty sequence of "
        f"those (one per batch member), got {short_repr(seed)}"
    )


# ------------------------------------------------------------------------------ kernels
@njit(cache=True, nogil=True)
def _measure(q, v, par, noise, row, state, flags, out):
    """The measured ``(q_m, v_m)`` ``(B, n)``; updates the estimator state ``state`` ``(2, B,
    n)`` (previous measured position, estimate) in place. ``par`` rows: encoder resolution,
    q_std, v_std, filter gain beta, 1 / dt; ``noise[row]`` ``(B, 2, n)`` this tick's standard
    normal draws for q and v; ``flags`` bits: 1 encoder, 2 noise, 4 estimate (see the module
    docstring). Writes ``q_m, v_m`` into ``out[0], out[1]`` (``out`` ``(2, B, n)``, fresh from
    the caller: returning new arrays from compiled code costs more than the arithmetic, and
    every array argument ~0.1 µs of dispatch)."""
    encoder, noisy, estimate = flags & 1, flags & 2, flags & 4
    prev = state[0]
    est = state[1]
    for i in range(q.shape[0]):
        for j in range(q.shape[1]):
            x = q[i, j]
            if encoder:
                x = par[0, j] * np.floor(x / par[0, j] + 0.5)
            if noisy:
                x = x + par[1, j] * noise[row, i, 0, j]
            out[0, i, j] = x
            if estimate:
                y = est[i, j] + par[3, j] * ((x - prev[i, j]) * par[4, j] - est[i, j])
                prev[i, j] = x
                est[i, j] = y
            else:
                y = v[i, j]
            if noisy:
                y = y + par[2, j] * noise[row, i, 1, j]
            out[1, i, j] = y


@njit(cache=True, nogil=True)
def _actuate(tau, line, slot, par, applied, v, flags, out):
    """One tick of the torque path for ``(B, n)`` arrays: the setpoint u (delay line ``line``
    ``(d, B, n)`` read and written at ``slot`` in place, quantisation, saturation), the lag's
    offset ``tau_a - u`` and ``tau_a`` at the next tick, and the plant's torque at the tick's
    first RK4 stage (``tau_a`` less the friction at ``v``, without the disturbance). ``par``
    rows: torque step, effort limit, exp(-dt / T), then the friction rows of
    :func:`_stage_input`; ``flags`` bits: 1 delay, 2 quantise, 4 saturate, 8 lag, 16 friction.
    Writes u, the offset, the first stage's torque and ``tau_a`` now into ``out[0]`` to
    ``out[3]`` (``out`` ``(4, B, n)``, one argument for four: each costs ~0.1 µs of dispatch)
    and the next tick's ``tau_a`` into ``applied``, in place."""
    delay, quantise, saturate = flags & 1, flags & 2, flags & 4
    lag, friction = flags & 8, flags & 16
    for i in range(tau.shape[0]):
        for j in range(tau.shape[1]):
            x = tau[i, j]
            if delay:
                y = line[slot, i, j]
                line[slot, i, j] = x
                x = y
            step = par[0, j]
            if quantise and step > 0:
                x = step * np.floor(x / step + 0.5)
            if saturate:
                e = par[1, j]
                # NaN passes through (every comparison is false): the guard still sees it.
                if x > e:
                    x = e
                elif x < -e:
                    x = -e
            out[0, i, j] = x
            if lag:
                a = applied[i, j]
                d = a - x
                out[1, i, j] = d
                applied[i, j] = x + d * par[2, j]
            else:
                a = x
                out[1, i, j] = 0.0
                applied[i, j] = x
            out[3, i, j] = a
            if friction:
                s = v[i, j]
                r = s / par[7, j]
                level = par[4, j] + (par[5, j] - par[4, j]) * math.exp(-r * r)
                a = a - (par[3, j] * s + level * math.tanh(s / par[6, j]))
            out[2, i, j] = a


@njit(cache=True, nogil=True)
def _stage_with_input(q, v, vk, ak, c, w, dev, sp, mode, out):
    """:func:`armfuzzy.sim._rk4_kernel.stage_into` ``(q + c vk, v + c ak)`` and that stage's plant
    torque :func:`_stage_input`, written into ``out[0], out[1], out[2]`` (``out`` ``(3, B, n)``,
    a per-run buffer)."""
    lag, friction = mode & 1, mode & 2
    for i in range(q.shape[0]):
        for j in range(q.shape[1]):
            out[0, i, j] = q[i, j] + c * vk[i, j]
            s = v[i, j] + c * ak[i, j]
            out[1, i, j] = s
            x = w[i, j]
            if lag:
                x = x + dev[i, j] * sp[5, j]
            if friction:
                r = s / sp[4, j]
                level = sp[1, j] + (sp[2, j] - sp[1, j]) * math.exp(-r * r)
                x = x - (sp[0, j] * s + level * math.tanh(s / sp[3, j]))
            out[2, i, j] = x


@njit(cache=True, nogil=True)
def _stage_input(w, dev, sp, v, mode):
    """The plant's stage torque ``w + dev f - tau_f(v)``: ``sp`` rows are the friction's
    (viscous, coulomb, static, smoothing and Stribeck velocities) and the lag factor
    ``f = exp(-s/T)`` of the stage; ``mode``: 1 lag, 2 friction, 3 both."""
    out = np.empty_like(w)
    lag, friction = mode & 1, mode & 2
    for i in range(w.shape[0]):
        for j in range(w.shape[1]):
            x = w[i, j]
            if lag:
                x = x + dev[i, j] * sp[5, j]
            if friction:
                s = v[i, j]
                r = s / sp[4, j]
                level = sp[1, j] + (sp[2, j] - sp[1, j]) * math.exp(-r * r)
                x = x - (sp[0, j] * s + level * math.tanh(s / sp[3, j]))
            out[i, j] = x
    return out


# ---------------------------------------------------------------------------- the run
class _Bound:
    """A :class:`Realism` fitted to one run: per-joint ``(n,)`` parameters and per-member noise
    generators. Holds the run's mutable effect states (delay line, lag, estimator, noise)."""

    def __init__(self, realism: Realism, n: int, batch: int, dt: float):
        self.realism = realism
        self.n, self.B, self.dt = n, batch, dt
        zeros = np.zeros(n)
        fr = realism.friction
        self.friction = fr is not None and fr.active
        keys = ("viscous", "coulomb", "static", "smoothing_velocity", "stribeck_velocity")
        self.fr = np.ones((5, n))
        if fr is not None:
            self.fr = np.array([_for_plant(getattr(fr, k), n, f"JointFriction.{k}") for k in keys])
        act = realism.actuator
        self.armature, T, tau_step = zeros, zeros, zeros
        if act is not None:
            self.armature = _for_plant(np.asarray(act.armature), n, "Actuator armature")
            T = _for_plant(np.asarray(act.time_constant), n, "Actuator.time_constant")
            tau_step = _for_plant(np.asarray(act.torque_step), n, "Actuator.torque_step")
        self.T = T
        self.lag = bool(np.any(T > 0))
        self.quantise = bool(np.any(tau_step > 0))
        self._tau_step = tau_step
        enc = realism.encoder
        self.encoder = enc is not None
        noise = realism.noise
        self.noisy = noise is not None and noise.active
        self._sense_par = np.array(
            [
                _for_plant(enc.resolution, n, "Encoder.counts_per_rev") if enc else np.ones(n),
                _for_plant(np.asarray(noise.q_std), n, "SensorNoise.q_std") if noise else zeros,
                _for_plant(np.asarray(noise.v_std), n, "SensorNoise.v_std") if noise else zeros,
                np.full(n, realism.velocity.beta(dt) if realism.velocity is not None else 1.0),
                np.full(n, 1.0 / dt),
            ]
        )
        self.estimate = realism.velocity is not None
        self.delay = realism.delay.in_ticks(dt) if realism.delay is not None else 0
        self.sensing = self.encoder or self.noisy or self.estimate
        self.generators = self._generators(realism.seed) if self.noisy else []

    def _generators(self, seed: Seed) -> list[np.random.Generator]:
        if isinstance(seed, Sequence) and not isinstance(seed, str):
            if len(seed) != self.B:
                raise InputError(
                    f"Realism.seed has {len(seed)} seeds for a batch of {self.B} arms: give one "
                    "per member (or one int shared by all)"
                )
            seeds = list(seed)
        elif isinstance(seed, np.random.Generator):
            if self.B != 1:
                raise InputError(
                    f"Realism.seed is one Generator for a batch of {self.B} arms: give one per "
                    "member (a sequence) or an int shared by all"
                )
            seeds = [seed]
        else:
            seeds = [seed] * self.B
        return [
            s if isinstance(s, np.random.Generator) else np.random.default_rng(s) for s in seeds
        ]

    # ---------------------------------------------------------------- plant
    def prepare_plant(self, plant: RobotModel) -> None:
        """Add the armature to the (already copied) plant's Pinocchio model."""
        if np.any(self.armature):
            plant.model.armature = plant.model.armature + self.armature
            plant.data = plant.model.createData()
            plant._pool_cache = None

    # --------------------------------------------------------------- sensors
    def start_sensors(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Estimator state at t = 0: settled at the true initial velocity."""
        self._state = np.array([q0, v0])  # previous measured position, velocity estimate
        self._block = np.zeros((1, *q0.shape[:1], 2, q0.shape[1]))
        self._flags = int(self.encoder) | 2 * int(self.noisy)

    def measure(
        self, k: int, q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The measured ``(q_m, v_m)`` ``(B, n)`` at tick k (k = 0, 1, 2, ... in order) from
        the true state, written into ``out`` ``(2, B, n)`` when given (the compiled loop's
        workspace rows), else into fresh arrays (the controller may keep what it is given)."""
        row = k % NOISE_BLOCK
        if self.noisy and row == 0:
            # Each member's next NOISE_BLOCK ticks, from its own generator: (K, B, 2, n).
            self._block = np.stack(
                [g.standard_normal((NOISE_BLOCK, 2, self.n)) for g in self.generators], axis=1
            )
        if out is None:
            out = np.empty((2, *q.shape))
        _measure(q, v, self._sense_par, self._block, row, self._state, self._flags, out)
        qm, vm = out[0], out[1]  # indexing: unpacking an ndarray iterates it (~0.35 us more)
        if k == 0:
            # The estimator starts settled at the true velocity: no difference at tick 0.
            self._state[0] = qm
            self._flags |= 4 * int(self.estimate)
        return qm, vm

    # ------------------------------------------------------------- actuators
    def start_actuators(self, tau0: np.ndarray, effort: np.ndarray, saturating: bool) -> None:
        """Delay line filled with the first command; the lag settled on the first setpoint."""
        self._line = np.repeat(tau0[None], max(self.delay, 1), axis=0)
        self._slot = 0
        decay = np.exp(-self.dt / np.where(self.T > 0, self.T, 1.0))
        decay[self.T == 0] = 0.0
        self._act_par = np.vstack([self._tau_step, effort, decay, self.fr])
        self._flags_act = (
            int(self.delay > 0)
            | 2 * int(self.quantise)
            | 4 * int(saturating)
            | 8 * int(self.lag)
            | 16 * int(self.friction)
        )
        self.torque_path = self._flags_act != 0
        first = 2 * int(self.quantise) | 4 * int(saturating)
        # The lag starts settled on the first setpoint (quantised and saturated, not delayed).
        self._applied = tau0.copy()
        # u, tau_a - u, the first stage's torque, tau_a now: one buffer, its rows viewed once.
        self._out = np.empty((4, *tau0.shape))
        self._u, self._dev, self._first, self._now = self._out
        _actuate(tau0, self._line, 0, self._act_par, self._applied, tau0, first, self._out)

    def actuate(
        self, tau_c: np.ndarray, v: np.ndarray, out: np.ndarray | None = None
    ) -> tuple[np.ndarray, ...]:
        """``(u, tau_a, tau_a - u, first)``: this tick's setpoint (after delay, quantisation
        and saturation), the torque the actuator applies at the tick's start, the lag's offset
        and the plant's torque at the first RK4 stage (``tau_a`` less the friction at the true
        velocity ``v``); the lag state moves on to the next tick. The arrays are this object's
        buffers, valid until the next call, or the rows of ``out`` ``(4, B, n)`` when given (the
        compiled loop's workspace: u, tau_a - u, first, tau_a)."""
        if not self.torque_path:
            return tau_c, tau_c, tau_c, tau_c
        buf = self._out if out is None else out
        _actuate(tau_c, self._line, self._slot, self._act_par, self._applied, v,
                 self._flags_act, buf)  # fmt: skip
        if self.delay:
            self._slot = (self._slot + 1) % self.delay
        return buf[0], (buf[3] if self.lag else buf[0]), buf[1], buf[2]

    def stage_params(self, h: float, substeps: int) -> list[np.ndarray]:
        """Per stage offset ``s = m h / 2`` (m = 0 .. 2 substeps), the ``(6, n)`` rows of
        :func:`_stage_input`: the friction's five, then the lag factor ``exp(-s / T)``."""
        T = np.where(self.T > 0, self.T, 1.0)
        out = []
        for m in range(2 * substeps + 1):
            f = np.exp(-(0.5 * m * h) / T)
            f[self.T == 0] = 0.0
            out.append(np.vstack([self.fr, f]))
        return out

    @property
    def sensors_only(self) -> bool:
        """No effect on the torque path but saturation (no delay, quantisation, lag or
        friction): the compiled tick runs such a run, its law reading the measured state."""
        return not (self.delay or self.quantise or self.lag or self.friction)

    def generator_states(self) -> list[Any]:
        """The noise generators' states, to start them again (:meth:`restore_generators`)."""
        return [g.bit_generator.state for g in self.generators]

    def restore_generators(self, states: list[Any]) -> None:
        """Put the generators back at ``states`` (a compiled run that gave way is redone)."""
        for g, state in zip(self.generators, states):
            g.bit_generator.state = state

    def freeze(self, active: np.ndarray) -> None:
        """Frozen (diverged) members apply no torque from now on."""
        self._applied[~active] = 0.0


def _integrate_tick(
    aba, mode, dist, q, v, u, dev, first, factors, buf, d0, t, h, substeps, q_bound, v_bound,
    block_shape=None, one_arm=None,
):  # fmt: skip
    """One control period of RK4 substeps (as :func:`armfuzzy.sim.engine.integrate_tick`, the
    same operations in the same order) with, at each stage, the actuator torque
    ``u + dev exp(-s/T)`` (when the current loop lags) less the friction at the stage's
    velocity (when there is friction; ``first`` is the first stage's, from :func:`_actuate`).
    ``mode``: 1 lag, 2 friction, 3 both, 0 neither: then the ideal tick itself. ``buf``: the
    three ``(3, B, n)`` stage blocks (state q, v and torque) then their nine ``(B, n)`` rows,
    views made once per run (consumed within the substep). ``block_shape``: ``(2, B, n)``.
    ``one_arm``: for B = 1, ``(model, data, rows)`` with ``rows`` the nine ``(n,)`` rows of the
    stage blocks: Pinocchio's ``aba`` is then called on 1-D rows directly, as in the ideal tick
    (the same call on the same numbers, so the same bits)."""
    s2, s3, s4, q2, v2, w2, q3, v3, w3, q4, v4, w4 = buf
    if not mode:  # no lag, no friction: the ideal tick on the setpoint u
        ideal_rows = None
        if one_arm is not None:
            model, data, (q2r, v2r, _, q3r, v3r, _, q4r, v4r, _) = one_arm
            ideal_rows = (model, data, (q2r, v2r, q3r, v3r, q4r, v4r))
        return integrate_tick(
            aba, dist, q, v, u, d0, t, h, substeps, q_bound, v_bound,
            (q2, v2, q3, v3, q4, v4), block_shape, ideal_rows,
        )  # fmt: skip
    half_h = 0.5 * h
    failure = None
    zero = dist.is_zero
    # Looked up on the module, not imported by name: numba compiles them at the first call.
    rk4_combine = _rk4.combine_into
    if block_shape is None:
        block_shape = (2, *q.shape)
    if one_arm is not None:
        pin_aba = pin.aba
        model, data, (q2r, v2r, w2r, q3r, v3r, w3r, q4r, v4r, w4r) = one_arm
    for j in range(substeps):
        ts = t + j * h
        if zero:
            u2 = u3 = u
        else:
            u2 = u + dist(ts + half_h)
            u3 = u + dist(ts + h)
        sp1, sp2, sp3 = factors[2 * j], factors[2 * j + 1], factors[2 * j + 2]
        if j == 0:
            # The first stage's torque of the first substep is ``first`` (+ d0).
            w1 = first if zero else first + d0
        else:
            w1 = _stage_input(u if zero else u + dist(ts), dev, sp1, v, mode)
        if one_arm is None:
            a1 = aba(q, v, w1)
            _stage_with_input(q, v, v, a1, half_h, u2, dev, sp2, mode, s2)
            a2 = aba(q2, v2, w2)
            _stage_with_input(q, v, v2, a2, half_h, u2, dev, sp2, mode, s3)
            a3 = aba(q3, v3, w3)
            _stage_with_input(q, v, v3, a3, h, u3, dev, sp3, mode, s4)
            a4 = aba(q4, v4, w4)
        else:
            a1 = pin_aba(model, data, q[0], v[0], w1[0])[None]
            _stage_with_input(q, v, v, a1, half_h, u2, dev, sp2, mode, s2)
            a2 = pin_aba(model, data, q2r, v2r, w2r)[None]
            _stage_with_input(q, v, v2, a2, half_h, u2, dev, sp2, mode, s3)
            a3 = pin_aba(model, data, q3r, v3r, w3r)[None]
            _stage_with_input(q, v, v3, a3, h, u3, dev, sp3, mode, s4)
            a4 = pin_aba(model, data, q4r, v4r, w4r)[None]
        new = np.empty(block_shape)  # fresh: the caller keeps the previous state
        ok = rk4_combine(q, v, v2, v3, v4, a1, a2, a3, a4, h, q_bound, v_bound, new)
        q, v = new[0], new[1]  # indexing: unpacking an ndarray iterates it (~0.35 us more)
        if not ok:  # as the ideal tick: every substep runs for every member
            failure = Failure.note(failure, q, v, q_bound, v_bound)
    return q, v, failure


def _true_error(recorder, em_rec: np.ndarray | None, qm_rec: np.ndarray | None) -> None:
    """After the run, in one pass: the recorded "e" (the controller's q_d - q_m so far) becomes
    the true error e_m + (q_m - q), sample by sample, and "e_measured" keeps e_m. Nothing when
    "e" is not kept ("e_measured" alone was then filled sample by sample)."""
    e_rec = recorder.signals.get("e")
    if e_rec is None:
        return
    if em_rec is not None:
        em_rec[...] = e_rec
    assert qm_rec is not None
    e_rec += qm_rec
    e_rec -= recorder.q


def simulate_with_realism(
    realism: Realism,
    run,
    plant,
    controller,
    *,
    disturbance,
    mass_scale,
    payload,
    saturating: bool,
    limits,
    keep: set[str] | None,
    meta: dict | None,
):
    """The loop of :func:`~armfuzzy.sim.simulate.simulate` with the effects of ``realism`` (see the
    module docstring): the same validation, recording, divergence handling and result; called
    by ``simulate`` after it has checked its arguments and copied the plant.

    Its tick is the ideal loop's with the sensors before the controller and the torque path
    after it; the hot path uses the same devices (the ABA closure, loop invariants as locals,
    per-run buffers, the recorder filling the added signals straight from this loop's arrays).
    """
    from .engine import (
        Disturbance,
        DivergenceGuard,
        MassSchedule,
        Recorder,
        controller_step,
        make_result,
    )

    B, n = run.q0.shape
    bound = realism.bind(n, B, run.dt)
    if bound.delay >= run.n_ticks:
        raise InputError(
            f"Delay of {bound.delay} ticks ({bound.delay * run.dt:g} s) is not shorter than the "
            f"run ({run.n_ticks} ticks of dt = {run.dt} s): no command would reach the plant"
        )
    bound.prepare_plant(plant)  # before the mass schedule copies it per member
    dist = Disturbance(disturbance, (B, n))
    schedule = MassSchedule(mass_scale, plant, B)
    target = schedule.target
    aba = target._aba_fn()  # after prepare_plant: the closure binds the plant's Pinocchio data
    guard = DivergenceGuard(run)
    q, v = run.q0, run.v0
    shape = (B, n)
    h = run.dt / run.substeps
    q_bound, v_bound = run.position_bound, run.velocity_bound
    mode = int(bound.lag) | 2 * int(bound.friction)
    factors = bound.stage_params(h, run.substeps) if mode else []
    # The RK4 stage states and torques, reused every tick: three blocks and their rows' views.
    blocks = tuple(np.empty((3, 3, B, n)))
    buf = (*blocks, *(row for block in blocks for row in block))
    block_shape = (2, B, n)
    one = target._aba_one() if B == 1 else None
    one_arm = None if one is None else (*one, tuple(row[0] for block in blocks for row in block))

    if payload is not None:
        target.set_payload_active(payload.active(0.0))
    sensing = bound.sensing
    generators0 = bound.generator_states()

    def begin():
        """Tick 0's measurement and controller call, and the recorder they size."""
        bound.start_sensors(q, v)
        qm, vm = bound.measure(0, q, v) if sensing else (q, v)
        state = controller.initial_state(0.0, qm.copy(), vm.copy())
        tau_c, next_state, signals = controller_step(controller, 0.0, qm, vm, state, shape)
        bound.start_actuators(tau_c, limits.effort, saturating)
        extra = {"q_measured": qm, "v_measured": vm, "tau_setpoint": tau_c}
        if sensing and "e" in signals:
            extra["e_measured"] = signals["e"]
        signals_all = {**signals, **extra}
        recorder = Recorder(run, n, not dist.is_zero, signals_all, state, keep, command=True)
        return qm, vm, state, tau_c, next_state, signals, recorder

    qm, vm, state, tau_c, next_state, signals, recorder = begin()
    # The controller's "e" is q_d - q_m; the indices must score the arm, not the sensor, so the
    # recorded "e" is the true q_d - q = e_m + (q_m - q) and the controller's is "e_measured".
    true_error = sensing and "e" in signals
    info = {**(meta or {}), "realism": realism.describe()}
    law = _compiled_loop.offered_law(controller, dist, schedule)
    if law is not None:
        measured_rows = (ws.QM, ws.VM) if sensing else (ws.Q, ws.V)
        extra_rows = {
            "q_measured": measured_rows[0],
            "v_measured": measured_rows[1],
            "tau_setpoint": ws.TAU_SET,
            "e_measured": ws.E,
        }
        actuators = None
        if bound.sensors_only:
            # No delay, quantisation, lag or friction: the ideal tick's torque (saturated
            # there) is the setpoint and the applied torque.
            extra_rows["tau_setpoint"] = ws.TAU
            if not saturating:  # the ideal tick writes W[TAU_CMD] only when it saturates
                extra_rows["tau_command"] = ws.TAU
        else:
            actuators = bound
        scratch = ("q_measured",) if true_error and "q_measured" not in recorder.signals else ()
        sensors = (bound, np.stack([qm, vm])) if sensing else None
        sched = schedule if schedule.fn is not None else None
        if _compiled_loop.run(
            law, run, plant, recorder, state, saturating, limits.effort, guard, dist, sched,
            payload, sensors=sensors, actuators=actuators, extra_rows=extra_rows,
            scratch=scratch,
        ):  # fmt: skip
            if true_error:
                qm_rec = recorder.signals.get("q_measured", recorder.scratch.get("q_measured"))
                _true_error(recorder, recorder.signals.get("e_measured"), qm_rec)
            return make_result(
                run, controller, plant, limits, recorder, guard, payload, info, stacklevel=5
            )
        # It gave way (a NaN fuzzy input, a reference it cannot sample): from t = 0 below,
        # the sensors' noise drawn again from the same generator states (begin() restarts
        # the estimator, the delay line and the lag).
        bound.restore_generators(generators0)
        schedule.apply(0.0)
        if payload is not None:
            target.set_payload_active(payload.active(0.0))
        guard = DivergenceGuard(run)
        qm, vm, state, tau_c, next_state, signals, recorder = begin()
    # The added signals are written here, not merged into the controller's dict every sample.
    qm_rec, vm_rec, u_rec = recorder.take_over(("q_measured", "v_measured", "tau_setpoint"))
    (em_rec,) = recorder.take_over(("e_measured",)) if true_error else (None,)
    e_rec = recorder.signals.get("e") if true_error else None
    # With "e" not kept, "e_measured" cannot be copied from it after the run: sample by sample.
    em_live = em_rec if e_rec is None else None
    if e_rec is not None and qm_rec is None:  # q_m is needed for the true error, kept or not
        qm_rec = np.empty_like(recorder.q)
    record = recorder.record
    measure, actuate = bound.measure, bound.actuate

    # Loop invariants as locals: each attribute lookup costs ~30 ns, a tick makes dozens.
    dt, n_ticks, substeps, every = run.dt, run.n_ticks, run.substeps, run.record_every
    scheduled = schedule.fn is not None
    zero_dist = dist.is_zero
    for k in range(n_ticks + 1):
        t = k * dt
        if k > 0:
            if scheduled:
                schedule.apply(t)
            if payload is not None:
                target.set_payload_active(payload.active(t))
            if sensing:
                qm, vm = measure(k, q, v)
            else:
                qm, vm = q, v
            tau_c, next_state, signals = controller_step(controller, t, qm, vm, state, shape)
        if guard.any_frozen:
            tau_c = np.where(guard.active[:, None], tau_c, 0.0)
        u, applied, dev, first = actuate(tau_c, v)
        d0: float | np.ndarray
        if zero_dist:
            d0 = dist.zero
        else:
            dist.tick_values.clear()
            d0 = dist(t)
        if k < n_ticks:
            q_new, v_new, failure = _integrate_tick(
                aba, mode, dist, q, v, u, dev, first, factors, buf, d0, t, h, substeps,
                q_bound, v_bound, block_shape, one_arm,
            )  # fmt: skip
            if failure is not None:
                guard.handle(t, failure.members, u, dist, q, v, failure.q, failure.v)
            if guard.any_frozen:
                q_new, v_new, next_state = guard.hold(q, q_new, v_new, next_state)
        else:
            # No integration follows the last sample: check its command here.
            q_new, v_new = q, v
            if not math.isfinite(float(np.sum(tau_c))):
                guard.handle(t, ~np.isfinite(tau_c).all(axis=1), tau_c, dist, q, v, q, v)
        if k % every == 0:
            k_rec = k // every
            record(k_rec, t, q, v, applied, d0, signals, state, tau_c)
            if qm_rec is not None:
                qm_rec[k_rec] = qm
            if vm_rec is not None:
                vm_rec[k_rec] = vm
            if u_rec is not None:
                u_rec[k_rec] = u
            if em_live is not None:
                em_live[k_rec] = signals["e"]
        if guard.any_frozen:
            bound.freeze(guard.active)
        q, v, state = q_new, v_new, next_state

    if true_error:
        _true_error(recorder, em_rec, qm_rec)
    # stacklevel 5: warnings name the caller of simulate() (this loop is one frame deeper).
    return make_result(run, controller, plant, limits, recorder, guard, payload, info, stacklevel=5)
