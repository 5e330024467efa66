"""The `dpctl` command line: a thin layer over the Python API.

Exit codes: 0 every criterion passed; 1 a criterion failed; 2 invalid input or usage;
3 internal error (rerun with --debug for the traceback); 130/143 interrupted.
"""

from __future__ import annotations

import glob
import json
import math
import signal
import sys
import traceback
from pathlib import Path
from typing import Annotated, Any

import typer

from dpctl import __version__
from dpctl.scenario.loader import InputError, Problem

EXIT_PASS, EXIT_FAIL, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2, 3

HELP = f"""dpctl {__version__}: dynamic positioning of an underactuated marine vehicle under
current, with the hybrid controller of Panagou & Kyriakopoulos.

Exit codes: 0 all criteria passed, 1 a criterion failed, 2 invalid input or usage,
3 internal error (rerun with --debug), 130/143 interrupted (SIGINT/SIGTERM).
"""

app = typer.Typer(help=HELP, no_args_is_help=True, add_completion=False,
                  pretty_exceptions_enable=False)

_state: dict[str, Any] = {"debug": False}


def _version(value: bool) -> None:
    if value:
        typer.echo(f"dpctl {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="show tracebacks of errors")] = False,
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="print the version and exit")] = False,
) -> None:
    _state["debug"] = debug


def err(msg: str) -> None:
    typer.echo(msg, err=True)


# -- input discovery -------------------------------------------------------------------------

def is_sweep_file(path: Path) -> bool:
    """A sweep file is a YAML mapping with a top-level `sweep:` key."""
    from dpctl.scenario.loader import parse_yaml, read_text

    try:
        data, _ = parse_yaml(read_text(path), str(path))
    except InputError:
        return False
    return isinstance(data, dict) and "sweep" in data


def natural_key(p: Path) -> list[Any]:
    """Sort key that puts fig9 before fig10."""
    import re

    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(p))]


def expand_paths(paths: list[str]) -> list[Path]:
    """Files as given; folders searched recursively for *.yaml / *.yml; globs expanded."""
    out: list[Path] = []
    problems: list[Problem] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            found = sorted({*p.rglob("*.yaml"), *p.rglob("*.yml")}, key=natural_key)
            if not found:
                problems.append(Problem(raw, 1, 1, "", "folder holds no *.yaml or *.yml file"))
            out.extend(found)
        elif p.exists():
            out.append(p)
        elif any(c in raw for c in "*?["):
            matches = sorted(Path(m) for m in glob.glob(raw, recursive=True))
            if not matches:
                problems.append(Problem(raw, 1, 1, "", "pattern matches no file"))
            out.extend(m for m in matches if m.is_file())
        else:
            problems.append(Problem(raw, 1, 1, "", "no such file or folder"))
    if problems:
        raise InputError(problems)
    seen: set[Path] = set()
    unique = []
    for p in out:
        if p.resolve() not in seen:
            seen.add(p.resolve())
            unique.append(p)
    return unique


# -- output ----------------------------------------------------------------------------------

def _num(v: float | None, fmt: str = ".4g", unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:{fmt}}{(' ' + unit) if unit else ''}"


def summary_lines(result: Any) -> list[str]:
    """Human summary of one run."""
    s = result.scenario
    m = result.trajectory.metrics
    v = result.verdict
    cur = s.current
    what = ("known" if s.controller.knows_current else
            f"unknown (vmax {s.controller.vmax_mps:g} m/s)") + " current"
    if cur is not None:
        what += f", Vc {cur.speed_mps:g} m/s at {cur.direction_deg:g} deg"
        if cur.variation.kind != "none":
            what += f" +- {cur.variation.half_width_deg:g} deg"
    lines = [f"{s.name}  ({result.file or '<inline>'}; {what}; {s.simulation.duration_s:g} s)"]
    trans = ", ".join(f"{k}: {n}" for k, n in m["transitions"].items()) or "none"
    tim = m["time_in_mode_s"]
    head = m["heading_end_sigma3_median_rad"]
    lines += [
        f"  entry {_num(m['t_entry_s'], '.3f', 's')} | eps after entry "
        f"{_num(m['eps_after_entry_m'], '.4f', 'm')} | final error "
        f"{_num(m['final_error_m'], '.4f', 'm')}",
        f"  switches {m['switches']} ({trans}) | min dwell {_num(m['min_dwell_s'], '.3f', 's')}"
        f" | time in sigma 1/2/3: {tim['1']:.2f}/{tim['2']:.2f}/{tim['3']:.2f} s",
        f"  heading at end of sigma=3 (median of {m['sigma3_intervals']}) "
        f"{_num(None if head is None else math.degrees(head), '.3g', 'deg')} | sgn flips "
        f"{m['sgn_flips']} | peak tau_u {m['peak_tau_u']:.3g} N, tau_r {m['peak_tau_r']:.3g} N m"
        f" | events capped {m['events_capped']}",
    ]
    for c in v.criteria:
        lines.append(f"  {'PASS' if c.passed else 'FAIL'} {c.name:<16} {c.message}")
    lines += [f"  note: {n}" for n in v.notes]
    if result.log is not None:
        lines.append(f"  log: {result.log}")
    lines.append(f"{'PASS' if v.passed else 'FAIL'} {s.name}")
    return lines


