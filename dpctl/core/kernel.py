"""The compiled hybrid-system kernel: plant, dipolar field, laws, switching logic, RK4 + events.

Everything here is numba-compiled and takes flat float arrays laid out by `dpctl.core.layout`.
One function, `simulate_one`, integrates one scenario; `simulate_batch` loops it over many
scenarios with logging switched off, so a sweep row and a single run share every instruction.

Integration: fixed-step classical RK4 on the grid t_k = k dt. Inside a (sub-)step the discrete
state is frozen: the mode sigma, the two held sgn() branches of gamma1 and the branch of the
wrapped heading error. At the end of each sub-step the guards are re-tested on the new state;
when one has changed, the crossing is bracketed by bisection on re-integration from the sub-step's
start (to `S_EVENT_TOL` seconds), the state is advanced exactly to the crossing, the jump is
applied there and integration goes on to the same grid point. All guards are re-read at the
crossing, so surfaces crossed at one instant are all handled together.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dpctl.core.layout import (
    C_GAMMA3_USE_K5,
    C_K1,
    C_K2,
    C_K3,
    C_K4,
    C_K5,
    C_KNOWN,
    C_KR,
    C_KU,
    C_M11,
    C_M22,
    C_M33,
    C_NR,
    C_NRR,
    C_R0,
    C_SIGMA2_STAY_IN_A,
    C_VEL_FEEDBACK,
    C_VMAX,
    C_XU,
    C_XUU,
    E_FROM,
    E_KIND,
    E_LOCATED,
    E_POS_ERR,
    E_PSI,
    E_REGION,
    E_T,
    E_TO,
    E_X,
    E_Y,
    KIND_FLIP_DIPOLE_SIGN,
    KIND_FLIP_HEADING_SIGN,
    KIND_MODE,
    L_CUR_DIR,
    L_CUR_SPEED,
    L_POS_ERR,
    L_PSI,
    L_R,
    L_RD,
    L_SIGMA,
    L_T,
    L_TAU_R,
    L_TAU_U,
    L_U,
    L_UR,
    L_URD,
    L_V,
    L_VR,
    L_X,
    L_Y,
    M_EPS_AFTER_ENTRY,
    M_EVENTS_CAPPED,
    M_EVENTS_DROPPED,
    M_EVENTS_LOCATED,
    M_FINAL_ERROR,
    M_HEADING_END3_COUNT,
    M_HEADING_END3_MAX,
    M_HEADING_END3_MEDIAN,
    M_HEADING_WRAPS,
    M_MAX_CURRENT_SPEED,
    M_MAX_POS_ERR,
    M_MIN_DWELL,
    M_PEAK_TAU_R,
    M_PEAK_TAU_U,
    M_SGN_FLIPS,
    M_STATUS,
    M_STEPS,
    M_SWITCHES,
    M_T_ENTRY,
    M_T_STOP,
    M_TIME_IN_MODE,
    M_TRANSITIONS,
    N_METRICS,
    P_M11,
    P_M22,
    P_M23,
    P_M33,
    P_NR,
    P_NRR,
    P_NV,
    P_XU,
    P_XUU,
    P_YR,
    P_YV,
    P_YVV,
    REGION_A,
    REGION_B,
    REGION_G1,
    REGION_G2,
    S_CURRENT_LINEAR,
    S_DT,
    S_EVENT_TOL,
    S_LOG_EVERY,
    S_MAX_EVENTS_PER_S,
    S_SANITY_RADIUS,
    S_T_END,
    STATUS_LEFT_SANITY_RADIUS,
    STATUS_NONFINITE,
    STATUS_OK,
    VEL_GROUND,
    VEL_RELATIVE,
)

TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy")
def sgn(a: float) -> float:
    """The paper's sign: +1 for a >= 0, -1 for a < 0."""
    return 1.0 if a >= 0.0 else -1.0


@njit(cache=True, error_model="numpy")
def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


@njit(cache=True, error_model="numpy")
def dipole_direction(x: float, y: float, phi_p: float) -> float:
    """Direction of F(r) = 2 (p.r) r - p (r.r): 2 atan2(y, x) - phi_p (lambda = 2)."""
    return 2.0 * math.atan2(y, x) - phi_p


