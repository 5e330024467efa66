"""The compiled hybrid-system kernel: plant, dipolar field, laws, switching logic, RK4 + events.

Everything here is numba-compiled and takes flat float arrays laid out by `dpctl.core.layout`
(imported as `L`; its integers are compile-time constants). One function, `simulate_one`,
integrates one scenario; `simulate_batch` loops it over many scenarios with logging switched
off, so a sweep row and a single run share every instruction.

Integration: fixed-step classical RK4 on the grid t_k = k dt.

Continuous-time control (the paper's setting). Inside a (sub-)step the discrete state is frozen:
the mode sigma, the two held sgn() branches of gamma1 and the branch of the wrapped heading
error. At the end of each sub-step the guards are re-tested on the new state; when one has
changed, the crossing is bracketed by bisection on re-integration from the sub-step's start (to
`S_EVENT_TOL` seconds), the state is advanced exactly to the crossing, the jump is applied there
and integration goes on to the same grid point. All guards are re-read at the crossing, so
surfaces crossed at one instant are all handled together.

Sampled control (an option). The controller runs at sample instants j Ts on measurements (truth +
noise + bias); its switching decisions and torques are made there and held (zero-order hold)
while the plant integrates; actuator magnitude and rate limits apply to the held torques.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from dpctl.core import layout as L

TWO_PI = 2.0 * math.pi
INV_TWO_PI = 1.0 / TWO_PI


@njit(cache=True, error_model="numpy", inline="always")
def sgn(a: float) -> float:
    """The paper's sign: +1 for a >= 0, -1 for a < 0."""
    return 1.0 if a >= 0.0 else -1.0


@njit(cache=True, error_model="numpy", inline="always")
def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return a - TWO_PI * math.floor((a + math.pi) * INV_TWO_PI)


@njit(cache=True, error_model="numpy", inline="always")
def clip(a: float, lo: float, hi: float) -> float:
    return lo if a < lo else (hi if a > hi else a)


@njit(cache=True, error_model="numpy", inline="always")
def dipole_direction(x: float, y: float, phi_p: float) -> float:
    """Direction of F(r) = 2 (p.r) r - p (r.r): 2 atan2(y, x) - phi_p (lambda = 2)."""
    return 2.0 * math.atan2(y, x) - phi_p


@njit(cache=True, error_model="numpy", inline="always")
def dipole_moment(C: np.ndarray, kcb: float, ksb: float) -> tuple[float, float, float]:
    """Dipole moment p = (px, py) and phi_p the controller uses.

    Known current: p = sgn(cos beta_c) vhat. Unknown: p = [1, 0]. `kcb, ksb` are cos/sin of the
    known current direction; they are NaN in unknown mode and never read there.
    """
    if C[L.C_KNOWN] > 0.5:
        sc = sgn(kcb)
        px = sc * kcb
        py = sc * ksb
        return px, py, math.atan2(py, px)
    return 1.0, 0.0, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def side(C: np.ndarray, x: float, y: float, kcb: float, ksb: float) -> float:
    """Side function s(r): known current r . vhat, unknown current -x. s >= 0 is A / G1."""
    if C[L.C_KNOWN] > 0.5:
        return x * kcb + y * ksb
    return -x


@njit(cache=True, error_model="numpy", inline="always")
def region_of(C: np.ndarray, x: float, y: float, kcb: float, ksb: float) -> int:
    """Region code A, B (outside the goal ball) or G1, G2 (inside)."""
    r0 = C[L.C_R0]
    downstream = side(C, x, y, kcb, ksb) >= 0.0
    if x * x + y * y > r0 * r0:
        return L.REGION_A if downstream else L.REGION_B
    return L.REGION_G1 if downstream else L.REGION_G2


@njit(cache=True, error_model="numpy", inline="always")
def next_sigma(C: np.ndarray, sigma: int, region: int) -> int:
    """The hysteresis table of docs/model.md section 4, applied until it no longer changes."""
    known = C[L.C_KNOWN] > 0.5
    for _ in range(4):
        new = sigma
        if sigma == 1:
            if region == L.REGION_G1:
                new = 2
            elif region == L.REGION_G2:
                new = 3
        elif sigma == 2:
            if region == L.REGION_A:
                new = 2 if C[L.C_SIGMA2_STAY_IN_A] > 0.5 else 1
            elif region == L.REGION_B:
                new = 3 if known else 1
        else:
            if region == L.REGION_A:
                new = 1
            elif region == L.REGION_B:
                new = 3 if known else 1
        if new == sigma:
            return sigma
        sigma = new
    return sigma


@njit(cache=True, error_model="numpy", inline="always")
def heading_error_raw(
    C: np.ndarray, sigma: int, x: float, y: float, psi: float, kcb: float, ksb: float
) -> float:
    """psi minus the active law's heading target (unwrapped)."""
    if sigma == 1:
        _, _, phi_p = dipole_moment(C, kcb, ksb)
        return psi - dipole_direction(x, y, phi_p)
    if sigma == 2 and C[L.C_KNOWN] > 0.5:
        _, _, phi_p = dipole_moment(C, kcb, ksb)
        return psi - phi_p
    return psi


