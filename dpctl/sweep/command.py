"""`dpctl sweep`: the command's logic (dpctl/cli.py only parses the options)."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dpctl.errors import EXIT_FAIL, EXIT_PASS, InputError, Problem
from dpctl.paths import required_out
from dpctl.scenario.loader import excerpt


def parse_rate(text: str | None) -> float | None:
    """0.95, 95% -> 0.95; None -> None."""
    if text is None:
        return None
    raw = text.strip()
    try:
        v = float(raw[:-1]) / 100 if raw.endswith("%") else float(raw)
    except ValueError:
        v = math.nan
    if not 0 <= v <= 1:
        raise InputError([Problem.usage("--require-pass-rate", (
            f"expects a fraction in [0, 1] or a percentage like 95% (got {excerpt(text, 60)!r})"))])
    return v


def _qty(v: Any, unit: str, fmt: str = ".4g", missing: str = "n/a") -> str:
    """``0.1234 m``; `missing` (no unit after it) for a value the row does not have."""
    return missing if v is None else f"{v:{fmt}} {unit}"


def worst_lines(recs: list[dict[str, Any]], axes: list[str], replay_dir: Path,
                meta: dict[str, Any]) -> list[str]:
    """The summary lines of the worst table rows (`meta`: the table's ``dpctl.sweep``)."""
    from dpctl.sweep.columns import axis_label, record_axis_value
    from dpctl.sweep.report import eps_text

    lines = []
    for r in recs:
        vals = " ".join(f"{a}={axis_label(record_axis_value(r, a, meta))}" for a in axes)
        what = ("failed: " + ", ".join(r["failed"])) if r["failed"] else "passed"
        lines.append(f"  {'PASS' if r['passed'] else 'FAIL'} {r['name']}  {vals}")
        eps = eps_text(r)
        limit = f"({'' if eps.startswith('eps') else 'eps '}limit {r['eps_limit_m']:g} m)"
        lines.append(f"       {what} | {eps} {limit} | entry "
                     f"{_qty(r['t_entry_s'], 's', '.3f', 'never')} | final error "
                     f"{_qty(r['final_error_m'], 'm')}")
        lines.append(f"       replay: dpctl run {replay_dir / (r['name'] + '.yaml')}")
    return lines


def sweep_command(
    file: Path, out: Path | None, *, workers: int | None, backend: str, address: str | None,
    scheduler_file: str | None, resume: bool, require_pass_rate: str | None,
    log_failures: bool, chunk_size: int | None, emit_scenario: str | None, quiet: bool,
    echo: Callable[[str], None] = print,
) -> int:
    """Run the sweep command; return the exit code (InputError for bad input)."""
    from dpctl.sweep.load import load_sweep

    rate_required = parse_rate(require_pass_rate)
    sweep = load_sweep(file)
    if emit_scenario is not None:
        from dpctl.sweep.replay import replay_header, scenario_yaml

        row = sweep.find(emit_scenario)
        if row is None:
            raise InputError([Problem.usage("--emit-scenario", (
                f"names no row {excerpt(emit_scenario, 60)!r} in sweep {sweep.name} "
                f"({len(sweep.rows)} rows: "
                "give an index, a row name or a scenario_id)"))])
        rec = {"index": row.index, "scenario_id": row.scenario_id, **row.values}
        echo(scenario_yaml(row.scenario_json, replay_header(sweep.name, rec, sweep.axes))
             .rstrip("\n"))
        return EXIT_PASS
    out = required_out(out)

    from dpctl.sweep.backends import check_environment
    from dpctl.sweep.engine import run_sweep

    check_environment()  # before the kernel is prepared or anything is written

    if backend == "local" or (address is None and scheduler_file is None):
        # after validation, before workers on this machine start (they load what it built)
        from dpctl.prepare import prepare_kernel

        prepare_kernel(batch=True)
    res = run_sweep(sweep, out, workers=workers, backend=backend, address=address,
                    scheduler_file=scheduler_file, resume=resume, chunk_size=chunk_size,
                    log_failures=log_failures, progress=not quiet)
    sec = res.seconds
    speed = (f"; {res.rows_run / sec:.1f} scenarios/s, {res.steps_run / sec / 1e6:.2f} M "
             f"steps/s" if res.rows_run and sec > 0 else "")
    resumed = res.n_rows - res.rows_run
    from dpctl.sweep.stats import passed_text, rate_text

    echo(f"{sweep.name}: {passed_text(res.n_passed, res.n_rows)} "
         f"in {sec:.1f} s ({res.backend}, {res.workers} worker"
         f"{'s' if res.workers != 1 else ''}"
         f"{speed}{f'; {resumed} rows resumed' if resumed else ''})")
    if res.worst and not quiet:
        n_fail = res.n_rows - res.n_passed
        what = f"worst cases ({n_fail} failing)" if n_fail else "closest to failing (none failed)"
        echo(f"{what}, {len(res.worst)} of {res.n_rows}:")
        import pyarrow.parquet as pq

        from dpctl.sweep.store import RESULTS, sweep_meta

        meta = sweep_meta(pq.read_schema(out / RESULTS))
        for line in worst_lines(res.worst, sweep.axes, out / "replay", meta):
            echo(line)
    echo(f"results: {out / 'results.parquet'}  (report: dpctl report {out})")
    if log_failures and res.n_passed < res.n_rows:
        echo(f"failure logs: {out / 'failures'}")
    if rate_required is not None and res.pass_rate < rate_required:
        echo(f"FAIL pass rate {rate_text(res.n_passed, res.n_rows)} is below the required "
             f"{100 * rate_required:.1f}%")
        return EXIT_FAIL
    return EXIT_PASS
