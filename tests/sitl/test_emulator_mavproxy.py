"""MAVProxy as a router between the emulator and a plain pymavlink client."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.sitl.emulator_harness import Client, emulator, free_udp_port, scenario_text

pytestmark = pytest.mark.sitl

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy is not installed")
def test_mode_change_through_mavproxy_reaches_the_emulator(tmp_path: Path) -> None:
    out_port = free_udp_port()
    with emulator(tmp_path, scenario_text()) as (_proc, ports):
        log = (tmp_path / "mavproxy.log").open("wb")
        router = subprocess.Popen(
            [sys.executable, MAVPROXY, f"--master=udpout:127.0.0.1:{ports[0]}",
             f"--out=udpout:127.0.0.1:{out_port}", "--daemon", "--non-interactive",
             "--streamrate=-1", "--no-state", f"--state-basedir={tmp_path}"],
            cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        c = None
        try:
            c = Client(f"udpin:127.0.0.1:{out_port}")  # inside: MAVProxy is stopped if it fails
            hb = c.autopilot_heartbeat(wall_s=30.0, vehicle_s=60.0)
            assert hb.type == 12 and hb.custom_mode == 19, f"got {hb}"
            ack = c.command(176, 1, 2)  # ALT_HOLD, client -> MAVProxy -> emulator
            assert ack.result == 0, f"want ACCEPTED through the router, got {ack.result}"
            hb = c.autopilot_heartbeat(lambda m: m.custom_mode == 2, want="ALT_HOLD (2)",
                                       vehicle_s=5.0)
            assert hb.get_srcSystem() == 1
        finally:
            if c is not None:
                c.close()
            router.terminate()
            try:
                router.wait(timeout=5)
            except subprocess.TimeoutExpired:
                router.kill()
                router.wait(timeout=5)
            log.close()
