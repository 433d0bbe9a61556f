"""The array arithmetic of one RK4 step on ``(B, n)`` states, compiled, into caller-owned arrays.

On a single arm these 26 elementwise operations on 3-vectors cost more in numpy call overhead
(~0.5 µs each) than Pinocchio's four ABA calls; one compiled call each does the same arithmetic,
in the same order, in well under a microsecond. The kernels write into arrays the caller
allocated (the stage states into a workspace reused every tick, the new state into fresh arrays):
an array *returned* by a numba function costs ~0.35 µs to box, more than the arithmetic.
"""

from __future__ import annotations

from ..core.jit import njit


@njit(cache=True, nogil=True)
def stage_into(q, v, vk, ak, c, qo, vo):
    """``qo, vo = q + c vk, v + c ak``: the state at an intermediate RK4 stage from slope
    (vk, ak). Every array ``(B, n)``; ``qo``/``vo`` must not alias the inputs."""
    for i in range(q.shape[0]):
        for j in range(q.shape[1]):
            qo[i, j] = q[i, j] + c * vk[i, j]
            vo[i, j] = v[i, j] + c * ak[i, j]


@njit(cache=True, nogil=True)
def combine_into(q, v, v2, v3, v4, a1, a2, a3, a4, h, q_bound, v_bound, out):
    """The RK4 update ``x + h/6 (k1 + 2 k2 + 2 k3 + k4)`` into ``out[0]`` (positions) and
    ``out[1]`` (velocities), ``out`` of shape ``(2, B, n)``; returns whether every member stayed
    healthy: all ``|q| <= q_bound`` and ``|v| <= v_bound``.

    The test is written so that NaN fails it (every comparison with NaN is false), element by
    element: no later finite value can mask an earlier NaN, whatever the batch position.
    """
    h6 = h / 6.0
    ok = True
    for i in range(q.shape[0]):
        for j in range(q.shape[1]):
            qn = q[i, j] + h6 * (v[i, j] + 2.0 * v2[i, j] + 2.0 * v3[i, j] + v4[i, j])
            vn = v[i, j] + h6 * (a1[i, j] + 2.0 * a2[i, j] + 2.0 * a3[i, j] + a4[i, j])
            out[0, i, j] = qn
            out[1, i, j] = vn
            if not (abs(qn) <= q_bound and abs(vn) <= v_bound):
                ok = False
    return ok
