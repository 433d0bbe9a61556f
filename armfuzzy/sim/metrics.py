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

Prismatic joints are in m (errors), N (forces): an arm with both kinds never sums across them.
On such an arm every index but energy [J] takes ``unit="rad"`` (its revolute joints) or
``unit="m"`` (its prismatic ones) and refuses to combine both; :func:`compute_indices` gives
the revolute totals under the plain names and the prismatic ones as ``NAME_m`` (ITAE in m s²,
control effort in N² s, chattering in N/s).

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


#: The two joint units.
UNITS = ("rad", "m")


def joint_units(result: SimulationResult) -> tuple[str, ...]:
    """``"rad"`` or ``"m"`` per joint of the run's plant (all ``"rad"`` when not recorded)."""
    n = result.q.shape[-1]
    units = getattr(result.limits, "units", None) if result.limits is not None else None
    return tuple(units) if units is not None and len(units) == n else ("rad",) * n


def _selection(result: SimulationResult, unit: str | None, index: str) -> np.ndarray | None:
    """The joints an index combines: None for all of them (one unit on the arm)."""
    units = joint_units(result)
    if unit is None:
        if len(set(units)) > 1:
            prismatic = [j + 1 for j, u in enumerate(units) if u == "m"]
            raise InputError(
                f"{index}: the arm has revolute (rad) and prismatic (m) joints (prismatic: "
                f"{prismatic}); their values are not summed: pass unit='rad' or unit='m', "
                "or per_joint=True"
            )
        return None
    if unit not in UNITS:
        raise InputError(f"{index}: unit must be 'rad' or 'm', got {unit!r}")
    mask = np.array([u == unit for u in units])
    if not mask.any():
        raise InputError(f"{index}: the arm has no joint in {unit}")
    return mask


def _subset(values: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    return values if mask is None else values[..., mask]


def _joints(
    values: np.ndarray, per_joint: bool, result: SimulationResult, unit: str | None, index: str
) -> np.ndarray:
    if per_joint:
        return values
    return _subset(values, _selection(result, unit, index)).sum(axis=-1)


def _time_weight(result: SimulationResult) -> np.ndarray:
    return result.t.reshape(-1, *([1] * (result.q.ndim - 1)))


def itae(result: SimulationResult, per_joint: bool = False, unit: str | None = None) -> np.ndarray:
    """Integral of time-weighted absolute error [rad s²] (m s² over prismatic joints)."""
    values = _integrate(_time_weight(result) * np.abs(result.e), result.t)
    return _joints(values, per_joint, result, unit, "itae")


def iae(result: SimulationResult, per_joint: bool = False, unit: str | None = None) -> np.ndarray:
    """Integral of absolute error [rad s] (m s)."""
    return _joints(_integrate(np.abs(result.e), result.t), per_joint, result, unit, "iae")


def ise(result: SimulationResult, per_joint: bool = False, unit: str | None = None) -> np.ndarray:
    """Integral of squared error [rad² s] (m² s)."""
    return _joints(_integrate(result.e**2, result.t), per_joint, result, unit, "ise")


def rmse(result: SimulationResult, per_joint: bool = False, unit: str | None = None) -> np.ndarray:
    """Root-mean-square error over the samples [rad] (m)."""
    ms = np.mean(result.e**2, axis=0)
    if per_joint:
        return np.sqrt(ms)
    return np.sqrt(_subset(ms, _selection(result, unit, "rmse")).mean(axis=-1))


def peak_error(
    result: SimulationResult, per_joint: bool = False, unit: str | None = None
) -> np.ndarray:
    """Largest |e| [rad] (m)."""
    peak = np.abs(result.e).max(axis=0)
    return peak if per_joint else _subset(peak, _selection(result, unit, "peak_error")).max(-1)


def settling_time(
    result: SimulationResult,
    band: float = 0.01,
    per_joint: bool = False,
    unit: str | None = None,
) -> np.ndarray:
    """Time [s] after which |e| stays within ``band`` [rad or m] (the last sample outside it;
    0 if none is, ``inf`` if the last sample is still outside)."""
    outside = np.abs(result.e) > band
    idx = outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0)
    times = np.where(outside.any(axis=0), result.t[np.minimum(idx + 1, outside.shape[0] - 1)], 0.0)
    times = np.where(outside[-1], np.inf, times)
    if per_joint:
        return times
    return _subset(times, _selection(result, unit, "settling_time")).max(axis=-1)


