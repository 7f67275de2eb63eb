"""Open a session (or truth) log, closed cleanly or not, into per-topic arrays.

One front-to-back scan serves both cases: the file's records are read in order (chunks
decompressed here and their message records parsed with ``struct``, index records skipped,
which is several times faster than building a record object per message). A clean file
ends with its footer and its summary, read first: its schemas and channels let the messages
of every intact chunk be read even when the chunk that declared them is damaged, and its
per-channel counts say how many messages a damaged chunk took. A file whose writer died ends
inside a record or without a footer: everything read before the cut is kept and
:attr:`Recording.banner` says so.
"""

from __future__ import annotations

import datetime as dt
import io
import json
import logging
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Header, Metadata, Schema
from mcap.summary import Summary

from companion.errors import LogError
from companion.mcap_json import DROPPED_METADATA

_LOG = logging.getLogger(__name__)

_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_METADATA = 0x06, 0x0C
_SKIPPED = {0x07, 0x08, 0x09, 0x0A, 0x0B, 0x0D, 0x0E, 0x0F}  # indexes, attachments, summary
_RECORD_HEAD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, name length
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
    counts: dict[str, int]  # messages read per topic, kept or not
    start_ns: int  # first and last log time read (0 when there are no messages)
    end_ns: int
    summary_counts: dict[str, int] = field(default_factory=dict)  # from the summary, if clean
    damaged_chunks: int = 0  # chunks skipped whole: their data failed its checksum or codec
    unreadable: int = 0  # messages on a channel no intact chunk nor a summary declares

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def banner(self) -> str:
        """Empty for a clean, undamaged file, else what was lost: the 'not closed cleanly'
        line, the damaged chunks skipped (with the messages lost, which a clean file's summary
        counts), the messages whose channel only a damaged chunk declared (a file cut
        before its summary) and the messages its writer dropped (its ``dropped`` record)."""
        parts = []
        if not self.clean:
            end = utc_text(self.end_ns) if self.message_count else "the start"
            parts.append(f"not closed cleanly: {self.message_count} messages recovered up to "
                         f"{end}")
        elif self.damaged_chunks:
            parts.append("closed cleanly")
        if self.damaged_chunks:
            lost = (f"{sum(self.summary_counts.values()) - self.message_count} messages"
                    if self.clean else "their messages")
            parts.append(f"{self.damaged_chunks} damaged chunk(s) skipped, {lost} lost")
        if self.unreadable:
            parts.append(f"{self.unreadable} messages unreadable, their channels declared in "
                         "no intact record")
        elif self.damaged_chunks:
            parts.append("the rest read")
        dropped = self.metadata.get(DROPPED_METADATA, {})
        if dropped:
            topics = ", ".join(f"{t} {n}" for t, n in sorted(dropped.items()))
            total = sum(int(n) for n in dropped.values() if n.isdigit())
            parts.append(f"the writer dropped {total} messages, its queue full ({topics})")
        return "; ".join(parts)

    def count(self, topic: str) -> int:
        return self.counts.get(topic, 0)

    def json(self, topic: str) -> list[dict[str, Any]]:
        """The decoded JSON messages of a topic (empty if absent). LogError when the
        channel's messages are not JSON objects: another writer's topic of the same name
        (Foxglove's own ``/log`` in protobuf, say), not this companion's."""
        m = self.messages.get(topic)
        if m is None:
            return []
        info = self.channels.get(topic)
        if info is not None and info.message_encoding != "json":
            raise LogError(f"{topic}: message encoding {info.message_encoding!r}, not json: "
                           "not this companion's topic")
        loads = json.loads
        try:
            out = [loads(d) for d in m.data]
        except (ValueError, UnicodeDecodeError) as exc:  # JSONDecodeError is a ValueError
            raise LogError(f"{topic}: a message is not JSON ({exc})") from exc
        if not all(isinstance(x, dict) for x in out):
            raise LogError(f"{topic}: a message is not a JSON object")
        return out

    def raw(self, topic: str) -> TopicMessages:
        return self.messages.get(topic) or TopicMessages(np.zeros(0, np.int64), [])


