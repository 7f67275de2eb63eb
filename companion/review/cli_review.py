"""``companion review LOG.mcap [--plots DIR] [--csv DIR] [--tlog FILE] [--repair OUT.mcap]
[--json] [--truth FILE]``: the summary on stdout, plus whatever exports were asked for.

Exit codes: 0 done; 2 bad input (a missing or unreadable file, one line on stderr). A log
that was not closed cleanly is reviewed as far as it goes, with a banner; not an error.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from companion.atomic_write import same_file, unusable_output_file, unusable_output_folder
from companion.errors import CompanionError, LogError
from companion.review.export import export_csv, export_tlog
from companion.review.reader import Recording, open_recording, utc_text
from companion.review.repair import repair
from companion.review.session_data import SESSION_TOPICS, SessionData, load_session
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


def _unusable_paths(ns: argparse.Namespace) -> str:
    """Why a log cannot be read or an output option written, checked before anything is:
    '' if none. No output may be a log this review reads, or another output."""
    if not ns.log:  # an empty name is the current folder to Path
        return "LOG.mcap: is empty, want a file name"
    if ns.truth == "":
        return "--truth : is empty, want a file name"
    reads = [("the log being read", ns.log)] + (
        [("the truth log being read", ns.truth)] if ns.truth else [])
    files = [(opt, path) for opt, path in (("--tlog", ns.tlog), ("--repair", ns.repair))
             if path is not None]
    for opt, path in files:
        why = unusable_output_file(path) or next(
            (f"is {what}" for what, log in reads if same_file(path, log)), "")
        if why:
            return f"{opt} {path}: {why}"
    if len(files) == 2 and same_file(files[0][1], files[1][1]):
        return f"--tlog and --repair name the same file, {ns.tlog}"
    folders = [(opt, path, kind) for opt, path, kind in (("--csv", ns.csv, ".csv"),
                                                         ("--plots", ns.plots, ".png"))
               if path is not None]
    for opt, path, _kind in folders:
        why = unusable_output_folder(path)
        if why:
            return f"{opt} {path}: {why}"
    if len(folders) == 2 and same_file(folders[0][1], folders[1][1]):
        return f"--csv and --plots name the same folder, {ns.csv}"
    for opt, path in files:  # the exports name their files in their folders by topic
        for folder_opt, folder, kind in folders:
            why = _file_against_folder(path, folder, folder_opt, kind)
            if why:
                return f"{opt} {path}: {why}"
    return ""


def _file_against_folder(path: str, folder: str, folder_opt: str, kind: str) -> str:
    """Why the file output ``path`` clashes with the folder output ``folder`` (whose export
    writes ``kind`` files), or '': the same path, a folder above it (either would be made a
    folder before the file is written), or one of that export's files."""
    if same_file(path, folder):
        return f"is also the {folder_opt} folder, want a file"
    if Path(path).resolve() in Path(folder).resolve().parents:
        return f"is a folder above the {folder_opt} folder {folder}, want a file"
    if Path(path).suffix.lower() == kind and same_file(Path(path).parent, folder):
        return f"is in the {folder_opt} folder, where that export writes its {kind} files"
    return ""


def _is_folder(p: Path) -> bool:
    try:
        return p.is_dir()
    except OSError:  # a name too long to look up
        return False


