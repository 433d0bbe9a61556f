"""Controller defaults sized from the robot in hand (the ``robot`` preset).

The thesis arm keeps the thesis-derived values (the ``thesis`` preset, chosen automatically for
it: see :mod:`armfuzzy.control.controllers`). On any other arm every default is computed per joint
from
its model and limits, sampled along the reference the controller will track:

==================  ================================================================================
quantity            rule (per joint i; dt the control period)
==================  ================================================================================
inertia m_i         smallest effective inertia 1 / (M⁻¹(q_d(t)))_ii over the reference samples
                    [kg m²]: what joint i sees while the others move freely (on a Panda far
                    below M_ii: 0.037 against 1.46 on joint 1), which sets its discrete limit
effort scale τ_i    the URDF's effort limit; where none is declared,
                    2 max_t (|g_i(q_d)| + |(M(q_d) q̈_d)_i|), at least m_i · 1 rad/s²; at most
                    a_i · m_i, a_i = 2 min(0.35 rad/s, 10 % of the velocity limit) / dt
                    (700 rad/s² at 1 ms): the usable torque — a light wrist's rating omits the
                    rotor inertia that makes it usable (``envelope.usable_acceleration``)
design disturbance  d_i = 10 % of τ_i (the robot-sized scenarios' Disturbance I peak)
rated payload       m_p = robot.payload_rating, else derived (``envelope.rated_payload``); P_i =
                    max_t |τ_i| of its inverse dynamics at the tool along the reference
switching gain K_i  50 % of τ_i: five times the design disturbance, with room for a payload's
                    model error (SMC's K, FSMC's K_f, the centre of AFSMC's range); so one tick of
                    sign-based SMC changes the joint speed by at most min(0.35 rad/s, 10 % of
                    its velocity limit): the chattering stays inside the velocity limit. Plus
                    the file's declared joint friction F_i = F_c,i + b_i max|q̇_d,i| (Coulomb,
                    and viscous at the reference's peak speed), which opposes the motion: the
                    net accelerating torque keeps that bound (xarm7, z1); plus P_i, as far as
                    the loaded inertia's chattering budget 0.5 a_i m_i,loaded and the effort
                    limit allow (FSMC's K_f, AFSMC's range, ASMC's K_max; not sign-based SMC's
                    K, whose chattering on the bare arm would exceed its budget: its
                    discontinuous term holds the rated payload without it)
boundary layer φ_i  K⁰_i dt / (0.25 m_i), K⁰_i = K_i − F_i: the width over which a smooth
                    switching term of slope K⁰_i/φ_i stays a stable discrete loop at this dt
                    (thesis arm: 0.18 vs its 0.2)
fuzzy scales        scale_s = 1/φ_i; scale_sdot = 0.045 m_i / K_i (the derivative gain
                    K_f scale_sdot at 4.5 % of the inertia, as on the thesis arm)
AFSMC range         [0.7, 1.3] K_i (the thesis's [4000, 7500] about 5750)
ASMC                K̂(0) = 0.174 K_i, K_max = 1.304 K_i, γ = 34.8 K_i, φ_i, dead zone 0.01 φ_i,
                    leak 0.2 1/s (the thesis arm's ratios)
surface             K_p = 20 1/s, K_i = 100 1/s² (double pole at −10; the thesis arm's −5 leaves
                    a light joint's boundary-layer error twice as large), K_d = 1
bandwidth ω_i       sqrt((0.1 · rating_i + P_i) / (m_i · 0.01 rad)), clipped to [10, 100] rad/s
                    (PID: [10, 150]; at dt = 1 ms, the caps scale with 1/dt): the stiffness
                    that holds a tenth of the effort rating (not of the usable torque: gravity
                    and payload errors scale with the rating) plus the rated payload's torque
                    P_i to 0.01 rad
PID                 K_p = m_i ω_i², K_d = 2 m_i ω_i (critically damped on the effective inertia),
                    K_i = min(K_p ω_i / 10, 0.25 K_p K_d / M_ii,max): a slow integral that stays
                    below the K_i < K_p K_d / M stability bound where the joint sees its largest
                    inertia M_ii,max (the other joints held, the rated payload on). Its higher
                    cap holds the Panda's rated 3 kg (0.011 rad, 0.034 at 100); the price is
                    pick-and-place's reaching step at 1.02-1.29x the velocity limits
CTC                 K_p = ω_i², K_d = 2 ω_i, K_i = ω_i³ / 10
==================  ================================================================================

The reference is sampled at 49 points over 0..12 s (the longest thesis scenario); with no
reference the arm's home configuration (:func:`armfuzzy.robot.envelope.home_configuration`) is
used. The constants are module attributes. Measured with these rules
(``tests/test_any_arm.py``): on the UR5 and the Panda every controller completes disturbance-1,
payload and rest-to-rest, with and without a 2 kg tool payload, inside the effort, position and
velocity limits.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..robot.envelope import (
    effective_inertia,
    home_configuration,
    rated_payload,
    usable_acceleration,
)
from ..robot.model import RobotModel

DISTURBANCE_FRACTION = 0.1
SWITCHING_FRACTION = 0.5
LAYER_FACTOR = 0.25
SDOT_FACTOR = 0.045
ERROR_TOLERANCE = 0.01  # rad
OMEGA_CAP = 100.0  # rad/s at dt = 1 ms (scales with 1/dt)
#: PID's cap, rad/s at dt = 1 ms: at 100 its gains, sized on the smallest effective inertia (a
#: Panda's joint 1: 0.037 kg m², 1.5 held), let the rated 3 kg payload pull it 0.034 rad off.
PID_OMEGA_CAP = 150.0
SURFACE_POLE = 10.0  # 1/s: the sliding surface's double pole
SAMPLE_TIMES = np.linspace(0.0, 12.0, 49)


def _samples(robot: RobotModel, reference: Callable | None):
    """``(q, v, a)``, each ``(S, n)``: the reference at :data:`SAMPLE_TIMES`, or the home
    configuration at rest where there is none."""
    if reference is None:
        q = home_configuration(robot)[None]
        return q, np.zeros_like(q), np.zeros_like(q)
    rows = [
        [np.broadcast_to(np.asarray(x, dtype=float), (robot.n,)) for x in reference(float(t))]
        for t in SAMPLE_TIMES
    ]
    q, v, a = (np.array(part) for part in zip(*rows))
    return q, v, a


def _payload_bound(robot: RobotModel, q, v, a) -> tuple[np.ndarray, list]:
    """The rated tool payload's model error along the samples ``q, v, a`` (S, n): max_t |tau_i|
    [N m] of its inverse dynamics (gravity and inertia), and the mass matrices with it on."""
    kg = rated_payload(robot)
    if not kg > 0 or not hasattr(robot, "with_point_mass"):
        return np.zeros(robot.n), []
    carrying = robot.with_point_mass(robot.tool_frame, kg)
    extra = np.abs(carrying.inverse_dynamics(q, v, a) - robot.inverse_dynamics(q, v, a))
    return extra.max(axis=0), [carrying.mass(qk) for qk in q]


def joint_scales(
    robot: RobotModel, reference: Callable | None = None, dt: float = 1e-3
) -> dict[str, np.ndarray]:
    """Per-joint effective inertia ``m`` and largest diagonal inertia ``m_max`` [kg m²], and the
    usable effort scale ``tau`` [N m], along the reference, for control period ``dt`` [s]."""
    q, _, acc = _samples(robot, reference)
    masses = [robot.mass(qk) for qk in q]
    m = effective_inertia(masses)
    m_max = np.array([np.diag(mk) for mk in masses]).max(axis=0)
    effort = robot.effort_limit
    need = np.array(
        [np.abs(robot.gravity(qk)) + np.abs(mk @ ak) for qk, mk, ak in zip(q, masses, acc)]
    ).max(axis=0)
    proxy = np.maximum(2.0 * need, m * 1.0)
    tau = np.where(np.isfinite(effort), effort, proxy)
    # The torque a joint can use: a light wrist's rating (its rotor inertia is not in the URDF)
    # would accelerate its link at 10^4 rad/s^2; see envelope.usable_acceleration.
    usable = np.minimum(tau, usable_acceleration(robot.velocity_limit, dt) * m)
    return {"m": m, "m_max": m_max, "tau": usable, "rating": tau}


def _friction_bound(robot: RobotModel, v: np.ndarray) -> np.ndarray:
    """Largest friction torque [N m] the plant's declared joint friction puts on the sampled
    reference velocities ``v`` (S, n): Coulomb plus viscous at the peak speed (0 for an arm
    that declares none)."""
    damping = np.asarray(getattr(robot, "joint_damping", np.zeros(robot.n)), dtype=float)
    coulomb = np.asarray(getattr(robot, "joint_friction", np.zeros(robot.n)), dtype=float)
    return coulomb + damping * np.abs(v).max(axis=0)


def robot_defaults(
    robot: RobotModel, reference: Callable | None = None, dt: float = 1e-3
) -> dict[str, dict[str, object]]:
    """The ``robot`` preset: every controller's defaults for this arm, per joint ``(n,)``."""
    sc = joint_scales(robot, reference, dt)
    m, m_max, tau, rating = sc["m"], sc["m_max"], sc["tau"], sc["rating"]
    # The plant's declared friction opposes the motion: the switching gain carries it on top of
    # the usable torque (so the net accelerating torque per tick is what that bound allows).
    q, v, a = _samples(robot, reference)
    friction = _friction_bound(robot, v)
    payload, loaded = _payload_bound(robot, q, v, a)
    k0 = SWITCHING_FRACTION * tau  # <= the per-tick speed step of usable_acceleration
    # The rated payload's torque is model error the switching term must cover; it opposes
    # the motion no more than friction does, so it adds on top, up to the effort limit.
    k = k0 + friction + payload
    if loaded:
        # One tick of the payload's share changes the loaded joint's speed by no more than
        # the bare arm's budget (usable_acceleration on the loaded effective inertia).
        m_loaded = effective_inertia(loaded)
        k = np.minimum(
            k,
            np.maximum(
                k0,
                friction
                + usable_acceleration(robot.velocity_limit, dt) * m_loaded * SWITCHING_FRACTION,
            ),
        )
        # PID's integral bound K_i < K_p K_d / M must hold with the payload on.
        m_max = np.maximum(m_max, np.array([np.diag(mk) for mk in loaded]).max(axis=0))
    k = np.minimum(k, np.maximum(k0, robot.effort_limit))
    phi = k0 * dt / (LAYER_FACTOR * m)
    stiffness = np.sqrt((DISTURBANCE_FRACTION * rating + payload) / (m * ERROR_TOLERANCE))
    omega = np.clip(stiffness, 10.0, OMEGA_CAP * 1e-3 / dt)
    w = np.clip(stiffness, 10.0, PID_OMEGA_CAP * 1e-3 / dt)  # PID's
    surface = {"kp": 2.0 * SURFACE_POLE, "ki": SURFACE_POLE**2, "kd": 1.0}
    fuzzy = {"scale_s": 1.0 / phi, "scale_sdot": SDOT_FACTOR * m / k}
    out: dict[str, dict[str, Any]] = {
        # Sign-based SMC's K is its chattering: kept inside the bare arm's budget (its
        # discontinuous term rejects the payload's error without the payload's share).
        "smc": {**surface, "k": np.minimum(k0 + friction, k), "boundary_layer": 0.0},
        "fsmc": {**surface, "kf": k, **fuzzy},
        "afsmc": {**surface, **fuzzy, "kf_min": 0.7 * k, "kf_max": 1.3 * k},
        "asmc": {
            **surface,
            "k0": 0.174 * k,
            "gamma": 34.8 * k,
            "boundary_layer": phi,
            "dead_zone": 0.01 * phi,
            "leak": 0.2,
            "k_min": 0.0,
            "k_max": 1.304 * k,
        },
        "pid": {
            "kp": m * w**2,
            "ki": np.minimum(m * w**3 / 10.0, 0.25 * (m * w**2) * (2 * m * w) / m_max),
            "kd": 2.0 * m * w,
        },
        "ctc": {"kp": omega**2, "ki": omega**3 / 10.0, "kd": 2.0 * omega},
    }
    return {
        name: {key: (np.asarray(v).tolist() if np.ndim(v) else float(v)) for key, v in g.items()}
        for name, g in out.items()
    }
