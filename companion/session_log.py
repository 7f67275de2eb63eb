"""The daemon's session log: one MCAP file per session, topics of ``architecture.md``.

Plain arguments only (numbers, sequences, strings), no planner or guidance classes, so the
log can be fed from anywhere. Every method returns at once: it builds a small dict and hands
it to :class:`companion.mcap_json.McapJsonWriter`'s queue; the disk is written by a thread.

Signals: the methods and :meth:`SessionLog.close` are not async-signal-safe (they take a
lock). A daemon should turn SIGINT/SIGTERM into a flag its loop checks and call
:meth:`close` from the loop; :meth:`close` is also registered with ``atexit``. A SIGKILL or
a power loss leaves a file without a summary from which ``companion review`` recovers all
but the last second or so (see ``mcap_json``), and ``companion review --repair`` rewrites it.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from companion import foxglove, log_schemas
from companion.errors import LogError
from companion.mcap_json import JsonLogFile, McapJsonWriter

_LOG = logging.getLogger(__name__)

PROFILE = "idvd-companion-session"
TOPICS = {  # topic -> (schema name, schema builder)
    "/vehicle/state": ("idvd.VehicleState", log_schemas.vehicle_state),
    "/plan": ("idvd.Plan", log_schemas.plan),
    "/setpoint": ("idvd.Setpoint", log_schemas.setpoint),
    "/guidance/state": ("idvd.GuidanceState", log_schemas.guidance_state),
    "/dock/estimate": ("idvd.DockEstimate", log_schemas.dock_estimate),
    "/link/stats": ("idvd.LinkStats", log_schemas.link_stats),
    "/scene": ("foxglove.SceneUpdate", log_schemas.scene_update),
    "/tf": ("foxglove.FrameTransform", log_schemas.frame_transform),
    "/vehicle/pose": ("foxglove.PoseInFrame", log_schemas.pose_in_frame),
    "/log": ("foxglove.Log", log_schemas.log),
}
RAW_TOPICS = ("/mavlink/in", "/mavlink/out")
TRAJECTORY_KEYS = ("t_s", "position_ned_m", "velocity_ned_mps", "yaw_rad", "pitch_rad",
                   "yaw_rate_rad_s", "body_velocity_mps")


def _v3(v: Sequence[float] | np.ndarray) -> list[float]:
    return [float(v[0]), float(v[1]), float(v[2])]


def _opt(x: float | None) -> float | None:
    return None if x is None else float(x)


ESTIMATE_DRAWN_M = 0.01  # a dock estimate this far from the configured dock gets its cone


NAME_CHARS_MAX = 100  # of the scenario name in a log's file name (a file name has 255 bytes)


def session_file_name(scenario_name: str, utc: dt.datetime) -> str:
    """``<UTC time>_<scenario name>.mcap`` with a file-system-safe name, cut to
    ``NAME_CHARS_MAX`` characters (a 300-character name failed only after the preflight
    plan and the link were up: "File name too long"; the full name is in the log's
    ``session`` record)."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "-", scenario_name).strip("-.") or "scenario"
    safe = safe[:NAME_CHARS_MAX].rstrip("-.") or "scenario"
    return f"{utc.strftime('%Y%m%dT%H%M%SZ')}_{safe}.mcap"


