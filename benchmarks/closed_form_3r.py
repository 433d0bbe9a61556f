"""Hand-written closed-form numpy dynamics of the planar 3R thesis arm: the baseline a student
would write (benchmarks only; the package uses Pinocchio)."""

from __future__ import annotations

import numpy as np

L = np.array([1.0, 1.0, 1.0])
LC = np.array([0.5, 0.5, 0.5])
MASS = np.array([10.0, 10.0, 10.0])
INERTIA = np.array([125.0, 125.0, 125.0])
G = 9.81
_LOWER = np.tril(np.ones((3, 3)))  # a_k = sum_{j<=k} q_j


def _com_jacobians(q):
    a = _LOWER @ q
    c, s = np.cos(a), np.sin(a)
    # lever[i, k]: length of segment k used by CoM i (l_k before i, lc_i at i, 0 after).
    lever = np.tril(np.tile(L, (3, 1)), -1) + np.diag(LC)
    dx = -(lever * s)  # d/da_k of x_i
    dy = lever * c
    # d a_k / d q_j = 1 for j <= k: cumulative sum from the right.
    jx = np.cumsum(dx[:, ::-1], axis=1)[:, ::-1]
    jy = np.cumsum(dy[:, ::-1], axis=1)[:, ::-1]
    return a, c, s, lever, jx, jy


def mass_matrix(q):
    _, _, _, _, jx, jy = _com_jacobians(q)
    jw = _LOWER
    return (jx.T * MASS) @ jx + (jy.T * MASS) @ jy + (jw.T * INERTIA) @ jw


def nonlinear_effects(q, v):
    _, c, s, lever, jx, jy = _com_jacobians(q)
    w2 = (_LOWER @ v) ** 2
    ax = -(lever * c) @ w2  # centripetal part of CoM accelerations
    ay = -(lever * s) @ w2 + G
    return jx.T @ (MASS * ax) + jy.T @ (MASS * ay)


def forward_dynamics(q, v, tau):
    return np.linalg.solve(mass_matrix(q), tau - nonlinear_effects(q, v))
