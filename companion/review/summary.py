"""The one-screen summary of a session: computed as a JSON-ready dict, rendered as text."""

from __future__ import annotations

import collections
import json
import math
import re
from typing import Any

import numpy as np

from companion.geometry import body_to_ned
from companion.review.events import Event, collapse_copies, shortened
from companion.review.reader import Recording, utc_text
from companion.review.session_data import SessionData

OUTCOMES = ("docked", "missed", "collision", "timeout", "aborted", "failed")
EXTRAPOLATE_PERIODS = 2.0
DOCK_VERDICT = re.compile(r"\bDock: (\w+)")  # the dock's STATUSTEXT, as the guidance reads it
DOCK_MOVED_M = 0.01  # a dock estimate this far from the configured dock is named
SUMMARY_EVENT_ROWS = 14  # event rows the text lists (13 and a count of the rest past it)
SUMMARY_EVENT_HEAD = 6  # of those, from the start; the rest from the end
SUMMARY_EVENT_TEXT = 80  # characters of an event's text listed
SCREEN_COLUMNS = 100  # the messages line wraps here
_LINK_WORDS = {"bad_packets": ("bad packet", "crc"), "rejected_signatures": ("signature",),
               "blackouts": ("blackout", "link lost")}


def _r(x: float | None, nd: int = 3) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), nd)


# The guidance states whose setpoints are a reference to follow (a plan, a coast line);
# an abort's are points to head for (an escape or stand-off point up to 25 m off), a hold's
# the vehicle itself: they are no tracking error. "replanning" is an older logs' name.
FOLLOWING_STATES = frozenset({"planning", "tracking", "terminal", "replanning"})


def _following(data: SessionData, t: np.ndarray) -> np.ndarray:
    """Which times (K,) fall in a state of ``FOLLOWING_STATES`` (each from its change to
    the next); all of them in a log without guidance states."""
    spans = data.state_intervals()
    if not spans:
        return np.ones(t.shape, dtype=bool)
    keep = np.zeros(t.shape, dtype=bool)
    for k, (t0, t1, name) in enumerate(spans):
        if name in FOLLOWING_STATES:
            keep |= (t >= t0) & ((t < t1) | (k == len(spans) - 1))
    return keep


def tracking_error(data: SessionData) -> tuple[np.ndarray, np.ndarray]:
    """Vehicle position against the setpoints, while setpoints flow and follow a reference
    (``FOLLOWING_STATES``): each position sample (at its own time) against the setpoint
    position interpolated to that time between the two setpoints around it; times in a gap
    of over twice the usual setpoint period (no setpoints flowing) and outside the stream
    are left out, and so are setpoints that a later one re-stamps (sent on a clock that
    ran ahead).

    Returns ``t_boot_s`` (K,) and the error norm in metres (K,)."""
    st, sp = data.track, data.setpoints
    # in the order sent: a setpoint whose time a later one does not pass was sent on a
    # vehicle-time estimate that ran ahead (taken back when a stalled clock resumed), and
    # the later ones stand for that time
    t_sp = sp.t_boot_s
    later = np.append(np.minimum.accumulate(t_sp[::-1])[::-1][1:], np.inf) if len(
        t_sp) else t_sp
    keep = t_sp < later
    ts, ps = t_sp[keep], sp.position_ned_m[keep]
    if len(ts) < 2 or len(st.t_boot_s) == 0:
        return np.zeros(0), np.zeros(0)
    t = st.t_boot_s
    i = np.clip(np.searchsorted(ts, t, side="right"), 1, len(ts) - 1)
    span = ts[i] - ts[i - 1]
    gap = float(np.median(np.diff(ts)))
    # both setpoints around a sample following a reference: not across into an abort's
    follows = _following(data, ts)
    active = (t >= ts[0]) & (t <= ts[-1]) & (span <= 2.0 * gap) & follows[i - 1] & follows[i]
    f = np.divide(t - ts[i - 1], span, out=np.zeros(len(t)), where=span > 0.0)[:, None]
    want = ps[i - 1] + f * (ps[i] - ps[i - 1])
    err = np.linalg.norm(st.position_ned_m[active] - want[active], axis=1)
    return t[active], err


