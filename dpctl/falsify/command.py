"""`dpctl falsify` and `dpctl envelope`: the commands' logic (dpctl/cli.py only parses the
options).

Exit codes of falsify: 0 no counterexample within the budget, 1 a counterexample was found,
2 bad input. Envelope: 0 done (non-monotone brackets are reported), 2 bad input.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dpctl.errors import InputError, Problem
from dpctl.falsify.envelope import paper_bound, run_envelope
from dpctl.falsify.load import load_envelope, load_falsify
from dpctl.falsify.models import (
    MAX_BUDGET,
    MAX_SEED,
    METHODS,
    OBJECTIVES,
    EnvelopeSpec,
    Loaded,
)
from dpctl.falsify.search import SearchRun, run_search
from dpctl.paths import required_out

EXIT_NONE, EXIT_FOUND = 0, 1


def _override(loaded: Loaded, budget: int | None, seed: int | None, method: str | None,
              objective: str | None = None) -> None:
    """Apply --budget / --seed / --method / --objective to the loaded file's search section,
    with the same bounds the file's fields have."""
    s = loaded.spec.search
    problems = []
    if budget is not None and not 1 <= budget <= MAX_BUDGET:
        problems.append(Problem.usage("--budget", f"must be between 1 and {MAX_BUDGET:,} (got "
                                      f"{budget:,})"))
    if seed is not None and not 0 <= seed <= MAX_SEED:
        problems.append(Problem.usage("--seed", f"must be between 0 and 2**63 - 1 (got {seed})"))
    if method is not None and method not in METHODS:
        problems.append(Problem.usage("--method", f"got an unknown method '{method}'; choose "
                                f"from {', '.join(METHODS)}"))
    if objective is not None and objective not in OBJECTIVES:
        problems.append(Problem.usage("--objective", f"got an unknown objective '{objective}'; "
                                      f"choose from {', '.join(OBJECTIVES)}"))
    if problems:
        raise InputError(problems)
    loaded.spec.search = s.model_copy(update={k: v for k, v in (
        ("budget", budget), ("seed", seed), ("method", method), ("objective", objective))
        if v is not None})


def _worst_key(rec: dict[str, Any]) -> tuple[bool, float, int]:
    """Counterexamples first, then the smallest margin, then the earliest."""
    return (not rec["counterexample"], rec["margin"], rec["eval"])


def kept_cases(runs: list[SearchRun]) -> list[tuple[str, SearchRun, dict[str, Any]]]:
    """The evaluations written as scenario files: ("worst", run, record) first (the worst over
    every run: a counterexample whenever any run found one), then each run's first and worst
    counterexample ("<method>-first", "<method>-worst"; one file when they coincide)."""
    allrecs = [(run, r) for run in runs for r in run.records]
    run0, worst = min(allrecs, key=lambda p: _worst_key(p[1]))
    out = [("worst", run0, worst)]
    for run in runs:
        first = run.first_counterexample
        if first is None:
            continue
        out.append((f"{run.method}-first", run, first))
        last = min((r for r in run.records if r["counterexample"]), key=_worst_key)
        if last is not first:
            out.append((f"{run.method}-worst", run, last))
    return out


def case_scenario(loaded: Loaded, label: str, run: SearchRun, rec: dict[str, Any]) -> Any:
    """An evaluation as a plain scenario named <name>-<label>."""
    from dpctl.scenario.models import Scenario

    data = json.loads(rec["scenario_json"])
    data["name"] = f"{loaded.name}-{label}"
    what = ("counterexample" if rec["counterexample"]
            else "closest to failing (no counterexample)")
    data["description"] = (f"{what} of falsification {loaded.name}: evaluation {rec['eval']} "
                           f"of {run.method} (seed {run.seed}), margin {rec['margin']:+.6g}")
    return Scenario.model_validate(data)


