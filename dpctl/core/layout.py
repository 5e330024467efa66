"""Index layout of the flat arrays the compiled kernel takes and returns.

The kernel sees only plain float arrays. Every slot below is handed out by name, in order, by a
`Slots` table: adding a field is one line and renumbers nothing by hand. The constants are plain
module-level integers, so numba folds them in as compile-time constants; each table's names
(`PLANT_SLOTS`, `LOG_FIELDS`, `EVENT_FIELDS`, ...) are the single definition of its layout.
`dpctl.pack` fills the input arrays from a validated scenario, `dpctl.simulate` reads the
outputs back into named results.
"""

from __future__ import annotations


class Slots:
    """Consecutive array indices handed out by name: `P_M11 = plant("m11")`."""

    def __init__(self) -> None:
        self._names: list[str] = []

    def __call__(self, name: str, width: int = 1) -> int:
        """The index of `name` (its first slot when `width` > 1, named `name[i]`)."""
        first = len(self._names)
        if name in self._names or f"{name}[0]" in self._names:
            raise ValueError(f"slot {name!r} defined twice")
        self._names += [name] if width == 1 else [f"{name}[{i}]" for i in range(width)]
        return first

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._names)


# --- plant parameters (the true vehicle), array P -------------------------------------------
_plant = Slots()
P_M11 = _plant("m11")
P_M22 = _plant("m22")
P_M33 = _plant("m33")
P_M23 = _plant("m23")
P_XU = _plant("Xu")
P_XUU = _plant("Xuu")
P_YV = _plant("Yv")
P_YVV = _plant("Yvv")
P_YR = _plant("Yr")
P_NR = _plant("Nr")
P_NRR = _plant("Nrr")
P_NV = _plant("Nv")
#: the vehicle's own fields, read by name from `scenario.vehicle` (the slots above)
PLANT_FIELDS = _plant.names
# actuators: magnitude limits (N, N m) and rate limits (N/s, N m/s); inf = none
P_TAU_U_MAX = _plant("tau_u_max")
P_TAU_R_MAX = _plant("tau_r_max")
P_TAU_U_RATE = _plant("tau_u_rate")
P_TAU_R_RATE = _plant("tau_r_rate")
# derived by dpctl.pack (so the kernel multiplies instead of dividing): 1/m11 and the inverse
# of the sway-yaw inertia block [[m22, m23], [m23, m33]] = [[I22, -I23], [-I23, I33]]
P_INV_M11 = _plant("inv_m11")
P_I22 = _plant("I22")
P_I23 = _plant("I23")
P_I33 = _plant("I33")
PLANT_SLOTS = _plant.names
N_PLANT = len(PLANT_SLOTS)

# --- controller parameters, array C (everything the controller may know) ---------------------
_ctrl = Slots()
# The controller's own (diagonal) model, used in the feedback linearisation (8).
C_M11 = _ctrl("m11")
C_M22 = _ctrl("m22")
C_M33 = _ctrl("m33")
C_XU = _ctrl("Xu")
C_XUU = _ctrl("Xuu")
C_NR = _ctrl("Nr")
C_NRR = _ctrl("Nrr")
#: the controller-model fields, in slot order (C_M11 ...)
CONTROLLER_MODEL_FIELDS = _ctrl.names
C_K1 = _ctrl("k1")
C_K2 = _ctrl("k2")
C_K3 = _ctrl("k3")
C_K4 = _ctrl("k4")
C_K5 = _ctrl("k5")
C_KU = _ctrl("ku")
C_KR = _ctrl("kr")
#: the gains, in slot order (C_K1 ... C_KR, contiguous)
GAIN_FIELDS = _ctrl.names[len(CONTROLLER_MODEL_FIELDS):]
C_R0 = _ctrl("r0")
C_KNOWN = _ctrl("known")  # 1.0: the controller is given the true current; 0.0: only C_VMAX
C_VMAX = _ctrl("vmax")  # the bound ||v||max (unknown current; also the worst-case offset)
C_SIGMA2_STAY_IN_A = _ctrl("sigma2_stay_in_A")  # 1.0: sigma=2 leaving G into A stays 2
C_GAMMA3_USE_K5 = _ctrl("gamma3_use_k5")  # unknown current, gamma3 heading gain: 1 k5, 0 k4
C_VEL_FEEDBACK = _ctrl("velocity_feedback")  # 0 relative (water-track), 1 ground, 2 worst_case
CONTROLLER_SLOTS = _ctrl.names
N_CTRL = len(CONTROLLER_SLOTS)

