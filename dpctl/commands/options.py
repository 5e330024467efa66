"""Options that several commands share, declared once (same name, metavar and help)."""

from __future__ import annotations

from typing import Annotated, Literal

import typer

Workers = Annotated[int | None, typer.Option(
    "--workers", help="worker processes (default: the CPU count)", metavar="N")]
Backend = Annotated[Literal["local", "dask"], typer.Option(
    "--backend", help="local: a process pool; dask: a Dask cluster (--address, "
    "--scheduler-file, or a new LocalCluster)")]
Address = Annotated[str | None, typer.Option(
    "--address", help="Dask scheduler, e.g. tcp://host:8786", metavar="URL")]
SchedulerFile = Annotated[str | None, typer.Option(
    "--scheduler-file", help="Dask scheduler file", metavar="FILE")]
Force = Annotated[bool, typer.Option(
    "--force", help="replace an earlier output of the same command in --out")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="no progress lines")]