def replay_case(loaded: Loaded, label: str, run: SearchRun, rec: dict[str, Any], out: Path
                ) -> dict[str, Any]:
    """Write one kept evaluation's YAML and MCAP log; check that `dpctl run` gives the same
    margin and the same verdict."""
    from dpctl.atomic import write_text_atomic
    from dpctl.falsify.batch import scenario_yaml
    from dpctl.falsify.margins import counterexample, judged_of_verdict, objective
    from dpctl.run import run_loaded

    scen = case_scenario(loaded, label, run, rec)
    yaml_path = out / f"{scen.name}.yaml"
    write_text_atomic(yaml_path, scenario_yaml(json.dumps(scen.model_dump(mode="json")), (
        f"# {scen.description}.\n# Replay: dpctl run {yaml_path.name}\n")))
    res = run_loaded(scen, out)
    judged = judged_of_verdict(res.verdict)
    replay = objective(judged, loaded.spec.targets)
    found = counterexample(judged, loaded.spec.targets)
    return {"label": label, "method": run.method, "seed": run.seed, "eval": rec["eval"],
            "counterexample": rec["counterexample"], "margin": rec["margin"],
            "eps_after_entry_m": rec["eps_after_entry_m"], "yaml": yaml_path.name,
            "log": None if res.log is None else Path(res.log).name, "replay_margin": replay,
            "identical": replay == rec["margin"] and found == rec["counterexample"],
            "passed": res.verdict.passed, "failed": res.verdict.failed}


def statement(run: SearchRun) -> str:
    """What one search run proved, and no more."""
    first = run.first_counterexample
    if first is not None:
        return (f"{run.method} (seed {run.seed}): counterexample after {first['eval'] + 1} "
                f"simulations")
    text = f"{run.method} (seed {run.seed}): no counterexample in {run.sims} simulations"
    if run.method == "random" and run.sims > 0:
        text += (f"; so, under uniform sampling of the decision variables, the probability of "
                 f"a counterexample is below {random_bound(run.sims):.3g} (95 % confidence)")
    return text


def random_bound(n: int, confidence: float = 0.95) -> float:
    """Upper confidence bound on the failure probability after n independent draws without a
    failure: 1 - (1 - confidence)^(1/n) (about 3/n at 95 %)."""
    return float(1.0 - (1.0 - confidence) ** (1.0 / n))


def outcome(runs: list[SearchRun]) -> str:
    """One line: found (by whom), or what the searches that found nothing proved."""
    found = [r for r in runs if r.first_counterexample is not None]
    if found:
        return "counterexample found by " + ", ".join(
            f"{r.method} (seed {r.seed}, after {r.first_counterexample['eval'] + 1} "  # type: ignore[index]
            "simulations)" for r in found)
    total = sum(r.sims for r in runs)
    return (f"no counterexample in {total} simulations ("
            + "; ".join(f"{r.method}, seed {r.seed}: {r.sims}" for r in runs)
            + "): this bounds nothing beyond these searches")


def _summary(loaded: Loaded, runs: list[SearchRun], cases: list[dict[str, Any]],
             fig: Path) -> tuple[str, str]:
    from dpctl.falsify.output import html_page, md_table

    spec = loaded.spec
    head = ["method", "seed", "objective", "simulations", "best margin", "eps at best (m)",
            "first counterexample (sims)", "sims/s"]
    rows = []
    for r in runs:
        d = r.to_dict()
        eps = d["best_eps_after_entry_m"]
        rows.append([r.method, r.seed, "n/a (uniform)" if r.method == "random" else r.objective,
                     r.sims, f"{d['best_margin']:+.4f}",
                     "n/a" if eps is None else f"{eps:.4f}",
                     d["first_counterexample_simulations"] or "none",
                     f"{d['simulations_per_s']:.1f}" if d["simulations_per_s"] else "n/a"])
    chead = ["file", "method", "evaluation", "counterexample", "margin", "dpctl run gives"]
    crows = [[c["yaml"], c["method"], c["eval"], "yes" if c["counterexample"] else "no",
              f"{c['margin']:+.6g}", f"{c['replay_margin']:+.6g}, " + (
                  "FAIL: " + ", ".join(c["failed"]) if c["failed"] else "PASS")
              + f" ({'bit for bit' if c['identical'] else 'DIFFERENT'})"] for c in cases]
    verdict = outcome(runs)
    targets = ", ".join(spec.targets) if spec.targets else "every criterion of the scenario"
    lines = [f"# Falsification {loaded.name}", "", spec.description or "", "",
             f"- file: {loaded.file}", f"- targets: {targets}",
             f"- decision variables: {len(runs[0].records[0]['u'])}",
             f"- outcome: **{verdict}**", *(f"- {statement(r)}" for r in runs), "",
             *md_table(head, rows), "", "Scenario files (each replays with `dpctl run FILE`):",
             "", *md_table(chead, crows), "", f"![convergence]({fig.name})", ""]
    html = html_page(f"Falsification {loaded.name}", [
        ("p", spec.description or ""), ("p", f"targets: {targets}"), ("p", verdict),
        *(("p", statement(r)) for r in runs), ("table", (head, rows)),
        ("table", (chead, crows)), ("img", fig)])
    return "\n".join(lines), html


