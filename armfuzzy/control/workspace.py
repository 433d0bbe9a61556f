"""The compiled law contract: the rows of the compiled tick's workspace.

The compiled backend (:mod:`armfuzzy.sim.compiled`) keeps everything a tick needs in one array
``W`` of shape ``(N_ROWS, B, n)``. A controller that runs there declares, in its
:class:`~armfuzzy.control.protocol.TickLaw`, which rows hold its recorded signals and its state;
the kernels read the reference, the state and the gains from the rows below and write the law's
outputs back. The layout lives here, under the laws, so that a law names rows without importing
the simulator.
"""

from __future__ import annotations

from .kernels import N_GAIN_ROWS

# ---- rows of the workspace W (each (B, n))
Q, V, Q2, V2, Q3, V3, Q4, V4 = range(8)
A1, A2, A3, A4 = 8, 9, 10, 11  # stage accelerations (A4: the batched ABA writes here)
TAU, TAU_CMD, TAU_EQ = 12, 13, 14  # applied, commanded (before saturation), RNEA output
QD, VD = 15, 16  # the tick's reference, broadcast to every arm
S_INT, S_PREV, S_SDOT = 17, 18, 19  # controller state: int_e, s_prev, sdot
OUT = 20  # the nine rows of sliding_step's output (kernels.OUT_ROWS) start here
E, EDOT, S, SDOT, ACC, U_F, K_F, INT_NEXT, TAU_SW = range(OUT, OUT + 9)
QP, VP = 29, 30  # the state at the start of the tick's integration (frozen arms are held there)
ACTIVE = 31  # 1.0 for an arm still simulated, 0.0 for a frozen one (column 0 is read)
U1, U2, U3 = 32, 33, 34  # plant torques at the RK4 stage times: torque + disturbance
TAU_D = 35  # the disturbance at the tick (recorded)
S_KHAT, KHAT_NEXT = 36, 37  # ASMC: the adapted gain, and its value at the next tick
#: Rows a law of the user's may use for its signals and state (USER, USER + 1, ...).
USER, N_USER_ROWS = 38, 12
#: The measured state of a run with sensors (realism): the law reads it from W[Q], W[V] while
#: the true state waits here, then the two are swapped back (the kernels' swap_measured).
QM, VM = USER + N_USER_ROWS, USER + N_USER_ROWS + 1
#: A realism's torque path (realism's _actuate writes the four in this order): the setpoint u
#: (after delay, quantisation, saturation), the current loop's offset tau_a - u, the plant's torque
#: at the first RK4 stage, and tau_a now; then the plant torque at each of the four RK4 stages.
TAU_SET, DEV, FIRST, TAU_NOW = VM + 1, VM + 2, VM + 3, VM + 4
WS1, WS2, WS3, WS4 = VM + 5, VM + 6, VM + 7, VM + 8
N_ROWS = WS4 + 1

#: How the compiled tick forms the torque from the law's rows (TickLaw.torque): W[TAU_SW] alone
#: (no model), the RNEA of W[ACC] alone, or the RNEA plus W[TAU_SW].
TORQUE_SW, TORQUE_EQ, TORQUE_EQ_SW = 0, 1, 2

#: Laws beyond kernels' SMC, FSMC, AFSMC (which call sliding_step).
CTC, PID = 4, 5
#: Rows of the gain block of CTC and PID (each (R, n)).
C_KP, C_KI, C_KD = 0, 1, 2
#: ASMC's rows after kernels' gain block: saturation width, dead zone, adaptation rate,
#: leakage, bounds of the gain.
A_PHI, A_DEAD, A_GAMMA, A_LEAK, A_KMIN, A_KMAX = range(N_GAIN_ROWS, N_GAIN_ROWS + 6)
N_ASMC_ROWS = N_GAIN_ROWS + 6