@njit(cache=True, error_model="numpy")
def dipole_moment(C: np.ndarray, kcb: float, ksb: float) -> tuple[float, float, float]:
    """Dipole moment p = (px, py) and phi_p the controller uses.

    Known current: p = sgn(cos beta_c) vhat. Unknown: p = [1, 0]. `kcb, ksb` are cos/sin of the
    known current direction; they are NaN in unknown mode and never read there.
    """
    if C[C_KNOWN] > 0.5:
        sc = sgn(kcb)
        px = sc * kcb
        py = sc * ksb
        return px, py, math.atan2(py, px)
    return 1.0, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def side(C: np.ndarray, x: float, y: float, kcb: float, ksb: float) -> float:
    """Side function s(r): known current r . vhat, unknown current -x. s >= 0 is A / G1."""
    if C[C_KNOWN] > 0.5:
        return x * kcb + y * ksb
    return -x


@njit(cache=True, error_model="numpy")
def region_of(C: np.ndarray, x: float, y: float, kcb: float, ksb: float) -> int:
    """Region code A, B (outside the goal ball) or G1, G2 (inside)."""
    r0 = C[C_R0]
    downstream = side(C, x, y, kcb, ksb) >= 0.0
    if x * x + y * y > r0 * r0:
        return REGION_A if downstream else REGION_B
    return REGION_G1 if downstream else REGION_G2


@njit(cache=True, error_model="numpy")
def next_sigma(C: np.ndarray, sigma: int, region: int) -> int:
    """The hysteresis table of EQUATIONS.md section 3, applied until it no longer changes."""
    known = C[C_KNOWN] > 0.5
    for _ in range(4):
        new = sigma
        if sigma == 1:
            if region == REGION_G1:
                new = 2
            elif region == REGION_G2:
                new = 3
        elif sigma == 2:
            if region == REGION_A:
                new = 2 if C[C_SIGMA2_STAY_IN_A] > 0.5 else 1
            elif region == REGION_B:
                new = 3 if known else 1
        else:
            if region == REGION_A:
                new = 1
            elif region == REGION_B:
                new = 3 if known else 1
        if new == sigma:
            return sigma
        sigma = new
    return sigma


@njit(cache=True, error_model="numpy")
def heading_error_raw(
    C: np.ndarray, sigma: int, x: float, y: float, psi: float, kcb: float, ksb: float
) -> float:
    """psi minus the active law's heading target (unwrapped)."""
    if sigma == 1:
        _, _, phi_p = dipole_moment(C, kcb, ksb)
        return psi - dipole_direction(x, y, phi_p)
    if sigma == 2 and C[C_KNOWN] > 0.5:
        _, _, phi_p = dipole_moment(C, kcb, ksb)
        return psi - phi_p
    return psi


@njit(cache=True, error_model="numpy")
def continue_branch(raw: float, e_prev: float) -> float:
    """The heading error on the branch held since the last accepted point (continuous in time)."""
    return e_prev + wrap(raw - e_prev)


