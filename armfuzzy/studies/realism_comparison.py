"""Every controller on one scenario, on the ideal plant and under realism (a batch of seeds): the
comparison table of :func:`compare_under_realism` and what it is computed from."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..control.controllers import make_controller
from ..core.errors import ArmfuzzyWarning, InputError
from ..core.validation import short_repr
from ..sim import metrics
from ..sim.simulate import simulate
from .scenarios import get_scenario

if TYPE_CHECKING:  # pragma: no cover
    from ..robot.model import RobotModel

#: The indices the comparison under realism reports, with their units.
COMPARISON_INDICES = {
    "itae": "rad s^2",
    "chattering": "N m/s",
    "energy": "J",
    "time_saturated": "s",
}


@dataclass(frozen=True, eq=False)
class RealismComparison:
    """Every controller on one scenario, ideal plant vs realistic plant (a batch of seeds).

    Attributes
    ----------
    scenario : str
        The realistic scenario's name (its ideal twin has the same reference, duration and
        disturbance, without ``realism``).
    seeds : tuple of int
        The noise seeds of the realistic batch.
    rows : list of dict
        One per controller: ``controller``, and for each index of
        :data:`COMPARISON_INDICES` ``{index}_ideal``, ``{index}_realistic`` (mean over the seeds),
        ``{index}_realistic_std`` (their standard deviation) and ``{index}_ratio``
        (realistic / ideal; None where the ideal value is 0).
    ideal : dict of str to SimulationResult
        The ideal run of each controller.
    realistic : dict of str to SimulationResult
        The batched realistic run of each controller (batch axis = seeds).
    """

    scenario: str
    seeds: tuple[int, ...]
    rows: list[dict]
    ideal: dict
    realistic: dict

    def to_markdown(self) -> str:
        """The table as GitHub markdown: each index ideal | realistic (mean ± std) | ratio."""
        head = ["controller"]
        for name, unit in COMPARISON_INDICES.items():
            head += [f"{name} ideal [{unit}]", f"{name} realistic", "ratio"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for row in self.rows:
            cells = [row["controller"].upper()]
            for name in COMPARISON_INDICES:
                ratio = row[f"{name}_ratio"]
                cells += [
                    f"{row[f'{name}_ideal']:.4g}",
                    f"{row[f'{name}_realistic']:.4g} ± {row[f'{name}_realistic_std']:.2g}",
                    "-" if ratio is None else f"{ratio:.3g}",
                ]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        lines.append(
            f"Scenario {self.scenario}; realistic = mean ± std over {len(self.seeds)} noise "
            f"seeds {list(self.seeds)}; time_saturated = the total time the most saturated "
            "joint's command is above its effort limit."
        )
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict:
        """The table as plain data (for JSON)."""
        return {"scenario": self.scenario, "seeds": list(self.seeds), "rows": self.rows}


def _indices(res) -> dict[str, np.ndarray]:

    duration = float(res.t[-1] - res.t[0])
    saturated = metrics.limit_report(res)["saturation_fraction"].max(axis=-1) * duration
    return {
        "itae": metrics.index(res, "itae"),
        "chattering": metrics.index(res, "chattering"),
        "energy": metrics.energy(res),
        "time_saturated": saturated,
    }


def compare_under_realism(
    robot: RobotModel | None = None,
    seeds: Sequence[int] = (0, 1, 2, 3),
    *,
    controllers: Sequence[str] | None = None,
    duration: float | None = None,
    gains: dict | None = None,
    dt: float = 1e-3,
) -> RealismComparison:
    """The thesis comparison re-run under realism: every controller on the robot's
    ``realistic`` scenario (one batched simulation of all ``seeds`` per controller) beside the
    same scenario on the ideal plant.

    Measured on the thesis arm (default gains, 6 s, seeds 0-3; ``armfuzzy reproduce`` writes
    the table as ``realism_table.md``): the fuzzy controllers' torque is no longer smooth. With
    perfect sensors FSMC and AFSMC chatter ~900x less than SMC (3.8e4 vs 3.4e7 N m/s); under
    realism the velocity they switch on is a filtered difference of noisy encoder counts, and
    their chattering rises ~40-60x (to 1.6e6-2.4e6 N m/s) while SMC's falls ~8x (4.1e6: the
    2 ms current loop cannot follow a sign law switching every tick), leaving a 1.7-2.6x, not
    a 900x, advantage. ITAE rises ~10x for FSMC/AFSMC (2.1e-3 -> 2.2e-2 to 2.6e-2 rad s²), only
    ~1.5x for SMC (3.4e-2 -> 5.2e-2), whose error was already set by its switching; AFSMC
    stays the best sliding controller. (Means over the 4 seeds; ITAE, chattering and energy
    vary by less than 2 % between seeds.)
    ``time_saturated`` on the thesis arm counts commands above its placeholder 10 kN m limit,
    which the plant does not clip.

    Parameters
    ----------
    robot : RobotModel, optional
        The arm (default: the thesis arm); the controllers' model and the plant.
    seeds : sequence of int
        Noise seeds, simulated together as one batch per controller.
    controllers : sequence of str, optional
        Registered controller names (default: SMC, FSMC, AFSMC, ASMC, PID, CTC).
    duration : float s, optional
        Shorter runs (default: the scenario's).
    gains : dict of str to dict, optional
        Gains per controller name (defaults otherwise).
    dt : float s
        Control period.

    Returns
    -------
    RealismComparison
        ``.rows`` (a tidy table), ``.to_markdown()``, ``.to_dict()``, the results; draw it with
        :func:`plot_realism_torques`.

    Examples
    --------
    >>> cmp = compare_under_realism(seeds=range(4))          # doctest: +SKIP
    >>> print(cmp.to_markdown()); plot_realism_torques(cmp, "torques.png")  # doctest: +SKIP
    """
    from ..robot.model import RobotModel as _RobotModel

    robot = robot if robot is not None else _RobotModel()
    seeds = tuple(seeds)
    bad = [s for s in seeds if not isinstance(s, int | np.integer) or isinstance(s, bool) or s < 0]
    if bad or not seeds:
        raise InputError(
            f"seeds must be a non-empty sequence of ints >= 0, got {short_repr(list(seeds))}"
        )
    seeds = tuple(int(s) for s in seeds)
    controllers = tuple(controllers or ("smc", "fsmc", "afsmc", "asmc", "pid", "ctc"))
    sc = get_scenario("realistic", robot)
    if duration is not None:
        sc = sc.with_(duration=duration)
    assert sc.realism is not None
    q0, v0 = sc.initial_state(robot.n)
    B = len(seeds)
    common: dict[str, Any] = {
        "dt": dt,
        "disturbance": sc.disturbance,
        "mass_scale": sc.mass_scale,
        "record": ("e",),
    }
    rows, ideal, realistic = [], {}, {}
    for name in controllers:
        g = (gains or {}).get(name)
        with warnings.catch_warnings():
            # The limit warnings would repeat per controller; time_saturated reports them.
            warnings.simplefilter("ignore", ArmfuzzyWarning)
            ctrl = make_controller(name, robot, sc.reference, g, dt=dt)
            ideal[name] = simulate(robot, ctrl, sc.duration, q0, v0, **common)
            ctrl = make_controller(name, robot, sc.reference, g, dt=dt)
            realistic[name] = simulate(
                robot,
                ctrl,
                sc.duration,
                np.tile(q0, (B, 1)),
                np.tile(v0, (B, 1)),
                realism=sc.realism.with_(seed=list(seeds)),
                on_diverge="freeze",
                **common,
            )
        row: dict = {"controller": name}
        ind_i, ind_r = _indices(ideal[name]), _indices(realistic[name])
        for key in COMPARISON_INDICES:
            base = float(ind_i[key])
            vals = np.asarray(ind_r[key], dtype=float)
            mean = float(vals.mean())
            row[f"{key}_ideal"] = base
            row[f"{key}_realistic"] = mean
            row[f"{key}_realistic_std"] = float(vals.std())
            row[f"{key}_ratio"] = mean / base if base != 0 else None
        row["diverged"] = int(np.sum(realistic[name].diverged))
        rows.append(row)
    return RealismComparison(sc.name, seeds, rows, ideal, realistic)