# -- commands --------------------------------------------------------------------------------

@app.command()
def run(
    paths: Annotated[list[str], typer.Argument(help="scenario files, folders or globs")],
    out: Annotated[Path, typer.Option("--out", help="folder for the MCAP logs")] = Path("runs"),
    json_file: Annotated[Path | None, typer.Option(
        "--json", help="write results (verdicts and metrics) as JSON to this file")] = None,
    no_log: Annotated[bool, typer.Option("--no-log", help="write no MCAP logs")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print one line per scenario")
                     ] = False,
) -> None:
    """Simulate scenarios, print verdicts, write MCAP logs; exit 1 if any criterion fails."""
    from dpctl.atomic import write_text_atomic
    from dpctl.run import results_json, run_loaded
    from dpctl.scenario.loader import load_scenario

    files = expand_paths(paths)
    explicit = {Path(p).resolve() for p in paths if Path(p).is_file()}
    scenarios = []
    problems: list[Problem] = []
    for f in files:
        if is_sweep_file(f):
            if f.resolve() in explicit:
                problems.append(Problem(str(f), 1, 1, "sweep",
                                        "this is a sweep file; run it with `dpctl sweep`"))
            elif not quiet:
                err(f"skipping sweep file {f} (run it with `dpctl sweep`)")
            continue
        try:
            scenarios.append((f, load_scenario(f)))
        except InputError as exc:
            problems.extend(exc.problems)
    if problems:
        raise InputError(problems)
    if not scenarios:
        raise InputError([Problem(" ".join(paths), 1, 1, "", "no scenario to run")])
    names: dict[str, Path] = {}
    for f, s in scenarios:
        if s.name in names and not no_log:
            raise InputError([Problem(str(f), 1, 1, "name",
                                      f"scenario name '{s.name}' is also used by {names[s.name]}"
                                      "; log files would collide, give each a unique name")])
        names[s.name] = f

    results = []
    for f, s in scenarios:
        r = run_loaded(s, None if no_log else out, str(f))
        results.append(r)
        if quiet:
            typer.echo(f"{'PASS' if r.passed else 'FAIL'} {s.name}"
                       + ("" if r.passed else f" ({', '.join(r.verdict.failed)})"))
        else:
            typer.echo("\n".join(summary_lines(r)))
    if json_file is not None:
        write_text_atomic(json_file, json.dumps(results_json(results), indent=2) + "\n")
    n_pass = sum(r.passed for r in results)
    if len(results) > 1 or quiet:
        typer.echo(f"{n_pass}/{len(results)} scenarios passed")
    raise typer.Exit(EXIT_PASS if n_pass == len(results) else EXIT_FAIL)


@app.command()
def validate(
    paths: Annotated[list[str], typer.Argument(help="scenario or sweep files, folders, globs")],
) -> None:
    """Check scenario and sweep files; report every problem at once; exit 0 or 2."""
    from dpctl.scenario.loader import load_scenario

    files = expand_paths(paths)
    problems: list[Problem] = []
    n_ok = 0
    for f in files:
        try:
            if is_sweep_file(f):
                from dpctl.sweep.models import load_sweep

                load_sweep(f)
            else:
                load_scenario(f)
            n_ok += 1
        except InputError as exc:
            problems.extend(exc.problems)
    if problems:
        raise InputError(problems)
    typer.echo(f"{n_ok} file(s) valid")


@app.command()
def schema(
    write: Annotated[Path | None, typer.Option(
        "--write", help="write every schema (scenario, sweep, log messages) into this folder")
    ] = None,
    which: Annotated[str, typer.Option(
        "--which", help="which schema to print: scenario, sweep, or a message name")
    ] = "scenario",
) -> None:
    """Print the JSON Schema of scenario files (or write all schemas to a folder)."""
    from dpctl.scenario.schema import all_schemas, dumps, write_schemas

    if write is not None:
        for p in write_schemas(write):
            typer.echo(str(p))
        return
    schemas = all_schemas()
    key = f"{which}.schema.json"
    if key not in schemas:
        raise InputError([Problem("--which", 1, 1, "", f"unknown schema '{which}'; choose "
                                  f"from {', '.join(k[:-12] for k in schemas)}")])
    typer.echo(dumps(schemas[key]), nl=False)


# -- entry point -----------------------------------------------------------------------------

def _on_sigterm(signum: int, frame: Any) -> None:
    raise SystemExit(143)


def main(argv: list[str] | None = None) -> int:
    """Console entry point: map errors to exit codes, never show a traceback unless --debug."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        app(args, standalone_mode=False)
        code = EXIT_PASS
    except InputError as exc:
        for p in exc.problems:
            err(f"error: {p}")
        code = EXIT_INPUT
    except typer.Exit as exc:
        code = exc.exit_code
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else EXIT_INTERNAL
    except KeyboardInterrupt:
        err("interrupted")
        code = 130
    except Exception as exc:  # click usage errors carry their own exit code
        import click

        if isinstance(exc, click.exceptions.ClickException):
            exc.show()
            code = EXIT_INPUT if exc.exit_code == 2 else exc.exit_code
        elif isinstance(exc, click.exceptions.Abort):
            err("aborted")
            code = 130
        else:
            if debug:
                traceback.print_exc()
            err(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)")
            code = EXIT_INTERNAL
    sys.stdout.flush()
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
