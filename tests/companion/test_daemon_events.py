"""What the daemon writes to the session log's /log of the autopilot's texts."""

from __future__ import annotations

from pathlib import Path

from companion.config import load_scenario
from companion.daemon import Daemon, DaemonOptions
from companion.foxglove import LOG_LEVELS
from companion.review.reader import open_recording
from companion.session_log import SessionLog
from companion.telemetry import StatusText

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"


def test_an_autopilot_text_reaches_the_log_at_its_own_severity(tmp_path: Path) -> None:
    # every STATUSTEXT was logged as info, a failsafe's as much as an arming's
    daemon = Daemon(load_scenario(PAPER), DaemonOptions(url="udpin:127.0.0.1:0"))
    daemon._slog = SessionLog.open(tmp_path, "events", "", "v", {})
    texts = [(2, "Leak detected"), (4, "MYGCS: 255, heartbeat lost"), (6, "Arming motors")]
    daemon._inputs([StatusText(1.0, 1, 1, s, t, 0, 0) for s, t in texts])
    daemon._slog.close()
    logged = [(m["level"], m["message"])
              for m in open_recording(daemon._slog.path).json("/log")]
    assert logged == [(LOG_LEVELS["error"], "autopilot says: Leak detected"),
                      (LOG_LEVELS["warning"], "autopilot says: MYGCS: 255, heartbeat lost"),
                      (LOG_LEVELS["info"], "autopilot says: Arming motors")]
    # and said by the autopilot: Foxglove's Log names who said it (it named the companion)
    assert {m["name"] for m in open_recording(daemon._slog.path).json("/log")} == {"autopilot"}
