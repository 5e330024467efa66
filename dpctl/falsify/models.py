"""Falsification and envelope files: pydantic models, loading with positioned errors.

A falsification file is a YAML mapping with one top-level key, `falsify:`; it names a base
scenario (a path relative to the file, or an inline mapping, exactly as sweeps do), an
`adversary` (what the search may choose, within bounds) and a `search` (method, budget, seed).
An envelope file (`envelope:`) names a base scenario, an `axis` (e.g. the current direction) and
a `limit` (e.g. the current speed) whose largest passing value is sought per axis value.

Both loaders report every problem at once with file:line:col (`InputError`), and check that the
base scenario with the adversary's extreme choices is a valid scenario, so that a file that
loads runs.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    Field,
    StrictBool,
    ValidationError,
    field_validator,
    model_validator,
)

from dpctl.criteria import NAMES
from dpctl.errors import InputError, Problem
from dpctl.falsify.margins import OBJECTIVES as OBJECTIVES  # re-exported: the file's choices
from dpctl.falsify.methods import METHODS as _METHOD_REGISTRY
from dpctl.scenario.loader import (
    SourceMap,
    parse_yaml,
    validation_problems,
)
from dpctl.scenario.models import Criteria, Scenario
from dpctl.scenario.types import Finite, Int
from dpctl.sweep.models import Axis, Strict, check_path, resolve_base

#: the search methods, by name (the registry is `dpctl.falsify.methods.METHODS`)
METHODS = tuple(_METHOD_REGISTRY)
#: largest seed (seeds are stored as int64)
MAX_SEED = 2**63 - 1
#: most pieces a current schedule may have (given as pieces, or implied by piece_s)
MAX_PIECES = 100_000
#: largest start distance of an annulus, m
MAX_RADIUS_M = 1e6
#: an envelope's tolerance is at least this fraction of its limit range's width (so that the
#: bisection takes at most about 30 steps)
MIN_TOLERANCE_FRACTION = 1e-9
#: refuse budgets above this (the evaluations table is held in memory)
MAX_BUDGET = 1_000_000

def _ordered(v: tuple[float, float]) -> tuple[float, float]:
    if not v[0] <= v[1]:
        raise ValueError(f"[lo, hi] needs lo <= hi (got {list(v)})")
    return v


#: a closed range [lo, hi] (lo == hi: a fixed value, no decision variable)
Interval = Annotated[tuple[Finite, Finite], AfterValidator(_ordered)]


class CurrentAdversary(Strict):
    """The current as a schedule of pieces the adversary chooses.

    Each piece's direction (and speed) is a decision variable in [0, 1]; rate limits hold by
    construction: piece k turns by (2u - 1) * max_turn_rate_degps * piece_s from piece k - 1, so
    every candidate is admissible.
    """

    pieces: Int | None = Field(None, ge=1, le=MAX_PIECES,
                               description="number of pieces over the duration (or piece_s)")
    piece_s: Finite | None = Field(None, gt=0, description="duration of each piece, s (or "
                                   f"pieces; at most {MAX_PIECES:,} pieces over the duration)")
    speed_mps: Interval | None = Field(
        None, description="[lo, hi] speed of every piece, m/s (default: [0, vmax_mps], i.e. "
        "admissible for the unknown-current controller)")
    direction_deg: Interval = Field(
        (0.0, 360.0), description="[lo, hi] direction, deg: of the first piece when "
        "max_turn_rate_degps is set (later pieces turn from it, clipped to the range unless it "
        "spans the full circle), else of every piece")
    max_turn_rate_degps: Finite | None = Field(
        None, gt=0,
        description="largest direction change per second, deg/s (default: unlimited)")
    max_speed_rate_mps2: Finite | None = Field(
        None, gt=0,
        description="largest speed change per second, m/s^2 (default: unlimited)")
    interpolation: Literal["hold", "linear"] = Field(
        "hold", description="hold: each piece constant; linear: interpolate between pieces")
    allow_inadmissible: StrictBool = Field(
        False, description="allow speeds above the unknown-current controller's vmax_mps "
        "(outside the paper's guarantee)")

    @model_validator(mode="after")
    def _check(self) -> CurrentAdversary:
        if (self.pieces is None) == (self.piece_s is None):
            raise ValueError("give exactly one of pieces: N or piece_s: S")
        if self.speed_mps is not None and self.speed_mps[0] < 0:
            raise ValueError(f"speed_mps: speeds must be >= 0 (got {list(self.speed_mps)})")
        return self


class Annulus(Strict):
    """Start positions at distance r_min_m..r_max_m from the goal, any bearing."""

    r_min_m: Finite = Field(ge=0, le=MAX_RADIUS_M, description="smallest start distance, m")
    r_max_m: Finite = Field(gt=0, le=MAX_RADIUS_M, description="largest start distance, m")

    @model_validator(mode="after")
    def _order(self) -> Annulus:
        if self.r_min_m > self.r_max_m:
            raise ValueError(f"r_min_m ({self.r_min_m:g}) must not exceed r_max_m "
                             f"({self.r_max_m:g})")
        return self


class Box(Strict):
    """Start positions in an axis-aligned box."""

    x: Interval = Field(description="[lo, hi], m")
    y: Interval = Field(description="[lo, hi], m")



class InitialAdversary(Strict):
    """The initial pose within a region (annulus or box) and a heading range."""

    annulus: Annulus | None = None
    box: Box | None = None
    psi_deg: Interval | None = Field(None, description="[lo, hi] initial heading, deg "
                                     "(default: the base scenario's)")

    @model_validator(mode="after")
    def _one_region(self) -> InitialAdversary:
        if self.annulus is not None and self.box is not None:
            raise ValueError("give annulus or box, not both")
        if self.annulus is None and self.box is None and self.psi_deg is None:
            raise ValueError("give a region (annulus or box) and/or psi_deg")
        return self


class Adversary(Strict):
    """What the search may choose."""

    current: CurrentAdversary | None = None
    initial: InitialAdversary | None = None
    parameters: dict[str, Interval] = Field(
        default_factory=dict, description="dotted scenario path -> [lo, hi] (gains, model "
        "error, vehicle parameters), as in sweeps")

    @model_validator(mode="after")
    def _something(self) -> Adversary:
        if self.current is None and self.initial is None and not self.parameters:
            raise ValueError("the adversary chooses nothing; give current, initial or "
                             "parameters")
        return self


class Search(Strict):
    """How to search: method, budget, seed."""

    method: Literal["cmaes", "bipop", "de", "random"] = Field(
        "cmaes", description="cmaes (IPOP-CMA-ES: the cma package's restarts from fresh "
        "points with a growing population), bipop (BIPOP-CMA-ES), de (scipy's "
        "differential_evolution), random (uniform sampling, the baseline)")
    objective: Literal["averaged", "margin"] = Field(
        "averaged", description="what the optimiser ranks candidates by: averaged (the eps "
        "criterion by the margin of the RMS error after entry against its limit, which grows "
        "with every later excursion; other criteria by their margin) or margin (the verdict's "
        "smallest normalised margin); verdicts and reported margins are the criteria's own")
    budget: Int = Field(1000, ge=1, le=MAX_BUDGET, description="simulations at most")
    seed: Int = Field(0, ge=0, le=MAX_SEED, description="seed of the search (same seed, same "
                      "result)")
    population: Int | None = Field(
        None, ge=2, le=10_000, description="candidates per generation (one kernel batch); "
        "default: cmaes 4 + 3 ln n, random 20, de max(10, 2 n)")
    sigma0: Finite = Field(0.5, gt=0, le=1, description="cmaes, bipop: "
                          "initial step size in the unit cube of decision variables")


def _check_targets(v: list[str] | None) -> list[str] | None:
    if v is None:
        return v
    bad = [t for t in v if t not in NAMES]
    if bad:
        raise ValueError(f"unknown criterion {', '.join(map(repr, bad))}; choose from "
                         f"{', '.join(NAMES)}")
    if not v:
        raise ValueError("must name at least one criterion")
    return v


def _safe(v: str) -> str:
    if any(c in v for c in '/\\:*?"<>|') or v.strip() != v:
        raise ValueError("name must not contain path separators or : * ? \" < > |")
    return v


class _NamedSearch(Strict):
    """What falsify and envelope files share: a safe name and criteria targets the registry
    knows (the fields themselves are declared by each file kind, with its own descriptions)."""

    @field_validator("name", check_fields=False)
    @classmethod
    def _name(cls, v: str) -> str:
        return _safe(v)

    @field_validator("targets", check_fields=False)
    @classmethod
    def _targets(cls, v: list[str] | None) -> list[str] | None:
        return _check_targets(v)


class FalsifySpec(_NamedSearch):
    """A falsification: a base scenario, an adversary, a search."""

    name: str = Field(min_length=1, description="short identifier (names the output files)")
    description: str = ""
    base: str | dict[str, Any] = Field(
        description="the base scenario: a path relative to this file, or an inline scenario "
        "mapping (its name may be omitted)")
    criteria: Criteria | None = Field(
        None, description="criteria overrides applied to every candidate (only the keys given)")
    targets: list[str] | None = Field(
        None, description="criteria to falsify: the search minimises the smallest of their "
        "normalised margins (default: every criterion of the scenario)")
    adversary: Adversary
    search: Search = Field(default_factory=Search)


class FalsifyFile(Strict):
    falsify: FalsifySpec


class Limit(Strict):
    """The quantity whose largest passing value is sought, by bracketing and bisection."""

    path: str = Field(description="dotted scenario path, e.g. current.speed_mps")
    range: Interval = Field(description="[lo, hi] searched")
    tolerance: Finite = Field(gt=0, description="bisection stops when the bracket is this "
                              "narrow (at least 1e-9 of the range's width)")
    prescan: Int = Field(5, ge=2, le=1000, description="evenly spaced points per axis value, "
                         "lo and hi included, evaluated first to bracket the bound and to "
                         "detect a non-monotone pass/fail pattern")

    @field_validator("range")
    @classmethod
    def _order(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not v[0] < v[1]:
            raise ValueError(f"[lo, hi] needs lo < hi (got {list(v)})")
        if not math.isfinite(v[1] - v[0]):
            raise ValueError(f"[lo, hi] is too wide to bisect (hi - lo overflows; got "
                             f"{list(v)})")
        return v

    @model_validator(mode="after")
    def _tolerance(self) -> Limit:
        width = self.range[1] - self.range[0]
        if self.tolerance < width * MIN_TOLERANCE_FRACTION:
            raise ValueError(
                f"tolerance {self.tolerance:g} is below {MIN_TOLERANCE_FRACTION:g} of the "
                f"range's width ({width:g}): the bisection would not end in reasonable time; "
                f"give at least {width * MIN_TOLERANCE_FRACTION:g}")
        return self


class EnvelopeAxis(Axis):
    """The axis along which the envelope is drawn: a dotted path and its values (or range)."""

    path: str = Field(description="dotted scenario path, e.g. current.direction_deg")

    @model_validator(mode="after")
    def _no_distribution(self) -> EnvelopeAxis:
        if self.distribution is not None:
            raise ValueError("an envelope axis takes values or range, not a distribution")
        return self


class EnvelopeSpec(_NamedSearch):
    """An operating envelope: per axis value, the largest limit value that passes."""

    name: str = Field(min_length=1, description="short identifier")
    description: str = ""
    base: str | dict[str, Any] = Field(description="the base scenario (path or inline)")
    criteria: Criteria | None = Field(None, description="criteria overrides")
    targets: list[str] | None = Field(
        None, description="criteria that must pass (default: every criterion of the scenario)")
    axis: EnvelopeAxis
    limit: Limit


class EnvelopeFile(Strict):
    envelope: EnvelopeSpec


# -- loaded files ------------------------------------------------------------------------------

@dataclass
class Loaded:
    """A validated falsification or envelope file with its base scenario's data."""

    kind: str  # "falsify" or "envelope"
    spec: Any  # FalsifySpec | EnvelopeSpec
    file: str
    smap: SourceMap
    base_data: dict[str, Any]  # criteria overrides applied
    base_file: str | None
    raw: dict[str, Any]

    @property
    def name(self) -> str:
        return str(self.spec.name)

    def definition(self) -> dict[str, Any]:
        """The file as a self-contained mapping (base inlined)."""
        d = copy.deepcopy(self.raw)
        d["base"] = copy.deepcopy(self.base_data)
        d.pop("criteria", None)  # already applied to the base
        return {self.kind: d}


