"""Compiled (numba) kernel of the exact-centroid Mamdani inference.

Same algorithm as the numpy reference :meth:`armfuzzy.fuzzy.MamdaniSystem._numpy_exact`, one
element at a time; the tests hold the two equal to 1e-12. It exists because numpy's per-call
overhead (about 1 µs per array operation, ~40 operations) dominates the three-joint call that a
controller makes every tick.
"""

from __future__ import annotations

import numpy as np

from ._jit import HAVE_NUMBA, njit

__all__ = ["HAVE_NUMBA", "mamdani_exact"]


@njit(cache=True, nogil=True)
def _segment(c, x):
    """Index k with c[k] <= x <= c[k+1] (x already clipped) and the local position t."""
    k = 0
    last = c.size - 2
    while k < last and x >= c[k + 1]:
        k += 1
    return k, (x - c[k]) / (c[k + 1] - c[k])


@njit(cache=True, nogil=True)
def mamdani_exact(x, y, c1, c2, co, table, scale_x, scale_y, out):
    """Exact centroid of the 2-input Mamdani system for flat arrays ``x``, ``y`` into ``out``.

    ``table`` is the flat (n1 * n2,) rule table of output indices. Returns the number of NaN
    inputs met (their outputs are NaN).
    """
    n2 = c2.size
    no = co.size
    w = np.empty(no)
    n_nan = 0
    for idx in range(x.size):
        xs = x[idx] * scale_x
        ys = y[idx] * scale_y
        if xs != xs or ys != ys:
            out[idx] = np.nan
            n_nan += 1
            continue
        xs = min(max(xs, c1[0]), c1[-1])
        ys = min(max(ys, c2[0]), c2[-1])
        k1, t1 = _segment(c1, xs)
        k2, t2 = _segment(c2, ys)
        for j in range(no):
            w[j] = 0.0
        s1 = 1.0 - t1
        s2 = 1.0 - t2
        base = k1 * n2 + k2
        o = table[base]
        w[o] = max(w[o], min(s1, s2))
        o = table[base + 1]
        w[o] = max(w[o], min(s1, t2))
        o = table[base + n2]
        w[o] = max(w[o], min(t1, s2))
        o = table[base + n2 + 1]
        w[o] = max(w[o], min(t1, t2))
        total_area = 0.0
        total_moment = 0.0
        for k in range(no - 1):
            a = w[k]
            b = w[k + 1]
            if a == 0.0 and b == 0.0:
                continue
            if a >= 0.5 and b >= 0.5:
                tc = 0.5
            elif a <= b:
                tc = a
            else:
                tc = 1.0 - b
            p = min(tc, 1.0 - a)
            area = a * p + 0.5 * ((1.0 - p) ** 2 - (1.0 - tc) ** 2)
            mom = 0.5 * a * p * p + 0.5 * (tc * tc - p * p) - (tc**3 - p**3) / 3.0
            r = max(tc, b)
            area += 0.5 * (r * r - tc * tc) + b * (1.0 - r)
            mom += (r**3 - tc**3) / 3.0 + 0.5 * b * (1.0 - r * r)
            h = co[k + 1] - co[k]
            total_area += h * area
            total_moment += h * (co[k] * area + h * mom)
        out[idx] = total_moment / total_area
    return n_nan
