"""YAML loading with line/column tracking, duplicate-key rejection and readable errors: every
problem of a file at once (a YAML syntax error alone) as ``file:line:col: field.path: message``,
1-based, at the key or value concerned (a missing key: at its parent's key)."""

from __future__ import annotations

import difflib
import math
import re
import typing
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from dpctl.errors import InputError, Problem
from dpctl.scenario.files import MAX_YAML_BYTES, read_text
from dpctl.scenario.models import RULE_ERROR, Scenario
from dpctl.scenario.options import read_schedule_csv

Loc = tuple[str | int, ...]

#: a document that expands (through aliases) to more nodes than this is refused
MAX_NODES = 50_000
#: a document nested deeper than this is refused while it is parsed
MAX_DEPTH = 64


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

    def anchor(self, loc: Loc) -> tuple[int, int]:
        """The value at loc if the file gives it, else the key of its nearest given ancestor
        (where a missing key would be added)."""
        if loc in self.values:
            return self.values[loc]
        return self.position(loc[:-1], key=True) if loc else (1, 1)


# -- YAML ------------------------------------------------------------------------------------

class _LimitError(Exception):
    """The document broke a size limit while it was composed."""

    def __init__(self, mark: Any, message: str):
        super().__init__(message)
        self.mark, self.message = mark, message


