"""Self-checks of the independent reference integrator (tests/reference/ivp_reference.py).

(a) feedback linearisation + analytic feedforward: inside a sigma=1 segment with no event,
    d/dt(u_r - u_rd) = -ku (u_r - u_rd) and d/dt(w - w_d) = -kr (w - w_d)
    (finite differences on the dense output; exact for the diagonal plant = controller model).
(b) the known-current Fig. 4 case enters B(0, r0) before 20 s.
"""

import math

import numpy as np
import pytest

from .ivp_reference import reference_controls, reference_simulate
from .run_paper_cases import paper_cases


@pytest.fixture(scope="module")
def fig4():
    cfg = dict(paper_cases()["fig4"], record=True)
    return cfg, reference_simulate(cfg)


def test_tracking_error_dynamics_sigma1(fig4):
    cfg, res = fig4
    # the longest sigma=1 segment that lasts at least 0.5 s
    segs = [(k, s) for k, s in enumerate(res["segments"])
            if s["sigma"] == 1 and s["t1"] - s["t0"] > 0.5]
    assert segs, "no long sigma=1 segment"
    k, s = max(segs, key=lambda ks: ks[1]["t1"] - ks[1]["t0"])
    h = 1e-5
    tc = np.linspace(s["t0"] + 0.02, min(s["t0"] + 0.6, s["t1"] - 0.02), 60)
    op, om, o0 = (reference_controls(res, k, tc + h), reference_controls(res, k, tc - h),
                  reference_controls(res, k, tc))
    du = o0["X"][3] - o0["urd"]
    du_fd = ((op["X"][3] - op["urd"]) - (om["X"][3] - om["urd"])) / (2 * h)
    dw = o0["X"][5] - o0["wd"]
    dw_fd = ((op["X"][5] - op["wd"]) - (om["X"][5] - om["wd"])) / (2 * h)
    su, sw = np.max(np.abs(cfg["ku"] * du)), np.max(np.abs(cfg["kr"] * dw))
    assert su > 1e-3 and sw > 1e-3, "tracking errors too small for a meaningful check"
    np.testing.assert_allclose(du_fd, -cfg["ku"] * du, rtol=0, atol=1e-5 * su + 1e-9)
    np.testing.assert_allclose(dw_fd, -cfg["kr"] * dw, rtol=0, atol=1e-5 * sw + 1e-9)
    # and the closed-form solution over the segment: u_r - u_rd decays as exp(-ku t)
    ratio = du[-1] / du[0]
    assert math.isclose(ratio, math.exp(-cfg["ku"] * (tc[-1] - tc[0])), rel_tol=1e-6)


def test_fig4_enters_ball(fig4):
    _, res = fig4
    assert not res["aborted"]
    assert res["t_entry"] is not None and 0.0 < res["t_entry"] < 20.0
    assert res["eps_after_entry"] >= 0.15
    assert abs(sum(res["time_in_mode"].values()) - 20.0) < 1e-9


def test_initially_at_rest_over_ground(fig4):
    """x'(0) = y'(0) = 0 from finite differences of the dense position (plant kinematics + IC)."""
    _, res = fig4
    h = 1e-6
    X1, X0 = res["segments"][0]["sol"](h), res["segments"][0]["sol"](0.0)
    assert abs(X1[0] - X0[0]) / h < 1e-5 and abs(X1[1] - X0[1]) / h < 1e-5
