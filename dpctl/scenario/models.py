"""Pydantic models of a scenario file (degrees here, radians everywhere else); unknown keys are
refused, and the field descriptions are the format's reference in the JSON Schema."""

from __future__ import annotations

import functools
import math
import typing
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any, Literal, Optional

from pydantic import (
    BaseModel,
    Field,
    PrivateAttr,
    ValidationError,
    create_model,
    model_validator,
)
from pydantic_core import ErrorDetails, InitErrorDetails, PydanticCustomError, PydanticUndefined

from dpctl.criteria import SCENARIO_CRITERIA
from dpctl.scenario.options import (
    Actuators,
    GaussMarkov,
    ModelErrorPct,
    Schedule,
    Sensors,
)
from dpctl.scenario.types import (
    INT_MAX,
    Closed,
    FileName,
    Finite,
    Int,
    NonNegative,
    NonPositive,
    Positive,
)

Loc = tuple[str | int, ...]

#: pydantic error type of the cross-field rules below (the loader shows their message as is)
RULE_ERROR = "dpctl_rule"


# -- cross-field rules: static methods `_rule_*` yielding (loc relative to the model, message);
# they also run, best effort, on the raw input when other fields failed (every problem at once)

class UnusableValueError(Exception):
    """A rule met a value it cannot judge (missing, malformed, or itself in error)."""


def num(v: Any) -> float:
    """A clean finite number for a rule, or UnusableValueError."""
    if isinstance(v, bool) or not isinstance(v, int | float | str):
        raise UnusableValueError
    try:
        f = float(v)
    except ValueError:
        raise UnusableValueError from None
    if not math.isfinite(f):
        raise UnusableValueError
    return f


def flag(v: Any) -> bool:
    if not isinstance(v, bool):
        raise UnusableValueError
    return v


