"""`dpctl report`: verdicts recomputed from logs, pages, figures, JSON, several logs, sweeps."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from dpctl.cli import main
from dpctl.log.reader import read_log
from dpctl.log.writer import write_log
from dpctl.report.build import Progress, run_report
from dpctl.report.recompute import EXACT, check_log, recheck
from dpctl.scenario.loader import load_scenario, scenario_from_text
from dpctl.simulate import simulate
from dpctl.verdict import evaluate

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"
FIGS = ("fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10")


def write_run(path: Path, scenario, log_every: int | None = None, metrics_edit=None) -> Path:
    traj = simulate(scenario, log_every=log_every)
    metrics = dict(traj.metrics)
    if metrics_edit:
        metrics.update(metrics_edit)
    return write_log(path, traj, evaluate(scenario, metrics))


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("runs")
    out = {n: write_run(d / f"{n}.mcap", load_scenario(PAPER / f"{n}.yaml"))
           for n in ("fig7", "fig8")}
    return out


# -- recomputation -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", FIGS)
def test_full_rate_paper_log_reproduces_the_verdict_exactly(name: str, tmp_path: Path) -> None:
    s = load_scenario(PAPER / f"{name}.yaml")
    traj = simulate(s, log_every=1)
    verdict = evaluate(s, traj.metrics)
    rc = check_log(write_log(tmp_path / f"{name}.mcap", traj, verdict))
    assert rc.log.full_rate
    assert rc.verdict.passed is verdict.passed is rc.passed
    assert [c.name for c in rc.verdict.criteria] == [c.name for c in verdict.criteria]
    for mine, run in zip(rc.verdict.criteria, verdict.criteria, strict=True):
        assert mine.passed is run.passed and mine.value == run.value, mine.name
    assert all(c.status == "agree" for c in rc.criterion_checks)
    for c in rc.metric_checks:
        if c.kind == EXACT or c.name in ("eps_after_entry_m", "max_error_m"):
            assert c.status == "equal", (c.name, c.stored, c.recomputed)
        elif c.recomputed is not None:  # peaks: the post-jump torque is not logged
            assert c.status in ("equal", "lower") and c.recomputed <= c.stored
    assert rc.agrees and not rc.mismatches


def test_sampled_control_full_rate_log_is_exact_even_for_peaks(tmp_path: Path) -> None:
    """Sampled control jumps only at sample instants, which a full-rate log holds."""
    text = (PAPER / "fig8.yaml").read_text().replace(
        "  r0_m: 0.15\n", "  r0_m: 0.15\n  sample_rate_hz: 100\n")
    s = scenario_from_text(text + "actuators:\n  tau_u_max_n: 6\n", "sampled.yaml")
    traj = simulate(s, log_every=1)
    verdict = evaluate(s, traj.metrics)
    rc = check_log(write_log(tmp_path / "sampled.mcap", traj, verdict))
    assert rc.passed is verdict.passed and rc.agrees
    assert all(c.status == "agree" for c in rc.criterion_checks)
    by = {c.name: c for c in rc.metric_checks}
    for name in ("t_entry_s", "eps_after_entry_m", "peak_tau_u", "peak_tau_r",
                 "peak_tau_u_cmd", "saturated_fraction_u", "min_dwell_s", "switches"):
        assert by[name].status == "equal", (name, by[name])
    assert traj.metrics["saturated_fraction_u"] > 0  # the limit was hit


def test_decimated_log_says_what_the_rate_limits(logs, capsys) -> None:
    rc = check_log(logs["fig8"])
    assert not rc.log.full_rate and rc.passed and rc.agrees
    assert any("decimated log" in n and "lower bounds" in n for n in rc.notes)
    eps = next(c for c in rc.metric_checks if c.name == "eps_after_entry_m")
    assert eps.status in ("equal", "lower") and eps.recomputed <= eps.stored
    exact = [c for c in rc.metric_checks if c.name in ("t_entry_s", "switches", "min_dwell_s",
                                                        "heading_end_sigma3_median_rad")]
    assert all(c.status == "equal" for c in exact)
    assert main(["report", str(logs["fig8"]), "--format", "json", "--out",
                 str(Path(logs["fig8"]).parent / "r8")]) == 0
    out = capsys.readouterr().out
    assert "decimated log (100 Hz" in out and "lower bound" in out


def test_tampered_verdict_is_flagged(tmp_path: Path, capsys) -> None:
    s = load_scenario(PAPER / "fig8.yaml")
    bad = write_run(tmp_path / "fig8.mcap", s, metrics_edit={"t_entry_s": 30.0})
    rc = check_log(bad)
    assert "metric t_entry_s" not in rc.mismatches  # the metrics themselves were not edited
    assert "criterion enter_within_s" in rc.mismatches and not rc.passed
    assert main(["report", str(bad), "--format", "json", "--out", str(tmp_path / "r")]) == 1
    out = capsys.readouterr().out
    assert "MISMATCH" in out and "DISAGREES" in out


def test_unconfirmed_when_a_lower_bound_cannot_show_a_fail(tmp_path: Path) -> None:
    """An eps limit the run broke between two logged samples cannot be confirmed from them."""
    text = (PAPER / "fig8.yaml").read_text().replace("log_rate_hz: 100", "log_rate_hz: 2")
    traj = simulate(scenario_from_text(text))
    t, pos = traj.column("t"), traj.column("pos_err")
    logged = max(float(pos[t >= traj.metrics["t_entry_s"]].max()), 0.15)
    assert traj.metrics["eps_after_entry_m"] > logged  # the maximum falls between samples
    limit = 0.5 * (logged + traj.metrics["eps_after_entry_m"])
    s2 = scenario_from_text(text.replace("eps_m: 0.2", f"eps_m: {limit!r}"), "eps.yaml")
    t2 = simulate(s2)
    path = write_log(tmp_path / "eps.mcap", t2, evaluate(s2, t2.metrics))
    rc = recheck(read_log(path))
    (c,) = [c for c in rc.criterion_checks if c.name == "eps_m"]
    assert c.stored_passed is False and c.status == "unconfirmed" and not c.passed
    assert not rc.passed and not rc.mismatches


def test_full_rate_log_reproduces_peak_torques_after_jumps(tmp_path: Path) -> None:
    """The kernel's peaks often fall just after a jump: the mode/flip records carry them."""
    s = load_scenario(PAPER / "fig8.yaml")
    traj = simulate(s, log_every=1)
    assert traj.metrics["peak_tau_r"] > abs(traj.column("tau_r")).max()  # peak at a jump
    path = write_log(tmp_path / "fig8.mcap", traj, evaluate(s, traj.metrics))
    rc = recheck(read_log(path))
    for key in ("peak_tau_u", "peak_tau_r"):
        (mc,) = [m for m in rc.metric_checks if m.name == key]
        assert mc.recomputed == traj.metrics[key]


