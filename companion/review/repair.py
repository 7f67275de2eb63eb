"""``--repair``: rewrite what a log holds (all of it, or what survived a crash) into a new,
cleanly finished MCAP file with a summary, so every reader opens it."""

from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

import numpy as np
from mcap.writer import Writer

from companion.atomic_write import atomic_output, same_file
from companion.errors import LogError
from companion.review.reader import Recording


def repair(rec: Recording, out_file: str | Path, chunk_size: int = 1024 * 1024) -> int:
    """Stream the recording's schemas, channels, metadata and messages (in log-time order)
    into ``out_file`` and finish it; returns the number of messages written."""
    out = Path(out_file)
    if sum(len(rec.raw(t)) for t in rec.channels) != rec.message_count:
        raise LogError(f"{rec.path}: opened with a topic filter; open every topic to repair")
    if same_file(out, rec.path):
        raise LogError(f"{out}: the repaired file must not overwrite the log being read")
    try:
        with atomic_output(out) as f:
            return _write(rec, f, chunk_size)
    except OSError as exc:
        raise LogError(f"{out}: cannot write ({exc.strerror or exc})") from exc


def _write(rec: Recording, f: BinaryIO, chunk_size: int) -> int:
    """The recording into the open binary file ``f``; the message count."""
    w = Writer(f, chunk_size=chunk_size)
    w.start(profile=rec.profile, library="idvd-companion repair")
    schema_ids: dict[str, int] = {}
    channel_ids: dict[str, int] = {}
    for topic, info in rec.channels.items():
        sid = 0
        if info.schema_name:
            sid = schema_ids.get(info.schema_name, 0)
            if not sid:
                sid = w.register_schema(info.schema_name, info.schema_encoding,
                                        info.schema_data)
                schema_ids[info.schema_name] = sid
        channel_ids[topic] = w.register_channel(topic, info.message_encoding, sid)
    for name, data in rec.metadata.items():
        w.add_metadata(name, data)
    topics = [t for t in rec.channels if rec.count(t)]
    times = [rec.raw(t).log_time_ns for t in topics]
    which = np.concatenate([np.full(len(x), i) for i, x in enumerate(times)]) \
        if topics else np.zeros(0, int)
    index = np.concatenate([np.arange(len(x)) for x in times]) if topics else which
    t_all = np.concatenate(times) if topics else np.zeros(0, np.int64)
    sequences = dict.fromkeys(topics, 0)
    for k in np.argsort(t_all, kind="stable").tolist():
        topic = topics[int(which[k])]
        log_time = int(t_all[k])
        w.add_message(channel_ids[topic], log_time=log_time,
                      data=rec.raw(topic).data[int(index[k])], publish_time=log_time,
                      sequence=sequences[topic])
        sequences[topic] += 1
    w.finish()
    return len(t_all)
