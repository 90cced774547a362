"""A chunked, indexed MCAP writer whose per-message cost is one ``struct.pack`` and two buffer appends.

Why not ``mcap.writer.Writer`` for the messages: its ``add_message`` builds a ``Message`` dataclass, writes it
field by field through a ``BytesIO`` and seeks back to patch the length, and keeps statistics per message —
about 5 µs of CPython per message, as much as all the JSON encoding, at ~7 messages per simulated ms. Here a
message is its fixed 31-byte head (opcode, length, channel, sequence, log and publish time) packed in one call
and appended with its payload to the open chunk's ``bytearray``; the message index is two list appends and the
statistics are summed per chunk. Everything rare (header, schemas, channels, metadata, chunks, the summary
section and footer) is written with ``mcap.records``, so those bytes are the library's own.

The file has what ``Writer`` writes with its defaults: chunks with their CRC, a message index per channel
after each chunk, and a summary with the schemas and channels repeated, statistics, chunk and metadata
indexes, summary offsets and the summary CRC. One difference, allowed by the spec: schema and channel records
go into the data section directly rather than into the open chunk (so they always precede the first chunk
holding a message of theirs, which the run log's stream reader relies on).
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array
from collections.abc import Callable, Mapping
from typing import IO

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_pack_message_head = struct.Struct("<BQHIQQ").pack
"""opcode, record length, channel_id, sequence, log_time, publish_time."""
_OP_MESSAGE = int(Opcode.MESSAGE)
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_INDEX_HEAD = struct.Struct("<BQHI")
"""Message Index: opcode, record length, channel_id, byte length of the (log_time, offset) array."""
_BIG_ENDIAN = sys.byteorder == "big"

COMPRESSIONS = ("zstd", "lz4", "none")
ZSTD_LEVEL = 1
"""zstd level 1: on run-log JSON it compresses about as well as the library's default level 3, and faster."""


def _compressor(compression: str) -> tuple[str, Callable[[bytes | bytearray], bytes]]:
    """The chunk's compression name (as MCAP spells it) and the function that compresses a chunk."""
    if compression == "zstd":
        import zstandard

        return "zstd", zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress
    if compression == "lz4":
        import lz4.frame

        return "lz4", lz4.frame.compress
    if compression == "none":
        return "", bytes
    raise ValueError(f"unknown MCAP compression {compression!r} (one of {', '.join(COMPRESSIONS)})")


class McapFile:
    """Writes one MCAP file to ``stream`` (binary, seekable ``tell``); not thread-safe (the writer thread owns it).

    ``add_message`` is the hot path; ``flush`` ends the open chunk and flushes the stream (crash safety);
    ``finish`` writes the summary and footer (the stream stays open).
    """

    def __init__(self, stream: IO[bytes], *, chunk_size: int, compression: str = "zstd") -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression, self._compress = _compressor(compression)
        self._records = RecordBuilder()
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}
        """channel id → [log_time, offset, log_time, offset, ...] of its messages in the open chunk."""
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._channel_counts: dict[int, int] = {}
        self._message_count = 0
        self._start_time = 0
        self._end_time = 0

    # ---- records ---------------------------------------------------------------------------------------
    def start(self, profile: str = "", library: str = "") -> None:
        self._stream.write(MAGIC)
        Header(profile=profile, library=library).write(self._records)
        self._write_records()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        schema.write(self._records)
        self._write_records()
        return schema.id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str] | None = None
    ) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=dict(metadata or {}),
        )
        self._channels.append(channel)
        channel.write(self._records)
        self._write_records()
        return channel.id

    def add_message(
        self, channel_id: int, sequence: int, log_time: int, publish_time: int, data: bytes
    ) -> None:
        """Append one message to the open chunk (ending the chunk once it reaches ``chunk_size`` bytes)."""
        chunk = self._chunk
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index.append(log_time)
        index.append(len(chunk))
        chunk += _pack_message_head(
            _OP_MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time, publish_time
        )
        chunk += data
        if len(chunk) >= self._chunk_size:
            self._end_chunk()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        offset = self._stream.tell()
        Metadata(name=name, metadata=dict(data)).write(self._records)
        length = self._write_records()
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    # ---- chunks ----------------------------------------------------------------------------------------
    def flush(self) -> None:
        """End the open chunk (if it has messages) and flush the stream: everything so far is on disk."""
        self._end_chunk()
        self._stream.flush()

    def _write_records(self) -> int:
        data = self._records.end()
        self._stream.write(data)
        return len(data)

    def _end_chunk(self) -> None:
        if not self._index:
            return
        raw = self._chunk
        index = self._index
        self._chunk = bytearray()
        self._index = {}
        start = min(min(times[0::2]) for times in index.values())
        end = max(max(times[0::2]) for times in index.values())
        compressed = self._compress(raw)
        chunk_offset = self._stream.tell()
        Chunk(
            compression=self._compression,
            data=compressed,
            message_start_time=start,
            message_end_time=end,
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        ).write(self._records)
        chunk_length = self._write_records()
        index_offset = chunk_offset + chunk_length
        offsets: dict[int, int] = {}
        parts: list[bytes] = []
        position = index_offset
        for channel_id, entries in index.items():
            pairs = array("Q", entries)
            if _BIG_ENDIAN:
                pairs.byteswap()
            body = pairs.tobytes()
            record = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(body), channel_id, len(body)) + body
            offsets[channel_id] = position
            position += len(record)
            parts.append(record)
            self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + len(entries) // 2
        self._stream.write(b"".join(parts))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_offset,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=position - index_offset,
                compression=self._compression,
                compressed_size=len(compressed),
                uncompressed_size=len(raw),
            )
        )
        self._start_time = start if not self._message_count else min(start, self._start_time)
        self._end_time = max(end, self._end_time)
        self._message_count += sum(len(entries) for entries in index.values()) // 2

    # ---- summary ---------------------------------------------------------------------------------------
    def finish(self) -> None:
        """End the open chunk, then write data end, the summary section, the footer and the closing magic."""
        self._end_chunk()
        DataEnd(data_section_crc=0).write(self._records)
        self._write_records()
        summary_start = self._stream.tell()
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(
            opcode: Opcode,
            records: list[Schema] | list[Channel] | list[Statistics] | list[ChunkIndex] | list[MetadataIndex],
        ) -> None:
            begin = builder.count
            for record in records:
                record.write(builder)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode, group_start=summary_start + begin, group_length=builder.count - begin
                )
            )

        statistics = Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=dict(sorted(self._channel_counts.items())),
            chunk_count=len(self._chunk_indexes),
            message_count=self._message_count,
            message_start_time=self._start_time,
            message_end_time=self._end_time,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [statistics])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc
        )
        self._stream.write(summary)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(
            self._records
        )
        self._write_records()
        self._stream.write(MAGIC)
        self._stream.flush()
