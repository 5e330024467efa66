"""The laws, the field and the switching table against hand-worked cases from docs/model.md."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dpctl.core import kernel as K
from dpctl.core import layout as L
from dpctl.pack import pack
from dpctl.scenario.loader import load_scenario, scenario_from_text

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"

finite = st.floats(-5, 5, allow_nan=False, allow_infinity=False)


def ctrl(known: bool, **over: float) -> np.ndarray:
    s = load_scenario(PAPER / ("fig6.yaml" if known else "fig7.yaml"))
    c = pack(s).controller.copy()
    for k, v in over.items():
        c[getattr(L, k)] = v
    return c


def test_sgn_and_wrap() -> None:
    assert K.sgn(0.0) == 1.0 and K.sgn(-1e-300) == -1.0 and K.sgn(3.0) == 1.0
    assert K.wrap(math.pi) == pytest.approx(-math.pi)
    assert K.wrap(-math.pi) == pytest.approx(-math.pi)
    assert K.wrap(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert K.wrap(-7.0) == pytest.approx(-7.0 + 2 * math.pi)


def test_wrap_is_bit_identical_to_the_integer_floor_formula() -> None:
    """The compiled wrap (a float floor) gives the very bits of Python's math.floor formula."""
    rng = np.random.default_rng(7)
    angles = np.concatenate([rng.uniform(-50.0, 50.0, 2000), rng.uniform(-1e12, 1e12, 200),
                             np.array([-math.pi, math.pi, 0.0, -0.0, 3 * math.pi, 1e-300])])
    for a in angles:
        a = float(a)
        ref = a - K.TWO_PI * math.floor((a + math.pi) * K.INV_TWO_PI)
        assert np.float64(K.wrap(a)).tobytes() == np.float64(ref).tobytes(), a


@settings(max_examples=200, deadline=None)
@given(finite, finite, st.floats(-math.pi / 2, math.pi / 2))
def test_dipole_direction_is_the_field_direction(x: float, y: float, phi_p: float) -> None:
    if x * x + y * y < 1e-6:
        return
    p = np.array([math.cos(phi_p), math.sin(phi_p)])
    r = np.array([x, y])
    F = 2.0 * (p @ r) * r - p * (r @ r)  # eq. (2), lambda = 2
    expected = math.atan2(F[1], F[0])
    got = K.dipole_direction(x, y, phi_p)
    assert abs(K.wrap(got - expected)) < 1e-9


def test_dipole_moment_known_current_points_downstream_half_plane() -> None:
    c = ctrl(True)
    for beta_deg in (-30, 30, 160, 200, 90, -90):
        b = math.radians(beta_deg)
        px, py, phi_p = K.dipole_moment(c, math.cos(b), math.sin(b))
        assert px >= 0  # p = sgn(cos beta) vhat, so phi_p in [-pi/2, pi/2]
        assert abs(abs(px * math.cos(b) + py * math.sin(b)) - 1.0) < 1e-12
        assert -math.pi / 2 <= phi_p <= math.pi / 2
    assert K.dipole_moment(ctrl(False), math.nan, math.nan) == (1.0, 0.0, 0.0)


# docs/model.md section 4, transcribed by hand: (sigma before, region) -> sigma after
TABLE_KNOWN = {
    (1, "A"): 1, (1, "B"): 1, (1, "G1"): 2, (1, "G2"): 3,
    (2, "G1"): 2, (2, "G2"): 2, (2, "B"): 3, (2, "A"): 1,
    (3, "G1"): 3, (3, "G2"): 3, (3, "B"): 3, (3, "A"): 1,
}
TABLE_UNKNOWN = {**TABLE_KNOWN, (2, "B"): 1, (3, "B"): 1}


@pytest.mark.parametrize("known", [True, False])
@pytest.mark.parametrize("stay", [False, True])
def test_switching_table(known: bool, stay: bool) -> None:
    c = ctrl(known, C_SIGMA2_STAY_IN_A=1.0 if stay else 0.0)
    table = dict(TABLE_KNOWN if known else TABLE_UNKNOWN)
    if stay:
        table[(2, "A")] = 2
    for (before, region), after in table.items():
        got = K.next_sigma(c, before, L.REGION_NAMES.index(region))
        assert got == after, (before, region, known, stay)


def test_regions_known_and_unknown() -> None:
    c = ctrl(True)
    b = math.radians(160)
    cb, sb = math.cos(b), math.sin(b)
    # downstream = along vhat
    assert L.REGION_NAMES[K.region_of(c, 1.0 * cb, 1.0 * sb, cb, sb)] == "A"
    assert L.REGION_NAMES[K.region_of(c, -1.0 * cb, -1.0 * sb, cb, sb)] == "B"
    assert L.REGION_NAMES[K.region_of(c, 0.1 * cb, 0.1 * sb, cb, sb)] == "G1"
    assert L.REGION_NAMES[K.region_of(c, -0.1 * cb, -0.1 * sb, cb, sb)] == "G2"
    cu = ctrl(False)  # unknown: s = -x
    assert L.REGION_NAMES[K.region_of(cu, -1.0, 0.0, math.nan, math.nan)] == "A"
    assert L.REGION_NAMES[K.region_of(cu, 1.0, 0.0, math.nan, math.nan)] == "B"
    assert L.REGION_NAMES[K.region_of(cu, 0.0, 0.05, math.nan, math.nan)] == "G1"  # s = 0
    assert L.REGION_NAMES[K.region_of(cu, 0.01, 0.0, math.nan, math.nan)] == "G2"


