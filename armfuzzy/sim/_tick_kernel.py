"""The compiled tick of :mod:`armfuzzy.sim.compiled`: a whole control period in five numba calls
around Pinocchio's five (one RNEA, four ABA).

Everything a tick keeps lives in one workspace ``W`` of shape ``(N_ROWS, B, n)`` (rows below):
the state, the RK4 stage states and slopes, the torques, the reference broadcast to the batch,
the controller state and the controller's outputs. The Python loop hands the kernels that one
array, the reference block and the Pinocchio results (flat ``(B * n,)``), so a call unboxes a
handful of arguments instead of a dozen arrays, and no array is created or returned per tick.

The arithmetic is that of the reference path (:func:`armfuzzy.sim.simulate` without this loop): the
same operations on the same operands in the same order, no fast-math -- the sliding laws call
:func:`armfuzzy.control.kernels.sliding_step` itself, the RK4 lines repeat
:mod:`armfuzzy.sim._rk4_kernel`'s -- so the two paths are bit-identical; the tests compare them on
every law, arm and option this loop takes.

numba's on-disk cache keys a kernel on its own file: after editing ``_fuzzy_kernel.py`` alone,
delete ``__pycache__`` (an installed release gets fresh timestamps and recompiles).
"""

from __future__ import annotations

import math

from ..control import kernels as _fk
from ..control.workspace import (  # the laws' contract: rows of W, law codes, gain rows
    A1,
    A2,
    A3,
    A_DEAD,
    A_GAMMA,
    A_KMAX,
    A_KMIN,
    A_LEAK,
    A_PHI,
    ACC,
    ACTIVE,
    C_KD,
    C_KI,
    C_KP,
    CTC,
    DEV,
    EDOT,
    FIRST,
    INT_NEXT,
    KHAT_NEXT,
    OUT,
    PID,
    Q2,
    QD,
    QM,
    QP,
    S_INT,
    S_KHAT,
    S_PREV,
    S_SDOT,
    TAU,
    TAU_CMD,
    TAU_D,
    TAU_EQ,
    TAU_SW,
    TORQUE_EQ,
    TORQUE_SW,
    U1,
    U2,
    U3,
    V2,
    V3,
    V4,
    VD,
    VM,
    VP,
    WS1,
    WS2,
    E,
    Q,
    S,
    V,
)
from ..core.jit import njit

_JIT_DEPENDS = ("armfuzzy.control.kernels",)


@njit(cache=True, nogil=True)
def _start(a4, W, ref, i, h, q_bound, v_bound, advance, frozen):
    """A tick's start, before the law: the previous tick's RK4 combine (``advance``; False if an
    active arm left the healthy set) and the reference row ``ref[i]`` broadcast to W[QD], W[VD]."""
    if advance and not combine(a4, W, h, q_bound, v_bound, frozen):
        return False
    for b in range(W.shape[1]):
        for j in range(W.shape[2]):
            W[QD, b, j] = ref[i, 0, j]
            W[VD, b, j] = ref[i, 1, j]
    return True


@njit(cache=True, nogil=True)
def control(a4, W, ref, i, G, P, h, q_bound, v_bound, advance, frozen):
    """Finish the previous tick's RK4 step (``advance``: :func:`combine` with ``a4`` the last
    stage's acceleration and ``frozen`` as there) and compute the controller up to its RNEA from
    the reference row ``ref[i]`` (``(3, n)``: q_d, v_d, a_d). Returns 0; 1 if an active arm left
    the healthy set (non-finite or beyond the bounds: nothing else is computed, the caller
    handles it and calls again without ``advance``); 2 if a fuzzy input is NaN; -1 on a shape
    the fused step refuses."""
    if not _start(a4, W, ref, i, h, q_bound, v_bound, advance, frozen):
        return 1
    return law(W, ref, i, G, P)


