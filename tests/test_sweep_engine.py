"""The sweep engine: bit-identical to `dpctl run`, independent of workers and chunking,
resumable, CI gating, failure logs, reports."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dpctl.cli import main
from dpctl.errors import InputError
from dpctl.run import run_scenario
from dpctl.simulate import simulate
from dpctl.sweep.engine import run_sweep
from dpctl.sweep.load import load_sweep
from dpctl.sweep.progress import Progress
from dpctl.sweep.store import tables_equal

#: the one slot that describes the log buffer, not the run (a batch keeps no event log)


def same_row_metrics(row: dict, metrics: dict) -> None:
    """A table row's metric columns are exactly the metrics of a run (floats bit for bit)."""
    from dpctl.trajectory import flat_metrics

    flat = flat_metrics(metrics)
    assert {k: row[k] for k in flat} == flat


SWEEP = """\
sweep:
  name: eng
  base:
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}
    initial: {x: -1.0, y: -0.5}
    simulation: {duration_s: 6, dt_s: 0.001}
    criteria: {enter_within_s: 6, eps_m: 0.2, min_dwell_s: 0.05}
  vary:
    current.direction_deg: {range: {start: 0, stop: 315, step: 45}}
    current.speed_mps: {values: [0.05, 0.15]}
    initial: {values: [{x: -1.0, y: -0.5}, {x: 0.6, y: 0.5, psi_deg: 90}]}
"""


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("sw") / "eng.yaml"
    p.write_text(SWEEP)
    return p


@pytest.fixture(scope="module")
def reference(sweep_file: Path, tmp_path_factory: pytest.TempPathFactory):
    """An uninterrupted run in one process, chunks of 5."""
    out = tmp_path_factory.mktemp("ref") / "out"
    res = run_sweep(load_sweep(sweep_file), out, workers=1, chunk_size=5, progress=False)
    return res


def test_rows_are_bit_identical_to_single_runs_and_replays(reference, tmp_path: Path) -> None:
    sweep = reference.sweep
    table = reference.table
    assert table.num_rows == len(sweep.rows) == 32
    assert table["index"].to_pylist() == list(range(32))
    rows = table.to_pylist()
    for row in sweep.rows[::3]:
        same_row_metrics(rows[row.index], simulate(row.scenario).metrics)
    # the worst cases' replay files, run by `dpctl run`, give the very same metrics
    replays = sorted((reference.out_dir / "replay").glob("*.yaml"))
    assert len(replays) == len(reference.worst) > 0
    for p in replays[:3]:
        res = run_scenario(p, out_dir=None)
        idx = int(p.stem.rsplit("-", 1)[1])
        row = table.slice(idx, 1).to_pylist()[0]
        same_row_metrics(row, res.trajectory.metrics)
        assert row["passed"] == res.passed and row["failed"] == res.verdict.failed
        assert row["scenario_id"] == sweep.rows[idx].scenario_id


def test_table_columns_hold_values_metrics_and_verdicts(reference) -> None:
    t = reference.table
    names = set(t.column_names)
    assert {"index", "name", "scenario_id", "current__direction_deg", "current__speed_mps",
            "initial__x", "initial__y", "initial__psi_deg", "passed", "failed", "pass_eps_m",
            "t_entry_s", "eps_after_entry_m", "final_error_m", "switches", "transitions_1_2",
            "time_in_mode_s_3", "status", "scenario_json"} <= names
    assert "metrics_vector" not in names and not any("." in n for n in names)
    row = t.slice(5, 1).to_pylist()[0]
    assert row["current__direction_deg"] == 45 and row["current__speed_mps"] == 0.05
    assert (row["initial__x"], row["initial__y"], row["initial__psi_deg"]) == (0.6, 0.5, 90)
    assert row["name"] == "eng-0005"
    assert row["passed"] == (not row["failed"])
    # both outcomes occur (0.15 m/s exceeds the controller's bound vmax = 0.1)
    assert 0 < sum(t["passed"].to_pylist()) < t.num_rows
    meta = json.loads(t.schema.metadata[b"dpctl.sweep"])
    assert meta["axes"] == reference.sweep.axes and meta["json_axes"] == []
    assert meta["axis_columns"]["initial"] == ["initial__x", "initial__y", "initial__psi_deg"]


def test_results_do_not_depend_on_workers_or_chunk_size(reference, sweep_file: Path,
                                                        tmp_path: Path) -> None:
    res = run_sweep(load_sweep(sweep_file), tmp_path / "pool", workers=2, chunk_size=3,
                    progress=False)
    assert tables_equal(res.table, reference.table)
    assert len(list((tmp_path / "pool" / "chunks").glob("*.parquet"))) == 11
    assert tables_equal(pq.read_table(tmp_path / "pool" / "results.parquet"), reference.table)


