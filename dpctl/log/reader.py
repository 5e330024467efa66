"""Read a dpctl MCAP log back: validate it end to end, decode it into arrays, a chunk at a time.

`read_log(path)` returns a `LogData` (samples as a numpy array, every mode switch and sgn flip,
the attached scenario, the metrics and verdict stored at run time) or raises `InputError` with a
one-line problem naming the file and what is wrong with it. Every way a file can be bad ends up
there: empty, not MCAP, truncated or unfinished, a CRC that does not match, a chunk that does not
decompress, a summary whose message counts disagree with the data, a valid MCAP that is not a
dpctl log, or a log written by a different log format or metrics version.

The file is read once, front to back, by the `mcap` library's `StreamReader` with
`validate_crcs=True` (it checks the CRC of every chunk and of the data section). Each chunk's
JSON messages are decoded into rows as soon as the chunk is read, into a sample array allocated
from the summary's message counts (checked against what is found), so memory is the arrays plus
a chunk, not the file. This module adds only what the library does not check: the summary
section's CRC, attachment CRCs, a chunk's claimed size before it is decompressed, the message
and attachment counts against the summary's statistics, and dpctl's own format, metrics
version and schemas.
"""

from __future__ import annotations

import json
import math
import operator
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, BinaryIO, cast

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.exceptions import EndOfFile, InvalidMagic, RecordLengthLimitExceeded
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
    Statistics,
)

# breakup_chunk: a public function of mcap.stream_reader that its __all__ leaves out (mcap.reader
# uses it for the same job): one chunk decompressed and CRC-checked, called after dpctl has
# checked the chunk's claimed sizes (zstd would allocate whatever a frame header claims); every
# log read in the tests goes through it, so a release without it fails them at import
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

from dpctl.errors import InputError, Problem

# FLIP_FIELDS, MODE_FIELDS: columns of `LogData.flips` and `.modes` (re-exported)
from dpctl.log.schemas import (
    DPCTL_TOPICS,
    FLIP_FIELDS,
    FLIP_WHICH,
    LOG_FORMAT_VERSION,
    METRICS_VERSION,
    MODE_FIELDS,
    REGION_NAMES,
    STATE_FIELDS,
)

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc
#: a chunk may hold at most this many bytes uncompressed (dpctl writes chunks of 1 MiB)
MAX_CHUNK_BYTES = 64 * 2**20
#: messages decoded at a time outside chunks
ROW_BLOCK = 4096
#: an array allocated from the summary's counts may be at most this many times the file
_PREALLOC_RATIO = 64
_REGION = {n: float(i) for i, n in enumerate(REGION_NAMES)}
_WHICH = {name: float(kind) for kind, name in FLIP_WHICH.items()}
#: each dpctl topic's row columns, and the converters of its fields that are not numbers
TABLES: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "/dpctl/state": (STATE_FIELDS, {}),
    "/dpctl/mode": (MODE_FIELDS, {"region": _REGION.__getitem__, "located": float}),
    "/dpctl/flip": (FLIP_FIELDS, {"which": _WHICH.__getitem__, "located": float}),
}


# the decoded log, a Trajectory read back from a file (re-exported)
from dpctl.log.data import LogData  # noqa: E402


def _bad(path: Path, message: str) -> InputError:
    return InputError([Problem.in_file(str(path), message)])


def listing(names: Any, limit: int = 10) -> str:
    """Sorted names, comma-separated, at most `limit` of them and a count of the rest."""
    names = sorted(names)
    more = f", ... {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(names[:limit]) + more


class _CorruptError(Exception):
    """A structural problem found while reading (its message is the user's)."""


def _describe(exc: BaseException) -> str:
    """What an exception raised while reading means for the user, in a few words."""
    name, module = type(exc).__name__, type(exc).__module__ or ""
    if isinstance(exc, CRCValidationError):
        if isinstance(exc.record, DataEnd):
            return ("corrupted: the data section CRC does not match (bytes of the header, the "
                    "scenario attachment or the stored metrics changed)")
        return "corrupted: CRC mismatch in a chunk"
    if isinstance(exc, EndOfFile | RecordLengthLimitExceeded):
        return "truncated or corrupted: a record runs past the end of the file"
    if isinstance(exc, InvalidMagic):
        return "corrupted: bytes after the footer record"
    if "zstd" in name.lower() or "zstandard" in module or "lz4" in module:
        return f"corrupted: a compressed chunk does not decompress ({str(exc)[:80]})"
    if isinstance(exc, struct.error | IndexError):
        return "corrupted: a record is shorter than its length field says"
    if isinstance(exc, UnicodeDecodeError):
        return "corrupted: a record holds a string that is not UTF-8"
    if isinstance(exc, MemoryError | OverflowError):
        return "corrupted: a record claims an impossible length"
    return f"corrupted: unreadable MCAP record ({name}: {str(exc)[:80]})"


