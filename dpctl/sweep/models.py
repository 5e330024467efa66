"""Sweep files (`sweep:` a base scenario, by path or inline, and axes addressed by dotted
scenario paths): pydantic models, the loaded sweep, base resolution, JSON Schema."""

from __future__ import annotations

import copy
import difflib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field, ValidationError, model_validator

from dpctl.metrics import METRICS
from dpctl.scenario.loader import (
    InputError,
    Problem,
    SourceMap,
    parse_yaml,
    read_text,
    scenario_from_text,
    validation_problems,
)
from dpctl.scenario.models import Criteria, Scenario, first_model
from dpctl.scenario.types import Closed as Strict
from dpctl.scenario.types import FileName, Finite

#: metrics the robustness maps can show: the registry's mappable ones (`dpctl.metrics`), and
#: "pass" (the pass rate)
MAP_METRICS: tuple[str, ...] = (*(m.name for m in METRICS if m.mappable), "pass")
MapMetric = Literal[MAP_METRICS]  # type: ignore[valid-type]
#: paths a sweep may not vary (dpctl names each row itself)
RESERVED_PATHS = ("name",)
#: refuse to expand more rows than this
MAX_ROWS = 5_000_000


class Range(Strict):
    """Evenly spaced values start, start + step, ... up to stop (included when on the grid)."""

    start: Finite = Field(description="first value")
    stop: Finite = Field(description="last value: included when start + k*step lands on it "
                         "(to within 1e-9 of a step)")
    step: Finite = Field(description="spacing; positive for stop > start, negative for "
                         "stop < start")

    @model_validator(mode="after")
    def _direction(self) -> Range:
        if self.step == 0:
            raise ValueError("step must not be 0")
        if (self.stop - self.start) * self.step < 0:
            raise ValueError(f"step {self.step:g} points away from stop {self.stop:g}; "
                             "flip its sign")
        if abs((self.stop - self.start) / self.step) > MAX_ROWS:
            raise ValueError("the range has more than 5,000,000 values; use a larger step")
        return self


class Distribution(Strict):
    """One distribution to draw from (combine: random only). Give exactly one key."""

    uniform: tuple[Finite, Finite] | None = Field(
        None, description="[lo, hi]: uniform on [lo, hi)")
    normal: tuple[Finite, Finite] | None = Field(
        None, description="[mean, sd]: normal with standard deviation sd > 0")
    choice: list[Any] | None = Field(
        None, min_length=1, description="equally likely choice among these values")

    @model_validator(mode="after")
    def _exactly_one(self) -> Distribution:
        given = [k for k in ("uniform", "normal", "choice") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of uniform: [lo, hi], normal: [mean, sd], "
                             f"choice: [...] (got {', '.join(given) or 'none'})")
        if self.uniform is not None and not self.uniform[0] < self.uniform[1]:
            raise ValueError(f"uniform: [lo, hi] needs lo < hi (got {list(self.uniform)})")
        if self.normal is not None and not self.normal[1] > 0:
            raise ValueError(f"normal: [mean, sd] needs sd > 0 (got {list(self.normal)})")
        return self


class Axis(Strict):
    """What one dotted path takes: a list of values, a range, or a distribution."""

    values: list[Any] | None = Field(
        None, min_length=1, description="explicit values; a mapping value is merged into the "
        "base's mapping at the path (e.g. initial: {values: [{x: 1, y: 2}, ...]})")
    range: Range | None = Field(None, description="evenly spaced values")
    distribution: Distribution | None = Field(
        None, description="random draws (combine: random only)")

    @model_validator(mode="after")
    def _exactly_one(self) -> Axis:
        given = [k for k in ("values", "range", "distribution") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of values: [...], range: {start, stop, step}, "
                             f"distribution: {{...}} (got {', '.join(given) or 'none'})")
        return self


class HeatmapSpec(Strict):
    """A robustness map over two axes."""

    x: str = Field(description="dotted path of the axis along x")
    y: str = Field(description="dotted path of the axis along y")
    metric: MapMetric = Field("eps_after_entry_m", description="what the colour shows")
    aggregate: Literal["max", "mean", "median", "min"] = Field(
        "max", description="how rows that share a cell (differ in the other axes) are combined "
        "(ignored for metric: pass, which shows the pass rate)")