def _make_folders(folders: list[tuple[str, str]]) -> list[Path]:
    """Make the export folders, all before any export is written; returns the folders this
    made (parents too). On a failure every folder this made is removed again and LogError
    names the option."""
    made: list[Path] = []
    try:
        for opt, folder in folders:
            p = Path(folder).absolute()
            new = [q for q in (p, *p.parents) if not q.exists()]
            try:
                p.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise LogError(f"{opt} {folder}: cannot create ({exc.strerror or exc})") from exc
            finally:
                made.extend(q for q in new if _is_folder(q))
    except LogError:
        _remove_empty(made)
        raise
    return made


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders that are empty, deepest first (one that is not stays)."""
    for q in sorted(set(folders), key=lambda q: len(q.parts), reverse=True):
        with contextlib.suppress(OSError):  # not empty: not ours to empty, left as it is
            q.rmdir()


def _export(opt: str, path: str, write: Callable[[], int]) -> int:
    """Run one export; its failure (a full disk, say) becomes LogError naming ``opt`` and
    the file, as the checks before do."""
    try:
        return write()
    except LogError as exc:  # the export's message names its file
        raise LogError(f"{opt} {exc}") from exc
    except OSError as exc:
        raise LogError(f"{opt} {exc.filename or path}: cannot write "
                       f"({exc.strerror or exc})") from exc


def _run_exports(ns: argparse.Namespace, rec: Recording, data: SessionData) -> list[str]:
    """The exports asked for, in order; one note each."""
    notes = []
    if ns.csv:
        n = _export("--csv", ns.csv, lambda: len(export_csv(rec, ns.csv)))
        notes.append(f"csv: {n} files in {ns.csv}")
    if ns.tlog:
        n = _export("--tlog", ns.tlog, lambda: export_tlog(rec, ns.tlog))
        notes.append(f"tlog: {n} frames to {ns.tlog}")
    if ns.repair:
        n = _export("--repair", ns.repair, lambda: repair(rec, ns.repair))
        notes.append(f"repair: {n} messages to {ns.repair}")
    if ns.plots:
        from companion.review.plots import save_plots  # noqa: PLC0415 (matplotlib is slow)

        n = _export("--plots", ns.plots, lambda: len(save_plots(data, ns.plots)))
        empty = "" if len(data.states.t_boot_s) else " (empty: the log holds no vehicle state)"
        notes.append(f"plots: {n} figures in {ns.plots}{empty}")
    return notes


# Assumed: the emulator and the companion log on clocks that agree within this (one host
# in the demo and the loop tests); a truth log whose messages all lie farther than this
# outside the session's is another session's
SAME_SESSION_SLACK_NS = 30_000_000_000


def _open_truth(path: str, session: Recording) -> Recording:
    """The ``--truth`` log; LogError names the option when it cannot be read, is not an
    emulator truth log, or was logged at another time than ``session``."""
    try:
        truth = open_recording(path)
    except LogError as exc:  # its message names the file
        raise LogError(f"--truth {exc}") from exc
    if not any(t.startswith("/truth/") for t in truth.channels):
        raise LogError(f"--truth {path}: not an emulator truth log (no /truth topic)")
    slack = SAME_SESSION_SLACK_NS
    if truth.message_count and session.message_count and (
            truth.end_ns + slack < session.start_ns or truth.start_ns - slack > session.end_ns):
        raise LogError(f"--truth {path}: not of this session: logged {utc_text(truth.start_ns)}"
                       f" to {utc_text(truth.end_ns)}, the session {utc_text(session.start_ns)}"
                       f" to {utc_text(session.end_ns)}")
    return truth


@contextlib.contextmanager
def _content_errors(where: str) -> Iterator[None]:
    """A log whose topics hold messages other than this companion's (another writer's
    encoding, JSON without the fields it writes, values of the wrong type or shape) is bad
    input: one line naming the file and what was wrong, not a traceback."""
    try:
        yield
    except LogError as exc:
        raise LogError(f"{where}: {exc}") from exc
    except (KeyError, ValueError, TypeError, AttributeError, IndexError) as exc:
        raise LogError(f"{where}: a message is not what a companion session log holds "
                       f"({type(exc).__name__}: {exc})") from exc


def run_review(ns: argparse.Namespace) -> int:
    """Run a parsed review command; returns the exit code."""
    out, err = sys.stdout, sys.stderr
    why = _unusable_paths(ns)
    if why:
        err.write(f"companion review: {why}\n")
        return 2
    try:
        exports = bool(ns.csv or ns.tlog or ns.repair)
        rec = open_recording(ns.log, None if exports else SESSION_TOPICS)
        if "session" not in rec.metadata and not rec.channels.keys() & SESSION_TOPICS:
            if not rec.clean and not rec.channels:
                raise LogError(f"{ns.log}: cut before its session record and any channel "
                               f"({rec.error}): nothing to review")
            raise LogError(f"{ns.log}: not a companion session log (no session record and "
                           "no session topic; an emulator truth log goes after --truth)")
        truth = _open_truth(ns.truth, rec) if ns.truth else None
        where = ns.log + (f" (or --truth {ns.truth})" if ns.truth else "")
        with _content_errors(where):
            data = load_session(rec, truth)
            summary = summarize(data)
        made = _make_folders([(opt, f) for opt, f in (("--csv", ns.csv), ("--plots", ns.plots))
                              if f])
        try:
            with _content_errors(where):
                notes = _run_exports(ns, rec, data)
        except (LogError, KeyboardInterrupt):
            _remove_empty(made)  # a folder made for an export that then failed or was stopped
            raise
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
