"""Every JSON Schema dpctl publishes under `schemas/`: scenario, sweep, falsify, envelope and
tune files and each MCAP message. It sits above the rooms whose models it gathers (scenario, log,
sweep, falsify, tune), so none of them needs to import another for it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dpctl.atomic import write_text_atomic
from dpctl.falsify.models import envelope_schema, falsify_schema
from dpctl.log.schemas import DPCTL_TOPICS
from dpctl.scenario.schema import scenario_schema, standardise
from dpctl.sweep.models import sweep_schema
from dpctl.tune.models import tune_schema

#: the sweep schema's example
SWEEP_EXAMPLE = {"sweep": {"name": "ci-small", "base": "../paper/fig7.yaml", "combine": "grid",
                           "vary": {"current.direction_deg": {"range": {
                               "start": 0, "stop": 315, "step": 45}}}}}


def all_schemas() -> dict[str, dict[str, Any]]:
    """File name -> schema, for everything under `schemas/`."""
    out = {"scenario.schema.json": scenario_schema()}
    for name, factory in DPCTL_TOPICS.values():
        out[f"{name}.schema.json"] = factory()
    out["sweep.schema.json"] = standardise(sweep_schema(), SWEEP_EXAMPLE)
    out["falsify.schema.json"] = standardise(falsify_schema())
    out["envelope.schema.json"] = standardise(envelope_schema())
    out["tune.schema.json"] = standardise(tune_schema())
    return out


def dumps(schema: dict[str, Any]) -> str:
    """A schema as the text of its file."""
    return json.dumps(schema, indent=2, sort_keys=False) + "\n"


def write_schemas(directory: str | Path) -> list[Path]:
    """(Re)generate every schema file in `directory`."""
    d = Path(directory)
    return [write_text_atomic(d / name, dumps(s)) for name, s in all_schemas().items()]