class _Scan:
    """Mutable accumulator of one scan (local to :func:`open_recording`)."""

    def __init__(self, topics: set[str] | None, summary: Summary | None) -> None:
        self.topics = topics
        # the summary repeats every schema and channel: those a damaged chunk declared are
        # taken from it (the chunks' own, checksummed, come first)
        self.spare_schemas = summary.schemas if summary else {}
        self.spare_channels = summary.channels if summary else {}
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.wanted: dict[int, tuple[list[int], list[bytes]]] = {}
        self.by_topic: dict[str, tuple[list[int], list[bytes]]] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.counts: dict[int, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.damaged_chunks = 0
        self.unreadable = 0

    def span(self, start_ns: int, end_ns: int) -> None:
        self.start_ns = start_ns if self.start_ns is None else min(self.start_ns, start_ns)
        self.end_ns = end_ns if self.end_ns is None else max(self.end_ns, end_ns)

    def schema(self, s: Schema) -> None:
        self.schemas[s.id] = s

    def channel(self, c: Channel) -> None:
        if c.id in self.channels:
            return
        s = self.schemas.get(c.schema_id) or self.spare_schemas.get(c.schema_id)
        info = ChannelInfo(c.topic, c.message_encoding, s.name if s else "",
                           s.encoding if s else "", bytes(s.data) if s else b"")
        self.channels[c.id] = info
        self.counts[c.id] = 0
        if self.topics is None or c.topic in self.topics:
            slot = self.by_topic.setdefault(c.topic, ([], []))
            self.wanted[c.id] = slot

    def known(self, cid: int) -> bool:
        """Whether a message's channel, not declared so far, is in the summary (then it is
        declared here); a message on an unknown channel is counted as unreadable."""
        c = self.spare_channels.get(cid)
        if c is None:
            self.unreadable += 1
            return False
        self.channel(c)
        return True

    def chunk(self, data: bytes) -> None:
        pos, end = 0, len(data)
        head, msg_head = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
        wanted, counts = self.wanted, self.counts
        while pos < end:
            op, length = head(data, pos)
            body = pos + 9
            pos = body + length
            if op == _OP_MESSAGE:
                cid, _seq, log_time, _pub = msg_head(data, body)
                if cid not in counts and not self.known(cid):  # declared in a damaged chunk
                    continue
                counts[cid] += 1
                slot = wanted.get(cid)
                if slot is not None:
                    slot[0].append(log_time)
                    slot[1].append(data[body + 22:pos])
            elif op == _OP_SCHEMA:
                self.schema(Schema.read(ReadDataStream(io.BytesIO(data[body:pos]))))
            elif op == _OP_CHANNEL:
                self.channel(Channel.read(ReadDataStream(io.BytesIO(data[body:pos]))))

    def message(self, body: bytes) -> None:
        """A Message record outside chunks (an unchunked file)."""
        cid, _seq, log_time, _pub = _MESSAGE_HEAD.unpack_from(body, 0)
        if cid not in self.counts and not self.known(cid):
            return
        self.counts[cid] += 1
        self.span(log_time, log_time)
        slot = self.wanted.get(cid)
        if slot is not None:
            slot[0].append(log_time)
            slot[1].append(body[22:])


def _finish_topic(times: list[int], data: list[bytes]) -> TopicMessages:
    t = np.asarray(times, dtype=np.int64)
    if t.size > 1 and np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        t = t[order]
        data = [data[i] for i in order]
    return TopicMessages(t, data)


class _CutError(Exception):
    """The file ends inside a record (a writer that died)."""


class _DamagedChunkError(Exception):
    """A whole chunk record whose data does not decompress or fails its checksum."""


def _read_exact(f: Any, n: int, where: str) -> bytes:
    data = f.read(n)
    if len(data) != n:
        raise _CutError(f"file ends inside {where} (wanted {n} bytes, got {len(data)})")
    return data


def _chunk_payload(body: bytes, scan: _Scan) -> bytes:
    """Decompressed records of a Chunk record body (its time span goes to ``scan``)."""
    start, end, size, crc, name_len = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    compression = body[pos:pos + name_len].decode()
    pos += name_len
    (data_len,) = struct.unpack_from("<Q", body, pos)
    data = body[pos + 8:pos + 8 + data_len]
    if len(data) != data_len:
        raise _CutError("chunk shorter than declared")
    try:
        if compression == "zstd":
            out = _zstd().decompress(data, max_output_size=size)
        elif compression == "lz4":
            import lz4.frame  # noqa: PLC0415 (a dependency of mcap)

            out = lz4.frame.decompress(data)
        elif compression == "":
            out = data
        else:
            raise LogError(f"unsupported chunk compression {compression!r}")
    except LogError:
        raise
    except Exception as exc:  # the codec's own error types
        raise _DamagedChunkError(f"{type(exc).__name__}: {exc}") from exc
    if len(out) != size or (crc and zlib.crc32(out) != crc):
        raise _DamagedChunkError("checksum or size mismatch")
    scan.span(start, end)
    return out


def _zstd() -> Any:
    import zstandard  # noqa: PLC0415 (a dependency of mcap)

    return zstandard.ZstdDecompressor()


def _stream(body: bytes) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(body))


