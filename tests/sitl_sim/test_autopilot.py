"""ArduSub's mode, arming, command and GUIDED setpoint rules, checked without sockets."""

from __future__ import annotations

import math

import pytest

from sitl_sim.autopilot import (
    FORCE_ARM_MAGIC,
    Autopilot,
    AutopilotConfig,
    FailsafeAction,
    Mode,
    hold_in,
)
from sitl_sim.autopilot_messages import CommandLong, MavResult, PositionTarget
from sitl_sim.control import Hold
from sitl_sim.physics import TruthState

POS_VEL_YAW = 2496
POS_ONLY = 3576
VEL_ONLY = 3527
POS_VEL_ACC = 3072


def truth(position: tuple[float, float, float] = (10.0, 20.0, 5.0), yaw: float = 0.0
          ) -> TruthState:
    return TruthState(time_s=0.0, position_ned_m=position, velocity_ned_mps=(0.0, 0.0, 0.0),
                      velocity_body_mps=(0.0, 0.0, 0.0), roll_rad=0.0, pitch_rad=0.0,
                      yaw_rad=yaw, rates_body_rad_s=(0.0, 0.0, 0.0),
                      current_ned_mps=(0.0, 0.0, 0.0), propeller_thrust_n=0.0, rudder_rad=0.0,
                      stern_plane_rad=0.0)


