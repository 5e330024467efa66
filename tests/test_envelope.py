"""dpctl envelope: bracketing and bisection agree with a dense grid sweep; non-monotone brackets
are reported; bad files exit 2 with file:line:col."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dpctl.cli import main
from dpctl.errors import InputError
from dpctl.falsify.batch import BatchEvaluator
from dpctl.falsify.envelope import run_envelope
from dpctl.falsify.load import envelope_from_text, load_envelope
from dpctl.sweep.engine import run_sweep
from dpctl.sweep.load import sweep_from_text

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios" / "envelope").glob("*.yaml"))

# Fig. 7 (unknown current, vmax 0.1 m/s), shortened: 20 s at 2 ms steps
BASE = """\
  base:
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}
    initial: {x: -1.0, y: -0.5}
    simulation: {duration_s: 20, dt_s: 0.002}
    criteria: {eps_m: 0.2}
"""
DIRECTIONS = [0, 120, 240]
LIMIT = "  limit: {path: current.speed_mps, range: [0.0, 0.3], tolerance: 0.01, prescan: 4}\n"


def envelope_text(axis: str = "", limit: str = LIMIT) -> str:
    axis = axis or f"  axis: {{path: current.direction_deg, values: {DIRECTIONS}}}\n"
    return f"envelope:\n  name: e\n{BASE}{axis}{limit}"


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_envelope_files_load(path: Path) -> None:
    loaded = load_envelope(path)
    assert loaded.spec.axis.path == "current.direction_deg"
    assert loaded.spec.limit.path == "current.speed_mps"


def test_envelope_agrees_with_a_dense_grid_sweep(tmp_path: Path) -> None:
    loaded = envelope_from_text(envelope_text())
    with BatchEvaluator(workers=1) as ev:
        res = run_envelope(loaded, ev)
    step = 0.0025
    sweep = sweep_from_text(
        "sweep:\n  name: grid\n" + BASE
        + f"  vary:\n    current.direction_deg: {{values: {DIRECTIONS}}}\n"
        f"    current.speed_mps: {{range: {{start: 0.0, stop: 0.3, step: {step}}}}}\n")
    table = run_sweep(sweep, tmp_path / "grid", workers=1, progress=False, worst=0).table
    grid = table.select(["current__direction_deg", "current__speed_mps", "passed"]).to_pylist()
    assert len(res.rows) == 3
    for row in res.rows:
        col = sorted((g["current__speed_mps"], g["passed"]) for g in grid
                     if g["current__direction_deg"] == row["axis_value"])
        first_fail = next(v for v, ok in col if not ok)
        last_pass = max(v for v, ok in col if ok and v < first_fail)
        assert row["status"] == "bracketed" and row["converged"]
        assert row["first_fail"] - row["bound"] <= 0.01
        # the true boundary lies in (last_pass, first_fail] and in (bound, first_fail_env]
        assert row["bound"] < first_fail + 1e-12 and row["first_fail"] > last_pass - 1e-12
        assert abs(row["bound"] - last_pass) <= 0.01 + step, (row, last_pass, first_fail)
        # and the grid agrees with every point the envelope evaluated below its first fail
        for p in res.points:
            if p["axis_value"] == row["axis_value"] and p["limit_value"] <= last_pass:
                assert p["passed"], p
    # one batch per step: the pre-scan, then the bisection steps
    assert {p["phase"] for p in res.points} == {"prescan", "bisect"}
    assert res.iterations >= 3


def test_non_monotone_bracket_is_reported(tmp_path: Path) -> None:
    """A limit along which the scenario fails low and passes high (a looser eps) is the plainest
    non-monotone case: a pass above a fail."""
    f = tmp_path / "e.yaml"
    f.write_text(envelope_text(
        axis="  axis: {path: current.direction_deg, values: [160]}\n",
        limit="  limit: {path: criteria.eps_m, range: [0.15, 0.6], tolerance: 0.05, "
              "prescan: 4}\n"))
    out = tmp_path / "out"
    assert main(["envelope", str(f), "--out", str(out), "--workers", "1", "-q"]) == 0
    doc = json.loads((out / "envelope.json").read_text())
    row = doc["rows"][0]
    assert row["status"] == "fails_at_lo" and row["non_monotone"]
    assert row["passes_above_fail"] == pytest.approx([0.3, 0.45, 0.6])
    assert doc["non_monotone"] == 1
    assert "non-monotone" in (out / "summary.md").read_text()
    pts = pq.read_table(out / "points.parquet").to_pylist()
    assert [p["passed"] for p in pts] == [False, True, True, True]
    for name in ("envelope.png", "envelope.csv", "summary.html", "envelope.yaml"):
        assert (out / name).stat().st_size > 0


@pytest.mark.parametrize("limit, where, words", [
    ("  limit: {path: current.sped_mps, range: [0, 0.3], tolerance: 0.01}\n", "e.yaml:10:17",
     "did you mean 'current.speed_mps'"),
    ("  limit: {path: current.speed_mps, range: [0.3, 0.0], tolerance: 0.01}\n", "e.yaml:10:43",
     "needs lo <= hi"),
    ("  limit: {path: current.speed_mps, range: [0, 0.3], tolerance: 0}\n", "e.yaml:10:64",
     "must be > 0"),
    ("  limit: {path: current.speed_mps, range: [-0.1, 0.3], tolerance: 0.01}\n", "e.yaml:10:43",
     "current.speed_mps: must be >= 0"),
    ("  limit: {path: current.direction_deg, range: [0, 1], tolerance: 0.1}\n", "e.yaml:10:17",
     "must differ from axis.path"),
])
def test_bad_envelope_files_are_positioned(limit: str, where: str, words: str) -> None:
    with pytest.raises(InputError) as exc:
        envelope_from_text(envelope_text(limit=limit), "e.yaml")
    found = [str(p) for p in exc.value.problems]
    assert any(p.startswith(where) and words in p for p in found), found


def test_bad_envelope_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    f = tmp_path / "e.yaml"
    f.write_text(envelope_text(axis="  axis: {path: current.direction_deg, "
                               "distribution: {uniform: [0, 1]}}\n"))
    assert main(["envelope", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{f}:9:9" in err and "not a distribution" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_too_many_axis_values_is_refused_quickly(tmp_path: Path) -> None:
    """A step that makes 33,001 directions (each one a bisection) is a positioned error before
    any of them is validated, not minutes of validating and hours of running (the fuzz
    campaign's validate of such a file passed its 20 s watchdog)."""
    src = ROOT / "scenarios" / "envelope" / "fig6-known-current.yaml"
    text = src.read_text().replace("step: 30}", "step: 0.01}")
    with pytest.raises(InputError) as exc:
        envelope_from_text(text, str(src))
    (p,) = exc.value.problems
    assert p.field == "envelope.axis" and "33,001 axis values" in p.message
    assert p.line == next(i for i, line in enumerate(text.splitlines(), 1) if "range:" in line)
