"""The memory layout of the compiled loop's arrays (:mod:`quadtune.sim.loop`).

One flight's scalars travel in a parameter vector ``p``, its state between steps in an integer
vector ``ist`` and a float vector ``fst``, its log in a (rows, LOG_WIDTH) array. The names give
the index of each entry (and, in the comment, how many entries follow where more than one).
"""

from __future__ import annotations

# scalar parameters of a run: the vector ``p`` of fly_kernel (index, and how many entries)
I_DT = 0
I_NSTEPS = 1
I_CTRL_EVERY = 2
I_LOG_EVERY = 3
I_BOUND = 4
I_CTRL_DT = 5
I_THESIS = 6
I_LAW = 7  # 8: PositionController.law()
I_ATT_LIM = 15  # 4: PositionController.attitude_limits()
I_YAW_TANGENT = 19
I_YAW_FIXED = 20
I_Z_REF = 21
I_V_REF = 22
I_ATT_GAINS = 23  # 6: AttitudeController.gains()
I_INERTIA = 29  # 3
I_TRIM = 32  # 3
I_FILTERED = 35
I_TAU = 36
I_COLS = 37  # 16: the mixer's rows of B^-1
I_FMAX = 53
I_PV_PERIOD = 54
I_PV_DELAY = 55
I_ATT_PERIOD = 56
I_ATT_DELAY = 57
I_GUST_DECAY = 58
I_WIND_MEAN = 59  # 3
I_COM = 62  # 2: CoM offset x, y (thesis model)
I_HOVER_N = 64
I_CMD0 = 65  # 4: initial motor thrusts
I_ANALYTIC = 69  # reference derivatives from core.refderiv
I_DELAY = 70  # controller.position_delay_s
I_SE3 = 71  # 1: the SE(3) baseline flies
I_KX, I_KV, I_KR, I_KW = 72, 75, 78, 81  # 3 each: its gains (k_x, k_v times the mass)
I_SE3_LIM = 84  # 4: Se3Controller.limits_tuple()
P_SIZE = 88

# integer state (``ist``)
S_PV_K, S_PV_HEAD, S_PV_COUNT, S_ATT_K, S_ATT_HEAD, S_ATT_COUNT = range(6)
S_GUST_K, S_HAS_PREV, S_ROWS, S_SAT, S_STATUS = range(6, 11)
S_SIZE = 11
# float state (``fst``)
F_PV_NEXT, F_ATT_NEXT = 0, 1
F_PV = 2  # 6: held position/velocity measurement
F_ATT = 8  # 7: held attitude measurement (q, omega)
F_GUST = 15  # 3
F_PREV, F_D, F_DD = 18, 21, 24  # 3 each: the reference filter
F_CTRL = 27  # 4: (u_x, u_y, u_z, thrust)
F_REF = 31  # 3
F_CMD = 34  # 4
F_ERR = 38  # 3
F_STOP_T, F_STOP_X, F_STOP_Y = 41, 42, 43
F_QLAST, F_OMLAST, F_THRUST_LAST = 44, 48, 51  # the attitude, rates, thrust the law last saw
F_POSC = 52  # 6: the position and velocity the law flew on (predicted forward by the delay)
F_FOOT = 58  # 2: the SE(3) baseline's reference point on the curve
F_SIZE = 60
STATUS_GRAD = 10  # the vehicle reached grad f = 0 (else a divergence code, or 0)
# log columns: t, pos 3, vel 3, q 4, omega 3, ref 3, thrust, torque 3, motors 4, att_err 3
LOG_WIDTH = 28
LOG_SLICES = {
    "t_s": (0, 1),
    "pos_ned_m": (1, 4),
    "vel_ned_m_s": (4, 7),
    "q_ned_frd": (7, 11),
    "omega_frd_rad_s": (11, 14),
    "euler_ref_rad": (14, 17),
    "thrust_n": (17, 18),
    "torque_frd_nm": (18, 21),
    "motor_thrust_n": (21, 25),
    "att_err_rad": (25, 28),
}
LIMIT_NAMES = ("vertical", "tilt", "thrust")
