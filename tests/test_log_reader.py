"""Reading MCAP logs back: a faithful round trip, and a clear exit-2 error for every bad file."""

from __future__ import annotations

import json
import math
import os
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from dpctl.cli import main
from dpctl.core import layout as L
from dpctl.errors import InputError
from dpctl.log import writer as log_writer
from dpctl.log.reader import MAGIC, read_log
from dpctl.scenario.loader import load_scenario
from dpctl.simulate import simulate
from dpctl.verdict import evaluate

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"


@pytest.fixture(scope="module")
def run8():
    s = load_scenario(PAPER / "fig8.yaml")
    traj = simulate(s)
    return traj, evaluate(s, traj.metrics)


@pytest.fixture(scope="module")
def good_log(tmp_path_factory, run8) -> Path:
    traj, verdict = run8
    return log_writer.write_log(tmp_path_factory.mktemp("logs") / "fig8.mcap", traj, verdict)


def report_error(path: Path, capsys, tmp_path: Path) -> str:
    """Run `dpctl report` on a bad file: exit 2, one line on stderr, no traceback."""
    code = main(["report", str(path), "--out", str(tmp_path / "report")])
    cap = capsys.readouterr()
    assert code == 2, cap
    assert "Traceback" not in cap.err + cap.out
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"error: {path}:")
    assert not (tmp_path / "report").exists(), "nothing may be written for a bad input"
    return lines[0]


# -- round trip -------------------------------------------------------------------------------

def test_log_reads_back_exactly(good_log: Path, run8) -> None:
    traj, verdict = run8
    log = read_log(good_log)
    n = len(L.LOG_FIELDS)
    assert np.array_equal(log.samples, traj.samples[:, :n])
    ev = traj.mode_switches
    assert np.array_equal(log.modes[:, 0], ev[:, L.E_T])
    assert np.array_equal(log.modes[:, 1:3], ev[:, [L.E_FROM, L.E_TO]])
    assert np.array_equal(log.modes[:, 4:8], ev[:, [L.E_X, L.E_Y, L.E_PSI, L.E_POS_ERR]])
    assert log.scenario.model_dump() == traj.scenario.model_dump()
    assert log.stored_metrics["switches"] == traj.metrics["switches"]
    assert log.stored_metrics["t_entry_s"] == traj.metrics["t_entry_s"]
    assert log.stored_verdict["passed"] is verdict.passed
    assert [c["name"] for c in log.stored_verdict["criteria"]] == [c.name for c in
                                                                   verdict.criteria]
    assert log.log_every_steps == 10 and not log.full_rate
    assert math.isclose(log.log_rate_hz, 100.0)
    assert log.topics["/dpctl/state"] == len(traj.samples)
    assert log.has_foxglove_topics


def test_full_rate_flag(tmp_path: Path) -> None:
    s = load_scenario(PAPER / "fig4.yaml")
    traj = simulate(s, log_every=1)
    log = read_log(log_writer.write_log(tmp_path / "f.mcap", traj, evaluate(s, traj.metrics)))
    assert log.full_rate and log.log_every_steps == 1
    assert len(log.samples) == round(s.simulation.duration_s / s.simulation.dt_s) + 1


# -- bad files ---------------------------------------------------------------------------------

@pytest.mark.parametrize("where", ["in-magic", "after-magic", "in-header", "first-chunk",
                                   "middle", "before-summary", "in-footer", "end-magic",
                                   "last-byte"])
def test_truncated_log_is_a_clear_error(where: str, good_log: Path, tmp_path: Path,
                                        capsys) -> None:
    data = good_log.read_bytes()
    with open(good_log, "rb") as fh:
        summary = make_reader(fh).get_summary()
    chunk0 = summary.chunk_indexes[0]
    footer_start = len(data) - len(MAGIC) - 29
    cut = {
        "in-magic": 5, "after-magic": 8, "in-header": 20,
        "first-chunk": chunk0.chunk_start_offset + chunk0.chunk_length // 2,
        "middle": len(data) // 2, "before-summary": footer_start - 200,
        "in-footer": footer_start + 10, "end-magic": len(data) - 3,
        "last-byte": len(data) - 1,
    }[where]
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[:cut])
    line = report_error(bad, capsys, tmp_path)
    assert "truncated" in line or "unfinished" in line or "corrupted" in line


