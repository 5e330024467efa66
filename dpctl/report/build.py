"""The driver of `dpctl report`: find the logs, recheck each, write the pages, pick the exit code.

Exit codes: 0 every recomputed verdict passes (and agrees with the run); 1 one fails or
disagrees with what the run stored; 2 bad input (raised as InputError before anything is
written).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from dpctl.errors import InputError, Problem
from dpctl.paths import expand_paths

FORMATS = ("md", "html", "json")
#: other names of a format that --format accepts
FORMAT_ALIASES = {"markdown": "md", "htm": "html"}
DEFAULT_FORMATS = "md,html"
#: show the progress bar on a non-TTY stderr from this many logs on
PROGRESS_MIN_LOGS = 10


def parse_formats(text: str) -> list[str]:
    """'md,html' -> ['md', 'html']; InputError on anything else."""
    out = []
    for part in (p.strip().lower() for p in text.split(",")):
        part = FORMAT_ALIASES.get(part, part)
        if part not in FORMATS:
            raise InputError([Problem.usage("--format", f"has an unknown format '{part}'; choose "
                                      f"from {', '.join(FORMATS)} (comma-separated)")])
        if part not in out:
            out.append(part)
    return out


@dataclass
class Inputs:
    logs: list[Path] = field(default_factory=list)
    sweeps: list[Path] = field(default_factory=list)


def discover(paths: list[str]) -> Inputs:
    """Logs given as files, folders (searched for *.mcap) or globs; sweep output folders (those
    holding results.parquet)."""
    found = expand_paths(paths, ("*.mcap",), "*.mcap log (nor a sweep's results.parquet)",
                         claim_dir=lambda p: (p / "results.parquet").is_file())
    return Inputs(logs=[p for p in found if not p.is_dir()],
                  sweeps=[p for p in found if p.is_dir()])


class Progress:
    """`[3/40] name` on stderr: rewritten in place on a terminal, one line each otherwise."""

    def __init__(self, total: int, stream: TextIO | None = None, force: bool | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.total = total
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = force if force is not None else (
            total > 1 and (self.tty or total >= PROGRESS_MIN_LOGS))
        self._shown = False
        self.t0 = time.perf_counter()

    def step(self, i: int, label: str) -> None:
        if not self.enabled:
            return
        width = 24
        done = int(width * i / max(self.total, 1))
        bar = "#" * done + "." * (width - done)
        text = f"[{bar}] {i}/{self.total} {label}"
        if self.tty:
            self.stream.write("\r\033[K" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self._shown = True

    def clear(self) -> None:
        if self.enabled and self.tty and self._shown:
            self.stream.write("\r\033[K")
            self.stream.flush()

    def done(self) -> None:
        if self.enabled and self._shown:
            self.clear()
            self.stream.write(f"{self.total} log(s) in {time.perf_counter() - self.t0:.1f} s\n")
            self.stream.flush()


def section_ids(logs: list[tuple[str, Path]]) -> list[str]:
    """One id per (scenario name, log path): the name, or name-stem where names repeat."""
    from collections import Counter

    count = Counter(name for name, _ in logs)
    ids: list[str] = []
    taken: set[str] = set()
    for name, path in logs:
        base = name if count[name] == 1 and name not in taken else f"{name}-{path.stem}"
        sid, k = base, 2
        while sid in taken:
            sid, k = f"{base}-{k}", k + 1
        ids.append(sid)
        taken.add(sid)
    return ids


def read_checked_log(path: Path) -> Any:
    """A log read and validated for the report: a regular file of a sane size, every field
    the report reads well-typed and in range; InputError (a bad log) otherwise."""
    from dpctl.log.checks import validate_log
    from dpctl.log.reader import read_log

    try:
        log = read_log(path)
    except (TypeError, ValueError, KeyError, AttributeError, OverflowError, IndexError,
            RecursionError) as exc:  # valid CRCs around content of the wrong shape
        raise InputError([Problem(str(path), 1, 1, "", f"corrupted: a field of the wrong type "
                                  f"or range ({type(exc).__name__})")]) from None
    validate_log(log)
    return log


def _checked_recheck(path: Path) -> Any:
    """One log read, validated and recomputed (its samples checked against its scenario)."""
    from dpctl.log.checks import consistency_checks
    from dpctl.report.recompute import MetricCheck, recheck

    rc = recheck(read_checked_log(path))
    rc.metric_checks.extend(MetricCheck(d.name, d.expected, d.found, "exact", "mismatch",
                                        d.note) for d in consistency_checks(rc.log))
    return rc


def _rechecks(logs: list[Path], bar: Progress) -> Iterator[tuple[Path, Any]]:
    """Each log checked and recomputed, in order; every log is read even after a bad one (to
    report all problems at once), but none is yielded after it: InputError at the end."""
    problems: list[Problem] = []
    for i, p in enumerate(logs, 1):
        bar.step(i - 1, f"reading {p.name}")
        try:
            rc = _checked_recheck(p)
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        if not problems:
            yield p, rc
        del rc  # one log in memory at a time
    if problems:
        bar.clear()
        raise InputError(problems)


def _finish(echo: Callable[[str], None], n_pass: int, n: int, quiet: bool,
            pages: list[Path]) -> int:
    """The closing lines of a report, and its exit code."""
    if n > 1 or quiet:
        echo(f"{n_pass}/{n} logs pass (recomputed)")
    if not quiet and pages:
        echo(f"report: {', '.join(str(f) for f in pages)}")
    return 0 if n_pass == n else 1


@dataclass(frozen=True)
class LogOutcome:
    """What a JSON-only report keeps of a log once its entry is written: its id and verdict."""

    id: str
    name: str
    path: Path
    passed: bool


def _missing_ancestors(folder: Path) -> list[Path]:
    """`folder` and the parents of it that do not exist yet, deepest first."""
    out = []
    while not folder.exists() and folder != folder.parent:
        out.append(folder)
        folder = folder.parent
    return out


def _json_report(logs: list[Path], out_dir: Path, quiet: bool, echo: Callable[[str], None],
                 progress_stream: TextIO | None, progress: bool | None) -> ReportResult:
    """`dpctl report --format json` without pages, in memory bounded by one log: each log is
    read, recomputed, written to report.json as its entry and dropped before the next.

    The file is written under a temporary name and renamed at the end: a bad log anywhere
    (every one is still read, to report all problems at once) leaves nothing behind, not even
    the folder. The document is `render.json_document`'s, ``passed`` after ``results``.
    """
    import json
    import textwrap

    from dpctl import __version__
    from dpctl.atomic import atomic_path
    from dpctl.report import render

    bar = Progress(len(logs), progress_stream, progress)
    lines: list[str] = []
    done: list[tuple[str, Path, bool]] = []
    created = _missing_ancestors(out_dir)
    target = out_dir / "report.json"
    try:
        with atomic_path(target) as tmp, open(tmp, "w", encoding="utf-8") as fh:
            fh.write('{\n  "dpctl_version": ' + json.dumps(__version__) + ',\n  "results": [')
            for p, rc in _rechecks(logs, bar):
                entry = json.dumps(render.result_json(rc), indent=2)
                fh.write(("," if done else "") + "\n" + textwrap.indent(entry, "    "))
                lines += render.terminal_lines(rc, quiet=quiet)
                done.append((rc.scenario.name, p, rc.passed))
                del rc
            everything = all(ok for _, _, ok in done)
            fh.write(("\n  " if done else "") + '],\n  "passed": '
                     + json.dumps(everything) + "\n}\n")
    except BaseException:
        for d in created:  # the folders this report made, if it made them and they are empty
            try:
                d.rmdir()
            except OSError:
                break
        raise
    bar.done()
    for line in lines:
        echo(line)
    ids = section_ids([(name, p) for name, p, _ in done])
    outcomes = [LogOutcome(sid, name, p, ok) for sid, (name, p, ok) in zip(ids, done,
                                                                           strict=True)]
    code = _finish(echo, sum(o.passed for o in outcomes), len(outcomes), quiet, [target])
    return ReportResult(outcomes, [target], code)


@dataclass
class ReportResult:
    sections: list[Any]
    files: list[Path]
    exit_code: int


def run_report(
    paths: list[str], out_dir: Path, formats: str = DEFAULT_FORMATS, quiet: bool = False,
    echo: Callable[[str], None] = print, progress_stream: TextIO | None = None,
    progress: bool | None = None,
) -> ReportResult:
    """Everything `dpctl report` does. Raises InputError for bad input before writing."""
    from dpctl.atomic import write_text_atomic
    from dpctl.report import render

    fmts = parse_formats(formats)
    inputs = discover(paths)
    files: list[Path] = []
    for sweep_dir in inputs.sweeps:
        from dpctl.sweep.report import sweep_report

        sub = out_dir if not inputs.logs and len(inputs.sweeps) == 1 else out_dir / sweep_dir.name
        for line in sweep_report(sweep_dir, sub, ",".join(fmts)):
            echo(line)
    if not inputs.logs:
        return ReportResult([], files, 0)
    if fmts == ["json"]:  # no pages: one log in memory at a time
        return _json_report(inputs.logs, out_dir, quiet, echo, progress_stream, progress)

    bar = Progress(len(inputs.logs), progress_stream, progress)
    rechecks = [rc for _, rc in _rechecks(inputs.logs, bar)]
    ids = section_ids([(rc.scenario.name, rc.log.path) for rc in rechecks])
    sections = [render.Section(sid, rc) for sid, rc in zip(ids, rechecks, strict=True)]
    overlay = None
    if any(f in fmts for f in ("md", "html")):
        from dpctl.report import plots

        fig_dir = out_dir / "figures"
        for i, sec in enumerate(sections, 1):
            bar.step(i - 1, f"plotting {sec.id}")
            sec.figures = plots.write_figures(sec.recheck.log, fig_dir, sec.id)
            files += [p for d in sec.figures.values() for p in d.values()]
            bar.step(i, sec.id)
        if len(sections) > 1:
            overlay = plots.save_figure(
                plots.overlay_figure([(s.id, s.recheck.log) for s in sections]), fig_dir,
                "overlay-error")
            files += list(overlay.values())
    bar.done()
    for sec in sections:
        for line in render.terminal_lines(sec.recheck, quiet=quiet):
            echo(line)
    pages = {"md": lambda: render.markdown_page(sections, out_dir, overlay),
             "html": lambda: render.html_page(sections, overlay),
             "json": lambda: render.json_text(sections)}
    written = [write_text_atomic(out_dir / f"report.{f}", pages[f]()) for f in FORMATS
               if f in fmts]
    code = _finish(echo, sum(s.recheck.passed for s in sections), len(sections), quiet, written)
    return ReportResult(sections, files + written, code)