class LineSpec(Strict):
    """A line plot over one axis: median with min-max and 10-90 % bands."""

    axis: str = Field(description="dotted path of the axis along x")
    metric: MapMetric = Field("eps_after_entry_m", description="what the y axis shows")


class ReportSpec(Strict):
    """What `dpctl report SWEEP_DIR` draws. Unset lists are chosen automatically."""

    heatmaps: list[HeatmapSpec] | None = Field(
        None, description="default: the two axes with the most values, for eps and pass")
    lines: list[LineSpec] | None = Field(
        None, description="default: one per numeric axis, for eps")
    worst: int = Field(10, ge=0, le=1000, description="how many worst cases to list")


class SweepSpec(Strict):
    """A sweep: a base scenario and the axes to vary."""

    name: FileName = Field(description="short identifier; rows are named <name>-<index>")
    description: str = ""
    base: str | dict[str, Any] = Field(
        description="the base scenario: a path relative to this file, or an inline scenario "
        "mapping (its name may be omitted)")
    combine: Literal["grid", "zip", "random"] = Field(
        "grid", description="grid: every combination (the first axis varies slowest); zip: the "
        "i-th value of every axis together (equal lengths); random: `samples` rows, each axis "
        "drawn independently")
    samples: int | None = Field(None, ge=1, le=MAX_ROWS,
                                description="number of rows (combine: random only)")
    seed: int | None = Field(None, ge=0, description="seed of the draws (combine: random only);"
                             " row i draws from numpy default_rng([seed, i])")
    vary: dict[str, Axis] = Field(min_length=1, description="dotted path -> values")
    criteria: Criteria | None = Field(
        None, description="criteria overrides applied to every row (only the keys given)")
    report: ReportSpec = Field(default_factory=ReportSpec)

    @model_validator(mode="after")
    def _combine(self) -> SweepSpec:
        if self.combine == "random":
            if self.samples is None or self.seed is None:
                raise ValueError("combine: random needs samples: N and seed: S")
        else:
            extra = [k for k in ("samples", "seed") if getattr(self, k) is not None]
            if extra:
                raise ValueError(f"{' and '.join(extra)} only apply to combine: random")
        return self


class SweepFile(Strict):
    """The top level of a sweep file."""

    sweep: SweepSpec


# -- loaded sweep ----------------------------------------------------------------------------

@dataclass
class Row:
    """One generated scenario of a sweep."""

    index: int
    values: dict[str, Any]  # dotted path -> value, in the order of `vary`
    scenario: Scenario
    scenario_id: str  # hash of the scenario's canonical JSON without its name
    scenario_json: str  # canonical JSON of the full scenario (name included)

    @property
    def name(self) -> str:
        return self.scenario.name


@dataclass
class Sweep:
    """A validated sweep: `rows` a list up to `expand.EAGER_ROWS` rows, else a lazy sequence;
    `space` computes any row's values without making it."""

    spec: SweepSpec
    file: str
    text: str
    smap: SourceMap
    base_data: dict[str, Any]
    base_file: str | None
    raw: dict[str, Any] = field(default_factory=dict)  # the `sweep:` mapping as parsed
    rows: Sequence[Row] = field(default_factory=list)
    fingerprint: str = ""
    space: Any = None  # expand.RowSpace

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def axes(self) -> list[str]:
        return list(self.spec.vary)

    def definition(self) -> dict[str, Any]:
        """The sweep as a self-contained mapping (base inlined): what the out dir stores."""
        d = copy.deepcopy(self.raw) or self.spec.model_dump(mode="json", exclude_none=True)
        d["base"] = copy.deepcopy(self.base_data)
        return {"sweep": d}

    def find(self, key: str) -> Row | None:
        """A row by index, name or scenario_id (or a unique prefix of it)."""
        key = key.strip()
        if key.isdigit() and int(key) < len(self.rows):
            return self.rows[int(key)]
        tail = key.removeprefix(f"{self.name}-")
        if tail != key and tail.isdigit() and int(tail) < len(self.rows):
            row = self.rows[int(tail)]
            if row.name == key:
                return row
        for r in self.rows:  # by scenario_id: every row (slow for a very large sweep)
            if r.name == key or r.scenario_id == key:
                return r
        hits = [r for r in self.rows if r.scenario_id.startswith(key)] if len(key) >= 4 else []
        return hits[0] if len(hits) == 1 else None


