"""A crash-tolerant MCAP writer for JSON channels and raw byte channels.

Used by the companion's session log and by the emulator's truth log. Callers never wait on
the disk: every write is a ``deque.append`` of a small tuple; a writer thread drains the queue,
serialises JSON (``allow_nan=False``, NaN and infinities become ``null``), and feeds the
``mcap`` writer. If the queue ever holds ``queue_limit`` items, new writes are dropped and
counted (:meth:`McapJsonWriter.dropped`), never blocked; a finished file holds the counts in
a ``dropped`` metadata record.

Crash policy: chunks of ``chunk_size`` bytes (128 KiB by default), a ``flush()`` (which closes
the open chunk and hands it to the OS) about every ``flush_period_s`` (1 s) and an ``os.fsync``
every ``fsync_period_s`` (5 s). A process killed outright loses at most the last flush period;
a power loss at most the last fsync period. The front-to-back reader of ``companion review``
recovers everything before that.

Times are integer nanoseconds; the log time is the host clock (``time.time_ns``) when the
caller handed the message over, unless the caller passes its own.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import logging
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, Self

from mcap.writer import CompressionType, Writer

from companion.errors import LogError

_LOG = logging.getLogger(__name__)

JSON_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

_OP_JSON, _OP_RAW, _OP_SCHEMA, _OP_META, _OP_BUILD = 0, 1, 2, 3, 4
# A list longer than this is encoded this many items at a time by :func:`dumps_json_in_parts`:
# about 0.1-0.3 ms of the C encoder each (a plan's 1224 x 3 positions: 1.7 ms in one call)
PART_ITEMS = 256


def sanitize_json(value: Any) -> Any:
    """A copy of ``value`` with every non-finite float replaced by ``None`` (JSON null)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: sanitize_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [sanitize_json(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return sanitize_json(value.tolist())
    return value


def dumps_json(message: Any) -> bytes:
    """Compact JSON bytes; NaN and infinities become ``null`` (JSON has no NaN)."""
    try:
        return json.dumps(message, allow_nan=False, separators=(",", ":")).encode()
    except (ValueError, TypeError):
        return json.dumps(sanitize_json(message), allow_nan=False,
                          separators=(",", ":")).encode()


def _parts(value: Any) -> Iterator[str]:
    """The compact JSON text of ``value`` in pieces: a dict member by member, a long list
    ``PART_ITEMS`` items at a time, everything else in one ``json.dumps``. Joined, the
    pieces are ``json.dumps(value, allow_nan=False, separators=(",", ":"))``."""
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        yield "{"
        for i, (k, v) in enumerate(value.items()):
            yield ("," if i else "") + json.dumps(k) + ":"
            yield from _parts(v)
        yield "}"
    elif isinstance(value, list) and len(value) > PART_ITEMS:
        yield "["
        for a in range(0, len(value), PART_ITEMS):
            text = json.dumps(value[a:a + PART_ITEMS], allow_nan=False, separators=(",", ":"))
            yield ("," if a else "") + text[1:-1]
        yield "]"
    else:
        yield json.dumps(value, allow_nan=False, separators=(",", ":"))


def dumps_json_in_parts(message: Any) -> bytes:
    """:func:`dumps_json`, the same bytes, encoded in pieces with the interpreter handed to
    the other threads between them. ``json.dumps`` keeps it for the whole of one call: a
    plan's trajectory took 8 ms in one, and at 20x the daemon's loop, which has a setpoint
    due every 5 ms, waited for it."""
    try:
        out = []
        for piece in _parts(message):
            out.append(piece)
            time.sleep(0)
        return "".join(out).encode()
    except (ValueError, TypeError):
        return dumps_json(message)


# the metadata record a finished file holds when messages were dropped: topic -> count
DROPPED_METADATA = "dropped"


class McapJsonWriter:
    """One MCAP file written by a background thread; see the module docstring.

    Channels are registered with :meth:`register_json` / :meth:`register_raw`, which return a
    handle for :meth:`write_json` / :meth:`write_raw`. All methods are safe to call from any
    thread; none of the write methods touches the disk.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = 128 * 1024,
        flush_period_s: float = 1.0,
        fsync_period_s: float = 5.0,
        queue_limit: int = 200_000,
        profile: str = "",
        compression: CompressionType = CompressionType.ZSTD,
        exclusive: bool = False,
    ) -> None:
        self.path = Path(path)
        try:
            self._file = self.path.open("xb" if exclusive else "wb")
        except FileExistsError:
            raise  # exclusive, and the file exists: the caller picks another name
        except OSError as exc:
            raise LogError(f"{self.path}: cannot create the log ({exc.strerror or exc})") from exc
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile=profile, library="idvd-companion")
        self._flush_period_s = flush_period_s
        self._fsync_period_s = fsync_period_s
        self._queue_limit = queue_limit
        self._queue: deque[tuple[Any, ...]] = deque()
        self._lock = threading.Lock()
        self._topics: list[str] = []
        self._handles: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: list[int] = []  # writer thread only: handle -> mcap channel id
        self._written: list[int] = []  # writer thread only, read as a snapshot
        self._seq: list[int] = []  # writer thread only: next sequence per handle
        self._dropped: list[int] = []
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._finished = False
        self._thread = threading.Thread(target=self._run, name=f"mcap-writer:{self.path.name}",
                                        daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ registration
    def register_json(self, topic: str, schema_name: str, schema: Mapping[str, Any]) -> int:
        """A JSON channel (message encoding ``json``, schema encoding ``jsonschema``)."""
        return self._register(topic, JSON_ENCODING, schema_name,
                              json.dumps(schema, separators=(",", ":")).encode())

    def register_raw(self, topic: str, message_encoding: str = "mavlink") -> int:
        """A channel of raw bytes without a schema, e.g. MAVLink frames as received."""
        return self._register(topic, message_encoding, "", b"")

    def _register(self, topic: str, encoding: str, schema_name: str, schema: bytes) -> int:
        with self._lock:
            if topic in self._handles:
                return self._handles[topic]
            handle = len(self._topics)
            self._topics.append(topic)
            self._handles[topic] = handle
            self._written.append(0)
            self._dropped.append(0)
            # registration always enters the queue, whatever its length
            self._queue.append((_OP_SCHEMA, handle, topic, encoding, schema_name, schema))
            return handle

    def handle(self, topic: str) -> int | None:
        """The handle of a registered topic, or None."""
        return self._handles.get(topic)

    # ------------------------------------------------------------------ writes
    def write_json(self, handle: int, message: Any, log_time_ns: int | None = None) -> None:
        """Queue a JSON message (a dict the caller no longer mutates)."""
        if len(self._queue) >= self._queue_limit or self._finished:
            self._dropped[handle] += 1
            return
        self._queue.append((_OP_JSON, handle, message,
                            time.time_ns() if log_time_ns is None else log_time_ns))

    def write_json_built(self, handle: int, build: Callable[[], Any],
                         log_time_ns: int | None = None) -> None:
        """Queue a large JSON message that the writer thread builds (``build()``, from data
        the caller no longer mutates) and encodes in pieces (:func:`dumps_json_in_parts`):
        neither holds up the caller's thread for long."""
        if len(self._queue) >= self._queue_limit or self._finished:
            self._dropped[handle] += 1
            return
        self._queue.append((_OP_BUILD, handle, build,
                            time.time_ns() if log_time_ns is None else log_time_ns))

    def write_raw(self, handle: int, data: bytes, log_time_ns: int | None = None) -> None:
        """Queue raw bytes, written unchanged."""
        if len(self._queue) >= self._queue_limit or self._finished:
            self._dropped[handle] += 1
            return
        self._queue.append((_OP_RAW, handle, bytes(data),
                            time.time_ns() if log_time_ns is None else log_time_ns))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Queue a metadata record (string keys and values)."""
        self._queue.append((_OP_META, name, {str(k): str(v) for k, v in data.items()}))

    # ------------------------------------------------------------------ state
    def counters(self) -> dict[str, int]:
        """Messages written to the file so far, per topic."""
        with self._lock:
            return dict(zip(self._topics, list(self._written), strict=True))

    def dropped(self) -> dict[str, int]:
        """Messages dropped because the queue was full (or after finish), per topic."""
        with self._lock:
            return {t: n for t, n in zip(self._topics, list(self._dropped), strict=True) if n}

    @property
    def error(self) -> BaseException | None:
        """The write error that stopped the writer thread, if any."""
        return self._error

    def finish(self) -> None:
        """Drain the queue, write the summary and close the file. Idempotent."""
        if self._finished:
            return
        self._finished = True
        self._stop.set()
        self._thread.join()
        lost = self.dropped()
        if self._error is None:
            try:
                if lost:  # in the file too, for whoever reads it: a log with gaps says so
                    self._writer.add_metadata(DROPPED_METADATA,
                                              {t: str(n) for t, n in lost.items()})
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            except (OSError, ValueError) as exc:
                self._error = exc
                _LOG.error("%s: cannot finish the log: %s", self.path, exc)
        try:
            self._file.close()  # flushes what is buffered: a full disk fails here too
        except OSError as exc:
            self._error = self._error or exc
            _LOG.error("%s: cannot close the log: %s", self.path, exc)
        if self._error is not None:
            self._remove_if_empty()
        if lost:
            _LOG.warning("%s: %d messages dropped (queue full)", self.path, sum(lost.values()))

    def _remove_if_empty(self) -> None:
        """A log that failed before a byte reached the disk (a full disk from the start) is
        an empty file no reader can open: removed, the error already said."""
        with contextlib.suppress(OSError):
            if self.path.stat().st_size == 0:
                self.path.unlink()
                _LOG.error("%s: removed: nothing could be written", self.path)

    def __enter__(self) -> McapJsonWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()

    # ------------------------------------------------------------------ writer thread
    def _run(self) -> None:
        next_flush = time.monotonic() + self._flush_period_s
        next_fsync = time.monotonic() + self._fsync_period_s
        while True:
            stopping = self._stop.is_set()
            try:
                self._drain()
                now = time.monotonic()
                if now >= next_flush or stopping:
                    self._writer.flush()
                    next_flush = now + self._flush_period_s
                if now >= next_fsync:
                    os.fsync(self._file.fileno())
                    next_fsync = now + self._fsync_period_s
            except Exception as exc:  # disk full, closed file: stop writing, keep the caller alive
                self._error = exc
                _LOG.error("%s: log writing stopped: %s", self.path, exc)
                self._queue.clear()
                return
            if stopping:
                return
            self._stop.wait(0.02)

    def _drain(self) -> None:
        q, w = self._queue, self._writer
        written = self._written
        chan = self._channel_ids
        seq = self._seq
        while q:
            item = q.popleft()
            op = item[0]
            if op in (_OP_JSON, _OP_RAW, _OP_BUILD):
                h = item[1]
                if op == _OP_JSON:
                    data = dumps_json(item[2])
                elif op == _OP_BUILD:
                    try:
                        message = item[2]()
                    except Exception:  # a builder's bug costs its message, not the log
                        _LOG.exception("%s: %s: message not built", self.path, self._topics[h])
                        self._dropped[h] += 1
                        continue
                    data = dumps_json_in_parts(message)
                else:
                    data = item[2]
                s = seq[h]
                seq[h] = s + 1
                w.add_message(chan[h], log_time=item[3], data=data, publish_time=item[3],
                              sequence=s)
                written[h] += 1
            elif op == _OP_SCHEMA:
                _, h, topic, encoding, schema_name, schema = item
                schema_id = 0
                if schema_name:
                    schema_id = self._schema_ids.get(schema_name, 0)
                    if not schema_id:
                        schema_id = w.register_schema(schema_name, SCHEMA_ENCODING, schema)
                        self._schema_ids[schema_name] = schema_id
                chan.append(w.register_channel(topic, encoding, schema_id))
                seq.append(0)
            else:
                w.add_metadata(item[1], item[2])


class JsonLogFile:
    """A log of JSON topics written through one :class:`McapJsonWriter`, finished on
    :meth:`close` and, failing that, at interpreter exit. ``topics`` maps each topic to
    its schema name and a builder of its JSON Schema; handles are in ``self._h``."""

    def __init__(self, writer: McapJsonWriter,
                 topics: Mapping[str, tuple[str, Callable[[], dict[str, Any]]]]) -> None:
        self._w = writer
        self._h = {t: writer.register_json(t, name, build()) for t, (name, build)
                   in topics.items()}
        self._closed = False
        atexit.register(self.close)

    @property
    def path(self) -> Path:
        return self._w.path

    def counters(self) -> dict[str, int]:
        """Messages written so far, per topic (all of them after :meth:`close`)."""
        return self._w.counters()

    def dropped(self) -> dict[str, int]:
        """Messages dropped because the writer fell behind, per topic (normally empty)."""
        return self._w.dropped()

    @property
    def error(self) -> BaseException | None:
        """What stopped the writing (a full disk, say), or None."""
        return self._w.error

    def close(self) -> None:
        """Finish the file (summary and footer). Idempotent."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        self._w.finish()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

