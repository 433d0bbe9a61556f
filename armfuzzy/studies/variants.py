"""The campaign's scenario variants, by name: an impulse, a sinusoidal disturbance, a mass change,
a tool mass, an initial offset (``campaign/KIND[/VALUE]``), and any of those or a built-in
scenario under sensor noise (``campaign/noise/LEVEL/SEED/BASE``). A sweep study names its
scenario; these names extend the built-in ones (:func:`variant_scenario` builds the scenario).
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from ..core.errors import InputError
from ..sim import waveforms as wf

# Scenario variants: what the sweep's named scenarios do not cover.
IMPULSE_FACTOR = 10.0  # impulse height / Disturbance I's peak
IMPULSE_WIDTH = 0.01  # s
SINE_DISTURBANCE_HZ = 2.0
_VARIANTS = ("impulse", "sine-disturbance", "mass-change", "tool-mass", "initial-offset", "noise")
_VALUED = ("tool-mass", "initial-offset")
PREFIX = "campaign/"


# -------------------------------------------------------------------------- scenario variants
def parse_noise(name: str) -> tuple[float, int, str]:
    """Split a noisy campaign scenario name ``campaign/noise/LEVEL/SEED/BASE``.

    Parameters
    ----------
    name : str
        LEVEL a finite number >= 0 (x the realistic scenario's sensor noise, see
        :func:`noise_realism`), SEED an integer in [0, 2**32), BASE a scenario name
        (:data:`~armfuzzy.studies.scenarios.SCENARIOS` but ``realistic``) or another campaign
        variant
        (not a noisy one).

    Returns
    -------
    (float, int, str)
        The level, the seed and the base scenario's name.

    Raises
    ------
    InputError
        Naming the scenario and the part that is wrong.
    """
    from .scenarios import SCENARIOS

    head = PREFIX + "noise/"
    if not isinstance(name, str) or not name.startswith(head):
        raise InputError(f"noisy campaign scenario must be {head}LEVEL/SEED/BASE, got {name!r}")
    parts = name[len(head) :].split("/", 2)
    if len(parts) != 3 or not parts[2]:
        raise InputError(
            f"campaign scenario {name!r}: noise needs LEVEL/SEED/BASE, as {head}10/7/disturbance-1"
        )
    level_text, seed_text, base = parts
    try:
        level = float(level_text)
    except ValueError:
        level = math.nan
    if not math.isfinite(level) or level < 0:
        raise InputError(
            f"campaign scenario {name!r}: noise level must be a finite number >= 0, "
            f"got {level_text!r}"
        )
    if not seed_text.isdigit() or not 0 <= int(seed_text) < 2**32:
        raise InputError(
            f"campaign scenario {name!r}: noise seed must be an integer in [0, 2**32), "
            f"got {seed_text!r}"
        )
    if base.startswith(PREFIX):
        if base.startswith(head):
            raise InputError(f"campaign scenario {name!r}: noise on a noisy scenario")
        parse_variant(base)
    elif base not in SCENARIOS or base == "realistic":
        valid = ", ".join(s for s in SCENARIOS if s != "realistic")
        raise InputError(
            f"campaign scenario {name!r}: unknown base scenario {base!r}; valid: {valid} or a "
            f"{PREFIX}... variant"
        )
    return level, int(seed_text), base


def noise_seed(seed: int, family: str, base: str) -> int:
    """The noise seed of one family's study on scenario ``base``, from the campaign ``seed``:
    the same for every controller, condition and level, different per family, base and seed.

    Parameters
    ----------
    seed : int
        The campaign's seed.
    family : str
        A family of :data:`FAMILIES`.
    base : str
        The study's (noise-free) scenario name.

    Returns
    -------
    int
        In [0, 2**32).
    """
    key = zlib.crc32(f"{family}|{base}".encode())
    return int(np.random.SeedSequence([int(seed), key]).generate_state(1)[0])


def noise_realism(robot, level: float, seed: int, dt: float = 1e-3):
    """Sensor noise ``level`` times the ``realistic`` scenario's, alone (no other effect).

    Position: Gaussian, std ``level`` x the realistic encoder noise (one count). Velocity
    (measured, not estimated): Gaussian, std ``level`` x the std that the realistic estimator
    (backward difference, first-order low-pass of gain beta) makes of that position noise,
    ``sigma_q beta / dt sqrt(2 / (2 - beta))`` (white, where the estimator's is coloured).

    Parameters
    ----------
    robot : RobotModel
    level : float
        >= 0; 0 gives None (the ideal plant).
    seed : int
        The noise's seed (:class:`~armfuzzy.sim.realism.Realism`).
    dt : float s
        The control period the velocity noise is sized for.

    Returns
    -------
    Realism or None
    """
    from ..sim.realism import Realism, SensorNoise
    from .scenarios import realistic_effects

    if level == 0:
        return None
    real = realistic_effects(robot)
    assert real.noise is not None and real.velocity is not None  # the realistic effects have both
    q_std = np.asarray(real.noise.q_std, dtype=float)
    beta = real.velocity.beta(dt)
    v_std = q_std * beta / dt * math.sqrt(2.0 / (2.0 - beta))
    return Realism(noise=SensorNoise(q_std=level * q_std, v_std=level * v_std), seed=int(seed))


def noisy_name(level: float, seed: int, base: str) -> str:
    """The scenario name of ``base`` with sensor noise ``level`` (:func:`parse_noise`); ``base``
    itself for level 0 (the ideal run).

    Parameters
    ----------
    level : float
    seed : int
    base : str
    """
    return base if level == 0 else f"{PREFIX}noise/{level:g}/{int(seed)}/{base}"


def parse_variant(name: str) -> tuple[str, float | None]:
    """Split a campaign scenario name ``campaign/KIND[/VALUE]``.

    Parameters
    ----------
    name : str
        ``campaign/impulse``, ``campaign/sine-disturbance``, ``campaign/mass-change``,
        ``campaign/tool-mass/KG`` (kg, >= 0), ``campaign/initial-offset/RAD`` (rad) or
        ``campaign/noise/LEVEL/SEED/BASE`` (:func:`parse_noise`; the value is the level).

    Returns
    -------
    (str, float or None)
        The kind and its value (None for a kind without one).

    Raises
    ------
    InputError
        Naming the variant: an unknown kind, a missing, extra or non-finite value.
    """
    if not isinstance(name, str) or not name.startswith(PREFIX):
        raise InputError(f"campaign scenario must be {PREFIX}KIND[/VALUE], got {name!r}")
    kind, _, value = name[len(PREFIX) :].partition("/")
    if kind not in _VARIANTS:
        raise InputError(f"unknown campaign scenario {name!r}; kinds: {', '.join(_VARIANTS)}")
    if kind == "noise":
        return kind, parse_noise(name)[0]
    if kind not in _VALUED:
        if value:
            raise InputError(f"campaign scenario {name!r}: {kind} takes no value")
        return kind, None
    try:
        number = float(value)
    except ValueError:
        raise InputError(
            f"campaign scenario {name!r}: {kind} needs a number, as {PREFIX}{kind}/2.0"
        ) from None
    if not math.isfinite(number) or (kind == "tool-mass" and number < 0):
        raise InputError(f"campaign scenario {name!r}: {kind} value must be finite (mass >= 0)")
    return kind, number


def _pulse(height: np.ndarray, start: float, width: float) -> wf.Waveform:
    """``height`` (n,) N m for ``start <= t < start + width``, else 0."""
    return wf.waveform(wf.window(height, 0.0 * height, start, start + width))


def _sine(amplitude: np.ndarray, hz: float) -> wf.Waveform:
    """``amplitude (n,) sin(2 pi f t)`` N m."""
    return wf.waveform(wf.sine(amplitude, 2.0 * math.pi * hz))


def disturbance_peak(robot) -> np.ndarray:
    """Per-joint peak [N m] of the robot's Disturbance I (thesis: 98.0 N m on every joint).

    Parameters
    ----------
    robot : RobotModel
    """
    from .scenarios import get_scenario

    sc = get_scenario("disturbance-1", robot)
    assert sc.disturbance is not None
    t = np.arange(0.0, sc.duration, 1e-3)
    values = np.array([np.broadcast_to(sc.disturbance(x), (robot.n,)) for x in t])
    return np.abs(values).max(axis=0)


def named_scenario(name: str, robot, duration: float | None = None):
    """The scenario a name stands for on ``robot``: a campaign variant (``campaign/...``,
    :func:`variant_scenario`) or a registered scenario (``get_scenario``), of ``duration`` [s]
    where given."""
    if name.startswith(PREFIX):
        return variant_scenario(name, robot, duration)
    from .scenarios import get_scenario

    sc = get_scenario(name, robot)
    return sc if duration is None else sc.with_(duration=duration)


def variant_scenario(name: str, robot, duration: float | None = None):
    """The scenario a campaign variant name stands for, on ``robot``'s high-speed reference.

    Parameters
    ----------
    name : str
        See :func:`parse_variant`.
    robot : RobotModel
    duration : float s, optional
        Run length (default the high-speed scenario's); the windows are at T/3 ... 2T/3.

    Returns
    -------
    Scenario
    """
    from ..robot.payload import Payload
    from .scenarios import get_scenario

    kind, value = parse_variant(name)
    if kind == "noise":
        level, seed, base_name = parse_noise(name)
        if base_name.startswith(PREFIX):
            sc = variant_scenario(base_name, robot, duration)
        else:
            sc = get_scenario(base_name, robot)
            sc = sc if duration is None else sc.with_(duration=duration)
        realism = noise_realism(robot, level, seed)
        if realism is None:
            return sc
        return sc.with_(
            name=name, realism=realism, description=f"{sc.description}; sensor noise x{level:g}"
        )
    base = get_scenario("high-speed", robot)
    if duration is not None:
        base = base.with_(duration=duration)
    T = base.duration
    if kind == "impulse":
        pulse = _pulse(IMPULSE_FACTOR * disturbance_peak(robot), T / 3, IMPULSE_WIDTH)
        return base.with_(name=name, disturbance=pulse, description="impulse at T/3")
    if kind == "sine-disturbance":
        sine = _sine(disturbance_peak(robot), SINE_DISTURBANCE_HZ)
        return base.with_(name=name, disturbance=sine, description="sinusoidal disturbance")
    if kind == "mass-change":
        return base.with_(
            name=name,
            mass_scale=wf.waveform(wf.window(1.5, 1.0, T / 3, 2 * T / 3)),
            description="mass x1.5",
        )
    if kind == "tool-mass":
        assert value is not None
        payload = Payload(robot.tool_frame, value, start=T / 3, stop=2 * T / 3)
        return base.with_(name=name, payload=payload, description=payload.describe())
    assert value is not None
    q0, v0 = base.initial_state(robot.n)
    qd0 = np.asarray(base.reference(0.0)[0], dtype=float)
    return base.with_(name=name, q0=qd0 + value, v0=v0, description=f"q(0) = q_d(0) + {value}")