@njit(cache=True, error_model="numpy", inline="always")
def continue_branch(raw: float, e_prev: float) -> float:
    """The heading error on the branch held since the last accepted point (continuous in time)."""
    return e_prev + wrap(raw - e_prev)


@njit(cache=True, error_model="numpy", inline="always")
def control(
    C: np.ndarray, sigma: int, s1: float, s2: float, e: float,
    x: float, y: float, psi: float, ur: float, vr: float, w: float,
    ug: float, vg: float, xd: float, yd: float, kv: float, kcb: float, ksb: float,
) -> tuple[float, float, float, float]:
    """Kinematic law gamma_sigma plus the dynamic level (8)-(9): returns tau_u, tau_r, u_rd, r_d.

    `e` is the active law's heading error (psi minus its target, on the held branch).
    Measured inputs only: pose, relative velocities (ur, vr, w), body-frame ground velocities
    (ug, vg), world-frame ground velocity (xd, yd). The current enters only through (kv, kcb,
    ksb), which the kernel sets to NaN unless the scenario gives the controller the current.
    """
    known = C[L.C_KNOWN] > 0.5
    vmax = C[L.C_VMAX]
    vn = kv if known else vmax
    if sigma == 1:
        k1 = C[L.C_K1]
        k2 = C[L.C_K2]
        rn2 = x * x + y * y
        rn = math.sqrt(rn2)
        inv_rn2 = 1.0 / rn2
        urd = -k1 * s1 * rn - s2 * vn
        wd = -k2 * e
        durd = -k1 * s1 * (x * xd + y * yd) * (rn * inv_rn2)
        theta_dot = (x * yd - y * xd) * inv_rn2
        dwd = -k2 * (w - 2.0 * theta_dot)
    elif sigma == 2:
        k = C[L.C_K4]
        if known:
            urd = -C[L.C_K3] * sgn(kcb) * vn
        else:
            urd = C[L.C_K3] * vmax
        wd = -k * e
        durd = 0.0
        dwd = -k * w
    else:
        if known:
            urd = 0.0
            k = C[L.C_K5]
        else:
            urd = -C[L.C_K3] * vmax
            k = C[L.C_K5] if C[L.C_GAMMA3_USE_K5] > 0.5 else C[L.C_K4]
        wd = -k * e
        durd = 0.0
        dwd = -k * w
    fb = int(C[L.C_VEL_FEEDBACK])
    if fb == L.VEL_RELATIVE:
        uf = ur
        vf = vr
        ut = ur
    elif fb == L.VEL_GROUND:
        uf = ug
        vf = vg
        ut = ug
    else:  # the paper's footnote: worst-case relative velocities in (8) only
        uf = abs(ug + vmax)
        vf = abs(vg + vmax)
        ut = ur
    alpha = -C[L.C_KU] * (ut - urd) + durd
    beta = -C[L.C_KR] * (w - wd) + dwd
    m11 = C[L.C_M11]
    m22 = C[L.C_M22]
    tau_u = m11 * alpha - m22 * vf * w - C[L.C_XU] * uf - C[L.C_XUU] * abs(uf) * uf
    tau_r = (C[L.C_M33] * beta - (m11 - m22) * uf * vf - C[L.C_NR] * w
             - C[L.C_NRR] * abs(w) * w)
    return tau_u, tau_r, urd, wd


@njit(cache=True, error_model="numpy", inline="always")
def plant_accelerations(
    P: np.ndarray, ur: float, vr: float, w: float, tau_u: float, tau_r: float
) -> tuple[float, float, float]:
    """d/dt (u_r, v_r, r) from M nu_r' = f (paper eq. 1; off-diagonal form of Fig. 10)."""
    m11 = P[L.P_M11]
    m22 = P[L.P_M22]
    m23 = P[L.P_M23]
    f1 = (m22 * vr + m23 * w) * w + P[L.P_XU] * ur + P[L.P_XUU] * abs(ur) * ur + tau_u
    f2 = -m11 * ur * w + P[L.P_YV] * vr + P[L.P_YR] * w + P[L.P_YVV] * abs(vr) * vr
    f3 = ((m11 - m22) * ur * vr - m23 * ur * w + P[L.P_NV] * vr + P[L.P_NR] * w
          + P[L.P_NRR] * abs(w) * w + tau_r)
    return (f1 * P[L.P_INV_M11], P[L.P_I22] * f2 - P[L.P_I23] * f3,
            P[L.P_I33] * f3 - P[L.P_I23] * f2)


@njit(cache=True, error_model="numpy")
def current_at(
    t: float, seg_t: float, v0: float, b0: float, dv: float, db: float
) -> tuple[float, float]:
    """True current (speed, direction) at t inside one schedule segment (linear in t)."""
    return v0 + dv * (t - seg_t), b0 + db * (t - seg_t)


