"""The `dpctl` command line: a thin layer over the Python API.

Exit codes: 0 every criterion passed; 1 a criterion failed; 2 invalid input or usage;
3 internal error (rerun with --debug for the traceback); 130/143 interrupted.
"""

from __future__ import annotations

import os
import re
import signal
import sys
import traceback
from pathlib import Path
from typing import IO, Annotated, Any, Literal

import typer

from dpctl import __version__
from dpctl.errors import (
    EXIT_FAIL,
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_PASS,
    InputError,
    Problem,
)

HELP = f"""dpctl {__version__}: dynamic positioning of an underactuated marine
vehicle under current, with the hybrid controller of Panagou & Kyriakopoulos.

Exit codes:

0 all criteria passed; 1 a criterion failed; 2 invalid input or usage;
3 internal error (rerun with --debug); 130/143 interrupted (SIGINT/SIGTERM).
"""

app = typer.Typer(help=HELP, no_args_is_help=True, add_completion=True,
                  pretty_exceptions_enable=False)

#: the metavar of a boolean flag: it takes no value, so the help shows none
FLAG = ""

_state: dict[str, Any] = {"debug": False}


def _version(value: bool) -> None:
    if value:
        typer.echo(f"dpctl {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="show tracebacks of errors",
                                        metavar=FLAG)] = False,
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="print the version and exit", metavar=FLAG)
                       ] = False,
) -> None:
    _state["debug"] = debug


# -- terminal output ---------------------------------------------------------------------------

_VERDICT = re.compile(r"^(\s*)(PASS|FAIL|ERROR)\b")
_COLOURS = {"PASS": "green", "FAIL": "red", "ERROR": "red"}


def use_colour(stream: IO[str], env: Any = None) -> bool:
    """Colour on a terminal, off when `stream` is not a TTY or NO_COLOR is set (no-color.org)."""
    env = os.environ if env is None else env
    if env.get("NO_COLOR"):
        return False
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def paint(line: str, stream: IO[str]) -> str:
    """`line` with a leading PASS / FAIL / ERROR in colour when `stream` takes colour."""
    if not use_colour(stream):
        return line
    return _VERDICT.sub(lambda m: m[1] + typer.style(m[2], fg=_COLOURS[m[2]], bold=True), line)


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


def echo(line: str) -> None:
    """Print one line of results to stdout (verdict words coloured on a terminal); a closed
    pipe (`dpctl run ... | head -1`) ends the printing quietly, the command goes on and still
    writes its files."""
    try:
        typer.echo(paint(line, sys.stdout))
    except BrokenPipeError:
        _quiet_stream(sys.stdout)


def err_problem(text: str) -> None:
    """Print `error: text` to stderr (`error:` in red on a terminal)."""
    label = "error:"
    if use_colour(sys.stderr):
        label = typer.style(label, fg="red", bold=True)
    typer.echo(f"{label} {text}", err=True)


# -- input discovery -------------------------------------------------------------------------

#: files that are not scenarios, by their top-level key (each run by `dpctl <key>`)
FILE_KINDS = ("sweep", "falsify", "envelope")


def file_kind(path: Path) -> str | None:
    """'sweep', 'falsify' or 'envelope' for a YAML mapping with that top-level key, else None."""
    from dpctl.scenario.loader import parse_yaml_lenient, read_text

    try:  # lenient: a sweep file with a duplicate key is still a sweep file
        data, _, _ = parse_yaml_lenient(read_text(path), str(path))
    except InputError:
        return None
    return data_kind(data)


