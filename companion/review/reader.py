"""Open a session (or truth) log, closed cleanly or not, into per-topic arrays.

One front-to-back scan serves both cases: the file's records are read in order (chunks
decompressed here and their message records parsed with ``struct``, which is several times
faster than building a record object per message). A clean file ends with its footer and its
summary is read for the per-channel counts; a file whose writer died raises somewhere in the
last chunk: everything read before the cut is kept and :attr:`Recording.banner` says so.
"""

from __future__ import annotations

import datetime as dt
import io
import json
import logging
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from companion.errors import LogError

_LOG = logging.getLogger(__name__)

_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
MAGIC = b"\x89MCAP0\r\n"


def utc_text(ns: int) -> str:
    """ISO-8601 UTC text of a host-clock time in nanoseconds, to the millisecond."""
    t = dt.datetime.fromtimestamp(ns / 1e9, dt.UTC)
    return t.isoformat(timespec="milliseconds").replace("+00:00", "Z")


@dataclass(frozen=True, slots=True)
class ChannelInfo:
    """A channel as the file declares it (``schema_name`` empty for raw channels)."""

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes


@dataclass(frozen=True, slots=True)
class TopicMessages:
    """Messages of one topic in log-time order: ``log_time_ns`` shape (N,), ``data`` N bytes."""

    log_time_ns: np.ndarray
    data: list[bytes]

    def __len__(self) -> int:
        return len(self.data)