@njit(cache=True, error_model="numpy")
def control(
    C: np.ndarray, sigma: int, s1: float, s2: float, e_prev: float,
    x: float, y: float, psi: float, ur: float, vr: float, w: float,
    ug: float, vg: float, xd: float, yd: float, kv: float, kcb: float, ksb: float,
) -> tuple[float, float, float, float]:
    """Kinematic law gamma_sigma plus the dynamic level (8)-(9): returns tau_u, tau_r, u_rd, r_d.

    Measured inputs only: pose, relative velocities (ur, vr, w), body-frame ground velocities
    (ug, vg), world-frame ground velocity (xd, yd). The current enters only through (kv, kcb,
    ksb), which the kernel sets to NaN unless the scenario gives the controller the current.
    """
    known = C[C_KNOWN] > 0.5
    vmax = C[C_VMAX]
    vn = kv if known else vmax
    e = continue_branch(heading_error_raw(C, sigma, x, y, psi, kcb, ksb), e_prev)
    if sigma == 1:
        k1 = C[C_K1]
        k2 = C[C_K2]
        rn2 = x * x + y * y
        rn = math.sqrt(rn2)
        urd = -k1 * s1 * rn - s2 * vn
        wd = -k2 * e
        durd = -k1 * s1 * (x * xd + y * yd) / rn
        theta_dot = (x * yd - y * xd) / rn2
        dwd = -k2 * (w - 2.0 * theta_dot)
    elif sigma == 2:
        k = C[C_K4]
        if known:
            urd = -C[C_K3] * sgn(kcb) * vn
        else:
            urd = C[C_K3] * vmax
        wd = -k * e
        durd = 0.0
        dwd = -k * w
    else:
        if known:
            urd = 0.0
            k = C[C_K5]
        else:
            urd = -C[C_K3] * vmax
            k = C[C_K5] if C[C_GAMMA3_USE_K5] > 0.5 else C[C_K4]
        wd = -k * e
        durd = 0.0
        dwd = -k * w
    fb = int(C[C_VEL_FEEDBACK])
    if fb == VEL_RELATIVE:
        uf = ur
        vf = vr
        ut = ur
    elif fb == VEL_GROUND:
        uf = ug
        vf = vg
        ut = ug
    else:
        uf = abs(ug + vmax)
        vf = abs(vg + vmax)
        ut = ug
    alpha = -C[C_KU] * (ut - urd) + durd
    beta = -C[C_KR] * (w - wd) + dwd
    m11 = C[C_M11]
    m22 = C[C_M22]
    tau_u = m11 * alpha - m22 * vf * w - C[C_XU] * uf - C[C_XUU] * abs(uf) * uf
    tau_r = C[C_M33] * beta - (m11 - m22) * uf * vf - C[C_NR] * w - C[C_NRR] * abs(w) * w
    return tau_u, tau_r, urd, wd


@njit(cache=True, error_model="numpy")
def plant_accelerations(
    P: np.ndarray, ur: float, vr: float, w: float, tau_u: float, tau_r: float
) -> tuple[float, float, float]:
    """d/dt (u_r, v_r, r) from M nu_r' = f (paper eq. 1; off-diagonal form of Fig. 10)."""
    m11 = P[P_M11]
    m22 = P[P_M22]
    m33 = P[P_M33]
    m23 = P[P_M23]
    f1 = (m22 * vr + m23 * w) * w + P[P_XU] * ur + P[P_XUU] * abs(ur) * ur + tau_u
    f2 = -m11 * ur * w + P[P_YV] * vr + P[P_YR] * w + P[P_YVV] * abs(vr) * vr
    f3 = ((m11 - m22) * ur * vr - m23 * ur * w + P[P_NV] * vr + P[P_NR] * w
          + P[P_NRR] * abs(w) * w + tau_r)
    det = m22 * m33 - m23 * m23
    return f1 / m11, (m33 * f2 - m23 * f3) / det, (m22 * f3 - m23 * f2) / det


@njit(cache=True, error_model="numpy")
def current_at(
    t: float, seg_t: float, v0: float, b0: float, dv: float, db: float
) -> tuple[float, float]:
    """True current (speed, direction) at t inside one schedule segment (linear in t)."""
    return v0 + dv * (t - seg_t), b0 + db * (t - seg_t)


@njit(cache=True, error_model="numpy")
def current_vector(
    t: float, seg_t: float, v0: float, b0: float, dv: float, db: float, cb0: float, sb0: float
) -> tuple[float, float, float]:
    """True current speed and cos/sin of its direction at t (trig reused when constant)."""
    vc = v0 + dv * (t - seg_t)
    if db == 0.0:
        return vc, cb0, sb0
    bc = b0 + db * (t - seg_t)
    return vc, math.cos(bc), math.sin(bc)


@njit(cache=True, error_model="numpy")
def closed_loop(
    P: np.ndarray, C: np.ndarray, t: float, x: float, y: float, psi: float, ur: float,
    vr: float, w: float, sigma: int, s1: float, s2: float, e_prev: float,
    seg_t: float, v0: float, b0: float, dv: float, db: float, cb0: float, sb0: float,
):
    """Right-hand side of the closed loop; also returns the commands at this point."""
    vc, cbc, sbc = current_vector(t, seg_t, v0, b0, dv, db, cb0, sb0)
    cpsi = math.cos(psi)
    spsi = math.sin(psi)
    xd = ur * cpsi - vr * spsi + vc * cbc
    yd = ur * spsi + vr * cpsi + vc * sbc
    ug = xd * cpsi + yd * spsi
    vg = -xd * spsi + yd * cpsi
    if C[C_KNOWN] > 0.5:
        kv = vc
        kcb = cbc
        ksb = sbc
    else:
        kv = math.nan
        kcb = math.nan
        ksb = math.nan
    tau_u, tau_r, urd, wd = control(
        C, sigma, s1, s2, e_prev, x, y, psi, ur, vr, w, ug, vg, xd, yd, kv, kcb, ksb
    )
    dur, dvr, dw = plant_accelerations(P, ur, vr, w, tau_u, tau_r)
    return xd, yd, w, dur, dvr, dw, tau_u, tau_r, urd, wd, ug, vg


