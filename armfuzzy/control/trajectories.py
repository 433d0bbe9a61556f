"""Joint-space reference trajectories with analytic derivatives.

A reference maps time ``t`` [s] to ``(q_d, v_d, a_d)``, each ``(n,)`` (rad, rad/s, rad/s²);
``sample(t)`` evaluates many times at once, three ``(T, n)`` arrays.

- :func:`high_speed`, :func:`pick_and_place`: the thesis profiles, the same on every joint.
- :class:`ShapedProfile`: a thesis profile centred on a per-joint configuration with per-joint
  amplitudes and stretched time (how the scenarios size the thesis motions for other arms).
- :class:`MinimumJerkReference`: rest-to-rest quintic segments through waypoints;
  :meth:`MinimumJerkReference.for_robot` times them from the robot's velocity limits and checks
  the waypoints against its position limits.
- :class:`SampledReference`: a cubic spline through samples, at rest at both ends.
- :class:`FunctionReference`: any callable ``t -> (q_d, v_d, a_d)``.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..core.errors import InputError
from ..core.jit import HAVE_NUMBA, njit
from ..core.validation import as_float_array, positive_float


class Reference:
    """Base class: ``reference(t) -> (q_d, v_d, a_d)``, each ``(n_joints,)``."""

    n_joints: int

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate at many times: three ``(T, n)`` arrays."""
        rows = [self(float(ti)) for ti in np.asarray(t, dtype=float)]
        return tuple(np.array([r[i] for r in rows]) for i in range(3))  # type: ignore[return-value]

    def tick_values(self, t: np.ndarray) -> np.ndarray:
        """``(T, 3, n)``: q_d, v_d, a_d at the times ``t: (T,) s``, bit for bit what calls of
        the reference give (the compiled simulation loop samples its ticks in blocks with it;
        :meth:`sample` may round differently). This default calls the reference once a time."""
        out = np.empty((len(t), 3, self.n_joints))
        for row, ti in zip(out, np.asarray(t, dtype=float).tolist()):
            row[0], row[1], row[2] = self(ti)
        return out


