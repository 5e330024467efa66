"""The sweep table as pandas and polars users read it: one scalar column per varied leaf,
names without quoting, typed (also all-null) columns, named metrics with units, and the base
scenario's fixed parameters."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dpctl.simulate import simulate
from dpctl.sweep.engine import run_sweep
from dpctl.sweep.load import load_sweep
from dpctl.sweep.store import base_parameters
from dpctl.trajectory import flat_metrics

pd = pytest.importorskip("pandas")
pl = pytest.importorskip("polars")

SWEEP = """\
sweep:
  name: tidy
  base:
    vehicle: {m22: 9.6572}
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1}
    initial: {x: -1.0, y: -0.5, psi_deg: 30}
    simulation: {duration_s: 3, dt_s: 0.002}
    criteria: {enter_within_s: 3, eps_m: 0.3}
  combine: grid
  vary:
    current.direction_deg: {values: [0, 180]}
    controller.knows_current: {values: [true, false]}
    initial:
      values:
        - {x: -0.2, y: 0.1}
        - {x: 0.2, y: -0.1, psi_deg: 90}
"""


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("tidy")
    f = d / "tidy.yaml"
    f.write_text(SWEEP)
    run_sweep(load_sweep(f), d / "out", workers=1, progress=False)
    return d / "out" / "results.parquet"


def test_pandas_reads_typed_tidy_columns(out: Path) -> None:
    df = pd.read_parquet(out)
    assert len(df) == 8
    assert not any("." in c for c in df.columns) and "metrics_vector" not in df.columns
    for c in df.columns:  # every name is an identifier: df.query and attribute access work
        assert c.isidentifier(), c
    assert df["initial__x"].dtype == "float64" and df["current__direction_deg"].dtype == "int64"
    assert df["controller__knows_current"].dtype == bool
    # a leaf the first value leaves out holds the effective value: the base's psi_deg
    assert sorted(set(df["initial__psi_deg"])) == [30.0, 90.0]
    # criteria no row sets are all-null, yet typed (pandas' nullable boolean, not object)
    assert df["pass_max_tau_u"].isna().all() and df["pass_max_tau_u"].dtype == "boolean"
    assert df["pass_eps_m"].dtype == "boolean" and df["passed"].dtype == bool
    assert df["switches"].dtype == "Int64" or df["switches"].dtype == "int64"
    sub = df.query("current__direction_deg == 180 and controller__knows_current and "
                   "initial__x < 0")
    assert len(sub) == 1
    # the named metrics are those of the row's own run
    from dpctl.scenario.models import Scenario

    row = sub.iloc[0]
    metrics = flat_metrics(simulate(Scenario.model_validate_json(row["scenario_json"])).metrics)
    for k in ("t_entry_s", "eps_after_entry_m", "final_error_m", "switches", "peak_tau_u"):
        v = row[k]
        assert (pd.isna(v) and metrics[k] is None) or v == metrics[k], k


def test_polars_reads_the_same_table(out: Path) -> None:
    df = pl.read_parquet(out)
    assert df.height == 8
    assert df.schema["pass_max_tau_u"] == pl.Boolean
    assert df.schema["initial__y"] == pl.Float64
    hit = df.filter((pl.col("current__direction_deg") == 0) & pl.col("controller__knows_current")
                    & (pl.col("initial__psi_deg") == 90))
    assert hit.height == 1 and hit["initial__x"][0] == 0.2
    # the same rows as pandas, in the same order
    assert df["name"].to_list() == pd.read_parquet(out)["name"].tolist()


def test_units_and_base_parameters(out: Path) -> None:
    schema = pq.read_schema(out)
    unit = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}
    assert unit["eps_after_entry_m"] == "m" and unit["t_entry_s"] == "s"
    assert unit["peak_tau_r"] == "N m" and unit["peak_tau_u_cmd"] == "N"
    assert unit["max_current_speed_mps"] == "m/s" and unit["current__direction_deg"] == "deg"
    assert unit["initial__psi_deg"] == "deg" and unit["initial__x"] == "m"
    assert unit["initial__y"] == "m" and unit["controller__knows_current"] == ""
    for f in schema:  # every column says its unit ('' for none) and what it holds
        assert set(f.metadata or {}) >= {b"unit", b"description"}, f.name
        assert f.metadata[b"description"].strip(), f.name
    assert b"initial x position" in schema.field("initial__x").metadata[b"description"]
    assert unit["time_in_mode_s_1"] == "s" and unit["switches"] == ""
    assert b"description" in schema.field("eps_after_entry_m").metadata
    base = base_parameters(out)
    assert base["vehicle__m22"] == 9.6572 and base["simulation__duration_s"] == 3
    assert base["simulation__dt_s"] == 0.002 and base["controller__vmax_mps"] == 0.1
    assert base["vehicle__m11"] == 5.5404  # a default the base did not write
    assert base_parameters(pq.read_table(out)) == base