class _GuardedLoader(yaml.SafeLoader):
    """The safe loader, refusing a document too large or too deep while it composes it."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._nodes = 0
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise _LimitError(self.peek_event().start_mark, f"the document holds more than "
                         f"{MAX_NODES} values; a dpctl file is much smaller: split it")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _LimitError(self.peek_event().start_mark, f"nested more than {MAX_DEPTH} "
                             "levels deep; a dpctl file needs a handful: flatten it")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _mark(node: yaml.Node) -> tuple[int, int]:
    return node.start_mark.line + 1, node.start_mark.column + 1


def _walk(node: yaml.Node, loc: Loc, smap: SourceMap, problems: list[Problem],
          budget: list[int], stack: set[int]) -> None:
    budget[0] -= 1
    if budget[0] < 0 or id(node) in stack:
        return
    smap.values[loc] = _mark(node)
    if isinstance(node, yaml.MappingNode):
        stack.add(id(node))
        seen: dict[Any, yaml.Node] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            if key in seen:
                line, col = _mark(key_node)
                first = seen[key].start_mark.line + 1
                problems.append(Problem(
                    smap.file, line, col, ".".join(map(str, (*loc, key))),
                    f"duplicate key '{key}' (first given on line {first}); YAML would silently "
                    "keep only the last one: delete one of them",
                ))
            seen[key] = key_node
            # positions follow the value the document keeps (the last one)
            smap.keys[(*loc, key)] = _mark(key_node)
            _walk(value_node, (*loc, key), smap, problems, budget, stack)
        stack.discard(id(node))
    elif isinstance(node, yaml.SequenceNode):
        stack.add(id(node))
        for i, item in enumerate(node.value):
            _walk(item, (*loc, i), smap, problems, budget, stack)
        stack.discard(id(node))


_SYNTAX_HINTS = [
    (re.compile(r"found character '\\t'"),
     lambda e: "a tab character: YAML indents with spaces only; replace the tab by spaces"),
    (re.compile(r"mapping values are not allowed here"),
     lambda e: "unexpected ':' (is this line indented deeper than its key, or a value holding "
               "': ' that needs quotes?)"),
    (re.compile(r"expected <block end>, but found"),
     lambda e: "this line's indentation does not fit the lines above; indent it exactly like "
               "its sibling keys"),
    (re.compile(r"could not find expected ':'"),
     lambda e: "a key without ':'" + _ctx(e, " (in the key at line {line}, col {col})")
               + "; write key: value"),
    (re.compile(r"expected ',' or '\]'"),
     lambda e: "this '[' is not closed" + _at(e) + "; add ']'"),
    (re.compile(r"expected ',' or '\}'"),
     lambda e: "this '{' is not closed" + _at(e) + "; add '}'"),
    (re.compile(r"found unexpected end of stream"),
     lambda e: "this quote is not closed (the file ends inside it); add the closing quote"),
    (re.compile(r"found undefined alias"),
     lambda e: f"{e.problem}: an alias *name needs an anchor &name earlier in the file"),
    (re.compile(r"but found another document"),
     lambda e: "a second YAML document ('---'): a dpctl file holds exactly one; remove it"),
    (re.compile(r"could not determine a constructor for the tag '([^']*)'"),
     lambda e: f"unsupported YAML tag '{_tag(e)}': dpctl files hold plain values; remove it"),
    (re.compile(r"found unhashable key"),
     lambda e: "a key must be a plain word, not a list or mapping"),
]


def _ctx(exc: yaml.MarkedYAMLError, fmt: str) -> str:
    m = exc.context_mark
    return fmt.format(line=m.line + 1, col=m.column + 1) if m is not None else ""


def _at(exc: yaml.MarkedYAMLError) -> str:
    m = exc.problem_mark
    return f" (the parser gave up at line {m.line + 1}, col {m.column + 1})" if m else ""


#: errors about something left open: point at where it was opened
_OPENED = re.compile(r"expected ',' or|found unexpected end of stream")


def _tag(exc: yaml.MarkedYAMLError) -> str:
    found = re.search(r"tag '([^']*)'", exc.problem or "")
    tag = found.group(1) if found else "?"
    return tag.replace("tag:yaml.org,2002:", "!!")


def _yaml_problem(exc: yaml.MarkedYAMLError, file: str) -> Problem:
    what = exc.problem or str(exc)
    mark = exc.problem_mark or exc.context_mark
    if exc.context_mark is not None and _OPENED.search(what):
        mark = exc.context_mark
    line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
    for pattern, hint in _SYNTAX_HINTS:
        if pattern.search(what):
            return Problem(file, line, col, "", f"YAML syntax error: {hint(exc)}")
    if exc.context:
        what += f" ({exc.context}" + _ctx(exc, " at line {line}, col {col}") + ")"
    return Problem(file, line, col, "", f"YAML syntax error: {what}")


def parse_yaml_lenient(text: str, file: str) -> tuple[Any, SourceMap, list[Problem]]:
    """Parse YAML text into plain data, a source map and the problems that still let it be read
    (duplicate keys: the last one kept); InputError on anything worse."""
    smap = SourceMap(file)

    def whole_file(message: str) -> InputError:
        return InputError([Problem(file, 1, 1, "", message)])

    if len(text) > MAX_YAML_BYTES:
        raise whole_file(f"{len(text)} characters, more than the {MAX_YAML_BYTES} a dpctl YAML "
                         "file may hold")
    problems: list[Problem] = []
    budget = [MAX_NODES]
    try:
        node = yaml.compose(text, Loader=_GuardedLoader)
        if node is None:
            raise whole_file("the file holds no YAML data (it is empty or only comments); "
                             "expected a mapping (key: value lines)")
        _walk(node, (), smap, problems, budget, set())
        if budget[0] < 0:
            raise whole_file(f"the document expands to more than {MAX_NODES} nodes "
                             "(aliases?); write it out plainly")
        data = yaml.SafeLoader("").construct_document(node)
    except _LimitError as exc:
        m = exc.mark
        raise InputError([Problem(file, m.line + 1, m.column + 1, "", exc.message)]) from None
    except RecursionError:
        raise whole_file(f"nested too deeply (more than {MAX_DEPTH} levels); flatten it"
                         ) from None
    except yaml.MarkedYAMLError as exc:
        raise InputError([_yaml_problem(exc, file)]) from None
    except yaml.YAMLError as exc:
        raise whole_file(f"YAML error: {exc}") from None
    if not isinstance(data, dict):
        line, col = _mark(node)
        kind = {list: "a list", str: "a single text value"}.get(
            type(data), "a single value")  # type: ignore[call-overload]
        raise InputError([Problem(file, line, col, "", f"expected a YAML mapping (key: value "
                                  f"lines) at the top level, got {kind}")])
    return data, smap, problems


def parse_yaml(text: str, file: str) -> tuple[Any, SourceMap]:
    """Parse YAML text into plain data plus a source map; raise InputError on bad YAML or
    duplicate keys."""
    data, smap, problems = parse_yaml_lenient(text, file)
    if problems:
        raise InputError(problems)
    return data, smap


# -- pydantic errors -> positioned problems -------------------------------------------------

def _branches(annotation: Any) -> list[Any]:
    """The alternatives of an annotation: Optional/Union arms, Annotated unwrapped."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _branches(typing.get_args(annotation)[0])
    if origin is typing.Union or type(annotation).__name__ == "UnionType":
        return [b for a in typing.get_args(annotation) for b in _branches(a)
                if b is not type(None)]
    return [annotation]


