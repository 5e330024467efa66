"""The Python API as a notebook uses it: exports that survive re-running a cell, named and
typed results with units, and docs/api.md executed as written."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dpctl
from dpctl.core import layout as L

ROOT = Path(__file__).resolve().parents[1]
FIG7 = ROOT / "scenarios" / "paper" / "fig7.yaml"

SHORT = """name: short
current: {speed_mps: 0.1, direction_deg: 30}
controller: {knows_current: true}
initial: {x: -1.0, y: -0.5}
simulation: {duration_s: 12}
"""

# Every exported callable, called twice in a fresh interpreter, with the submodules that share
# an export's name imported in between (the import system sets dpctl.simulate = <module> then).
TWICE = r"""
import inspect, sys, tempfile, types
import dpctl
text = sys.argv[1]
out = tempfile.mkdtemp()
path = out + "/s.yaml"
open(path, "w").write(text)
calls = {
    "load_scenario": lambda: dpctl.load_scenario(path),
    "scenario_from_text": lambda: dpctl.scenario_from_text(text),
    "pack": lambda: dpctl.pack(dpctl.load_scenario(path)),
    "simulate": lambda: dpctl.simulate(dpctl.load_scenario(path)),
    "simulate_many": lambda: dpctl.simulate_many([dpctl.load_scenario(path)]),
    "evaluate": lambda: dpctl.evaluate(dpctl.load_scenario(path),
                                       dpctl.simulate(dpctl.load_scenario(path)).metrics),
    "write_log": lambda: dpctl.write_log(out + "/x.mcap", dpctl.simulate(dpctl.load_scenario(
        path)), dpctl.evaluate(dpctl.load_scenario(path), {"diverged": False, **dpctl.simulate(
        dpctl.load_scenario(path)).metrics})),
    "run_scenario": lambda: dpctl.run_scenario(path, out_dir=out),
}
functions = [n for n in dpctl.__all__ if n != "__version__"
             and inspect.isfunction(getattr(dpctl, n))]
assert sorted(functions) == sorted(calls), (functions, sorted(calls))
for rnd in range(2):
    for name in functions:
        f = getattr(dpctl, name)
        assert not isinstance(f, types.ModuleType), (rnd, name, f)
        calls[name]()
    import dpctl.simulate, dpctl.pack, dpctl.run  # noqa: E401
    import importlib; importlib.import_module("dpctl.simulate")
for name in dpctl.__all__:
    assert not isinstance(getattr(dpctl, name), types.ModuleType), name