@njit(cache=True, error_model="numpy")
def rk4(
    P, C, t, h, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev, seg_t, v0, b0, dv, db, cb0, sb0,
    k1x, k1y, k1p, k1u, k1v, k1w,
):
    """One classical RK4 step of length h with the discrete state frozen; k1 given."""
    h2 = 0.5 * h
    a = closed_loop(P, C, t + h2, x + h2 * k1x, y + h2 * k1y, psi + h2 * k1p, ur + h2 * k1u,
                    vr + h2 * k1v, w + h2 * k1w, sigma, s1, s2, e_prev, seg_t, v0, b0, dv, db,
                    cb0, sb0)
    b = closed_loop(P, C, t + h2, x + h2 * a[0], y + h2 * a[1], psi + h2 * a[2],
                    ur + h2 * a[3], vr + h2 * a[4], w + h2 * a[5], sigma, s1, s2, e_prev,
                    seg_t, v0, b0, dv, db, cb0, sb0)
    c = closed_loop(P, C, t + h, x + h * b[0], y + h * b[1], psi + h * b[2], ur + h * b[3],
                    vr + h * b[4], w + h * b[5], sigma, s1, s2, e_prev, seg_t, v0, b0, dv, db,
                    cb0, sb0)
    h6 = h / 6.0
    return (
        x + h6 * (k1x + 2.0 * (a[0] + b[0]) + c[0]),
        y + h6 * (k1y + 2.0 * (a[1] + b[1]) + c[1]),
        psi + h6 * (k1p + 2.0 * (a[2] + b[2]) + c[2]),
        ur + h6 * (k1u + 2.0 * (a[3] + b[3]) + c[3]),
        vr + h6 * (k1v + 2.0 * (a[4] + b[4]) + c[4]),
        w + h6 * (k1w + 2.0 * (a[5] + b[5]) + c[5]),
    )


@njit(cache=True, error_model="numpy")
def known_direction(C, t, seg_t, v0, b0, dv, db, cb0, sb0) -> tuple[float, float]:
    """cos/sin of the current direction if the controller knows it, else NaN."""
    if C[C_KNOWN] > 0.5:
        _, cbc, sbc = current_vector(t, seg_t, v0, b0, dv, db, cb0, sb0)
        return cbc, sbc
    return math.nan, math.nan


@njit(cache=True, error_model="numpy")
def guard_changed(C, sigma, s1, s2, e_prev, x, y, psi, kcb, ksb) -> tuple[bool, float]:
    """Has the state crossed a surface the held discrete state depends on? Also returns the
    heading error continued on the held branch (the next e_prev when nothing changed)."""
    e = continue_branch(heading_error_raw(C, sigma, x, y, psi, kcb, ksb), e_prev)
    if e >= math.pi or e < -math.pi:
        return True, e
    if next_sigma(C, sigma, region_of(C, x, y, kcb, ksb)) != sigma:
        return True, e
    if sigma == 1:
        if sgn(x * math.cos(psi) + y * math.sin(psi)) != s1:
            return True, e
        px, py, _ = dipole_moment(C, kcb, ksb)
        if sgn(px * x + py * y) != s2:
            return True, e
    return False, e