def _at(smap: SourceMap, loc: tuple[Any, ...], msg: str, key: bool = False) -> Problem:
    line, col = smap.position(loc, key=key)
    return Problem(smap.file, line, col, ".".join(map(str, loc)), msg)


def _paths(kind: str, data: Any) -> list[tuple[tuple[Any, ...], str, bool]]:
    """(location in the file, dotted scenario path, is a key) of every path the file names."""
    top = data.get(kind) if isinstance(data, dict) else None
    if not isinstance(top, dict):
        return []
    out: list[tuple[tuple[Any, ...], str, bool]] = []
    if kind == "falsify":
        adv = top.get("adversary")
        params = adv.get("parameters") if isinstance(adv, dict) else None
        for p in params if isinstance(params, dict) else ():
            out.append(((kind, "adversary", "parameters", p), str(p), True))
    else:
        for section in ("axis", "limit"):
            sec = top.get(section)
            if isinstance(sec, dict) and isinstance(sec.get("path"), str):
                out.append(((kind, section, "path"), sec["path"], False))
    return out


def _overlaps(spec: FalsifySpec) -> list[tuple[tuple[Any, ...], str]]:
    """Parameters the current or initial adversary already chooses."""
    adv = spec.adversary
    taken = []
    if adv.current is not None:
        taken.append("current")
    if adv.initial is not None:
        taken.append("initial")
    out = []
    for p in adv.parameters:
        for t in taken:
            if p == t or p.startswith(t + "."):
                out.append((("falsify", "adversary", "parameters", p),
                            f"'{p}' is chosen by the adversary's {t} section already"))
    return out


