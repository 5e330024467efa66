"""`dpctl run`: simulate scenario files, print verdicts, write logs, JSON and JUnit, and
compare with a baseline."""

from __future__ import annotations

import contextlib
import time
import traceback
from collections import Counter
from pathlib import Path
from typing import Annotated

import typer

from dpctl import ci, compare
from dpctl.commands.inputs import data_kind, scenario_files
from dpctl.commands.output import STATE, echo, err
from dpctl.errors import EXIT_FAIL, EXIT_INTERNAL, EXIT_PASS, InputError, OutputError, Problem
from dpctl.paths import check_distinct, check_output_dir, check_output_file, resolved
from dpctl.prepare import prepare_kernel
from dpctl.run import log_path, run_loaded
from dpctl.scenario.loader import parse_yaml_lenient, read_text, scenario_from_parsed
from dpctl.scenario.models import Scenario
from dpctl.summary import summary_lines


def load_for_run(paths: list[str], quiet: bool) -> list[tuple[Path, Scenario]]:
    """Every scenario `dpctl run` would simulate, validated; InputError lists all problems."""
    files = scenario_files(paths)
    explicit = {Path(p).resolve() for p in paths if Path(p).is_file()}
    scenarios = []
    problems: list[Problem] = []
    for f in files:
        kind = None
        try:  # parsed once: for its kind, then validated
            text = read_text(f)
            parsed = parse_yaml_lenient(text, str(f))
            kind = data_kind(parsed[0])
            if kind is None:
                scenarios.append((f, scenario_from_parsed(text, str(f), parsed)))
        except InputError as exc:
            problems.extend(exc.problems)
        if kind is not None and f.resolve() in explicit:
            problems.append(Problem.in_file(
                str(f), f"this is a {kind} file; run it with `dpctl {kind}`", kind))
        elif kind is not None and not quiet:
            err(f"skipping {kind} file {f} (run it with `dpctl {kind}`)")
    if problems:
        raise InputError(problems)
    if not scenarios:
        raise InputError([Problem.usage("", f"no scenario to run in {' '.join(paths)}")])
    return scenarios


def log_names(scenarios: list[tuple[Path, Scenario]]) -> dict[Path, str]:
    """The name of each scenario's log (without .mcap): the scenario's name when no other
    scenario of the run has it, else its file's stem (a copy of fig7.yaml beside it, still
    named fig7, logs to fig7.mcap and fig7-copy.mcap). Logs that still collide are refused by
    `check_outputs`."""
    counts = Counter(s.name for _, s in scenarios)
    return {f: s.name if counts[s.name] == 1 else f.stem for f, s in scenarios}


def _nested_outputs(files: dict[str, Path], folders: dict[str, Path]) -> list[Problem]:
    """No file output is a folder output, no output lies inside a file output (`--out X
    --json X`, `--json a --junit a/b.xml`)."""
    problems = []
    for opt, p in {**files, **folders}.items():
        r = p.resolve()
        for fopt, folder in folders.items():
            if opt in files and r == folder.resolve():
                problems.append(Problem(str(p), 1, 1, opt, f"is the {fopt} folder; name a file "
                                        f"of its own, e.g. {folder / 'results.json'}"))
        for other, f in files.items():
            if f.resolve() in r.parents:
                problems.append(Problem(str(p), 1, 1, opt, f"lies inside the {other} file "
                                        f"{f}; give each output its own place"))
    return problems


def check_outputs(scenarios: list[tuple[Path, Scenario]], out: Path | None,
                  json_file: Path | None, junit_file: Path | None,
                  baseline: Path | None = None) -> None:
    """Before anything is simulated: every output location writable, no output an input
    (the baseline included) or another output, nor inside one (exit 2 naming the path)."""
    files = {o: t for o, t in (("--json", json_file), ("--junit", junit_file)) if t is not None}
    problems = [p for opt, target in files.items() for p in check_output_file(target, opt)]
    outputs = dict(files)
    if out is not None:
        problems += check_output_dir(out, "--out")
        names = log_names(scenarios)
        outputs.update({f"log of {f}": log_path(s, out, names[f]) for f, s in scenarios})
    schedules = [s.current.variation.schedule for _, s in scenarios if s.current is not None]
    sources = [getattr(sch, "_source", None) for sch in schedules]
    inputs = [f for f, _ in scenarios] + ([baseline] if baseline is not None else [])
    inputs += [Path(src) for src in sources if src is not None]
    problems += check_distinct(outputs, inputs)
    problems += _nested_outputs(files, {} if out is None else {"--out": out})
    if problems:
        raise InputError(problems)


def junit_safe(junit_file: Path, paths: list[str], problems: list[Problem]) -> bool:
    """Whether the JUnit of input problems may be written: not when a problem concerns the
    outputs themselves, nor onto a file that is an input."""
    if any(p.field.startswith(("--", "log of")) for p in problems):
        return False
    try:
        target = resolved(junit_file)
        inputs = {resolved(Path(p)) for p in paths}
    except InputError:
        return False
    with contextlib.suppress(InputError):
        inputs |= {resolved(f) for f in scenario_files(paths)}
    return target not in inputs