@njit(cache=True, nogil=True)
def start(a4, W, ref, i, h, q_bound, v_bound, advance, frozen):
    """:func:`control`'s first half, for a run with sensors: the previous tick's RK4 combine
    and the reference rows; 1 if an active arm left the healthy set, else 0."""
    return 0 if _start(a4, W, ref, i, h, q_bound, v_bound, advance, frozen) else 1


@njit(cache=True, nogil=True)
def swap_measured(W):
    """Exchange the true state W[Q], W[V] and the measured one W[QM], W[VM]: before the law (it
    reads the measured state, as the controller does) and after its RNEA (the plant moves on
    from the true state)."""
    for b in range(W.shape[1]):
        for j in range(W.shape[2]):
            x = W[Q, b, j]
            W[Q, b, j] = W[QM, b, j]
            W[QM, b, j] = x
            y = W[V, b, j]
            W[V, b, j] = W[VM, b, j]
            W[VM, b, j] = y


@njit(cache=True, nogil=True)
def law(W, ref, i, G, P):
    """:func:`control`'s second half: the built-in law from W[Q], W[V] and ``ref[i]``; 0, or 2
    if a fuzzy input is NaN, -1 on a shape the fused step refuses."""
    B = W.shape[1]
    n = W.shape[2]
    code = int(P[_fk.P_LAW])
    if code == CTC or code == PID:
        dt = P[_fk.P_DT]
        R = G.shape[1]
        for b in range(B):
            r = b if R > 1 else 0
            for j in range(n):
                e = ref[i, 0, j] - W[Q, b, j]
                ed = ref[i, 1, j] - W[V, b, j]
                int_e = W[S_INT, b, j]
                W[E, b, j] = e
                W[EDOT, b, j] = ed
                if code == CTC:
                    # ComputedTorque._law: ad + kd ed + kp e + ki int_e, left to right.
                    W[ACC, b, j] = (ref[i, 2, j] + G[C_KD, r, j] * ed + G[C_KP, r, j] * e) + G[
                        C_KI, r, j
                    ] * int_e
                else:
                    # PID._law: kp e + ki int_e + kd ed, left to right.
                    W[TAU_SW, b, j] = (G[C_KP, r, j] * e + G[C_KI, r, j] * int_e) + G[
                        C_KD, r, j
                    ] * ed
                W[INT_NEXT, b, j] = int_e + e * dt
        return 0
    n_nan = _fk.sliding_step(
        W[Q], W[V], ref[i, 0], ref[i, 1], ref[i, 2], W[S_INT], W[S_PREV], W[S_SDOT], G, P,
        W[OUT : OUT + 9],
    )  # fmt: skip
    if n_nan != 0:
        return 2 if n_nan > 0 else -1
    if code == _fk.ASMC:
        _adapt(W, G, P[_fk.P_DT])
    return 0


@njit(nogil=True)  # not cached: compiled for each law's own step function
def control_law(a4, W, ref, i, G, P, h, q_bound, v_bound, advance, frozen, step):
    """:func:`control` for a law that brings its own compiled ``step(W, ref_row, G, P) -> int``
    (a :class:`~armfuzzy.control.protocol.TickLaw` with ``step``): the previous tick's RK4
    combine, the reference rows, then ``step``, which writes the law's outputs into its rows of
    W (W[ACC] for its RNEA, W[TAU_SW], its signals and next state) and returns 0, or 2 to give
    way to the reference loop."""
    if not _start(a4, W, ref, i, h, q_bound, v_bound, advance, frozen):
        return 1
    return step(W, ref[i], G, P)


@njit(cache=True, nogil=True)
def _max(a, b):
    # np.maximum: a NaN in either is NaN.
    if a != a or b != b:
        return a + b
    return a if a >= b else b


@njit(cache=True, nogil=True)
def _min(a, b):
    # np.minimum: a NaN in either is NaN.
    if a != a or b != b:
        return a + b
    return a if a <= b else b


