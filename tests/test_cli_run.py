"""`dpctl run` end to end, through the real console entry point, on real files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dpctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"
FIG4 = (PAPER / "fig4.yaml").read_text()


def test_paper_scenarios_pass_with_json_and_logs(tmp_path: Path) -> None:
    out = tmp_path / "logs"
    js = tmp_path / "results.json"
    code = main(["run", str(PAPER), "--out", str(out), "--json", str(js), "--quiet"])
    assert code == 0
    doc = json.loads(js.read_text())
    assert doc["passed"] is True and len(doc["results"]) == 7
    names = [r["scenario"] for r in doc["results"]]
    assert names == ["fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10"]
    for r in doc["results"]:
        assert Path(r["log"]).is_file() and Path(r["log"]).stat().st_size > 10_000
        assert {"t_entry_s", "eps_after_entry_m", "final_error_m", "switches", "transitions",
                "min_dwell_s", "time_in_mode_s", "heading_end_sigma3_median_rad", "sgn_flips",
                "peak_tau_u", "peak_tau_r", "events_capped"} <= set(r["metrics"])
        for c in r["criteria"]:
            assert set(c) == {"name", "passed", "value", "limit", "message", "margin",
                              "margin_normalised"}
            assert c["passed"] and c["margin"] >= 0
            assert c["margin_normalised"] == c["margin"] / c["limit"]
        assert r["margin"] == min(c["margin_normalised"] for c in r["criteria"]) > 0
    fig7 = next(r for r in doc["results"] if r["scenario"] == "fig7")
    assert 5 < fig7["metrics"]["t_entry_s"] < 20
    assert sum(fig7["metrics"]["transitions"].values()) == fig7["metrics"]["switches"]


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_failing_criterion_exits_1_and_says_why(tmp_path: Path, capsys) -> None:
    text = (PAPER / "fig7.yaml").read_text().replace("eps_m: 0.2", "eps_m: 0.16")
    p = write(tmp_path, "tight.yaml", text)
    code = main(["run", str(p), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAIL eps_m" in out and "FAIL fig7" in out
    assert "PASS enter_within_s" in out


def test_current_stronger_than_the_bound_stalls_and_fails(tmp_path: Path, capsys) -> None:
    text = (PAPER / "fig7.yaml").read_text().replace("speed_mps: 0.1", "speed_mps: 0.2")
    code = main(["run", str(write(tmp_path, "strong.yaml", text)), "--no-log"])
    out = capsys.readouterr().out
    assert code == 1
    assert "never entered" in out and "exceeds the controller's bound" in out


def test_diverging_run_is_a_fail_not_a_crash(tmp_path: Path, capsys) -> None:
    # a 0.5 s step is outside RK4's stability region of the closed loop (ku = kr = 5 per s)
    text = (PAPER / "fig7.yaml").read_text().replace("dt_s: 0.001", "dt_s: 0.5")
    code = main(["run", str(write(tmp_path, "coarse.yaml", text)), "--no-log", "--json",
                 str(tmp_path / "r.json")])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAIL finite" in out and "diverged" in out
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["results"][0]["metrics"]["diverged"] is True


def test_invalid_input_exits_2_without_traceback(tmp_path: Path) -> None:
    text = (PAPER / "fig7.yaml").read_text().replace("r0_m: 0.15", "r0_m: -0.15")
    p = write(tmp_path, "bad.yaml", text)
    proc = subprocess.run([sys.executable, "-m", "dpctl", "run", str(p)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "r0_m" in ln)
    assert f"bad.yaml:{line}:9: controller.r0_m:" in proc.stderr


def test_run_refuses_an_explicit_sweep_file(tmp_path: Path, capsys) -> None:
    p = write(tmp_path, "s.yaml", "sweep:\n  name: x\n")
    assert main(["run", str(p)]) == 2
    assert "dpctl sweep" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["run"], ["run", "--nope", "x.yaml"], ["frobnicate"]])
def test_usage_errors_exit_2(args: list[str]) -> None:
    assert main(args) == 2


def test_schema_command_prints_the_scenario_schema(capsys) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["title"] == "Scenario"
    assert "controller" in schema["properties"]


@pytest.mark.parametrize("json_of", [lambda out: out, lambda out: out / "."])
def test_json_at_the_out_folder_is_refused_before_anything_runs(tmp_path: Path, capsys,
                                                                 json_of) -> None:
    """`--out X --json X`: the JSON would be the folder of the logs. Refused (exit 2, at
    --json) before anything is simulated or written."""
    f = tmp_path / "fig4.yaml"
    f.write_text(FIG4)
    out = tmp_path / "X"
    assert main(["run", str(f), "--out", str(out), "--json", str(json_of(out))]) == 2
    cap = capsys.readouterr()
    assert "--json: is the --out folder" in cap.err
    assert not out.exists() and "PASS" not in cap.out


def test_outputs_inside_another_output_file_are_refused(tmp_path: Path, capsys) -> None:
    f = tmp_path / "fig4.yaml"
    f.write_text(FIG4)
    r = tmp_path / "r.json"
    assert main(["run", str(f), "--out", str(r / "logs"), "--json", str(r)]) == 2
    assert "--out: lies inside the --json file" in capsys.readouterr().err
    assert main(["run", str(f), "--no-log", "--json", str(r), "--junit", str(r / "x.xml")]) == 2
    assert "--junit: lies inside the --json file" in capsys.readouterr().err
    assert not r.exists()