def _scan_file(f: Any, scan: _Scan) -> tuple[bool, str, str]:
    """Read records front to back; returns (footer reached, error, profile)."""
    profile = ""
    f.seek(len(MAGIC))
    try:
        while True:
            head = f.read(9)
            if not head:
                return False, "file ends without a footer", profile
            if len(head) != 9:
                raise _CutError("file ends inside a record header")
            op, length = _RECORD_HEAD.unpack(head)
            if op in _SKIPPED:
                if len(f.read(length)) != length:  # a seek would not notice the end
                    raise _CutError("file ends inside an index record")
                continue
            body = _read_exact(f, length, f"record 0x{op:02x}")
            if op == _OP_CHUNK:
                try:
                    payload = _chunk_payload(body, scan)
                except _DamagedChunkError as exc:  # its length is known: skip it, read on
                    _LOG.warning("damaged chunk skipped (%s)", exc)
                    scan.damaged_chunks += 1
                    continue
                scan.chunk(payload)
            elif op == _OP_MESSAGE:
                scan.message(body)
            elif op == _OP_SCHEMA:
                scan.schema(Schema.read(_stream(body)))
            elif op == _OP_CHANNEL:
                scan.channel(Channel.read(_stream(body)))
            elif op == _OP_METADATA:
                m = Metadata.read(_stream(body))
                scan.metadata[m.name] = dict(m.metadata)
            elif op == _OP_HEADER:
                profile = str(Header.read(_stream(body)).profile)
            elif op == _OP_FOOTER:
                return True, "", profile
    except _CutError as exc:
        return False, str(exc), profile
    except Exception as exc:  # the cut of a killed writer: any parse error; keep the rest
        return False, f"a record does not parse: {exc}", profile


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
        summary = _summary(f)
        scan = _Scan(topics, summary)
        clean, error, profile = _scan_file(f, scan)
        for c in scan.spare_channels.values():  # those whose messages were all lost
            scan.channel(c)
        summary_counts: dict[str, int] = {}
        if clean:
            summary_counts = _summary_counts(summary)
            clean = bool(summary_counts) or not scan.channels
    return Recording(
        path=str(p), clean=clean, error=error, profile=profile,
        channels={c.topic: c for c in scan.channels.values()},
        messages={t: _finish_topic(*slot) for t, slot in scan.by_topic.items()},
        metadata=scan.metadata,
        counts={c.topic: scan.counts[cid] for cid, c in scan.channels.items()},
        start_ns=scan.start_ns or 0, end_ns=scan.end_ns or 0, summary_counts=summary_counts,
        damaged_chunks=scan.damaged_chunks, unreadable=scan.unreadable)


def _summary(f: Any) -> Summary | None:
    """The summary section of a finished file (one ending with the magic), else None."""
    f.seek(-len(MAGIC), io.SEEK_END)
    if f.read(len(MAGIC)) != MAGIC:
        return None
    try:
        f.seek(0)
        return make_reader(f).get_summary()
    except (McapError, struct.error, ValueError, OSError) as exc:
        _LOG.warning("summary unreadable (%s: %s)", type(exc).__name__, exc)
        return None


def _summary_counts(summary: Summary | None) -> dict[str, int]:
    if summary is None or summary.statistics is None:
        return {}
    counts = summary.statistics.channel_message_counts
    return {c.topic: int(counts.get(cid, 0)) for cid, c in summary.channels.items()}