class _Bounded:
    """A file whose reads are capped at what is left of it: a length field claiming gigabytes
    makes `read` return the rest of the file, never allocate what the field says."""

    def __init__(self, fh: BinaryIO, size: int) -> None:
        self.fh, self.size, self.left = fh, size, size

    def read(self, n: int) -> bytes:
        data = self.fh.read(max(0, min(n, self.left)))
        self.left -= len(data)
        return data

    def seek(self, offset: int, whence: int = 0) -> int:
        pos = self.fh.seek(offset, whence)
        self.left = self.size - pos
        return pos

    def seekable(self) -> bool:
        return True


class _Table:
    """One dpctl topic's rows, decoded a chunk at a time into an array allocated from the
    summary's count (if plausible for the file's size), and into blocks past that count."""

    def __init__(self, topic: str, n: int, size: int) -> None:
        self.topic = topic
        self.fields, self.convert = TABLES[topic]
        width = len(self.fields)
        n = n if 0 <= n * 8 * width <= _PREALLOC_RATIO * size else 0
        try:
            self.rows = np.empty((n, width))
        except MemoryError:
            self.rows = np.empty((0, width))
        self.n = 0
        self.blocks: list[np.ndarray] = []
        self.pending: list[Message] = []
        self.ends: list[tuple[int, float]] = []  # (log time, t) of the first and last message

    def flush(self, path: Path) -> None:
        if not self.pending:
            return
        out = _rows(path, self.topic, self.pending, self.fields, self.convert)
        self.ends = [*self.ends[:1], (self.pending[-1].log_time, float(out[-1, 0]))]
        if len(self.ends) == 1:
            self.ends.insert(0, (self.pending[0].log_time, float(out[0, 0])))
        self.pending.clear()
        fit = max(0, min(len(out), len(self.rows) - self.n))
        self.rows[self.n:self.n + fit] = out[:fit]
        self.n += fit
        if fit < len(out):
            self.blocks.append(out[fit:])

    def array(self) -> np.ndarray:
        """Every row, in time order (sorted only if the file was not)."""
        out = self.rows[:self.n]
        if self.blocks:
            out = np.concatenate([out, *self.blocks])
        if len(out) > 1 and not np.all(out[1:, 0] >= out[:-1, 0]):
            out = out[np.argsort(out[:, 0], kind="stable")]
        return out


def _summary_counts(fh: IO[bytes]) -> dict[int, int]:
    """Messages per channel id by the summary's statistics, read by the library (only to size
    the arrays: the stream pass checks every count)."""
    try:
        summary = make_reader(fh).get_summary()
        stats = summary.statistics if summary is not None else None
        return dict(stats.channel_message_counts) if stats is not None else {}
    except Exception:  # noqa: BLE001 - the stream pass reports what is wrong, in its words
        return {}
    finally:
        fh.seek(0)


@dataclass
class _Raw:
    counts_claimed: dict[int, int]
    size: int
    header: Header | None = None
    footer: Footer | None = None
    statistics: Statistics | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    tables: dict[int, _Table] = field(default_factory=dict)  # dpctl topics only
    counts: dict[int, int] = field(default_factory=dict)  # messages per channel, all topics
    attachments: list[Attachment] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    data_end: bool = False


def _check_chunk(chunk: Chunk) -> None:
    """What the library does not check before it decompresses a chunk: its claimed size, and
    that the compressed frame's own size agrees (the decompressor allocates that one)."""
    if chunk.compression not in ("", "zstd", "lz4"):
        raise _CorruptError(f"cannot read: unsupported chunk compression "
                            f"'{chunk.compression[:40]}'")
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise _CorruptError("corrupted: a chunk claims an impossible size")
    claimed = -1  # zstd: -1 when the frame does not store its size (then bounded by ours)
    if chunk.compression == "zstd":
        import zstandard

        claimed = zstandard.frame_content_size(chunk.data)
    elif chunk.compression == "lz4":
        import lz4.frame

        claimed = lz4.frame.get_frame_info(chunk.data)["content_size"]
    if claimed not in (-1, chunk.uncompressed_size):
        raise _CorruptError("corrupted: a chunk decompresses to the wrong size")


