"""`dpctl schema`: print or write the JSON Schemas of dpctl's files and log messages."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer

from dpctl.schemas import all_schemas, dumps, write_schemas

_SCHEMAS = all_schemas()
#: every schema `--which` can name, in `dpctl.schemas.all_schemas` order
NAMES = tuple(k.removesuffix(".schema.json") for k in _SCHEMAS)

if TYPE_CHECKING:
    SchemaName = str
else:
    SchemaName = Literal[NAMES]


def schema(
    write: Annotated[Path | None, typer.Option(
        "--write", help="write every schema into this folder", metavar="DIR")] = None,
    which: Annotated[SchemaName, typer.Option(
        "--which", help="which schema to print: " + ", ".join(NAMES), metavar="NAME")
    ] = "scenario",
) -> None:
    """Print a JSON Schema of dpctl's files (or write all of them to a folder).

    Scenario, sweep, falsify, envelope and tune files, and each MCAP log message.
    """
    if write is not None:
        for p in write_schemas(write):
            typer.echo(str(p))
        return
    typer.echo(dumps(_SCHEMAS[f"{which}.schema.json"]), nl=False)
