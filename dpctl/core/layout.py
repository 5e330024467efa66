"""Index layout of the flat arrays the compiled kernel takes and returns.

The kernel sees only plain float arrays. These module-level integers name their slots; numba
folds them in as compile-time constants. `dpctl.pack` fills the input arrays from a validated
scenario, `dpctl.simulate` reads the outputs back into named results.
"""

# --- plant parameters (the true vehicle), array P -------------------------------------------
P_M11, P_M22, P_M33, P_M23 = 0, 1, 2, 3
P_XU, P_XUU, P_YV, P_YVV, P_YR, P_NR, P_NRR, P_NV = 4, 5, 6, 7, 8, 9, 10, 11
PLANT_FIELDS = ("m11", "m22", "m33", "m23", "Xu", "Xuu", "Yv", "Yvv", "Yr", "Nr", "Nrr", "Nv")
# actuators: magnitude limits (N, N m) and rate limits (N/s, N m/s); inf = none
P_TAU_U_MAX, P_TAU_R_MAX, P_TAU_U_RATE, P_TAU_R_RATE = 12, 13, 14, 15
# derived by dpctl.pack (so the kernel multiplies instead of dividing): 1/m11 and the inverse
# of the sway-yaw inertia block [[m22, m23], [m23, m33]] = [[I22, -I23], [-I23, I33]]
P_INV_M11, P_I22, P_I23, P_I33 = 16, 17, 18, 19
N_PLANT = 20

# --- controller parameters, array C (everything the controller may know) ---------------------
# The controller's own (diagonal) model, used in the feedback linearisation (8).
C_M11, C_M22, C_M33, C_XU, C_XUU, C_NR, C_NRR = 0, 1, 2, 3, 4, 5, 6
C_K1, C_K2, C_K3, C_K4, C_K5, C_KU, C_KR = 7, 8, 9, 10, 11, 12, 13
C_R0 = 14
C_KNOWN = 15  # 1.0: the controller is given the true current; 0.0: only the bound C_VMAX
C_VMAX = 16  # the bound ||v||max (unknown current; also the worst-case feedback offset)
C_SIGMA2_STAY_IN_A = 17  # 1.0: sigma=2 leaving G into A stays 2 (option); 0.0: goes to 1
C_GAMMA3_USE_K5 = 18  # unknown current, gamma3 heading gain: 1.0 -> k5, 0.0 -> k4 (as printed)
C_VEL_FEEDBACK = 19  # 0 relative (water-track), 1 ground, 2 worst_case
N_CTRL = 20

VEL_RELATIVE, VEL_GROUND, VEL_WORST_CASE = 0, 1, 2

# --- simulation settings, array S ----------------------------------------------------------
S_DT, S_T_END, S_LOG_EVERY, S_MAX_EVENTS_PER_S, S_SANITY_RADIUS, S_CURRENT_LINEAR = (
    0, 1, 2, 3, 4, 5,
)
S_EVENT_TOL = 6  # width (s) to which a crossing time is bracketed
S_CONTROL_PERIOD = 7  # 0: continuous-time control; > 0: sampled control with this period, s
# sensor channels, in order: x, y (m), psi (rad), u_r, v_r (m/s), r (rad/s), u, v (m/s, ground)
N_SENSOR = 8
S_SENSOR_STD = 8  # 8 slots: white-noise standard deviation per channel
S_SENSOR_BIAS = 16  # 8 slots: constant bias per channel
N_SETTINGS = 24

# --- logged samples, one row per log instant ------------------------------------------------
(
    L_T, L_X, L_Y, L_PSI, L_UR, L_VR, L_R, L_U, L_V, L_TAU_U, L_TAU_R, L_URD, L_RD, L_SIGMA,
    L_POS_ERR, L_CUR_SPEED, L_CUR_DIR, L_TAU_U_CMD, L_TAU_R_CMD, L_X_MEAS, L_Y_MEAS,
    L_PSI_MEAS,
) = range(22)
N_LOG = 22
LOG_FIELDS = (
    "t", "x", "y", "psi", "u_r", "v_r", "r", "u", "v", "tau_u", "tau_r", "u_rd", "r_d",
    "sigma", "pos_err", "current_speed", "current_direction", "tau_u_cmd", "tau_r_cmd",
    "x_meas", "y_meas", "psi_meas",
)