def _check_attachment(fh: BinaryIO, att: Attachment) -> None:
    """The library skips an attachment's CRC: the stored one (the record's last four bytes, just
    read) against the CRC of the fields read, as the library's writer computes it."""
    built = RecordBuilder()
    att.write(built)
    want = int.from_bytes(built.end()[-4:], "little")
    stored = int.from_bytes(os.pread(fh.fileno(), 4, fh.tell() - 4), "little")
    if stored and stored != want:
        raise _CorruptError(f"corrupted: CRC mismatch in the {att.name[:80]} attachment")


def _record(path: Path, raw: _Raw, rec: Any) -> None:
    """One schema, channel or message record (top level or inside a chunk) into raw."""
    if isinstance(rec, Message):
        if raw.data_end:  # the summary holds no messages; a stray one is not data
            return
        raw.counts[rec.channel_id] = raw.counts.get(rec.channel_id, 0) + 1
        table = raw.tables.get(rec.channel_id)
        if table is not None:
            table.pending.append(rec)
            if len(table.pending) >= ROW_BLOCK:
                table.flush(path)
    elif isinstance(rec, Schema):
        raw.schemas.setdefault(rec.id, rec)
    elif isinstance(rec, Channel):
        if rec.schema_id and rec.schema_id not in raw.schemas:
            raise _CorruptError(f"corrupted: channel {rec.topic[:80]} refers to a missing "
                                "schema")
        raw.channels.setdefault(rec.id, rec)
        if rec.topic in TABLES and rec.id not in raw.tables:
            raw.tables[rec.id] = _Table(rec.topic, raw.counts_claimed.get(rec.id, 0), raw.size)


def _scan(path: Path, fh: BinaryIO, size: int) -> _Raw:
    """Read the whole file with the library (chunk and data section CRCs), chunk by chunk."""
    bounded = cast(IO[bytes], _Bounded(fh, size))
    raw = _Raw(_summary_counts(bounded), size)
    kinds = {Header: "header", Footer: "footer", Statistics: "statistics"}
    try:
        for rec in StreamReader(bounded, emit_chunks=True, validate_crcs=True,
                                record_size_limit=size).records:
            if isinstance(rec, Chunk):
                _check_chunk(rec)
                for inner in breakup_chunk(rec, validate_crc=True):
                    _record(path, raw, inner)
                for table in raw.tables.values():
                    table.flush(path)
            elif type(rec) in kinds:
                setattr(raw, kinds[type(rec)], rec)
            elif isinstance(rec, Attachment):
                _check_attachment(fh, rec)
                raw.attachments.append(rec)
            elif isinstance(rec, Metadata):
                raw.metadata[rec.name] = rec.metadata
            elif isinstance(rec, DataEnd):
                raw.data_end = True
            else:
                _record(path, raw, rec)
        for table in raw.tables.values():
            table.flush(path)
    except _CorruptError as exc:
        raise _bad(path, str(exc)) from None
    except (InputError, KeyboardInterrupt):
        raise
    except Exception as exc:  # the library and the decompressors raise many types
        raise _bad(path, _describe(exc)) from None
    if raw.footer is None or fh.tell() != size:
        raise _bad(path, "corrupted: bytes after the footer record")
    if not raw.data_end:
        raise _bad(path, "corrupted: no data-end record before the footer")
    _check_summary_crc(path, fh, size, raw.footer)
    return raw


def _check_summary_crc(path: Path, fh: BinaryIO, size: int, footer: Footer) -> None:
    """The library does not check the footer's summary CRC: the summary section and the
    footer's fields up to the CRC, read a block at a time."""
    if footer.summary_start == 0 or footer.summary_crc == 0:
        return
    end = size - len(MAGIC) - 4
    if not 0 < footer.summary_start <= end:
        raise _bad(path, "corrupted: the footer points outside the file")
    fh.seek(footer.summary_start)
    crc, left = 0, end - footer.summary_start
    while left > 0:
        block = fh.read(min(left, 2**20))
        crc, left = zlib.crc32(block, crc), left - len(block)
    if crc != footer.summary_crc:
        raise _bad(path, "corrupted: CRC mismatch in the summary section")


