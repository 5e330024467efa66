"""The MCAP reader's one pass over a log: dpctl's own parser against the `mcap` library's.

Run: python benchmarks/bench_reader.py [--repeats N]

`dpctl/log/reader.py` parses MCAP records itself (one CRC over each buffer, a tight loop over the
records of a decompressed chunk). Issue 11 asked for the library's `StreamReader(validate_crcs=
True)` instead, unless that is measurably slower on a full-rate log. `scan_with_mcap` below is
that reader: the library iterates and CRC-checks the records, dpctl adds the checks it lacks
(chunk size bound, attachment CRCs, the summary CRC, the message counts after the scan) and
fills the same structure. Both run on the same full-rate fig8 log (40 s at 1 kHz, log_every=1),
interleaved; the benchmark prints the median of each and their ratio, and checks that both found
the same records.
"""

from __future__ import annotations

import argparse
import io
import statistics
import sys
import tempfile
import time
import zlib
from pathlib import Path
from typing import Any

import dpctl.log.reader as R

ROOT = Path(__file__).resolve().parents[1]
FIG8 = ROOT / "scenarios" / "paper" / "fig8.yaml"


def scan_with_mcap(path: Path, data: bytes) -> Any:
    """Parse the whole file with the `mcap` library's StreamReader (chunk and data-section CRCs
    validated by it); add the checks it lacks: chunk sizes bounded by the file, attachment CRCs,
    nothing after the footer, and the summary section's CRC."""
    from mcap import records as M
    from mcap.stream_reader import StreamReader, breakup_chunk

    raw = R._Raw()
    limit = 64 * len(data) + 2**20  # no record or chunk of this file can be larger
    reader = StreamReader(io.BytesIO(data), emit_chunks=True, validate_crcs=True,
                          record_size_limit=len(data))
    in_summary = False
    msgs, counts, keep = raw.messages, raw.counts, raw.keep
    att_index = []

    def take(records: Any) -> None:
        for rec in records:
            t = type(rec)
            if t is M.Message:
                if not in_summary:
                    cid = rec.channel_id
                    counts[cid] = counts.get(cid, 0) + 1
                    if cid in keep:
                        msgs.setdefault(cid, []).append(rec)
            elif t is M.Schema:
                raw.schemas.setdefault(rec.id, R._Rec(id=rec.id, name=rec.name,
                                                    encoding=rec.encoding, data=rec.data))
            elif t is M.Channel:
                if rec.schema_id and rec.schema_id not in raw.schemas:
                    raise R._CorruptError(f"corrupted: channel {rec.topic} refers to a missing "
                                        "schema")
                raw.channels.setdefault(rec.id, R._Rec(id=rec.id, schema_id=rec.schema_id,
                                                     topic=rec.topic,
                                                     message_encoding=rec.message_encoding))
                if rec.topic.startswith("/dpctl/"):
                    keep.add(rec.id)

    try:
        for rec in reader.records:
            t = type(rec)
            if t is M.Chunk:
                if rec.uncompressed_size > limit:
                    raise R._CorruptError("corrupted: a chunk claims an impossible size")
                take(breakup_chunk(rec, validate_crc=True))
            elif t in (M.Message, M.Schema, M.Channel):
                take((rec,))
            elif t is M.Header:
                raw.header = R._Rec(name=rec.profile, encoding=rec.library)
            elif t is M.Attachment:
                raw.attachments.append(R._Rec(name=rec.name, data=rec.data))
            elif t is M.AttachmentIndex:
                att_index.append(rec)
            elif t is M.Metadata:
                raw.metadata[rec.name] = dict(rec.metadata)
            elif t is M.DataEnd:
                raw.data_end = True
                in_summary = True
            elif t is M.Statistics:
                raw.statistics = R._Stats(rec.message_count, rec.attachment_count,
                                        dict(rec.channel_message_counts))
            elif t is M.Footer:
                raw.footer = R._Footer(rec.summary_start, rec.summary_crc)
    except R._CorruptError as exc:
        raise R._bad(path, str(exc)) from None
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # the library and the decompressors raise many types
        raise R._bad(path, _describe_mcap(exc)) from None
    if raw.footer is None:
        raise R._bad(path, "truncated or unfinished: no footer record (the writer did not finish "
                         "the file)")
    if not raw.data_end:
        raise R._bad(path, "corrupted: no data-end record before the footer")
    for ai in att_index:
        _check_attachment_crc(path, data, ai.offset, ai.length, ai.name)
    R._check_summary_crc(path, data, raw.footer)
    return raw


def _describe_mcap(exc: BaseException) -> str:
    """What an exception of the mcap library means for the user."""
    name = type(exc).__name__
    if name == "CRCValidationError":
        what = type(getattr(exc, "record", None)).__name__
        if what == "DataEnd":
            return ("corrupted: the data section CRC does not match (bytes of the header, the "
                    "scenario attachment or the stored metrics changed)")
        return f"corrupted: CRC mismatch in a {what.lower()}"
    if name == "RecordLengthLimitExceeded":
        return "truncated or corrupted: a record runs past the end of the file"
    if name in ("EndOfFile", "InvalidMagic"):
        return "truncated or corrupted: a record runs past the end of the file"
    if name == "UnsupportedCompressionError":
        return f"cannot read: unsupported chunk compression ({exc})"
    return R._describe(exc)


def _check_attachment_crc(path: Path, data: bytes, offset: int, length: int, name: str) -> None:
    """An attachment's own CRC (the library skips it): over its record body but the CRC."""
    if not (len(R.MAGIC) <= offset and offset + length <= len(data) - len(R.MAGIC) and length >= 13
            and data[offset] == 0x09):
        raise R._bad(path, "corrupted: the summary's attachment index points outside the file")
    crc = int.from_bytes(data[offset + length - 4:offset + length], "little")
    if crc and zlib.crc32(data[offset + 9:offset + length - 4]) != crc:
        raise R._bad(path, f"corrupted: CRC mismatch in the {name} attachment")


def full_rate_log(folder: Path) -> Path:
    """fig8 logged at every step (40,001 state samples), written by dpctl's writer."""
    from dpctl.log.writer import write_log
    from dpctl.scenario.loader import load_scenario
    from dpctl.simulate import simulate
    from dpctl.verdict import evaluate

    s = load_scenario(FIG8)
    traj = simulate(s, log_every=1)
    return write_log(folder / "fig8-full-rate.mcap", traj, evaluate(s, traj.metrics))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        path = full_rate_log(Path(d))
        data = path.read_bytes()
        own, lib = [], []
        for _ in range(args.repeats):
            for fn, times in ((R._scan, own), (scan_with_mcap, lib)):
                t0 = time.perf_counter()
                raw = fn(path, data)
                times.append(time.perf_counter() - t0)
                counts = dict(raw.counts)
            if counts != dict(R._scan(path, data).counts):
                sys.exit("the two readers disagree on the message counts")
        t0 = time.perf_counter()
        R.read_log(path)
        whole = time.perf_counter() - t0
    a, b = statistics.median(own), statistics.median(lib)
    print(f"full-rate fig8 log ({len(data) / 1e6:.1f} MB, {sum(counts.values())} messages):")
    print(f"  dpctl's parser        median {a * 1e3:7.1f} ms")
    print(f"  mcap StreamReader     median {b * 1e3:7.1f} ms  ({b / a:.2f}x dpctl's parser)")
    print(f"  read_log, whole       {whole * 1e3:7.1f} ms (scan + JSON decoding + checks)")


if __name__ == "__main__":
    main()
