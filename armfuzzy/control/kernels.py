"""Compiled (numba) kernels of the exact-centroid Mamdani inference and of the sliding controllers'
whole step.

:func:`mamdani_exact` runs the same algorithm as the numpy reference
:meth:`armfuzzy.control.fuzzy.MamdaniSystem.evaluate_numpy`, one element at a time; the tests hold
the two
equal to 1e-12. It exists because numpy's per-call overhead (about 1 µs per array operation, ~40
operations) dominates the three-joint call that a controller makes every tick.

:func:`sliding_step` fuses everything a sliding controller (SMC, FSMC, AFSMC) computes in one tick
besides the equivalent control's RNEA: e, ė, s, the filtered ṡ, the RNEA acceleration, the fuzzy
output, the supervisor's gain, the switching torque and the next ∫e. It performs the operations of
the numpy path in :meth:`armfuzzy.control.controllers.SlidingModeController.step` in the same order
on the
same operands (no fast-math, so no reassociation or fused multiply-add), so its results are
bit-identical to it; the tests compare the two. One call replaces ~25 numpy calls and two fuzzy
calls (~10 µs of call overhead on three joints).

A fuzzy system is handed to the fused kernel *packed* (:func:`pack_system`): one float64 array
``[n1, n2, n_out, scale_x, scale_y, c1..., c2..., c_out..., table...]``, so that a controller's
call carries two arrays instead of eight.
"""

from __future__ import annotations

import numpy as np

from ..core.jit import HAVE_NUMBA, njit

__all__ = ["HAVE_NUMBA", "mamdani_exact", "pack_system", "sliding_step"]

#: Switching laws of :func:`sliding_step`.
SMC, FSMC, AFSMC = 0, 1, 2
#: The Lyapunov-adaptive SMC: everything but its switching torque, which the compiled tick forms
#: from its adapted gain (armfuzzy.sim._tick_kernel; tau_sw is left 0 here).
ASMC = 3
#: Rows of the gain block ``G`` of :func:`sliding_step` (each ``(R, n)``, R = 1 or the batch).
G_KP, G_KI, G_KP_KD, G_KI_KD, G_ALPHA, G_K, G_PHI, G_LAYER, G_SCALE_S, G_SCALE_SD = range(10)
G_KF_MIN, G_KF_SPAN = 10, 11
N_GAIN_ROWS = 12
#: Rows of the output block of :func:`sliding_step` (each ``(B, n)``).
OUT_ROWS = ("e", "edot", "s", "sdot", "acc", "u_f", "K_f", "int_e", "tau_sw")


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
        s1 = 1.0 - t1
        s2 = 1.0 - t2
        base = k1 * n2 + k2
        o00 = table[base]
        o01 = table[base + 1]
        o10 = table[base + n2]
        o11 = table[base + n2 + 1]
        # Only sets lo..hi fire; the segments outside [lo - 1, hi] have a = b = 0 and add
        # nothing, so visiting these alone (in the same ascending order) gives the same sums.
        k_first = max(min(min(o00, o01), min(o10, o11)) - 1, 0)
        k_last = min(max(max(o00, o01), max(o10, o11)), no - 2)
        for j in range(k_first, k_last + 2):
            w[j] = 0.0
        w[o00] = max(w[o00], min(s1, s2))
        w[o01] = max(w[o01], min(s1, t2))
        w[o10] = max(w[o10], min(t1, s2))
        w[o11] = max(w[o11], min(t1, t2))
        total_area = 0.0
        total_moment = 0.0
        for k in range(k_first, k_last + 1):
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


def pack_system(c1, c2, co, table, scale_x: float, scale_y: float) -> np.ndarray:
    """One float64 array describing a Mamdani system for :func:`sliding_step` (see the module
    docstring); the table's indices are small integers, exact in float64."""
    head = [float(np.size(c1)), float(np.size(c2)), float(np.size(co)), scale_x, scale_y]
    return np.ascontiguousarray(
        np.concatenate([head, c1, c2, co, np.asarray(table, dtype=float).ravel()])
    )


@njit(cache=True, nogil=True)
def _unpack(P):
    n1 = int(P[0])
    n2 = int(P[1])
    no = int(P[2])
    i = 5
    c1 = P[i : i + n1]
    i += n1
    c2 = P[i : i + n2]
    i += n2
    co = P[i : i + no]
    i += no
    return c1, c2, co, P[i : i + n1 * n2], P[3], P[4]


@njit(cache=True, nogil=True)
def _sign(x):
    # np.sign: 0 stays 0 and NaN stays NaN.
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x


@njit(cache=True, nogil=True)
def _clip1(x):
    # np.clip(x, -1, 1): NaN stays NaN.
    if x < -1.0:
        return -1.0
    if x > 1.0:
        return 1.0
    return x