def _descend(annotation: Any, part: str | int) -> Any:
    """The annotation of `part` (field, dict key, list item) inside `annotation`, or None."""
    for b in _branches(annotation):
        if isinstance(b, type) and issubclass(b, BaseModel):
            info = b.model_fields.get(str(part))
            if info is not None:
                return info.annotation
        origin = typing.get_origin(b)
        args = typing.get_args(b)
        if origin is dict and len(args) == 2:
            return args[1]
        if origin in (list, tuple, set, frozenset) and args and isinstance(part, int):
            return args[0] if origin is not tuple or len(args) == 2 and args[1] is ... else (
                args[part] if part < len(args) else None)
    return None


def _model_at(model: type[BaseModel], loc: Loc) -> type[BaseModel] | None:
    """The pydantic model class that sits at loc inside `model`, if any."""
    current: Any = model
    for part in loc:
        current = _descend(current, part)
        if current is None:
            return None
    models = [b for b in _branches(current) if isinstance(b, type) and issubclass(b, BaseModel)]
    return models[0] if models else None


#: the names pydantic gives the branches of a union in error locations
_BRANCH_TAGS = {"str", "int", "float", "bool", "none", "list", "dict", "tuple", "set",
                "literal", "any", "bytes", "json-or-python", "lax-or-strict", "chain",
                "nullable", "union", "tagged-union", "model", "default"}


def _yaml_loc(raw: Iterable[Any], smap: SourceMap, prefix: Loc,
              model: type[BaseModel]) -> tuple[Loc, bool]:
    """The error location as a YAML path, and whether a union tag was dropped from it."""
    kept: list[str | int] = []
    dropped = False
    for part in raw:
        here = (*prefix, *kept, part)
        is_tag = isinstance(part, str) and here not in smap.values and (
            "[" in part or part in _BRANCH_TAGS or (
                part[:1].isupper() and part.isidentifier()
                and part not in getattr(_model_at(model, tuple(kept)), "model_fields", {})))
        if is_tag:
            dropped = True
            continue
        kept.append(part)
    return (*prefix, *kept), dropped


