"""``companion review LOG.mcap [--plots DIR] [--csv DIR] [--tlog FILE] [--repair OUT.mcap]
[--json] [--truth FILE]``: the summary on stdout, plus whatever exports were asked for.

Exit codes: 0 done; 2 bad input (a missing or unreadable file, one line on stderr). A log
that was not closed cleanly is reviewed as far as it goes, with a banner; not an error.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from companion.atomic_write import unusable_output_file
from companion.errors import CompanionError, LogError
from companion.review.export import export_csv, export_tlog
from companion.review.reader import open_recording
from companion.review.repair import repair
from companion.review.session_data import SESSION_TOPICS, load_session
from companion.review.summary import render, summarize


def add_review_arguments(parser: argparse.ArgumentParser) -> None:
    """The review's arguments, for ``companion review`` (or a stand-alone parser)."""
    parser.add_argument("log", metavar="LOG.mcap", help="a session log")
    parser.add_argument("--plots", metavar="DIR", help="write the figures as PNG files here")
    parser.add_argument("--csv", metavar="DIR", help="write one CSV file per topic here")
    parser.add_argument("--tlog", metavar="FILE", help="rebuild a .tlog from the raw frames")
    parser.add_argument("--repair", metavar="OUT.mcap",
                        help="rewrite the recovered log into a cleanly finished file")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--truth", metavar="FILE",
                        help="the emulator's ground-truth log (outcome, mouth offset)")


def _unusable_outputs(ns: argparse.Namespace) -> str:
    """Why an output option cannot be written, checked before anything is: '' if none."""
    for opt, path in (("--tlog", ns.tlog), ("--repair", ns.repair)):
        why = unusable_output_file(path) if path else ""
        if why:
            return f"{opt} {path}: {why}"
    for opt, path in (("--csv", ns.csv), ("--plots", ns.plots)):
        if path and Path(path).exists() and not Path(path).is_dir():
            return f"{opt} {path}: is a file, want a folder"
    return ""


def run_review(ns: argparse.Namespace) -> int:
    """Run a parsed review command; returns the exit code."""
    out, err = sys.stdout, sys.stderr
    why = _unusable_outputs(ns)
    if why:
        err.write(f"companion review: {why}\n")
        return 2
    try:
        exports = bool(ns.csv or ns.tlog or ns.repair)
        rec = open_recording(ns.log, None if exports else SESSION_TOPICS)
        if "session" not in rec.metadata and not rec.channels.keys() & SESSION_TOPICS:
            raise LogError(f"{ns.log}: not a companion session log (no session record and "
                           "no session topic; an emulator truth log goes after --truth)")
        truth = open_recording(ns.truth) if ns.truth else None
        if truth is not None and not any(t.startswith("/truth/") for t in truth.channels):
            raise LogError(f"--truth {ns.truth}: not an emulator truth log (no /truth topic)")
        data = load_session(rec, truth)
        summary = summarize(data)
        notes = []
        if ns.csv:
            notes.append(f"csv: {len(export_csv(rec, ns.csv))} files in {ns.csv}")
        if ns.tlog:
            notes.append(f"tlog: {export_tlog(rec, ns.tlog)} frames to {ns.tlog}")
        if ns.repair:
            notes.append(f"repair: {repair(rec, ns.repair)} messages to {ns.repair}")
        if ns.plots:
            from companion.review.plots import save_plots  # noqa: PLC0415 (matplotlib is slow)

            notes.append(f"plots: {len(save_plots(data, ns.plots))} figures in {ns.plots}")
    except (CompanionError, OSError) as exc:
        err.write(f"companion review: {exc}\n")
        return 2
    if ns.json:
        out.write(json.dumps({**summary, "exports": notes}, indent=2) + "\n")
    else:
        out.write(render(summary) + "\n")
        for note in notes:
            out.write(note + "\n")
    return 0


def review_main(args: Sequence[str] | None = None) -> int:
    """Stand-alone entry point: parse ``args`` (default ``sys.argv[1:]``) and review."""
    parser = argparse.ArgumentParser(prog="companion review",
                                     description="Summarise and export a session log.")
    add_review_arguments(parser)
    try:
        ns = parser.parse_args(args)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return int(exc.code or 0)
    return run_review(ns)


if __name__ == "__main__":
    sys.exit(review_main())
