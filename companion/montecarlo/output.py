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

from companion.atomic_write import write_text_atomic

ROWS_CSV = "rows.csv"
ROWS_JSON = "rows.json"
SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"
FIGURE_PNG = "fig6.png"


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


def write_campaign(out_dir: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str],
                   summary: dict[str, Any], meta: dict[str, Any], *,
                   markdown: str = "") -> dict[str, Path]:
    """Write rows.csv, rows.json, summary.json (and summary.md if ``markdown``) into
    ``out_dir``; their paths."""
    paths = {"rows_csv": out_dir / ROWS_CSV, "rows_json": out_dir / ROWS_JSON,
             "summary_json": out_dir / SUMMARY_JSON}
    if markdown:
        paths["summary_md"] = out_dir / SUMMARY_MD
        write_text_atomic(paths["summary_md"], markdown + "\n")
    write_text_atomic(paths["rows_csv"], rows_csv(rows, columns))
    write_text_atomic(paths["rows_json"], json.dumps(
        jsonable([{c: r.get(c) for c in columns} for r in rows]), allow_nan=False) + "\n")
    write_text_atomic(paths["summary_json"], json.dumps(
        jsonable({"meta": meta, "experiments": summary}), indent=2, allow_nan=False) + "\n")
    return paths
