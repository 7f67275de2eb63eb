"""Which heartbeat is the autopilot's (mavlink.md)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from companion.identity import MAV_AUTOPILOT_INVALID, is_autopilot_heartbeat

MAV_TYPE_SUBMARINE, MAV_TYPE_GCS, MAV_TYPE_CAMERA = 12, 6, 30
MAV_TYPE_ANTENNA_TRACKER, MAV_TYPE_BATTERY, MAV_TYPE_WINCH = 5, 36, 42
MAV_AUTOPILOT_ARDUPILOTMEGA = 3


@dataclass
class Heartbeat:
    type: int = MAV_TYPE_SUBMARINE
    autopilot: int = MAV_AUTOPILOT_ARDUPILOTMEGA
    system: int = 1
    component: int = 1

    def get_srcSystem(self) -> int:  # noqa: N802 (pymavlink's name)
        return self.system

    def get_srcComponent(self) -> int:  # noqa: N802
        return self.component


def test_the_autopilot_of_any_system_until_one_is_learnt_then_only_that_one() -> None:
    assert is_autopilot_heartbeat(Heartbeat(system=7), 1, None)
    assert is_autopilot_heartbeat(Heartbeat(system=7), 1, 7)
    assert not is_autopilot_heartbeat(Heartbeat(system=8), 1, 7)


@pytest.mark.parametrize("hb", [
    Heartbeat(type=MAV_TYPE_GCS), Heartbeat(type=MAV_TYPE_CAMERA),
    Heartbeat(type=MAV_TYPE_ANTENNA_TRACKER), Heartbeat(type=MAV_TYPE_BATTERY),
    Heartbeat(type=MAV_TYPE_WINCH),
    Heartbeat(autopilot=MAV_AUTOPILOT_INVALID), Heartbeat(component=191),
    Heartbeat(system=255), Heartbeat(system=0),
], ids=["gcs", "camera", "antenna-tracker", "battery", "winch", "no-autopilot",
        "other-component", "system-255", "system-0"])
def test_not_the_autopilot(hb: Heartbeat) -> None:
    assert not is_autopilot_heartbeat(hb, 1, None)