def call_control(c, sigma, s1, s2, state, ground, kv=math.nan, kb=math.nan):
    x, y, psi, ur, vr, w = state
    xd, yd = ground
    ug = xd * math.cos(psi) + yd * math.sin(psi)
    vg = -xd * math.sin(psi) + yd * math.cos(psi)
    e0 = K.wrap(K.heading_error_raw(c, sigma, x, y, psi, math.cos(kb), math.sin(kb)))
    return K.control(c, sigma, s1, s2, e0, K.State(x, y, psi, ur, vr, w),
                     K.Ground(ug, vg, xd, yd), K.Known(kv, math.cos(kb), math.sin(kb)))


def test_gamma1_hand_worked() -> None:
    c = ctrl(False)  # unknown current: p = [1, 0], Vn = vmax = 0.1; k1 = 0.2, k2 = 4
    state = (-0.6, 0.8, 0.3, 0.0, 0.0, 0.0)  # |r| = 1
    s1 = K.sgn(-0.6 * math.cos(0.3) + 0.8 * math.sin(0.3))
    s2 = K.sgn(-0.6)
    _, _, urd, wd = call_control(c, 1, s1, s2, state, (0.0, 0.0))
    assert urd == pytest.approx(-0.2 * s1 * 1.0 - s2 * 0.1)
    phi = 2 * math.atan2(0.8, -0.6)  # phi_p = 0
    assert wd == pytest.approx(-4.0 * K.wrap(0.3 - phi))


def test_gamma2_gamma3_hand_worked() -> None:
    b = math.radians(160)
    ck = ctrl(True)  # known: k3 = 2, k4 = k5 = 4, Vn = Vc = 0.1
    st_ = (0.05, 0.02, 0.7, 0.0, 0.0, 0.0)
    _, _, urd, wd = call_control(ck, 2, 1, 1, st_, (0.0, 0.0), kv=0.1, kb=b)
    phi_p = math.atan2(-math.sin(b), -math.cos(b))  # sgn(cos 160 deg) = -1
    assert urd == pytest.approx(-2.0 * (-1.0) * 0.1)
    assert wd == pytest.approx(-4.0 * K.wrap(0.7 - phi_p))
    _, _, urd, wd = call_control(ck, 3, 1, 1, st_, (0.0, 0.0), kv=0.1, kb=b)
    assert urd == 0.0 and wd == pytest.approx(-4.0 * 0.7)
    cu = ctrl(False, C_K4=3.0, C_K5=7.0)
    _, _, urd, wd = call_control(cu, 2, 1, 1, st_, (0.0, 0.0))
    assert urd == pytest.approx(2.0 * 0.1) and wd == pytest.approx(-3.0 * 0.7)
    _, _, urd, wd = call_control(cu, 3, 1, 1, st_, (0.0, 0.0))
    assert urd == pytest.approx(-2.0 * 0.1) and wd == pytest.approx(-3.0 * 0.7)  # printed k4
    cu5 = ctrl(False, C_K4=3.0, C_K5=7.0, C_GAMMA3_USE_K5=1.0)
    _, _, _, wd = call_control(cu5, 3, 1, 1, st_, (0.0, 0.0))
    assert wd == pytest.approx(-7.0 * 0.7)


def test_heading_error_is_wrapped_near_pi() -> None:
    c = ctrl(False)
    _, _, _, wd = call_control(c, 3, 1, 1, (0.0, 0.0, math.pi - 1e-3 + 2 * math.pi, 0, 0, 0),
                               (0.0, 0.0))
    assert wd == pytest.approx(-4.0 * (math.pi - 1e-3))
    _, _, _, wd = call_control(c, 3, 1, 1, (0.0, 0.0, math.pi + 1e-3, 0, 0, 0), (0.0, 0.0))
    assert wd == pytest.approx(-4.0 * (-math.pi + 1e-3))


@settings(max_examples=150, deadline=None)
@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(-6, 6), st.floats(-0.5, 0.5),
       st.floats(-0.2, 0.2), st.floats(-2, 2), st.sampled_from([1, 2, 3]),
       st.floats(0, 2 * math.pi), st.booleans())