#: Head of the parameter vector ``P`` of :func:`sliding_step`: law, span flag, dt, and where the
#: supervisor's packed system starts (the fuzzy system's starts at P_HEAD).
P_LAW, P_SPAN, P_DT, P_SUP = range(4)
P_HEAD = 4


def pack_params(law: int, span: bool, dt: float, fuzzy: np.ndarray, supervisor: np.ndarray):
    """The parameter vector ``P`` of :func:`sliding_step` (scalars as float64: one array
    argument costs the dispatcher less than three scalars)."""
    head = [float(law), float(span), dt, float(P_HEAD + fuzzy.size)]
    return np.ascontiguousarray(np.concatenate([head, fuzzy, supervisor]))


@njit(cache=True, nogil=True)
def sliding_step(q, v, qd, vd, ad, int_e, s_prev, sdot_prev, G, P, out):
    """One tick of a sliding controller without its RNEA, into ``out`` (rows :data:`OUT_ROWS`).

    ``q, v, int_e, s_prev, sdot_prev``: ``(B, n)``; ``qd, vd, ad``: ``(n,)``; ``G``: the gain
    block ``(N_GAIN_ROWS, R, n)`` (R = 1: every arm the same); ``P``: :func:`pack_params` (law,
    whether the supervisor runs on the unit range mapped per joint by ``K_f = kf_min + span u``,
    the control period, the packed fuzzy and supervisor systems; the laws without one ignore
    them). Returns the number of NaN inputs met by a fuzzy system (the caller then takes the
    numpy path, which names them), or -1 if the shapes do not fit (nothing is written).
    """
    B = q.shape[0]
    n = q.shape[1]
    R = G.shape[1]
    if (
        v.shape != q.shape
        or int_e.shape != q.shape
        or s_prev.shape != q.shape
        or sdot_prev.shape != q.shape
        or qd.size != n
        or vd.size != n
        or ad.size != n
        or G.shape[0] < N_GAIN_ROWS
        or G.shape[2] != n
        or not (R == 1 or R == B)
        or out.shape[0] != 9
        or out.shape[1] != B
        or out.shape[2] != n
    ):
        return -1
    law = int(P[P_LAW])
    span = P[P_SPAN] != 0.0
    dt = P[P_DT]
    c1, c2, co, tab, fsx, fsy = _unpack(P[P_HEAD:])
    d1, d2, do, stab, ssx, ssy = _unpack(P[int(P[P_SUP]) :])
    no_f, n2_f, no_s, n2_s = co.size, c2.size, do.size, d2.size
    w = np.empty(max(no_f, no_s))
    n_nan = 0
    for i in range(B):
        r = i if R > 1 else 0
        for j in range(n):
            e = qd[j] - q[i, j]
            ed = vd[j] - v[i, j]
            s = ed + G[G_KP, r, j] * e + G[G_KI, r, j] * int_e[i, j]
            sdot_raw = (s - s_prev[i, j]) / dt
            sd0 = sdot_prev[i, j]
            sdot = sd0 + G[G_ALPHA, r, j] * (sdot_raw - sd0)
            acc = ad[j] + G[G_KP_KD, r, j] * ed + G[G_KI_KD, r, j] * e
            u = 0.0
            kf = 0.0
            if law == ASMC:
                tau_sw = 0.0
            elif law == SMC:
                k = G[G_K, r, j]
                if G[G_LAYER, r, j] > 0.0:
                    tau_sw = k * _clip1(s / G[G_PHI, r, j])
                else:
                    tau_sw = k * _sign(s)
            else:
                xs = s * G[G_SCALE_S, r, j] * fsx
                ys = sdot * G[G_SCALE_SD, r, j] * fsy
                if xs != xs or ys != ys:
                    n_nan += 1
                    u = np.nan
                else:
                    # The inference of mamdani_exact, written out: as a called function
                    # (even inlined) numba compiles it ~1.8x slower.
                    xs = min(max(xs, c1[0]), c1[-1])
                    ys = min(max(ys, c2[0]), c2[-1])
                    k1, t1 = _segment(c1, xs)
                    k2, t2 = _segment(c2, ys)
                    s1 = 1.0 - t1
                    s2 = 1.0 - t2
                    bs = k1 * n2_f + k2
                    o00 = int(tab[bs])
                    o01 = int(tab[bs + 1])
                    o10 = int(tab[bs + n2_f])
                    o11 = int(tab[bs + n2_f + 1])
                    # Only sets lo..hi fire; the segments outside [lo - 1, hi] have a = b = 0 and
                    # add nothing, so visiting these alone (in the same order) gives the same sums.
                    k_first = max(min(min(o00, o01), min(o10, o11)) - 1, 0)
                    k_last = min(max(max(o00, o01), max(o10, o11)), no_f - 2)
                    for jj in range(k_first, k_last + 2):
                        w[jj] = 0.0
                    w[o00] = max(w[o00], min(s1, s2))
                    w[o01] = max(w[o01], min(s1, t2))
                    w[o10] = max(w[o10], min(t1, s2))
                    w[o11] = max(w[o11], min(t1, t2))
                    total_area = 0.0
                    total_moment = 0.0
                    for kk in range(k_first, k_last + 1):
                        aa = w[kk]
                        bb = w[kk + 1]
                        if aa == 0.0 and bb == 0.0:
                            continue
                        if aa >= 0.5 and bb >= 0.5:
                            tc = 0.5
                        elif aa <= bb:
                            tc = aa
                        else:
                            tc = 1.0 - bb
                        pp = min(tc, 1.0 - aa)
                        area = aa * pp + 0.5 * ((1.0 - pp) ** 2 - (1.0 - tc) ** 2)
                        mom = 0.5 * aa * pp * pp + 0.5 * (tc * tc - pp * pp) - (tc**3 - pp**3) / 3.0
                        rr = max(tc, bb)
                        area += 0.5 * (rr * rr - tc * tc) + bb * (1.0 - rr)
                        mom += (rr**3 - tc**3) / 3.0 + 0.5 * bb * (1.0 - rr * rr)
                        hh = co[kk + 1] - co[kk]
                        total_area += hh * area
                        total_moment += hh * (co[kk] * area + hh * mom)
                    u = total_moment / total_area
                if law == FSMC:
                    kf = G[G_K, r, j]
                else:
                    xe = e * ssx
                    ye = ed * ssy
                    if xe != xe or ye != ye:
                        n_nan += 1
                        kf = np.nan
                    else:
                        xe = min(max(xe, d1[0]), d1[-1])
                        ye = min(max(ye, d2[0]), d2[-1])
                        k1, t1 = _segment(d1, xe)
                        k2, t2 = _segment(d2, ye)
                        s1 = 1.0 - t1
                        s2 = 1.0 - t2
                        bs = k1 * n2_s + k2
                        o00 = int(stab[bs])
                        o01 = int(stab[bs + 1])
                        o10 = int(stab[bs + n2_s])
                        o11 = int(stab[bs + n2_s + 1])
                        # Only the segments next to a fired set (see above).
                        k_first = max(min(min(o00, o01), min(o10, o11)) - 1, 0)
                        k_last = min(max(max(o00, o01), max(o10, o11)), no_s - 2)
                        for jj in range(k_first, k_last + 2):
                            w[jj] = 0.0
                        w[o00] = max(w[o00], min(s1, s2))
                        w[o01] = max(w[o01], min(s1, t2))
                        w[o10] = max(w[o10], min(t1, s2))
                        w[o11] = max(w[o11], min(t1, t2))
                        total_area = 0.0
                        total_moment = 0.0
                        for kk in range(k_first, k_last + 1):
                            aa = w[kk]
                            bb = w[kk + 1]
                            if aa == 0.0 and bb == 0.0:
                                continue
                            if aa >= 0.5 and bb >= 0.5:
                                tc = 0.5
                            elif aa <= bb:
                                tc = aa
                            else:
                                tc = 1.0 - bb
                            pp = min(tc, 1.0 - aa)
                            area = aa * pp + 0.5 * ((1.0 - pp) ** 2 - (1.0 - tc) ** 2)
                            mom = (
                                0.5 * aa * pp * pp
                                + 0.5 * (tc * tc - pp * pp)
                                - (tc**3 - pp**3) / 3.0
                            )
                            rr = max(tc, bb)
                            area += 0.5 * (rr * rr - tc * tc) + bb * (1.0 - rr)
                            mom += (rr**3 - tc**3) / 3.0 + 0.5 * bb * (1.0 - rr * rr)
                            hh = do[kk + 1] - do[kk]
                            total_area += hh * area
                            total_moment += hh * (do[kk] * area + hh * mom)
                        kf = total_moment / total_area
                    if span:
                        kf = G[G_KF_MIN, r, j] + G[G_KF_SPAN, r, j] * kf
                tau_sw = kf * u
            out[0, i, j] = e
            out[1, i, j] = ed
            out[2, i, j] = s
            out[3, i, j] = sdot
            out[4, i, j] = acc
            out[5, i, j] = u
            out[6, i, j] = kf
            out[7, i, j] = int_e[i, j] + e * dt
            out[8, i, j] = tau_sw
    return n_nan
