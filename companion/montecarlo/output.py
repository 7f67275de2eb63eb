"""Campaign files: rows as CSV and JSON, the summary as JSON, each written atomically
(a temporary file in the same folder, then renamed). JSON has no NaN: it is written null;
in the CSV a missing number is an empty cell."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from companion.atomic_write import unusable_output_file, unusable_output_folder, write_text_atomic

ROWS_CSV = "rows.csv"
ROWS_JSON = "rows.json"
SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"
FIGURE_PNG = "fig6.png"
CAMPAIGN_FILES = (ROWS_CSV, ROWS_JSON, SUMMARY_JSON, SUMMARY_MD, FIGURE_PNG)


def unusable_campaign_folder(out_dir: str | Path, config: str | Path) -> str:
    """Why the campaign's files cannot be written into ``out_dir`` (made if missing), or
    '': checked before the first run, so that hours of runs are not lost to a folder left
    where a file goes."""
    why = unusable_output_folder(out_dir)
    if why or not Path(out_dir).is_dir():  # a folder yet to be made holds no file
        return why
    for name in CAMPAIGN_FILES:
        path = Path(out_dir) / name
        why = unusable_output_file(path, config)
        if why:
            return f"{path}: {why}"
    return ""


def jsonable(value: Any) -> Any:
    """NaN and infinities to None, numpy scalars to Python, recursively."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if not math.isfinite(value) else repr(value)
    return str(value)


def rows_csv(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c, "")) for c in columns])
    return buf.getvalue()


class CampaignWriteError(OSError):
    """A campaign file that could not be written: ``path``, the error, and the files
    written whole before it (``written``, each complete: every file is atomic)."""

    def __init__(self, path: Path, error: OSError, written: Sequence[Path]) -> None:
        self.path, self.error, self.written = path, error, list(written)
        done = ", ".join(p.name for p in self.written) or "none"
        super().__init__(f"cannot write {path} ({error.strerror or error}); "
                         f"written whole before it: {done}")


def write_campaign(out_dir: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str],
                   summary: dict[str, Any], meta: dict[str, Any], *,
                   markdown: str = "", written: list[Path] | None = None) -> dict[str, Path]:
    """Write rows.csv, rows.json, summary.json (and summary.md if ``markdown``) into
    ``out_dir``, the rows first (a campaign's data, hours of runs); their paths. Each file
    is written atomically, and appended to ``written`` once it is; a failure raises
    :class:`CampaignWriteError` naming the file and those written before it."""
    files = {"rows_csv": (out_dir / ROWS_CSV, rows_csv(rows, columns)),
             "rows_json": (out_dir / ROWS_JSON, json.dumps(
                 jsonable([{c: r.get(c) for c in columns} for r in rows]),
                 allow_nan=False) + "\n"),
             "summary_json": (out_dir / SUMMARY_JSON, json.dumps(
                 jsonable({"meta": meta, "experiments": summary}), indent=2,
                 allow_nan=False) + "\n")}
    if markdown:
        files["summary_md"] = (out_dir / SUMMARY_MD, markdown + "\n")
    written = [] if written is None else written
    for path, text in files.values():
        try:
            write_text_atomic(path, text)
        except OSError as exc:
            raise CampaignWriteError(path, exc, list(written)) from exc
        written.append(path)
    return {name: path for name, (path, _text) in files.items()}