VEL_RELATIVE, VEL_GROUND, VEL_WORST_CASE = range(3)

# --- simulation settings, array S ----------------------------------------------------------
#: sensor channels, in order: x, y (m), psi (rad), u_r, v_r (m/s), r (rad/s), u, v (m/s, ground)
SENSOR_FIELDS = ("x", "y", "psi", "u_r", "v_r", "r", "u", "v")
N_SENSOR = len(SENSOR_FIELDS)
_set = Slots()
S_DT = _set("dt")
S_T_END = _set("t_end")
S_LOG_EVERY = _set("log_every")
S_MAX_EVENTS_PER_S = _set("max_events_per_s")
S_SANITY_RADIUS = _set("sanity_radius")
S_CURRENT_LINEAR = _set("current_linear")
S_EVENT_TOL = _set("event_tol")  # width (s) to which a crossing time is bracketed
S_CONTROL_PERIOD = _set("control_period")  # 0: continuous-time control; > 0: sampled, s
S_SENSOR_STD = _set("sensor_std", N_SENSOR)  # white-noise standard deviation per channel
S_SENSOR_BIAS = _set("sensor_bias", N_SENSOR)  # constant bias per channel
SETTINGS_SLOTS = _set.names
N_SETTINGS = len(SETTINGS_SLOTS)

# --- logged samples, one row per log instant ------------------------------------------------
_log = Slots()
L_T = _log("t")
L_X = _log("x")
L_Y = _log("y")
L_PSI = _log("psi")
L_UR = _log("u_r")
L_VR = _log("v_r")
L_R = _log("r")  # yaw rate (rad/s); the position error is pos_err
L_U = _log("u")
L_V = _log("v")
L_TAU_U = _log("tau_u")
L_TAU_R = _log("tau_r")
L_URD = _log("u_rd")
L_RD = _log("r_d")
L_SIGMA = _log("sigma")
L_POS_ERR = _log("pos_err")
L_CUR_SPEED = _log("current_speed")
L_CUR_DIR = _log("current_direction")
L_TAU_U_CMD = _log("tau_u_cmd")
L_TAU_R_CMD = _log("tau_r_cmd")
L_X_MEAS = _log("x_meas")
L_Y_MEAS = _log("y_meas")
L_PSI_MEAS = _log("psi_meas")
LOG_FIELDS = _log.names
N_LOG = len(LOG_FIELDS)

# --- events, one row per discrete jump ------------------------------------------------------
_ev = Slots()
E_T = _ev("t")
E_KIND = _ev("kind")
E_FROM = _ev("from")
E_TO = _ev("to")
E_REGION = _ev("region")
E_X = _ev("x")
E_Y = _ev("y")
E_PSI = _ev("psi")
E_POS_ERR = _ev("pos_err")
E_LOCATED = _ev("located")  # how the jump's time was found: a TIMING_* code
#: the torques are those just after the jump (applied, and commanded)
E_TAU_U = _ev("tau_u")
E_TAU_R = _ev("tau_r")
E_TAU_U_CMD = _ev("tau_u_cmd")
E_TAU_R_CMD = _ev("tau_r_cmd")
#: the one definition of an event row's columns (written by the kernel, read by name)
EVENT_FIELDS = _ev.names
N_EVENT = len(EVENT_FIELDS)
KIND_MODE, KIND_FLIP_HEADING_SIGN, KIND_FLIP_DIPOLE_SIGN = range(3)
#: E_LOCATED: at a step end (Zeno cap), located by bisection, at a control sample
TIMING_STEP_END, TIMING_LOCATED, TIMING_SAMPLE = range(3)
REGION_NAMES = ("A", "B", "G1", "G2")
REGION_A, REGION_B, REGION_G1, REGION_G2 = range(len(REGION_NAMES))

# --- run status ----------------------------------------------------------------------------
STATUS_NAMES = ("ok", "non-finite state", "left the sanity radius")
STATUS_OK, STATUS_NONFINITE, STATUS_LEFT_SANITY_RADIUS = range(len(STATUS_NAMES))