def load_kind(kind: str, model: Any, text: str, file: str, base_dir: Path | None) -> Loaded:
    """Validate a file of this kind (positioned problems) and resolve its base scenario."""
    data, smap = parse_yaml(text, file)
    problems: list[Problem] = []
    for loc, path, key in _paths(kind, data):
        msg = check_path(path)
        if msg is not None:
            problems.append(_at(smap, loc, msg, key=key))
    try:
        spec = model.model_validate(data).__getattribute__(kind)
    except ValidationError as exc:
        problems += validation_problems(exc, smap, model)
        problems.sort(key=lambda p: (p.line, p.col))
        raise InputError(problems) from None
    if kind == "falsify":
        problems += [_at(smap, loc, msg, key=True) for loc, msg in _overlaps(spec)]
    else:
        if spec.axis.path == spec.limit.path:
            problems.append(_at(smap, (kind, "limit", "path"), "must differ from axis.path"))
    bdata, base_file = resolve_base(spec.base, smap, file, base_dir, (kind, "base"), spec.name,
                                    problems)
    if problems or bdata is None:
        problems.sort(key=lambda p: (p.file != file, p.file, p.line, p.col))
        raise InputError(problems)
    apply_criteria(spec.criteria, bdata, smap, kind)
    return Loaded(kind, spec, file, smap, bdata, base_file, data[kind])


