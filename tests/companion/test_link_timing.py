"""The heartbeat schedule and the stream keeper, with times passed in."""

from __future__ import annotations

from companion.heartbeat import HeartbeatSchedule
from companion.streams import StreamKeeper, StreamPolicy, StreamRequest

S = 1_000_000_000


def test_heartbeat_keeps_1hz_of_vehicle_time_on_average_and_restarts_after_reboot():
    schedule = HeartbeatSchedule(1.0)
    times = [0.3 * k for k in range(1, 35)]  # telemetry every 0.3 s for ~10 s
    sent = [t for t in times if schedule.due(0, t)]
    assert len(sent) == 10  # 0.3, 1.3 (at 1.5), ... : one per second of vehicle time
    assert schedule.due(0, 0.2)  # vehicle time back to 0.2 s: a reboot, send at once
    assert not schedule.due(0, 0.5)


def test_heartbeat_uses_the_wall_clock_without_vehicle_time():
    schedule = HeartbeatSchedule(1.0)
    assert [schedule.due(k * S // 2, None) for k in range(5)] == [True, False, True, False, True]


def test_stream_keeper_rerequests_everything_on_the_wall_clock_when_vehicle_time_stops():
    keeper = StreamKeeper((StreamRequest(30, "ATTITUDE", 10.0),),
                          StreamPolicy(stale_rerequest_interval_s=5.0))
    assert [r.message_id for r in keeper.due(None, 0)] == [30]  # initial request
    assert keeper.due(None, 4 * S) == []
    assert [r.message_id for r in keeper.due(None, 5 * S)] == [30]
    assert keeper.rerequests == 1


def test_stream_keeper_is_quiet_while_the_rate_holds():
    keeper = StreamKeeper((StreamRequest(30, "ATTITUDE", 10.0),), StreamPolicy(window_s=3.0))
    keeper.due(None, 0)
    requested = []
    for k in range(200):  # 20 s at 10 Hz
        t = 0.1 * k
        keeper.observe("ATTITUDE", t)
        requested += keeper.due(t, 0)
    assert requested == []
    assert keeper.rate_hz("ATTITUDE", 19.9) == 10.0
