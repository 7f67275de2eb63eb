"""Reviewing a log with damaged chunks: every intact chunk is read, the banner tells the truth."""

from __future__ import annotations

import contextlib
import io
import random
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from companion.review.cli_review import review_main
from companion.review.reader import open_recording
from companion.review.repair import repair

SESSION = Path(__file__).resolve().parents[1] / "golden" / "session.mcap"


def _run(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = review_main(list(args))
    return code, out.getvalue(), err.getvalue()


def _chunk_data(blob: bytes) -> list[tuple[int, int]]:
    """(start, end) in the file of every Chunk record's compressed records."""
    out, pos = [], 8
    while pos + 9 <= len(blob):
        op, length = blob[pos], int.from_bytes(blob[pos + 1:pos + 9], "little")
        if op == 0x06:  # body: start, end, size (u64), crc (u32), compression, records
            name_len = int.from_bytes(blob[pos + 37:pos + 41], "little")
            out.append((pos + 9 + 32 + name_len + 8, pos + 9 + length))
        if op == 0x02:  # footer
            break
        pos += 9 + length
    return out


def _times_outside(path: Path, hit: set[int]) -> dict[str, list[int]]:
    """Per topic, the sorted log times of the messages in the chunks not in ``hit``, as the
    ``mcap`` package reads the undamaged file."""
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        f.seek(0)
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    times: dict[str, list[int]] = {c.topic: [] for c in summary.channels.values()}
    for i, chunk in enumerate(chunks):
        if i not in hit:
            for m in breakup_chunk(chunk, validate_crc=True):
                if isinstance(m, Message):
                    times[summary.channels[m.channel_id].topic].append(m.log_time)
    return {t: sorted(x) for t, x in times.items()}


def _recovered_times(path: Path) -> dict[str, list[int]]:
    rec = open_recording(path)
    return {t: rec.raw(t).log_time_ns.tolist() for t in rec.channels}


def _flip(blob: bytes, positions: list[int], out: Path) -> None:
    damaged = bytearray(blob)
    for p in positions:
        damaged[p] ^= 0xFF
    out.write_bytes(bytes(damaged))


@pytest.mark.parametrize("which", [0, 1])
def test_a_damaged_chunk_of_a_clean_log_loses_only_its_own_messages(tmp_path, which) -> None:
    # chunk 0 holds every schema and channel record: the summary repeats them
    blob = SESSION.read_bytes()
    start, end = _chunk_data(blob)[which]
    bad = tmp_path / "damaged.mcap"
    _flip(blob, [(start + end) // 2], bad)
    rec, whole = open_recording(bad), open_recording(SESSION)
    assert rec.damaged_chunks == 1 and rec.clean
    assert rec.end_ns == whole.end_ns  # the last chunk was read
    assert _recovered_times(bad) == _times_outside(SESSION, {which})
    lost = whole.message_count - rec.message_count
    assert lost > 0
    code, out, _ = _run(str(bad))
    assert code == 0
    assert out.startswith(f"!! closed cleanly; 1 damaged chunk(s) skipped, {lost} messages "
                          "lost; the rest read\n"), out


@pytest.mark.parametrize("seed", [1, 2, 3])  # seed 1 hits chunk 0
def test_random_flips_lose_only_the_chunks_they_hit(tmp_path, seed) -> None:
    small = tmp_path / "small.mcap"  # the golden session in about 100 chunks
    repair(open_recording(SESSION), small, chunk_size=16 * 1024)
    blob = small.read_bytes()
    spans = _chunk_data(blob)
    rng = random.Random(seed)
    hit = {rng.randrange(len(spans)) for _ in range(20)}
    positions = [rng.randrange(*spans[i]) for i in sorted(hit)]
    bad = tmp_path / "flipped.mcap"
    _flip(blob, positions, bad)
    rec = open_recording(bad)
    assert rec.clean and rec.damaged_chunks == len(hit)
    assert _recovered_times(bad) == _times_outside(small, hit)
    assert rec.banner.startswith(f"closed cleanly; {len(hit)} damaged chunk(s) skipped, ")


def test_a_cut_log_whose_first_chunk_is_damaged_is_read_to_the_cut(tmp_path) -> None:
    # no summary: the channels declared only in the damaged chunk cannot be known, so the
    # messages on them are counted as unreadable and the scan goes on to the cut
    blob = SESSION.read_bytes()
    start, end = _chunk_data(blob)[0]
    cut = tmp_path / "cut.mcap"
    _flip(blob[: len(blob) // 2], [(start + end) // 2], cut)
    rec = open_recording(cut)
    assert not rec.clean and rec.damaged_chunks == 1
    assert rec.error.startswith("file ends inside"), rec.error
    assert rec.unreadable > 0
    code, out, err = _run(str(cut))
    assert code == 0, err
    assert out.startswith("!! not closed cleanly: 0 messages recovered up to the start; "
                          "1 damaged chunk(s) skipped, their messages lost; "
                          f"{rec.unreadable} messages unreadable, their channels declared in "
                          "no intact record\n"), out


def test_a_damaged_summary_does_not_replace_the_chunks_schemas(tmp_path) -> None:
    # the summary has no checksum the reader checks: the chunks' own records come first
    blob = SESSION.read_bytes()
    footer = len(blob) - 8 - 20  # the footer's body (summary start, its offsets' start, crc)
    summary_start = int.from_bytes(blob[footer:footer + 8], "little")
    assert blob[summary_start] == 0x03  # the summary opens with its Schema records
    length = int.from_bytes(blob[summary_start + 1:summary_start + 9], "little")
    bad = tmp_path / "summary.mcap"
    _flip(blob, [summary_start + 9 + length // 2], bad)
    rec, whole = open_recording(bad), open_recording(SESSION)
    assert rec.clean and rec.channels == whole.channels and rec.counts == whole.counts