def apply_criteria(criteria: Criteria | None, bdata: dict[str, Any], smap: SourceMap,
                   kind: str) -> None:
    """A file's criteria overrides merged into its base's (only the keys given); InputError,
    at the override, if the base is then invalid (e.g. eps below r0)."""
    if criteria is None:
        return
    over = criteria.model_dump(mode="json", exclude_unset=True)
    crit = bdata.get("criteria")
    bdata["criteria"] = {**(crit if isinstance(crit, dict) else {}), **over}
    try:
        Scenario.model_validate(bdata)
    except ValidationError as exc:
        raise InputError(validation_problems(exc, smap, Scenario, prefix=(kind,))) from None


def _file_schema(model: Any, kind: str, spec_name: str) -> dict[str, Any]:
    """JSON Schema of a file kind whose base is a path or an inline scenario (as in sweeps)."""
    schema = model.model_json_schema()
    scen = Scenario.model_json_schema()
    defs = schema.setdefault("$defs", {})
    for k, v in scen.pop("$defs", {}).items():
        defs.setdefault(k, v)
    scen["required"] = [k for k in scen.get("required", []) if k != "name"]
    defs["Scenario"] = scen
    defs[spec_name]["properties"]["base"]["anyOf"] = [
        {"type": "string", "description": f"path relative to the {kind} file"},
        {"$ref": "#/$defs/Scenario"}]
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = f"https://dpctl.dev/schemas/{kind}.schema.json"
    return dict(schema)


def falsify_schema() -> dict[str, Any]:
    """JSON Schema of falsification files."""
    return _file_schema(FalsifyFile, "falsify", "FalsifySpec")


def envelope_schema() -> dict[str, Any]:
    """JSON Schema of envelope files."""
    return _file_schema(EnvelopeFile, "envelope", "EnvelopeSpec")
