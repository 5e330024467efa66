"""Write a run to an MCAP log: JSON messages with embedded JSON Schemas, atomically."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dpctl import __version__
from dpctl.atomic import atomic_path
from dpctl.log.foxglove import foxglove_records, log_time_ns, log_times_ns
from dpctl.log.mcap_writer import McapWriter
from dpctl.log.schemas import (
    DPCTL_TOPICS,
    LOG_FORMAT_VERSION,
    LOG_PROFILE,
    STATE_COLUMN,
    STATE_FIELDS,
    event_message,
)
from dpctl.scenario.loader import scenario_to_yaml

#: the time column of a state row
COL_T = STATE_COLUMN["t"]


if TYPE_CHECKING:
    from dpctl.simulate import Trajectory
    from dpctl.verdict import Verdict

_STATE_JSON = "{" + ", ".join(f'"{f}": %s' for f in STATE_FIELDS) + "}"


def state_messages(samples: Any) -> list[bytes]:
    """The /dpctl/state JSON of every sample row.

    Finite rows are rendered all at once: one `%` over a template repeated per row, split into
    messages. Each column is turned into text once (`_column_text`: repr of a finite float is
    valid JSON and round-trips exactly); a non-finite value becomes null, through json.dumps,
    row by row.
    """
    import numpy as np

    if len(samples) == 0:
        return []
    if np.isfinite(samples).all():
        texts: dict[bytes, list[str]] = {}
        columns = []
        for j in range(samples.shape[1]):
            col = np.ascontiguousarray(samples[:, j])
            key = col.tobytes()
            if key not in texts:
                texts[key] = _column_text(col)
            columns.append(texts[key])
        values = [v for row in zip(*columns, strict=True) for v in row]
        text = ((_STATE_JSON + "\n") * len(samples)) % tuple(values)
        return text.encode().split(b"\n")[:-1]
    return [json.dumps({f: _clean(float(v)) for f, v in zip(STATE_FIELDS, row, strict=True)}
                       ).encode() for row in samples]


def _column_text(col: Any) -> list[str]:
    """repr of every value of a finite column; a column of few distinct values (a mode, a
    constant current) is rendered once per distinct value. Columns that repeat another one (a
    noiseless measurement, an unsaturated command) are rendered once by the caller."""
    import numpy as np

    first = col[0]
    if (col == first).all():
        return [repr(float(first))] * len(col)
    distinct, where = np.unique(col, return_inverse=True)
    if len(distinct) * 8 < len(col):
        names = [repr(v) for v in distinct.tolist()]
        return [names[i] for i in where.tolist()]
    return [repr(v) for v in col.tolist()]


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _metadata(traj: Trajectory, verdict: Verdict) -> list[tuple[str, dict[str, str]]]:
    """The log's metadata records: run information, metrics and verdict."""
    samples, dt_s = traj.samples, traj.scenario.simulation.dt_s
    every = str(int(round((samples[1, COL_T] - samples[0, COL_T]) / dt_s))
                ) if len(samples) > 1 else "1"
    return [
        ("dpctl", {
            "format_version": str(LOG_FORMAT_VERSION),
            "dpctl_version": __version__,
            "scenario": traj.scenario.name,
            "log_every_steps": every,
            "dt_s": repr(dt_s),
        }),
        ("dpctl.metrics", {k: json.dumps(_clean(v)) for k, v in traj.metrics.items()}),
        ("dpctl.verdict", {
            "passed": json.dumps(verdict.passed),
            "failed": json.dumps(verdict.failed),
            "margin": json.dumps(_clean(verdict.margin)),
            "criteria": json.dumps(verdict.to_dict()["criteria"], default=_clean),
            "notes": json.dumps(verdict.notes),
        }),
    ]


def write_log(path: str | Path, traj: Trajectory, verdict: Verdict) -> Path:
    """Write `traj` and its verdict to an MCAP log.

    Parameters
    ----------
    path : str or Path
        The log file; written under a temporary name first and renamed when complete.
    traj : Trajectory
        ``dpctl.simulate(scenario)``.
    verdict : Verdict
        ``dpctl.evaluate(scenario, traj.metrics)``.

    Returns
    -------
    Path
        The log written.
    """
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        w = McapWriter(fh, profile=LOG_PROFILE, library=f"dpctl {__version__}")
        chan = {}
        for topic, (schema_name, factory) in DPCTL_TOPICS.items():
            sid = w.register_schema(schema_name, "jsonschema", json.dumps(factory()).encode())
            chan[topic] = w.register_channel(topic, "json", sid)

        # merge samples and events in time order so the file reads well front to back
        messages: list[tuple[int, int, bytes]] = []
        state = chan["/dpctl/state"]
        times = log_times_ns(traj.samples[:, COL_T])
        messages += [(t_ns, state, data)
                     for t_ns, data in zip(times, state_messages(traj.samples), strict=True)]
        for ev in traj.events:
            topic, msg = event_message(ev)
            messages.append((log_time_ns(msg["t"]), chan[topic], json.dumps(msg).encode()))
        messages.extend(foxglove_records(w, traj, verdict))
        messages.sort(key=lambda m: m[0])
        w.finish(messages, attachments=[
            ("scenario.yaml", "application/yaml", scenario_to_yaml(traj.scenario).encode()),
        ], metadata=_metadata(traj, verdict))
    return path
