"""Write a run to an MCAP log: JSON messages with embedded JSON Schemas, atomically.

The file is written by the `mcap` library's `Writer` (zstd chunks of about 1 MiB, chunk,
attachment and metadata indexes, statistics, CRCs of the chunks, the data section and the
summary). The messages are streamed: the samples and the events are merged by time through
indices, each slice of JSON is rendered just before it is added, and the writer compresses and
writes a chunk as soon as it is full, so memory stays bounded by a chunk and a block of rows,
whatever the length of the run.
"""

from __future__ import annotations

import heapq
import json
import math
from collections.abc import Iterator
from itertools import repeat
from operator import itemgetter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from mcap.writer import CompressionType, Writer

from dpctl import __version__
from dpctl.atomic import atomic_path
from dpctl.log.foxglove import (
    FOXGLOVE_TOPICS,
    event_order,
    foxglove_streams,
    log_time_ns,
    log_times_ns,
)
from dpctl.log.schemas import (
    DPCTL_TOPICS,
    LOG_FORMAT_VERSION,
    LOG_PROFILE,
    METRICS_VERSION,
    STATE_COLUMN,
    STATE_FIELDS,
    event_message,
)
from dpctl.scenario.loader import scenario_to_yaml

#: the time column of a state row
COL_T = STATE_COLUMN["t"]
#: sample rows rendered to JSON at a time
ROW_BLOCK = 4096
#: uncompressed bytes of messages per chunk (the `mcap` library's default)
CHUNK_SIZE = 1024 * 1024


if TYPE_CHECKING:
    from dpctl.simulate import Trajectory
    from dpctl.verdict import Verdict

_STATE_JSON = "{" + ", ".join(f'"{f}": %s' for f in STATE_FIELDS) + "}"


def state_messages(samples: Any) -> list[bytes]:
    """The /dpctl/state JSON of every sample row (a block of rows at a time, by the writer).

    Finite rows are rendered at once: one `%` over a template repeated per row (str of a
    finite float is its repr: valid JSON that round-trips exactly), split into messages; a
    non-finite value becomes null, through json.dumps, row by row.
    """
    if len(samples) == 0:
        return []
    if np.isfinite(samples).all():
        text = ((_STATE_JSON + "\n") * len(samples)) % tuple(samples.ravel().tolist())
        return text.encode().split(b"\n")[:-1]
    return [json.dumps({f: _clean(float(v)) for f, v in zip(STATE_FIELDS, row, strict=True)}
                       ).encode() for row in samples]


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
            "metrics_version": str(METRICS_VERSION),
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


def _state_stream(samples: Any, cid: int) -> Iterator[tuple[int, int, bytes]]:
    """/dpctl/state of every sample row, rendered ROW_BLOCK rows at a time (views, no copy)."""
    for b in range(0, len(samples), ROW_BLOCK):
        block = samples[b:b + ROW_BLOCK]
        times = log_times_ns(block[:, COL_T])
        yield from zip(times, repeat(cid, len(times)), state_messages(block), strict=True)


def _event_stream(events: Any, chan: dict[str, int]) -> Iterator[tuple[int, int, bytes]]:
    """/dpctl/mode and /dpctl/flip of every event row, in time order."""
    for i in event_order(events):
        topic, msg = event_message(events[i])
        yield log_time_ns(msg["t"]), chan[topic], json.dumps(msg).encode()


def _messages(traj: Trajectory, verdict: Verdict, chan: dict[str, int]
              ) -> Iterator[tuple[int, int, bytes]]:
    """Every message of the log, (log time ns, channel id, data), in time order; equal times
    keep the order samples, events, Foxglove topics (as a stable sort of all of them would)."""
    foxglove = [((t_ns, chan[topic], data) for t_ns, topic, data in stream)
                for stream in foxglove_streams(traj, verdict)]
    return heapq.merge(_state_stream(traj.samples, chan["/dpctl/state"]),
                       _event_stream(traj.events, chan), *foxglove, key=itemgetter(0))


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
        w = Writer(fh, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD,
                   enable_data_crcs=True)
        w.start(profile=LOG_PROFILE, library=f"dpctl {__version__}")
        chan = {}
        for topic, (schema_name, factory) in {**DPCTL_TOPICS, **FOXGLOVE_TOPICS}.items():
            sid = w.register_schema(schema_name, "jsonschema", json.dumps(factory()).encode())
            chan[topic] = w.register_channel(topic, "json", sid)
        for seq, (t_ns, cid, data) in enumerate(_messages(traj, verdict, chan)):
            w.add_message(cid, log_time=t_ns, data=data, publish_time=t_ns, sequence=seq)
        w.add_attachment(0, 0, "scenario.yaml", "application/yaml",
                         scenario_to_yaml(traj.scenario).encode())
        for name, values in _metadata(traj, verdict):
            w.add_metadata(name, values)
        w.finish()
    return path