def test_feedback_linearisation_and_feedforward(x, y, psi, ur, vr, w, sigma, beta, known):
    """With the controller's model = the plant, d/dt(u_r - u_rd) = -ku (u_r - u_rd) and
    d/dt(r - r_d) = -kr (r - r_d); the analytic feedforward equals the derivative along the flow.
    """
    if x * x + y * y < 0.05:
        return
    P = pack(load_scenario(PAPER / "fig7.yaml")).plant.copy()
    c = ctrl(known)
    vc = 0.1
    s1 = K.sgn(x * math.cos(psi) + y * math.sin(psi))
    px, py, _ = K.dipole_moment(c, math.cos(beta), math.sin(beta)) if known else (1, 0, 0)
    s2 = K.sgn(px * x + py * y)
    kcb, ksb = (math.cos(beta), math.sin(beta))
    e0 = K.wrap(K.heading_error_raw(c, sigma, x, y, psi, kcb, ksb))
    mode = K.Mode(sigma, s1, s2, e0)
    seg = K.Segment(0.0, vc, beta, 0.0, 0.0, kcb, ksb)
    hold = K.Hold(False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    out = K.closed_loop(P, c, 0.0, K.State(x, y, psi, ur, vr, w), mode, seg, hold)
    xd, yd, psid, urdot, vrdot, wdot = out.d
    urd, wd = out.u_rd, out.r_d
    # d/dt of the commands along the flow, by central differences (sgn branches held)
    h = 1e-6

    def cmd(sign: float) -> tuple[float, float]:
        q = (x + sign * h * xd, y + sign * h * yd, psi + sign * h * psid, ur + sign * h * urdot,
             vr + sign * h * vrdot, w + sign * h * wdot)
        o = K.closed_loop(P, c, 0.0, K.State(*q), mode, seg, hold)
        return o.u_rd, o.r_d

    (u_p, r_p), (u_m, r_m) = cmd(1.0), cmd(-1.0)
    durd = (u_p - u_m) / (2 * h)
    dwd = (r_p - r_m) / (2 * h)
    ku, kr = c[L.C_KU], c[L.C_KR]
    assert urdot - durd == pytest.approx(-ku * (ur - urd), abs=1e-5)
    assert wdot - dwd == pytest.approx(-kr * (w - wd), abs=1e-4)


def test_unknown_current_controller_never_reads_the_current() -> None:
    """Structural: in unknown mode the packed controller inputs and the commands do not depend
    on the true current, and NaN in the current slots cannot leak into the commands."""
    base = (PAPER / "fig7.yaml").read_text()
    a = scenario_from_text(base)
    b = scenario_from_text(base.replace("direction_deg: 160", "direction_deg: 20")
                           .replace("speed_mps: 0.1", "speed_mps: 0.07"))
    pa, pb = pack(a), pack(b)
    assert pa.controller.tobytes() == pb.controller.tobytes()
    assert not np.array_equal(pa.current_direction, pb.current_direction)
    c = pa.controller
    state = (0.4, -0.3, 1.1, 0.12, -0.03, 0.2)
    for sigma in (1, 2, 3):
        outs = [call_control(c, sigma, 1.0, -1.0, state, (0.05, 0.02), kv=kv, kb=kb)
                for kv, kb in ((math.nan, math.nan), (0.1, 0.3), (5.0, -2.0))]
        assert all(np.isfinite(outs[0]))
        assert outs[0] == outs[1] == outs[2]


def test_known_current_commands_do_depend_on_the_current() -> None:
    c = ctrl(True)
    state = (0.05, 0.02, 0.3, 0.0, 0.0, 0.0)
    o1 = call_control(c, 2, 1, 1, state, (0.0, 0.0), kv=0.1, kb=0.3)
    o2 = call_control(c, 2, 1, 1, state, (0.0, 0.0), kv=0.1, kb=2.0)
    assert o1 != o2


@pytest.mark.parametrize("mode", [L.VEL_RELATIVE, L.VEL_GROUND, L.VEL_WORST_CASE])
def test_velocity_feedback_options_hand_worked(mode: int) -> None:
    c = ctrl(False, C_VEL_FEEDBACK=float(mode))
    x, y, psi, ur, vr, w, ug, vg = 0.05, 0.02, 0.3, 0.11, -0.04, 0.2, 0.07, 0.03
    e = K.wrap(psi)
    tau_u, tau_r, urd, wd = K.control(c, 3, 1.0, 1.0, e, K.State(x, y, psi, ur, vr, w),
                                      K.Ground(ug, vg, 0.0, 0.0),
                                      K.Known(math.nan, math.nan, math.nan))
    m11, m22, m33 = c[L.C_M11], c[L.C_M22], c[L.C_M33]
    Xu, Xuu, Nr, Nrr = c[L.C_XU], c[L.C_XUU], c[L.C_NR], c[L.C_NRR]
    vmax = c[L.C_VMAX]
    # (8) compensation velocities, and the velocity in (9)'s tracking error
    uf, vf, ut = {L.VEL_RELATIVE: (ur, vr, ur), L.VEL_GROUND: (ug, vg, ug),
                  L.VEL_WORST_CASE: (abs(ug + vmax), abs(vg + vmax), ur)}[mode]
    alpha = -c[L.C_KU] * (ut - urd)
    beta = -c[L.C_KR] * (w - wd) - c[L.C_K4] * w
    assert tau_u == pytest.approx(m11 * alpha - m22 * vf * w - Xu * uf - Xuu * abs(uf) * uf)
    assert tau_r == pytest.approx(m33 * beta - (m11 - m22) * uf * vf - Nr * w - Nrr * abs(w) * w)
