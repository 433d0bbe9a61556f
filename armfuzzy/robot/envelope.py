"""The arm's working envelope, sized from its model and limits: a home configuration that holds
against gravity, the effective inertia each joint sees, and the acceleration one control tick of
switching torque may give it. Scenario sizing (:mod:`armfuzzy.studies.scenarios`) and the
controllers' ``robot`` preset (:mod:`armfuzzy.control.sizing`) both start from these.
"""

from __future__ import annotations

import numpy as np

MAX_AMPLITUDE = 1.0  # rad: the thesis's swing about its profiles' midpoint
HALF_BOUNDED_MARGIN = 0.2  # rad: margin to the one bound of a joint bounded on one side
#: Fraction of an effort limit above which the plain home pose is moved (see ``_less_gravity``).
HOME_GRAVITY_FRACTION = 0.5
#: rad/s: the largest speed step one control tick of a joint's switching torque may cause,
#: and the fraction of the velocity limit that caps it (see :func:`usable_acceleration`).
TICK_SPEED = 0.35
TICK_SPEED_FRACTION = 0.1


def home_configuration(robot) -> np.ndarray:
    """A valid home configuration inside the position limits [rad], ``(n,)``.

    The middle of each joint's range where both limits are finite, 0 where neither is; for a
    joint bounded on one side only, 0 if that is at least 1.2 rad (``MAX_AMPLITUDE +
    HALF_BOUNDED_MARGIN``) inside the bound, else 1.2 rad inside it. Where holding that pose
    against gravity takes more than half of some joint's effort limit, joints are moved one at
    a time to lower the largest gravity-to-effort ratio (the Talos arm; not the UR5 or Panda).

    Parameters
    ----------
    robot : RobotModel
        Or any object with ``position_lower`` and ``position_upper`` (``(n,)``, ±inf where
        undeclared).
    """
    lo = np.asarray(robot.position_lower, dtype=float)
    hi = np.asarray(robot.position_upper, dtype=float)
    room = MAX_AMPLITUDE + HALF_BOUNDED_MARGIN
    home = np.zeros(lo.shape)
    both = np.isfinite(lo) & np.isfinite(hi)
    home[both] = 0.5 * (lo[both] + hi[both])
    only_lo = np.isfinite(lo) & ~np.isfinite(hi)
    home[only_lo] = np.maximum(0.0, lo[only_lo] + room)
    only_hi = ~np.isfinite(lo) & np.isfinite(hi)
    home[only_hi] = np.minimum(0.0, hi[only_hi] - room)
    return _less_gravity(robot, home, lo, hi)


def _gravity_load(robot, q: np.ndarray) -> float:
    return float(np.max(np.abs(robot.gravity(q)) / robot.effort_limit))


