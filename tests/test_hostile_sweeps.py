"""Hostile sweep folders: an edited results.parquet, sweep.json or chunk file never writes
outside --out, never replaces good results, and never crashes (exit 2 or a recomputation)."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hostile.tools import dpctl, files_under

from dpctl.cli import main
from dpctl.sweep.store import tables_equal

SWEEP = """\
sweep:
  name: hs
  base:
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}
    initial: {x: -0.3, y: -0.2}
    simulation: {duration_s: 1, dt_s: 0.002}
  vary:
    current.direction_deg: {values: [0, 90, 180, 270]}
  report: {worst: 4}
"""


@pytest.fixture
def done(tmp_path: Path, capsys) -> Path:
    (tmp_path / "hs.yaml").write_text(SWEEP)
    out = tmp_path / "sw"
    code = main(["sweep", str(tmp_path / "hs.yaml"), "--out", str(out), "--workers", "1",
                 "--chunk-size", "2", "-q"])
    capsys.readouterr()
    assert code in (0, 1) and (out / "results.parquet").exists()
    return out


def _rewrite(path: Path, fn) -> None:
    table = pq.read_table(path)
    pq.write_table(fn(table), path)


@pytest.mark.parametrize("evil", ["/abs/path/victim", "../../../x", "..", ".hidden",
                                  "a/../../b"])
def test_report_never_writes_outside_out_from_the_name_column(done: Path, tmp_path: Path,
                                                              evil: str, capsys) -> None:
    victim = tmp_path / "victim.yaml"
    victim.write_text("keep")
    evil = evil.replace("/abs/path/victim", str(tmp_path / "victim"))

    def rename(t: pa.Table) -> pa.Table:
        names = pa.array([evil] * t.num_rows, pa.string())
        return t.set_column(t.column_names.index("name"), "name", names)
    _rewrite(done / "results.parquet", rename)
    before = files_under(tmp_path)
    out = tmp_path / "report"
    code = main(["report", str(done), "--out", str(out), "--format", "json"])
    err = capsys.readouterr().err
    assert code == 0, err
    after = files_under(tmp_path)
    new = {p for p in after if p not in before or after[p] != before[p]}
    assert new and all(p.startswith("report") for p in new), sorted(new)
    assert victim.read_text() == "keep"


def test_report_of_a_table_without_a_column_is_bad_input(done: Path, tmp_path: Path,
                                                         capsys) -> None:
    _rewrite(done / "results.parquet", lambda t: t.drop(["eps_limit_m"]))
    code = main(["report", str(done), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert code == 2 and "lacks the column 'eps_limit_m'" in err and "Traceback" not in err


@pytest.mark.parametrize("value", [-5, 0, "3", 2.5, None])
def test_resume_with_an_edited_chunk_size_keeps_the_results(done: Path, value, capsys) -> None:
    before = pq.read_table(done / "results.parquet")
    meta = json.loads((done / "sweep.json").read_text())
    meta["chunk_size"] = value
    (done / "sweep.json").write_text(json.dumps(meta))
    code = main(["sweep", str(done / "sweep.yaml"), "--out", str(done), "--resume", "-q"])
    err = capsys.readouterr().err
    assert code == 2 and "sweep.json:1:1: corrupted: chunk_size" in err
    assert tables_equal(pq.read_table(done / "results.parquet"), before)


def test_resume_recomputes_a_crafted_chunk(done: Path, capsys) -> None:
    before = pq.read_table(done / "results.parquet")
    chunk = done / "chunks" / "chunk-000000.parquet"

    def lie(t: pa.Table) -> pa.Table:
        names = pa.array(["../../evil"] * t.num_rows, pa.string())
        flipped = pa.array([not p for p in t["passed"].to_pylist()], pa.bool_())
        t = t.set_column(t.column_names.index("name"), "name", names)
        return t.set_column(t.column_names.index("passed"), "passed", flipped)
    table = pq.read_table(chunk)
    pq.write_table(lie(table).replace_schema_metadata(table.schema.metadata), chunk)
    (done / "results.parquet").unlink()
    code = main(["sweep", str(done / "sweep.yaml"), "--out", str(done), "--resume", "-q"])
    capsys.readouterr()
    assert code in (0, 1)
    assert tables_equal(pq.read_table(done / "results.parquet"), before)
    assert not (done.parent / "evil.yaml").exists()


def test_sweep_whose_base_is_itself(tmp_path: Path, capsys) -> None:
    (tmp_path / "self.yaml").write_text(
        "sweep:\n  name: self\n  base: self.yaml\n  vary:\n    simulation.dt_s: {values: "
        "[0.001]}\n")
    code = main(["validate", str(tmp_path / "self.yaml")])
    err = capsys.readouterr().err
    assert code == 2 and "is a sweep file; base must be a scenario" in err
    assert "missing required key" not in err


@pytest.mark.parametrize("make", ["parent_file", "dangling"])
def test_sweep_out_unusable_is_bad_input(tmp_path: Path, make: str, capsys) -> None:
    (tmp_path / "hs.yaml").write_text(SWEEP)
    if make == "parent_file":
        (tmp_path / "f").write_text("keep")
        out = tmp_path / "f" / "sub"
    else:
        out = tmp_path / "dang"
        out.symlink_to(tmp_path / "nowhere")
    code = main(["sweep", str(tmp_path / "hs.yaml"), "--out", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and f"{out}:1:1: --out:" in err and "Traceback" not in err


def test_summary_names_the_workers_used(tmp_path: Path, capsys) -> None:
    (tmp_path / "hs.yaml").write_text(SWEEP)
    from dpctl.sweep.engine import max_workers

    code = main(["sweep", str(tmp_path / "hs.yaml"), "--out", str(tmp_path / "o"),
                 "--workers", str(max_workers()), "--chunk-size", "4"])
    out = capsys.readouterr().out
    assert code in (0, 1) and "1 worker;" in out and f"{max_workers()} worker" not in out


def _many_rows(done: Path, n: int) -> None:
    """Replace results.parquet by a small file of `n` rows (the first row repeated, its
    scenario JSON shortened: it compresses to almost nothing), schema and metadata kept."""
    table = pq.read_table(done / "results.parquet")
    block = table.take(pa.array([0] * min(n, 100_000), pa.int64()))
    i = block.column_names.index("scenario_json")
    block = block.set_column(i, block.schema.field(i), pa.array(["{}"] * block.num_rows))
    with pq.ParquetWriter(done / "results.parquet", table.schema, compression="zstd") as w:
        for lo in range(0, n, block.num_rows):
            w.write_table(block.slice(0, min(block.num_rows, n - lo)))


@pytest.mark.parametrize("n", [6_000_000, 5_000])
def test_report_refuses_a_table_of_more_rows_than_its_sweep_before_reading_it(
        done: Path, tmp_path: Path, n: int) -> None:
    """A few MB of Parquet holding millions of rows (2.6 GB of memory, then 'realloc failed'):
    refused from the footer, in bounded memory."""
    _many_rows(done, n)
    assert (done / "results.parquet").stat().st_size < 8e6
    four_gib = 4 << 30

    def cap() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (four_gib, four_gib))
    r = dpctl("report", str(done), "--out", str(tmp_path / "r"), "--format", "json",
              cwd=tmp_path, timeout=120, preexec=cap)
    assert r.code == 2, r.err
    rows = f"{n:,} rows"
    assert f"results.parquet: holds {rows}" in r.err and "Traceback" not in r.err, r.err
    assert "realloc" not in r.err and not (tmp_path / "r").exists()


def test_resume_recomputes_a_chunk_whose_footer_claims_too_much(done: Path, capsys) -> None:
    before = pq.read_table(done / "results.parquet")
    chunk = done / "chunks" / "chunk-000000.parquet"
    t = pq.read_table(chunk)
    huge = pa.array(["x" * (3 << 20)] * t.num_rows, pa.string())  # 3 MiB names
    t = t.set_column(t.column_names.index("name"), "name", huge)
    pq.write_table(t.replace_schema_metadata(pq.read_schema(chunk).metadata), chunk)
    (done / "results.parquet").unlink()
    code = main(["sweep", str(done / "sweep.yaml"), "--out", str(done), "--resume", "-q"])
    capsys.readouterr()
    assert code in (0, 1)
    assert tables_equal(pq.read_table(done / "results.parquet"), before)


#: command-line values a user (or a script) may pass: each is exit 2 with a message naming the
#: option, or a sweep that runs; never a traceback, a hang, a fork bomb or a write outside --out
OPTION_VALUES = [
    ("--workers", v) for v in ["0", "-1", "100000", "999999999999", "x", "1.5", ""]
] + [
    ("--chunk-size", v) for v in ["0", "-5", "10001", "99999999999999", "nan", "1e3"]
] + [
    ("--require-pass-rate", v) for v in ["nan", "inf", "-0.1", "1e308%", "101%", "", "%",
                                         "0x10", "1_0%"]
] + [
    ("--emit-scenario", v) for v in ["../../etc/passwd", "-1", "99999999999999999999", "",
                                     "a" * 5000, "hs-0001"]
] + [
    ("--address", v) for v in ["not a url", "tcp://", "tcp://[::1", "inproc://x",
                               "tcp://127.0.0.1:99999", "ucx://127.0.0.1:1",
                               "tcp://127.0.0.1:0", "tcp://" + "a" * 3000 + ":1"]
] + [
    ("--scheduler-file", v) for v in ["/dev/zero", "/dev/null", "/", "/proc/self/environ",
                                      "no-such-file.json"]
]


@pytest.mark.parametrize(("option", "value"), OPTION_VALUES,
                         ids=[f"{o}={v[:20]!r}" for o, v in OPTION_VALUES])
def test_hostile_command_line_values(tmp_path: Path, option: str, value: str,
                                     monkeypatch, capsys) -> None:
    import time

    monkeypatch.setenv("DPCTL_DASK_TIMEOUT", "2s")
    (tmp_path / "hs.yaml").write_text(SWEEP)
    out = tmp_path / "o"
    args = ["sweep", str(tmp_path / "hs.yaml"), "--out", str(out), "-q", option, value]
    if option in ("--address", "--scheduler-file"):
        args += ["--backend", "dask"]
    elif option != "--workers":
        args += ["--workers", "1"]
    before = files_under(tmp_path)
    t0 = time.monotonic()
    code = main(args)
    seconds = time.monotonic() - t0
    err = capsys.readouterr().err
    assert code in (0, 1, 2) and "Traceback" not in err and "internal error" not in err, err
    assert seconds < 60
    if code == 2:
        assert err.count("error:") >= 1 and (option in err or "--out" in err), err
        assert len(err) < 2000  # a 3,000-character address is not echoed whole
        assert not out.exists() or option == "--require-pass-rate" and not any(
            out.iterdir())
    new = set(files_under(tmp_path)) - set(before)
    assert all(p.startswith("o") for p in new), sorted(new)


@pytest.mark.parametrize(("option", "value", "says"), [
    ("--workers", "100000", "must be between 1 and"),
    ("--chunk-size", "10001", "must be between 1 and 10,000 rows"),
])
def test_options_past_their_bound_are_refused_not_obeyed(tmp_path: Path, option: str,
                                                         value: str, says: str,
                                                         capsys) -> None:
    """A million-row sweep at --chunk-size 10**9 built every row in one worker's memory, and
    --workers 100000 with 25,000 chunks started 25,000 processes."""
    (tmp_path / "hs.yaml").write_text(SWEEP)
    code = main(["sweep", str(tmp_path / "hs.yaml"), "--out", str(tmp_path / "o"), "-q",
                 option, value])
    err = capsys.readouterr().err
    assert code == 2 and f"{option} {says}" in err and not (tmp_path / "o").exists(), err
