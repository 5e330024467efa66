"""`dpctl tune`: the command's logic and its outputs (dpctl/commands/tune.py parses options).

Exit codes: 0 the final parameters survived the final search and pass every case of the hard
set, 1 no parameters were found that do, 2 bad input.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dpctl.errors import InputError, Problem
from dpctl.falsify.command import random_bound
from dpctl.falsify.models import MAX_BUDGET, MAX_SEED, _at
from dpctl.falsify.search import SearchRun
from dpctl.tune.loop import Case, Score, TuneResult, falsify, round_seeds, run_tuning
from dpctl.tune.models import MAX_ROUNDS, ROUND_SEEDS, LoadedTune, load_tune
from dpctl.tune.space import with_values

EXIT_SURVIVED, EXIT_NOT_FOUND = 0, 1


def _override(loaded: LoadedTune, rounds: int | None, budget: int | None, seed: int | None
              ) -> None:
    """--rounds / --budget (the falsifier's) / --seed (the tuning's and falsifier's)."""
    spec = loaded.spec
    problems = []
    if rounds is not None and not 1 <= rounds <= MAX_ROUNDS:
        problems.append(Problem.usage("--rounds", f"must be between 1 and {MAX_ROUNDS} (got "
                                      f"{rounds})"))
    if budget is not None and not 1 <= budget <= MAX_BUDGET:
        problems.append(Problem.usage("--budget", f"must be between 1 and {MAX_BUDGET:,} (got "
                                      f"{budget:,})"))
    if seed is not None and not 0 <= seed <= MAX_SEED - ROUND_SEEDS:
        problems.append(Problem.usage("--seed", f"must be between 0 and 2**63 - "
                                      f"{ROUND_SEEDS + 1:,} (got {seed})"))
    if problems:
        raise InputError(problems)
    if rounds is not None:
        spec.rounds = rounds
    if budget is not None:
        spec.falsifier = spec.falsifier.model_copy(update={"budget": budget})
    if seed is not None:
        spec.search = spec.search.model_copy(update={"seed": seed})
        spec.falsifier = spec.falsifier.model_copy(update={"seed": seed})


def search_statement(runs: list[SearchRun]) -> str:
    """What searches that found nothing proved, and no more."""
    if not runs:
        return "no falsifier was run (no adversary): the set above is all that was checked"
    total = sum(r.sims for r in runs)
    seeds = ", ".join(str(r.seed) for r in runs)
    text = (f"no counterexample within {total} simulations ({runs[0].method}, seeds {seeds}, "
            f"{runs[0].budget} per search)")
    if runs[0].method == "random":
        text += (f"; under uniform sampling of the adversary's choices the probability of a "
                 f"counterexample is below {random_bound(total):.3g} (95 % confidence)")
    return text


def _fmt_values(values: dict[str, Any]) -> str:
    return ", ".join(f"{p.removeprefix('controller.')}={v:.4g}" if isinstance(v, float)
                     else f"{p.removeprefix('controller.')}={v}" for p, v in values.items())


def _case_rows(cases: list[Case], start: Score, final: Score) -> list[list[Any]]:
    def cell(s: Score, i: int) -> str:
        return f"{s.margins[i]:+.4f} " + ("FAIL" if s.failed[i] else "pass")

    return [[c.label, c.origin, ", ".join(c.targets) if c.targets else "all", cell(start, i),
             cell(final, i)] for i, c in enumerate(cases)]


def _round_rows(res: TuneResult) -> list[list[Any]]:
    rows = []
    for r in res.rounds:
        found = ", ".join(f"seed {s.seed}: " + (
            f"after {s.first_counterexample['eval'] + 1}" if s.first_counterexample else "none")
            for s in r.searches) or "n/a"
        rows.append([r.index, _fmt_values(r.score.values), r.cases, f"{r.score.worst:+.4f}",
                     r.score.n_failed, found, len(r.added), r.tuning_sims, r.falsifier_sims])
    return rows


ROUND_HEAD = ["round", "parameters", "cases", "worst margin", "failing", "falsifier (sims to "
              "first counterexample)", "added", "tuning sims", "falsifier sims"]
CASE_HEAD = ["case", "origin", "targets", "start parameters", "tuned parameters"]


def _write_scenario(out: Path, name: str, data: dict[str, Any], what: str | None = None
                    ) -> str:
    """`data` (named and described) validated and written as OUT/name, a replayable YAML whose
    first comment line is `what` (default: its description)."""
    from dpctl.atomic import write_text_atomic
    from dpctl.falsify.batch import scenario_yaml
    from dpctl.scenario.models import Scenario

    scen = Scenario.model_validate(data)
    write_text_atomic(out / name, scenario_yaml(json.dumps(scen.model_dump(mode="json")), (
        f"# {what or scen.description}.\n# Replay: dpctl run {name}\n")))
    return name


def _write_cases(out: Path, loaded: LoadedTune, res: TuneResult) -> list[str]:
    """Every case of the hard set as two replayable scenarios: start and tuned parameters."""
    files = []
    for c in res.cases:
        for which, values in (("start", res.start), ("tuned", res.final.values)):
            data = with_values(c.data, values)
            data["name"] = f"{loaded.name}-{c.label}-{which}"
            data["description"] = f"{c.origin}; {which} parameters ({_fmt_values(values)})"
            files.append(_write_scenario(out, f"case-{c.label}-{which}.yaml", data))
    return files


def _write_start_counterexamples(out: Path, loaded: LoadedTune, check: list[SearchRun]
                                 ) -> list[str]:
    """The first counterexample of the final search against the start parameters, per seed."""
    files = []
    for run in check:
        rec = run.first_counterexample
        if rec is None:
            continue
        data = json.loads(rec["scenario_json"])
        data["name"] = f"{loaded.name}-start-counterexample-seed{run.seed}"
        data["description"] = (f"counterexample of the start parameters found by the final "
                               f"search of tuning {loaded.name}: {run.method} (seed {run.seed}),"
                               f" evaluation {rec['eval']}, margin {rec['margin']:+.6g}")
        files.append(_write_scenario(out, f"counterexample-start-seed{run.seed}.yaml", data))
    return files


def _falsify_file(loaded: LoadedTune, values: dict[str, Any], which: str) -> dict[str, Any]:
    """A falsify file of the adversary against `values` (for a fresh search by the user)."""
    assert loaded.adversary is not None
    base = with_values(loaded.base_data, values)
    base["name"] = f"{loaded.name}-{which}"
    raw = dict(loaded.adversary.raw)
    raw.update(name=f"{loaded.name}-{which}",
               search=loaded.falsifier_search().model_dump(mode="json"), base=base,
               description=f"the adversary of tuning {loaded.name} against the {which} "
               f"parameters ({_fmt_values(values)})")
    return {"falsify": raw}


def _summary(loaded: LoadedTune, res: TuneResult, check: list[SearchRun], fig: Path
             ) -> tuple[str, str, str]:
    from dpctl.falsify.output import html_page, md_table

    final_runs = res.rounds[-1].searches
    proved = (search_statement(final_runs) if res.survived and final_runs
              else search_statement([]) if res.survived else res.reason)
    start_check = ("; ".join(f"seed {r.seed}: counterexample after "
                             f"{r.first_counterexample['eval'] + 1} simulations"
                             if r.first_counterexample else f"seed {r.seed}: none in {r.sims}"
                             for r in check) or "n/a")
    lines_info = [
        f"file: {loaded.file}",
        f"parameters: {', '.join(loaded.spec.parameters)}",
        f"start: {_fmt_values(res.start)}",
        f"tuned: {_fmt_values(res.final.values)}",
        f"outcome: {'SURVIVED' if res.survived else 'NOT FOUND'}: {res.reason}",
        f"what was proved: {proved}",
        f"the final search against the start parameters: {start_check}",
        f"worst margin over the {len(res.cases)} cases: start "
        f"{res.start_score.worst:+.4f} ({res.start_score.n_failed} failing), tuned "
        f"{res.final.worst:+.4f} ({res.final.n_failed} failing)",
        f"simulations: {res.simulations:,} in {res.seconds:.1f} s",
    ]
    rounds, cases = _round_rows(res), _case_rows(res.cases, res.start_score, res.final)
    md = "\n".join([f"# Tuning {loaded.name}", "", loaded.spec.description or "", "",
                    *(f"- {x}" for x in lines_info), "", "## Rounds", "",
                    *md_table(ROUND_HEAD, rounds), "", f"![worst margin per round]({fig.name})",
                    "", "## The hard set (each case replays with `dpctl run "
                    "case-<label>-<start|tuned>.yaml`)", "", *md_table(CASE_HEAD, cases), ""])
    html = html_page(f"Tuning {loaded.name}", [
        ("p", loaded.spec.description or ""), *(("p", x) for x in lines_info),
        ("h2", "Rounds"), ("table", (ROUND_HEAD, rounds)), ("img", fig),
        ("h2", "The hard set"), ("table", (CASE_HEAD, cases))])
    return md, html, proved


def _check_json(json_file: Path | None) -> None:
    from dpctl.paths import check_output_file

    if json_file is None:
        return
    problems = check_output_file(json_file, "--json")
    if problems:
        raise InputError(problems)


def tune_command(
    file: Path, out: Path | None, *, rounds: int | None = None, budget: int | None = None,
    seed: int | None = None, workers: int | None = None, backend: str = "local",
    address: str | None = None, scheduler_file: str | None = None,
    json_file: Path | None = None, force: bool = False, quiet: bool = False,
    echo: Callable[[str], None] = print,
) -> int:
    """Run the tune command; return the exit code (InputError for bad input)."""
    from dpctl.atomic import write_text_atomic
    from dpctl.falsify.batch import BatchEvaluator, InvalidCandidateError
    from dpctl.falsify.command import _out_dir, _prepare_kernel
    from dpctl.falsify.output import prepare_out, write_definition, write_figure, write_json
    from dpctl.tune.plots import rounds_figure

    out = _out_dir(out)
    _check_json(json_file)
    loaded = load_tune(file)
    _override(loaded, rounds, budget, seed)
    prepare_out(out, "tune", force)
    write_definition(out, loaded)
    t0 = time.perf_counter()
    _prepare_kernel(backend, address, scheduler_file)
    with BatchEvaluator(workers, backend, address, scheduler_file) as ev:
        try:
            res = run_tuning(loaded, ev, progress=not quiet)
        except InvalidCandidateError as exc:  # the load-time checks cover the known cases
            raise InputError([_at(loaded.smap, ("tune", "parameters"), (
                f"a candidate made an invalid scenario: {exc.message}; narrow the ranges"),
                key=True)]) from None
        last = res.rounds[-1]
        check = (falsify(loaded, ev, res.start, round_seeds(loaded, last.index))
                 if res.survived and last.searches else [])
        n_workers, backend_used = ev.workers, ev.backend
    files = _write_cases(out, loaded, res)
    files += _write_tuned(out, loaded, res)
    files += _write_start_counterexamples(out, loaded, check)
    fig = write_figure(out / "rounds.png", rounds_figure(res, f"{loaded.name}: worst margin "
                                                          "over the hard set, per round"))
    md, html, proved = _summary(loaded, res, check, fig)
    write_text_atomic(out / "summary.md", md)
    write_text_atomic(out / "summary.html", html)
    write_text_atomic(out / "rounds.csv", _csv(ROUND_HEAD, _round_rows(res)))
    write_text_atomic(out / "cases.csv", _csv(CASE_HEAD, _case_rows(
        res.cases, res.start_score, res.final)))
    files = ["tune.yaml", "rounds.csv", "cases.csv", "rounds.png", "rounds.svg", "summary.md",
             "summary.html", *files, "tune.json"]
    doc = _doc(loaded, res, check, proved, files, n_workers, backend_used,
               time.perf_counter() - t0)
    write_json(out / "tune.json", doc)
    if json_file is not None:
        write_json(json_file, doc)
    for r in res.rounds:
        echo(f"round {r.index}: worst margin {r.score.worst:+.4f} over {r.cases} case(s) "
             f"({r.score.n_failed} failing); falsifier: "
             + ("found a counterexample" if r.found else "none" if r.searches else "n/a"))
    echo(f"tuned: {_fmt_values(res.final.values)} -> {out / 'tuned.yaml'}")
    echo(f"summary: {out / 'summary.md'}")
    echo(("SURVIVED: " if res.survived else "NOT FOUND: ") + proved + f" ({loaded.name})")
    return EXIT_SURVIVED if res.survived else EXIT_NOT_FOUND


def _write_tuned(out: Path, loaded: LoadedTune, res: TuneResult) -> list[str]:
    """tuned.yaml (the base with the tuned parameters) and, with an adversary, falsify files
    of it against the tuned and the start parameters."""
    import yaml

    from dpctl.atomic import write_text_atomic

    data = with_values(loaded.base_data, res.final.values)
    data["name"] = f"{loaded.name}-tuned"
    data["description"] = (f"{loaded.base_data.get('description', '')} -- tuned by dpctl tune "
                           f"{loaded.name}: {_fmt_values(res.final.values)}").strip(" -")
    _write_scenario(out, "tuned.yaml", data, f"The base scenario of tuning {loaded.name} with "
                    "the tuned parameters")
    files = ["tuned.yaml"]
    if loaded.adversary is not None:
        for which, values in (("tuned", res.final.values), ("start", res.start)):
            name = f"falsify-{which}.yaml"
            write_text_atomic(out / name, (
                f"# A fresh falsification of the {which} parameters:\n"
                f"#   dpctl falsify {name} --out falsify-{which} --seed S\n"
                + yaml.safe_dump(_falsify_file(loaded, values, which), sort_keys=False)))
            files.append(name)
    return files


def _csv(head: list[str], rows: list[list[Any]]) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    w.writerows(rows)
    return buf.getvalue()


def _doc(loaded: LoadedTune, res: TuneResult, check: list[SearchRun], proved: str,
         files: list[str], workers: int, backend: str, seconds: float) -> dict[str, Any]:
    return {
        "name": loaded.name, "file": loaded.file, "survived": res.survived,
        "reason": res.reason, "proved": proved, "parameters": list(loaded.spec.parameters),
        "start": res.start, "tuned": res.final.values, "targets": loaded.spec.targets,
        "rounds": [{
            "round": r.index, "parameters": r.score.values, "cases": r.cases,
            "worst_margin": r.score.worst, "failing": r.score.n_failed,
            "candidates": r.candidates, "tuning_simulations": r.tuning_sims,
            "tuning_seconds": r.tuning_s, "falsifier": [s.to_dict() for s in r.searches],
            "added": r.added} for r in res.rounds],
        "cases": [{"label": c.label, "origin": c.origin, "targets": c.targets,
                   "start_margin": res.start_score.margins[i],
                   "start_failed": res.start_score.failed[i],
                   "tuned_margin": res.final.margins[i], "tuned_failed": res.final.failed[i]}
                  for i, c in enumerate(res.cases)],
        "start_on_final_search": [r.to_dict() for r in check],
        "simulations": res.simulations, "workers": workers, "backend": backend,
        "seconds": seconds, "files": files,
    }
