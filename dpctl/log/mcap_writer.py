"""A small MCAP writer for whole logs known up front: every message is given at once.

Why not the `mcap` library's `Writer`: it builds every record through several Python calls per
field, about 30 us per message; a 40 s run at 1 kHz has some 8,000 messages, so a quarter of a
second of a half-second run went into framing them. Here each message is framed by one
`struct.pack` and a chunk is compressed and indexed in one go. The file is the same kind the
library writes (MCAP version 0: header, schemas and channels, zstd chunks each followed by its
message indexes, attachments and metadata, data end with the data section's CRC, a summary with
schemas, channels, statistics and chunk, attachment and metadata indexes, summary offsets,
footer with the summary CRC); the tests read it with the `mcap` library, Foxglove's schemas and
dpctl's own reader. The format: https://mcap.dev/spec.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable
from typing import BinaryIO

MAGIC = b"\x89MCAP0\r\n"
#: record opcodes (MCAP specification)
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET = 0x0B, 0x0C, 0x0D, 0x0E
OP_DATA_END = 0x0F
#: uncompressed bytes of messages per chunk (the `mcap` library's default)
CHUNK_SIZE = 1024 * 1024
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log and publish time


def _string(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def _string_map(m: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in sorted(m.items()))
    return struct.pack("<I", len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


#: zstd level 1: on a run's log (repetitive JSON) it is twice as fast as the default level 3,
#: and its output is about 8 % smaller
ZSTD_LEVEL = 1


def _compressor() -> tuple[str, object | None]:
    try:
        import zstandard
    except ImportError:  # pragma: no cover - zstandard comes with mcap
        return "", None
    return "zstd", zstandard.ZstdCompressor(level=ZSTD_LEVEL)


class McapWriter:
    """Write one MCAP file: `register_schema`, `register_channel`, then `finish` with every
    message, attachment and metadata record.

    Parameters
    ----------
    stream : binary file
        Written front to back; nothing is read back.
    profile, library : str
        The header's fields.
    """

    def __init__(self, stream: BinaryIO, profile: str, library: str) -> None:
        self._out = stream
        self._written = 0  # messages framed so far: the next sequence number
        self._compression, self._compressor = _compressor()
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._head = MAGIC + _record(OP_HEADER, _string(profile) + _string(library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Add a schema; returns its id (1, 2, ...)."""
        sid = len(self._schemas) + 1
        self._schemas.append(_record(OP_SCHEMA, struct.pack("<H", sid) + _string(name)
                                     + _string(encoding) + struct.pack("<I", len(data)) + data))
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        """Add a channel; returns its id (0, 1, ...)."""
        cid = len(self._channels)
        self._channels.append(_record(OP_CHANNEL, struct.pack("<HH", cid, schema_id)
                                      + _string(topic) + _string(message_encoding)
                                      + _string_map({})))
        return cid

    def finish(self, messages: list[tuple[int, int, bytes]],
               attachments: Iterable[tuple[str, str, bytes]] = (),
               metadata: Iterable[tuple[str, dict[str, str]]] = ()) -> None:
        """Write the file.

        Parameters
        ----------
        messages : list of (log time ns, channel id, data)
            In the order to write them (sequence numbers follow it); publish time = log time.
        attachments : iterable of (name, media type, data)
            Stored with log and create time 0.
        metadata : iterable of (name, string map)
        """
        data = bytearray(self._head)
        data += b"".join(self._schemas) + b"".join(self._channels)
        chunk_indexes = [self._chunk(data, messages[i:i + n])
                         for i, n in _chunk_bounds(messages)]
        attachment_indexes = [self._attachment(data, *a) for a in attachments]
        metadata_indexes = [self._metadata(data, *m) for m in metadata]
        data += _record(OP_DATA_END, struct.pack("<I", zlib.crc32(data)))
        summary_start = len(data)
        groups: list[tuple[int, bytes]] = [
            (OP_SCHEMA, b"".join(self._schemas)), (OP_CHANNEL, b"".join(self._channels)),
            (OP_STATISTICS, self._statistics(messages, len(attachment_indexes),
                                             len(metadata_indexes), len(chunk_indexes))),
            (OP_CHUNK_INDEX, b"".join(chunk_indexes)),
            (OP_ATTACHMENT_INDEX, b"".join(attachment_indexes)),
            (OP_METADATA_INDEX, b"".join(metadata_indexes)),
        ]
        offsets = bytearray()
        for opcode, body in groups:
            if body:
                offsets += _record(OP_SUMMARY_OFFSET,
                                   struct.pack("<BQQ", opcode, len(data), len(body)))
                data += body
        summary_offset_start = len(data)
        data += offsets
        footer = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer, zlib.crc32(memoryview(data)[summary_start:]))
        data += footer + struct.pack("<I", crc) + MAGIC
        self._out.write(data)

    def _chunk(self, data: bytearray, messages: list[tuple[int, int, bytes]]) -> bytes:
        """Append one chunk and its message indexes to `data`; return its chunk index record."""
        seq0 = self._written
        parts: list[bytes] = []
        index: dict[int, list[int]] = {}
        offset = 0
        for seq, (t_ns, cid, payload) in enumerate(messages, seq0):
            head = _MESSAGE_HEAD.pack(OP_MESSAGE, 22 + len(payload), cid, seq, t_ns, t_ns)
            parts += (head, payload)
            index.setdefault(cid, []).extend((t_ns, offset))
            offset += len(head) + len(payload)
        self._written = seq0 + len(messages)
        raw = b"".join(parts)
        compression, compressor = self._compression, self._compressor
        stored = raw if compressor is None else compressor.compress(raw)  # type: ignore[attr-defined]
        start = min(m[0] for m in messages)
        end = max(m[0] for m in messages)
        chunk_start = len(data)
        data += _record(OP_CHUNK, struct.pack("<QQQI", start, end, len(raw), zlib.crc32(raw))
                        + _string(compression) + struct.pack("<Q", len(stored)) + stored)
        chunk_length = len(data) - chunk_start
        index_offsets = bytearray()
        for cid in sorted(index):
            pairs = index[cid]
            index_offsets += struct.pack("<HQ", cid, len(data))
            data += _record(OP_MESSAGE_INDEX, struct.pack(f"<HI{len(pairs)}Q", cid,
                                                          8 * len(pairs), *pairs))
        return _record(OP_CHUNK_INDEX, struct.pack("<QQQQ", start, end, chunk_start,
                                                   chunk_length)
                       + struct.pack("<I", len(index_offsets)) + index_offsets
                       + struct.pack("<Q", len(data) - chunk_start - chunk_length)
                       + _string(compression) + struct.pack("<QQ", len(stored), len(raw)))

    def _attachment(self, data: bytearray, name: str, media_type: str, payload: bytes) -> bytes:
        body = (struct.pack("<QQ", 0, 0) + _string(name) + _string(media_type)
                + struct.pack("<Q", len(payload)) + payload)
        offset = len(data)
        data += _record(OP_ATTACHMENT, body + struct.pack("<I", zlib.crc32(body)))
        return _record(OP_ATTACHMENT_INDEX, struct.pack(
            "<QQQQQ", offset, len(data) - offset, 0, 0, len(payload))
            + _string(name) + _string(media_type))

    @staticmethod
    def _metadata(data: bytearray, name: str, values: dict[str, str]) -> bytes:
        offset = len(data)
        data += _record(OP_METADATA, _string(name) + _string_map(values))
        return _record(OP_METADATA_INDEX, struct.pack("<QQ", offset, len(data) - offset)
                       + _string(name))

    def _statistics(self, messages: list[tuple[int, int, bytes]], n_attachments: int,
                    n_metadata: int, n_chunks: int) -> bytes:
        counts: dict[int, int] = {}
        for _, cid, _ in messages:
            counts[cid] = counts.get(cid, 0) + 1
        times = [m[0] for m in messages] or [0]
        per_channel = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(counts.items()))
        return _record(OP_STATISTICS, struct.pack(
            "<QHIIIIQQ", len(messages), len(self._schemas), len(self._channels), n_attachments,
            n_metadata, n_chunks, min(times), max(times))
            + struct.pack("<I", len(per_channel)) + per_channel)


def _chunk_bounds(messages: list[tuple[int, int, bytes]]) -> list[tuple[int, int]]:
    """(first, count) of each chunk: messages in order, about `CHUNK_SIZE` bytes per chunk."""
    bounds: list[tuple[int, int]] = []
    first, size = 0, 0
    for i, (_, _, payload) in enumerate(messages):
        size += 31 + len(payload)
        if size >= CHUNK_SIZE:
            bounds.append((first, i + 1 - first))
            first, size = i + 1, 0
    if first < len(messages):
        bounds.append((first, len(messages) - first))
    return bounds
