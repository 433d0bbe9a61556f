"""Time functions as data: the disturbances and mass schedules of the built-in scenarios.

A :class:`Waveform` is a sum of terms, optionally scaled per joint and per batch member::

    w(t) = m_b * ((term_1(t) + term_2(t) + ...) * s_j)

with the terms

=========  ===========================================  ==============================
constant   ``a``                                          :func:`constant`
sine       ``a sin(omega (t - t0))``                      :func:`sine`
step       ``a`` for ``t >= start``, else 0               :func:`step`
window     ``inside`` for ``start <= t < stop``, else      :func:`window`
           ``outside``
=========  ===========================================  ==============================

and ``a``, ``inside``, ``outside`` scalars or per joint ``(n,)``. Calling a waveform is its
definition (Python floats and :func:`math.sin`, summed left to right), which the reference
simulation loop uses; the compiled loop evaluates :meth:`Waveform.packed` in a numba kernel with
the same operations in the same order (numba's ``math.sin`` is the C library's, as CPython's), so
the two give the same bits -- the tests hold them so. Because a waveform is data, a run with one
keeps the compiled loop; any other callable disturbance runs on the reference loop.

A :class:`PiecewiseConstant` is a mass schedule as data whose values may differ per batch member
(``(B, n)``): the sweeps' model errors and per-arm payload windows. The compiled loop keeps it too
(each arm then gets its own Pinocchio model, as on the reference loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError

#: Term kinds (the first number of a packed term).
CONSTANT, SINE, STEP, WINDOW = 0, 1, 2, 3
_KIND_NAMES = {CONSTANT: "constant", SINE: "sine", STEP: "step", WINDOW: "window"}
#: Packed head: number of terms, joints, whether a joint scale follows, member-scale length.
HEAD = 4


def _value(x: object, what: str) -> float | np.ndarray:
    """A finite scalar (kept a Python float) or a finite 1-D array (read-only copy)."""
    if isinstance(x, bool | str | bytes) or x is None:
        raise InputError(f"waveform {what} must be a number or per-joint numbers, got {x!r}")
    arr = np.array(x, dtype=float)
    if arr.ndim > 1 or not np.all(np.isfinite(arr)):
        raise InputError(
            f"waveform {what} must be finite, a scalar or per joint (n,), got {arr.tolist()}"
        )
    if arr.ndim == 0:
        return float(arr)
    arr.setflags(write=False)
    return arr


def _time(x: object, what: str, allow_inf: bool = False) -> float:
    try:
        value = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"waveform {what} must be a number, got {x!r}") from None
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise InputError(f"waveform {what} must be finite, got {x!r}")
    return value


@dataclass(frozen=True, eq=False)
class Term:
    """One term of a :class:`Waveform` (build it with :func:`constant`, :func:`sine`,
    :func:`step` or :func:`window`). ``p1, p2``: omega [rad/s] and t0 [s] of a sine, start [s]
    of a step, start and stop [s] of a window."""

    kind: int
    a: float | np.ndarray
    b: float | np.ndarray = 0.0
    p1: float = 0.0
    p2: float = 0.0

    def __post_init__(self):
        if self.kind not in _KIND_NAMES:
            raise InputError(
                f"waveform term kind {self.kind!r} is not one of {sorted(_KIND_NAMES)} "
                "(build terms with constant, sine, step or window)"
            )
        for name in ("a", "b"):
            object.__setattr__(self, name, _value(getattr(self, name), f"term value {name}"))
        for name in ("p1", "p2"):
            object.__setattr__(self, name, _time(getattr(self, name), name, True))

    def __call__(self, t: float):
        kind = self.kind
        if kind == CONSTANT:
            return self.a
        if kind == SINE:
            return self.a * math.sin(self.p1 * (t - self.p2))
        if kind == STEP:
            return self.a if t >= self.p1 else self.b
        return self.a if self.p1 <= t < self.p2 else self.b

    def size(self) -> int | None:
        """The per-joint length of its values, None for scalars."""
        sizes = {np.size(v) for v in (self.a, self.b) if np.ndim(v) == 1}
        if len(sizes) > 1:
            raise InputError(f"{_KIND_NAMES[self.kind]} term: values of lengths {sorted(sizes)}")
        return sizes.pop() if sizes else None


def constant(a) -> Term:
    """``a`` [unit of the waveform]."""
    return Term(CONSTANT, _value(a, "constant"))


def sine(amplitude, omega: float, t0: float = 0.0) -> Term:
    """``amplitude sin(omega (t - t0))``; ``omega`` rad/s, ``t0`` s."""
    return Term(SINE, _value(amplitude, "amplitude"), 0.0, _time(omega, "omega"), _time(t0, "t0"))


def step(amplitude, start: float) -> Term:
    """``amplitude`` for ``t >= start`` [s], else 0 (of the amplitude's shape)."""
    a = _value(amplitude, "step amplitude")
    zero = 0.0 if isinstance(a, float) else _value(np.zeros_like(a), "step")
    return Term(STEP, a, zero, _time(start, "step start"))


def window(inside, outside, start: float, stop: float) -> Term:
    """``inside`` for ``start <= t < stop`` [s], else ``outside``."""
    lo, hi = _time(start, "window start", True), _time(stop, "window stop", True)
    if not lo < hi:
        raise InputError(f"waveform window needs start < stop, got [{start}, {stop})")
    a, b = _value(inside, "inside value"), _value(outside, "outside value")
    # One value shape at every time: a scalar beside per-joint values takes their shape.
    if isinstance(a, float) and not isinstance(b, float):
        a = _value(np.full(b.shape, a), "inside value")
    elif isinstance(b, float) and not isinstance(a, float):
        b = _value(np.full(a.shape, b), "outside value")
    return Term(WINDOW, a, b, lo, hi)


@dataclass(frozen=True, eq=False)
class Waveform:
    """``m_b ((term_1 + term_2 + ...) s_j)`` as a function of time (see the module docstring).

    Parameters
    ----------
    terms : tuple of Term
        At least one; summed left to right.
    joint_scale : (n,), optional
        ``s_j``, multiplying the sum.
    member_scale : float or (B,), optional
        ``m_b``: one factor for every arm (a float) or one per arm of a batch; the value is
        then ``(B, n)`` (``n_joints`` needed).
    n_joints : int, optional
        The arm's joints, for a per-member scale.
    """

    terms: tuple[Term, ...]
    joint_scale: np.ndarray | None = None
    member_scale: float | np.ndarray | None = None
    n_joints: int | None = None

    def __post_init__(self):
        terms = tuple(self.terms)
        if not terms or not all(isinstance(t, Term) for t in terms):
            raise InputError(f"a waveform needs one or more Terms, got {self.terms!r}")
        object.__setattr__(self, "terms", terms)
        sizes = {s for s in (t.size() for t in terms) if s is not None}
        if self.joint_scale is not None:
            js = _value(self.joint_scale, "joint scale")
            if np.ndim(js) != 1:
                raise InputError(f"waveform joint scale must be (n,), got {self.joint_scale!r}")
            object.__setattr__(self, "joint_scale", js)
            sizes.add(np.size(js))
        if self.member_scale is not None:
            ms = _value(self.member_scale, "member scale")
            object.__setattr__(self, "member_scale", ms)
            if np.ndim(ms) == 1:
                if self.n_joints is None:
                    raise InputError("a per-member waveform scale needs n_joints")
                sizes.add(int(self.n_joints))
        if len(sizes) > 1:
            raise InputError(f"waveform values have different lengths {sorted(sizes)}")
        # The per-member product as the sweeps have always formed it: (B, 1) * ((1, n) * x).
        if np.ndim(self.member_scale) == 1:
            assert self.n_joints is not None
            column = np.asarray(self.member_scale)[:, None]
            object.__setattr__(self, "_column", column)
            object.__setattr__(self, "_ones", np.ones((1, int(self.n_joints))))

    def __call__(self, t: float):
        """The value at ``t`` [s]: a float, ``(n,)`` or ``(B, n)``."""
        terms = self.terms
        x = terms[0](t)
        for term in terms[1:]:
            x = x + term(t)
        if self.joint_scale is not None:
            x = x * self.joint_scale
        m = self.member_scale
        if m is None:
            return x
        if isinstance(m, float):
            return m * np.asarray(x, dtype=float)
        return self._column * (self._ones * np.asarray(x, dtype=float))  # type: ignore[attr-defined]

    # ------------------------------------------------------------------ building others
    def scaled(self, joint_scale) -> Waveform:
        """This waveform times ``joint_scale`` (n,) per joint."""
        if self.joint_scale is not None or self.member_scale is not None:
            raise InputError("this waveform is already scaled; scale its terms instead")
        return Waveform(self.terms, joint_scale=joint_scale)

    def per_member(self, scale, n_joints: int | None = None) -> Waveform:
        """This waveform times ``scale``: a float for every arm, or ``(B,)`` per arm of a batch
        (then ``n_joints`` is needed and the value is ``(B, n)``)."""
        if self.member_scale is not None:
            raise InputError("this waveform already has a member scale")
        return Waveform(self.terms, self.joint_scale, scale, n_joints)

    def window_bounds(self) -> tuple[float, float] | None:
        """``(start, stop)`` [s] of a waveform that is one window, else None."""
        if len(self.terms) == 1 and self.terms[0].kind == WINDOW:
            return self.terms[0].p1, self.terms[0].p2
        return None

    # ------------------------------------------------------------------ the compiled form
    def value_shape(self, n: int) -> tuple[int, ...]:
        """The shape of a value on an arm of ``n`` joints."""
        ms = self.member_scale
        if isinstance(ms, np.ndarray):
            return (ms.size, n)
        if self.joint_scale is not None or any(t.size() is not None for t in self.terms):
            return (n,)
        return ()

    def packed(self, n: int) -> np.ndarray:
        """One float64 array for the compiled loop's kernel (:mod:`armfuzzy.sim._tick_kernel`):
        ``[n_terms, n, has_joint_scale, member_length]``, per term ``[kind, p1, p2, 0, a (n),
        b (n)]``, then the joint scale (n) and the member scale."""
        for term in self.terms:
            size = term.size()
            if size is not None and size != n:
                raise InputError(f"waveform has values for {size} joints, the arm {n}")
        ms = self.member_scale
        m_len = 0 if ms is None else (1 if np.ndim(ms) == 0 else int(np.size(ms)))
        parts: list[np.ndarray] = [
            np.array([len(self.terms), n, float(self.joint_scale is not None), m_len], float)
        ]
        for term in self.terms:
            parts.append(np.array([term.kind, term.p1, term.p2, 0.0]))
            parts.append(np.broadcast_to(np.asarray(term.a, float), (n,)))
            parts.append(np.broadcast_to(np.asarray(term.b, float), (n,)))
        if self.joint_scale is not None:
            parts.append(np.asarray(self.joint_scale, float))
        if ms is not None:
            parts.append(np.atleast_1d(np.asarray(ms, float)))
        return np.ascontiguousarray(np.concatenate(parts))


def waveform(*terms: Term) -> Waveform:
    """A :class:`Waveform` summing ``terms`` left to right."""
    return Waveform(tuple(terms))


class PiecewiseConstant:
    """``values[k]`` for ``times[k-1] <= t < times[k]`` (``values[0]`` before ``times[0]``, the
    last after the last time): a pure function of time whose values are arrays of any one shape
    (a scalar, ``(n,)``, ``(B, n)``), returned as the same read-only objects at every call.

    Parameters
    ----------
    values : sequence of float or array
        One more than ``times``, all of one shape.
    times : sequence of float s
        Increasing switch times.
    """

    __slots__ = ("times", "values")

    def __init__(self, values, times=()) -> None:
        vals: list[float | np.ndarray] = []
        for i, v in enumerate(values):
            try:
                a = np.array(v, dtype=float)
            except (TypeError, ValueError):
                a = np.array(np.nan)
            if isinstance(v, bool | str | bytes) or a.ndim > 2 or not np.all(np.isfinite(a)):
                raise InputError(
                    f"piecewise-constant value {i} must be finite numbers (a scalar, (n,) or "
                    f"(B, n)), got {v!r}"
                )
            a.setflags(write=False)
            vals.append(a if a.ndim else float(a))
        ts = tuple(
            _time(t, f"piecewise-constant time {i}", allow_inf=True) for i, t in enumerate(times)
        )
        if len(vals) != len(ts) + 1:
            raise InputError(
                f"a piecewise-constant function needs one value more than times: got "
                f"{len(vals)} values and {len(ts)} times"
            )
        if any(b <= a for a, b in zip(ts, ts[1:])):
            raise InputError(f"piecewise-constant times must increase, got {list(ts)}")
        if len({np.shape(v) for v in vals}) != 1:
            raise InputError(
                f"piecewise-constant values have different shapes "
                f"{sorted({np.shape(v) for v in vals})}"
            )
        self.values: tuple[float | np.ndarray, ...] = tuple(vals)
        self.times: tuple[float, ...] = ts

    @classmethod
    def window(cls, inside, outside, start: float, stop: float) -> PiecewiseConstant:
        """``inside`` for ``start <= t < stop``, else ``outside``."""
        return cls((outside, inside, outside), (start, stop))

    def __call__(self, t: float):
        """The value at ``t`` [s] (the stored object itself: do not write into it)."""
        k = 0
        for switch in self.times:
            if t < switch:
                break
            k += 1
        return self.values[k]

    def __repr__(self) -> str:
        shape = np.shape(self.values[0])
        return f"PiecewiseConstant({len(self.values)} values of shape {shape}, times={self.times})"


#: No disturbance, packed (no terms).
NONE_PACKED = np.zeros(HEAD)

__all__ = [
    "PiecewiseConstant",
    "Term",
    "Waveform",
    "constant",
    "sine",
    "step",
    "waveform",
    "window",
]