def test_resume_recomputes_only_missing_chunks(reference, sweep_file: Path,
                                               tmp_path: Path) -> None:
    out = tmp_path / "out"
    run_sweep(load_sweep(sweep_file), out, workers=1, chunk_size=5, progress=False)
    for k in (1, 4):
        (out / "chunks" / f"chunk-{k:06d}.parquet").unlink()
    (out / "results.parquet").unlink()
    (out / "chunks" / ".chunk-000006.parquet.x.tmp").write_text("half-written")
    res = run_sweep(load_sweep(sweep_file), out, workers=1, resume=True, progress=False)
    assert res.rows_run == 10
    assert tables_equal(res.table, reference.table)
    assert not list((out / "chunks").glob(".*.tmp"))
    # without --resume an existing sweep folder is refused, as is a different sweep
    with pytest.raises(InputError, match="pass --resume"):
        run_sweep(load_sweep(sweep_file), out, workers=1, progress=False)
    other = sweep_file.parent / "other.yaml"
    other.write_text(SWEEP.replace("stop: 315", "stop: 270"))
    with pytest.raises(InputError, match="holds a different sweep"):
        run_sweep(load_sweep(other), out, workers=1, resume=True, progress=False)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(InputError, match="not empty"):
        run_sweep(load_sweep(sweep_file), tmp_path / "full", workers=1, progress=False)
    # the saved, self-contained definition resumes the same sweep
    saved = load_sweep(out / "sweep.yaml")
    assert saved.fingerprint == reference.sweep.fingerprint


def test_cli_gates_on_the_pass_rate_and_logs_failures(reference, sweep_file: Path,
                                                      tmp_path: Path, capsys) -> None:
    rate = sum(reference.table["passed"].to_pylist()) / 32
    out = tmp_path / "cli"
    code = main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1",
                 "--require-pass-rate", f"{rate - 1e-6:.6f}", "--log-failures"])
    text = capsys.readouterr()
    assert code == 0, text
    assert f"{round(rate * 32)}/32 scenarios passed" in text.out
    assert "worst cases" in text.out and "replay: dpctl run " in text.out
    assert "sweep eng: 32/32 (100%)" in text.err  # the progress line
    failing = [r for r in reference.table.to_pylist() if not r["passed"]]
    logs = sorted((out / "failures").glob("*.mcap"))
    assert [p.stem for p in logs] == sorted(r["name"] for r in failing)
    assert all(p.stat().st_size > 1000 for p in logs)
    assert (out / "failures" / f"{failing[0]['name']}.yaml").exists()
    assert main(["sweep", str(sweep_file), "--out", str(out), "--resume", "--quiet",
                 "--require-pass-rate", "100%"]) == 1
    assert "below the required 100.0%" in capsys.readouterr().out
    assert main(["sweep", str(sweep_file), "--out", str(out), "--resume",
                 "--require-pass-rate", "2"]) == 2


def test_progress_line_has_counts_pass_rate_and_eta() -> None:
    buf = io.StringIO()
    p = Progress("x", 10, stream=buf)
    p.update(4, 3)
    p.close()
    last = buf.getvalue().strip().splitlines()[-1]
    assert last.startswith("sweep x: 4/10 (40%) | pass 75.0% |") and "ETA" in last


@pytest.mark.parametrize("fmt", ["md", "html", "json"])
def test_report_writes_maps_tables_and_replay_commands(reference, tmp_path: Path,
                                                       fmt: str) -> None:
    from dpctl.sweep.report import sweep_report

    lines = sweep_report(reference.out_dir, tmp_path / "rep", fmt)
    files = {p.name for p in (tmp_path / "rep").iterdir()}
    assert f"report.{fmt}" in files
    figs = {p.name for p in (tmp_path / "rep" / "figures").iterdir()}
    assert {"eng-heatmap-1.png", "eng-heatmap-2.svg", "eng-line-1.png"} <= figs
    assert any("dpctl run " in ln and "/replay/eng-" in ln for ln in lines)
    assert lines[0].startswith("eng: ") and "scenarios passed" in lines[0]
    if fmt == "json":
        doc = json.loads((tmp_path / "rep" / "report.json").read_text())
        rows = [r for r in doc["per_axis"] if r["axis"] == "current.speed_mps"]
        assert [r["value"] for r in rows] == ["0.05", "0.15"]
        assert sum(r["rows"] for r in rows) == 32
        for w in doc["worst"]:
            assert Path(w["replay"].split()[-1]).is_file()
    with pytest.raises(InputError, match="results.parquet"):
        sweep_report(tmp_path, tmp_path / "rep2", fmt)


def test_dpctl_report_on_a_sweep_folder(reference, tmp_path: Path, capsys) -> None:
    code = main(["report", str(reference.out_dir), "--out", str(tmp_path / "r"),
                 "--format", "md,json"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert (tmp_path / "r" / "report.md").exists()
    assert (tmp_path / "r" / "report.json").exists()
    assert "worst cases" in out and "dpctl run " in out
