"""One schema, two validators that agree: for every numeric field with a limit, a value just
outside it is rejected by `dpctl validate` and by jsonschema (an independent validator reading
the exported schemas/*.schema.json), and a value just inside is accepted by both."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml

from dpctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "schemas"
BOUNDS = ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum")

FIG7: dict[str, Any] = yaml.safe_load((ROOT / "scenarios" / "paper" / "fig7.yaml").read_text())

# Valid scenarios that between them hold every section with a limited field.
OPTIONS = copy.deepcopy(FIG7) | {
    "actuators": {"tau_u_max_n": 20, "tau_r_max_nm": 5, "tau_u_rate_nps": 100,
                  "tau_r_rate_nmps": 50},
    "sensors": {"noise_std": {k: 0.01 for k in ("x_m", "y_m", "psi_deg", "u_r_mps", "v_r_mps",
                                                "r_degps", "u_mps", "v_mps")}, "seed": 3},
}
OPTIONS["controller"] = FIG7["controller"] | {
    "sample_rate_hz": 50, "model": {"m11": 5, "m22": 9, "m33": 0.05}}
ERRORS = copy.deepcopy(FIG7)
ERRORS["controller"] = FIG7["controller"] | {"model_error_pct": {
    k: 10 for k in ("m11", "m22", "m33", "Xu", "Xuu", "Nr", "Nrr")}}
ERRORS["current"] = FIG7["current"] | {"variation": {
    "kind": "uniform_deviation", "half_width_deg": 30, "hold_s": 1, "seed": 2}}
MARKOV = copy.deepcopy(FIG7)
MARKOV["current"] = FIG7["current"] | {"variation": {"kind": "gauss_markov", "seed": 4,
    "gauss_markov": {"sample_s": 0.2,
                     "speed": {"time_constant_s": 10, "sigma_mps": 0.01, "min_mps": 0,
                               "max_mps": 0.2},
                     "direction": {"time_constant_s": 10, "sigma_deg": 5,
                                   "max_deviation_deg": 30}}}}
R_EPS = copy.deepcopy(FIG7)
R_EPS["criteria"] = {"r_eps_m": 0.1, "max_tau_u": 50, "max_tau_r": 10}
# eps_m just above 0 needs a goal ball no larger than it (eps bounds |r| after entering it)
TINY_BALL = copy.deepcopy(FIG7)
TINY_BALL["controller"] = FIG7["controller"] | {"r0_m": 1e-4}
BASES = {"fig7": FIG7, "options": OPTIONS, "errors": ERRORS, "markov": MARKOV,
         "r_eps": R_EPS}
# duration_s just above 0 needs a smaller step (dt_s < duration_s)
FINE_STEP = copy.deepcopy(FIG7)
# (and, up to its maximum, resource limits that let it: they are checked against duration_s)
FINE_STEP["simulation"] = FIG7["simulation"] | {"dt_s": 1e-5, "max_steps": 10**15,
                                                "max_log_mb": 1e9}
# max_log_mb just above 0 needs a log of a few samples
SPARSE_LOG = copy.deepcopy(FIG7)
SPARSE_LOG["simulation"] = FIG7["simulation"] | {"log_rate_hz": 1e-6}
# max_steps at its minimum (2) needs a two-step run with at most two located events
TWO_STEPS = copy.deepcopy(FIG7)
TWO_STEPS["simulation"] = FIG7["simulation"] | {"duration_s": 2, "dt_s": 1,
                                                "max_events_per_s": 1}
SPECIAL_BASE = {("criteria", "eps_m"): TINY_BALL, ("criteria", "r_eps_m"): R_EPS,
                ("simulation", "duration_s"): FINE_STEP,
                ("simulation", "max_log_mb"): SPARSE_LOG, ("simulation", "max_steps"): TWO_STEPS}

SWEEP: dict[str, Any] = {"sweep": {
    "name": "limits", "base": {k: v for k, v in TINY_BALL.items() if k != "name"},
    "combine": "random", "samples": 3, "seed": 1, "report": {"worst": 2}, "criteria": {},
    "vary": {"current.direction_deg": {"distribution": {"uniform": [0, 360]}}}}}


SWEEP_R_EPS = copy.deepcopy(SWEEP)
SWEEP_R_EPS["sweep"]["base"]["criteria"] = {"enter_within_s": 20}


def _limited_fields(schema: dict[str, Any], node: dict[str, Any], path: tuple[str, ...],
                    seen: frozenset[str] = frozenset()) -> dict[tuple[str, ...], dict]:
    """Path -> {type, bounds} of every property with a numeric limit (through $refs, anyOf
    branches and the if/else of conditional constraints)."""
    out: dict[tuple[str, ...], dict] = {}
    ref = node.get("$ref")
    if ref:
        name = ref.split("/")[-1]
        if name in seen:
            return out
        return _limited_fields(schema, schema["$defs"][name], path, seen | {name})
    for key in ("anyOf", "oneOf", "allOf"):
        for branch in node.get(key, []):
            for p, info in _limited_fields(schema, branch, path, seen).items():
                out.setdefault(p, {"type": info["type"], "bounds": {}})["bounds"].update(
                    info["bounds"])
    if "else" in node:
        for p, info in _limited_fields(schema, node["else"], path, seen).items():
            out.setdefault(p, {"type": "number", "bounds": {}})["bounds"].update(info["bounds"])
    bounds = {k: node[k] for k in BOUNDS if k in node}
    if bounds:
        out.setdefault(path, {"type": node.get("type", "number"), "bounds": {}})[
            "bounds"].update(bounds)
    for name, prop in node.get("properties", {}).items():
        for p, info in _limited_fields(schema, prop, (*path, name), seen).items():
            entry = out.setdefault(p, {"type": info["type"], "bounds": {}})
            entry["bounds"].update(info["bounds"])
            if info["type"] != "number":
                entry["type"] = info["type"]
    return out


def _cases(kind: str, limits: dict[tuple[str, ...], dict]) -> list[tuple]:
    cases = []
    for path, info in sorted(limits.items()):
        integer = info["type"] == "integer"
        bounds = info["bounds"]
        lows = [v for k, v in bounds.items() if k in ("minimum", "exclusiveMinimum")]
        highs = [v for k, v in bounds.items() if k in ("maximum", "exclusiveMaximum")]
        for key, b in bounds.items():
            step = 1 if integer else max(abs(b) * 1e-6, 1e-12)
            tiny = 1 if integer else max(abs(b) * 1e-3, 1e-3)
            room = (min(highs) - max(lows)) / 2 if lows and highs else tiny
            tiny = min(tiny, room) if not integer else tiny
            if key == "minimum":
                outside, inside = b - step, b
            elif key == "exclusiveMinimum":
                outside, inside = b, b + tiny
            elif key == "maximum":
                outside, inside = b + step, b
            else:
                outside, inside = b, b - tiny
            cases.append((kind, ".".join(path), key, outside, False))
            cases.append((kind, ".".join(path), key, inside, True))
    return cases


def _schema(kind: str) -> dict[str, Any]:
    return json.loads((SCHEMAS / f"{kind}.schema.json").read_text())


SCENARIO_LIMITS = _limited_fields(_schema("scenario"), _schema("scenario"), ())
SWEEP_SCHEMA = _schema("sweep")
SWEEP_LIMITS = {p: i for p, i in _limited_fields(SWEEP_SCHEMA, SWEEP_SCHEMA, ()).items()
                if p[1] != "base"}
# a sweep of samples: 5,000,000 rows is valid, but validating it expands every row: that one
# "inside" case is left out (its "outside" case, 5,000,001, is kept)
CASES = [c for c in _cases("scenario", SCENARIO_LIMITS) + _cases("sweep", SWEEP_LIMITS)
         if not (c[1] == "sweep.samples" and c[2] == "maximum" and c[4])]


def _set(doc: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    for key in path[:-1]:
        doc = doc[key]
    doc[path[-1]] = value


def _base_for(kind: str, path: tuple[str, ...]) -> dict[str, Any]:
    if kind == "sweep":
        return SWEEP if path[-2] != "criteria" or path[-1] != "r_eps_m" else SWEEP_R_EPS
    if path in SPECIAL_BASE:
        return SPECIAL_BASE[path]
    for base in BASES.values():
        node: Any = base
        if all(isinstance(node, dict) and (node := node.get(k)) is not None for k in path[:-1]):
            return base
    raise AssertionError(f"no base scenario holds {'.'.join(path)}: add one to BASES")


def test_every_limit_is_a_standard_keyword_and_the_list_is_complete() -> None:
    text = (SCHEMAS / "scenario.schema.json").read_text()
    for pydantic_only in ('"gt"', '"ge"', '"lt"', '"le"'):
        assert pydantic_only not in text
    names = {".".join(p) for p in SCENARIO_LIMITS}
    # the fields issue 13 found accepted by editors, and the gains' conditional constraints
    assert {"controller.gains.k3", "vehicle.m11", "simulation.dt_s", "controller.r0_m",
            "current.speed_mps", "simulation.event_tolerance_s"} <= names
    assert SCENARIO_LIMITS[("controller", "gains", "k3")]["bounds"] == {"exclusiveMinimum": 1}
    assert len(SCENARIO_LIMITS) >= 60 and {".".join(p) for p in SWEEP_LIMITS} >= {
        "sweep.samples", "sweep.seed", "sweep.report.worst"}
    for base in (*BASES.values(), TINY_BALL):  # the bases themselves are valid for both
        jsonschema.Draft202012Validator(_schema("scenario")).validate(base)


@pytest.mark.parametrize("kind, field, keyword, value, valid", CASES,
                         ids=[f"{c[1]}-{c[2]}-{'in' if c[4] else 'out'}" for c in CASES])
def test_both_validators_agree_at_the_limit(kind, field, keyword, value, valid, tmp_path,
                                            capsys) -> None:
    path = tuple(field.split("."))
    doc = copy.deepcopy(_base_for(kind, path))
    _set(doc, path, value)
    validator = jsonschema.Draft202012Validator(_schema(kind))
    schema_errors = list(validator.iter_errors(doc))
    f = tmp_path / f"{kind}.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    code = main(["validate", str(f)])
    err = capsys.readouterr().err
    if valid:
        assert not schema_errors, [e.message for e in schema_errors]
        assert code == 0, err
    else:
        assert schema_errors, f"jsonschema accepts {field}: {value}"
        assert code == 2, f"dpctl validate accepts {field}: {value}"
        assert f"{path[-1]}" in err and f"{f}:" in err, err  # positioned at the field


@pytest.mark.parametrize("text, valid", [("+20 %", True), ("20%", True), ("-99.5 %", True),
                                         ("-100 %", False), ("-150%", False), ("lots", False)])
def test_percent_text_agrees(text, valid, tmp_path, capsys) -> None:
    doc = copy.deepcopy(ERRORS)
    doc["controller"]["model_error_pct"]["m22"] = text
    schema_ok = jsonschema.Draft202012Validator(_schema("scenario")).is_valid(doc)
    f = tmp_path / "pct.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert (main(["validate", str(f)]) == 0) is valid, capsys.readouterr().err
    assert schema_ok is valid


def test_shipped_files_name_their_schema_on_the_first_line() -> None:
    files = sorted((ROOT / "scenarios").rglob("*.yaml"))
    assert len(files) >= 10
    for f in files:
        first = f.read_text().splitlines()[0]
        kind = {"paper": "scenario", "sweeps": "sweep", "counterexamples": "scenario"}.get(
            f.parent.name, f.parent.name)
        up = "../" * len(f.relative_to(ROOT / "scenarios").parts)
        assert first == f"# yaml-language-server: $schema={up}schemas/{kind}.schema.json", f
        target = (f.parent / first.split("=", 1)[1]).resolve()
        assert target == (SCHEMAS / f"{kind}.schema.json").resolve() and target.exists()


def test_titles_descriptions_and_examples() -> None:
    s = _schema("scenario")
    assert "$id" not in s and "$id" not in SWEEP_SCHEMA
    sim = s["$defs"]["Simulation"]["properties"]
    assert sim["dt_s"]["title"] == "RK4 step (s)"
    assert sim["duration_s"]["examples"] == [40]  # required: from the schema's example
    assert s["$defs"]["Vehicle"]["properties"]["m11"]["title"] == (
        "Surge inertia incl. added mass (kg)")
    jsonschema.Draft202012Validator(s).validate(s["examples"][0])
    from dpctl.scenario.loader import scenario_from_text

    assert scenario_from_text(yaml.safe_dump(s["examples"][0])).name == "fig7"
    jsonschema.Draft202012Validator(SWEEP_SCHEMA).validate(SWEEP_SCHEMA["examples"][0])
    for d in s["$defs"].values():
        for name, prop in d.get("properties", {}).items():
            title = prop["title"]
            assert title and prop.get("description"), (name, prop)
            if name.endswith(("_s", "_m", "_deg", "_mps", "_hz")):  # not pydantic's "Dt S"
                assert title != name.replace("_", " ").title() and title.endswith(")"), title