def data_kind(data: Any) -> str | None:
    """`file_kind` of a file's parsed YAML."""
    return next((k for k in FILE_KINDS if k in data), None) if isinstance(data, dict) else None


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
    from dpctl.scenario.loader import parse_yaml_lenient, read_text, scenario_from_parsed

    files = expand_paths(paths)
    explicit = {Path(p).resolve() for p in paths if Path(p).is_file()}
    scenarios = []
    problems: list[Problem] = []
    for f in files:
        try:  # parsed once: for its kind, then validated
            text = read_text(f)
            parsed = parse_yaml_lenient(text, str(f))
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        kind = data_kind(parsed[0])
        if kind is not None:
            if f.resolve() in explicit:
                problems.append(Problem.in_file(
                    str(f), f"this is a {kind} file; run it with `dpctl {kind}`", kind))
            elif not quiet:
                err(f"skipping {kind} file {f} (run it with `dpctl {kind}`)")
            continue
        try:
            scenarios.append((f, scenario_from_parsed(text, str(f), parsed)))
        except InputError as exc:
            problems.extend(exc.problems)
    if problems:
        raise InputError(problems)
    if not scenarios:
        raise InputError([Problem.usage("", f"no scenario to run in {' '.join(paths)}")])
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
    paths: Annotated[list[str], typer.Argument(help="scenario files, folders or globs",
                                               metavar="PATH...")],
    out: Annotated[Path, typer.Option("--out", help="folder for the MCAP logs", metavar="DIR")
                   ] = Path("runs"),
    json_file: Annotated[Path | None, typer.Option(
        "--json", help="write results (verdicts and metrics) as JSON to this file",
        metavar="FILE")] = None,
    junit_file: Annotated[Path | None, typer.Option(
        "--junit", help="write JUnit XML to this file: a testsuite per scenario file, a "
        "testcase per criterion (GitLab, Jenkins, GitHub test reporters)", metavar="FILE"
    )] = None,
    fail_fast: Annotated[bool, typer.Option(
        "--fail-fast", help="stop at the first scenario that fails; the rest are reported "
        "as skipped", metavar=FLAG)] = False,
    no_log: Annotated[bool, typer.Option("--no-log", help="write no MCAP logs", metavar=FLAG)
                      ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print one line per scenario",
                                        metavar=FLAG)] = False,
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
    from dpctl.run import run_loaded

    try:
        scenarios = _load_for_run(paths, quiet, no_log)
        _check_run_outputs(scenarios, None if no_log else out, json_file, junit_file)
    except InputError as exc:
        safe = junit_file is not None and _junit_safe(junit_file, paths, exc.problems)
        ci.report_input_errors(exc.problems, junit_file if safe else None)
        raise

    from dpctl.prepare import prepare_kernel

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
            err(paint(f"ERROR {o.name} ({o.file}): internal error: {o.error}"
                      " (rerun with --debug for details)", sys.stderr))
        o.time_s = time.perf_counter() - t0
        if o.result is not None:
            r = o.result
            printed[o.file] = summary_lines(r)
            if quiet:
                echo(f"{'PASS' if r.passed else 'FAIL'} {o.name}"
                     + ("" if r.passed else f" ({', '.join(r.verdict.failed)})")
                     + f" {ci.verdict_margin_text(r.verdict)}")
            else:
                for line in printed[o.file]:
                    echo(line)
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
    paths: Annotated[list[str], typer.Argument(help="scenario or sweep files, folders, globs",
                                               metavar="PATH...")],
) -> None:
    """Check scenario and sweep files; report every problem at once; exit 0 or 2."""
    from dpctl.scenario.loader import load_scenario

    files = expand_paths(paths)
    problems: list[Problem] = []
    n_ok = 0
    for f in files:
        try:
            kind = file_kind(f)
            if kind == "sweep":
                from dpctl.sweep.load import load_sweep

                load_sweep(f)
            elif kind is not None:
                from dpctl.falsify import load as fl

                (fl.load_falsify if kind == "falsify" else fl.load_envelope)(f)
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
        "--write", help="write every schema (scenario, sweep, log messages) into this folder",
        metavar="DIR")] = None,
    which: Annotated[str, typer.Option(
        "--which", help="which schema to print: scenario, sweep, or a log message "
        "(dpctl.State, dpctl.ModeSwitch, dpctl.SignFlip)", metavar="NAME")] = "scenario",
) -> None:
    """Print the JSON Schema of scenario files (or write all schemas to a folder)."""
    from dpctl.schemas import all_schemas, dumps, write_schemas

    if write is not None:
        for p in write_schemas(write):
            typer.echo(str(p))
        return
    schemas = all_schemas()
    key = f"{which}.schema.json"
    if key not in schemas:
        raise InputError([Problem.usage("--which", f"got an unknown schema '{which}'; choose "
                                  f"from {', '.join(k[:-12] for k in schemas)}")])
    typer.echo(dumps(schemas[key]), nl=False)


