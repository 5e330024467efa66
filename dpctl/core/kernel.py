"""The compiled hybrid-system kernel: plant, dipolar field, laws, switching logic, RK4 + events.

Everything here is numba-compiled and takes flat float arrays laid out by `dpctl.core.layout`
(imported as `L`; its integers are compile-time constants). One function, `simulate_one`,
integrates one scenario; `simulate_batch` loops it over many scenarios with logging switched
off, so a sweep row and a single run share every instruction.

Names. The continuous state is `State(x, y, psi, ur, vr, r)`, as in the log: `r` is the yaw
rate (rad/s); the position error |(x, y)| is `pos` / `pos_err` (`rn` inside gamma1). Values
that travel together are named tuples, which numba compiles to plain registers: `Segment` (the
current-schedule segment), `Mode` (the held discrete state), `Hold` (sampled control's
zero-order hold), `Point` (one closed-loop evaluation), `Running` (the per-step metrics, kept
in registers and written to the metrics vector once, at the end).

Integration: fixed-step classical RK4 on the grid t_k = k dt. One grid step is:

    control sample (sampled control only) -> closed-loop evaluation at the start (k1)
    -> running metrics and log row -> RK4 sub-step -> guard check at its end
    -> crossing bisection (if a guard changed) -> jump -> metrics of the accepted sub-step

Continuous-time control (the paper's setting). Inside a (sub-)step the discrete state is frozen:
the mode sigma, the two held sgn() branches of gamma1 and the branch of the wrapped heading
error. At the end of each sub-step the guards are re-tested on the new state; when one has
changed, the crossing is bracketed by bisection on re-integration from the sub-step's start (to
`S_EVENT_TOL` seconds, at most MAX_HALVINGS halvings, never below a few ulps of t), the state is
advanced exactly to the crossing, the jump is applied there and integration goes on to the same
grid point. All guards are re-read at the crossing, so surfaces crossed at one instant are all
handled together.

Sampled control (an option). The controller runs at sample instants j Ts on measurements (truth +
noise + bias); its switching decisions and torques are made there and held (zero-order hold)
while the plant integrates; actuator magnitude and rate limits apply to the held torques. Its
jumps are recorded with timing TIMING_SAMPLE.

numba's API. The kernel uses numba's public `njit` only, with one exception: `to_fixed_tuple`
(``numba.np.unsafe.ndarray``, which numba's documentation does not list; its module calls
itself "internal compiler utilities"). It turns the plant and controller vectors into tuples
of a compile-time length, which the helpers take as plain registers. Passing the arrays
instead (``P = P_arr``, ``C = C_arr``: the same results bit for bit) costs 1.14x the kernel's
time: fig7, 150 calls of each alternated in one thread with `benchmarks/bench_kernel.py`'s
`alternate`, quartiles 1.138x-1.149x (2026-12-22; 1.11x in an earlier A/B of two builds).
`tests/test_cache.py::test_numba_still_provides_to_fixed_tuple` fails when numba drops or
changes it.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit
from numba.np.unsafe.ndarray import to_fixed_tuple

from dpctl.core import layout as L

TWO_PI = 2.0 * math.pi
INV_TWO_PI = 1.0 / TWO_PI
#: the crossing bisection halves its bracket at most this often (2^-64 of a step: far below
#: any tolerance), and never below TOL_ULPS ulps of the time itself
MAX_HALVINGS = 64
TOL_ULPS = 4.0
EPS = 2.220446049250313e-16  # float64 machine epsilon
#: an integer 0 that numba types as int64, not as the literal 0: a counter started at a literal
#: (or a literal argument) makes numba compile the function it is passed to twice, once for
#: Literal[int](0) while it infers the counter's type and once for int64 (3 s for
#: control_sample alone)
ZERO = np.int64(0)

#: how every kernel function is compiled: kept in numba's cache, numpy's error model (a float
#: division by zero gives inf or nan, as in C, rather than raising), and inlined only where
#: LLVM's cost model finds it pays. forceinline is given on every function, because numba
#: otherwise lets a callee inherit it from whichever caller compiles it first
kernel_function = njit(cache=True, error_model="numpy", forceinline=False)
#: the helpers LLVM inlines at every call site (LLVM's ``alwaysinline``): the closed loop and
#: what the main loop runs every sub-step. numba compiles each once, as a function of its own;
#: its ``inline="always"`` would instead type and lower it again at every call site. Not kept
#: in numba's cache: a callee loaded from the cache is linked as machine code, which LLVM
#: cannot inline, and numba reloads one it has just saved when a later caller needs it again
#: (the closed loop, in every cold compile). The JIT's RK4 then called the closed loop four
#: times a sub-step, and ran 1.5x slower than the native module; the cached entry points hold
#: their inlined copies, so nothing is lost
inlined_function = njit(cache=False, error_model="numpy", forceinline=True)
#: the two entry points, which also release the GIL (sweep threads, a responsive main thread)
entry_point = njit(cache=True, error_model="numpy", nogil=True, forceinline=False)
#: lengths of the plant and controller vectors, as compile-time constants
N_PLANT = L.N_PLANT
N_CTRL = L.N_CTRL

#: the continuous state (and its time derivative): position, heading, relative velocities, yaw
#: rate r
State = namedtuple("State", ("x", "y", "psi", "ur", "vr", "r"))
#: one segment of the current schedule: start time, speed, direction, their slopes, and the
#: direction's cos/sin at the start
Segment = namedtuple("Segment", ("t0", "v0", "b0", "dv", "db", "cb0", "sb0"))
#: the held discrete state: mode sigma, gamma1's sgn branches, heading-error branch
Mode = namedtuple("Mode", ("sigma", "s1", "s2", "e"))
#: sampled control's zero-order hold (on = sampled control): applied and commanded torques
Hold = namedtuple("Hold", ("on", "tau_u", "tau_r", "u_rd", "r_d", "tau_u_cmd", "tau_r_cmd"))
#: what the controller knows of the current: speed, cos/sin of its direction (NaN if unknown)
Known = namedtuple("Known", ("v", "cb", "sb"))
#: ground velocities: body frame (u, v) and world frame (xd, yd)
Ground = namedtuple("Ground", ("u", "v", "xd", "yd"))
#: one closed-loop evaluation: the derivative d = State', the torques applied and commanded,
#: the commands u_rd, r_d, ground velocities, heading error e on the held branch, r . h
Point = namedtuple("Point", ("d", "tau_u", "tau_r", "u_rd", "r_d", "u", "v", "tau_u_cmd",
                             "tau_r_cmd", "e", "rh"))
#: the per-step metrics, carried in registers through the loop
Running = namedtuple("Running", (
    "steps", "time_gamma1", "time_gamma2", "time_gamma3", "eps", "max_pos", "peak_u", "peak_r",
    "peak_u_cmd", "peak_r_cmd", "max_speed", "sat_u", "sat_r", "err2_sum", "err2_count",
    "min_pos2"))


@kernel_function
def sgn(a: float) -> float:
    """The paper's sign: +1 for a >= 0, -1 for a < 0."""
    return 1.0 if a >= 0.0 else -1.0


