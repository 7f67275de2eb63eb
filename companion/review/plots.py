"""Figures of a flown session (the paper's Figs. 3-5 and the tracking views).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no global
figure state; the Agg canvas renders it), so tests can read the line data and labels.
Times on the x axes are vehicle time (``t_boot_s``).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from mpl_toolkits.mplot3d.axes3d import Axes3D

from companion.atomic_write import write_set_atomic
from companion.errors import LogError
from companion.geometry import ned_to_body
from companion.plot_scale import box_aspect, few_ticks
from companion.review.events import collapse_copies, shortened
from companion.review.session_data import SessionData
from companion.review.summary import DOCK_MOVED_M, tracking_error

# One colour per guidance state, the same in every figure and session: the calm states
# cool, docked gold, the ways out of a docking warm (tracking and docked were two near
# identical beiges when colours went by order of appearance)
STATE_COLORS = {"waiting_link": "#e4e4e4", "waiting_guided": "#dde8f5",
                "planning": "#e8ddf5", "tracking": "#e3f2e0", "terminal": "#bfe5b8",
                "docked": "#f5dc8c", "paused": "#d6e3e8", "link_lost": "#f5c4c4",
                "abort": "#f5d2a8", "failed": "#e89090"}
_OTHER_STATE_COLORS = ("#ddf5f2", "#f5e6dd", "#eddff5", "#f0f5dd")  # names of older logs


def _shade_states(ax: Axes, data: SessionData) -> None:
    """Guidance states as background spans, each name labelled once."""
    seen: set[str] = set()
    others: dict[str, str] = {}
    for t0, t1, name in data.state_intervals():
        c = STATE_COLORS.get(name) or others.setdefault(
            name, _OTHER_STATE_COLORS[len(others) % len(_OTHER_STATE_COLORS)])
        ax.axvspan(t0, t1, color=c, alpha=0.6, lw=0,
                   label=None if name in seen else f"state {name}")
        seen.add(name)


LEGEND_STATES_PER_ROW = 6


def _legends(fig: Figure, axes: list[Axes]) -> None:
    """A legend of its lines beside each axis (inside, it covered the end of the approach,
    where the plans' curves end), and the states' once, above the figure."""
    for ax in axes:
        ax.legend(handles=list(ax.get_lines()), fontsize=7, loc="upper left",
                  bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    spans = [p for p in axes[0].patches
             if p.get_label() and not str(p.get_label()).startswith("_")]
    if spans:
        rows = math.ceil(len(spans) / LEGEND_STATES_PER_ROW)
        top = 1.0 - (0.1 + 0.2 * rows) / fig.get_figheight()  # inches kept for the legend
        fig.set_layout_engine("tight", rect=(0.0, 0.0, 1.0, top))
        fig.legend(handles=spans, loc="upper center", ncols=min(len(spans),
                   LEGEND_STATES_PER_ROW), fontsize=7, frameon=False)


def _plans(data: SessionData) -> list[tuple[str, np.ndarray, dict[str, list[float]]]]:
    out = []
    for i, p in enumerate(data.plans):
        traj = p["trajectory"]
        pos = np.asarray(traj["position_ned_m"], dtype=float).reshape(-1, 3)
        out.append((f"planned {i} ({p['trigger']})", pos, traj))
    return out


def plot_paths(data: SessionData) -> Figure:
    """Planned against flown path: top view (east, north) and 3-D (depth down)."""
    fig = Figure(figsize=(13, 6))
    top = fig.add_subplot(1, 2, 1)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    flown = data.track.position_ned_m
    for label, pos, _traj in _plans(data):
        top.plot(pos[:, 1], pos[:, 0], "--", label=label)
        ax3.plot(pos[:, 1], pos[:, 0], pos[:, 2], "--", label=label)
    top.plot(flown[:, 1], flown[:, 0], "-", color="k", label="flown")
    ax3.plot(flown[:, 1], flown[:, 0], flown[:, 2], "-", color="k", label="flown")
    sc = data.scenario
    if sc is not None:
        u, v = np.meshgrid(np.linspace(0, 2 * math.pi, 24), np.linspace(0, math.pi, 12))
        for i, z in enumerate(sc.no_fly):
            n, e, d = z.center_ned_m
            top.add_patch(Circle((e, n), z.radius_m, color="r", alpha=0.3,
                                 label="no-fly" if i == 0 else None))
            ax3.plot_wireframe(e + z.radius_m * np.cos(u) * np.sin(v),
                               n + z.radius_m * np.sin(u) * np.sin(v),
                               d + z.radius_m * np.cos(v), color="r", alpha=0.25, lw=0.5)
        dn, de, dd = sc.dock.position_ned_m
        axis = sc.dock.axis_ned
        top.plot([de], [dn], "s", color="orange", label="dock")
        top.plot([de - 15 * axis[1], de], [dn - 15 * axis[0], dn], ":", color="orange",
                 label="dock axis")
        ax3.plot([de], [dn], [dd], "s", color="orange", label="dock")
        sn, se, _sd = sc.start.position_ned_m
        top.plot([se], [sn], "o", color="g", label="start")
        # where the companion last estimated the dock, when off the configured one: the
        # plans and the flight end there (3 m east, and the figure drew only the config's)
        estimates = data.recording.json("/dock/estimate")
        if estimates:
            en, ee, ed = (float(x) for x in estimates[-1]["position_ned_m"])
            if math.dist((en, ee, ed), (dn, de, dd)) > DOCK_MOVED_M:
                top.plot([ee - 15 * axis[1], ee], [en - 15 * axis[0], en], ":", color="purple")
                top.plot([ee], [en], "D", color="purple", label="dock estimate (last)")
                ax3.plot([ee], [en], [ed], "D", color="purple", label="dock estimate (last)")
    top.set_xlabel("east [m]")
    top.set_ylabel("north [m]")
    top.set_aspect("equal", adjustable="datalim")
    top.set_title("top view")
    top.legend(fontsize=7)
    box = box_aspect([flown, *(pos for _l, pos, _t in _plans(data))],
                     [] if sc is None else [(z.center_ned_m, z.radius_m) for z in sc.no_fly])
    stretch = 1
    if box is not None:
        aspect, stretch = box
        ax3.set_box_aspect(aspect)
    if isinstance(ax3, Axes3D):
        few_ticks(ax3)
    ax3.set_xlabel("east [m]")
    ax3.set_ylabel("north [m]")
    ax3.set_zlabel("depth [m]")
    ax3.invert_zaxis()
    ax3.set_title("3-D" + ("" if stretch == 1 else f" (vertical x{stretch})"))
    return fig


def water_velocity_body(data: SessionData) -> tuple[np.ndarray, np.ndarray, str]:
    """The flown velocity through the water in the body frame at the rows that brought a
    new position: their ``t_boot_s`` (N,), the velocity (N, 3), and what it is. The ground
    velocity less the current: the truth log's (``/truth/current``, on the same vehicle
    clock) when given, else the scenario's (the one the plans were made for), else none
    (over ground). The bounds are through the water, as the plans' body velocities are:
    over ground, a plan riding surge_max in the demo's following current showed 2.3 m/s
    flown against 2.0. (Every row, attitude-only ones too, paired a position's velocity
    with a newer heading: a band of 0.03 m/s of sway in turns.)"""
    st = data.track
    pitch = np.nan_to_num(st.pitch_rad)
    truth = data.truth.json("/truth/current") if data.truth is not None else []
    if truth:
        tc = np.array([float(m["time_s"]) for m in truth])
        cc = np.array([m["current_ned_mps"] for m in truth], dtype=float)
        current = np.column_stack([np.interp(st.t_boot_s, tc, cc[:, k]) for k in range(3)])
        how = "through the water (the truth's current)"
    elif data.scenario is not None:
        current = np.broadcast_to(data.scenario.current.velocity_ned, st.velocity_ned_mps.shape)
        how = "through the water (the scenario's current)"
    else:
        current = np.zeros_like(st.velocity_ned_mps)
        how = "over ground (no scenario in the log)"
    return st.t_boot_s, ned_to_body(st.yaw_rad, pitch, st.velocity_ned_mps - current), how


def plot_speeds(data: SessionData) -> Figure:
    """Surge and sway (flown through the water, see :func:`water_velocity_body`, and
    planned) against the bounds."""
    fig = Figure(figsize=(10, 6))
    ax_u, ax_v = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2, sharex=None)
    t, body, how = water_velocity_body(data)
    for ax in (ax_u, ax_v):
        _shade_states(ax, data)
    ax_u.plot(t, body[:, 0], "k-", label="surge flown")
    ax_v.plot(t, body[:, 1], "k-", label="sway flown")
    ax_u.set_title(f"flown: {how}", fontsize=8)
    for label, _pos, traj in _plans(data):
        b = np.asarray(traj["body_velocity_mps"], dtype=float).reshape(-1, 3)
        ts = np.asarray(traj["t_s"], dtype=float)
        ax_u.plot(ts, b[:, 0], "--", label=f"surge {label}")
        ax_v.plot(ts, b[:, 1], "--", label=f"sway {label}")
    if data.scenario is not None:
        v = data.scenario.vehicle
        ax_u.axhline(v.surge_max_mps, color="r", ls=":", label="surge_max")
        ax_u.axhline(v.surge_min_mps, color="r", ls="-.", label="surge_min")
        ax_v.axhline(v.sway_max_mps, color="r", ls=":", label="sway_max")
        ax_v.axhline(-v.sway_max_mps, color="r", ls=":", label="-sway_max")
    ax_u.set_ylabel("surge u [m/s]")
    ax_v.set_ylabel("sway v [m/s]")
    ax_v.set_xlabel("vehicle time [s]")
    _legends(fig, [ax_u, ax_v])
    return fig


def plot_heading(data: SessionData) -> Figure:
    """Heading and heading rate (flown and planned) against the yaw-rate bound."""
    fig = Figure(figsize=(10, 6))
    ax_h, ax_r = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    for ax in (ax_h, ax_r):
        _shade_states(ax, data)
    t = data.states.t_boot_s
    ax_h.plot(t, np.degrees(data.states.yaw_rad), "k-", label="heading flown")
    # what the vehicle was asked for at each instant (a plan's own clock is its request's)
    sp = data.setpoints
    ax_h.plot(sp.t_boot_s, np.degrees(sp.yaw_rad), "r.", ms=2, label="heading setpoint")
    ax_r.plot(t, np.degrees(data.states.yaw_rate_rad_s), "k-", label="heading rate flown")
    for label, _pos, traj in _plans(data):
        ts = np.asarray(traj["t_s"], dtype=float)
        ax_h.plot(ts, np.degrees(np.asarray(traj["yaw_rad"], dtype=float)), "--",
                  label=f"heading {label}")
        ax_r.plot(ts, np.degrees(np.asarray(traj["yaw_rate_rad_s"], dtype=float)), "--",
                  label=f"heading rate {label}")
    if data.scenario is not None:
        bound = math.degrees(data.scenario.vehicle.yaw_rate_max_rad_s)
        ax_r.axhline(bound, color="r", ls=":", label="yaw_rate_max")
        ax_r.axhline(-bound, color="r", ls=":", label="-yaw_rate_max")
    ax_h.set_ylabel("heading [deg]")
    ax_r.set_ylabel("heading rate [deg/s]")
    ax_r.set_xlabel("vehicle time [s]")
    _legends(fig, [ax_h, ax_r])
    return fig


def _broken_at_gaps(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``t`` and ``y`` (K,) with a NaN between samples more than twice the usual step
    apart, so a line is not drawn across times the error leaves out (a straight line ran
    over 2.3 s of a link loss)."""
    if t.size < 3:
        return t, y
    steps = np.diff(t)
    cut = np.flatnonzero(steps > 2.0 * float(np.median(steps))) + 1
    return np.insert(t, cut, np.nan), np.insert(y, cut, np.nan)


