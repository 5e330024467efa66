"""JSON Schema export of the file formats (the files under `schemas/`), made standard in one
place so that editors and validators apply it as `dpctl validate` does: standard limit keywords,
the paper's gain constraints as ``if``/``else``, human titles, unit-bearing descriptions and
examples, no ``$id`` (files are referenced by relative path). Rules between fields, finite
numbers and exponent-form percentages are checked by `dpctl validate` only.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterator
from typing import Any

from dpctl.scenario.models import Scenario, first_model
from dpctl.units import UNIT_SUFFIXES
from dpctl.units import unit_from_name as _unit

DRAFT = "https://json-schema.org/draft/2020-12/schema"

#: pydantic's constraint keywords -> JSON Schema's
STANDARD_KEYWORDS = {"gt": "exclusiveMinimum", "ge": "minimum", "lt": "exclusiveMaximum",
                     "le": "maximum"}

#: a complete scenario (the paper's Fig. 7 set-up): the schema's example, and the example
#: value of every field that has no default
EXAMPLE: dict[str, Any] = {
    "name": "fig7",
    "description": "Fig. 7: unknown current (only vmax = 0.1 m/s), beta_c = 160 deg",
    "current": {"speed_mps": 0.1, "direction_deg": 160},
    "controller": {"knows_current": False, "vmax_mps": 0.1, "r0_m": 0.15,
                   "gains": {"k1": 0.2, "k2": 4, "k3": 2, "k4": 4, "k5": 4, "ku": 5, "kr": 5}},
    "initial": {"x": -1.0, "y": -0.5, "psi_deg": 0},
    "simulation": {"duration_s": 40, "dt_s": 0.001, "log_rate_hz": 100},
    "criteria": {"enter_within_s": 20, "eps_m": 0.2, "heading_tol_deg": 5,
                 "min_dwell_s": 0.05},
}

#: the paper's gain constraints: gain -> exclusive lower bound
GAIN_BOUNDS = {"k1": 0, "k2": 0, "k3": 1, "k4": 0, "k5": 0, "ku": 0, "kr": 0}


# -- the pieces ------------------------------------------------------------------------------

def _nodes(node: Any) -> Iterator[dict[str, Any]]:
    """Every mapping in a schema (depth first)."""
    if isinstance(node, dict):
        yield node
        for v in node.values():
            yield from _nodes(v)
    elif isinstance(node, list):
        for v in node:
            yield from _nodes(v)


def standard_keywords(schema: dict[str, Any]) -> None:
    """Rename pydantic's constraint keywords to JSON Schema's, everywhere (in place)."""
    for node in _nodes(schema):
        if not isinstance(node.get("type", node.get("anyOf")), str | list):
            continue
        for ours, std in STANDARD_KEYWORDS.items():
            if ours in node and not isinstance(node[ours], dict):
                node[std] = node.pop(ours)


_UNIT_TOKENS = {"kg", "m", "s", "N", "Hz", "deg", "rad", "1", "m^2", "percent", "%"}


def _tail_unit(description: str) -> str | None:
    """'surge inertia incl. added mass, kg' -> 'kg': a last clause made of unit tokens."""
    m = re.search(r",\s*([^,]{1,12})$", description.strip())
    if m and all(tok in _UNIT_TOKENS for tok in re.split(r"[ /]", m.group(1)) if tok):
        return m.group(1)
    return None


def field_doc(path: str) -> tuple[str | None, str | None]:
    """The unit and description of a scenario field by its dotted path
    (``initial.x`` -> ``('m', 'initial x position, m')``); (None, None) for no field."""
    model: Any = Scenario
    info = None
    for part in path.split("."):
        fields = getattr(model, "model_fields", None)
        if fields is None or part not in fields:
            return None, None
        info = fields[part]
        model = first_model(info.annotation)
    if info is None:
        return None, None
    desc = info.description
    name = path.rsplit(".", 1)[-1]
    return _unit(name) or (_tail_unit(desc) if desc else None), desc


def _head(description: str) -> str:
    """The description's first clause without its unit and trailing remarks."""
    d = description.strip()
    while True:
        before = d
        d = re.sub(r"\s+\([^()]{4,}\)$", "", d).strip()  # (default: ...), (Fig. 10: ...)
        if _tail_unit(d):
            d = d[: d.rfind(",")].strip()
        if d == before:
            break
    head, _, rest = d.partition(": ")
    if rest and ("_" in head or head.startswith("kind ")):  # 'kind schedule: explicit ...'
        head = rest
    head = head.split("; ")[0].strip()
    if len(head) > 60:
        head = re.sub(r"\s*\([^()]*\)", "", head).split(", ")[0]
    return head if len(head.split()) > 1 and len(head) <= 60 else ""


def title_of(name: str, description: str | None) -> str:
    """A human title: the description's first clause, capitalised, with the unit
    (``dt_s`` + 'RK4 step, s' -> 'RK4 step (s)'), else the name in words ('Knows current')."""
    unit = _unit(name) or (_tail_unit(description) if description else None)
    words = _head(description) if description else ""
    if words:
        if not re.search(r"[0-9_=]", words.split()[0]):
            words = words[0].upper() + words[1:]
    else:
        stem = name[: -len("_per_s")] + " per s" if name.endswith("_per_s") else name
        for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
            if stem.endswith(suffix) and _unit(stem) == UNIT_SUFFIXES[suffix]:
                stem = stem[: -len(suffix)]
                break
        # a symbol (x, psi, u_r) stays as written; words are capitalised
        symbol = len(stem) <= 3 or ("_" in stem and len(stem) <= 4)
        words = stem if symbol else (stem[0].upper() + stem[1:]).replace("_", " ")
    return f"{words} ({unit})" if unit and not words.endswith(f"({unit})") else words