def cmd(command: int, *params: float) -> CommandLong:
    p = (*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[:7]
    return CommandLong(command, p)  # type: ignore[arg-type]


def guided_armed(**cfg: object) -> Autopilot:
    ap = Autopilot(AutopilotConfig(**cfg))  # type: ignore[arg-type]
    assert ap.handle_command(cmd(176, 1, 4), 0.0, truth()) == MavResult.ACCEPTED
    assert ap.handle_command(cmd(400, 1), 0.0, truth()) == MavResult.ACCEPTED
    return ap


def test_boots_disarmed_in_manual_with_ardusub_base_mode() -> None:
    st = Autopilot(AutopilotConfig()).status(0.0)
    assert (st.mode, st.armed, st.failsafe) == (Mode.MANUAL, False, False)
    assert st.base_mode & 1 and not st.base_mode & 128 and not st.base_mode & 8
    # as ArduSub's GCS_MAVLINK_Sub::base_mode: stabilize (16) and manual input (64) always
    assert st.base_mode == 1 | 16 | 64


def test_guided_needs_a_position_estimate() -> None:
    ap = Autopilot(AutopilotConfig(ekf_origin_delay_s=10.0))
    assert ap.handle_command(cmd(176, 1, 4), 5.0, truth()) == MavResult.FAILED
    assert ap.status(5.0).mode == Mode.MANUAL
    assert ap.handle_command(cmd(176, 1, 4), 10.0, truth()) == MavResult.ACCEPTED
    assert ap.status(10.0).base_mode & 8


def test_a_position_loss_window_has_no_position_and_no_guided() -> None:
    ap = Autopilot(AutopilotConfig(position_lost_s=(20.0, 23.0)))
    assert [ap.position_ok(t) for t in (19.9, 20.0, 22.9, 23.0)] == [True, False, False, True]
    assert ap.handle_command(cmd(176, 1, 4), 21.0, truth()) == MavResult.FAILED
    assert ap.handle_command(cmd(176, 1, 4), 23.0, truth()) == MavResult.ACCEPTED


@pytest.mark.parametrize("mode", [1, 3, 7, 20, 21, 99])
def test_modes_not_emulated_are_refused(mode: int) -> None:
    ap = Autopilot(AutopilotConfig())
    assert ap.handle_command(cmd(176, 1, mode), 0.0, truth()) == MavResult.FAILED
    assert ap.status(0.0).mode == Mode.MANUAL


def test_set_mode_without_custom_flag_is_denied() -> None:
    ap = Autopilot(AutopilotConfig())
    assert ap.handle_set_mode(0, 4, 0.0, truth()) == MavResult.DENIED
    assert ap.handle_set_mode(1, 2, 0.0, truth()) == MavResult.ACCEPTED
    assert ap.status(0.0).mode == Mode.ALT_HOLD


def test_arm_disarm_results_and_force_magic() -> None:
    ap = Autopilot(AutopilotConfig())
    assert ap.handle_command(cmd(400, 1), 0.0, truth()) == MavResult.ACCEPTED
    assert ap.handle_command(cmd(400, 1), 0.0, truth()) == MavResult.ACCEPTED  # already armed
    assert ap.status(0.0).armed and ap.status(0.0).base_mode & 128
    assert ap.handle_command(cmd(400, 0, 21196), 0.0, truth()) == MavResult.ACCEPTED
    assert not ap.status(0.0).armed
    assert ap.handle_command(cmd(400, 0.5), 0.0, truth()) == MavResult.UNSUPPORTED
    assert ap.handle_command(cmd(400, 1, FORCE_ARM_MAGIC), 0.0, truth()) == MavResult.ACCEPTED
    assert ap.status(0.0).armed


def test_unknown_commands_are_unsupported() -> None:
    assert Autopilot(AutopilotConfig()).handle_command(cmd(31000), 0.0, truth()) == \
        MavResult.UNSUPPORTED


def test_entering_guided_holds_the_current_position_and_heading() -> None:
    ap = guided_armed()
    tgt = ap.update(0.0, truth())
    assert tgt is not None
    assert tgt.position_ned_m == (10.0, 20.0, 5.0) and tgt.yaw_rad == 0.0


def test_setpoints_outside_guided_are_dropped() -> None:
    ap = Autopilot(AutopilotConfig())
    ap.handle_command(cmd(176, 1, 2), 0.0, truth())
    ap.handle_command(cmd(400, 1), 0.0, truth())
    sp = PositionTarget(1, POS_VEL_YAW, (50.0, 0.0, 5.0), (1.0, 0.0, 0.0))
    assert not ap.handle_setpoint(sp, 0.0, truth())
    assert ap.update(0.1, truth()) is None
    assert ap.status(0.1).setpoints_dropped == 1


def test_position_velocity_yaw_in_local_ned_becomes_the_target() -> None:
    ap = guided_armed()
    sp = PositionTarget(1, POS_VEL_YAW, (50.0, 1.0, 6.0), (1.0, 0.1, 0.0), yaw_rad=0.3)
    assert ap.handle_setpoint(sp, 1.0, truth())
    tgt = ap.update(1.1, truth())
    assert tgt is not None
    assert tgt.position_ned_m == (50.0, 1.0, 6.0)
    assert tgt.velocity_ned_mps == (1.0, 0.1, 0.0)
    assert tgt.yaw_rad == pytest.approx(0.3)
    assert tgt.accel_ned_mps2 is None and tgt.yaw_rate_rad_s is None


def test_any_ignore_bit_ignores_its_whole_group() -> None:
    ap = guided_armed()
    sp = PositionTarget(1, POS_VEL_YAW | 4, (50.0, 1.0, 6.0), (1.0, 0.0, 0.0))  # z ignored
    assert ap.handle_setpoint(sp, 1.0, truth())
    tgt = ap.update(1.0, truth())
    assert tgt is not None and tgt.position_ned_m is None
    assert tgt.velocity_ned_mps == (1.0, 0.0, 0.0)


def test_body_and_offset_frames_are_offsets_from_the_current_position() -> None:
    ap = guided_armed()
    here = truth((10.0, 20.0, 5.0), yaw=math.pi / 2)  # facing east
    assert ap.handle_setpoint(PositionTarget(8, POS_ONLY, (3.0, 0.0, 1.0)), 1.0, here)
    tgt = ap.update(1.0, here)
    assert tgt is not None and tgt.position_ned_m == pytest.approx((10.0, 23.0, 6.0))
    assert ap.handle_setpoint(PositionTarget(7, POS_ONLY, (3.0, 0.0, 1.0)), 1.0, here)
    tgt = ap.update(1.0, here)
    assert tgt is not None and tgt.position_ned_m == pytest.approx((13.0, 20.0, 6.0))
    assert ap.handle_setpoint(PositionTarget(9, VEL_ONLY, velocity=(1.0, 0.0, 0.0)), 1.0, here)
    tgt = ap.update(1.0, here)
    assert tgt is not None and tgt.velocity_ned_mps == pytest.approx((0.0, 1.0, 0.0))


@pytest.mark.parametrize("frame", [0, 3, 6, 11, 21])
def test_other_frames_are_dropped(frame: int) -> None:
    ap = guided_armed()
    assert not ap.handle_setpoint(PositionTarget(frame, POS_ONLY, (1.0, 2.0, 3.0)), 1.0,
                                  truth())


def test_acceleration_is_dropped_up_to_4_7() -> None:
    ap = guided_armed(accel_with_posvel=False)
    sp = PositionTarget(1, POS_VEL_ACC, (50.0, 0.0, 5.0), (1.0, 0.0, 0.0), (0.1, 0.0, 0.0))
    assert not ap.handle_setpoint(sp, 1.0, truth())


def test_acceleration_with_position_and_velocity_is_accepted_from_4_8() -> None:
    ap = guided_armed(accel_with_posvel=True)
    sp = PositionTarget(1, POS_VEL_ACC, (50.0, 0.0, 5.0), (1.0, 0.0, 0.0), (0.1, 0.0, 0.0))
    assert ap.handle_setpoint(sp, 1.0, truth())
    tgt = ap.update(1.0, truth())
    assert tgt is not None and tgt.accel_ned_mps2 == (0.1, 0.0, 0.0)
    vel_acc = PositionTarget(1, VEL_ONLY & ~IGNORE_ACC_BITS, velocity=(1.0, 0.0, 0.0),
                             accel=(0.1, 0.0, 0.0))
    assert not ap.handle_setpoint(vel_acc, 1.0, truth())


IGNORE_ACC_BITS = 64 | 128 | 256


def test_nan_in_a_used_field_drops_the_setpoint() -> None:
    ap = guided_armed()
    assert not ap.handle_setpoint(PositionTarget(1, POS_ONLY, (math.nan, 0.0, 5.0)), 1.0,
                                  truth())
    # NaN in an ignored field is fine
    assert ap.handle_setpoint(PositionTarget(1, POS_ONLY, (1.0, 0.0, 5.0), (math.nan,) * 3),
                              1.0, truth())


def test_velocity_target_is_zeroed_after_3_s_position_target_is_held() -> None:
    ap = guided_armed()
    ap.handle_setpoint(PositionTarget(1, VEL_ONLY, velocity=(1.0, 0.0, 0.0)), 10.0, truth())
    tgt = ap.update(12.9, truth())
    assert tgt is not None and tgt.velocity_ned_mps == (1.0, 0.0, 0.0)
    tgt = ap.update(13.1, truth())
    assert tgt is not None and tgt.velocity_ned_mps == (0.0, 0.0, 0.0)
    ap.handle_setpoint(PositionTarget(1, POS_ONLY, (40.0, 0.0, 5.0)), 20.0, truth())
    tgt = ap.update(100.0, truth())
    assert tgt is not None and tgt.position_ned_m == (40.0, 0.0, 5.0)
    ap.handle_setpoint(PositionTarget(1, POS_VEL_YAW, (40.0, 0.0, 5.0), (1.0, 0.0, 0.0)),
                       200.0, truth())
    tgt = ap.update(204.0, truth())
    assert tgt is not None and tgt.position_ned_m == (40.0, 0.0, 5.0)
    assert tgt.velocity_ned_mps == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(("action", "armed", "mode"), [
    (FailsafeAction.DISARM, False, Mode.GUIDED),
    (FailsafeAction.DEPTH_HOLD, True, Mode.ALT_HOLD),
    (FailsafeAction.SURFACE, True, Mode.SURFACE),
    (FailsafeAction.WARN, True, Mode.GUIDED),
])
def test_gcs_heartbeat_failsafe_action(action: FailsafeAction, armed: bool, mode: Mode) -> None:
    ap = guided_armed(failsafe_action=action, failsafe_timeout_s=5.0)
    ap.handle_heartbeat(250, 0.0)  # not the GCS: ignored
    ap.update(100.0, truth())
    assert not ap.status(100.0).failsafe, "no failsafe before the GCS was ever heard"
    ap.handle_heartbeat(255, 100.0)
    ap.update(104.9, truth())
    assert not ap.status(104.9).failsafe
    ap.update(105.1, truth())
    st = ap.status(105.1)
    assert st.failsafe and st.armed == armed and st.mode == mode
    assert any("heartbeat lost" in t for _s, t in ap.take_texts())
    ap.handle_heartbeat(255, 106.0)
    ap.update(106.0, truth())
    assert not ap.status(106.0).failsafe


def test_surface_mode_climbs() -> None:
    ap = guided_armed()
    ap.handle_command(cmd(176, 1, 9), 0.0, truth())
    tgt = ap.update(0.0, truth())
    assert tgt is not None and tgt.velocity_ned_mps is not None
    assert tgt.velocity_ned_mps[2] < 0.0


def test_nav_controller_output_reports_the_altitude_error_up_positive(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # ArduPilot's alt_error is the target's altitude above the vehicle: a target 1 m deeper
    # than the vehicle (depth 6 against 5) is -1 m
    monkeypatch.setenv("MAVLINK20", "1")
    from types import SimpleNamespace  # noqa: PLC0415

    from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: PLC0415

    from sitl_sim.telemetry_out import nav_controller_output  # noqa: PLC0415

    ap = guided_armed()
    assert ap.handle_setpoint(PositionTarget(1, POS_VEL_YAW, (14.0, 23.0, 6.0), (1.0, 0.0, 0.0),
                                             yaw_rad=0.3), 1.0, truth())
    ap.update(1.1, truth())
    snap = SimpleNamespace(truth=truth(), status=ap.status(1.1))
    msg = nav_controller_output(mavlink2.MAVLink(None), snap)  # type: ignore[arg-type]
    assert msg.alt_error == pytest.approx(-1.0)
    assert msg.wp_dist == 5 and msg.target_bearing == 37  # 3 m north, 4 m east


def test_what_each_mode_holds_without_a_target() -> None:
    # ArduSub: MANUAL and STABILIZE pass the pilot's sticks through (none here: no
    # thrust), ALT_HOLD holds depth and heading, POSHOLD the position; GUIDED holds
    # where it is until a setpoint comes
    assert hold_in(Mode.MANUAL) is Hold.NONE and hold_in(Mode.STABILIZE) is Hold.NONE
    assert hold_in(Mode.ALT_HOLD) is Hold.DEPTH
    assert hold_in(Mode.POSHOLD) is Hold.POSITION and hold_in(Mode.GUIDED) is Hold.POSITION
