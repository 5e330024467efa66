"""One-line human descriptions of a scenario's set-up (shared by `run` and `report`)."""

from __future__ import annotations

from dpctl.scenario.models import Scenario


def describe_current(s: Scenario) -> str:
    """What the controller knows and what the current does."""
    c = s.controller
    what = ("known" if c.knows_current else f"unknown (vmax {c.vmax_mps:g} m/s)") + " current"
    cur = s.current
    if cur is None:
        return what + ", calm water"
    what += f", Vc {cur.speed_mps:g} m/s at {cur.direction_deg:g} deg"
    var = cur.variation
    if var.kind == "uniform_deviation":
        what += f" +- {var.half_width_deg:g} deg every {var.hold_s:g} s"
    elif var.kind == "gauss_markov":
        what += " with Gauss-Markov variation"
    elif var.kind == "schedule" and var.schedule is not None:
        n = len(var.schedule.rows or [])
        what += f" then a {var.schedule.interpolation} schedule of {n} rows"
    return what


def describe_options(s: Scenario) -> list[str]:
    """The options beyond the paper that are switched on, e.g. 'sampled control at 20 Hz'."""
    c = s.controller
    out = []
    if c.sample_rate_hz is not None:
        out.append(f"sampled control at {c.sample_rate_hz:g} Hz (switching at sample instants)")
    if s.actuators is not None:
        a = s.actuators
        lim = [f"{n} {v:g}" for n, v in (("|tau_u| <=", a.tau_u_max_n),
                                         ("|tau_r| <=", a.tau_r_max_nm),
                                         ("|dtau_u/dt| <=", a.tau_u_rate_nps),
                                         ("|dtau_r/dt| <=", a.tau_r_rate_nmps)) if v is not None]
        if lim:
            out.append("actuators " + ", ".join(lim))
    if s.sensors is not None:
        out.append(f"sensor noise and bias (seed {s.sensors.seed})")
    if c.model_error_pct is not None:
        errs = [f"{k} {v:+g} %" for k, v in c.model_error_pct.model_dump().items()
                if v is not None]
        if errs:
            out.append("model error " + ", ".join(errs))
    if c.model is not None:
        out.append("controller's own model")
    if c.velocity_feedback != "relative":
        out.append(f"{c.velocity_feedback} velocity feedback")
    return out


def describe(s: Scenario) -> str:
    """Current, knowledge, options and horizon in one line."""
    return "; ".join([describe_current(s), *describe_options(s),
                      f"{s.simulation.duration_s:g} s"])
