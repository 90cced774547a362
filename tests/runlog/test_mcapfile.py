"""The run log's own MCAP writer: a standard chunked, indexed file that python mcap reads like its own."""

from __future__ import annotations

import io
import zlib
from pathlib import Path

import pytest
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Message, MessageIndex
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from rigctl.runlog.mcapfile import McapFile
from rigctl.runlog.reader import read_run

T0 = 1_700_000_000_000_000_000


def _messages() -> list[tuple[int, int, int, bytes]]:
    """(channel index 0..2, sequence, log_time, data): interleaved channels, one time going backwards."""
    out = []
    seq = [0, 0, 0]
    for i in range(3000):
        ch = (i * 7) % 3
        t = T0 + i * 1000 - (5000 if i == 1500 else 0)
        out.append((ch, seq[ch], t, b'{"i":%d,"pad":"%s"}' % (i, b"x" * (i % 50))))
        seq[ch] += 1
    return out


def _write_ours(stream: io.BytesIO, compression: str, chunk_size: int = 8 * 1024) -> None:
    f = McapFile(stream, chunk_size=chunk_size, compression=compression)
    f.start(profile="", library="test")
    sids = [f.register_schema(f"s{k}", "jsonschema", b'{"type":"object"}') for k in range(2)]
    cids = [f.register_channel(f"/t{k}", "json", sids[k % 2]) for k in range(3)]
    f.add_metadata("run", {"a": "1"})
    for ch, seq, t, data in _messages():
        f.add_message(cids[ch], seq, t, t, data)
        if seq == 500 and ch == 0:
            f.flush()
            f.add_metadata("mid", {"b": "2"})
    f.finish()


def _write_library(stream: io.BytesIO) -> None:
    w = Writer(stream, chunk_size=8 * 1024, compression=CompressionType.ZSTD)
    w.start(profile="", library="test")
    sids = [w.register_schema(f"s{k}", "jsonschema", b'{"type":"object"}') for k in range(2)]
    cids = [w.register_channel(f"/t{k}", "json", sids[k % 2]) for k in range(3)]
    w.add_metadata("run", {"a": "1"})
    for ch, seq, t, data in _messages():
        w.add_message(cids[ch], log_time=t, data=data, publish_time=t, sequence=seq)
    w.add_metadata("mid", {"b": "2"})
    w.finish()


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_the_seeking_reader_reads_every_message_in_order(compression: str) -> None:
    buf = io.BytesIO()
    _write_ours(buf, compression)
    buf.seek(0)
    reader = make_reader(buf)
    got = [
        (ch.topic, m.sequence, m.log_time, m.publish_time, m.data)
        for _, ch, m in reader.iter_messages(log_time_order=False)
    ]
    want = [(f"/t{ch}", seq, t, t, data) for ch, seq, t, data in _messages()]
    assert got == want
    assert {name for name in (m.name for m in reader.iter_metadata())} == {"run", "mid"}
    in_time_order = [m.log_time for _, _, m in make_reader(io.BytesIO(buf.getvalue())).iter_messages()]
    assert in_time_order == sorted(t for _, _, t, _ in _messages())


def test_summary_statistics_and_indexes_match_the_librarys_writer() -> None:
    ours, theirs = io.BytesIO(), io.BytesIO()
    _write_ours(ours, "zstd")
    _write_library(theirs)
    a = make_reader(io.BytesIO(ours.getvalue())).get_summary()
    b = make_reader(io.BytesIO(theirs.getvalue())).get_summary()
    assert a is not None and b is not None and a.statistics is not None and b.statistics is not None
    for field in (
        "message_count",
        "schema_count",
        "channel_count",
        "metadata_count",
        "attachment_count",
        "message_start_time",
        "message_end_time",
    ):
        assert getattr(a.statistics, field) == getattr(b.statistics, field), field
    assert dict(a.statistics.channel_message_counts) == dict(b.statistics.channel_message_counts)
    assert {k: (c.topic, c.schema_id, c.message_encoding) for k, c in a.channels.items()} == {
        k: (c.topic, c.schema_id, c.message_encoding) for k, c in b.channels.items()
    }
    assert {k: (s.name, s.encoding, s.data) for k, s in a.schemas.items()} == {
        k: (s.name, s.encoding, s.data) for k, s in b.schemas.items()
    }
    assert a.statistics.chunk_count == len(a.chunk_indexes) > 1
    assert sorted(i.name for i in a.metadata_indexes) == ["mid", "run"]


def test_every_chunk_crc_and_message_index_entry_is_right() -> None:
    buf = io.BytesIO()
    _write_ours(buf, "zstd")
    data = buf.getvalue()
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    entries = 0
    for ci in summary.chunk_indexes:
        chunk_stream = ReadDataStream(
            io.BytesIO(data[ci.chunk_start_offset + 9 : ci.chunk_start_offset + ci.chunk_length])
        )
        start, end = chunk_stream.read8(), chunk_stream.read8()
        size, crc = chunk_stream.read8(), chunk_stream.read4()
        assert (start, end) == (ci.message_start_time, ci.message_end_time)
        assert chunk_stream.read_prefixed_string() == "zstd"
        raw = zstandard.decompress(chunk_stream.read(chunk_stream.read8()), max_output_size=size)
        assert len(raw) == size == ci.uncompressed_size and zlib.crc32(raw) == crc
        assert ci.message_index_length == sum(
            9 + int.from_bytes(data[off + 1 : off + 9], "little") for off in ci.message_index_offsets.values()
        )
        for channel_id, offset in ci.message_index_offsets.items():
            assert data[offset] == 0x07
            index = MessageIndex.read(ReadDataStream(io.BytesIO(data[offset + 9 :])))
            assert index.channel_id == channel_id and index.records
            for log_time, msg_offset in index.records:
                assert raw[msg_offset] == 0x05
                length = int.from_bytes(raw[msg_offset + 1 : msg_offset + 9], "little")
                msg = Message.read(ReadDataStream(io.BytesIO(raw[msg_offset + 9 :])), length)
                assert (msg.channel_id, msg.log_time) == (channel_id, log_time)
                entries += 1
    assert entries == len(_messages())


def test_stream_reader_validates_the_whole_file_and_a_cut_file_reads_to_its_last_chunk(
    tmp_path: Path,
) -> None:
    buf = io.BytesIO()
    _write_ours(buf, "zstd")
    data = buf.getvalue()
    records = list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    assert sum(isinstance(r, Message) for r in records) == len(_messages())
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    run = read_run(cut)  # topics are not run-log topics: nothing decoded, but it must stop cleanly
    assert run.truncated and run.metadata["run"] == {"a": "1"}


def test_unknown_compression_is_refused() -> None:
    with pytest.raises(ValueError, match="compression"):
        McapFile(io.BytesIO(), chunk_size=1024, compression="brotli")
