"""The pass/fail criteria, each defined once.

Everything that names a criterion reads `CRITERIA`: the scenario model (the fields of
`criteria:` are built from it, `dpctl.scenario.models.Criteria`), the verdict
(`dpctl.verdict.evaluate`), the JUnit / JSON / GitHub output (`dpctl.ci`), the report and its
recompute from a log (`dpctl.report`), and the sweep's Parquet columns (`pass_<name>`,
`margin_<name>`). Adding a criterion on an existing metric is one `Criterion` entry here, then
`dpctl schema --write schemas`. A name missing from the table fails loudly (`get`).

Margins
-------
Every criterion result carries a signed margin in the criterion's own unit, positive when it
passes: ``limit - value`` for an upper bound, ``value - limit`` for a lower one; and a normalised
margin, ``margin / limit`` (``margin / 1 unit`` for a zero limit). A run's margin is the smallest
normalised margin of its criteria. Where the value is missing the margin is still defined,
finite, and it still moves with the run, so that a search can climb towards failure:

- ``enter_within_s`` when the vehicle never enters B(0, r0), with limit L, horizon T, closest
  approach d = ``min_error_m`` (min |r| over t = 0 and the grid points; ``final_error_m`` from a
  kernel without it) and step dt::

      margin_s = min(L - T - L * max(d - r0, 0) / r0, -dt)

  It equals ``L - T`` (what entering at the horizon would give) as d comes down to r0, and
  decreases as the vehicle stays further away.
- a criterion judged after entry (``after_entry``: ``eps_m``, ``heading_tol_deg``,
  ``rms_error_m``) when the vehicle never enters: ``limit * (normalised entry margin)``, the
  same badness in its own unit.
- ``heading_tol_deg`` with no sigma=3 interval after entry: ``-limit`` (normalised -1).
- ``min_dwell_s`` with fewer than two switches (it passes): the dwell counts as the horizon T.
- ``finite``: a yes/no criterion. Held: ``+T`` (normalised +1); diverged at t_stop:
  ``min(t_stop - T, -dt)``.
- a failed criterion whose margin would not be negative or not finite (e.g. ``eps_m`` or a peak
  torque of a diverged run): ``limit * (normalised finite margin)`` when the run diverged, else
  ``-limit``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from dpctl.scenario.models import Scenario

Relation = Literal["upper", "lower"]


@dataclass(frozen=True)
class Criterion:
    """One pass/fail criterion.

    Parameters
    ----------
    name
        Key under `criteria:` in a scenario and the name in every output.
    metric
        Key of the metric it judges (`dpctl.simulate.metrics_from_vector`).
    unit
        Unit of its value and limit (and of its margin).
    relation
        ``"upper"``: passes when value <= limit; ``"lower"``: when value >= limit.
    description
        The scenario field's documentation (ends up in the JSON Schema).
    message, message_none
        Templates of the verdict's sentence when the value is known / missing; ``{value}``,
        ``{limit}``, ``{unit}``, ``{r0_m}`` and every metric key are available.
    recompute
        How `dpctl report` gets the value back from a log.
    default
        The scenario field's default (None: not checked unless set).
    optional
        True: null in the scenario disables it (no result at all).
    domain
        ``"positive"`` or ``"non_negative"``: what the scenario field accepts.
    metric_to_unit
        Factor from the metric's unit to the criterion's (rad to deg for the heading).
    none_passes
        A missing value passes (nothing to judge) instead of failing.
    after_entry
        Judged after the first entry into B(0, r0): a missing value of a run that never
        entered takes the entry margin.
    requires_finite
        Fails whenever the run diverged.
    yaml_keys
        Further `criteria:` keys that set it (an error on it points there too).
    in_scenario
        False for criteria without a scenario field (``finite``).
    message_failed
        Template used instead of `message` when it fails.
    limit_of
        Its limit for a scenario (default: the scenario field of the same name).
    margin_of
        Its margin for a scenario and metrics, where the generic rule does not fit.
    holds_of
        Whether it passes, from the metrics, where comparing value and limit does not fit.
    """

    name: str
    metric: str
    unit: str
    relation: Relation
    description: str
    message: str
    message_none: str
    recompute: str
    default: float | None = None
    optional: bool = True
    domain: Literal["positive", "non_negative"] = "positive"
    metric_to_unit: float = 1.0
    none_passes: bool = False
    after_entry: bool = False
    requires_finite: bool = False
    yaml_keys: tuple[str, ...] = ()
    in_scenario: bool = True
    message_failed: str | None = None
    limit_of: Callable[[Scenario], float | None] | None = None
    margin_of: Callable[[Scenario, Mapping[str, Any]], float] | None = None
    holds_of: Callable[[Mapping[str, Any]], bool] | None = None

    @property
    def symbol(self) -> str:
        """``<=`` or ``>=``: how the value must compare with the limit."""
        return "<=" if self.relation == "upper" else ">="

    def limit(self, scenario: Scenario) -> float | None:
        """The limit this scenario sets (None: not judged)."""
        if self.limit_of is not None:
            return self.limit_of(scenario)
        lim = getattr(scenario.criteria, self.name)
        return None if lim is None else float(lim)

    def value(self, metrics: Mapping[str, Any]) -> float | None:
        """The judged value, in the criterion's unit (None when the metric has none)."""
        v = metrics.get(self.metric)
        return None if v is None else float(v) * self.metric_to_unit

    def raw_margin(self, value: float, limit: float) -> float:
        """limit - value (upper bound) or value - limit (lower bound)."""
        return limit - value if self.relation == "upper" else value - limit

    def holds(self, value: float, limit: float) -> bool:
        return value <= limit if self.relation == "upper" else value >= limit