@kernel_function
def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi).

    np.floor stays a float (math.floor would round-trip through int64 in compiled code)."""
    return a - TWO_PI * np.floor((a + math.pi) * INV_TWO_PI)


@kernel_function
def clip(a: float, lo: float, hi: float) -> float:
    return lo if a < lo else (hi if a > hi else a)


@kernel_function
def dipole_direction(x: float, y: float, phi_p: float) -> float:
    """Direction of F(r) = 2 (p.r) r - p (r.r): 2 atan2(y, x) - phi_p (lambda = 2)."""
    return 2.0 * math.atan2(y, x) - phi_p


@kernel_function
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


@kernel_function
def side(C: np.ndarray, x: float, y: float, kcb: float, ksb: float) -> float:
    """Side function s(r): known current r . vhat, unknown current -x. s >= 0 is A / G1."""
    if C[L.C_KNOWN] > 0.5:
        return x * kcb + y * ksb
    return -x


@kernel_function
def region_of(C: np.ndarray, x: float, y: float, kcb: float, ksb: float) -> int:
    """Region code A, B (outside the goal ball) or G1, G2 (inside)."""
    r0 = C[L.C_R0]
    downstream = side(C, x, y, kcb, ksb) >= 0.0
    if x * x + y * y > r0 * r0:
        return L.REGION_A if downstream else L.REGION_B
    return L.REGION_G1 if downstream else L.REGION_G2


@kernel_function
def next_sigma(C: np.ndarray, sigma: int, region: int) -> int:
    """The hysteresis table of docs/model.md section 4, applied until it no longer changes."""
    known = C[L.C_KNOWN] > 0.5
    for _ in range(4):
        new = sigma
        if sigma == L.SIGMA_GAMMA1:
            if region == L.REGION_G1:
                new = L.SIGMA_GAMMA2
            elif region == L.REGION_G2:
                new = L.SIGMA_GAMMA3
        elif sigma == L.SIGMA_GAMMA2:
            if region == L.REGION_A:
                new = L.SIGMA_GAMMA2 if C[L.C_SIGMA2_STAY_IN_A] > 0.5 else L.SIGMA_GAMMA1
            elif region == L.REGION_B:
                new = L.SIGMA_GAMMA3 if known else L.SIGMA_GAMMA1
        else:
            if region == L.REGION_A:
                new = L.SIGMA_GAMMA1
            elif region == L.REGION_B:
                new = L.SIGMA_GAMMA3 if known else L.SIGMA_GAMMA1
        if new == sigma:
            return sigma
        sigma = new
    return sigma


@kernel_function
def heading_error_raw(
    C: np.ndarray, sigma: int, x: float, y: float, psi: float, kcb: float, ksb: float
) -> float:
    """psi minus the active law's heading target (unwrapped)."""
    if sigma == L.SIGMA_GAMMA1:
        _, _, phi_p = dipole_moment(C, kcb, ksb)
        return psi - dipole_direction(x, y, phi_p)
    if sigma == L.SIGMA_GAMMA2 and C[L.C_KNOWN] > 0.5:
        _, _, phi_p = dipole_moment(C, kcb, ksb)
        return psi - phi_p
    return psi


@kernel_function
def continue_branch(raw: float, e_prev: float) -> float:
    """The heading error on the branch held since the last accepted point (continuous in time)."""
    return e_prev + wrap(raw - e_prev)


@kernel_function
def known_current(C: np.ndarray, vc: float, cbc: float, sbc: float) -> Known:
    """What the controller is told of the current: all of it if known, else NaN (never read)."""
    if C[L.C_KNOWN] > 0.5:
        return Known(vc, cbc, sbc)
    return Known(math.nan, math.nan, math.nan)


