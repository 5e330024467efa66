"""Bit identity with the recorded golden outputs (tests/data/golden/record.py says how).

Every paper case and option scenario is re-simulated: its metrics (by layout name), its events
and every logged sample must equal the recorded ones bit for bit (NaN equals NaN); the metric
rows of 40 shipped sweep rows must equal `simulate_packed` now. A kernel refactor or speed-up that
changes one bit of one result fails here.
"""

from __future__ import annotations

import gzip
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from dpctl.cache import kernel_module
from dpctl.core import layout as L
from dpctl.pack import pack
from dpctl.scenario.loader import load_scenario
from dpctl.scenario.models import Scenario
from dpctl.simulate import run_buffers, simulate, simulate_packed

GOLDEN = Path(__file__).resolve().parent / "data" / "golden"
_spec = importlib.util.spec_from_file_location("golden_record", GOLDEN / "record.py")
assert _spec is not None and _spec.loader is not None
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)

RUNS = np.load(GOLDEN / "runs.npz")
CASES = record.run_cases()


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shape and identical float64 bit patterns (so NaN == NaN, and -0.0 != 0.0)."""
    a = np.ascontiguousarray(a, dtype="<f8")
    b = np.ascontiguousarray(b, dtype="<f8")
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def recorded(prefix: str) -> dict[str, np.ndarray]:
    return {k[len(prefix):]: RUNS[k] for k in RUNS.files if k.startswith(prefix)}


def test_every_case_is_recorded() -> None:
    assert len(CASES) >= 14
    names = {k.split("/metric/")[0] for k in RUNS.files if "/metric/" in k}
    assert names == {record.case_name(p) for p in CASES}


@pytest.mark.parametrize("path", CASES, ids=record.case_name)
def test_run_is_bit_identical(path: Path) -> None:
    traj = simulate(load_scenario(path))
    c = record.case_name(path)
    metrics = recorded(f"{c}/metric/")
    assert len(metrics) >= 38
    diff = [n for n, v in metrics.items()
            if not same_bits(traj.metrics_vector[record.slot_index(L, n)], v)]
    assert not diff, f"{c}: metrics differ: " + ", ".join(
        f"{n} {float(metrics[n])!r} -> {traj.metrics_vector[record.slot_index(L, n)]!r}"
        for n in diff)
    for field, col in recorded(f"{c}/event/").items():
        assert same_bits(traj.events[:, L.EVENT_FIELDS.index(field)], col), f"{c}: event {field}"
    assert traj.samples.shape[0] == int(RUNS[f"{c}/log_rows"])
    for field, digest in recorded(f"{c}/log_sha256/").items():
        now = traj.samples[:, L.LOG_FIELDS.index(field)]
        if record.column_digest(now) != str(digest):
            sub = now[::record.LOG_STRIDE]
            old = RUNS[f"{c}/log/{field}"]
            first = next((i for i, (p, q) in enumerate(zip(sub, old, strict=False))
                          if not same_bits(p, q)), None)
            where = (f"row {first * record.LOG_STRIDE}: {old[first]!r} -> {sub[first]!r}"
                     if first is not None else "between the stored rows")
            pytest.fail(f"{c}: logged column {field} differs ({where})")


@pytest.mark.parametrize("path", CASES, ids=record.case_name)
def test_what_the_kernel_returns_does_not_depend_on_its_buffers(path: Path) -> None:
    """simulate does not zero the sample, event and heading buffers: every value it returns
    must be one the kernel wrote, whatever the buffers held before."""
    inputs = pack(load_scenario(path))
    runs = []
    for fill in (0.0, np.nan, -1.0e300):
        run_inputs, out = run_buffers(inputs, log_every=1)
        for buffer in (out.samples, out.events, out.heading_buffer):
            buffer.fill(fill)
        n_samples, n_events = kernel_module().simulate_one(*run_inputs.arguments(), *out)
        runs.append((out.samples[:n_samples], out.events[:n_events], out.metrics))
    for other in runs[1:]:
        assert all(same_bits(a, b) for a, b in zip(runs[0], other, strict=True))
    assert len(runs[0][1]) > 0, "a case with events"


def test_sweep_rows_are_bit_identical() -> None:
    with gzip.open(GOLDEN / "sweeps.json.gz", "rt", encoding="utf-8") as fh:
        docs = json.load(fh)
    assert len(docs) == 40
    rows = simulate_packed([pack(Scenario.model_validate(d)) for d in docs])  # raw vectors
    old = np.load(GOLDEN / "sweeps.npz")
    assert len(old.files) >= 38
    diff = [k for k in old.files
            if not same_bits(rows[:, record.slot_index(L, k.removeprefix("metric/"))], old[k])]
    assert not diff, f"sweep metric columns differ: {diff}"


def test_the_comparison_can_fail() -> None:
    """The guard itself: one flipped low bit of one metric is a difference."""
    a = np.array([0.1, np.nan])
    b = a.copy()
    assert same_bits(a, b)
    b[0] = np.nextafter(b[0], 1.0)
    assert not same_bits(a, b)