@njit(cache=True, nogil=True)
def _adapt(W, G, dt):
    """AdaptiveSMC's switching torque K_hat sat(s / phi) into W[TAU_SW] and one Euler step of
    its update law into W[KHAT_NEXT], as :class:`armfuzzy.control.controllers.AdaptiveSMC` writes
    them
    with numpy (np.clip = minimum(maximum(x, lo), hi))."""
    B = W.shape[1]
    n = W.shape[2]
    R = G.shape[1]
    for b in range(B):
        r = b if R > 1 else 0
        for j in range(n):
            s = W[S, b, j]
            k_hat = W[S_KHAT, b, j]
            W[TAU_SW, b, j] = k_hat * _min(_max(s / G[A_PHI, r, j], -1.0), 1.0)
            rate = G[A_GAMMA, r, j] * _max(abs(s) - G[A_DEAD, r, j], 0.0) - G[A_LEAK, r, j] * (
                k_hat - G[A_KMIN, r, j]
            )
            W[KHAT_NEXT, b, j] = _min(_max(k_hat + dt * rate, G[A_KMIN, r, j]), G[A_KMAX, r, j])


@njit(cache=True, nogil=True)
def finish(
    tau_eq, W, rec, src, k, every, effort, saturating, torque, advance, frozen, D, Dw, t, half_h, h,
    sample=True,
):  # fmt: skip
    """The tick's torque, sample and next controller state.

    The torque from the RNEA output ``tau_eq`` (flat) and the law's W[TAU_SW], as ``torque``
    says (:data:`~armfuzzy.control.workspace.TORQUE_SW`, ``TORQUE_EQ``, ``TORQUE_EQ_SW``); zero
    for frozen arms (with ``frozen``: those whose W[ACTIVE] is 0); saturated to ``effort``
    (``(n,)``) if ``saturating``. The state is kept in W[QP], W[VP] before the integration;
    sample ``k // every`` is recorded into ``rec[:, k // every]`` from the workspace rows
    ``src`` when ``k % every == 0`` and the controller state advances by W[row] = W[next] for
    each pair of ``advance`` ``(m, 2)`` (zero for frozen arms), both only with ``sample``
    (else the caller calls :func:`record` and :func:`advance_state` itself). A non-finite
    torque is passed on, as the reference loop does: the integration and its divergence test
    see it.

    ``D``: the packed disturbance (:meth:`armfuzzy.sim.waveforms.Waveform.packed`; no terms:
    none) with its scratch ``Dw``; with one, W[TAU_D] = d(t) and the first substep's stage
    torques W[U1|U2|U3] = torque + d at ``t``, ``t + half_h``, ``t + h``."""
    B = W.shape[1]
    n = W.shape[2]
    for b in range(B):
        held = frozen and W[ACTIVE, b, 0] == 0.0
        for j in range(n):
            W[QP, b, j] = W[Q, b, j]
            W[VP, b, j] = W[V, b, j]
            if torque == TORQUE_SW:
                tau = W[TAU_SW, b, j]
            else:
                te = tau_eq[b * n + j]
                W[TAU_EQ, b, j] = te
                tau = te if torque == TORQUE_EQ else te + W[TAU_SW, b, j]
            if held:
                tau = 0.0
            if saturating:
                W[TAU_CMD, b, j] = tau
                # np.minimum(np.maximum(tau, -effort), effort): NaN stays NaN.
                if tau < -effort[j]:
                    tau = -effort[j]
                elif tau > effort[j]:
                    tau = effort[j]
            W[TAU, b, j] = tau
    if D[0] > 0.0:
        _disturb(D, Dw, t, W, TAU_D, False)
        for b in range(B):
            for j in range(n):
                W[U1, b, j] = W[TAU, b, j] + W[TAU_D, b, j]
        _disturb(D, Dw, t + half_h, W, U2, True)
        _disturb(D, Dw, t + h, W, U3, True)
    if sample:
        record(W, rec, src, k, every)
        advance_state(W, advance, frozen)