@njit(cache=True, error_model="numpy")
def schedule_segment(cur_t, cur_v, cur_b, seg: int, linear: bool):
    """Segment `seg` of the current schedule: (start time, speed, direction, d speed/dt,
    d direction/dt, cos and sin of the direction at its start)."""
    dv = 0.0
    db = 0.0
    if linear and seg + 1 < cur_t.shape[0]:
        span = cur_t[seg + 1] - cur_t[seg]
        dv = (cur_v[seg + 1] - cur_v[seg]) / span
        db = (cur_b[seg + 1] - cur_b[seg]) / span
    b0 = cur_b[seg]
    return cur_t[seg], cur_v[seg], b0, dv, db, math.cos(b0), math.sin(b0)


@njit(cache=True, error_model="numpy", inline="always")
def current_vector(
    t: float, seg_t: float, v0: float, b0: float, dv: float, db: float, cb0: float, sb0: float
) -> tuple[float, float, float]:
    """True current speed and cos/sin of its direction at t (trig reused when constant)."""
    vc = v0 + dv * (t - seg_t)
    if db == 0.0:
        return vc, cb0, sb0
    bc = b0 + db * (t - seg_t)
    return vc, math.cos(bc), math.sin(bc)


@njit(cache=True, error_model="numpy", inline="always")
def closed_loop(
    P: np.ndarray, C: np.ndarray, t: float, x: float, y: float, psi: float, ur: float,
    vr: float, w: float, sigma: int, s1: float, s2: float, e_prev: float,
    seg_t: float, v0: float, b0: float, dv: float, db: float, cb0: float, sb0: float,
    held: bool, hold_u: float, hold_r: float, hold_urd: float, hold_rd: float,
    hold_cu: float, hold_cr: float,
):
    """Right-hand side of the closed loop; also returns the torques and commands at this point.

    Continuous control (`held` false): the law on the true state, saturated to the actuator
    limits. Sampled control (`held` true): the torques held since the last control sample.
    Returns (x', y', psi', u_r', v_r', r', tau_u, tau_r, u_rd, r_d, u, v, tau_u_cmd, tau_r_cmd,
    e, r . [cos psi, sin psi]) where e is the heading error continued on the held branch.
    """
    vc, cbc, sbc = current_vector(t, seg_t, v0, b0, dv, db, cb0, sb0)
    cpsi = math.cos(psi)
    spsi = math.sin(psi)
    xd = ur * cpsi - vr * spsi + vc * cbc
    yd = ur * spsi + vr * cpsi + vc * sbc
    ug = xd * cpsi + yd * spsi
    vg = -xd * spsi + yd * cpsi
    if held:
        cmd_u = hold_cu
        cmd_r = hold_cr
        tau_u = hold_u
        tau_r = hold_r
        urd = hold_urd
        wd = hold_rd
        e = e_prev
    else:
        if C[L.C_KNOWN] > 0.5:
            kv = vc
            kcb = cbc
            ksb = sbc
        else:
            kv = math.nan
            kcb = math.nan
            ksb = math.nan
        e = continue_branch(heading_error_raw(C, sigma, x, y, psi, kcb, ksb), e_prev)
        cmd_u, cmd_r, urd, wd = control(
            C, sigma, s1, s2, e, x, y, psi, ur, vr, w, ug, vg, xd, yd, kv, kcb, ksb
        )
        tau_u = clip(cmd_u, -P[L.P_TAU_U_MAX], P[L.P_TAU_U_MAX])
        tau_r = clip(cmd_r, -P[L.P_TAU_R_MAX], P[L.P_TAU_R_MAX])
    dur, dvr, dw = plant_accelerations(P, ur, vr, w, tau_u, tau_r)
    return (xd, yd, w, dur, dvr, dw, tau_u, tau_r, urd, wd, ug, vg, cmd_u, cmd_r, e,
            x * cpsi + y * spsi)


@njit(cache=True, error_model="numpy")
def rk4(
    P, C, t, h, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev, seg_t, v0, b0, dv, db, cb0, sb0,
    held, hu, hr, hurd, hrd, hcu, hcr, k1x, k1y, k1p, k1u, k1v, k1w,
):
    """One classical RK4 step of length h with the discrete state frozen; k1 given."""
    h2 = 0.5 * h
    a = closed_loop(P, C, t + h2, x + h2 * k1x, y + h2 * k1y, psi + h2 * k1p, ur + h2 * k1u,
                    vr + h2 * k1v, w + h2 * k1w, sigma, s1, s2, e_prev, seg_t, v0, b0, dv, db,
                    cb0, sb0, held, hu, hr, hurd, hrd, hcu, hcr)
    b = closed_loop(P, C, t + h2, x + h2 * a[0], y + h2 * a[1], psi + h2 * a[2],
                    ur + h2 * a[3], vr + h2 * a[4], w + h2 * a[5], sigma, s1, s2, e_prev,
                    seg_t, v0, b0, dv, db, cb0, sb0, held, hu, hr, hurd, hrd, hcu, hcr)
    c = closed_loop(P, C, t + h, x + h * b[0], y + h * b[1], psi + h * b[2], ur + h * b[3],
                    vr + h * b[4], w + h * b[5], sigma, s1, s2, e_prev, seg_t, v0, b0, dv, db,
                    cb0, sb0, held, hu, hr, hurd, hrd, hcu, hcr)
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
    if C[L.C_KNOWN] > 0.5:
        _, cbc, sbc = current_vector(t, seg_t, v0, b0, dv, db, cb0, sb0)
        return cbc, sbc
    return math.nan, math.nan


