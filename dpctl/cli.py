"""The `dpctl` command line: a thin layer over the Python API.

Exit codes: 0 every criterion passed; 1 a criterion failed; 2 invalid input or usage;
3 internal error (rerun with --debug for the traceback); 130/143 interrupted.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from pathlib import Path
from typing import Annotated, Any

import typer

from dpctl import __version__
from dpctl.errors import InputError, Problem

EXIT_PASS, EXIT_FAIL, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2, 3

HELP = f"""dpctl {__version__}: dynamic positioning of an underactuated marine
vehicle under current, with the hybrid controller of Panagou & Kyriakopoulos.

Exit codes:

0 all criteria passed; 1 a criterion failed; 2 invalid input or usage;
3 internal error (rerun with --debug); 130/143 interrupted (SIGINT/SIGTERM).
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
    try:
        typer.echo(msg, err=True)
    except BrokenPipeError:
        _quiet_stream(sys.stderr)


def _quiet_stream(stream: Any) -> None:
    """After EPIPE: point the stream's descriptor at /dev/null, so that later writes and the
    final flush are silent (what Unix tools do: stop printing, finish the job)."""
    try:
        fd = stream.fileno()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    except (OSError, ValueError):
        pass


def echo(msg: str) -> None:
    """Print a line on stdout; a closed pipe (`dpctl run ... | head -1`) ends the printing
    quietly, the command goes on and still writes its files."""
    try:
        typer.echo(msg)
    except BrokenPipeError:
        _quiet_stream(sys.stdout)


# -- input discovery -------------------------------------------------------------------------

def is_sweep_file(path: Path) -> bool:
    """A sweep file is a YAML mapping with a top-level `sweep:` key."""
    from dpctl.scenario.loader import parse_yaml_lenient, read_text

    try:  # lenient: a sweep file with a duplicate key is still a sweep file
        data, _, _ = parse_yaml_lenient(read_text(path), str(path))
    except InputError:
        return False
    return isinstance(data, dict) and "sweep" in data


def expand_paths(paths: list[str]) -> list[Path]:
    """Scenario and sweep files: as given, folders searched for *.yaml / *.yml, globs."""
    from dpctl.paths import expand_paths as expand

    return expand(paths, ("*.yaml", "*.yml"), "*.yaml or *.yml file")


# -- output ----------------------------------------------------------------------------------

def summary_lines(result: Any) -> list[str]:
    """Human summary of one run."""
    s = result.scenario
    m = result.trajectory.metrics
    v = result.verdict
    from dpctl import ci
    from dpctl.summary import describe, metric_lines

    lines = [f"{s.name}  ({result.file or '<inline>'}; {describe(s)})", *metric_lines(m)]
    for c in v.criteria:
        lines.append(f"  {'PASS' if c.passed else 'FAIL'} {c.name:<16} {c.message} | "
                     f"{ci.margin_text(c)}")
    lines += [f"  note: {n}" for n in v.notes]
    if result.log is not None:
        lines.append(f"  log: {result.log}")
    lines.append(f"{'PASS' if v.passed else 'FAIL'} {s.name} {ci.verdict_margin_text(v)}")
    return lines


# -- commands --------------------------------------------------------------------------------

def _load_for_run(paths: list[str], quiet: bool, no_log: bool) -> list[tuple[Path, Any]]:
    """Every scenario `dpctl run` would simulate, validated; InputError lists all problems."""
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
            line, col = s._source_map.position(("name",))
            problems.append(Problem(str(f), line, col, "name",
                                    f"scenario name '{s.name}' is also used by {names[s.name]}"
                                    "; log files would collide, give each a unique name"))
        names.setdefault(s.name, f)
    if problems:
        raise InputError(problems)
    return scenarios


