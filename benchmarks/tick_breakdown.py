"""Where one simulated tick goes: ``python -m benchmarks.tick_breakdown [arm] [controller]``;
``python -m benchmarks.tick_breakdown --batch B [record_every]``: a batch of B AFSMC arms against
the raw pool calls of the same ticks (``record_every`` 1000 leaves out the recording's cost: 96 MB
of fresh memory a simulated second for 1,000 arms at every tick).

Prints a Markdown table of the per-call costs (µs, CPU time, best of 15 repetitions) of the
pieces of one tick of :func:`armfuzzy.sim.simulate` -- the raw Pinocchio calls, the compiled loop's
kernels, the reference loop's reference, controller step, integration and recorder -- and the
whole tick (a simulated second / 1000) through either loop against the 1 RNEA + 4 ABA baseline.
CPU time, not wall time: on a shared machine it is the steadier measure of work done.
"""

from __future__ import annotations

import importlib
import sys
import time
import warnings

import numpy as np
import pinocchio as pin

from armfuzzy import robots
from armfuzzy.control import workspace as ws
from armfuzzy.control.controllers import make_controller
from armfuzzy.sim import _tick_kernel as _tk
from armfuzzy.sim import compiled as _compiled_loop
from armfuzzy.sim import waveforms
from armfuzzy.studies.scenarios import get_scenario

# The module (``armfuzzy.sim.simulate`` the attribute is the function).
sim = importlib.import_module("armfuzzy.sim.simulate")
engine = importlib.import_module("armfuzzy.sim.engine")


def _cpu_us(fn, calls: int = 20_000, repeat: int = 15) -> float:
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t0) / calls)
    return best * 1e6


def main(arm_name: str = "thesis", name: str = "afsmc") -> None:
    warnings.simplefilter("ignore")
    arm = robots.load(arm_name)
    n = arm.n
    sc = get_scenario("high-speed", arm)
    m, d = arm.model, arm.data
    q1, v1, z = np.full(n, 0.3), np.full(n, 0.2), np.zeros(n)
    rows = {
        "pin.rnea": _cpu_us(lambda: pin.rnea(m, d, q1, v1, z)),
        "pin.aba": _cpu_us(lambda: pin.aba(m, d, q1, v1, z)),
    }
    base = rows["pin.rnea"] + 4 * rows["pin.aba"]
    ctrl = make_controller(name, arm, sc.reference)
    q0, v0 = sc.initial_state(n)

    # The compiled tick's kernels, on a workspace like the loop's.
    law = ctrl.tick_law()
    if law is not None:
        W = np.zeros((ws.N_ROWS, 1, n))
        W[ws.Q, 0], W[ws.V, 0] = q1, v1
        ref = law.reference.tick_values(np.arange(_compiled_loop.REFERENCE_BLOCK) * 1e-3)
        a = W.reshape(ws.N_ROWS, n)[ws.A4]
        rec = np.empty((4, 10, 1, n))
        src = np.array([ws.Q, ws.V, ws.TAU, ws.E])
        effort = np.full(n, np.inf)
        args = (law.gains, law.params, 1e-3, 1e6, 1e4)
        none, none_w = waveforms.NONE_PACKED, np.empty(1)  # no disturbance
        advance = np.array(law.advance, dtype=np.int64)
        rows["compiled: control kernel (RK4 combine + law up to its RNEA)"] = _cpu_us(
            lambda: _tk.control(a, W, ref, 5, *args, True, False)
        )
        rows["compiled: finish kernel (torque, record, state)"] = _cpu_us(
            lambda: _tk.finish(
                a,
                W,
                rec,
                src,
                5,
                1,
                effort,
                False,
                law.torque,
                advance,
                False,
                none,
                none_w,
                5e-3,
                5e-4,
                1e-3,
            )  # fmt: skip
        )
        rows["compiled: stage kernel, one of three"] = _cpu_us(lambda: _tk.stage(a, W, 1, 5e-4))
        rows["compiled: reference block of 512 ticks, per tick"] = (
            _cpu_us(lambda: law.reference.tick_values(np.arange(512) * 1e-3), calls=200) / 512
        )

    # The reference loop's pieces.
    q, v = q1[None].copy(), v1[None].copy()
    state = ctrl.initial_state(0.0, q, v)
    tau, _, signals = ctrl.step(0.1, q, v, state)
    rows["reference loop: reference(t)"] = _cpu_us(lambda: ctrl.reference(0.1))
    rows["reference loop: controller.step (with its RNEA)"] = _cpu_us(
        lambda: ctrl.step(0.1, q, v, state)
    )
    aba = arm._aba_fn()
    work = tuple(np.empty((6, 1, n)))
    dist = engine.Disturbance(None, (1, n))
    one = arm._aba_one()
    one_arm = None if one is None else (*one, tuple(w[0] for w in work))
    rows["reference loop: _integrate_tick (4 ABA + RK4 kernels)"] = _cpu_us(
        lambda: engine.integrate_tick(
            aba, dist, q, v, tau, dist.zero, 0.1, 1e-3, 1, 1e6, 1e4, work, (2, 1, n), one_arm
        )
    )
    run = engine.validate(arm, ctrl, 1.0, q1, None, 1e-3, 1, 1, 1e6, 1e4, "raise", 2**30)
    rec_ref = engine.Recorder(run, n, False, signals, state, None)
    rows["reference loop: recorder.record"] = _cpu_us(
        lambda: rec_ref.record(5, 0.1, q, v, tau, dist.zero, signals, state, tau)
    )

    def tick(enabled: bool) -> float:
        _compiled_loop.ENABLED = enabled
        try:
            return _cpu_us(lambda: sim.simulate(arm, ctrl, 1.0, q0, v0), calls=1, repeat=9) / 1000
        finally:
            _compiled_loop.ENABLED = True

    compiled, reference = tick(True), tick(False)
    print(f"| {arm_name}, {name}: piece | µs |\n|---|---|")
    for key, value in rows.items():
        print(f"| {key} | {value:.2f} |")
    print(f"| **one tick, compiled loop** (a simulated second / 1000) | **{compiled:.2f}** |")
    print(f"| one tick, reference loop | {reference:.2f} |")
    print(f"| baseline: 1 RNEA + 4 ABA | {base:.2f} |")
    print(f"| ratio compiled / baseline | {compiled / base:.2f} |")
    print(f"| ratio reference loop / baseline | {reference / base:.2f} |")