LATE_SHARE = 1.5  # a setpoint more than this many periods after the one before is late


def setpoint_gaps(data: SessionData) -> dict[str, Any]:
    """The setpoint stream's period (the median step, s), its longest step and how many
    steps were late (over ``LATE_SHARE`` periods), between setpoints both sent in a state
    that follows a reference (a hold or a pause ends the stream on purpose); None and 0
    without two such setpoints."""
    t = data.setpoints.t_boot_s
    follows = _following(data, t)
    dt = np.diff(t)[follows[1:] & follows[:-1]] if len(t) > 1 else np.zeros(0)
    dt = dt[dt > 0.0]
    if dt.size == 0:
        return {"period_s": None, "longest_gap_s": None, "late": 0}
    period = float(np.median(dt))
    return {"period_s": _r(period, 4), "longest_gap_s": _r(float(dt.max())),
            "late": int(np.count_nonzero(dt > LATE_SHARE * period))}


def clearances(data: SessionData) -> list[dict[str, Any]]:
    """Minimum distance from the flown path to each no-fly sphere's surface."""
    if data.scenario is None or len(data.track.t_boot_s) == 0:
        return []
    p = data.track.position_ned_m
    out = []
    for i, z in enumerate(data.scenario.no_fly):
        d = np.linalg.norm(p - np.asarray(z.center_ned_m), axis=1) - z.radius_m
        k = int(np.nanargmin(d))
        out.append({"zone": i, "center_ned_m": list(z.center_ned_m), "radius_m": z.radius_m,
                    "min_clearance_m": _r(float(d[k])),
                    "min_clearance_hull_m": _r(float(d[k]) - data.scenario.vehicle.radius_m),
                    "safety_margin_m": data.scenario.planner.safety_margin_m,
                    "t_boot_s": _r(float(data.track.t_boot_s[k]))})
    return out


def mouth_crossing(data: SessionData) -> dict[str, Any]:
    """Mouth offset and approach angle: the truth log's if given, else from the flown path
    of the nose (``[companion].nose_ahead_m`` ahead of the reported position on the hull's
    axis: what the funnel catches, and what the emulator's judge and the guidance judge)
    where it last crosses the mouth plane (inwards along the dock axis: the crossing that
    ended the flight, not a back-off's pass beside the mouth before a retry), at the dock
    the companion last estimated (``/dock/estimate``; the configured dock without one: the
    configured dock judged a docking 3 m from it 1.7 m off). A path that ends
    short of the plane, heading in fast enough to reach it within ``EXTRAPOLATE_PERIODS``
    telemetry periods (the log of a docking ends at the dock's report, up to a sample
    before the plane), is carried on in a straight line at its last velocity."""
    none = {"mouth_offset_m": None, "approach_angle_deg": None, "speed_mps": None}
    if data.truth is not None:
        outs = data.truth.json("/truth/outcome")
        if outs:
            res = outs[-1]["result"]
            return {"source": "truth", "mouth_offset_m": _r(res.get("mouth_offset_m")),
                    "approach_angle_deg": _r(res.get("approach_angle_deg")),
                    "speed_mps": _r(res.get("speed_mps"))}
    tr = data.track
    if data.scenario is None or len(tr.t_boot_s) < 2:
        return {"source": "none", **none}
    dock = data.scenario.dock
    axis = dock.axis_ned
    estimates = data.recording.json("/dock/estimate")
    at_dock = np.asarray(estimates[-1]["position_ned_m"] if estimates else dock.position_ned_m,
                         dtype=float)
    moved = float(np.linalg.norm(at_dock - np.asarray(dock.position_ned_m)))
    nose_m = data.scenario.companion.nose_ahead_m
    ahead = np.zeros_like(tr.position_ned_m)
    ahead[:, 0] = nose_m
    rel = tr.position_ned_m + body_to_ned(tr.yaw_rad, tr.pitch_rad, ahead) - at_dock
    s = rel @ axis
    crossing = np.nonzero((s[:-1] < 0.0) & (s[1:] >= 0.0))[0]
    source = f"flown path of the nose, {nose_m:g} m ahead" if nose_m else "flown path"
    if moved > DOCK_MOVED_M:
        source += f", at the dock estimate {moved:.2f} m from the configured dock"
    if crossing.size > 1:
        source += f", the last of {crossing.size} crossings"
    if crossing.size:
        k = int(crossing[-1])
        f = -s[k] / (s[k + 1] - s[k])
        at = rel[k] + f * (rel[k + 1] - rel[k])
        v = tr.velocity_ned_mps[k] + f * (tr.velocity_ned_mps[k + 1] - tr.velocity_ned_mps[k])
    else:
        v = tr.velocity_ned_mps[-1]
        closing = float(v @ axis)
        period = float(np.median(np.diff(tr.t_boot_s)))
        if not (s[-1] < 0.0 and closing > 0.0
                and -s[-1] / closing <= EXTRAPOLATE_PERIODS * period):
            return {"source": f"{source} (never crossed the mouth plane)", **none}
        at = rel[-1] + v * (-s[-1] / closing)
        source = f"{source}, carried {-s[-1]:.2f} m on to the mouth plane"
    offset = float(np.linalg.norm(at - (at @ axis) * axis))
    speed = float(np.linalg.norm(v))
    angle = math.degrees(math.acos(max(-1.0, min(1.0, float(v @ axis) / speed)))) if speed else 0.0
    return {"source": source, "mouth_offset_m": _r(offset),
            "approach_angle_deg": _r(angle), "speed_mps": _r(speed)}


