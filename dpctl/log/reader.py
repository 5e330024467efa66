"""Read a dpctl MCAP log back: validate it end to end, decode it into arrays.

`read_log(path)` returns a `LogData` (samples as a numpy array, every mode switch and sgn flip,
the attached scenario, the metrics and verdict stored at run time) or raises `InputError` with a
one-line problem naming the file and what is wrong with it. Every way a file can be bad ends up
there: empty, not MCAP, truncated or unfinished, a CRC that does not match, a chunk that does not
decompress, a summary whose message counts disagree with the data, a valid MCAP that is not a
dpctl log, or a log written by a different log format version.

The whole file is read in one pass with CRC validation (chunk CRCs, the data section CRC) and the
summary section's CRC is checked too, so every byte of the file is covered by a check.

Why not the `mcap` library's reader: its `StreamReader(validate_crcs=True)` checks chunk and
data-section CRCs and record sizes, but not the summary CRC nor attachment CRCs, and it is
about 2x slower on a full-rate log (fig8 at 1 kHz, 44,147 messages: 1.95x this parser's time,
measured by `python benchmarks/bench_reader.py`, which holds the library-based reader with the
missing checks added). The time goes into building a record object per message and an
incremental CRC over every small read; this parser keeps one CRC per buffer and reads only the
fields it needs. The logs are written by dpctl's own writer (`dpctl.log.mcap_writer`); the tests
read them with the library too.
"""

from __future__ import annotations

import json
import math
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dpctl.errors import InputError, Problem

# FLIP_FIELDS, MODE_FIELDS: columns of `LogData.flips` and `.modes` (re-exported)
from dpctl.log.schemas import (
    DPCTL_TOPICS,
    FLIP_FIELDS,
    FLIP_WHICH,
    LOG_FORMAT_VERSION,
    MODE_FIELDS,
    REGION_NAMES,
    STATE_FIELDS,
)

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc


# the decoded log, a Trajectory read back from a file (re-exported)
from dpctl.log.data import LogData  # noqa: E402


def _bad(path: Path, message: str) -> InputError:
    return InputError([Problem.in_file(str(path), message)])


def _describe(exc: BaseException) -> str:
    """What an exception raised while parsing means for the user, in a few words."""
    name = type(exc).__name__
    module = type(exc).__module__ or ""
    if "zstd" in name.lower() or "zstandard" in module or "lz4" in module:
        return f"corrupted: a compressed chunk does not decompress ({exc})"
    if isinstance(exc, struct.error | IndexError):
        return "corrupted: a record is shorter than its length field says"
    if isinstance(exc, UnicodeDecodeError):
        return "corrupted: a record holds a string that is not UTF-8"
    if isinstance(exc, MemoryError):
        return "corrupted: a record claims an impossible length"
    return f"corrupted: unreadable MCAP record ({name}: {exc})"


class _CorruptError(Exception):
    """A structural problem found while parsing (its message is the user's)."""


@dataclass
class _Rec:
    """The fields of one MCAP record this reader uses."""

    id: int = 0
    schema_id: int = 0
    name: str = ""
    encoding: str = ""
    topic: str = ""
    message_encoding: str = ""
    data: bytes = b""


@dataclass
class _Msg:
    channel_id: int
    log_time: int
    data: bytes


@dataclass
class _Stats:
    message_count: int
    attachment_count: int
    channel_message_counts: dict[int, int]


@dataclass
class _Footer:
    summary_start: int
    summary_crc: int


@dataclass
class _Raw:
    header: _Rec | None = None
    footer: _Footer | None = None
    statistics: _Stats | None = None
    schemas: dict[int, _Rec] = field(default_factory=dict)
    channels: dict[int, _Rec] = field(default_factory=dict)
    messages: dict[int, list[_Msg]] = field(default_factory=dict)  # dpctl topics only
    counts: dict[int, int] = field(default_factory=dict)  # messages per channel, all topics
    keep: set[int] = field(default_factory=set)
    attachments: list[_Rec] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    data_end: bool = False


