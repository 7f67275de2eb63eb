"""The review's figures, checked by their data and labels (not pixels)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from companion.review.plots import (
    plot_heading,
    plot_paths,
    plot_speeds,
    plot_timeline,
    plot_tracking,
    save_plots,
)
from companion.review.reader import open_recording
from companion.review.session_data import load_session
from companion.review.summary import summarize

SESSION = Path(__file__).resolve().parents[1] / "golden" / "session.mcap"


@pytest.fixture(scope="module")
def data():
    return load_session(open_recording(SESSION))


def lines(ax) -> dict[str, object]:
    return {ln.get_label(): ln for ln in ax.get_lines()}


def test_paths_top_view_shows_flown_planned_dock_and_zones(data) -> None:
    fig = plot_paths(data)
    top = fig.axes[0]
    got = lines(top)
    flown = got["flown"]
    assert np.array_equal(flown.get_xdata(), data.states.position_ned_m[:, 1])  # east
    assert np.array_equal(flown.get_ydata(), data.states.position_ned_m[:, 0])  # north
    plan0 = np.asarray(data.plans[0]["trajectory"]["position_ned_m"])
    assert np.array_equal(got["planned 0 (start)"].get_ydata(), plan0[:, 0])
    assert "planned 1 (tracking error)" in got
    assert list(got["dock"].get_xdata()) == [75.0] and list(got["dock"].get_ydata()) == [150.0]
    circles = [(p.center, p.radius) for p in top.patches]
    assert circles == [((55.0, 80.0), 8.0), ((68.0, 105.0), 6.0), ((62.0, 125.0), 7.0)]
    assert fig.axes[1].name == "3d"
    # the 3-D box at true scale across (the default cube made the spheres tall ellipsoids)
    east, north, _up = fig.axes[1].get_box_aspect()
    span = np.ptp(np.vstack([data.track.position_ned_m,
                             *[np.asarray(p["trajectory"]["position_ned_m"]) for p in data.plans],
                             [[80.0 + 8.0, 55.0 + 8.0, 0.0], [80.0 - 8.0, 55.0 - 8.0, 0.0],
                              [125.0 + 7.0, 62.0 + 7.0, 0.0]]]), axis=0)
    assert east / north == pytest.approx(span[1] / span[0], rel=1e-6)


def test_paths_draw_the_last_dock_estimate_when_off_the_configured_dock(tmp_path) -> None:
    from companion.session_log import SessionLog  # noqa: PLC0415

    config = (Path(__file__).resolve().parents[2] / "configs" / "paper.toml").read_text()
    for east_m, drawn in ((78.0, True), (75.0, False)):  # the configured dock is at east 75
        log = SessionLog.open(tmp_path / str(drawn), "paper", config, "v", {})
        log.dock_estimate(1.0, [150.0, east_m, 10.0], "beacon")
        log.vehicle_state(10.0, [60.0, 50.0, 5.0], [1.0, 0.0, 0.0], 0, 0, 0, 0, "GUIDED",
                          True)
        log.close()
        fig = plot_paths(load_session(open_recording(log.path)))
        got = lines(fig.axes[0])
        assert ("dock estimate (last)" in got) is drawn
        if drawn:
            mark = got["dock estimate (last)"]
            assert (list(mark.get_xdata()), list(mark.get_ydata())) == ([78.0], [150.0])


def test_speeds_against_the_vehicle_bounds(data) -> None:
    fig = plot_speeds(data)
    surge, sway = lines(fig.axes[0]), lines(fig.axes[1])
    assert surge["surge_max"].get_ydata()[0] == 2.0
    assert surge["surge_min"].get_ydata()[0] == 0.5
    assert sway["sway_max"].get_ydata()[0] == 0.3
    # flown through the water against the bounds, as the plans are: the ground velocity
    # less the scenario's current (0.35 m/s to the north-east), in the body frame
    # at the rows that brought a new position (an attitude-only row paired the last
    # position's velocity with a newer heading)
    u = np.asarray(surge["surge flown"].get_ydata())
    v = np.asarray(sway["sway flown"].get_ydata())
    st = data.track
    assert np.array_equal(surge["surge flown"].get_xdata(), st.t_boot_s)
    c = 0.35 * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0])
    w = st.velocity_ned_mps - c
    cy, sy = np.cos(st.yaw_rad), np.sin(st.yaw_rad)
    cp, sp = np.cos(st.pitch_rad), np.sin(st.pitch_rad)
    horiz = cy * w[:, 0] + sy * w[:, 1]
    np.testing.assert_allclose(u, cp * horiz - sp * w[:, 2], atol=1e-12)
    np.testing.assert_allclose(v, -sy * w[:, 0] + cy * w[:, 1], atol=1e-12)
    t = st.t_boot_s
    # holding still before the flight, heading north-east into it: the current flows
    # past, 0.35 m/s astern through the water (over ground it was 0)
    still = t < 102.0
    assert np.allclose(u[still], -0.35 * np.cos(st.yaw_rad[still] - math.pi / 4), atol=1e-9)
    assert "through the water" in fig.axes[0].get_title()


def test_speeds_through_the_water_take_the_truths_current(data, tmp_path) -> None:
    # with --truth the emulator's current (here one that turns half way) replaces the
    # scenario's: a changed current read against the scenario's showed sway past its bound
    from sitl_sim.truth_log import TruthLog  # noqa: PLC0415

    log = TruthLog.open(tmp_path / "truth.mcap", "")
    t0, t1 = float(data.track.t_boot_s[0]), float(data.track.t_boot_s[-1])
    for t, c in ((t0, (0.0, 0.3, 0.0)), (0.5 * (t0 + t1), (0.0, 0.3, 0.0)),
                 (0.5 * (t0 + t1) + 1e-3, (-0.3, 0.0, 0.0)), (t1, (-0.3, 0.0, 0.0))):
        log.current(t, c)
    log.close()
    with_truth = dataclasses.replace(data, truth=open_recording(tmp_path / "truth.mcap"))
    fig = plot_speeds(with_truth)
    assert fig.axes[0].get_title() == "flown: through the water (the truth's current)"
    v = np.asarray(lines(fig.axes[1])["sway flown"].get_ydata())
    st = data.track
    late = st.t_boot_s > 0.5 * (t0 + t1) + 1e-3
    c = np.where(late[:, None], [-0.3, 0.0, 0.0], [0.0, 0.3, 0.0])
    w = st.velocity_ned_mps - c
    want = -np.sin(st.yaw_rad) * w[:, 0] + np.cos(st.yaw_rad) * w[:, 1]
    np.testing.assert_allclose(v, want, atol=1e-12)


def test_heading_rate_against_the_yaw_rate_bound(data) -> None:
    fig = plot_heading(data)
    rate = lines(fig.axes[1])
    assert rate["yaw_rate_max"].get_ydata()[0] == pytest.approx(10.0)
    assert np.allclose(rate["heading rate flown"].get_ydata(),
                       np.degrees(data.states.yaw_rate_rad_s))
    heading = lines(fig.axes[0])["heading flown"].get_ydata()
    assert np.nanmax(np.abs(heading)) <= 180.0
    commanded = lines(fig.axes[0])["heading setpoint"]
    assert np.array_equal(commanded.get_xdata(), data.setpoints.t_boot_s)
    assert np.array_equal(commanded.get_ydata(), np.degrees(data.setpoints.yaw_rad))


def test_tracking_figure_axes_and_error(data) -> None:
    fig = plot_tracking(data)
    assert len(fig.axes) == 4
    for k, name in enumerate(("north", "east", "down")):
        got = lines(fig.axes[k])
        assert np.array_equal(got[f"setpoint {name}"].get_ydata(),
                              data.setpoints.position_ned_m[:, k])
        assert np.array_equal(got[f"actual {name}"].get_ydata(),
                              data.states.position_ned_m[:, k])
    err = lines(fig.axes[3])["tracking error"].get_ydata()
    assert float(np.nanmax(err)) == pytest.approx(summarize(data)["tracking_error_m"]["max"],
                                                  abs=1e-3)
    shaded = [p.get_label() for p in fig.axes[3].patches
              if p.get_label() and not p.get_label().startswith("_")]
    assert shaded == ["state waiting", "state planning", "state tracking", "state replanning",
                      "state terminal", "state docked"]


def test_the_tracking_error_line_breaks_where_samples_are_left_out() -> None:
    from companion.review.plots import _broken_at_gaps  # noqa: PLC0415

    t = np.array([0.0, 0.1, 0.2, 2.5, 2.6, 2.7])  # 2.3 s left out (a link loss)
    bt, by = _broken_at_gaps(t, np.ones(6))
    assert np.isnan(bt[3]) and np.isnan(by[3])  # a break, not a line across
    assert np.array_equal(bt[~np.isnan(bt)], t) and bt.size == 7
    even = np.arange(10) * 0.1
    assert np.array_equal(_broken_at_gaps(even, even)[0], even)  # no gap, no break


def test_timeline_places_every_event(data) -> None:
    fig = plot_timeline(data)
    got = lines(fig.axes[0])
    logs = got["log event"].get_xdata()
    states = got["guidance state"].get_xdata()
    assert len(logs) == 5 and len(states) == 7
    # the autopilot's lane: its mode at the start and its change to GUIDED, its arming
    assert list(got["autopilot mode"].get_xdata()) == pytest.approx([100.0, 101.0])
    assert list(got["arming"].get_xdata()) == pytest.approx([100.5])
    assert set(got["autopilot mode"].get_ydata()) == set(got["arming"].get_ydata()) == {2.0}
    assert all(math.isfinite(t) for t in logs)
    # the last log event ("outcome: docked") is placed on the vehicle clock at docking
    assert logs[-1] == pytest.approx(data.guidance[-1]["t_boot_s"], abs=0.05)
    # each event numbered on the plot, in time order, and listed by its number below it
    events = sorted(data.events, key=lambda e: e.t_boot_s)
    numbers = [t.get_text() for t in fig.axes[0].texts]
    assert numbers == [str(n) for n in range(1, len(events) + 1)]
    (listing,) = fig.axes[1].texts
    rows = listing.get_text().splitlines()
    assert len(rows) == len(events)
    for n, (row, e) in enumerate(zip(rows, events, strict=True), 1):
        assert row.split()[0] == str(n) and row.endswith(e.text) and e.kind in row
    assert any(r.endswith("terminal -> docked: dock judge: docked") for r in rows)
    assert any(r.endswith("mode    mode GUIDED (was MANUAL)") for r in rows)
    assert rows[-1].endswith("outcome: docked")


def test_the_timeline_lists_copies_once_and_long_sessions_in_part(data) -> None:
    import dataclasses  # noqa: PLC0415

    from companion.review.events import Event  # noqa: PLC0415
    from companion.review.plots import TIMELINE_ROWS  # noqa: PLC0415

    verdict = [Event(50.0 + 0.1 * k, "log", 6, "autopilot says: Dock: docked") for k in range(3)]
    many = [Event(float(k), "log", 6, f"event {k}") for k in range(TIMELINE_ROWS + 5)]
    fig = plot_timeline(dataclasses.replace(data, events=many + verdict))
    rows = fig.axes[1].texts[0].get_text().splitlines()
    assert len(rows) == TIMELINE_ROWS + 1
    assert rows[-1].strip() == "... and 6 more events (all in the summary's --json)"
    fig = plot_timeline(dataclasses.replace(data, events=verdict))
    (row,) = fig.axes[1].texts[0].get_text().splitlines()
    assert row.endswith("autopilot says: Dock: docked  (x3)")


def test_the_numbers_of_near_events_are_stacked(data) -> None:
    # four log events 0.1 s apart in a 100 s session, then one far: the four numbers take
    # rising heights in turn (side by side they read as one), the far one the lowest
    import dataclasses  # noqa: PLC0415

    from companion.review.events import Event  # noqa: PLC0415

    events = [Event(10.0 + 0.1 * k, "log", 6, f"near {k}") for k in range(4)]
    events += [Event(110.0, "log", 6, "far")]
    fig = plot_timeline(dataclasses.replace(data, events=events))
    heights = [t.xyann[1] for t in fig.axes[0].texts]
    assert heights == [6, 14, 22, 6, 6]


def test_save_plots_writes_every_figure(data, tmp_path) -> None:
    paths = save_plots(data, tmp_path)
    assert [p.name for p in paths] == ["paths.png", "speeds.png", "heading.png",
                                       "tracking.png", "timeline.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