@inlined_function
def control(
    C: np.ndarray, sigma: int, s1: float, s2: float, e: float, s: State, vel: Ground, kn: Known
) -> tuple[float, float, float, float]:
    """Kinematic law gamma_sigma plus the dynamic level (8)-(9): returns tau_u, tau_r, u_rd, r_d.

    `e` is the active law's heading error (psi minus its target, on the held branch).
    Measured inputs only: the state `s` (pose and relative velocities), the ground velocities
    `vel`. The current enters only through `kn` (`known_current`: NaN unless the scenario gives
    the controller the current).
    """
    known = C[L.C_KNOWN] > 0.5
    vmax = C[L.C_VMAX]
    vn = kn.v if known else vmax
    x = s.x
    y = s.y
    r = s.r
    if sigma == L.SIGMA_GAMMA1:
        k1 = C[L.C_K1]
        k2 = C[L.C_K2]
        rn2 = x * x + y * y
        rn = math.sqrt(rn2)
        inv_rn2 = 1.0 / rn2
        urd = -k1 * s1 * rn - s2 * vn
        rd = -k2 * e
        durd = -k1 * s1 * (x * vel.xd + y * vel.yd) * (rn * inv_rn2)
        theta_dot = (x * vel.yd - y * vel.xd) * inv_rn2
        drd = -k2 * (r - 2.0 * theta_dot)
    elif sigma == L.SIGMA_GAMMA2:
        k = C[L.C_K4]
        if known:
            urd = -C[L.C_K3] * sgn(kn.cb) * vn
        else:
            urd = C[L.C_K3] * vmax
        rd = -k * e
        durd = 0.0
        drd = -k * r
    else:
        if known:
            urd = 0.0
            k = C[L.C_K5]
        else:
            urd = -C[L.C_K3] * vmax
            k = C[L.C_K5] if C[L.C_GAMMA3_USE_K5] > 0.5 else C[L.C_K4]
        rd = -k * e
        durd = 0.0
        drd = -k * r
    fb = int(C[L.C_VEL_FEEDBACK])
    if fb == L.VEL_RELATIVE:
        uf = s.ur
        vf = s.vr
        ut = s.ur
    elif fb == L.VEL_GROUND:
        uf = vel.u
        vf = vel.v
        ut = vel.u
    else:  # the paper's footnote: worst-case relative velocities in (8) only
        uf = abs(vel.u + vmax)
        vf = abs(vel.v + vmax)
        ut = s.ur
    alpha = -C[L.C_KU] * (ut - urd) + durd
    beta = -C[L.C_KR] * (r - rd) + drd
    m11 = C[L.C_M11]
    m22 = C[L.C_M22]
    tau_u = m11 * alpha - m22 * vf * r - C[L.C_XU] * uf - C[L.C_XUU] * abs(uf) * uf
    tau_r = (C[L.C_M33] * beta - (m11 - m22) * uf * vf - C[L.C_NR] * r
             - C[L.C_NRR] * abs(r) * r)
    return tau_u, tau_r, urd, rd


@kernel_function
def plant_accelerations(
    P: np.ndarray, ur: float, vr: float, r: float, tau_u: float, tau_r: float
) -> tuple[float, float, float]:
    """d/dt (u_r, v_r, r) from M nu_r' = f (paper eq. 1; off-diagonal form of Fig. 10)."""
    m11 = P[L.P_M11]
    m22 = P[L.P_M22]
    m23 = P[L.P_M23]
    f1 = (m22 * vr + m23 * r) * r + P[L.P_XU] * ur + P[L.P_XUU] * abs(ur) * ur + tau_u
    f2 = -m11 * ur * r + P[L.P_YV] * vr + P[L.P_YR] * r + P[L.P_YVV] * abs(vr) * vr
    f3 = ((m11 - m22) * ur * vr - m23 * ur * r + P[L.P_NV] * vr + P[L.P_NR] * r
          + P[L.P_NRR] * abs(r) * r + tau_r)
    return (f1 * P[L.P_INV_M11], P[L.P_I22] * f2 - P[L.P_I23] * f3,
            P[L.P_I33] * f3 - P[L.P_I23] * f2)


# --- the current schedule ------------------------------------------------------------------

@kernel_function
def schedule_segment(cur_t, cur_v, cur_b, i: int, linear: bool) -> Segment:
    """Segment i of the current schedule. A linear segment too short for finite slopes (e.g.
    5e-324 s) is taken as a step at its start."""
    dv = 0.0
    db = 0.0
    if linear and i + 1 < cur_t.shape[0]:
        span = cur_t[i + 1] - cur_t[i]
        dv = (cur_v[i + 1] - cur_v[i]) / span
        db = (cur_b[i + 1] - cur_b[i]) / span
        if not (math.isfinite(dv) and math.isfinite(db)):
            dv = 0.0
            db = 0.0
    b0 = cur_b[i]
    return Segment(cur_t[i], cur_v[i], b0, dv, db, math.cos(b0), math.sin(b0))


@kernel_function
def current_at(t: float, seg: Segment) -> tuple[float, float]:
    """True current (speed, direction) at t inside the segment (linear in t)."""
    return seg.v0 + seg.dv * (t - seg.t0), seg.b0 + seg.db * (t - seg.t0)


@kernel_function
def current_vector(t: float, seg: Segment) -> tuple[float, float, float]:
    """True current speed and cos/sin of its direction at t (trig reused when constant)."""
    vc = seg.v0 + seg.dv * (t - seg.t0)
    if seg.db == 0.0:
        return vc, seg.cb0, seg.sb0
    bc = seg.b0 + seg.db * (t - seg.t0)
    return vc, math.cos(bc), math.sin(bc)


@kernel_function
def known_direction(C: np.ndarray, t: float, seg: Segment) -> tuple[float, float]:
    """cos/sin of the current direction if the controller knows it, else NaN."""
    if C[L.C_KNOWN] > 0.5:
        _, cbc, sbc = current_vector(t, seg)
        return cbc, sbc
    return math.nan, math.nan


# --- the continuous flow -------------------------------------------------------------------