@njit(cache=True, nogil=True)
def advance_state(W, advance, frozen):
    """The controller state moves on: W[row] = W[next] for each pair of ``advance`` ``(m, 2)``,
    zero for frozen arms (with ``frozen``: W[ACTIVE] 0). After the sample, which records the
    state the tick's law used."""
    for m in range(advance.shape[0]):
        row, nxt = advance[m, 0], advance[m, 1]
        for b in range(W.shape[1]):
            held = frozen and W[ACTIVE, b, 0] == 0.0
            for j in range(W.shape[2]):
                W[row, b, j] = 0.0 if held else W[nxt, b, j]


@njit(cache=True, nogil=True)
def record(W, rec, src, k, every):
    """Sample ``k // every`` into ``rec[:, k // every]`` from the workspace rows ``src`` when
    ``k % every == 0`` (:func:`finish` does it; a realism's torque path after its actuators)."""
    if k % every == 0:
        kr = k // every
        for m in range(src.size):
            row = src[m]
            for b in range(W.shape[1]):
                for j in range(W.shape[2]):
                    rec[m, kr, b, j] = W[row, b, j]


@njit(cache=True, nogil=True)
def torque_first(W, sp, mode, first, disturbed):
    """A realism's plant torque at a substep's first RK4 stage, into W[WS1]: at the tick's first
    substep (``first``) the torque path's W[FIRST] (+ the disturbance W[TAU_D]); later ones
    :func:`torque_stage`'s torque from W[U1] at the state W[V] (realism's ``_stage_input``)."""
    lag, friction = mode & 1, mode & 2
    for b in range(W.shape[1]):
        for j in range(W.shape[2]):
            if first:
                x = W[FIRST, b, j]
                if disturbed:
                    x = x + W[TAU_D, b, j]
            else:
                x = W[U1, b, j]
                if lag:
                    x = x + W[DEV, b, j] * sp[5, j]
                if friction:
                    s = W[V, b, j]
                    r = s / sp[4, j]
                    level = sp[1, j] + (sp[2, j] - sp[1, j]) * math.exp(-r * r)
                    x = x - (sp[0, j] * s + level * math.tanh(s / sp[3, j]))
            W[WS1, b, j] = x


@njit(cache=True, nogil=True)
def torque_stage(a, W, which, c, sp, mode):
    """:func:`stage` for a realism with a torque path (realism's ``_stage_with_input``, the same
    operations in its order): the next stage's state, ``a`` kept in W[A1|A2|A3], and that stage's
    plant torque into W[WS2|WS3|WS4]: W[U2] (W[U3] for the last stage) + the current loop's
    offset W[DEV] x exp(-s / T) (``sp[5]``), less the friction at the stage's velocity
    (``sp[0:5]``); ``mode``: 1 lag, 2 friction, 3 both."""
    B = W.shape[1]
    n = W.shape[2]
    vk = V if which == 0 else (V2 if which == 1 else V3)
    qo = Q2 + 2 * which
    ar = A1 + which
    u_row = U3 if which == 2 else U2
    w_row = WS2 + which
    lag, friction = mode & 1, mode & 2
    for b in range(B):
        for j in range(n):
            ak = a[b * n + j]
            W[qo, b, j] = W[Q, b, j] + c * W[vk, b, j]
            s = W[V, b, j] + c * ak
            W[qo + 1, b, j] = s
            W[ar, b, j] = ak
            x = W[u_row, b, j]
            if lag:
                x = x + W[DEV, b, j] * sp[5, j]
            if friction:
                r = s / sp[4, j]
                level = sp[1, j] + (sp[2, j] - sp[1, j]) * math.exp(-r * r)
                x = x - (sp[0, j] * s + level * math.tanh(s / sp[3, j]))
            W[w_row, b, j] = x


@njit(cache=True, nogil=True)
def stage(a, W, which, c):
    """RK4 stage ``which`` (0, 1, 2) from its acceleration ``a`` (flat): the next stage's state
    ``q + c v_k, v + c a`` into W[Q2|Q3|Q4], W[V2|V3|V4], and ``a`` kept in W[A1|A2|A3]."""
    B = W.shape[1]
    n = W.shape[2]
    vk = V if which == 0 else (V2 if which == 1 else V3)
    qo = Q2 + 2 * which
    ar = A1 + which
    for b in range(B):
        for j in range(n):
            ak = a[b * n + j]
            W[qo, b, j] = W[Q, b, j] + c * W[vk, b, j]
            W[qo + 1, b, j] = W[V, b, j] + c * ak
            W[ar, b, j] = ak


