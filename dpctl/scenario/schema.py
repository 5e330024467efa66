"""JSON Schema export of the file formats and log messages (the files under `schemas/`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dpctl.scenario.models import Scenario


def scenario_schema() -> dict[str, Any]:
    schema = Scenario.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://dpctl.dev/schemas/scenario.schema.json"
    return schema


def all_schemas() -> dict[str, dict[str, Any]]:
    """File name -> schema, for everything under `schemas/`."""
    from dpctl.log.schemas import DPCTL_TOPICS

    out = {"scenario.schema.json": scenario_schema()}
    for name, factory in DPCTL_TOPICS.values():
        out[f"{name}.schema.json"] = factory()
    from dpctl.sweep.models import sweep_schema

    out["sweep.schema.json"] = sweep_schema()
    return out


def dumps(schema: dict[str, Any]) -> str:
    return json.dumps(schema, indent=2, sort_keys=False) + "\n"


def write_schemas(directory: str | Path) -> list[Path]:
    """(Re)generate every schema file in `directory`."""
    from dpctl.atomic import write_text_atomic

    d = Path(directory)
    return [write_text_atomic(d / name, dumps(s)) for name, s in all_schemas().items()]
