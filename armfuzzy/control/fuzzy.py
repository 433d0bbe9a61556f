"""Vectorised two-input Mamdani fuzzy inference with triangular sets.

Each variable is a *Ruspini partition*: triangular sets whose peaks are the sorted
``centres``; set k rises from centre k−1 to centre k and falls to centre k+1, so neighbours
overlap by 50 % and the memberships of any point sum to 1. The universe is
``[centres[0], centres[-1]]``; inputs are scaled by a factor and clipped into it, which makes the
outer sets shouldered (membership 1 beyond the ends). Inference: AND = min, implication = min
(clipping), aggregation = max, centroid defuzzification.

Because of the partition, at most 2 × 2 = 4 rules fire for any input pair, so the engine looks up
exactly those four (no loop over 49 rules, no Python loop over elements): any array shape of inputs
is evaluated at once.

Defuzzification
---------------
``"exact"`` (default) is the thesis's continuous centroid (4.40), ∫u μ(u) du / ∫μ(u) du. Between
two neighbouring output centres the aggregate is ``max(min(a, 1−t), min(b, t))`` in the local
coordinate t ∈ [0, 1], a piecewise-linear function whose crossing point is known in closed form,
so both integrals are evaluated exactly (no sampling error, no sample-count parameter).
``"sampled"`` is what MATLAB's ``evalfis`` computes: the discrete centroid Σ u_i μ(u_i) / Σ μ(u_i)
over ``n_samples`` evenly spaced points (101 in MATLAB). It converges to the exact one as
``n_samples`` grows -- as O(1/n_samples) when the aggregate is non-zero at a universe end, since
the plain sum weights the end samples fully -- and is offered to compare with MATLAB results.

Backends
--------
The exact centroid has two implementations: a vectorised numpy reference and a compiled numba
kernel (:mod:`armfuzzy.control.kernels`) that the tests hold equal to it. ``backend="auto"`` uses
numba when it is installed. The sampled centroid is numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..core.errors import InputError
from ..core.validation import choice
from . import kernels as _fuzzy_kernel

DEFUZZIFIERS = ("exact", "sampled")
BACKENDS = ("auto", "numba", "numpy")


@dataclass(frozen=True)
class FuzzyVariable:
    """A linguistic variable: triangular sets forming a Ruspini partition of its universe.

    Parameters
    ----------
    name : str
    centres : sequence of float, strictly increasing, at least 2
        Peaks of the sets; the universe is ``[centres[0], centres[-1]]`` (in the variable's units).
    labels : sequence of str, one per set
    """

    name: str
    centres: tuple[float, ...]
    labels: tuple[str, ...]

    def __post_init__(self):
        c = np.asarray(self.centres, dtype=float)
        if c.ndim != 1 or c.size < 2:
            raise InputError(f"fuzzy variable {self.name!r}: needs >= 2 set centres, got {c}")
        if not np.all(np.isfinite(c)):
            raise InputError(f"fuzzy variable {self.name!r}: set centres must be finite, got {c}")
        if np.any(np.diff(c) <= 0):
            raise InputError(
                f"fuzzy variable {self.name!r}: set centres must be strictly increasing, got {c}"
            )
        if len(self.labels) != c.size or len(set(self.labels)) != c.size:
            raise InputError(
                f"fuzzy variable {self.name!r}: need {c.size} distinct labels, got {self.labels}"
            )
        object.__setattr__(self, "centres", tuple(float(x) for x in c))
        object.__setattr__(self, "labels", tuple(self.labels))

    @classmethod
    def uniform(cls, name: str, low: float, high: float, labels: Sequence[str]) -> FuzzyVariable:
        """Sets evenly spaced on ``[low, high]`` with 50 % overlap (peaks at both ends)."""
        if not high > low:
            raise InputError(f"fuzzy variable {name!r}: need low < high, got [{low}, {high}]")
        return cls(name, tuple(np.linspace(low, high, len(labels))), tuple(labels))

    @property
    def universe(self) -> tuple[float, float]:
        return self.centres[0], self.centres[-1]

    @property
    def n_sets(self) -> int:
        return len(self.centres)

    def membership(self, x: ArrayLike) -> np.ndarray:
        """Membership of each set at ``x`` (clipped into the universe): ``(..., n_sets)``."""
        c = np.asarray(self.centres)
        xc = np.clip(np.asarray(x, dtype=float), c[0], c[-1])
        # Triangle k: peak c[k], feet c[k-1] and c[k+1]; outer half-triangles end at the universe.
        left = np.concatenate(([c[0] - 1.0], c[:-1]))
        right = np.concatenate((c[1:], [c[-1] + 1.0]))
        xe = xc[..., None]
        rise = (xe - left) / (c - left)
        fall = (right - xe) / (right - c)
        return np.clip(np.minimum(rise, fall), 0.0, 1.0)

    def index_of(self, label: str) -> int:
        """Index of the set called ``label``; an unknown label lists the valid ones."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise InputError(
                f"unknown fuzzy set {label!r} of {self.name!r}; sets: {', '.join(self.labels)}"
            ) from None


