"""What `dpctl falsify` and `dpctl envelope` write: every counterexample kept and replayable,
the worst file the worst over every method run, summary and falsify.json agreeing with the
files, statements that claim no more than was searched, and tables typed like the sweep's
(each of the three Parquet tables dpctl writes read with pyarrow, pandas, polars and
DuckDB)."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dpctl.cli import main
from dpctl.falsify.command import random_bound
from dpctl.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
FIG7 = ROOT / "scenarios" / "falsify" / "fig7-adversarial-current.yaml"
SHIPPED_CX = ROOT / "scenarios" / "falsify" / "counterexamples" / "fig7-turn30-counterexample.yaml"


def test_shipped_counterexample_replays_to_a_fail_bit_for_bit(tmp_path: Path) -> None:
    """The counterexample the README and docs/falsify.md quote (30 deg/s, random search, seed
    2, evaluation 875): `dpctl run` gives the search's own numbers exactly."""
    res = run_scenario(SHIPPED_CX, tmp_path)
    assert not res.verdict.passed and res.verdict.failed == ["eps_m"]
    assert res.trajectory.metrics["eps_after_entry_m"] == 0.35854157485116545
    assert res.verdict.margin == -0.4341662994046618
    rows = res.scenario.current.variation.schedule.rows
    turns = [abs(b[2] - a[2]) for a, b in zip(rows, rows[1:], strict=False)]
    assert len(rows) == 40 and max(turns) <= 30.0 and res.scenario.current.speed_mps == 0.1
    assert main(["run", str(SHIPPED_CX), "--out", str(tmp_path / "cli"), "-q"]) == 1


