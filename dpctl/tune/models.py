"""Tuning files (`tune:`): pydantic models and loading with positioned errors.

A tuning file names a base scenario, the controller parameters to tune (dotted paths with
bounds, or a list of choices), the criteria the tuned controller must hold, and what it must
hold them against: an adversary in the falsify format, scenario files that must keep passing,
and/or a sweep file's scenarios. The loader reports every problem at once with file:line:col
and checks, as falsify's does, that the extremes of every range make valid scenarios, so that
a file that loads runs.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationError, model_validator

from dpctl.errors import InputError, Problem
from dpctl.falsify.models import (
    MAX_BUDGET,
    MAX_SEED,
    Adversary,
    FalsifySpec,
    Interval,
    Loaded,
    Search,
    _at,
    _file_schema,
    _NamedSearch,
    _overlaps,
    apply_criteria,
)
from dpctl.scenario.loader import SourceMap, parse_yaml, read_text, validation_problems
from dpctl.scenario.models import Criteria
from dpctl.scenario.types import Finite, Int
from dpctl.sweep.models import Strict, check_path, resolve_base

#: the gains the paper constrains, and their lower bounds (k3 > 1, the others > 0)
GAIN_FLOORS = {"k1": 0.0, "k2": 0.0, "k3": 1.0, "k4": 0.0, "k5": 0.0, "ku": 0.0, "kr": 0.0}
#: the most scenarios a tuning set may start with (each candidate runs them all)
MAX_SET = 2_000
#: most rounds a tuning may run
MAX_ROUNDS = 100
#: round r's falsifier seeds are seed + ROUND_SEED_STRIDE * r + i (i < seeds <= 100)
ROUND_SEED_STRIDE = 1000
#: room above a falsifier seed for every round's seeds
ROUND_SEEDS = ROUND_SEED_STRIDE * MAX_ROUNDS


class Choices(Strict):
    """A parameter that takes one of a few values (e.g. the velocity-feedback option)."""

    choices: list[str | Finite] = Field(min_length=2, max_length=64,
                                        description="the values to choose from")


class Against(Strict):
    """What the tuned controller must hold against."""

    adversary: Adversary | None = Field(
        None, description="an adversary in the falsify format: the falsifier searches it "
        "against each round's gains, and its counterexamples join the hard set")
    scenarios: list[str] = Field(
        default_factory=list, max_length=MAX_SET, description="scenario files or folders "
        "(relative to this file) that must keep passing with the tuned parameters, judged on "
        "their own criteria (e.g. the paper's scenarios)")
    sweep: str | None = Field(
        None, description="a sweep file (relative to this file) whose scenarios join the hard "
        "set, judged on the targets")

    @model_validator(mode="after")
    def _something(self) -> Against:
        if self.adversary is None and not self.scenarios and self.sweep is None:
            raise ValueError("give an adversary, scenarios and/or a sweep to hold against")
        return self


class Falsifier(Search):
    """The falsifier run against each round's parameters (the falsify file's `search`)."""

    budget: Int = Field(1500, ge=1, le=MAX_BUDGET, description="simulations per search")
    seed: Int = Field(0, ge=0, le=MAX_SEED - ROUND_SEEDS, description="seed of round 0's first "
                      "search (round r's searches use seed + 1000 r, seed + 1000 r + 1, ...)")
    seeds: Int = Field(1, ge=1, le=100, description="searches per round, seeds seed, seed + 1, "
                       "... (a round's seeds differ from every other round's)")


class TuneSearch(Strict):
    """The optimiser of the parameters (worst margin over the hard set, maximised)."""

    method: Literal["cmaes", "bipop", "de", "random"] = Field(
        "cmaes", description="a method of the falsifier's registry, over the unit cube of "
        "the parameters")
    budget: Int = Field(60, ge=1, le=100_000, description="candidate parameter sets per round "
                        "(each is simulated on every scenario of the hard set)")
    seed: Int = Field(0, ge=0, le=MAX_SEED - ROUND_SEEDS, description="seed (round r uses "
                      "seed + r)")
    population: Int | None = Field(None, ge=2, le=10_000,
                                   description="candidates per generation (default: the method's)")
    sigma0: Finite = Field(0.3, gt=0, le=1, description="cmaes, bipop: initial step size in "
                           "the unit cube of the parameters")


class TuneSpec(_NamedSearch):
    """A robust tuning: base scenario, parameters, criteria, adversary and/or fixed set."""

    name: str = Field(min_length=1, description="short identifier (names the output files)")
    description: str = ""
    base: str | dict[str, Any] = Field(
        description="the base scenario: a path relative to this file, or an inline scenario "
        "mapping; its parameters are the starting point (e.g. the paper's gains)")
    criteria: Criteria | None = Field(
        None, description="criteria overrides applied to the base and the adversary's cases")
    targets: list[str] | None = Field(
        None, description="criteria to hold on the base, the adversary's and the sweep's "
        "cases (default: every criterion of the scenario)")
    parameters: dict[str, Interval | Choices] = Field(
        min_length=1, max_length=64, description="dotted controller path -> [lo, hi] (lo < hi) "
        "or {choices: [...]}: e.g. controller.gains.k1: [0.1, 1.0]")
    against: Against
    samples: Int = Field(8, ge=0, le=MAX_SET, description="adversary draws (uniform, from the "
                         "tuning seed) in the first hard set, beside the base")
    rounds: Int = Field(6, ge=1, le=MAX_ROUNDS, description="tune-then-falsify rounds at most")
    cases_per_round: Int = Field(5, ge=1, le=1000, description="counterexamples added to the "
                                 "hard set per falsifier search at most (the worst first)")
    search: TuneSearch = Field(default_factory=TuneSearch)
    falsifier: Falsifier = Field(default_factory=Falsifier)


class TuneFile(Strict):
    tune: TuneSpec


def tune_schema() -> dict[str, Any]:
    """JSON Schema of tuning files."""
    return _file_schema(TuneFile, "tune", "TuneSpec")


# -- loaded files ------------------------------------------------------------------------------

@dataclass
class LoadedTune(Loaded):
    """A validated tuning file: the `Loaded` of its kind, plus the resolved fixed set."""

    #: (label, origin, scenario mapping, targets or None for every criterion)
    fixed: list[tuple[str, str, dict[str, Any], list[str] | None]] = field(default_factory=list)
    adversary: Loaded | None = None  # the adversary as a falsify file (base: the tune base)

    def falsifier_search(self) -> Search:
        """The falsifier's settings as a falsify file's `search` (`seeds` is tune's own)."""
        return Search(**self.spec.falsifier.model_dump(exclude={"seeds"}))


def _parameter_problems(spec: TuneSpec, smap: SourceMap, base: dict[str, Any]
                        ) -> list[Problem]:
    """Paths outside the controller, chosen by the adversary, or bounds the paper forbids."""
    out = []
    adv = spec.against.adversary
    allowed = bool(base.get("controller", {}).get("allow_gain_violations"))
    for p, rng in spec.parameters.items():
        loc = ("tune", "parameters", p)
        msg = check_path(p)
        if msg is None and not p.startswith("controller."):
            msg = (f"'{p}' is not a controller parameter; tune controller.* paths (gains, r0_m, "
                   "velocity_feedback, ...)")
        if msg is None and adv is not None and any(
                p == q or p.startswith(q + ".") or q.startswith(p + ".")
                for q in adv.parameters):
            msg = f"'{p}' is also chosen by the adversary; a parameter is tuned or attacked"
        if msg is None and isinstance(rng, tuple) and not rng[0] < rng[1]:
            msg = f"[lo, hi] needs lo < hi (got {list(rng)}): nothing to tune"
        gain = p.removeprefix("controller.gains.")
        if (msg is None and isinstance(rng, tuple) and gain in GAIN_FLOORS and not allowed
                and not rng[0] > GAIN_FLOORS[gain]):
            msg = (f"lo must be > {GAIN_FLOORS[gain]:g} (the paper's constraint on {gain}), got "
                   f"{rng[0]:g}; or set controller.allow_gain_violations: true in the base")
        if msg is not None:
            out.append(_at(smap, loc, msg, key=True))
    return out


def _adversary_loaded(spec: TuneSpec, file: str, smap: SourceMap, base: dict[str, Any],
                      base_file: str | None, raw: dict[str, Any]) -> Loaded:
    """The adversary as a falsify `Loaded` whose positions are the tuning file's."""
    assert spec.against.adversary is not None
    prefix = ("tune", "against", "adversary")
    moved = SourceMap(file, *({("falsify", "adversary", *k[3:]): v for k, v in table.items()
                               if k[:3] == prefix} for table in (smap.values, smap.keys)))
    moved.values.setdefault((), smap.position(prefix))
    fspec = FalsifySpec(name=spec.name, description=spec.description, base="<tune base>",
                        targets=spec.targets, adversary=spec.against.adversary)
    adv_raw = (raw.get("against") or {}).get("adversary")
    fraw = {"name": spec.name, "description": spec.description, "targets": spec.targets,
            "adversary": copy.deepcopy(adv_raw)}
    return Loaded("falsify", fspec, file, moved, base, base_file, fraw)


def _renamed(problems: list[Problem]) -> list[Problem]:
    """Problems of the adversary named by their place in the tuning file."""
    return [dataclasses.replace(p, field=p.field.replace("falsify.adversary",
                                                         "tune.against.adversary", 1))
            for p in problems]


def _fixed_set(spec: TuneSpec, smap: SourceMap, file: str, base_dir: Path
               ) -> tuple[list[tuple[str, str, dict[str, Any], list[str] | None]],
                          list[Problem]]:
    """The scenario files' and the sweep's scenarios, with their problems."""
    from dpctl.paths import expand_paths
    from dpctl.scenario.loader import load_scenario

    out: list[tuple[str, str, dict[str, Any], list[str] | None]] = []
    problems: list[Problem] = []
    for i, p in enumerate(spec.against.scenarios):
        loc = ("tune", "against", "scenarios", i)
        target = Path(p) if Path(p).is_absolute() else base_dir / p
        try:
            files = expand_paths([str(target)], ("*.yaml", "*.yml"), "*.yaml or *.yml file")
            if len(out) + len(files) > MAX_SET:
                problems.append(_at(smap, loc, f"{p} holds {len(files):,} files; a tuning set "
                                    f"holds at most {MAX_SET:,} scenarios"))
                continue
            for f in files:
                s = load_scenario(f)
                label = f"scenario-{s.name}"
                if any(label == c[0] for c in out):  # the same name twice: keep both apart
                    label += f"-{len(out)}"
                out.append((label, f"scenario {f}", s.model_dump(mode="json"), None))
        except InputError as exc:  # a whole-file problem of the path itself: at its item
            problems += [_at(smap, loc, f"{p}: {q.message}") if q.line == 0 else q
                         for q in exc.problems]
    if spec.against.sweep is not None:
        from dpctl.sweep.load import load_sweep

        sloc = ("tune", "against", "sweep")
        target = Path(spec.against.sweep)
        target = target if target.is_absolute() else base_dir / target
        try:
            sweep = load_sweep(target)
            if len(sweep.rows) > MAX_SET:
                problems.append(_at(smap, sloc, f"the sweep has {len(sweep.rows):,} scenarios; "
                                    f"a tuning set holds at most {MAX_SET:,}"))
            else:
                out += [(f"sweep-{r.name}", f"sweep {target} row {r.index}",
                         r.scenario.model_dump(mode="json"), spec.targets) for r in sweep.rows]
        except InputError as exc:
            problems += [_at(smap, sloc, f"{spec.against.sweep}: {q.message}")
                         if q.line == 0 else q for q in exc.problems]
    if len(out) > MAX_SET:
        problems.append(_at(smap, ("tune", "against"), f"{len(out):,} fixed scenarios; at most "
                            f"{MAX_SET:,}", key=True))
    return out, problems


def tune_from_text(text: str, file: str = "<string>", base_dir: Path | None = None
                   ) -> LoadedTune:
    """Validate tuning YAML text: positions, paths, bounds, the fixed set, the adversary."""
    from dpctl.falsify.adversary import check_adversary
    from dpctl.tune.space import check_parameters

    data, smap = parse_yaml(text, file)
    try:
        spec: TuneSpec = TuneFile.model_validate(data).tune
    except ValidationError as exc:
        found = validation_problems(exc, smap, TuneFile)
        raise InputError(sorted(found, key=lambda p: (p.line, p.col))) from None
    problems: list[Problem] = []
    bdata, base_file = resolve_base(spec.base, smap, file, base_dir, ("tune", "base"),
                                    spec.name, problems)
    if bdata is None:
        raise InputError(problems)
    apply_criteria(spec.criteria, bdata, smap, "tune")
    problems += _parameter_problems(spec, smap, bdata)
    adv = spec.against.adversary
    if adv is not None:
        fspec_overlaps = _overlaps(FalsifySpec(name=spec.name, base="", adversary=adv))
        problems += _renamed([_at(smap, ("tune", "against", *loc[1:]), msg, key=True)
                              for loc, msg in fspec_overlaps])
    root = base_dir if base_dir is not None else Path(file).parent
    fixed, fixed_problems = _fixed_set(spec, smap, file, root)
    problems += fixed_problems
    if problems:
        raise InputError(sorted(problems, key=lambda p: (p.file != file, p.line, p.col)))
    raw = data["tune"]
    loaded = LoadedTune("tune", spec, file, smap, bdata, base_file, raw, fixed=fixed)
    check_parameters(loaded, [(f"{origin}", data) for _, origin, data, _ in fixed])
    if adv is not None:
        loaded.adversary = _adversary_loaded(spec, file, smap, bdata, base_file, raw)
        try:
            check_adversary(loaded.adversary)
        except InputError as exc:
            raise InputError(_renamed(exc.problems)) from None
    return loaded


def load_tune(path: str | Path) -> LoadedTune:
    """Load and validate a tuning file."""
    p = Path(path)
    return tune_from_text(read_text(p), str(p))