def plot_tracking(data: SessionData) -> Figure:
    """Setpoint against actual per NED axis, and the tracking error, states shaded."""
    fig = Figure(figsize=(10, 9))
    axes = [fig.add_subplot(4, 1, k + 1) for k in range(4)]
    st, sp = data.track, data.setpoints
    for k, name in enumerate(("north", "east", "down")):
        ax = axes[k]
        _shade_states(ax, data)
        ax.plot(sp.t_boot_s, sp.position_ned_m[:, k], "r.", ms=2, label=f"setpoint {name}")
        ax.plot(st.t_boot_s, st.position_ned_m[:, k], "k-", lw=1, label=f"actual {name}")
        ax.set_ylabel(f"{name} [m]")
    t_err, err = _broken_at_gaps(*tracking_error(data))
    _shade_states(axes[3], data)
    axes[3].plot(t_err, err, "b-", label="tracking error")
    axes[3].set_ylabel("error [m]")
    axes[3].set_xlabel("vehicle time [s]")
    _legends(fig, axes)
    return fig


TIMELINE_ROWS = 40  # events listed under the timeline; the rest are counted
TIMELINE_TEXT = 120  # characters of an event's text listed
TIMELINE_NEAR_SHARE = 0.015  # of the time shown: numbers nearer than this are stacked
TIMELINE_LEVELS = 3  # heights the numbers of near events take in turn


