"""Joint-space reference trajectories with analytic derivatives.

A reference maps time ``t`` [s] to ``(q_d, v_d, a_d)``, each ``(n,)`` (rad, rad/s, rad/s²).
The thesis references apply the same scalar profile to every joint.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from .errors import InputError


class Reference:
    """Base class: ``reference(t) -> (q_d, v_d, a_d)``, each ``(n_joints,)``."""

    n_joints: int

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate at many times: three ``(T, n)`` arrays."""
        rows = [self(float(ti)) for ti in np.asarray(t, dtype=float)]
        return tuple(np.array([r[i] for r in rows]) for i in range(3))  # type: ignore[return-value]


@dataclass(frozen=True)
class ScalarProfile(Reference):
    """The same scalar profile ``f(t), f'(t), f''(t)`` on every joint."""

    profile: Callable[[float], tuple[float, float, float]]
    n_joints: int = 3
    name: str = "profile"

    def __post_init__(self):
        object.__setattr__(self, "_ones", np.ones(self.n_joints))

    def __call__(self, t: float):
        q, v, a = self.profile(t)
        ones = self._ones  # scalar * ones: the cheapest way to a fresh (n,) array
        return q * ones, v * ones, a * ones


def _high_speed(t: float) -> tuple[float, float, float]:
    pt = math.pi * t
    return 1.0 - math.cos(pt), math.pi * math.sin(pt), math.pi**2 * math.cos(pt)


def _pick_and_place(t: float) -> tuple[float, float, float]:
    # q = 1 + tanh(z), z = 10 cos(0.25 t)
    z = 10.0 * math.cos(0.25 * t)
    dz = -2.5 * math.sin(0.25 * t)
    ddz = -0.625 * math.cos(0.25 * t)
    th = math.tanh(z)
    sech2 = 1.0 - th * th
    return 1.0 + th, sech2 * dz, sech2 * ddz - 2.0 * th * sech2 * dz * dz


def high_speed(n_joints: int = 3) -> ScalarProfile:
    """Thesis §5.2: q_d(t) = 1 − cos(πt) on every joint (duration 6 s)."""
    return ScalarProfile(_high_speed, n_joints, "high-speed 1 - cos(pi t)")


def pick_and_place(n_joints: int = 3) -> ScalarProfile:
    """Thesis §5.3: q_d(t) = 2 + (−1 + tanh(10 cos(0.25 t))) on every joint (duration 12 s)."""
    return ScalarProfile(_pick_and_place, n_joints, "pick-and-place 1 + tanh(10 cos(0.25 t))")


@dataclass(frozen=True)
class FunctionReference(Reference):
    """A user reference ``fn(t) -> (q_d, v_d, a_d)``, each ``(n,)``."""

    fn: Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
    n_joints: int

    def __call__(self, t: float):
        q, v, a = self.fn(t)
        return tuple(
            np.broadcast_to(np.asarray(x, dtype=float), (self.n_joints,)) for x in (q, v, a)
        )


class SampledReference(Reference):
    """A reference through sampled positions: a C² cubic spline gives q_d, v_d and a_d.

    ``t``: (T,) strictly increasing [s]; ``q``: (T, n) rad. Beyond the last sample the reference
    holds the last position with zero velocity and acceleration.
    """

    def __init__(self, t: np.ndarray, q: np.ndarray):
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
        self._spline = CubicSpline(t, q, axis=0, bc_type="natural")
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        self._t_end = t[-1]
        self._q_end = q[-1]
        self.n_joints = q.shape[1]

    def __call__(self, t: float):
        if t > self._t_end:
            z = np.zeros(self.n_joints)
            return self._q_end.copy(), z, z.copy()
        return self._spline(t), self._d1(t), self._d2(t)


def as_reference(ref: Reference | Callable, n_joints: int) -> Reference:
    """Accept a :class:`Reference` or a plain callable ``t -> (q_d, v_d, a_d)``."""
    if isinstance(ref, Reference):
        if ref.n_joints != n_joints:
            raise InputError(f"reference has {ref.n_joints} joints, the robot {n_joints}")
        return ref
    if callable(ref):
        return FunctionReference(ref, n_joints)
    raise InputError(f"reference must be a Reference or a callable t -> (q, v, a), got {ref!r}")
