"""`dpctl report --format json`: one log in memory at a time, the same document the pages'
path builds, and nothing written when a log is bad."""

from __future__ import annotations

import gc
import json
import shutil
import weakref
from pathlib import Path

import pytest
from conftest import PAPER

from dpctl.cli import main
from dpctl.log.writer import write_log
from dpctl.paths import natural_key
from dpctl.report import build, render
from dpctl.report.recompute import MetricCheck, recheck
from dpctl.scenario.loader import load_scenario
from dpctl.simulate import simulate
from dpctl.verdict import evaluate


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """Twelve logs: fig4 and fig8, each copied six times (names repeat, as in a sweep)."""
    d = tmp_path_factory.mktemp("jlogs")
    src = {}
    for name in ("fig4", "fig8"):
        s = load_scenario(PAPER / f"{name}.yaml")
        traj = simulate(s)
        src[name] = write_log(d / f"{name}.mcap", traj, evaluate(s, traj.metrics))
    logs = d / "logs"
    logs.mkdir()
    for k in range(6):
        for name, p in src.items():
            shutil.copy(p, logs / f"{name}-{k}.mcap")
    return logs


def test_one_log_is_alive_at_a_time(folder: Path, tmp_path: Path, monkeypatch) -> None:
    real = build.read_checked_log
    alive: list[weakref.ref] = []
    peak = [0]

    def tracked(path: Path):
        gc.collect()
        peak[0] = max(peak[0], sum(r() is not None for r in alive))
        log = real(path)
        alive.append(weakref.ref(log))
        return log
    monkeypatch.setattr(build, "read_checked_log", tracked)
    res = build.run_report([str(folder)], tmp_path / "r", "json", quiet=True,
                           echo=lambda s: None)
    assert res.exit_code == 0 and len(res.sections) == 12
    assert peak[0] <= 1, f"{peak[0]} logs were held while the next one was read"


def test_the_document_is_the_one_the_pages_path_builds(folder: Path, tmp_path: Path) -> None:
    res = build.run_report([str(folder)], tmp_path / "r", "json", quiet=True,
                           echo=lambda s: None)
    got = json.loads((tmp_path / "r" / "report.json").read_text())
    logs = sorted(folder.glob("*.mcap"), key=natural_key)
    sections = []
    for sid, p in zip(build.section_ids([(load_log_name(p), p) for p in logs]), logs,
                      strict=True):
        rc = recheck(build.read_checked_log(p))
        from dpctl.log.checks import consistency_checks

        rc.metric_checks.extend(MetricCheck(d.name, d.expected, d.found, "exact", "mismatch",
                                            d.note) for d in consistency_checks(rc.log))
        sections.append(render.Section(sid, rc))
    assert got == json.loads(render.json_text(sections))
    assert [s.id for s in res.sections] == [s.id for s in sections]
    assert res.sections[0].id == "fig4-fig4-0"  # a repeated name gets the file's stem


def load_log_name(p: Path) -> str:
    return build.read_checked_log(p).scenario.name


def test_a_bad_log_anywhere_writes_nothing(folder: Path, tmp_path: Path, capsys) -> None:
    d = tmp_path / "mixed"
    shutil.copytree(folder, d)
    (d / "zz-bad.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 64)
    out = tmp_path / "new" / "r"
    code = main(["report", str(d), "--out", str(out), "--format", "json"])
    err = capsys.readouterr().err
    assert code == 2 and "zz-bad.mcap" in err and "Traceback" not in err
    assert not (tmp_path / "new").exists()  # not even the folder


def test_section_ids_match_the_old_rule() -> None:
    p = [Path(f"/x/{s}.mcap") for s in ("a", "b", "c", "d")]
    assert build.section_ids([("fig7", p[0]), ("fig8", p[1])]) == ["fig7", "fig8"]
    assert build.section_ids([("fig8", p[0]), ("fig8", p[1])]) == ["fig8-a", "fig8-b"]
    # a name equal to an id already given takes its stem too
    assert build.section_ids([("x", p[0]), ("x", p[0]), ("x-a", p[2])]) == \
        ["x-a", "x-a-2", "x-a-c"]
