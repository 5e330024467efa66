"""YAML loading with line/column tracking, duplicate-key rejection and readable errors.

`load_scenario(path)` returns a validated `Scenario` or raises `InputError`, whose problems each
name the file, line, column, field path, what is wrong and how to fix it. All problems found in a
file are reported at once.
"""

from __future__ import annotations

import difflib
import typing
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from dpctl.scenario.models import Scenario

Loc = tuple[str | int, ...]


@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input file."""

    file: str
    line: int
    col: int
    field: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}:{self.col}"
        return f"{where}: {self.field}: {self.message}" if self.field else f"{where}: {self.message}"


class InputError(Exception):
    """Invalid input: one or more problems, each with file:line:col."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


@dataclass
class SourceMap:
    """Where each key and value of a YAML document sits (1-based line and column)."""

    file: str
    values: dict[Loc, tuple[int, int]] = field(default_factory=dict)
    keys: dict[Loc, tuple[int, int]] = field(default_factory=dict)

    def position(self, loc: Loc, key: bool = False) -> tuple[int, int]:
        """Position of loc (its key if `key`), else of its nearest ancestor that exists."""
        table = self.keys if key else self.values
        while loc:
            if loc in table:
                return table[loc]
            if loc in self.values:
                return self.values[loc]
            loc = loc[:-1]
        return self.values.get((), (1, 1))


def _mark(node: yaml.Node) -> tuple[int, int]:
    return node.start_mark.line + 1, node.start_mark.column + 1


def _walk(node: yaml.Node, loc: Loc, smap: SourceMap, problems: list[Problem]) -> None:
    smap.values[loc] = _mark(node)
    if isinstance(node, yaml.MappingNode):
        seen: dict[Any, yaml.Node] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            if key in seen:
                line, col = _mark(key_node)
                first = seen[key].start_mark.line + 1
                problems.append(Problem(
                    smap.file, line, col, ".".join(map(str, (*loc, key))),
                    f"duplicate key '{key}' (first given on line {first}); keep only one",
                ))
                continue
            seen[key] = key_node
            smap.keys[(*loc, key)] = _mark(key_node)
            _walk(value_node, (*loc, key), smap, problems)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _walk(item, (*loc, i), smap, problems)


def parse_yaml(text: str, file: str) -> tuple[Any, SourceMap]:
    """Parse YAML text into plain data plus a source map; raise InputError on bad YAML."""
    smap = SourceMap(file)
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        what = exc.problem or str(exc)
        raise InputError([Problem(file, line, col, "", f"YAML syntax error: {what}")]) from None
    except yaml.YAMLError as exc:
        raise InputError([Problem(file, 1, 1, "", f"YAML error: {exc}")]) from None
    if node is None:
        raise InputError([Problem(file, 1, 1, "", "the file is empty; expected a YAML mapping")])
    problems: list[Problem] = []
    _walk(node, (), smap, problems)
    if problems:
        raise InputError(problems)
    try:
        data = yaml.SafeLoader("").construct_document(node)
    except yaml.YAMLError as exc:  # pragma: no cover - compose already validated the syntax
        raise InputError([Problem(file, 1, 1, "", f"YAML error: {exc}")]) from None
    if not isinstance(data, dict):
        line, col = _mark(node)
        raise InputError([Problem(file, line, col, "", "expected a YAML mapping at the top level")])
    return data, smap


def _model_at(model: type[BaseModel], loc: Loc) -> type[BaseModel] | None:
    """The pydantic model class that sits at loc inside `model`, if any."""
    current: Any = model
    for part in loc:
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return None
        info = current.model_fields.get(str(part))
        if info is None:
            return None
        current = _first_model(info.annotation)
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _first_model(annotation: Any) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _first_model(arg)
        if found is not None:
            return found
    return None


def _clean_loc(loc: Iterable[Any]) -> Loc:
    """Drop pydantic's union-branch tags (e.g. 'function-after[...]') from an error location."""
    return tuple(p for p in loc if isinstance(p, int) or "[" not in str(p))


def validation_problems(
    exc: ValidationError, smap: SourceMap, model: type[BaseModel], prefix: Loc = ()
) -> list[Problem]:
    """Turn pydantic errors into Problems positioned on the YAML nodes they concern."""
    problems: list[Problem] = []
    for err in exc.errors(include_url=False):
        loc = (*prefix, *_clean_loc(err["loc"]))
        kind = err["type"]
        field_path = ".".join(map(str, loc))
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if kind == "extra_forbidden":
            line, col = smap.position(loc, key=True)
            parent = _model_at(model, _clean_loc(err["loc"])[:-1])
            choices = list(parent.model_fields) if parent else []
            guess = difflib.get_close_matches(str(loc[-1]), choices, n=1, cutoff=0.6)
            hint = f"; did you mean '{guess[0]}'?" if guess else (
                f"; allowed keys: {', '.join(choices)}" if choices else "")
            msg = f"unknown key '{loc[-1]}'{hint}"
        elif kind == "missing":
            line, col = smap.position(loc[:-1])
            msg = f"missing required key '{loc[-1]}'"
        else:
            line, col = smap.position(loc)
            if "input" in err and kind not in ("model_type",) and not isinstance(
                    err["input"], dict | list):
                msg = f"{msg} (got {err['input']!r})"
        problems.append(Problem(smap.file, line, col, field_path, msg))
    problems.sort(key=lambda p: (p.line, p.col))
    return problems


def read_text(path: Path) -> str:
    """Read a UTF-8 text file or raise InputError naming it."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError([Problem(str(path), 1, 1, "", "no such file")]) from None
    except IsADirectoryError:
        raise InputError([Problem(str(path), 1, 1, "", "is a directory, not a file")]) from None
    except UnicodeDecodeError as exc:
        raise InputError(
            [Problem(str(path), 1, 1, "", f"not UTF-8 text ({exc.reason})")]) from None
    except OSError as exc:
        raise InputError([Problem(str(path), 1, 1, "", f"cannot read: {exc.strerror}")]) from None


def scenario_from_text(text: str, file: str = "<string>") -> Scenario:
    """Validate scenario YAML text; raise InputError with positioned problems."""
    data, smap = parse_yaml(text, file)
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise InputError(validation_problems(exc, smap, Scenario)) from None
    scenario._source_text = text
    scenario._source_file = file
    scenario._source_map = smap
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file."""
    p = Path(path)
    return scenario_from_text(read_text(p), str(p))


def scenario_to_yaml(scenario: Scenario) -> str:
    """The scenario as YAML: its source text when it came from a file, else a full dump."""
    src = getattr(scenario, "_source_text", None)
    if src:
        return src
    return yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False)