@dataclass(frozen=True)
class ScalarProfile(Reference):
    """The same scalar profile ``f(t), f'(t), f''(t)`` on every joint."""

    profile: Callable[[float], tuple[float, float, float]]
    n_joints: int = 3
    name: str = "profile"
    _ones: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_ones", np.ones(self.n_joints))

    def __call__(self, t: float):
        q, v, a = self.profile(t)
        ones = self._ones  # scalar * ones: the cheapest way to a fresh (n,) array
        return q * ones, v * ones, a * ones

    def tick_values(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`Reference.tick_values`; compiled for the thesis profiles."""
        own_call = type(self).__call__ is ScalarProfile.__call__  # a subclass may change it
        f = _profile_values(self.profile, t) if own_call else None
        if f is None:
            return super().tick_values(t)
        out = np.empty((f.shape[1], 3, self.n_joints))
        out[...] = f.T[:, :, None]  # x * 1.0 == x: the values __call__ gives
        return out


def high_speed_profile(t: float) -> tuple[float, float, float]:
    """The thesis's high-speed profile (§5.2) at ``t`` [s]: ``1 - cos(pi t)`` rad and its first
    two derivatives."""
    pt = math.pi * t
    return 1.0 - math.cos(pt), math.pi * math.sin(pt), math.pi**2 * math.cos(pt)


def pick_and_place_profile(t: float) -> tuple[float, float, float]:
    """The thesis's pick-and-place profile (§5.3) at ``t`` [s]: ``1 + tanh(10 cos(0.25 t))`` rad
    and its first two derivatives."""
    # q = 1 + tanh(z), z = 10 cos(0.25 t)
    z = 10.0 * math.cos(0.25 * t)
    dz = -2.5 * math.sin(0.25 * t)
    ddz = -0.625 * math.cos(0.25 * t)
    th = math.tanh(z)
    sech2 = 1.0 - th * th
    return 1.0 + th, sech2 * dz, sech2 * ddz - 2.0 * th * sech2 * dz * dz


# The thesis profiles compiled (numba calls the C library's cos, sin and tanh, as math does):
# the reference values of a block of ticks in one call instead of one Python call a tick.
_high_speed_compiled = njit(cache=True, nogil=True)(high_speed_profile)
_pick_and_place_compiled = njit(cache=True, nogil=True)(pick_and_place_profile)


@njit(cache=True, nogil=True)
def _sample_high_speed(t, out):
    for i in range(t.size):
        out[0, i], out[1, i], out[2, i] = _high_speed_compiled(t[i])


@njit(cache=True, nogil=True)
def _sample_pick_and_place(t, out):
    for i in range(t.size):
        out[0, i], out[1, i], out[2, i] = _pick_and_place_compiled(t[i])


_SAMPLERS = {
    high_speed_profile: "_sample_high_speed",
    pick_and_place_profile: "_sample_pick_and_place",
}
#: Samplers checked against the Python profile in this process (name -> agrees bit for bit).
_SAMPLER_AGREES: dict[str, bool] = {}


def _profile_values(profile, t: np.ndarray) -> np.ndarray | None:
    """``(3, T)`` f, f', f'' of a thesis profile at ``t``, computed by its compiled sampler;
    None for any other profile, without numba, or if the sampler's first block did not agree
    bit for bit with the Python profile (then it is never used in this process)."""
    name = _SAMPLERS.get(profile)
    if name is None or not HAVE_NUMBA or _SAMPLER_AGREES.get(name) is False:
        return None
    t = np.ascontiguousarray(t, dtype=float)
    out = np.empty((3, t.size))
    globals()[name](t, out)  # the module attribute: the dispatcher once compiled
    if name not in _SAMPLER_AGREES:
        expected = np.array([profile(ti) for ti in t.tolist()]).reshape(-1, 3).T
        _SAMPLER_AGREES[name] = bool(np.array_equal(out, expected))
        if not _SAMPLER_AGREES[name]:
            return None
    return out


def high_speed(n_joints: int = 3) -> ScalarProfile:
    """Thesis §5.2: q_d(t) = 1 − cos(πt) on every joint (duration 6 s)."""
    return ScalarProfile(high_speed_profile, n_joints, "high-speed 1 - cos(pi t)")


def pick_and_place(n_joints: int = 3) -> ScalarProfile:
    """Thesis §5.3: q_d(t) = 2 + (−1 + tanh(10 cos(0.25 t))) on every joint (duration 12 s)."""
    return ScalarProfile(
        pick_and_place_profile, n_joints, "pick-and-place 1 + tanh(10 cos(0.25 t))"
    )


#: Peak |dq_d/dt| of each thesis profile per rad of amplitude (about its midpoint) [1/s]:
#: 1 − cos(πt) peaks at π; 1 + tanh(10 cos(0.25 t)) at 10 · 0.25 = 2.5, where cos(0.25 t) = 0.
HIGH_SPEED_PEAK_RATE = math.pi
PICK_AND_PLACE_PEAK_RATE = 2.5
#: The thesis profiles' midpoints [rad]: both swing between 0 and 2 (tanh(10) ≈ 1).
PROFILE_MIDPOINT = 1.0


class ShapedProfile(Reference):
    """A thesis profile ``f`` centred on ``center`` with per-joint amplitudes and stretched time:

    q_d(t) = center + amplitude · (f(t / time_scale) − midpoint),
    v_d = amplitude · f'(t/s) / s,  a_d = amplitude · f''(t/s) / s²   (s = ``time_scale``).

    With ``center = midpoint``, ``amplitude = 1`` and ``time_scale = 1`` it is the thesis profile
    itself (up to rounding: the scenarios use :func:`high_speed` and :func:`pick_and_place` on
    the thesis arm, not this class).

    Parameters
    ----------
    profile : callable ``t -> (f, f', f'')``
        Scalar profile (e.g. the thesis's ``1 − cos(πt)``), in rad, rad/s, rad/s².
    center : (n,) rad
        Configuration the motion is centred on.
    amplitude : (n,) rad
        Per-joint scale of ``f − midpoint``; the profiles here swing ``midpoint ± 1``, so the
        joint swings ``center ± amplitude``.
    time_scale : float
        ``s >= 1`` slows the motion down: durations × s, velocities / s, accelerations / s².
    midpoint : float rad
        Value of ``f`` mapped to ``center``.
    name : str
        Label for plots and ``repr``.
    """

    def __init__(
        self,
        profile: Callable[[float], tuple[float, float, float]],
        center: np.ndarray,
        amplitude: np.ndarray,
        time_scale: float = 1.0,
        midpoint: float = PROFILE_MIDPOINT,
        name: str = "profile",
    ):
        center = as_float_array(center, "profile center")
        amplitude = as_float_array(amplitude, "profile amplitude")
        if center.ndim != 1 or amplitude.shape != center.shape:
            raise InputError(
                f"profile center and amplitude must both be (n,), got shapes {center.shape} "
                f"and {amplitude.shape}"
            )
        if not (np.all(np.isfinite(center)) and np.all(np.isfinite(amplitude))):
            raise InputError("profile center and amplitude must be finite")
        self.profile = profile
        self.center = center.copy()
        self.amplitude = amplitude.copy()
        self.time_scale = positive_float(time_scale, "profile time_scale")
        self.midpoint = float(midpoint)
        self.name = name
        self.n_joints = center.size
        self._base = self.center - self.amplitude * self.midpoint
        self._amp_v = self.amplitude / self.time_scale
        self._amp_a = self.amplitude / self.time_scale**2

    def __repr__(self) -> str:
        return f"ShapedProfile({self.name!r}, n_joints={self.n_joints}, s={self.time_scale:g})"

    def __call__(self, t: float):
        f, df, ddf = self.profile(t / self.time_scale)
        return self._base + f * self.amplitude, df * self._amp_v, ddf * self._amp_a

    def tick_values(self, t: np.ndarray) -> np.ndarray:
        """As :meth:`Reference.tick_values`; compiled for the thesis profiles."""
        f = None
        if type(self).__call__ is ShapedProfile.__call__:  # a subclass may change it
            f = _profile_values(self.profile, np.asarray(t, dtype=float) / self.time_scale)
        if f is None:
            return super().tick_values(t)
        out = np.empty((f.shape[1], 3, self.n_joints))
        out[:, 0] = self._base + f[0][:, None] * self.amplitude
        out[:, 1] = f[1][:, None] * self._amp_v
        out[:, 2] = f[2][:, None] * self._amp_a
        return out


@dataclass(frozen=True)
class FunctionReference(Reference):
    """A user reference ``fn(t) -> (q_d, v_d, a_d)``, each ``(n,)`` or a scalar (then the same on
    every joint).

    The first call checks the shapes (an :class:`InputError` names them); after that, float64
    ``(n,)`` arrays are passed through as they come (no copy), anything else is converted.
    """

    fn: Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
    n_joints: int
    _shape: tuple[int] = field(init=False, repr=False, compare=False)
    _checked: bool = field(init=False, repr=False, compare=False)
    _ones: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_shape", (self.n_joints,))
        object.__setattr__(self, "_checked", False)
        object.__setattr__(self, "_ones", np.ones(self.n_joints))

    def __getstate__(self) -> dict:
        # The shape check is a cache: a pickle (a study's fingerprint, a worker's copy) is the
        # same whether or not the reference has been called.
        return {**self.__dict__, "_checked": False}

    def __call__(self, t: float):
        out = self.fn(t)
        if not self._checked:
            self._check(out)
        q, v, a = out
        shape = self._shape
        # Three type/shape tests cost ~0.2 µs; np.broadcast_to cost ~3 µs each.
        if (
            type(q) is np.ndarray
            and type(v) is np.ndarray
            and type(a) is np.ndarray
            and q.shape == shape
            and v.shape == shape
            and a.shape == shape
            and q.dtype == _F64
            and v.dtype == _F64
            and a.dtype == _F64
        ):
            return q, v, a
        return self._vector(q), self._vector(v), self._vector(a)

    def _vector(self, x) -> np.ndarray:
        """``x`` (a scalar or ``(n,)``, checked at the first call) as a float64 ``(n,)`` array;
        a scalar times ones (~0.3 µs: the same values as broadcasting it, ~3 µs)."""
        tx = type(x)
        if tx is float or tx is int or tx is np.float64:
            return x * self._ones
        arr = np.asarray(x, dtype=float)
        return arr if arr.shape == self._shape else arr * self._ones

    def _check(self, out) -> None:
        try:
            q, v, a = out
        except (TypeError, ValueError):
            raise InputError(
                f"reference function must return (q_d, v_d, a_d), got {type(out).__name__} "
                f"{out!r:.80}"
            ) from None
        for label, x in (("q_d", q), ("v_d", v), ("a_d", a)):
            arr = as_float_array(x, f"reference {label}")
            if arr.shape not in ((), self._shape):
                raise InputError(
                    f"reference {label} must be a scalar or shape ({self.n_joints},), "
                    f"got shape {arr.shape}"
                )
        object.__setattr__(self, "_checked", True)


_F64 = np.dtype(np.float64)


class SampledReference(Reference):
    """A reference through sampled positions: a C² cubic spline gives q_d, v_d and a_d.

    With ``boundary="rest"`` (the default) the spline is clamped: zero velocity at the first
    and the last sample, so the reference starts and ends at rest (its acceleration there is
    whatever the samples imply). ``boundary="natural"`` gives the natural spline (zero
    acceleration at the ends, velocity free). Before the first sample the reference holds the
    first position, beyond the last it holds the last, with zero velocity and acceleration.

    Parameters
    ----------
    t : (T,) s
        Sample times, strictly increasing, at least 2.
    q : (T, n) or (T,) rad
        Positions at ``t`` (a 1-D array is one joint).
    boundary : {"rest", "natural"}
        End conditions of the spline (see above).
    """

    def __init__(self, t: np.ndarray, q: np.ndarray, boundary: str = "rest"):
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise InputError("sampled reference: t must be a strictly increasing 1-D array of >= 2")
        if q.ndim == 1:
            q = q[:, None]
        if q.shape[0] != t.size or not np.all(np.isfinite(q)):
            raise InputError(
                f"sampled reference: q must be finite with shape ({t.size}, n), got {q.shape}"
            )
        if boundary not in ("rest", "natural"):
            raise InputError(
                f"sampled reference: boundary must be 'rest' or 'natural', got {boundary!r}"
            )
        bc = "clamped" if boundary == "rest" else "natural"
        self.boundary = boundary
        # scipy.interpolate is imported here, not at module level: it is a third of
        # `import armfuzzy` (0.35 s of 0.6 s) and only sampled references need it.
        from scipy.interpolate import CubicSpline

        self._spline = CubicSpline(t, q, axis=0, bc_type=bc)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        self._t_start = t[0]
        self._t_end = t[-1]
        self._q_start = q[0]
        self._q_end = q[-1]
        self.n_joints = q.shape[1]

    def __call__(self, t: float):
        if t > self._t_end or t < self._t_start:
            z = np.zeros(self.n_joints)
            q = self._q_end if t > self._t_end else self._q_start
            return q.copy(), z, z.copy()
        return self._spline(t), self._d1(t), self._d2(t)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate at many times.

        Parameters
        ----------
        t : (T,) s

        Returns
        -------
        q_d, v_d, a_d : (T, n) rad, rad/s, rad/s²
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        tc = np.clip(t, self._t_start, self._t_end)
        q, v, a = self._spline(tc), self._d1(tc), self._d2(tc)
        outside = (t < self._t_start) | (t > self._t_end)
        v[outside] = 0.0
        a[outside] = 0.0
        return q, v, a


# Minimum-jerk shape p(s) = 10 s³ − 15 s⁴ + 6 s⁵ on s ∈ [0, 1] and the peaks of its derivatives.
MIN_JERK_PEAK_VELOCITY = 1.875  # max p'(s), at s = 1/2: peak v = 1.875 Δq / T
MIN_JERK_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)  # max |p''(s)|: peak |a| = 5.77 Δq / T²


class MinimumJerkReference(Reference):
    """Rest-to-rest motion through waypoints: one minimum-jerk (quintic) segment per pair.

    Segment k goes from waypoint k to k+1 in ``durations[k]`` seconds,

    q_d = w_k + (w_{k+1} − w_k) p(s),  s = (t − t_k) / T_k,  p(s) = 10 s³ − 15 s⁴ + 6 s⁵,

    so velocity and acceleration are zero at every waypoint: the reference starts at rest at
    ``waypoints[0]`` (t = 0), stops at each waypoint and holds the last one after
    :attr:`duration` (and the first one before t = 0). Peak speed of a segment is
    ``1.875 |Δq| / T``, peak acceleration ``5.77 |Δq| / T²``. To choose the durations from a
    robot's limits, use :meth:`for_robot`.

    Parameters
    ----------
    waypoints : (K, n) rad
        K >= 2 configurations (a 1-D array is K waypoints of a 1-joint arm).
    durations : (K − 1,) s
        Duration of each segment, each > 0 (so the waypoint times strictly increase).

    Examples
    --------
    >>> ref = MinimumJerkReference([[0.0, 0.0], [1.0, -0.5]], [2.0])
    >>> ref(1.0)[0].tolist(), ref.duration
    ([0.5, -0.25], 2.0)
    """

    def __init__(self, waypoints: np.ndarray, durations: np.ndarray):
        w = as_float_array(waypoints, "waypoints")
        if w.ndim == 1:
            w = w[:, None]
        if w.ndim != 2 or w.shape[0] < 2 or w.shape[1] < 1:
            raise InputError(f"waypoints must have shape (K >= 2, n), got shape {w.shape}")
        if not np.all(np.isfinite(w)):
            bad = np.argwhere(~np.isfinite(w))[0]
            raise InputError(f"waypoint {bad[0]} is not finite: {w[bad[0]]}")
        T = as_float_array(durations, "segment durations").reshape(-1)
        if T.size != w.shape[0] - 1:
            raise InputError(
                f"{w.shape[0]} waypoints need {w.shape[0] - 1} segment durations, got {T.size}"
            )
        bad = np.flatnonzero(~(np.isfinite(T) & (T > 0)))
        if bad.size:
            raise InputError(
                f"segment durations must be finite and > 0 s (waypoint times strictly "
                f"increasing); segment {bad[0]} has {float(T[bad[0]])!r} s"
            )
        self.waypoints = w.copy()
        self.durations = T.copy()
        self.times = np.concatenate(([0.0], np.cumsum(T)))
        self.n_joints = w.shape[1]
        self._delta = np.diff(w, axis=0)
        self._times = self.times.tolist()
        self._T = T.tolist()
        self._t_end = self._times[-1]
        self._first = w[0].copy()
        self._last = w[-1].copy()

    @classmethod
    def at_times(cls, waypoints: np.ndarray, times: np.ndarray) -> MinimumJerkReference:
        """The reference passing waypoint k at ``times[k]``.

        Parameters
        ----------
        waypoints : (K, n) rad
        times : (K,) s
            Strictly increasing, ``times[0] = 0``.
        """
        t = as_float_array(times, "waypoint times").reshape(-1)
        if t.size < 1 or t[0] != 0.0:
            raise InputError(f"waypoint times must start at 0 s, got {t[:1].tolist()}")
        steps = np.diff(t)
        bad = np.flatnonzero(~(steps > 0))
        if bad.size:
            k = int(bad[0])
            raise InputError(
                f"waypoint times must be strictly increasing: times[{k + 1}] = {float(t[k + 1])!r} "
                f"s follows times[{k}] = {float(t[k])!r} s"
            )
        return cls(waypoints, steps)

    @classmethod
    def for_robot(
        cls,
        robot,
        waypoints: np.ndarray,
        *,
        q0: np.ndarray | None = None,
        velocity_fraction: float = 0.5,
        min_duration: float = 0.5,
    ) -> MinimumJerkReference:
        """Time rest-to-rest segments through ``waypoints`` from the robot's velocity limits.

        Each segment lasts ``max(min_duration, max_j 1.875 |Δq_j| / (velocity_fraction ·
        v_max,j))``: the joint that needs longest peaks at ``velocity_fraction`` of its limit,
        the others stay below theirs (joints without a velocity limit do not constrain it).

        Parameters
        ----------
        robot : RobotModel
            Or any object with ``n``, ``joint_names``, ``position_lower``, ``position_upper``
            and ``velocity_limit`` (``(n,)``, ±inf where undeclared).
        waypoints : (K, n) rad
            Configurations to pass through, each within the position limits. A 1-D array of
            length n (n > 1) is one waypoint; for a 1-joint arm a 1-D array is K waypoints.
        q0 : (n,) rad, optional
            Initial state. When given and not equal to ``waypoints[0]`` (within 1e-9 rad), it is
            prepended as the first waypoint, so the reference starts at the initial state.
            Default: the first waypoint is the initial state.
        velocity_fraction : float
            Peak speed as a fraction of the velocity limit, in (0, 1] (default 0.5).
        min_duration : float s
            Shortest segment (default 0.5 s): bounds the acceleration of short moves and
            times the moves of joints without a velocity limit.

        Raises
        ------
        InputError
            A waypoint (or ``q0``) with the wrong length, or outside the position limits
            (the message names the waypoint index, the joint and the limit).
        """
        n = int(robot.n)
        names = list(getattr(robot, "joint_names", [f"joint {j}" for j in range(n)]))
        w = as_float_array(waypoints, "waypoints")
        if w.ndim == 1:
            w = w[:, None] if n == 1 else w[None, :]
        if w.ndim != 2:
            raise InputError(f"waypoints must have shape (K, {n}), got shape {w.shape}")
        if w.shape[1] != n:
            raise InputError(
                f"waypoints have {w.shape[1]} values per waypoint (shape {w.shape}), but the "
                f"robot has {n} joints ({', '.join(names)})"
            )
        if not np.all(np.isfinite(w)):
            bad = np.argwhere(~np.isfinite(w))[0]
            raise InputError(f"waypoint {bad[0]} is not finite: {w[bad[0]]}")
        lo = np.asarray(robot.position_lower, dtype=float)
        hi = np.asarray(robot.position_upper, dtype=float)
        _check_within(w, lo, hi, names, "waypoint {k}")
        if q0 is not None:
            q0 = as_float_array(q0, "q0").reshape(-1)
            if q0.size != n or not np.all(np.isfinite(q0)):
                raise InputError(f"q0 must be finite with shape ({n},), got {np.shape(q0)}")
            _check_within(q0[None, :], lo, hi, names, "initial state q0")
            if np.max(np.abs(q0 - w[0])) > 1e-9:
                w = np.vstack([q0, w])
        if w.shape[0] < 2:
            raise InputError("a rest-to-rest reference needs at least 2 waypoints (or q0 and 1)")
        frac = positive_float(velocity_fraction, "velocity_fraction")
        if frac > 1:
            raise InputError(f"velocity_fraction must be in (0, 1], got {velocity_fraction!r}")
        t_min = positive_float(min_duration, "min_duration", "s")
        vmax = np.asarray(robot.velocity_limit, dtype=float)
        # inf limits give 0 s here: those joints never set the pace.
        need = MIN_JERK_PEAK_VELOCITY * np.abs(np.diff(w, axis=0)) / (frac * vmax)
        durations = np.maximum(t_min, need.max(axis=1))
        return cls(w, durations)

    @property
    def duration(self) -> float:
        """Time of the last waypoint [s]; the reference holds it afterwards."""
        return self._t_end

    @property
    def peak_velocity(self) -> np.ndarray:
        """Peak |v_d| of each joint over the whole reference [rad/s], ``(n,)``."""
        return (MIN_JERK_PEAK_VELOCITY * np.abs(self._delta) / self.durations[:, None]).max(0)

    @property
    def peak_acceleration(self) -> np.ndarray:
        """Peak |a_d| of each joint over the whole reference [rad/s²], ``(n,)``."""
        peak = MIN_JERK_PEAK_ACCELERATION * np.abs(self._delta) / self.durations[:, None] ** 2
        return peak.max(0)

    def __repr__(self) -> str:
        return (
            f"MinimumJerkReference({self.waypoints.shape[0]} waypoints, n_joints="
            f"{self.n_joints}, duration={self._t_end:g} s)"
        )

    def __call__(self, t: float):
        if t >= self._t_end or t <= 0.0:
            z = np.zeros(self.n_joints)
            return (self._last if t > 0.0 else self._first).copy(), z, z.copy()
        k = bisect_right(self._times, t) - 1
        T = self._T[k]
        s = (t - self._times[k]) / T
        s2 = s * s
        p = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
        dp = 30.0 * s2 * (1.0 - s) * (1.0 - s) / T
        ddp = 60.0 * s * (1.0 + s * (-3.0 + 2.0 * s)) / (T * T)
        d = self._delta[k]
        return self.waypoints[k] + p * d, dp * d, ddp * d

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate at many times at once (vectorised).

        Parameters
        ----------
        t : (T,) s

        Returns
        -------
        q_d, v_d, a_d : (T, n) rad, rad/s, rad/s²
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        tc = np.clip(t, 0.0, self._t_end)
        k = np.clip(np.searchsorted(self.times, tc, side="right") - 1, 0, self.durations.size - 1)
        T = self.durations[k]
        s = ((tc - self.times[k]) / T)[:, None]
        Tc = T[:, None]
        d = self._delta[k]
        p = s**3 * (10.0 + s * (-15.0 + 6.0 * s))
        dp = 30.0 * s**2 * (1.0 - s) ** 2 / Tc
        ddp = 60.0 * s * (1.0 + s * (-3.0 + 2.0 * s)) / Tc**2
        return self.waypoints[k] + p * d, dp * d, ddp * d


def _check_within(w: np.ndarray, lo: np.ndarray, hi: np.ndarray, names, label: str) -> None:
    """Raise naming the first waypoint row and joint of ``w`` outside ``[lo, hi]``."""
    below, above = w < lo, w > hi
    bad = np.argwhere(below | above)
    if bad.size:
        k, j = (int(x) for x in bad[0])
        side, limit = ("lower", lo[j]) if below[k, j] else ("upper", hi[j])
        raise InputError(
            f"{label.format(k=k)}: joint {names[j]!r} = {w[k, j]:.6g} rad is "
            f"{'below' if side == 'lower' else 'above'} its {side} position limit "
            f"{limit:.6g} rad (range [{lo[j]:.6g}, {hi[j]:.6g}])"
        )


def as_reference(ref: Reference | Callable, n_joints: int) -> Reference:
    """Accept a :class:`Reference` or a plain callable ``t -> (q_d, v_d, a_d)``."""
    if isinstance(ref, Reference):
        if ref.n_joints != n_joints:
            raise InputError(f"reference has {ref.n_joints} joints, the robot {n_joints}")
        return ref
    if callable(ref):
        return FunctionReference(ref, n_joints)
    raise InputError(f"reference must be a Reference or a callable t -> (q, v, a), got {ref!r}")
