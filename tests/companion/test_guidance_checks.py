"""The guidance's progress rules against the dock (unit scenario: dock at (100, 0, 10),
axis due north, mouth radius 0.6 m, funnel 1.2 m long, entrance angle 40 deg)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from companion.config import parse_scenario
from companion.guidance_checks import (
    CONE_CHECK_M,
    at_standoff,
    mouth_verdict,
    replan_trigger,
)
from companion.guidance_types import GuidanceConfig, Memory
from companion.telemetry import VehicleState
from tests.companion.test_guidance import SCENARIO

DOCK = (100.0, 0.0, 10.0)


@pytest.fixture(scope="module")
def cfg() -> GuidanceConfig:
    return GuidanceConfig.from_scenario(parse_scenario(SCENARIO))


def test_through_the_mouth_on_the_axis_holds_then_docks_past_the_throat(cfg) -> None:
    assert mouth_verdict(cfg, DOCK, (99.9, 0.1, 10.0), (100.1, 0.1, 10.0),
                         terminal=True).outcome == "hold"
    assert mouth_verdict(cfg, DOCK, (100.4, 0.1, 10.0), (100.6, 0.1, 10.0),
                         terminal=True).outcome == "hold"  # inside the funnel
    v = mouth_verdict(cfg, DOCK, (101.1, 0.1, 10.0), (101.3, 0.1, 10.0), terminal=False)
    assert v.outcome == "docked" and "past the throat" in v.reason


def test_crossing_the_mouth_plane_off_the_axis_aborts(cfg) -> None:
    v = mouth_verdict(cfg, DOCK, (99.8, 0.0, 10.7), (100.2, 0.0, 10.7), terminal=True)
    assert v.outcome == "abort" and "0.70 m off the axis" in v.reason
    # inside the mouth radius (0.6 m) but past its clearance (0.505 m with the hull's
    # 0.095 m): the hull meets the rim, which the emulator judges a collision; it held
    rim = mouth_verdict(cfg, DOCK, (99.8, 0.0, 10.55), (100.2, 0.0, 10.55), terminal=True)
    assert rim.outcome == "abort" and "0.55 m off the axis (clearance 0.51 m)" in rim.reason
    inside = mouth_verdict(cfg, DOCK, (99.8, 0.0, 10.5), (100.2, 0.0, 10.5), terminal=True)
    assert inside.outcome == "hold"
    beside = mouth_verdict(cfg, DOCK, (99.9, 2.9, 10.0), (100.1, 2.9, 10.0), terminal=False)
    assert beside.outcome == "abort"  # beside the rim: still an attempt at the dock
    # farther out than the crossing zone (3 m) a pass is manoeuvring, not judged
    assert mouth_verdict(cfg, DOCK, (99.9, 3.1, 10.0), (100.1, 3.1, 10.0),
                         terminal=False) is None


@pytest.mark.parametrize("behind", [(110.0, 46.0, 10.0), (130.0, 1.0, 10.0),
                                    (130.0, 0.2, 10.0)])
def test_behind_the_dock_is_not_a_pass_through_the_mouth(cfg, behind) -> None:
    # past the mouth plane without having gone through the mouth: a vehicle that starts
    # behind the dock used to abort at once (46 m off the axis) or, on the axis more than a
    # funnel's length behind it, to be taken for docked
    moving_on = (behind[0] + 0.1, behind[1], behind[2])
    moving_back = (behind[0] - 0.1, behind[1], behind[2])
    for terminal in (False, True):
        assert mouth_verdict(cfg, DOCK, None, behind, terminal=terminal) is None
        assert mouth_verdict(cfg, DOCK, behind, moving_on, terminal=terminal) is None
        assert mouth_verdict(cfg, DOCK, behind, moving_back, terminal=terminal) is None


def test_terminal_run_checks_the_approach_against_the_funnel_wall(cfg) -> None:
    # 2 m before the mouth the wall allows 0.6 - 0.095 + 2 tan(20 deg) = 1.23 m off the axis
    limit = cfg.mouth_radius_m - cfg.hull_radius_m + 2.0 * math.tan(math.radians(20.0))
    inside = mouth_verdict(cfg, DOCK, None, (98.0, limit - 0.05, 10.0), terminal=True)
    outside = mouth_verdict(cfg, DOCK, None, (98.0, limit + 0.05, 10.0), terminal=True)
    assert inside.outcome == "hold"
    assert outside.outcome == "abort" and "approach lost" in outside.reason
    # farther out than the check distance the wall is not judged; tracking does not judge it
    far = mouth_verdict(cfg, DOCK, None, (100.0 - CONE_CHECK_M - 1.0, 5.0, 10.0),
                         terminal=True)
    assert far.outcome == "hold"
    assert mouth_verdict(cfg, DOCK, None, (98.0, limit + 0.05, 10.0), terminal=False) is None


def _vehicle(p: tuple[float, float, float], v: tuple[float, float, float]) -> VehicleState:
    return VehicleState(t_boot_s=1.0, position_t_boot_s=1.0, attitude_t_boot_s=1.0,
                        position_ned_m=p, velocity_ned_mps=v, roll_rad=0.0, pitch_rad=0.0,
                        yaw_rad=math.pi, yaw_rate_rad_s=0.0, custom_mode=4,
                        mode_name="GUIDED", armed=True)


def test_standoff_is_reached_near_the_point_or_beyond_it_moving_away(cfg) -> None:
    point = (100.0 - cfg.standoff_m, 0.0, 10.0)
    assert at_standoff(cfg, DOCK, _vehicle((point[0] + 2.0, 0.5, 10.0), (1.0, 0, 0)), point)
    assert not at_standoff(cfg, DOCK, _vehicle((point[0] + 5.0, 0.0, 10.0), (-1.0, 0, 0)),
                           point)
    beyond = (point[0] - 5.0, 0.0, 10.0)
    assert at_standoff(cfg, DOCK, _vehicle(beyond, (-1.0, 0.0, 0.0)), point)
    assert not at_standoff(cfg, DOCK, _vehicle(beyond, (1.0, 0.0, 0.0)), point)
    # back past it but farther to the side than half as far as it is back from the mouth
    # (20 m back, 11 m off: where a back-off that turned away comes round): on to the point
    wide = (point[0] - 5.0, 11.0, 10.0)
    assert not at_standoff(cfg, DOCK, _vehicle(wide, (-1.0, 0.0, 0.0)), point)
    assert at_standoff(cfg, DOCK, _vehicle((point[0] - 5.0, 9.0, 10.0), (-1.0, 0.0, 0.0)),
                       point)


def test_replan_triggers_in_order_dock_moved_then_error_then_period(cfg) -> None:
    m = replace(Memory(), last_plan_t_s=100.0, dock_ned_m=DOCK, plan_dock_ned_m=DOCK)
    assert replan_trigger(cfg, m, 0.0, 101.0) == ""
    moved = replace(m, dock_ned_m=(100.0, 2.0, 10.0))
    assert replan_trigger(cfg, moved, 9.0, 101.0) == "dock moved 2.0 m"
    big = cfg.replan_error_m + 1.0
    # a large error waits for the least gap between plans, then triggers
    assert replan_trigger(cfg, m, big, 100.0 + 0.5 * cfg.min_replan_gap_s) == ""
    assert replan_trigger(cfg, m, big, 100.0 + cfg.min_replan_gap_s).startswith(
        "tracking error")
    assert replan_trigger(cfg, m, 0.0, 100.0 + cfg.replan_period_s) == "period"