@njit(cache=True, error_model="numpy")
def guard_changed(C, sigma, s1, s2, e_prev, x, y, psi, kcb, ksb) -> bool:
    """Has the state crossed a surface the held discrete state depends on? (The bisection's
    test; at step ends `jump_pending` asks the same from the end point's evaluation.)"""
    e = continue_branch(heading_error_raw(C, sigma, x, y, psi, kcb, ksb), e_prev)
    return jump_pending(C, sigma, s1, s2, x, y, e, x * math.cos(psi) + y * math.sin(psi),
                        kcb, ksb)


@njit(cache=True, error_model="numpy", inline="always")
def jump_pending(C, sigma, s1, s2, x, y, e, rh, kcb, ksb) -> bool:
    """guard_changed, from what closed_loop already computed at the point (e and r . h)."""
    if e >= math.pi or e < -math.pi:
        return True
    if next_sigma(C, sigma, region_of(C, x, y, kcb, ksb)) != sigma:
        return True
    if sigma == 1:
        if sgn(rh) != s1:
            return True
        px, py, _ = dipole_moment(C, kcb, ksb)
        if sgn(px * x + py * y) != s2:
            return True
    return False


@njit(cache=True, error_model="numpy")
def record_event(events, D, metrics, t, kind, frm, to, region, x, y, psi, pos, timing) -> None:
    n = int(D[L.D_N_EVENTS])
    if n < events.shape[0]:
        ev = events[n]
        ev[L.E_T] = t
        ev[L.E_KIND] = kind
        ev[L.E_FROM] = frm
        ev[L.E_TO] = to
        ev[L.E_REGION] = region
        ev[L.E_X] = x
        ev[L.E_Y] = y
        ev[L.E_PSI] = psi
        ev[L.E_POS_ERR] = pos
        ev[L.E_LOCATED] = timing
        D[L.D_N_EVENTS] = n + 1
    elif events.shape[0] > 0:  # a full event log (none at all: a sweep row, nothing dropped)
        metrics[L.M_EVENTS_DROPPED] += 1.0


@njit(cache=True, error_model="numpy")
def apply_jump(C, D, t, xm, ym, psim, kcb, ksb, x, y, psi, timing, continuous, events, hbuf,
               metrics) -> None:
    """Apply the discrete dynamics at time t: sigma by the table, then the sgn branches and the
    heading-error branch, all read on the controller's view (xm, ym, psim) of the state.

    (x, y, psi) is the true state, used for the event record and the metrics. In continuous
    control the first switch out of sigma = 1 is the entry into B(0, r0) (then they coincide).
    """
    sigma = int(D[L.D_SIGMA])
    reg = region_of(C, xm, ym, kcb, ksb)
    new_sigma = next_sigma(C, sigma, reg)
    pos = math.sqrt(x * x + y * y)
    if new_sigma != sigma:
        if continuous and sigma == 1 and D[L.D_ENTERED] == 0.0:
            D[L.D_ENTERED] = 1.0
            metrics[L.M_T_ENTRY] = t
            metrics[L.M_EPS_AFTER_ENTRY] = pos
            metrics[L.M_MIN_ERROR] = pos
        t_last = D[L.D_T_LAST_SWITCH]
        if not math.isnan(t_last):
            dwell = t - t_last
            if math.isnan(metrics[L.M_MIN_DWELL]) or dwell < metrics[L.M_MIN_DWELL]:
                metrics[L.M_MIN_DWELL] = dwell
        D[L.D_T_LAST_SWITCH] = t
        n_h = int(D[L.D_N_H])
        if sigma == 3:
            metrics[L.M_SIGMA3_TOTAL] += 1.0
            if n_h < hbuf.shape[0]:
                hbuf[n_h] = abs(wrap(psi))
                D[L.D_N_H] = n_h + 1
        metrics[L.M_SWITCHES] += 1.0
        metrics[L.M_TRANSITIONS + 3 * (sigma - 1) + new_sigma - 1] += 1.0
        record_event(events, D, metrics, t, L.KIND_MODE, sigma, new_sigma, reg, x, y, psi, pos,
                     timing)
    if new_sigma == 1:
        ns1 = sgn(xm * math.cos(psim) + ym * math.sin(psim))
        px, py, _ = dipole_moment(C, kcb, ksb)
        ns2 = sgn(px * xm + py * ym)
        if sigma == 1:
            if ns1 != D[L.D_S1]:
                metrics[L.M_SGN_FLIPS] += 1.0
                record_event(events, D, metrics, t, L.KIND_FLIP_HEADING_SIGN, D[L.D_S1], ns1,
                             reg, x, y, psi, pos, timing)
            if ns2 != D[L.D_S2]:
                metrics[L.M_SGN_FLIPS] += 1.0
                record_event(events, D, metrics, t, L.KIND_FLIP_DIPOLE_SIGN, D[L.D_S2], ns2,
                             reg, x, y, psi, pos, timing)
        D[L.D_S1] = ns1
        D[L.D_S2] = ns2
    if continuous and new_sigma == sigma:
        e_new = continue_branch(heading_error_raw(C, sigma, xm, ym, psim, kcb, ksb), D[L.D_E])
        if e_new >= math.pi or e_new < -math.pi:
            metrics[L.M_HEADING_WRAPS] += 1.0
    D[L.D_SIGMA] = new_sigma
    D[L.D_E] = wrap(heading_error_raw(C, new_sigma, xm, ym, psim, kcb, ksb))


