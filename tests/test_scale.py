"""Scale: rows made on demand give the same rows and the same results as rows made at load time;
too large a sweep is refused at once; the merge and the worst-row selection stream chunk by chunk;
`dpctl run` starts without scipy."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dpctl.errors import InputError
from dpctl.sweep import expand
from dpctl.sweep.engine import run_sweep
from dpctl.sweep.load import sweep_from_text
from dpctl.sweep.replay import WorstRows, worst_rows
from dpctl.sweep.store import tables_equal

ROOT = Path(__file__).resolve().parents[1]

BASE = """\
  base:
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}
    initial: {x: -1.0, y: -0.5}
    simulation: {duration_s: 12, dt_s: 0.002}
    criteria: {enter_within_s: 8, eps_m: 0.18, min_dwell_s: 0.05}
"""

GRID = ("sweep:\n  name: g\n" + BASE + "  vary:\n"
        "    current.direction_deg: {range: {start: 0, stop: 300, step: 60}}\n"
        "    controller.knows_current: {values: [true, false]}\n")
RANDOM = ("sweep:\n  name: r\n" + BASE + "  combine: random\n  samples: 9\n  seed: 3\n"
          "  vary:\n"
          "    current.direction_deg: {distribution: {uniform: [0, 360]}}\n"
          "    current.speed_mps: {values: [0.05, 0.1]}\n")
ZIP = ("sweep:\n  name: z\n" + BASE + "  combine: zip\n  vary:\n"
       "    initial.x: {values: [-1.0, 0.5, 0.7]}\n    initial.y: {values: [-0.5, 0.5, -0.6]}\n")


def lazy(monkeypatch: pytest.MonkeyPatch, text: str, sample: int = 2):
    monkeypatch.setattr(expand, "EAGER_ROWS", 0)
    monkeypatch.setattr(expand, "SAMPLE_ROWS", sample)
    return sweep_from_text(text, "s.yaml")


@pytest.mark.parametrize("text", [GRID, RANDOM, ZIP], ids=["grid", "random", "zip"])
def test_rows_on_demand_equal_rows_at_load_time(text: str, monkeypatch) -> None:
    eager = sweep_from_text(text, "s.yaml")
    assert isinstance(eager.rows, list)
    on_demand = lazy(monkeypatch, text)
    assert not isinstance(on_demand.rows, list)
    assert len(on_demand.rows) == len(eager.rows) > 2
    for a, b in zip(eager.rows, on_demand.rows, strict=True):
        assert (a.index, a.values, a.scenario_json, a.scenario_id) == (
            b.index, b.values, b.scenario_json, b.scenario_id)
    assert on_demand.fingerprint == eager.fingerprint
    last = len(eager.rows) - 1
    found = on_demand.find(f"{eager.name}-{last:04d}")
    assert found is not None and found.scenario_json == eager.rows[last].scenario_json


def test_sweep_with_rows_made_by_the_workers_equals_the_eager_one(monkeypatch, tmp_path) -> None:
    eager = run_sweep(sweep_from_text(GRID, "s.yaml"), tmp_path / "eager", workers=1,
                      chunk_size=5, progress=False)
    made = lazy(monkeypatch, GRID)
    inline = run_sweep(made, tmp_path / "inline", workers=1, chunk_size=5, progress=False)
    pool = run_sweep(made, tmp_path / "pool", workers=2, chunk_size=4, progress=False)
    assert eager.table.num_rows == 12
    assert tables_equal(inline.table, eager.table)
    assert tables_equal(pool.table, eager.table)
    assert 0 < eager.n_passed < 12
    assert inline.n_passed == pool.n_passed == eager.n_passed
    assert [r["index"] for r in inline.worst] == [r["index"] for r in eager.worst]
    # resume: every chunk file is recognised from its footer, nothing is computed again
    again = run_sweep(made, tmp_path / "inline", workers=1, resume=True, progress=False)
    assert again.rows_run == 0 and again.n_passed == eager.n_passed
    assert [r["index"] for r in again.worst] == [r["index"] for r in eager.worst]
    assert [r["scenario_json"] for r in again.worst] == [r["scenario_json"] for r in eager.worst]
    assert tables_equal(again.table, eager.table)


def test_invalid_row_beyond_the_sample_is_a_positioned_error_at_run_time(
        monkeypatch, tmp_path: Path) -> None:
    text = ("sweep:\n  name: bad\n" + BASE + "  combine: random\n  samples: 40\n  seed: 11\n"
            "  vary:\n    controller.gains.k1: {distribution: {choice: [0.2, 0.3, -1]}}\n")
    sweep = lazy(monkeypatch, text, sample=1)
    bad = [i for i in range(40) if sweep.space.values(i)["controller.gains.k1"] < 0]
    assert bad and 0 not in bad and 39 not in bad, "the test needs a bad row outside the sample"
    with pytest.raises(InputError) as exc:
        run_sweep(sweep, tmp_path / "out", workers=1, chunk_size=8, progress=False)
    msg = str(exc.value)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "gains.k1" in ln)
    assert msg.startswith(f"s.yaml:{line}:") and f"row {bad[0]} (" in msg
    assert "must be > 0" in msg and "more rows" in msg


def test_a_billion_row_grid_is_refused_at_once() -> None:
    text = ("sweep:\n  name: huge\n" + BASE + "  vary:\n"
            "    current.direction_deg: {range: {start: 0, stop: 99999, step: 1}}\n"
            "    controller.gains.k1: {range: {start: 1, stop: 10000, step: 1}}\n")
    t0 = time.perf_counter()
    with pytest.raises(InputError) as exc:
        sweep_from_text(text, "s.yaml")
    assert time.perf_counter() - t0 < 5
    assert "the grid has 1,000,000,000 rows (limit 5,000,000)" in str(exc.value)
    assert str(exc.value).startswith("s.yaml:")


def test_worst_rows_chunk_by_chunk_equal_a_sort_of_the_whole_table(tmp_path: Path) -> None:
    res = run_sweep(sweep_from_text(GRID, "s.yaml"), tmp_path / "o", workers=1, chunk_size=5,
                    progress=False, worst=0)
    table = pq.read_table(tmp_path / "o" / "results.parquet")
    rows = table.to_pylist()
    for k in (1, 4, 12, 20):
        tracker = WorstRows(k)
        for lo in range(0, table.num_rows, 5):
            tracker.add(table.slice(lo, 5))
        got = tracker.rows()
        assert [r["index"] for r in got] == [r["index"] for r in worst_rows(table, k)]
        assert all(r["scenario_json"] == rows[r["index"]]["scenario_json"] for r in got)
        assert len(got) == min(k, len(rows))
        # failing rows first, and within each group the largest eps / limit first
        key = [(r["passed"], -(r["eps_after_entry_m"] or float("inf")) / r["eps_limit_m"])
               for r in got if not r["failed"] or len(r["failed"]) == 1]
        assert [k[0] for k in key] == sorted(k[0] for k in key)
    assert res.worst == []


def test_dpctl_run_loads_only_what_a_run_needs_and_matches_the_library(tmp_path: Path) -> None:
    """A run loads no plotting, table or optimisation library, nor the parts of scipy dpctl uses
    elsewhere (sweep intervals, falsify's de); numba's own BLAS probe may import scipy.linalg.
    Its metrics are the library's."""
    from dpctl.scenario.loader import load_scenario
    from dpctl.simulate import simulate

    fig7 = ROOT / "scenarios" / "paper" / "fig7.yaml"
    heavy = ("matplotlib", "pyarrow", "cma", "scipy.special", "scipy.optimize", "scipy.stats")
    code = ("import sys; from dpctl.cli import main; "
            f"rc = main(['run', {str(fig7)!r}, '--out', {str(tmp_path)!r}, '-q', "
            f"'--json', {str(tmp_path / 'r.json')!r}]); "
            f"print(rc, *[m in sys.modules for m in {heavy!r}])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.split()
    assert out[-len(heavy) - 1:] == ["0"] + ["False"] * len(heavy)
    got = json.loads((tmp_path / "r.json").read_text())["results"][0]["metrics"]
    want = simulate(load_scenario(fig7)).metrics
    assert json.dumps(got, sort_keys=True) == json.dumps(want, sort_keys=True)
