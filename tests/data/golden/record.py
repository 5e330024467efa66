"""Record the golden kernel outputs that `tests/test_golden.py` compares bit for bit.

    python tests/data/golden/record.py        # from the repository root; rewrites the .npz/.json.gz

What is recorded (all with the code of the commit that wrote these files):

- `runs.npz`: for every `scenarios/paper/*.yaml` and every `tests/data/golden/scenarios/*.yaml`
  (short option scenarios: sampled control, sensors, actuator limits, Gauss-Markov current,
  schedules, model error, velocity feedback), at the scenario's own log rate:
  `<case>/metric/<SLOT>` the metrics vector by layout name (`M_TRANSITIONS+4` is the fifth slot
  of a multi-slot metric), `<case>/event/<field>` every event column (`layout.EVENT_FIELDS`),
  and for every logged column (`layout.LOG_FIELDS`) the SHA-256 of all its float64 bytes
  (`<case>/log_sha256/<field>`, bit identity of every sample) plus every LOG_STRIDE-th value
  (`<case>/log/<field>`, to show where a difference starts; full logs would not fit in 2 MB).
- `sweeps.json.gz`: 10 evenly spaced rows of each shipped sweep (`scenarios/sweeps/*.yaml`),
  as the fully expanded scenario documents (so the test does not depend on the sweep expander),
  and `sweeps.npz`: their `simulate_packed` metric rows, `metric/<SLOT>` one column each.

Metrics are compared by name, so new metrics may be added to the layout without re-recording.
Re-record only when a change of results is intended and explained.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
ROWS_PER_SWEEP = 10
LOG_STRIDE = 10


def metric_slots(layout) -> dict[str, int]:
    """Every metrics slot of the layout, by name: `M_X` or `M_X+i` for multi-slot metrics."""
    base = sorted((v, k) for k, v in vars(layout).items()
                  if k.startswith("M_") and isinstance(v, int))
    slots: dict[str, int] = {}
    for (i, name), (nxt, _) in zip(base, [*base[1:], (layout.N_METRICS, "")], strict=True):
        slots[name] = i
        for j in range(1, nxt - i):
            slots[f"{name}+{j}"] = i + j
    return slots


def slot_index(layout, name: str) -> int:
    """The index of a recorded slot name in the (possibly newer) layout."""
    base, _, off = name.partition("+")
    return int(getattr(layout, base)) + (int(off) if off else 0)


def column_digest(col: np.ndarray) -> str:
    """SHA-256 of a column's float64 values, little-endian (NaN payloads included)."""
    return hashlib.sha256(np.ascontiguousarray(col, dtype="<f8").tobytes()).hexdigest()


def run_cases() -> list[Path]:
    return sorted((ROOT / "scenarios" / "paper").glob("*.yaml")) + sorted(
        (HERE / "scenarios").glob("*.yaml"))


def case_name(path: Path) -> str:
    return f"{path.parent.name}/{path.stem}"


def sweep_rows() -> list[dict]:
    from dpctl.sweep.expand import expand
    from dpctl.sweep.load import load_sweep

    docs = []
    for f in sorted((ROOT / "scenarios" / "sweeps").glob("*.yaml")):
        sw = load_sweep(f)
        if not getattr(sw, "rows", None):
            expand(sw)
        rows = sw.rows
        picks = np.unique(np.linspace(0, len(rows) - 1, ROWS_PER_SWEEP).round().astype(int))
        docs += [json.loads(rows[i].scenario_json) for i in picks]
    return docs


def main() -> None:
    from dpctl.core import layout as L
    from dpctl.pack import pack
    from dpctl.scenario.loader import load_scenario
    from dpctl.scenario.models import Scenario
    from dpctl.simulate import simulate, simulate_packed

    slots = metric_slots(L)
    out: dict[str, np.ndarray] = {}
    for path in run_cases():
        traj = simulate(load_scenario(path))
        c = case_name(path)
        for name, i in slots.items():
            out[f"{c}/metric/{name}"] = np.array(traj.metrics_vector[i])
        for j, field in enumerate(L.LOG_FIELDS):
            out[f"{c}/log/{field}"] = traj.samples[::LOG_STRIDE, j].copy()
            out[f"{c}/log_sha256/{field}"] = np.array(column_digest(traj.samples[:, j]))
        out[f"{c}/log_rows"] = np.array(traj.samples.shape[0])
        for j, field in enumerate(L.EVENT_FIELDS):
            out[f"{c}/event/{field}"] = traj.events[:, j].copy()
    np.savez_compressed(HERE / "runs.npz", **out)

    docs = sweep_rows()
    rows = simulate_packed([pack(Scenario.model_validate(d)) for d in docs])
    np.savez_compressed(HERE / "sweeps.npz",
                        **{f"metric/{name}": rows[:, i].copy() for name, i in slots.items()})
    with gzip.open(HERE / "sweeps.json.gz", "wt", encoding="utf-8") as fh:
        json.dump(docs, fh, sort_keys=True)
    print(f"recorded {len(run_cases())} runs and {len(docs)} sweep rows into {HERE.name}/")


if __name__ == "__main__":
    main()
