"""Fixed-step simulation of a digital controller on a Pinocchio plant.

The controller runs every ``dt`` (default 1 ms) and its torque is held constant until the next
tick (zero-order hold). Within a tick the plant ``M a + C v + g = tau + tau_d`` is integrated by
``substeps`` classical RK4 steps; the disturbance ``tau_d(t)`` is a physical torque and is
evaluated at the RK4 stage times. One code path serves one arm and a batch of arms: states are
``(B, n)`` throughout, and a single run is a batch of one whose result drops the batch axis.

A torque source (controller) follows :class:`TorqueSource`: explicit state in, explicit state
out, so the same inputs give bit-identical runs.

The engine is four pieces, each readable and testable alone:

* :func:`_validate` checks every argument before any work and raises :class:`InputError`;
* :class:`_Recorder` preallocates the time series (after a memory estimate) and fills them;
* :func:`_integrate_tick` advances the plant over one control period (RK4 substeps);
* :class:`_DivergenceGuard` finds, per batch member, a non-finite or runaway state at the tick it
  happens, names its cause, and raises or freezes that member.

These make the reference loop at the end of :func:`simulate`. A run of a built-in law whose
disturbance and mass schedule are data (:mod:`armfuzzy.sim.waveforms`) first goes to
:mod:`armfuzzy.sim.compiled`, the same tick in five numba calls around Pinocchio's, bit-identical
to the reference loop (which the tests hold it to) and sharing its validation, recorder, guard and
result.

Errors: an argument that is wrong (shape, type, value, a disturbance of the wrong shape) is an
:class:`InputError` raised before the run or at the call that misbehaves; only what happens
during the run (a non-finite torque from the controller or the disturbance, a non-finite
acceleration from the dynamics, a state beyond the divergence bound) is a
:class:`SimulationDiverged`. No result contains a non-finite value for a member whose
``diverged`` flag is False.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..control.protocol import TorqueSource
from ..core.errors import ArmfuzzyWarning, InputError
from ..robot.model import RobotModel
from ..robot.payload import Payload
from . import compiled as _compiled_loop
from .engine import (
    MEMORY_BUDGET,
    POSITION_BOUND,
    VELOCITY_BOUND,
    Disturbance,
    DivergenceGuard,
    MassSchedule,
    Recorder,
    TimeFunction,
    controller_step,
    integrate_tick,
    make_result,
    validate,
)
from .result import JointLimits, SimulationResult

if TYPE_CHECKING:  # pragma: no cover
    from .realism import Realism


# ---------------------------------------------------------------------------------- simulate
#: Largest |h λ| of the viscous friction's decay rate λ = b (M⁻¹)_jj per RK4 step (RK4 is
#: stable to 2.785 on the negative real axis; the margin covers M(q) varying along the run).
STABLE_DAMPING_STEP = 2.0
#: Most RK4 substeps per tick that stiff declared damping may ask for (beyond: an InputError).
MAX_FRICTION_SUBSTEPS = 100


def plant_friction(plant: RobotModel, realism: Realism | None, h: float) -> Realism | None:
    """``realism`` with the friction the robot's file declares, where it sets none itself.

    A URDF's ``<dynamics damping friction>`` (an MJCF's ``damping``, ``frictionloss``) is the
    plant's viscous [N m s/rad] and Coulomb [N m] joint friction,
    :class:`~armfuzzy.sim.realism.JointFriction`. Its tanh zero crossing is as wide as the
    larger of the default 0.01 rad/s and twice the velocity change ``F_c h (M⁻¹)_jj`` the
    Coulomb force makes in one RK4 step ``h`` at the home configuration, so a step cannot flip
    the sign of a slow joint's velocity. An arm that declares none, or was loaded with
    ``joint_friction="ignore"``, is unchanged.
    """
    damping = getattr(plant, "joint_damping", None)
    coulomb = getattr(plant, "joint_friction", None)
    if damping is None or coulomb is None or not (np.any(damping) or np.any(coulomb)):
        return realism
    if realism is not None and getattr(realism, "friction", None) is not None:
        return realism
    from ..robot.envelope import home_configuration
    from .realism import JointFriction
    from .realism import Realism as _Realism

    compliance = np.diag(np.linalg.inv(plant.mass(home_configuration(plant))))
    width = np.maximum(1e-2, 2.0 * coulomb * h * compliance)
    friction = JointFriction(
        viscous=damping.copy(), coulomb=coulomb.copy(), smoothing_velocity=width
    )
    if realism is None:
        return _Realism(friction=friction)
    if not isinstance(realism, _Realism):
        return realism  # refused below, naming the type
    return realism.with_(friction=friction)


def stable_substeps(plant: RobotModel, q0: np.ndarray, dt: float, substeps: int, viscous) -> int:
    """RK4 steps per control period that integrate viscous friction ``viscous`` (N m s/rad,
    scalar or (n,)) stably: ``substeps``, or more where ``dt / substeps`` times the fastest
    decay rate b_j (M⁻¹(q0))_jj over the joints and members ``q0`` (B, n) exceeds
    :data:`STABLE_DAMPING_STEP`."""
    b = np.asarray(viscous, dtype=float)
    if b.shape not in ((), (q0.shape[1],)) or not np.any(b):  # a wrong shape is named later
        return substeps
    compliance = np.diagonal(np.linalg.inv(plant.mass(q0)), axis1=-2, axis2=-1)
    rate = float(np.max(b * compliance))
    return max(substeps, math.ceil(dt * rate / STABLE_DAMPING_STEP))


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
    payload: Payload | None = None,
    saturate: bool | None = None,
    record_every: int = 1,
    record: Sequence[str] | None = None,
    position_bound: float = POSITION_BOUND,
    velocity_bound: float = VELOCITY_BOUND,
    on_diverge: str = "raise",
    memory_budget: float = MEMORY_BUDGET,
    meta: dict | None = None,
    realism: Realism | None = None,
) -> SimulationResult:
    """Simulate ``controller`` driving ``plant`` for ``duration`` seconds.

    Parameters
    ----------
    plant : RobotModel
        The true robot. It is copied, so the caller's model (its masses) is never changed.
    controller : TorqueSource
        Runs every ``dt``; see :class:`TorqueSource`. :class:`OpenLoop` wraps a torque function.
    duration : float s
        Simulated time; the run has ``round(duration / dt)`` ticks (an
        :class:`~armfuzzy.core.errors.ArmfuzzyWarning` says so when that is not exact).
    q0, v0 : (n,) or (B, n) rad, rad/s
        Initial state (``v0`` default 0). A 2-D ``q0`` makes a batched run of B arms.
    dt : float s
        Control period (zero-order hold). ``substeps`` RK4 steps integrate each tick.
    substeps : int
        RK4 steps per control period, >= 1.
    disturbance : callable, optional
        ``tau_d(t) -> scalar, (n,) or (B, n)`` N m added to the controller torque at the plant
        joints; it must keep the shape of its first call. A non-finite value makes the member
        diverge (cause ``"disturbance"``); a wrong shape or type is an :class:`InputError`.
    mass_scale : callable, optional
        ``scale(t) -> scalar, (n,) or (B, n)``: the plant's body inertias relative to the URDF at
        time t (the payload scenario); ``(B, n)`` gives each arm of a batch its own masses
        (Monte-Carlo studies). Sampled at each tick, constant within it; finite and > 0.
    payload : Payload, optional
        A point mass on a frame of the plant for a time window (switched at ticks); the
        controller's model does not know it. Every arm of a batch carries it.
    saturate : bool, optional
        Clip the controller's torque at the plant's effort limits (actuator saturation).
        Default (None): wherever the robot declares an effort limit, except on the thesis arm,
        whose ``effort="10000"`` is a placeholder (its reproduction runs unsaturated, as the
        thesis models no actuator). ``result.tau`` is then the applied torque and
        ``result.signals["tau_command"]`` the controller's.
    record_every : int
        Record every k-th tick (the controller still runs every tick); at least 2 samples.
    record : sequence of str, optional
        Controller signals (and ``state.*`` states) to keep; default all. ``q``, ``v`` and ``tau``
        are always kept. Large batches keep only what their indices need (``("e",)`` for ITAE).
        A name the controller does not produce is an :class:`InputError`.
    position_bound : float rad (or m)
        Divergence bound on |q|: a state beyond it has diverged. It is not a joint limit (those
        come from the robot); the default 1e6 only catches runaways.
    velocity_bound : float rad/s (or m/s)
        Divergence bound on |v|.
    on_diverge : {"raise", "freeze"}
        ``"raise"``: stop with :class:`SimulationDiverged` naming the member, the time, the last
        finite state and the cause. ``"freeze"`` (batched runs): hold each diverged member at its
        last finite state with zero velocity and torque from that tick on, flag it in
        ``result.diverged``, note time and cause in ``result.meta["divergence"]`` and go on
        with the others. A single run always raises.
    memory_budget : float bytes
        Largest recording allowed (default 1 GiB); a longer run is refused before it starts
        with the estimate and what to change.
    meta : dict, optional
        Provenance stored in ``result.meta`` (scenario name, gains, ...).
    realism : Realism, optional
        Friction, actuator dynamics, sensors and delay (:mod:`armfuzzy.sim.realism`); the
        controller then sees the measured state and the plant the actuator's torque, and the
        result adds ``signals["q_measured"]``, ``["v_measured"]``, ``["tau_setpoint"]`` and
        ``["tau_command"]`` (``result.tau`` is the applied torque). None (default): the ideal
        plant, exactly as without this argument. Where the robot's file declares joint damping
        or friction (``plant.joint_damping``, ``plant.joint_friction``) and ``realism`` sets
        no friction of its own, they are the plant's friction (:func:`plant_friction`).

    Returns
    -------
    SimulationResult
        Every array is finite: a diverged member's non-finite values are set to 0.
        ``result.limits`` holds the plant's limits; a run that leaves a position or velocity
        limit (or exceeds an effort limit without saturation) warns once, except on the thesis
        arm, whose URDF limits are placeholders
        (:class:`~armfuzzy.core.errors.ArmfuzzyWarning`), see ``metrics.limit_report``.
    """
    if meta is not None and not isinstance(meta, Mapping):
        raise InputError(f"meta must be a mapping (provenance for result.meta), got {meta!r}")
    run = validate(
        plant,
        controller,
        duration,
        q0,
        v0,
        dt,
        substeps,
        record_every,
        position_bound,
        velocity_bound,
        on_diverge,
        memory_budget,
    )
    B, n = run.q0.shape
    if payload is not None:
        if not isinstance(payload, Payload):
            raise InputError(f"payload must be an armfuzzy.Payload, got {type(payload).__name__}")
        plant = payload.attach(plant)  # a copy; an unknown frame is an InputError naming frames
    else:
        plant = plant.copy()
    if saturate not in (None, True, False):
        raise InputError(f"saturate must be True, False or None (auto), got {saturate!r}")
    effort = plant.effort_limit
    saturating = bool(
        np.isfinite(effort).any()
        and (saturate is True or (saturate is None and not plant.is_thesis_arm))
    )
    neg_effort = -effort
    limits = JointLimits(
        effort=effort,
        velocity=plant.velocity_limit,
        lower=plant.position_lower,
        upper=plant.position_upper,
        saturating=saturating,
        placeholder=plant.is_thesis_arm,
        units=tuple(getattr(plant, "joint_units", ("rad",) * plant.n)),
    )
    if isinstance(record, str):
        raise InputError(f"record must be a sequence of signal names, not the string {record!r}")
    keep = None if record is None else {str(name) for name in record}
    given, realism = realism, plant_friction(plant, realism, run.dt / run.substeps)
    friction = getattr(realism, "friction", None)
    if friction is not None:
        stable = stable_substeps(plant, run.q0, run.dt, run.substeps, friction.viscous)
        if stable > MAX_FRICTION_SUBSTEPS:
            raise InputError(
                f"the plant's viscous friction (max {float(np.max(friction.viscous)):g} N m s/rad "
                f"or N s/m) would need {stable} RK4 substeps per {run.dt:g} s tick to integrate "
                f"stably (more than {MAX_FRICTION_SUBSTEPS}): check the file's joint damping, "
                "load the arm with joint_friction='ignore', or give a smaller dt"
            )
        if stable > run.substeps:
            warnings.warn(
                f"substeps raised from {run.substeps} to {stable}: the plant's viscous friction "
                f"(max {float(np.max(friction.viscous)):g} N m s/rad, or N s/m) decays the "
                f"fastest joint's velocity too fast for RK4 steps of "
                f"{run.dt / run.substeps:g} s",
                ArmfuzzyWarning,
                stacklevel=2,
            )
            run = replace(run, substeps=stable)  # a positive int: nothing else to check
            realism = plant_friction(plant, given, run.dt / run.substeps)
    # ---- realism: its own loop (armfuzzy/realism.py); the ideal loop below is untouched.
    if realism is not None:
        from .realism import Realism as _Realism
        from .realism import simulate_with_realism

        if not isinstance(realism, _Realism):
            raise InputError(f"realism must be an armfuzzy.Realism, got {type(realism).__name__}")
        return simulate_with_realism(
            realism,
            run,
            plant,
            controller,
            disturbance=disturbance,
            mass_scale=mass_scale,
            payload=payload,
            saturating=saturating,
            limits=limits,
            keep=keep,
            meta=meta,
        )
    # ---- end realism
    dist = Disturbance(disturbance, (B, n))
    schedule = MassSchedule(mass_scale, plant, B)
    target = schedule.target
    aba = target._aba_fn()
    guard = DivergenceGuard(run)
    q, v = run.q0, run.v0
    shape = (B, n)
    h = run.dt / run.substeps
    q_bound, v_bound = run.position_bound, run.velocity_bound

    if payload is not None:
        target.set_payload_active(payload.active(0.0))
    state = controller.initial_state(0.0, q.copy(), v.copy())
    tau, next_state, signals = controller_step(controller, 0.0, q, v, state, shape)
    recorder = Recorder(run, n, not dist.is_zero, signals, state, keep, command=saturating)
    every = run.record_every
    tau_cmd = tau
    work = tuple(np.empty((6, B, n)))  # the RK4 stage states, reused every tick
    block = (2, B, n)
    one = target._aba_one() if B == 1 else None
    one_arm = None if one is None else (*one, tuple(w[0] for w in work))
    # A built-in or compiled law with its time functions as data: the compiled loop first.
    law = _compiled_loop.offered_law(controller, dist, schedule)
    if law is not None:
        sched = schedule if schedule.fn is not None else None
        if _compiled_loop.run(
            law, run, plant, recorder, state, saturating, effort, guard, dist, sched, payload
        ):
            return make_result(run, controller, plant, limits, recorder, guard, payload, meta or {})
        # A NaN fuzzy input, or a reference the compiled tick cannot sample: the reference
        # loop below runs from t = 0 (the plant as at t = 0) and names what happened.
        schedule.apply(0.0)
        if payload is not None:
            target.set_payload_active(payload.active(0.0))
        recorder = Recorder(run, n, not dist.is_zero, signals, state, keep, command=saturating)
        guard = DivergenceGuard(run)

    # Loop invariants as locals: each attribute lookup costs ~30 ns, a tick makes dozens.
    dt, n_ticks, substeps = run.dt, run.n_ticks, run.substeps
    scheduled = schedule.fn is not None
    for k in range(n_ticks + 1):
        t = k * dt
        if k > 0:
            if scheduled:
                schedule.apply(t)
            if payload is not None:
                target.set_payload_active(payload.active(t))
            tau, next_state, signals = controller_step(controller, t, q, v, state, shape)
        if guard.any_frozen:
            tau = np.where(guard.active[:, None], tau, 0.0)
        if saturating:
            tau_cmd = tau
            # NaN stays NaN (the guard still sees it); minimum/maximum cost half of np.clip.
            tau = np.minimum(np.maximum(tau, neg_effort), effort)
        d0: float | np.ndarray
        if dist.is_zero:
            d0 = dist.zero
        else:
            dist.tick_values.clear()
            d0 = dist(t)
        if k < n_ticks:
            q_new, v_new, failure = integrate_tick(
                aba, dist, q, v, tau, d0, t, h, substeps, q_bound, v_bound, work, block, one_arm
            )
            if failure is not None:
                guard.handle(t, failure.members, tau, dist, q, v, failure.q, failure.v)
            if guard.any_frozen:
                q_new, v_new, next_state = guard.hold(q, q_new, v_new, next_state)
        else:
            # No integration follows the last sample: check its torque here.
            q_new, v_new = q, v
            if not math.isfinite(float(np.sum(tau))):
                guard.handle(t, ~np.isfinite(tau).all(axis=1), tau, dist, q, v, q, v)
        if k % every == 0:
            recorder.record(k // every, t, q, v, tau, d0, signals, state, tau_cmd)
        q, v, state = q_new, v_new, next_state

    return make_result(run, controller, plant, limits, recorder, guard, payload, meta or {})
