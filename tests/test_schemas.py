"""schemas/ holds exactly what the code generates: a stale schema fails here."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import yaml

from dpctl.schemas import all_schemas, dumps

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "schemas"


def test_schema_files_are_up_to_date() -> None:
    expected = all_schemas()
    on_disk = {p.name for p in SCHEMAS.glob("*.json")}
    assert on_disk == set(expected), "run `dpctl schema --write schemas` to regenerate"
    for name, schema in expected.items():
        assert (SCHEMAS / name).read_text() == dumps(schema), (
            f"schemas/{name} is stale; run `dpctl schema --write schemas`")


def test_paper_scenarios_validate_against_the_exported_schema() -> None:
    schema = json.loads((SCHEMAS / "scenario.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for p in sorted((ROOT / "scenarios" / "paper").glob("*.yaml")):
        errors = list(validator.iter_errors(yaml.safe_load(p.read_text())))
        assert not errors, (p.name, errors[:1])
    bad = yaml.safe_load((ROOT / "scenarios" / "paper" / "fig7.yaml").read_text())
    bad["controller"]["gains"]["k9"] = 1.0
    assert list(validator.iter_errors(bad))