def control_effort(
    result: SimulationResult, per_joint: bool = False, unit: str | None = None
) -> np.ndarray:
    """∫ τ² dt [N² m² s] (N² s over prismatic joints; the controller's torque, without the
    disturbance)."""
    return _joints(_integrate(result.tau**2, result.t), per_joint, result, unit, "control_effort")


def chattering(
    result: SimulationResult, per_joint: bool = False, unit: str | None = None
) -> np.ndarray:
    """Total variation of τ per second [N m/s] (N/s): large when the torque switches every
    tick."""
    _check(result)
    duration = result.t[-1] - result.t[0]
    tv = np.abs(np.diff(result.tau, axis=0)).sum(axis=0) / duration
    return _joints(tv, per_joint, result, unit, "chattering")


def energy(
    result: SimulationResult, per_joint: bool = False, unit: str | None = None
) -> np.ndarray:
    """∫ |τ q̇| dt [J]: work the actuators do, counting braking as spent (joules on every
    joint: revolute and prismatic work add; ``unit`` restricts it to one kind)."""
    values = _integrate(np.abs(result.tau * result.v), result.t)
    if per_joint:
        return values
    mask = None if unit is None else _selection(result, unit, "energy")
    return _subset(values, mask).sum(axis=-1)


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


def limit_verdict(
    result: SimulationResult, report: dict[str, np.ndarray] | None = None
) -> str | list[str]:
    """The run against the plant's limits in words: ``"within limits"``, ``"saturated 3.2 % of
    the time (joint 2)"`` (the plant clipped the command; positions and velocities stayed
    inside) or ``"violated: ..."`` naming each joint (numbered from 1) and limit left, and the
    saturation if any (a list for a batch). ``report``: the run's :func:`limit_report`, where
    already computed."""
    report = limit_report(result) if report is None else report
    lim = result.limits
    assert lim is not None  # limit_report refuses a result without limits
    n = result.q.shape[-1]

    def one(sat, pos, vel) -> str:
        problems = []
        for j in range(n):
            if pos[j] > 0:
                problems.append(f"joint {j + 1} position {100 * pos[j]:.3g} % of the time")
            if vel[j] > 0:
                problems.append(f"joint {j + 1} velocity {100 * vel[j]:.3g} % of the time")
            if sat[j] > 0 and not lim.saturating:
                problems.append(f"joint {j + 1} effort {100 * sat[j]:.3g} % of the time")
        if problems:
            if lim.saturating and np.any(sat > 0):
                problems.append(f"saturated {100 * float(sat.max()):.3g} % of the time")
            return "violated: " + "; ".join(problems)
        if lim.saturating and np.any(sat > 0):
            worst = int(np.argmax(sat)) + 1
            return f"saturated {100 * float(sat.max()):.3g} % of the time (joint {worst})"
        return "within limits"

    sat, pos, vel = (
        report[k] for k in ("saturation_fraction", "position_violation", "velocity_violation")
    )
    if sat.ndim == 1:
        return one(sat, pos, vel)
    rows = (x.reshape(-1, n) for x in (sat, pos, vel))
    return [one(a, b, c) for a, b, c in zip(*rows)]


#: Every index called on a result with its defaults: a float per run, ``(B,)`` for a batch.
INDICES: dict[str, Callable[..., np.ndarray]] = {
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


def index(result: SimulationResult, name: str) -> np.ndarray:
    """The total :data:`INDICES` ``name`` of a run, ``([B,])``: over every joint of a
    one-unit arm; on an arm with revolute and prismatic joints over the revolute ones, and
    ``NAME_m`` over the prismatic ones (energy, in J, over all)."""
    unit = None
    if name.endswith("_m") and name[:-2] in INDICES:
        name, unit = name[:-2], "m"
    if name not in INDICES:
        raise InputError(f"unknown index {name!r}; indices: {', '.join(INDICES)}")
    if unit is None and name != "energy" and len(set(joint_units(result))) > 1:
        unit = "rad"
    return INDICES[name](result, unit=unit)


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
    mixed = len(set(joint_units(result))) > 1
    for name in INDICES:
        out[name] = masked(index(result, name))
        if mixed and name != "energy":
            out[f"{name}_m"] = masked(index(result, f"{name}_m"))
    out["itae_per_joint"] = masked(itae(result, per_joint=True))
    if result.limits is not None:
        report = limit_report(result)
        for key, value in report.items():
            out[key] = masked(value)
        out["limit_verdict"] = limit_verdict(result, report)
    return out