def _simulate(o: ci.Outcome, out: Path | None, log_name: str) -> list[Problem]:
    """Run one scenario into `o`; the problems of a log that could not be written."""
    t0 = time.perf_counter()
    problems: list[Problem] = []
    try:
        o.result = run_loaded(o.scenario, out, o.file, log_name)
    except OutputError as exc:  # simulated, but its log could not be written
        o.result = exc.result
        problems = list(exc.problems)
    except Exception as exc:  # one broken run must not hide the others' results
        o.error = f"{type(exc).__name__}: {exc}"
        o.trace = traceback.format_exc()
        if STATE["debug"]:
            traceback.print_exc()
        err(f"ERROR {o.name} ({o.file}): internal error: {o.error} (rerun with --debug for "
            "details)")
    o.time_s = time.perf_counter() - t0
    return problems


def _print_result(o: ci.Outcome, quiet: bool) -> list[str]:
    """Print a finished scenario (one line with --quiet); return its full summary."""
    r = o.result
    lines = summary_lines(r)
    if not quiet:
        echo(*lines)
    else:
        why = "" if r.passed else f" ({', '.join(r.verdict.failed)})"
        echo(f"{'PASS' if r.passed else 'FAIL'} {o.name}{why} {ci.verdict_margin_text(r.verdict)}")
    return lines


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
    baseline: Annotated[Path | None, typer.Option(
        "--baseline", help="compare with this earlier --json output: exit 1 if a margin fell "
        "by more than --tolerance or a passing scenario fails", metavar="FILE")] = None,
    tolerance: Annotated[str, typer.Option(
        "--tolerance", help="how far a normalised margin may fall against --baseline: 0.05 "
        "(or 5%) is 5 % of the criterion's limit", metavar="RATE")
    ] = str(compare.DEFAULT_TOLERANCE),
    fail_fast: Annotated[bool, typer.Option(
        "--fail-fast", help="stop at the first scenario that fails; the rest are reported "
        "as skipped")] = False,
    no_log: Annotated[bool, typer.Option("--no-log", help="write no MCAP logs")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print one line per scenario")
                     ] = False,
) -> None:
    """Simulate scenarios, print verdicts, write MCAP logs; exit 1 if any criterion fails.

    Exit codes: 0 all criteria passed (and no regression against --baseline),
    1 a criterion failed or a margin regressed, 2 invalid input or usage
    (nothing is run), 3 internal error, 130/143 interrupted (no partial
    output file is left).

    On GitHub Actions (GITHUB_ACTIONS=true) failed criteria are printed
    as ::error annotations at their line of the YAML; with GITHUB_STEP_SUMMARY
    set, a Markdown table of the verdicts is appended to that file.
    """
    try:
        tol = compare.parse_tolerance(tolerance)
        scenarios = load_for_run(paths, quiet)
        check_outputs(scenarios, None if no_log else out, json_file, junit_file, baseline)
        old = compare.load_results(baseline, "--baseline") if baseline is not None else None
    except InputError as exc:
        safe = junit_file is not None and junit_safe(junit_file, paths, exc.problems)
        ci.report_input_errors(exc.problems, junit_file if safe else None)
        raise
    prepare_kernel()
    names = log_names(scenarios)
    outcomes = [ci.Outcome(str(f), s) for f, s in scenarios]
    printed: dict[str, list[str]] = {}
    output_problems: list[Problem] = []
    for i, ((f, _), o) in enumerate(zip(scenarios, outcomes, strict=True)):
        output_problems += _simulate(o, None if no_log else out, names[f])
        if o.result is not None:
            printed[o.file] = _print_result(o, quiet)
        if fail_fast and o.status != "pass" and i + 1 < len(outcomes):
            for rest in outcomes[i + 1:]:
                rest.skipped = f"not run: --fail-fast stopped after {o.name} failed"
            err(f"--fail-fast: {o.name} failed; skipping {len(outcomes) - i - 1} scenario(s)")
            break
    comparison = None
    if old is not None and baseline is not None:
        comparison = compare.compare(old, ci.results_document(outcomes), tol, str(baseline))
    lines, failed = ci.write_outputs(outcomes, json_file, junit_file, printed, comparison)
    output_problems.extend(failed)
    echo(*lines)
    _finish(outcomes, quiet, comparison, output_problems)


def _finish(outcomes: list[ci.Outcome], quiet: bool, comparison: compare.Comparison | None,
            output_problems: list[Problem]) -> None:
    """The closing lines and the exit code."""
    n_pass = sum(o.status == "pass" for o in outcomes)
    n_skip = sum(o.status == "skipped" for o in outcomes)
    if len(outcomes) > 1 or quiet:
        echo(f"{n_pass}/{len(outcomes)} scenarios passed"
             + (f" ({n_skip} skipped)" if n_skip else ""))
    if comparison is not None:
        echo(*compare.lines(comparison))
    if output_problems:
        raise OutputError(output_problems)
    if any(o.status == "error" for o in outcomes):
        raise typer.Exit(EXIT_INTERNAL)
    regressed = comparison is not None and comparison.regressed
    raise typer.Exit(EXIT_PASS if n_pass == len(outcomes) and not regressed else EXIT_FAIL)
