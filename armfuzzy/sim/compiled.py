"""The compiled backend of :func:`armfuzzy.sim.simulate.simulate`: the reference loop's tick with
the control law, the disturbance and the RK4 arithmetic compiled -- per tick, five numba calls
(:mod:`armfuzzy.sim._tick_kernel`) around the five Pinocchio calls (one RNEA, four ABA), and no
controller object, dict or array created per tick on one arm.

It takes the runs whose whole tick the kernels know: a controller that declares a
:class:`~armfuzzy.control.protocol.TickLaw` (the built-in SMC, FSMC, AFSMC, ASMC, computed-torque
and PID laws; None for subclasses that change the law), a reference that samples its ticks exactly
(:meth:`Reference.tick_values`), a disturbance that is :class:`~armfuzzy.sim.waveforms.Waveform`
data (or none), a mass schedule that is a waveform or a
:class:`~armfuzzy.sim.waveforms.PiecewiseConstant` (per-arm ``(B, n)`` values too: each arm then
has its own model, and its four ABA calls a tick are made arm by arm), any payload, Pinocchio's own
ABA (no mimic joints), every recorded signal one the kernels know. Arms that diverge go through the
run's divergence guard as in the reference loop (raise, or freeze and hold). Anything else takes
the reference loop in :mod:`armfuzzy.sim.simulate`, and so does a run in which a fuzzy input is NaN
or the reference raises or gives other shapes: the compiled run gives way (it is thrown away) and
the reference loop, from t = 0, names the problem. :data:`ENABLED` False forces the reference loop;
the tests hold the two bit-identical.

A reference is a function of time: this loop evaluates it in blocks of :data:`REFERENCE_BLOCK`
ticks ahead of the tick that uses them, and again from t = 0 when it gives way. A waveform is
evaluated by the kernels at every RK4 stage time; a disturbance that is any other callable (one
with state of its own, a random draw per call) stays on the reference loop, which calls it exactly
once per stage time.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..control import workspace as ws
from ..control.protocol import TickLaw
from ..core.jit import HAVE_NUMBA
from . import _tick_kernel as _tk
from . import waveforms as _wf

if TYPE_CHECKING:  # pragma: no cover
    from ..robot.model import RobotModel
    from ..robot.payload import Payload
    from .engine import Disturbance, DivergenceGuard, MassSchedule, Recorder, Run, State

#: False: every run takes the reference loop (the tests compare the two paths). Without numba
#: the kernels would be plain Python, far slower than the reference loop.
ENABLED = HAVE_NUMBA
#: Ticks of reference sampled per call of ``Reference.tick_values`` (bounded memory on long runs).
REFERENCE_BLOCK = 512

#: Workspace rows of the recorder's own arrays.
_BASE_ROWS = {
    "q": ws.Q,
    "v": ws.V,
    "tau": ws.TAU,
    "tau_command": ws.TAU_CMD,
    "tau_d": ws.TAU_D,
}


def offered_law(controller, dist: Disturbance, schedule: MassSchedule) -> TickLaw | None:
    """The compiled law to try for a run, or None when the run is not this backend's: the loop
    is disabled, the disturbance or the mass schedule is not data (a waveform, a
    piecewise-constant schedule), or the controller declares no :class:`TickLaw`."""
    if not ENABLED or not dist.compiled:
        return None
    if schedule.fn is not None and type(schedule.fn) not in (_wf.Waveform, _wf.PiecewiseConstant):
        return None  # exact types: a subclass may change the call
    tick_law = getattr(controller, "tick_law", None)
    return tick_law() if callable(tick_law) else None


def run(
    law: TickLaw,
    checked: Run,
    plant: RobotModel,
    recorder: Recorder,
    state: State,
    saturating: bool,
    effort: np.ndarray,
    guard: DivergenceGuard,
    dist: Disturbance,
    schedule: MassSchedule | None = None,
    payload: Payload | None = None,
    sensors: tuple[Any, np.ndarray] | None = None,
    actuators: Any = None,
    extra_rows: dict[str, int] | None = None,
    scratch: tuple[str, ...] = (),
) -> bool:
    """Run the simulation ``checked`` (the simulator's validated arguments) into ``recorder``'s
    arrays (rebound to one stacked block), with ``guard`` raising or freezing diverging arms as
    in the reference loop; False, with ``recorder`` and ``guard`` unusable (and the plant's
    masses and payload left as at the last tick run), when the run must take the reference loop
    instead.

    ``dist``: the run's disturbance, zero or a :class:`~armfuzzy.sim.waveforms.Waveform` (evaluated
    by the kernels at every RK4 stage time, as the reference loop calls it); ``schedule``: a
    mass schedule that is data (a waveform or a piecewise-constant function), applied to its
    target (``plant``, or one model per arm for ``(B, n)`` values) at each tick where its value
    changes (the reference loop applies it every tick; an unchanged value leaves the model as it
    is); ``payload``: switched in and out at its window's ticks.

    A run with sensors (:mod:`armfuzzy.sim.realism` whose effects are on the measurement
    only): ``sensors`` is ``(bound, measured0)``, the realism fitted to the run and the measured
    state at t = 0 ``(2, B, n)``; every later tick is measured by ``bound.measure`` into
    W[QM], W[VM] after the RK4 combine, and the law and its RNEA see the measured state
    (:func:`~armfuzzy.sim._tick_kernel.swap_measured`) while the plant moves on from the true one.
    ``actuators``: the fitted realism (``bound``) of a run with a torque path (delay,
    quantisation, current loop, friction): after the law, ``bound.actuate`` forms the setpoint
    and the applied torque from the command into the workspace, and the kernels
    ``torque_first``/``torque_stage`` give each RK4 stage its plant torque, as realism's loop
    does. ``extra_rows``: recorded names beyond the law's and their rows; ``scratch``:
    names recorded into ``recorder.scratch`` only (buffers the caller needs, not in the
    result)."""
    from .engine import Failure

    names = recorder.recorded_names()
    rows = {**_BASE_ROWS, **law.rows, **(extra_rows or {})}
    reference = law.reference
    # One model per arm (a (B, n) schedule) or one for the batch; Pinocchio's own ABA for each.
    target = plant if schedule is None else schedule.target
    arms = None if target is plant else target.members  # type: ignore[union-attr]
    if (
        any(name not in rows for name in (*names, *scratch))
        or any(buf.shape != recorder.q.shape for buf in recorder.signals.values())
        or any(model._aba_one() is None for model in (arms or [plant]))
        or not callable(getattr(reference, "tick_values", None))
    ):
        return False
    B, n = checked.q0.shape
    D = _wf.NONE_PACKED if dist.is_zero else dist.packed()
    Dw = np.empty(max(1, int(D[0])))
    disturbed = not dist.is_zero
    sched_fn = None if schedule is None else schedule.fn
    last_scale: object = None if sched_fn is None else sched_fn(0.0)
    last_active = None if payload is None else payload.active(0.0)
    W = np.zeros((ws.N_ROWS, B, n))
    W[ws.Q], W[ws.V] = checked.q0, checked.v0
    W[ws.ACTIVE] = 1.0
    if set(state) != set(law.state_rows):
        return False
    for key, row in law.state_rows.items():
        W[row] = state[key]
    state_rows = tuple(law.state_rows.values())
    rec = recorder.stack(names, scratch)
    src = np.array([rows[name] for name in (*names, *scratch)], dtype=np.int64)
    dt, n_ticks, every = checked.dt, checked.n_ticks, checked.record_every
    substeps, h = checked.substeps, checked.dt / checked.substeps
    half_h = 0.5 * h
    qb, vb = checked.position_bound, checked.velocity_bound
    G, P = law.gains, law.params
    torque = law.torque
    advance = np.array(law.advance, dtype=np.int64).reshape(-1, 2)
    effort = np.ascontiguousarray(effort, dtype=float)
    control, finish, stage, combine = _tk.control, _tk.finish, _tk.stage, _tk.combine
    inputs = _tk.inputs
    if law.step is not None:  # a law of one's own: the kernel calls its compiled step
        step, control_law = law.step, _tk.control_law

        def control(*args):
            return control_law(*args, step)

    if sensors is not None:
        # The tick's start, the measurement, then the law on the measured state.
        bound, measured0 = sensors
        start, swap, measure = _tk.start, _tk.swap_measured, bound.measure
        measured = W[ws.QM : ws.VM + 1]
        if law.step is not None:
            own_step = law.step

            def law_on(W, ref, i, G, P):
                return own_step(W, ref[i], G, P)
        else:
            law_on = _tk.law

        def control(a4, W, ref, i, G, P, h, qb, vb, advance, frozen):  # noqa: F811
            if start(a4, W, ref, i, h, qb, vb, advance, frozen):
                return 1
            if k == 0:
                measured[...] = measured0
            else:
                measure(k, W[ws.Q], W[ws.V], measured)
            swap(W)
            return law_on(W, ref, i, G, P)

    rnea_model = law.rnea_model

    def diverged(t: float, failure: Failure | None = None) -> bool:
        """An active arm left the healthy set in the tick from ``t`` (``failure``: those that
        did at some substep, with their state then; default: those unhealthy now): the guard
        raises or freezes (as in the reference loop); frozen arms are held. Whether any is
        frozen."""
        q, v = W[ws.Q], W[ws.V]
        if failure is None:
            failure = Failure.note(None, q, v, qb, vb)
        guard.handle(t, failure.members, W[ws.TAU].copy(), dist, W[ws.QP].copy(),
                     W[ws.VP].copy(), failure.q, failure.v)  # fmt: skip
        held = ~guard.active
        q[held] = W[ws.QP][held]
        v[held] = 0.0
        for row in state_rows:
            W[row][held] = 0.0
        W[ws.ACTIVE] = guard.active[:, None]
        return guard.any_frozen

    # Pinocchio on views of the workspace: 1-D rows for one arm (pin.aba/rnea return fresh
    # (n,) arrays), column-major (n, B) views for a batch (the pool writes into W). The two
    # differ only in these calls.
    one = B == 1
    flat = W.reshape(ws.N_ROWS, B * n)
    a4, tau_eq = flat[ws.A4], flat[ws.TAU_EQ]
    aba = pin.aba
    if one:
        m, d = (plant if arms is None else arms[0])._aba_one()  # type: ignore[misc]
        q1, v1, t1, acc1 = W[ws.Q, 0], W[ws.V, 0], W[ws.TAU, 0], W[ws.ACC, 0]
        # The plant's torque at the stage times: the controller's, plus the disturbance.
        u1, u2, u3 = (W[ws.U1, 0], W[ws.U2, 0], W[ws.U3, 0]) if disturbed else (t1, t1, t1)
        q2, v2, q3, v3 = W[ws.Q2, 0], W[ws.V2, 0], W[ws.Q3, 0], W[ws.V3, 0]
        q4, v4 = W[ws.Q4, 0], W[ws.V4, 0]
        if rnea_model is not None:
            rm, rd = rnea_model.model, rnea_model.data
    else:
        pool, threads = plant._pool(), plant.threads
        aba_many, rnea_many = pin.abaInParallel, pin.rneaInParallel
        cols = [W[row].T for row in range(ws.N_ROWS)]  # (n, B) views
        stage_in = ((cols[ws.Q], cols[ws.V]), (cols[ws.Q2], cols[ws.V2]),
                    (cols[ws.Q3], cols[ws.V3]))  # fmt: skip
        stage_out = (cols[ws.A1], cols[ws.A2], cols[ws.A3])
        stage_flat = (flat[ws.A1], flat[ws.A2], flat[ws.A3])
        steps = (half_h, half_h, h)
        tT, q4T, v4T, a4T = cols[ws.TAU], cols[ws.Q4], cols[ws.V4], cols[ws.A4]
        stage_tau = (
            (cols[ws.U1], cols[ws.U2], cols[ws.U2], cols[ws.U3]) if disturbed else (tT, tT, tT, tT)
        )
        qT, vT, accT, tau_eqT = cols[ws.Q], cols[ws.V], cols[ws.ACC], cols[ws.TAU_EQ]
        if rnea_model is not None:
            rpool, rthreads = rnea_model._pool(), rnea_model.threads
        if arms is not None:
            arm_models = [arm._aba_one() for arm in arms]
            u_rows = (ws.U1, ws.U2, ws.U2, ws.U3) if disturbed else (ws.TAU,) * 4
            arm_rows = (
                (ws.Q, ws.V, u_rows[0], ws.A1),
                (ws.Q2, ws.V2, u_rows[1], ws.A2),
                (ws.Q3, ws.V3, u_rows[2], ws.A3),
                (ws.Q4, ws.V4, u_rows[3], ws.A4),
            )

            def aba_arms(rows: tuple[int, int, int, int]) -> None:
                """Each arm's ABA with its own model, into its row of the stage's slope."""
                qs, vs, us, out = W[rows[0]], W[rows[1]], W[rows[2]], W[rows[3]]
                for i, (mi, di) in enumerate(arm_models):  # type: ignore[misc]
                    out[i] = aba(mi, di, qs[i], vs[i], us[i])

    if actuators is not None:
        # A realism's torque path (delay, quantisation, saturation, current loop, friction):
        # realism's actuators into the workspace, then its RK4 tick as kernels (torque_first,
        # torque_stage: the operations of realism's _integrate_tick in its order) around the
        # four ABA, after the compiled law and sample.
        bound_a = actuators
        act = bound_a.actuate
        mode = int(bound_a.lag) | 2 * int(bound_a.friction)
        factors = bound_a.stage_params(h, substeps) if mode else []
        actuated = W[ws.TAU_SET : ws.TAU_NOW + 1]
        record, advance_state = _tk.record, _tk.advance_state
        torque_first, torque_stage = _tk.torque_first, _tk.torque_stage
        if one:
            row1 = [W[r, 0] for r in range(ws.N_ROWS)]

            def plant_aba(qr: int, vr: int, ur: int, ar: int):
                return aba(m, d, row1[qr], row1[vr], row1[ur])
        elif arms is not None:

            def plant_aba(qr: int, vr: int, ur: int, ar: int):
                aba_arms((qr, vr, ur, ar))
                return flat[ar]
        else:

            def plant_aba(qr: int, vr: int, ur: int, ar: int):
                aba_many(threads, pool, cols[qr], cols[vr], cols[ur], cols[ar])
                return flat[ar]

        def torque_path(k: int, t: float, tau_eq, frozen: bool) -> bool:
            """The tick after the law: the command, the actuators, the sample, the plant."""
            finish(
                tau_eq, W, rec, src, k, every, effort, False, torque, advance, frozen, D, Dw, t,
                half_h, h, False,
            )  # fmt: skip
            W[ws.TAU_CMD] = W[ws.TAU]  # the command (zero for frozen arms)
            W[ws.TAU] = act(W[ws.TAU_CMD], W[ws.V], actuated)[1]  # applied, recorded as tau
            record(W, rec, src, k, every)
            advance_state(W, advance, frozen)
            if k == n_ticks:
                tau_c = W[ws.TAU_CMD]
                if not math.isfinite(float(np.sum(tau_c))):
                    q, v = W[ws.Q].copy(), W[ws.V].copy()
                    bad = ~np.isfinite(tau_c).all(axis=1)
                    guard.handle(k * dt, bad, tau_c.copy(), dist, q, v, q, v)
                return frozen
            # The setpoint u: the stage torques' base, and the torque the guard is shown.
            W[ws.TAU] = W[ws.TAU_SET]
            if not disturbed:
                W[ws.U1 : ws.U3 + 1] = W[ws.TAU]
            failure = None
            for j in range(substeps):
                if disturbed:
                    inputs(D, Dw, t + j * h, half_h, h, W)  # U1|U2|U3 = u + d at the stages
                if mode:
                    sp1, sp2, sp3 = factors[2 * j], factors[2 * j + 1], factors[2 * j + 2]
                    torque_first(W, sp1, mode, j == 0, disturbed)
                    a = plant_aba(ws.Q, ws.V, ws.WS1, ws.A1)
                    torque_stage(a, W, 0, half_h, sp2, mode)
                    a = plant_aba(ws.Q2, ws.V2, ws.WS2, ws.A2)
                    torque_stage(a, W, 1, half_h, sp2, mode)
                    a = plant_aba(ws.Q3, ws.V3, ws.WS3, ws.A3)
                    torque_stage(a, W, 2, h, sp3, mode)
                    a = plant_aba(ws.Q4, ws.V4, ws.WS4, ws.A4)
                else:  # delay or quantisation alone: the ideal stages on u + d
                    stage(plant_aba(ws.Q, ws.V, ws.U1, ws.A1), W, 0, half_h)
                    stage(plant_aba(ws.Q2, ws.V2, ws.U2, ws.A2), W, 1, half_h)
                    stage(plant_aba(ws.Q3, ws.V3, ws.U2, ws.A3), W, 2, h)
                    a = plant_aba(ws.Q4, ws.V4, ws.U3, ws.A4)
                if not combine(a, W, h, qb, vb, frozen):
                    failure = Failure.note(failure, W[ws.Q], W[ws.V], qb, vb)
            if failure is not None:
                frozen = diverged(k * dt, failure)
            if frozen:
                bound_a.freeze(guard.active)
            return frozen

    ref_block = np.empty((0, 3, n))
    k0 = 0
    pending = False  # the last substep's RK4 combine, done by the next control() call
    frozen = False
    for k in range(n_ticks + 1):
        i = k - k0
        if i == ref_block.shape[0]:
            k0, i = k, 0
            block = _reference_block(reference, k, n_ticks, dt, n)
            if block is None:
                return False
            ref_block = block
        status = control(a4, W, ref_block, i, G, P, h, qb, vb, pending, frozen)
        if status == 1:
            frozen = diverged((k - 1) * dt)
            status = control(a4, W, ref_block, i, G, P, h, qb, vb, False, frozen)
        if status != 0:
            return False
        t = k * dt
        if k > 0 and sched_fn is not None:
            scale = sched_fn(t)
            if scale is not last_scale and not np.array_equal(scale, last_scale):  # type: ignore[arg-type]
                schedule.apply(t)  # type: ignore[union-attr]
                last_scale = scale
                if not one and arms is None:
                    pool = plant._pool()  # rebuilt with the new masses
        if k > 0 and payload is not None:
            active = payload.active(t)
            if active != last_active:
                target.set_payload_active(active)
                last_active = active
                if not one and arms is None:
                    pool = plant._pool()
        if rnea_model is not None:
            if one:
                tau_eq = pin.rnea(rm, rd, q1, v1, acc1)
            else:
                rnea_many(rthreads, rpool, qT, vT, accT, tau_eqT)
        if sensors is not None:
            swap(W)  # the true state back: the sample and the integration start from it
        if actuators is not None:
            frozen = torque_path(k, t, tau_eq, frozen)
            if k == n_ticks:
                break
            continue
        finish(
            tau_eq, W, rec, src, k, every, effort, saturating, torque, advance, frozen, D, Dw, t,
            half_h, h,
        )  # fmt: skip
        if k == n_ticks:
            # No integration follows the last sample: check its torque here.
            tau = W[ws.TAU]
            if not math.isfinite(float(np.sum(tau))):
                q, v = W[ws.Q].copy(), W[ws.V].copy()
                guard.handle(k * dt, ~np.isfinite(tau).all(axis=1), tau.copy(), dist, q, v, q, v)
            break
        failure = None  # the arms that left the healthy set at a substep before the last
        for j in range(substeps):
            if j > 0 and disturbed:
                inputs(D, Dw, t + j * h, half_h, h, W)
            if one:
                stage(aba(m, d, q1, v1, u1), W, 0, half_h)
                stage(aba(m, d, q2, v2, u2), W, 1, half_h)
                stage(aba(m, d, q3, v3, u2), W, 2, h)
                a4 = aba(m, d, q4, v4, u3)
            elif arms is not None:
                for which in range(3):
                    aba_arms(arm_rows[which])
                    stage(stage_flat[which], W, which, steps[which])
                aba_arms(arm_rows[3])
            else:
                for which in range(3):
                    aba_many(threads, pool, *stage_in[which], stage_tau[which], stage_out[which])
                    stage(stage_flat[which], W, which, steps[which])
                aba_many(threads, pool, q4T, v4T, stage_tau[3], a4T)
            if j < substeps - 1 and not combine(a4, W, h, qb, vb, frozen):
                # As the reference loop: every substep runs for every arm; the guard acts at
                # the end of the tick on every arm that left the healthy set at any substep.
                failure = Failure.note(failure, W[ws.Q], W[ws.V], qb, vb)
        pending = failure is None  # the last substep's combine is left to the next control()
        if failure is not None:
            if not combine(a4, W, h, qb, vb, frozen):
                failure = Failure.note(failure, W[ws.Q], W[ws.V], qb, vb)
            frozen = diverged(k * dt, failure)
    recorder.t[:] = np.arange(recorder.n_rec) * every * dt
    return True


def _reference_block(reference, k0: int, n_ticks: int, dt: float, n: int) -> np.ndarray | None:
    """``(T, 3, n)``: q_d, v_d, a_d at ticks k0, k0 + 1, ... (at most :data:`REFERENCE_BLOCK`,
    none beyond ``n_ticks``), at times ``k dt`` as the reference loop computes them, exactly as
    calls of the reference would give them; None if the reference raises or gives other shapes
    (per-arm values, say): the reference loop then calls it and names what it does."""
    ticks = np.arange(k0, min(n_ticks + 1, k0 + REFERENCE_BLOCK))
    try:
        block = np.ascontiguousarray(reference.tick_values(ticks * dt), dtype=float)
    except Exception:  # noqa: BLE001 - whatever it is, the reference loop reports it
        return None
    return block if block.shape == (ticks.size, 3, n) else None