def _duration(s: Scenario) -> float:
    return float(s.simulation.duration_s)


# -- margins of missing values (see the module docstring) --------------------------------------

def _finite_or(v: Any, fallback: float) -> float:
    if v is None:
        return fallback
    f = float(v)
    return f if math.isfinite(f) else fallback


def closest_approach_m(scenario: Scenario, metrics: Mapping[str, Any]) -> float:
    """min |r| of the run: `min_error_m`, else the final error (older kernels), else the sanity
    radius (nothing finite to go by)."""
    far = float(scenario.simulation.sanity_radius_m)
    d = metrics.get("min_error_m")
    if d is None:
        d = metrics.get("final_error_m")
    return _finite_or(d, far)


def entry_margin_s(scenario: Scenario, metrics: Mapping[str, Any]) -> float:
    """Margin of `enter_within_s`, also when the vehicle never entered.

    Parameters
    ----------
    scenario
        Sets the limit L, the horizon T, the step dt and r0.
    metrics
        The run's named metrics (`t_entry_s`, `min_error_m` or `final_error_m`).

    Returns
    -------
    float
        ``L - t_entry`` in seconds; when never entered ``min(L - T - L * max(d - r0, 0) / r0,
        -dt)`` with d the closest approach: finite, negative, decreasing as d grows.
    """
    limit = float(scenario.enter_within_s)
    t_entry = metrics.get("t_entry_s")
    if t_entry is not None:
        return limit - float(t_entry)
    r0 = float(scenario.controller.r0_m)
    excess = max(closest_approach_m(scenario, metrics) - r0, 0.0)
    dt = float(scenario.simulation.dt_s)
    return min(limit - _duration(scenario) - limit * excess / r0, -dt)


def finite_margin_s(scenario: Scenario, metrics: Mapping[str, Any]) -> float:
    """Margin of `finite`.

    Parameters
    ----------
    scenario
        Sets the horizon T and the step dt.
    metrics
        The run's named metrics (`diverged`, `t_stop_s`).

    Returns
    -------
    float
        T when the run held; ``min(t_stop - T, -dt)`` (negative) when it diverged.
    """
    horizon = _duration(scenario)
    if not metrics.get("diverged"):
        return horizon
    t_stop = _finite_or(metrics.get("t_stop_s"), 0.0)
    return min(t_stop - horizon, -float(scenario.simulation.dt_s))


def normalised(margin: float, limit: float) -> float:
    """margin / limit (a zero limit normalises by one unit)."""
    return margin / limit if limit != 0 else margin