@app.command()
def sweep(
    file: Annotated[Path, typer.Argument(help="sweep file (a YAML mapping with a sweep: key)",
                                         metavar="FILE")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="folder for the results (required, except with --emit-scenario)",
        metavar="DIR")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", help="worker processes (default: the CPU count)", metavar="N")] = None,
    backend: Annotated[Literal["local", "dask"], typer.Option(
        "--backend", help="local: a process pool; dask: a Dask cluster (--address, "
        "--scheduler-file, or a new LocalCluster)")] = "local",
    address: Annotated[str | None, typer.Option(
        "--address", help="Dask scheduler, e.g. tcp://host:8786", metavar="URL")] = None,
    scheduler_file: Annotated[str | None, typer.Option(
        "--scheduler-file", help="Dask scheduler file", metavar="FILE")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue a killed sweep in --out",
                                         metavar=FLAG)] = False,
    require_pass_rate: Annotated[str | None, typer.Option(
        "--require-pass-rate", help="exit 1 if the pass rate is below this (0.95 or 95%)",
        metavar="RATE")] = None,
    log_failures: Annotated[bool, typer.Option(
        "--log-failures", help="write an MCAP log (and a scenario file) per failing row",
        metavar=FLAG)] = False,
    chunk_size: Annotated[int | None, typer.Option(
        "--chunk-size", help="rows per kernel call (default: up to 200)", metavar="N")] = None,
    emit_scenario: Annotated[str | None, typer.Option(
        "--emit-scenario", help="print the scenario file of one row (index, name or "
        "scenario_id) and exit", metavar="ROW")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress bar, short summary",
                                        metavar=FLAG)] = False,
) -> None:
    """Run a grid or Monte Carlo sweep; print the pass rate and worst cases."""
    from dpctl.sweep.command import sweep_command

    try:
        code = sweep_command(
            file, out, workers=workers, backend=backend, address=address,
            scheduler_file=scheduler_file, resume=resume, require_pass_rate=require_pass_rate,
            log_failures=log_failures, chunk_size=chunk_size, emit_scenario=emit_scenario,
            quiet=quiet, echo=echo)
    except (KeyboardInterrupt, SystemExit) as exc:
        if isinstance(exc, KeyboardInterrupt) or exc.code in _signal_exit_codes():
            _say_how_to_resume(out)
        raise
    raise typer.Exit(code)


def _say_how_to_resume(out: Path | None) -> None:
    """After a Ctrl-C or SIGTERM: what an interrupted sweep kept, and how to go on."""
    chunks = out / "chunks" if out is not None else None
    n_done = len(list(chunks.glob("chunk-*.parquet"))) if chunks and chunks.is_dir() else 0
    if n_done:
        err(f"{n_done} finished chunk{'s' if n_done != 1 else ''} kept in {out}: the same "
            "command with --resume goes on from there")