@inlined_function
def closed_loop(
    P: np.ndarray, C: np.ndarray, t: float, s: State, mode: Mode, seg: Segment, hold: Hold
) -> Point:
    """Right-hand side of the closed loop at (t, s), with the torques and commands there.

    Continuous control (`hold.on` false): the law on the true state, saturated to the actuator
    limits, with the heading error continued on the branch `mode.e`. Sampled control: the
    torques held since the last control sample.
    """
    vc, cbc, sbc = current_vector(t, seg)
    cpsi = math.cos(s.psi)
    spsi = math.sin(s.psi)
    xd = s.ur * cpsi - s.vr * spsi + vc * cbc
    yd = s.ur * spsi + s.vr * cpsi + vc * sbc
    ug = xd * cpsi + yd * spsi
    vg = -xd * spsi + yd * cpsi
    if hold.on:
        cmd_u = hold.tau_u_cmd
        cmd_r = hold.tau_r_cmd
        tau_u = hold.tau_u
        tau_r = hold.tau_r
        urd = hold.u_rd
        rd = hold.r_d
        e = mode.e
    else:
        kn = known_current(C, vc, cbc, sbc)
        e = continue_branch(heading_error_raw(C, mode.sigma, s.x, s.y, s.psi, kn.cb, kn.sb),
                            mode.e)
        cmd_u, cmd_r, urd, rd = control(C, mode.sigma, mode.s1, mode.s2, e, s,
                                        Ground(ug, vg, xd, yd), kn)
        tau_u = clip(cmd_u, -P[L.P_TAU_U_MAX], P[L.P_TAU_U_MAX])
        tau_r = clip(cmd_r, -P[L.P_TAU_R_MAX], P[L.P_TAU_R_MAX])
    dur, dvr, dr = plant_accelerations(P, s.ur, s.vr, s.r, tau_u, tau_r)
    return Point(State(xd, yd, s.r, dur, dvr, dr), tau_u, tau_r, urd, rd, ug, vg, cmd_u, cmd_r,
                 e, s.x * cpsi + s.y * spsi)


@kernel_function
def moved(s: State, h: float, d: State) -> State:
    """s + h d, component by component."""
    return State(s.x + h * d.x, s.y + h * d.y, s.psi + h * d.psi, s.ur + h * d.ur,
                 s.vr + h * d.vr, s.r + h * d.r)


@inlined_function
def rk4(P, C, t: float, h: float, s: State, mode: Mode, seg: Segment, hold: Hold,
        k1: State) -> State:
    """One classical RK4 step of length h with the discrete state frozen; k1 = s' given.

    The three stages share one call site of the closed loop, which LLVM inlines: fewer copies
    of the closed loop to optimise for the same speed; one site for the end point's evaluation
    too was 3-5 % slower (`benchmarks/bench_kernel_ab.py`)."""
    h2 = 0.5 * h
    a = b = c = d = k1
    for j in range(3):  # stage j starts from s along the previous stage's derivative d
        h_j = h2 if j < 2 else h
        d = closed_loop(P, C, t + h_j, moved(s, h_j, d), mode, seg, hold).d
        if j == 0:
            a = d
        elif j == 1:
            b = d
        else:
            c = d
    h6 = h / 6.0
    return State(
        s.x + h6 * (k1.x + 2.0 * (a.x + b.x) + c.x),
        s.y + h6 * (k1.y + 2.0 * (a.y + b.y) + c.y),
        s.psi + h6 * (k1.psi + 2.0 * (a.psi + b.psi) + c.psi),
        s.ur + h6 * (k1.ur + 2.0 * (a.ur + b.ur) + c.ur),
        s.vr + h6 * (k1.vr + 2.0 * (a.vr + b.vr) + c.vr),
        s.r + h6 * (k1.r + 2.0 * (a.r + b.r) + c.r),
    )


#: the closed loop as a called function: the evaluation after a jump or a control sample
evaluate = kernel_function(closed_loop.py_func)


@kernel_function
def step(P, C, t: float, h: float, t_to: float, s: State, mode: Mode, seg: Segment, hold: Hold,
         k1: State) -> tuple[State, Point]:
    """RK4 from (t, s) over h, and the closed loop at its end t_to (= t + h as the caller rounds
    it): the end point's evaluation serves the guards and, if nothing jumps, as the next step's
    k1. Called by the bisection and after it; the main loop has its own copy (`inline_step`)."""
    end = rk4(P, C, t, h, s, mode, seg, hold, k1)
    return end, closed_loop(P, C, t_to, end, mode, seg, hold)


#: `step` compiled into the main loop, where it runs once per sub-step: a call copies its
#: arguments (P and C are tuples of about 20 floats each) onto the stack every time. About 7 %
#: faster on fig7, for LLVM's optimisation of a second copy of the four evaluations.
inline_step = inlined_function(step.py_func)


@kernel_function
def finite(s: State) -> bool:
    return (math.isfinite(s.x) and math.isfinite(s.y) and math.isfinite(s.psi)
            and math.isfinite(s.ur) and math.isfinite(s.vr) and math.isfinite(s.r))


# --- guards and the crossing bisection -----------------------------------------------------

@kernel_function
def jump_pending(C, mode: Mode, x: float, y: float, e: float, rh: float, kcb: float,
                 ksb: float) -> bool:
    """Has the state crossed a surface the held discrete state depends on? From the point's
    position, its heading error on the held branch `e` and r . [cos psi, sin psi] = `rh`."""
    if e >= math.pi or e < -math.pi:
        return True
    sigma = mode.sigma
    if next_sigma(C, sigma, region_of(C, x, y, kcb, ksb)) != sigma:
        return True
    if sigma == L.SIGMA_GAMMA1:
        if sgn(rh) != mode.s1:
            return True
        px, py, _ = dipole_moment(C, kcb, ksb)
        if sgn(px * x + py * y) != mode.s2:
            return True
    return False