def _show(v: Any) -> str:
    """A value as YAML would write it (for 'got ...')."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return ".nan"
        if math.isinf(v):
            return ".inf" if v > 0 else "-.inf"
        return f"{v:g}"
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list | tuple):
        return "a list"
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "...'"


_OPS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
#: pydantic error types said in one phrase (then "(got ...)")
_PLAIN = {"int_parsing": "must be a whole number", "int_type": "must be a whole number",
          "int_from_float": "must be a whole number", "bool_parsing": "must be true or false",
          "bool_type": "must be true or false", "list_type": "must be a list [...]",
          "tuple_type": "must be a list [...]", "invalid_key": "keys must be text"}


def error_path(err: Any) -> str:
    """The dotted field path of a pydantic error, without the union-branch tags (``[...]``)."""
    return ".".join(str(p) for p in err["loc"] if "[" not in str(p))


def error_message(err: Any) -> str:
    """The words dpctl uses for one pydantic error (an item of `ValidationError.errors()`), the
    value shown as YAML writes it."""
    kind = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    got = f" (got {_show(value)})"
    if kind == RULE_ERROR:
        return err["msg"]
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        if value is None:
            return "is empty; expected a mapping of keys to values"
        return f"must be a mapping of keys to values{got}"
    nonfinite = isinstance(value, float) and not math.isfinite(value) or (
        isinstance(value, str) and value.strip().lower().lstrip("+-.") in ("nan", "inf"))
    if kind == "finite_number" or (nonfinite and kind in _OPS):
        return f"must be a finite number{got}; .nan and .inf are not allowed"
    if kind in _OPS:
        bound = next(iter(ctx.values()), "?")
        return f"must be {_OPS[kind]} {f'{bound:g}' if isinstance(bound, float) else bound}{got}"
    if kind in ("float_parsing", "float_type", "number_not_bool"):
        return f"must be a number{got}" + ("; write it without quotes" if isinstance(
            value, str) and value.strip()[:1].isdigit() else "")
    if kind == "string_type":
        return f"must be text{got}" + ("; put it in quotes" if isinstance(
            value, int | float | bool) else "")
    if kind == "string_too_short":
        return "must not be empty"
    if kind in _PLAIN:
        return f"{_PLAIN[kind]}{got}"
    if kind == "too_short" and "min_length" in ctx:
        return f"must hold at least {ctx['min_length']} item(s)"
    if kind == "too_long" and "max_length" in ctx:
        return f"must hold at most {ctx['max_length']} item(s)"
    if kind == "literal_error":
        options = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        msg = f"must be one of {', '.join(options)}{got}"
        guess = difflib.get_close_matches(str(value), options, n=1, cutoff=0.6) or [
            o for o in options if isinstance(value, str) and value and o.startswith(value)][:1]
        return msg + (f"; did you mean '{guess[0]}'?" if guess else "")
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    elif msg.startswith("Input should"):
        msg = "should" + msg[len("Input should"):]
    if "input" in err and not isinstance(value, dict | list):
        msg += got
    return msg


def _description(model: type[BaseModel], loc: Loc) -> str:
    parent = _model_at(model, loc[:-1])
    info = parent.model_fields.get(str(loc[-1])) if parent is not None else None
    return f" ({info.description})" if info is not None and info.description else ""


def validation_problems(
    exc: ValidationError, smap: SourceMap, model: type[BaseModel], prefix: Loc = ()
) -> list[Problem]:
    """Pydantic errors as Problems positioned on their YAML nodes (`prefix`: where the data
    sits in the document, e.g. ('sweep', 'base'))."""
    located = [(*_yaml_loc(err["loc"], smap, prefix, model), err)
               for err in exc.errors(include_url=False)]
    # a union reports every branch; keep the branch that got furthest, merge ties
    branched_at = {loc for loc, b, _ in located if b}
    deeper = {pt for pt in branched_at
              if any(len(lc) > len(pt) and lc[:len(pt)] == pt for lc, _, _ in located)}
    unknown = {(lc[:-1], str(lc[-1])) for lc, _, e in located if e["type"] == "extra_forbidden"}

    problems: list[Problem] = []
    merged: dict[Loc, int] = {}
    for loc, branched, err in located:
        kind = err["type"]
        rel = loc[len(prefix):]
        field_path = ".".join(excerpt(p) for p in loc)
        if branched and loc in deeper:
            continue  # a branch that failed at the top, while another branch went deeper
        if kind == "extra_forbidden":
            line, col = smap.position(loc, key=True)
            parent = _model_at(model, rel[:-1])
            choices = list(parent.model_fields) if parent else []
            guess = difflib.get_close_matches(str(loc[-1]), choices, n=1, cutoff=0.6)
            hint = f"; did you mean '{guess[0]}'?" if guess else (
                f"; allowed keys: {', '.join(choices)}" if choices else "")
            msg = f"unknown key '{excerpt(loc[-1])}'{hint}"
        elif kind == "missing":
            parent_choices = _model_at(model, rel[:-1])
            typos = [k for p, k in unknown if p == loc[:-1]]
            if parent_choices is not None and difflib.get_close_matches(
                    str(loc[-1]), typos, n=1, cutoff=0.6):
                continue  # reported as "unknown key ...; did you mean '<this>'?"
            line, col = smap.anchor(loc)
            msg = f"missing required key '{loc[-1]}'{_description(model, rel)}"
        elif kind == RULE_ERROR:
            line, col = smap.anchor(loc)
            msg = error_message(err)
        else:
            line, col = smap.position(loc)
            msg = error_message(err)
        if branched and loc in merged:
            p = problems[merged[loc]]
            first = p.message.split(" (got ")[0]
            problems[merged[loc]] = Problem(p.file, p.line, p.col, p.field,
                                            f"{first} or {msg[len('must be '):]}"
                                            if msg.startswith("must be ") else p.message)
            continue
        if branched:
            merged[loc] = len(problems)
        problems.append(Problem(smap.file, line, col, field_path, msg))
    problems.sort(key=lambda p: (p.line, p.col))
    return problems


# -- files -----------------------------------------------------------------------------------

def excerpt(value: Any, width: int = 32) -> str:
    """A short, truncated excerpt of a value read from a file (errors never echo more)."""
    text = str(value)
    return text if len(text) <= width else text[:width - 3] + "..."


def not_a_scenario(data: dict[Any, Any]) -> str:
    """The problem of a mapping with no scenario key (another file by mistake), echoing none of
    its content."""
    keys = ", ".join(list(Scenario.model_fields)[:7])
    n = len(data)
    return (f"not a dpctl scenario: a mapping of {n:,} top-level key{'s' if n != 1 else ''}, "
            f"none of them a scenario key ({keys}, ...); give a scenario file")


def scenario_from_text(text: str, file: str = "<string>") -> Scenario:
    """Validate scenario YAML text.

    Parameters
    ----------
    text : str
        The YAML of one scenario file.
    file : str
        Name to report problems under (and the folder a schedule `file:` is relative to).

    Returns
    -------
    Scenario

    Raises
    ------
    InputError
        Every problem of the text at once, each with line, column and field.
    """
    return scenario_from_parsed(text, file, parse_yaml_lenient(text, file))


def scenario_from_parsed(text: str, file: str,
                         parsed: tuple[Any, SourceMap, list[Problem]]) -> Scenario:
    """`scenario_from_text` for text already parsed by `parse_yaml_lenient`."""
    data, smap, problems = parsed
    if not any(isinstance(k, str) and k in Scenario.model_fields for k in data):
        raise InputError([Problem(file, 1, 1, "", not_a_scenario(data))])
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        problems = [*problems, *validation_problems(exc, smap, Scenario)]
    if problems:
        raise InputError(sorted(problems, key=lambda p: (p.line, p.col)))
    _read_schedule_file(scenario, file, smap)
    scenario._source_text = text
    scenario._source_file = file
    scenario._source_map = smap
    return scenario


def _read_schedule_file(scenario: Scenario, file: str, smap: SourceMap) -> None:
    """Replace a current schedule's `file:` by the rows it holds (path relative to `file`)."""
    cur = scenario.current
    sch = cur.variation.schedule if cur is not None else None
    if sch is None or sch.file is None:
        return
    loc = ("current", "variation", "schedule", "file")
    base = Path(file).parent if file != "<string>" else Path.cwd()
    path = (base / sch.file) if not Path(sch.file).is_absolute() else Path(sch.file)
    line, col = smap.position(loc)
    try:
        rows = read_schedule_csv(path, scenario.simulation.max_current_samples)
    except InputError as exc:
        raise InputError([Problem(file, line, col, ".".join(loc), f"{p.file}: {p.message}")
                          for p in exc.problems]) from None
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise InputError([Problem(file, line, col, ".".join(loc), str(exc))]) from None
    sch.rows = rows
    sch.file = None
    sch._source = str(path)
    scenario._schedule_from_file = True