# --- events, one row per discrete jump ------------------------------------------------------
(
    E_T, E_KIND, E_FROM, E_TO, E_REGION, E_X, E_Y, E_PSI, E_POS_ERR, E_LOCATED, E_TAU_U, E_TAU_R,
    E_TAU_U_CMD, E_TAU_R_CMD,
) = range(14)
N_EVENT = 14
#: the torques are those just after the jump (applied, and commanded)
EVENT_FIELDS = ("t", "kind", "from", "to", "region", "x", "y", "psi", "pos_err", "located",
                "tau_u", "tau_r", "tau_u_cmd", "tau_r_cmd")
KIND_MODE, KIND_FLIP_HEADING_SIGN, KIND_FLIP_DIPOLE_SIGN = 0, 1, 2
# E_LOCATED: how the jump's time was found
TIMING_STEP_END, TIMING_LOCATED, TIMING_SAMPLE = 0, 1, 2
REGION_A, REGION_B, REGION_G1, REGION_G2 = 0, 1, 2, 3
REGION_NAMES = ("A", "B", "G1", "G2")

# --- run status ----------------------------------------------------------------------------
STATUS_OK, STATUS_NONFINITE, STATUS_LEFT_SANITY_RADIUS = 0, 1, 2
STATUS_NAMES = ("ok", "non-finite state", "left the sanity radius")

# --- metrics vector ------------------------------------------------------------------------
M_T_ENTRY = 0  # first entry into B(0, r0), s (NaN if never)
M_EPS_AFTER_ENTRY = 1  # max |r| over every step after first entry, m
M_FINAL_ERROR = 2
M_SWITCHES = 3
M_TRANSITIONS = 4  # 9 slots, row-major from-1..3 x to-1..3
M_MIN_DWELL = 13  # shortest interval between two switches, s (NaN if fewer than two)
M_TIME_IN_MODE = 14  # 3 slots
M_HEADING_END3_MEDIAN = 17  # median |wrap(psi)| at the end of sigma=3 intervals, rad
M_HEADING_END3_MAX = 18
M_HEADING_END3_COUNT = 19
M_SGN_FLIPS = 20
M_PEAK_TAU_U = 21
M_PEAK_TAU_R = 22
M_EVENTS_CAPPED = 23
M_STATUS = 24
M_T_STOP = 25
M_MAX_POS_ERR = 26
M_EVENTS_LOCATED = 27
M_STEPS = 28
M_HEADING_WRAPS = 29
M_EVENTS_DROPPED = 30  # events that did not fit the event buffer (log only; metrics are complete)
M_MAX_CURRENT_SPEED = 31
M_SAT_FRACTION_U = 32  # fraction of time the applied tau_u differs from the commanded one
M_SAT_FRACTION_R = 33
M_CONTROL_SAMPLES = 34
M_PEAK_TAU_U_CMD = 35
M_PEAK_TAU_R_CMD = 36
M_CURRENT_ABOVE_BOUND = 37  # 1.0: an unknown-current controller met a current above its vmax
# RMS of |r| over the grid points t_k = k dt (and t_end) at or after the first entry (NaN if
# never): sqrt(M_ERR2_SUM / M_ERR2_COUNT), the sum of x^2 + y^2 taken in time order
M_RMS_ERROR = 38
M_ERR2_SUM = 39
M_ERR2_COUNT = 40
M_MIN_ERROR = 41  # min |r| over the grid points (t = 0 included) and the first-entry instant
M_SIGMA3_TOTAL = 42  # sigma=3 intervals, all of them (M_HEADING_END3_COUNT is capped by hbuf)
N_METRICS = 43

# --- discrete state of the hybrid system, one small array the jump logic updates ------------
D_SIGMA, D_S1, D_S2, D_E, D_T_LAST_SWITCH, D_N_EVENTS, D_N_H, D_ENTERED = range(8)
N_DISC = 8