@kernel_function
def locate_crossing(P, C, t: float, h: float, s: State, mode: Mode, seg: Segment,
                    hold: Hold, k1: State, tol: float) -> float:
    """Bracket the first guard change in (t, t + h] by bisection on re-integration from s.

    Returns the bracket's upper end hi (h if the bracket never moved). The bracket is halved
    at most MAX_HALVINGS times, and never below a few ulps of the time itself, whatever `tol`.
    """
    tol = max(tol, TOL_ULPS * EPS * (t + h))
    lo = 0.0
    hi = h
    for _ in range(MAX_HALVINGS):
        if not hi - lo > tol:
            break
        mid = 0.5 * (lo + hi)
        if not (lo < mid < hi):
            break
        m, fm = step(P, C, t, mid, t + mid, s, mode, seg, hold, k1)
        kcb, ksb = known_direction(C, t + mid, seg)
        if jump_pending(C, mode, m.x, m.y, fm.e, fm.rh, kcb, ksb):
            hi = mid
        else:
            lo = mid
    return hi


# --- discrete dynamics ---------------------------------------------------------------------

@kernel_function
def mode_of(D: np.ndarray) -> Mode:
    """The held discrete state as one value."""
    return Mode(int(D[L.D_SIGMA]), D[L.D_S1], D[L.D_S2], D[L.D_E])


@kernel_function
def initial_discrete(C: np.ndarray, s: State, kcb: float, ksb: float) -> np.ndarray:
    """The discrete state at t = 0: sigma = 1 outside B(0, r0), else 3; branches from s."""
    r0 = C[L.C_R0]
    D = np.zeros(L.N_DISC)
    sigma = L.SIGMA_GAMMA1 if s.x * s.x + s.y * s.y > r0 * r0 else L.SIGMA_GAMMA3
    D[L.D_SIGMA] = sigma
    D[L.D_S1] = sgn(s.x * math.cos(s.psi) + s.y * math.sin(s.psi))
    px, py, _ = dipole_moment(C, kcb, ksb)
    D[L.D_S2] = sgn(px * s.x + py * s.y)
    D[L.D_E] = wrap(heading_error_raw(C, sigma, s.x, s.y, s.psi, kcb, ksb))
    D[L.D_T_LAST_SWITCH] = math.nan
    D[L.D_ENTERED] = 0.0 if sigma == L.SIGMA_GAMMA1 else 1.0
    return D


@kernel_function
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
        ev[L.E_TAU_U] = 0.0  # the torques after the jump, filled in by fill_event_torques
        ev[L.E_TAU_R] = 0.0  # if the run goes on to evaluate them
        ev[L.E_TAU_U_CMD] = 0.0
        ev[L.E_TAU_R_CMD] = 0.0
        D[L.D_N_EVENTS] = n + 1
    elif events.shape[0] > 0:  # a full event log (none at all: a sweep row, nothing dropped)
        metrics[L.M_EVENTS_DROPPED] += 1.0


@kernel_function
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
        if continuous and sigma == L.SIGMA_GAMMA1 and D[L.D_ENTERED] == 0.0:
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
        if sigma == L.SIGMA_GAMMA3:
            metrics[L.M_SIGMA3_TOTAL] += 1.0
            if n_h < hbuf.shape[0]:
                hbuf[n_h] = abs(wrap(psi))
                D[L.D_N_H] = n_h + 1
        metrics[L.M_SWITCHES] += 1.0
        metrics[L.M_TRANSITIONS + L.N_MODES * (sigma - L.SIGMA_GAMMA1)
                + new_sigma - L.SIGMA_GAMMA1] += 1.0
        record_event(events, D, metrics, t, L.KIND_MODE, float(sigma), float(new_sigma), reg,
                     x, y, psi, pos, timing)  # floats, as the sign flips' (one compiled copy)
    if new_sigma == L.SIGMA_GAMMA1:
        ns1 = sgn(xm * math.cos(psim) + ym * math.sin(psim))
        px, py, _ = dipole_moment(C, kcb, ksb)
        ns2 = sgn(px * xm + py * ym)
        if sigma == L.SIGMA_GAMMA1:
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


# --- sampled control -----------------------------------------------------------------------

@inlined_function
def measure(S: np.ndarray, noise: np.ndarray, j: int, ch: int, value: float) -> float:
    """Sensor channel `ch` at control sample j: truth + std * N(0, 1) draw + bias."""
    z = noise[j, ch] if j < noise.shape[0] else 0.0
    return value + S[L.S_SENSOR_STD + ch] * z + S[L.S_SENSOR_BIAS + ch]


@kernel_function
def control_sample(P, C, S, t: float, s: State, seg: Segment, noise, j: int, D, hold: Hold,
                   events, hbuf, metrics) -> tuple[Hold, tuple[float, float, float]]:
    """Control sample j at time t: measure, switch (on the measurement), command, limit, hold.

    Returns the new zero-order hold and the measured pose (x, y, psi).
    """
    ts = S[L.S_CONTROL_PERIOD]
    vc, cbc, sbc = current_vector(t, seg)
    cps = math.cos(s.psi)
    sps = math.sin(s.psi)
    xd = s.ur * cps - s.vr * sps + vc * cbc
    yd = s.ur * sps + s.vr * cps + vc * sbc
    m = State(measure(S, noise, j, 0, s.x), measure(S, noise, j, 1, s.y),
              measure(S, noise, j, 2, s.psi), measure(S, noise, j, 3, s.ur),
              measure(S, noise, j, 4, s.vr), measure(S, noise, j, 5, s.r))
    um = measure(S, noise, j, 6, xd * cps + yd * sps)
    vm = measure(S, noise, j, 7, -xd * sps + yd * cps)
    cpm = math.cos(m.psi)
    spm = math.sin(m.psi)
    kcb, ksb = known_direction(C, t, seg)
    apply_jump(C, D, t, m.x, m.y, m.psi, kcb, ksb, s.x, s.y, s.psi, L.TIMING_SAMPLE,
               not hold.on, events, hbuf, metrics)  # hold.on: a runtime False, not a literal
    mode = mode_of(D)
    kv = vc if C[L.C_KNOWN] > 0.5 else math.nan
    cu, cr, urd, rd = control(C, mode.sigma, mode.s1, mode.s2, mode.e, m,
                              Ground(um, vm, um * cpm - vm * spm, um * spm + vm * cpm),
                              Known(kv, kcb, ksb))
    du = P[L.P_TAU_U_RATE] * ts
    dr = P[L.P_TAU_R_RATE] * ts
    tau_u = clip(clip(cu, hold.tau_u - du, hold.tau_u + du), -P[L.P_TAU_U_MAX], P[L.P_TAU_U_MAX])
    tau_r = clip(clip(cr, hold.tau_r - dr, hold.tau_r + dr), -P[L.P_TAU_R_MAX], P[L.P_TAU_R_MAX])
    metrics[L.M_CONTROL_SAMPLES] += 1.0
    return Hold(True, tau_u, tau_r, urd, rd, cu, cr), (m.x, m.y, m.psi)