_TIMELINE_LANES = (("log", 0.0, "^", "log event"), ("state", 1.0, "o", "guidance state"),
                   ("mode", 2.0, "s", "autopilot mode"), ("arming", 2.0, "D", "arming"))
_LANE_Y = {kind: y for kind, y, _marker, _label in _TIMELINE_LANES}


def plot_timeline(data: SessionData) -> Figure:
    """Events (``/log``), guidance state changes and the autopilot's mode and arming against
    vehicle time, numbered, and listed by number under the plot (a label beside each marker
    overlapped its neighbours and ran off the figure)."""
    rows = collapse_copies(data.events)
    shown = rows[:TIMELINE_ROWS]
    listed_in = 0.16 * (len(shown) + 1)  # inches: a row each, and one for the rest
    fig = Figure(figsize=(10, 3.0 + listed_in))
    ax, listing = fig.subplots(2, 1, height_ratios=[3.0, listed_in])
    _shade_states(ax, data)
    for kind, y, marker, label in _TIMELINE_LANES:
        evs = [e for e in data.events if e.kind == kind]
        ax.plot([e.t_boot_s for e in evs], [y] * len(evs), marker, ls="none", label=label)
    # numbers of events close in time on one lane are stacked (side by side they overlapped,
    # "5" and "6" read as one "56")
    times = [e.t_boot_s for e, _ in shown]
    near = TIMELINE_NEAR_SHARE * (max(times) - min(times)) if times else 0.0
    last: dict[str, tuple[float, int]] = {}
    for n, (e, _copies) in enumerate(shown, 1):
        t_prev, level = last.get(e.kind, (-math.inf, -1))
        level = (level + 1) % TIMELINE_LEVELS if e.t_boot_s - t_prev < near else 0
        last[e.kind] = (e.t_boot_s, level)
        ax.annotate(str(n), (e.t_boot_s, _LANE_Y.get(e.kind, 0.0)), fontsize=7,
                    xytext=(0, 6 + 8 * level), textcoords="offset points", ha="center")
    ax.set_yticks([0.0, 1.0, 2.0], ["log", "state", "autopilot"])
    ax.set_ylim(-0.5, 3.0)
    ax.set_xlabel("vehicle time [s]")
    ax.legend(fontsize=7, loc="upper left", ncols=4)
    listing.axis("off")
    lines = [f"{n:>3}  {e.t_boot_s:8.1f} s  {e.kind:<6}  {shortened(e.text, TIMELINE_TEXT)}"
             + (f"  (x{copies})" if copies > 1 else "")
             for n, (e, copies) in enumerate(shown, 1)]
    if len(rows) > len(shown):
        lines.append(f"     ... and {len(rows) - len(shown)} more events (all in the summary's "
                     "--json)")
    listing.text(0.0, 1.0, "\n".join(lines), family="monospace", fontsize=6.5, va="top",
                 ha="left", transform=listing.transAxes)
    return fig


FIGURES = {"paths": plot_paths, "speeds": plot_speeds, "heading": plot_heading,
           "tracking": plot_tracking, "timeline": plot_timeline}


def figure_png(fig: Figure) -> bytes:
    """A figure laid out (by its own layout engine when it has one) and rendered as PNG."""
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    out = io.BytesIO()
    fig.savefig(out, format="png", dpi=110)
    return out.getvalue()


def save_plots(data: SessionData, out_dir: str | Path) -> list[Path]:
    """Write every figure as ``<name>.png``, all or none; returns the files. LogError names
    the folder or the file that failed."""
    folder = Path(out_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LogError(f"{folder}: cannot create ({exc.strerror or exc})") from exc
    files = {folder / f"{name}.png": figure_png(build(data)) for name, build in FIGURES.items()}
    try:
        write_set_atomic(files)
    except OSError as exc:  # its message names the file
        raise LogError(exc.strerror or str(exc)) from exc
    return list(files)