@njit(cache=True, error_model="numpy", nogil=True)
def simulate_one(P, C, S, cur_t, cur_v, cur_b, y0, noise, samples, events, hbuf, metrics):
    """Integrate one scenario. Returns (number of logged samples, number of logged events).

    `samples` (rows x N_LOG) and `events` (rows x N_EVENT) may have zero rows (no logging);
    `hbuf` holds |psi| at the end of sigma=3 intervals (its length caps how many are kept);
    `metrics` (N_METRICS) is filled in place. The schedule (cur_t, cur_v, cur_b) gives segment
    start times (cur_t[0] = 0), speeds and directions (rad): piecewise constant, or linear
    between rows when S[S_CURRENT_LINEAR] is 1. `noise` holds standard normal draws, one row of
    N_SENSOR per control sample (sampled control only; zero rows means no noise).
    """
    dt = S[L.S_DT]
    t_end = S[L.S_T_END]
    log_every = max(int(S[L.S_LOG_EVERY]), 1)
    cap = max(int(S[L.S_MAX_EVENTS_PER_S]), 1)
    sanity2 = S[L.S_SANITY_RADIUS] ** 2
    tol = S[L.S_EVENT_TOL]
    linear = S[L.S_CURRENT_LINEAR] > 0.5
    ts = S[L.S_CONTROL_PERIOD]
    sampled = ts > 0.0
    continuous = not sampled
    n_cur = cur_t.shape[0]
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    snap = 1e-9 * dt
    max_samples = samples.shape[0]
    r0 = C[L.C_R0]
    rate_u = P[L.P_TAU_U_RATE]
    rate_r = P[L.P_TAU_R_RATE]
    max_u = P[L.P_TAU_U_MAX]
    max_r = P[L.P_TAU_R_MAX]

    for i in range(L.N_METRICS):
        metrics[i] = 0.0
    metrics[L.M_T_ENTRY] = math.nan
    metrics[L.M_EPS_AFTER_ENTRY] = math.nan
    metrics[L.M_MIN_DWELL] = math.nan
    metrics[L.M_HEADING_END3_MEDIAN] = math.nan
    metrics[L.M_HEADING_END3_MAX] = math.nan
    metrics[L.M_RMS_ERROR] = math.nan
    metrics[L.M_MIN_ERROR] = math.inf

    ring = np.full(cap, -math.inf)
    ring_pos = 0

    # current schedule segment
    seg = 0
    seg_t, v0, b0, dv, db, cb0, sb0 = schedule_segment(cur_t, cur_v, cur_b, seg, linear)

    x, y, psi, ur, vr, w = y0[0], y0[1], y0[2], y0[3], y0[4], y0[5]
    kcb, ksb = known_direction(C, 0.0, seg_t, v0, b0, dv, db, cb0, sb0)
    D = np.zeros(L.N_DISC)
    sigma = 1 if x * x + y * y > r0 * r0 else 3
    D[L.D_SIGMA] = sigma
    D[L.D_S1] = sgn(x * math.cos(psi) + y * math.sin(psi))
    px, py, _ = dipole_moment(C, kcb, ksb)
    D[L.D_S2] = sgn(px * x + py * y)
    D[L.D_E] = wrap(heading_error_raw(C, sigma, x, y, psi, kcb, ksb))
    D[L.D_T_LAST_SWITCH] = math.nan
    if sigma != 1:
        D[L.D_ENTERED] = 1.0
        metrics[L.M_T_ENTRY] = 0.0
        metrics[L.M_EPS_AFTER_ENTRY] = math.sqrt(x * x + y * y)
        metrics[L.M_MIN_ERROR] = metrics[L.M_EPS_AFTER_ENTRY]
    s1 = D[L.D_S1]
    s2 = D[L.D_S2]
    e_prev = D[L.D_E]

    # sampled control: held commands, applied torques, last measurement
    j_sample = 0
    next_sample = 0.0 if sampled else math.inf
    hold_u = 0.0
    hold_r = 0.0
    hold_urd = 0.0
    hold_rd = 0.0
    cmd_u_h = 0.0
    cmd_r_h = 0.0
    xm, ym, psim = x, y, psi
    n_noise = noise.shape[0]

    f_ok = False
    ev_filled = 0
    n_samples = 0
    status = L.STATUS_OK
    t = 0.0
    max_pos = math.sqrt(x * x + y * y)
    peak_u = 0.0
    peak_r = 0.0
    peak_cu = 0.0
    peak_cr = 0.0
    max_speed = 0.0
    sat_u = 0.0
    sat_r = 0.0
    err2_sum = 0.0  # x^2 + y^2 summed over the grid points after entry, in time order
    err2_count = 0
    min_pos2 = math.inf

    for k in range(n_steps + 1):
        t1 = min((k + 1) * dt, t_end)
        last = k == n_steps
        while True:
            if sampled and t >= next_sample - snap and not last:
                # a control sample: measure, switch, command, limit, hold
                vc_s, cbs, sbs = current_vector(t, seg_t, v0, b0, dv, db, cb0, sb0)
                cps = math.cos(psi)
                sps = math.sin(psi)
                xd_t = ur * cps - vr * sps + vc_s * cbs
                yd_t = ur * sps + vr * cps + vc_s * sbs
                meas = np.empty(L.N_SENSOR)
                truth = (x, y, psi, ur, vr, w, xd_t * cps + yd_t * sps, -xd_t * sps + yd_t * cps)
                for ch in range(L.N_SENSOR):
                    z = noise[j_sample, ch] if j_sample < n_noise else 0.0
                    meas[ch] = (truth[ch] + S[L.S_SENSOR_STD + ch] * z
                                + S[L.S_SENSOR_BIAS + ch])
                xm, ym, psim = meas[0], meas[1], meas[2]
                cpm = math.cos(psim)
                spm = math.sin(psim)
                xdm = meas[6] * cpm - meas[7] * spm
                ydm = meas[6] * spm + meas[7] * cpm
                kcs, kss = known_direction(C, t, seg_t, v0, b0, dv, db, cb0, sb0)
                apply_jump(C, D, t, xm, ym, psim, kcs, kss, x, y, psi, L.TIMING_SAMPLE, False,
                           events, hbuf, metrics)
                sigma = int(D[L.D_SIGMA])
                s1 = D[L.D_S1]
                s2 = D[L.D_S2]
                e_prev = D[L.D_E]
                kv = vc_s if C[L.C_KNOWN] > 0.5 else math.nan
                cu, cr, hold_urd, hold_rd = control(
                    C, sigma, s1, s2, e_prev, xm, ym, psim, meas[3], meas[4], meas[5], meas[6],
                    meas[7], xdm, ydm, kv, kcs, kss)
                cmd_u_h = cu
                cmd_r_h = cr
                hold_u = clip(clip(cu, hold_u - rate_u * ts, hold_u + rate_u * ts), -max_u, max_u)
                hold_r = clip(clip(cr, hold_r - rate_r * ts, hold_r + rate_r * ts), -max_r, max_r)
                metrics[L.M_CONTROL_SAMPLES] += 1.0
                j_sample += 1
                next_sample = j_sample * ts
                f_ok = False
            # next time event inside this grid step: a current breakpoint or a control sample
            # (a time event within snap of the grid point is taken at the grid point)
            t_stop = t1
            if seg + 1 < n_cur and cur_t[seg + 1] < t_stop - snap:
                t_stop = cur_t[seg + 1]
            if next_sample < t_stop - snap:
                t_stop = next_sample
            if not f_ok:
                f = closed_loop(P, C, t, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev,
                                seg_t, v0, b0, dv, db, cb0, sb0,
                                sampled, hold_u, hold_r, hold_urd, hold_rd, cmd_u_h, cmd_r_h)
                f_ok = True
                # the torques just after the jumps of this instant go into their event rows
                n_ev = min(int(D[L.D_N_EVENTS]), events.shape[0])
                for i_ev in range(ev_filled, n_ev):
                    events[i_ev, L.E_TAU_U] = f[6]
                    events[i_ev, L.E_TAU_R] = f[7]
                    events[i_ev, L.E_TAU_U_CMD] = f[12]
                    events[i_ev, L.E_TAU_R_CMD] = f[13]
                ev_filled = n_ev
            peak_u = max(peak_u, abs(f[6]))
            peak_r = max(peak_r, abs(f[7]))
            peak_cu = max(peak_cu, abs(f[12]))
            peak_cr = max(peak_cr, abs(f[13]))
            vc_now, bc_now = current_at(t, seg_t, v0, b0, dv, db)
            max_speed = max(max_speed, abs(vc_now))
            on_grid = t == k * dt or (last and t >= t_end)
            if on_grid:  # the points a full-rate log holds
                p2 = x * x + y * y
                min_pos2 = min(min_pos2, p2)
                if D[L.D_ENTERED] > 0.0:
                    err2_sum += p2
                    err2_count += 1
            if n_samples < max_samples and (
                (k % log_every == 0 and t == k * dt) or (last and t >= t_end)
            ):
                row = samples[n_samples]
                row[L.L_T] = t
                row[L.L_X] = x
                row[L.L_Y] = y
                row[L.L_PSI] = psi
                row[L.L_UR] = ur
                row[L.L_VR] = vr
                row[L.L_R] = w
                row[L.L_U] = f[10]
                row[L.L_V] = f[11]
                row[L.L_TAU_U] = f[6]
                row[L.L_TAU_R] = f[7]
                row[L.L_URD] = f[8]
                row[L.L_RD] = f[9]
                row[L.L_SIGMA] = sigma
                row[L.L_POS_ERR] = math.sqrt(x * x + y * y)
                row[L.L_CUR_SPEED] = vc_now
                row[L.L_CUR_DIR] = bc_now
                row[L.L_TAU_U_CMD] = f[12]
                row[L.L_TAU_R_CMD] = f[13]
                row[L.L_X_MEAS] = xm if sampled else x
                row[L.L_Y_MEAS] = ym if sampled else y
                row[L.L_PSI_MEAS] = psim if sampled else psi
                n_samples += 1
            if last or t >= t_end:
                break
            h = t_stop - t
            if f[6] != f[12]:
                sat_u += h
            if f[7] != f[13]:
                sat_r += h
            n1 = rk4(P, C, t, h, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev,
                     seg_t, v0, b0, dv, db, cb0, sb0, sampled, hold_u, hold_r, hold_urd, hold_rd,
                     cmd_u_h, cmd_r_h, f[0], f[1], f[2], f[3], f[4], f[5])
            metrics[L.M_STEPS] += 1.0
            ok = True
            for q in n1:
                if not math.isfinite(q):
                    ok = False
            if not ok:
                status = L.STATUS_NONFINITE
                break
            t_new = t_stop
            timing = L.TIMING_LOCATED
            # the end point's evaluation serves the guards and, if nothing jumps, as the next
            # sub-step's first RK4 stage
            f1 = closed_loop(P, C, t_stop, n1[0], n1[1], n1[2], n1[3], n1[4], n1[5], sigma,
                             s1, s2, e_prev, seg_t, v0, b0, dv, db, cb0, sb0,
                             sampled, hold_u, hold_r, hold_urd, hold_rd, cmd_u_h, cmd_r_h)
            e_cont = f1[14]
            kcb1, ksb1 = known_direction(C, t_stop, seg_t, v0, b0, dv, db, cb0, sb0)
            jump = continuous and jump_pending(C, sigma, s1, s2, n1[0], n1[1], e_cont, f1[15],
                                               kcb1, ksb1)
            if jump:
                if t_stop - ring[ring_pos] >= 1.0:
                    lo = 0.0
                    hi = h
                    while hi - lo > tol:
                        mid = 0.5 * (lo + hi)
                        m = rk4(P, C, t, mid, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev,
                                seg_t, v0, b0, dv, db, cb0, sb0, False, 0.0, 0.0, 0.0, 0.0,
                                0.0, 0.0, f[0], f[1], f[2], f[3], f[4], f[5])
                        kcbm, ksbm = known_direction(C, t + mid, seg_t, v0, b0, dv, db,
                                                     cb0, sb0)
                        if guard_changed(C, sigma, s1, s2, e_prev, m[0], m[1], m[2],
                                         kcbm, ksbm):
                            hi = mid
                        else:
                            lo = mid
                    if hi < h:
                        n1 = rk4(P, C, t, hi, x, y, psi, ur, vr, w, sigma, s1, s2, e_prev,
                                 seg_t, v0, b0, dv, db, cb0, sb0, False, 0.0, 0.0, 0.0, 0.0,
                                 0.0, 0.0, f[0], f[1], f[2], f[3], f[4], f[5])
                        t_new = t + hi
                        kcb1, ksb1 = known_direction(C, t_new, seg_t, v0, b0, dv, db, cb0, sb0)
                    ring[ring_pos] = t_new
                    ring_pos = (ring_pos + 1) % cap
                    metrics[L.M_EVENTS_LOCATED] += 1.0
                else:
                    timing = L.TIMING_STEP_END
                    metrics[L.M_EVENTS_CAPPED] += 1.0
            # advance
            if jump:
                f_ok = False
            else:
                f = f1
            metrics[L.M_TIME_IN_MODE + sigma - 1] += t_new - t
            x_old, y_old, t_old = x, y, t
            x, y, psi, ur, vr, w = n1
            t = t_new
            pos2 = x * x + y * y
            if pos2 > sanity2:
                status = L.STATUS_LEFT_SANITY_RADIUS
                break
            pos = math.sqrt(pos2)
            max_pos = max(max_pos, pos)
            if sampled and D[L.D_ENTERED] == 0.0 and pos2 <= r0 * r0:
                # first true entry: interpolate |r|^2 linearly inside the sub-step
                p_old = x_old * x_old + y_old * y_old
                frac = (p_old - r0 * r0) / (p_old - pos2) if p_old > pos2 else 1.0
                D[L.D_ENTERED] = 1.0
                metrics[L.M_T_ENTRY] = t_old + frac * (t - t_old)
                metrics[L.M_EPS_AFTER_ENTRY] = r0
                metrics[L.M_MIN_ERROR] = r0
            if seg + 1 < n_cur and t >= cur_t[seg + 1] - snap:
                seg += 1
                seg_t, v0, b0, dv, db, cb0, sb0 = schedule_segment(cur_t, cur_v, cur_b, seg,
                                                                   linear)
                kcb1, ksb1 = known_direction(C, t, seg_t, v0, b0, dv, db, cb0, sb0)
                jump = continuous
                f_ok = False
            if jump:
                apply_jump(C, D, t, x, y, psi, kcb1, ksb1, x, y, psi, timing, True, events,
                           hbuf, metrics)
                sigma = int(D[L.D_SIGMA])
                s1 = D[L.D_S1]
                s2 = D[L.D_S2]
                e_prev = D[L.D_E]
            elif continuous:
                e_prev = e_cont
            if D[L.D_ENTERED] > 0.0 and pos > metrics[L.M_EPS_AFTER_ENTRY]:
                metrics[L.M_EPS_AFTER_ENTRY] = pos
            if t >= t1:
                break
        if status != L.STATUS_OK:
            break

    n_h = int(D[L.D_N_H])
    if sigma == 3 and n_h < hbuf.shape[0] and status == L.STATUS_OK:
        hbuf[n_h] = abs(wrap(psi))
        n_h += 1
    if sigma == 3 and status == L.STATUS_OK:
        metrics[L.M_SIGMA3_TOTAL] += 1.0
    metrics[L.M_HEADING_END3_COUNT] = n_h
    metrics[L.M_ERR2_SUM] = err2_sum
    metrics[L.M_ERR2_COUNT] = err2_count
    if err2_count > 0:
        metrics[L.M_RMS_ERROR] = math.sqrt(err2_sum / err2_count)
    metrics[L.M_MIN_ERROR] = min(math.sqrt(min_pos2), metrics[L.M_MIN_ERROR])
    if n_h > 0:
        metrics[L.M_HEADING_END3_MEDIAN] = np.median(hbuf[:n_h])
        metrics[L.M_HEADING_END3_MAX] = np.max(hbuf[:n_h])
    metrics[L.M_FINAL_ERROR] = math.sqrt(x * x + y * y)
    metrics[L.M_PEAK_TAU_U] = peak_u
    metrics[L.M_PEAK_TAU_R] = peak_r
    metrics[L.M_PEAK_TAU_U_CMD] = peak_cu
    metrics[L.M_PEAK_TAU_R_CMD] = peak_cr
    metrics[L.M_STATUS] = status
    metrics[L.M_T_STOP] = t
    metrics[L.M_MAX_POS_ERR] = max_pos
    metrics[L.M_MAX_CURRENT_SPEED] = max_speed
    if C[L.C_KNOWN] < 0.5 and max_speed > C[L.C_VMAX] * (1.0 + 1e-12):
        metrics[L.M_CURRENT_ABOVE_BOUND] = 1.0
    if t > 0.0:
        metrics[L.M_SAT_FRACTION_U] = sat_u / t
        metrics[L.M_SAT_FRACTION_R] = sat_r / t
    return n_samples, int(D[L.D_N_EVENTS])


@njit(cache=True, error_model="numpy", nogil=True)
def simulate_batch(P, C, S, cur_offsets, cur_t, cur_v, cur_b, Y0, noise_offsets, noise,
                   hbuf_len, metrics):
    """Integrate many scenarios (rows of P, C, S, Y0) without logs; fills metrics row by row.

    Current schedules and sensor-noise draws are concatenated: scenario i uses rows
    cur_offsets[i]:cur_offsets[i+1] and noise_offsets[i]:noise_offsets[i+1].
    """
    no_samples = np.empty((0, L.N_LOG))
    no_events = np.empty((0, L.N_EVENT))
    hbuf = np.empty(hbuf_len)
    for i in range(P.shape[0]):
        a = cur_offsets[i]
        b = cur_offsets[i + 1]
        c = noise_offsets[i]
        d = noise_offsets[i + 1]
        simulate_one(P[i], C[i], S[i], cur_t[a:b], cur_v[a:b], cur_b[a:b], Y0[i], noise[c:d],
                     no_samples, no_events, hbuf, metrics[i])