def _check_counts(path: Path, raw: _Raw) -> None:
    """The summary's statistics must agree with the messages actually found."""
    st = raw.statistics
    if st is None:
        return
    found = raw.counts

    def topic(cid: int) -> str:
        return raw.channels[cid].topic[:80] if cid in raw.channels else f"channel {cid}"

    if st.message_count != sum(found.values()):
        raise _bad(path, f"corrupted: the summary counts {st.message_count} messages but the file "
                         f"holds {sum(found.values())}")
    for cid, n in st.channel_message_counts.items():
        if found.get(cid, 0) != n:
            raise _bad(path, f"corrupted: the summary counts {n} messages on {topic(cid)} but "
                             f"the file holds {found.get(cid, 0)}")
    if set(found) - set(st.channel_message_counts):
        topics = listing(topic(c) for c in set(found) - set(st.channel_message_counts))
        raise _bad(path, f"corrupted: messages on {topics} are missing from the summary")
    if len(raw.attachments) != st.attachment_count:
        raise _bad(path, f"corrupted: the summary counts {st.attachment_count} attachments but "
                         f"the file holds {len(raw.attachments)}")


def _rows(path: Path, topic: str, msgs: list[Message], fields: tuple[str, ...],
          convert: dict[str, Any]) -> np.ndarray:
    """The rows of a batch of messages: all-numeric ones in one JSON parse and one conversion;
    otherwise (or when a message or a cell is wrong) message by message, naming what is wrong."""
    if not convert:
        get = operator.itemgetter(*fields)
        try:
            dicts = json.loads(b"[" + b",".join(m.data for m in msgs) + b"]")
            out = np.array([get(d) for d in dicts], dtype=float)
            if out.shape == (len(msgs), len(fields)) and not np.isnan(out).any():
                return out  # a null cell (NaN): the slow path says what it is
        except (ValueError, UnicodeDecodeError, KeyError, TypeError, IndexError):
            pass
    out = np.zeros((len(msgs), len(fields)))
    conv = [convert.get(f, _float) for f in fields]
    for i, m in enumerate(msgs):
        try:
            d = json.loads(m.data)
        except (ValueError, UnicodeDecodeError):
            d = None
        if not isinstance(d, dict):
            raise _bad(path, f"corrupted: a {topic} message at t = {m.log_time / 1e9:.6g} s is "
                             f"{'not valid JSON' if d is None else 'not a JSON object'}")
        try:
            out[i] = [c(d[f]) for c, f in zip(conv, fields, strict=True)]
        except (KeyError, TypeError, ValueError) as exc:
            raise _bad(path, f"corrupted: a {topic} message lacks a valid field "
                             f"({str(exc)[:80]})") from None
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
        raise _bad(path, f"corrupted: metadata {record}.{key[:40]} is not valid JSON") from None


def _open(path: Path) -> tuple[BinaryIO, int]:
    """The file, open, and its size, after the checks of its two ends: empty, not MCAP, cut
    short or never finished."""
    try:
        fh = open(path, "rb")  # noqa: SIM115 - the caller closes it
        size = os.fstat(fh.fileno()).st_size
        head = fh.read(len(MAGIC))
        fh.seek(max(0, size - len(MAGIC)))
        tail = fh.read(len(MAGIC))
    except OSError as exc:
        raise _bad(path, f"cannot read: {exc.strerror}") from None
    problem = None
    if size == 0:
        problem = "empty file (0 bytes): not an MCAP log"
    elif head != MAGIC and MAGIC.startswith(head):
        problem = f"truncated: only {size} bytes, not even the MCAP magic"
    elif head != MAGIC:
        problem = "not an MCAP file (it does not start with the MCAP magic bytes)"
    elif size < 2 * len(MAGIC) + _FOOTER_LEN or tail != MAGIC:
        problem = (f"truncated or unfinished: {size} bytes without the closing MCAP magic (cut "
                   "short, or the writer did not finish)")
    if problem:
        fh.close()
        raise _bad(path, problem)
    fh.seek(0)
    return fh, size


