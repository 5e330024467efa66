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
from dpctl.falsify.models import METHODS, EnvelopeSpec, Loaded
from dpctl.falsify.search import SearchRun, run_search
from dpctl.paths import required_out

EXIT_NONE, EXIT_FOUND = 0, 1


def _override(loaded: Loaded, budget: int | None, seed: int | None, method: str | None
              ) -> None:
    """Apply --budget / --seed / --method to the loaded file's search section."""
    s = loaded.spec.search
    problems = []
    if budget is not None and budget < 1:
        problems.append(Problem.usage("--budget", "must be at least 1"))
    if seed is not None and seed < 0:
        problems.append(Problem.usage("--seed", "must be >= 0"))
    if method is not None and method not in METHODS:
        problems.append(Problem.usage("--method", f"got an unknown method '{method}'; choose "
                                f"from {', '.join(METHODS)}"))
    if problems:
        raise InputError(problems)
    loaded.spec.search = s.model_copy(update={k: v for k, v in (
        ("budget", budget), ("seed", seed), ("method", method)) if v is not None})


def worst_scenario(loaded: Loaded, run: SearchRun) -> Any:
    """The best (lowest-margin) evaluation as a scenario named <name>-worst."""
    from dpctl.scenario.models import Scenario

    best = run.best
    assert best is not None
    data = json.loads(best["scenario_json"])
    data["name"] = f"{loaded.name}-worst"
    what = "counterexample" if best["counterexample"] else "closest to failing (no counterexample)"
    data["description"] = (f"{what} of falsification {loaded.name}: evaluation {best['eval']} "
                           f"of {run.method} (seed {run.seed}), margin {best['margin']:+.6g}")
    return Scenario.model_validate(data)


def replay_worst(loaded: Loaded, run: SearchRun, out: Path) -> dict[str, Any]:
    """Write the worst scenario's YAML and MCAP log; check that the replay gives the margin."""
    from dpctl.atomic import write_text_atomic
    from dpctl.falsify.batch import scenario_yaml
    from dpctl.falsify.margins import judged_of_verdict, objective
    from dpctl.run import run_loaded

    scen = worst_scenario(loaded, run)
    yaml_path = out / f"{scen.name}.yaml"
    write_text_atomic(yaml_path, scenario_yaml(json.dumps(scen.model_dump(mode="json")), (
        f"# {scen.description}.\n# Replay: dpctl run {yaml_path.name}\n")))
    res = run_loaded(scen, out)
    replay = objective(judged_of_verdict(res.verdict), loaded.spec.targets)
    best = run.best
    assert best is not None
    return {"yaml": yaml_path.name, "log": None if res.log is None else Path(res.log).name,
            "margin": replay, "identical": replay == best["margin"],
            "passed": res.verdict.passed, "failed": res.verdict.failed}


def _summary(loaded: Loaded, runs: list[SearchRun], replay: dict[str, Any],
             fig: Path) -> tuple[str, str]:
    from dpctl.falsify.output import html_page, md_table

    spec = loaded.spec
    head = ["method", "seed", "simulations", "best margin", "eps at best (m)",
            "first counterexample (sims)", "sims/s"]
    rows = []
    for r in runs:
        d = r.to_dict()
        eps = d["best_eps_after_entry_m"]
        rows.append([r.method, r.seed, r.sims, f"{d['best_margin']:+.4f}",
                     "n/a" if eps is None else f"{eps:.4f}",
                     d["first_counterexample_simulations"] or "none",
                     f"{d['simulations_per_s']:.1f}" if d["simulations_per_s"] else "n/a"])
    found = any(r.first_counterexample is not None for r in runs)
    worst = min(r["margin"] for run in runs for r in run.records)
    verdict = (f"counterexample found: worst margin {worst:+.4f}" if found
               else f"no counterexample within {runs[0].budget} simulations")
    targets = ", ".join(spec.targets) if spec.targets else "every criterion of the scenario"
    same = "bit for bit" if replay["identical"] else "DIFFERENT"
    lines = [f"# Falsification {loaded.name}", "", spec.description or "", "",
             f"- file: {loaded.file}", f"- targets: {targets}",
             f"- decision variables: {len(runs[0].records[0]['u'])}",
             f"- outcome: **{verdict}**",
             f"- worst scenario: {replay['yaml']} (log {replay['log']}); `dpctl run` gives "
             f"margin {replay['margin']:+.6g} ({same}"
             f"; {'passes' if replay['passed'] else 'fails: ' + ', '.join(replay['failed'])})",
             "", *md_table(head, rows), f"![convergence]({fig.name})", ""]
    html = html_page(f"Falsification {loaded.name}", [
        ("p", spec.description or ""), ("p", f"targets: {targets}"), ("p", verdict),
        ("p", f"worst scenario: {replay['yaml']} (log {replay['log']}), replayed margin "
              f"{replay['margin']:+.6g}"), ("table", (head, rows)), ("img", fig)])
    return "\n".join(lines), html