def test_failing_run_exits_1(tmp_path: Path, capsys) -> None:
    text = (PAPER / "fig7.yaml").read_text().replace("eps_m: 0.2", "eps_m: 0.16")
    scen = tmp_path / "tight.yaml"
    scen.write_text(text)
    assert main(["run", str(scen), "--out", str(tmp_path / "runs")]) == 1
    capsys.readouterr()
    code = main(["report", str(tmp_path / "runs" / "fig7.mcap"), "--format", "json",
                 "--out", str(tmp_path / "r")])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAIL eps_m" in out and "FAIL fig7" in out
    assert "| agrees" in out


# -- pages, figures, JSON ------------------------------------------------------------------------

def test_report_writes_markdown_html_and_figures(logs, tmp_path: Path, capsys) -> None:
    out = tmp_path / "report"
    code = main(["report", str(logs["fig8"]), "--out", str(out)])
    term = capsys.readouterr().out
    assert code == 0
    assert term.splitlines()[0].startswith("fig8  (")
    assert "PASS enter_within_s" in term and "PASS fig8 (recomputed from the log" in term
    md = (out / "report.md").read_text()
    assert "## fig8: PASS" in md and "| eps_m |" in md
    for kind in ("path", "error", "states", "modes", "torques"):
        assert f"![{kind}](figures/fig8-{kind}.png)" in md
        png = out / "figures" / f"fig8-{kind}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        assert (out / "figures" / f"fig8-{kind}.svg").read_text().lstrip().startswith("<?xml")
    page = (out / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and page.count("data:image/svg+xml;base64,") == 5
    assert 'src="figures' not in page and "<link" not in page  # self-contained
    assert not (out / "report.json").exists()


def test_json_carries_the_fields_of_run_json(tmp_path: Path, capsys) -> None:
    runs = tmp_path / "runs"
    assert main(["run", str(PAPER / "fig4.yaml"), "--out", str(runs), "--json",
                 str(tmp_path / "run.json"), "--quiet"]) == 0
    assert main(["report", str(runs / "fig4.mcap"), "--format", "json", "--out",
                 str(tmp_path / "r"), "--quiet"]) == 0
    capsys.readouterr()
    run_doc = json.loads((tmp_path / "run.json").read_text())
    rep_doc = json.loads((tmp_path / "r" / "report.json").read_text())
    assert set(run_doc) <= set(rep_doc)
    (a,), (b,) = run_doc["results"], rep_doc["results"]
    assert set(a) <= set(b)
    assert set(a["metrics"]) == set(b["metrics"])
    assert [c["name"] for c in a["criteria"]] == [c["name"] for c in b["criteria"]]
    assert [c["passed"] for c in a["criteria"]] == [c["passed"] for c in b["criteria"]]
    assert b["stored"]["criteria"] == a["criteria"] and b["agrees"] is True
    assert b["metrics"]["t_entry_s"] == a["metrics"]["t_entry_s"]
    assert not list((tmp_path / "r").glob("figures/*"))  # JSON only: no figures


@pytest.mark.slow  # several seconds: the suite's time budget
def test_several_logs_get_a_section_each_and_an_overlay(logs, tmp_path: Path, capsys) -> None:
    out = tmp_path / "many"
    code = main(["report", str(logs["fig7"]), str(logs["fig8"]), "--out", str(out),
                 "--format", "md,json"])
    term = capsys.readouterr().out
    assert code == 0 and "2/2 logs pass" in term
    md = (out / "report.md").read_text()
    assert "## fig7: PASS" in md and "## fig8: PASS" in md
    assert "figures/overlay-error.png" in md and (out / "figures" / "overlay-error.png").is_file()
    assert [r["scenario"] for r in json.loads((out / "report.json").read_text())["results"]] \
        == ["fig7", "fig8"]
    assert not (out / "report.html").exists()


def test_folder_of_logs_and_duplicate_names(logs, tmp_path: Path, capsys) -> None:
    d = tmp_path / "logs"
    (d / "sub").mkdir(parents=True)
    shutil.copy(logs["fig8"], d / "a.mcap")
    shutil.copy(logs["fig8"], d / "sub" / "b.mcap")
    res = run_report([str(d)], tmp_path / "r", "json", quiet=True, echo=lambda s: None)
    assert res.exit_code == 0
    assert [s.id for s in res.sections] == ["fig8-a", "fig8-b"]


def test_unknown_format_is_a_usage_error(logs, capsys) -> None:
    assert main(["report", str(logs["fig8"]), "--format", "pdf"]) == 2
    assert "unknown format 'pdf'" in capsys.readouterr().err


def test_progress_bar_for_many_logs(logs, tmp_path: Path) -> None:
    d = tmp_path / "ten"
    d.mkdir()
    for k in range(10):
        shutil.copy(logs["fig8"], d / f"run{k}.mcap")
    err = io.StringIO()
    lines: list[str] = []
    res = run_report([str(d)], tmp_path / "r", "json", quiet=True, echo=lines.append,
                     progress_stream=err)
    assert res.exit_code == 0 and lines[-1] == "10/10 logs pass (recomputed)"
    text = err.getvalue()
    assert "9/10 reading run9.mcap" in text and "10 log(s) in" in text
    one = io.StringIO()
    Progress(1, one).step(0, "x")
    assert one.getvalue() == ""  # a single log on a non-terminal: no bar


def test_sweep_folder_goes_to_sweep_report(tmp_path: Path, capsys, monkeypatch) -> None:
    sweep = tmp_path / "sweep-out"
    sweep.mkdir()
    (sweep / "results.parquet").write_bytes(b"")
    calls = []

    def fake(sweep_dir: Path, out_dir: Path, fmt: str) -> list[str]:
        calls.append((sweep_dir, out_dir, fmt))
        return ["sweep: 3/4 rows pass"]

    monkeypatch.setitem(sys.modules, "dpctl.sweep.report",
                        types.SimpleNamespace(sweep_report=fake))
    code = main(["report", str(sweep), "--out", str(tmp_path / "r"), "--format", "html"])
    assert code == 0
    assert "sweep: 3/4 rows pass" in capsys.readouterr().out
    assert calls == [(sweep, tmp_path / "r", "html")]


# -- boundaries --------------------------------------------------------------------------------

def test_report_modules_do_not_import_matplotlib_until_plotting() -> None:
    code = ("import sys, dpctl.report.recompute, dpctl.report.render, dpctl.report.build, "
            "dpctl.log.reader; assert 'numba' not in sys.modules, 'reading a log needs no "
            "kernel'; import dpctl.run, dpctl.cli; "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_heading_buffer_matches_the_kernel_front_end() -> None:
    from dpctl.report import recompute
    from dpctl.simulate import HEADING_BUFFER

    assert recompute.HEADING_BUFFER == HEADING_BUFFER


def test_a_genuine_log_of_an_extreme_run_agrees_with_itself(tmp_path: Path, capsys) -> None:
    """Issue 25: a start at x = -1e308 makes the first torques NaN; the kernel's running peak
    skips them (stored 0.0), and so must the recompute: no 'log contradicts the stored value'."""
    text = (PAPER / "fig7.yaml").read_text().replace("  x: -1.0\n", "  x: -1.0e308\n")
    s = scenario_from_text(text, "extreme.yaml")
    traj = simulate(s)
    assert traj.diverged and np.isnan(traj["tau_u"]).any()
    path = write_log(tmp_path / "extreme.mcap", traj, evaluate(s, traj.metrics))
    rc = check_log(path)
    assert not rc.mismatches and rc.agrees, [(m.name, m.stored, m.recomputed)
                                             for m in rc.metric_checks if m.status == "mismatch"]
    by = {m.name: m for m in rc.metric_checks}
    for key in ("peak_tau_u", "peak_tau_u_cmd"):
        assert by[key].recomputed == by[key].stored == traj.metrics[key] == 0.0
    assert main(["report", str(path), "--out", str(tmp_path / "r")]) == 1  # it failed, honestly
    out = capsys.readouterr()
    assert "MISMATCH" not in out.out and "internal error" not in out.err


def test_the_recompute_wraps_angles_as_the_kernel_does_to_the_bit() -> None:
    """The heading at the end of sigma=3 is recomputed with `wrap`; it must be the kernel's
    formula, also next to the odd multiples of pi where dividing by 2 pi instead of
    multiplying by 1/(2 pi) lands on the other side (e.g. 12563.229021705582)."""
    import math

    from dpctl.core import kernel
    from dpctl.report.recompute import wrap

    near = [12563.229021705582, 12544.379465784043, -12531.813095169686]
    for k in range(-300, 300):
        x = (2 * k + 1) * math.pi
        for _ in range(4):
            near += [x, -x]
            x = math.nextafter(x, math.inf)
    assert [wrap(x) for x in near] == [kernel.wrap.py_func(x) for x in near]