def outcome(data: SessionData) -> dict[str, Any]:
    """From the truth log, else the dock's last verdict in /log (its STATUSTEXT "Dock:
    collision ...": a collision ended in the guidance state ``failed``), else the last
    guidance state, else the /log messages."""
    if data.truth is not None:
        outs = data.truth.json("/truth/outcome")
        if outs:
            return {"outcome": str(outs[-1]["result"]["outcome"]), "source": "truth"}
    for e in reversed(data.events):
        said = DOCK_VERDICT.search(e.text) if e.kind == "log" else None
        if said and said.group(1).lower() in OUTCOMES:
            return {"outcome": said.group(1).lower(), "source": "the dock's report (/log)"}
    if data.guidance:
        last = str(data.guidance[-1]["state"]).lower()
        for word in OUTCOMES:
            if word in last:
                return {"outcome": word, "source": "/guidance/state"}
    for e in reversed(data.events):
        if e.kind == "log":
            for word in OUTCOMES:
                if word in e.text.lower():
                    return {"outcome": word, "source": "/log"}
    return {"outcome": "unknown", "source": "none"}


def link(data: SessionData) -> dict[str, Any]:
    """Link statistics: the last /link/stats (cumulative counters), else counted /log words,
    else none (n/a: a log with neither topic says nothing of its link)."""
    if data.link_stats:
        last = data.link_stats[-1]
        return {"source": "/link/stats", **{k: int(last[k]) for k in
                                            ("received", "bad_packets", "rejected_signatures",
                                             "blackouts")}}
    if not any(e.kind == "log" for e in data.events):
        return {"source": "none", **dict.fromkeys(_LINK_WORDS)}
    counts = dict.fromkeys(_LINK_WORDS, 0)
    for e in data.events:
        text = e.text.lower()
        for key, words in _LINK_WORDS.items():
            if any(w in text for w in words):
                counts[key] += 1
    return {"source": "/log", **counts}


def _event_json(e: Event) -> dict[str, Any]:
    return {"t_boot_s": _r(e.t_boot_s), "kind": e.kind, "level": e.level, "text": e.text}