@app.command()
def run(
    paths: Annotated[list[str], typer.Argument(help="scenario files, folders or globs")],
    out: Annotated[Path, typer.Option("--out", help="folder for the MCAP logs")] = Path("runs"),
    json_file: Annotated[Path | None, typer.Option(
        "--json", help="write results (verdicts and metrics) as JSON to this file")] = None,
    junit_file: Annotated[Path | None, typer.Option(
        "--junit", help="write JUnit XML to this file: a testsuite per scenario file, a "
        "testcase per criterion (GitLab, Jenkins, GitHub test reporters)")] = None,
    fail_fast: Annotated[bool, typer.Option(
        "--fail-fast", help="stop at the first scenario that fails; the rest are reported "
        "as skipped")] = False,
    no_log: Annotated[bool, typer.Option("--no-log", help="write no MCAP logs")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print one line per scenario")
                     ] = False,
) -> None:
    """Simulate scenarios, print verdicts, write MCAP logs; exit 1 if any criterion fails.

    Exit codes: 0 all criteria passed, 1 a criterion failed,
    2 invalid input or usage (nothing is run), 3 internal error,
    130/143 interrupted (no partial output file is left).

    On GitHub Actions (GITHUB_ACTIONS=true) failed criteria are printed
    as ::error annotations at their line of the YAML; with GITHUB_STEP_SUMMARY
    set, a Markdown table of the verdicts is appended to that file.
    """
    import time

    from dpctl import ci
    from dpctl.errors import OutputError
    from dpctl.startup import import_numba_without_blas_probe

    import_numba_without_blas_probe()
    from dpctl.run import run_loaded

    try:
        scenarios = _load_for_run(paths, quiet, no_log)
        _check_run_outputs(scenarios, None if no_log else out, json_file, junit_file)
    except InputError as exc:
        safe = junit_file is not None and _junit_safe(junit_file, paths, exc.problems)
        ci.report_input_errors(exc.problems, junit_file if safe else None)
        raise

    from dpctl.cache import prepare_kernel

    prepare_kernel()
    outcomes = [ci.Outcome(str(f), s) for f, s in scenarios]
    printed: dict[str, list[str]] = {}
    output_problems: list[Problem] = []
    for i, o in enumerate(outcomes):
        t0 = time.perf_counter()
        try:
            o.result = run_loaded(o.scenario, None if no_log else out, o.file)
        except OutputError as exc:  # simulated, but its log could not be written
            o.result = exc.result
            output_problems.extend(exc.problems)
        except Exception as exc:  # one broken run must not hide the others' results
            o.error = f"{type(exc).__name__}: {exc}"
            o.trace = traceback.format_exc()
            if _state["debug"]:
                traceback.print_exc()
            err(f"ERROR {o.name} ({o.file}): internal error: {o.error}"
                " (rerun with --debug for details)")
        o.time_s = time.perf_counter() - t0
        if o.result is not None:
            r = o.result
            printed[o.file] = summary_lines(r)
            if quiet:
                echo(f"{'PASS' if r.passed else 'FAIL'} {o.name}"
                     + ("" if r.passed else f" ({', '.join(r.verdict.failed)})")
                     + f" {ci.verdict_margin_text(r.verdict)}")
            else:
                echo("\n".join(printed[o.file]))
        if fail_fast and o.status != "pass" and i + 1 < len(outcomes):
            for rest in outcomes[i + 1:]:
                rest.skipped = f"not run: --fail-fast stopped after {o.name} failed"
            err(f"--fail-fast: {o.name} failed; skipping {len(outcomes) - i - 1} scenario(s)")
            break
    lines, failed = ci.write_outputs(outcomes, json_file, junit_file, printed)
    output_problems.extend(failed)
    for line in lines:
        echo(line)
    n_pass = sum(o.status == "pass" for o in outcomes)
    n_skip = sum(o.status == "skipped" for o in outcomes)
    if len(outcomes) > 1 or quiet:
        echo(f"{n_pass}/{len(outcomes)} scenarios passed"
             + (f" ({n_skip} skipped)" if n_skip else ""))
    if output_problems:
        raise OutputError(output_problems)
    if any(o.status == "error" for o in outcomes):
        raise typer.Exit(EXIT_INTERNAL)
    raise typer.Exit(EXIT_PASS if n_pass == len(outcomes) else EXIT_FAIL)