# -- paths -----------------------------------------------------------------------------------

def scenario_paths(model: type[BaseModel] = Scenario, prefix: str = "") -> list[str]:
    """Every dotted path into a scenario (leaves and sub-mappings), or into `model`."""
    out = []
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        out.append(path)
        sub = first_model(info.annotation)
        if sub is not None:
            out.extend(scenario_paths(sub, path + "."))
    return out


def check_path(path: str) -> str | None:
    """None if `path` addresses a scenario field, else what is wrong (with a did-you-mean)."""
    if path in RESERVED_PATHS:
        return f"'{path}' cannot be varied: each row is named <sweep name>-<index>"
    parts = path.split(".")
    model: Any = Scenario
    for i, part in enumerate(parts):
        if model is None:
            return (f"'{'.'.join(parts[:i])}' is a value, not a mapping, so '{path}' addresses "
                    "nothing")
        info = model.model_fields.get(part)
        if info is None:
            options = scenario_paths()
            guess = difflib.get_close_matches(path, options, n=1, cutoff=0.6)
            here = ".".join(parts[:i])
            keys = ", ".join(model.model_fields)
            hint = (f"; did you mean '{guess[0]}'?" if guess else
                    f"; {'under ' + here + ' ' if here else ''}the keys are {keys}")
            return f"unknown scenario path '{path}'{hint}"
        model = first_model(info.annotation)
    return None


# -- loading ---------------------------------------------------------------------------------

def _problems_at(smap: SourceMap, loc: tuple[Any, ...], field_path: str, msg: str,
                 key: bool = False) -> Problem:
    line, col = smap.position(loc, key=key)
    return Problem(smap.file, line, col, field_path, msg)


def resolve_base(
    base: str | dict[str, Any], smap: SourceMap, file: str, base_dir: Path | None,
    loc: tuple[str, ...], default_name: str, problems: list[Problem],
) -> tuple[dict[str, Any] | None, str | None]:
    """The base scenario's data (a path relative to `file`, or an inline mapping at `loc`) and
    its file, or None with the positioned problems appended (every file kind with a base)."""
    field_path = ".".join(loc)
    if isinstance(base, str) and "\x00" in base:
        problems.append(_problems_at(smap, loc, field_path, "not a valid path: it holds a NUL "
                                     "character; give the base scenario's file name"))
        return None, None
    if isinstance(base, str):
        root = base_dir if base_dir is not None else Path(file).parent
        bpath = Path(base)
        if not bpath.is_absolute():
            bpath = root / bpath
        try:
            btext = read_text(bpath)
            bdata, _ = parse_yaml(btext, str(bpath))
            if not isinstance(bdata, dict) or "sweep" not in bdata:
                scenario_from_text(btext, str(bpath))  # positioned problems in the base file
        except InputError as exc:
            if len(exc.problems) == 1 and exc.problems[0].message == "no such file":
                problems.append(_problems_at(smap, loc, field_path,
                                             f"base scenario {bpath} does not exist"))
            else:
                problems.extend(exc.problems)
            return None, str(bpath)
        kind = next((k for k in ("sweep", "falsify", "envelope", "tune") if k in bdata), None)
        if kind is not None:
            problems.append(_problems_at(smap, loc, field_path,
                                         f"{bpath} is a {kind} file; base must be a scenario"))
            return None, str(bpath)
        return bdata, str(bpath)
    bdata = copy.deepcopy(base)
    bdata.setdefault("name", default_name)
    try:
        Scenario.model_validate(bdata)
    except ValidationError as exc:
        problems.extend(validation_problems(exc, smap, Scenario, prefix=loc))
        return None, None
    return bdata, None


def sweep_schema() -> dict[str, Any]:
    """JSON Schema of sweep files (an inline base is checked against the scenario schema)."""
    schema = SweepFile.model_json_schema()
    scen = Scenario.model_json_schema()
    defs = schema.setdefault("$defs", {})
    for k, v in scen.pop("$defs", {}).items():
        defs.setdefault(k, v)
    scen["required"] = [k for k in scen.get("required", []) if k != "name"]
    defs["Scenario"] = scen
    base = defs["SweepSpec"]["properties"]["base"]
    base["anyOf"] = [{"type": "string", "description": "path relative to the sweep file"},
                     {"$ref": "#/$defs/Scenario"}]
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return schema
