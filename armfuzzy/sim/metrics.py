"""Performance indices of a result (thesis §5.6 and the ones the field compares controllers by).

Every index is a function of a :class:`~armfuzzy.sim.result.SimulationResult`; integrals are the
trapezoid rule over the recorded samples, time ``t`` [s] on axis 0, e = q_d − q [rad]. Each
returns per-joint values ``([B,] n)`` with ``per_joint=True``, else their sum over joints
(``([B,])``), except where noted.

=================  ===================================================================
ITAE               Σ_i ∫ t |e_i| dt                                    [rad s²]
IAE                Σ_i ∫ |e_i| dt                                      [rad s]
ISE                Σ_i ∫ e_i² dt                                       [rad² s]
RMSE               sqrt(mean_t e_i²), joints combined as sqrt(mean_i)  [rad]
peak error         max_t |e_i|, joints combined as max                 [rad]
settling time      last t with |e_i| > band (0 if never), max over joints  [s]
control effort     Σ_i ∫ τ_i² dt                                       [N² m² s]
chattering         Σ_i Σ_k |τ_i(t_k+1) − τ_i(t_k)| / T: total variation per second [N m/s]
energy             Σ_i ∫ |τ_i q̇_i| dt: mechanical work of the actuators          [J]
=================  ===================================================================

Actuator and joint limits (:func:`limit_report`, per joint, from ``result.limits``): peak |τ|
applied and commanded [N m], the effort limit, the fraction of samples in which the command
exceeded it (the time saturated when the plant saturates), and the fractions of samples outside
the position limits and above the velocity limit.

Thesis Table 5.2 reports ITAE under Disturbance I: SMC 10.02, FSMC 8.25, AFSMC 5.12 (its gains
are not published, so a reproduction compares orderings and ratios, not values).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..core.errors import InputError
from .result import SimulationResult

THESIS_ITAE_DISTURBANCE_1 = {"smc": 10.02, "fsmc": 8.25, "afsmc": 5.12}


def _check(result: SimulationResult) -> None:
    if not isinstance(result, SimulationResult):
        raise InputError(
            f"indices are computed from a SimulationResult (of simulate), got "
            f"{type(result).__name__}"
        )
    t, q = np.asarray(result.t), np.asarray(result.q)
    if t.ndim != 1:
        raise InputError(f"result.t must be 1-D (the sample times), got shape {t.shape}")
    if t.shape[0] < 2:
        raise InputError(
            f"indices need at least 2 samples; the result has {t.shape[0] if t.ndim else 0} "
            "(a record_every as long as the run?)"
        )
    if q.ndim not in (2, 3) or q.shape[0] != t.shape[0]:
        raise InputError(
            f"result.q has shape {q.shape}; it must be (T, n) or (T, B, n) with T = {t.shape[0]} "
            "samples of result.t"
        )
    for name in ("v", "tau"):
        if np.shape(getattr(result, name)) != q.shape:
            raise InputError(
                f"result.{name} has shape {np.shape(getattr(result, name))}, result.q {q.shape}"
            )
    if np.shape(result.diverged) != q.shape[1:-1]:
        raise InputError(
            f"result.diverged has shape {np.shape(result.diverged)}; the result's batch is "
            f"{q.shape[1:-1]}"
        )
    if not np.all(np.diff(t) > 0):
        raise InputError("result.t must increase sample by sample (time runs forward)")


def _check_error(result: SimulationResult) -> None:
    """The tracking error the indices score: recorded, and finite for every member not frozen."""
    q = np.asarray(result.q)
    if "e" not in result.signals:
        raise InputError(
            "the result records no tracking error 'e' (indices score it): run with record "
            "including 'e'"
        )
    e = np.asarray(result.signals["e"])
    healthy = ~np.broadcast_to(np.asarray(result.diverged, bool), q.shape[1:-1])
    finite = np.isfinite(e).reshape(e.shape[0], *q.shape[1:-1], -1).all(axis=(0, -1))
    if np.any(healthy & ~finite):
        raise InputError(
            "result.e has non-finite values for a member not flagged diverged: not a result "
            "of simulate (which freezes or raises on a non-finite state)"
        )


def _integrate(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.trapezoid(y, t, axis=0)


def _joints(values: np.ndarray, per_joint: bool) -> np.ndarray:
    return values if per_joint else values.sum(axis=-1)


def _time_weight(result: SimulationResult) -> np.ndarray:
    return result.t.reshape(-1, *([1] * (result.q.ndim - 1)))


def itae(result: SimulationResult, per_joint: bool = False) -> np.ndarray:
    """Integral of time-weighted absolute error [rad s²]."""
    return _joints(_integrate(_time_weight(result) * np.abs(result.e), result.t), per_joint)


def iae(result: SimulationResult, per_joint: bool = False) -> np.ndarray:
    """Integral of absolute error [rad s]."""
    return _joints(_integrate(np.abs(result.e), result.t), per_joint)


def ise(result: SimulationResult, per_joint: bool = False) -> np.ndarray:
    """Integral of squared error [rad² s]."""
    return _joints(_integrate(result.e**2, result.t), per_joint)


def rmse(result: SimulationResult, per_joint: bool = False) -> np.ndarray:
    """Root-mean-square error over the samples [rad]."""
    ms = np.mean(result.e**2, axis=0)
    return np.sqrt(ms) if per_joint else np.sqrt(ms.mean(axis=-1))


def peak_error(result: SimulationResult, per_joint: bool = False) -> np.ndarray:
    """Largest |e| [rad]."""
    peak = np.abs(result.e).max(axis=0)
    return peak if per_joint else peak.max(axis=-1)


def settling_time(
    result: SimulationResult, band: float = 0.01, per_joint: bool = False
) -> np.ndarray:
    """Time [s] after which |e| stays within ``band`` [rad] (the last sample outside it; 0 if
    none is, ``inf`` if the last sample is still outside)."""
    outside = np.abs(result.e) > band
    idx = outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0)
    times = np.where(outside.any(axis=0), result.t[np.minimum(idx + 1, outside.shape[0] - 1)], 0.0)
    times = np.where(outside[-1], np.inf, times)
    return times if per_joint else times.max(axis=-1)


def control_effort(result: SimulationResult, per_joint: bool = False) -> np.ndarray:
    """∫ τ² dt [N² m² s] (controller torque, without the disturbance)."""
    return _joints(_integrate(result.tau**2, result.t), per_joint)


def chattering(result: SimulationResult, per_joint: bool = False) -> np.ndarray:
    """Total variation of τ per second [N m/s]: large when the torque switches every tick."""
    _check(result)
    duration = result.t[-1] - result.t[0]
    tv = np.abs(np.diff(result.tau, axis=0)).sum(axis=0) / duration
    return _joints(tv, per_joint)


def energy(result: SimulationResult, per_joint: bool = False) -> np.ndarray:
    """∫ |τ q̇| dt [J]: work the actuators do, counting braking as spent."""
    return _joints(_integrate(np.abs(result.tau * result.v), result.t), per_joint)


def limit_report(result: SimulationResult) -> dict[str, np.ndarray]:
    """Per-joint limit bookkeeping ``([B,] n)`` each.

    Keys: ``peak_tau`` (applied torque) and ``peak_tau_command`` [N m], ``effort_limit`` [N m]
    (``inf`` where none), ``saturation_fraction`` (samples with |commanded τ| above the effort
    limit), ``position_violation`` and ``velocity_violation`` (fractions of samples outside the
    position limits / above the velocity limit). A result without limits raises InputError.
    """
    _check(result)
    lim = result.limits
    if lim is None:
        raise InputError("the result carries no joint limits (made by hand, not by simulate?)")
    lead = result.q.shape[1:-1]
    command = result.tau_command
    return {
        "peak_tau": np.abs(result.tau).max(axis=0),
        "peak_tau_command": np.abs(command).max(axis=0),
        "effort_limit": np.broadcast_to(lim.effort, (*lead, lim.effort.size)).copy(),
        "saturation_fraction": np.mean(np.abs(command) > lim.effort, axis=0),
        "position_violation": np.mean((result.q < lim.lower) | (result.q > lim.upper), axis=0),
        "velocity_violation": np.mean(np.abs(result.v) > lim.velocity, axis=0),
    }


def limit_verdict(result: SimulationResult) -> str | list[str]:
    """The run against the plant's limits in words: ``"within limits"``, ``"saturated 3.2 % of
    the time (joint 2 elbow)"`` (the plant clipped the command; positions and velocities
    stayed inside) or ``"violated: ..."`` naming each joint and limit left (a list for a
    batch)."""
    report = limit_report(result)
    lim = result.limits
    assert lim is not None  # limit_report refuses a result without limits
    names = result.meta.get("joint_names") if isinstance(result.meta, dict) else None
    n = result.q.shape[-1]
    names = list(names) if names is not None and len(names) == n else [f"{j + 1}" for j in range(n)]

    def one(sat, pos, vel) -> str:
        problems = []
        for j in range(n):
            if pos[j] > 0:
                problems.append(f"joint {names[j]} position {100 * pos[j]:.3g} % of the time")
            if vel[j] > 0:
                problems.append(f"joint {names[j]} velocity {100 * vel[j]:.3g} % of the time")
            if sat[j] > 0 and not lim.saturating:
                problems.append(f"joint {names[j]} effort {100 * sat[j]:.3g} % of the time")
        if problems:
            return "violated: " + "; ".join(problems)
        if lim.saturating and np.any(sat > 0):
            worst = int(np.argmax(sat))
            return f"saturated {100 * float(sat.max()):.3g} % of the time (joint {names[worst]})"
        return "within limits"

    sat, pos, vel = (
        report[k] for k in ("saturation_fraction", "position_violation", "velocity_violation")
    )
    if sat.ndim == 1:
        return one(sat, pos, vel)
    rows = (x.reshape(-1, n) for x in (sat, pos, vel))
    return [one(a, b, c) for a, b, c in zip(*rows)]


#: Every index called on a result with its defaults: a float per run, ``(B,)`` for a batch.
INDICES: dict[str, Callable[[SimulationResult], np.ndarray]] = {
    "itae": itae,
    "iae": iae,
    "ise": ise,
    "rmse": rmse,
    "peak_error": peak_error,
    "settling_time": settling_time,
    "control_effort": control_effort,
    "chattering": chattering,
    "energy": energy,
}


def compute_indices(result: SimulationResult) -> dict[str, object]:
    """All indices: totals as floats (lists for a batch), ITAE per joint and, for a result of
    :func:`~armfuzzy.sim.simulate.simulate`, the per-joint :func:`limit_report`.

    ``diverged`` (a bool, a list for a batch) flags the members the divergence guard froze; each
    of their values is NaN, never the plausible finite number their frozen samples would give
    (the index functions themselves compute over the samples as recorded). A settling time that
    never comes is ``inf``. JSON writers turn both into ``null``.
    """
    _check(result)
    _check_error(result)
    frozen = np.asarray(result.diverged, dtype=bool)
    lead = result.q.shape[1:-1]
    if frozen.shape != lead:
        frozen = np.broadcast_to(frozen, lead)

    def masked(value: np.ndarray) -> object:
        value = np.array(value, dtype=float)
        if frozen.any():
            value[frozen] = np.nan  # a member's entry: a scalar of a batch, or its joint row
        return value.tolist() if np.ndim(value) else float(value)

    out: dict[str, object] = {"diverged": frozen.tolist()}
    for name, fn in INDICES.items():
        out[name] = masked(fn(result))
    out["itae_per_joint"] = masked(itae(result, per_joint=True))
    if result.limits is not None:
        for key, value in limit_report(result).items():
            out[key] = masked(value)
        out["limit_verdict"] = limit_verdict(result)
    return out