def _junit_safe(junit_file: Path, paths: list[str], problems: list[Problem]) -> bool:
    """Whether the JUnit of input problems may be written: not when a problem concerns the
    outputs themselves, nor onto a file that is an input."""
    from dpctl.paths import resolved

    if any(p.field.startswith(("--", "log of")) for p in problems):
        return False
    try:
        target = resolved(junit_file)
        inputs = {resolved(Path(p)) for p in paths}
        with_files = inputs | {resolved(f) for f in expand_paths(paths)}
    except InputError:
        with_files = set()
        try:
            with_files = {resolved(Path(p)) for p in paths}
        except InputError:
            return False
    return target not in with_files


def _check_run_outputs(scenarios: list[tuple[Path, Any]], out: Path | None,
                       json_file: Path | None, junit_file: Path | None) -> None:
    """Before anything is simulated: every output location writable, no output an input or
    another output (exit 2 naming the path)."""
    from dpctl.paths import check_distinct, check_output_dir, check_output_file
    from dpctl.run import log_path

    problems: list[Problem] = []
    outputs: dict[str, Path] = {}
    for opt, target in (("--json", json_file), ("--junit", junit_file)):
        if target is not None:
            problems += check_output_file(target, opt)
            outputs[opt] = target
    if out is not None:
        problems += check_output_dir(out, "--out")
        for f, s in scenarios:
            outputs[f"log of {f}"] = log_path(s, out)
    inputs = [f for f, _ in scenarios]
    for _, s in scenarios:
        sch = s.current.variation.schedule if s.current is not None else None
        src = getattr(sch, "_source", None)
        if src is not None:
            inputs.append(Path(src))
    problems += check_distinct(outputs, inputs)
    if problems:
        raise InputError(problems)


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
    echo(f"{n_ok} file(s) valid")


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


