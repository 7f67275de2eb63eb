"""Who is who on the MAVLink network (mavlink.md): the companion's own identity, and the
rule that tells the autopilot's heartbeat from every other one.

The companion is component 191 of the vehicle's system; never system 255 (the ground
station) and never component 1 (the autopilot). The autopilot's heartbeat comes from the
autopilot component, names a real autopilot (not INVALID) and a vehicle type (not a GCS,
onboard controller, gimbal, camera ...), from a system 1..254: the configured one, or any
until one has been learnt.
"""

from __future__ import annotations

from typing import Any

COMPANION_COMPONENT_ID = 191
AUTOPILOT_COMPONENT_ID = 1
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
# MAV_TYPEs of what is not a vehicle, even with an autopilot field set (an ArduPilot antenna
# tracker heartbeats as component 1): antenna tracker 5, GCS 6, onboard controller 18,
# gimbal 26, ADS-B 27, camera 30, charging station 31, FLARM 32, servo 33, ODID 34,
# battery 36, parachute 37, log 38, OSD 39, IMU 40, GPS 41, winch 42, illuminator 44,
# gripper 48
NOT_VEHICLE_TYPES = frozenset({5, 6, 18, 26, 27, 30, 31, 32, 33, 34, *range(36, 43), 44, 48})


def is_autopilot_heartbeat(msg: Any, autopilot_component_id: int,
                           system_id: int | None) -> bool:
    """Whether the HEARTBEAT ``msg`` is the autopilot's (of ``system_id`` once known)."""
    sysid = msg.get_srcSystem()
    return (
        msg.autopilot != MAV_AUTOPILOT_INVALID
        and msg.type not in NOT_VEHICLE_TYPES
        and msg.get_srcComponent() == autopilot_component_id
        and 0 < sysid < 255
        and (system_id is None or sysid == system_id)
    )