def _check_versions(path: Path, meta: dict[str, str]) -> None:
    """The log format and metrics versions: a newer layout should say so rather than fail on a
    field, and stored metrics of other definitions are not compared with these."""
    writer = meta.get("dpctl_version", "unknown")[:40]
    for key, what, mine, default in (("format_version", "log format", LOG_FORMAT_VERSION, ""),
                                     ("metrics_version", "metrics version", METRICS_VERSION,
                                      "1")):
        text = meta.get(key, default)
        try:
            ver = int(text)
        except ValueError:
            raise _bad(path, f"corrupted: {what} '{text[:40]}' is not a number") from None
        if ver > mine:
            raise _bad(path, f"written by dpctl {writer} in {what} {ver}; this dpctl reads "
                             f"{what} {mine}: upgrade dpctl to read it")
        if ver != mine:
            raise _bad(path, f"written by dpctl {writer} in {what} {ver}; this dpctl reads only "
                             f"{what} {mine}: rerun the scenario to get a new log")


def _check_schemas(path: Path, raw: _Raw, by_topic: dict[str, int]) -> None:
    """The dpctl topics' schemas: the names and fields this dpctl writes, in JSON."""
    for topic, (schema_name, factory) in DPCTL_TOPICS.items():
        if topic not in by_topic:
            continue
        ch = raw.channels[by_topic[topic]]
        sch = raw.schemas.get(ch.schema_id)
        if sch is None or sch.name != schema_name or ch.message_encoding != "json":
            got = "none" if sch is None else f"'{sch.name[:40]}'"
            raise _bad(path, f"{topic} uses schema {got} (encoding {ch.message_encoding[:40]}); "
                             f"this dpctl expects '{schema_name}' in JSON")
        try:
            props = json.loads(sch.data).get("properties", {})
        except (ValueError, UnicodeDecodeError, AttributeError):
            raise _bad(path, f"corrupted: the embedded schema of {topic} is not JSON") from None
        want = factory()["properties"]
        if set(props) != set(want):
            diff = listing(str(f)[:40] for f in set(props) ^ set(want))
            raise _bad(path, f"{topic} was written with a different message schema (fields "
                             f"{diff} differ): rerun the scenario with this dpctl to get a log "
                             "it can read")


def read_log(path: str | Path) -> LogData:
    """Open, validate and decode a dpctl log. Raises InputError (one problem) if it is bad."""
    from dpctl.log.checks import check_log_file
    from dpctl.scenario.loader import scenario_from_text

    path = Path(path)
    check_log_file(path)  # a regular file of a sane size: never blocks, never reads unbounded
    fh, size = _open(path)
    with fh:
        raw = _scan(path, fh, size)
    _check_counts(path, raw)

    by_topic = {ch.topic: cid for cid, ch in raw.channels.items()}
    topics = {ch.topic: raw.counts.get(cid, 0) for cid, ch in raw.channels.items()}
    schemas = {ch.topic: raw.schemas[ch.schema_id].name if ch.schema_id in raw.schemas else ""
               for ch in raw.channels.values()}
    meta = raw.metadata.get("dpctl")
    if "/dpctl/state" not in by_topic or meta is None:
        listed = listing(t[:80] for t in topics) or "none"
        raise _bad(path, f"an MCAP file, but not a dpctl log (no /dpctl/state topic or dpctl "
                         f"metadata; topics: {listed})")
    _check_versions(path, meta)
    _check_schemas(path, raw, by_topic)

    def table(topic: str) -> np.ndarray:
        t = raw.tables.get(by_topic.get(topic, -1))
        return t.array() if t is not None else np.zeros((0, len(TABLES[topic][0])))

    samples = table("/dpctl/state")
    if len(samples) == 0:
        raise _bad(path, "a dpctl log without any /dpctl/state sample")
    for log_time, t in raw.tables[by_topic["/dpctl/state"]].ends:
        if math.isfinite(t) and log_time != int(round(t * 1e9)):
            raise _bad(path, f"corrupted: /dpctl/state log time {log_time} ns does not match its "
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
        path=path, scenario=scenario, scenario_text=text, samples=samples,
        modes=table("/dpctl/mode"), flips=table("/dpctl/flip"), info=dict(meta),
        stored_metrics=stored_metrics, stored_verdict=stored_verdict, topics=topics,
        schemas=schemas, profile=header.profile if header else "",
        library=header.library if header else "",
    )


__all__ = ["FLIP_FIELDS", "MODE_FIELDS", "LogData", "read_log"]
