"""dpctl's MCAP writer against the `mcap` library's readers (streamed with CRCs, and indexed)."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from conftest import PAPER
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

import dpctl
from dpctl.log import mcap_writer
from dpctl.log.mcap_writer import McapWriter
from dpctl.log.reader import read_log
from dpctl.log.writer import write_log


def _file(chunk_size: int, monkeypatch: pytest.MonkeyPatch) -> tuple[bytes, list]:
    monkeypatch.setattr(mcap_writer, "CHUNK_SIZE", chunk_size)
    buf = io.BytesIO()
    w = McapWriter(buf, profile="test", library="dpctl test")
    a = w.register_channel("/a", "json", w.register_schema("A", "jsonschema", b"{}"))
    b = w.register_channel("/b", "json", w.register_schema("B", "jsonschema", b'{"x": 1}'))
    messages = [(1_000 * i, a if i % 3 else b, b'{"i": %d}' % i) for i in range(500)]
    w.finish(messages, attachments=[("s.yaml", "application/yaml", b"name: s\n")],
             metadata=[("m", {"k": "v", "a": "b"})])
    return buf.getvalue(), messages


@pytest.mark.parametrize("chunk_size", [64, 4096, 1 << 20])
def test_the_library_reads_every_message_in_order(chunk_size: int,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    data, messages = _file(chunk_size, monkeypatch)
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    got = [(m.log_time, c.topic, m.data, m.sequence) for _, c, m in reader.iter_messages()]
    topics = {0: "/a", 1: "/b"}
    assert got == [(t, topics[c], d, i) for i, (t, c, d) in enumerate(messages)]
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    st = summary.statistics
    assert st.message_count == 500 and st.channel_message_counts == {0: 333, 1: 167}
    assert st.chunk_count == len(summary.chunk_indexes) and (st.chunk_count > 1) == (
        chunk_size < 1 << 20)
    assert (st.message_start_time, st.message_end_time) == (0, 499_000)
    assert [a.name for a in reader.iter_attachments()] == ["s.yaml"]
    assert [(m.name, m.metadata) for m in reader.iter_metadata()] == [("m", {"a": "b", "k": "v"})]
    # a streamed read with every CRC checked sees the same messages, all inside chunks
    streamed = list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    assert [(r.log_time, r.data) for r in streamed if type(r).__name__ == "Message"] == [
        (t, d) for t, _, d in messages]
    raw = list(StreamReader(io.BytesIO(data), validate_crcs=True, emit_chunks=True).records)
    assert not any(type(r).__name__ == "Message" for r in raw)
    assert sum(type(r).__name__ == "Chunk" for r in raw) == st.chunk_count


def test_a_log_in_many_chunks_reads_back_the_same(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = dpctl.load_scenario(PAPER / "fig4.yaml")
    traj = dpctl.simulate(scenario)
    verdict = dpctl.evaluate(scenario, traj.metrics)
    one = read_log(write_log(tmp_path / "one.mcap", traj, verdict))
    monkeypatch.setattr(mcap_writer, "CHUNK_SIZE", 2048)
    many = read_log(write_log(tmp_path / "many.mcap", traj, verdict))
    assert many.samples.tobytes() == one.samples.tobytes() == traj.samples.tobytes()
    assert many.modes.tobytes() == one.modes.tobytes()
    assert many.stored_metrics == one.stored_metrics and many.topics == one.topics
    with open(tmp_path / "many.mcap", "rb") as fh:
        assert len(make_reader(fh).get_summary().chunk_indexes) > 10