# --- logging -------------------------------------------------------------------------------

@kernel_function
def log_row(row, t: float, s: State, f: Point, sigma: int, vc: float, bc: float,
            meas: tuple[float, float, float]) -> None:
    """One logged sample (columns `layout.LOG_FIELDS`)."""
    row[L.L_T] = t
    row[L.L_X] = s.x
    row[L.L_Y] = s.y
    row[L.L_PSI] = s.psi
    row[L.L_UR] = s.ur
    row[L.L_VR] = s.vr
    row[L.L_R] = s.r
    row[L.L_U] = f.u
    row[L.L_V] = f.v
    row[L.L_TAU_U] = f.tau_u
    row[L.L_TAU_R] = f.tau_r
    row[L.L_URD] = f.u_rd
    row[L.L_RD] = f.r_d
    row[L.L_SIGMA] = sigma
    row[L.L_POS_ERR] = math.sqrt(s.x * s.x + s.y * s.y)
    row[L.L_CUR_SPEED] = vc
    row[L.L_CUR_DIR] = bc
    row[L.L_TAU_U_CMD] = f.tau_u_cmd
    row[L.L_TAU_R_CMD] = f.tau_r_cmd
    row[L.L_X_MEAS] = meas[0]
    row[L.L_Y_MEAS] = meas[1]
    row[L.L_PSI_MEAS] = meas[2]


@kernel_function
def fill_event_torques(events, first: int, n_events: int, f: Point) -> int:
    """The torques just after the jumps of this instant go into their event rows."""
    n = min(n_events, events.shape[0])
    for i in range(first, n):
        events[i, L.E_TAU_U] = f.tau_u
        events[i, L.E_TAU_R] = f.tau_r
        events[i, L.E_TAU_U_CMD] = f.tau_u_cmd
        events[i, L.E_TAU_R_CMD] = f.tau_r_cmd
    return n


# --- metrics -------------------------------------------------------------------------------

@kernel_function
def at_point(run: Running, f: Point, vc: float, s: State, on_grid: bool,
             entered: bool) -> Running:
    """Running metrics at an accepted point: peaks, current speed, grid-point error sums."""
    p2 = s.x * s.x + s.y * s.y
    min_pos2 = run.min_pos2
    err2_sum = run.err2_sum
    err2_count = run.err2_count
    if on_grid:  # the points a full-rate log holds
        min_pos2 = min(min_pos2, p2)
        if entered:
            err2_sum += p2
            err2_count += 1
    return Running(
        run.steps, run.time_gamma1, run.time_gamma2, run.time_gamma3, run.eps, run.max_pos,
        max(run.peak_u, abs(f.tau_u)), max(run.peak_r, abs(f.tau_r)),
        max(run.peak_u_cmd, abs(f.tau_u_cmd)), max(run.peak_r_cmd, abs(f.tau_r_cmd)),
        max(run.max_speed, abs(vc)), run.sat_u, run.sat_r, err2_sum, err2_count, min_pos2)


@kernel_function
def counted_step(run: Running, f: Point, h: float) -> Running:
    """One more RK4 sub-step of length h from the point f: count and saturated time."""
    sat_u = run.sat_u + h if f.tau_u != f.tau_u_cmd else run.sat_u
    sat_r = run.sat_r + h if f.tau_r != f.tau_r_cmd else run.sat_r
    return Running(
        run.steps + 1, run.time_gamma1, run.time_gamma2, run.time_gamma3, run.eps, run.max_pos,
        run.peak_u, run.peak_r, run.peak_u_cmd, run.peak_r_cmd, run.max_speed, sat_u, sat_r,
        run.err2_sum, run.err2_count, run.min_pos2)


@kernel_function
def accepted_step(run: Running, sigma: int, dt_mode: float, pos: float, was_entered: bool,
                  entered: bool, eps_entry: float) -> Running:
    """An accepted sub-step of dt_mode in mode sigma ending at |r| = pos: time in mode, max |r|
    and max |r| since the first entry (which starts at eps_entry when this step entered)."""
    time_gamma1 = run.time_gamma1 + dt_mode if sigma == L.SIGMA_GAMMA1 else run.time_gamma1
    time_gamma2 = run.time_gamma2 + dt_mode if sigma == L.SIGMA_GAMMA2 else run.time_gamma2
    time_gamma3 = run.time_gamma3 + dt_mode if sigma == L.SIGMA_GAMMA3 else run.time_gamma3
    eps = run.eps
    if entered:
        if not was_entered:
            eps = eps_entry
        if pos > eps:
            eps = pos
    return Running(
        run.steps, time_gamma1, time_gamma2, time_gamma3, eps, max(run.max_pos, pos), run.peak_u,
        run.peak_r, run.peak_u_cmd, run.peak_r_cmd, run.max_speed, run.sat_u, run.sat_r,
        run.err2_sum, run.err2_count, run.min_pos2)