@njit(cache=True, error_model="numpy")
def simulate_one(P, C, S, cur_t, cur_v, cur_b, y0, samples, events, hbuf, metrics):
    """Integrate one scenario. Returns (number of logged samples, number of logged events).

    `samples` (rows x N_LOG) and `events` (rows x N_EVENT) may have zero rows (no logging);
    `hbuf` holds |psi| at the end of sigma=3 intervals (its length caps how many are kept);
    `metrics` (N_METRICS) is filled in place. The schedule (cur_t, cur_v, cur_b) gives segment
    start times (cur_t[0] = 0), speeds and directions (rad): piecewise constant, or linear
    between rows when S[S_CURRENT_LINEAR] is 1.
    """
    dt = S[S_DT]
    t_end = S[S_T_END]
    log_every = max(int(S[S_LOG_EVERY]), 1)
    cap = max(int(S[S_MAX_EVENTS_PER_S]), 1)
    sanity2 = S[S_SANITY_RADIUS] ** 2
    tol = S[S_EVENT_TOL]
    linear = S[S_CURRENT_LINEAR] > 0.5
    n_cur = cur_t.shape[0]
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    max_samples = samples.shape[0]
    max_events = events.shape[0]
    max_h = hbuf.shape[0]
    r0 = C[C_R0]

    for i in range(N_METRICS):
        metrics[i] = 0.0
    metrics[M_T_ENTRY] = math.nan
    metrics[M_EPS_AFTER_ENTRY] = math.nan
    metrics[M_MIN_DWELL] = math.nan
    metrics[M_HEADING_END3_MEDIAN] = math.nan
    metrics[M_HEADING_END3_MAX] = math.nan

    ring = np.full(cap, -math.inf)
    ring_pos = 0

    # current schedule segment
    seg = 0
    seg_t = cur_t[0]
    v0 = cur_v[0]
    b0 = cur_b[0]
    dv = 0.0
    db = 0.0
    if linear and n_cur > 1:
        span = cur_t[1] - cur_t[0]
        dv = (cur_v[1] - cur_v[0]) / span
        db = (cur_b[1] - cur_b[0]) / span
    cb0 = math.cos(b0)
    sb0 = math.sin(b0)

    x, y, psi, ur, vr, w = y0[0], y0[1], y0[2], y0[3], y0[4], y0[5]
    kcb, ksb = known_direction(C, 0.0, seg_t, v0, b0, dv, db, cb0, sb0)
    sigma = 1 if x * x + y * y > r0 * r0 else 3
    s1 = sgn(x * math.cos(psi) + y * math.sin(psi))
    px, py, _ = dipole_moment(C, kcb, ksb)
    s2 = sgn(px * x + py * y)
    e_prev = wrap(heading_error_raw(C, sigma, x, y, psi, kcb, ksb))

    entered = sigma != 1
    if entered:
        metrics[M_T_ENTRY] = 0.0
        metrics[M_EPS_AFTER_ENTRY] = math.sqrt(x * x + y * y)
    t_last_switch = math.nan
    n_samples = 0
    n_events = 0
    n_h = 0
    status = STATUS_OK
    t = 0.0
    max_pos = math.sqrt(x * x + y * y)
    peak_u = 0.0
    peak_r = 0.0
    max_speed = 0.0

    for k in range(n_steps + 1):
        t1 = min((k + 1) * dt, t_end)
        last = k == n_steps
        while True:
            # breakpoint of the current schedule inside this sub-step?
            t_stop = t1
            if seg + 1 < n_cur and cur_t[seg + 1] < t_stop:
                t_stop = cur_t[seg + 1]
            f = closed_loop(P, C, t, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev,
                            seg_t, v0, b0, dv, db, cb0, sb0)
            peak_u = max(peak_u, abs(f[6]))
            peak_r = max(peak_r, abs(f[7]))
            vc_now, bc_now = current_at(t, seg_t, v0, b0, dv, db)
            max_speed = max(max_speed, abs(vc_now))
            if n_samples < max_samples and (
                (k % log_every == 0 and t == k * dt) or (last and t >= t_end)
            ):
                row = samples[n_samples]
                row[L_T] = t
                row[L_X] = x
                row[L_Y] = y
                row[L_PSI] = psi
                row[L_UR] = ur
                row[L_VR] = vr
                row[L_R] = w
                row[L_U] = f[10]
                row[L_V] = f[11]
                row[L_TAU_U] = f[6]
                row[L_TAU_R] = f[7]
                row[L_URD] = f[8]
                row[L_RD] = f[9]
                row[L_SIGMA] = sigma
                row[L_POS_ERR] = math.sqrt(x * x + y * y)
                row[L_CUR_SPEED] = vc_now
                row[L_CUR_DIR] = bc_now
                n_samples += 1
            if last or t >= t_end:
                break
            h = t_stop - t
            n1 = rk4(P, C, t, h, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev,
                     seg_t, v0, b0, dv, db, cb0, sb0, f[0], f[1], f[2], f[3], f[4], f[5])
            metrics[M_STEPS] += 1.0
            ok = True
            for q in n1:
                if not math.isfinite(q):
                    ok = False
            if not ok:
                status = STATUS_NONFINITE
                break
            kcb1, ksb1 = known_direction(C, t_stop, seg_t, v0, b0, dv, db, cb0, sb0)
            t_new = t_stop
            located = 0.0
            jump, e_cont = guard_changed(C, sigma, s1, s2, e_prev, n1[0], n1[1], n1[2],
                                         kcb1, ksb1)
            if jump:
                if t_stop - ring[ring_pos] >= 1.0:
                    lo = 0.0
                    hi = h
                    while hi - lo > tol:
                        mid = 0.5 * (lo + hi)
                        m = rk4(P, C, t, mid, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev,
                                seg_t, v0, b0, dv, db, cb0, sb0, f[0], f[1], f[2], f[3], f[4], f[5])
                        kcbm, ksbm = known_direction(C, t + mid, seg_t, v0, b0, dv, db,
                                                     cb0, sb0)
                        if guard_changed(C, sigma, s1, s2, e_prev, m[0], m[1], m[2],
                                         kcbm, ksbm)[0]:
                            hi = mid
                        else:
                            lo = mid
                    if hi < h:
                        n1 = rk4(P, C, t, hi, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev,
                                 seg_t, v0, b0, dv, db, cb0, sb0,
                                 f[0], f[1], f[2], f[3], f[4], f[5])
                        t_new = t + hi
                        kcb1, ksb1 = known_direction(C, t_new, seg_t, v0, b0, dv, db, cb0, sb0)
                    ring[ring_pos] = t_new
                    ring_pos = (ring_pos + 1) % cap
                    located = 1.0
                    metrics[M_EVENTS_LOCATED] += 1.0
                else:
                    metrics[M_EVENTS_CAPPED] += 1.0
            # advance
            metrics[M_TIME_IN_MODE + sigma - 1] += t_new - t
            x, y, psi, ur, vr, w = n1
            t = t_new
            pos2 = x * x + y * y
            if pos2 > sanity2:
                status = STATUS_LEFT_SANITY_RADIUS
                break
            pos = math.sqrt(pos2)
            max_pos = max(max_pos, pos)
            if seg + 1 < n_cur and t >= cur_t[seg + 1]:
                seg += 1
                seg_t = cur_t[seg]
                v0 = cur_v[seg]
                b0 = cur_b[seg]
                if linear and seg + 1 < n_cur:
                    span = cur_t[seg + 1] - cur_t[seg]
                    dv = (cur_v[seg + 1] - cur_v[seg]) / span
                    db = (cur_b[seg + 1] - cur_b[seg]) / span
                else:
                    dv = 0.0
                    db = 0.0
                cb0 = math.cos(b0)
                sb0 = math.sin(b0)
                kcb1, ksb1 = known_direction(C, t, seg_t, v0, b0, dv, db, cb0, sb0)
                jump = True
            if jump:
                # apply the jump at (t, state): sigma by the table, then the sgn branches
                reg = region_of(C, x, y, kcb1, ksb1)
                new_sigma = next_sigma(C, sigma, reg)
                if new_sigma != sigma:
                    if sigma == 1 and not entered:
                        entered = True
                        metrics[M_T_ENTRY] = t
                        metrics[M_EPS_AFTER_ENTRY] = pos
                    if not math.isnan(t_last_switch):
                        dwell = t - t_last_switch
                        if math.isnan(metrics[M_MIN_DWELL]) or dwell < metrics[M_MIN_DWELL]:
                            metrics[M_MIN_DWELL] = dwell
                    t_last_switch = t
                    if sigma == 3 and n_h < max_h:
                        hbuf[n_h] = abs(wrap(psi))
                        n_h += 1
                    metrics[M_SWITCHES] += 1.0
                    metrics[M_TRANSITIONS + 3 * (sigma - 1) + new_sigma - 1] += 1.0
                    if n_events < max_events:
                        ev = events[n_events]
                        ev[E_T] = t
                        ev[E_KIND] = KIND_MODE
                        ev[E_FROM] = sigma
                        ev[E_TO] = new_sigma
                        ev[E_REGION] = reg
                        ev[E_X] = x
                        ev[E_Y] = y
                        ev[E_PSI] = psi
                        ev[E_POS_ERR] = pos
                        ev[E_LOCATED] = located
                        n_events += 1
                    else:
                        metrics[M_EVENTS_DROPPED] += 1.0
                if new_sigma == 1:
                    ns1 = sgn(x * math.cos(psi) + y * math.sin(psi))
                    px, py, _ = dipole_moment(C, kcb1, ksb1)
                    ns2 = sgn(px * x + py * y)
                    if sigma == 1:
                        for which in range(2):
                            changed = ns1 != s1 if which == 0 else ns2 != s2
                            if not changed:
                                continue
                            metrics[M_SGN_FLIPS] += 1.0
                            if n_events < max_events:
                                ev = events[n_events]
                                ev[E_T] = t
                                ev[E_KIND] = (KIND_FLIP_HEADING_SIGN if which == 0
                                              else KIND_FLIP_DIPOLE_SIGN)
                                ev[E_FROM] = s1 if which == 0 else s2
                                ev[E_TO] = ns1 if which == 0 else ns2
                                ev[E_REGION] = reg
                                ev[E_X] = x
                                ev[E_Y] = y
                                ev[E_PSI] = psi
                                ev[E_POS_ERR] = pos
                                ev[E_LOCATED] = located
                                n_events += 1
                            else:
                                metrics[M_EVENTS_DROPPED] += 1.0
                    s1 = ns1
                    s2 = ns2
                e_new = continue_branch(
                    heading_error_raw(C, new_sigma, x, y, psi, kcb1, ksb1), e_prev)
                if new_sigma == sigma and (e_new >= math.pi or e_new < -math.pi):
                    metrics[M_HEADING_WRAPS] += 1.0
                sigma = new_sigma
                e_prev = wrap(heading_error_raw(C, sigma, x, y, psi, kcb1, ksb1))
            else:
                e_prev = e_cont
            if entered and pos > metrics[M_EPS_AFTER_ENTRY]:
                metrics[M_EPS_AFTER_ENTRY] = pos
            if t >= t1:
                break
        if status != STATUS_OK:
            break

    if sigma == 3 and n_h < max_h and status == STATUS_OK:
        hbuf[n_h] = abs(wrap(psi))
        n_h += 1
    metrics[M_HEADING_END3_COUNT] = n_h
    if n_h > 0:
        metrics[M_HEADING_END3_MEDIAN] = np.median(hbuf[:n_h])
        metrics[M_HEADING_END3_MAX] = np.max(hbuf[:n_h])
    metrics[M_FINAL_ERROR] = math.sqrt(x * x + y * y)
    metrics[M_PEAK_TAU_U] = peak_u
    metrics[M_PEAK_TAU_R] = peak_r
    metrics[M_STATUS] = status
    metrics[M_T_STOP] = t
    metrics[M_MAX_POS_ERR] = max_pos
    metrics[M_MAX_CURRENT_SPEED] = max_speed
    return n_samples, n_events


@njit(cache=True, error_model="numpy")
def simulate_batch(P, C, S, cur_offsets, cur_t, cur_v, cur_b, Y0, hbuf_len, metrics):
    """Integrate many scenarios (rows of P, C, S, Y0) without logs; fills metrics row by row.

    The current schedules are concatenated: scenario i uses rows cur_offsets[i]:cur_offsets[i+1].
    """
    no_samples = np.empty((0, 17))
    no_events = np.empty((0, 10))
    hbuf = np.empty(hbuf_len)
    for i in range(P.shape[0]):
        a = cur_offsets[i]
        b = cur_offsets[i + 1]
        simulate_one(P[i], C[i], S[i], cur_t[a:b], cur_v[a:b], cur_b[a:b], Y0[i],
                     no_samples, no_events, hbuf, metrics[i])