class SessionLog(JsonLogFile):
    """A session log being written; create it with :meth:`open`."""

    def __init__(self, writer: McapJsonWriter,
                 clock_ns: Callable[[], int] = time.time_ns) -> None:
        super().__init__(writer, TOPICS)
        self._clock_ns = clock_ns
        self._raw = {t: writer.register_raw(t, "mavlink") for t in RAW_TOPICS}
        self._dock_scene: dict[str, Any] | None = None  # foxglove.dock_scene's keywords
        self._path_ned_m: np.ndarray | None = None  # the latest plan's positions (N, 3)
        self._estimate_ned_m: list[float] | None = None  # the latest plan's dock estimate

    @classmethod
    def open(cls, log_dir: str | Path, scenario_name: str, config_text: str, version: str,
             identities: Mapping[str, str], *, now_utc: dt.datetime | None = None,
             clock_ns: Callable[[], int] = time.time_ns,
             **writer_options: Any) -> SessionLog:
        """Create ``<log_dir>/<UTC time>_<scenario name>.mcap`` and write the ``session``
        metadata (config text, software version, identities). Raises :class:`LogError`.

        ``clock_ns`` gives the log time (host clock, ns); ``writer_options`` go to
        :class:`McapJsonWriter` (chunk size, flush and fsync periods, queue limit)."""
        utc = now_utc or dt.datetime.now(dt.UTC)
        folder = Path(log_dir)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LogError(f"{folder}: cannot create the log directory "
                           f"({exc.strerror or exc})") from exc
        n = 0
        while True:  # created exclusively: two sessions started in one second keep both
            path = folder / session_file_name(f"{scenario_name}-{n}" if n else scenario_name,
                                              utc)
            try:
                writer = McapJsonWriter(path, profile=PROFILE, exclusive=True, **writer_options)
                break
            except FileExistsError:
                n += 1
        log = cls(writer, clock_ns)
        log._w.add_metadata("session", {
            "scenario": scenario_name, "config_text": config_text, "version": version,
            "start_utc": utc.isoformat(), "identities": json.dumps(dict(identities)),
            **{f"identity.{k}": str(v) for k, v in identities.items()}})
        _LOG.info("session log %s", path)
        return log

    # ------------------------------------------------------------------ raw MAVLink
    def mavlink_in(self, frame: bytes, wall_ns: int | None = None) -> None:
        """A frame as received, unchanged; ``wall_ns`` the host time of reception."""
        self._w.write_raw(self._raw["/mavlink/in"], frame,
                         self._clock_ns() if wall_ns is None else wall_ns)

    def mavlink_out(self, frame: bytes, wall_ns: int | None = None) -> None:
        """A frame as sent, unchanged."""
        self._w.write_raw(self._raw["/mavlink/out"], frame,
                         self._clock_ns() if wall_ns is None else wall_ns)

    # ------------------------------------------------------------------ decoded topics
    def vehicle_state(  # noqa: PLR0917 (positional: the daemon's call contract)
            self, t_boot_s: float, position_ned_m: Sequence[float],
            velocity_ned_mps: Sequence[float], roll_rad: float, pitch_rad: float,
            yaw_rad: float, yaw_rate_rad_s: float, mode: str, armed: bool,
            position_t_boot_s: float | None = None, attitude_t_boot_s: float | None = None
            ) -> None:
        """The telemetry the guidance used; also ``/vehicle/pose`` and ``/tf`` (ENU) when the
        position and attitude are finite. ``t_boot_s`` is the newer of the position's and
        the attitude's sample times, which are logged beside it (``t_boot_s`` when not
        given)."""
        now = self._clock_ns()
        p = _v3(position_ned_m)
        self._w.write_json(self._h["/vehicle/state"], {
            "t_boot_s": float(t_boot_s),
            "position_t_boot_s": float(t_boot_s if position_t_boot_s is None
                                       else position_t_boot_s),
            "attitude_t_boot_s": float(t_boot_s if attitude_t_boot_s is None
                                       else attitude_t_boot_s),
            "position_ned_m": p,
            "velocity_ned_mps": _v3(velocity_ned_mps), "roll_rad": float(roll_rad),
            "pitch_rad": float(pitch_rad), "yaw_rad": float(yaw_rad),
            "yaw_rate_rad_s": float(yaw_rate_rad_s), "mode": str(mode), "armed": bool(armed)},
            now)
        if not all(math.isfinite(x) for x in (*p, yaw_rad, pitch_rad, roll_rad)):
            return  # Foxglove needs numbers: no pose without a position and an attitude
        self._w.write_json(self._h["/vehicle/pose"],
                           foxglove.pose_in_frame(now, p, yaw_rad, pitch_rad, roll_rad), now)
        self._w.write_json(self._h["/tf"],
                           foxglove.frame_transform(now, p, yaw_rad, pitch_rad, roll_rad), now)

    def plan(  # noqa: PLR0917 (positional: the daemon's call contract)
            self, t_boot_s: float, trigger: str, status: str, solver: str,
            flight_time_s: float, path_length_m: float, cost: float, evaluations: int,
            iterations: int, wall_time_s: float, violations: Mapping[str, float],
            trajectory: Mapping[str, Any], *,
            dock_estimate_ned_m: Sequence[float] | None = None) -> None:
        """A plan made; ``trajectory`` has the keys of :data:`TRAJECTORY_KEYS` (``t_s`` in
        vehicle time). Also ``/scene`` with the planned path and the dock estimate the plan
        was asked for (None: the configured dock)."""
        missing = [k for k in TRAJECTORY_KEYS if k not in trajectory]
        if missing:
            raise ValueError(f"plan trajectory lacks {', '.join(missing)}")
        now = self._clock_ns()
        # copied here, turned into JSON on the writer thread: a plan has over a thousand
        # samples, and the daemon's loop has a setpoint due every 5 ms at 20x
        columns = {k: np.array(trajectory[k], dtype=float) for k in TRAJECTORY_KEYS}
        head = {
            "t_boot_s": float(t_boot_s), "trigger": str(trigger), "status": str(status),
            "solver": str(solver), "flight_time_s": float(flight_time_s),
            "path_length_m": float(path_length_m), "cost": float(cost),
            "evaluations": int(evaluations), "iterations": int(iterations),
            "wall_time_s": float(wall_time_s),
            "violations": {str(k): float(v) for k, v in violations.items()}}
        self._w.write_json_built(self._h["/plan"], lambda: {
            **head, "trajectory": {k: a.tolist() for k, a in columns.items()}}, now)
        self._path_ned_m = columns["position_ned_m"].reshape(-1, 3)
        self._estimate_ned_m = None if dock_estimate_ned_m is None else _v3(dock_estimate_ned_m)
        self._write_scene(now)

    def scene(  # noqa: PLR0917 (positional: the daemon's call contract)
            self, dock: Sequence[float], yaw_rad: float, pitch_rad: float, length_m: float,
            mouth_radius_m: float, throat_radius_m: float,
            no_fly: Sequence[tuple[Sequence[float], float]]) -> None:
        """The dock cone (mouth centre ``dock``, NED) and the no-fly spheres on ``/scene``."""
        zones = [(_v3(c), float(r)) for c, r in no_fly]
        self._dock_scene = {"position_ned_m": _v3(dock), "yaw_rad": yaw_rad,
                            "pitch_rad": pitch_rad, "length_m": length_m,
                            "mouth_radius_m": mouth_radius_m,
                            "throat_radius_m": throat_radius_m, "no_fly": zones}
        self._write_scene(self._clock_ns())

    def _write_scene(self, now: int) -> None:
        """The whole scene in one ``/scene`` message: the dock and the spheres (when given),
        the latest plan's path and the dock estimate it was asked for (when off the dock).
        A viewer that seeks shows the last message of a topic before that time alone, so no
        message leaves out what an earlier one drew."""
        d, estimate, path = self._dock_scene, self._estimate_ned_m, self._path_ned_m
        if d is not None and estimate is not None and math.dist(
                estimate, d["position_ned_m"]) < ESTIMATE_DRAWN_M:
            estimate = None  # on the configured dock: one cone

        def build() -> dict[str, Any]:  # on the writer thread, as the plan
            entities = (foxglove.dock_scene(now, **d, estimate_ned_m=estimate)["entities"]
                        if d is not None else [])
            if path is not None:
                entities.append(foxglove.path_entity(now, path))
            return foxglove.scene_update(entities)

        self._w.write_json_built(self._h["/scene"], build, now)

    def setpoint(  # noqa: PLR0917 (positional: the daemon's call contract)
            self, t_boot_s: float, position_ned_m: Sequence[float],
            velocity_ned_mps: Sequence[float], accel_ned_mps2: Sequence[float] | None,
            yaw_rad: float, yaw_rate_rad_s: float | None, type_mask: int,
            frame: int) -> None:
        """A setpoint as sent (``SET_POSITION_TARGET_LOCAL_NED``)."""
        self._w.write_json(self._h["/setpoint"], {
            "t_boot_s": float(t_boot_s), "position_ned_m": _v3(position_ned_m),
            "velocity_ned_mps": _v3(velocity_ned_mps),
            "accel_ned_mps2": None if accel_ned_mps2 is None else _v3(accel_ned_mps2),
            "yaw_rad": float(yaw_rad), "yaw_rate_rad_s": _opt(yaw_rate_rad_s),
            "type_mask": int(type_mask), "frame": int(frame)}, self._clock_ns())

    def guidance_state(self, t_boot_s: float, state: str, previous: str, reason: str) -> None:
        """A guidance state change with its reason."""
        self._w.write_json(self._h["/guidance/state"], {
            "t_boot_s": float(t_boot_s), "state": str(state), "previous": str(previous),
            "reason": str(reason)}, self._clock_ns())

    def event(self, t_boot_s: float, level: str, message: str, *,
              name: str = "companion") -> None:
        """An event on ``/log`` (``foxglove.Log``; level debug, info, warning, error, fatal;
        ``name`` who said it: the companion, or the autopilot for its STATUSTEXT, which was
        named the companion's). Foxglove's Log has no field for vehicle time: the review
        places events on the vehicle clock through the log times of ``/vehicle/state``."""
        del t_boot_s  # kept in the signature so callers state it; see the docstring
        now = self._clock_ns()
        self._w.write_json(self._h["/log"], foxglove.log_message(now, level, str(message),
                                                                 name=name), now)

    def dock_estimate(self, t_boot_s: float, position_ned_m: Sequence[float],
                      source: str) -> None:
        """Where the companion believes the dock is (extension topic)."""
        self._w.write_json(self._h["/dock/estimate"], {
            "t_boot_s": float(t_boot_s), "position_ned_m": _v3(position_ned_m),
            "source": str(source)}, self._clock_ns())

    def link_stats(self, t_boot_s: float, received: int, bad_packets: int,
                   rejected_signatures: int, blackouts: int) -> None:
        """Cumulative link counters (extension topic, read by the review)."""
        self._w.write_json(self._h["/link/stats"], {
            "t_boot_s": float(t_boot_s), "received": int(received),
            "bad_packets": int(bad_packets), "rejected_signatures": int(rejected_signatures),
            "blackouts": int(blackouts)}, self._clock_ns())

    # ------------------------------------------------------------------ state