@kernel_function
def sift_down(a, start: int, end: int) -> None:
    root = start
    while 2 * root + 1 <= end:
        child = 2 * root + 1
        if child + 1 <= end and a[child] < a[child + 1]:
            child += 1
        if a[root] < a[child]:
            a[root], a[child] = a[child], a[root]
            root = child
        else:
            return


@kernel_function
def heapsort(a, n: int) -> None:
    """Sort a[:n] ascending in place (the median's; np.median costs seconds of compile)."""
    for start in range((n - 2) // 2, -1, -1):
        sift_down(a, start, n - 1)
    for end in range(n - 1, 0, -1):
        a[0], a[end] = a[end], a[0]
        sift_down(a, ZERO, end - 1)


@kernel_function
def init_metrics(metrics) -> None:
    for i in range(L.N_METRICS):
        metrics[i] = 0.0
    for i in (L.M_T_ENTRY, L.M_EPS_AFTER_ENTRY, L.M_MIN_DWELL, L.M_HEADING_END3_MEDIAN,
              L.M_HEADING_END3_MAX, L.M_RMS_ERROR):
        metrics[i] = math.nan
    metrics[L.M_MIN_ERROR] = math.inf


@kernel_function
def finish_metrics(C, D, metrics, hbuf, run: Running, s: State, sigma: int, t: float,
                   status: int, entered: bool) -> None:
    """Write the running metrics and the end-of-run ones into the metrics vector."""
    n_h = int(D[L.D_N_H])
    if sigma == L.SIGMA_GAMMA3 and status == L.STATUS_OK:
        metrics[L.M_SIGMA3_TOTAL] += 1.0
        if n_h < hbuf.shape[0]:
            hbuf[n_h] = abs(wrap(s.psi))
            n_h += 1
    metrics[L.M_HEADING_END3_COUNT] = n_h
    if n_h > 0:
        heapsort(hbuf, n_h)  # hbuf is scratch
        half = n_h // 2
        if n_h % 2 == 0:
            metrics[L.M_HEADING_END3_MEDIAN] = (hbuf[half - 1] + hbuf[half]) / 2
        else:
            metrics[L.M_HEADING_END3_MEDIAN] = hbuf[half]
        metrics[L.M_HEADING_END3_MAX] = hbuf[n_h - 1]
    if entered:
        metrics[L.M_EPS_AFTER_ENTRY] = run.eps
    metrics[L.M_STEPS] = run.steps
    metrics[L.M_TIME_IN_MODE + L.SIGMA_GAMMA1 - L.SIGMA_GAMMA1] = run.time_gamma1
    metrics[L.M_TIME_IN_MODE + L.SIGMA_GAMMA2 - L.SIGMA_GAMMA1] = run.time_gamma2
    metrics[L.M_TIME_IN_MODE + L.SIGMA_GAMMA3 - L.SIGMA_GAMMA1] = run.time_gamma3
    metrics[L.M_ERR2_SUM] = run.err2_sum
    metrics[L.M_ERR2_COUNT] = run.err2_count
    if run.err2_count > 0:
        metrics[L.M_RMS_ERROR] = math.sqrt(run.err2_sum / run.err2_count)
    metrics[L.M_MIN_ERROR] = min(math.sqrt(run.min_pos2), metrics[L.M_MIN_ERROR])
    metrics[L.M_FINAL_ERROR] = math.sqrt(s.x * s.x + s.y * s.y)
    metrics[L.M_PEAK_TAU_U] = run.peak_u
    metrics[L.M_PEAK_TAU_R] = run.peak_r
    metrics[L.M_PEAK_TAU_U_CMD] = run.peak_u_cmd
    metrics[L.M_PEAK_TAU_R_CMD] = run.peak_r_cmd
    metrics[L.M_STATUS] = status
    metrics[L.M_T_STOP] = t
    metrics[L.M_MAX_POS_ERR] = run.max_pos
    metrics[L.M_MAX_CURRENT_SPEED] = run.max_speed
    if C[L.C_KNOWN] < 0.5 and run.max_speed > C[L.C_VMAX] * (1.0 + 1e-12):
        metrics[L.M_CURRENT_ABOVE_BOUND] = 1.0
    if t > 0.0:
        metrics[L.M_SAT_FRACTION_U] = run.sat_u / t
        metrics[L.M_SAT_FRACTION_R] = run.sat_r / t


# --- the integration loop ------------------------------------------------------------------

@entry_point
def simulate_one(P_arr, C_arr, S, cur_t, cur_v, cur_b, y0, noise, samples, events, hbuf, metrics):
    """Integrate one scenario. Returns (number of logged samples, number of logged events).

    `samples` (rows x N_LOG) and `events` (rows x N_EVENT) may have zero rows (no logging);
    `hbuf` holds |psi| at the end of sigma=3 intervals (its length caps how many are kept);
    `metrics` (N_METRICS) is filled in place. The schedule (cur_t, cur_v, cur_b) gives segment
    start times (cur_t[0] = 0), speeds and directions (rad): piecewise constant, or linear
    between rows when S[S_CURRENT_LINEAR] is 1. `noise` holds standard normal draws, one row of
    N_SENSOR per control sample (sampled control only; zero rows means no noise).
    """
    # the plant and controller vectors as tuples of floats: read in every evaluation, and a
    # tuple passes to the helpers without the reference counting an array costs per call
    P = to_fixed_tuple(P_arr, N_PLANT)
    C = to_fixed_tuple(C_arr, N_CTRL)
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
    snap = 1e-9 * dt  # a time event within snap of the grid point is taken at the grid point
    r0 = C[L.C_R0]
    init_metrics(metrics)
    ring = np.full(cap, -math.inf)  # times of the last `cap` located events (Zeno guard)
    ring_pos = 0

    i_seg = ZERO
    seg = schedule_segment(cur_t, cur_v, cur_b, i_seg, linear)
    s = State(y0[0], y0[1], y0[2], y0[3], y0[4], y0[5])
    kcb, ksb = known_direction(C, 0.0, seg)
    D = initial_discrete(C, s, kcb, ksb)
    mode = mode_of(D)
    entered = D[L.D_ENTERED] > 0.0
    pos = math.sqrt(s.x * s.x + s.y * s.y)
    if entered:
        metrics[L.M_T_ENTRY] = 0.0
        metrics[L.M_MIN_ERROR] = pos
    run = Running(0, 0.0, 0.0, 0.0, pos, pos, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0,
                  math.inf)

    j_sample = ZERO
    next_sample = 0.0 if sampled else math.inf
    hold = Hold(sampled, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    meas = (s.x, s.y, s.psi)  # the controller's last measured pose (sampled control)
    f_ok = False
    ev_filled = ZERO
    n_samples = 0
    status = L.STATUS_OK
    t = 0.0

    for k in range(n_steps + 1):
        t1 = min((k + 1) * dt, t_end)
        last = k == n_steps
        while True:
            if sampled and t >= next_sample - snap and not last:
                hold, meas = control_sample(P, C, S, t, s, seg, noise, j_sample, D, hold,
                                            events, hbuf, metrics)
                mode = mode_of(D)
                j_sample += 1
                next_sample = j_sample * ts
                f_ok = False
            # the sub-step ends at the grid point, or before it at a time event
            t_stop = t1
            if i_seg + 1 < n_cur and cur_t[i_seg + 1] < t_stop - snap:
                t_stop = cur_t[i_seg + 1]
            if next_sample < t_stop - snap:
                t_stop = next_sample
            if not f_ok:
                f = evaluate(P, C, t, s, mode, seg, hold)
                f_ok = True
                ev_filled = fill_event_torques(events, ev_filled, int(D[L.D_N_EVENTS]), f)
            vc, bc = current_at(t, seg)
            on_grid = t == k * dt or (last and t >= t_end)
            run = at_point(run, f, vc, s, on_grid, entered)
            if n_samples < samples.shape[0] and (
                (k % log_every == 0 and t == k * dt) or (last and t >= t_end)
            ):
                log_row(samples[n_samples], t, s, f, mode.sigma, vc, bc,
                        meas if sampled else (s.x, s.y, s.psi))
                n_samples += 1
            if last or t >= t_end:
                break

            # RK4 with the discrete state frozen, and the guards at the end point
            h = t_stop - t
            run = counted_step(run, f, h)
            s_end, f1 = inline_step(P, C, t, h, t_stop, s, mode, seg, hold, f.d)
            if not finite(s_end):
                status = L.STATUS_NONFINITE
                break
            t_new = t_stop
            timing = L.TIMING_LOCATED
            kcb, ksb = known_direction(C, t_stop, seg)
            jump = continuous and jump_pending(C, mode, s_end.x, s_end.y, f1.e, f1.rh, kcb, ksb)
            if jump:
                if t_stop - ring[ring_pos] >= 1.0:
                    hi = locate_crossing(P, C, t, h, s, mode, seg, hold, f.d, tol)
                    if hi < h:
                        s_end, _ = step(P, C, t, hi, t + hi, s, mode, seg, hold, f.d)
                        t_new = t + hi
                        kcb, ksb = known_direction(C, t_new, seg)
                    ring[ring_pos] = t_new
                    ring_pos = (ring_pos + 1) % cap
                    metrics[L.M_EVENTS_LOCATED] += 1.0
                else:
                    timing = L.TIMING_STEP_END
                    metrics[L.M_EVENTS_CAPPED] += 1.0
                f_ok = False
            else:
                f = f1

            # accept the sub-step
            sigma_step = mode.sigma
            dt_step = t_new - t
            s_old = s
            t_old = t
            s = s_end
            t = t_new
            pos2 = s.x * s.x + s.y * s.y
            if pos2 > sanity2:
                # the time in mode counts this sub-step; |r| metrics stop before it
                run = accepted_step(run, sigma_step, dt_step, -math.inf, entered, entered, 0.0)
                status = L.STATUS_LEFT_SANITY_RADIUS
                break
            pos = math.sqrt(pos2)
            eps_entry = pos
            if sampled and D[L.D_ENTERED] == 0.0 and pos2 <= r0 * r0:
                # first true entry: interpolate |r|^2 linearly inside the sub-step
                p_old = s_old.x * s_old.x + s_old.y * s_old.y
                frac = (p_old - r0 * r0) / (p_old - pos2) if p_old > pos2 else 1.0
                D[L.D_ENTERED] = 1.0
                metrics[L.M_T_ENTRY] = t_old + frac * (t - t_old)
                metrics[L.M_MIN_ERROR] = r0
                eps_entry = r0
            if i_seg + 1 < n_cur and t >= cur_t[i_seg + 1] - snap:
                i_seg += 1
                seg = schedule_segment(cur_t, cur_v, cur_b, i_seg, linear)
                kcb, ksb = known_direction(C, t, seg)
                jump = continuous
                f_ok = False
            if jump:
                apply_jump(C, D, t, s.x, s.y, s.psi, kcb, ksb, s.x, s.y, s.psi, timing,
                           continuous, events, hbuf, metrics)
                mode = mode_of(D)
            elif continuous:
                mode = Mode(mode.sigma, mode.s1, mode.s2, f1.e)
            was_entered = entered
            entered = D[L.D_ENTERED] > 0.0
            run = accepted_step(run, sigma_step, dt_step, pos, was_entered, entered, eps_entry)
            if t >= t1:
                break
        if status != L.STATUS_OK:
            break

    finish_metrics(C, D, metrics, hbuf, run, s, mode.sigma, t, status, entered)
    return n_samples, int(D[L.D_N_EVENTS])


@entry_point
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