def batched_afsmc(robot, arms: int):
    """An AFSMC with its own K_p, K_i per arm (``(arms, n)``) on the high-speed reference: the
    batch the batched benchmarks time."""
    rng = np.random.default_rng(1)
    n = robot.n
    gains = {"kp": rng.uniform(8, 12, (arms, n)), "ki": rng.uniform(20, 30, (arms, n))}
    return make_controller("afsmc", robot, get_scenario("high-speed", robot).reference, gains)


def pool_calls_second(robot, arms: int):
    """The raw Pinocchio calls of one simulated second of ``arms`` arms as the simulator makes
    them (1 RNEA + 4 ABA per tick through the model pool, 1000 ticks), as a callable."""
    pool = pin.ModelPool(robot.model, 1)
    x = np.asfortranarray(np.random.default_rng(1).normal(scale=0.1, size=(robot.n, arms)))
    out = np.empty((robot.n, arms), order="F")

    def second() -> None:
        for _ in range(1000):
            pin.rneaInParallel(1, pool, x, x, x)
            for _ in range(4):
                pin.abaInParallel(1, pool, x, x, x, out)

    return second


def batch(arms: int = 1000, repeat: int = 8, record_every: int = 1) -> None:
    """CPU time of one simulated second of ``arms`` AFSMC arms against the pool calls it makes
    (1 RNEA + 4 ABA per tick at that batch size), interleaved, best and median of ``repeat``;
    ``record_every`` as in :func:`armfuzzy.sim.simulate`."""
    from armfuzzy import RobotModel

    robot = RobotModel()
    ctrl = batched_afsmc(robot, arms)
    raw = pool_calls_second(robot, arms)

    def run():
        sim.simulate(robot, ctrl, 1.0, np.zeros((arms, 3)), record=("e",), record_every=every)

    every = record_every
    run()
    times: dict[str, list[float]] = {"raw": [], "simulate": []}
    for _ in range(repeat):
        for key, fn in (("raw", raw), ("simulate", run)):
            t0 = time.process_time()
            fn()
            times[key].append(time.process_time() - t0)
    r, s = np.array(times["raw"]), np.array(times["simulate"])
    print(
        f"B = {arms}, record_every = {every}: raw pool calls {1e3 * r.min():.0f} ms "
        f"(median {1e3 * np.median(r):.0f}), "
        f"simulate {1e3 * s.min():.0f} ms (median {1e3 * np.median(s):.0f}); ratio "
        f"{s.min() / r.min():.3f} (best), {np.median(s) / np.median(r):.3f} (medians)"
    )


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--batch":
        batch(
            int(sys.argv[2]) if len(sys.argv) > 2 else 1000,
            record_every=int(sys.argv[3]) if len(sys.argv) > 3 else 1,
        )
    else:
        main(*sys.argv[1:3])
