"""Joint-space tracking controllers: SMC, FSMC, AFSMC and two baselines (PID, computed torque).

Notation (per joint, gains diagonal): e = q_d − q, ė = v_d − v, and the sliding surface (thesis 4.1)

    s = ė + K_p e + K_i ∫e dt.

All three sliding controllers share the equivalent control (thesis 4.9), computed from the
controller's *nominal* Pinocchio model (M̂ a + Ĉ q̇ + ĝ as one RNEA pass, equal to CRBA's M̂ times a
plus the nonlinear effects):

    τ_eq = M̂(q) [q̈_d + (K_p ė + K_i e) / K_d] + Ĉ(q, q̇) q̇ + ĝ(q),

and differ only in the switching term:

========  ===================================================================================
SMC       τ = τ_eq + K sign(s)                  (``boundary_layer`` φ > 0: K sat(s / φ))
FSMC      τ = τ_eq + K_f u_f(s, ṡ)              (u_f: Mamdani system of thesis Table 4.1)
AFSMC     τ = τ_eq + K_f(e, ė) u_f(s, ṡ)        (K_f: supervisory Mamdani system, §4.4)
ASMC      τ = τ_eq + K̂ sat(s/φ), K̂ adapted by a Lyapunov update law (beyond the thesis)
PID       τ = K_p e + K_i ∫e + K_d ė            (independent joints, no model)
CTC       τ = M̂ (q̈_d + K_d ė + K_p e + K_i ∫e) + Ĉ q̇ + ĝ   (computed torque; PD when K_i = 0)
========  ===================================================================================

ṡ is not measured: it is the backward difference (s_k − s_{k−1}) / dt over the control period,
passed through a first-order low-pass filter of time constant ``sdot_filter`` [s] (0 = none;
default 0: the raw difference, like a discrete Simulink Derivative block). At the first tick ṡ = 0.

∫e is the causal rectangle sum Σ_{j<k} e_j dt, so τ_k uses only measurements up to tick k.

Every controller is described once, in :data:`REGISTRY` (a :class:`ControllerSpec`: class,
documented law, gains with units, plot colour, tuning variables); :func:`make_controller`, gains
files, PSO tuning, the CLI's choices, plots and the HTML colours all derive from it, and
:func:`register` adds a user's controller to all of them.

Default gains come in two presets: ``thesis`` (the values below, derived for the thesis arm,
chosen automatically for it) and ``robot`` (sized per joint from any other arm's model and
limits: :mod:`armfuzzy.control.sizing`). A caller's gains are never changed.

Gains are per joint: a scalar, an ``(n,)`` vector, or ``(B, n)`` for a batch of B arms with one
parameter set each (PSO evaluates a swarm that way). Controllers are frozen: every quantity that
changes during a run (∫e, the previous s, the filtered ṡ) is in the explicit ``state`` dict that
the simulator carries and records.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..core.errors import InputError
from ..core.validation import as_float_array, check_sign, choice, positive_float
from ..robot.model import RobotModel
from . import kernels as _fk
from . import workspace as ws
from .frozen import FrozenController, readonly
from .fuzzy import MamdaniSystem
from .protocol import TickLaw, TorqueSource
from .rules import (
    AFSMC_RULE_PRESETS,
    SUPERVISOR_GAIN_RANGE,
    SUPERVISOR_INPUT_RANGE,
    afsmc_supervisor,
    fsmc_system,
)
from .trajectories import as_reference

State = dict[str, np.ndarray]

PRESETS = ("thesis", "robot")


def _gain(value: object, n: int, name: str, *, positive: bool = False) -> np.ndarray:
    """A per-joint gain as ``(n,)`` or ``(B, n)``: finite, >= 0 (> 0 if ``positive``)."""
    if isinstance(value, str | bytes | dict | bool) or value is None:
        raise InputError(
            f"gain {name} must be a number or a list of numbers, got {type(value).__name__} "
            f"{value!r}"
        )
    arr = as_float_array(value, f"gain {name}")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.ndim not in (1, 2) or arr.shape[-1] != n:
        raise InputError(
            f"gain {name} must be a scalar, ({n},) or (batch, {n}); got shape {arr.shape}"
        )
    check_sign(arr, f"gain {name}", str(arr.tolist()), positive=positive)
    return readonly(np.array(arr, dtype=float))  # a copy: the caller's array stays its own


def _check_batch(gain_batch: int | None, run_batch: int) -> None:
    """Gains for a batch of B arms need a run of exactly B arms (checked before any arithmetic)."""
    if gain_batch is not None and gain_batch != run_batch:
        raise InputError(
            f"controller gains are for a batch of {gain_batch} arms, the run has {run_batch}"
        )


# Default gains, shared by every scenario. How they were chosen (the thesis publishes none):
# * surface K_p = 10 1/s, K_i = 25 1/s^2: on s = 0 the error obeys e'' + K_p e' + K_i e = 0,
#   poles at -5 (double): critically damped, ~1 s to settle from a 2 rad offset.
# * switching gain 5750 N m for SMC (K) and FSMC (K_f): the middle of the AFSMC supervisor's
#   range [4000, 7500], so the three sliding controllers differ only in their switching law.
#   It exceeds the largest disturbance (Disturbance I: 110 N m) and the model error of the payload
#   scenario (half of M q''_d + g: ~4.6 kN m on joint 1 at the high-speed peak).
# * fuzzy input scales: scale_s = 5 s/rad (full fuzzy output at |s| = 0.2 rad/s) and
#   scale_sdot = 0.001 s^2/rad: the largest scale_s for which the 1 kHz loop stays smooth on every
#   scenario. Measured (total variation of tau per second, Disturbance I): 3.8e4 N m/s at 5,
#   2.6e6 at 10, 2.7e7 at 20, against 3.4e7 for sign-based SMC; scale_sdot above ~0.005 lets the
#   backward-difference sdot drive u_f bang-bang again (the derivative gain K_f scale_sdot must
#   stay well below the smallest eigenvalue of M, ~39 kg m^2).
# * ASMC (Lyapunov-adaptive, not in the thesis): the surface of the others; saturation width
#   0.2 rad/s (where the fuzzy term saturates too) so that K_max = 7500 N m stays below the
#   discrete limit; K(0) = 1000 N m, gamma = 2e5 N m s/rad, dead zone 0.002 rad/s, leak 0.2 1/s.
#   Measured ITAE: Disturbance I 0.0069 (0.0103 with dead zone 0.005 and leak 0.5), payload 0.128.
# * PID: pole placement on the diagonal of M(0) = (462.5, 275, 127.5) kg m^2 with
#   omega = 40 rad/s, zeta = 1: K_p = m omega^2, K_d = 2 m omega, K_i = K_p omega / 10.
#   Measured final |e| on high-speed: 0.076 rad at omega = 20, 0.027 at 30, 0.013 at 40; higher
#   omega brings K_d dt towards the smallest eigenvalue of M (~39 kg m^2), the discrete limit.
# * CTC: K_p = omega^2 = 400, K_d = 2 omega = 40 (omega = 20 rad/s, critically damped), K_i = 0.
_M0_DIAG = np.array([462.5, 275.0, 127.5])
DEFAULT_SCALE_S = 5.0
DEFAULT_SCALE_SDOT = 0.001
_KF_MIN, _KF_MAX = SUPERVISOR_GAIN_RANGE  # the thesis supervisor's output range (control.rules)
_SURFACE_DEFAULTS = {"kp": 10.0, "ki": 25.0, "kd": 1.0}
_FUZZY_DEFAULTS = {"scale_s": DEFAULT_SCALE_S, "scale_sdot": DEFAULT_SCALE_SDOT}
_SWITCHING_GAIN = 0.5 * (_KF_MIN + _KF_MAX)  # the middle of the supervisor's range: 5750 N m
_ASMC: dict[str, float] = {
    "k0": 1000.0,
    "gamma": 2.0e5,
    "boundary_layer": 0.2,
    "dead_zone": 0.002,
    "leak": 0.2,
    "k_min": 0.0,
    "k_max": _KF_MAX,  # the supervisor's top: below the discrete limit (see above)
}
#: The ``thesis`` preset of every built-in controller: the one place these defaults live (the
#: registry's specs, the constructors' keyword defaults, tuning and the studies read them here).
DEFAULT_GAINS: dict[str, dict[str, object]] = {
    "smc": {**_SURFACE_DEFAULTS, "k": _SWITCHING_GAIN, "boundary_layer": 0.0},
    "fsmc": {**_SURFACE_DEFAULTS, "kf": _SWITCHING_GAIN, **_FUZZY_DEFAULTS},
    "afsmc": {**_SURFACE_DEFAULTS, **_FUZZY_DEFAULTS, "kf_min": _KF_MIN, "kf_max": _KF_MAX},
    "asmc": {**_SURFACE_DEFAULTS, **_ASMC},
    "pid": {
        "kp": (_M0_DIAG * 1600.0).tolist(),
        "ki": (_M0_DIAG * 6400.0).tolist(),
        "kd": (_M0_DIAG * 80.0).tolist(),
    },
    "ctc": {"kp": 400.0, "ki": 0.0, "kd": 40.0},
}


# Building a Mamdani system costs ~0.3 ms (a controller builds two or three); systems are
# immutable, so the default ones are shared by every controller (PSO builds thousands).
@functools.lru_cache(maxsize=1)
def _fsmc_default() -> MamdaniSystem:
    return fsmc_system(DEFAULT_SCALE_S, DEFAULT_SCALE_SDOT)


@functools.lru_cache(maxsize=64)
def _preset_supervisor(
    preset: str, low: float, high: float, scale_e: float = 1.0, scale_edot: float = 1.0
) -> MamdaniSystem:
    return afsmc_supervisor(preset, gain_range=(low, high), scale_e=scale_e, scale_edot=scale_edot)


def _with_scales(system: MamdaniSystem, scale_x: float, scale_y: float) -> MamdaniSystem:
    if system is _fsmc_default():
        return _default_with_scales(scale_x, scale_y)
    return system.with_scales(scale_x, scale_y)


@functools.lru_cache(maxsize=64)
def _default_with_scales(scale_x: float, scale_y: float) -> MamdaniSystem:
    return _fsmc_default().with_scales(scale_x, scale_y)


class SlidingModeController(FrozenController):
    """Base of SMC, FSMC and AFSMC: the sliding surface and the equivalent control.

    Parameters
    ----------
    model : RobotModel
        The controller's nominal model (not necessarily the plant).
    reference : Reference or callable ``t -> (q_d, v_d, a_d)``
    kp, ki : per-joint surface gains K_p [1/s], K_i [1/s²], >= 0
    kd : per-joint scaling K_d of the equivalent control, > 0 (default 1)
    dt : float s
        Control period; must equal the simulator's.
    sdot_filter : float s
        Time constant of the low-pass filter on the backward-difference ṡ (0: none).
    """

    name = "sliding"

    def __init__(
        self,
        model: RobotModel,
        reference,
        *,
        kp=_SURFACE_DEFAULTS["kp"],
        ki=_SURFACE_DEFAULTS["ki"],
        kd=_SURFACE_DEFAULTS["kd"],
        dt: float = 1e-3,
        sdot_filter: float = 0.0,
    ):
        n = model.n
        # Its own copy: the nominal model is fixed with the controller (a plant's masses scaled
        # later, on the caller's model, must not reach it).
        self.model = model.copy() if isinstance(model, RobotModel) else model
        self.reference = as_reference(reference, n)
        self.dt = positive_float(dt, "dt", "s")
        self.kp = _gain(kp, n, "kp")
        self.ki = _gain(ki, n, "ki")
        self.kd = _gain(kd, n, "kd", positive=True)
        self.sdot_filter = _gain(sdot_filter, n, "sdot_filter")
        self._alpha = readonly(self.dt / (self.sdot_filter + self.dt))
        # The fused kernel's inputs, built at the first step (when every subclass has set its
        # gains); False: this controller takes the numpy path.
        self._plan: _Plan | Literal[False] | None = None
        with np.errstate(over="ignore"):
            self._kp_over_kd = readonly(self.kp / self.kd)
            self._ki_over_kd = readonly(self.ki / self.kd)
        if not (np.all(np.isfinite(self._kp_over_kd)) and np.all(np.isfinite(self._ki_over_kd))):
            raise InputError(
                f"kp / kd and ki / kd overflow: kd = {self.kd.tolist()} is too small for "
                f"kp = {self.kp.tolist()}, ki = {self.ki.tolist()}"
            )

    @property
    def batch_size(self) -> int | None:
        """B if any gain is ``(B, n)`` (one parameter set per arm), else None."""
        sizes = {g.shape[0] for g in self._gain_arrays() if g.ndim == 2}
        if len(sizes) > 1:
            raise InputError(f"batched gains disagree on the batch size: {sorted(sizes)}")
        return sizes.pop() if sizes else None

    def _gain_arrays(self) -> list[np.ndarray]:
        return [self.kp, self.ki, self.kd, self.sdot_filter]

    def initial_state(self, t0: float, q0: np.ndarray, v0: np.ndarray) -> State:
        """``{"int_e": 0, "s_prev": s(t0), "sdot": 0}``, each ``(B, n)``, for ``q0, v0: (B, n)``."""
        _check_batch(self.batch_size, q0.shape[0])
        qd, vd, _ = self.reference(t0)
        e, ed = qd - q0, vd - v0
        s0 = ed + self.kp * e
        return {
            "int_e": np.zeros_like(q0),
            "s_prev": np.broadcast_to(s0, q0.shape).copy(),
            "sdot": np.zeros_like(q0),
        }

    def equivalent_control(
        self, q: np.ndarray, v: np.ndarray, ad: np.ndarray, e: np.ndarray, ed: np.ndarray
    ) -> np.ndarray:
        """τ_eq [N m] for ``(B, n)`` states (nominal model).

        M̂ a + Ĉ q̇ + ĝ is evaluated as one RNEA pass with a = q̈_d + (K_p ė + K_i e)/K_d: the same
        quantity as CRBA's M̂ times a plus ``nonLinearEffects`` (the tests hold them equal), in one
        Pinocchio call instead of two and a matrix product.
        """
        acc = ad + self._kp_over_kd * ed + self._ki_over_kd * e
        return self.model._rnea(q, v, acc)

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, state: State
    ) -> tuple[np.ndarray, State, dict[str, np.ndarray]]:
        """One control tick: ``(tau (B, n) N m, next_state, signals)`` (see ``TorqueSource``);
        signals ``q_d, v_d, e, edot, s, tau_eq`` and the switching law's own (``u_f``, ``K_f``).

        SMC, FSMC and AFSMC with compiled fuzzy systems take one fused kernel call
        (:func:`armfuzzy.control.kernels.sliding_step`), bit-identical to :meth:`numpy_step`; any
        other case (a subclass's own switching law, a sampled or numpy fuzzy system, unusual
        input shapes, NaN inputs) takes :meth:`numpy_step`.
        """
        # Built once; the attribute read first keeps the per-tick cost at one lookup.
        plan = getattr(self, "_plan", None) or self._fused_plan()
        if plan is not False:
            out = _fused_step(self, plan, t, q, v, state)
            if out is not None:
                return out
        return self.numpy_step(t, q, v, state)

    def _fused_plan(self) -> _Plan | Literal[False]:
        """The fused kernel's inputs, built at the first use (False: the numpy path)."""
        plan = getattr(self, "_plan", None)  # a subclass may skip our __init__
        if plan is None:
            # A cache of immutable parameters (the controller is frozen): set past the freeze.
            plan = _make_plan(self)
            object.__setattr__(self, "_plan", plan)
        return plan

    def tick_law(self) -> TickLaw | None:
        """This controller's law for the compiled tick of :func:`armfuzzy.sim.simulate` (SMC, FSMC
        and AFSMC whose step is the fused kernel's), or None: the simulator then calls
        :meth:`step` every tick."""
        if not _steps_as(self, SlidingModeController):
            return None
        plan = self._fused_plan()
        if plan is False:
            return None
        rows = {**_SLIDING_ROWS}
        if plan.law != _fk.SMC:
            rows["u_f"] = ws.U_F
            if plan.law == _fk.AFSMC:
                rows["K_f"] = ws.K_F
        return TickLaw(
            plan.law,
            plan.gains.copy(),  # copies: the plan is this frozen controller's own
            plan.params.copy(),
            rows,
            self.model,
            self.reference,
            dict(_SLIDING_STATE),
            ws.TORQUE_EQ_SW,
            _SLIDING_ADVANCE,
        )

    def numpy_step(
        self, t: float, q: np.ndarray, v: np.ndarray, state: State
    ) -> tuple[np.ndarray, State, dict[str, np.ndarray]]:
        """:meth:`step` written with numpy operations and :meth:`switching`: the reference the
        fused kernel is tested against, and the path of every controller it does not cover.

        Parameters
        ----------
        t : float s
        q, v : (B, n) rad, rad/s
        state : dict
            As returned by :meth:`initial_state` or the previous step.
        """
        qd, vd, ad = self.reference(t)
        e = qd - q
        ed = vd - v
        int_e = state["int_e"]
        s = ed + self.kp * e + self.ki * int_e
        sdot_raw = (s - state["s_prev"]) / self.dt
        sdot = state["sdot"] + self._alpha * (sdot_raw - state["sdot"])
        tau_eq = self.equivalent_control(q, v, ad, e, ed)
        tau_sw, extra = self.switching(s, sdot, e, ed, state)
        next_state = {"int_e": int_e + e * self.dt, "s_prev": s, "sdot": sdot}
        signals = {"q_d": qd, "v_d": vd, "e": e, "edot": ed, "s": s, "tau_eq": tau_eq, **extra}
        return tau_eq + tau_sw, next_state, signals

    def switching(
        self, s: np.ndarray, sdot: np.ndarray, e: np.ndarray, ed: np.ndarray, state: State
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The switching torque [N m] from s, ṡ, e, ė (all ``(B, n)``) and the tick's state, and
        signals to record."""
        raise NotImplementedError


class SMC(SlidingModeController):
    """Sliding mode control, τ = τ_eq + K sign(s) (thesis 4.12).

    ``k``: switching gain [N m] per joint. ``boundary_layer`` φ [rad/s] per joint: > 0 replaces
    sign(s) by the saturation sat(s/φ) (the classical chattering remedy); 0 keeps the
    discontinuous sign.
    """

    name = "smc"

    def __init__(self, model, reference, *, k=_SWITCHING_GAIN, boundary_layer: float = 0.0, **kw):
        super().__init__(model, reference, **kw)
        self.k = _gain(k, model.n, "k")
        self.boundary_layer = _gain(boundary_layer, model.n, "boundary_layer")
        layered = self.boundary_layer > 0
        self._layer = "none" if not layered.any() else ("all" if layered.all() else "some")
        self._phi = readonly(np.where(layered, self.boundary_layer, 1.0))

    def _gain_arrays(self):
        return [*super()._gain_arrays(), self.k, self.boundary_layer]

    def switching(
        self, s: np.ndarray, sdot: np.ndarray, e: np.ndarray, ed: np.ndarray, state: State
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """K sign(s), or K sat(s/φ) on the joints with a boundary layer."""
        if self._layer == "none":
            return self.k * np.sign(s), {}
        sat = np.clip(s / self._phi, -1.0, 1.0)
        if self._layer == "all":
            return self.k * sat, {}
        return self.k * np.where(self.boundary_layer > 0, sat, np.sign(s)), {}


class FSMC(SlidingModeController):
    """Fuzzy sliding mode control, τ = τ_eq + K_f u_f(s, ṡ) (thesis 4.37-4.40).

    ``kf``: output gain [N m] per joint. ``scale_s`` [s/rad], ``scale_sdot`` [s²/rad], scalars
    or per joint, map s and ṡ into the fuzzy universe [−1, 1] (then clipped). ``fuzzy``: replace
    the Table 4.1 system; it keeps its own input scales unless ``scale_s``/``scale_sdot`` are
    given.
    """

    name = "fsmc"

    def __init__(
        self,
        model,
        reference,
        *,
        kf=_SWITCHING_GAIN,
        scale_s: float | None = None,
        scale_sdot: float | None = None,
        fuzzy: MamdaniSystem | None = None,
        **kw,
    ):
        super().__init__(model, reference, **kw)
        self.kf = _gain(kf, model.n, "kf")
        if fuzzy is not None and not isinstance(fuzzy, MamdaniSystem):
            raise InputError(f"fuzzy must be a MamdaniSystem, got {type(fuzzy).__name__}")
        # A user's own system keeps its own input scales unless scales are given explicitly.
        system = fuzzy if fuzzy is not None else _fsmc_default()
        n = model.n
        sx: float | np.ndarray
        sy: float | np.ndarray
        sx, sy = system.input_scales
        sx = sx if scale_s is None else _gain(scale_s, n, "scale_s", positive=True)
        sy = sy if scale_sdot is None else _gain(scale_sdot, n, "scale_sdot", positive=True)
        if np.ndim(sx) == 2 or np.ndim(sy) == 2:
            raise InputError("scale_s and scale_sdot are per joint (n,), not per batch member")
        self.scale_s = readonly(np.broadcast_to(np.asarray(sx, dtype=float), (n,)).copy())
        self.scale_sdot = readonly(np.broadcast_to(np.asarray(sy, dtype=float), (n,)).copy())
        # One scale for every joint stays inside the fuzzy system (the thesis path, one kernel
        # call); per-joint scales are applied here and the system sees scaled inputs.
        self._uniform_scales = bool(np.ptp(self.scale_s) == 0 and np.ptp(self.scale_sdot) == 0)
        scales = (float(self.scale_s[0]), float(self.scale_sdot[0]))
        self.fuzzy = _with_scales(system, *(scales if self._uniform_scales else (1.0, 1.0)))

    def _gain_arrays(self):
        return [*super()._gain_arrays(), self.kf]

    def _u(self, s: np.ndarray, sdot: np.ndarray) -> np.ndarray:
        if self._uniform_scales:
            return self.fuzzy(s, sdot)
        return self.fuzzy(s * self.scale_s, sdot * self.scale_sdot)

    def switching(
        self, s: np.ndarray, sdot: np.ndarray, e: np.ndarray, ed: np.ndarray, state: State
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """K_f u_f(s, ṡ); records ``u_f``."""
        u = self._u(s, sdot)
        return self.kf * u, {"u_f": u}


class AFSMC(FSMC):
    """Adaptive fuzzy sliding mode control, τ = τ_eq + K_f(e, ė) u_f(s, ṡ) (thesis 4.41, §4.4).

    The gain K_f [N m] is set every tick by the supervisory system ``supervisor`` (default: the
    amer2011 rule base on e, ė ∈ [−0.01, 0.01], K_f ∈ [4000, 7500]; see
    :mod:`armfuzzy.control.rules`).
    ``kf_min``, ``kf_max`` [N m] (scalars or per joint) set the output range of a preset
    supervisor: the centroid is affine in the output universe, so a per-joint range is the
    unit-range system mapped per joint, exactly. ``universe_e`` [rad] and ``universe_edot``
    [rad/s] (scalars, default 0.01 each, the thesis's) set a preset supervisor's input universes:
    e ∈ [−universe_e, universe_e] spans its seven sets (beyond, the outer set holds). K_f is a
    function of the measured state, not an adapted state, and is recorded as ``K_f``.
    """

    name = "afsmc"

    def __init__(
        self,
        model,
        reference,
        *,
        supervisor: MamdaniSystem | str = "amer2011",
        kf_min=_KF_MIN,
        kf_max=_KF_MAX,
        universe_e: float = SUPERVISOR_INPUT_RANGE[1],
        universe_edot: float = SUPERVISOR_INPUT_RANGE[1],
        scale_s: float | None = None,
        scale_sdot: float | None = None,
        fuzzy: MamdaniSystem | None = None,
        **kw,
    ):
        super().__init__(
            model, reference, kf=1.0, scale_s=scale_s, scale_sdot=scale_sdot, fuzzy=fuzzy, **kw
        )
        n = model.n
        self.kf_min = _gain(kf_min, n, "kf_min")
        self.kf_max = _gain(kf_max, n, "kf_max", positive=True)
        if np.any(self.kf_min >= self.kf_max):
            raise InputError(
                f"need kf_min < kf_max, got {self.kf_min.tolist()} and {self.kf_max.tolist()}"
            )
        self.universe_e = positive_float(universe_e, "universe_e", "rad")
        self.universe_edot = positive_float(universe_edot, "universe_edot", "rad/s")
        # The preset's inputs are scale x e on its own +-0.01 universe (1.0 by default, exactly).
        scales = (
            SUPERVISOR_INPUT_RANGE[1] / self.universe_e,
            SUPERVISOR_INPUT_RANGE[1] / self.universe_edot,
        )
        self._kf_span: np.ndarray | None = None
        if isinstance(supervisor, MamdaniSystem):
            if scales != (1.0, 1.0):
                raise InputError(
                    "universe_e and universe_edot set a preset supervisor's inputs; a "
                    "MamdaniSystem supervisor keeps its own (give it input scales instead)"
                )
            self.supervisor = supervisor
        elif isinstance(supervisor, str):
            lo, hi = np.unique(self.kf_min), np.unique(self.kf_max)
            if lo.size == 1 and hi.size == 1:
                self.supervisor = _preset_supervisor(
                    supervisor, float(lo[0]), float(hi[0]), *scales
                )
            else:
                self.supervisor = _preset_supervisor(supervisor, 0.0, 1.0, *scales)
                self._kf_span = readonly(self.kf_max - self.kf_min)
        else:
            raise InputError(
                "supervisor must be a preset name ('amer2011', 'symmetric') or a MamdaniSystem, "
                f"got {type(supervisor).__name__} {supervisor!r}"
            )

    def _gain_arrays(self):
        return [*super()._gain_arrays(), self.kf_min, self.kf_max]

    def switching(
        self, s: np.ndarray, sdot: np.ndarray, e: np.ndarray, ed: np.ndarray, state: State
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """K_f(e, ė) u_f(s, ṡ); records ``u_f`` and ``K_f``."""
        u = self._u(s, sdot)
        kf = self.supervisor(e, ed)
        if self._kf_span is not None:
            kf = self.kf_min + self._kf_span * kf
        return kf * u, {"u_f": u, "K_f": kf}


class AdaptiveSMC(SlidingModeController):
    """Lyapunov-adaptive sliding mode control (a fourth sliding controller, not in the thesis).

    τ = τ_eq + K̂ sat(s/φ), with the switching gain K̂ [N m] per joint adapted online by

        dK̂/dt = γ (|s| − δ)₊ − λ (K̂ − K_min),    K_min <= K̂ <= K_max,

    the classical update law from V = ½ sᵀ M s + Σ_i (K̂_i − K_i*)² / (2 γ_i): outside the dead
    zone δ [rad/s] the gain grows with |s| until it dominates the uncertainty K*; the leakage
    λ [1/s] (σ-modification) lets it relax afterwards instead of drifting upwards for ever.
    K̂ is a controller state (``state.k_hat``, integrated by forward Euler at the control
    period) and is recorded. The update law's Lyapunov argument neglects ½ sᵀ Ṁ s, which this
    equivalent control does not cancel; the tests check V decreases outside the layer.

    Parameters
    ----------
    model, reference, kp, ki, kd, dt, sdot_filter : as :class:`SlidingModeController`
    k0 : initial gain K̂(0) [N m]
    gamma : adaptation rate γ [N m s / rad per s], > 0
    boundary_layer : φ [rad/s] per joint, > 0 (width of the saturation)
    dead_zone : δ [rad/s] per joint, >= 0 (no adaptation while |s| <= δ)
    leak : λ [1/s] per joint, >= 0
    k_min, k_max : bounds of K̂ [N m]
    """

    name = "asmc"

    def __init__(
        self,
        model,
        reference,
        *,
        k0=_ASMC["k0"],
        gamma=_ASMC["gamma"],
        boundary_layer: float = _ASMC["boundary_layer"],
        dead_zone: float = _ASMC["dead_zone"],
        leak: float = _ASMC["leak"],
        k_min=_ASMC["k_min"],
        k_max=_ASMC["k_max"],
        **kw,
    ):
        super().__init__(model, reference, **kw)
        n = model.n
        self.k0 = _gain(k0, n, "k0")
        self.gamma = _gain(gamma, n, "gamma", positive=True)
        self.k_min = _gain(k_min, n, "k_min")
        self.k_max = _gain(k_max, n, "k_max", positive=True)
        if np.any(self.k_min > self.k_max) or np.any(self.k0 > self.k_max):
            raise InputError("need k_min <= k0 <= k_max and k_min <= k_max")
        self.boundary_layer = _gain(boundary_layer, n, "boundary_layer", positive=True)
        self.dead_zone = _gain(dead_zone, n, "dead_zone")
        self.leak = _gain(leak, n, "leak")

    def _gain_arrays(self):
        return [
            *super()._gain_arrays(),
            self.k0,
            self.gamma,
            self.k_min,
            self.k_max,
            self.boundary_layer,
            self.dead_zone,
            self.leak,
        ]

    def initial_state(self, t0: float, q0: np.ndarray, v0: np.ndarray) -> State:
        """The surface states plus ``k_hat`` = K̂(0), each ``(B, n)``."""
        state = super().initial_state(t0, q0, v0)
        state["k_hat"] = np.broadcast_to(np.maximum(self.k0, self.k_min), q0.shape).copy()
        return state

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, state: State
    ) -> tuple[np.ndarray, State, dict[str, np.ndarray]]:
        """The sliding step with τ_sw = K̂ sat(s/φ), then one Euler step of the update law."""
        k_hat = state["k_hat"]
        tau, next_state, signals = super().step(t, q, v, state)
        s = signals["s"]
        rate = self.gamma * np.maximum(np.abs(s) - self.dead_zone, 0.0) - self.leak * (
            k_hat - self.k_min
        )
        next_state["k_hat"] = np.clip(k_hat + self.dt * rate, self.k_min, self.k_max)
        return tau, next_state, signals

    def switching(
        self, s: np.ndarray, sdot: np.ndarray, e: np.ndarray, ed: np.ndarray, state: State
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """K̂ sat(s/φ); records ``K_hat``."""
        k_hat = state["k_hat"]
        return k_hat * np.clip(s / self.boundary_layer, -1.0, 1.0), {"K_hat": k_hat}

    def tick_law(self) -> TickLaw | None:
        """This controller's law for the compiled tick (the surface and equivalent control of
        :func:`armfuzzy.control.kernels.sliding_step`, the switching torque and update law of
        ``_tick_kernel._adapt``), or None for a subclass that changes its law."""
        cls: Any = type(self)
        if not (
            _fk.HAVE_NUMBA
            and _steps_as(self, AdaptiveSMC)
            and cls.switching is AdaptiveSMC.switching
            and cls.numpy_step is SlidingModeController.numpy_step
            and cls.equivalent_control is SlidingModeController.equivalent_control
        ):
            return None
        block = {
            **_surface_rows(self),
            ws.A_PHI: self.boundary_layer,
            ws.A_DEAD: self.dead_zone,
            ws.A_GAMMA: self.gamma,
            ws.A_LEAK: self.leak,
            ws.A_KMIN: self.k_min,
            ws.A_KMAX: self.k_max,
        }
        gains = _gain_block(block, ws.N_ASMC_ROWS, self.batch_size, self.model.n)
        params = _fk.pack_params(_fk.ASMC, False, self.dt, _NO_SYSTEM, _NO_SYSTEM)
        recorded = {**_SLIDING_ROWS, "K_hat": ws.S_KHAT, "state.k_hat": ws.S_KHAT}
        state = {**_SLIDING_STATE, "k_hat": ws.S_KHAT}
        advance = (*_SLIDING_ADVANCE, (ws.S_KHAT, ws.KHAT_NEXT))
        return TickLaw(
            _fk.ASMC,
            gains,
            params,
            recorded,
            self.model,
            self.reference,
            state,
            ws.TORQUE_EQ_SW,
            advance,
        )


# ------------------------------------------------------------------ the fused sliding step
def _steps_as(ctrl: object, base: Any) -> bool:
    """Whether ``ctrl`` steps as ``base`` writes it: its class keeps ``base``'s ``step`` and
    ``initial_state``, and the instance replaces neither nor its law (``switching``, ``_law``)."""
    cls: Any = type(ctrl)
    return (
        cls.step is base.step
        and cls.initial_state is base.initial_state
        and not {"step", "initial_state", "switching", "_law"} & set(vars(ctrl))
    )


#: Workspace rows of the compiled tick (armfuzzy.sim._tick_kernel) for the sliding laws' records.
_SLIDING_ROWS = {
    "q_d": ws.QD,
    "v_d": ws.VD,
    "e": ws.E,
    "edot": ws.EDOT,
    "s": ws.S,
    "tau_eq": ws.TAU_EQ,
    "state.int_e": ws.S_INT,
    "state.s_prev": ws.S_PREV,
    "state.sdot": ws.S_SDOT,
}


#: The sliding laws' state entries and their workspace rows.
_SLIDING_STATE = {"int_e": ws.S_INT, "s_prev": ws.S_PREV, "sdot": ws.S_SDOT}
#: ... and how each advances after a tick: (state row, next-state row).
_SLIDING_ADVANCE = ((ws.S_INT, ws.INT_NEXT), (ws.S_PREV, ws.S), (ws.S_SDOT, ws.SDOT))


@dataclass(frozen=True, eq=False)
class _Plan:
    """What :func:`armfuzzy.control.kernels.sliding_step` needs besides the tick's inputs."""

    law: int
    gains: np.ndarray  # (N_GAIN_ROWS, R, n)
    params: np.ndarray  # pack_params(...)


_NO_SYSTEM = _fk.pack_system([-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0], [0, 0, 0, 0], 1.0, 1.0)


def _packed(system: MamdaniSystem) -> np.ndarray:
    c1, c2 = system._c
    return _fk.pack_system(c1, c2, system._co_full, system._flat_table, *system.input_scales)


def _make_plan(ctrl: SlidingModeController) -> _Plan | Literal[False]:
    """The fused kernel's inputs for ``ctrl``, or False when its step is not SMC's, FSMC's or
    AFSMC's law as written here (a subclass's own law, a non-compiled fuzzy system)."""
    cls: Any = type(ctrl)
    if not _fk.HAVE_NUMBA or cls.equivalent_control is not SlidingModeController.equivalent_control:
        return False
    if isinstance(ctrl, SMC) and cls.switching is SMC.switching:
        law = _fk.SMC
    elif isinstance(ctrl, AFSMC) and cls.switching is AFSMC.switching and cls._u is FSMC._u:
        law = _fk.AFSMC
        if not (ctrl.fuzzy._compiled and ctrl.supervisor._compiled):
            return False
    elif isinstance(ctrl, FSMC) and cls.switching is FSMC.switching and cls._u is FSMC._u:
        law = _fk.FSMC
        if not ctrl.fuzzy._compiled:
            return False
    else:
        return False
    n = ctrl.model.n
    ones = np.ones(n)
    block = _surface_rows(ctrl)
    fuzzy = supervisor = _NO_SYSTEM
    span = False
    if law == _fk.SMC:
        assert isinstance(ctrl, SMC)
        block[_fk.G_K] = ctrl.k
        block[_fk.G_PHI] = ctrl._phi
        block[_fk.G_LAYER] = (ctrl.boundary_layer > 0).astype(float)
    else:
        assert isinstance(ctrl, FSMC)
        fuzzy = _packed(ctrl.fuzzy)
        # Uniform scales live inside the fuzzy system; x * 1.0 == x exactly, so one kernel
        # serves both cases with the numpy path's rounding.
        block[_fk.G_SCALE_S] = ones if ctrl._uniform_scales else ctrl.scale_s
        block[_fk.G_SCALE_SD] = ones if ctrl._uniform_scales else ctrl.scale_sdot
        block[_fk.G_K] = ctrl.kf
        if law == _fk.AFSMC:
            assert isinstance(ctrl, AFSMC)
            supervisor = _packed(ctrl.supervisor)
            if ctrl._kf_span is not None:
                span = True
                block[_fk.G_KF_MIN] = ctrl.kf_min
                block[_fk.G_KF_SPAN] = ctrl._kf_span
    gains = _gain_block(block, _fk.N_GAIN_ROWS, ctrl.batch_size, n)
    return _Plan(law, gains, _fk.pack_params(law, span, ctrl.dt, fuzzy, supervisor))


def _surface_rows(ctrl: SlidingModeController) -> dict[int, np.ndarray]:
    """The gain rows of the sliding surface and the equivalent control, every sliding law's."""
    return {
        _fk.G_KP: ctrl.kp,
        _fk.G_KI: ctrl.ki,
        _fk.G_KP_KD: ctrl._kp_over_kd,
        _fk.G_KI_KD: ctrl._ki_over_kd,
        _fk.G_ALPHA: ctrl._alpha,
    }


def _gain_block(block: dict[int, Any], n_rows: int, batch: int | None, n: int) -> np.ndarray:
    """A kernel's gain block ``(n_rows, R, n)`` (R = ``batch`` or 1) with ``block``'s rows, each
    broadcast from a scalar, ``(n,)`` or ``(R, n)``; the other rows zero."""
    rows = batch or 1
    gains = np.zeros((n_rows, rows, n))
    for row, value in block.items():
        gains[row] = np.broadcast_to(value, (rows, n))
    return gains


def _fused_step(ctrl: SlidingModeController, plan: _Plan, t: float, q, v, state: State):
    """:meth:`SlidingModeController.step` through the fused kernel; None when the inputs are
    not the plain ``(B, n)`` arrays it is compiled for or a fuzzy input is NaN (the numpy path
    then gives the result or names the problem)."""
    qd, vd, ad = ctrl.reference(t)
    try:
        B, n = q.shape  # a q that is not (B, n) raises here: the numpy path names it
        out = np.empty((9, B, n))  # cheaper than building (9, *q.shape)
        # The kernel checks every shape (it does not check bounds when it indexes).
        n_nan = _fk.sliding_step(
            q, v, qd, vd, ad, state["int_e"], state["s_prev"], state["sdot"], plan.gains,
            plan.params, out,
        )  # fmt: skip
    except (TypeError, ValueError, AttributeError, KeyError, IndexError):
        return None  # inputs the kernel is not written for: the numpy path names them
    except Exception as exc:
        if type(exc).__module__.startswith("numba"):  # its typing refused them: as above
            return None
        raise
    if n_nan:
        return None
    # Indexing, not unpacking: iterating the ndarray costs ~0.25 µs more for nine rows.
    e, ed, s, sdot, acc = out[0], out[1], out[2], out[3], out[4]
    u, kf, int_e_next, tau_sw = out[5], out[6], out[7], out[8]
    tau_eq = ctrl.model._rnea(q, v, acc)
    signals = {"q_d": qd, "v_d": vd, "e": e, "edot": ed, "s": s, "tau_eq": tau_eq}
    law = plan.law
    if law != _fk.SMC:
        signals["u_f"] = u
        if law == _fk.AFSMC:
            signals["K_f"] = kf
    return tau_eq + tau_sw, {"int_e": int_e_next, "s_prev": s, "sdot": sdot}, signals


class PID(FrozenController):
    """Independent-joint PID, τ = K_p e + K_i ∫e + K_d ė (no model). Gains in N m/rad, N m/(rad s),
    N m s/rad."""

    name = "pid"

    def __init__(self, model: RobotModel, reference, *, kp, ki, kd, dt: float = 1e-3):
        n = model.n
        # Its own copy: the nominal model is fixed with the controller (a plant's masses scaled
        # later, on the caller's model, must not reach it).
        self.model = model.copy() if isinstance(model, RobotModel) else model
        self.reference = as_reference(reference, n)
        self.dt = positive_float(dt, "dt", "s")
        self.kp, self.ki, self.kd = (
            _gain(g, n, name) for g, name in ((kp, "kp"), (ki, "ki"), (kd, "kd"))
        )

    @property
    def batch_size(self) -> int | None:
        """B if any gain is ``(B, n)`` (one parameter set per arm), else None."""
        sizes = {g.shape[0] for g in (self.kp, self.ki, self.kd) if g.ndim == 2}
        if len(sizes) > 1:
            raise InputError(f"batched gains disagree on the batch size: {sorted(sizes)}")
        return sizes.pop() if sizes else None

    def initial_state(self, t0: float, q0: np.ndarray, v0: np.ndarray) -> State:
        """``{"int_e": 0}`` as ``(B, n)``."""
        _check_batch(self.batch_size, q0.shape[0])
        return {"int_e": np.zeros_like(q0)}

    def step(
        self, t: float, q: np.ndarray, v: np.ndarray, state: State
    ) -> tuple[np.ndarray, State, dict[str, np.ndarray]]:
        """One tick of the control law; signals ``q_d, v_d, e, edot``."""
        qd, vd, ad = self.reference(t)
        e, ed = qd - q, vd - v
        int_e = state["int_e"]
        tau = self._law(q, v, ad, e, ed, int_e)
        return tau, {"int_e": int_e + e * self.dt}, {"q_d": qd, "v_d": vd, "e": e, "edot": ed}

    def _law(self, q, v, ad, e, ed, int_e) -> np.ndarray:
        return self.kp * e + self.ki * int_e + self.kd * ed

    def tick_law(self) -> TickLaw | None:
        """This controller's law for the compiled tick of :func:`armfuzzy.sim.simulate` (PID and
        computed torque as written here), or None (a subclass with its own law or step)."""
        cls: Any = type(self)
        if not _steps_as(self, PID):
            return None
        if cls._law is PID._law:
            law, rnea_model = ws.PID, None
        elif cls._law is ComputedTorque._law:
            law, rnea_model = ws.CTC, self.model
        else:
            return None
        block = {ws.C_KP: self.kp, ws.C_KI: self.ki, ws.C_KD: self.kd}
        gains = _gain_block(block, 3, self.batch_size, self.model.n)
        params = _fk.pack_params(law, False, self.dt, _NO_SYSTEM, _NO_SYSTEM)
        signals = {"q_d": ws.QD, "v_d": ws.VD, "e": ws.E, "edot": ws.EDOT}
        return TickLaw(
            law,
            gains,
            params,
            {**signals, "state.int_e": ws.S_INT},
            rnea_model,
            self.reference,
            {"int_e": ws.S_INT},
            ws.TORQUE_SW if rnea_model is None else ws.TORQUE_EQ,
            ((ws.S_INT, ws.INT_NEXT),),
        )


class ComputedTorque(PID):
    """Computed-torque control, τ = M̂ (q̈_d + K_d ė + K_p e + K_i ∫e) + Ĉ q̇ + ĝ (nominal model).
    Gains in 1/s², 1/s³, 1/s; K_i = 0 gives computed-torque PD."""

    name = "ctc"

    def _law(self, q, v, ad, e, ed, int_e) -> np.ndarray:
        acc = ad + self.kd * ed + self.kp * e + self.ki * int_e
        return self.model._rnea(q, v, acc)  # = M̂ acc + Ĉ q̇ + ĝ in one pass


@dataclass(frozen=True)
class GainSpec:
    """One parameter of a controller.

    Attributes
    ----------
    name : str
    unit : str
    description : str
    per_joint : bool
        A number, or one per joint ``(n,)`` / per arm of a batch ``(B, n)``; False: a single
        value for every joint.
    choices : tuple of str, optional
        For a parameter given by name (the AFSMC supervisor preset).
    """

    name: str
    unit: str
    description: str
    per_joint: bool = True
    choices: tuple[str, ...] = ()


_SURFACE = (
    GainSpec("kp", "1/s", "sliding-surface gain K_p"),
    GainSpec("ki", "1/s^2", "sliding-surface integral gain K_i"),
    GainSpec("kd", "1", "equivalent-control scaling K_d (> 0)"),
    GainSpec("sdot_filter", "s", "time constant of the low-pass filter on the estimated sdot"),
)
_FUZZY_SCALES = (
    GainSpec("scale_s", "s/rad", "input scale of s into the fuzzy universe"),
    GainSpec("scale_sdot", "s^2/rad", "input scale of sdot into the fuzzy universe"),
)


@dataclass(frozen=True)
class ControllerSpec:
    """Everything the package knows about one controller: one entry of :data:`REGISTRY`.

    Attributes
    ----------
    name : str
        Registry key (``"afsmc"``), used by the CLI, gains files and results.
    label : str
        Display name (``"AFSMC"``).
    cls : type
        The controller class, built as ``cls(model, reference, dt=dt, **gains)``.
    law : str
        The control law, as documented.
    colour : str
        Plot and animation colour (``"#rrggbb"``).
    gains : tuple of GainSpec
        Every parameter a gains file may set.
    thesis_defaults : dict
        The ``thesis`` preset (the thesis arm).
    robot_defaults : callable, optional
        ``(robot, reference, dt) -> dict``: the ``robot`` preset; default: the thesis values
        broadcast to every joint.
    tuned : tuple of str
        The per-joint gains PSO tunes (3 variables per joint by default).
    """

    name: str
    label: str
    cls: type
    law: str
    colour: str
    gains: tuple[GainSpec, ...]
    thesis_defaults: Mapping[str, object]
    robot_defaults: Callable[[RobotModel, Any, float], Mapping[str, object]] | None = None
    tuned: tuple[str, ...] = ("kp", "ki", "kd")
    _names: tuple[str, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_names", tuple(g.name for g in self.gains))

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Names of every parameter a gains file may set."""
        return self._names

    def defaults(
        self, robot: RobotModel, reference=None, dt: float = 1e-3, preset: str | None = None
    ) -> dict[str, object]:
        """Default gains for ``robot``: the ``thesis`` preset on the thesis arm (or when asked),
        else the ``robot`` preset sized from its model and limits
        (:mod:`armfuzzy.control.sizing`)."""
        preset = default_preset(robot) if preset is None else choice(preset, PRESETS, "preset")
        if preset == "thesis":
            values = dict(self.thesis_defaults)
            if robot.n != 3:
                for key, val in values.items():
                    if isinstance(val, list | tuple | np.ndarray):
                        raise InputError(
                            f"the thesis preset's {self.name} gain {key} is for the 3-joint "
                            f"thesis arm; this robot has {robot.n} joints (use preset='robot')"
                        )
            return values
        if self.robot_defaults is not None:
            return dict(self.robot_defaults(robot, reference, dt))
        return dict(self.thesis_defaults)


def default_preset(robot: RobotModel) -> str:
    """``"thesis"`` for the thesis arm, ``"robot"`` for any other."""
    return "thesis" if robot.is_thesis_arm else "robot"


def _sized(name: str):
    def defaults(robot: RobotModel, reference, dt: float) -> Mapping[str, object]:
        from .sizing import robot_defaults

        return robot_defaults(robot, reference, dt)[name]

    return defaults


#: Every controller, by name. :func:`register` adds one.
REGISTRY: dict[str, ControllerSpec] = {}


def register(spec: ControllerSpec, *, replace: bool = False) -> ControllerSpec:
    """Add ``spec`` to :data:`REGISTRY` (so :func:`make_controller`, gains files, tuning, the
    CLI and plots know it). An existing name raises unless ``replace``."""
    if not isinstance(spec, ControllerSpec):
        raise InputError(f"register() needs a ControllerSpec, got {type(spec).__name__}")
    if spec.name in REGISTRY and not replace:
        raise InputError(f"controller {spec.name!r} is already registered")
    REGISTRY[spec.name] = spec
    return spec


def __getattr__(name: str):
    # Derived from the registry on every access, so a registered controller is listed at once.
    if name == "CONTROLLERS":  # tuple of str: every controller's name
        return tuple(REGISTRY)
    if name == "GAIN_NAMES":  # dict: controller name -> the gain names its gains files may set
        return {key: spec.gain_names for key, spec in REGISTRY.items()}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


for _spec in (
    ControllerSpec(
        "smc",
        "SMC",
        SMC,
        "tau = tau_eq + K sign(s)  (K sat(s/phi) with a boundary layer)",
        "#d62728",
        (
            *_SURFACE,
            GainSpec("k", "N m", "switching gain K"),
            GainSpec("boundary_layer", "rad/s", "boundary layer phi (0: sign)"),
        ),
        DEFAULT_GAINS["smc"],
        _sized("smc"),
    ),
    ControllerSpec(
        "fsmc",
        "FSMC",
        FSMC,
        "tau = tau_eq + K_f u_f(s, sdot)  (Mamdani, thesis Table 4.1)",
        "#1f77b4",
        (*_SURFACE, GainSpec("kf", "N m", "fuzzy output gain K_f"), *_FUZZY_SCALES),
        DEFAULT_GAINS["fsmc"],
        _sized("fsmc"),
    ),
    ControllerSpec(
        "afsmc",
        "AFSMC",
        AFSMC,
        "tau = tau_eq + K_f(e, edot) u_f(s, sdot)  (supervisory Mamdani gain, thesis 4.41)",
        "#2ca02c",
        (
            *_SURFACE,
            *_FUZZY_SCALES,
            GainSpec("supervisor", "", "supervisor rule preset", False, tuple(AFSMC_RULE_PRESETS)),
            GainSpec("kf_min", "N m", "lower end of the supervisor's K_f range"),
            GainSpec("kf_max", "N m", "upper end of the supervisor's K_f range"),
            GainSpec("universe_e", "rad", "the supervisor's error universe [-u, u]", False),
            GainSpec("universe_edot", "rad/s", "the supervisor's error-rate universe", False),
        ),
        DEFAULT_GAINS["afsmc"],
        _sized("afsmc"),
    ),
    ControllerSpec(
        "asmc",
        "ASMC",
        AdaptiveSMC,
        "tau = tau_eq + K_hat sat(s/phi), dK_hat/dt = gamma (|s| - delta)+ - leak (K_hat - K_min)",
        "#ff7f0e",
        (
            *_SURFACE,
            GainSpec("k0", "N m", "initial adapted gain"),
            GainSpec("gamma", "N m s/rad per s", "adaptation rate"),
            GainSpec("boundary_layer", "rad/s", "saturation width phi"),
            GainSpec("dead_zone", "rad/s", "no adaptation while |s| <= dead_zone"),
            GainSpec("leak", "1/s", "sigma-modification leakage"),
            GainSpec("k_min", "N m", "lower bound of the adapted gain"),
            GainSpec("k_max", "N m", "upper bound of the adapted gain"),
        ),
        DEFAULT_GAINS["asmc"],
        _sized("asmc"),
    ),
    ControllerSpec(
        "pid",
        "PID",
        PID,
        "tau = K_p e + K_i int(e) + K_d edot  (independent joints, no model)",
        "#9467bd",
        (
            GainSpec("kp", "N m/rad", "proportional gain"),
            GainSpec("ki", "N m/(rad s)", "integral gain"),
            GainSpec("kd", "N m s/rad", "derivative gain"),
        ),
        DEFAULT_GAINS["pid"],
        _sized("pid"),
    ),
    ControllerSpec(
        "ctc",
        "CTC",
        ComputedTorque,
        "tau = M(q)(qdd_d + K_d edot + K_p e + K_i int(e)) + C qdot + g  (computed torque)",
        "#7f7f7f",
        (
            GainSpec("kp", "1/s^2", "proportional gain"),
            GainSpec("ki", "1/s^3", "integral gain"),
            GainSpec("kd", "1/s", "derivative gain"),
        ),
        DEFAULT_GAINS["ctc"],
        _sized("ctc"),
    ),
):
    register(_spec)


def controller_spec(name: str) -> ControllerSpec:
    """The registry entry of ``name``; an unknown name raises an error listing the valid ones."""
    choice(name, tuple(REGISTRY), "controller")
    return REGISTRY[name]


def default_gains(
    controller: str,
    robot: RobotModel | None = None,
    reference=None,
    *,
    dt: float = 1e-3,
    preset: str | None = None,
) -> dict[str, object]:
    """A copy of the default gains of ``controller`` for ``robot`` (default: the thesis arm's
    ``thesis`` preset); ``preset`` forces ``"thesis"`` or ``"robot"``."""
    spec = controller_spec(controller)
    if robot is not None:
        return spec.defaults(robot, reference, dt, preset)
    if preset not in (None, "thesis"):
        raise InputError(f"the {preset!r} preset needs a robot to size the gains from")
    return dict(spec.thesis_defaults)


def make_controller(
    name: str,
    model: RobotModel,
    reference,
    gains: Mapping[str, object] | None = None,
    *,
    dt: float = 1e-3,
    preset: str | None = None,
) -> TorqueSource:
    """Build controller ``name`` (one of :data:`CONTROLLERS`) for ``model``.

    Parameters
    ----------
    name : str
        A key of :data:`REGISTRY`.
    model : RobotModel
        The controller's nominal model.
    reference : Reference or callable ``t -> (q_d, v_d, a_d)``
    gains : mapping, optional
        Values that replace the defaults, unchanged (scalars, ``(n,)`` or ``(B, n)``); an
        unknown name raises :class:`InputError` listing the valid ones.
    dt : float s
        Control period.
    preset : {"thesis", "robot"}, optional
        Where the defaults come from; default: ``thesis`` on the thesis arm, else ``robot``.
    """
    spec = controller_spec(name)
    if not isinstance(model, RobotModel):
        raise InputError(f"model must be a RobotModel, got {type(model).__name__}")
    if gains is not None and not isinstance(gains, Mapping):
        raise InputError(f"gains must be a mapping of gain names to values, got {gains!r}")
    for key in gains or {}:
        if key not in spec.gain_names:
            raise InputError(
                f"unknown gain {key!r} for {name}; valid: {', '.join(spec.gain_names)}"
            )
    ref = as_reference(reference, model.n)
    params = spec.defaults(model, ref, dt, preset)
    params.update(gains or {})
    return spec.cls(model, ref, dt=dt, **params)
