"""Exports of a recording: one CSV per topic, and a ``.tlog`` rebuilt from the raw frames.

CSV: the first column ``log_time_ns``; JSON messages flattened (nested keys joined by ``.``,
short numeric lists as ``key.0``, ``key.1`` ...; longer or nested lists as JSON text). The
plan's trajectory samples get their own file, ``plan_trajectory.csv``, one row per sample.
Raw MAVLink channels: header fields and the frame in hex.

tlog: each record is the 8-byte big-endian microseconds since the Unix epoch, then the frame
exactly as received or sent, in log-time order.
"""

from __future__ import annotations

import csv
import io
import json
import struct
from collections.abc import Callable, Container
from functools import partial
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from companion.atomic_write import Content, atomic_output, write_set_atomic
from companion.errors import LogError
from companion.review.reader import Recording, TopicMessages

_SHORT_LIST = 4
_CSV_CHUNK = 10_000


def flatten(message: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dict to flat columns (see the module docstring)."""
    out: dict[str, Any] = {}
    for key, value in message.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        elif isinstance(value, list) and len(value) <= _SHORT_LIST and all(
                v is None or isinstance(v, int | float) for v in value):
            for i, v in enumerate(value):
                out[f"{name}.{i}"] = v
        elif isinstance(value, list):
            out[name] = json.dumps(value, separators=(",", ":"))
        else:
            out[name] = value
    return out


def mavlink_header(frame: bytes) -> dict[str, Any]:
    """Magic, system and component id, message id of a MAVLink 1 or 2 frame (None if short)."""
    if len(frame) >= 10 and frame[0] == 0xFD:
        return {"version": 2, "seq": frame[4], "sysid": frame[5], "compid": frame[6],
                "msgid": frame[7] | frame[8] << 8 | frame[9] << 16}
    if len(frame) >= 6 and frame[0] == 0xFE:
        return {"version": 1, "seq": frame[2], "sysid": frame[3], "compid": frame[4],
                "msgid": frame[5]}
    return {"version": None, "seq": None, "sysid": None, "compid": None, "msgid": None}


def _file_name(topic: str) -> str:
    """A topic's file stem: its name with the slashes made underscores, and any character a
    file name may not hold (a NUL) too."""
    return topic.strip("/").replace("/", "_").replace("\0", "_") or "root"


def write_csv(rows: list[dict[str, Any]], f: BinaryIO) -> None:
    """Rows as UTF-8 CSV text to the binary file ``f``, the columns in the order they first
    appear; the header, then ``_CSV_CHUNK`` rows at a time."""
    columns: dict[str, None] = {}
    for r in rows:
        columns.update(dict.fromkeys(r))
    text = io.StringIO(newline="")
    w = csv.DictWriter(text, fieldnames=list(columns), restval="")
    w.writeheader()
    f.write(text.getvalue().encode("utf-8"))
    for i in range(0, len(rows), _CSV_CHUNK):
        text.seek(0)
        text.truncate()
        w.writerows(rows[i:i + _CSV_CHUNK])
        f.write(text.getvalue().encode("utf-8"))


def csv_tables(rec: Recording) -> dict[str, Callable[[BinaryIO], None]]:
    """File name to the writer of its CSV: one per topic with messages, and
    ``plan_trajectory.csv`` with the plans' samples when there are plans. Each table's rows
    are made when it is written, so only one table is held at a time (an hour's session
    exported with every table made first took 1.2 GB)."""
    tables: dict[str, Callable[[BinaryIO], None]] = {}
    for topic, info in sorted(rec.channels.items()):
        msgs = rec.raw(topic)
        if not len(msgs):
            continue
        if topic == "/plan":
            tables["plan_trajectory.csv"] = partial(_write_rows, _plan_samples, msgs)
            rows: Callable[[TopicMessages], list[dict[str, Any]]] = _plan_table
        elif info.message_encoding == "json":
            rows = _json_rows
        else:
            rows = _raw_rows
        tables[_free_name(tables, _file_name(topic))] = partial(_write_rows, rows, msgs)
    return tables


def _free_name(tables: Container[str], stem: str) -> str:
    """``stem.csv``, or ``stem_2.csv`` (3, ...) when a table has that name already: the
    topics ``/vehicle/state`` and ``/vehicle_state`` both map to ``vehicle_state``, and one
    overwrote the other, silently."""
    name, k = f"{stem}.csv", 2
    while name in tables:
        name, k = f"{stem}_{k}.csv", k + 1
    return name


def _write_rows(rows: Callable[[TopicMessages], list[dict[str, Any]]], msgs: TopicMessages,
                f: BinaryIO) -> None:
    write_csv(rows(msgs), f)


def _timed(msgs: TopicMessages) -> zip[tuple[int, bytes]]:
    """(log time ns, message bytes) of each message."""
    return zip(msgs.log_time_ns.tolist(), msgs.data, strict=True)


def _json_rows(msgs: TopicMessages) -> list[dict[str, Any]]:
    return [{"log_time_ns": t, **flatten(json.loads(d))} for t, d in _timed(msgs)]


def _raw_rows(msgs: TopicMessages) -> list[dict[str, Any]]:
    return [{"log_time_ns": t, **mavlink_header(d), "length": len(d), "hex": d.hex()}
            for t, d in _timed(msgs)]


def export_csv(rec: Recording, out_dir: str | Path) -> list[Path]:
    """One CSV per topic with messages (see :func:`csv_tables`), all written or none;
    returns the files written. LogError names the folder or the file that failed."""
    folder = Path(out_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LogError(f"{folder}: cannot create ({exc.strerror or exc})") from exc
    files: dict[Path, Content] = {folder / name: w for name, w in csv_tables(rec).items()}
    try:
        write_set_atomic(files)
    except OSError as exc:  # its message names the file
        raise LogError(exc.strerror or str(exc)) from exc
    return list(files)


def _plan_table(msgs: TopicMessages) -> list[dict[str, Any]]:
    """The scalar plan columns, one row per plan."""
    rows = []
    for index, (t, d) in enumerate(_timed(msgs)):
        plan = json.loads(d)
        plan.pop("trajectory")
        rows.append({"log_time_ns": t, "plan": index, **flatten(plan)})
    return rows


def _plan_samples(msgs: TopicMessages) -> list[dict[str, Any]]:
    """The plans' trajectory samples, one row per sample."""
    samples = []
    for index, d in enumerate(msgs.data):
        traj = json.loads(d)["trajectory"]
        for k in range(len(traj["t_s"])):
            samples.append({"plan": index, **flatten({key: traj[key][k] for key in traj})})
    return samples


def export_tlog(rec: Recording, out_file: str | Path,
                topics: tuple[str, ...] = ("/mavlink/in", "/mavlink/out")) -> int:
    """Write the raw frames of ``topics`` merged in log-time order; returns the frame count."""
    times, frames = [], []
    for topic in topics:
        m = rec.raw(topic)
        times.append(m.log_time_ns)
        frames.extend(m.data)
    t = np.concatenate(times) if times else np.zeros(0, np.int64)
    order = np.argsort(t, kind="stable")
    pack = struct.Struct(">Q").pack
    try:
        with atomic_output(out_file) as f:
            for i in order.tolist():
                f.write(pack(int(t[i]) // 1000))
                f.write(frames[i])
    except OSError as exc:
        raise LogError(f"{out_file}: cannot write ({exc.strerror or exc})") from exc
    return len(order)