def test_worst_file_is_the_worst_over_every_method(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    """Issue 24: the summary said FOUND (random's) while *-worst.yaml was cmaes's passing
    candidate. Here cmaes finds nothing in 3 simulations and random (seed 2) finds a
    counterexample at its 3rd: the worst file must be random's and fail on replay."""
    out = tmp_path / "o"
    code = main(["falsify", str(FIG7), "--out", str(out), "--budget", "3", "--seed", "2",
                 "--baseline", "random", "--workers", "1", "-q"])
    assert code == 1
    doc = json.loads((out / "falsify.json").read_text())
    runs = {r["method"]: r for r in doc["runs"]}
    assert not runs["cmaes"]["counterexample"] and runs["random"]["counterexample"]
    assert doc["counterexample"] and doc["worst"]["method"] == "random"
    assert doc["worst"]["counterexample"] and not doc["worst"]["passed"]
    assert doc["worst"]["identical"]
    worst = out / doc["worst"]["yaml"]
    assert worst.name == "fig7-adversarial-current-worst.yaml"
    capsys.readouterr()
    assert main(["run", str(worst), "--out", str(tmp_path / "replay"), "-q"]) == 1
    labels = [c["label"] for c in doc["cases"]]
    assert labels[0] == "worst" and "random-first" in labels
    for c in doc["cases"]:  # every kept case is a file with its log, and replays as recorded
        assert (out / c["yaml"]).is_file() and (out / c["log"]).is_file() and c["identical"]
        assert c["counterexample"] == (not c["passed"])
    for f in doc["files"]:
        assert (out / f).is_file(), f
    assert sorted(p.name for p in out.iterdir()) == sorted(doc["files"])
    md = (out / "summary.md").read_text()
    assert "counterexample found by random (seed 2, after 3 simulations)" in md
    assert "cmaes (seed 2): no counterexample in 3 simulations" in md
    assert "holds" not in md and "held" not in md


def test_every_counterexample_is_reproducible_from_the_evaluations_table(
        tmp_path: Path) -> None:
    out = tmp_path / "o"
    assert main(["falsify", str(FIG7), "--out", str(out), "--budget", "20", "--seed", "2",
                 "--method", "random", "--workers", "1", "-q"]) == 1
    table = pq.read_table(out / "evaluations.parquet").to_pylist()
    cx = [r for r in table if r["counterexample"]]
    assert cx
    from dpctl.run import run_loaded
    from dpctl.scenario.models import Scenario

    for r in cx[:2]:
        res = run_loaded(Scenario.model_validate_json(r["scenario_json"]), None)
        assert res.verdict.margin == r["margin"] and not res.verdict.passed
        assert res.trajectory.metrics["eps_after_entry_m"] == r["eps_after_entry_m"]


def test_random_statement_is_the_binomial_bound() -> None:
    assert random_bound(1) == pytest.approx(0.95)
    assert random_bound(1000) == pytest.approx(1 - 0.05 ** (1 / 1000))
    assert random_bound(1000) == pytest.approx(3 / 1000, rel=0.01)


def _check_table(path: Path, units: dict[str, str], meta_key: bytes) -> dict:
    import pandas as pd
    import polars as pl

    schema = pq.read_schema(path)
    for f in schema:
        assert not pa.types.is_null(f.type), f.name
        assert f.metadata is not None and b"unit" in f.metadata and f.metadata[b"description"]
        assert "." not in f.name, f.name
    for name, unit in units.items():
        assert schema.field(name).metadata[b"unit"].decode() == unit, name
    df = pd.read_parquet(path)
    for name, dtype in df.dtypes.items():
        if not pa.types.is_list(schema.field(name).type):
            assert str(dtype) != "object", name
    arrow_df = pd.read_parquet(path, dtype_backend="pyarrow")
    assert all(isinstance(t, pd.ArrowDtype) for t in arrow_df.dtypes)
    pf = pl.read_parquet(path)
    assert pl.Null not in pf.schema.values() and len(pf) == len(df)
    for name, dtype in pf.schema.items():
        if pa.types.is_list(schema.field(name).type):
            assert isinstance(dtype, pl.List), name
    _check_duckdb(path, schema, len(df))
    return json.loads(schema.metadata[meta_key])


def _check_duckdb(path: Path, schema: pa.Schema, n_rows: int) -> None:
    """DuckDB reads every column with a real type: lists as lists, no NULL-typed column."""
    import duckdb

    con = duckdb.connect()
    described = con.execute("DESCRIBE SELECT * FROM read_parquet(?)", [str(path)]).fetchall()
    types = {name: kind for name, kind, *_ in described}
    assert list(types) == schema.names
    for name, kind in types.items():
        assert kind != "NULL", name
        assert kind.endswith("[]") == pa.types.is_list(schema.field(name).type), (name, kind)
    assert con.execute("SELECT count(*) FROM read_parquet(?)", [str(path)]).fetchone()[0] \
        == n_rows


def test_evaluations_table_is_typed_like_the_sweeps(tmp_path: Path) -> None:
    out = tmp_path / "o"
    main(["falsify", str(ROOT / "scenarios" / "falsify" / "fig7-gains-model-error.yaml"),
          "--out", str(out), "--budget", "6", "--workers", "1", "-q"])
    meta = _check_table(out / "evaluations.parquet", {
        "current__direction_deg": "deg", "controller__gains__k1": "1",
        "eps_after_entry_m": "m", "margin": "1", "margin_eps_m": "m",
        "margin_enter_within_s": "s", "t_entry_s": "s", "switches": "1"}, b"dpctl.falsify")
    assert meta["targets"] == ["enter_within_s", "eps_m"] and meta["objective"] == "averaged"
    assert meta["variables"][0] == "current.direction_deg"
    schema = pq.read_schema(out / "evaluations.parquet")
    assert schema.field("u").type == pa.list_(pa.float64())
    assert schema.field("failed").type == pa.list_(pa.string())
    assert schema.field("margin_heading_tol_deg").type == pa.float64()  # not judged: typed


def test_schedule_columns_are_lists(tmp_path: Path) -> None:
    out = tmp_path / "o"
    main(["falsify", str(FIG7), "--out", str(out), "--budget", "2", "--workers", "1", "-q"])
    _check_table(out / "evaluations.parquet", {"current__direction_deg": "deg",
                                               "current__speed_mps": "m/s",
                                               "current__t_s": "s"}, b"dpctl.falsify")
    schema = pq.read_schema(out / "evaluations.parquet")
    assert schema.field("current__direction_deg").type == pa.list_(pa.float64())


def test_envelope_tables_record_the_axis_and_limit(tmp_path: Path) -> None:
    f = tmp_path / "e.yaml"
    f.write_text(
        "envelope:\n  name: e\n  base:\n    current: {speed_mps: 0.1, direction_deg: 160}\n"
        "    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}\n"
        "    initial: {x: -1.0, y: -0.5}\n    simulation: {duration_s: 8, dt_s: 0.004}\n"
        "  axis: {path: current.direction_deg, values: [0, 180]}\n"
        "  limit: {path: current.speed_mps, range: [0.0, 0.3], tolerance: 0.05, prescan: 3}\n")
    out = tmp_path / "o"
    assert main(["envelope", str(f), "--out", str(out), "--workers", "1", "-q"]) == 0
    meta = _check_table(out / "points.parquet", {"current__direction_deg": "deg",
                                                 "current__speed_mps": "m/s", "margin": "1",
                                                 "eps_after_entry_m": "m"}, b"dpctl.envelope")
    assert meta["axis"] == "current.direction_deg" and meta["limit"] == "current.speed_mps"
    assert meta["axis_column"] == "current__direction_deg"
    header = (out / "envelope.csv").read_text().splitlines()[0].split(",")
    assert header == ["current__direction_deg", "largest_pass__current__speed_mps",
                      "first_fail__current__speed_mps", "status", "non_monotone"]


def test_sweep_results_table_follows_the_same_convention(tmp_path: Path) -> None:
    """The sweep's results.parquet, the third table: typed, `__` names, a unit and a
    description on every column (an axis column its scenario field's), read alike by pandas,
    polars and DuckDB."""
    f = tmp_path / "s.yaml"
    f.write_text(
        "sweep:\n  name: s\n  base:\n    current: {speed_mps: 0.1, direction_deg: 160}\n"
        "    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}\n"
        "    initial: {x: -1.0, y: -0.5}\n    simulation: {duration_s: 4, dt_s: 0.004}\n"
        "  combine: grid\n  vary:\n    current.direction_deg: {values: [0, 90]}\n"
        "    initial: {values: [{x: -1.0, y: -0.5}, {x: 1.0, y: 0.5}]}\n")
    out = tmp_path / "o"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1", "-q"]) in (0, 1)
    path = out / "results.parquet"
    schema = pq.read_schema(path)
    _check_table(path, {"current__direction_deg": "deg", "initial__x": "m", "initial__y": "m",
                        "eps_after_entry_m": "m", "t_entry_s": "s"}, next(
        k for k in schema.metadata if k.startswith(b"dpctl")))
