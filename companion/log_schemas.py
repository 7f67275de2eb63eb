"""JSON Schemas of every JSON channel in the session and truth logs.

The project's own topics keep NED metres and vehicle time; a float may be ``null`` where the
value was NaN (JSON has no NaN). The ``foxglove.*`` schemas carry Foxglove's exact names and
field layouts (every field listed and required), so the 3D, Log and plot panels recognise
them. Functions build fresh dicts: there is no shared mutable schema object.
"""

from __future__ import annotations

from typing import Any

Schema = dict[str, Any]


# --------------------------------------------------------------------------- building blocks
def _num() -> Schema:
    return {"type": ["number", "null"]}


def _vec3() -> Schema:
    return {"type": "array", "items": _num(), "minItems": 3, "maxItems": 3}


def _obj(title: str, props: dict[str, Schema], *, extra: bool = False) -> Schema:
    return {"title": title, "type": "object", "properties": props,
            "required": list(props), "additionalProperties": extra}


def _time() -> Schema:
    return _obj("time", {"sec": {"type": "integer", "minimum": 0},
                         "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}})


def _duration() -> Schema:
    return _obj("duration", {"sec": {"type": "integer"},
                             "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}})


def _fvec3(title: str = "foxglove.Vector3") -> Schema:
    return _obj(title, {k: {"type": "number"} for k in "xyz"})


def _quat() -> Schema:
    return _obj("foxglove.Quaternion", {k: {"type": "number"} for k in "xyzw"})


def _pose() -> Schema:
    return _obj("foxglove.Pose", {"position": _fvec3(), "orientation": _quat()})


def _color() -> Schema:
    return _obj("foxglove.Color", {k: {"type": "number", "minimum": 0, "maximum": 1}
                                   for k in "rgba"})


def _array(items: Schema) -> Schema:
    return {"type": "array", "items": items}


def _primitives() -> dict[str, Schema]:
    num, boolean, string = {"type": "number"}, {"type": "boolean"}, {"type": "string"}
    uint = {"type": "integer", "minimum": 0}
    return {
        "arrows": _array(_obj("foxglove.ArrowPrimitive", {
            "pose": _pose(), "shaft_length": num, "shaft_diameter": num, "head_length": num,
            "head_diameter": num, "color": _color()})),
        "cubes": _array(_obj("foxglove.CubePrimitive", {
            "pose": _pose(), "size": _fvec3(), "color": _color()})),
        "spheres": _array(_obj("foxglove.SpherePrimitive", {
            "pose": _pose(), "size": _fvec3(), "color": _color()})),
        "cylinders": _array(_obj("foxglove.CylinderPrimitive", {
            "pose": _pose(), "size": _fvec3(), "bottom_scale": num, "top_scale": num,
            "color": _color()})),
        "lines": _array(_obj("foxglove.LinePrimitive", {
            "type": {"title": "foxglove.LineType", "type": "integer", "enum": [0, 1, 2]},
            "pose": _pose(), "thickness": {"type": "number", "minimum": 0},
            "scale_invariant": boolean, "points": _array(_fvec3("foxglove.Point3")),
            "color": _color(), "colors": _array(_color()), "indices": _array(uint)})),
        "triangles": _array(_obj("foxglove.TriangleListPrimitive", {
            "pose": _pose(), "points": _array(_fvec3("foxglove.Point3")), "color": _color(),
            "colors": _array(_color()), "indices": _array(uint)})),
        "texts": _array(_obj("foxglove.TextPrimitive", {
            "pose": _pose(), "billboard": boolean, "font_size": num, "scale_invariant": boolean,
            "color": _color(), "text": string})),
        "models": _array(_obj("foxglove.ModelPrimitive", {
            "pose": _pose(), "scale": _fvec3(), "color": _color(), "override_color": boolean,
            "url": string, "media_type": string,
            "data": {"type": "string", "contentEncoding": "base64"}})),
    }


# --------------------------------------------------------------------------- foxglove.*
def scene_update() -> Schema:
    """``foxglove.SceneUpdate``: deletions and entities."""
    entity = _obj("foxglove.SceneEntity", {
        "timestamp": _time(), "frame_id": {"type": "string"}, "id": {"type": "string"},
        "lifetime": _duration(), "frame_locked": {"type": "boolean"},
        "metadata": _array(_obj("foxglove.KeyValuePair", {"key": {"type": "string"},
                                                          "value": {"type": "string"}})),
        **_primitives()})
    deletion = _obj("foxglove.SceneEntityDeletion", {
        "timestamp": _time(),
        "type": {"title": "foxglove.SceneEntityDeletionType", "type": "integer", "enum": [0, 1]},
        "id": {"type": "string"}})
    return _obj("foxglove.SceneUpdate", {"deletions": _array(deletion),
                                         "entities": _array(entity)})


def frame_transform() -> Schema:
    """``foxglove.FrameTransform``: parent to child, translation then rotation."""
    return _obj("foxglove.FrameTransform", {
        "timestamp": _time(), "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"}, "translation": _fvec3(), "rotation": _quat()})


def pose_in_frame() -> Schema:
    """``foxglove.PoseInFrame``."""
    return _obj("foxglove.PoseInFrame", {"timestamp": _time(), "frame_id": {"type": "string"},
                                         "pose": _pose()})


def log() -> Schema:
    """``foxglove.Log`` (level 1 debug, 2 info, 3 warning, 4 error, 5 fatal)."""
    return _obj("foxglove.Log", {
        "timestamp": _time(),
        "level": {"title": "foxglove.LogLevel", "type": "integer", "enum": [0, 1, 2, 3, 4, 5]},
        "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0}})


# --------------------------------------------------------------------------- project topics
def vehicle_state() -> Schema:
    return _obj("idvd.VehicleState", {
        "t_boot_s": _num(), "position_t_boot_s": _num(), "attitude_t_boot_s": _num(),
        "position_ned_m": _vec3(), "velocity_ned_mps": _vec3(),
        "roll_rad": _num(), "pitch_rad": _num(), "yaw_rad": _num(), "yaw_rate_rad_s": _num(),
        "mode": {"type": "string"}, "armed": {"type": "boolean"}})


def plan() -> Schema:
    series = _array(_num())
    vectors = _array(_vec3())
    trajectory = _obj("idvd.Trajectory", {
        "t_s": series, "position_ned_m": vectors, "velocity_ned_mps": vectors,
        "yaw_rad": series, "pitch_rad": series, "yaw_rate_rad_s": series,
        "body_velocity_mps": vectors})
    return _obj("idvd.Plan", {
        "t_boot_s": _num(), "trigger": {"type": "string"}, "status": {"type": "string"},
        "solver": {"type": "string"}, "flight_time_s": _num(), "path_length_m": _num(),
        "cost": _num(), "evaluations": {"type": "integer"}, "iterations": {"type": "integer"},
        "wall_time_s": _num(),
        "violations": {"type": "object", "additionalProperties": _num()},
        "trajectory": trajectory})


def setpoint() -> Schema:
    return _obj("idvd.Setpoint", {
        "t_boot_s": _num(), "position_ned_m": _vec3(), "velocity_ned_mps": _vec3(),
        "accel_ned_mps2": {"anyOf": [_vec3(), {"type": "null"}]}, "yaw_rad": _num(),
        "yaw_rate_rad_s": _num(), "type_mask": {"type": "integer", "minimum": 0},
        "frame": {"type": "integer", "minimum": 0}})


def guidance_state() -> Schema:
    return _obj("idvd.GuidanceState", {
        "t_boot_s": _num(), "state": {"type": "string"}, "previous": {"type": "string"},
        "reason": {"type": "string"}})


def dock_estimate() -> Schema:
    return _obj("idvd.DockEstimate", {"t_boot_s": _num(), "position_ned_m": _vec3(),
                                      "source": {"type": "string"}})


def link_stats() -> Schema:
    count = {"type": "integer", "minimum": 0}
    return _obj("idvd.LinkStats", {
        "t_boot_s": _num(), "received": count, "bad_packets": count,
        "rejected_signatures": count, "blackouts": count})


# --------------------------------------------------------------------------- truth topics
def truth_state() -> Schema:
    return _obj("idvd.TruthState", {
        "time_s": _num(), "position_ned_m": _vec3(), "velocity_ned_mps": _vec3(),
        "roll_rad": _num(), "pitch_rad": _num(), "yaw_rad": _num(),
        "current_ned_mps": _vec3()}, extra=True)


def truth_current() -> Schema:
    return _obj("idvd.TruthCurrent", {"time_s": _num(), "current_ned_mps": _vec3()})


def truth_dock() -> Schema:
    return _obj("idvd.TruthDock", {"time_s": _num(), "position_ned_m": _vec3(),
                                   "yaw_rad": _num(), "pitch_rad": _num()}, extra=True)


def truth_outcome() -> Schema:
    return _obj("idvd.TruthOutcome", {"time_s": _num(), "result": {
        "type": "object", "properties": {"outcome": {"type": "string"}},
        "required": ["outcome"]}})