@dataclass(frozen=True, eq=False)
class MamdaniSystem:
    """Two-input, one-output Mamdani system on Ruspini partitions.

    Parameters
    ----------
    inputs : (FuzzyVariable, FuzzyVariable)
        Row variable (first input) and column variable (second input).
    output : FuzzyVariable
    rules : (n1, n2) array of output labels (str) or output set indices (int)
        ``rules[i][j]`` is the consequent of "IF x is inputs[0].labels[i] AND y is
        inputs[1].labels[j]".
    input_scales : (float, float), > 0
        Each input is multiplied by its factor before being clipped into its universe.
    defuzzifier : {"exact", "sampled"}
    n_samples : int
        Output samples of the ``"sampled"`` centroid (MATLAB uses 101).
    name : str
        Used in error messages.
    backend : {"auto", "numba", "numpy"}
        Implementation of the exact centroid (see the module docstring).
    """

    inputs: tuple[FuzzyVariable, FuzzyVariable]
    output: FuzzyVariable
    rules: np.ndarray
    input_scales: tuple[float, float] = (1.0, 1.0)
    defuzzifier: str = "exact"
    n_samples: int = 101
    name: str = "mamdani"
    backend: str = "auto"
    _table: np.ndarray = field(init=False, repr=False, compare=False)
    # Geometry of the fast path, derived in __post_init__ (hence set with object.__setattr__).
    _c: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)
    _h: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)
    _co: np.ndarray = field(init=False, repr=False, compare=False)
    _ho: np.ndarray = field(init=False, repr=False, compare=False)
    _out_ids: np.ndarray = field(init=False, repr=False, compare=False)
    _flat_table: np.ndarray = field(init=False, repr=False, compare=False)
    _compiled: bool = field(init=False, repr=False, compare=False)
    _co_full: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if len(self.inputs) != 2:
            raise InputError(
                f"{self.name}: needs exactly 2 input variables, got {len(self.inputs)}"
            )
        n1, n2 = self.inputs[0].n_sets, self.inputs[1].n_sets
        raw = np.asarray(self.rules, dtype=object)
        if raw.shape != (n1, n2):
            raise InputError(
                f"{self.name}: rule table must have shape ({n1}, {n2}) "
                f"(sets of {self.inputs[0].name!r} x sets of {self.inputs[1].name!r}), "
                f"got {raw.shape}"
            )
        table = np.empty((n1, n2), dtype=np.intp)
        for idx, entry in np.ndenumerate(raw):
            if isinstance(entry, str):
                table[idx] = self.output.index_of(entry)
            elif isinstance(entry, (int, np.integer)) and 0 <= int(entry) < self.output.n_sets:
                table[idx] = int(entry)
            else:
                raise InputError(
                    f"{self.name}: rule {idx} names unknown output set {entry!r}; "
                    f"sets: {', '.join(self.output.labels)} or indices 0..{self.output.n_sets - 1}"
                )
        scales = tuple(float(s) for s in self.input_scales)
        if len(scales) != 2 or not all(np.isfinite(s) and s > 0 for s in scales):
            raise InputError(
                f"{self.name}: input scaling factors must be finite and > 0, got {scales}"
            )
        choice(self.defuzzifier, DEFUZZIFIERS, "defuzzifier")
        choice(self.backend, BACKENDS, "fuzzy backend")
        if self.backend == "numba" and not _fuzzy_kernel.HAVE_NUMBA:
            raise InputError("fuzzy backend 'numba' needs numba: pip install numba")
        if int(self.n_samples) != self.n_samples or self.n_samples < 2:
            raise InputError(
                f"{self.name}: n_samples must be an integer >= 2, got {self.n_samples}"
            )
        table.setflags(write=False)
        object.__setattr__(
            self,
            "rules",
            np.array([[self.output.labels[k] for k in row] for row in table], dtype=object),
        )
        object.__setattr__(self, "input_scales", scales)
        object.__setattr__(self, "_table", table)
        # Precomputed geometry of the fast path.
        c1, c2, co = (np.asarray(v.centres) for v in (*self.inputs, self.output))
        object.__setattr__(self, "_c", (c1, c2))
        object.__setattr__(self, "_h", (np.diff(c1), np.diff(c2)))
        object.__setattr__(self, "_co", co[:-1])
        object.__setattr__(self, "_ho", np.diff(co))
        object.__setattr__(self, "_out_ids", np.arange(self.output.n_sets))
        object.__setattr__(self, "_flat_table", np.ascontiguousarray(table.ravel()))
        object.__setattr__(
            self,
            "_compiled",
            self.defuzzifier == "exact" and self.backend != "numpy" and _fuzzy_kernel.HAVE_NUMBA,
        )
        object.__setattr__(self, "_co_full", np.ascontiguousarray(co))

    # ---------------------------------------------------------------- evaluation
    @property
    def table(self) -> np.ndarray:
        """Rule consequents as output set indices, ``(n1, n2)`` int (read-only)."""
        return self._table

    def with_scales(self, scale_x: float, scale_y: float) -> MamdaniSystem:
        """The same system with other input scaling factors."""
        return self.replace(input_scales=(scale_x, scale_y))

    def replace(self, **changes: Any) -> MamdaniSystem:
        """A copy with some constructor arguments changed (``defuzzifier=``, ``backend=`` ...)."""
        args: dict[str, Any] = {
            "inputs": self.inputs,
            "output": self.output,
            "rules": self._table,
            "input_scales": self.input_scales,
            "defuzzifier": self.defuzzifier,
            "n_samples": self.n_samples,
            "name": self.name,
            "backend": self.backend,
        }
        return MamdaniSystem(**(args | changes))

    def firing(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Aggregated firing strength of each output set, ``(..., n_out)``."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return self._firing(x, y)

    def __call__(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Crisp output for inputs ``x``, ``y`` (broadcast together; physical units, unscaled).

        Returns an array of the broadcast shape, in the dtype of the inputs (float64 for integers).
        Raises :class:`InputError` on NaN inputs; ±inf saturates like any input beyond the universe.
        """
        xa = np.asarray(x)
        ya = np.asarray(y)
        if self._compiled:
            if xa.shape == ya.shape and xa.dtype == ya.dtype == np.float64:
                out = np.empty(xa.shape)
                xf, yf = xa.ravel(), ya.ravel()
                dtype = None
            else:
                dtype = self._out_dtype(xa, ya)
                xb, yb = np.broadcast_arrays(xa.astype(float), ya.astype(float))
                out = np.empty(xb.shape)
                xf, yf = xb.ravel(), yb.ravel()
            sx, sy = self.input_scales
            c1, c2 = self._c
            n_nan = _fuzzy_kernel.mamdani_exact(
                xf, yf, c1, c2, self._co_full, self._flat_table, sx, sy, out.reshape(-1)
            )
            if n_nan:
                self._raise_nan(xa, ya)
            return out if dtype is None else out.astype(dtype, copy=False)
        dtype = self._out_dtype(xa, ya)
        out = self.evaluate_numpy(xa, ya)
        if np.isnan(out).any():
            self._raise_nan(xa, ya)
        return out.astype(dtype, copy=False)

    def evaluate_numpy(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """The numpy reference path of :meth:`__call__` (float64, NaN propagates, no checks)."""
        w = self._firing(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self.defuzzifier == "exact":
            return self._centroid_exact(w)
        return self._centroid_sampled(w)

    @staticmethod
    def _out_dtype(xa: np.ndarray, ya: np.ndarray) -> np.dtype:
        dtype = np.result_type(xa.dtype, ya.dtype)
        return dtype if np.issubdtype(dtype, np.floating) else np.dtype(np.float64)

    def _raise_nan(self, xa: np.ndarray, ya: np.ndarray) -> None:
        for arr, var in ((xa, self.inputs[0]), (ya, self.inputs[1])):
            bad = np.isnan(np.atleast_1d(arr))
            if bad.any():
                raise InputError(
                    f"{self.name}: input {var.name!r} contains NaN at index "
                    f"{np.argwhere(bad)[0].tolist()}"
                )
        raise InputError(f"{self.name}: inference produced NaN")  # pragma: no cover

    def _locate(self, x: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
        """Segment index k and position t in [0, 1] of each (scaled, clipped) input."""
        c = self._c[axis]
        h = self._h[axis]
        xs = np.clip(x * self.input_scales[axis], c[0], c[-1])
        k = np.searchsorted(c, xs, side="right") - 1
        k = np.clip(k, 0, c.size - 2)
        return k, (xs - c[k]) / h[k]

    def _firing(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        k1, t1 = self._locate(x, 0)
        k2, t2 = self._locate(y, 1)
        k1, t1, k2, t2 = np.broadcast_arrays(k1, t1, k2, t2)
        n2 = self.inputs[1].n_sets
        base = k1 * n2 + k2
        # The four fired rules: (k1, k2), (k1, k2+1), (k1+1, k2), (k1+1, k2+1).
        idx = base[..., None] + np.array([0, 1, n2, n2 + 1])
        s1 = 1.0 - t1
        s2 = 1.0 - t2
        strength = np.stack(
            [np.minimum(s1, s2), np.minimum(s1, t2), np.minimum(t1, s2), np.minimum(t1, t2)],
            axis=-1,
        )
        consequent = self._flat_table[idx]
        hit = consequent[..., None] == self._out_ids  # (..., 4, n_out)
        return np.where(hit, strength[..., None], 0.0).max(axis=-2)

    def _centroid_exact(self, w: np.ndarray) -> np.ndarray:
        a = w[..., :-1]  # strength of the set falling across each output segment
        b = w[..., 1:]  # strength of the set rising across it
        t_cross = np.where((a >= 0.5) & (b >= 0.5), 0.5, np.where(a <= b, a, 1.0 - b))
        # Left of the crossing the aggregate is min(a, 1 - t); right of it min(b, t).
        p = np.minimum(t_cross, 1.0 - a)
        area_f = a * p + 0.5 * ((1.0 - p) ** 2 - (1.0 - t_cross) ** 2)
        mom_f = 0.5 * a * p**2 + 0.5 * (t_cross**2 - p**2) - (t_cross**3 - p**3) / 3.0
        r = np.maximum(t_cross, b)
        area_g = 0.5 * (r**2 - t_cross**2) + b * (1.0 - r)
        mom_g = (r**3 - t_cross**3) / 3.0 + 0.5 * b * (1.0 - r**2)
        area = area_f + area_g
        moment = mom_f + mom_g
        h = self._ho
        total_area = (h * area).sum(axis=-1)
        total_moment = (h * (self._co * area + h * moment)).sum(axis=-1)
        return total_moment / total_area

    def _centroid_sampled(self, w: np.ndarray) -> np.ndarray:
        lo, hi = self.output.universe
        u = np.linspace(lo, hi, int(self.n_samples))
        mu_sets = self.output.membership(u)  # (N, n_out)
        mu = np.minimum(w[..., None, :], mu_sets).max(axis=-1)  # (..., N)
        return (mu * u).sum(axis=-1) / mu.sum(axis=-1)

    def rule_table_text(self) -> str:
        """The rule table as Markdown, exactly as used (rows: first input, columns: second)."""
        v1, v2 = self.inputs
        head = f"| {v1.name} \\ {v2.name} | " + " | ".join(v2.labels) + " |"
        sep = "|" + "---|" * (v2.n_sets + 1)
        rows = [
            f"| {v1.labels[i]} | "
            + " | ".join(self.output.labels[k] for k in self._table[i])
            + " |"
            for i in range(v1.n_sets)
        ]
        return "\n".join([head, sep, *rows])
