"""Hostile falsification and envelope files and options: every numeric field at NaN, +-inf, 0,
negative, huge and a boolean gives exit 2 with a position (or a correct run), never exit 3, a
traceback or a hang; the CLI overrides keep the file's bounds; outputs on dangling links and
interrupted --force runs lose or mix nothing."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import Any

import pytest
import yaml

from dpctl.cli import main
from dpctl.falsify import command as fc
from dpctl.falsify import search as fsearch

BASE: dict[str, Any] = {
    "current": {"speed_mps": 0.1, "direction_deg": 160},
    "controller": {"knows_current": False, "vmax_mps": 0.1, "r0_m": 0.15},
    "initial": {"x": -1.0, "y": -0.5},
    "simulation": {"duration_s": 6, "dt_s": 0.005},
    "criteria": {"eps_m": 0.2},
}
FALSIFY: dict[str, Any] = {"falsify": {
    "name": "h", "base": BASE, "targets": ["eps_m"],
    "adversary": {
        "current": {"pieces": 3, "speed_mps": [0.05, 0.1], "direction_deg": [0, 360],
                    "max_turn_rate_degps": 45, "max_speed_rate_mps2": 0.02},
        "initial": {"annulus": {"r_min_m": 0.5, "r_max_m": 1.5}, "psi_deg": [-90, 90]},
        "parameters": {"controller.gains.k1": [0.1, 0.3]},
    },
    "search": {"method": "random", "budget": 2, "seed": 1, "population": 2, "sigma0": 0.3},
}}
ENVELOPE: dict[str, Any] = {"envelope": {
    "name": "he", "base": BASE,
    "axis": {"path": "current.direction_deg", "values": [0, 180]},
    "limit": {"path": "current.speed_mps", "range": [0.0, 0.3], "tolerance": 0.1,
              "prescan": 2},
}}
# numeric fields: (path of keys, index in a [lo, hi] list or None)
FALSIFY_FIELDS = [
    ("adversary.current.pieces", None), ("adversary.current.speed_mps", 0),
    ("adversary.current.speed_mps", 1), ("adversary.current.direction_deg", 0),
    ("adversary.current.direction_deg", 1), ("adversary.current.max_turn_rate_degps", None),
    ("adversary.current.max_speed_rate_mps2", None),
    ("adversary.initial.annulus.r_min_m", None), ("adversary.initial.annulus.r_max_m", None),
    ("adversary.initial.psi_deg", 0), ("adversary.initial.psi_deg", 1),
    ("adversary.parameters.controller.gains.k1", 0),
    ("adversary.parameters.controller.gains.k1", 1), ("search.budget", None),
    ("search.seed", None), ("search.population", None), ("search.sigma0", None),
]
ENVELOPE_FIELDS = [("limit.range", 0), ("limit.range", 1), ("limit.tolerance", None),
                   ("limit.prescan", None), ("axis.values", 0)]
VALUES: list[Any] = [float("nan"), float("inf"), float("-inf"), 0, -1, 1e308, 2**64, True]


def _set(doc: dict[str, Any], kind: str, field: str, index: int | None, value: Any) -> None:
    node = doc[kind]
    keys = field.split(".")
    if keys[0] == "adversary" and keys[1] == "parameters":
        keys = [*keys[:2], ".".join(keys[2:])]
    for k in keys[:-1]:
        node = node[k]
    if index is None:
        node[keys[-1]] = value
    else:
        node[keys[-1]][index] = value


def _yaml(doc: dict[str, Any]) -> str:
    return yaml.safe_dump(doc, sort_keys=False)


def _run(argv: list[str], capsys: pytest.CaptureFixture) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err


def _accepted(template: dict[str, Any], kind: str, field: str, index: int | None, value: Any,
              tmp_path: Path, capsys: pytest.CaptureFixture) -> Path | None:
    """The file with `value` at the field, if `dpctl validate` accepts it (None when it is
    refused, with a position); a boolean is never accepted as a number."""
    doc = copy.deepcopy(template)
    _set(doc, kind, field, index, value)
    f = tmp_path / f"{kind}.yaml"
    f.write_text(_yaml(doc))
    code, err = _run(["validate", str(f)], capsys)
    assert code in (0, 2), err
    if code == 2:
        assert f"{f}:" in err  # positioned
        return None
    assert not isinstance(value, bool)
    return f


@pytest.mark.parametrize("value", VALUES, ids=repr)
@pytest.mark.parametrize("field, index", FALSIFY_FIELDS, ids=lambda v: str(v))
def test_falsify_numeric_field_is_refused_or_runs(field: str, index: int | None, value: Any,
                                                  tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    f = _accepted(FALSIFY, "falsify", field, index, value, tmp_path, capsys)
    if f is None:
        return
    code, err = _run(["falsify", str(f), "--out", str(tmp_path / "o"), "--workers", "1",
                      "--budget", "2", "-q"], capsys)
    assert code in (0, 1), err
    doc_out = json.loads((tmp_path / "o" / "falsify.json").read_text())
    assert doc_out["worst"]["identical"]


@pytest.mark.parametrize("value", VALUES, ids=repr)
@pytest.mark.parametrize("field, index", ENVELOPE_FIELDS, ids=lambda v: str(v))
def test_envelope_numeric_field_is_refused_or_runs(field: str, index: int | None, value: Any,
                                                   tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    f = _accepted(ENVELOPE, "envelope", field, index, value, tmp_path, capsys)
    if f is None:
        return
    code, err = _run(["envelope", str(f), "--out", str(tmp_path / "o"), "--workers", "1",
                      "-q"], capsys)
    assert code == 0, err


@pytest.mark.parametrize("field, value, words", [
    ("limit.tolerance", 1e-30, "below 1e-09 of the range's width"),
    ("limit.range", [-1e308, 1e308], "too wide to bisect"),
])
def test_envelope_tolerance_is_bounded_by_the_range(field: str, value: Any, words: str,
                                                    tmp_path: Path,
                                                    capsys: pytest.CaptureFixture) -> None:
    """Issue 25: tolerance 1e-30 validated, then bisected without end."""
    doc = copy.deepcopy(ENVELOPE)
    _set(doc, "envelope", field, None, value)
    f = tmp_path / "e.yaml"
    f.write_text(_yaml(doc))
    code, err = _run(["envelope", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and words in err and f"{f}:" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("field, value, words", [
    ("adversary.current.piece_s", 1e-7, "pieces over the 6 s run; at most 100,000"),
    ("search.seed", 2**63, "must be <= 9223372036854775807"),
    ("adversary.initial.annulus.r_max_m", 1e308, "r_max_m: must be <="),
    ("adversary.current.pieces", True, "must be a number (got true)"),
    ("search.budget", False, "must be a number (got false)"),
])
def test_falsify_inputs_that_used_to_blow_up(field: str, value: Any, words: str,
                                             tmp_path: Path,
                                             capsys: pytest.CaptureFixture) -> None:
    """Issue 25: piece_s 1e-7 ate 1.2 GB, seed >= 2**63 and r_max_m 1e308 overflowed, booleans
    were read as numbers."""
    doc = copy.deepcopy(FALSIFY)
    if field.endswith("piece_s"):
        del doc["falsify"]["adversary"]["current"]["pieces"]
    _set(doc, "falsify", field, None, value)
    f = tmp_path / "f.yaml"
    f.write_text(_yaml(doc))
    code, err = _run(["falsify", str(f), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and words in err and f"{f}:" in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("option, value, words", [
    ("--budget", "1000000000000", "between 1 and 1,000,000"),
    ("--budget", "0", "between 1 and 1,000,000"),
    ("--seed", str(2**63), "between 0 and 2**63 - 1"),
    ("--seed", "-1", "between 0 and 2**63 - 1"),
    ("--method", "nope", "unknown method"),
    ("--objective", "nope", "unknown objective"),
])
def test_overrides_keep_the_files_bounds(option: str, value: str, words: str,
                                         tmp_path: Path) -> None:
    """Issue 25: --budget 1000000000000 bypassed the cap the file enforces."""
    f = tmp_path / "f.yaml"
    f.write_text(_yaml(FALSIFY))
    from dpctl.errors import InputError

    kw: dict[str, Any] = {option[2:]: value if option in ("--method", "--objective")
                          else int(value)}
    with pytest.raises(InputError) as exc:
        fc.falsify_command(f, tmp_path / "o", **kw)
    assert words in str(exc.value.problems[0])
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("cmd", ["falsify", "envelope"])
def test_out_on_a_dangling_symlink_is_a_usage_error(cmd: str, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture) -> None:
    """Issue 25: exit 3 (FileExistsError) where run and sweep give exit 2."""
    f = tmp_path / "f.yaml"
    f.write_text(_yaml(FALSIFY if cmd == "falsify" else ENVELOPE))
    link = tmp_path / "out"
    os.symlink(tmp_path / "nowhere", link)
    code, err = _run([cmd, str(f), "--out", str(link)], capsys)
    assert code == 2 and "dangling symbolic link" in err
    assert link.is_symlink() and not (tmp_path / "nowhere").exists()


def test_interrupted_force_leaves_no_old_results_beside_the_new_definition(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """Issue 25: an interrupted `falsify --force` over a finished search left the new
    falsify.yaml beside the old falsify.json, evaluations and worst case."""
    f = tmp_path / "f.yaml"
    f.write_text(_yaml(FALSIFY))
    out = tmp_path / "o"
    keep = tmp_path / "o" / "notes.txt"
    code, _ = _run(["falsify", str(f), "--out", str(out), "--workers", "1", "-q"], capsys)
    assert code in (0, 1)
    keep.write_text("mine")
    old = sorted(p.name for p in out.iterdir())
    assert "falsify.json" in old and "evaluations.parquet" in old and "h-worst.yaml" in old
    doc = copy.deepcopy(FALSIFY)
    doc["falsify"]["search"]["seed"] = 2
    f.write_text(_yaml(doc))

    def interrupted(*a: Any, **k: Any) -> Any:
        raise KeyboardInterrupt

    monkeypatch.setattr(fsearch, "_evaluate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        fc.falsify_command(f, out, workers=1, force=True, quiet=True)
    left = sorted(p.name for p in out.iterdir())
    assert left == ["falsify.yaml", "notes.txt"], left
    assert "seed: 2" in (out / "falsify.yaml").read_text()
    monkeypatch.undo()
    # the interrupted folder is still recognised as ours: --force replaces it
    code, _ = _run(["falsify", str(f), "--out", str(out), "--workers", "1", "--force", "-q"],
                   capsys)
    assert code in (0, 1) and (out / "falsify.json").exists()
    assert keep.read_text() == "mine"