def summarize(data: SessionData) -> dict[str, Any]:
    """The summary as plain data (what ``--json`` prints)."""
    rec: Recording = data.recording
    meta = rec.metadata.get("session", {})
    duration = (rec.end_ns - rec.start_ns) * 1e-9 if rec.message_count else 0.0
    triggers = collections.Counter(str(p["trigger"]) for p in data.plans)
    sp_t = data.setpoints.t_boot_s
    sp_span = float(sp_t[-1] - sp_t[0]) if len(sp_t) > 1 else 0.0
    _, err = tracking_error(data)
    topics = {t: {"count": m_count, "rate_hz": _r(m_count / duration if duration else 0.0, 2)}
              for t, m_count in sorted((t, rec.count(t)) for t in rec.channels)}
    return {
        "file": rec.path.rsplit("/", 1)[-1],
        "clean": rec.clean,
        "banner": rec.banner,
        "start_utc": utc_text(rec.start_ns) if rec.message_count else None,
        "end_utc": utc_text(rec.end_ns) if rec.message_count else None,
        "duration_s": _r(duration),
        "scenario": meta.get("scenario", ""),
        "version": meta.get("version", ""),
        "identities": json.loads(meta.get("identities", "{}")),
        "vehicle_time_s": [_r(float(np.nanmin(data.states.t_boot_s))),
                           _r(float(np.nanmax(data.states.t_boot_s)))]
        if len(data.states.t_boot_s) else None,
        "outcome": outcome(data),
        "final_guidance_state": str(data.guidance[-1]["state"]) if data.guidance else None,
        "plans": {"count": len(data.plans), "replans": max(0, len(data.plans) - 1),
                  "triggers": dict(sorted(triggers.items())),
                  "list": [{"t_boot_s": _r(p["t_boot_s"]), "trigger": p["trigger"],
                            "status": p["status"], "solver": p["solver"],
                            "flight_time_s": _r(p["flight_time_s"]),
                            "wall_time_s": _r(p["wall_time_s"], 4)} for p in data.plans]},
        "setpoints": {"count": len(sp_t), **setpoint_gaps(data),
                      # a rate needs two setpoints at different times: else unknown (null)
                      "rate_hz": _r((len(sp_t) - 1) / sp_span, 2) if sp_span > 0 else None},
        "tracking_error_m": {"rms": _r(float(np.sqrt(np.mean(err ** 2)))) if err.size else None,
                             "max": _r(float(err.max())) if err.size else None,
                             "samples": int(err.size)},
        "no_fly_clearance": clearances(data),
        "scenario_error": data.scenario_error,
        "mouth": mouth_crossing(data),
        "link": link(data),
        "guidance_states": [{"t_boot_s": _r(g["t_boot_s"]), "state": g["state"],
                             "reason": g["reason"]} for g in data.guidance],
        "events": [_event_json(e) for e in data.events],
        "topics": topics,
    }


def _txt(value: Any, unit: str = "") -> str:
    """A summary figure as text: 'n/a' when the log did not have it."""
    if value is None:
        return "n/a"
    if isinstance(value, list):
        return "-".join(_txt(v) for v in value) + unit
    return f"{value}{unit}"


