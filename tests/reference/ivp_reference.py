"""Independent reference implementation of the Panagou-Kyriakopoulos hybrid DP controller.

Written straight from the model document (docs/model.md) with plain math/numpy/scipy; it does NOT
import anything from ``dpctl`` (it exists to cross-check it).

Public entry point::

    reference_simulate(cfg: dict) -> dict

Method: event-located restarts.  The continuous closed loop (x, y, psi, u_r, v_r, w) is integrated
with scipy's DOP853 while the discrete state (sigma, the held sgn() values s1, s2 of gamma1, the
branch of the wrapped heading error, the active current segment) is frozen.  Every surface that can
change the discrete state (or the right-hand side) in the current discrete state is a terminal
event; at each event the region is recomputed, the switching table is applied (cascading), the sgn
branches are re-read and the heading error is re-wrapped, then the integration restarts.

A seventh state ``ebr`` tracks the (unwrapped, continuous) heading error inside a segment; it is
only used to select the 2*pi branch, the error itself is always evaluated algebraically as
``e = ebr + wrap(raw - ebr)`` (raw = psi - target), so it is exact and continuous in a segment.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

PI = math.pi
TWO_PI = 2.0 * math.pi

# tolerance below which a surface value is treated as "on the surface" at a restart and its side is
# decided by the sign of its time derivative (i.e. the side the trajectory is moving into).
_SURF_TOL = 1e-11
_MAX_EVENTS = 2000


def _sgn(a: float) -> float:
    return 1.0 if a >= 0.0 else -1.0


def _wrap(a):
    """wrap to [-pi, pi); works for floats and numpy arrays."""
    return (a + PI) % TWO_PI - PI


_MATH = SimpleNamespace(sqrt=math.sqrt, sin=math.sin, cos=math.cos, atan2=math.atan2)
_NP = SimpleNamespace(sqrt=np.sqrt, sin=np.sin, cos=np.cos, atan2=np.arctan2)


# ----------------------------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------------------------

_DEFAULTS = dict(
    m23=0.0, Yr=0.0, Nv=0.0,
    sigma2_in_A="gamma1", gamma3_unknown_gain="k4", velocity_feedback="relative",
    psi0=0.0, nu_r0=None, known=True, vmax=0.0,
)


def _params(cfg: dict) -> SimpleNamespace:
    c = dict(_DEFAULTS)
    c.update(cfg)
    P = SimpleNamespace(**c)
    # controller model defaults to the plant's diagonal part when not given
    for ck, pk in (("cm11", "m11"), ("cm22", "m22"), ("cm33", "m33"), ("cXu", "Xu"),
                   ("cXuu", "Xuu"), ("cNr", "Nr"), ("cNrr", "Nrr")):
        if not hasattr(P, ck):
            setattr(P, ck, c[pk])
    if P.velocity_feedback != "relative":
        raise NotImplementedError("only velocity_feedback='relative' is implemented")
    if P.sigma2_in_A not in ("gamma1", "stay"):
        raise ValueError("sigma2_in_A must be 'gamma1' or 'stay'")
    if P.gamma3_unknown_gain not in ("k4", "k5"):
        raise ValueError("gamma3_unknown_gain must be 'k4' or 'k5'")
    P.known = bool(P.known)
    P.cur_t = [float(v) for v in P.cur_t]
    P.cur_speed = [float(v) for v in P.cur_speed]
    P.cur_dir = [float(v) for v in P.cur_dir]
    if not (len(P.cur_t) == len(P.cur_speed) == len(P.cur_dir)) or P.cur_t[0] != 0.0:
        raise ValueError("current schedule: equal lengths, cur_t[0] == 0.0")
    # 2x2 inverse of the sway/yaw block of M (plant)
    det = P.m22 * P.m33 - P.m23 * P.m23
    P._i22, P._i23, P._i33 = P.m33 / det, -P.m23 / det, P.m22 / det
    P.k3u_gain = P.k4 if P.gamma3_unknown_gain == "k4" else P.k5
    return P


class _Disc:
    """Frozen discrete state for one integration segment (plus derived constants)."""

    __slots__ = ("sigma", "s1", "s2", "seg", "Vc", "cb", "sb", "vhx", "vhy", "px", "py",
                 "phi_p", "Vn", "sgncb")

    def __init__(self, P, seg, sigma, s1=1.0, s2=1.0):
        self.sigma, self.s1, self.s2, self.seg = sigma, s1, s2, seg
        beta = P.cur_dir[seg]
        self.Vc = P.cur_speed[seg]
        self.cb, self.sb = math.cos(beta), math.sin(beta)
        self.vhx, self.vhy = self.cb, self.sb
        self.sgncb = _sgn(self.cb)
        if P.known:
            self.px, self.py = self.sgncb * self.cb, self.sgncb * self.sb
            self.phi_p = math.atan2(self.py, self.px)
            self.Vn = self.Vc
        else:
            self.px, self.py, self.phi_p, self.Vn = 1.0, 0.0, 0.0, P.vmax


# ----------------------------------------------------------------------------------------------
# closed loop
# ----------------------------------------------------------------------------------------------

def _closed_loop(X, D: _Disc, P, xp):
    """Everything at state X under discrete state D.  xp: _MATH (scalars) or _NP (arrays).

    returns (xd, yd, w, urd_dot..., see below)
    """
    x, y, psi, ur, vr, w, ebr = X[0], X[1], X[2], X[3], X[4], X[5], X[6]
    c, s = xp.cos(psi), xp.sin(psi)
    # true ground velocity (true current of the active segment)
    xd = ur * c - vr * s + D.Vc * D.cb
    yd = ur * s + vr * c + D.Vc * D.sb
    sig = D.sigma
    if sig == 1:
        rn2 = x * x + y * y
        rn = xp.sqrt(rn2)
        raw = psi - 2.0 * xp.atan2(y, x) + D.phi_p          # psi - phi(x, y)
        e = ebr + _wrap(raw - ebr)
        thd = (x * yd - y * xd) / rn2                         # theta'
        urd = -P.k1 * D.s1 * rn - D.s2 * D.Vn
        urd_dot = -P.k1 * D.s1 * (x * xd + y * yd) / rn
        edot = w - 2.0 * thd
        wd = -P.k2 * e
        wd_dot = -P.k2 * edot
    else:
        if P.known:
            if sig == 2:
                urd, target, k = -P.k3 * D.sgncb * D.Vn, D.phi_p, P.k4
            else:
                urd, target, k = 0.0, 0.0, P.k5
        else:
            if sig == 2:
                urd, target, k = P.k3 * P.vmax, 0.0, P.k4
            else:
                urd, target, k = -P.k3 * P.vmax, 0.0, P.k3u_gain
        e = ebr + _wrap(psi - target - ebr)
        edot = w
        wd = -k * e
        urd_dot = 0.0
        wd_dot = -k * w
    alpha = -P.ku * (ur - urd) + urd_dot
    beta = -P.kr * (w - wd) + wd_dot
    # feedback linearisation (8) with the controller's (diagonal) model; misprint fixed: u_r v_r
    tau_u = P.cm11 * alpha - P.cm22 * vr * w - P.cXu * ur - P.cXuu * abs(ur) * ur
    tau_r = P.cm33 * beta - (P.cm11 - P.cm22) * ur * vr - P.cNr * w - P.cNrr * abs(w) * w
    # plant (full off-diagonal model of section 1): M nu' = f
    f1 = (P.m22 * vr + P.m23 * w) * w + P.Xu * ur + P.Xuu * abs(ur) * ur + tau_u
    f2 = -P.m11 * ur * w + P.Yv * vr + P.Yr * w + P.Yvv * abs(vr) * vr
    f3 = ((P.m11 - P.m22) * ur * vr - P.m23 * ur * w + P.Nv * vr + P.Nr * w
          + P.Nrr * abs(w) * w + tau_r)
    urdot = f1 / P.m11
    vrdot = P._i22 * f2 + P._i23 * f3
    wdot = P._i23 * f2 + P._i33 * f3
    return dict(xd=xd, yd=yd, urdot=urdot, vrdot=vrdot, wdot=wdot, edot=edot, e=e,
                urd=urd, wd=wd, urd_dot=urd_dot, wd_dot=wd_dot, tau_u=tau_u, tau_r=tau_r)


def _rhs_factory(D, P):
    def rhs(t, X):
        o = _closed_loop(X, D, P, _MATH)
        return [o["xd"], o["yd"], X[5], o["urdot"], o["vrdot"], o["wdot"], o["edot"]]
    return rhs


# ----------------------------------------------------------------------------------------------
# surfaces
# ----------------------------------------------------------------------------------------------

def _ground_vel(X, D):
    c, s = math.cos(X[2]), math.sin(X[2])
    return (X[3] * c - X[4] * s + D.Vc * D.cb, X[3] * s + X[4] * c + D.Vc * D.sb)


def _side_val(X, D, P):
    """side function s(r): known r.vhat, unknown -(p.r) = -x."""
    if P.known:
        return X[0] * D.vhx + X[1] * D.vhy
    return -X[0]


def _surfaces(X, D, P):
    """(value, time derivative) of every state surface at X (dynamics of segment D.seg)."""
    x, y, psi, w = X[0], X[1], X[2], X[5]
    xd, yd = _ground_vel(X, D)
    c, s = math.cos(psi), math.sin(psi)
    ball = (x * x + y * y - P.r0 * P.r0, 2.0 * (x * xd + y * yd))
    side = (x * D.vhx + y * D.vhy, xd * D.vhx + yd * D.vhy) if P.known else (-x, -xd)
    g1 = (x * c + y * s, xd * c + yd * s + w * (-x * s + y * c))       # r.[cos psi, sin psi]
    g2 = (D.px * x + D.py * y, D.px * xd + D.py * yd)                   # p.r
    return dict(ball=ball, side=side, g1=g1, g2=g2)


def _eff_sign(vd):
    """Side of a surface just after the current instant (sgn(0) = +1)."""
    v, d = vd
    if abs(v) > _SURF_TOL or d == 0.0:
        return _sgn(v)
    return _sgn(d)


def _table(sigma, inside, side_pos, P):
    """Switching table of spec section 3. inside: q in G; side_pos: s(r) >= 0 (A / G1)."""
    if sigma == 1:
        if not inside:
            return 1
        return 2 if side_pos else 3
    if inside:
        return sigma
    if not side_pos:                      # B
        return 3 if P.known else 1
    # A
    if sigma == 2 and P.sigma2_in_A == "stay":
        return 2
    return 1


def _make_events(D, P, inside, side_pos):
    evs = []

    def ev_ball(t, X):
        return X[0] * X[0] + X[1] * X[1] - P.r0 * P.r0
    ev_ball.terminal = True
    ev_ball.direction = 1.0 if inside else -1.0
    ev_ball.kind = "ball_in" if not inside else "ball_out"
    evs.append(ev_ball)

    # side function matters only if the table gives different results on the two sides
    if _table(D.sigma, inside, True, P) != _table(D.sigma, inside, False, P):
        def ev_side(t, X):
            return _side_val(X, D, P)
        ev_side.terminal = True
        ev_side.direction = -1.0 if side_pos else 1.0
        ev_side.kind = "side"
        evs.append(ev_side)

    if D.sigma == 1:
        def ev_g1(t, X):
            return X[0] * math.cos(X[2]) + X[1] * math.sin(X[2])
        ev_g1.terminal = True
        ev_g1.direction = -1.0 if D.s1 > 0 else 1.0

        def ev_g2(t, X):
            return D.px * X[0] + D.py * X[1]
        ev_g2.terminal = True
        ev_g2.direction = -1.0 if D.s2 > 0 else 1.0
        ev_g1.kind, ev_g2.kind = "sgn1", "sgn2"
        evs += [ev_g1, ev_g2]

    def _err(X):
        if D.sigma == 1:
            raw = X[2] - 2.0 * math.atan2(X[1], X[0]) + D.phi_p
        else:
            raw = X[2] - _target(D, P)
        return X[6] + _wrap(raw - X[6])

    def ev_eplus(t, X):
        return _err(X) - PI
    ev_eplus.terminal = True
    ev_eplus.direction = 1.0

    def ev_eminus(t, X):
        return _err(X) + PI
    ev_eminus.terminal = True
    ev_eminus.direction = -1.0
    ev_eplus.kind, ev_eminus.kind = "wrap+", "wrap-"
    evs += [ev_eplus, ev_eminus]
    return evs


def _shifted(ev, t0, X0, delta=1e-14):
    """Make an event function strictly on its 'from' side at the segment start.

    scipy locates a root in [t_old, t_new] whenever g changes sign (g <= 0 <= g_new for an upward
    event).  If g(t0) is exactly 0 (we restart ON the surface we just crossed, or a grazing one),
    a quick in-and-out within the first step would be reported at t0 itself (brentq returns the
    endpoint) and the real crossing would be lost.  The restart logic already decided on which side
    the trajectory is (by the sign of the derivative); here the event is offset by at most
    |g(t0)| + delta so that it starts strictly on the side it is meant to leave.
    """
    d = ev.direction
    g0 = ev(t0, X0)
    if -d * g0 >= delta:
        return ev
    c = g0 + d * delta

    def ev2(t, X):
        return ev(t, X) - c
    ev2.terminal, ev2.direction, ev2.kind = ev.terminal, ev.direction, ev.kind
    return ev2


def _target(D, P):
    if D.sigma == 1:
        raise AssertionError
    if P.known and D.sigma == 2:
        return D.phi_p
    return 0.0


def _rewrap(X, D, P):
    """Wrapped heading error for the law of D at X, with the +-pi tie broken by its motion."""
    if D.sigma == 1:
        raw = X[2] - 2.0 * math.atan2(X[1], X[0]) + D.phi_p
        xd, yd = _ground_vel(X, D)
        rn2 = X[0] ** 2 + X[1] ** 2
        edot = X[5] - 2.0 * (X[0] * yd - X[1] * xd) / rn2
    else:
        raw = X[2] - _target(D, P)
        edot = X[5]
    e = _wrap(raw)
    if PI - abs(e) < 1e-11:
        if e > 0 and edot > 0:
            e -= TWO_PI
        elif e < 0 and edot < 0:
            e += TWO_PI
    return e


# ----------------------------------------------------------------------------------------------
# main
# ----------------------------------------------------------------------------------------------

def reference_simulate(cfg: dict) -> dict:
    """Simulate the hybrid closed loop; see module docstring and the brief for cfg keys.

    Extra cfg keys (optional): rtol (1e-10), atol (1e-12), max_step (5e-3), grid_dt (1e-3),
    record (False; if True the result carries "segments" and "trajectory").
    """
    P = _params(cfg)
    rtol = float(cfg.get("rtol", 1e-10))
    atol = float(cfg.get("atol", 1e-12))
    max_step = float(cfg.get("max_step", 5e-3))
    grid_dt = float(cfg.get("grid_dt", 1e-3))
    T = float(P.duration)
    breaks = P.cur_t[1:] + [math.inf]

    # initial state
    seg = 0
    beta0, Vc0 = P.cur_dir[0], P.cur_speed[0]
    if P.nu_r0 is None:
        nu0 = (-Vc0 * math.cos(beta0 - P.psi0), -Vc0 * math.sin(beta0 - P.psi0), 0.0)
    else:
        nu0 = tuple(float(v) for v in P.nu_r0)
    X = np.array([P.x0, P.y0, P.psi0, nu0[0], nu0[1], nu0[2], 0.0], dtype=float)

    t = 0.0
    inside0 = math.hypot(P.x0, P.y0) <= P.r0
    sigma = 3 if inside0 else 1
    t_entry = 0.0 if inside0 else None
    switches = []
    sgn_flips = 0
    time_in_mode = {1: 0.0, 2: 0.0, 3: 0.0}
    segments = []           # (t0, t1, D, sol)
    n_events = 0            # restarts (surface events + schedule breakpoints)
    n_surface_events = 0
    event_log = []          # (t, kind) of every restart
    aborted = False
    prev = None             # previous _Disc (None at t = 0)
    prev_inside = inside0

    while True:
        # ---------------- discrete update at time t (also initialisation) ----------------
        while seg + 1 < len(P.cur_t) and t >= P.cur_t[seg + 1] - 1e-12:
            seg += 1
        Dtmp = _Disc(P, seg, sigma)
        surf = _surfaces(X, Dtmp, P)
        # G is closed (|r| <= r0): exactly on the sphere with no radial motion counts as inside
        inside = _eff_sign(surf["ball"]) < 0 or surf["ball"] == (0.0, 0.0)
        side_pos = _eff_sign(surf["side"]) > 0
        if prev is not None and inside and not prev_inside and t_entry is None:
            t_entry = t
        for _ in range(6):                 # cascade
            new = _table(sigma, inside, side_pos, P)
            if new == sigma:
                break
            switches.append((t, sigma, new))
            sigma = new
        s1n = _eff_sign(surf["g1"])
        s2n = _eff_sign(surf["g2"])
        if sigma == 1 and prev is not None and prev.sigma == 1:
            sgn_flips += int(s1n != prev.s1) + int(s2n != prev.s2)
        D = _Disc(P, seg, sigma, s1n, s2n)
        X[6] = _rewrap(X, D, P)
        prev, prev_inside = D, inside

        if t >= T - 1e-13:
            break
        if n_events > _MAX_EVENTS:
            aborted = True
            break

        # ---------------- continuous flow -------------------------------------------------
        t1 = min(T, breaks[seg])
        if t1 - t <= 1e-13:            # degenerate (event on a breakpoint / the end)
            t = t1
            if t1 < T:
                n_events += 1
            continue
        evs = [_shifted(ev, t, X) for ev in _make_events(D, P, inside, side_pos)]
        sol = solve_ivp(_rhs_factory(D, P), (t, t1), X, method="DOP853", rtol=rtol, atol=atol,
                        max_step=max_step, events=evs, dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t={t}: {sol.message}")
        tn = float(sol.t[-1])
        segments.append((t, tn, D, sol.sol))
        time_in_mode[sigma] += tn - t
        X = sol.y[:, -1].copy()
        if sol.status == 1:
            n_surface_events += 1
            n_events += 1
            kinds = [ev.kind for ev, te in zip(evs, sol.t_events, strict=True)
                     if te.size and abs(te[-1] - tn) <= 1e-12 * max(1.0, tn)]
            event_log.append((tn, "+".join(kinds) if kinds else "?"))
        elif tn < T - 1e-13:
            n_events += 1           # schedule breakpoint
            event_log.append((tn, "break"))
        t = tn if sol.status == 1 else t1

    # ---------------- post-processing on the grid ------------------------------------------
    n_grid = int(math.floor(t / grid_dt + 1e-9))
    tg = np.arange(n_grid + 1) * grid_dt
    starts = np.array([s[0] for s in segments]) if segments else np.zeros(0)
    rmax_after = -math.inf
    rmax_loc = None
    peak_u = peak_r = 0.0
    peak_u_sup = peak_r_sup = 0.0
    traj = None
    if cfg.get("record"):
        traj = {k: [] for k in ("t", "X", "sigma", "urd", "wd", "tau_u", "tau_r")}
    if segments:
        idx = np.searchsorted(starts, tg, side="right") - 1
        idx = np.clip(idx, 0, len(segments) - 1)
        for i, (ta, tb, D, dsol) in enumerate(segments):
            sel = tg[idx == i]
            sel = sel[(sel >= ta - 1e-12) & (sel <= tb + 1e-12)]
            tt = np.concatenate([sel, [ta, tb]])      # grid points + the segment ends
            Y = dsol(np.clip(tt, ta, tb))
            o = _closed_loop(Y, D, P, _NP)
            tu = np.broadcast_to(o["tau_u"], tt.shape)
            tr = np.broadcast_to(o["tau_r"], tt.shape)
            ng = sel.size
            if ng:
                peak_u = max(peak_u, float(np.max(np.abs(tu[:ng]))))
                peak_r = max(peak_r, float(np.max(np.abs(tr[:ng]))))
            peak_u_sup = max(peak_u_sup, float(np.max(np.abs(tu))))
            peak_r_sup = max(peak_r_sup, float(np.max(np.abs(tr))))
            if t_entry is not None and tb >= t_entry:
                rr = np.hypot(Y[0], Y[1])
                m = tt >= t_entry - 1e-12
                if np.any(m):
                    j = int(np.argmax(np.where(m, rr, -np.inf)))
                    if rr[j] > rmax_after:
                        rmax_after, rmax_loc = float(rr[j]), (i, float(tt[j]))
            if traj is not None and ng:
                traj["t"].append(sel)
                traj["X"].append(Y[:, :ng])
                traj["sigma"].append(np.full(ng, D.sigma))
                traj["urd"].append(np.broadcast_to(o["urd"], tt.shape)[:ng])
                traj["wd"].append(np.broadcast_to(o["wd"], tt.shape)[:ng])
                traj["tau_u"].append(tu[:ng])
                traj["tau_r"].append(tr[:ng])
        # refine the max of |r| between grid points
        if rmax_loc is not None:
            i, tj = rmax_loc
            ta, tb, D, dsol = segments[i]
            lo, hi = max(ta, t_entry, tj - grid_dt), min(tb, tj + grid_dt)
            if hi > lo:
                res = minimize_scalar(lambda s: -math.hypot(*dsol(s)[:2]), bounds=(lo, hi),
                                      method="bounded", options={"xatol": 1e-9})
                rmax_after = max(rmax_after, -float(res.fun))

    out = dict(
        t_entry=t_entry,
        eps_after_entry=(rmax_after if t_entry is not None else None),
        final_error=float(math.hypot(X[0], X[1])),
        switches=switches,
        sgn_flips=sgn_flips,
        time_in_mode=time_in_mode,
        peak_tau_u=peak_u,
        peak_tau_r=peak_r,
        n_events=n_events,
        aborted=aborted,
        # extras
        n_surface_events=n_surface_events,
        event_log=event_log,
        peak_tau_u_sup=peak_u_sup,
        peak_tau_r_sup=peak_r_sup,
        t_end=t,
        final_state=[float(v) for v in X[:6]],
        final_sigma=sigma,
    )
    if traj is not None:
        out["segments"] = [dict(t0=a, t1=b, sigma=D.sigma, s1=D.s1, s2=D.s2, seg=D.seg, sol=s)
                           for (a, b, D, s) in segments]
        out["trajectory"] = {k: (np.concatenate(v, axis=-1) if v else np.zeros(0))
                             for k, v in traj.items()}
        out["_params"] = P
    return out


def reference_controls(result: dict, k: int, t):
    """Controls of recorded segment k (result from cfg['record']=True) at time(s) t.

    Returns dict with X (7 x n), urd, wd, tau_u, tau_r, urd_dot, wd_dot, e, ... evaluated with the
    discrete state active in that segment.
    """
    segd = result["segments"][k]
    P = result["_params"]
    D = _Disc(P, segd["seg"], segd["sigma"], segd["s1"], segd["s2"])
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    Y = segd["sol"](tt)
    o = _closed_loop(Y, D, P, _NP)
    o = {kk: np.broadcast_to(v, tt.shape) for kk, v in o.items()}
    o["X"] = Y
    return o