class _Cursor:
    """Bounds-checked little-endian reads over one record body."""

    __slots__ = ("buf", "pos", "end")

    def __init__(self, buf: memoryview, pos: int = 0, end: int | None = None):
        self.buf, self.pos = buf, pos
        self.end = len(buf) if end is None else end

    def take(self, n: int) -> memoryview:
        if n < 0 or self.pos + n > self.end:
            raise _CorruptError("corrupted: a field runs past the end of its record")
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return int.from_bytes(self.take(2), "little")

    def u32(self) -> int:
        return int.from_bytes(self.take(4), "little")

    def u64(self) -> int:
        return int.from_bytes(self.take(8), "little")

    def text(self) -> str:
        return str(self.take(self.u32()), "utf-8")

    def strmap(self) -> dict[str, str]:
        n = self.u32()
        end = self.pos + n
        out = {}
        while self.pos < end:
            k = self.text()
            out[k] = self.text()
        if self.pos != end:
            raise _CorruptError("corrupted: a key-value map overruns its length")
        return out


def _schema(c: _Cursor) -> _Rec:
    sid, name, enc = c.u16(), c.text(), c.text()
    return _Rec(id=sid, name=name, encoding=enc, data=bytes(c.take(c.u32())))


def _channel(c: _Cursor) -> _Rec:
    cid, sid, topic, enc = c.u16(), c.u16(), c.text(), c.text()
    c.strmap()
    return _Rec(id=cid, schema_id=sid, topic=topic, message_encoding=enc)


