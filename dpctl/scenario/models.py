"""Pydantic models of a scenario file. Angles are degrees here (`*_deg`), radians everywhere else.

Every model rejects unknown keys. Field descriptions end up in the JSON Schema
(`schemas/scenario.schema.json`, `dpctl schema`), so they double as the file format's reference.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, field_validator, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Negative = Annotated[float, Field(lt=0, allow_inf_nan=False)]
NonPositive = Annotated[float, Field(le=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True)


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

    @model_validator(mode="after")
    def _inertia_positive_definite(self) -> Vehicle:
        if self.m22 * self.m33 - self.m23**2 <= 0:
            raise ValueError(
                "the sway-yaw inertia block [[m22, m23], [m23, m33]] must be positive definite "
                f"(m22*m33 - m23^2 = {self.m22 * self.m33 - self.m23**2:.4g}); reduce |m23|"
            )
        return self


class CurrentVariation(Strict):
    """Time variation of the current direction."""

    kind: Literal["none", "uniform_deviation"] = Field(
        "none",
        description="none: constant current. uniform_deviation: the direction is the nominal "
        "plus a zero-mean uniform deviation in [-half_width_deg, +half_width_deg], redrawn every "
        "hold_s seconds from a seeded generator (the paper's Fig. 9)",
    )
    half_width_deg: NonNegative = Field(45.0, description="half-width of the deviation, deg")
    hold_s: Positive = Field(0.5, description="how long each draw is held, s")
    seed: int = Field(1, ge=0, description="seed of numpy's default_rng")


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

    @model_validator(mode="after")
    def _check(self) -> Controller:
        if not self.knows_current and self.vmax_mps is None:
            raise ValueError(
                "knows_current is false, so the controller needs the bound vmax_mps "
                "(e.g. vmax_mps: 0.1)"
            )
        if not self.allow_gain_violations:
            g = self.gains
            bad = [n for n in ("k1", "k2", "k4", "k5", "ku", "kr") if getattr(g, n) <= 0]
            if bad:
                raise ValueError(
                    f"gains {', '.join(bad)} must be > 0 (the paper's constraints); set "
                    "allow_gain_violations: true to study a violation"
                )
            if g.k3 <= 1:
                raise ValueError(
                    f"gain k3 = {g.k3} must be > 1 (the paper's constraint); set "
                    "allow_gain_violations: true to study a violation"
                )
        return self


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


class Simulation(Strict):
    """Integration horizon, step and logging."""

    duration_s: Positive = Field(description="simulated time, s")
    dt_s: Positive = Field(0.001, description="RK4 step, s")
    log_rate_hz: Positive = Field(
        100.0, description="rate of /dpctl/state samples in the log, Hz (capped at 1/dt_s; "
        "metrics are always computed at every step)"
    )
    max_events_per_s: int = Field(
        200, ge=1, description="Zeno guard: at most this many located events in any 1 s window; "
        "beyond it jumps are applied at step ends and counted as events_capped"
    )
    sanity_radius_m: Positive = Field(
        100.0, description="a run that leaves this radius is stopped and judged diverged, m"
    )
    event_tolerance_s: Positive = Field(
        1e-11, le=1e-9, description="width to which each crossing time is bracketed, s"
    )

    @model_validator(mode="after")
    def _step_fits(self) -> Simulation:
        if self.dt_s >= self.duration_s:
            raise ValueError(
                f"dt_s ({self.dt_s}) must be smaller than duration_s ({self.duration_s})"
            )
        if self.duration_s / self.dt_s > 5e8:
            raise ValueError("duration_s / dt_s exceeds 5e8 steps; use a larger dt_s")
        return self


class Criteria(Strict):
    """Pass/fail criteria. Unset ones take the defaults described; null disables one."""

    enter_within_s: Positive | None = Field(
        None, description="first entry into B(0, r0) by this time, s (default: the duration)"
    )
    eps_m: Positive | None = Field(
        None, description="after first entry, |r| <= eps_m at every step, m "
        "(default: eps = r0 + r_eps_m)"
    )
    r_eps_m: NonNegative | None = Field(
        None, description="eps = r0 + r_eps_m, if eps_m is not given (default: r_eps_m = r0)"
    )
    heading_tol_deg: Positive | None = Field(
        None, description="median |psi| at the end of sigma=3 intervals at most this, deg "
        "(not checked by default)"
    )
    min_dwell_s: NonNegative | None = Field(
        0.01, description="no interval between two switches shorter than this, s "
        "(chattering guard; null disables)"
    )
    max_tau_u: Positive | None = Field(None, description="peak |tau_u| at most this, N")
    max_tau_r: Positive | None = Field(None, description="peak |tau_r| at most this, N m")

    @model_validator(mode="after")
    def _one_eps(self) -> Criteria:
        if self.eps_m is not None and self.r_eps_m is not None:
            raise ValueError("give either eps_m or r_eps_m, not both")
        return self


class Scenario(Strict):
    """A dpctl scenario: one vehicle, one current, one controller, one start, one horizon."""

    name: str = Field(min_length=1, description="short identifier, used for log file names")
    description: str = ""
    vehicle: Vehicle = Field(default_factory=Vehicle)
    current: Current | None = Field(None, description="the current; omitted means calm water")
    controller: Controller
    initial: Initial
    simulation: Simulation
    criteria: Criteria = Field(default_factory=Criteria)

    # where the scenario came from (set by the loader; not part of the file format)
    _source_text: str | None = PrivateAttr(None)
    _source_file: str | None = PrivateAttr(None)
    _source_map: Any = PrivateAttr(None)

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        if any(c in v for c in '/\\:*?"<>|') or v.strip() != v:
            raise ValueError("name must not contain path separators or : * ? \" < > |")
        return v

    @model_validator(mode="after")
    def _check(self) -> Scenario:
        if self.controller.knows_current and self.current is None:
            raise ValueError(
                "controller.knows_current is true but the scenario has no current section; "
                "add current: {speed_mps: ..., direction_deg: ...} or set knows_current: false"
            )
        r0 = self.controller.r0_m
        eps = self.criteria.eps_m
        if eps is not None and eps < r0:
            raise ValueError(f"criteria.eps_m ({eps}) must be at least controller.r0_m ({r0})")
        return self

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
