"""Builders of Foxglove messages (as JSON-ready dicts) from NED quantities.

Foxglove's 3D view is Z-up, so everything here leaves in ENU (x east, y north, z up); the
frame ``world`` is the local origin, ``vehicle`` the body. Timestamps are integer nanoseconds
of the host clock (the log time), so the 3D panel places each object where the timeline is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from companion.geometry import ned_to_enu, yaw_pitch_to_quaternion_enu

WORLD_FRAME = "world"
VEHICLE_FRAME = "vehicle"

Quaternion = tuple[float, float, float, float]
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}

_IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)
_DOCK_COLOR = (0.95, 0.75, 0.1, 0.6)
_ESTIMATE_COLOR = (0.2, 0.8, 0.95, 0.45)  # the dock where the companion believes it is
_NO_FLY_COLOR = (0.9, 0.15, 0.15, 0.35)
_PATH_COLOR = (0.1, 0.6, 1.0, 1.0)


def time_of(ns: int) -> dict[str, int]:
    """``{sec, nsec}`` of a non-negative integer nanosecond time."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def vector3(v: Sequence[float] | np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def quaternion(q: Quaternion) -> dict[str, float]:
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def color(rgba: tuple[float, float, float, float]) -> dict[str, float]:
    return {"r": rgba[0], "g": rgba[1], "b": rgba[2], "a": rgba[3]}


def pose(position_enu_m: Sequence[float] | np.ndarray, q: Quaternion = _IDENTITY) -> dict[str, Any]:
    return {"position": vector3(position_enu_m), "orientation": quaternion(q)}