def _decompress(compression: str, payload: memoryview, size: int) -> bytes:
    if compression == "":
        return bytes(payload)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(payload, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(payload)
    raise _CorruptError(f"cannot read: unsupported chunk compression '{compression}'")


def _records(raw: _Raw, buf: memoryview, pos: int, end: int, in_chunk: bool,
             in_summary: bool) -> None:
    """Parse schema, channel and message records of buf[pos:end] into raw."""
    msgs = raw.messages
    counts = raw.counts
    keep = raw.keep
    while pos < end:
        if pos + 9 > end:
            raise _CorruptError("corrupted: a record header runs past the end of its chunk")
        op = buf[pos]
        length = int.from_bytes(buf[pos + 1:pos + 9], "little")
        body = pos + 9
        nxt = body + length
        if nxt > end:
            raise _CorruptError("corrupted: a record runs past the end of its chunk" if in_chunk
                           else "truncated or corrupted: a record runs past the end of the file")
        if op == 0x05:  # Message
            if length < 22:
                raise _CorruptError("corrupted: a message record is too short")
            cid = int.from_bytes(buf[body:body + 2], "little")
            if not in_summary:
                counts[cid] = counts.get(cid, 0) + 1
                if cid in keep:
                    msgs.setdefault(cid, []).append(_Msg(
                        cid, int.from_bytes(buf[body + 6:body + 14], "little"),
                        bytes(buf[body + 22:nxt])))
        elif op == 0x03:
            rec = _schema(_Cursor(buf, body, nxt))
            raw.schemas.setdefault(rec.id, rec)
        elif op == 0x04:
            rec = _channel(_Cursor(buf, body, nxt))
            if rec.schema_id and rec.schema_id not in raw.schemas:
                raise _CorruptError(f"corrupted: channel {rec.topic} refers to a missing schema")
            raw.channels.setdefault(rec.id, rec)
            if rec.topic.startswith("/dpctl/"):
                keep.add(rec.id)
        pos = nxt


def _scan(path: Path, data: bytes) -> _Raw:
    """Parse the whole file, checking chunk, attachment, data section and summary CRCs."""
    raw = _Raw()
    buf = memoryview(data)
    end = len(data) - len(MAGIC)
    pos = len(MAGIC)
    in_summary = False
    try:
        while raw.footer is None:
            if pos + 9 > end:
                raise _CorruptError("truncated or unfinished: no footer record (the writer did not "
                               "finish the file)")
            op = data[pos]
            length = int.from_bytes(buf[pos + 1:pos + 9], "little")
            body, nxt = pos + 9, pos + 9 + length
            if nxt > end:
                raise _CorruptError("truncated or corrupted: a record runs past the end of the "
                                    "file")
            c = _Cursor(buf, body, nxt)
            if op in (0x03, 0x04, 0x05):
                _records(raw, buf, pos, nxt, False, in_summary)
            elif op == 0x06:  # Chunk
                c.u64(), c.u64()
                size, crc = c.u64(), c.u32()
                compression = c.text()
                payload = c.take(c.u64())
                if size > 64 * len(data) + 2**20:
                    raise _CorruptError("corrupted: a chunk claims an impossible size")
                inner = _decompress(compression, payload, size)
                if len(inner) != size:
                    raise _CorruptError("corrupted: a chunk decompresses to the wrong size")
                if crc and zlib.crc32(inner) != crc:
                    raise _CorruptError("corrupted: CRC mismatch in a chunk")
                _records(raw, memoryview(inner), 0, len(inner), True, in_summary)
            elif op == 0x01:  # Header
                raw.header = _Rec(name=c.text(), encoding=c.text())
            elif op == 0x09:  # Attachment
                c.u64(), c.u64()
                name, _ = c.text(), c.text()
                blob = bytes(c.take(c.u64()))
                crc = c.u32()
                if crc and zlib.crc32(buf[body:nxt - 4]) != crc:
                    raise _CorruptError(f"corrupted: CRC mismatch in the {name} attachment")
                raw.attachments.append(_Rec(name=name, data=blob))
            elif op == 0x0C:  # Metadata
                name = c.text()
                raw.metadata[name] = c.strmap()
            elif op == 0x0F:  # DataEnd
                crc = c.u32()
                if crc and zlib.crc32(buf[:pos]) != crc:
                    raise _CorruptError("corrupted: the data section CRC does not match (bytes of "
                                   "the header, the scenario attachment or the stored metrics "
                                   "changed)")
                raw.data_end = True
                in_summary = True
            elif op == 0x0B:  # Statistics
                n_msgs = c.u64()
                c.u16(), c.u32()
                n_att = c.u32()
                c.u32(), c.u32(), c.u64(), c.u64()
                n_bytes = c.u32()
                stop = c.pos + n_bytes
                counts = {}
                while c.pos < stop:
                    cid = c.u16()
                    counts[cid] = c.u64()
                raw.statistics = _Stats(n_msgs, n_att, counts)
            elif op == 0x02:  # Footer
                start, _, crc = c.u64(), c.u64(), c.u32()
                if nxt != end:
                    raise _CorruptError("corrupted: bytes after the footer record")
                raw.footer = _Footer(start, crc)
            pos = nxt
    except _CorruptError as exc:
        raise _bad(path, str(exc)) from None
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # decompressors and struct raise many types; all mean "damaged"
        raise _bad(path, _describe(exc)) from None
    if not raw.data_end:
        raise _bad(path, "corrupted: no data-end record before the footer")
    _check_summary_crc(path, data, raw.footer)
    return raw


def _check_summary_crc(path: Path, data: bytes, footer: _Footer) -> None:
    if footer.summary_start == 0 or footer.summary_crc == 0:
        return
    end = len(data) - len(MAGIC) - 4  # the CRC covers the summary up to the footer's crc field
    if not 0 < footer.summary_start <= end:
        raise _bad(path, "corrupted: the footer points outside the file")
    if zlib.crc32(data[footer.summary_start:end]) != footer.summary_crc:
        raise _bad(path, "corrupted: CRC mismatch in the summary section")


def _check_counts(path: Path, raw: _Raw) -> None:
    """The summary's statistics must agree with the messages actually found."""
    st = raw.statistics
    if st is None:
        return
    found = raw.counts
    total = sum(found.values())
    if st.message_count != total:
        raise _bad(path, f"corrupted: the summary counts {st.message_count} messages but the file "
                         f"holds {total}")
    for cid, n in st.channel_message_counts.items():
        if found.get(cid, 0) != n:
            topic = raw.channels[cid].topic if cid in raw.channels else f"channel {cid}"
            raise _bad(path, f"corrupted: the summary counts {n} messages on {topic} but the "
                             f"file holds {found.get(cid, 0)}")
    extra = set(found) - set(st.channel_message_counts)
    if extra:
        topics = ", ".join(sorted(raw.channels[c].topic if c in raw.channels else str(c)
                                  for c in extra))
        raise _bad(path, f"corrupted: messages on {topics} are missing from the summary")
    if len(raw.attachments) != st.attachment_count:
        raise _bad(path, f"corrupted: the summary counts {st.attachment_count} attachments but "
                         f"the file holds {len(raw.attachments)}")


def _decode_json(path: Path, topic: str, msgs: list[Any]) -> list[dict[str, Any]]:
    try:  # one parse for all messages is several times faster than one per message
        out = json.loads(b"[" + b",".join(m.data for m in msgs) + b"]")
        if all(isinstance(d, dict) for d in out) and len(out) == len(msgs):
            return out
    except (ValueError, UnicodeDecodeError):
        pass
    out = []
    for m in msgs:  # find the bad one
        try:
            d = json.loads(m.data)
        except (ValueError, UnicodeDecodeError):
            raise _bad(path, f"corrupted: a {topic} message at t = {m.log_time / 1e9:.6g} s is "
                             "not valid JSON") from None
        if not isinstance(d, dict):
            raise _bad(path, f"corrupted: a {topic} message at t = {m.log_time / 1e9:.6g} s is "
                             "not a JSON object")
        out.append(d)
    return out


def _rows(path: Path, topic: str, dicts: list[dict[str, Any]], fields: tuple[str, ...],
          convert: dict[str, Any] | None = None) -> np.ndarray:
    out = None
    if not convert:  # all-numeric rows: one conversion for the whole table
        import operator

        get = operator.itemgetter(*fields)
        try:
            out = np.array([get(d) for d in dicts], dtype=float).reshape(len(dicts), len(fields))
        except (KeyError, TypeError, ValueError):
            out = None
        if out is not None and np.isnan(out).any():  # null (None) cells: the slow path says so
            out = None
    if out is None:
        out = _rows_one_by_one(path, topic, dicts, fields, convert or {})
    if len(out):
        out = out[np.argsort(out[:, 0], kind="stable")]
    return out


def _rows_one_by_one(path: Path, topic: str, dicts: list[dict[str, Any]],
                     fields: tuple[str, ...], convert: dict[str, Any]) -> np.ndarray:
    out = np.zeros((len(dicts), len(fields)))
    for i, d in enumerate(dicts):
        try:
            out[i] = [convert[f](d[f]) if f in convert else _float(d[f]) for f in fields]
        except (KeyError, TypeError, ValueError) as exc:
            raise _bad(path, f"corrupted: a {topic} message lacks a valid field ({exc})") from None
    return out


def _float(v: Any) -> float:
    """A logged number; null (what the writer stores for NaN/inf of a non-finite run) is NaN."""
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise TypeError(f"{type(v).__name__} where a number belongs")
    return float(v)


def _json_field(path: Path, record: str, key: str, value: str) -> Any:
    try:
        return json.loads(value)
    except ValueError:
        raise _bad(path, f"corrupted: metadata {record}.{key} is not valid JSON") from None


def read_log(path: str | Path) -> LogData:
    """Open, validate and decode a dpctl log. Raises InputError (one problem) if it is bad."""
    from dpctl.log.checks import check_log_file
    from dpctl.scenario.loader import scenario_from_text

    path = Path(path)
    check_log_file(path)  # a regular file of a sane size: never blocks, never reads unbounded
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise _bad(path, f"cannot read: {exc.strerror}") from None
    if not data:
        raise _bad(path, "empty file (0 bytes): not an MCAP log")
    if not data.startswith(MAGIC):
        if MAGIC.startswith(data):
            raise _bad(path, f"truncated: only {len(data)} bytes, not even the MCAP magic")
        raise _bad(path, "not an MCAP file (it does not start with the MCAP magic bytes)")
    if len(data) < 2 * len(MAGIC) + _FOOTER_LEN or not data.endswith(MAGIC):
        raise _bad(path, f"truncated or unfinished: {len(data)} bytes without the closing MCAP "
                         "magic (cut short, or the writer did not finish)")
    raw = _scan(path, data)
    _check_counts(path, raw)

    by_topic = {ch.topic: cid for cid, ch in raw.channels.items()}
    topics = {ch.topic: raw.counts.get(cid, 0) for cid, ch in raw.channels.items()}
    schemas = {ch.topic: raw.schemas[ch.schema_id].name if ch.schema_id in raw.schemas else ""
               for ch in raw.channels.values()}
    meta = raw.metadata.get("dpctl")
    if "/dpctl/state" not in by_topic or meta is None:
        listed = ", ".join(sorted(topics)) or "none"
        raise _bad(path, f"an MCAP file, but not a dpctl log (no /dpctl/state topic or dpctl "
                         f"metadata; topics: {listed})")

    # version first: a newer layout should say so rather than fail on a field
    ver_text = meta.get("format_version", "")
    try:
        ver = int(ver_text)
    except ValueError:
        raise _bad(path, f"corrupted: log format version '{ver_text}' is not a number") from None
    writer = meta.get("dpctl_version", "unknown")
    if ver > LOG_FORMAT_VERSION:
        raise _bad(path, f"written by dpctl {writer} in log format {ver}; this dpctl reads log "
                         f"format {LOG_FORMAT_VERSION}: upgrade dpctl to read it")
    if ver != LOG_FORMAT_VERSION:
        raise _bad(path, f"written by dpctl {writer} in log format {ver}; this dpctl reads only "
                         f"log format {LOG_FORMAT_VERSION}: rerun the scenario to get a new log")
    for topic, (schema_name, factory) in DPCTL_TOPICS.items():
        if topic not in by_topic:
            continue
        ch = raw.channels[by_topic[topic]]
        sch = raw.schemas.get(ch.schema_id)
        if sch is None or sch.name != schema_name or ch.message_encoding != "json":
            got = "none" if sch is None else f"'{sch.name}'"
            raise _bad(path, f"{topic} uses schema {got} (encoding {ch.message_encoding}); this "
                             f"dpctl expects '{schema_name}' in JSON")
        try:
            props = json.loads(sch.data).get("properties", {})
        except (ValueError, UnicodeDecodeError, AttributeError):
            raise _bad(path, f"corrupted: the embedded schema of {topic} is not JSON") from None
        want = factory()["properties"]
        if set(props) != set(want):
            diff = sorted(set(props) ^ set(want))
            raise _bad(path, f"{topic} was written with a different message schema (fields "
                             f"{', '.join(diff)} differ) under log format {ver}: rerun the "
                             "scenario with this dpctl to get a log it can read")

    def msgs(topic: str) -> list[Any]:
        return raw.messages.get(by_topic[topic], []) if topic in by_topic else []

    states = _decode_json(path, "/dpctl/state", msgs("/dpctl/state"))
    if not states:
        raise _bad(path, "a dpctl log without any /dpctl/state sample")
    samples = _rows(path, "/dpctl/state", states, STATE_FIELDS)
    region = {n: float(i) for i, n in enumerate(REGION_NAMES)}
    modes = _rows(path, "/dpctl/mode", _decode_json(path, "/dpctl/mode", msgs("/dpctl/mode")),
                  MODE_FIELDS, {"region": lambda v: region[v], "located": lambda v: float(v)})
    which = {name: float(kind) for kind, name in FLIP_WHICH.items()}
    flips = _rows(path, "/dpctl/flip", _decode_json(path, "/dpctl/flip", msgs("/dpctl/flip")),
                  FLIP_FIELDS, {"which": lambda v: which[v], "located": lambda v: float(v)})
    for m in msgs("/dpctl/state")[:1] + msgs("/dpctl/state")[-1:]:
        t = json.loads(m.data)["t"]
        if m.log_time != int(round(t * 1e9)):
            raise _bad(path, f"corrupted: /dpctl/state log time {m.log_time} ns does not match its "
                             f"t = {t!r} s")

    att = [a for a in raw.attachments if a.name == "scenario.yaml"]
    if not att:
        raise _bad(path, "a dpctl log without its scenario.yaml attachment")
    try:
        text = att[0].data.decode("utf-8")
    except UnicodeDecodeError:
        raise _bad(path, "corrupted: the scenario.yaml attachment is not UTF-8") from None
    scenario = scenario_from_text(text, f"{path}#scenario.yaml")

    mrec = raw.metadata.get("dpctl.metrics", {})
    stored_metrics = {k: _json_field(path, "dpctl.metrics", k, v) for k, v in mrec.items()}
    vrec = raw.metadata.get("dpctl.verdict", {})
    stored_verdict = {k: _json_field(path, "dpctl.verdict", k, v) for k, v in vrec.items()}
    if not stored_metrics or "passed" not in stored_verdict:
        raise _bad(path, "a dpctl log without its stored metrics or verdict")
    crit = stored_verdict.get("criteria", [])
    for c in crit if isinstance(crit, list) else []:  # dpctl.log.checks judges the shapes
        for k in ("value", "limit"):
            if isinstance(c, dict) and isinstance(c.get(k), float) and not math.isfinite(c[k]):
                c[k] = None
    header = raw.header
    return LogData(
        path=path, scenario=scenario, scenario_text=text, samples=samples, modes=modes,
        flips=flips, info=dict(meta), stored_metrics=stored_metrics,
        stored_verdict=stored_verdict, topics=topics, schemas=schemas,
        profile=header.name if header else "", library=header.encoding if header else "",
    )


__all__ = ["FLIP_FIELDS", "MODE_FIELDS", "LogData", "read_log"]