def _prepare_kernel(backend: str, address: str | None, scheduler_file: str | None) -> None:
    """Build or load the kernel (with the first-run notice) before workers on this machine
    start: the process pool's, or a Dask LocalCluster's (no address given)."""
    if backend == "local" or (address is None and scheduler_file is None):
        from dpctl.prepare import prepare_kernel

        prepare_kernel(batch=True)


def falsify_command(
    file: Path, out: Path | None, *, budget: int | None = None, seed: int | None = None,
    method: str | None = None, workers: int | None = None, backend: str = "local",
    address: str | None = None, scheduler_file: str | None = None, until_first: bool = False,
    minimise: bool = False, baseline: str | None = None, force: bool = False,
    quiet: bool = False, echo: Callable[[str], None] = print,
) -> int:
    """Run the falsify command; return the exit code (InputError for bad input)."""
    from dpctl.atomic import write_text_atomic
    from dpctl.falsify.adversary import build_problem
    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.falsify.output import (
        prepare_out,
        write_definition,
        write_figure,
        write_json,
        write_table,
    )
    from dpctl.falsify.plots import convergence_figure

    if until_first and minimise:
        raise InputError([Problem.usage("--until-first", "conflicts with --minimise; give "
                                  "one of them")])
    if baseline not in (None, "random"):
        raise InputError([Problem.usage("--baseline", f"got an unknown baseline '{baseline}'; "
                                  "the baseline is random")])
    out = required_out(out)
    loaded = load_falsify(file)
    _override(loaded, budget, seed, method)
    space = build_problem(loaded)
    s = loaded.spec.search
    prepare_out(out, "falsify", force)
    write_definition(out, loaded)
    plan = [s.method] + (["random"] if baseline == "random" and s.method != "random" else [])
    t0 = time.perf_counter()
    runs = []
    _prepare_kernel(backend, address, scheduler_file)
    with BatchEvaluator(workers, backend, address, scheduler_file) as ev:
        for m in plan:
            runs.append(run_search(space, ev, method=m, budget=s.budget, seed=s.seed,
                                   population=s.population, sigma0=s.sigma0,
                                   until_first=until_first, progress=not quiet))
    main = runs[0]
    replay = replay_worst(loaded, main, out)
    write_table(out / "evaluations.parquet", [r for run in runs for r in run.records])
    fig = write_figure(out / "convergence.png", convergence_figure(
        runs, f"{loaded.name}: best margin vs simulations"))
    md, html = _summary(loaded, runs, replay, fig)
    write_text_atomic(out / "summary.md", md)
    write_text_atomic(out / "summary.html", html)
    found = any(r.first_counterexample is not None for r in runs)
    write_json(out / "falsify.json", {
        "name": loaded.name, "file": loaded.file, "counterexample": found,
        "targets": loaded.spec.targets, "variables": [v.name for v in space.variables],
        "runs": [r.to_dict() for r in runs], "worst": replay, "workers": ev.workers,
        "backend": ev.backend, "seconds": time.perf_counter() - t0,
    })
    for r in runs:
        d = r.to_dict()
        first = d["first_counterexample_simulations"]
        echo(f"{loaded.name} [{r.method}, seed {r.seed}]: {r.sims} simulations in "
             f"{r.seconds:.1f} s ({d['simulations_per_s'] or 0:.1f}/s); best margin "
             f"{d['best_margin']:+.4f}; "
             + (f"first counterexample after {first} simulations" if first else
                "no counterexample"))
    echo(f"worst: {out / replay['yaml']} (replay margin {replay['margin']:+.6g}, "
         f"{'identical' if replay['identical'] else 'DIFFERENT'}); summary: "
         f"{out / 'summary.md'}")
    echo(("FOUND a counterexample" if found else
          f"no counterexample within {s.budget} simulations") + f" ({loaded.name})")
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
    from dpctl.falsify.output import (
        html_page,
        md_table,
        prepare_out,
        write_definition,
        write_figure,
        write_json,
        write_table,
    )
    from dpctl.falsify.plots import envelope_figure

    out = required_out(out)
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
    write_table(out / "points.parquet", res.points)
    head = [spec.axis.path, f"largest pass ({spec.limit.path})", "first fail", "status",
            "non-monotone"]
    rows = [[_fmt(r["axis_value"]), _fmt(r["bound"]), _fmt(r["first_fail"]), r["status"],
             ("yes: passes at " + ", ".join(f"{v:.4g}" for v in r["passes_above_fail"]))
             if r["non_monotone"] else "no"] for r in res.rows]
    write_text_atomic(out / "envelope.csv", "\n".join(
        [",".join(["axis_value", "bound", "first_fail", "status", "non_monotone"])]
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