def quaternion_multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    """Hamilton product ``a * b`` of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def rotate(q: Quaternion, v: Sequence[float]) -> np.ndarray:
    """Rotate a 3-vector by a unit quaternion, shape (3,)."""
    p = quaternion_multiply(quaternion_multiply(q, (v[0], v[1], v[2], 0.0)),
                            (-q[0], -q[1], -q[2], q[3]))
    return np.array(p[:3])


def _enu(position_ned_m: Sequence[float] | np.ndarray) -> np.ndarray:
    return ned_to_enu(np.asarray(position_ned_m, dtype=float))


def _enu_point(position_ned_m: Sequence[float]) -> tuple[float, float, float]:
    """One NED point in ENU, in scalars (the vehicle's pose and frame, for every sample)."""
    return (float(position_ned_m[1]), float(position_ned_m[0]), -float(position_ned_m[2]))


def _entity(stamp_ns: int, entity_id: str, **primitives: list[dict[str, Any]]) -> dict[str, Any]:
    entity: dict[str, Any] = {
        "timestamp": time_of(stamp_ns), "frame_id": WORLD_FRAME, "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                 "models"):
        entity[kind] = primitives.get(kind, [])
    return entity


def dock_entity(stamp_ns: int, position_ned_m: Sequence[float], *, yaw_rad: float,
                pitch_rad: float, length_m: float, mouth_radius_m: float,
                throat_radius_m: float, entity_id: str = "dock",
                rgba: tuple[float, float, float, float] = _DOCK_COLOR) -> dict[str, Any]:
    """The funnel as a truncated cone: the mouth face at ``position_ned_m`` (bottom, full
    diameter), narrowing along the entry axis to the throat (top, ``throat/mouth`` scale)."""
    # body x along the dock axis, then turn the cylinder's z onto body x (+90 deg about y)
    q_axis = yaw_pitch_to_quaternion_enu(yaw_rad, pitch_rad)
    half = math.sqrt(0.5)
    q = quaternion_multiply(q_axis, (0.0, half, 0.0, half))
    axis_enu = rotate(q, (0.0, 0.0, 1.0))
    centre = _enu(position_ned_m) + 0.5 * length_m * axis_enu
    cylinder = {"pose": pose(centre, q),
                "size": vector3((2 * mouth_radius_m, 2 * mouth_radius_m, length_m)),
                "bottom_scale": 1.0, "top_scale": throat_radius_m / mouth_radius_m,
                "color": color(rgba)}
    return _entity(stamp_ns, entity_id, cylinders=[cylinder])


def no_fly_entity(stamp_ns: int, index: int, center_ned_m: Sequence[float],
                  radius_m: float) -> dict[str, Any]:
    sphere = {"pose": pose(_enu(center_ned_m)), "size": vector3((2 * radius_m,) * 3),
              "color": color(_NO_FLY_COLOR)}
    return _entity(stamp_ns, f"no_fly_{index}", spheres=[sphere])


def path_entity(stamp_ns: int, position_ned_m: np.ndarray,
                entity_id: str = "planned_path") -> dict[str, Any]:
    """A line strip through the finite points, shape (N, 3) NED."""
    points = _enu(np.asarray(position_ned_m, dtype=float).reshape(-1, 3))
    points = points[np.all(np.isfinite(points), axis=1)]  # Foxglove needs numbers
    line = {"type": 0, "pose": pose((0.0, 0.0, 0.0)), "thickness": 0.15,
            "scale_invariant": False, "points": [vector3(p) for p in points.tolist()],
            "color": color(_PATH_COLOR), "colors": [], "indices": []}
    return _entity(stamp_ns, entity_id, lines=[line])


def scene_update(entities: list[dict[str, Any]]) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` adding or replacing the given entities."""
    return {"deletions": [], "entities": entities}


def dock_scene(stamp_ns: int, position_ned_m: Sequence[float], *, yaw_rad: float,
               pitch_rad: float,
               length_m: float, mouth_radius_m: float, throat_radius_m: float,
               no_fly: Sequence[tuple[Sequence[float], float]],
               estimate_ned_m: Sequence[float] | None = None) -> dict[str, Any]:
    """The dock cone, the cone at the companion's dock estimate (``estimate_ned_m``, when
    given: ``dock_estimate``, in another colour) and every no-fly sphere in one
    SceneUpdate."""
    def cone(at_ned_m: Sequence[float], entity_id: str,
             rgba: tuple[float, float, float, float]) -> dict[str, Any]:
        return dock_entity(stamp_ns, at_ned_m, yaw_rad=yaw_rad, pitch_rad=pitch_rad,
                           length_m=length_m, mouth_radius_m=mouth_radius_m,
                           throat_radius_m=throat_radius_m, entity_id=entity_id, rgba=rgba)

    entities = [cone(position_ned_m, "dock", _DOCK_COLOR)]
    if estimate_ned_m is not None:
        entities.append(cone(estimate_ned_m, "dock_estimate", _ESTIMATE_COLOR))
    entities += [no_fly_entity(stamp_ns, i, c, r) for i, (c, r) in enumerate(no_fly)]
    return scene_update(entities)


def frame_transform(stamp_ns: int, position_ned_m: Sequence[float], yaw_rad: float,
                    pitch_rad: float, roll_rad: float = 0.0) -> dict[str, Any]:
    """``foxglove.FrameTransform`` world -> vehicle."""
    return {"timestamp": time_of(stamp_ns), "parent_frame_id": WORLD_FRAME,
            "child_frame_id": VEHICLE_FRAME, "translation": vector3(_enu_point(position_ned_m)),
            "rotation": quaternion(yaw_pitch_to_quaternion_enu(yaw_rad, pitch_rad, roll_rad))}


def pose_in_frame(stamp_ns: int, position_ned_m: Sequence[float], yaw_rad: float,
                  pitch_rad: float, roll_rad: float = 0.0) -> dict[str, Any]:
    """``foxglove.PoseInFrame`` of the vehicle in ``world``."""
    return {"timestamp": time_of(stamp_ns), "frame_id": WORLD_FRAME,
            "pose": pose(_enu_point(position_ned_m),
                         yaw_pitch_to_quaternion_enu(yaw_rad, pitch_rad, roll_rad))}


def log_message(stamp_ns: int, level: str, message: str, *, name: str = "companion",
                file: str = "", line: int = 0) -> dict[str, Any]:
    """``foxglove.Log``; ``level`` is one of debug, info, warning, error, fatal."""
    return {"timestamp": time_of(stamp_ns), "level": LOG_LEVELS.get(level.lower(), 0),
            "message": message, "name": name, "file": file, "line": line}