@app.command()
def sweep(
    file: Annotated[Path, typer.Argument(help="sweep file (a YAML mapping with a sweep: key)")],
    out: Annotated[Path | None, typer.Option("--out", help="folder for the results")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", help="worker processes (default: the CPU count)")] = None,
    backend: Annotated[str, typer.Option("--backend", help="local (process pool) or dask")
                       ] = "local",
    address: Annotated[str | None, typer.Option(
        "--address", help="Dask scheduler, e.g. tcp://host:8786")] = None,
    scheduler_file: Annotated[str | None, typer.Option(
        "--scheduler-file", help="Dask scheduler file")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue a killed sweep in --out")
                      ] = False,
    require_pass_rate: Annotated[str | None, typer.Option(
        "--require-pass-rate", help="exit 1 if the pass rate is below this (0.95 or 95%)")
    ] = None,
    log_failures: Annotated[bool, typer.Option(
        "--log-failures", help="write an MCAP log (and a scenario file) per failing row")
    ] = False,
    chunk_size: Annotated[int | None, typer.Option(
        "--chunk-size", help="rows per kernel call (default: up to 200)")] = None,
    emit_scenario: Annotated[str | None, typer.Option(
        "--emit-scenario", help="print the scenario file of one row (index, name or "
        "scenario_id) and exit")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress bar, short summary")
                     ] = False,
) -> None:
    """Run a grid or Monte Carlo sweep; print the pass rate and worst cases."""
    from dpctl.sweep.command import sweep_command

    if emit_scenario is None and out is not None and backend == "local":
        from dpctl.cache import prepare_kernel

        prepare_kernel(batch=True)  # before the workers start: they load it from the cache
    raise typer.Exit(sweep_command(
        file, out, workers=workers, backend=backend, address=address,
        scheduler_file=scheduler_file, resume=resume, require_pass_rate=require_pass_rate,
        log_failures=log_failures, chunk_size=chunk_size, emit_scenario=emit_scenario,
        quiet=quiet, echo=typer.echo))


@app.command()
def report(
    paths: Annotated[list[str], typer.Argument(
        help="MCAP logs, folders of logs, globs, or sweep output folders (with results.parquet)")],
    out: Annotated[Path, typer.Option("--out", help="folder for the report pages and figures")
                   ] = Path("report"),
    fmt: Annotated[str, typer.Option(
        "--format", help="md, html, json, or several comma-separated (md and html have figures)")
    ] = "md,html",
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print one line per log")] = False,
) -> None:
    """Recompute verdicts from MCAP logs; write Markdown/HTML/JSON reports with figures.

    Exit 0 all pass and agree with the run, 1 a failure or disagreement, 2 a bad log.
    """
    from dpctl.paths import check_output_dir
    from dpctl.report.build import run_report

    bad_out = check_output_dir(out, "--out")
    if bad_out:
        raise InputError(bad_out)
    raise typer.Exit(run_report(paths, out, fmt, quiet=quiet, echo=echo).exit_code)


@app.command()
def cache(
    clear: Annotated[bool, typer.Option(
        "--clear", help="delete the compiled kernel (the next run compiles it again)")] = False,
) -> None:
    """Show where the compiled kernel is cached and how big it is; --clear empties it.

    The folder is the user's cache folder (e.g. ~/.cache/dpctl/kernel on Linux) or
    $DPCTL_CACHE_DIR/kernel. --clear deletes only numba's cache files (*.nbi, *.nbc) there.
    """
    from dpctl.cache import KERNEL_SUBDIR, cache_size, format_bytes, location
    from dpctl.cache import clear as clear_cache

    loc = location()
    folder = loc.root / KERNEL_SUBDIR
    origin = "from $DPCTL_CACHE_DIR" if loc.source != "default" else (
        "the default; set DPCTL_CACHE_DIR to move it")
    typer.echo(f"kernel cache: {folder}  ({origin})")
    if loc.problem is not None:
        typer.echo(f"  not usable: {loc.problem}; runs compile into a temporary folder")
    if clear:
        n, size = clear_cache(folder)
        typer.echo(f"cleared: {n} file(s), {format_bytes(size)}")
    else:
        n, size = cache_size(folder)
        typer.echo(f"size: {format_bytes(size)} in {n} file(s)" if n else "empty")


# -- entry point -----------------------------------------------------------------------------

#: signals that end a command like SIGTERM does: temporaries removed, exit 128 + signal number
TERMINATING = ("SIGTERM", "SIGHUP", "SIGQUIT")


def _on_sigterm(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def _install_signal_handlers() -> None:
    for name in TERMINATING:
        sig = getattr(signal, name, None)
        if sig is not None:
            signal.signal(sig, _on_sigterm)


def _is_usage_error(exc: Exception) -> bool:
    """Click's exceptions, whichever copy of click typer uses."""
    return any(c.__name__ == "ClickException" for c in type(exc).__mro__) and hasattr(
        exc, "show")


def main(argv: list[str] | None = None) -> int:
    """Console entry point: map errors to exit codes, never show a traceback unless --debug."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    _install_signal_handlers()
    try:
        returned = app(args, standalone_mode=False)
        code = returned if isinstance(returned, int) else EXIT_PASS
    except InputError as exc:
        if debug:
            traceback.print_exc()
        for p in exc.problems:
            err(f"error: {p}")
        from dpctl.ci import on_github, problem_annotations

        if on_github():
            for line in problem_annotations(exc.problems):
                typer.echo(line)
        code = EXIT_INPUT
    except typer.Exit as exc:
        code = exc.exit_code
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else EXIT_INTERNAL
    except KeyboardInterrupt:
        err("interrupted")
        code = 130
    except Exception as exc:
        if _is_usage_error(exc):  # click (as vendored by typer) usage errors
            exc.show()  # type: ignore[attr-defined]
            code = EXIT_INPUT
        elif type(exc).__name__ == "Abort":
            err("aborted")
            code = 130
        else:
            if debug:
                traceback.print_exc()
            err(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)")
            code = EXIT_INTERNAL
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _quiet_stream(sys.stdout)
    return code


def entry() -> None:
    """The `dpctl` console script: `main`, then exit without the interpreter's teardown.

    Every output is closed (and atomically renamed) before `main` returns; skipping the
    teardown of numba's and LLVM's objects saves about a quarter of a second per command.
    """
    code = main()
    from dpctl.cache import remove_temporary

    remove_temporary()  # os._exit skips atexit
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (BrokenPipeError, ValueError):
            _quiet_stream(stream)
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