CRITERIA: tuple[Criterion, ...] = (
    Criterion(
        "finite", "t_stop_s", "s", "lower",
        description="the run stays finite and inside simulation.sanity_radius_m",
        message="the run stayed finite and inside the sanity radius",
        message_failed="diverged ({status}) at t = {t_stop_s:.4g} s",
        message_none="no stop time",
        recompute="exact: the last logged sample is at the horizon, or the run stopped",
        optional=False, in_scenario=False, requires_finite=True, limit_of=_duration,
        margin_of=finite_margin_s, holds_of=lambda m: not m["diverged"],
    ),
    Criterion(
        "enter_within_s", "t_entry_s", "s", "upper",
        description="first entry into B(0, r0) by this time, s (default: the duration)",
        message="entered B(0, r0) at {value:.4g} s (limit {limit:g} s)",
        message_none="never entered B(0, r0 = {r0_m:g} m) (final error {final_error_m:.4g} m)",
        recompute="exact from the first mode switch (continuous control); interpolated "
                  "between samples (sampled control)",
        optional=False, limit_of=lambda s: float(s.enter_within_s), margin_of=entry_margin_s,
    ),
    Criterion(
        "eps_m", "eps_after_entry_m", "m", "upper",
        description="after first entry, |r| <= eps_m at every step, m "
                    "(default: eps = r0 + r_eps_m)",
        message="max |r| after entry {value:.4g} m (limit eps = {limit:g} m)",
        message_none="never entered, so never held inside eps",
        recompute="lower bound from samples and events (exact at full rate)",
        optional=False, after_entry=True, requires_finite=True, yaml_keys=("r_eps_m",),
        limit_of=lambda s: float(s.eps_m),
    ),
    Criterion(
        "heading_tol_deg", "heading_end_sigma3_median_rad", "deg", "upper",
        description="median |psi| at the end of sigma=3 intervals at most this, deg "
                    "(not checked by default)",
        message="median |psi| at the end of sigma=3 intervals {value:.4g} deg "
                "(limit {limit:g} deg)",
        message_none="no sigma=3 interval, so the heading was never regulated",
        recompute="exact from the mode switches leaving sigma=3 and the last sample",
        metric_to_unit=180.0 / math.pi, after_entry=True,
    ),
    Criterion(
        "rms_error_m", "rms_error_m", "m", "upper",
        description="RMS of |r| over the grid points after first entry at most this, m "
                    "(station-keeping accuracy; not checked by default)",
        message="RMS |r| after entry {value:.4g} m (limit {limit:g} m)",
        message_none="never entered, so no RMS error after entry",
        recompute="exact from a full-rate log (every grid point after entry); an estimate "
                  "from a decimated one",
        after_entry=True, requires_finite=True,
    ),
    Criterion(
        "min_dwell_s", "min_dwell_s", "s", "lower",
        description="no interval between two switches shorter than this, s "
                    "(chattering guard; null disables)",
        message="shortest dwell between switches {value:.4g} s (limit {limit:g} s)",
        message_none="fewer than two switches: no dwell to judge",
        recompute="exact from the mode switches",
        default=0.01, domain="non_negative", none_passes=True,
    ),
    Criterion(
        "max_tau_u", "peak_tau_u", "N", "upper",
        description="peak |tau_u| at most this, N",
        message="peak |tau_u| {value:.4g} N (limit {limit:g} N)",
        message_none="no surge force", recompute="lower bound from samples and events "
                                                 "(exact at full rate)",
    ),
    Criterion(
        "max_tau_r", "peak_tau_r", "N m", "upper",
        description="peak |tau_r| at most this, N m",
        message="peak |tau_r| {value:.4g} N m (limit {limit:g} N m)",
        message_none="no yaw moment", recompute="lower bound from samples and events "
                                                "(exact at full rate)",
    ),
)

BY_NAME: dict[str, Criterion] = {c.name: c for c in CRITERIA}
#: criteria with a field under `criteria:` in a scenario
SCENARIO_CRITERIA: tuple[Criterion, ...] = tuple(c for c in CRITERIA if c.in_scenario)
NAMES: tuple[str, ...] = tuple(c.name for c in CRITERIA)


def get(name: str) -> Criterion:
    """The criterion of this name; KeyError naming the table if there is none."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise KeyError(f"criterion {name!r} is not defined in dpctl.criteria.CRITERIA "
                       f"(known: {', '.join(NAMES)}); add a Criterion entry there") from None
