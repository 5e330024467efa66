"""`dpctl report`: recompute verdicts from MCAP logs and sweep folders; write reports."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dpctl.commands.output import echo
from dpctl.errors import InputError
from dpctl.paths import check_output_dir
from dpctl.report.build import run_report


def report(
    paths: Annotated[list[str], typer.Argument(
        help="MCAP logs, folders of logs, globs, or sweep output folders (with results.parquet)",
        metavar="PATH...")],
    out: Annotated[Path, typer.Option("--out", help="folder for the report pages and figures",
                                      metavar="DIR")] = Path("report"),
    fmt: Annotated[str, typer.Option(
        "--format", help="md, html, json, or several comma-separated (md and html have figures)",
        metavar="md|html|json[,...]")] = "md,html",
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print one line per log")
                     ] = False,
) -> None:
    """Recompute verdicts from MCAP logs; write Markdown/HTML/JSON reports with figures.

    Exit codes: 0 all pass and agree with the run, 1 a failure or a
    disagreement, 2 a bad log or invalid usage.
    """
    bad_out = check_output_dir(out, "--out")
    if bad_out:
        raise InputError(bad_out)
    raise typer.Exit(run_report(paths, out, fmt, quiet=quiet, echo=echo).exit_code)
