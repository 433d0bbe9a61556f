"""The ideal loop of :func:`armfuzzy.simulate` with the control law compiled: per tick, five numba
calls (:mod:`armfuzzy._tick_kernel`) around the five Pinocchio calls (one RNEA, four ABA), and
nothing else -- no controller object, no dicts, no array created per tick on one arm.

It takes the runs whose whole tick is known to the kernels: a built-in SMC, FSMC, AFSMC,
computed-torque or PID law (:meth:`tick_law` of those classes, None for subclasses that change
the law), a reference that samples its ticks exactly (:meth:`Reference.tick_values`), no
disturbance, mass schedule or payload, Pinocchio's own ABA (no mimic joints), every recorded
signal one the kernels know. Anything else -- and any run in which an arm diverges, a torque is
not finite or a fuzzy input is NaN -- takes the reference loop in :mod:`armfuzzy.simulate`,
which names the problem (the compiled run is then thrown away: its results would be identical,
its diagnostics are the reference loop's). :data:`ENABLED` False forces the reference loop; the
tests hold the two bit-identical.

A reference is a function of time: this loop evaluates it in blocks of
:data:`REFERENCE_BLOCK` ticks ahead of the tick that uses them, and again from t = 0 when it gives
way. Disturbances stay on the reference loop, so a disturbance with state of its own (a random
draw per call) is still called exactly once per stage time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from . import _tick_kernel as _tk
from ._jit import HAVE_NUMBA

if TYPE_CHECKING:  # pragma: no cover
    from .model import RobotModel
    from .simulate import State, _Recorder, _Run

#: False: every run takes the reference loop (the tests compare the two paths). Without numba
#: the kernels would be plain Python, far slower than the reference loop.
ENABLED = HAVE_NUMBA
#: Ticks of reference sampled per call of ``Reference.tick_values`` (bounded memory on long runs).
REFERENCE_BLOCK = 512

#: Workspace rows of the recorder's own arrays.
_BASE_ROWS = {"q": _tk.Q, "v": _tk.V, "tau": _tk.TAU, "tau_command": _tk.TAU_CMD}


@dataclass(frozen=True, eq=False)
class TickLaw:
    """What the compiled tick needs of a controller (built by its ``tick_law``).

    ``law``: a law code of :mod:`armfuzzy._fuzzy_kernel` (SMC, FSMC, AFSMC) or
    :mod:`armfuzzy._tick_kernel` (CTC, PID); ``gains``, ``params``: the kernel's gain block
    ``(rows, R, n)`` and parameter vector; ``rows``: recorded name -> workspace row, for every
    signal and state entry the controller reports; ``rnea_model``: the nominal model whose RNEA
    the law calls (None: no RNEA); ``reference``: the controller's reference.
    """

    law: int
    gains: np.ndarray
    params: np.ndarray
    rows: dict[str, int]
    rnea_model: RobotModel | None
    reference: object


def run(
    law: TickLaw,
    run: _Run,
    plant: RobotModel,
    recorder: _Recorder,
    state: State,
    saturating: bool,
    effort: np.ndarray,
) -> bool:
    """Run the whole simulation into ``recorder``'s arrays (rebound to one stacked block);
    False, with ``recorder`` unusable, when the run must take the reference loop instead."""
    names = recorder.recorded_names()
    rows = {**_BASE_ROWS, **law.rows}
    if (
        any(name not in rows for name in names)
        or any(buf.shape != recorder.q.shape for buf in recorder.signals.values())
        or plant._aba_one() is None
    ):
        return False
    B, n = run.q0.shape
    W = np.zeros((_tk.N_ROWS, B, n))
    W[_tk.Q], W[_tk.V] = run.q0, run.v0
    for key, row in (("int_e", _tk.S_INT), ("s_prev", _tk.S_PREV), ("sdot", _tk.S_SDOT)):
        if key in state:
            W[row] = state[key]
    rec = recorder.stack(names)
    src = np.array([rows[name] for name in names], dtype=np.int64)
    dt, n_ticks, every = run.dt, run.n_ticks, run.record_every
    substeps, h = run.substeps, run.dt / run.substeps
    half_h = 0.5 * h
    qb, vb = run.position_bound, run.velocity_bound
    code, G, P = law.law, law.gains, law.params
    effort = np.ascontiguousarray(effort, dtype=float)
    reference = law.reference
    control, finish, stage, combine = _tk.control, _tk.finish, _tk.stage, _tk.combine
    # Pinocchio on views of the workspace: 1-D rows for one arm (pin.aba/rnea return fresh
    # (n,) arrays), column-major (n, B) views for a batch (the pool writes into W).
    flat = W.reshape(_tk.N_ROWS, B * n)
    if B == 1:
        m, d = plant.model, plant.data
        q1, v1, t1 = W[_tk.Q, 0], W[_tk.V, 0], W[_tk.TAU, 0]
        stages = ((W[_tk.Q2, 0], W[_tk.V2, 0]), (W[_tk.Q3, 0], W[_tk.V3, 0]))
        q4, v4 = W[_tk.Q4, 0], W[_tk.V4, 0]
        acc1 = W[_tk.ACC, 0]
        aba = pin.aba
        if law.rnea_model is not None:
            rm, rd = law.rnea_model.model, law.rnea_model.data
        a4 = flat[_tk.A4]
        no_rnea = flat[_tk.TAU_EQ]
        ref_block = np.empty((0, 3, n))
        k0 = 0
        for k in range(n_ticks + 1):
            i = k - k0
            if i == ref_block.shape[0]:
                k0, i = k, 0
                ref_block = _reference_block(reference, k, n_ticks, dt)
            if control(a4, W, ref_block, i, G, P, h, qb, vb, k > 0) != 0:
                return False
            tau_eq = no_rnea if law.rnea_model is None else pin.rnea(rm, rd, q1, v1, acc1)
            if not finish(tau_eq, W, rec, src, k, every, effort, saturating, code):
                return False
            if k == n_ticks:
                break
            for j in range(substeps):
                stage(aba(m, d, q1, v1, t1), W, 0, half_h)
                stage(aba(m, d, *stages[0], t1), W, 1, half_h)
                stage(aba(m, d, *stages[1], t1), W, 2, h)
                a4 = aba(m, d, q4, v4, t1)
                if j < substeps - 1 and not combine(a4, W, h, qb, vb):
                    return False
    else:
        pool, threads = plant._pool(), plant.threads
        cols = {row: W[row].T for row in range(_tk.N_ROWS)}  # (n, B) views
        if law.rnea_model is not None:
            rpool, rthreads = law.rnea_model._pool(), law.rnea_model.threads
        aba_many, rnea_many = pin.abaInParallel, pin.rneaInParallel
        qT, vT, tT = cols[_tk.Q], cols[_tk.V], cols[_tk.TAU]
        stage_in = ((qT, vT), (cols[_tk.Q2], cols[_tk.V2]), (cols[_tk.Q3], cols[_tk.V3]))
        stage_out = (cols[_tk.A1], cols[_tk.A2], cols[_tk.A3])
        stage_flat = (flat[_tk.A1], flat[_tk.A2], flat[_tk.A3])
        steps = (half_h, half_h, h)
        a4, a4T = flat[_tk.A4], cols[_tk.A4]
        tau_eq, tau_eqT, accT = flat[_tk.TAU_EQ], cols[_tk.TAU_EQ], cols[_tk.ACC]
        ref_block = np.empty((0, 3, n))
        k0 = 0
        for k in range(n_ticks + 1):
            i = k - k0
            if i == ref_block.shape[0]:
                k0, i = k, 0
                ref_block = _reference_block(reference, k, n_ticks, dt)
            if control(a4, W, ref_block, i, G, P, h, qb, vb, k > 0) != 0:
                return False
            if law.rnea_model is not None:
                rnea_many(rthreads, rpool, qT, vT, accT, tau_eqT)
            if not finish(tau_eq, W, rec, src, k, every, effort, saturating, code):
                return False
            if k == n_ticks:
                break
            for j in range(substeps):
                for which in range(3):
                    aba_many(threads, pool, *stage_in[which], tT, stage_out[which])
                    stage(stage_flat[which], W, which, steps[which])
                aba_many(threads, pool, cols[_tk.Q4], cols[_tk.V4], tT, a4T)
                if j < substeps - 1 and not combine(a4, W, h, qb, vb):
                    return False
    recorder.t[:] = np.arange(recorder.n_rec) * every * dt
    return True


def _reference_block(reference, k0: int, n_ticks: int, dt: float) -> np.ndarray:
    """``(T, 3, n)``: q_d, v_d, a_d at ticks k0, k0 + 1, ... (at most :data:`REFERENCE_BLOCK`,
    none beyond ``n_ticks``), at times ``k dt`` as the reference loop computes them, exactly as
    calls of the reference would give them."""
    ticks = np.arange(k0, min(n_ticks + 1, k0 + REFERENCE_BLOCK))
    return np.ascontiguousarray(reference.tick_values(ticks * dt))