def render(summary: dict[str, Any]) -> str:
    """The summary as one screen of text ('n/a' for a figure the log does not give)."""
    s = summary
    lines = []
    if s["banner"]:
        lines.append(f"!! {s['banner']}")
    lines.append(f"{s['file']}  scenario {s['scenario']!r}  version {s['version']}")
    lines.append(f"start {_txt(s['start_utc'])}  end {_txt(s['end_utc'])}  duration "
                 f"{_txt(s['duration_s'], ' s')}  vehicle time {_txt(s['vehicle_time_s'], ' s')}")
    if s["identities"]:
        lines.append("identities: " + ", ".join(f"{k} {v}" for k, v in s["identities"].items()))
    o = s["outcome"]
    lines.append(f"outcome: {o['outcome']} (from {o['source']}); final guidance state "
                 f"{_txt(s['final_guidance_state'])}")
    p = s["plans"]
    trig = ", ".join(f"{k} x{v}" for k, v in p["triggers"].items()) or "none"
    bad = sum(x["status"] != "feasible" for x in p["list"])
    lines.append(f"plans: {p['count']} ({p['replans']} replan{'' if p['replans'] == 1 else 's'}"
                 f"{f', {bad} not feasible' if bad else ''}); triggers: {trig}")
    sp = s["setpoints"]
    te = s["tracking_error_m"]
    late = (f", {sp['late']} late (longest gap {sp['longest_gap_s']} s)"
            if sp.get("late") else "")
    lines.append(f"setpoints: {sp['count']} at {_txt(sp['rate_hz'], ' Hz')} of vehicle time"
                 f"{late}; tracking error RMS {_txt(te['rms'], ' m')}, max "
                 f"{_txt(te['max'], ' m')}")
    for c in s["no_fly_clearance"]:
        hull, margin = c["min_clearance_hull_m"], c.get("safety_margin_m")
        inside = (f", inside the {margin:g} m safety margin"
                  if hull is not None and margin is not None and hull < margin else "")
        lines.append(f"no-fly {c['zone']}: min clearance {c['min_clearance_m']} m "
                     f"(hull {hull} m{inside}) at t={c['t_boot_s']} s")
    if s["scenario_error"]:
        lines.append(f"no-fly clearance unavailable: {s['scenario_error']}")
    m = s["mouth"]
    lines.append(f"mouth: offset {_txt(m['mouth_offset_m'], ' m')}, approach angle "
                 f"{_txt(m['approach_angle_deg'], ' deg')}, speed {_txt(m['speed_mps'], ' m/s')}"
                 f" ({m['source']})")
    lk = s["link"]
    lines.append(f"link: bad packets {_txt(lk['bad_packets'], '')}, rejected signatures "
                 f"{_txt(lk['rejected_signatures'], '')}, blackouts {_txt(lk['blackouts'], '')}"
                 f" ({'no link topic or event' if lk['source'] == 'none' else lk['source']})")
    lines += _message_lines(s["topics"])
    lines += _event_lines(s["events"])
    return "\n".join(lines)


def _packed(head: str, items: list[str], width: int) -> list[str]:
    """``head`` and the ``items`` joined by commas, in lines of up to ``width`` characters
    (an item is never split; an item longer than ``width`` gets a line of its own)."""
    lines = [head + (items[0] if items else "none")]
    for item in items[1:]:
        if len(lines[-1]) + 2 + len(item) <= width:
            lines[-1] += ", " + item
        else:
            lines[-1] += ","
            lines.append("  " + item)
    return lines


def _message_lines(topics: dict[str, dict[str, Any]]) -> list[str]:
    """Count and rate of each topic with messages: rates are per second of the host clock
    (the log's), which is wall time, also in an emulator run faster than real time."""
    busy = [f"{t} {v['count']} ({_txt(v['rate_hz'], '/s')})" for t, v in topics.items()
            if v["count"]]
    return _packed("messages (count, rate per host second): ", busy, SCREEN_COLUMNS)


def _event_line(e: Event, copies: int) -> str:
    t = f"{e.t_boot_s:7.1f} s" if math.isfinite(e.t_boot_s) else "    n/a  "
    return (f"  {t}  {e.kind:<6}  {shortened(e.text, SUMMARY_EVENT_TEXT)}"
            + (f"  (x{copies})" if copies > 1 else ""))


def _event_lines(events: list[dict[str, Any]]) -> list[str]:
    """The events, copies in a row listed once, under a heading: at most
    ``SUMMARY_EVENT_ROWS`` rows; when there are more, the first ``SUMMARY_EVENT_HEAD`` (the
    start) and the last ones (how it ended) around a count of those left out."""
    rows = collapse_copies([Event.from_json(e) for e in events])
    if not rows:
        return []
    lines = [f"events ({len(events)}, on the vehicle clock):"]
    if len(rows) <= SUMMARY_EVENT_ROWS:
        return lines + [_event_line(e, n) for e, n in rows]
    tail = SUMMARY_EVENT_ROWS - 1 - SUMMARY_EVENT_HEAD
    left_out = len(rows) - SUMMARY_EVENT_HEAD - tail
    return (lines + [_event_line(e, n) for e, n in rows[:SUMMARY_EVENT_HEAD]]
            + [f"  ... {left_out} more (all in --json)"]
            + [_event_line(e, n) for e, n in rows[-tail:]])
