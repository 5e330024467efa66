"""Helpers of the hostile-input tests: a short base scenario, the CLI run in a subprocess with
a timeout, and an MCAP rewriter that edits a log's content and recomputes every CRC."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
CORPUS = Path(__file__).resolve().parent

#: fig4, 2 s: a full run and log in well under a second
BASE: dict[str, Any] = {
    "name": "base",
    "description": "fig4, short",
    "current": {"speed_mps": 0.1, "direction_deg": -30},
    "controller": {"knows_current": True, "r0_m": 0.15},
    "initial": {"x": -1.0, "y": -0.5, "psi_deg": 0},
    "simulation": {"duration_s": 2, "dt_s": 0.001, "log_rate_hz": 100},
    "criteria": {"min_dwell_s": 0.0},
}


def scenario(**changes: Any) -> dict[str, Any]:
    """BASE with dotted-path changes, e.g. scenario(**{"simulation.dt_s": 0.01})."""
    d = copy.deepcopy(BASE)
    for path, value in changes.items():
        set_path(d, path, value)
    return d


def set_path(d: dict[str, Any], path: str, value: Any) -> None:
    *parents, last = path.split(".")
    for p in parents:
        d = d.setdefault(p, {})
    d[last] = value


def write_yaml(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


@dataclass
class Result:
    code: int
    out: str
    err: str
    seconds: float


def dpctl(*args: str, cwd: Path, timeout: float = 60, stdin: Any = None,
          preexec: Callable[[], None] | None = None) -> Result:
    """`dpctl ARGS` as a real process (the console entry point), killed after `timeout`."""
    import time

    env = {k: v for k, v in os.environ.items() if not k.startswith("GITHUB_")}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-c", "from dpctl.console import entry; entry()", *args], cwd=cwd,
        env=env, capture_output=True, text=True, timeout=timeout, stdin=stdin,
        preexec_fn=preexec)
    return Result(proc.returncode, proc.stdout, proc.stderr, time.monotonic() - t0)


# -- MCAP logs with edited content and valid CRCs ----------------------------------------------

Message = dict[str, Any]  # topic, log_time, data (bytes)


def read_records(path: Path) -> dict[str, Any]:
    """Every record of an MCAP file that a rewrite needs, in order."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
        schemas = {s.id: (s.name, s.encoding, s.data) for s in summary.schemas.values()}
        channels = {c.id: (c.topic, c.message_encoding, c.schema_id)
                    for c in summary.channels.values()}
        messages = [{"topic": ch.topic, "channel": ch.id, "log_time": m.log_time,
                     "data": m.data} for _, ch, m in reader.iter_messages(log_time_order=False)]
        attachments = [{"name": a.name, "media_type": a.media_type, "data": a.data}
                       for a in reader.iter_attachments()]
        metadata = [{"name": m.name, "metadata": dict(m.metadata)}
                    for m in reader.iter_metadata()]
    return {"profile": header.profile, "library": header.library, "schemas": schemas,
            "channels": channels, "messages": messages, "attachments": attachments,
            "metadata": metadata}


def write_records(path: Path, rec: dict[str, Any]) -> Path:
    """An MCAP file of these records, with every CRC computed by the writer."""
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh, enable_data_crcs=True)
        w.start(profile=rec["profile"], library=rec["library"])
        sid = {k: w.register_schema(n, e, d) for k, (n, e, d) in rec["schemas"].items()}
        cid = {k: w.register_channel(t, e, sid[s]) for k, (t, e, s) in
               rec["channels"].items()}
        for seq, m in enumerate(rec["messages"]):
            w.add_message(cid[m["channel"]], log_time=m["log_time"], data=m["data"],
                          publish_time=m["log_time"], sequence=seq)
        for a in rec["attachments"]:
            w.add_attachment(0, 0, a["name"], a["media_type"], a["data"])
        for m in rec["metadata"]:
            w.add_metadata(m["name"], m["metadata"])
        w.finish()
    return path


def edit_log(src: Path, dst: Path, edit: Callable[[dict[str, Any]], None]) -> Path:
    """Copy a log with `edit(records)` applied; the result has valid CRCs throughout."""
    rec = read_records(src)
    edit(rec)
    return write_records(dst, rec)


def meta(rec: dict[str, Any], name: str) -> dict[str, str]:
    return next(m["metadata"] for m in rec["metadata"] if m["name"] == name)


def edit_messages(rec: dict[str, Any], topic: str, fn: Callable[[dict[str, Any]], None],
                  which: slice = slice(None)) -> None:
    """Apply fn to the decoded JSON of the messages of a topic (a slice of them)."""
    idx = [i for i, m in enumerate(rec["messages"]) if m["topic"] == topic][which]
    for i in idx:
        d = json.loads(rec["messages"][i]["data"])
        fn(d)
        rec["messages"][i]["data"] = json.dumps(d).encode()


def edit_scenario(rec: dict[str, Any], fn: Callable[[str], str]) -> None:
    att = next(a for a in rec["attachments"] if a["name"] == "scenario.yaml")
    att["data"] = fn(att["data"].decode()).encode()


def files_under(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under root with its size and mtime (to see what a command wrote)."""
    out = {}
    for p in root.rglob("*"):
        try:
            st = p.lstat()
        except OSError:
            continue
        out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out