def _model_title(name: str) -> str:
    """'GaussMarkovSpeed' -> 'Gauss-Markov speed'."""
    words = re.sub(r"(?<=[a-z])(?=[A-Z])", " ", name).split()
    text = " ".join([words[0], *(w.lower() for w in words[1:])]) if words else name
    return text.replace("Gauss markov", "Gauss-Markov")


def _example_at(path: tuple[str, ...]) -> Any:
    node: Any = EXAMPLE
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node


def _resolve(schema: dict[str, Any], node: dict[str, Any]) -> dict[str, Any] | None:
    """The model a property refers to (directly, or as the non-null branch of an anyOf)."""
    for cand in [node, *node.get("anyOf", [])]:
        ref = cand.get("$ref")
        if isinstance(ref, str) and ref.startswith("#/$defs/"):
            return schema["$defs"].get(ref.split("/")[-1])
    return None


#: models whose fields mirror the vehicle's: (title, description) templates, from the
#: vehicle field's own description
MIRRORS = {
    "ControllerModel": ("{name} of the controller's model",
                        "the controller's {desc} (unset: the plant's)"),
    "ModelErrorPct": ("{name} error (%)", "relative error of the controller's {name} "
                      "({desc}) against the plant's, percent: +20 or '+20 %'"),
}


def _mirror(schema: dict[str, Any]) -> None:
    """Descriptions and titles of the fields that mirror the vehicle's (in place)."""
    vehicle = schema.get("$defs", {}).get("Vehicle", {}).get("properties", {})
    for def_name, (title, desc) in MIRRORS.items():
        for name, prop in schema.get("$defs", {}).get(def_name, {}).get("properties", {}).items():
            if name in vehicle and not prop.get("description"):
                prop["description"] = desc.format(name=name, desc=vehicle[name]["description"])
                prop["title"] = title.format(name=name)


def annotate(schema: dict[str, Any]) -> None:
    """Titles, unit-bearing descriptions and examples for every property (in place)."""
    _mirror(schema)
    for def_name, model in schema.get("$defs", {}).items():
        model["title"] = _model_title(def_name)
    paths: dict[int, tuple[str, ...]] = {id(schema): ()}
    stack = [schema]
    while stack:
        model = stack.pop()
        here = paths[id(model)]
        for name, prop in model.get("properties", {}).items():
            desc = prop.get("description")
            unit = _unit(name)
            prop.setdefault("title", title_of(name, desc))
            if prop["title"] == name.replace("_", " ").title():  # pydantic's: 'dt_s' -> 'Dt S'
                prop["title"] = title_of(name, desc)
            if desc and unit and not re.search(rf"(^|[ ,(]){re.escape(unit)}([ ,;)]|$)", desc):
                prop["description"] = f"{desc}, {unit}"
            elif not desc and unit:
                prop["description"] = f"{prop['title'].rsplit(' (', 1)[0]}, in {unit}"
            if "examples" not in prop:
                value = prop["default"] if prop.get("default") is not None else \
                    _example_at((*here, name))
                if value is not None and not isinstance(value, dict | list):
                    prop["examples"] = [value]
            sub = _resolve(schema, prop)
            if sub is not None and not prop.get("description") and sub.get("description"):
                prop["description"] = sub["description"]
            if sub is not None and id(sub) not in paths:
                paths[id(sub)] = (*here, name)
                stack.append(sub)


def gain_constraints(schema: dict[str, Any]) -> None:
    """The paper's gain constraints on the controller, unless allow_gain_violations is true."""
    ctrl = schema.get("$defs", {}).get("Controller")
    if ctrl is None:
        return
    ctrl["if"] = {"properties": {"allow_gain_violations": {"const": True}},
                  "required": ["allow_gain_violations"]}
    ctrl["else"] = {"properties": {"gains": {"properties": {
        k: {"exclusiveMinimum": lo, "description": f"the paper's constraint: {k} > {lo}"}
        for k, lo in GAIN_BOUNDS.items()}}}}


#: a percentage written as text ('+20 %', '-15.5%') that is > -100, as `ModelErrorPct` reads it
PERCENT_TEXT = r"^\s*(\+?\d+(\.\d*)?|-0*\d{1,2}(\.\d*)?)\s*%?\s*$"


def percent_text(schema: dict[str, Any]) -> None:
    """Model errors may be written '+20 %' too: a string branch beside the number (in place)."""
    model = schema.get("$defs", {}).get("ModelErrorPct", {})
    for prop in model.get("properties", {}).values():
        branches = prop.get("anyOf")
        if branches is not None and not any(b.get("type") == "string" for b in branches):
            branches.insert(1, {"type": "string", "pattern": PERCENT_TEXT})


def standardise(schema: dict[str, Any], example: dict[str, Any] | None = None
                ) -> dict[str, Any]:
    """A pydantic export made standard (see the module docstring); returns a new schema."""
    out = copy.deepcopy(schema)
    out.pop("$id", None)
    standard_keywords(out)
    gain_constraints(out)
    percent_text(out)
    annotate(out)
    out = {"$schema": DRAFT, **{k: v for k, v in out.items() if k != "$schema"}}
    if example is not None:
        out["examples"] = [example]
    return out


# -- the files -------------------------------------------------------------------------------

def scenario_schema() -> dict[str, Any]:
    """The JSON Schema of scenario files (``schemas/scenario.schema.json``)."""
    return standardise(Scenario.model_json_schema(), EXAMPLE)