@dataclass(frozen=True, slots=True)
class Recording:
    """Everything recovered from one log file."""

    path: str
    clean: bool
    error: str  # why the scan stopped early; empty when clean
    profile: str
    channels: dict[str, ChannelInfo]
    messages: dict[str, TopicMessages]
    metadata: dict[str, dict[str, str]]
    summary_counts: dict[str, int] = field(default_factory=dict)  # from the summary, if clean

    @property
    def message_count(self) -> int:
        return sum(len(m) for m in self.messages.values())

    @property
    def start_ns(self) -> int:
        firsts = [int(m.log_time_ns[0]) for m in self.messages.values() if len(m)]
        return min(firsts) if firsts else 0

    @property
    def end_ns(self) -> int:
        lasts = [int(m.log_time_ns[-1]) for m in self.messages.values() if len(m)]
        return max(lasts) if lasts else 0

    @property
    def banner(self) -> str:
        """Empty for a clean file, else the 'not closed cleanly' line."""
        if self.clean:
            return ""
        end = utc_text(self.end_ns) if self.message_count else "the start"
        return (f"not closed cleanly: {self.message_count} messages recovered up to {end}")

    def count(self, topic: str) -> int:
        m = self.messages.get(topic)
        return len(m) if m is not None else 0

    def json(self, topic: str) -> list[dict[str, Any]]:
        """The decoded JSON messages of a topic (empty if absent)."""
        m = self.messages.get(topic)
        if m is None:
            return []
        loads = json.loads
        return [loads(d) for d in m.data]

    def raw(self, topic: str) -> TopicMessages:
        return self.messages.get(topic) or TopicMessages(np.zeros(0, np.int64), [])


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        import zstandard  # noqa: PLC0415 (a dependency of mcap)

        return zstandard.ZstdDecompressor().decompress(chunk.data,
                                                       max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame  # noqa: PLC0415 (a dependency of mcap)

        return lz4.frame.decompress(chunk.data)
    if chunk.compression == "":
        return chunk.data
    raise LogError(f"unsupported chunk compression {chunk.compression!r}")


class _Scan:
    """Mutable accumulator of one scan (local to :func:`open_recording`)."""

    def __init__(self, topics: set[str] | None) -> None:
        self.topics = topics
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.wanted: dict[int, tuple[list[int], list[bytes]]] = {}
        self.by_topic: dict[str, tuple[list[int], list[bytes]]] = {}
        self.metadata: dict[str, dict[str, str]] = {}

    def schema(self, s: Schema) -> None:
        self.schemas[s.id] = s

    def channel(self, c: Channel) -> None:
        if c.id in self.channels:
            return
        s = self.schemas.get(c.schema_id)
        info = ChannelInfo(c.topic, c.message_encoding, s.name if s else "",
                           s.encoding if s else "", bytes(s.data) if s else b"")
        self.channels[c.id] = info
        if self.topics is None or c.topic in self.topics:
            slot = self.by_topic.setdefault(c.topic, ([], []))
            self.wanted[c.id] = slot

    def chunk(self, data: bytes) -> None:
        pos, end = 0, len(data)
        head, msg_head = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
        wanted = self.wanted
        while pos < end:
            op, length = head(data, pos)
            body = pos + 9
            pos = body + length
            if op == _OP_MESSAGE:
                cid, _seq, log_time, _pub = msg_head(data, body)
                slot = wanted.get(cid)
                if slot is not None:
                    slot[0].append(log_time)
                    slot[1].append(data[body + 22:pos])
            elif op == _OP_SCHEMA:
                self.schema(Schema.read(ReadDataStream(io.BytesIO(data[body:pos]))))
            elif op == _OP_CHANNEL:
                self.channel(Channel.read(ReadDataStream(io.BytesIO(data[body:pos]))))

    def message(self, m: Message) -> None:
        slot = self.wanted.get(m.channel_id)
        if slot is not None:
            slot[0].append(m.log_time)
            slot[1].append(bytes(m.data))


def _finish_topic(times: list[int], data: list[bytes]) -> TopicMessages:
    t = np.asarray(times, dtype=np.int64)
    if t.size > 1 and np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        t = t[order]
        data = [data[i] for i in order]
    return TopicMessages(t, data)


def open_recording(path: str | Path, topics: set[str] | None = None) -> Recording:
    """Read a log; ``topics`` limits which topics' payloads are kept (all when None).

    Raises :class:`LogError` (one line) if the file is missing or not an MCAP file at all.
    """
    p = Path(path)
    try:
        f = p.open("rb")
    except OSError as exc:
        raise LogError(f"{p}: cannot open the log ({exc.strerror or exc})") from exc
    with f:
        if f.read(len(MAGIC)) != MAGIC:
            raise LogError(f"{p}: not an MCAP file")
        f.seek(0)
        scan = _Scan(topics)
        clean, error, profile = False, "", ""
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    scan.chunk(_decompress(record))
                elif isinstance(record, Message):
                    scan.message(record)
                elif isinstance(record, Schema):
                    scan.schema(record)
                elif isinstance(record, Channel):
                    scan.channel(record)
                elif isinstance(record, Metadata):
                    scan.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    clean = True
                elif hasattr(record, "profile"):
                    profile = str(record.profile)
        except Exception as exc:  # the cut of a killed writer: any parse error; keep the rest
            error = f"{type(exc).__name__}: {exc}"
            clean = False
        summary_counts: dict[str, int] = {}
        if clean:
            f.seek(0)
            summary_counts = _summary_counts(f)
            clean = bool(summary_counts) or not scan.channels
    return Recording(
        path=str(p), clean=clean, error=error, profile=profile,
        channels={c.topic: c for c in scan.channels.values()},
        messages={t: _finish_topic(*slot) for t, slot in scan.by_topic.items()},
        metadata=scan.metadata, summary_counts=summary_counts)


def _summary_counts(f: Any) -> dict[str, int]:
    try:
        summary = make_reader(f).get_summary()
    except (McapError, struct.error, ValueError, OSError) as exc:
        _LOG.warning("summary unreadable: %s", exc)
        return {}
    if summary is None or summary.statistics is None:
        return {}
    counts = summary.statistics.channel_message_counts
    return {c.topic: int(counts.get(cid, 0)) for cid, c in summary.channels.items()}