def _prepare_kernel(backend: str, address: str | None, scheduler_file: str | None) -> None:
    """Build or load the kernel (with the first-run notice) before workers on this machine
    start: the process pool's, or a Dask LocalCluster's (no address given)."""
    if backend == "local" or (address is None and scheduler_file is None):
        from dpctl.prepare import prepare_kernel

        prepare_kernel(batch=True)


def _out_dir(out: Path | None) -> Path:
    from dpctl.paths import check_output_dir

    out = required_out(out)
    problems = check_output_dir(out, "--out")
    if problems:
        raise InputError(problems)
    return out


def falsify_command(
    file: Path, out: Path | None, *, budget: int | None = None, seed: int | None = None,
    method: str | None = None, objective: str | None = None, workers: int | None = None,
    backend: str = "local", address: str | None = None, scheduler_file: str | None = None,
    until_first: bool = False, baseline: str | None = None,
    force: bool = False, quiet: bool = False, echo: Callable[[str], None] = print,
) -> int:
    """Run the falsify command; return the exit code (InputError for bad input)."""
    from dpctl.atomic import write_text_atomic
    from dpctl.falsify.adversary import build_problem
    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.falsify.output import (
        prepare_out,
        write_definition,
        write_evaluations,
        write_figure,
        write_json,
    )
    from dpctl.falsify.plots import convergence_figure

    if baseline is not None and baseline not in METHODS:
        raise InputError([Problem.usage("--baseline", f"got an unknown method '{baseline}'; "
                                        f"choose from {', '.join(METHODS)}")])
    out = _out_dir(out)
    loaded = load_falsify(file)
    _override(loaded, budget, seed, method, objective)
    space = build_problem(loaded)
    s = loaded.spec.search
    prepare_out(out, "falsify", force)
    write_definition(out, loaded)
    plan = [s.method] + ([baseline] if baseline is not None and baseline != s.method else [])
    t0 = time.perf_counter()
    runs = []
    _prepare_kernel(backend, address, scheduler_file)
    with BatchEvaluator(workers, backend, address, scheduler_file) as ev:
        for m in plan:
            runs.append(run_search(space, ev, method=m, budget=s.budget, seed=s.seed,
                                   population=s.population, sigma0=s.sigma0,
                                   objective=s.objective, until_first=until_first,
                                   progress=not quiet))
    cases = [replay_case(loaded, label, run, rec, out)
             for label, run, rec in kept_cases(runs)]
    write_evaluations(out / "evaluations.parquet", [r for run in runs for r in run.records],
                      space, s.objective)
    fig = write_figure(out / "convergence.png", convergence_figure(
        runs, f"{loaded.name}: best margin vs simulations"))
    md, html = _summary(loaded, runs, cases, fig)
    write_text_atomic(out / "summary.md", md)
    write_text_atomic(out / "summary.html", html)
    found = any(r.first_counterexample is not None for r in runs)
    files = ["falsify.yaml", "evaluations.parquet", "convergence.png", "convergence.svg",
             "summary.md", "summary.html",
             *(f for c in cases for f in (c["yaml"], c["log"]) if f is not None)]
    write_json(out / "falsify.json", {
        "name": loaded.name, "file": loaded.file, "counterexample": found,
        "outcome": outcome(runs), "statements": [statement(r) for r in runs],
        "targets": loaded.spec.targets, "objective": s.objective,
        "variables": [v.name for v in space.variables],
        "runs": [r.to_dict() for r in runs], "worst": cases[0], "cases": cases,
        "workers": ev.workers, "backend": ev.backend, "seconds": time.perf_counter() - t0,
        "files": [*files, "falsify.json"],
    })
    for r in runs:
        d = r.to_dict()
        echo(f"{loaded.name}: {statement(r)} ({r.seconds:.1f} s, "
             f"{d['simulations_per_s'] or 0:.1f}/s); best margin {d['best_margin']:+.4f}")
    for c in cases:
        echo(f"{c['label']}: {out / c['yaml']} (margin {c['margin']:+.6g}; dpctl run gives "
             f"{c['replay_margin']:+.6g}, {'FAIL' if c['failed'] else 'PASS'}, "
             f"{'identical' if c['identical'] else 'DIFFERENT'})")
    echo(f"summary: {out / 'summary.md'}")
    echo(("FOUND: " if found else "") + outcome(runs) + f" ({loaded.name})")
    return EXIT_FOUND if found else EXIT_NONE


