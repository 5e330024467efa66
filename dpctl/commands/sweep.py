"""`dpctl sweep`: the options; the logic is `dpctl.sweep.command.sweep_command`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dpctl.commands.options import Address, Backend, SchedulerFile, Workers
from dpctl.commands.output import SIGNAL_EXIT_CODES, echo, err
from dpctl.sweep.command import sweep_command


def sweep(
    file: Annotated[Path, typer.Argument(help="sweep file (a YAML mapping with a sweep: key)",
                                         metavar="FILE")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="folder for the results (required, except with --emit-scenario)",
        metavar="DIR")] = None,
    workers: Workers = None,
    backend: Backend = "local",
    address: Address = None,
    scheduler_file: SchedulerFile = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue a killed sweep in --out")
                      ] = False,
    require_pass_rate: Annotated[str | None, typer.Option(
        "--require-pass-rate", help="exit 1 if the pass rate is below this (0.95 or 95%)",
        metavar="RATE")] = None,
    log_failures: Annotated[bool, typer.Option(
        "--log-failures", help="write an MCAP log (and a scenario file) per failing row")
    ] = False,
    chunk_size: Annotated[int | None, typer.Option(
        "--chunk-size", help="rows per kernel call (default: up to 200)", metavar="N")] = None,
    emit_scenario: Annotated[str | None, typer.Option(
        "--emit-scenario", help="print the scenario file of one row (index, name or "
        "scenario_id) and exit", metavar="ROW")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress bar, short summary")
                     ] = False,
) -> None:
    """Run a grid or Monte Carlo sweep; print the pass rate and worst cases.

    Exit codes: 0 done (and the pass rate at least --require-pass-rate),
    1 the pass rate is below it, 2 invalid input or usage.
    """
    try:
        code = sweep_command(
            file, out, workers=workers, backend=backend, address=address,
            scheduler_file=scheduler_file, resume=resume, require_pass_rate=require_pass_rate,
            log_failures=log_failures, chunk_size=chunk_size, emit_scenario=emit_scenario,
            quiet=quiet, echo=echo)
    except (KeyboardInterrupt, SystemExit) as exc:
        if isinstance(exc, KeyboardInterrupt) or exc.code in SIGNAL_EXIT_CODES:
            say_how_to_resume(out)
        raise
    raise typer.Exit(code)


def say_how_to_resume(out: Path | None) -> None:
    """After a Ctrl-C or SIGTERM: what an interrupted sweep kept, and how to go on."""
    chunks = out / "chunks" if out is not None else None
    n_done = len(list(chunks.glob("chunk-*.parquet"))) if chunks and chunks.is_dir() else 0
    if n_done:
        err(f"{n_done} finished chunk{'s' if n_done != 1 else ''} kept in {out}: the same "
            "command with --resume goes on from there")