@app.command()
def report(
    paths: Annotated[list[str], typer.Argument(
        help="MCAP logs, folders of logs, globs, or sweep output folders (with results.parquet)",
        metavar="PATH...")],
    out: Annotated[Path, typer.Option("--out", help="folder for the report pages and figures",
                                      metavar="DIR")] = Path("report"),
    fmt: Annotated[str, typer.Option(
        "--format", help="md, html, json, or several comma-separated (md and html have figures)",
        metavar="md|html|json[,...]")] = "md,html",
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print one line per log",
                                        metavar=FLAG)] = False,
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
        "--clear", help="delete the compiled kernel (the next run compiles it again)",
        metavar=FLAG)] = False,
) -> None:
    """Show where the compiled kernel is cached and how big it is; --clear empties it.

    The folder is the user's cache folder (e.g. ~/.cache/dpctl/kernel on Linux) or
    $DPCTL_CACHE_DIR/kernel. --clear deletes only the kernel's files there: numba's cache
    (*.nbi, *.nbc) and the native modules (native/dpctl_kernel_*).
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
        from dpctl import native

        typer.echo(f"kernel: {native.status()}")


# -- falsification and envelopes (dpctl/falsify) ----------------------------------------------

_Workers = Annotated[int | None, typer.Option("--workers",
                                              help="worker processes (default: the CPU count)")]
_Backend = Annotated[str, typer.Option("--backend", help="local (process pool) or dask")]
_Address = Annotated[str | None, typer.Option("--address", help="Dask scheduler address")]
_SchedFile = Annotated[str | None, typer.Option("--scheduler-file", help="Dask scheduler file")]
_Force = Annotated[bool, typer.Option("--force", help="replace an earlier output of the same "
                                      "command in --out")]
_Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="no progress lines")]


@app.command()
def falsify(
    file: Annotated[Path, typer.Argument(help="falsification file (a YAML mapping with a "
                                         "falsify: key)")],
    out: Annotated[Path | None, typer.Option("--out", help="folder for the results")] = None,
    budget: Annotated[int | None, typer.Option("--budget", help="simulations at most")] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="seed of the search")] = None,
    method: Annotated[str | None, typer.Option("--method", help="cmaes, random or de")] = None,
    until_first: Annotated[bool, typer.Option(
        "--until-first", help="stop after the generation holding the first counterexample")
    ] = False,
    minimise: Annotated[bool, typer.Option(
        "--minimise", help="use the whole budget to push the margin down (the default)")
    ] = False,
    baseline: Annotated[str | None, typer.Option(
        "--baseline", help="also run this baseline (random) on the same budget and seed")
    ] = None,
    workers: _Workers = None, backend: _Backend = "local", address: _Address = None,
    scheduler_file: _SchedFile = None, force: _Force = False, quiet: _Quiet = False,
) -> None:
    """Search the adversary's choices for a counterexample; exit 1 if one is found.

    Exit codes: 0 no counterexample within the budget, 1 a counterexample
    was found (the worst is in --out), 2 invalid input or usage.
    """
    from dpctl.falsify.command import falsify_command

    raise typer.Exit(falsify_command(
        file, out, budget=budget, seed=seed, method=method, workers=workers, backend=backend,
        address=address, scheduler_file=scheduler_file, until_first=until_first,
        minimise=minimise, baseline=baseline, force=force, quiet=quiet, echo=typer.echo))


@app.command()
def envelope(
    file: Annotated[Path, typer.Argument(help="envelope file (a YAML mapping with an "
                                         "envelope: key)")],
    out: Annotated[Path | None, typer.Option("--out", help="folder for the results")] = None,
    workers: _Workers = None, backend: _Backend = "local", address: _Address = None,
    scheduler_file: _SchedFile = None, force: _Force = False, quiet: _Quiet = False,
) -> None:
    """Per axis value, the largest limit value that passes, by bracketing and bisection.

    Exit codes: 0 done (non-monotone brackets are reported, not hidden),
    2 invalid input or usage.
    """
    from dpctl.falsify.command import envelope_command

    raise typer.Exit(envelope_command(
        file, out, workers=workers, backend=backend, address=address,
        scheduler_file=scheduler_file, force=force, quiet=quiet, echo=typer.echo))


# -- entry point -----------------------------------------------------------------------------

#: signals that end a command like SIGTERM does: temporaries removed, exit 128 + signal number
TERMINATING = ("SIGTERM", "SIGHUP", "SIGQUIT")


def _on_sigterm(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def _signal_exit_codes() -> set[int]:
    """The exit codes `_on_sigterm` gives, and Ctrl-C's."""
    sigs = [getattr(signal, name) for name in TERMINATING if hasattr(signal, name)]
    return {EXIT_INTERRUPTED, *(128 + sig for sig in sigs)}


def _install_signal_handlers() -> None:
    for name in TERMINATING:
        sig = getattr(signal, name, None)
        if sig is not None:
            signal.signal(sig, _on_sigterm)


def _is_usage_error(exc: Exception) -> bool:
    """Click's exceptions, whichever copy of click typer uses."""
    return any(c.__name__ == "ClickException" for c in type(exc).__mro__) and hasattr(
        exc, "show")