# --- modes (sigma), the values the switching table takes -----------------------------------
# The kernel's integers for the three control laws; `dpctl.modes.MODES` names them (law, role,
# colour) and `tests/test_registry.py` checks that the two agree. They are consecutive from
# SIGMA_GAMMA1: the per-mode metric tables are indexed by sigma - SIGMA_GAMMA1.
SIGMA_GAMMA1 = 1  # gamma1, approach (outside B(0, r0))
SIGMA_GAMMA2 = 2  # gamma2
SIGMA_GAMMA3 = 3  # gamma3, hold heading
MODE_NUMBERS = (SIGMA_GAMMA1, SIGMA_GAMMA2, SIGMA_GAMMA3)
N_MODES = len(MODE_NUMBERS)

# --- metrics vector ------------------------------------------------------------------------
_m = Slots()
M_T_ENTRY = _m("t_entry")  # first entry into B(0, r0), s (NaN if never)
M_EPS_AFTER_ENTRY = _m("eps_after_entry")  # max |r| over every step after first entry, m
M_FINAL_ERROR = _m("final_error")
M_SWITCHES = _m("switches")
M_TRANSITIONS = _m("transitions", N_MODES * N_MODES)  # row-major: from, to in mode order
M_MIN_DWELL = _m("min_dwell")  # shortest interval between two switches, s (NaN if < two)
M_TIME_IN_MODE = _m("time_in_mode", N_MODES)  # in mode order: sigma at + sigma - SIGMA_GAMMA1
M_HEADING_END3_MEDIAN = _m("heading_end3_median")  # median |wrap(psi)| at sigma=3 ends, rad
M_HEADING_END3_MAX = _m("heading_end3_max")
M_HEADING_END3_COUNT = _m("heading_end3_count")  # capped by the heading buffer's length
M_SGN_FLIPS = _m("sgn_flips")
M_PEAK_TAU_U = _m("peak_tau_u")
M_PEAK_TAU_R = _m("peak_tau_r")
M_EVENTS_CAPPED = _m("events_capped")
M_STATUS = _m("status")
M_T_STOP = _m("t_stop")
M_MAX_POS_ERR = _m("max_pos_err")
M_EVENTS_LOCATED = _m("events_located")
M_STEPS = _m("steps")
M_HEADING_WRAPS = _m("heading_wraps")
M_EVENTS_DROPPED = _m("events_dropped")  # did not fit the event buffer (log only)
M_MAX_CURRENT_SPEED = _m("max_current_speed")
M_SAT_FRACTION_U = _m("sat_fraction_u")  # fraction of time applied tau_u != commanded
M_SAT_FRACTION_R = _m("sat_fraction_r")
M_CONTROL_SAMPLES = _m("control_samples")
M_PEAK_TAU_U_CMD = _m("peak_tau_u_cmd")
M_PEAK_TAU_R_CMD = _m("peak_tau_r_cmd")
M_CURRENT_ABOVE_BOUND = _m("current_above_bound")  # 1.0: unknown current met one above vmax
# RMS of |r| over the grid points t_k = k dt (and t_end) at or after the first entry (NaN if
# never): sqrt(M_ERR2_SUM / M_ERR2_COUNT), the sum of x^2 + y^2 taken in time order
M_RMS_ERROR = _m("rms_error")
M_ERR2_SUM = _m("err2_sum")
M_ERR2_COUNT = _m("err2_count")
M_MIN_ERROR = _m("min_error")  # min |r| over the grid points (t = 0 included) and the entry
M_SIGMA3_TOTAL = _m("sigma3_total")  # sigma=3 intervals, all of them (not capped)
METRIC_SLOTS = _m.names
N_METRICS = len(METRIC_SLOTS)

# --- discrete state of the hybrid system, one small array the jump logic updates ------------
_d = Slots()
D_SIGMA = _d("sigma")
D_S1 = _d("s1")  # held sgn(r . h), gamma1
D_S2 = _d("s2")  # held sgn(p . r), gamma1
D_E = _d("e")  # heading error on the held branch
D_T_LAST_SWITCH = _d("t_last_switch")
D_N_EVENTS = _d("n_events")
D_N_H = _d("n_h")  # |psi| values kept in the heading buffer
D_ENTERED = _d("entered")
DISC_SLOTS = _d.names
N_DISC = len(DISC_SLOTS)
