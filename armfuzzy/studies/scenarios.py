"""Scenarios as data: reference, duration, initial state, disturbance, plant changes.

Every scenario is defined for any robot: :func:`scenarios_for` (``robot`` → dict of all seven) and
:func:`get_scenario` (one by name). :data:`THESIS_SCENARIOS` are the five the thesis runs (what
its reproduction iterates); :data:`SCENARIOS` adds ``rest-to-rest`` and ``realistic`` (what the
CLI offers) and any scenario registered with :func:`register_scenario` (one catalogue,
:data:`SCENARIO_REGISTRY`, for the thesis arm and every other).

``realistic`` (every robot with a model; a thesis-like int arm only for 3 joints) is
``disturbance-1`` on a plant with friction, actuator dynamics, a quantised and noisy encoder, an
estimated velocity and a 1 ms delay (:mod:`armfuzzy.sim.realism`), at the documented plausible
values
of :func:`realistic_effects`, sized from the robot; the noise seed is
``scenario.realism.seed`` (``sc.with_(realism=sc.realism.with_(seed=N))``).

On the thesis arm (``robot.is_thesis_arm``, or an ``int`` number of joints) the five thesis
scenarios are exactly the thesis's:

=================  =====================================================================
high-speed         q_d = 1 − cos(πt), 6 s, q(0) = 0 (thesis §5.2)
pick-and-place     q_d = 1 + tanh(10 cos(0.25 t)), 12 s, q(0) = 0: starts ~2 rad off (§5.3)
disturbance-1      high-speed + τ_d = 20 + 20 sin(20(t−1)) + 30 sin(10(t−0.5))
                   + 20 u(t−0.5) + 20 u(t−1) N m on every joint (§5.4, Fig. 5.20)
disturbance-2      high-speed + τ_d = 30 N m on every joint for 2 ≤ t < 4 s (Fig. 5.21)
payload            high-speed; plant masses × 1.5 for 2 ≤ t < 4 s, controller nominal (Fig. 5.22)
rest-to-rest       as on other arms (below): 0 → 1 → −1 → 0 rad, 1 s segments (the thesis
                   URDF's 100 rad/s limit never sets the pace), + 1 s hold: 4 s
=================  =====================================================================

The thesis does not say which reference its robustness runs use; armfuzzy uses the high-speed
one, and :func:`robustness` builds the same scenarios on any other reference.

On any other arm the scenarios are sized from the robot's limits (per joint j; constants in
capitals are module attributes):

- **Home** ``q_home`` (:func:`home_configuration`): the middle of a joint's range where both
  limits are finite; 0 for an unbounded joint; for a joint bounded on one side only, 0 if that
  leaves ``MAX_AMPLITUDE + HALF_BOUNDED_MARGIN`` (1.2 rad) to the bound, else that far from it.
- **Room** ``A_pos,j = min(MAX_AMPLITUDE, half-range − margin)`` with margin =
  ``POSITION_MARGIN`` (10 %) of the range, so every reference stays in the middle 80 % of each
  range (MAX_AMPLITUDE = 1 rad is the thesis's amplitude about its profiles' midpoint).
- **Speed**: the thesis profiles keep their shape about ``q_home``; the amplitude is
  ``A_j = min(A_pos,j, VELOCITY_FRACTION · v_max,j / r)``, where r is the profile's peak rate
  per rad (π for high-speed, 2.5 for pick-and-place), so every joint peaks at no more than 50 %
  of its velocity limit at the thesis's durations. Only if that would shrink a joint below
  ``min(A_pos,j, MIN_AMPLITUDE)`` (0.25 rad) is time stretched instead, by the smallest factor
  s >= 1 that lets it have that amplitude (duration × s, rounded up to a multiple of
  ``DURATION_STEP`` = 0.1 s so a run is a whole number of control periods; velocities / s).

=================  =====================================================================
high-speed         q_d = q_home − A cos(πt/s), 6 s·s; starts at rest on it:
                   q(0) = q_home − A, v(0) = 0
pick-and-place     q_d = q_home + A tanh(10 cos(0.25 t/s)), 12 s·s; q(0) = q_d(0) − 0.1 A, at
                   rest: a reaching phase of a tenth of the swing (REACHING_FRACTION; the
                   thesis's 2 rad step is more than a real arm's velocity and effort limits let
                   any controller close without leaving them)
disturbance-1      high-speed + the thesis's Disturbance I waveform (in seconds, not
                   stretched) scaled per joint so its peak, 97.996 N m in the thesis
                   (:data:`DISTURBANCE_1_PEAK`), is DISTURBANCE_FRACTION = 10 % of the
                   joint's effort limit
disturbance-2      high-speed + a step of 10 % of each joint's effort limit for
                   T/3 ≤ t < 2T/3 (the thesis's 2–4 s of 6 s)
payload            high-speed; plant masses × 1.5 for T/3 ≤ t < 2T/3
rest-to-rest       :class:`~armfuzzy.control.trajectories.MinimumJerkReference` through q_home →
                   q_home + A_pos → q_home − A_pos → q_home, each segment timed so the
                   slowest joint peaks at 50 % of its velocity limit (at least 1 s), then
                   a hold of at least 1 s (the total rounded up to a multiple of 0.1 s);
                   q(0) = q_home
=================  =====================================================================

Where a joint declares no effort limit the disturbances use a stand-in rating:
``2 max |g_j(q)| + M_jj(q_home) · 10 rad/s²`` over q ∈ {q_home, q_home ± A_pos} (twice its
largest gravity torque at the extremes of the motions plus what accelerates its own inertia at
10 rad/s²).

For example, the UR5 (3.15 rad/s and 150 N m on joints 1–3, 3.2 rad/s and 28 N m on the
wrists): q_home = 0; high-speed A = 0.501/0.509 rad and pick-and-place A = 0.63/0.64 rad, both at
the thesis's durations and 50 % of the velocity limits; rest-to-rest ±1 rad in segments of
1.19, 2.38, 1.19 s (5.8 s in all); disturbance peaks (15, 15, 10.0, 2.8, 2.8, 1.0) N m (the elbow
and the last wrist capped by their inertia, :func:`usable_acceleration`). The Panda
(2.175/2.61 rad/s, 87/12 N m): q_home = (0, 0, 0, −1.571, 0, 1.868, 0) (q = 0 is outside joint
4's range); high-speed A = 0.346/0.415 rad, pick-and-place 0.435/0.522 rad; rest-to-rest ±1 rad
in 1.72, 3.45, 1.72 s (7.9 s); disturbance peaks (1.6, 8.7, 1.6, 5.6, 0.8, 1.2, 0.26) N m. An
ideal controller (inverse dynamics) needs at most 75 % of either arm's effort limits in any of
them (shoulder lift, payload window). Uncapped, 10 % of the effort limit would be much more, for
its inertia, on a light distal joint (UR5 wrist 3: 2.8 N m on 0.017 kg m², ~160 rad/s²) than on
a shoulder (~4 rad/s²).

A payload as a body (a point mass on a frame) is not part of any built-in scenario; add one with
:func:`with_tool_payload` or ``scenario.with_(payload=Payload(robot.tool_frame, 2.0))``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..control.trajectories import (
    HIGH_SPEED_PEAK_RATE,
    PICK_AND_PLACE_PEAK_RATE,
    MinimumJerkReference,
    Reference,
    ShapedProfile,
    high_speed,
    high_speed_profile,
    pick_and_place,
    pick_and_place_profile,
)
from ..core.errors import InputError
from ..core.validation import choice, positive_float, positive_int
from ..robot.envelope import (  # noqa: F401 - re-exported: the scenarios' sizing names
    HALF_BOUNDED_MARGIN,
    HOME_GRAVITY_FRACTION,
    MAX_AMPLITUDE,
    POSITION_MARGIN,
    TICK_SPEED,
    TICK_SPEED_FRACTION,
    effective_inertia,
    home_configuration,
    swing_room,
    usable_acceleration,
)
from ..robot.payload import Payload
from ..sim import waveforms as wf
from ..sim.feasibility import Feasibility, check_feasibility
from ..sim.realism import (
    Actuator,
    Delay,
    Encoder,
    JointFriction,
    Realism,
    SensorNoise,
    VelocityEstimator,
)

#: The five thesis scenarios, in the thesis's order (what the thesis reproduction iterates).
#: Initial offset of pick-and-place on other arms, as a fraction of its swing amplitude A.
REACHING_FRACTION = 0.1

THESIS_SCENARIOS = ("high-speed", "pick-and-place", "disturbance-1", "disturbance-2", "payload")
#: The built-in scenarios (:data:`SCENARIOS` adds those a user registers).
BUILTIN_SCENARIOS = (*THESIS_SCENARIOS, "rest-to-rest", "realistic")

#: Sizing rules for arms other than the thesis arm (see the module docstring).
VELOCITY_FRACTION = 0.5  # peak reference speed / velocity limit
MIN_AMPLITUDE = 0.25  # rad: below this, time is stretched rather than the swing shrunk
DISTURBANCE_FRACTION = 0.10  # disturbance peak / effort limit
REST_TO_REST_MIN_SEGMENT = 1.0  # s
REST_TO_REST_HOLD = 1.0  # s, at least, held at the last waypoint
DURATION_STEP = 0.1  # s: sized durations are rounded up to a multiple of this
#: Peak of the thesis's Disturbance I [N m] (reached at t ≈ 1.993 s and every 0.2π s after).
DISTURBANCE_1_PEAK = 97.99632892990131
_STAND_IN_ACCELERATION = 10.0  # rad/s², for joints without an effort limit


@dataclass(frozen=True)
class Scenario:
    """A closed-loop experiment.

    Attributes
    ----------
    name : str
    reference : Reference
    duration : float s
    q0, v0 : (n,) rad, rad/s, or None for zeros
    disturbance : callable ``t -> scalar or (n,)`` N m added at the plant joints (a scalar acts on
        every joint), or None
    mass_scale : callable ``t -> scalar or (n,)`` plant inertia scale, or None
    description : str
    realism : Realism or None
        Friction, actuators, sensors and delay of the plant (:mod:`armfuzzy.sim.realism`); None:
        the ideal plant (every scenario but ``realistic``).
    payload : Payload or None
        A point mass carried by the plant (never by the controller's nominal model) on a frame
        for a time window, or None (every built-in scenario). For example a 2 kg tool::

            sc = get_scenario("disturbance-1", robot)
            sc = sc.with_(payload=Payload(robot.tool_frame, 2.0))   # or:
            sc = with_tool_payload(sc, robot, 2.0)
    """

    name: str
    reference: Reference
    duration: float
    q0: np.ndarray | None = None
    v0: np.ndarray | None = None
    disturbance: Callable[[float], float | np.ndarray] | None = None
    mass_scale: Callable[[float], float | np.ndarray] | None = None
    description: str = ""
    payload: Payload | None = None
    realism: Realism | None = None

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise InputError(f"scenario name must be a string, got {self.name!r}")
        if not callable(self.reference):
            raise InputError(
                f"scenario reference must be callable t -> (q, v, a), got {self.reference!r}"
            )
        object.__setattr__(
            self, "duration", positive_float(self.duration, "scenario duration", "s")
        )
        for field_name in ("disturbance", "mass_scale"):
            value = getattr(self, field_name)
            if value is not None and not callable(value):
                raise InputError(
                    f"scenario {field_name} must be callable t -> value or None, got {value!r}"
                )
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise InputError(
                f"scenario payload must be an armfuzzy.robot.payload.Payload or None, got "
                f"{self.payload!r}"
            )
        if self.realism is not None and not isinstance(self.realism, Realism):
            raise InputError(
                f"scenario realism must be an armfuzzy.Realism or None, got {self.realism!r}"
            )

    def initial_state(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(q0, v0)``, each ``(n,)`` (rad, rad/s); zeros where the scenario sets none.

        Parameters
        ----------
        n : int
            Number of joints.
        """
        q0 = np.zeros(n) if self.q0 is None else np.asarray(self.q0, dtype=float)
        v0 = np.zeros(n) if self.v0 is None else np.asarray(self.v0, dtype=float)
        return q0, v0

    def feasibility(self, plant) -> Feasibility:
        """What tracking this scenario's reference exactly needs of ``plant``'s effort and
        velocity limits, with its disturbance, mass schedule and payload
        (:func:`armfuzzy.sim.feasibility.check_feasibility`)."""
        return check_feasibility(
            plant,
            self.reference,
            self.duration,
            disturbance=self.disturbance,
            mass_scale=self.mass_scale,
            payload=self.payload,
        )

    def with_(self, **changes) -> Scenario:
        """A copy with some fields changed (compose your own scenario); an unknown field or a
        bad value raises :class:`InputError`.

        Parameters
        ----------
        **changes
            Field names of :class:`Scenario` and their new values.
        """
        valid = [f.name for f in fields(self)]
        unknown = sorted(set(changes) - set(valid))
        if unknown:
            raise InputError(f"unknown scenario fields {unknown}; valid: {', '.join(valid)}")
        return replace(self, **changes)


def with_tool_payload(
    scenario: Scenario,
    robot,
    mass_kg: float,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    start: float = 0.0,
    stop: float = math.inf,
) -> Scenario:
    """``scenario`` with a point mass at the robot's tool frame (plant only).

    Parameters
    ----------
    scenario : Scenario
    robot : RobotModel
        Its :attr:`~armfuzzy.robot.model.RobotModel.tool_frame` carries the mass.
    mass_kg : float kg
    offset : (3,) m
        Position of the mass in the tool frame.
    start, stop : float s
        Window in which it is carried (default: the whole run).
    """
    payload = Payload(robot.tool_frame, mass_kg, offset, start, stop)
    desc = f"{scenario.description}; payload {payload.describe()}".lstrip("; ")
    return scenario.with_(payload=payload, description=desc)


# ------------------------------------------------------------------ thesis time functions
# Waveforms are data (armfuzzy.sim.waveforms): a run with them keeps the compiled loop.

#: Thesis Fig. 5.20 disturbance [N m] (same on every joint):
#: 20 + 20 sin(20 (t - 1)) + 30 sin(10 (t - 0.5)) + 20 u(t - 0.5) + 20 u(t - 1).
disturbance_1 = wf.waveform(
    wf.constant(20.0),
    wf.sine(20.0, 20.0, 1.0),
    wf.sine(30.0, 10.0, 0.5),
    wf.step(20.0, 0.5),
    wf.step(20.0, 1.0),
)
#: Thesis Fig. 5.21 disturbance [N m]: 30 for 2 <= t < 4 s.
disturbance_2 = wf.waveform(wf.window(30.0, 0.0, 2.0, 4.0))
#: Thesis Table 5.1: plant link masses x 1.5 for 2 <= t < 4 s.
payload_mass_scale = wf.waveform(wf.window(1.5, 1.0, 2.0, 4.0))


def robustness(reference: Reference, duration: float, prefix: str = "") -> dict[str, Scenario]:
    """Disturbance I, Disturbance II and payload scenarios on ``reference`` (thesis values).

    Parameters
    ----------
    reference : Reference
    duration : float s
    prefix : str
        Prepended to each scenario's name.
    """
    return {
        f"{prefix}disturbance-1": Scenario(
            f"{prefix}disturbance-1",
            reference,
            duration,
            disturbance=disturbance_1,
            description="Disturbance I on every joint (thesis Fig. 5.20)",
        ),
        f"{prefix}disturbance-2": Scenario(
            f"{prefix}disturbance-2",
            reference,
            duration,
            disturbance=disturbance_2,
            description="30 N m on every joint for 2-4 s (thesis Fig. 5.21)",
        ),
        f"{prefix}payload": Scenario(
            f"{prefix}payload",
            reference,
            duration,
            mass_scale=payload_mass_scale,
            description="plant masses x1.5 for 2-4 s, nominal controller model (thesis Fig. 5.22)",
        ),
    }


def thesis_scenarios(n_joints: int = 3) -> dict[str, Scenario]:
    """The five thesis scenarios (:data:`THESIS_SCENARIOS`) for an arm of ``n_joints`` joints.

    Parameters
    ----------
    n_joints : int
    """
    hs = high_speed(n_joints)
    scenarios = {
        "high-speed": Scenario(
            "high-speed", hs, 6.0, description="q_d = 1 - cos(pi t) on every joint (thesis 5.2)"
        ),
        "pick-and-place": Scenario(
            "pick-and-place",
            pick_and_place(n_joints),
            12.0,
            description="q_d = 1 + tanh(10 cos(0.25 t)) (thesis 5.3)",
        ),
    }
    scenarios.update(robustness(hs, 6.0))
    return scenarios


# ------------------------------------------------------------------ sizing from limits
@dataclass(frozen=True)
class _Limits:
    """What the sizing needs of a robot (a RobotModel has all of these)."""

    n: int
    joint_names: list[str]
    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity_limit: np.ndarray


def _thesis_limits(n: int) -> _Limits:
    # The packaged thesis URDF's limits (tests check they match it), so that an int number of
    # joints needs no model.
    return _Limits(
        n,
        [f"joint{j + 1}" for j in range(n)],
        np.full(n, -2 * math.pi),
        np.full(n, 2 * math.pi),
        np.full(n, 100.0),
    )


def _round_up(duration: float) -> float:
    """``duration`` [s] rounded up to a multiple of ``DURATION_STEP`` (whole control periods
    for dt = 1, 2, 5, 10, ... ms)."""
    return round(math.ceil(duration / DURATION_STEP - 1e-9) * DURATION_STEP, 9)


def _swing(
    room: np.ndarray, vmax: np.ndarray, peak_rate: float, thesis_duration: float
) -> tuple[np.ndarray, float, float]:
    """Amplitudes, time stretch and duration of a thesis profile (module docstring, "Speed")."""
    with np.errstate(divide="ignore"):
        a_vel = VELOCITY_FRACTION * vmax / peak_rate  # rad at s = 1 (inf: no limit)
        wanted = np.minimum(room, MIN_AMPLITUDE)
        stretch = float(np.max(np.where(wanted > 0, wanted / a_vel, 0.0), initial=1.0))
    duration = thesis_duration
    if stretch > 1.0:
        # Slightly slower still, so the run is a whole number of control periods.
        duration = _round_up(thesis_duration * stretch)
        stretch = duration / thesis_duration
    return np.minimum(room, stretch * a_vel), stretch, duration


def _effort_rating(robot, home: np.ndarray, room: np.ndarray) -> np.ndarray:
    """Usable torque per joint [N m]: the effort limit (or the documented stand-in where none is
    declared), at most USABLE_ACCELERATION times the joint's effective inertia.

    A URDF rates a light wrist for far more torque than its link inertia can take: the UR10's
    last joint is rated 28 N m for an effective inertia of 5e-4 kg m² (the rotor inertia behind
    the rating is not in the file), so 10 % of the rating would accelerate it at 5,600 rad/s²,
    beyond what any 1 kHz controller can reject (:func:`usable_acceleration`, the bound the
    controllers' defaults share, :mod:`armfuzzy.control.sizing`).
    """
    effort = np.asarray(robot.effort_limit, dtype=float).copy()
    missing = ~np.isfinite(effort)
    configs = (home, home + room, home - room)
    if missing.any():
        gravity = np.max([np.abs(robot.gravity(q)) for q in configs], 0)
        stand_in = 2.0 * gravity + np.diag(robot.mass(home)) * _STAND_IN_ACCELERATION
        effort[missing] = stand_in[missing]
    if not hasattr(robot, "mass"):  # a limits-only description (no dynamics): the rating
        return effort
    inertia = effective_inertia([robot.mass(q) for q in configs])
    return np.minimum(effort, usable_acceleration(robot.velocity_limit) * inertia)


def _sized_rest_to_rest(limits, home: np.ndarray, room: np.ndarray) -> Scenario:
    waypoints = np.array([home, home + room, home - room, home])
    ref = MinimumJerkReference.for_robot(
        limits,
        waypoints,
        velocity_fraction=VELOCITY_FRACTION,
        min_duration=REST_TO_REST_MIN_SEGMENT,
    )
    return Scenario(
        "rest-to-rest",
        ref,
        _round_up(ref.duration + REST_TO_REST_HOLD),
        q0=home.copy(),
        v0=np.zeros(home.size),
        description=(
            "minimum-jerk rest-to-rest home -> home + A -> home - A -> home, segments "
            f"{', '.join(f'{d:.2f}' for d in ref.durations)} s at <= "
            f"{VELOCITY_FRACTION:.0%} of the velocity limits, then a hold of >= "
            f"{REST_TO_REST_HOLD:g} s"
        ),
    )


def _sized_scenarios(robot) -> dict[str, Scenario]:
    n = robot.n
    home = home_configuration(robot)
    room = swing_room(robot)
    vmax = np.asarray(robot.velocity_limit, dtype=float)
    effort = _effort_rating(robot, home, room)

    a_hs, s_hs, t_hs = _swing(room, vmax, HIGH_SPEED_PEAK_RATE, 6.0)
    hs = ShapedProfile(
        high_speed_profile, home, a_hs, s_hs, name="high-speed q_home - A cos(pi t/s)"
    )
    a_pp, s_pp, t_pp = _swing(room, vmax, PICK_AND_PLACE_PEAK_RATE, 12.0)
    pp = ShapedProfile(
        pick_and_place_profile,
        home,
        a_pp,
        s_pp,
        name="pick-and-place q_home + A tanh(10 cos(t/4s))",
    )
    zeros = np.zeros(n)
    third = (t_hs / 3.0, 2.0 * t_hs / 3.0)
    stretched = f" (time x{s_hs:.3g}: velocity limits)" if s_hs > 1 else ""

    def tracking(name: str, desc: str, **kw) -> Scenario:
        return Scenario(name, hs, t_hs, hs(0.0)[0], zeros.copy(), description=desc, **kw)

    height = DISTURBANCE_FRACTION * effort
    undeclared = (
        [
            name
            for name, limit in zip(robot.joint_names, np.asarray(robot.effort_limit, dtype=float))
            if not np.isfinite(limit)
        ]
        if hasattr(robot, "joint_names")
        else []
    )
    rating = (
        f" (for {', '.join(undeclared)}, which declare none, of the stand-in rating)"
        if undeclared
        else ""
    )
    return {
        "high-speed": tracking(
            "high-speed",
            f"q_d = q_home - A cos(pi t/s), peak speed <= {VELOCITY_FRACTION:.0%} of the "
            f"velocity limits, {t_hs:g} s{stretched}",
        ),
        "pick-and-place": Scenario(
            "pick-and-place",
            pp,
            t_pp,
            pp(0.0)[0] - REACHING_FRACTION * a_pp,
            zeros.copy(),
            description=(
                "q_d = q_home + A tanh(10 cos(0.25 t/s)) from rest a tenth of A off "
                f"(reaching phase), {t_pp:g} s"
            ),
        ),
        "disturbance-1": tracking(
            "disturbance-1",
            f"high-speed + Disturbance I scaled to a peak of {DISTURBANCE_FRACTION:.0%} of each "
            f"joint's effort limit{rating}",
            disturbance=disturbance_1.scaled(height / DISTURBANCE_1_PEAK),
        ),
        "disturbance-2": tracking(
            "disturbance-2",
            f"high-speed + {DISTURBANCE_FRACTION:.0%} of each joint's effort limit{rating} for "
            f"{third[0]:g}-{third[1]:g} s",
            disturbance=wf.waveform(wf.window(height, zeros, *third)),
        ),
        "payload": tracking(
            "payload",
            f"high-speed; plant masses x1.5 for {third[0]:g}-{third[1]:g} s, nominal controller",
            mass_scale=wf.waveform(wf.window(1.5, 1.0, *third)),
        ),
        "rest-to-rest": _sized_rest_to_rest(robot, home, room),
    }


# ------------------------------------------------------------------ realistic
#: Values of the ``realistic`` scenario's effects (see :func:`realistic_effects`).
ENCODER_COUNTS = 2**17  # counts per revolution: a 17-bit absolute encoder
POSITION_NOISE_COUNTS = 1.0  # std of the position noise, in encoder counts
VELOCITY_FILTER_HZ = 200.0  # low-pass after the backward difference
CONTROL_DELAY = 1e-3  # s, measurement to torque
CURRENT_LOOP_TIME_CONSTANT = 2e-3  # s
GEAR_RATIO = 100.0
ARMATURE_FRACTION = 0.1  # reflected rotor inertia / the joint's smallest effective inertia
TORQUE_BITS = 16  # torque command resolution over +- the rating
COULOMB_FRACTION = 0.02  # Coulomb friction / rating
STATIC_FRACTION = 0.03  # breakaway friction / rating
VISCOUS_FRACTION = 0.02  # viscous torque at the reference's peak speed / rating
SMOOTHING_VELOCITY = 1e-2  # rad/s, tanh zero crossing of the Coulomb friction
STRIBECK_VELOCITY = 0.1  # rad/s


def realistic_effects(
    robot, seed: int = 0, reference: Reference | None = None, duration: float | None = None
) -> Realism:
    """Plausible friction, actuator, sensor and delay values for ``robot`` (the ``realistic``
    scenario's), sized per joint from a torque rating R_j:

    =================  ==============================================================
    encoder            2^17 counts per revolution (4.8e-5 rad), Gaussian position noise
                       of one count (std), velocity from the backward difference of the
                       measured positions through a 200 Hz first-order low-pass
    delay              1 ms (one tick at dt = 1 ms), measurement to torque
    current loop       first-order lag, time constant 2 ms
    torque resolution  16 bits over ±R_j: step 2 R_j / 2^16
    armature           gear ratio 100, rotor inertia such that the reflected inertia
                       ``J_r N^2`` is 10 % of the joint's smallest effective inertia
                       on the reference (the URDF has no rotor inertias)
    friction           Coulomb 2 % of R_j, breakaway (Stribeck) 3 % falling to it over
                       0.1 rad/s, viscous 2 % of R_j at the reference's peak speed,
                       tanh zero crossing 0.01 rad/s
    =================  ==============================================================

    R_j is the usable torque the disturbance scenarios are sized from (the effort limit, capped
    by the joint's inertia, see ``_effort_rating``). On the thesis arm, whose effort limit is a
    placeholder (10 kN m), R_j is twice the joint's largest gravity torque on the reference
    (the torque a drive sized for this arm would need just to hold and swing it): 2 x (441,
    196, 49) N m (the stretched-out pose the reference starts from), so Coulomb friction of
    17.7, 7.8, 2.0 N m.

    Parameters
    ----------
    robot : RobotModel
        The arm.
    seed : int
        The noise seed (see :class:`~armfuzzy.sim.realism.Realism`).
    reference : Reference, optional
        The motion the values are sized on (default: the robot's high-speed reference).
    duration : float s, optional
        How long ``reference`` runs (default: that of the high-speed scenario).
    """
    if not hasattr(robot, "mass"):
        raise InputError(
            f"realistic effects are sized from a RobotModel's dynamics, got {robot!r:.60}"
        )
    if reference is None or duration is None:
        high_speed_scenario = _scenarios(robot, realistic=False)["high-speed"]
        reference = reference or high_speed_scenario.reference
        duration = duration or high_speed_scenario.duration
    t = np.linspace(0.0, positive_float(duration, "duration", "s"), 121)
    q, v, _ = reference.sample(t)
    configs = [q[k] for k in range(0, q.shape[0], 10)]
    peak_speed = np.maximum(np.abs(v).max(axis=0), 1e-3)
    if getattr(robot, "is_thesis_arm", False):
        rating = 2.0 * np.max([np.abs(robot.gravity(c)) for c in configs], axis=0)
    else:
        rating = _effort_rating(robot, home_configuration(robot), swing_room(robot))
    inertia = effective_inertia([robot.mass(c) for c in configs])
    counts = ENCODER_COUNTS
    return Realism(
        friction=JointFriction(
            viscous=VISCOUS_FRACTION * rating / peak_speed,
            coulomb=COULOMB_FRACTION * rating,
            smoothing_velocity=SMOOTHING_VELOCITY,
            static=STATIC_FRACTION * rating,
            stribeck_velocity=STRIBECK_VELOCITY,
        ),
        actuator=Actuator(
            rotor_inertia=ARMATURE_FRACTION * inertia / GEAR_RATIO**2,
            gear_ratio=GEAR_RATIO,
            time_constant=CURRENT_LOOP_TIME_CONSTANT,
            torque_step=2.0 * rating / 2**TORQUE_BITS,
        ),
        encoder=Encoder(counts),
        noise=SensorNoise(q_std=POSITION_NOISE_COUNTS * 2 * math.pi / counts),
        velocity=VelocityEstimator(VELOCITY_FILTER_HZ),
        delay=Delay(seconds=CONTROL_DELAY),
        seed=seed,
    )


def _realistic(robot, base: Scenario) -> Scenario:
    return base.with_(
        name="realistic",
        realism=realistic_effects(robot, reference=base.reference, duration=base.duration),
        description=f"{base.description}; with friction, actuators (armature, 2 ms current "
        "loop, 16-bit torque), a 2^17-count encoder with one count of noise, velocity by "
        "backward difference + 200 Hz low-pass, 1 ms delay (scenarios.realistic_effects)",
    )


# ------------------------------------------------------------------ public lookup
def _is_int(x: object) -> bool:
    return isinstance(x, int | np.integer) and not isinstance(x, bool)


def scenarios_for(robot) -> dict[str, Scenario]:
    """Every scenario of :data:`SCENARIO_REGISTRY` (the built-in ones and those registered) for
    ``robot``.

    Parameters
    ----------
    robot : RobotModel or int
        The arm (see the module docstring for how each scenario is sized from its limits); an
        int is a thesis-like arm of that many joints (the thesis scenarios, as
        :func:`thesis_scenarios`, and rest-to-rest sized from the thesis URDF's limits).
    """
    scenarios = _scenarios(robot, realistic=True)
    if _is_int(robot) and int(robot) != 3:
        return scenarios  # registered scenarios are built for robots (3 joints: the thesis arm)
    for name, spec in SCENARIO_REGISTRY.items():
        if spec.build is not None:
            scenarios[name] = spec.scenario_for(robot)
    return scenarios


def _scenarios(robot, *, realistic: bool) -> dict[str, Scenario]:
    """:func:`scenarios_for`, with ``realistic`` (sized from the robot's dynamics, ~1 ms) only
    when asked for."""
    if _is_int(robot) or getattr(robot, "is_thesis_arm", False):
        n = positive_int(robot if _is_int(robot) else robot.n, "n_joints")
        limits = _thesis_limits(n) if _is_int(robot) else robot
        scenarios = thesis_scenarios(n)
        scenarios["rest-to-rest"] = _sized_rest_to_rest(
            limits, home_configuration(limits), swing_room(limits)
        )
        if realistic:
            model = robot if not _is_int(robot) else (_thesis_model() if n == 3 else None)
            # A thesis-like int arm of n != 3 joints has no dynamics to size realism from.
            if model is not None:
                scenarios["realistic"] = _realistic(model, scenarios["disturbance-1"])
        return scenarios
    for attr in ("n", "position_lower", "position_upper", "velocity_limit", "effort_limit"):
        if not hasattr(robot, attr):
            raise InputError(
                f"scenarios need a RobotModel or a number of joints, got {type(robot).__name__} "
                f"{robot!r:.60}"
            )
    scenarios = _sized_scenarios(robot)
    if hasattr(robot, "mass") and realistic:
        scenarios["realistic"] = _realistic(robot, scenarios["disturbance-1"])
    return scenarios


def _thesis_model():
    from ..robot.model import RobotModel

    return RobotModel()


def get_scenario(name: str, robot_or_n_joints=3) -> Scenario:
    """The scenario called ``name`` for a robot; an unknown name raises an error listing the
    valid ones.

    Parameters
    ----------
    name : str
        One of :data:`SCENARIOS`.
    robot_or_n_joints : RobotModel or int
        The arm; an int (default 3) is a thesis-like arm of that many joints, as before robots
        were supported (see :func:`scenarios_for`).
    """
    choice(name, tuple(SCENARIO_REGISTRY), "scenario")
    spec = SCENARIO_REGISTRY[name]
    if spec.build is not None:
        return spec.scenario_for(robot_or_n_joints)
    if _is_int(robot_or_n_joints):
        n = positive_int(robot_or_n_joints, "n_joints")
        if name in THESIS_SCENARIOS:  # no rest-to-rest sizing needed
            return thesis_scenarios(n)[name]
        if name == "realistic" and n != 3:
            raise InputError(
                f"the realistic scenario is sized from a robot's dynamics: pass a RobotModel, "
                f"not {n} joints (an int means the 3-joint thesis arm)"
            )
    return _scenarios(robot_or_n_joints, realistic=name == "realistic")[name]


# ------------------------------------------------------------------ the catalogue
@dataclass(frozen=True)
class ScenarioSpec:
    """One entry of :data:`SCENARIO_REGISTRY`: a scenario by name, built for the arm in hand.

    Attributes
    ----------
    name : str
        Registry key (``"my-disturbance"``): what :func:`get_scenario`, the CLI's
        ``--scenario`` and sweep studies name it by.
    description : str
        One line for listings.
    build : callable, optional
        ``build(robot) -> Scenario`` for a :class:`~armfuzzy.robot.model.RobotModel` (the
        thesis arm for an int of 3 joints); None: a built-in scenario, built by this module's
        thesis and sized catalogue.
    """

    name: str
    description: str = ""
    build: Callable[[Any], Scenario] | None = None

    def scenario_for(self, robot_or_n_joints) -> Scenario:
        """The scenario built for ``robot_or_n_joints`` (an int of 3: the thesis arm), checked:
        a :class:`Scenario` whose reference has the arm's joints."""
        assert self.build is not None
        robot = robot_or_n_joints
        if _is_int(robot):
            if int(robot) != 3:
                raise InputError(
                    f"scenario {self.name!r} is built for a robot: pass a RobotModel, not "
                    f"{robot} joints"
                )
            robot = _thesis_model()
        try:
            sc = self.build(robot)
        except InputError:
            raise
        except Exception as exc:
            raise InputError(
                f"scenario {self.name!r}: its build(robot) raised {type(exc).__name__}: {exc}"
            ) from exc
        if not isinstance(sc, Scenario):
            raise InputError(
                f"scenario {self.name!r}: build(robot) must return a Scenario, got "
                f"{type(sc).__name__}"
            )
        n = getattr(sc.reference, "n_joints", robot.n)
        if n != robot.n:
            raise InputError(
                f"scenario {self.name!r}: its reference has {n} joints, the robot {robot.n}"
            )
        return sc


#: Every scenario by name: the built-in ones, then :func:`register_scenario`'s.
SCENARIO_REGISTRY: dict[str, ScenarioSpec] = {
    name: ScenarioSpec(name, description) for name, description in (
        ("high-speed", "q_d = 1 - cos(pi t) (thesis 5.2), sized on other arms"),
        ("pick-and-place", "q_d = 1 + tanh(10 cos(0.25 t)) (thesis 5.3), sized on other arms"),
        ("disturbance-1", "high-speed + Disturbance I (thesis Fig. 5.20)"),
        ("disturbance-2", "high-speed + a step disturbance for 2-4 s (thesis Fig. 5.21)"),
        ("payload", "high-speed; plant masses x1.5 in a window (thesis Fig. 5.22)"),
        ("rest-to-rest", "minimum-jerk rest-to-rest moves within the joint limits"),
        ("realistic", "disturbance-1 with friction, actuators, sensors and delay"),
    )
}  # fmt: skip


def register_scenario(spec: ScenarioSpec, *, replace: bool = False) -> ScenarioSpec:
    """Add ``spec`` to :data:`SCENARIO_REGISTRY`, so :func:`get_scenario`, :func:`scenarios_for`,
    the CLI and sweep studies of this process know it; an existing name raises unless
    ``replace`` (a built-in one always does).

    Parameters
    ----------
    spec : ScenarioSpec
        With its ``build(robot) -> Scenario``.
    replace : bool
        Replace a scenario registered before under the same name.
    """
    if not isinstance(spec, ScenarioSpec) or spec.build is None or not callable(spec.build):
        raise InputError(
            f"register_scenario() needs a ScenarioSpec with a build(robot) callable, got {spec!r}"
        )
    if not isinstance(spec.name, str) or not spec.name or spec.name.startswith("campaign/"):
        raise InputError(
            f"scenario name must be a non-empty string not starting with 'campaign/', got "
            f"{spec.name!r}"
        )
    if spec.name in BUILTIN_SCENARIOS:
        raise InputError(f"scenario {spec.name!r} is built in and cannot be replaced")
    if spec.name in SCENARIO_REGISTRY and not replace:
        raise InputError(f"scenario {spec.name!r} is already registered")
    SCENARIO_REGISTRY[spec.name] = spec
    return spec


def __getattr__(name: str):
    # Derived from the registry on every access, so a registered scenario is listed at once.
    if name == "SCENARIOS":  # tuple of str: every scenario's name
        return tuple(SCENARIO_REGISTRY)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