def usage_problem(exc: Any) -> Problem:
    """A click usage error as a command-line Problem (``--out is required``)."""
    param = getattr(exc, "param", None)
    if type(exc).__name__ == "MissingParameter" and param is not None:
        opts = [o for o in getattr(param, "opts", []) if o.startswith("-")]
        name = max(opts, key=len) if opts else (param.metavar or str(param.name).upper())
        return Problem.usage(name, "is required")
    message = str(exc.format_message()).rstrip(".")
    return Problem.usage("", message[:1].lower() + message[1:])


def report_problems(problems: list[Problem], hint: str | None = None) -> None:
    """`error: ...` lines on stderr, and on GitHub Actions their ::error annotations."""
    for p in problems:
        err_problem(str(p))
    if hint:
        err(hint)
    from dpctl.ci import on_github, problem_annotations

    if on_github():
        for line in problem_annotations(problems):
            typer.echo(line)


def _plain_help(cmd: Any) -> Any:
    """Help shows no value for a boolean flag (--help, --install-completion included) and no
    Python type for a list of paths (its metavar, PATH..., says it)."""
    for sub in [cmd, *getattr(cmd, "commands", {}).values()]:
        ctx = cmd.context_class(sub, info_name=sub.name)
        for p in [*sub.params, sub.get_help_option(ctx)]:
            if p is not None and getattr(p, "is_flag", False) and p.metavar is None:
                p.metavar = FLAG
            elif p is not None and p.param_type_name == "argument" and p.nargs != 1:
                p.display_type_rich = lambda ctx: None
    return cmd


def command() -> Any:
    """The click command of `app`, as `main` runs it."""
    return _plain_help(typer.main.get_command(app))


def main(argv: list[str] | None = None) -> int:
    """Console entry point: map errors to exit codes, never show a traceback unless --debug."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    _install_signal_handlers()
    try:
        returned = command()(args, standalone_mode=False, prog_name="dpctl")
        code = returned if isinstance(returned, int) else EXIT_PASS
    except InputError as exc:
        if debug:
            traceback.print_exc()
        report_problems(exc.problems)
        code = EXIT_INPUT
    except typer.Exit as exc:
        code = exc.exit_code
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else EXIT_INTERNAL
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    except Exception as exc:
        code = _other_error(exc, debug)
    if code == EXIT_INTERRUPTED:  # Ctrl-C, whether typer turned it into an exit code or not
        err("interrupted")
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _quiet_stream(sys.stdout)
    return code


def _other_error(exc: Exception, debug: bool) -> int:
    """Exit code (and message) of an exception that is not an InputError."""
    if type(exc).__name__ == "NoArgsIsHelpError":
        exc.show()  # type: ignore[attr-defined]
        return EXIT_INPUT
    if _is_usage_error(exc):  # click (as vendored by typer) usage errors
        ctx = getattr(exc, "ctx", None)
        hint = f"try '{ctx.command_path} --help'" if ctx is not None else None
        report_problems([usage_problem(exc)], hint)
        return EXIT_INPUT
    if type(exc).__name__ == "Abort":
        return EXIT_INTERRUPTED
    if debug:
        traceback.print_exc()
    err(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)")
    return EXIT_INTERNAL


def process_defaults() -> None:
    """Environment defaults of a `dpctl` process (each kept when the environment sets it).

    OpenBLAS is asked for one thread: nothing dpctl runs calls BLAS on large matrices, and its
    idle threads cost each process (and each sweep worker, which inherits the setting) about
    0.1 s of CPU at start-up. Pydantic's plugins are not looked for: the CLI runs no user code
    that could use one, and the search reads every installed package's entry points (about
    0.03 s per process).
    """
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "1")


def entry() -> None:
    """The `dpctl` console script: `main`, then exit without the interpreter's teardown.

    Every output is closed (and atomically renamed) before `main` returns; skipping the
    teardown of numba's and LLVM's objects saves about a quarter of a second per command.
    """
    process_defaults()
    code = main()
    from dpctl.cache import remove_temporary

    if "dpctl.native" in sys.modules:
        sys.modules["dpctl.native"].stop_builds()
    remove_temporary()  # os._exit skips atexit
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (BrokenPipeError, ValueError):
            _quiet_stream(stream)
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