def _less_gravity(robot, home: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Where holding ``home`` against gravity takes more than HOME_GRAVITY_FRACTION of some
    joint's effort limit (the Talos arm's mid-range pose needs 97 % of its shoulder's), move
    joints one at a time to the candidate (0, or a quarter or three quarters into the range)
    that lowers the largest gravity-to-effort ratio; other arms keep the plain home."""
    if not hasattr(robot, "gravity") or not np.isfinite(robot.effort_limit).any():
        return home
    best = home.copy()
    load = _gravity_load(robot, best)
    if load <= HOME_GRAVITY_FRACTION:
        return home
    span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
    for _ in range(2):
        for j in range(home.size):
            candidates = [0.0] if span[j] == 0 else [lo[j] + 0.25 * span[j], lo[j] + 0.75 * span[j]]
            if span[j] > 0 and lo[j] + 0.1 * span[j] <= 0.0 <= hi[j] - 0.1 * span[j]:
                candidates.append(0.0)
            for value in candidates:
                trial = best.copy()
                trial[j] = value
                trial_load = _gravity_load(robot, trial)
                if trial_load < load - 1e-9:
                    best, load = trial, trial_load
    return best


def effective_inertia(masses) -> np.ndarray:
    """The smallest effective inertia 1 / (M⁻¹)ᵢᵢ of each joint over mass matrices ``(n, n)``
    [kg m²]: what joint i sees while the other joints move freely.

    Parameters
    ----------
    masses : sequence of (n, n) kg m²
        M(q) at the configurations to consider.
    """
    return np.min([1.0 / np.diag(np.linalg.inv(m)) for m in masses], axis=0)


def usable_acceleration(velocity_limit: np.ndarray, dt: float = 1e-3) -> np.ndarray:
    """The largest acceleration [rad/s²] a joint's usable torque may give its effective inertia,
    per joint: two ticks' worth of the per-tick speed step min(0.35 rad/s, 10 % of the velocity
    limit) — 700 rad/s² at dt = 1 ms for a joint rated 3.5 rad/s or faster (see
    ``_effort_rating`` and :mod:`armfuzzy.control.sizing`).

    Parameters
    ----------
    velocity_limit : (n,) rad/s
        ``inf`` where none is declared.
    dt : float s
        Control period.
    """
    step = np.minimum(TICK_SPEED, TICK_SPEED_FRACTION * np.asarray(velocity_limit, dtype=float))
    return 2.0 * step / dt


#: Share of each joint's effort limit that a tool payload's own gravity torque may take at the
#: arm's working configurations, in the derived rating (:func:`rated_payload`).
PAYLOAD_EFFORT_FRACTION = 0.25


def rated_payload(robot, configurations=None) -> float:
    """The tool payload [kg] the arm is rated for: the robot's declared ``payload_rating``, else
    the largest point mass at the tool frame whose gravity torque alone is at most
    :data:`PAYLOAD_EFFORT_FRACTION` of every joint's effort limit at ``configurations``
    (default: the home configuration and home ± the scenarios' swing room), leaving the rest for
    the arm's own weight and its motion, and at most half the arm's moving mass (a placeholder
    effort limit, as finger_edu's 1000 N m, would otherwise rate a finger for 168 kg). Derived
    (``tests/test_arms.py``): Panda 2.1 kg (its datasheet: 3), UR5 4.7 (5), UR10 6.7 (10),
    xArm7 1.8 (3.5) — the presets declare their datasheet values. 0 where no joint declares an
    effort limit, or the tool is fixed to the base.

    Parameters
    ----------
    robot : RobotModel
    configurations : (k, n) rad, optional
    """
    declared = getattr(robot, "payload_rating", None)
    if declared is not None:
        return float(declared)
    effort = np.asarray(robot.effort_limit, dtype=float)
    if not np.isfinite(effort).any():
        return 0.0
    if robot.model.frames[robot.tool_frame_id].parentJoint == 0:
        return 0.0  # a tool fixed to the base: nothing it carries loads a joint
    if configurations is None:
        home = home_configuration(robot)
        room = swing_room(robot)
        configurations = [home, home + room, home - room]
    carrying = robot.with_point_mass(robot.tool_frame, 1.0)  # per kg: gravity is linear in it
    per_kg = np.max(
        [np.abs(carrying.gravity(q) - robot.gravity(q)) for q in configurations], axis=0
    )
    bounded = np.isfinite(effort) & (per_kg > 1e-12)
    if not bounded.any():
        return 0.0
    rating = float(np.min(PAYLOAD_EFFORT_FRACTION * effort[bounded] / per_kg[bounded]))
    return min(rating, 0.5 * float(np.sum(robot.link_masses)))


#: Fraction of a joint's range kept clear at each end by the sized scenarios.
POSITION_MARGIN = 0.10


def swing_room(robot) -> np.ndarray:
    """Per-joint amplitude about home that keeps the margin to every limit [rad]: the swing
    the sized scenarios give each joint (at most MAX_AMPLITUDE)."""
    lo = np.asarray(robot.position_lower, dtype=float)
    hi = np.asarray(robot.position_upper, dtype=float)
    home = home_configuration(robot)
    both = np.isfinite(lo) & np.isfinite(hi)
    with np.errstate(invalid="ignore"):
        span = hi - lo
    room = np.full(lo.shape, np.inf)
    # From home to the nearer limit, less the margin (home is mid-range unless gravity moved it).
    near = np.minimum(home - lo, hi - home)
    room[both] = near[both] - POSITION_MARGIN * span[both]
    one = np.isfinite(lo) ^ np.isfinite(hi)
    gap = np.where(np.isfinite(lo), home - lo, hi - home)
    room[one] = gap[one] - HALF_BOUNDED_MARGIN
    return np.clip(np.minimum(room, MAX_AMPLITUDE), 0.0, None)