def checked_scenario(scenario: Any) -> Scenario:
    """The scenario to simulate, judged as it is now: itself when unchanged since validation
    (one `model_dump`, ~25 µs), else validated again (~0.25 ms) as a file with the same content
    would be; InputError positioned in its file, or named by the scenario."""
    if not isinstance(scenario, Scenario):
        raise InputError([Problem.usage("scenario", (
            f"must be a dpctl Scenario, got {type(scenario).__name__}; make one with "
            "dpctl.load_scenario or dpctl.scenario_from_text"))])
    try:
        now = scenario.model_dump(warnings=False)
    except Exception as exc:  # a field set to something pydantic cannot even dump
        raise InputError([Problem.usage("scenario", (
            f"cannot be read back ({type(exc).__name__}); a field was set to a value of the "
            "wrong type after validation"))]) from None
    if now == scenario._validated:
        return scenario
    smap = scenario._source_map
    file = scenario._source_file if smap is not None else None
    label = file or f"scenario {excerpt(getattr(scenario, 'name', '?'))!r}"
    try:
        fresh = Scenario.model_validate(now)
    except ValidationError as exc:
        problems = validation_problems(exc, smap if smap is not None else SourceMap(label),
                                       Scenario)
        why = ("changed after validation" if scenario._validated is not None
               else "never validated: made by Scenario.model_construct")
        # in the file it came from, where the field is written; else named by the field path
        problems = [Problem(p.file, p.line if file else 0, p.col if file else 0, p.field,
                            f"{p.message} ({why})") for p in problems]
        raise InputError(problems) from None
    for attr in ("_source_text", "_source_file", "_source_map", "_schedule_from_file"):
        setattr(fresh, attr, getattr(scenario, attr))
    if fresh._validated == now:
        scenario._validated = now  # valid as it is: the next call need not validate it again
        return scenario
    return fresh


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        A scenario YAML file (angles in degrees, SI units; see ``schemas/scenario.schema.json``).

    Returns
    -------
    Scenario
        The validated scenario (defaults filled in).

    Raises
    ------
    InputError
        Every problem of the file at once, each as ``file:line:col: field: message``.
    """
    p = Path(path)
    return scenario_from_text(read_text(p), str(p))


def scenario_to_yaml(scenario: Scenario) -> str:
    """The scenario as YAML: its source text when it came from a file, else a full dump."""
    src = getattr(scenario, "_source_text", None)
    if src and not getattr(scenario, "_schedule_from_file", False):
        return src
    return yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False)
