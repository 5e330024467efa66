"""Human summaries shared by `dpctl run` and `dpctl report`: a scenario's set-up in a line,
a run's metrics in three, and the whole summary of one run (`summary_lines`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from dpctl import ci
from dpctl.modes import HOLD_HEADING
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


def _num(v: float | None, fmt: str, unit: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if abs(v) >= 1e4:
        fmt = ".4g"
    return f"{v:{fmt}} {unit}"


def metric_lines(m: dict[str, Any], mark: Callable[[str], str] = lambda key: "") -> list[str]:
    """Entry, eps, RMS error, closest approach, switches, dwell, modes, heading, flips and
    peaks; `mark(metric)` may append a qualifier such as ' (lower bound)'."""
    trans = ", ".join(f"{k}: {n}" for k, n in m["transitions"].items()) or "none"
    tim = m["time_in_mode_s"]
    head = m["heading_end_sigma3_median_rad"]
    capped = m.get("events_capped")
    return [
        f"  entry {_num(m['t_entry_s'], '.3f', 's')}{mark('t_entry_s')} | eps after entry "
        f"{_num(m['eps_after_entry_m'], '.4f', 'm')}{mark('eps_after_entry_m')} | rms after "
        f"entry {_num(m.get('rms_error_m'), '.4f', 'm')}{mark('rms_error_m')} | final error "
        f"{_num(m['final_error_m'], '.4f', 'm')} | closest {_num(m.get('min_error_m'), '.4f', 'm')}"
        f"{mark('min_error_m')}",
        f"  switches {m['switches']} ({trans}) | min dwell {_num(m['min_dwell_s'], '.3f', 's')}"
        f" | time in sigma {'/'.join(tim)}: {'/'.join(f'{v:.2f}' for v in tim.values())} s",
        f"  heading at end of sigma={HOLD_HEADING} (median of {m['sigma3_intervals']}) "
        f"{_num(None if head is None else math.degrees(head), '.3g', 'deg')} | sgn flips "
        f"{m['sgn_flips']} | peak tau_u {_num(m['peak_tau_u'], '.3g', 'N')}{mark('peak_tau_u')}"
        f", tau_r {_num(m['peak_tau_r'], '.3g', 'N m')}{mark('peak_tau_r')}"
        + ("" if capped is None else f" | events capped {capped}"),
    ]


def summary_lines(result: Any) -> list[str]:
    """What `dpctl run` prints for one finished run (a `dpctl.run.RunResult`): the set-up,
    the metrics, a line per criterion, notes, the log, and the verdict."""
    s = result.scenario
    v = result.verdict
    lines = [f"{s.name}  ({result.file or '<inline>'}; {describe(s)})",
             *metric_lines(result.trajectory.metrics)]
    for c in v.criteria:
        lines.append(f"  {'PASS' if c.passed else 'FAIL'} {c.name:<16} {c.message} | "
                     f"{ci.margin_text(c)}")
    lines += [f"  note: {n}" for n in v.notes]
    if result.log is not None:
        lines.append(f"  log: {result.log}")
    lines.append(f"{'PASS' if v.passed else 'FAIL'} {s.name} {ci.verdict_margin_text(v)}")
    return lines