assert callable(dpctl.simulate) and callable(dpctl.pack)
assert sys.modules["dpctl.simulate"].simulate is dpctl.simulate
from dpctl.simulate import HEADING_BUFFER  # the module stays importable by name
print("ok", len(functions))
"""


def test_every_exported_function_works_twice_in_one_process() -> None:
    proc = subprocess.run([sys.executable, "-c", TWICE, SHORT], capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["ok", "8"]


@pytest.fixture(scope="module")
def traj() -> dpctl.Trajectory:
    return dpctl.simulate(dpctl.load_scenario(FIG7))


def test_named_access_matches_the_layout(traj) -> None:
    assert np.array_equal(traj.t, traj.samples[:, L.L_T])
    for i, name in enumerate(L.LOG_FIELDS):
        assert np.array_equal(traj[name], traj.samples[:, i]), name
    assert traj["x"][0] == traj.scenario.initial.x
    assert traj.units["tau_r"] == "N m" and traj.units["psi"] == "rad"
    with pytest.raises(KeyError, match="no signal 'X'"):
        traj["X"]


def test_repr_is_short_and_says_what_happened(traj) -> None:
    r = repr(traj)
    assert len(r) < 200, r
    assert r.startswith("<Trajectory 'fig7': 4001 samples (t = 0..40 s)")
    assert f"{traj.metrics['switches']} switches" in r
    assert len(repr(traj.metrics)) < 200


def test_metrics_are_a_typed_mapping_with_units(traj) -> None:
    m = traj.metrics
    assert isinstance(m, dict)
    assert isinstance(m["switches"], int) and isinstance(m["diverged"], bool)
    assert isinstance(m["t_entry_s"], float)
    assert m.units["t_entry_s"] == "s" and m.units["peak_tau_r_cmd"] == "N m"
    assert m.units["max_current_speed_mps"] == "m/s"
    assert set(m.units) == set(m), set(m) ^ set(m.units)
    import json

    assert json.loads(json.dumps(m))["switches"] == m["switches"]


def test_samples_frame(traj) -> None:
    df = traj.to_pandas()
    assert list(df.columns) == list(L.LOG_FIELDS)
    assert df["sigma"].dtype == "int64" and set(df["sigma"]) <= {1, 2, 3}
    assert df["pos_err"].dtype == "float64"
    assert np.array_equal(df["pos_err"].to_numpy(), traj["pos_err"])
    # independent check: pos_err is |(x, y)| (the goal is the origin)
    assert np.allclose(df.eval("(x**2 + y**2)**0.5"), df["pos_err"], atol=1e-12)
    assert df.attrs["units"]["pos_err"] == "m" and df.attrs["scenario"] == "fig7"


def test_events_frame_has_typed_columns(traj) -> None:
    ev = traj.to_pandas("events")
    assert ev["kind"].dtype == "int64" and ev["from"].dtype == "int64"
    assert ev["to"].dtype == "int64" and ev["located"].dtype == bool
    modes = ev[ev.kind_name == "mode"]
    # cross-checks against the metrics the kernel counted separately
    assert len(modes) == traj.metrics["switches"]
    assert int(ev["located"].sum()) == traj.metrics["events_located"]
    for t, n in traj.metrics["transitions"].items():
        a, b = map(int, t.split("->"))
        assert ((modes["from"] == a) & (modes["to"] == b)).sum() == n
    assert set(modes["region_name"].astype(str)) <= {"A", "B", "G1", "G2"}
    # the mode after each switch is the one the samples show just after it
    for _, e in modes.head(5).iterrows():
        k = np.searchsorted(traj.t, e["t"], side="right")
        assert traj["sigma"][k] == e["to"]
    assert ev.attrs["units"]["t"] == "s" and ev.attrs["units"]["tau_r"] == "N m"
    with pytest.raises(ValueError, match="'samples' or 'events'"):
        traj.to_pandas("nope")


def test_simulate_many_gives_a_named_frame_equal_to_single_runs(traj) -> None:
    s7 = traj.scenario
    short = dpctl.scenario_from_text(SHORT)
    df = dpctl.simulate_many([s7, short], as_frame=True)
    assert list(df["name"]) == ["fig7", "short"]
    assert df.attrs["units"]["eps_after_entry_m"] == "m"
    for i, s in enumerate((s7, short)):
        alone = dpctl.simulate(s).metrics
        assert df.loc[i, "switches"] == alone["switches"]
        assert df.loc[i, "t_entry_s"] == alone["t_entry_s"]
        assert df.loc[i, "transitions_1_2"] == alone["transitions"].get("1->2", 0)
    assert df["switches"].dtype == "int64" and df["diverged"].dtype == bool
    rows = dpctl.simulate_many([short])
    assert isinstance(rows[0], dpctl.Metrics) and rows[0] == dpctl.simulate(short).metrics


def test_without_pandas_the_error_names_the_extra(traj, monkeypatch) -> None:
    """Issue 26: an optional dependency's error says how to install it with dpctl."""
    import sys

    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas -> ImportError
    for call in (traj.to_pandas, lambda: traj.to_pandas("events"),
                 lambda: dpctl.simulate_many([traj.scenario], as_frame=True)):
        with pytest.raises(ImportError, match=r"pip install 'dpctl\[pandas\]'"):
            call()


def test_public_api_has_numpydoc_docstrings() -> None:
    import inspect

    for name in dpctl.__all__:
        obj = getattr(dpctl, name)
        if name == "__version__" or not callable(obj):
            continue
        doc = inspect.getdoc(obj) or ""
        assert len(doc.splitlines()) > 3, name
        if inspect.isfunction(obj):
            assert "Parameters\n----------" in doc and "Returns\n-------" in doc, name


def test_docs_api_md_runs_as_written(tmp_path: Path, monkeypatch, capsys) -> None:
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 5
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    monkeypatch.chdir(tmp_path)
    env: dict[str, object] = {"__name__": "__api_md__"}
    for i, block in enumerate(blocks):
        exec(compile(block, f"docs/api.md[block {i}]", "exec"), env)
    out = capsys.readouterr().out
    assert "<Trajectory 'fig7'" in out and "worst: fig7-dir" in out
    assert (tmp_path / "runs" / "fig7.mcap").stat().st_size > 10_000