@njit(cache=True, nogil=True)
def combine(a4, W, h, q_bound, v_bound, frozen):
    """The RK4 update of W[Q], W[V] in place from the stage slopes (``a4``: the last stage's
    acceleration, flat); False if an active arm left the healthy set (NaN fails the test). With
    ``frozen``, the arms whose W[ACTIVE] is 0 are held at W[QP] with zero velocity instead."""
    B = W.shape[1]
    n = W.shape[2]
    h6 = h / 6.0
    ok = True
    for b in range(B):
        held = frozen and W[ACTIVE, b, 0] == 0.0
        for j in range(n):
            if held:
                W[Q, b, j] = W[QP, b, j]
                W[V, b, j] = 0.0
                continue
            # _rk4_kernel.combine_into's update, operand for operand.
            qn = W[Q, b, j] + h6 * (
                W[V, b, j] + 2.0 * W[V2, b, j] + 2.0 * W[V3, b, j] + W[V4, b, j]
            )
            vn = W[V, b, j] + h6 * (
                W[A1, b, j] + 2.0 * W[A2, b, j] + 2.0 * W[A3, b, j] + a4[b * n + j]
            )
            W[Q, b, j] = qn
            W[V, b, j] = vn
            if not (abs(qn) <= q_bound and abs(vn) <= v_bound):
                ok = False
    return ok


@njit(cache=True, nogil=True)
def inputs(D, Dw, ts, half_h, h, W):
    """The stage torques W[U1|U2|U3] = torque + d at ``ts``, ``ts + half_h``, ``ts + h`` of a
    substep after the first (the first's are set by :func:`finish`)."""
    _disturb(D, Dw, ts, W, U1, True)
    _disturb(D, Dw, ts + half_h, W, U2, True)
    _disturb(D, Dw, ts + h, W, U3, True)


@njit(cache=True, nogil=True)
def _disturb(D, Dw, t, W, row, plus_torque):
    """W[row] = d(t) (+ W[TAU] if ``plus_torque``) for the packed waveform ``D``: the operations
    of :meth:`armfuzzy.sim.waveforms.Waveform.__call__` in its order (terms summed left to right,
    then the joint scale, then the member scale); ``Dw`` holds each term's factor of time."""
    B = W.shape[1]
    n = W.shape[2]
    nt = int(D[0])
    stride = 4 + 2 * n
    head = 4
    for k in range(nt):
        o = head + k * stride
        kind = int(D[o])
        if kind == 1:  # sine
            Dw[k] = math.sin(D[o + 1] * (t - D[o + 2]))
        elif kind == 2:  # step
            Dw[k] = 1.0 if t >= D[o + 1] else 0.0
        elif kind == 3:  # window
            Dw[k] = 1.0 if (D[o + 1] <= t and t < D[o + 2]) else 0.0
    js = head + nt * stride
    scaled = D[2] != 0.0
    ms = js + (n if scaled else 0)
    m_len = int(D[3])
    for j in range(n):
        x = 0.0
        for k in range(nt):
            o = head + k * stride
            kind = int(D[o])
            a = D[o + 4 + j]
            if kind == 0:
                y = a
            elif kind == 1:
                y = a * Dw[k]
            elif kind == 2:
                y = a if Dw[k] != 0.0 else 0.0
            else:
                y = a if Dw[k] != 0.0 else D[o + 4 + n + j]
            x = y if k == 0 else x + y
        if scaled:
            x = x * D[js + j]
        for b in range(B):
            if m_len == 0:
                value = x
            elif m_len == 1:
                value = D[ms] * x
            else:
                value = D[ms + b] * x
            W[row, b, j] = W[TAU, b, j] + value if plus_torque else value