def first_model(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model class inside an annotation (e.g. `Current | None`), if any."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = first_model(arg)
        if found is not None:
            return found
    return None


class RawView:
    """Attribute access to raw (unvalidated) input, with the model's defaults filled in."""

    def __init__(self, cls: type[BaseModel], data: dict[str, Any], bad: set[Loc], here: Loc = ()):
        self._cls, self._data, self._bad, self._here = cls, data, bad, here

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        loc = (*self._here, name)
        if any(loc[:i] in self._bad for i in range(len(loc) + 1)):
            raise UnusableValueError
        info = self._cls.model_fields.get(name)
        if info is None:
            raise AttributeError(name)
        if name in self._data:
            raw = self._data[name]
        else:
            raw = info.get_default(call_default_factory=True)
            if raw is PydanticUndefined:
                raise UnusableValueError
        sub = first_model(info.annotation)
        if sub is not None and isinstance(raw, dict):
            return RawView(sub, raw, self._bad, loc)
        if sub is not None and raw is not None and not isinstance(raw, BaseModel):
            raise UnusableValueError
        return raw


@functools.cache
def _rules(cls: type[BaseModel]) -> list[Callable[[Any], Iterable[tuple[Loc, str]]]]:
    return [getattr(cls, n) for n in dir(cls) if n.startswith("_rule_")]


def _run_rules(cls: type[BaseModel], view: Any) -> list[tuple[Loc, str]]:
    out: list[tuple[Loc, str]] = []
    for rule in _rules(cls):
        try:
            out.extend(rule(view))
        except UnusableValueError:
            continue
    return out


def clean_loc(loc: Iterable[Any]) -> Loc:
    """Drop pydantic's union-branch tags (e.g. 'function-after[...]') from an error location."""
    return tuple(p for p in loc if isinstance(p, int) or "[" not in str(p))


def _rebuild(err: ErrorDetails) -> InitErrorDetails:
    """An ErrorDetails of a caught ValidationError as InitErrorDetails to raise again."""
    d: Any = {"type": err["type"], "loc": err["loc"], "input": err.get("input")}
    if "ctx" in err:
        d["ctx"] = err["ctx"]
    try:
        ValidationError.from_exception_data("check", [d])
    except Exception:  # a custom error type pydantic-core does not know: keep its message
        d = {"type": PydanticCustomError(err["type"], "{msg}", {"msg": err["msg"]}),
             "loc": err["loc"], "input": err.get("input")}
    return d


def _rule_error(loc: Loc, msg: str, data: Any) -> InitErrorDetails:
    return {"type": PydanticCustomError(RULE_ERROR, "{msg}", {"msg": msg}), "loc": loc,
            "input": data}


class Strict(Closed):
    @model_validator(mode="wrap")
    @classmethod
    def _apply_rules(cls, data: Any, handler: Any) -> Any:
        try:
            obj = handler(data)
        except ValidationError as exc:
            if not isinstance(data, dict) or not _rules(cls):
                raise
            errors = exc.errors(include_url=False)
            bad = {clean_loc(e["loc"]) for e in errors}
            extra = _run_rules(cls, RawView(cls, data, bad))
            if not extra:
                raise
            raise ValidationError.from_exception_data(cls.__name__, [
                *(_rebuild(e) for e in errors), *(_rule_error(lc, m, data) for lc, m in extra)
            ]) from None
        extra = _run_rules(cls, obj)
        if extra:
            raise ValidationError.from_exception_data(
                cls.__name__, [_rule_error(lc, m, data) for lc, m in extra])
        return obj


class Vehicle(Strict):
    """The true vehicle (plant). Defaults are the paper's (Sec. 6, SI units)."""

    m11: Positive = Field(5.5404, description="surge inertia incl. added mass, kg")
    m22: Positive = Field(9.6572, description="sway inertia incl. added mass, kg")
    m33: Positive = Field(0.0574, description="yaw inertia incl. added mass, kg m^2")
    m23: Finite = Field(0.0, description="sway-yaw inertia coupling m23 = m32 (Fig. 10: 0.3943)")
    Xu: NonPositive = Field(-2.3015, description="linear surge drag, kg/s")
    Xuu: NonPositive = Field(-8.2845, description="quadratic surge drag, kg/m")
    Yv: NonPositive = Field(-8.0149, description="linear sway drag, kg/s")
    Yvv: NonPositive = Field(-23.689, description="quadratic sway drag, kg/m")
    Yr: Finite = Field(0.0, description="sway drag from yaw rate (Fig. 10: -4.0075)")
    Nr: NonPositive = Field(-0.0048, description="linear yaw drag, kg m^2/s")
    Nrr: NonPositive = Field(-0.0089, description="quadratic yaw drag, kg m^2")
    Nv: Finite = Field(0.0, description="yaw moment from sway (Fig. 10: -6.6667e-4)")

    @staticmethod
    def _rule_inertia_positive_definite(v: Any) -> Iterator[tuple[Loc, str]]:
        m22, m33, m23 = num(v.m22), num(v.m33), num(v.m23)
        if m22 <= 0 or m33 <= 0:
            return
        # compared as |m23| against sqrt(m22) sqrt(m33): no product can overflow
        bound = math.sqrt(m22) * math.sqrt(m33)
        if abs(m23) >= bound * (1 - 1e-12) or m22 * m33 - m23 * m23 <= 0:
            yield ("m23",), (
                "makes the sway-yaw inertia block [[m22, m23], [m23, m33]] singular or "
                f"indefinite (m22*m33 - m23^2 <= 0); use |m23| < {bound:.4g}"
            )


class CurrentVariation(Strict):
    """Time variation of the current direction."""

    kind: Literal["none", "uniform_deviation", "gauss_markov", "schedule"] = Field(
        "none",
        description="none: constant current. uniform_deviation: the direction is the nominal "
        "plus a zero-mean uniform deviation in [-half_width_deg, +half_width_deg], redrawn every "
        "hold_s seconds from a seeded generator (the paper's Fig. 9)",
    )
    half_width_deg: NonNegative = Field(
        45.0, le=180.0, description="half-width of the deviation, deg")
    hold_s: Positive = Field(0.5, description="how long each draw is held, s")
    seed: Int = Field(1, ge=0, le=INT_MAX, description="seed of numpy's default_rng")
    gauss_markov: GaussMarkov | None = Field(
        None, description="kind gauss_markov: first-order Gauss-Markov speed and direction")
    schedule: Schedule | None = Field(
        None, description="kind schedule: explicit table of times, speeds and directions")

    @staticmethod
    def _rule_kind_section(v: Any) -> Iterator[tuple[Loc, str]]:
        for kind in ("gauss_markov", "schedule"):
            given = getattr(v, kind) is not None
            if v.kind == kind and not given:
                yield ("kind",), (f"is {kind}, so a '{kind}:' section is needed beside it")
            elif given and v.kind != kind:
                yield (kind,), (f"is given but kind is '{v.kind}'; set kind: {kind} or remove "
                                f"the '{kind}:' section")


class Current(Strict):
    """The ocean current: a constant vector, optionally with a varying direction."""

    speed_mps: NonNegative = Field(description="current speed Vc, m/s")
    direction_deg: Finite = Field(description="current direction beta_c in the global frame, deg")
    variation: CurrentVariation = Field(default_factory=CurrentVariation)


class Gains(Strict):
    """Control gains. The paper requires k1, k2, k4, k5, ku, kr > 0 and k3 > 1."""

    k1: Finite = Field(0.2, description="gamma1 position gain, 1/s")
    k2: Finite = Field(4.0, description="gamma1 heading gain, 1/s")
    k3: Finite = Field(2.0, description="gamma2/gamma3 surge gain on the current speed (> 1)")
    k4: Finite = Field(4.0, description="gamma2 heading gain (and gamma3, unknown current), 1/s")
    k5: Finite = Field(4.0, description="gamma3 heading gain (known current), 1/s")
    ku: Finite = Field(5.0, description="surge velocity tracking gain of (9), 1/s")
    kr: Finite = Field(5.0, description="yaw rate tracking gain of (9), 1/s")


class ControllerModel(Strict):
    """The diagonal model the controller's feedback linearisation (8) uses, if not the plant's."""

    m11: Positive | None = None
    m22: Positive | None = None
    m33: Positive | None = None
    Xu: Finite | None = None
    Xuu: Finite | None = None
    Nr: Finite | None = None
    Nrr: Finite | None = None


class Controller(Strict):
    """The hybrid controller: what it knows, its goal ball, its gains and the spec's options."""

    knows_current: bool = Field(
        description="true: the controller is given the current's speed and direction; false: it "
        "is given only the bound vmax_mps (the paper's Sec. 5.3)"
    )
    vmax_mps: Positive | None = Field(
        None, description="bound ||v||max on the current speed; required when knows_current is "
        "false (also used by velocity_feedback: worst_case)"
    )
    r0_m: Positive = Field(0.15, description="radius of the goal ball B(0, r0), m")
    gains: Gains = Field(default_factory=Gains)
    velocity_feedback: Literal["relative", "ground", "worst_case"] = Field(
        "relative", description="velocities fed to (8)-(9): relative (water-track sensor), "
        "ground (over-ground u, v), worst_case (|u + vmax|, |v + vmax| in (8) only)"
    )
    sigma2_in_A: Literal["gamma1", "stay"] = Field(
        "gamma1", description="sigma=2 leaving the goal ball into A: hand back to gamma1 "
        "(default; missing in the paper) or stay in sigma=2"
    )
    gamma3_unknown_heading_gain: Literal["k4", "k5"] = Field(
        "k4", description="heading gain of gamma3 with unknown current: k4 as printed in (12), "
        "or k5"
    )
    model: ControllerModel | None = Field(
        None, description="the controller's own diagonal model; unset fields take the plant's"
    )
    allow_gain_violations: bool = Field(
        False, description="accept gains outside the paper's constraints (k3 > 1, others > 0), "
        "to study what happens when the guarantees are gone"
    )
    sample_rate_hz: Positive | None = Field(
        None, description="run the controller at this rate with zero-order hold (switching "
        "decisions at sample instants) instead of in continuous time, Hz")
    model_error_pct: ModelErrorPct | None = Field(
        None, description="the controller's model as relative errors of the plant's, percent "
        "(e.g. m22: +20 %)")

    @staticmethod
    def _rule_model_or_error(v: Any) -> Iterator[tuple[Loc, str]]:
        if v.model is None or v.model_error_pct is None:
            return
        for name in ControllerModel.model_fields:
            if (getattr(v.model, name, None) is not None
                    and getattr(v.model_error_pct, name, None) is not None):
                yield ("model_error_pct", name), (
                    f"conflicts with controller.model.{name}; give the controller's {name} "
                    "either absolutely (model) or as a relative error (model_error_pct)")

    @staticmethod
    def _rule_vmax_needed(v: Any) -> Iterator[tuple[Loc, str]]:
        if flag(v.knows_current) is False and v.vmax_mps is None:
            yield ("vmax_mps",), (
                "missing: knows_current is false, so the controller needs the bound on the "
                "current speed; add vmax_mps (e.g. vmax_mps: 0.1) under controller"
            )

    @staticmethod
    def _rule_gain_constraints(v: Any) -> Iterator[tuple[Loc, str]]:
        if flag(v.allow_gain_violations):
            return
        gains = v.gains
        hint = "; or set controller.allow_gain_violations: true to study a violation"
        for n in ("k1", "k2", "k3", "k4", "k5", "ku", "kr"):
            try:
                k = num(getattr(gains, n))
            except UnusableValueError:
                continue
            if n == "k3" and k <= 1:
                yield ("gains", "k3"), (
                    f"must be > 1 (the paper's constraint: gamma2/gamma3 must overcome the "
                    f"current), got {k:g}{hint}")
            elif n != "k3" and k <= 0:
                yield ("gains", n), f"must be > 0 (the paper's constraint), got {k:g}{hint}"


class RelativeVelocity(Strict):
    """Initial velocities relative to the water, body frame."""

    u_r_mps: Finite = 0.0
    v_r_mps: Finite = 0.0
    r_radps: Finite = 0.0


class Initial(Strict):
    """Initial pose. By default the vehicle is at rest over ground."""

    x: Finite = Field(description="initial x position, m")
    y: Finite = Field(description="initial y position, m")
    psi_deg: Finite = Field(0.0, description="initial heading, deg")
    relative_velocity: RelativeVelocity | None = Field(
        None, description="initial relative velocities; default: at rest over ground, i.e. "
        "u_r = -Vc cos(beta_c - psi0), v_r = -Vc sin(beta_c - psi0), r = 0"
    )


#: bytes of one logged sample held in memory (dpctl.core.layout.N_LOG float64 columns)
LOG_ROW_BYTES = 22 * 8
#: bytes of one row of sensor noise draws (dpctl.core.layout.N_SENSOR float64 columns)
NOISE_ROW_BYTES = 8 * 8


class Simulation(Strict):
    """Integration horizon, step and logging; and the resource limits a run is checked against
    before it starts (raise them if you mean it)."""

    duration_s: Positive = Field(le=1e9, description="simulated time, s")
    dt_s: Positive = Field(0.001, description="RK4 step, s (at least 1e-9)")
    log_rate_hz: Positive = Field(
        100.0, ge=1e-6, le=1e9, description="rate of /dpctl/state samples in the log, Hz "
        "(capped at 1/dt_s; metrics are always computed at every step)"
    )
    max_events_per_s: Int = Field(
        200, ge=1, le=100_000, description="Zeno guard: at most this many located events in "
        "any 1 s window; beyond it jumps are applied at step ends and counted as events_capped"
    )
    sanity_radius_m: Positive = Field(
        100.0, le=1e12,
        description="a run that leaves this radius is stopped and judged diverged, m"
    )
    event_tolerance_s: Positive = Field(
        1e-11, le=1e-9, description="width to which each crossing time is bracketed, s (at "
        "least 1e-12 * min(dt_s, 1 s): finer is below float resolution)"
    )
    max_steps: Int = Field(
        500_000_000, ge=2, le=INT_MAX, description="resource limit: at most this many RK4 "
        "steps (duration_s / dt_s; at least 2, as dt_s < duration_s)")
    max_log_mb: Positive = Field(
        500.0, description="resource limit: at most this many MB of logged samples in memory "
        f"({LOG_ROW_BYTES} bytes per sample)")
    max_current_samples: Int = Field(
        5_000_000, ge=1, le=INT_MAX,
        description="resource limit: at most this many current samples "
        "(uniform_deviation draws, Gauss-Markov samples, schedule rows)")
    max_noise_samples: Int = Field(
        5_000_000, ge=1, le=INT_MAX,
        description="resource limit: at most this many sensor noise draws "
        f"(one per control sample, {NOISE_ROW_BYTES} bytes each)")

    @staticmethod
    def _rule_step_fits(v: Any) -> Iterator[tuple[Loc, str]]:
        dt, duration = num(v.dt_s), num(v.duration_s)
        if dt <= 0 or duration <= 0:
            return
        if dt < 1e-9:
            yield ("dt_s",), f"must be >= 1e-9 s (got {dt:g}); use e.g. dt_s: 0.001"
            return
        if dt >= duration:
            yield ("dt_s",), (
                f"the time step ({dt:g} s) must be smaller than duration_s ({duration:g} s); "
                "use e.g. dt_s: 0.001")
            return
        steps = duration / dt
        limit = num(v.max_steps)
        if steps > limit:
            yield ("dt_s",), (
                f"duration_s / dt_s = {steps:.4g} steps exceeds simulation.max_steps = "
                f"{limit:.4g}; use a larger dt_s or a shorter duration_s (or raise max_steps if "
                "you mean it)")
            return
        rate = num(v.log_rate_hz)
        if rate <= 0:
            return
        every = max(1.0, round(1.0 / (rate * dt))) if rate * dt > 0 else steps
        mb = (steps / every + 2) * LOG_ROW_BYTES / 1e6
        if mb > num(v.max_log_mb):
            yield ("log_rate_hz",), (
                f"the log would hold {steps / every + 2:.4g} samples = {mb:.4g} MB, more than "
                f"simulation.max_log_mb = {num(v.max_log_mb):g}; lower log_rate_hz or the "
                "duration (or raise max_log_mb if you mean it)")

    @staticmethod
    def _rule_events_fit(v: Any) -> Iterator[tuple[Loc, str]]:
        # each located event costs a bisection of RK4 steps: bound them like the steps
        events = num(v.max_events_per_s) * num(v.duration_s)
        limit = num(v.max_steps)
        if events > limit:
            yield ("max_events_per_s",), (
                f"max_events_per_s * duration_s = {events:.4g} located events at most, more "
                f"than simulation.max_steps = {limit:.4g}; lower max_events_per_s (or raise "
                "max_steps if you mean it)")

    @staticmethod
    def _rule_tolerance_resolvable(v: Any) -> Iterator[tuple[Loc, str]]:
        tol, dt = num(v.event_tolerance_s), num(v.dt_s)
        floor = 1e-12 * min(dt, 1.0)
        if 0 < tol < floor:
            yield ("event_tolerance_s",), (
                f"{tol:g} s is below 1e-12 * dt_s = {floor:g} s, finer than floating point "
                "can bracket a crossing; use at least that (default 1e-11)")


def current_samples(kind: str, duration_s: float, hold_s: float, sample_s: float | None,
                    n_rows: int | None) -> float:
    """How many current samples a variation needs (float: inf when a period underflows)."""
    if kind == "uniform_deviation":
        return duration_s / hold_s if hold_s > 0 else math.inf
    if kind == "gauss_markov" and sample_s is not None:
        return (duration_s / sample_s if sample_s > 0 else math.inf) + 2
    if kind == "schedule" and n_rows is not None:
        return float(n_rows)
    return 1.0


class CriteriaBase(Strict):
    """Pass/fail criteria. Unset ones take the defaults described; null disables one."""

    @staticmethod
    def _rule_one_eps(v: Any) -> Iterator[tuple[Loc, str]]:
        if v.eps_m is not None and v.r_eps_m is not None:
            yield ("r_eps_m",), (
                "conflicts with eps_m (eps = r0 + r_eps_m); give either eps_m or r_eps_m, "
                "not both")

    if TYPE_CHECKING:  # the criterion fields, built from dpctl.criteria below
        def __getattr__(self, name: str) -> float | None: ...


#: further keys of `criteria:` that set a criterion (its `yaml_keys`)
_CRITERION_KEYS: dict[str, tuple[Any, Any]] = {
    "r_eps_m": (Optional[NonNegative], Field(  # noqa: UP045 - a runtime type expression
        None, description="eps = r0 + r_eps_m, if eps_m is not given (default: r_eps_m = r0)")),
}


def _criterion_fields() -> dict[str, Any]:
    """One optional number field per criterion of `dpctl.criteria.CRITERIA` with a scenario key,
    each followed by its further keys."""
    kinds = {"positive": Positive, "non_negative": NonNegative}
    fields: dict[str, Any] = {}
    for c in SCENARIO_CRITERIA:
        fields[c.name] = (Optional[kinds[c.domain]],  # noqa: UP045 - a runtime type expression
                          Field(c.default, description=c.description))
        fields.update({k: _CRITERION_KEYS[k] for k in c.yaml_keys})
    return fields


if TYPE_CHECKING:
    Criteria = CriteriaBase
else:
    Criteria = create_model("Criteria", __base__=CriteriaBase, __doc__=CriteriaBase.__doc__,
                            __module__=__name__, **_criterion_fields())


class Scenario(Strict):
    """A dpctl scenario: one vehicle, one current, one controller, one start, one horizon.

    Load one with `dpctl.load_scenario` (a YAML file) or `dpctl.scenario_from_text`; every
    section is a model of its own, every field is described in the JSON Schema
    (``dpctl schema``). Angles are degrees here (``*_deg``), radians everywhere else.
    """

    name: FileName = Field(description="short identifier, used for log file names")
    description: str = ""
    vehicle: Vehicle = Field(default_factory=Vehicle)
    current: Current | None = Field(None, description="the current; omitted means calm water")
    controller: Controller
    initial: Initial
    simulation: Simulation
    criteria: Criteria = Field(default_factory=Criteria)
    actuators: Actuators | None = Field(None, description="thruster limits (default: none)")
    sensors: Sensors | None = Field(
        None, description="measurement noise and bias (default: perfect measurements)")

    # where the scenario came from (set by the loader; not part of the file format)
    _source_text: str | None = PrivateAttr(None)
    _source_file: str | None = PrivateAttr(None)
    _source_map: Any = PrivateAttr(None)
    _schedule_from_file: bool = PrivateAttr(False)
    # the scenario as it was validated (`model_dump`): `dpctl.pack` compares, and validates
    # again a scenario changed since (a field set, a list edited, `model_construct`)
    _validated: Any = PrivateAttr(None)

    @model_validator(mode="after")
    def _keep_validated(self) -> Scenario:
        """Keep what validation judged (`dpctl.scenario.loader.checked_scenario`); not run by
        `model_construct`, which validates nothing."""
        self._validated = self.model_dump()
        return self

    @staticmethod
    def _rule_known_current_given(v: Any) -> Iterator[tuple[Loc, str]]:
        if flag(v.controller.knows_current) and v.current is None:
            yield ("controller", "knows_current"), (
                "is true but the scenario has no current section; add "
                "current: {speed_mps: ..., direction_deg: ...} or set knows_current: false")

    @staticmethod
    def _rule_sampling_needed(v: Any) -> Iterator[tuple[Loc, str]]:
        rate = v.controller.sample_rate_hz
        if rate is None:
            if v.sensors is not None:
                yield ("sensors",), (
                    "needs sampled control: noise is drawn at each control sample; add "
                    "controller.sample_rate_hz (e.g. 50)")
            act = v.actuators
            if act is not None and (act.tau_u_rate_nps is not None
                                    or act.tau_r_rate_nmps is not None):
                yield ("actuators",), (
                    "rate limits act between control samples; add controller.sample_rate_hz "
                    "(e.g. 50)")
            return
        try:
            period, dt = 1.0 / num(rate), num(v.simulation.dt_s)
        except (UnusableValueError, ZeroDivisionError):
            return
        if period < dt * (1 - 1e-9):
            yield ("controller", "sample_rate_hz"), (
                f"the control period 1/{num(rate):g} s is shorter than simulation.dt_s "
                f"({dt:g} s); lower the rate or the step")

    @staticmethod
    def _rule_current_samples_fit(v: Any) -> Iterator[tuple[Loc, str]]:
        if v.current is None:
            return
        var = v.current.variation
        kind = var.kind
        duration, limit = num(v.simulation.duration_s), num(v.simulation.max_current_samples)
        gm, sch = var.gauss_markov, var.schedule
        sample_s = num(gm.sample_s) if kind == "gauss_markov" and gm is not None else None
        rows = sch.rows if kind == "schedule" and sch is not None else None
        n = current_samples(kind, duration, num(var.hold_s) if kind == "uniform_deviation"
                            else 1.0, sample_s, len(rows) if isinstance(rows, list) else None)
        if n > limit:
            where = {"uniform_deviation": ("hold_s",), "gauss_markov": ("gauss_markov",
                     "sample_s"), "schedule": ("schedule",)}[kind]
            yield ("current", "variation", *where), (
                f"needs {n:.4g} current samples over duration_s = {duration:g} s, more than "
                f"simulation.max_current_samples = {limit:.4g}; use a longer period (or raise "
                "max_current_samples if you mean it)")

    @staticmethod
    def _rule_noise_samples_fit(v: Any) -> Iterator[tuple[Loc, str]]:
        if v.sensors is None or v.controller.sample_rate_hz is None:
            return
        n = num(v.simulation.duration_s) * num(v.controller.sample_rate_hz) + 1
        limit = num(v.simulation.max_noise_samples)
        if n > limit:
            yield ("controller", "sample_rate_hz"), (
                f"with sensors, {n:.4g} noise draws (duration_s * sample_rate_hz) exceed "
                f"simulation.max_noise_samples = {limit:.4g}; lower the rate or the duration "
                "(or raise max_noise_samples if you mean it)")

    @staticmethod
    def _rule_eps_covers_ball(v: Any) -> Iterator[tuple[Loc, str]]:
        if v.criteria.eps_m is None:
            return
        eps, r0 = num(v.criteria.eps_m), num(v.controller.r0_m)
        if 0 < eps < r0:
            yield ("criteria", "eps_m"), (
                f"must be at least controller.r0_m ({r0:g} m), got {eps:g} m: eps bounds |r| "
                "after entering the goal ball B(0, r0)")

    # -- derived values the rest of dpctl uses ------------------------------------------
    @property
    def eps_m(self) -> float:
        """The bound eps of the eps-practical-stability criterion."""
        c = self.criteria
        if c.eps_m is not None:
            return c.eps_m
        r_eps = c.r_eps_m if c.r_eps_m is not None else self.controller.r0_m
        return self.controller.r0_m + r_eps

    @property
    def enter_within_s(self) -> float:
        c = self.criteria.enter_within_s
        return self.simulation.duration_s if c is None else c

    @property
    def current_speed_mps(self) -> float:
        return 0.0 if self.current is None else self.current.speed_mps

    @property
    def current_direction_rad(self) -> float:
        return 0.0 if self.current is None else math.radians(self.current.direction_deg)