def test_unfinished_log_is_a_clear_error(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "unfinished.mcap"
    with open(bad, "wb") as fh:  # a writer that was killed: no summary, no footer
        w = Writer(fh)
        w.start(profile="dpctl", library="test")
        sid = w.register_schema("dpctl.State", "jsonschema", b"{}")
        cid = w.register_channel("/dpctl/state", "json", sid)
        for k in range(50):
            w.add_message(cid, log_time=k, publish_time=k, data=b'{"t": 0}')
        fh.flush()
    line = report_error(bad, capsys, tmp_path)
    assert "unfinished" in line or "truncated" in line


@pytest.mark.parametrize("which", [0, -1])
def test_flipped_bytes_in_a_compressed_chunk(which: int, good_log: Path, tmp_path: Path,
                                             capsys) -> None:
    data = bytearray(good_log.read_bytes())
    with open(good_log, "rb") as fh:
        summary = make_reader(fh).get_summary()
    ch = summary.chunk_indexes[which]
    assert ch.compression == "zstd"
    # flip bytes well inside the compressed records of the chunk
    mid = ch.chunk_start_offset + ch.chunk_length - ch.compressed_size // 2
    for k in range(4):
        data[mid + k] ^= 0xFF
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    line = report_error(bad, capsys, tmp_path)
    assert "corrupted" in line


@pytest.mark.parametrize("target", [b"dpctl 0", b"dpctl.verdict", b"scenario.yaml"])
def test_flipped_byte_in_header_metadata_or_attachment(target: bytes, good_log: Path,
                                                      tmp_path: Path, capsys) -> None:
    """Outside the chunks, the data section CRC covers every byte (the stored verdict too)."""
    data = bytearray(good_log.read_bytes())
    at = data.index(target) + len(target) + 12
    data[at] ^= 0x01
    bad = tmp_path / "meta.mcap"
    bad.write_bytes(bytes(data))
    assert "corrupted" in report_error(bad, capsys, tmp_path)


def test_flipped_byte_in_the_summary(good_log: Path, tmp_path: Path, capsys) -> None:
    data = bytearray(good_log.read_bytes())
    summary_start = struct.unpack_from("<Q", data, len(data) - len(MAGIC) - 20)[0]
    data[summary_start + 12] ^= 0x01
    bad = tmp_path / "summary.mcap"
    bad.write_bytes(bytes(data))
    assert "corrupted" in report_error(bad, capsys, tmp_path)


def test_message_count_disagreeing_with_the_summary(good_log: Path, tmp_path: Path,
                                                    capsys) -> None:
    """A summary that claims more messages than the file holds (CRCs made consistent)."""
    data = bytearray(good_log.read_bytes())
    foot = len(data) - len(MAGIC) - 29
    summary_start = struct.unpack_from("<Q", data, foot + 9)[0]
    pos = summary_start
    while pos < foot:
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x0B:  # Statistics: message_count is its first field
            n = struct.unpack_from("<Q", data, pos + 9)[0]
            struct.pack_into("<Q", data, pos + 9, n + 7)
            break
        pos += 9 + length
    else:
        pytest.fail("no statistics record")
    struct.pack_into("<I", data, foot + 25, zlib.crc32(bytes(data[summary_start:foot + 25])))
    bad = tmp_path / "counts.mcap"
    bad.write_bytes(bytes(data))
    line = report_error(bad, capsys, tmp_path)
    assert "summary counts" in line and f"{n + 7} messages" in line


def test_empty_file(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "empty.mcap"
    bad.write_bytes(b"")
    assert "empty file" in report_error(bad, capsys, tmp_path)


def test_not_an_mcap_file(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "scenario.mcap"
    bad.write_text((PAPER / "fig8.yaml").read_text())
    assert "not an MCAP file" in report_error(bad, capsys, tmp_path)


def test_mcap_without_dpctl_topics(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "other.mcap"
    with open(bad, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="someone else")
        sid = w.register_schema("foo.Bar", "jsonschema", b'{"type": "object"}')
        cid = w.register_channel("/foo", "json", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=b"{}")
        w.finish()
    line = report_error(bad, capsys, tmp_path)
    assert "not a dpctl log" in line and "/foo" in line


@pytest.mark.parametrize("version, words", [(2, "upgrade dpctl"), (0, "rerun the scenario")])
def test_other_log_format_version(version: int, words: str, run8, tmp_path: Path, capsys,
                                  monkeypatch) -> None:
    monkeypatch.setattr(log_writer, "LOG_FORMAT_VERSION", version)
    bad = log_writer.write_log(tmp_path / "v.mcap", *run8)
    line = report_error(bad, capsys, tmp_path)
    assert f"log format {version}" in line and words in line


def test_different_state_schema(run8, tmp_path: Path, capsys, monkeypatch) -> None:
    from dpctl.log import schemas

    def other_state():
        s = schemas.state_schema()
        s["properties"]["thrust"] = {"type": "number"}
        return s

    topics = dict(schemas.DPCTL_TOPICS)
    topics["/dpctl/state"] = ("dpctl.State", other_state)
    monkeypatch.setattr(log_writer, "DPCTL_TOPICS", topics)
    bad = log_writer.write_log(tmp_path / "s.mcap", *run8)
    line = report_error(bad, capsys, tmp_path)
    assert "different message schema" in line and "thrust" in line


def test_missing_path_and_folder_without_logs(tmp_path: Path, capsys) -> None:
    assert main(["report", str(tmp_path / "nope.mcap")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "holds no *.mcap" in capsys.readouterr().err


def test_every_bad_file_is_named(good_log: Path, tmp_path: Path, capsys) -> None:
    a = tmp_path / "a.mcap"
    a.write_bytes(b"")
    b = tmp_path / "b.mcap"
    b.write_bytes(good_log.read_bytes()[:1000])
    code = main(["report", str(good_log), str(a), str(b), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.splitlines()
    assert code == 2
    assert len(err) == 2 and str(a) in err[0] and str(b) in err[1]


def test_read_log_raises_input_error(tmp_path: Path) -> None:
    bad = tmp_path / "x.mcap"
    bad.write_bytes(MAGIC + b"\x01" * 3)
    with pytest.raises(InputError) as exc:
        read_log(bad)
    (p,) = exc.value.problems
    assert p.file == str(bad) and "truncated" in p.message


def test_stored_metrics_are_json(good_log: Path) -> None:
    log = read_log(good_log)
    json.dumps(log.stored_metrics, allow_nan=False)
    json.dumps(log.stored_verdict, allow_nan=False)


def test_read_log_refuses_a_fifo_without_blocking(tmp_path: Path) -> None:
    """The Python API reads only regular files: a FIFO is refused at once, not waited on."""
    fifo = tmp_path / "log.mcap"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="named pipe"):
        read_log(fifo)


# -- the file itself, through the mcap library ----------------------------------------------------

def test_the_library_reads_every_message_in_order(good_log: Path, run8) -> None:
    """The `mcap` library reads the log with every CRC checked: messages in log-time order
    with sequence numbers 0, 1, ..., all inside zstd chunks, the summary's statistics true."""
    from mcap.stream_reader import StreamReader

    traj, _ = run8
    with open(good_log, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        got = [(c.topic, m.log_time, m.publish_time, m.sequence)
               for _, c, m in reader.iter_messages(log_time_order=False)]
        summary = reader.get_summary()
        attachments = [(a.name, a.media_type) for a in reader.iter_attachments()]
        metadata = [m.name for m in reader.iter_metadata()]
    times = [t for _, t, _, _ in got]
    assert times == sorted(times) and [p for _, _, p, _ in got] == times
    assert [s for *_, s in got] == list(range(len(got)))
    st = summary.statistics
    assert st.message_count == len(got)
    by_topic = {c.topic: st.channel_message_counts.get(c.id, 0)
                for c in summary.channels.values()}
    assert by_topic["/dpctl/state"] == len(traj.samples)
    assert by_topic == {t: sum(1 for g in got if g[0] == t) for t in by_topic}
    assert st.chunk_count == len(summary.chunk_indexes) > 1
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert (st.message_start_time, st.message_end_time) == (times[0], times[-1])
    assert attachments == [("scenario.yaml", "application/yaml")]
    assert metadata == ["dpctl", "dpctl.metrics", "dpctl.verdict"]
    with open(good_log, "rb") as fh:  # a streamed read: no message outside a chunk
        raw = list(StreamReader(fh, validate_crcs=True, emit_chunks=True).records)
    assert not any(type(r).__name__ == "Message" for r in raw)
    assert sum(type(r).__name__ == "Chunk" for r in raw) == st.chunk_count
    data_end = next(r for r in raw if type(r).__name__ == "DataEnd")
    footer = raw[-1]
    assert data_end.data_section_crc != 0 and footer.summary_crc != 0


def test_a_log_in_many_chunks_reads_back_the_same(run8, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    traj, verdict = run8
    one = read_log(log_writer.write_log(tmp_path / "one.mcap", traj, verdict))
    monkeypatch.setattr(log_writer, "CHUNK_SIZE", 2048)
    monkeypatch.setattr(log_writer, "ROW_BLOCK", 7)
    many = read_log(log_writer.write_log(tmp_path / "many.mcap", traj, verdict))
    assert many.samples.tobytes() == one.samples.tobytes() == traj.samples.tobytes()
    assert many.modes.tobytes() == one.modes.tobytes()
    assert many.stored_metrics == one.stored_metrics and many.topics == one.topics
    with open(tmp_path / "many.mcap", "rb") as fh:
        assert len(make_reader(fh).get_summary().chunk_indexes) > 100


def _library_dump(path: Path) -> tuple[list, list, dict]:
    with open(path, "rb") as fh:
        r = make_reader(fh, validate_crcs=True)
        msgs = [(c.topic, s.name, s.data, m.log_time, m.sequence, m.data)
                for s, c, m in r.iter_messages(log_time_order=False)]
        att = [(a.name, a.media_type, a.data) for a in r.iter_attachments()]
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    return msgs, att, meta


OLD_LOG = ROOT / "tests" / "data" / "log-9793fda-fig4.mcap"


def test_a_log_written_by_9793fda_still_reads_and_matches_today(tmp_path: Path) -> None:
    """`tests/data/log-9793fda-fig4.mcap` was written by dpctl's own MCAP writer at 9793fda
    (fig4 at 10 Hz). It still reads; today's log of the same scenario holds the same messages,
    byte for byte, and the same stored metrics. When this fails, the message content or a
    metric changed: bump LOG_FORMAT_VERSION or METRICS_VERSION (dpctl/log/schemas.py), which
    the reader checks, and write the fixture again."""
    from dpctl.log.schemas import LOG_FORMAT_VERSION, METRICS_VERSION
    from dpctl.scenario.loader import scenario_from_text

    if (LOG_FORMAT_VERSION, METRICS_VERSION) != (1, 1):
        with pytest.raises(InputError, match="rerun the scenario"):
            read_log(OLD_LOG)
        return
    old = read_log(OLD_LOG)
    assert "metrics_version" not in old.info and old.info["format_version"] == "1"
    assert len(old.samples) == 201 and len(old.modes) == 7
    s = scenario_from_text(old.scenario_text, "fig4-9793fda.yaml")
    traj = simulate(s)
    assert np.array_equal(old.samples, traj.samples)
    assert old.stored_metrics == json.loads(json.dumps(traj.metrics, default=str))
    new = log_writer.write_log(tmp_path / "new.mcap", traj, evaluate(s, traj.metrics))
    was, now = _library_dump(OLD_LOG), _library_dump(new)
    assert was[0] == now[0] and was[1] == now[1]
    assert now[2]["dpctl"].pop("metrics_version") == "1"
    assert was[2] == now[2]


@pytest.mark.parametrize("version, words", [(2, "upgrade dpctl"), (0, "rerun the scenario")])
def test_other_metrics_version(version: int, words: str, run8, tmp_path: Path, capsys,
                               monkeypatch) -> None:
    """Stored metrics of other definitions are never compared with today's (issue 25: a log of
    an earlier build of the same version disagreed on 7 metrics)."""
    monkeypatch.setattr(log_writer, "METRICS_VERSION", version)
    bad = log_writer.write_log(tmp_path / "m.mcap", *run8)
    line = report_error(bad, capsys, tmp_path)
    assert f"metrics version {version}" in line and words in line


def _zero_data_end_crc(data: bytearray) -> None:
    """Set the DataEnd record's CRC to 0 (not checked) so an edit inside the data section
    meets only the checks of its own record."""
    at = data.rindex(b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00")
    struct.pack_into("<I", data, at + 9, 0)


def test_attachment_crc_mismatch(good_log: Path, tmp_path: Path, capsys) -> None:
    """The library skips attachment CRCs: dpctl checks them."""
    data = bytearray(good_log.read_bytes())
    _zero_data_end_crc(data)
    at = data.index(b"simulation:", data.index(b"scenario.yaml"))
    data[at] ^= 0x20  # 's' -> 'S': still UTF-8 and YAML-ish, so only the CRC can tell
    bad = tmp_path / "att.mcap"
    bad.write_bytes(bytes(data))
    assert "CRC mismatch in the scenario.yaml attachment" in report_error(bad, capsys, tmp_path)


def test_a_chunk_claiming_a_huge_size_is_refused_before_it_is_decompressed(
        tmp_path: Path, capsys) -> None:
    import zstandard

    from dpctl.log.reader import MAX_CHUNK_BYTES

    bad = tmp_path / "bomb.mcap"
    with open(bad, "wb") as fh:  # one 65 MiB message: a chunk of 65 MiB that zstd packs small
        w = Writer(fh, chunk_size=2 * MAX_CHUNK_BYTES)
        w.start(profile="dpctl", library="test")
        cid = w.register_channel("/dpctl/state", "json",
                                 w.register_schema("dpctl.State", "jsonschema", b"{}"))
        w.add_message(cid, log_time=0, publish_time=0, data=b" " * (MAX_CHUNK_BYTES + 2**20))
        w.finish()
    assert bad.stat().st_size < 100_000 and zstandard  # small on disk
    assert "a chunk claims an impossible size" in report_error(bad, capsys, tmp_path)


def test_many_topics_are_listed_briefly(tmp_path: Path, capsys) -> None:
    """Issue 25: a 50,000-topic MCAP's error listed every topic (600 KB of stderr)."""
    bad = tmp_path / "topics.mcap"
    with open(bad, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="someone else")
        sid = w.register_schema("foo.Bar", "jsonschema", b'{"type": "object"}')
        for k in range(50_000):
            w.register_channel(f"/topic/{k:05d}", "json", sid)
        w.add_message(1, log_time=1, publish_time=1, data=b"{}")
        w.finish()
    line = report_error(bad, capsys, tmp_path)
    assert "not a dpctl log" in line and "/topic/00009" in line and "49990 more" in line
    assert "/topic/00010" not in line and len(line) < 1000


def test_a_zstd_frame_claiming_more_than_its_chunk_is_refused_before_it_is_decompressed(
        tmp_path: Path, capsys) -> None:
    """zstd allocates the size a frame's header claims, whatever the chunk says: a 6 KB frame of
    200 MB inside a chunk that claims 100 bytes is refused before it is decompressed."""
    import zstandard
    from mcap.data_stream import RecordBuilder
    from mcap.records import Chunk, DataEnd, Footer, Header

    frame = zstandard.compress(b"\0" * (200 * 2**20))
    assert len(frame) < 10_000 and zstandard.frame_content_size(frame) == 200 * 2**20
    rb = RecordBuilder()
    chunk = Chunk(compression="zstd", data=frame, message_end_time=0, message_start_time=0,
                  uncompressed_crc=0, uncompressed_size=100)
    for rec in (Header("dpctl", "test"), chunk, DataEnd(0), Footer(0, 0, 0)):
        rec.write(rb)
    bad = tmp_path / "frame.mcap"
    bad.write_bytes(MAGIC + rb.end() + MAGIC)
    assert "a chunk decompresses to the wrong size" in report_error(bad, capsys, tmp_path)