def _fmt(v: Any) -> str:
    return "n/a" if v is None else f"{v:.6g}" if isinstance(v, float) else str(v)


def envelope_command(
    file: Path, out: Path | None, *, workers: int | None = None, backend: str = "local",
    address: str | None = None, scheduler_file: str | None = None, force: bool = False,
    quiet: bool = False, echo: Callable[[str], None] = print,
) -> int:
    """Run the envelope command; return the exit code (InputError for bad input)."""
    import sys

    from dpctl.atomic import write_text_atomic
    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.falsify.envelope import axis_values
    from dpctl.falsify.output import (
        html_page,
        md_table,
        prepare_out,
        write_definition,
        write_figure,
        write_json,
        write_points,
    )
    from dpctl.falsify.plots import envelope_figure
    from dpctl.falsify.tables import csv_header

    out = _out_dir(out)
    loaded = load_envelope(file)
    spec: EnvelopeSpec = loaded.spec
    prepare_out(out, "envelope", force)
    write_definition(out, loaded)

    def say(msg: str) -> None:
        if not quiet:
            sys.stderr.write(msg + "\n")

    _prepare_kernel(backend, address, scheduler_file)
    with BatchEvaluator(workers, backend, address, scheduler_file) as ev:
        res = run_envelope(loaded, ev, say)
    bound, label = paper_bound(loaded)
    write_points(out / "points.parquet", res.points, spec.axis.path, axis_values(spec),
                 spec.limit.path, spec.limit.tolerance)
    head = [spec.axis.path, f"largest pass ({spec.limit.path})", "first fail", "status",
            "non-monotone"]
    rows = [[_fmt(r["axis_value"]), _fmt(r["bound"]), _fmt(r["first_fail"]), r["status"],
             ("yes: passes at " + ", ".join(f"{v:.4g}" for v in r["passes_above_fail"]))
             if r["non_monotone"] else "no"] for r in res.rows]
    write_text_atomic(out / "envelope.csv", "\n".join(
        [",".join(csv_header(spec.axis.path, spec.limit.path))]
        + [",".join(map(str, (r["axis_value"], r["bound"], r["first_fail"], r["status"],
                              r["non_monotone"]))) for r in res.rows]) + "\n")
    fig = write_figure(out / "envelope.png", envelope_figure(
        res.rows, res.points, spec.axis.path, spec.limit.path, bound, label,
        f"{loaded.name}: largest passing {spec.limit.path} (tolerance {spec.limit.tolerance:g})"))
    n_odd = sum(r["non_monotone"] for r in res.rows)
    text = (f"{len(res.rows)} axis values, {len(res.points)} simulations, {res.iterations} "
            f"bisection steps, tolerance {spec.limit.tolerance:g}; non-monotone brackets: "
            f"{n_odd}")
    lines = [f"# Envelope {loaded.name}", "", spec.description or "", "",
             f"- file: {loaded.file}", f"- {text}", f"- {label}" if label else "", "",
             *md_table(head, rows), f"![envelope]({fig.name})", ""]
    write_text_atomic(out / "summary.md", "\n".join(lines))
    write_text_atomic(out / "summary.html", html_page(f"Envelope {loaded.name}", [
        ("p", spec.description or ""), ("p", text), ("p", label), ("table", (head, rows)),
        ("img", fig)]))
    write_json(out / "envelope.json", {
        "name": loaded.name, "file": loaded.file, "axis": spec.axis.path,
        "limit": spec.limit.path, "tolerance": spec.limit.tolerance,
        "paper_bound": bound, "rows": res.rows, "simulations": len(res.points),
        "iterations": res.iterations, "seconds": res.seconds, "workers": ev.workers,
        "non_monotone": n_odd,
    })
    for line in md_table(head, rows):
        echo(line)
    echo(f"{loaded.name}: {text}; {res.seconds:.1f} s; results: {out / 'summary.md'}")
    if n_odd:
        echo(f"NOTE {n_odd} non-monotone bracket(s): a pass above a fail (see the table)")
    return 0
